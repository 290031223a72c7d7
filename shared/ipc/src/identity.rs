//! Who really sent a sample. A sample's `from` field is what its sender
//! says; the publisher it came on belongs to one OS process, and the
//! process plays the role the launcher gave it (`--role R`, the last one on
//! its command line, which the launcher appends). Every sample's `from` is
//! checked against that, so a federate cannot speak for another: the
//! process at fault is the one named (docs/PROTOCOL.md §5).

use super::services::Srv;
use auvsim_core::ids::{FedId, Role};
use iceoryx2::identifiers::UniquePublisherId;
use iceoryx2::prelude::*;
use iceoryx2::service::port_factory::publish_subscribe::PortFactory as PubSubFactory;
use std::collections::BTreeMap;
use std::fmt::Debug;

/// The process behind a publisher, as far as the system can tell.
#[derive(Clone, Copy, Debug, PartialEq)]
struct Process {
    pid: Option<i64>,
    /// The role on its command line; `None` when the process is gone or
    /// was started without one (then the first `from` it used binds it).
    role: Option<Role>,
}

/// Publishers seen so far, each bound to the federate it speaks for.
#[derive(Default)]
pub struct Senders {
    bound: BTreeMap<u128, (Process, FedId)>,
}

impl Senders {
    /// Checks that a sample from `publisher` on `service` may carry
    /// `from`. The first sample of a publisher binds it: to the role of its
    /// process, or (process unknown) to the `from` it first used. The error
    /// names the process at fault and the federate it posed as.
    pub fn check<T: Debug + ZeroCopySend, H: Debug + ZeroCopySend>(
        &mut self,
        service: &PubSubFactory<Srv, [T], H>,
        publisher: UniquePublisherId,
        from: u16,
    ) -> Result<(), String> {
        let key = publisher.value();
        let (process, bound) = match self.bound.get(&key) {
            Some(b) => *b,
            None => {
                let process = process_of(service, publisher);
                let bound = process.role.map_or(FedId(from), |r| r.id());
                self.bound.insert(key, (process, bound));
                (process, bound)
            }
        };
        if bound.0 == from {
            return Ok(());
        }
        let claimed = if (from as usize) < auvsim_core::fedset::CAPACITY {
            Role::of(FedId(from)).to_string()
        } else {
            format!("federate {from}")
        };
        let pid = process.pid.map(|p| format!(" (pid {p})")).unwrap_or_default();
        Err(format!(
            "protocol violation by {}: the {} process{pid} sent a sample in the name of {claimed} (field `from`)",
            Role::of(bound),
            Role::of(bound)
        ))
    }
}

/// Finds the process of a publisher: the publisher's node (the service's
/// dynamic config), the node's process id, and that process's `--role`.
fn process_of<T: Debug + ZeroCopySend, H: Debug + ZeroCopySend>(
    service: &PubSubFactory<Srv, [T], H>,
    publisher: UniquePublisherId,
) -> Process {
    let mut node = None;
    service.dynamic_config().list_publishers(|d| {
        if d.publisher_id == publisher {
            node = Some(d.node_id);
            CallbackProgression::Stop
        } else {
            CallbackProgression::Continue
        }
    });
    let pid = node.and_then(|n| n.pid::<Srv>().ok()).map(|p| p.value() as i64);
    let role = pid.and_then(role_of_pid);
    Process { pid, role }
}

/// The value of the last `--role` on a process's command line.
fn role_of_pid(pid: i64) -> Option<Role> {
    let cmdline = std::fs::read(format!("/proc/{pid}/cmdline")).ok()?;
    role_on(&cmdline)
}

fn role_on(cmdline: &[u8]) -> Option<Role> {
    let args: Vec<&[u8]> = cmdline.split(|b| *b == 0).collect();
    let k = args.iter().rposition(|a| *a == b"--role")?;
    std::str::from_utf8(args.get(k + 1)?).ok()?.parse().ok()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_last_role_on_a_command_line_counts() {
        let line = b"python\0ocean.py\0--role\0planner\0--run-dir\0x\0--role\0ocean\0--wait\0block\0";
        assert_eq!(role_on(line), Some(Role::Ocean));
        assert_eq!(role_on(b"auvsim-federate\0--role\0auv:2\0"), Some(Role::Auv(2)));
        assert_eq!(role_on(b"sh\0--role\0"), None);
        assert_eq!(role_on(b"sh\0-c\0x\0"), None);
    }

    #[test]
    fn this_process_has_no_role() {
        assert_eq!(role_of_pid(std::process::id() as i64), None);
    }
}
