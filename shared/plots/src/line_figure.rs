//! The paper-style line figure (mean ± 1 sd bands, [`Figure`], [`render`]):
//! its layout, the coinciding lines, and where the legend goes (the crate's
//! docs say how).

use crate::axes::{self, Axes, X_TITLE_BELOW, Y_TITLE_INSET};
use crate::legend::{Column, Entry, Swatch, COLUMN_PAD};
use crate::paint::Rect;
use crate::paint::*;
use anyhow::{Context, Result};
use plotters::prelude::*;
use plotters::style::text_anchor::HPos;

/// One line of a figure: the mean at each x, with a shaded ±1 sd band.
pub struct Series {
    /// The series' legend entry.
    pub label: String,
    /// (x, mean, sd), sorted by x.
    pub points: Vec<(f64, f64, f64)>,
}

/// A whole figure: its text, its series (drawn in order, styled by index,
/// [`crate::style`]) and its axis scales.
#[derive(Default)]
pub struct Figure {
    /// Printed above the axes.
    pub title: String,
    /// The x axis' title.
    pub x_label: String,
    /// The y axis' title.
    pub y_label: String,
    /// The lines, in legend order.
    pub series: Vec<Series>,
    /// How x maps to the page (points are always given in real values).
    pub x_scale: Scale,
    /// How y maps to the page.
    pub y_scale: Scale,
}

/// An axis' mapping. On a log axis the ticks sit at the powers of the base
/// and are labelled with real values (2, 4 … 256; 0.01 … 1000), points at
/// or below zero are left out, and no ±sd band is drawn (it would not be
/// symmetric).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub enum Scale {
    /// Evenly spaced real values.
    #[default]
    Linear,
    /// Logarithmic, ticks at powers of 2.
    Log2,
    /// Logarithmic, ticks at powers of 10.
    Log10,
}

impl Scale {
    fn base(self) -> Option<f64> {
        match self {
            Scale::Linear => None,
            Scale::Log2 => Some(2.0),
            Scale::Log10 => Some(10.0),
        }
    }

    /// Where a real value lies on this axis (`None`: not drawable here).
    fn place(self, v: f64) -> Option<f64> {
        match self.base() {
            None => Some(v),
            Some(_) if v <= 0.0 => None,
            Some(b) => Some(v.log(b)),
        }
    }
}

/// Renders the figure to a PNG (1200x800) and an SVG of the same layout.
pub fn render(fig: &Figure, png: &std::path::Path, svg: &std::path::Path) -> anyhow::Result<()> {
    let fonts = fonts()?;
    let prepared = Prepared::new(fig);
    {
        let root = BitMapBackend::new(png, (WIDTH, HEIGHT)).into_drawing_area();
        let painter = Painter { area: &root, raster: true, fonts };
        draw_figure(&painter, &prepared)
            .and_then(|()| root.present().map_err(Into::into))
            .with_context(|| format!("rendering PNG {}", png.display()))?;
    }
    {
        let root = SVGBackend::new(svg, (WIDTH, HEIGHT)).into_drawing_area();
        let painter = Painter { area: &root, raster: false, fonts };
        draw_figure(&painter, &prepared)
            .and_then(|()| root.present().map_err(Into::into))
            .with_context(|| format!("rendering SVG {}", svg.display()))?;
    }
    ensure_written(png)?;
    ensure_written(svg)
}

/// Canvas width in pixels (PNG) or user units (SVG).
pub(crate) const WIDTH: u32 = 1200;

/// Canvas height in pixels (PNG) or user units (SVG).
pub(crate) const HEIGHT: u32 = 800;

/// Opacity of the ±1 sd bands (low, so overlapping bands stay readable).
pub(crate) const BAND_ALPHA: f64 = 0.13;

/// Opacity of a band's edge lines, which tell overlapping bands apart.
pub(crate) const BAND_EDGE_ALPHA: f64 = 0.55;

/// Two series coincide when their means are this close (pixels) at every x.
pub const COINCIDE_PX: f64 = 3.0;

/// Sideways shift (pixels) of the markers of each further coinciding series.
pub(crate) const COINCIDE_SHIFT_PX: f64 = 7.0;

/// What the legend's last row says the shaded bands are.
pub const BAND_NOTE: &str = "shaded band: mean ± 1 sd over the cell's episodes";

/// Opacity of the legend's white background.
pub(crate) const LEGEND_ALPHA: f64 = 0.85;

/// Line width of the mean lines.
pub(crate) const LINE_WIDTH: f64 = 2.0;

/// Relative y padding above and below the bands (matplotlib's 5 %).
pub(crate) const Y_MARGIN: f64 = 0.05;

/// Up to this many series the legend may be placed inside the axes.
pub(crate) const MAX_INSIDE_LEGEND: usize = 6;

/// An inside legend may cover at most this fraction of its area with bands.
pub(crate) const MAX_BAND_COVER: f64 = 0.1;

/// A series cleaned up for drawing.
pub(crate) struct Line {
    label: String,
    color: RGBColor,
    marker: Marker,
    dash: &'static [f64],
    /// The earlier series this one coincides with ([`COINCIDE_PX`]) at
    /// every point (`true`) or at some (`false`), if any.
    coincides_with: Option<(String, bool)>,
    /// Sideways marker shift (pixels) per point, so coinciding markers stay
    /// visible.
    shifts: Vec<f64>,
    /// (x, mean, sd) with finite values and sd >= 0, sorted by x.
    points: Vec<(f64, f64, f64)>,
}

impl Line {
    /// Mean, lower and upper band edge at `x`, interpolated linearly;
    /// `None` outside the series' x range.
    fn at(&self, x: f64) -> Option<(f64, f64, f64)> {
        let (first, last) = (self.points.first()?, self.points.last()?);
        if x < first.0 || x > last.0 {
            return None;
        }
        let i = self.points.partition_point(|p| p.0 < x).max(1);
        let (a, b) = match self.points.get(i) {
            Some(&b) => (self.points[i - 1], b),
            None => (*last, *last),
        };
        let t = if b.0 > a.0 { (x - a.0) / (b.0 - a.0) } else { 1.0 };
        let mean = a.1 + t * (b.1 - a.1);
        let sd = a.2 + t * (b.2 - a.2);
        Some((mean, mean - sd, mean + sd))
    }

    /// Legend text.
    fn legend_label(&self) -> String {
        match &self.coincides_with {
            _ if self.points.is_empty() => format!("{} (no data)", self.label),
            Some((other, true)) => format!("{} (coincides with {other})", self.label),
            Some((other, false)) => format!("{} (partly coincides with {other})", self.label),
            None => self.label.clone(),
        }
    }
}

/// Everything derived from the figure before drawing.
pub(crate) struct Prepared<'a> {
    fig: &'a Figure,
    lines: Vec<Line>,
    x: Axis,
    y: Axis,
    has_data: bool,
}

impl<'a> Prepared<'a> {
    /// Cleans the data and computes the axis ranges and ticks.
    fn new(fig: &'a Figure) -> Self {
        let mut lines: Vec<Line> = fig
            .series
            .iter()
            .enumerate()
            .map(|(i, s)| {
                let logs = fig.x_scale != Scale::Linear || fig.y_scale != Scale::Linear;
                let mut points: Vec<_> = s
                    .points
                    .iter()
                    .filter(|p| p.0.is_finite() && p.1.is_finite())
                    .filter_map(|&(x, m, sd)| {
                        let sd = if sd.is_finite() && !logs { sd.abs() } else { 0.0 };
                        Some((fig.x_scale.place(x)?, fig.y_scale.place(m)?, sd))
                    })
                    .collect();
                points.sort_by(|a, b| a.0.total_cmp(&b.0));
                let Style { color, marker, dash } = style(i);
                let shifts = vec![0.0; points.len()];
                Line { label: s.label.clone(), color, marker, dash, coincides_with: None, shifts, points }
            })
            .collect();

        let all = || lines.iter().flat_map(|l| l.points.iter());
        let has_data = all().next().is_some();
        let (x, y) = if has_data {
            let range = |f: fn(&(f64, f64, f64)) -> f64| {
                all().map(f).fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), v| (lo.min(v), hi.max(v)))
            };
            let (x_lo, x_hi) = widen_if_flat(range(|p| p.0));
            let (y_lo, _) = range(|p| p.1 - p.2);
            let (_, y_hi) = range(|p| p.1 + p.2);
            let (y_lo, y_hi) = widen_if_flat((y_lo, y_hi));
            let pad = (y_hi - y_lo) * Y_MARGIN;
            let x = match fig.x_scale.base() {
                None => Axis::new(x_lo, x_hi, true),
                Some(b) => Axis::powers_of(b, x_lo, x_hi),
            };
            let y = match fig.y_scale.base() {
                None => Axis::new(y_lo - pad, y_hi + pad, false),
                Some(b) => Axis::powers_of(b, y_lo, y_hi),
            };
            (x, y)
        } else {
            (Axis::new(0.0, 1.0, true), Axis::new(0.0, 1.0, true))
        };
        mark_coinciding(&mut lines, (y.hi - y.lo) / f64::from(PLOT_HEIGHT_PX));
        Self { fig, lines, x, y, has_data }
    }
}

/// About the plot rectangle's height in pixels, to turn [`COINCIDE_PX`] into
/// data units.
pub(crate) const PLOT_HEIGHT_PX: u32 = HEIGHT - 136;

/// Marks where a series' means lie within [`COINCIDE_PX`] (`per_px` data
/// units a pixel) of an earlier series' at the same x: its markers there
/// shift sideways by one step more than the earlier ones (+1, -1, +2, …
/// steps), and, when at least half of its points (two or more) coincide
/// with one earlier series, the legend names the one sharing the most (and
/// whether at every point or only some).
pub(crate) fn mark_coinciding(lines: &mut [Line], per_px: f64) {
    let tol = COINCIDE_PX * per_px;
    for j in 1..lines.len() {
        let (earlier, rest) = lines.split_at_mut(j);
        let me = &mut rest[0];
        let near = |o: &Line, &(x, y, _): &(f64, f64, f64)| o.points.iter().any(|q| q.0 == x && (q.1 - y).abs() <= tol);
        let mut first: Option<(usize, usize)> = None; // (earlier line, points shared)
        for (i, pt) in me.points.iter().enumerate() {
            let k = earlier.iter().filter(|o| near(o, pt)).count();
            if k > 0 {
                let step = ((k as f64) / 2.0).ceil() * if k % 2 == 1 { 1.0 } else { -1.0 };
                me.shifts[i] = step * COINCIDE_SHIFT_PX;
            }
        }
        // The earlier series sharing the most points (the first of equals),
        // named when it shares all of them or at least half: a few shared
        // points (every policy meets at zero current) are only shifted.
        for (e, o) in earlier.iter().enumerate() {
            let shared = me.points.iter().filter(|pt| near(o, pt)).count();
            let enough = shared >= 2 && (shared == me.points.len() || 2 * shared >= me.points.len());
            if enough && first.is_none_or(|(_, best)| shared > best) {
                first = Some((e, shared));
            }
        }
        if let Some((e, shared)) = first {
            let o = &earlier[e];
            let name = o.coincides_with.as_ref().filter(|c| c.1).map_or_else(|| o.label.clone(), |c| c.0.clone());
            me.coincides_with = Some((name, shared == me.points.len()));
        }
    }
}

/// Gives a zero-width range some width so it can be mapped.
pub(crate) fn widen_if_flat((lo, hi): (f64, f64)) -> (f64, f64) {
    if hi > lo {
        (lo, hi)
    } else {
        let d = if lo == 0.0 { 1.0 } else { lo.abs() * 0.05 };
        (lo - d, hi + d)
    }
}

/// Draws the whole figure.
pub(crate) fn draw_figure<DB: DrawingBackend>(p: &Painter<DB>, fig: &Prepared) -> Result<()>
where
    DB::ErrorType: 'static,
{
    p.area.fill(&WHITE)?;
    let (w, h) = (WIDTH as i32, HEIGHT as i32);

    let mut title = TextSpec::new(TITLE_EM, HPos::Center, VAlign::Center);
    title.bold = true;
    p.text(&fig.fig.title, (w / 2, 28), title)?;

    // Plot rectangle: room for the rotated y label and the y tick labels.
    let mut rect = Rect { x0: axes::left_margin(p, &fig.y), y0: 58, x1: w - 30, y1: h - 78 };

    // The legend: one row per series, and the band note when there are
    // bands; rows shrink if there are very many series.
    let has_band = fig.lines.iter().any(|l| l.points.iter().any(|pt| pt.2 > 0.0));
    let n = fig.lines.len() + usize::from(has_band && !fig.lines.is_empty());
    let row = 24.min((rect.y1 - rect.y0 - 2 * COLUMN_PAD) / (n as i32).max(1)).max(8);
    let em = LEGEND_EM.min(f64::from(row) * 0.6);
    let mut entries = legend_entries(&fig.lines, row);
    if n > fig.lines.len() {
        entries.push(Entry::note(BAND_NOTE));
    }
    let legend_w = Column::width_for(p, &entries, em);
    let column = |x0, y0| Column {
        x0,
        y0,
        width: legend_w,
        row,
        pad: COLUMN_PAD,
        entry_h: em as i32,
        em,
        background: Some(LEGEND_ALPHA),
    };
    let legend_h = column(0, 0).height(n);

    let legend = if n == 0 {
        None
    } else {
        let inside = if fig.lines.len() <= MAX_INSIDE_LEGEND {
            let m = Mapper { rect, x: &fig.x, y: &fig.y };
            best_inside(&m, &fig.lines, legend_w, legend_h)
        } else {
            None
        };
        Some(inside.unwrap_or_else(|| {
            rect.x1 = w - 20 - legend_w - 16;
            Rect { x0: rect.x1 + 16, y0: rect.y0, x1: rect.x1 + 16 + legend_w, y1: rect.y0 + legend_h }
        }))
    };
    let m = Mapper { rect, x: &fig.x, y: &fig.y };

    let titles = Axes {
        x_title: Some((&fig.fig.x_label, X_TITLE_BELOW)),
        y_title: Some((&fig.fig.y_label, Y_TITLE_INSET)),
        ..Axes::default()
    };
    titles.draw(p, &m)?;
    draw_data(p, &m, &fig.lines)?;
    axes::frame(p, rect, (!fig.has_data).then_some("no data"))?;
    if let Some(r) = legend {
        column(r.x0, r.y0).draw(p, &entries)?;
    }
    Ok(())
}

/// Bands first (all series), then lines and markers on top.
pub(crate) fn draw_data<DB: DrawingBackend>(p: &Painter<DB>, m: &Mapper, lines: &[Line]) -> Result<()>
where
    DB::ErrorType: 'static,
{
    for line in lines {
        match line.points.as_slice() {
            [] => {}
            [(x, mean, sd)] => {
                // A lone point gets an error bar instead of a band.
                let bar = [m.map(*x, mean - sd), m.map(*x, mean + sd)];
                let faded = mix_white(line.color, 0.5);
                p.polyline(&bar, faded, LINE_WIDTH)?;
            }
            pts => {
                let upper: Vec<_> = pts.iter().map(|&(x, mean, sd)| m.map(x, mean + sd)).collect();
                let lower: Vec<_> = pts.iter().rev().map(|&(x, mean, sd)| m.map(x, mean - sd)).collect();
                let outline: Vec<_> = upper.iter().chain(&lower).copied().map(round).collect();
                p.draw(&Polygon::new(outline, line.color.mix(BAND_ALPHA).filled()))?;
                // Thin edges in the series' colour and dash tell bands apart
                // where they overlap.
                let edge = mix_white(line.color, 1.0 - BAND_EDGE_ALPHA);
                p.dashed(&upper, line.dash, edge, 1.0)?;
                p.dashed(&lower, line.dash, edge, 1.0)?;
            }
        }
    }
    for line in lines {
        let path: Vec<_> = line.points.iter().map(|&(x, y, _)| m.map(x, y)).collect();
        if path.len() > 1 {
            p.dashed(&path, line.dash, line.color, LINE_WIDTH)?;
        }
        let r = m.rect;
        for (&(x, y), shift) in path.iter().zip(&line.shifts) {
            let x = (x + shift).clamp(f64::from(r.x0), f64::from(r.x1));
            p.marker(line.marker, (x, y), line.color)?;
        }
    }
    Ok(())
}

/// The legend's entry of each series: its band swatch, line and marker,
/// and its label; `row` is the legend's row height.
pub(crate) fn legend_entries<'a, DB: DrawingBackend>(lines: &[Line], row: i32) -> Vec<Entry<'a, DB>>
where
    DB::ErrorType: 'static,
{
    let half_band = (row / 3).max(3);
    lines
        .iter()
        .map(|line| {
            let (color, marker, dash) = (line.color, line.marker, line.dash);
            let swatch = move |p: &Painter<DB>, s: Swatch| {
                let (x0, x1, cy) = (s.x0 as i32, s.x1 as i32, s.y as i32);
                let band = [(x0, cy - half_band), (x1, cy + half_band)];
                p.draw(&Rectangle::new(band, color.mix(BAND_ALPHA).filled()))?;
                p.dashed(&[(s.x0, s.y), (s.x1, s.y)], dash, color, LINE_WIDTH)?;
                p.marker(marker, s.mid(), color)
            };
            Entry::new(line.legend_label(), Box::new(swatch))
        })
        .collect()
}

/// Best legend rectangle inside the axes: among candidates (in matplotlib's
/// preference order) that cross no line and are at most lightly covered by
/// bands, the first with the least band cover; `None` if there is none.
pub(crate) fn best_inside(m: &Mapper, lines: &[Line], w: i32, h: i32) -> Option<Rect> {
    let r = m.rect;
    let inset = 10;
    if w + 2 * inset > r.x1 - r.x0 || h + 2 * inset > r.y1 - r.y0 {
        return None;
    }
    let (left, right) = (r.x0 + inset, r.x1 - inset - w);
    let (top, bottom) = (r.y0 + inset, r.y1 - inset - h);
    let (cx, cy) = ((r.x0 + r.x1 - w) / 2, (r.y0 + r.y1 - h) / 2);
    let candidates =
        [(left, top), (right, top), (left, bottom), (right, bottom), (left, cy), (right, cy), (cx, top), (cx, bottom)];
    let max_cover = MAX_BAND_COVER * f64::from(w) * f64::from(h);
    let mut best: Option<(f64, Rect)> = None;
    for (x0, y0) in candidates {
        let rect = Rect { x0, y0, x1: x0 + w, y1: y0 + h };
        if crosses_line(m, lines, rect) {
            continue;
        }
        let cover = band_cover(m, lines, rect);
        if cover <= max_cover && best.is_none_or(|(c, _)| cover < c - 1e-9) {
            best = Some((cover, rect));
        }
    }
    best.map(|(_, rect)| rect)
}

/// Whether any mean line or marker comes within a few pixels of `rect`.
pub(crate) fn crosses_line(m: &Mapper, lines: &[Line], rect: Rect) -> bool {
    let bounds = rect.bounds(MARKER_RADIUS + 3.0);
    lines.iter().any(|line| {
        let pts: Vec<_> = line.points.iter().map(|&(x, y, _)| m.map(x, y)).collect();
        match pts.as_slice() {
            [] => false,
            [p] => clip(*p, *p, bounds).is_some(),
            _ => pts.windows(2).any(|s| clip(s[0], s[1], bounds).is_some()),
        }
    })
}

/// Approximate band area (px²) under `rect`, summed over series.
pub(crate) fn band_cover(m: &Mapper, lines: &[Line], rect: Rect) -> f64 {
    let step = 3;
    let mut area = 0.0;
    for px in (rect.x0..=rect.x1).step_by(step) {
        let x = m.unmap_x(f64::from(px));
        for (_, lo, hi) in lines.iter().filter_map(|l| l.at(x)) {
            let top = m.map(x, hi).1.max(f64::from(rect.y0));
            let bottom = m.map(x, lo).1.min(f64::from(rect.y1));
            area += (bottom - top).max(0.0) * step as f64;
        }
    }
    area
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::path::PathBuf;

    /// A fresh, unique directory under the system temp dir.
    fn temp_dir(name: &str) -> PathBuf {
        let dir = std::env::temp_dir().join(format!(
            "plot-test-{}-{}-{name}",
            std::process::id(),
            std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH).unwrap().as_nanos()
        ));
        std::fs::create_dir_all(&dir).unwrap();
        dir
    }

    /// Renders `fig` into a temp dir, checks both files, returns their sizes.
    fn render_ok(fig: &Figure, name: &str) -> (u64, u64) {
        let dir = temp_dir(name);
        let (png, svg) = (dir.join("fig.png"), dir.join("fig.svg"));
        render(fig, &png, &svg).unwrap();
        let png_len = std::fs::metadata(&png).unwrap().len();
        let svg_len = std::fs::metadata(&svg).unwrap().len();
        let head = std::fs::read(&png).unwrap();
        assert_eq!(&head[1..4], b"PNG");
        let svg_text = std::fs::read_to_string(&svg).unwrap();
        assert!(svg_text.contains("<svg") && svg_text.contains(&fig.title));
        std::fs::remove_dir_all(&dir).unwrap();
        (png_len, svg_len)
    }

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

    fn figure(series: Vec<Series>) -> Figure {
        Figure {
            title: "Total completion time vs satellite cost".into(),
            x_label: "satellite cost (s)".into(),
            y_label: "completion time (s)".into(),
            series,
            ..Default::default()
        }
    }

    #[test]
    fn renders_png_and_svg() {
        let fig = figure(vec![
            series("R-SATELLITE", |x| (34_000.0 + 3.0 * x, 300.0 + 0.4 * x)),
            series("R-GOTO", |_| (36_500.0, 800.0)),
            series("R-STAR-GOTO", |x| (37_800.0 - 0.2 * x, f64::NAN)),
        ]);
        let (png, svg) = render_ok(&fig, "basic");
        assert!(png > 10 * 1024, "PNG only {png} bytes");
        assert!(svg > 1024, "SVG only {svg} bytes");
    }

    #[test]
    fn many_series_put_legend_outside() {
        let all: Vec<_> =
            (1..=12).map(|w| series(&format!("W = {} s", 30 * w), move |x| (f64::from(w) * 1e3 + x, 50.0))).collect();
        let (png, _) = render_ok(&figure(all), "many");
        assert!(png > 10 * 1024);
    }

    #[test]
    fn empty_inputs_do_not_panic() {
        render_ok(&figure(vec![]), "none");
        let empty = Series { label: "empty".into(), points: vec![] };
        render_ok(&figure(vec![empty]), "empty");
        let odd = vec![
            Series { label: "single".into(), points: vec![(5.0, 2.0, f64::NAN)] },
            Series { label: "nan".into(), points: vec![(f64::NAN, 1.0, 1.0), (5.0, f64::INFINITY, 0.0)] },
        ];
        render_ok(&figure(odd), "odd");
    }

    #[test]
    fn legend_avoids_lines() {
        let lines = |pts: Vec<(f64, f64, f64)>| {
            let fig = figure(vec![Series { label: "a".into(), points: pts }]);
            let p = Prepared::new(&fig);
            let rect = Rect { x0: 0, y0: 0, x1: 1000, y1: 600 };
            let m = Mapper { rect, x: &p.x, y: &p.y };
            best_inside(&m, &p.lines, 200, 100).map(|r| (r.x0, r.y0))
        };
        // Falling line: upper left is taken, upper right is free.
        assert_eq!(lines(vec![(0.0, 10.0, 0.1), (1.0, 0.0, 0.1)]), Some((790, 10)));
        // Rising line: upper left is free.
        assert_eq!(lines(vec![(0.0, 0.0, 0.1), (1.0, 10.0, 0.1)]), Some((10, 10)));
        // A band over everything leaves no room inside.
        assert_eq!(lines(vec![(0.0, 5.0, 5.0), (1.0, 5.0, 5.0)]), None);
    }

    #[test]
    fn log_axes_tick_at_powers_with_real_values() {
        let x = Axis::powers_of(2.0, 1.0, 250f64.log2());
        let labels: Vec<_> = x.ticks.iter().map(|t| t.1.as_str()).collect();
        assert_eq!(labels, ["2", "4", "8", "16", "32", "64", "128", "256"]);
        let y = Axis::powers_of(10.0, 0.033f64.log10(), 13_830f64.log10());
        let labels: Vec<_> = y.ticks.iter().map(|t| t.1.as_str()).collect();
        assert_eq!(labels, ["0.01", "0.1", "1", "10", "100", "1000", "10000", "100000"]);
        // Not drawable on a log axis: left out, not mapped to -inf.
        assert_eq!(Scale::Log10.place(0.0), None);
        assert_eq!(Scale::Log10.place(-1.0), None);
        assert_eq!(Scale::Linear.place(-1.0), Some(-1.0));
        let fig = Figure {
            series: vec![Series { label: "a".into(), points: vec![(0.0, 1.0, 0.5), (4.0, 100.0, 9.0)] }],
            x_scale: Scale::Log2,
            y_scale: Scale::Log10,
            ..Default::default()
        };
        let p = Prepared::new(&fig);
        assert_eq!(p.lines[0].points, vec![(2.0, 2.0, 0.0)], "x = 0 dropped, no band on a log axis");
    }

    #[test]
    fn ticks_are_nice() {
        let x = Axis::new(0.0, 1800.0, true);
        let labels: Vec<_> = x.ticks.iter().map(|t| t.1.as_str()).collect();
        assert_eq!(labels.first(), Some(&"0"));
        assert_eq!(labels.last(), Some(&"1800"));
        let x = Axis::new(0.0, 0.24, true);
        assert_eq!(x.ticks.last().unwrap().1, "0.24");
        assert!(x.ticks.iter().all(|t| t.1.len() == 4));
        let y = Axis::new(32_650.0, 41_230.0, false);
        assert!(y.ticks.iter().all(|t| !t.1.contains('.')));
        assert!(y.ticks.len() >= 4 && y.ticks.len() <= 12);
    }
}

#[cfg(test)]
mod style_tests {
    use super::*;

    /// No two policies (series) of a figure share both colour and marker,
    /// and neighbours differ in colour, marker and dash (issue 23).
    #[test]
    fn no_two_series_share_colour_and_marker() {
        for i in 0..40 {
            for j in i + 1..40 {
                let (a, b) = (style(i), style(j));
                assert!((a.color, a.marker) != (b.color, b.marker), "series {i} and {j} look alike: {a:?}");
            }
            let (a, b) = (style(i), style(i + 1));
            assert!(a.color != b.color && a.marker != b.marker && a.dash != b.dash, "{i}: {a:?} {b:?}");
        }
    }

    /// Nor do two vehicles of a mission map, and neighbours differ in dash.
    #[test]
    fn no_two_vehicles_share_colour_and_marker() {
        for i in 0..20 {
            for j in i + 1..20 {
                let (a, b) = (crate::mission_map::vehicle_style(i), crate::mission_map::vehicle_style(j));
                assert!((a.color, a.marker) != (b.color, b.marker), "vehicles {i} and {j} look alike: {a:?}");
            }
            assert_ne!(crate::mission_map::vehicle_style(i).dash, crate::mission_map::vehicle_style(i + 1).dash);
        }
    }

    /// The palette is Okabe–Ito's, and the map's vehicles avoid the colours
    /// that mean links (green), satellite (vermillion) and ocean (sky blue).
    #[test]
    fn colours_are_colour_blind_safe() {
        let okabe_ito = [0x0072b2, 0xe69f00, 0x009e73, 0xd55e00, 0xcc79a7, 0x56b4e9, 0x000000, 0xb8a400];
        let hex = |c: RGBColor| u32::from(c.0) << 16 | u32::from(c.1) << 8 | u32::from(c.2);
        assert_eq!(PALETTE.map(hex), okabe_ito);
        for k in 0..10 {
            let c = hex(crate::mission_map::vehicle_style(k).color);
            assert!(![0x009e73, 0xd55e00, 0x56b4e9].contains(&c), "vehicle {k} uses {c:06x}");
        }
    }

    /// Two series with the same means coincide: the second names the first
    /// in the legend and shifts its markers; a distinct third does not.
    #[test]
    fn coinciding_series_are_marked() {
        let pts = |off: f64| (0..5).map(|i| (f64::from(i), 100.0 + f64::from(i) + off, 1.0)).collect::<Vec<_>>();
        let fig = Figure {
            title: "t".into(),
            x_label: "x".into(),
            y_label: "y".into(),
            series: vec![
                Series { label: "A".into(), points: pts(0.0) },
                Series { label: "B".into(), points: pts(0.001) },
                Series { label: "C".into(), points: pts(0.0) },
                Series { label: "D".into(), points: pts(3.0) },
            ],
            ..Default::default()
        };
        let p = Prepared::new(&fig);
        let labels: Vec<_> = p.lines.iter().map(|l| l.legend_label()).collect();
        assert_eq!(labels, ["A", "B (coincides with A)", "C (coincides with A)", "D"]);
        let shifts: Vec<_> = p.lines.iter().map(|l| l.shifts[0]).collect();
        assert_eq!(shifts, [0.0, COINCIDE_SHIFT_PX, -COINCIDE_SHIFT_PX, 0.0]);
        // Coinciding at some points only (as Fig. 7's satellite policies).
        let mut part = pts(0.0);
        part[0].1 += 50.0;
        let fig = Figure {
            series: vec![Series { label: "A".into(), points: pts(0.0) }, Series { label: "E".into(), points: part }],
            ..fig
        };
        let p = Prepared::new(&fig);
        assert_eq!(p.lines[1].legend_label(), "E (partly coincides with A)");
        assert_eq!(
            p.lines[1].shifts,
            [0.0, COINCIDE_SHIFT_PX, COINCIDE_SHIFT_PX, COINCIDE_SHIFT_PX, COINCIDE_SHIFT_PX]
        );
        // Meeting A at one point (as every policy at zero current) and B at
        // all: B is named (as Fig. 5's R-CONNECT-GOTO with R-GOTO).
        let far = |off: f64| {
            let mut p = pts(off);
            p[0].1 = 100.0;
            p
        };
        let fig = Figure {
            series: vec![
                Series { label: "A".into(), points: pts(0.0) },
                Series { label: "B".into(), points: far(40.0) },
                Series { label: "F".into(), points: far(40.0) },
            ],
            ..fig
        };
        let p = Prepared::new(&fig);
        assert_eq!(p.lines[1].legend_label(), "B");
        assert_eq!(p.lines[2].legend_label(), "F (coincides with B)");
    }

    /// Dash runs cover the pattern's "on" parts, carried across vertices.
    #[test]
    fn dash_runs_follow_the_pattern() {
        assert_eq!(dash_runs(&[(0.0, 0.0), (10.0, 0.0)], &[]), vec![vec![(0.0, 0.0), (10.0, 0.0)]]);
        let runs = dash_runs(&[(0.0, 0.0), (5.0, 0.0), (20.0, 0.0)], &[4.0, 2.0]);
        let xs: Vec<Vec<f64>> = runs.iter().map(|r| r.iter().map(|p| p.0).collect()).collect();
        assert_eq!(xs, vec![vec![0.0, 4.0], vec![6.0, 10.0], vec![12.0, 16.0], vec![18.0, 20.0]]);
    }
}
