//! This user's iceoryx2 root folder: iceoryx2 0.10's default,
//! `/tmp/iceoryx2/`, is created 0750 by whoever comes first, and a second
//! user then cannot create a node there at all; every process of ours uses
//! [`root_folder`] (`/tmp/iceoryx2-<uid>/`, 0700) instead, and refuses one
//! that another user made or may write.

use std::os::unix::fs::{DirBuilderExt, MetadataExt};
use std::path::PathBuf;

/// This user's iceoryx2 root folder (with its trailing slash, as iceoryx2 wants).
pub fn root_folder() -> PathBuf {
    // SAFETY: geteuid(2) cannot fail and touches no memory.
    let uid = unsafe { libc::geteuid() };
    PathBuf::from(format!("/tmp/iceoryx2-{uid}/"))
}

/// Creates [`root_folder`] (0700) if it is missing; refuses one that is not
/// a real folder of this user that only this user may write.
pub fn ensure_root_folder() -> anyhow::Result<PathBuf> {
    let root = root_folder();
    match std::fs::DirBuilder::new().mode(0o700).create(&root) {
        Ok(()) => {}
        Err(e) if e.kind() == std::io::ErrorKind::AlreadyExists => {}
        Err(e) => anyhow::bail!("cannot create iceoryx2's folder {}: {e}", root.display()),
    }
    let m =
        std::fs::symlink_metadata(&root).map_err(|e| anyhow::anyhow!("iceoryx2's folder {}: {e}", root.display()))?;
    // SAFETY: geteuid(2) cannot fail and touches no memory.
    let me = unsafe { libc::geteuid() };
    if !m.file_type().is_dir() || m.uid() != me || m.mode() & 0o022 != 0 {
        anyhow::bail!(
            "iceoryx2's folder {} belongs to uid {} (mode {:o}{}), not to this user (uid {me}) alone: remove it",
            root.display(),
            m.uid(),
            m.mode() & 0o7777,
            if m.file_type().is_dir() { "" } else { ", not a folder" }
        );
    }
    Ok(root)
}
