//! `timing.png` / `timing.svg`: where a run's wall time went. Left, the
//! clock-round wall latency histogram on a log axis with p50, p99 and max
//! marked; right, each process's busy and waiting wall time as stacked bars
//! with its CPU time as a tick. Drawn with the crate's painter (`paint`), so fonts, text
//! rendering and colours match the result figures.

use std::path::Path;

use anyhow::{Context, Result};
use plotters::coord::Shift;
use plotters::prelude::*;
use plotters::style::text_anchor::HPos;

use crate::axes::{self, Axes, X_TITLE_BELOW, Y_TITLE_INSET};
use crate::legend::{Entry, Row};
use crate::paint::{Axis, Mapper, Marker, Painter, Rect, Style, TextSpec, VAlign};
use crate::paint::{AXIS_LABEL_EM, LEGEND_EM, PALETTE, TICK_EM, TITLE_EM};
use auvsim_core::timing::{LatencyStats, ProcessTiming, TimingReport};

/// Canvas size: wider than the result figures, to fit two panels.
/// A latency mark: its name, where it is read from, how it is drawn.
pub(crate) type LatencyMark = (&'static str, fn(&LatencyStats) -> f64, Style);

/// The latency marks: p50, p99 and max each with its own colour, dash and
/// marker, so a p99 that equals the max still shows (issue 23).
pub(crate) const MARKS: [LatencyMark; 3] = [
    ("p50", |s| s.p50_us, Style { color: PALETTE[2], marker: Marker::Circle, dash: &[] }),
    ("p99", |s| s.p99_us, Style { color: PALETTE[1], marker: Marker::Square, dash: &[8.0, 4.0] }),
    ("max", |s| s.max_us, Style { color: PALETTE[3], marker: Marker::Diamond, dash: &[2.0, 3.0] }),
];

const WIDTH: u32 = 1500;
const HEIGHT: u32 = 800;
/// Top and bottom of both panels' axes (room above for the titles and legend).
const TOP: i32 = 118;
const BOTTOM: i32 = HEIGHT as i32 - 78;
/// Baselines of the figure title, the panel titles and the bar legend.
const TITLE_Y: i32 = 28;
const PANEL_TITLE_Y: i32 = 66;
const LEGEND_Y: i32 = 96;
/// Half the thickest bar's height.
const MAX_HALF_BAR: f64 = 16.0;
/// Rows at least this tall get their CPU time written next to the bar.
const CPU_TEXT_ROW: f64 = 18.0;

/// Draws the timing figure to both files.
pub fn render(t: &TimingReport, png: &Path, svg: &Path) -> Result<()> {
    let bitmap = BitMapBackend::new(png, (WIDTH, HEIGHT)).into_drawing_area();
    paint(&bitmap, true, t).with_context(|| format!("rendering PNG {}", png.display()))?;
    drop(bitmap);
    let vector = SVGBackend::new(svg, (WIDTH, HEIGHT)).into_drawing_area();
    paint(&vector, false, t).with_context(|| format!("rendering SVG {}", svg.display()))?;
    drop(vector);
    crate::paint::ensure_written(png)?;
    crate::paint::ensure_written(svg)
}

/// Draws the whole figure on one backend and flushes it.
fn paint<DB: DrawingBackend>(area: &DrawingArea<DB, Shift>, raster: bool, t: &TimingReport) -> Result<()>
where
    DB::ErrorType: 'static,
{
    let p = Painter { area, raster, fonts: crate::paint::fonts()? };
    area.fill(&WHITE)?;
    let mut title = TextSpec::new(TITLE_EM, HPos::Center, VAlign::Center);
    title.bold = true;
    p.text(&headline(t), (WIDTH as i32 / 2, TITLE_Y), title)?;
    let half = WIDTH as i32 / 2;
    latency_panel(&p, &t.round_latency_us, 0, half)?;
    process_panel(&p, &t.processes, half, WIDTH as i32)?;
    area.present()?;
    Ok(())
}

/// The figure title: how the run was driven and how fast it went.
fn headline(t: &TimingReport) -> String {
    let mut parts = vec![format!("{} transport", t.transport)];
    if let Some(mode) = &t.wait_mode {
        parts.push(format!("wait mode {mode}"));
    }
    parts.push(format!("wall time {} s", sig(t.wall_time_s)));
    parts.push(format!("simulated / wall = {}×", sig(t.sim_to_wall)));
    format!("Timing: {}", parts.join(" · "))
}

/// Bold panel title centred over `x0..x1`.
fn panel_title<DB: DrawingBackend>(p: &Painter<DB>, text: &str, x0: i32, x1: i32) -> Result<()>
where
    DB::ErrorType: 'static,
{
    let mut spec = TextSpec::new(AXIS_LABEL_EM, HPos::Center, VAlign::Center);
    spec.bold = true;
    p.text(text, ((x0 + x1) / 2, PANEL_TITLE_Y), spec)
}

/// Left panel: latency histogram over `x0..x1`. The x axis is log10(µs),
/// spanning whole decades around the bins and the maximum.
fn latency_panel<DB: DrawingBackend>(p: &Painter<DB>, s: &LatencyStats, x0: i32, x1: i32) -> Result<()>
where
    DB::ErrorType: 'static,
{
    panel_title(p, &format!("clock round wall latency ({} rounds)", s.count), x0, x1)?;
    let bins = &s.histogram;
    let (lo, hi) = if bins.is_empty() {
        (0.0, 3.0)
    } else {
        let lo = bins.iter().map(|b| b.from_us).fold(f64::INFINITY, f64::min).max(1e-3);
        let hi = bins.iter().map(|b| b.to_us).fold(s.max_us, f64::max);
        // The edges are powers of ten up to rounding; don't let that add a decade.
        let (lo, hi) = ((lo.log10() + 1e-9).floor(), (hi.log10() - 1e-9).ceil());
        (lo, hi.max(lo + 1.0))
    };
    let x = Axis { lo, hi, ticks: decade_ticks(lo, hi) };
    let top = bins.iter().map(|b| b.count).max().unwrap_or(0);
    // Headroom above the tallest bar keeps the percentile labels clear of it.
    let y = if top == 0 { Axis { lo: 0.0, hi: 1.0, ticks: vec![] } } else { Axis::new(0.0, top as f64 * 1.3, false) };
    let rect = Rect { x0: x0 + axes::left_margin(p, &y), y0: TOP, x1: x1 - 30, y1: BOTTOM };
    let m = Mapper { rect, x: &x, y: &y };
    // Unlabelled minor ticks at 2–9 × 10^k.
    let x_minor = (lo as i32..hi as i32).flat_map(|k| (2..10).map(move |d| f64::from(k) + f64::from(d).log10()));
    let titles = Axes {
        x_title: Some(("wall latency per round (log scale)", X_TITLE_BELOW)),
        y_title: Some(("rounds", x0 + Y_TITLE_INSET)),
        x_minor: x_minor.collect(),
    };
    titles.draw(p, &m)?;
    for b in bins {
        let (a, _) = m.map(b.from_us.max(1e-3).log10(), 0.0);
        let (z, py) = m.map(b.to_us.log10(), b.count as f64);
        let (a, z) = (a.round() as i32, z.round() as i32);
        p.draw(&Rectangle::new([(a, py.round() as i32), (z.max(a + 1), rect.y1)], PALETTE[0].filled()))?;
    }
    axes::frame(p, rect, bins.is_empty().then_some("no rounds"))?;
    if !bins.is_empty() {
        let marks = MARKS.map(|(name, pick, style)| (name, pick(s), style));
        let px = |us: f64| m.map(us.max(1e-3).log10(), 0.0).0.round();
        for (row, &(name, us, style)) in marks.iter().enumerate() {
            // One label row per mark, so close marks cannot overlap; a mark
            // on the same pixel as another one says so.
            let same: Vec<&str> = marks.iter().filter(|o| o.0 != name && px(o.1) == px(us)).map(|o| o.0).collect();
            let label = match same.as_slice() {
                [] => format!("{name} = {}", fmt_us(us)),
                others => format!("{name} = {} (= {})", fmt_us(us), others.join(", ")),
            };
            mark(p, &m, &label, us, style, rect.y0 + 16 + 22 * row as i32)?;
        }
    }
    Ok(())
}

/// A vertical line at `us` with its label at height `label_y`, right of the
/// line unless that would leave the axes.
fn mark<DB: DrawingBackend>(p: &Painter<DB>, m: &Mapper, label: &str, us: f64, style: Style, label_y: i32) -> Result<()>
where
    DB::ErrorType: 'static,
{
    let r = m.rect;
    let color = style.color;
    let px = m.map(us.max(1e-3).log10(), 0.0).0.clamp(f64::from(r.x0), f64::from(r.x1));
    p.dashed(&[(px, f64::from(r.y0)), (px, f64::from(r.y1))], style.dash, color, 1.5)?;
    // The mark's own marker on its line at its label's row: visible even
    // when another mark's line covers this one.
    p.marker(style.marker, (px, f64::from(label_y)), color)?;
    let w = p.text_width(label, LEGEND_EM, false).ceil() as i32;
    let px = px.round() as i32;
    let (tx, h) = if px + 10 + w <= r.x1 - 4 { (px + 10, HPos::Left) } else { (px - 10, HPos::Right) };
    let bx0 = if matches!(h, HPos::Left) { tx - 2 } else { tx - w - 2 };
    let half = LEGEND_EM as i32 / 2 + 3;
    p.draw(&Rectangle::new([(bx0, label_y - half), (bx0 + w + 4, label_y + half)], WHITE.mix(0.85).filled()))?;
    let spec = TextSpec { color, ..TextSpec::new(LEGEND_EM, h, VAlign::Center) };
    p.text(label, (tx, label_y), spec)
}

/// Right panel: one stacked busy + waiting bar per process over `x0..x1`,
/// top to bottom in report order, with a CPU-time tick where known.
fn process_panel<DB: DrawingBackend>(p: &Painter<DB>, procs: &[ProcessTiming], x0: i32, x1: i32) -> Result<()>
where
    DB::ErrorType: 'static,
{
    panel_title(p, "where each process's wall time went", x0, x1)?;
    let (busy_c, wait_c) = (PALETTE[0], crate::paint::mix_white(PALETTE[0], 0.65));
    let has_cpu = procs.iter().any(|q| q.cpu_s.is_some());
    let mut entries = vec![Entry::patch("busy", busy_c), Entry::patch("waiting", wait_c)];
    if has_cpu {
        entries.push(Entry::tick("CPU time", BLACK));
    }
    Row { cx: (x0 + x1) / 2, y: LEGEND_Y, swatch_w: 22, gap: 6, space: 22, em: LEGEND_EM }.draw(p, &entries)?;

    let row = f64::from(BOTTOM - TOP) / procs.len().max(1) as f64;
    let name_em = TICK_EM.min(row * 0.8);
    let name_w = procs.iter().map(|q| p.text_width(&q.name, name_em, false)).fold(0.0, f64::max).ceil() as i32;
    let rect = Rect { x0: x0 + 20 + name_w + 10, y0: TOP, x1: x1 - 30, y1: BOTTOM };
    let cpu_text = has_cpu && row >= CPU_TEXT_ROW;
    let end = |q: &ProcessTiming| (clean(q.busy_s) + clean(q.wait_s)).max(q.cpu_s.map_or(0.0, clean));
    let widest = procs.iter().map(end).fold(0.0, f64::max);
    // Room right of the longest bar for its CPU text.
    let hi = if widest > 0.0 { widest * if cpu_text { 1.25 } else { 1.05 } } else { 1.0 };
    let (x, y) = (Axis::new(0.0, hi, false), Axis { lo: 0.0, hi: 1.0, ticks: vec![] });
    let m = Mapper { rect, x: &x, y: &y };
    Axes { x_title: Some(("wall time (s)", X_TITLE_BELOW)), ..Axes::default() }.draw(p, &m)?;

    // Bars fill 70 % of their row, but stay bars when there are only a few.
    let half = (row * 0.35).clamp(1.0, MAX_HALF_BAR);
    for (i, q) in procs.iter().enumerate() {
        let cy = f64::from(rect.y0) + (i as f64 + 0.5) * row;
        let (top, bottom) = ((cy - half).round() as i32, (cy + half).round() as i32);
        let px = |s: f64| m.map(s, 0.0).0.round() as i32;
        let (busy, wait) = (clean(q.busy_s), clean(q.wait_s));
        p.draw(&Rectangle::new([(px(0.0), top), (px(busy), bottom)], busy_c.filled()))?;
        p.draw(&Rectangle::new([(px(busy), top), (px(busy + wait), bottom)], wait_c.filled()))?;
        p.text(&q.name, (rect.x0 - 8, cy.round() as i32), TextSpec::new(name_em, HPos::Right, VAlign::Center))?;
        if let Some(cpu) = q.cpu_s.map(clean) {
            let cx = m.map(cpu, 0.0).0;
            p.polyline(&[(cx, cy - half - 2.0), (cx, cy + half + 2.0)], BLACK, 2.0)?;
            if cpu_text {
                let at = (px(end(q)) + 8, cy.round() as i32);
                p.text(&format!("cpu {} s", sig(cpu)), at, TextSpec::new(name_em, HPos::Left, VAlign::Center))?;
            }
        }
    }
    axes::frame(p, rect, procs.is_empty().then_some("no processes"))
}

/// Ticks at each decade of `lo..=hi` (log10 µs); with more than six decades
/// only every other one is labelled, so the labels don't run together.
fn decade_ticks(lo: f64, hi: f64) -> Vec<(f64, String)> {
    let every = if hi - lo > 6.0 { 2 } else { 1 };
    (lo as i32..=hi as i32)
        .map(|k| {
            let label = if (k - lo as i32) % every == 0 { fmt_us(10f64.powi(k)) } else { String::new() };
            (f64::from(k), label)
        })
        .collect()
}

/// A duration in µs, in µs, ms or s.
fn fmt_us(us: f64) -> String {
    match us {
        u if u < 1e3 => format!("{} µs", sig(u)),
        u if u < 1e6 => format!("{} ms", sig(u / 1e3)),
        u => format!("{} s", sig(u / 1e6)),
    }
}

/// Three significant digits, trailing zeros dropped.
fn sig(x: f64) -> String {
    if x == 0.0 || !x.is_finite() {
        return format!("{x}");
    }
    let decimals = (2 - x.abs().log10().floor() as i32).max(0) as usize;
    let s = format!("{x:.decimals$}");
    if s.contains('.') {
        s.trim_end_matches('0').trim_end_matches('.').to_string()
    } else {
        s
    }
}

/// A duration fit to draw: negative or non-finite counts as 0.
fn clean(s: f64) -> f64 {
    if s.is_finite() {
        s.max(0.0)
    } else {
        0.0
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use auvsim_core::timing::LatencyHistogram;
    use rand::SeedableRng;
    use rand_distr::{Distribution, LogNormal};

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
    fn report(auvs: usize, rounds: LatencyStats) -> TimingReport {
        let names = ["clock", "ocean", "planner", "wifi", "satellite"].map(String::from);
        let names = names.into_iter().chain((1..=auvs).map(|k| format!("auv:{k}")));
        let processes = names
            .enumerate()
            .map(|(i, name)| {
                let busy = 0.3 + 0.7 * ((i * 37) % 11) as f64 / 10.0;
                // One process without /proc, to show a bar without a CPU tick.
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

    /// Renders into a fresh temp dir, checks both files, returns the PNG size.
    fn render_ok(t: &TimingReport, name: &str) -> u64 {
        let nanos = std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH).unwrap().as_nanos();
        let dir = std::env::temp_dir().join(format!("timing-plot-{}-{nanos}-{name}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let (png, svg) = (dir.join("timing.png"), dir.join("timing.svg"));
        render(t, &png, &svg).unwrap();
        assert_eq!(&std::fs::read(&png).unwrap()[1..4], b"PNG");
        assert!(std::fs::read_to_string(&svg).unwrap().contains("<svg"));
        let len = std::fs::metadata(&png).unwrap().len();
        std::fs::remove_dir_all(&dir).unwrap();
        len
    }

    #[test]
    fn renders_seven_and_thirty_six_processes() {
        for auvs in [2, 31] {
            let t = report(auvs, latencies(400));
            assert_eq!(t.processes.len(), auvs + 5);
            let png = render_ok(&t, &format!("{auvs}"));
            assert!(png > 10 * 1024, "PNG only {png} bytes");
        }
    }

    #[test]
    fn renders_without_rounds_or_cpu() {
        let mut t = report(0, LatencyHistogram::default().stats());
        t.transport = "inproc".into();
        t.wait_mode = None;
        t.processes = vec![ProcessTiming { name: "inproc".into(), busy_s: 3.0, wait_s: 0.0, cpu_s: None }];
        assert!(render_ok(&t, "empty") > 10 * 1024);
        t.processes.clear();
        render_ok(&t, "nothing");
    }

    #[test]
    fn numbers_are_short() {
        assert_eq!(sig(12.3456), "12.3");
        assert_eq!(sig(7001.6), "7002");
        assert_eq!(sig(0.5), "0.5");
        assert_eq!(fmt_us(1000.0), "1 ms");
        assert_eq!(fmt_us(0.1), "0.1 µs");
        assert_eq!(fmt_us(2.5e6), "2.5 s");
    }
}
