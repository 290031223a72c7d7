//! What a federate process receives between grants: the samples on its
//! inbox, checked (who really sent them, how many per slot, every field)
//! and put in the role's [`Mailbox`], where they wait for the grant that
//! reaches their delivery instant.

use super::codec;
use super::identity::Senders;
use super::record::Recorder;
use super::services::{Sizing, Srv};
use super::wire::WireEnvelope;
use super::Ctx;
use auvsim_core::host::Mailbox;
use auvsim_core::ids::{FedId, Role};
use iceoryx2::node::Node;
use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::service::port_factory::publish_subscribe::PortFactory as PubSubFactory;

/// Counts one sample's messages per episode slot against the protocol's
/// bound ([`codec::max_per_slot`]) before any is decoded.
struct PerSlot {
    max: usize,
    counts: Vec<u32>,
    touched: Vec<u16>,
}

impl PerSlot {
    fn new(max: usize) -> Self {
        PerSlot { max, counts: Vec::new(), touched: Vec::new() }
    }

    /// `Err((slot, bound))` for the first slot over the bound.
    fn check(&mut self, sample: &[WireEnvelope]) -> Result<(), (u16, usize)> {
        let mut over = None;
        for w in sample {
            let s = w.slot as usize;
            if self.counts.len() <= s {
                self.counts.resize(s + 1, 0);
            }
            if self.counts[s] == 0 {
                self.touched.push(w.slot);
            }
            self.counts[s] += 1;
            if self.counts[s] as usize > self.max {
                over = Some((w.slot, self.max));
                break;
            }
        }
        for s in self.touched.drain(..) {
            self.counts[s as usize] = 0;
        }
        over.map_or(Ok(()), Err)
    }
}

/// A federate's inbox and what it knows of the senders.
pub struct Inbound {
    role: Role,
    n_auvs: u16,
    service: PubSubFactory<Srv, [WireEnvelope], ()>,
    subscriber: Subscriber<Srv, [WireEnvelope], ()>,
    per_slot: PerSlot,
    /// The messages received and not yet due.
    pub mailbox: Mailbox,
}

impl Inbound {
    /// Subscribes to `role`'s inbox service; `n_auvs` sets the per-slot
    /// message bound and the range of valid fields on receipt.
    pub fn open(sizing: &Sizing, node: &Node<Srv>, role: Role, n_auvs: u16) -> anyhow::Result<Self> {
        let service = sizing.inbox(node, role.id())?;
        let subscriber = service.subscriber_builder().create().ctx("inbox subscriber")?;
        Ok(Inbound {
            role,
            n_auvs,
            service,
            subscriber,
            per_slot: PerSlot::new(codec::max_per_slot(n_auvs)),
            mailbox: Mailbox::default(),
        })
    }

    /// Takes every queued sample into the mailbox. A sample in another's
    /// name, over the bound, or with a field out of its kind fails the run
    /// naming its sender (docs/PROTOCOL.md §4–§5).
    pub fn drain(&mut self, senders: &mut Senders, recorder: &mut Recorder) -> anyhow::Result<()> {
        let (role, me) = (self.role, self.role.id());
        while let Some(sample) = self.subscriber.receive().ctx("receive inbox")? {
            let payload = sample.payload();
            // Who sent it (the publisher's process), then how much, then what.
            if let Some(first) = payload.first() {
                senders
                    .check(&self.service, sample.header().publisher_id(), first.from)
                    .map_err(|e| anyhow::anyhow!("{role}: {e}"))?;
                if let Some(w) = payload.iter().find(|w| w.from != first.from) {
                    anyhow::bail!(
                        "{role}: protocol violation by {}: one sample holds messages in the name of {} \
                         (field `from`)",
                        Role::of(FedId(first.from)),
                        FedId(w.from)
                    );
                }
            }
            if recorder.on() {
                recorder.round.inbox.push(payload.to_vec());
            }
            self.per_slot.check(payload).map_err(|(slot, max)| {
                anyhow::anyhow!(
                    "{role}: protocol violation by {}: more than {max} messages for episode slot {slot} in one \
                     sample (the protocol's bound for this team, docs/PROTOCOL.md §4)",
                    FedId(payload[0].from)
                )
            })?;
            for w in payload {
                // Validated on receipt: a federate written elsewhere may send anything.
                let m = codec::decode(w, me, self.n_auvs)
                    .map_err(|e| anyhow::anyhow!("{role}: a malformed message from {}: {e}", FedId(w.from)))?;
                self.mailbox.put(m);
            }
        }
        Ok(())
    }
}
