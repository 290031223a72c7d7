//! Trust II, resources (issue 21, classes 6–9): nothing a file or a
//! federate hands the launcher grows without bound, exhaustion is one named
//! failure and never a panic, no file of a run is writable by another user,
//! what an outside federate starts dies with the run, a federate's early
//! exit is named at once, and a pause never changes a Python federate's
//! results.
//!
//! The tests that need a second user or a resource limit create a system
//! user (`useradd`) and drop to it with `setpriv`; they need root (the CI
//! runs as root) and say that they skipped otherwise.

mod common;

use auvsim_ipc::cleanup::files_with_prefix;
use common::{assert_refused, auvsim, bin_dir, repo, stderr, summary};
use std::os::unix::fs::{MetadataExt, PermissionsExt};
use std::path::{Path, PathBuf};
use std::process::{Command, Output, Stdio};
use std::time::{Duration, Instant};

/// Runs the launcher under an address-space limit of 4 GiB, so a reader
/// that does not stop fails its allocation instead of filling the machine.
fn auvsim_limited(args: &[&str]) -> Output {
    let mut script = String::from("ulimit -v 4194304; exec \"$0\"");
    for k in 1..=args.len() {
        script.push_str(&format!(" \"${{{k}}}\""));
    }
    Command::new("sh").arg("-c").arg(script).arg(bin_dir().join("auvsim")).args(args).output().expect("run auvsim")
}

#[test]
fn an_endless_input_file_is_refused_naming_its_cap() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("out");
    let o = auvsim_limited(&["explore", "/dev/zero", "--out", out.to_str().unwrap()]);
    assert_refused(&o, &["/dev/zero", "larger than the 16 MiB a scenario may be"]);
    for cmd in ["run", "check"] {
        let o = auvsim_limited(&[cmd, "/dev/zero"]);
        assert_refused(&o, &["/dev/zero", "16 MiB a scenario"]);
    }
    let o = auvsim_limited(&["explore", "--replay", "/dev/zero"]);
    assert_refused(&o, &["/dev/zero", "16 MiB a scenario"]);
    // A plan file the scenario names.
    let s = tmp.path().join("plan-zero.toml");
    std::fs::write(&s, "[plan]\nfile = \"/dev/zero\"\n").unwrap();
    let o = auvsim_limited(&["check", s.to_str().unwrap()]);
    assert_refused(&o, &["/dev/zero", "larger than the 16 MiB a plan file may be"]);
    // A large regular file: one byte past the cap.
    let big = tmp.path().join("big.toml");
    let mut text = String::from("# padding\n");
    text.push_str(&"#".repeat(16 * 1024 * 1024 - text.len() + 1));
    std::fs::write(&big, text).unwrap();
    let o = auvsim_limited(&["check", big.to_str().unwrap()]);
    assert_refused(&o, &["big.toml", "16 MiB a scenario"]);
    assert!(!out.exists(), "a refused explore makes no out folder");
}

#[test]
fn a_huge_run_folder_file_is_refused_by_show() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("run");
    let o = auvsim(&["run", "--episodes", "1", "--transport", "inproc", "--quiet", "--out", out.to_str().unwrap()]);
    assert!(o.status.success(), "{}", stderr(&o));
    // `show` reads tracks.csv; one larger than its cap (sparse: 5 GiB that
    // take no room) must be refused, not read.
    let f = std::fs::OpenOptions::new().write(true).truncate(true).open(out.join("tracks.csv")).unwrap();
    f.set_len(5 << 30).unwrap();
    drop(f);
    let o = auvsim_limited(&["show", out.to_str().unwrap(), "--episode", "0", "--out", tmp.path().to_str().unwrap()]);
    let err = stderr(&o);
    assert!(matches!(o.status.code(), Some(1) | Some(2)), "{err}");
    assert!(err.contains("larger than the 4 GiB a tracks.csv may be"), "{err}");
    assert!(!err.contains("panicked") && !err.contains("memory allocation"), "{err}");
}

/// A script that plays an outside ocean: it starts a child that would
/// outlive it, then becomes the built-in ocean.
fn ocean_with_a_child(dir: &Path, marker: &str) -> String {
    let script = dir.join("ocean-with-child.sh");
    std::fs::write(
        &script,
        format!("#!/bin/sh\nsleep {marker} &\nexec {} \"$@\"\n", bin_dir().join("auvsim-federate").display()),
    )
    .unwrap();
    std::fs::set_permissions(&script, std::fs::Permissions::from_mode(0o755)).unwrap();
    script.to_string_lossy().into_owned()
}

#[test]
fn an_outside_federates_children_die_with_the_run() {
    let tmp = tempfile::tempdir().unwrap();
    // On the normal path and on a failure (another federate dies at start).
    let cases: [(&str, &str, Option<i32>); 2] = [("987611", "normal", Some(0)), ("987612", "failure", Some(1))];
    for (marker, kind, code) in cases {
        let ocean = ocean_with_a_child(tmp.path(), marker);
        let out = tmp.path().join(format!("out-{marker}"));
        let mut args = vec!["run", "--episodes", "1", "--quiet", "--out", out.to_str().unwrap()];
        let federate = format!("ocean={ocean}");
        args.extend(["--federate", &federate]);
        if kind == "failure" {
            args.extend(["--federate", "wifi=false"]);
        }
        // Not `output()`: a surviving child would hold the pipes open.
        let log = tmp.path().join(format!("stderr-{marker}"));
        let status = Command::new(bin_dir().join("auvsim"))
            .args(&args)
            .stdout(Stdio::null())
            .stderr(std::fs::File::create(&log).unwrap())
            .status()
            .unwrap();
        let err = std::fs::read_to_string(&log).unwrap_or_default();
        assert_eq!(status.code(), code, "{err}");
        let deadline = Instant::now() + Duration::from_secs(3);
        while !common::processes_mentioning(marker).is_empty() && Instant::now() < deadline {
            std::thread::sleep(Duration::from_millis(20));
        }
        let left = common::processes_mentioning(marker);
        for pid in &left {
            let _ = Command::new("kill").arg("-9").arg(pid.to_string()).status();
        }
        assert!(left.is_empty(), "the outside ocean's child outlived the run ({kind}): pids {left:?}");
    }
}

#[test]
fn a_federate_that_exits_0_before_its_hello_is_named_at_once() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("out");
    let start = Instant::now();
    let o = auvsim(&["run", "--episodes", "1", "--quiet", "--out", out.to_str().unwrap(), "--federate", "wifi=true"]);
    let took = start.elapsed();
    let err = stderr(&o);
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert!(err.contains("process wifi") && err.contains("status 0"), "names the process and its status: {err}");
    // Noticed as an exit, not as a silence: the message names the status
    // and no budget. The time only has to beat the 20 s hello budget (it
    // takes about a second idle, and was 8 s once under a parallel suite:
    // a tighter bound measured the machine's load, not the launcher).
    assert!(!err.contains("within"), "an exit, not a timeout: {err}");
    assert!(took < Duration::from_secs(20), "noticed before the 20 s hello budget: {took:?}");
    one_message(&err);
}

/// At least one `error:` line, and only that one message (printed once or,
/// until the refusal rework of class 10 lands, twice, the second time with
/// "; partial results kept in …" appended).
fn one_message(err: &str) -> String {
    let lines: Vec<&str> = err.lines().filter(|l| l.starts_with("error")).collect();
    assert!(!lines.is_empty(), "no error line: {err}");
    assert!(lines.iter().all(|l| l.starts_with(lines[0])), "one message: {err}");
    lines[0].to_string()
}

/// The files of a live run with this prefix: waits until the run's global
/// management segment and at least one node file exist.
fn files_during_run(prefix: &str, child: &mut std::process::Child) -> Vec<PathBuf> {
    let deadline = Instant::now() + Duration::from_secs(60);
    loop {
        let files = files_with_prefix(prefix);
        let mgmt = files.iter().any(|f| f.to_string_lossy().contains("global_mgmt"));
        if mgmt && files.len() > 10 {
            return files;
        }
        assert!(child.try_wait().unwrap().is_none(), "the run ended before its files were seen");
        assert!(Instant::now() < deadline, "no files of {prefix} appeared: {files:?}");
        std::thread::sleep(Duration::from_millis(20));
    }
}

#[test]
fn no_file_of_a_run_is_writable_by_other_users() {
    let tmp = tempfile::tempdir().unwrap();
    let prefix = format!("auvsim_trustmode_{}_", std::process::id());
    let out = tmp.path().join("out");
    let mut child = Command::new(bin_dir().join("auvsim"))
        .args(["run", "--episodes", "200", "--rt-factor", "20000", "--quiet", "--prefix", &prefix])
        .args(["--out", out.to_str().unwrap()])
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    let files = files_during_run(&prefix, &mut child);
    std::thread::sleep(Duration::from_millis(300));
    let files: Vec<PathBuf> = files.into_iter().chain(files_with_prefix(&prefix)).collect();
    let mut open = Vec::new();
    for f in &files {
        if let Ok(m) = std::fs::metadata(f) {
            if m.mode() & 0o022 != 0 {
                open.push(format!("{} {:o}", f.display(), m.mode() & 0o777));
            }
        }
    }
    let _ = Command::new("kill").arg("-TERM").arg(child.id().to_string()).status();
    let _ = child.wait();
    assert!(open.is_empty(), "writable by group or others: {open:#?}");
}

#[test]
fn a_paused_python_ocean_gives_the_same_bytes() {
    let py = repo().join(".venv/bin/python");
    let ok = py.exists()
        && Command::new(&py).args(["-c", "import iceoryx2, auvsim_fed"]).output().is_ok_and(|o| o.status.success());
    if !ok {
        assert!(std::env::var_os("AUVSIM_REQUIRE_PYTHON").is_none(), "AUVSIM_REQUIRE_PYTHON is set but no venv");
        eprintln!("skipped: no Python venv with the SDK (run python/setup-venv.sh)");
        return;
    }
    let tmp = tempfile::tempdir().unwrap();
    let plan = repo().join("configs/table1.plan");
    let base = std::fs::read_to_string(repo().join("configs/scripted-current.toml"))
        .unwrap()
        .replace("file = \"table1.plan\"", &format!("file = \"{}\"", plan.display()));
    assert!(base.contains(&plan.display().to_string()), "the plan path was made absolute");
    let pause = "\n[[faults]]\ntarget = \"ocean\"\nkind = \"pause\"\nat = 3000\nduration_s = 0.3\n\
                 [[faults]]\ntarget = \"ocean\"\nkind = \"pause\"\nat = 9000\nduration_s = 0.3\n";
    let ocean = format!("ocean={} examples/python/ocean.py", py.display());
    let run = |name: &str, text: &str| {
        let s = tmp.path().join(format!("{name}.toml"));
        std::fs::write(&s, text).unwrap();
        let out = tmp.path().join(name);
        let o = Command::new(bin_dir().join("auvsim"))
            .args(["run", s.to_str().unwrap(), "--out", out.to_str().unwrap(), "--quiet", "--federate", &ocean])
            .args(["--round-timeout-ms", "5000"])
            .current_dir(repo())
            .output()
            .unwrap();
        assert!(o.status.success(), "{name}: {}", stderr(&o));
        out
    };
    let plain = run("plain", &base);
    let paused = run("paused", &format!("{base}{pause}"));
    for file in ["episodes.csv", "trace.jsonl"] {
        let (a, b) = (std::fs::read(plain.join(file)).unwrap(), std::fs::read(paused.join(file)).unwrap());
        assert!(a == b, "{file} differs with a paused Python ocean");
    }
    let (a, b) = (summary(&plain), summary(&paused));
    assert_eq!(a["trace_hash"], b["trace_hash"]);
    assert!(b["wall_time_s"].as_f64().unwrap() > a["wall_time_s"].as_f64().unwrap() + 0.3, "the pauses happened");
}

#[test]
fn a_full_dev_shm_is_named_as_such() {
    if !is_root() {
        eprintln!("skipped: needs root for a private mount namespace with a tiny /dev/shm");
        return;
    }
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("out");
    let script = format!(
        "mount -t tmpfs -o size=256k tmpfs /dev/shm && exec {} run --episodes 1 --quiet --prefix auvsim_fullshm_ --out {}",
        bin_dir().join("auvsim").display(),
        out.display()
    );
    let o = Command::new("unshare").args(["-m", "--propagation", "private", "sh", "-c", &script]).output().unwrap();
    let err = stderr(&o);
    if err.contains("unshare failed") || err.contains("mount:") {
        eprintln!("skipped: cannot make a private /dev/shm here: {err}");
        return;
    }
    assert_eq!(o.status.code(), Some(1), "{err}");
    // The launcher's final message (a federate that fails first may print its own line before it).
    let line = err.lines().rfind(|l| l.starts_with("error: ")).unwrap_or_default();
    assert!(line.contains("shared memory is full"), "{err}");
    assert!(line.contains("/dev/shm") && line.contains("auvsim_fullshm_"), "{err}");
}

fn is_root() -> bool {
    std::fs::metadata("/proc/self").map(|m| m.uid() == 0).unwrap_or(false)
}

/// A system user for a test (created once), as (uid, gid); `None` unless root.
fn test_user(name: &str) -> Option<(u32, u32)> {
    if !is_root() {
        eprintln!("skipped: needs root to create a second user");
        return None;
    }
    let id = |flag: &str| -> Option<u32> {
        let o = Command::new("id").args([flag, name]).output().ok()?;
        String::from_utf8_lossy(&o.stdout).trim().parse().ok()
    };
    if id("-u").is_none() {
        let o = Command::new("useradd").args(["-r", "-M", "-s", "/bin/sh", name]).output().unwrap();
        assert!(o.status.success() || id("-u").is_some(), "useradd {name}: {}", stderr(&o));
    }
    Some((id("-u")?, id("-g")?))
}

/// A folder the user owns, for its out folder.
fn owned_dir(tmp: &Path, (uid, gid): (u32, u32)) -> PathBuf {
    let d = tmp.join("home");
    std::fs::create_dir_all(&d).unwrap();
    std::os::unix::fs::chown(tmp, Some(uid), Some(gid)).unwrap();
    std::os::unix::fs::chown(&d, Some(uid), Some(gid)).unwrap();
    d
}

/// Runs a shell line as the user.
fn as_user((uid, gid): (u32, u32), line: &str) -> Output {
    Command::new("setpriv")
        .args([format!("--reuid={uid}"), format!("--regid={gid}"), "--clear-groups".into()])
        .args(["sh", "-c", line])
        .env("HOME", "/tmp")
        .output()
        .unwrap()
}

#[test]
fn a_second_user_can_run_while_another_owns_iceoryx2s_default_folder() {
    let Some(user) = test_user("auvsim-trust-b") else { return };
    // The state the issue found: iceoryx2's default root exists, owned by
    // another user (root here), 0750.
    if !Path::new("/tmp/iceoryx2").exists() {
        let _ = std::fs::create_dir("/tmp/iceoryx2");
        let _ = std::fs::set_permissions("/tmp/iceoryx2", std::fs::Permissions::from_mode(0o750));
    }
    let tmp = tempfile::tempdir().unwrap();
    let home = owned_dir(tmp.path(), user);
    let line =
        format!("exec {} run --episodes 1 --quiet --out {}/out", bin_dir().join("auvsim").display(), home.display());
    let o = as_user(user, &line);
    assert!(o.status.success(), "the second user's run failed: {}", stderr(&o));
    assert!(home.join("out/summary.json").exists());
}

#[test]
fn a_process_limit_is_one_named_failure_never_a_panic() {
    let Some(user) = test_user("auvsim-trust-n") else { return };
    let tmp = tempfile::tempdir().unwrap();
    let home = owned_dir(tmp.path(), user);
    let mut failed = 0;
    for limit in 1..=12 {
        let line = format!(
            "exec prlimit --nproc={limit}:{limit} {} run --episodes 1 --quiet --out {}/out-{limit}",
            bin_dir().join("auvsim").display(),
            home.display()
        );
        let o = as_user(user, &line);
        let err = stderr(&o);
        assert!(!err.contains("panicked"), "limit {limit}: a panic: {err}");
        match o.status.code() {
            Some(0) => {}
            Some(1) => {
                failed += 1;
                one_message(&err);
            }
            other => panic!("limit {limit}: status {other:?}: {err}"),
        }
    }
    assert!(failed > 0, "the limits were low enough to fail some runs");
}

/// A GET over a fresh connection: the status code, or the connection's error.
fn http_status(addr: &str, path: &str) -> std::io::Result<u16> {
    use std::io::{Read, Write};
    let mut s = std::net::TcpStream::connect(addr)?;
    s.set_read_timeout(Some(Duration::from_secs(10)))?;
    write!(s, "GET {path} HTTP/1.0\r\nHost: {addr}\r\n\r\n")?;
    let mut text = Vec::new();
    s.read_to_end(&mut text)?;
    let text = String::from_utf8_lossy(&text);
    Ok(text.split_whitespace().nth(1).and_then(|c| c.parse().ok()).unwrap_or(0))
}

#[test]
fn the_live_view_survives_more_idle_connections_than_it_has_descriptors() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("out");
    // The launcher gets 128 descriptors; the test opens 400 idle connections.
    let mut child = Command::new("prlimit")
        .arg("--nofile=128:128")
        .arg(bin_dir().join("auvsim"))
        .args(["run", "--episodes", "8", "--rt-factor", "20000", "--live", "--live-port", "0", "--quiet"])
        // A generous round budget: this test is about descriptors; under a
        // loaded machine the 2 s default once timed a round out instead.
        .args(["--round-timeout-ms", "20000"])
        .args(["--out", out.to_str().unwrap()])
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let start = Instant::now();
    let url = loop {
        if let Ok(u) = std::fs::read_to_string(out.join("live-url")) {
            break u.trim().to_string();
        }
        assert!(start.elapsed() < Duration::from_secs(30), "no live-url");
        std::thread::sleep(Duration::from_millis(10));
    };
    let addr = url.trim_start_matches("http://").trim_end_matches('/').to_string();
    assert_eq!(http_status(&addr, "/").unwrap(), 200, "the view answers before the flood");
    let idle: Vec<std::net::TcpStream> = (0..400).filter_map(|_| std::net::TcpStream::connect(&addr).ok()).collect();
    assert!(idle.len() > 128, "the flood was made: {} connections", idle.len());
    drop(idle);
    // Once the idle connections are gone the view answers again, for the rest of the run.
    let mut answered = false;
    let deadline = Instant::now() + Duration::from_secs(8);
    while Instant::now() < deadline && child.try_wait().unwrap().is_none() {
        if http_status(&addr, "/events?from=0").is_ok_and(|s| s == 200) {
            answered = true;
            break;
        }
        std::thread::sleep(Duration::from_millis(100));
    }
    let status = child.wait().unwrap();
    let mut err = String::new();
    use std::io::Read;
    child.stderr.take().unwrap().read_to_string(&mut err).unwrap();
    assert!(answered, "the live view stopped answering after the flood: {err}");
    assert!(!err.contains("panicked"), "{err}");
    assert!(status.success(), "{err}");
}
