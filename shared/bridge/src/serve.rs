//! `auvsim-bridge serve`: the far host's supervisor. Each session runs in
//! a child process of its own (`auvsim-bridge session`, its own process
//! group, prefix and folder); whatever ends it (the run's end, the
//! federate's death, the link's loss, a kill), the supervisor then kills
//! what is left of the group, reaps it (it is the subreaper of its
//! descendants) and removes the session's iceoryx2 files and folder.

use std::path::{Path, PathBuf};
use std::process::Command;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::{Duration, Instant};

/// The `serve` subcommand's arguments.
#[derive(Clone, Debug)]
pub struct ServeArgs {
    /// The endpoint to listen on, `tcp/ADDR:PORT`.
    pub listen: String,
    /// The federate's command (default: `auvsim-federate` beside this binary).
    pub command: Option<String>,
    /// Where sessions' folders go (default: a fresh folder in the temp dir).
    pub work: Option<PathBuf>,
    /// End after one session, with its exit status.
    pub once: bool,
}

/// Serves sessions one after another until a signal (SIGTERM, SIGINT,
/// SIGHUP) or, with `once`, the first session's end; cleans up after each.
pub fn run(a: &ServeArgs) -> Result<(), super::Failure> {
    use super::Failure::{Input, Run};
    super::link::check_endpoint(&a.listen).map_err(Input)?;
    let exe = std::env::current_exe().map_err(|e| Run(format!("cannot find this binary: {e}")))?;
    let command = match &a.command {
        Some(c) if c.trim().is_empty() => return Err(Input("--command: an empty command".into())),
        Some(c) => c.clone(),
        None => {
            let f = exe.with_file_name("auvsim-federate");
            if !f.exists() {
                return Err(Input(format!("no {} (build it, or give --command)", f.display())));
            }
            shell_quote(&f.to_string_lossy())
        }
    };
    let pid = std::process::id();
    let work = a.work.clone().unwrap_or_else(|| std::env::temp_dir().join(format!("auvsim-bridge-{pid}")));
    std::fs::create_dir_all(&work).map_err(|e| Input(format!("--work {}: {e}", work.display())))?;
    // Orphans of a killed session come to this process, which reaps them.
    // SAFETY: prctl(2) with PR_SET_CHILD_SUBREAPER touches no memory.
    unsafe { libc::prctl(libc::PR_SET_CHILD_SUBREAPER, 1, 0, 0, 0) };
    let term = Arc::new(AtomicBool::new(false));
    for sig in [signal_hook::consts::SIGTERM, signal_hook::consts::SIGINT, signal_hook::consts::SIGHUP] {
        signal_hook::flag::register(sig, term.clone()).map_err(|e| Run(format!("signal handler: {e}")))?;
    }
    eprintln!("auvsim-bridge: serving {command} on {}", a.listen);
    let out = sessions(a, &exe, &command, &work, &term);
    if a.work.is_none() {
        // The folder this process made (its sessions' folders are gone).
        let _ = std::fs::remove_dir(&work);
    }
    out
}

fn sessions(a: &ServeArgs, exe: &Path, command: &str, work: &Path, term: &AtomicBool) -> Result<(), super::Failure> {
    use super::Failure::Run;
    let pid = std::process::id();
    for n in 1u64.. {
        let prefix = format!("auvsim_bridge_{pid}_{n}_");
        let dir = work.join(format!("session-{n}"));
        let mut child = Command::new(exe)
            .arg("session")
            .arg("--listen")
            .arg(&a.listen)
            .arg("--command")
            .arg(command)
            .arg("--work")
            .arg(&dir)
            .arg("--prefix")
            .arg(&prefix)
            .stdin(std::process::Stdio::null())
            .process_group(0)
            .spawn()
            .map_err(|e| Run(format!("cannot start a session: {e}")))?;
        let status = loop {
            match child.try_wait() {
                Ok(Some(s)) => break Some(s),
                Ok(None) if term.load(Ordering::SeqCst) => break None,
                Ok(None) => std::thread::sleep(Duration::from_millis(50)),
                Err(e) => return Err(Run(format!("session {n}: {e}"))),
            }
        };
        let left = clean_up(child.id() as i32, &prefix, &dir);
        if left > 0 {
            eprintln!("auvsim-bridge: session {n}: {left} processes would not die");
        }
        let code = status.and_then(|s| s.code()).unwrap_or(1);
        eprintln!("auvsim-bridge: session {n} ended ({code})");
        if status.is_none() {
            return Err(Run("stopped by a signal".into()));
        }
        if a.once {
            return if code == 0 { Ok(()) } else { Err(Run(format!("the session failed ({code})"))) };
        }
    }
    Ok(())
}

/// Kills the session's process group, reaps every child this process has
/// (the session and its orphans), removes the session's files; returns how
/// many processes of the group are still alive after 5 s.
fn clean_up(group: i32, prefix: &str, dir: &Path) -> usize {
    let deadline = Instant::now() + Duration::from_secs(5);
    loop {
        // SAFETY: kill(2) and waitpid(2) on our own children and group.
        unsafe { libc::kill(-group, libc::SIGKILL) };
        let mut status = 0;
        while unsafe { libc::waitpid(-1, &mut status, libc::WNOHANG) } > 0 {}
        let alive = unsafe { libc::kill(-group, 0) } == 0;
        if !alive || Instant::now() > deadline {
            auvsim_ipc::cleanup::remove_prefix_files(prefix);
            let _ = std::fs::remove_dir_all(dir);
            return usize::from(alive);
        }
        std::thread::sleep(Duration::from_millis(10));
    }
}

fn shell_quote(s: &str) -> String {
    format!("'{}'", s.replace('\'', "'\\''"))
}

use std::os::unix::process::CommandExt;
