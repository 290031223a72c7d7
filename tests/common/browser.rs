//! Headless chromium for the page tests (Debian's `chromium`).

use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

/// The browser, or `None` after saying the test is skipped; with
/// `AUVSIM_REQUIRE_CHROMIUM=1` (set by `.ci/run`, which installs it) a
/// missing browser fails the test instead.
pub fn chromium_or_skip(test: &str) -> Option<PathBuf> {
    let found = chromium();
    if found.is_none() {
        if std::env::var("AUVSIM_REQUIRE_CHROMIUM").is_ok_and(|v| v == "1") {
            panic!("chromium is required (AUVSIM_REQUIRE_CHROMIUM=1) but not installed: apt-get install -y chromium");
        }
        eprintln!("SKIPPED {test}: chromium is not installed (apt-get install -y chromium)");
    }
    found
}

pub fn chromium() -> Option<PathBuf> {
    let candidates = ["/usr/bin/chromium", "/usr/bin/chromium-browser", "/snap/bin/chromium"];
    candidates.iter().map(PathBuf::from).find(|p| p.exists())
}

/// Runs headless chromium on `url` with `mode` (`--dump-dom` or
/// `--screenshot=…`), a fresh profile, nothing from the network; returns stdout.
pub fn headless(browser: &Path, url: &str, mode: &str) -> String {
    headless_with(browser, url, &[mode])
}

/// [`headless`] with any further arguments (`--virtual-time-budget=MS` …).
pub fn headless_with(browser: &Path, url: &str, extra: &[&str]) -> String {
    let profile = tempfile::tempdir().unwrap();
    let mut child = Command::new(browser)
        .args([
            "--headless",
            "--no-sandbox",
            "--disable-gpu",
            "--disable-quic",
            "--no-first-run",
            "--disable-background-networking",
            "--disable-component-update",
            "--disable-sync",
            "--hide-scrollbars",
            "--window-size=1400,1000",
        ])
        .arg(format!("--user-data-dir={}", profile.path().display()))
        .args(extra)
        .arg(url)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("start chromium");
    // Read stdout on a thread so a large DOM cannot block the browser.
    let mut stdout = child.stdout.take().unwrap();
    let reader = std::thread::spawn(move || {
        let mut s = String::new();
        std::io::Read::read_to_string(&mut stdout, &mut s).map(|_| s)
    });
    let started = Instant::now();
    loop {
        if child.try_wait().unwrap().is_some() {
            break;
        }
        if started.elapsed() > Duration::from_secs(120) {
            let _ = child.kill();
            let _ = child.wait();
            panic!("chromium did not finish within 120 s on {url}");
        }
        std::thread::sleep(Duration::from_millis(50));
    }
    reader.join().unwrap().unwrap()
}

/// The page's `#test-summary` after loading `url`.
pub fn summary_of(browser: &Path, url: &str) -> serde_json::Value {
    summary_of_with(browser, url, &[])
}

/// [`summary_of`] with further browser arguments.
pub fn summary_of_with(browser: &Path, url: &str, extra: &[&str]) -> serde_json::Value {
    let mut args = vec!["--dump-dom"];
    args.extend_from_slice(extra);
    let dom = headless_with(browser, url, &args);
    let start = dom.find("<pre id=\"test-summary\">").unwrap_or_else(|| panic!("no #test-summary in the DOM of {url}"));
    let rest = &dom[start + "<pre id=\"test-summary\">".len()..];
    let json = &rest[..rest.find("</pre>").unwrap()];
    let json = json.replace("&quot;", "\"").replace("&lt;", "<").replace("&gt;", ">").replace("&amp;", "&");
    serde_json::from_str(&json).unwrap_or_else(|e| panic!("#test-summary is not JSON ({e}): {json}"))
}
