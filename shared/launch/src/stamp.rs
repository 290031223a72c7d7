//! What every JSON output says about itself: the schema version of the
//! project's output files, the auvsim version that wrote it, and the host it
//! ran on, so a number read later can be traced to its machine.

use serde::Serialize;

/// Bumped whenever a JSON output's fields change meaning or go away.
pub const SCHEMA_VERSION: u32 = 1;

/// The machine an output was made on.
#[derive(Clone, Debug, Serialize)]
pub struct Host {
    /// `std::env::consts::OS` (e.g. `linux`).
    pub os: &'static str,
    /// `std::env::consts::ARCH` (e.g. `x86_64`).
    pub arch: &'static str,
    /// The kernel release, from /proc (Linux only).
    pub kernel: Option<String>,
    /// The CPU's model name, from /proc/cpuinfo.
    pub cpu_model: Option<String>,
    /// Cores available to this process.
    pub cpus: usize,
    /// Total memory, GiB to one decimal, from /proc/meminfo.
    pub memory_gib: Option<f64>,
}

/// The fields every JSON output starts with.
#[derive(Clone, Debug, Serialize)]
pub struct Stamp {
    /// [`SCHEMA_VERSION`].
    pub schema_version: u32,
    /// The auvsim version that wrote the file.
    pub auvsim_version: &'static str,
    /// The machine it ran on.
    pub host: Host,
}

/// The host's facts, from the standard library and /proc (Linux).
pub fn host() -> Host {
    let read = |p: &str| std::fs::read_to_string(p).ok();
    let cpu_model = read("/proc/cpuinfo").and_then(|t| {
        t.lines().find(|l| l.starts_with("model name")).and_then(|l| l.split_once(':')).map(|(_, v)| v.trim().into())
    });
    let memory_gib = read("/proc/meminfo").and_then(|t| {
        let kb: f64 = t.lines().find(|l| l.starts_with("MemTotal:"))?.split_whitespace().nth(1)?.parse().ok()?;
        Some((kb / 1024.0 / 1024.0 * 10.0).round() / 10.0)
    });
    Host {
        os: std::env::consts::OS,
        arch: std::env::consts::ARCH,
        kernel: read("/proc/sys/kernel/osrelease").map(|s| s.trim().to_string()),
        cpu_model,
        cpus: std::thread::available_parallelism().map(|n| n.get()).unwrap_or(1),
        memory_gib,
    }
}

/// The stamp of this build on this host, now.
pub fn stamp() -> Stamp {
    Stamp { schema_version: SCHEMA_VERSION, auvsim_version: env!("CARGO_PKG_VERSION"), host: host() }
}

#[derive(Serialize)]
struct Stamped<'a, T: Serialize> {
    #[serde(flatten)]
    stamp: Stamp,
    #[serde(flatten)]
    body: &'a T,
}

#[derive(Serialize)]
struct StampedRows<'a, T: Serialize> {
    #[serde(flatten)]
    stamp: Stamp,
    rows: &'a [T],
}

/// `body` (a struct or map) as pretty JSON, its stamp first.
pub fn json<T: Serialize>(body: &T) -> Vec<u8> {
    serde_json::to_vec_pretty(&Stamped { stamp: stamp(), body }).expect("plain data")
}

/// A table of rows as pretty JSON: `{ stamp…, "rows": [...] }`.
pub fn json_rows<T: Serialize>(rows: &[T]) -> Vec<u8> {
    serde_json::to_vec_pretty(&StampedRows { stamp: stamp(), rows }).expect("plain data")
}

#[cfg(test)]
mod tests {
    #[test]
    fn the_stamp_comes_first_and_the_body_follows_in_its_own_order() {
        #[derive(serde::Serialize)]
        struct B {
            zeta: u32,
            alpha: u32,
        }
        let text = String::from_utf8(super::json(&B { zeta: 1, alpha: 2 })).unwrap();
        let at = |k: &str| text.find(k).unwrap();
        assert!(at("schema_version") < at("auvsim_version") && at("host") < at("zeta") && at("zeta") < at("alpha"));
        let v: serde_json::Value = serde_json::from_str(&text).unwrap();
        assert_eq!(v["schema_version"], 1);
        assert!(v["host"]["cpus"].as_u64().unwrap() >= 1);
    }
}
