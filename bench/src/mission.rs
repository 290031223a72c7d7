//! `bench --mission`: what seeing the mission costs (the trace, `tracks.csv`,
//! the mission map and `replay.html`), as a user meets it: the launcher's
//! wall time with and without, alternating in one run, on the default
//! `./run.sh` and on the whole reproduction (`experiment all` in process,
//! where tracks are off unless `--tracks N`).

use auvsim_launch::failed;
use auvsim_launch::Failure;
use std::path::Path;
use std::process::Command;
use std::sync::atomic::AtomicBool;
use std::sync::Arc;

const REPEATS: usize = 3;

/// What the reproduction traces when asked: the first episode of every cell.
const TRACKS: &str = "1";

pub fn run(dir: &Path, interrupted: &Arc<AtomicBool>) -> Result<(), Failure> {
    let auvsim = auvsim_launch::supervisor::own_bin_dir().join("auvsim");
    let variants: [(&str, &str, Vec<&str>); 4] = [
        ("run", "without", vec!["run", "--no-trace"]),
        ("run", "with", vec!["run"]),
        ("reproduction", "without", vec!["experiment", "all", "--transport", "inproc"]),
        ("reproduction", "with", vec!["experiment", "all", "--transport", "inproc", "--tracks", TRACKS]),
    ];
    let mut rows = Vec::new();
    for rep in 0..REPEATS {
        for (job, mission, args) in &variants {
            if auvsim_launch::signals::Stop::received(interrupted).is_some() {
                return Err(failed("interrupted"));
            }
            let out = dir.join(format!("{job}-{mission}-{rep}"));
            let t0 = std::time::Instant::now();
            let o = Command::new(&auvsim)
                .args(args)
                .args(["--quiet", "--out"])
                .arg(&out)
                .output()
                .map_err(|e| failed(format!("cannot start {}: {e}", auvsim.display())))?;
            let wall = t0.elapsed().as_secs_f64();
            if !o.status.success() {
                return Err(failed(format!(
                    "auvsim {} failed: {}",
                    args.join(" "),
                    String::from_utf8_lossy(&o.stderr).trim()
                )));
            }
            let size = |name: &str| -> u64 { walk_size(&out, name) };
            let row = serde_json::json!({
                "job": job, "mission": mission, "repeat": rep, "wall_s": wall,
                "tracks_csv_bytes": size("tracks.csv"), "replay_html_bytes": size("replay.html"),
                "trace_jsonl_bytes": size("trace.jsonl"),
            });
            eprintln!("{job:>12} {mission:>7} mission files #{rep}: {wall:.2} s");
            rows.push(row);
            // Keep the disk small: only the last repeat's folders stay.
            if rep + 1 < REPEATS {
                let _ = std::fs::remove_dir_all(&out);
            }
        }
    }
    let path = dir.join("mission.json");
    std::fs::write(&path, auvsim_launch::stamp::json_rows(&rows))
        .map_err(|e| failed(format!("cannot write {}: {e}", path.display())))?;
    println!("{}", path.display());
    Ok(())
}

/// Total bytes of the files called `name` under `dir`.
fn walk_size(dir: &Path, name: &str) -> u64 {
    let Ok(entries) = std::fs::read_dir(dir) else { return 0 };
    entries
        .flatten()
        .map(|e| {
            let p = e.path();
            if p.is_dir() {
                walk_size(&p, name)
            } else if e.file_name() == name {
                e.metadata().map(|m| m.len()).unwrap_or(0)
            } else {
                0
            }
        })
        .sum()
}
