//! File primitives of the launcher, below every command: whole files
//! written atomically ([`write_atomic`], [`AtomicWriter`]: a reader, or a
//! crash, sees the old file or the whole new one, never half), exclusive
//! folder locks ([`lock_folder`]), files that live only as long as a run
//! ([`RemovedOnDrop`]), and the names of the launcher's own files in an out
//! folder.

use std::fs;
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};

/// The file in a run's out folder that names its iceoryx2 prefix, present
/// while the co-sim runs (written before the clock starts, removed after the
/// run's shared memory is).
pub const PREFIX_FILE: &str = "prefix";

/// The name of the lock file of an out folder.
pub const LOCK_FILE: &str = ".auvsim.lock";

/// Locks the out folder `dir` (which exists), with a message naming `what`
/// (`--out`, `recover`) when another run holds it or the folder cannot be written.
pub fn lock_out_dir(dir: &Path, what: &str) -> Result<FolderLock, String> {
    lock_folder(&dir.join(LOCK_FILE)).map_err(|e| match e {
        LockError::Busy(pid) => format!(
            "{what} {}: another auvsim run{} is writing into this folder",
            dir.display(),
            pid.map(|p| format!(" (pid {p})")).unwrap_or_default()
        ),
        LockError::Io(e) => format!("{what} {}: cannot write into the folder: {e}", dir.display()),
    })
}

/// An exclusive lock on a lock file, which holds the holder's pid. Dropping it
/// removes the file (while still holding it) and lets go.
#[derive(Debug)]
pub struct FolderLock {
    path: PathBuf,
    file: fs::File,
}

impl Drop for FolderLock {
    fn drop(&mut self) {
        // Removed before the lock is let go: whoever opened the old file
        // meanwhile sees it is no longer at the path and takes a fresh one.
        let _ = fs::remove_file(&self.path);
        let _ = self.file.unlock();
    }
}

/// Why [`lock_folder`] did not take the lock.
#[derive(Debug)]
pub enum LockError {
    /// Another process holds it (its pid, when it could be read).
    Busy(Option<u32>),
    /// The lock file could not be opened or locked.
    Io(std::io::Error),
}

/// Takes the lock file `path` (creating it), without waiting; writes our pid into it.
pub fn lock_folder(path: &Path) -> Result<FolderLock, LockError> {
    use std::os::unix::fs::MetadataExt;
    loop {
        // Not truncated on open: the holder's pid stays readable.
        let file = fs::OpenOptions::new()
            .read(true)
            .write(true)
            .create(true)
            .truncate(false)
            .open(path)
            .map_err(LockError::Io)?;
        match file.try_lock() {
            Ok(()) => {}
            Err(fs::TryLockError::WouldBlock) => return Err(LockError::Busy(holder_pid(path))),
            Err(fs::TryLockError::Error(e)) => return Err(LockError::Io(e)),
        }
        // The file we locked may have been removed by its last holder as it let go.
        let same = match (file.metadata(), fs::metadata(path)) {
            (Ok(a), Ok(b)) => a.dev() == b.dev() && a.ino() == b.ino(),
            _ => false,
        };
        if !same {
            continue;
        }
        file.set_len(0).map_err(LockError::Io)?;
        (&file).write_all(std::process::id().to_string().as_bytes()).map_err(LockError::Io)?;
        return Ok(FolderLock { path: path.to_path_buf(), file });
    }
}

/// The pid in a held lock file; it is written just after the lock is taken, so wait a little for it.
fn holder_pid(path: &Path) -> Option<u32> {
    for _ in 0..50 {
        if let Some(pid) =
            auvsim_core::input::read_text(path, auvsim_core::input::SMALL).ok().and_then(|s| s.trim().parse().ok())
        {
            return Some(pid);
        }
        std::thread::sleep(std::time::Duration::from_millis(10));
    }
    None
}

/// Writes a whole file atomically: a reader, or a crash, sees the old file
/// or the whole new one, never half of it.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> std::io::Result<()> {
    let mut file = AtomicWriter::create(path)?;
    file.write_all(bytes)?;
    file.commit()
}

/// Writes many whole files atomically, as [`write_atomic`] does each, but
/// in parallel and with one sync per folder instead of one per file: every
/// temporary file is written and synced before any is renamed, so a crash
/// leaves each path with its old content or its whole new one. (A cell
/// file per experiment cell made 2 syncs per cell: most of the time the
/// launcher spent after the simulation.)
pub fn write_atomic_all(files: Vec<(PathBuf, Vec<u8>)>) -> std::io::Result<()> {
    use rayon::prelude::*;
    let written: Vec<(PathBuf, tempfile::NamedTempFile)> = files
        .into_par_iter()
        .map(|(path, bytes)| {
            let mut w = AtomicWriter::create(&path)?;
            w.write_all(&bytes)?;
            let tmp = w.file.into_inner().map_err(|e| e.into_error())?;
            tmp.as_file().sync_all()?;
            Ok((path, tmp))
        })
        .collect::<std::io::Result<_>>()?;
    let mut folders = std::collections::BTreeSet::new();
    for (path, tmp) in written {
        tmp.persist(&path).map_err(|e| e.error)?;
        folders.insert(folder_of(&path).to_path_buf());
    }
    for folder in folders {
        fs::File::open(&folder)?.sync_all()?;
    }
    Ok(())
}

/// A file written in a stream and put in place only by [`AtomicWriter::commit`]:
/// it goes to a unique temporary name in the same folder, is synced to disk,
/// renamed over `path`, and the folder is synced. Dropped without a commit,
/// the temporary file is removed and `path` is untouched.
pub struct AtomicWriter {
    path: PathBuf,
    file: BufWriter<tempfile::NamedTempFile>,
    /// Bytes written since the last look at [`stop_point`].
    unchecked: usize,
}

/// How many bytes an [`AtomicWriter`] writes between two looks at a
/// stopping signal: a long file stops within a few milliseconds.
const STOP_CHECK_BYTES: usize = 1 << 20;

/// Fails with the stopping signal, once `auvsim run` has armed it
/// ([`crate::signals::arm_outputs`]): writing results stops there, and the
/// launcher exits with 128 + the signal (`Stop::of_error` finds it).
pub fn stop_point() -> std::io::Result<()> {
    match crate::signals::pending() {
        Some(stop) => Err(stop.into_error()),
        None => Ok(()),
    }
}

impl AtomicWriter {
    /// Starts writing `path` (a temporary file beside it, for now).
    pub fn create(path: &Path) -> std::io::Result<AtomicWriter> {
        use std::os::unix::fs::PermissionsExt;
        let name = path.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
        // `.summary.json.XXXXXX.tmp`: hidden, and no reader of `*.json` takes it for a result.
        let tmp = tempfile::Builder::new()
            .prefix(&format!(".{name}."))
            .suffix(".tmp")
            // As std::fs::write: what the umask allows (tempfile's default is 0600).
            .permissions(fs::Permissions::from_mode(0o666))
            .tempfile_in(folder_of(path))?;
        Ok(AtomicWriter { path: path.to_path_buf(), file: BufWriter::new(tmp), unchecked: 0 })
    }

    /// Counts `n` bytes written, and looks at [`stop_point`] every [`STOP_CHECK_BYTES`].
    fn count(&mut self, n: usize) -> std::io::Result<()> {
        self.unchecked += n;
        if self.unchecked >= STOP_CHECK_BYTES {
            self.unchecked = 0;
            stop_point()?;
        }
        Ok(())
    }

    /// Puts the file in place, unless a stopping signal came (then it is
    /// left out, and the temporary file removed).
    pub fn commit(self) -> std::io::Result<()> {
        stop_point()?;
        let tmp = self.file.into_inner().map_err(|e| e.into_error())?;
        tmp.as_file().sync_all()?;
        tmp.persist(&self.path).map_err(|e| e.error)?;
        fs::File::open(folder_of(&self.path))?.sync_all()
    }
}

impl Write for AtomicWriter {
    fn write(&mut self, buf: &[u8]) -> std::io::Result<usize> {
        let n = self.file.write(buf)?;
        self.count(n)?;
        Ok(n)
    }
    fn write_all(&mut self, buf: &[u8]) -> std::io::Result<()> {
        self.file.write_all(buf)?;
        self.count(buf.len())
    }
    fn flush(&mut self) -> std::io::Result<()> {
        self.file.flush()
    }
}

fn folder_of(path: &Path) -> &Path {
    match path.parent() {
        Some(p) if !p.as_os_str().is_empty() => p,
        _ => Path::new("."),
    }
}

/// A file that says something only while the run lives (its prefix, the
/// live view's URL): written atomically, removed when dropped.
pub struct RemovedOnDrop(PathBuf);

impl RemovedOnDrop {
    /// Writes `text` to `path` atomically; the file goes when this is dropped.
    pub fn write(path: &Path, text: &str) -> std::io::Result<RemovedOnDrop> {
        write_atomic(path, text.as_bytes())?;
        Ok(RemovedOnDrop(path.to_path_buf()))
    }
}

impl Drop for RemovedOnDrop {
    fn drop(&mut self) {
        let _ = std::fs::remove_file(&self.0);
    }
}

/// Takes the lock of an iceoryx2 prefix given with `--prefix`, held for the
/// command's duration (a per-run prefix needs none), and refuses a prefix
/// another co-sim holds or has left files under.
pub fn lock_prefix(prefix: &str) -> Result<FolderLock, crate::failure::Failure> {
    let in_use =
        || crate::failure::bad_input(format!("iceoryx2 prefix `{prefix}` is in use by another co-sim; choose another"));
    // In the temporary folder, not /dev/shm: a lock file is not iceoryx2's.
    let path = std::env::temp_dir().join(format!("auvsim-prefix-{}.lock", prefix.replace('/', "_")));
    let lock = lock_folder(&path).map_err(|e| match e {
        LockError::Busy(_) => in_use(),
        LockError::Io(e) => crate::failure::failed(format!("cannot lock {}: {e}", path.display())),
    })?;
    if !auvsim_ipc::cleanup::files_with_prefix(prefix).is_empty() {
        return Err(in_use());
    }
    Ok(lock)
}
