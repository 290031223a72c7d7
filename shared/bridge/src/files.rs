//! The files that cross the link: campaign.json out, the federate's part
//! files back. Names are checked on receipt so the peer cannot write
//! outside the run folder or as another role.

use std::path::{Path, PathBuf};

/// The one run-folder file a federate reads at the start (docs/PROTOCOL.md §1).
pub const CAMPAIGN: &str = "campaign.json";

/// `name` if it is a plain file name of this role's part files
/// (`<stem>.…`, no folder, no `..`), else why not.
pub fn part_name<'a>(name: &'a str, stem: &str) -> Result<&'a str, String> {
    let ok = name.starts_with(&format!("{stem}."))
        && !name.contains('/')
        && !name.contains('\\')
        && !name.contains("..")
        && !name.contains('\0')
        && name.len() <= 255;
    if ok {
        Ok(name)
    } else {
        Err(format!("the far side sent a part file named {name:?}, not one of {stem}'s"))
    }
}

/// Every regular file in `dir`, sorted by name, with its bytes.
pub fn read_parts(dir: &Path) -> std::io::Result<Vec<(String, Vec<u8>)>> {
    let mut out = Vec::new();
    for e in std::fs::read_dir(dir)? {
        let e = e?;
        if !e.file_type()?.is_file() {
            continue;
        }
        let name = e.file_name().to_string_lossy().into_owned();
        if name.ends_with(".tmp") {
            continue;
        }
        let len = e.metadata()?.len();
        if len > super::frame::MAX_FILE as u64 {
            return Err(std::io::Error::other(format!("{name}: {len} bytes, more than the link carries")));
        }
        out.push((name, std::fs::read(e.path())?));
    }
    out.sort();
    Ok(out)
}

/// Writes `bytes` to `dir/name` whole or not at all (a temporary and a rename).
pub fn write_atomic(dir: &Path, name: &str, bytes: &[u8]) -> std::io::Result<PathBuf> {
    let path = dir.join(name);
    let tmp = dir.join(format!(".{name}.bridge.tmp"));
    std::fs::write(&tmp, bytes)?;
    std::fs::rename(&tmp, &path)?;
    Ok(path)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn only_the_roles_own_plain_names_pass() {
        assert!(part_name("auv-2.trace.jsonl", "auv-2").is_ok());
        assert!(part_name("auv-2.error", "auv-2").is_ok());
        assert!(part_name("auv-1.trace.jsonl", "auv-2").is_err());
        assert!(part_name("auv-2./../x", "auv-2").is_err());
        assert!(part_name("auv-2..x", "auv-2").is_err());
        assert!(part_name("../auv-2.x", "auv-2").is_err());
        assert!(part_name("auv-2", "auv-2").is_err());
    }

    #[test]
    fn parts_are_read_sorted_without_temporaries() {
        let d = tempfile::tempdir().unwrap();
        write_atomic(d.path(), "b.x", b"2").unwrap();
        write_atomic(d.path(), "a.x", b"1").unwrap();
        std::fs::write(d.path().join("c.tmp"), b"3").unwrap();
        let got = read_parts(d.path()).unwrap();
        assert_eq!(got, vec![("a.x".to_string(), b"1".to_vec()), ("b.x".to_string(), b"2".to_vec())]);
    }
}
