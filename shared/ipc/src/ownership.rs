//! A run's iceoryx2 files belong to the user who runs it, and to nobody else.
//!
//! Two things iceoryx2 0.10 does by default are fixed:
//! - Its root folder is `/tmp/iceoryx2/`, created 0750 by whoever comes
//!   first; a second user then cannot create a node there at all. Every
//!   process of ours uses a folder of its own user instead
//!   (`root_folder.rs`).
//! - It creates the node-counter segment of a prefix
//!   (`<prefix>node.0_10_0.global_mgmt` in /dev/shm) with
//!   `enable_global_access(true)`: 0666. [`claim`] has the launcher create
//!   it (with a node of its own, at once dropped) before any other process
//!   of the run starts, and take write access away from group and others.

use crate::Ctx;
use std::ffi::CString;
use std::os::unix::ffi::OsStrExt;
use std::os::unix::fs::MetadataExt;
use std::path::Path;

/// Makes the run's node-counter segment exist and belong to this user
/// alone. The launcher calls it before it starts any process of the run,
/// so no other process has the segment open with write access yet; iceoryx2
/// makes it 0666 only at the end of creating it, which leaves the few
/// microseconds between that and this call (docs/FAULTS.md).
pub fn claim(prefix: &str) -> anyhow::Result<()> {
    let cfg = crate::services::config(prefix)?;
    drop(crate::services::node(&cfg, "launcher")?);
    // SAFETY: as above.
    let me = unsafe { libc::geteuid() };
    let mut found = false;
    for f in crate::cleanup::files_with_prefix(prefix) {
        let m = std::fs::symlink_metadata(&f).ctx("a file of the run")?;
        if m.uid() != me {
            anyhow::bail!(
                "{} belongs to uid {}, not to this user (uid {me}): another user made a file with this run's prefix",
                f.display(),
                m.uid()
            );
        }
        if f.to_string_lossy().ends_with(".global_mgmt") {
            found = true;
        }
        if m.file_type().is_file() && m.mode() & 0o022 != 0 {
            restrict(&f, m.mode() & 0o7777 & !0o077)?;
        }
    }
    anyhow::ensure!(found, "iceoryx2 made no node-counter segment for prefix {prefix}");
    Ok(())
}

/// chmod through an fd opened without following links, so a link swapped
/// in for the file cannot redirect the change.
fn restrict(path: &Path, mode: u32) -> anyhow::Result<()> {
    let c = CString::new(path.as_os_str().as_bytes()).ctx("path")?;
    // SAFETY: a valid C string; the fd is closed below.
    let fd = unsafe { libc::open(c.as_ptr(), libc::O_RDONLY | libc::O_NOFOLLOW | libc::O_CLOEXEC | libc::O_NONBLOCK) };
    if fd < 0 {
        anyhow::bail!("cannot open {} to restrict it: {}", path.display(), std::io::Error::last_os_error());
    }
    // SAFETY: fd is ours and open.
    let r = unsafe { libc::fchmod(fd, mode as libc::mode_t) };
    let err = std::io::Error::last_os_error();
    // SAFETY: closing the fd we opened.
    unsafe { libc::close(fd) };
    if r != 0 {
        anyhow::bail!("cannot restrict {} to its owner: {err}", path.display());
    }
    Ok(())
}
