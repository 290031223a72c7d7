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

/// A module of a crate: its path below the crate root and its files.
struct Module {
    path: Vec<String>,
    text: String,
}

/// Every `.rs` file of `src` as the module it defines (`a/b.rs` and
/// `a/b/mod.rs` are `a::b`; `lib.rs` and `main.rs` the root), comments out.
fn modules(src: &std::path::Path) -> Vec<Module> {
    let mut out = Vec::new();
    let mut dirs = vec![src.to_path_buf()];
    while let Some(d) = dirs.pop() {
        for e in std::fs::read_dir(&d).unwrap() {
            let p = e.unwrap().path();
            if p.is_dir() {
                dirs.push(p);
                continue;
            }
            if p.extension().is_none_or(|x| x != "rs") {
                continue;
            }
            let rel = p.strip_prefix(src).unwrap().with_extension("");
            let mut path: Vec<String> = rel.iter().map(|c| c.to_string_lossy().into_owned()).collect();
            if matches!(path.last().map(String::as_str), Some("mod" | "lib" | "main")) {
                path.pop();
            }
            let text = std::fs::read_to_string(&p).unwrap();
            // Line comments (doc links included) name no dependency.
            let text: String = text.lines().map(|l| l.split("//").next().unwrap_or("")).collect::<Vec<_>>().join("\n");
            out.push(Module { path, text });
        }
    }
    out
}

/// The module paths `text` (the file of module `me`) refers to, resolved
/// from `crate::`, `super::` and `self::`; brace groups give each name.
fn references(me: &[String], text: &str) -> Vec<Vec<String>> {
    let mut out = Vec::new();
    let ident = |s: &str| s.chars().take_while(|c| c.is_alphanumeric() || *c == '_').collect::<String>();
    for (start, _) in text.match_indices("::") {
        // The path this `::` belongs to, from its first segment.
        let before = &text[..start];
        let head_start = before.rfind(|c: char| !(c.is_alphanumeric() || c == '_' || c == ':')).map_or(0, |i| i + 1);
        let path_text = &text[head_start..];
        if !(path_text.starts_with("crate::") || path_text.starts_with("super::") || path_text.starts_with("self::"))
            || head_start + path_text.find("::").unwrap() != start
        {
            continue; // only at the path's first `::`
        }
        let mut base: Vec<String> = Vec::new();
        let mut rest = path_text;
        loop {
            if let Some(r) = rest.strip_prefix("crate::") {
                base.clear();
                rest = r;
            } else if let Some(r) = rest.strip_prefix("super::") {
                if base.is_empty() && rest.len() == path_text.len() {
                    base = me.to_vec();
                }
                base.pop();
                rest = r;
            } else if let Some(r) = rest.strip_prefix("self::") {
                if base.is_empty() {
                    base = me.to_vec();
                }
                rest = r;
            } else {
                break;
            }
        }
        let mut names = Vec::new();
        if let Some(group) = rest.strip_prefix('{') {
            let group = &group[..group.find('}').unwrap_or(group.len())];
            names.extend(
                group
                    .split(',')
                    .map(|s| s.trim())
                    .map(|s| s.split("::").map(ident).filter(|x| !x.is_empty()).collect::<Vec<_>>()),
            );
        } else {
            let mut segs = Vec::new();
            let mut r = rest;
            loop {
                let id = ident(r);
                if id.is_empty() {
                    break;
                }
                r = &r[id.len()..];
                segs.push(id);
                match r.strip_prefix("::") {
                    Some(next) if !next.starts_with('{') => r = next,
                    _ => break,
                }
            }
            names.push(segs);
        }
        for n in names {
            let mut full = base.clone();
            full.extend(n);
            out.push(full);
        }
    }
    out
}

/// The module cycles among siblings anywhere in the crate at `src`: at
/// every level, an arrow from child A to child B when a file of A names
/// something of B; a strongly connected set of two or more is a cycle.
fn module_cycles(src: &std::path::Path) -> Vec<String> {
    use std::collections::{BTreeMap, BTreeSet};
    let mods = modules(src);
    let known: BTreeSet<Vec<String>> = mods.iter().map(|m| m.path.clone()).collect();
    // (parent, child a) -> children b
    let mut arrows: BTreeMap<(Vec<String>, String), BTreeSet<String>> = BTreeMap::new();
    for m in &mods {
        for r in references(&m.path, &m.text) {
            let common = m.path.iter().zip(&r).take_while(|(a, b)| a == b).count();
            if common >= m.path.len() || common >= r.len() {
                continue; // itself, an ancestor or a descendant
            }
            let parent = m.path[..common].to_vec();
            let mut b = parent.clone();
            b.push(r[common].clone());
            if known.contains(&b) {
                arrows.entry((parent, m.path[common].clone())).or_default().insert(r[common].clone());
            }
        }
    }
    // Reachability within each parent: a cycle is a pair that reach each other.
    let mut cycles = Vec::new();
    let parents: BTreeSet<Vec<String>> = arrows.keys().map(|(p, _)| p.clone()).collect();
    for p in parents {
        let next = |a: &String| arrows.get(&(p.clone(), a.clone())).cloned().unwrap_or_default();
        let nodes: BTreeSet<String> = arrows.keys().filter(|(q, _)| *q == p).map(|(_, a)| a.clone()).collect();
        for a in &nodes {
            let mut seen = BTreeSet::new();
            let mut stack: Vec<(String, Vec<String>)> = vec![(a.clone(), vec![a.clone()])];
            while let Some((x, route)) = stack.pop() {
                for y in next(&x) {
                    if y == *a {
                        let at = if p.is_empty() { "crate".to_string() } else { p.join("::") };
                        cycles.push(format!("{at}: {} -> {a}", route.join(" -> ")));
                    } else if seen.insert(y.clone()) {
                        let mut r = route.clone();
                        r.push(y.clone());
                        stack.push((y, r));
                    }
                }
            }
        }
    }
    cycles.sort();
    cycles.dedup();
    cycles
}

/// No module of any crate depends, through its siblings, on itself: each
/// crate's modules are layered (issue 25). The check reads every `crate::`,
/// `super::` and `self::` path of every file, at every level of nesting.
#[test]
fn no_crate_has_a_module_cycle() {
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR"));
    let crates = [
        "shared/core/src",
        "shared/ipc/src",
        "shared/launch/src",
        "shared/plots/src",
        "shared/inproc/src",
        "shared/bridge/src",
    ];
    let mut found = Vec::new();
    for c in crates.iter().chain(&["processes/src", "bench/src"]) {
        found.extend(module_cycles(&root.join(c)).into_iter().map(|x| format!("{c}: {x}")));
    }
    assert!(found.is_empty(), "module cycles:\n{}", found.join("\n"));
}

#[test]
fn the_cycle_check_finds_a_cycle_and_resolves_super() {
    let tmp = tempfile::tempdir().unwrap();
    let src = tmp.path();
    std::fs::create_dir(src.join("m")).unwrap();
    std::fs::write(src.join("lib.rs"), "pub mod a; pub mod b; pub mod m;").unwrap();
    std::fs::write(src.join("a.rs"), "use crate::b::thing;").unwrap();
    std::fs::write(src.join("b.rs"), "// crate::a::not_a_use\nuse crate::{m::x, c};").unwrap();
    std::fs::write(src.join("m/mod.rs"), "pub mod x; pub mod y;").unwrap();
    std::fs::write(src.join("m/x.rs"), "use super::y::Y;").unwrap();
    std::fs::write(src.join("m/y.rs"), "fn f() { super::super::c::g(); super::x::h() }").unwrap();
    std::fs::write(src.join("c.rs"), "").unwrap();
    let found = module_cycles(src);
    assert!(found.iter().any(|c| c == "m: x -> y -> x"), "{found:?}");
    assert!(!found.iter().any(|c| c.starts_with("crate:")), "a comment is not a use: {found:?}");
    // `super::super::c` from m::y is the crate's c: c naming m closes a cycle.
    std::fs::write(src.join("c.rs"), "use crate::m::y::Y;").unwrap();
    assert!(module_cycles(src).iter().any(|c| c == "crate: c -> m -> c"), "{:?}", module_cycles(src));
    std::fs::write(src.join("b.rs"), "use crate::a::back;").unwrap();
    assert!(module_cycles(src).iter().any(|c| c == "crate: a -> b -> a"), "{:?}", module_cycles(src));
}
