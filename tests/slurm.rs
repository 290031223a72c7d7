//! `auvsim slurm` on a real one-node Slurm cluster (Debian's slurm-wlm and
//! munge) started in a temp folder: an experiment submitted as a job array
//! of 4 shards, one shard cancelled with scancel while held and one made
//! to fail, the merge dropped by Slurm, `resubmit` running only those two, and the merged
//! result the same bytes as the experiment run on one machine.
//!
//! The cluster has its own ports (free ones, chosen now), cluster name,
//! state, spool, log and pid files, and its own munged (own key, own
//! socket), so two copies of the suite can run at once; a drop guard
//! cancels its jobs and stops its daemons, also when the test fails.
//!
//! It needs root and slurm-wlm + munge installed; without them it is
//! skipped with a message, unless `AUVSIM_REQUIRE_SLURM=1` (set by
//! `.ci/run`, which installs them).

mod common;
use common::*;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Output, Stdio};
use std::time::{Duration, Instant};

const FIG7: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/configs/experiments/fig7-wifi-range.toml");
const DAEMONS: [&str; 5] = ["munged", "mungekey", "slurmctld", "slurmd", "sbatch"];

/// Why the cluster cannot be started here, if it cannot.
fn missing_requirement() -> Option<String> {
    let root = Command::new("id").arg("-u").output().is_ok_and(|o| String::from_utf8_lossy(&o.stdout).trim() == "0");
    if !root {
        return Some("the one-node cluster needs root (slurmd runs jobs as their user)".into());
    }
    let missing: Vec<&str> = DAEMONS.iter().copied().filter(|d| find(d).is_none()).collect();
    (!missing.is_empty()).then(|| format!("not installed: {} (apt-get install -y slurm-wlm munge)", missing.join(", ")))
}

fn find(tool: &str) -> Option<PathBuf> {
    let path = std::env::var_os("PATH").unwrap_or_default();
    std::env::split_paths(&path)
        .chain(["/usr/sbin", "/usr/bin", "/sbin"].map(PathBuf::from))
        .map(|d| d.join(tool))
        .find(|p| p.is_file())
}

/// `Some(reason)` after saying the test is skipped; with
/// `AUVSIM_REQUIRE_SLURM=1` a missing requirement fails the test instead.
fn skip(test: &str) -> bool {
    let Some(why) = missing_requirement() else { return false };
    if std::env::var("AUVSIM_REQUIRE_SLURM").is_ok_and(|v| v == "1") {
        panic!("Slurm is required (AUVSIM_REQUIRE_SLURM=1) but cannot run: {why}");
    }
    eprintln!("SKIPPED {test}: {why}");
    true
}

/// A port nobody listens on now (the kernel's choice).
fn free_port() -> u16 {
    std::net::TcpListener::bind("0.0.0.0:0").unwrap().local_addr().unwrap().port()
}

/// The one-node cluster; dropping it cancels its jobs and stops its daemons.
struct Cluster {
    dir: tempfile::TempDir,
    conf: PathBuf,
    daemons: Vec<(&'static str, Child)>,
}

impl Cluster {
    /// Starts the cluster; a daemon that exits while starting (e.g. a port
    /// taken between choosing it and binding it) means a fresh try with
    /// fresh ports, 3 at most.
    fn start() -> Cluster {
        let mut why = Vec::new();
        for _ in 0..3 {
            match Cluster::try_start() {
                Ok(c) => return c,
                Err(e) => why.push(e),
            }
        }
        panic!("the cluster did not start in 3 tries:\n{}", why.join("\n"));
    }

    fn try_start() -> Result<Cluster, String> {
        let dir = tempfile::Builder::new().prefix("auvsim-slurm-").tempdir().unwrap();
        let root = dir.path().to_path_buf();
        let d = |n: &str| root.join(n);
        for sub in ["munge", "state", "spool", "log"] {
            std::fs::create_dir(d(sub)).unwrap();
        }
        // munged wants its folders closed to others (it warns about the socket's; fine).
        use std::os::unix::fs::PermissionsExt;
        std::fs::set_permissions(d("munge"), std::fs::Permissions::from_mode(0o700)).unwrap();
        let key = d("munge/munge.key");
        let ok = Command::new(find("mungekey").unwrap())
            .arg("--create")
            .arg(format!("--keyfile={}", key.display()))
            .status();
        assert!(ok.is_ok_and(|s| s.success()), "mungekey --create failed");
        let socket = d("munge/socket");
        let mut cluster = Cluster { conf: d("slurm.conf"), daemons: Vec::new(), dir };
        let munged = Command::new(find("munged").unwrap())
            .args(["--foreground", "--force"])
            .arg(format!("--socket={}", socket.display()))
            .arg(format!("--key-file={}", key.display()))
            .arg(format!("--pid-file={}", d("munge/munged.pid").display()))
            .arg(format!("--log-file={}", d("log/munged.log").display()))
            .arg(format!("--seed-file={}", d("munge/seed").display()))
            .stdout(Stdio::null())
            .stderr(std::fs::File::create(d("log/munged.out")).unwrap())
            .spawn()
            .expect("start munged");
        cluster.daemons.push(("munged", munged));
        cluster.until("munged's socket", || socket.exists());

        // The node as slurmd sees it (name, CPUs, memory), as the only node.
        let node = Command::new(find("slurmd").unwrap()).arg("-C").output().unwrap();
        let node = String::from_utf8_lossy(&node.stdout).lines().next().unwrap_or_default().to_string();
        let host =
            node.split_whitespace().next().and_then(|w| w.strip_prefix("NodeName=")).expect("slurmd -C").to_string();
        let (ctld_port, d_port) = (free_port(), free_port());
        let conf = format!(
            "ClusterName=auvsim{pid}\n\
             SlurmctldHost={host}\n\
             SlurmctldPort={ctld_port}\n\
             SlurmdPort={d_port}\n\
             AuthType=auth/munge\n\
             AuthInfo=socket={socket}\n\
             CredType=cred/munge\n\
             SlurmUser=root\n\
             SlurmdUser=root\n\
             StateSaveLocation={state}\n\
             SlurmdSpoolDir={spool}\n\
             SlurmctldPidFile={dir}/slurmctld.pid\n\
             SlurmdPidFile={dir}/slurmd.pid\n\
             SlurmctldLogFile={dir}/log/slurmctld.log\n\
             SlurmdLogFile={dir}/log/slurmd.log\n\
             ProctrackType=proctrack/linuxproc\n\
             TaskPlugin=task/none\n\
             SchedulerType=sched/builtin\n\
             SelectType=select/cons_tres\n\
             SelectTypeParameters=CR_Core\n\
             ReturnToService=2\n\
             MpiDefault=none\n\
             JobAcctGatherType=jobacct_gather/none\n\
             AccountingStorageType=accounting_storage/none\n\
             JobCompType=jobcomp/none\n\
             MinJobAge=600\n\
             {node} State=UNKNOWN\n\
             PartitionName=auvsim Nodes={host} Default=YES MaxTime=INFINITE State=UP\n",
            pid = std::process::id(),
            socket = socket.display(),
            state = d("state").display(),
            spool = d("spool").display(),
            dir = root.display(),
        );
        std::fs::write(&cluster.conf, conf).unwrap();
        for (name, args) in [("slurmctld", vec!["-D", "-i"]), ("slurmd", vec!["-D", "-N", host.as_str()])] {
            let child = Command::new(find(name).unwrap())
                .args(&args)
                .env("SLURM_CONF", &cluster.conf)
                .stdout(Stdio::null())
                .stderr(std::fs::File::create(d(&format!("log/{name}.out"))).unwrap())
                .spawn()
                .unwrap_or_else(|e| panic!("start {name}: {e}"));
            cluster.daemons.push((name, child));
        }
        cluster.wait_idle()?;
        Ok(cluster)
    }

    /// Waits for `sinfo` to call the node idle; `Err` if a daemon exited first.
    fn wait_idle(&mut self) -> Result<(), String> {
        let start = Instant::now();
        loop {
            if self
                .tool("sinfo", &["-h", "-o", "%T"])
                .is_some_and(|o| String::from_utf8_lossy(&o.stdout).contains("idle"))
            {
                return Ok(());
            }
            let exited = self.daemons.iter_mut().find_map(|(name, c)| c.try_wait().ok().flatten().map(|s| (*name, s)));
            if let Some((name, status)) = exited {
                return Err(format!("{name} exited while starting ({status}); logs:\n{}", self.logs()));
            }
            if start.elapsed() > Duration::from_secs(60) {
                panic!("the cluster: the node is not idle after 60 s; logs:\n{}", self.logs());
            }
            std::thread::sleep(Duration::from_millis(100));
        }
    }

    /// Waits up to 60 s for `ready`, failing with the daemons' logs.
    fn until(&self, what: &str, ready: impl Fn() -> bool) {
        let start = Instant::now();
        while !ready() {
            if start.elapsed() > Duration::from_secs(60) {
                panic!("the cluster: no {what} after 60 s; logs:\n{}", self.logs());
            }
            std::thread::sleep(Duration::from_millis(100));
        }
    }

    fn logs(&self) -> String {
        let mut out = String::new();
        for e in std::fs::read_dir(self.dir.path().join("log")).into_iter().flatten().flatten() {
            let text = std::fs::read_to_string(e.path()).unwrap_or_default();
            let tail: Vec<&str> = text.lines().rev().take(15).collect();
            out.push_str(&format!("--- {}\n", e.path().display()));
            tail.iter().rev().for_each(|l| out.push_str(&format!("{l}\n")));
        }
        out
    }

    /// A Slurm client tool against this cluster.
    fn tool(&self, name: &str, args: &[&str]) -> Option<Output> {
        Command::new(name).args(args).env("SLURM_CONF", &self.conf).output().ok().filter(|o| o.status.success())
    }

    fn must(&self, name: &str, args: &[&str]) {
        let o = Command::new(name).args(args).env("SLURM_CONF", &self.conf).output().unwrap();
        assert!(o.status.success(), "{name} {args:?}: {}", stderr(&o));
    }

    /// The launcher, talking to this cluster.
    fn auvsim(&self, args: &[&str]) -> Output {
        Command::new(bin_dir().join("auvsim")).args(args).env("SLURM_CONF", &self.conf).output().expect("run auvsim")
    }
}

impl Drop for Cluster {
    fn drop(&mut self) {
        let started = Instant::now();
        // The jobs first (their processes are the daemons' children), then the daemons.
        if self.tool("scancel", &["--user=root"]).is_some() {
            while started.elapsed() < Duration::from_secs(15)
                && self.tool("squeue", &["-h", "-t", "PD,R,CG"]).is_some_and(|o| !o.stdout.is_empty())
            {
                std::thread::sleep(Duration::from_millis(200));
            }
        }
        for (_, child) in self.daemons.iter_mut().rev() {
            terminate(child);
        }
        for (name, child) in self.daemons.iter_mut().rev() {
            let until = Instant::now() + Duration::from_secs(10);
            while child.try_wait().ok().flatten().is_none() && Instant::now() < until {
                std::thread::sleep(Duration::from_millis(50));
            }
            if child.try_wait().ok().flatten().is_none() {
                eprintln!("{name} did not stop on SIGTERM; killed");
                let _ = child.kill();
                let _ = child.wait();
            }
        }
    }
}

/// SIGTERM to a child we started (by its pid), so the daemons shut down cleanly.
fn terminate(child: &Child) {
    let _ = Command::new("kill").arg("-TERM").arg(child.id().to_string()).status();
}

fn state(dir: &Path) -> serde_json::Value {
    serde_json::from_slice(&std::fs::read(dir.join("slurm.json")).unwrap()).unwrap()
}

/// Every file under `dir`, relative, sorted.
fn files(dir: &Path) -> Vec<PathBuf> {
    let mut out = Vec::new();
    let mut todo = vec![dir.to_path_buf()];
    while let Some(d) = todo.pop() {
        for e in std::fs::read_dir(&d).unwrap().flatten() {
            if e.path().is_dir() {
                todo.push(e.path());
            } else {
                out.push(e.path().strip_prefix(dir).unwrap().to_path_buf());
            }
        }
    }
    out.sort();
    out
}

/// summary.json without what only a run has (its transport and wall time).
fn summary_results(dir: &Path) -> serde_json::Value {
    let mut v: serde_json::Value = serde_json::from_slice(&std::fs::read(dir.join("summary.json")).unwrap()).unwrap();
    for k in ["transport", "in_flight", "threads", "wall_time_s", "episodes_per_s"] {
        v.as_object_mut().unwrap().remove(k);
    }
    v
}

#[test]
fn a_campaign_on_a_one_node_cluster_survives_a_cancelled_and_a_failed_shard() {
    if skip("a_campaign_on_a_one_node_cluster_survives_a_cancelled_and_a_failed_shard") {
        return;
    }
    let test_start = Instant::now();
    bin_dir();
    let phase = |what: &str, since: Instant| eprintln!("{what}: {:.1} s", since.elapsed().as_secs_f64());
    let t = Instant::now();
    let tmp = tempfile::tempdir().unwrap();
    let reference = tmp.path().join("one-machine");
    let sub = tmp.path().join("campaign");
    let (sub_s, ref_s) = (sub.to_str().unwrap(), reference.to_str().unwrap());
    let runs = ["--runs", "2"];
    let o = auvsim(&[&["experiment", FIG7, "--quiet", "--out", ref_s][..], &runs].concat());
    assert!(o.status.success(), "{}", stderr(&o));
    phase("the experiment on one machine", t);

    let t = Instant::now();
    let cluster = Cluster::start();
    eprintln!("slurm cluster up in {:.1} s", t.elapsed().as_secs_f64());

    // A partition the cluster lacks: sbatch's refusal, named (exit 1); the
    // folder is left empty for the next try.
    let o = cluster.auvsim(
        &[&["slurm", "submit", FIG7, "--shards", "4", "--out", sub_s, "--partition", "nowhere"][..], &runs].concat(),
    );
    assert_eq!(o.status.code(), Some(1), "{}", stderr(&o));
    assert!(stderr(&o).contains("sbatch") && stderr(&o).contains("invalid partition"), "{}", stderr(&o));
    assert!(files(&sub).is_empty(), "{:?}", files(&sub));

    // Held, so that shard 2 is cancelled and shard 1 made to fail before
    // either could start: no race.
    let o =
        cluster.auvsim(&[&["slurm", "submit", FIG7, "--shards", "4", "--out", sub_s, "--hold"][..], &runs].concat());
    assert!(o.status.success(), "submit: {}", stderr(&o));
    let first = state(&sub);
    let array = first["rounds"][0]["array_job"].as_str().unwrap().to_string();
    let merge = first["rounds"][0]["merge_job"].as_str().unwrap().to_string();
    assert_eq!(first["rounds"][0]["shards"], serde_json::json!([0, 1, 2, 3]));
    // A second submission into the same folder is refused.
    let again = cluster.auvsim(&[&["slurm", "submit", FIG7, "--shards", "4", "--out", sub_s][..], &runs].concat());
    assert_refused(&again, &["already holds a submission", sub_s]);

    let held = cluster.auvsim(&["slurm", "status", sub_s]);
    let held_text = String::from_utf8_lossy(&held.stdout);
    assert!(held.status.success() && held_text.contains("4 pending"), "{held_text}{}", stderr(&held));
    assert!(held_text.contains("JobHeldUser"), "{held_text}");

    cluster.must("scancel", &[&format!("{array}_2")]);
    // A file where shard 1's folder goes: its `experiment` fails.
    std::fs::write(sub.join("shard-1"), "in the way\n").unwrap();
    cluster.must("scontrol", &["release", &array]);
    let t = Instant::now();
    let o = cluster.auvsim(&["slurm", "status", sub_s, "--wait", "--poll-ms", "300"]);
    phase("3 shards run (1 fails), the merge dropped (status --wait)", t);
    let (out, err) = (String::from_utf8_lossy(&o.stdout), stderr(&o));
    assert_eq!(o.status.code(), Some(1), "the merge cannot run without shards 1 and 2: {out}{err}");
    assert!(err.contains("shard 1 failed, shard 2 missing") && err.contains("resubmit"), "{err}");
    for k in [0, 3] {
        assert!(out.contains(&format!("shard {k}   done")), "shard {k}: {out}");
    }
    let row1 = out.lines().find(|l| l.trim_start().starts_with("shard 1 ")).unwrap_or_default();
    assert!(row1.contains("failed") && row1.contains(&format!("{array}_1")) && row1.contains("FAILED"), "{out}");
    assert!(out.contains("shards: 2 done, 1 failed, 1 missing; merge: cancelled"), "{out}");
    assert!(!sub.join("merged").exists() && !sub.join("shard-2").exists(), "{out}");
    let log1 = std::fs::read_to_string(sub.join(format!("slurm/shard-1.{array}.out"))).unwrap();
    assert!(log1.contains("error: ") && log1.contains("shard-1"), "{log1}");
    std::fs::remove_file(sub.join("shard-1")).unwrap();

    let t = Instant::now();
    let o = cluster.auvsim(&["slurm", "resubmit", sub_s, "--wait", "--poll-ms", "300"]);
    phase("shards 1, 2 and the merge (resubmit --wait)", t);
    let out = String::from_utf8_lossy(&o.stdout);
    assert!(o.status.success(), "resubmit: {out}{}", stderr(&o));
    assert!(out.contains("shards: 4 done; merge: done"), "{out}");
    let second = state(&sub);
    assert_eq!(
        second["rounds"][1]["shards"],
        serde_json::json!([1, 2]),
        "only the failed and the cancelled shard run again"
    );
    let array2 = second["rounds"][1]["array_job"].as_str().unwrap();
    // Shards 0 and 3 ran once, shard 1 twice, shard 2 in the second array only.
    let logs: Vec<String> = files(&sub.join("slurm")).iter().map(|p| p.display().to_string()).collect();
    let expected: Vec<String> =
        ["merge.sh".to_string(), format!("merge.{}.out", second["rounds"][1]["merge_job"].as_str().unwrap())]
            .into_iter()
            .chain([0, 1, 3].map(|k| format!("shard-{k}.{array}.out")))
            .chain([1, 2].map(|k| format!("shard-{k}.{array2}.out")))
            .chain(["shard.sh".to_string()])
            .collect();
    let mut expected = expected;
    expected.sort();
    assert_eq!(logs, expected, "the first merge job {merge} never ran");

    // The merged result is the one-machine result, file for file.
    let merged = sub.join("merged");
    let results: Vec<PathBuf> = files(&reference)
        .into_iter()
        .filter(|p| !p.to_string_lossy().starts_with("timing.") && p != Path::new("summary.json"))
        .collect();
    assert!(results.len() > 80, "cells and outputs: {results:?}");
    let merged_files: Vec<PathBuf> = files(&merged).into_iter().filter(|p| p != Path::new("summary.json")).collect();
    assert_eq!(merged_files, results, "the same files");
    for f in &results {
        assert!(
            std::fs::read(reference.join(f)).unwrap() == std::fs::read(merged.join(f)).unwrap(),
            "{} differs",
            f.display()
        );
    }
    assert_eq!(summary_results(&merged), summary_results(&reference));
    let t = Instant::now();
    drop(cluster);
    phase("the cluster stopped", t);
    eprintln!("the whole test took {:.1} s", test_start.elapsed().as_secs_f64());
}

#[test]
fn a_submission_without_slurm_or_shards_is_refused() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("c");
    let out = out.to_str().unwrap();
    refused(&["slurm", "submit", FIG7, "--shards", "0", "--out", out], "--shards");
    // No sbatch on PATH (an empty one): refused before anything is written.
    let o = Command::new(bin_dir().join("auvsim"))
        .args(["slurm", "submit", FIG7, "--shards", "4", "--out", out])
        .env("PATH", tmp.path())
        .output()
        .unwrap();
    assert_refused(&o, &["sbatch", "PATH"]);
    assert!(!Path::new(out).exists());
    refused(&["slurm", "submit", FIG7, "--shards", "10000", "--out", out], "only 80 cells");
    refused(&["slurm", "status", out], "holds no submission");
}
