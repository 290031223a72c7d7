//! Removing every shared-memory and socket file of a run, once none of its
//! processes lives. iceoryx2 keeps one node-id counter segment after a clean
//! exit and everything after a SIGKILL; with a prefix per run, deleting what
//! carries the prefix is complete and touches no other run.

use std::fs;
use std::path::{Path, PathBuf};

/// Where iceoryx2 0.10 puts its files on Linux: shared memory, this
/// user's root folder ([`crate::root_folder::root_folder`]) and iceoryx2's
/// default one (older runs).
fn roots() -> [PathBuf; 3] {
    [PathBuf::from("/dev/shm"), crate::root_folder::root_folder(), PathBuf::from("/tmp/iceoryx2")]
}

/// Every file of the run with this prefix.
pub fn files_with_prefix(prefix: &str) -> Vec<PathBuf> {
    let mut out = Vec::new();
    for root in roots() {
        walk(&root, prefix, &mut out);
    }
    out.sort();
    out
}

fn walk(dir: &Path, prefix: &str, out: &mut Vec<PathBuf>) {
    let Ok(entries) = fs::read_dir(dir) else {
        return;
    };
    for e in entries.flatten() {
        let path = e.path();
        let is_dir = e.file_type().map(|t| t.is_dir()).unwrap_or(false);
        if is_dir {
            walk(&path, prefix, out);
        } else if e.file_name().to_string_lossy().starts_with(prefix) {
            out.push(path);
        }
    }
}

/// Deletes the run's files and the node folders they leave empty; returns how
/// many files were removed. Only call once no process of the run is alive.
pub fn remove_prefix_files(prefix: &str) -> usize {
    let files = files_with_prefix(prefix);
    let mut removed = 0;
    for f in &files {
        if fs::remove_file(f).is_ok() {
            removed += 1;
        }
    }
    let node_dirs: Vec<PathBuf> = roots()[1..].iter().map(|r| r.join("nodes")).collect();
    for f in &files {
        // Node folders (`<root>/nodes/<id>/`) carry no prefix in their name.
        if let Some(parent) = f.parent() {
            if node_dirs.iter().any(|n| parent.starts_with(n) && parent != n) {
                let _ = fs::remove_dir(parent);
            }
        }
    }
    removed
}
