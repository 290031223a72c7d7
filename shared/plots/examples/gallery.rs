//! Renders every kind of figure this crate draws, from fixed inputs, into
//! one folder: `cargo run --release -p auvsim-plots --example gallery -- DIR`.
//!
//! Why: a change to the drawing code should show what it changes. Render
//! the gallery before and after and compare the files (`cmp`, or `diff` the
//! SVGs); the inputs cover the cases the figures treat apart (legend inside
//! and outside, log axes, coinciding series, empty figures, a one-point
//! series; timing with few, many and no processes; a mission map with
//! insets, a lost vehicle, policies, and one long enough to be thinned).

use auvsim_core::policy::PolicyKind;
use auvsim_core::timing::{LatencyHistogram, LatencyStats, ProcessTiming, TimingReport};
use auvsim_core::tracks::{merge_tracks, Mode, PlannedMission, Track, TrackActivity, TrackEvent, TrackPoint};
use auvsim_plots::mission_map::{self, MissionMap};
use auvsim_plots::{render, timing_plot, Figure, Scale, Series};
use rand::SeedableRng;
use rand_distr::{Distribution, LogNormal};
use std::path::Path;

fn main() -> anyhow::Result<()> {
    let dir = std::env::args().nth(1).ok_or_else(|| anyhow::anyhow!("usage: gallery DIR"))?;
    let dir = Path::new(&dir);
    std::fs::create_dir_all(dir)?;
    for (name, fig) in line_figures() {
        render(&fig, &dir.join(format!("{name}.png")), &dir.join(format!("{name}.svg")))?;
    }
    for (name, t) in timings() {
        timing_plot::render(&t, &dir.join(format!("{name}.png")), &dir.join(format!("{name}.svg")))?;
    }
    for (name, plan, points) in maps() {
        let map = MissionMap { title: format!("Mission map: {name}"), plan: &plan, points: &points };
        mission_map::render(&map, &dir.join(format!("{name}.png")), &dir.join(format!("{name}.svg")))?;
    }
    println!("{}", dir.display());
    Ok(())
}

/// A series of 13 points over 0..1800.
fn series(label: &str, f: impl Fn(f64) -> (f64, f64)) -> Series {
    let points = (0..=12)
        .map(|i| {
            let x = f64::from(i) * 150.0;
            let (mean, sd) = f(x);
            (x, mean, sd)
        })
        .collect();
    Series { label: label.into(), points }
}

fn figure(title: &str, series: Vec<Series>) -> Figure {
    Figure {
        title: title.into(),
        x_label: "satellite cost (s)".into(),
        y_label: "completion time (s)".into(),
        series,
        ..Default::default()
    }
}

fn line_figures() -> Vec<(&'static str, Figure)> {
    let basic = figure(
        "Three policies",
        vec![
            series("R-SATELLITE", |x| (34_000.0 + 3.0 * x, 300.0 + 0.4 * x)),
            series("R-GOTO", |_| (36_500.0, 800.0)),
            series("R-STAR-GOTO", |x| (37_800.0 - 0.2 * x, f64::NAN)),
        ],
    );
    let falling = figure(
        "Falling lines (legend upper right)",
        vec![series("a", |x| (10.0 - x / 200.0, 0.3)), series("b", |x| (9.0 - x / 250.0, 0.5))],
    );
    let many = figure(
        "Twelve series (legend outside)",
        (1..=12).map(|w| series(&format!("W = {} s", 30 * w), move |x| (f64::from(w) * 1e3 + x, 50.0))).collect(),
    );
    // So many that the legend's rows shrink below 24 px (its text too).
    let thirty = figure(
        "Thirty series (rows shrink)",
        (1..=30).map(|w| series(&format!("W = {w}"), move |x| (f64::from(w) * 1e3 + x, 50.0))).collect(),
    );
    // 32 series and the band note: 19 px rows, 11 px text (odd).
    let thirty_two = figure(
        "Thirty-two series (odd text size)",
        (1..=32).map(|w| series(&format!("W = {w}"), move |x| (f64::from(w) * 1e3 + x, 50.0))).collect(),
    );
    let coinciding = figure(
        "Coinciding series",
        vec![
            series("A", |x| (100.0 + x / 100.0, 1.0)),
            series("B", |x| (100.0 + x / 100.0 + 0.001, 1.0)),
            series("C", |x| (100.0 + x / 100.0, 1.0)),
            series("D", |x| (103.0 + x / 100.0, 1.0)),
        ],
    );
    let odd = figure(
        "One point, no data, NaN",
        vec![
            Series { label: "single".into(), points: vec![(5.0, 2.0, 0.5)] },
            Series { label: "empty".into(), points: vec![] },
            Series { label: "nan".into(), points: vec![(f64::NAN, 1.0, 1.0), (6.0, f64::INFINITY, 0.0)] },
            Series { label: "pair".into(), points: vec![(4.0, 1.0, 0.2), (6.0, 3.0, 0.2)] },
        ],
    );
    let log = Figure {
        title: "Log axes".into(),
        x_label: "vehicles".into(),
        y_label: "wall time (s)".into(),
        series: vec![
            Series { label: "ipc".into(), points: (1..=8).map(|k| (2f64.powi(k), 0.03 * 3f64.powi(k), 0.0)).collect() },
            Series {
                label: "inproc".into(),
                points: (1..=8).map(|k| (2f64.powi(k), 0.01 * 2.5f64.powi(k), 0.0)).collect(),
            },
        ],
        x_scale: Scale::Log2,
        y_scale: Scale::Log10,
    };
    let tiny = figure("Small values", vec![series("tiny", |x| (1e-5 * (1.0 + x / 900.0), 1e-6))]);
    vec![
        ("line-basic", basic),
        ("line-falling", falling),
        ("line-many", many),
        ("line-thirty", thirty),
        ("line-thirty-two", thirty_two),
        ("line-coinciding", coinciding),
        ("line-odd", odd),
        ("line-log", log),
        ("line-tiny", tiny),
        ("line-empty", figure("Nothing", vec![])),
    ]
}

/// `n` round latencies around 30 µs, every 50th one 20× slower.
fn latencies(n: usize) -> LatencyStats {
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(7);
    let body = LogNormal::new(30f64.ln(), 0.4).unwrap();
    let mut h = LatencyHistogram::default();
    for i in 0..n {
        h.add(body.sample(&mut rng) * if i % 50 == 0 { 20.0 } else { 1.0 });
    }
    h.stats()
}

/// The clock, the four services and `auvs` vehicles.
fn timing(auvs: usize, rounds: LatencyStats) -> TimingReport {
    let names = ["clock", "ocean", "planner", "wifi", "satellite"].map(String::from);
    let names = names.into_iter().chain((1..=auvs).map(|k| format!("auv:{k}")));
    let processes = names
        .enumerate()
        .map(|(i, name)| {
            let busy = 0.3 + 0.7 * ((i * 37) % 11) as f64 / 10.0;
            let cpu_s = (i != 2).then_some(busy * 1.1 + 0.05);
            ProcessTiming { name, busy_s: busy, wait_s: 12.0 - busy, cpu_s }
        })
        .collect();
    TimingReport {
        transport: "ipc".into(),
        wait_mode: Some("spin".into()),
        wall_time_s: 12.34,
        simulated_time_s: 86_400.0,
        sim_to_wall: 86_400.0 / 12.34,
        clock_rounds: rounds.count,
        round_latency_us: rounds,
        processes,
        ..Default::default()
    }
}

fn timings() -> Vec<(&'static str, TimingReport)> {
    let mut empty = timing(0, LatencyHistogram::default().stats());
    empty.wait_mode = None;
    empty.processes = vec![ProcessTiming { name: "inproc".into(), busy_s: 3.0, wait_s: 0.0, cpu_s: None }];
    let mut nothing = empty.clone();
    nothing.processes.clear();
    vec![
        ("timing-7", timing(2, latencies(400))),
        ("timing-36", timing(31, latencies(5000))),
        ("timing-empty", empty),
        ("timing-nothing", nothing),
    ]
}

fn point(t_s: f64, auv: u16, event: TrackEvent, activity: TrackActivity, mode: Mode, x: f64, y: f64) -> TrackPoint {
    TrackPoint {
        cell: 0,
        episode: 0,
        t_us: (t_s * 1e6) as i64,
        micro: 0,
        seq: 0,
        track: Track::at(auv, event, activity, mode, glam::DVec2::new(x, y)),
    }
}

fn maps() -> Vec<(&'static str, PlannedMission, Vec<TrackPoint>)> {
    use TrackActivity as A;
    use TrackEvent as E;
    let plan = PlannedMission {
        paths: vec![
            (1, vec![(1.0, 3.0, false), (8.0, 4.0, true)]),
            (2, vec![(1.0, 3.0, false), (8.0, 4.0, true)]),
            (3, vec![(1.0, 3.0, false), (5.0, 1.0, true)]),
        ],
        rendezvous: vec![(0, vec![1, 2, 3], (1.0, 3.0)), (1, vec![1, 2], (8.0, 4.0))],
        wifi_range_km: 0.1,
    };
    let goto = Mode::Policy(PolicyKind::Goto);
    let mut pts = Vec::new();
    for auv in [1, 2] {
        let dy = if auv == 1 { 0.02 } else { 0.3 };
        pts.push(point(0.0, auv, E::Start, A::Surfaced, Mode::Plan, 1.0, 3.0));
        pts.push(point(3.0, auv, E::Dive, A::Diving, Mode::Plan, 1.0, 3.0));
        pts.push(point(5000.0, auv, E::Surfacing, A::Surfacing, Mode::Plan, 8.0, 4.0));
        let mut s = point(5000.0, auv, E::Surfaced, A::Surfaced, Mode::Plan, 8.0, 4.0 + dy);
        s.track.displaced = Some([0.0, dy]);
        pts.push(s);
        if auv == 2 {
            pts.push(point(5000.0, auv, E::Policy, A::Surfaced, goto, 8.0, 4.3));
            pts.push(point(5000.0, auv, E::Transit, A::Transit, goto, 8.0, 4.3));
            pts.push(point(5100.0, auv, E::Satellite, A::Satellite, Mode::Planner, 8.0, 4.2));
            let mut f = point(5150.0, auv, E::RationaleFailed, A::Holding, Mode::Plan, 8.0, 4.1);
            f.track.to = Some([8.0, 4.0]);
            pts.push(f);
            pts.push(point(5234.0, auv, E::Arrived, A::Surfaced, goto, 8.0, 4.0));
        }
        pts.push(point(5234.0, auv, E::Listen, A::Listening, Mode::Plan, 8.0, 4.0 + if auv == 1 { dy } else { 0.0 }));
        pts.push(point(5300.0, auv, E::End, A::Done, Mode::Plan, 8.0, 4.0));
    }
    pts.push(point(0.0, 3, E::Start, A::Surfaced, Mode::Plan, 1.0, 3.0));
    pts.push(point(3.0, 3, E::Dive, A::Diving, Mode::Plan, 1.0, 3.0));
    pts.push(point(2500.0, 3, E::Lost, A::Done, Mode::Plan, 3.0, 2.0));
    merge_tracks(&mut pts);

    let small = PlannedMission {
        paths: vec![(1, vec![(1.0, 3.0, false), (8.0, 4.0, true)]), (2, vec![(1.0, 3.0, false), (8.0, 4.0, true)])],
        rendezvous: vec![(0, vec![1, 2], (8.0, 4.0))],
        wifi_range_km: 0.1,
    };
    let star = Mode::Policy(PolicyKind::StarGoto);
    let mut long = Vec::new();
    for auv in [1u16, 2] {
        for k in 0..8000 {
            let a = f64::from(k) * 2.399;
            let (x, y) = (8.0 + 0.1 * a.cos(), 4.0 + 0.1 * a.sin());
            let t = f64::from(k) * 500.0;
            long.push(point(t, auv, E::Policy, A::Surfaced, star, x, y));
            long.push(point(t, auv, E::Transit, A::Transit, star, x, y));
            long.push(point(t + 200.0, auv, E::Satellite, A::Satellite, Mode::Planner, x, y));
            let mut f = point(t + 400.0, auv, E::RationaleFailed, A::Surfaced, Mode::Plan, x, y);
            f.track.to = Some([8.0, 4.0]);
            long.push(f);
        }
    }
    merge_tracks(&mut long);
    vec![("map-episode", plan, pts), ("map-long", small, long), ("map-empty", PlannedMission::default(), Vec::new())]
}
