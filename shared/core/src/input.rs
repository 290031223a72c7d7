//! Reading an input file with a size cap: the one reader of every file a
//! user, a scenario or a run folder hands us (scenarios, plans, experiments,
//! learned tables, campaign, part and cell files, tracks).
//!
//! An unbounded read of `/dev/zero` or a huge file grows until the kernel's
//! OOM killer fires; a capped read stops one byte past the cap and refuses
//! the file naming the cap ("larger than the 16 MiB a scenario may be").

use std::io::Read;
use std::path::Path;

const MIB: u64 = 1024 * 1024;

/// A size limit for one kind of input file, and what to call that kind.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Cap {
    /// The largest size allowed, bytes.
    pub bytes: u64,
    /// "a scenario", "a plan file": completes "larger than the … may be".
    pub what: &'static str,
}

/// Scenario TOML files (`run`, `check`, `explore`, a run folder's scenario.toml).
pub const SCENARIO: Cap = Cap { bytes: 16 * MIB, what: "a scenario" };
/// Team plan files (`[plan] file`).
pub const PLAN: Cap = Cap { bytes: 16 * MIB, what: "a plan file" };
/// Experiment TOML files and an experiment folder's request.
pub const EXPERIMENT: Cap = Cap { bytes: 16 * MIB, what: "an experiment file" };
/// Learned cost tables (`[replan] table`, `learned.json`).
pub const LEARNED: Cap = Cap { bytes: 256 * MIB, what: "a learned table" };
/// A run's campaign.json (every cell's scenario).
pub const CAMPAIGN: Cap = Cap { bytes: 256 * MIB, what: "a campaign file" };
/// An experiment's cell result files.
pub const CELL: Cap = Cap { bytes: 256 * MIB, what: "a cell file" };
/// Small bookkeeping files of a run folder (clock.json, traffic, errors, prefix, pid).
pub const SMALL: Cap = Cap { bytes: 16 * MIB, what: "a run's bookkeeping file" };
/// Part files (stats, trace and track lines of one process) and durable logs.
pub const PART: Cap = Cap { bytes: 4096 * MIB, what: "a part file" };
/// A run's tracks.csv (`show`).
pub const TRACKS: Cap = Cap { bytes: 4096 * MIB, what: "a tracks.csv" };

impl Cap {
    /// "larger than the 16 MiB a scenario may be".
    pub fn refusal(&self) -> String {
        format!("larger than the {} {} may be", size(self.bytes), self.what)
    }
}

/// "16 MiB", "4 GiB", or bytes below 1 MiB.
fn size(bytes: u64) -> String {
    if bytes >= 1024 * MIB && bytes.is_multiple_of(1024 * MIB) {
        format!("{} GiB", bytes / (1024 * MIB))
    } else if bytes >= MIB && bytes.is_multiple_of(MIB) {
        format!("{} MiB", bytes / MIB)
    } else {
        format!("{bytes} bytes")
    }
}

/// The whole file, or an error: the I/O error, or [`Cap::refusal`] (kind
/// `InvalidData`) once more than `cap.bytes` bytes were read. Reads at most
/// one byte past the cap, whatever the file is (a device, a pipe, a huge file).
pub fn read(path: &Path, cap: Cap) -> std::io::Result<Vec<u8>> {
    let file = std::fs::File::open(path)?;
    let len = file.metadata().map(|m| if m.is_file() { m.len() } else { 0 }).unwrap_or(0);
    if len > cap.bytes {
        // A regular file says its size: refused before a byte is read.
        return Err(std::io::Error::new(std::io::ErrorKind::InvalidData, cap.refusal()));
    }
    let hint = len;
    let mut out = Vec::with_capacity(hint as usize);
    file.take(cap.bytes.saturating_add(1)).read_to_end(&mut out)?;
    if out.len() as u64 > cap.bytes {
        return Err(std::io::Error::new(std::io::ErrorKind::InvalidData, cap.refusal()));
    }
    Ok(out)
}

/// [`read`], with `None` for a file that does not exist.
pub fn read_if_exists(path: &Path, cap: Cap) -> std::io::Result<Option<Vec<u8>>> {
    match read(path, cap) {
        Ok(b) => Ok(Some(b)),
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => Ok(None),
        Err(e) => Err(e),
    }
}

/// [`read`] as UTF-8 text.
pub fn read_text(path: &Path, cap: Cap) -> std::io::Result<String> {
    String::from_utf8(read(path, cap)?)
        .map_err(|_| std::io::Error::new(std::io::ErrorKind::InvalidData, "stream did not contain valid UTF-8"))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_device_that_never_ends_is_refused_at_the_cap() {
        let cap = Cap { bytes: 1000, what: "a scenario" };
        let e = read(Path::new("/dev/zero"), cap).unwrap_err();
        assert_eq!(e.kind(), std::io::ErrorKind::InvalidData);
        assert_eq!(e.to_string(), "larger than the 1000 bytes a scenario may be");
        assert_eq!(SCENARIO.refusal(), "larger than the 16 MiB a scenario may be");
        assert_eq!(PART.refusal(), "larger than the 4 GiB a part file may be");
        assert_eq!(EXPERIMENT.refusal(), "larger than the 16 MiB an experiment file may be");
    }

    #[test]
    fn a_file_at_the_cap_is_read_whole_and_one_byte_more_is_refused() {
        let dir = std::env::temp_dir().join(format!("auvsim-input-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let f = dir.join("x");
        std::fs::write(&f, vec![b'a'; 100]).unwrap();
        let cap = Cap { bytes: 100, what: "a plan file" };
        assert_eq!(read_text(&f, cap).unwrap().len(), 100);
        std::fs::write(&f, vec![b'a'; 101]).unwrap();
        assert!(read(&f, cap).is_err());
        std::fs::write(&f, [0xff, 0xfe]).unwrap();
        assert!(read_text(&f, cap).is_err());
        let _ = std::fs::remove_dir_all(&dir);
    }
}
