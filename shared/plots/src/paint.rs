//! The painter's toolkit every figure of this crate draws with: sizes of
//! text, the palette, markers and dashes ([`style`]), the embedded fonts, the
//! anti-aliased [`Painter`], axis ranges and their ticks ([`Axis`]),
//! rectangles, the data-to-pixel [`Mapper`] and the segment [`clip`]. How
//! axes and legends are drawn from these is `axes` and `legend`.

use ab_glyph::{point, Font, FontRef, PxScale, ScaleFont};
use anyhow::{anyhow, Context, Result};
use plotters::coord::Shift;
use plotters::element::{Drawable, PointCollection};
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};
use plotters::style::FontTransform;
use std::path::Path;
use std::sync::OnceLock;

/// SVG `font-family`; the PNG always uses the embedded DejaVu Sans.
pub(crate) const FONT: &str = "DejaVu Sans, sans-serif";

/// Font sizes (em, in pixels).
pub(crate) const TITLE_EM: f64 = 21.0;

pub(crate) const AXIS_LABEL_EM: f64 = 17.0;

pub(crate) const TICK_EM: f64 = 14.0;

pub(crate) const LEGEND_EM: f64 = 14.0;

/// Cap height of DejaVu Sans in em, used to centre text vertically.
pub(crate) const CAP_HEIGHT: f64 = 0.73;

/// Where plotters' SVG backend puts the baseline for `VPos::Top` (em).
pub(crate) const SVG_TOP_BASELINE: f64 = 0.76;

/// The Okabe–Ito palette (Okabe & Ito 2008), safe for the common forms of
/// colour blindness: blue, orange, bluish green, vermillion, reddish purple,
/// sky blue, black, and a yellow darkened to be visible on white.
pub(crate) const PALETTE: [RGBColor; 8] = [
    RGBColor(0x00, 0x72, 0xb2),
    RGBColor(0xe6, 0x9f, 0x00),
    RGBColor(0x00, 0x9e, 0x73),
    RGBColor(0xd5, 0x5e, 0x00),
    RGBColor(0xcc, 0x79, 0xa7),
    RGBColor(0x56, 0xb4, 0xe9),
    RGBColor(0x00, 0x00, 0x00),
    RGBColor(0xb8, 0xa4, 0x00),
];

/// Marker shapes, in the order series use them.
pub(crate) const MARKERS: [Marker; 5] =
    [Marker::Circle, Marker::Square, Marker::Triangle, Marker::Diamond, Marker::TriangleDown];

/// Dash patterns (on, off, on, off … pixels; empty = solid), in the order
/// series use them.
pub(crate) const DASHES: [&[f64]; 4] = [&[], &[11.0, 5.0], &[2.5, 4.0], &[11.0, 4.0, 2.5, 4.0]];

/// How series (or vehicle) `i` is drawn.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Style {
    /// Colour of the line, its markers and its band (Okabe–Ito palette).
    pub color: RGBColor,
    /// Marker drawn at each point.
    pub marker: Marker,
    /// Dash pattern of the line (on, off … pixels; empty = solid).
    pub dash: &'static [f64],
}

/// The style of series `i`: colour, marker and dash cycle with co-prime
/// periods 8, 5 and 4, so colour and marker repeat together only after 40.
pub fn style(i: usize) -> Style {
    Style { color: PALETTE[i % PALETTE.len()], marker: MARKERS[i % MARKERS.len()], dash: DASHES[i % DASHES.len()] }
}

pub(crate) const GRID: RGBColor = RGBColor(0xe0, 0xe0, 0xe0);

pub(crate) const LEGEND_EDGE: RGBColor = RGBColor(0xcc, 0xcc, 0xcc);

pub(crate) const TEXT: RGBColor = RGBColor(0x1a, 0x1a, 0x1a);

pub(crate) const MUTED: RGBColor = RGBColor(0x88, 0x88, 0x88);

/// The embedded fonts.
pub(crate) struct Fonts {
    regular: FontRef<'static>,
    bold: FontRef<'static>,
}

/// Parses the embedded DejaVu Sans once per process.
pub(crate) fn fonts() -> Result<&'static Fonts> {
    static FONTS: OnceLock<Result<Fonts, String>> = OnceLock::new();
    FONTS
        .get_or_init(|| {
            let parse = |bytes| FontRef::try_from_slice(bytes).map_err(|e| format!("embedded DejaVu Sans: {e}"));
            Ok(Fonts { regular: parse(dejavu::sans::regular())?, bold: parse(dejavu::sans::bold())? })
        })
        .as_ref()
        .map_err(|e| anyhow!("{e}"))
}

/// Fails unless `path` exists and is non-empty.
pub(crate) fn ensure_written(path: &Path) -> Result<()> {
    let len = std::fs::metadata(path).with_context(|| format!("{} was not written", path.display()))?.len();
    anyhow::ensure!(len > 0, "{} is empty", path.display());
    Ok(())
}

/// Marker shape of a series.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Marker {
    /// A disc.
    Circle,
    /// An axis-aligned square.
    Square,
    /// A triangle pointing up.
    Triangle,
    /// A square standing on a corner.
    Diamond,
    /// A triangle pointing down.
    TriangleDown,
}

impl Marker {
    /// Whether the offset `(dx, dy)` from the centre lies inside the marker.
    fn contains(self, dx: f64, dy: f64) -> bool {
        let r = MARKER_RADIUS;
        match self {
            Marker::Circle => dx * dx + dy * dy <= r * r,
            Marker::Square => dx.abs() <= r * 0.9 && dy.abs() <= r * 0.9,
            // Upward triangle with its centroid at the centre.
            Marker::Triangle => {
                let h = 1.25 * r;
                dy <= 0.5 * h && dy >= -h && dx.abs() <= (h + dy) * 0.577
            }
            Marker::Diamond => dx.abs() + dy.abs() <= r * 1.25,
            Marker::TriangleDown => Marker::Triangle.contains(dx, -dy),
        }
    }

    /// The marker's outline as a polygon around `(x, y)` (SVG).
    fn outline(self, (x, y): (f64, f64)) -> Vec<(f64, f64)> {
        let r = MARKER_RADIUS;
        let h = 1.25 * r;
        let pts: Vec<(f64, f64)> = match self {
            Marker::Circle => (0..16)
                .map(|k| f64::from(k) * std::f64::consts::TAU / 16.0)
                .map(|a| (r * a.cos(), r * a.sin()))
                .collect(),
            Marker::Square => vec![(-0.9 * r, -0.9 * r), (0.9 * r, -0.9 * r), (0.9 * r, 0.9 * r), (-0.9 * r, 0.9 * r)],
            Marker::Triangle => vec![(0.0, -h), (-1.5 * h * 0.577, 0.5 * h), (1.5 * h * 0.577, 0.5 * h)],
            Marker::Diamond => vec![(0.0, -h), (h, 0.0), (0.0, h), (-h, 0.0)],
            Marker::TriangleDown => vec![(0.0, h), (-1.5 * h * 0.577, -0.5 * h), (1.5 * h * 0.577, -0.5 * h)],
        };
        pts.into_iter().map(|(dx, dy)| (x + dx, y + dy)).collect()
    }
}

/// Splits the polyline `pts` into the pieces a dash pattern draws (the
/// whole line when `dash` is empty); the pattern runs on across vertices.
pub(crate) fn dash_runs(pts: &[(f64, f64)], dash: &[f64]) -> Vec<Vec<(f64, f64)>> {
    let period: f64 = dash.iter().sum();
    if dash.is_empty() || period <= 0.0 || pts.len() < 2 {
        return vec![pts.to_vec()];
    }
    let (mut runs, mut current) = (Vec::new(), vec![pts[0]]);
    let (mut k, mut left) = (0, dash[0]);
    for w in pts.windows(2) {
        let (a, b) = (w[0], w[1]);
        let len = ((b.0 - a.0).powi(2) + (b.1 - a.1).powi(2)).sqrt();
        let at = |d: f64| (a.0 + (b.0 - a.0) * d / len, a.1 + (b.1 - a.1) * d / len);
        let mut d = 0.0;
        while len - d > left {
            d += left;
            if k % 2 == 0 {
                current.push(at(d));
                runs.push(std::mem::take(&mut current));
            } else {
                current = vec![at(d)];
            }
            k = (k + 1) % dash.len();
            left = dash[k];
        }
        left -= len - d;
        if k % 2 == 0 {
            current.push(b);
        }
    }
    if k % 2 == 0 && current.len() > 1 {
        runs.push(current);
    }
    runs
}

/// Vertical text alignment relative to the anchor point.
#[derive(Clone, Copy)]
pub(crate) enum VAlign {
    /// Cap height touches the anchor.
    Top,
    /// Cap height is centred on the anchor.
    Center,
}

/// How to draw one piece of text.
#[derive(Clone, Copy)]
pub(crate) struct TextSpec {
    pub(crate) em: f64,
    pub(crate) bold: bool,
    pub(crate) h: HPos,
    pub(crate) v: VAlign,
    /// Rotated 90° counter-clockwise (reading upwards).
    pub(crate) rotated: bool,
    pub(crate) color: RGBColor,
}

impl TextSpec {
    /// Upright text.
    pub(crate) fn new(em: f64, h: HPos, v: VAlign) -> Self {
        Self { em, bold: false, h, v, rotated: false, color: TEXT }
    }
}

/// Draws primitives on a backend: anti-aliased by hand on bitmaps, as
/// native elements on SVG.
pub(crate) struct Painter<'a, DB: DrawingBackend> {
    pub(crate) area: &'a DrawingArea<DB, Shift>,
    pub(crate) raster: bool,
    pub(crate) fonts: &'static Fonts,
}

impl<DB: DrawingBackend> Painter<'_, DB>
where
    DB::ErrorType: 'static,
{
    /// Draws any plotters element.
    pub(crate) fn draw<'e, E>(&self, element: &'e E) -> Result<()>
    where
        &'e E: PointCollection<'e, (i32, i32)>,
        E: Drawable<DB>,
    {
        self.area.draw(element)?;
        Ok(())
    }

    /// Blends `color` at `alpha` into one pixel (bitmap only).
    fn blend(&self, x: i32, y: i32, color: RGBColor, alpha: f64) -> Result<()> {
        if alpha > 0.0 {
            self.area.draw_pixel((x, y), &color.mix(alpha.min(1.0)))?;
        }
        Ok(())
    }

    /// Advance width of `text` in pixels.
    pub(crate) fn text_width(&self, text: &str, em: f64, bold: bool) -> f64 {
        let font = if bold { &self.fonts.bold } else { &self.fonts.regular };
        let scaled = font.as_scaled(px_scale(font, em));
        let mut width = 0.0;
        let mut prev = None;
        for c in text.chars() {
            let id = scaled.glyph_id(c);
            if let Some(p) = prev {
                width += scaled.kern(p, id);
            }
            width += scaled.h_advance(id);
            prev = Some(id);
        }
        f64::from(width)
    }

    /// Draws `text` anchored at `(x, y)`.
    pub(crate) fn text(&self, text: &str, (x, y): (i32, i32), spec: TextSpec) -> Result<()> {
        let baseline = match spec.v {
            VAlign::Top => CAP_HEIGHT * spec.em,
            VAlign::Center => 0.5 * CAP_HEIGHT * spec.em,
        };
        if !self.raster {
            // plotters' SVG text: `VPos::Top` puts the baseline 0.76 em below
            // the anchor, and font-size is size / 1.24.
            let shift = (baseline - SVG_TOP_BASELINE * spec.em).round() as i32;
            let style = if spec.bold { FontStyle::Bold } else { FontStyle::Normal };
            let mut ts = TextStyle::from((FONT, spec.em * 1.24, style).into_font())
                .color(&spec.color)
                .pos(Pos::new(spec.h, VPos::Top));
            let at = if spec.rotated {
                ts = ts.transform(FontTransform::Rotate270);
                (x + shift, y)
            } else {
                (x, y + shift)
            };
            return self.draw(&Text::new(text, at, ts));
        }

        let font = if spec.bold { &self.fonts.bold } else { &self.fonts.regular };
        let scale = px_scale(font, spec.em);
        let scaled = font.as_scaled(scale);
        let width = self.text_width(text, spec.em, spec.bold);
        let mut pen = match spec.h {
            HPos::Left => 0.0,
            HPos::Center => -width / 2.0,
            HPos::Right => -width,
        } as f32;
        let mut prev = None;
        let mut pixels = Vec::new();
        for c in text.chars() {
            let id = scaled.glyph_id(c);
            if let Some(p) = prev {
                pen += scaled.kern(p, id);
            }
            let glyph = id.with_scale_and_position(scale, point(pen, baseline as f32));
            if let Some(outline) = font.outline_glyph(glyph) {
                let b = outline.px_bounds();
                let (bx, by) = (b.min.x as i32, b.min.y as i32);
                outline.draw(|gx, gy, cov| pixels.push((bx + gx as i32, by + gy as i32, cov)));
            }
            pen += scaled.h_advance(id);
            prev = Some(id);
        }
        for (lx, ly, cov) in pixels {
            // Local text coordinates to device pixels.
            let (px, py) = if spec.rotated { (x + ly, y - lx - 1) } else { (x + lx, y + ly) };
            self.blend(px, py, spec.color, f64::from(cov))?;
        }
        Ok(())
    }

    /// Draws a polyline of the given width through `pts`.
    pub(crate) fn polyline(&self, pts: &[(f64, f64)], color: RGBColor, width: f64) -> Result<()> {
        if pts.is_empty() {
            return Ok(());
        }
        if !self.raster {
            let path: Vec<_> = pts.iter().map(|&p| round(p)).collect();
            return self.draw(&PathElement::new(path, color.stroke_width(width.round() as u32)));
        }
        // Coverage = distance to the nearest segment, taking the maximum
        // over segments so joints are not blended twice.
        let half = width / 2.0;
        let fold = |f: fn(f64, f64) -> f64, init: f64, pick: fn(&(f64, f64)) -> f64| pts.iter().map(pick).fold(init, f);
        let x0 = (fold(f64::min, f64::INFINITY, |p| p.0) - half - 1.0).floor() as i32;
        let x1 = (fold(f64::max, f64::NEG_INFINITY, |p| p.0) + half + 1.0).ceil() as i32;
        let y0 = (fold(f64::min, f64::INFINITY, |p| p.1) - half - 1.0).floor() as i32;
        let y1 = (fold(f64::max, f64::NEG_INFINITY, |p| p.1) + half + 1.0).ceil() as i32;
        let cols = (x1 - x0 + 1) as usize;
        let mut cover = vec![0f32; cols * (y1 - y0 + 1) as usize];
        let segments: Vec<_> =
            if pts.len() == 1 { vec![(pts[0], pts[0])] } else { pts.windows(2).map(|w| (w[0], w[1])).collect() };
        for (a, b) in segments {
            let sx0 = (a.0.min(b.0) - half - 1.0).floor() as i32;
            let sx1 = (a.0.max(b.0) + half + 1.0).ceil() as i32;
            let sy0 = (a.1.min(b.1) - half - 1.0).floor() as i32;
            let sy1 = (a.1.max(b.1) + half + 1.0).ceil() as i32;
            for py in sy0..=sy1 {
                for px in sx0..=sx1 {
                    let d = dist_to_segment((f64::from(px) + 0.5, f64::from(py) + 0.5), a, b);
                    let c = (half + 0.5 - d).clamp(0.0, 1.0) as f32;
                    let cell = &mut cover[(py - y0) as usize * cols + (px - x0) as usize];
                    *cell = cell.max(c);
                }
            }
        }
        for (i, &c) in cover.iter().enumerate() {
            let (px, py) = (x0 + (i % cols) as i32, y0 + (i / cols) as i32);
            self.blend(px, py, color, f64::from(c))?;
        }
        Ok(())
    }

    /// Draws a polyline with a dash pattern ([`dash_runs`]).
    pub(crate) fn dashed(&self, pts: &[(f64, f64)], dash: &[f64], color: RGBColor, width: f64) -> Result<()> {
        for run in dash_runs(pts, dash) {
            self.polyline(&run, color, width)?;
        }
        Ok(())
    }

    /// Draws one filled marker centred at `(x, y)`.
    pub(crate) fn marker(&self, marker: Marker, (x, y): (f64, f64), color: RGBColor) -> Result<()> {
        let r = MARKER_RADIUS;
        if !self.raster {
            if let Marker::Circle = marker {
                return self.draw(&Circle::new(round((x, y)), r.round() as i32, color.filled()));
            }
            let pts: Vec<_> = marker.outline((x, y)).into_iter().map(round).collect();
            return self.draw(&Polygon::new(pts, color.filled()));
        }
        // 4x4 supersampled coverage.
        let n = 4;
        for py in (y - r - 1.0).floor() as i32..=(y + r + 1.0).ceil() as i32 {
            for px in (x - r - 1.0).floor() as i32..=(x + r + 1.0).ceil() as i32 {
                let mut hits = 0;
                for sy in 0..n {
                    for sx in 0..n {
                        let dx = f64::from(px) + (f64::from(sx) + 0.5) / f64::from(n) - x;
                        let dy = f64::from(py) + (f64::from(sy) + 0.5) / f64::from(n) - y;
                        hits += i32::from(marker.contains(dx, dy));
                    }
                }
                self.blend(px, py, color, f64::from(hits) / f64::from(n * n))?;
            }
        }
        Ok(())
    }
}

/// Pixel scale for a font size given in em pixels.
pub(crate) fn px_scale(font: &FontRef<'static>, em: f64) -> PxScale {
    let units = font.units_per_em().unwrap_or(2048.0);
    PxScale::from(em as f32 * font.height_unscaled() / units)
}

/// Rounds a point to whole pixels.
pub(crate) fn round((x, y): (f64, f64)) -> (i32, i32) {
    (x.round() as i32, y.round() as i32)
}

/// One axis: its data range and labelled ticks.
pub(crate) struct Axis {
    pub(crate) lo: f64,
    pub(crate) hi: f64,
    pub(crate) ticks: Vec<(f64, String)>,
}

impl Axis {
    /// Builds an axis over `lo..hi` with "nice" ticks.
    pub(crate) fn new(lo: f64, hi: f64, ends_matter: bool) -> Self {
        let step = tick_step(lo, hi, ends_matter);
        let fmt = TickFormat::new(lo, hi, step);
        let ticks = tick_values(lo, hi, step).into_iter().map(|v| (v, fmt.format(v))).collect();
        Self { lo, hi, ticks }
    }

    /// A log axis over exponents `lo..hi`: from the power of `base` at or
    /// below the data to the one at or above it, a tick at each power (every
    /// other one past 12), labelled with its real value.
    pub(crate) fn powers_of(base: f64, lo: f64, hi: f64) -> Self {
        let (lo, hi) = (lo.floor(), hi.ceil().max(lo.floor() + 1.0));
        let step = if hi - lo > 12.0 { 2.0 } else { 1.0 };
        let mut ticks = Vec::new();
        let mut k = lo;
        while k <= hi {
            ticks.push((k, real_value_label(base.powf(k))));
            k += step;
        }
        Self { lo, hi, ticks }
    }
}

/// Pixel rectangle, `x0 < x1`, `y0 < y1`.
#[derive(Clone, Copy)]
pub(crate) struct Rect {
    pub(crate) x0: i32,
    pub(crate) y0: i32,
    pub(crate) x1: i32,
    pub(crate) y1: i32,
}

impl Rect {
    /// The rectangle grown by `pad` pixels on every side, as the
    /// `(x0, y0, x1, y1)` box [`clip`] takes.
    pub(crate) fn bounds(self, pad: f64) -> (f64, f64, f64, f64) {
        (f64::from(self.x0) - pad, f64::from(self.y0) - pad, f64::from(self.x1) + pad, f64::from(self.y1) + pad)
    }
}

/// The part of segment `a`–`b` inside the box `(x0, y0, x1, y1)`, edges
/// included (Liang–Barsky), or `None` when it misses the box. A segment
/// with a coordinate that is not finite is refused (`None`): it has no
/// place on the page. A degenerate segment (`a == b`) is kept when its
/// point is inside.
pub(crate) fn clip(
    a: (f64, f64),
    b: (f64, f64),
    (x0, y0, x1, y1): (f64, f64, f64, f64),
) -> Option<((f64, f64), (f64, f64))> {
    if ![a.0, a.1, b.0, b.1].iter().all(|v| v.is_finite()) {
        return None;
    }
    let (dx, dy) = (b.0 - a.0, b.1 - a.1);
    let (mut t0, mut t1) = (0.0_f64, 1.0_f64);
    for (p, q) in [(-dx, a.0 - x0), (dx, x1 - a.0), (-dy, a.1 - y0), (dy, y1 - a.1)] {
        if p.abs() < 1e-12 {
            if q < 0.0 {
                return None;
            }
        } else {
            let t = q / p;
            if p < 0.0 {
                t0 = t0.max(t);
            } else {
                t1 = t1.min(t);
            }
            if t0 > t1 {
                return None;
            }
        }
    }
    Some(((a.0 + t0 * dx, a.1 + t0 * dy), (a.0 + t1 * dx, a.1 + t1 * dy)))
}

/// Maps data coordinates into the plot rectangle.
pub(crate) struct Mapper<'a> {
    pub(crate) rect: Rect,
    pub(crate) x: &'a Axis,
    pub(crate) y: &'a Axis,
}

impl Mapper<'_> {
    /// Data to (sub-)pixel coordinates.
    pub(crate) fn map(&self, x: f64, y: f64) -> (f64, f64) {
        let r = self.rect;
        let fx = (x - self.x.lo) / (self.x.hi - self.x.lo);
        let fy = (y - self.y.lo) / (self.y.hi - self.y.lo);
        (f64::from(r.x0) + fx * f64::from(r.x1 - r.x0), f64::from(r.y1) - fy * f64::from(r.y1 - r.y0))
    }

    /// Pixel column to data x.
    pub(crate) fn unmap_x(&self, px: f64) -> f64 {
        let r = self.rect;
        self.x.lo + (px - f64::from(r.x0)) / f64::from(r.x1 - r.x0) * (self.x.hi - self.x.lo)
    }
}

/// `color` blended with white: `t` = 0 keeps it, 1 gives white.
pub(crate) fn mix_white(color: RGBColor, t: f64) -> RGBColor {
    let f = |c: u8| (f64::from(c) + (255.0 - f64::from(c)) * t).round() as u8;
    RGBColor(f(color.0), f(color.1), f(color.2))
}

/// Picks a tick step of 1, 2, 2.5 or 5 × 10^k aiming at about 8 ticks. With
/// `ends_matter`, a step giving 4–13 ticks that hits both ends is preferred.
pub(crate) fn tick_step(lo: f64, hi: f64, ends_matter: bool) -> f64 {
    let span = hi - lo;
    let mag = 10f64.powf((span / 8.0).log10().floor());
    let candidates = [0.1, 0.2, 0.25, 0.5, 1.0, 2.0, 2.5, 5.0, 10.0, 20.0].map(|m| m * mag);
    if ends_matter {
        let on_grid = |v: f64, step: f64| ((v / step) - (v / step).round()).abs() < 1e-6;
        let fitting = candidates.iter().rev().find(|&&step| {
            let n = (span / step).round() + 1.0;
            (4.0..=13.0).contains(&n) && on_grid(lo, step) && on_grid(hi, step)
        });
        if let Some(&step) = fitting {
            return step;
        }
    }
    let raw = span / 8.0;
    candidates.into_iter().find(|&s| s >= raw * (1.0 - 1e-9)).unwrap_or(raw)
}

/// Multiples of `step` within `lo..=hi`; values within rounding error of an
/// end (or of zero) are snapped onto it.
pub(crate) fn tick_values(lo: f64, hi: f64, step: f64) -> Vec<f64> {
    let eps = step * 1e-6;
    let first = ((lo - eps) / step).ceil() as i64;
    let last = ((hi + eps) / step).floor() as i64;
    (first..=last)
        .map(|k| {
            let v = k as f64 * step;
            [lo, hi, 0.0].into_iter().find(|e| (v - e).abs() <= eps).unwrap_or(v)
        })
        .collect()
}

/// Tick label format shared by all ticks of an axis.
pub(crate) enum TickFormat {
    /// Fixed-point with this many decimals.
    Fixed(usize),
    /// Scientific with this many mantissa decimals.
    Sci(usize),
}

impl TickFormat {
    /// Chooses the format from the axis range and tick step.
    fn new(lo: f64, hi: f64, step: f64) -> Self {
        let top = lo.abs().max(hi.abs());
        if top > 0.0 && !(1e-3..1e6).contains(&top) {
            let exp = top.log10().floor();
            TickFormat::Sci(decimals(step / 10f64.powf(exp)))
        } else {
            TickFormat::Fixed(decimals(step))
        }
    }

    /// Formats one tick value (never as "-0").
    fn format(&self, v: f64) -> String {
        let v = if v == 0.0 { 0.0 } else { v };
        match *self {
            TickFormat::Fixed(d) => format!("{v:.d$}"),
            TickFormat::Sci(d) => format!("{v:.d$e}"),
        }
    }
}

/// Smallest number of decimals that writes `step` exactly (at most 10).
pub(crate) fn decimals(step: f64) -> usize {
    (0..10)
        .find(|&d| {
            let scaled = step * 10f64.powi(d as i32);
            (scaled - scaled.round()).abs() < 1e-6 * scaled.abs().max(1.0)
        })
        .unwrap_or(10)
}

/// A power of a base as people write it: 256, 1000, 0.01 (no exponent).
pub(crate) fn real_value_label(v: f64) -> String {
    if v >= 1.0 {
        format!("{v:.0}")
    } else {
        // Shortest decimal that reads back as v (0.1, 0.01, 0.5, 0.25).
        format!("{v}")
    }
}

/// Distance from `p` to the segment `a`–`b`.
pub(crate) fn dist_to_segment(p: (f64, f64), a: (f64, f64), b: (f64, f64)) -> f64 {
    let (dx, dy) = (b.0 - a.0, b.1 - a.1);
    let len2 = dx * dx + dy * dy;
    let t = if len2 > 0.0 { (((p.0 - a.0) * dx + (p.1 - a.1) * dy) / len2).clamp(0.0, 1.0) } else { 0.0 };
    let (qx, qy) = (a.0 + t * dx - p.0, a.1 + t * dy - p.1);
    (qx * qx + qy * qy).sqrt()
}

/// Marker radius (half side for squares).
pub(crate) const MARKER_RADIUS: f64 = 4.0;

#[cfg(test)]
mod clip_tests {
    use super::clip;

    const BOX: (f64, f64, f64, f64) = (0.0, 0.0, 10.0, 10.0);

    type Segment = ((f64, f64), (f64, f64));

    /// Whether `got` is `want` up to rounding.
    fn near(got: Option<Segment>, want: Segment) -> bool {
        let close = |a: (f64, f64), b: (f64, f64)| (a.0 - b.0).abs() < 1e-9 && (a.1 - b.1).abs() < 1e-9;
        got.is_some_and(|(a, b)| close(a, want.0) && close(b, want.1))
    }

    #[test]
    fn a_segment_inside_is_kept_whole() {
        assert_eq!(clip((1.0, 2.0), (9.0, 8.0), BOX), Some(((1.0, 2.0), (9.0, 8.0))));
        // Lying on an edge counts as inside.
        assert_eq!(clip((0.0, 3.0), (0.0, 7.0), BOX), Some(((0.0, 3.0), (0.0, 7.0))));
    }

    #[test]
    fn a_segment_outside_is_refused() {
        assert_eq!(clip((11.0, 0.0), (20.0, 10.0), BOX), None, "right of the box");
        assert_eq!(clip((-5.0, -1.0), (15.0, -1.0), BOX), None, "above it, spanning its width");
        // On a line through the box, but stopping short of it.
        assert_eq!(clip((-4.0, -4.0), (-1.0, -1.0), BOX), None);
        // Passing a corner without touching it.
        assert_eq!(clip((-1.0, 9.5), (2.0, 12.5), BOX), None);
    }

    #[test]
    fn a_crossing_segment_is_cut_at_the_edges() {
        let c = clip((-5.0, 5.0), (15.0, 5.0), BOX);
        assert!(near(c, ((0.0, 5.0), (10.0, 5.0))), "through both sides: {c:?}");
        let c = clip((5.0, 5.0), (5.0, 20.0), BOX);
        assert!(near(c, ((5.0, 5.0), (5.0, 10.0))), "from inside out through the bottom: {c:?}");
        let c = clip((-2.0, 0.0), (8.0, 5.0), BOX);
        assert!(near(c, ((0.0, 1.0), (8.0, 5.0))), "from outside in: {c:?}");
    }

    #[test]
    fn touching_a_corner_keeps_that_point() {
        let c = clip((9.0, 11.0), (11.0, 9.0), BOX);
        assert!(near(c, ((10.0, 10.0), (10.0, 10.0))), "only the corner: {c:?}");
        let c = clip((-1.0, 11.0), (0.0, 10.0), BOX);
        assert!(near(c, ((0.0, 10.0), (0.0, 10.0))), "ending on the corner: {c:?}");
        let c = clip((-1.0, 11.0), (1.0, 9.0), BOX);
        assert!(near(c, ((0.0, 10.0), (1.0, 9.0))), "entering through the corner: {c:?}");
    }

    #[test]
    fn a_degenerate_segment_is_a_point() {
        assert_eq!(clip((3.0, 4.0), (3.0, 4.0), BOX), Some(((3.0, 4.0), (3.0, 4.0))));
        assert_eq!(clip((10.0, 10.0), (10.0, 10.0), BOX), Some(((10.0, 10.0), (10.0, 10.0))), "on the corner");
        assert_eq!(clip((10.5, 4.0), (10.5, 4.0), BOX), None);
    }

    #[test]
    fn a_coordinate_that_is_not_finite_is_refused() {
        for bad in [f64::NAN, f64::INFINITY, f64::NEG_INFINITY] {
            assert_eq!(clip((bad, 5.0), (5.0, 5.0), BOX), None, "{bad} in a.x");
            assert_eq!(clip((5.0, bad), (5.0, 5.0), BOX), None, "{bad} in a.y");
            assert_eq!(clip((5.0, 5.0), (bad, 5.0), BOX), None, "{bad} in b.x");
            assert_eq!(clip((5.0, 5.0), (5.0, bad), BOX), None, "{bad} in b.y");
        }
    }
}
