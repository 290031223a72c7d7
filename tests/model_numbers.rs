//! MODEL.md §8: the worked numbers, exactly (to 0.01 s), in process.
//! (tests/cosim.rs checks the same rows through the iceoryx2 co-sim.)

mod common;
use common::*;

fn assert_extra(text: &str, expected_extra: f64) {
    let extra = inproc_completion(text) - exact_baseline_s();
    assert!((extra - expected_extra).abs() < 0.01, "expected extra {expected_extra} s, got {extra} s for\n{text}");
}

#[test]
fn zero_current_completes_at_33166_6() {
    let t = inproc_completion("");
    assert!((t - BASELINE_S).abs() < 0.05, "{t}");
    assert!((t - exact_baseline_s()).abs() < 1e-6, "{t}");
}

#[test]
fn eq5_one_displaced_auv_with_r_satellite() {
    let rows = [
        (100.0, 900.0),
        (299.0, 900.0),
        (450.0, 450.0 + 600.0),
        (599.0, 599.0 + 600.0),
        (650.0, 650.0 + 1200.0 + 300.0 - 3.0),
        (899.0, 899.0 + 1200.0 + 300.0 - 3.0),
        (900.0, 1800.0),
        (1200.0, 1800.0),
    ];
    for (t1, extra) in rows {
        assert_extra(&displaced(0.0, t1 * V, &["R-SATELLITE"]), extra);
    }
}

#[test]
fn eq6_both_displaced_with_r_satellite() {
    let rows = [((100.0, 200.0), 800.0), ((150.0, 400.0), 1000.0), ((100.0, 500.0), 1997.0), ((100.0, 1000.0), 1600.0)];
    for ((t1, t2), extra) in rows {
        assert_extra(&displaced(t1 * V, -t2 * V, &["R-SATELLITE"]), extra);
    }
}

#[test]
fn r_goto_costs_exactly_the_way_back() {
    for t1 in [100.0, 200.0, 300.0] {
        assert_extra(&displaced(0.0, t1 * V, &["R-GOTO", "R-SATELLITE"]), t1);
    }
}
