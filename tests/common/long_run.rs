//! A long co-sim in the background, for the tests that signal, kill or stop
//! its processes (tests/cosim.rs, tests/robustness.rs, tests/outputs.rs).

use super::{bin_dir, processes_mentioning, summary};
use auvsim_ipc::cleanup::files_with_prefix;
use std::path::PathBuf;
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

/// The launcher is taken by `finish*`; if a test fails first, drop
/// interrupts it (not kill), so the launcher still tears its co-sim down.
pub struct LongRun {
    pub launcher: Option<Child>,
    pub out: PathBuf,
    pub prefix: String,
    _tmp: tempfile::TempDir,
}

impl LongRun {
    /// A million noisy episodes without trace, under a prefix of its own.
    pub fn start(tag: &str, extra: &[&str]) -> LongRun {
        let tmp = tempfile::tempdir().unwrap();
        let prefix = format!("auvsimtest_{tag}_{}_", std::process::id());
        let scenario = tmp.path().join("long.toml");
        std::fs::write(&scenario, "episodes = 1000000\n[run]\ntrace = false\n[current]\nsd_x = 0.1\n").unwrap();
        let out = tmp.path().join("out");
        let mut args =
            vec!["run", scenario.to_str().unwrap(), "--out", out.to_str().unwrap(), "--quiet", "--prefix", &prefix];
        args.extend_from_slice(extra);
        let launcher = Command::new(bin_dir().join("auvsim"))
            .args(&args)
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .spawn()
            .unwrap();
        LongRun { launcher: Some(launcher), out, prefix, _tmp: tmp }
    }

    pub fn launcher_pid(&self) -> u32 {
        self.launcher.as_ref().unwrap().id()
    }

    /// Stats lines AUV 2 has written so far.
    pub fn episodes_written(&self) -> usize {
        std::fs::read_to_string(self.out.join("parts/auv-2.stats.jsonl")).map(|s| s.lines().count()).unwrap_or(0)
    }

    /// Waits until AUV 2 has finished `n` episodes.
    pub fn wait_for_episodes(&self, n: usize) {
        let start = Instant::now();
        while self.episodes_written() < n {
            assert!(start.elapsed() < Duration::from_secs(120), "the co-sim did not start");
            std::thread::sleep(Duration::from_millis(20));
        }
    }

    /// The pid of the process playing `role` (its `--role` argument, or a
    /// binary named `auvsim-<role>`), once a few episodes are done.
    pub fn pid_of(&self, role: &str) -> u32 {
        self.wait_for_episodes(3);
        processes_mentioning(&self.prefix)
            .into_iter()
            .find(|p| {
                let cmd = std::fs::read(format!("/proc/{p}/cmdline")).unwrap_or_default();
                String::from_utf8_lossy(&cmd).split('\0').any(|a| a == role || a.ends_with(&format!("auvsim-{role}")))
            })
            .unwrap_or_else(|| panic!("no process plays {role}"))
    }

    pub fn signal(pid: u32, sig: &str) {
        assert!(Command::new("kill").args([sig, &pid.to_string()]).status().unwrap().success());
    }

    /// Waits (at most `limit`) for the launcher; returns its status and stderr.
    pub fn finish_within(&mut self, limit: Duration) -> (Option<i32>, String) {
        let mut launcher = self.launcher.take().unwrap();
        let start = Instant::now();
        while launcher.try_wait().unwrap().is_none() {
            if start.elapsed() > limit {
                let _ = launcher.kill();
                let _ = launcher.wait();
                panic!("the launcher did not end within {limit:?}");
            }
            std::thread::sleep(Duration::from_millis(20));
        }
        let output = launcher.wait_with_output().unwrap();
        (output.status.code(), String::from_utf8_lossy(&output.stderr).into_owned())
    }

    /// Waits for the launcher; checks nothing of the run is left on the machine.
    pub fn finish(mut self) -> (Option<i32>, String, serde_json::Value) {
        let (code, err) = self.finish_within(Duration::from_secs(60));
        self.assert_nothing_left();
        (code, err, summary(&self.out))
    }

    pub fn assert_nothing_left(&self) {
        assert_eq!(files_with_prefix(&self.prefix), Vec::<PathBuf>::new(), "shared-memory files left");
        assert_eq!(processes_mentioning(&self.prefix), Vec::<u32>::new(), "processes left");
    }
}

impl Drop for LongRun {
    fn drop(&mut self) {
        if let Some(mut l) = self.launcher.take() {
            let _ = Command::new("kill").args(["-INT", &l.id().to_string()]).status();
            let _ = l.wait();
        }
    }
}
