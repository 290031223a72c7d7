//! The out folder: atomic result files.

#[test]
fn write_atomic_never_shows_half_a_file_even_with_concurrent_writers() {
    use auvsim::launch::output::write_atomic;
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
