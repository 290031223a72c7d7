//! The crates' dependency arrows are the architecture (ARCHITECTURE.md):
//! the model core builds with no transport, plotting or CLI crate, and its
//! source never reads the OS clock or starts threads or processes.

use std::process::Command;

/// The crates `auvsim-core`'s normal dependency tree must not contain.
const FORBIDDEN_IN_CORE: [&str; 10] = [
    "iceoryx2",
    "plotters",
    "rayon",
    "clap",
    "indicatif",
    "ctrlc",
    "signal-hook",
    "tempfile",
    "tracing-subscriber",
    "auvsim-ipc",
];

fn tree(package: &str) -> Vec<String> {
    let cargo = std::env::var("CARGO").unwrap_or_else(|_| "cargo".into());
    let out = Command::new(cargo)
        .args(["tree", "--offline", "-p", package, "-e", "normal", "--prefix", "none", "--format", "{p}"])
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .output()
        .expect("cargo tree");
    assert!(out.status.success(), "cargo tree failed: {}", String::from_utf8_lossy(&out.stderr));
    // Each line: `name vX.Y.Z (path)`; keep the names.
    String::from_utf8_lossy(&out.stdout)
        .lines()
        .filter_map(|l| l.split_whitespace().next().map(str::to_string))
        .collect()
}

#[test]
fn the_model_core_depends_on_no_transport_plotting_or_cli_crate() {
    let deps = tree("auvsim-core");
    assert!(deps.iter().any(|d| d == "serde"), "the tree was read: {deps:?}");
    for bad in FORBIDDEN_IN_CORE {
        assert!(!deps.iter().any(|d| d == bad), "auvsim-core depends on {bad}: {deps:?}");
    }
    // The transports and the plots sit on the core, never on each other.
    let inproc = tree("auvsim-inproc");
    assert!(!inproc.iter().any(|d| d == "iceoryx2" || d == "auvsim-ipc" || d == "plotters"), "{inproc:?}");
    let ipc = tree("auvsim-ipc");
    assert!(!ipc.iter().any(|d| d == "rayon" || d == "auvsim-inproc" || d == "plotters"), "{ipc:?}");
    let plots = tree("auvsim-plots");
    assert!(!plots.iter().any(|d| d == "iceoryx2" || d == "rayon" || d == "clap"), "{plots:?}");
}

#[test]
fn the_model_core_never_reads_the_os_clock_or_starts_threads() {
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("shared/core/src");
    let mut files = vec![root];
    let mut checked = 0;
    while let Some(p) = files.pop() {
        if p.is_dir() {
            files.extend(std::fs::read_dir(&p).unwrap().map(|e| e.unwrap().path()));
            continue;
        }
        let text = std::fs::read_to_string(&p).unwrap();
        checked += 1;
        for needle in
            ["Instant::now", "SystemTime", "std::thread", "std::process::Command", "std::net", "thread::sleep"]
        {
            assert!(!text.contains(needle), "{} uses {needle}", p.display());
        }
    }
    assert!(checked > 20, "read the core's sources ({checked} files)");
}
