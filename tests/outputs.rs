//! The out folder: atomic result files, one writer per folder and per
//! iceoryx2 prefix, merges that never overwrite, unwritable folders refused
//! up front, and `auvsim recover` after a SIGKILLed launcher.

mod common;
use common::*;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

const FIG7: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/configs/experiments/fig7-wifi-range.toml");

/// Every file below `dir` with its bytes, to check a folder is untouched.
fn snapshot(dir: &Path) -> Vec<(PathBuf, Vec<u8>)> {
    let mut out = Vec::new();
    let mut stack = vec![dir.to_path_buf()];
    while let Some(d) = stack.pop() {
        for e in std::fs::read_dir(&d).unwrap().flatten() {
            let p = e.path();
            if p.is_dir() {
                stack.push(p);
            } else {
                out.push((p.strip_prefix(dir).unwrap().to_path_buf(), std::fs::read(&p).unwrap()));
            }
        }
    }
    out.sort();
    out
}

fn spawn(args: &[&str]) -> Child {
    Command::new(bin_dir().join("auvsim")).args(args).stdout(Stdio::piped()).stderr(Stdio::piped()).spawn().unwrap()
}

#[test]
fn write_atomic_never_shows_half_a_file_even_with_concurrent_writers() {
    use auvsim_launch::files::write_atomic;
    let tmp = tempfile::tempdir().unwrap();
    let path = tmp.path().join("summary.json");
    // Payloads of different sizes, each a single repeated byte: a torn or
    // mixed file is easy to spot.
    let payload = |k: usize| vec![b'a' + k as u8; 4096 * (k + 1) * 7];
    let stop = std::sync::atomic::AtomicBool::new(false);
    std::thread::scope(|s| {
        let reader = s.spawn(|| {
            let mut seen = 0;
            while !stop.load(std::sync::atomic::Ordering::SeqCst) {
                if let Ok(bytes) = std::fs::read(&path) {
                    let k = (bytes.first().copied().unwrap_or(b'?') - b'a') as usize;
                    assert!(k < 8 && bytes == payload(k), "a reader saw half a file ({} bytes)", bytes.len());
                    seen += 1;
                }
            }
            seen
        });
        let writers: Vec<_> = (0..8)
            .map(|k| {
                let path = &path;
                s.spawn(move || (0..40).map(|_| write_atomic(path, &payload(k))).collect::<Result<Vec<_>, _>>())
            })
            .collect();
        let results: Vec<_> = writers.into_iter().map(|w| w.join()).collect();
        // Stop the reader before judging, so a failure cannot hang the test.
        stop.store(true, std::sync::atomic::Ordering::SeqCst);
        let seen = reader.join();
        for r in results {
            r.unwrap().expect("every writer succeeds");
        }
        assert!(seen.unwrap() > 0);
    });
    let last = std::fs::read(&path).unwrap();
    assert!((0..8).any(|k| last == payload(k)));
    // No temporary file is left next to it.
    let names: Vec<String> =
        std::fs::read_dir(tmp.path()).unwrap().map(|e| e.unwrap().file_name().to_string_lossy().into_owned()).collect();
    assert_eq!(names, ["summary.json"]);
    // Readable like a file written with std::fs::write (the umask decides).
    use std::os::unix::fs::PermissionsExt;
    let plain = tmp.path().join("plain");
    std::fs::write(&plain, b"x").unwrap();
    assert_eq!(
        std::fs::metadata(&path).unwrap().permissions().mode() & 0o777,
        std::fs::metadata(&plain).unwrap().permissions().mode() & 0o777
    );
}

#[test]
fn resume_refuses_a_cell_file_it_cannot_read_and_names_it() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("exp");
    let o = auvsim(&[
        "experiment",
        FIG7,
        "--runs",
        "2",
        "--transport",
        "inproc",
        "--quiet",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let cell = out.join("cells/00003.json");
    let full = std::fs::read(&cell).unwrap();
    for (what, bytes) in [("empty", &full[..0]), ("half", &full[..full.len() / 2])] {
        std::fs::write(&cell, bytes).unwrap();
        let before = snapshot(&out);
        let o = auvsim(&[
            "experiment",
            FIG7,
            "--runs",
            "2",
            "--transport",
            "inproc",
            "--quiet",
            "--resume",
            "--out",
            out.to_str().unwrap(),
        ]);
        assert_refused(&o, &["--resume", "cells/00003.json"]);
        assert_eq!(snapshot(&out), before, "{what}: nothing may be written");
    }
    // A cell file whose content is another cell's is refused too.
    std::fs::write(&cell, std::fs::read(out.join("cells/00004.json")).unwrap()).unwrap();
    let o = auvsim(&[
        "experiment",
        FIG7,
        "--runs",
        "2",
        "--transport",
        "inproc",
        "--resume",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert_refused(&o, &["cells/00003.json", "cell 4"]);
}

#[test]
fn two_runs_started_at_once_into_one_folder_one_wins_the_other_is_refused() {
    let tmp = tempfile::tempdir().unwrap();
    for round in 0..4 {
        let out = tmp.path().join(format!("out{round}"));
        let args = [
            "run",
            "--transport",
            "inproc",
            "--threads",
            "1",
            "--episodes",
            "30000",
            "--no-trace",
            "--quiet",
            "--out",
            out.to_str().unwrap(),
        ];
        let (a, b) = (spawn(&args), spawn(&args));
        let pids = [a.id(), b.id()];
        let outs = [a.wait_with_output().unwrap(), b.wait_with_output().unwrap()];
        let winners: Vec<usize> = (0..2).filter(|i| outs[*i].status.success()).collect();
        assert_eq!(winners.len(), 1, "round {round}: exactly one run may write the folder: {:?}", outs);
        let (w, l) = (winners[0], 1 - winners[0]);
        assert_refused(
            &outs[l],
            &[&format!("--out {}: another auvsim run (pid {}) is writing into this folder", out.display(), pids[w])],
        );
        assert_eq!(summary(&out)["episodes"], 30000);
        assert_eq!(completions(&out).len(), 30000);
    }
    // The same for experiments.
    let out = tmp.path().join("exp");
    let args = [
        "experiment",
        FIG7,
        "--runs",
        "400",
        "--transport",
        "inproc",
        "--threads",
        "1",
        "--quiet",
        "--out",
        out.to_str().unwrap(),
    ];
    let (a, b) = (spawn(&args), spawn(&args));
    let outs = [a.wait_with_output().unwrap(), b.wait_with_output().unwrap()];
    let winners = outs.iter().filter(|o| o.status.success()).count();
    assert_eq!(winners, 1, "{outs:?}");
    let loser = outs.iter().find(|o| !o.status.success()).unwrap();
    assert_refused(
        loser,
        &[&format!("--out {}: another auvsim run (pid", out.display()), "is writing into this folder"],
    );
    assert_eq!(std::fs::read_to_string(out.join("summary.csv")).unwrap().lines().count(), 1 + 80);
}

#[test]
fn two_cosims_with_one_prefix_the_second_is_refused() {
    let tmp = tempfile::tempdir().unwrap();
    let prefix = format!("auvsimtest_prefixlock_{}_", std::process::id());
    let lock = std::env::temp_dir().join(format!("auvsim-prefix-{prefix}.lock"));
    for round in 0..3 {
        let out = |k: usize| tmp.path().join(format!("r{round}-{k}"));
        let args = |k: usize| -> Vec<String> {
            ["run", "--episodes", "10000", "--no-trace", "--quiet", "--prefix", &prefix, "--out"]
                .iter()
                .map(|s| s.to_string())
                .chain([out(k).display().to_string()])
                .collect()
        };
        let a: Vec<String> = args(0);
        let b: Vec<String> = args(1);
        let ca = spawn(&a.iter().map(String::as_str).collect::<Vec<_>>());
        let cb = spawn(&b.iter().map(String::as_str).collect::<Vec<_>>());
        let outs = [ca.wait_with_output().unwrap(), cb.wait_with_output().unwrap()];
        let winners: Vec<usize> = (0..2).filter(|i| outs[*i].status.success()).collect();
        assert_eq!(winners.len(), 1, "round {round}: {outs:?}");
        let (w, l) = (winners[0], 1 - winners[0]);
        assert_refused(&outs[l], &[&format!("iceoryx2 prefix `{prefix}` is in use by another co-sim")]);
        assert!(!out(l).exists(), "round {round}: the refused run wrote nothing");
        assert_eq!(summary(&out(w))["episodes"], 10000);
        assert!(!lock.exists(), "the prefix's lock file is removed at the end");
        assert_eq!(auvsim_ipc::cleanup::files_with_prefix(&prefix), Vec::<PathBuf>::new());
    }
}

#[test]
fn merge_never_writes_into_a_shard_or_a_folder_that_holds_anything() {
    let tmp = tempfile::tempdir().unwrap();
    let d = |n: &str| tmp.path().join(n);
    for (name, shard) in [("s0", "0/2"), ("s1", "1/2")] {
        let o = auvsim(&[
            "experiment",
            FIG7,
            "--runs",
            "2",
            "--transport",
            "inproc",
            "--quiet",
            "--shard",
            shard,
            "--out",
            d(name).to_str().unwrap(),
        ]);
        assert!(o.status.success(), "{}", stderr(&o));
    }
    std::fs::create_dir(d("busy")).unwrap();
    std::fs::write(d("busy/notes.txt"), "mine").unwrap();
    let before = [snapshot(&d("s0")), snapshot(&d("s1")), snapshot(&d("busy"))];
    let (s0, s1) = (d("s0").display().to_string(), d("s1").display().to_string());
    let inside = d("s1/merged").display().to_string();
    let parent = tmp.path().display().to_string();
    let busy = d("busy").display().to_string();
    let dotted = format!("{}/../{}/s0", parent, tmp.path().file_name().unwrap().to_string_lossy());
    for out in [&s0, &s1, &inside, &parent, &busy, &dotted] {
        let o = auvsim(&["merge", &s0, &s1, "--out", out]);
        assert_refused(&o, &[&format!("--out {out}")]);
    }
    assert_eq!([snapshot(&d("s0")), snapshot(&d("s1")), snapshot(&d("busy"))], before, "inputs untouched");
    assert!(!d("s1/merged").exists());
    // A fresh folder, or an empty one, is fine.
    std::fs::create_dir(d("empty")).unwrap();
    for out in [d("fresh"), d("empty")] {
        let o = auvsim(&["merge", &s0, &s1, "--out", out.to_str().unwrap()]);
        assert!(o.status.success(), "{}", stderr(&o));
        assert_eq!(std::fs::read_to_string(out.join("summary.csv")).unwrap().lines().count(), 1 + 80);
    }
}

#[test]
fn an_out_folder_that_cannot_be_written_is_refused_before_running() {
    let tmp = tempfile::tempdir().unwrap();
    let mut folders = vec![PathBuf::from("/proc")];
    // Without root, a read-only folder does stop writes: test it as well.
    let ro = tmp.path().join("ro");
    std::fs::create_dir(&ro).unwrap();
    use std::os::unix::fs::PermissionsExt;
    std::fs::set_permissions(&ro, std::fs::Permissions::from_mode(0o555)).unwrap();
    if std::fs::File::create(ro.join("probe")).is_err() {
        folders.push(ro.clone());
    }
    for dir in &folders {
        let out = dir.to_str().unwrap();
        let started = Instant::now();
        let o = auvsim(&["run", "--episodes", "2000", "--out", out]);
        assert_refused(&o, &[&format!("--out {out}")]);
        assert!(!stderr(&o).contains("partial results"), "refused before running: {}", stderr(&o));
        assert!(started.elapsed() < DETECTION, "refused at once");
        let o = auvsim(&["experiment", FIG7, "--runs", "2", "--transport", "inproc", "--out", out]);
        assert_refused(&o, &[&format!("--out {out}")]);
    }
    std::fs::set_permissions(&ro, std::fs::Permissions::from_mode(0o755)).unwrap();
}

#[test]
fn recover_rebuilds_the_results_of_a_run_whose_launcher_was_killed() {
    let run = LongRun::start("recover", &[]);
    run.wait_for_episodes(3);
    let out = run.out.to_str().unwrap().to_string();
    // While the run goes, its folder is refused.
    let busy = auvsim(&["recover", &out]);
    assert_refused(&busy, &[&out, "another auvsim run (pid"]);

    let mut run = run;
    let mut launcher = run.launcher.take().unwrap();
    assert!(Command::new("kill").args(["-9", &launcher.id().to_string()]).status().unwrap().success());
    launcher.wait().unwrap();
    // The children notice the launcher is gone and end by themselves.
    let start = Instant::now();
    while !processes_mentioning(&run.prefix).is_empty() {
        assert!(start.elapsed() < Duration::from_secs(10), "processes of the killed run are left");
        std::thread::sleep(Duration::from_millis(50));
    }
    assert!(!run.out.join("summary.json").exists());
    let o = auvsim(&["recover", &out]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    let s = summary(&run.out);
    assert_eq!(s["complete"], false);
    assert_eq!(s["reason"], "recovered from part files: the launcher ended before writing the results");
    let episodes = s["episodes"].as_u64().unwrap();
    assert!(episodes >= 1, "{s}");
    assert_eq!(completions(&run.out).len() as u64, episodes);
    assert!(run.out.join("timing.json").exists());
    // Once recovered, the folder holds a run.
    assert_refused(&auvsim(&["recover", &out]), &[&out, "summary.json"]);
    // What the killed launcher could not remove (the clock's files, the prefix's lock file).
    auvsim_ipc::cleanup::remove_prefix_files(&run.prefix);
    let _ = std::fs::remove_file(std::env::temp_dir().join(format!("auvsim-prefix-{}.lock", run.prefix)));
}

#[test]
fn recover_refuses_folders_that_are_not_a_killed_run() {
    let tmp = tempfile::tempdir().unwrap();
    let empty = tmp.path().join("empty");
    std::fs::create_dir(&empty).unwrap();
    let e = empty.to_str().unwrap();
    assert_refused(&auvsim(&["recover", e]), &[e, "campaign.json"]);
    assert_eq!(std::fs::read_dir(&empty).unwrap().count(), 0, "nothing written");
    // An in-process run has no parts/.
    let done = tmp.path().join("done");
    let o = auvsim(&["run", "--transport", "inproc", "--episodes", "2", "--quiet", "--out", done.to_str().unwrap()]);
    assert!(o.status.success());
    let d = done.to_str().unwrap();
    assert_refused(&auvsim(&["recover", d]), &[d, "summary.json"]);
    std::fs::remove_file(done.join("summary.json")).unwrap();
    assert_refused(&auvsim(&["recover", d]), &[d, "parts"]);
    let missing = tmp.path().join("nowhere");
    let m = missing.to_str().unwrap();
    assert_refused(&auvsim(&["recover", m]), &[m]);
}
