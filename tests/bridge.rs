//! A federate on another host (auvsim-bridge over zenoh, docs/DISTRIBUTED.md):
//! two "hosts" on this machine, two network namespaces joined by a veth
//! pair, each process group with its own /dev/shm and iceoryx2 root folder
//! (a private mount namespace with tmpfs on both). The bridged run gives
//! the one-host bytes; killing the far session fails the run naming the
//! link and leaves no process or shared-memory file on either side.
//!
//! Needs root and `ip` (iproute2). Without them the tests say why and
//! pass, unless `AUVSIM_REQUIRE_NETNS=1` (set by `.ci/run`), which makes
//! that a failure.

mod common;

use common::*;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::sync::atomic::{AtomicU32, Ordering};
use std::time::{Duration, Instant};

const DEFAULT_TRACE_HASH: &str = "ce17da6b02519e560566dced331490f0b8cfa7733e716669d57ee6587ea49ba1";
/// Longest any one process of these tests may take before it counts as hung.
const HUNG: Duration = Duration::from_secs(180);
const PORT: u16 = 7447;

/// Runs a command in a private mount namespace with fresh tmpfs on
/// /dev/shm and this user's iceoryx2 root; after it exits, lists what is
/// left in them into `$LEFTOVER` and exits with its status.
const PRIVATE_SHM: &str = r#"set -e
mount -t tmpfs -o mode=1777 tmpfs /dev/shm
root="/tmp/iceoryx2-$(id -u)"
mkdir -p "$root"
mount -t tmpfs -o mode=0700 tmpfs "$root"
set +e
"$@"
rc=$?
{ ls -A /dev/shm; find "$root" -mindepth 1 -type f; } > "$LEFTOVER"
exit $rc"#;

/// Two network namespaces joined by a veth pair, unique to this test
/// process and call; removed (with every process mentioning `tag`) on drop.
struct Hosts {
    near: String,
    far: String,
    far_ip: String,
    /// The far end of the veth pair.
    far_dev: String,
    tag: PathBuf,
}

fn ip(args: &[&str]) -> Result<(), String> {
    let o = Command::new("ip").args(args).output().map_err(|e| format!("ip: {e}"))?;
    if o.status.success() {
        Ok(())
    } else {
        Err(format!("ip {}: {}", args.join(" "), String::from_utf8_lossy(&o.stderr).trim()))
    }
}

impl Hosts {
    /// The two hosts, or `None` (the reason printed) where they cannot be made.
    fn new(tag: &Path) -> Option<Hosts> {
        static N: AtomicU32 = AtomicU32::new(0);
        let n = N.fetch_add(1, Ordering::SeqCst);
        let pid = std::process::id();
        let (near, far) = (format!("auvsim-zb-{pid}-{n}-near"), format!("auvsim-zb-{pid}-{n}-far"));
        // Interface names have at most 15 bytes: 2 + 7 (pid_max 4194304) + 1 + n + 1.
        let (va, vb) = (format!("zb{pid}x{n}a"), format!("zb{pid}x{n}b"));
        let net = 1 + (pid + n) % 250;
        let (near_ip, far_ip) = (format!("10.211.{net}.1"), format!("10.211.{net}.2"));
        let hosts = Hosts { near, far, far_ip, far_dev: vb.clone(), tag: tag.to_path_buf() };
        let made = (|| {
            let root = Command::new("id").arg("-u").output().map_err(|e| format!("id: {e}"))?;
            if String::from_utf8_lossy(&root.stdout).trim() != "0" {
                return Err("not root".to_string());
            }
            ip(&["netns", "add", &hosts.near])?;
            ip(&["netns", "add", &hosts.far])?;
            ip(&["link", "add", &va, "netns", &hosts.near, "type", "veth", "peer", "name", &vb, "netns", &hosts.far])?;
            ip(&["-n", &hosts.near, "addr", "add", &format!("{near_ip}/24"), "dev", &va])?;
            ip(&["-n", &hosts.far, "addr", "add", &format!("{}/24", hosts.far_ip), "dev", &vb])?;
            for (ns, dev) in [(&hosts.near, &va), (&hosts.far, &vb)] {
                ip(&["-n", ns, "link", "set", dev, "up"])?;
                ip(&["-n", ns, "link", "set", "lo", "up"])?;
            }
            Ok(())
        })();
        match made {
            Ok(()) => Some(hosts),
            Err(why) => {
                drop(hosts);
                assert!(
                    std::env::var_os("AUVSIM_REQUIRE_NETNS").is_none(),
                    "AUVSIM_REQUIRE_NETNS is set but two network namespaces cannot be made: {why}"
                );
                eprintln!("skipped: cannot make two network namespaces ({why}; needs root and iproute2)");
                None
            }
        }
    }

    fn endpoint(&self) -> String {
        format!("tcp/{}:{PORT}", self.far_ip)
    }

    /// `argv` in namespace `ns` with its own shared memory; its output and
    /// its leftovers go to files named after `name` in the tag folder.
    fn spawn(&self, ns: &str, name: &str, argv: &[&str]) -> Child {
        let leftover = self.tag.join(format!("{name}.leftover"));
        let _ = std::fs::remove_file(&leftover);
        let log = |ext: &str| std::fs::File::create(self.tag.join(format!("{name}.{ext}"))).unwrap();
        Command::new("ip")
            .args(["netns", "exec", ns, "unshare", "-m", "--propagation", "private", "sh", "-c", PRIVATE_SHM, "sh"])
            .args(argv)
            .env("LEFTOVER", &leftover)
            .current_dir(repo())
            .stdin(Stdio::null())
            .stdout(log("out"))
            .stderr(log("err"))
            .spawn()
            .expect("spawn in a namespace")
    }

    fn serve(&self, command: Option<&str>) -> Child {
        let bridge = bin_dir().join("auvsim-bridge");
        let work = self.tag.join("far");
        let (ep, work) = (self.endpoint(), work.to_string_lossy().into_owned());
        let mut argv = vec![bridge.to_str().unwrap(), "serve", "--listen", &ep, "--once", "--work", &work];
        if let Some(c) = command {
            argv.extend(["--command", c]);
        }
        let argv: Vec<String> = argv.iter().map(|s| s.to_string()).collect();
        self.spawn(&self.far.clone(), "serve", &argv.iter().map(String::as_str).collect::<Vec<_>>())
    }

    /// `auvsim run SCENARIO` on the near host with `role` across the bridge.
    fn run(&self, scenario: &str, role: &str, extra: &[&str]) -> Child {
        let out = self.tag.join("out");
        let connect = format!("{role}={} connect {}", bin_dir().join("auvsim-bridge").display(), self.endpoint());
        let auvsim = bin_dir().join("auvsim");
        let mut argv = vec![
            auvsim.to_str().unwrap(),
            "run",
            scenario,
            "--out",
            out.to_str().unwrap(),
            "--quiet",
            "--federate",
            &connect,
        ];
        argv.extend_from_slice(extra);
        self.spawn(&self.near.clone(), "run", &argv)
    }

    fn log(&self, name: &str) -> String {
        std::fs::read_to_string(self.tag.join(format!("{name}.err"))).unwrap_or_default()
    }

    /// What was left in a side's /dev/shm and iceoryx2 folder.
    fn leftover(&self, name: &str) -> String {
        std::fs::read_to_string(self.tag.join(format!("{name}.leftover")))
            .unwrap_or_else(|e| panic!("{name}: no leftover list ({e}): {}", self.log(name)))
    }
}

impl Drop for Hosts {
    fn drop(&mut self) {
        for pid in processes_mentioning(&self.tag.to_string_lossy()) {
            let _ = Command::new("kill").args(["-9", &pid.to_string()]).status();
        }
        let _ = ip(&["netns", "del", &self.near]);
        let _ = ip(&["netns", "del", &self.far]);
    }
}

/// The exit code of `child`, which must end within [`HUNG`].
fn wait(child: &mut Child, what: &str) -> Option<i32> {
    let start = Instant::now();
    loop {
        if let Some(s) = child.try_wait().unwrap() {
            return s.code();
        }
        if start.elapsed() > HUNG {
            let _ = child.kill();
            panic!("{what} did not end within {HUNG:?}");
        }
        std::thread::sleep(Duration::from_millis(20));
    }
}

fn one_host(scenario: &str, out: &Path) {
    let o = auvsim(&["run", scenario, "--out", out.to_str().unwrap(), "--quiet"]);
    assert!(o.status.success(), "one-host run: {}", stderr(&o));
}

/// Both runs ended, nothing of them left: no process, no shared memory.
fn nothing_left(h: &Hosts) {
    assert_eq!(h.leftover("run").trim(), "", "left in the near host's shared memory");
    assert_eq!(h.leftover("serve").trim(), "", "left in the far host's shared memory");
    let alive = processes_mentioning(&h.tag.to_string_lossy());
    assert!(alive.is_empty(), "processes left: {alive:?}");
    assert!(!h.tag.join("far/session-1").exists(), "the far session's folder was left");
}

fn default_scenario() -> String {
    repo().join("configs/default.toml").to_string_lossy().into_owned()
}

/// The default scenario with auv:2 on the other host: the one-host trace
/// hash and episodes.csv, the far federate's part files back in the run folder.
#[test]
fn auv2_on_another_host_gives_the_one_host_bytes() {
    let tmp = tempfile::tempdir().unwrap();
    let Some(h) = Hosts::new(tmp.path()) else { return };
    let scenario = default_scenario();
    one_host(&scenario, &tmp.path().join("one-host"));
    let mut serve = h.serve(None);
    let mut run = h.run(&scenario, "auv:2", &[]);
    let code = wait(&mut run, "the bridged run");
    assert_eq!(code, Some(0), "bridged run: {}\nserve: {}", h.log("run"), h.log("serve"));
    assert_eq!(wait(&mut serve, "serve"), Some(0), "serve: {}", h.log("serve"));
    let csv = |d: &Path| std::fs::read(d.join("episodes.csv")).unwrap();
    assert!(csv(&tmp.path().join("one-host")) == csv(&tmp.path().join("out")), "episodes.csv differs");
    assert_eq!(summary(&tmp.path().join("out"))["trace_hash"], DEFAULT_TRACE_HASH);
    // auv:2's parts came across (its traffic file is written at its shutdown).
    assert!(tmp.path().join("out/parts/auv-2.traffic.json").exists());
    nothing_left(&h);
}

/// In lock step (one episode in flight) slots are handed over between
/// federates within a round (docs/PROTOCOL.md §3), to and from auv:2
/// across the link: the same bytes as one host, trace and tracks included.
#[test]
fn in_lock_step_with_hand_overs_auv2_on_another_host_gives_the_one_host_bytes() {
    let tmp = tempfile::tempdir().unwrap();
    let Some(h) = Hosts::new(tmp.path()) else { return };
    let scenario = default_scenario();
    let one = tmp.path().join("one-host");
    let o = auvsim(&["run", &scenario, "--out", one.to_str().unwrap(), "--quiet", "--in-flight", "1"]);
    assert!(o.status.success(), "one-host run: {}", stderr(&o));
    let mut serve = h.serve(None);
    let mut run = h.run(&scenario, "auv:2", &["--in-flight", "1"]);
    let code = wait(&mut run, "the bridged run");
    assert_eq!(code, Some(0), "bridged run: {}\nserve: {}", h.log("run"), h.log("serve"));
    assert_eq!(wait(&mut serve, "serve"), Some(0), "serve: {}", h.log("serve"));
    for file in ["episodes.csv", "trace.jsonl", "tracks.csv"] {
        let read = |d: &str| std::fs::read(tmp.path().join(d).join(file)).unwrap();
        assert!(read("one-host") == read("out"), "{file} differs");
    }
    let s = summary(&tmp.path().join("out"));
    assert_eq!(s["trace_hash"], DEFAULT_TRACE_HASH);
    assert!(s["messages_per_service"]["handover"].as_u64().unwrap_or(0) > 0, "no hand-over: {s}");
    assert_eq!(s["clock_rounds"], summary(&one)["clock_rounds"]);
    nothing_left(&h);
}

/// The SDK's Python ocean on the other host (the far side's own command)
/// gives the one-host Rust ocean's episodes.csv and trace.
#[test]
fn a_python_ocean_on_another_host_gives_the_one_host_bytes() {
    let Some(py) = python() else { return };
    let tmp = tempfile::tempdir().unwrap();
    let Some(h) = Hosts::new(tmp.path()) else { return };
    let scenario = repo().join("configs/scripted-current.toml").to_string_lossy().into_owned();
    one_host(&scenario, &tmp.path().join("one-host"));
    let ocean = format!("{} examples/python/ocean.py", py.display());
    let mut serve = h.serve(Some(&ocean));
    let mut run = h.run(&scenario, "ocean", &[]);
    let code = wait(&mut run, "the bridged run");
    assert_eq!(code, Some(0), "bridged run: {}\nserve: {}", h.log("run"), h.log("serve"));
    assert_eq!(wait(&mut serve, "serve"), Some(0), "serve: {}", h.log("serve"));
    for file in ["episodes.csv", "trace.jsonl"] {
        let read = |d: &str| std::fs::read(tmp.path().join(d).join(file)).unwrap();
        assert!(read("one-host") == read("out"), "{file} differs");
    }
    let trace = std::fs::read_to_string(tmp.path().join("out/trace.jsonl")).unwrap();
    assert!(trace.contains("displaced by (0.128000, -0.031000) km"), "the scripted current did not act");
    nothing_left(&h);
}

/// Runs a long default scenario in lock step (one episode in flight, so
/// it lasts tens of seconds) with auv:2 across the bridge, does `break_it`
/// once the far federate has played for a while, and checks that the run
/// fails (exit 1) naming the link, and that nothing is left on either host.
fn fails_naming_the_link(break_it: impl FnOnce(&Hosts, u32)) {
    let tmp = tempfile::tempdir().unwrap();
    let Some(h) = Hosts::new(tmp.path()) else { return };
    let text = std::fs::read_to_string(default_scenario()).unwrap();
    let plan = repo().join("configs/table1.plan");
    let text = text
        .replace("episodes = 20", "episodes = 2000")
        .replace("file = \"table1.plan\"", &format!("file = {:?}", plan.to_string_lossy()));
    let scenario = tmp.path().join("long.toml");
    std::fs::write(&scenario, text).unwrap();
    let mut serve = h.serve(None);
    let mut run = h.run(scenario.to_str().unwrap(), "auv:2", &["--in-flight", "1"]);
    let far = tmp.path().join("far").to_string_lossy().into_owned();
    let start = Instant::now();
    let session = loop {
        let federate = processes_mentioning(&far).into_iter().any(|p| cmdline(p).contains("--role"));
        let session = processes_mentioning(&far).into_iter().find(|p| cmdline(*p).contains("\0session\0"));
        if let (true, Some(s)) = (federate, session) {
            break s;
        }
        assert!(run.try_wait().unwrap().is_none(), "the run ended before the far federate started: {}", h.log("run"));
        assert!(start.elapsed() < HUNG, "the far federate never started: {}", h.log("serve"));
        std::thread::sleep(Duration::from_millis(20));
    };
    std::thread::sleep(Duration::from_millis(1500));
    assert!(run.try_wait().unwrap().is_none(), "the run ended before the link broke: {}", h.log("run"));
    break_it(&h, session);
    let code = wait(&mut run, "the bridged run");
    let err = h.log("run");
    assert_eq!(code, Some(1), "{err}");
    let line = format!("link to {} lost", h.endpoint());
    assert!(err.contains(&line) && err.contains("auv:2"), "expected `{line}` naming auv:2 in: {err}");
    assert_eq!(wait(&mut serve, "serve"), Some(1), "serve: {}", h.log("serve"));
    nothing_left(&h);
}

/// SIGKILL of the far session mid-run: its socket closes at once.
#[test]
fn killing_the_far_session_fails_the_run_naming_the_link() {
    fails_naming_the_link(|_, session| {
        Command::new("kill").args(["-9", &session.to_string()]).status().unwrap();
    });
}

/// The cable cut mid-run (the far end of the veth pair down): silence,
/// named within the bridge's 1 s, before the clock's 2 s round budget.
#[test]
fn cutting_the_link_fails_the_run_naming_the_link() {
    fails_naming_the_link(|h, _| ip(&["-n", &h.far, "link", "set", &h.far_dev, "down"]).unwrap());
}

fn cmdline(pid: u32) -> String {
    String::from_utf8_lossy(&std::fs::read(format!("/proc/{pid}/cmdline")).unwrap_or_default()).into_owned()
}

/// What a bridged role cannot do is refused by the bridge before any link
/// (exit 2, quoted by the launcher, which fails the run); an endpoint
/// nobody serves is named with the fix. No namespace needed.
#[test]
fn a_bridge_refuses_what_it_cannot_carry_and_names_an_unreachable_peer() {
    let tmp = tempfile::tempdir().unwrap();
    let connect = |ep: &str| format!("auv:2={} connect {ep}", bin_dir().join("auvsim-bridge").display());
    let cases: [(&[&str], &str, &str); 3] = [
        (&["--wait", "spin"], "tcp/127.0.0.1:9", "--wait spin: auv:2 runs on another host"),
        (&["--record", "auv:2"], "tcp/127.0.0.1:9", "--record auv:2: a role on another host"),
        (&[], "udp/127.0.0.1:9", "only tcp/HOST:PORT is supported"),
    ];
    for (i, (extra, ep, needle)) in cases.iter().enumerate() {
        let out = tmp.path().join(format!("refused-{i}"));
        let federate = connect(ep);
        let mut args = vec!["run", "configs/default.toml", "--out", out.to_str().unwrap(), "--quiet"];
        args.extend(["--federate", &federate]);
        args.extend_from_slice(extra);
        let o = Command::new(bin_dir().join("auvsim")).args(&args).current_dir(repo()).output().unwrap();
        let err = stderr(&o);
        assert_eq!(o.status.code(), Some(1), "{err}");
        assert!(err.contains("exited with status 2") && err.contains(needle), "expected `{needle}` in: {err}");
    }
    // The fault plan restarts the bridged role: refused before the run starts.
    let plan = repo().join("configs/table1.plan");
    let text = std::fs::read_to_string(default_scenario())
        .unwrap()
        .replace("file = \"table1.plan\"", &format!("file = {:?}", plan.to_string_lossy()));
    let restart = tmp.path().join("restart.toml");
    std::fs::write(&restart, format!("{text}\n[[faults]]\ntarget = \"auv:2\"\nkind = \"restart\"\nat = \"700s\"\n"))
        .unwrap();
    let out = tmp.path().join("restart");
    let federate = connect("tcp/127.0.0.1:9");
    let args = ["run", restart.to_str().unwrap(), "--out", out.to_str().unwrap(), "--quiet", "--federate", &federate];
    let o = Command::new(bin_dir().join("auvsim")).args(args).current_dir(repo()).output().unwrap();
    let err = stderr(&o);
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert!(err.contains("exited with status 2") && err.contains("cannot be restarted by the fault plan"), "{err}");
    // Nobody listens on port 9 of loopback: named within the bridge's 10 s.
    let out = tmp.path().join("unreachable");
    let federate = connect("tcp/127.0.0.1:9");
    let args = ["run", "configs/default.toml", "--out", out.to_str().unwrap(), "--quiet", "--federate", &federate];
    let o = Command::new(bin_dir().join("auvsim")).args(args).current_dir(repo()).output().unwrap();
    let err = stderr(&o);
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert!(err.contains("cannot reach the bridge at tcp/127.0.0.1:9"), "{err}");
    assert!(!err.contains(".rs:"), "zenoh's source paths leaked into the message: {err}");
}

/// The far federate dies at once (the far host's command is `false`): the
/// run fails (exit 1) naming the far side of the link, and nothing is left.
#[test]
fn a_far_federate_that_dies_is_named_across_the_link() {
    let tmp = tempfile::tempdir().unwrap();
    let Some(h) = Hosts::new(tmp.path()) else { return };
    let mut serve = h.serve(Some("false"));
    let mut run = h.run(&default_scenario(), "auv:2", &[]);
    let code = wait(&mut run, "the bridged run");
    let err = h.log("run");
    assert_eq!(code, Some(1), "{err}");
    let far = format!("on the far side of the link to {}", h.endpoint());
    assert!(err.contains(&far) && err.contains("auv:2 (false) exited"), "expected `{far}` in: {err}");
    assert_eq!(wait(&mut serve, "serve"), Some(1), "serve: {}", h.log("serve"));
    nothing_left(&h);
}

/// The fault plan acts on the clock's side or through the grant's
/// `delay_us`, so it works unchanged across the bridge: a satellite outage,
/// the kill of the bridged AUV itself (the run goes on without it; the far
/// session ends and is cleaned up), and a slow auv:2 with wifi drops give
/// the one-host bytes.
#[test]
fn fault_plans_give_the_one_host_bytes_across_the_bridge() {
    let tmp = tempfile::tempdir().unwrap();
    let Some(h) = Hosts::new(tmp.path()) else { return };
    let plan = repo().join("configs/table1.plan");
    let slow = std::fs::read_to_string(default_scenario())
        .unwrap()
        .replace("file = \"table1.plan\"", &format!("file = {:?}", plan.to_string_lossy()))
        + "\n[[faults]]\ntarget = \"auv:2\"\nkind = \"slow\"\nat = \"5000s\"\ndelay_ms = 2\n\
           \n[[faults]]\ntarget = \"wifi\"\nkind = \"drop\"\nprobability = 0.3\n";
    std::fs::write(tmp.path().join("slow-drop.toml"), slow).unwrap();
    let scenarios = [
        (repo().join("configs/faults/satellite-outage.toml"), 0),
        (repo().join("configs/faults/kill-auv2.toml"), 1),
        (tmp.path().join("slow-drop.toml"), 0),
    ];
    for (scenario, serve_code) in scenarios {
        let scenario = scenario.to_string_lossy().into_owned();
        let _ = std::fs::remove_dir_all(tmp.path().join("out"));
        let one = tmp.path().join("one-host");
        let _ = std::fs::remove_dir_all(&one);
        one_host(&scenario, &one);
        let mut serve = h.serve(None);
        let mut run = h.run(&scenario, "auv:2", &[]);
        let code = wait(&mut run, "the bridged run");
        assert_eq!(code, Some(0), "{scenario}: {}\nserve: {}", h.log("run"), h.log("serve"));
        assert_eq!(wait(&mut serve, "serve"), Some(serve_code), "{scenario}: {}", h.log("serve"));
        for file in ["episodes.csv", "trace.jsonl"] {
            let read = |d: &str| std::fs::read(tmp.path().join(d).join(file)).unwrap();
            assert!(read("one-host") == read("out"), "{scenario}: {file} differs");
        }
        nothing_left(&h);
    }
}
