//! The mission map of one episode (`auvsim show`), in the manner of the
//! paper's Fig. 3: above, the plane in km at equal scale with each vehicle's
//! planned path (dashed) and flown path (solid: on the surface; light: under
//! water), every surfacing with the ocean's displacement, the rendezvous
//! points with the wifi range R drawn round them, the links formed, the
//! satellite sessions and the replan policies labelled where they started;
//! below, one timeline strip per vehicle over simulated time (its activity,
//! and a band while a policy or the planner's orders command it). Drawn with
//! the crate's painter, so fonts and colours match the other figures.

use std::collections::BTreeSet;
use std::path::Path;

use anyhow::{Context, Result};
use plotters::coord::Shift;
use plotters::prelude::*;
use plotters::style::text_anchor::HPos;

use crate::paint::{mix_white, Axis, Mapper, Painter, Rect, TextSpec, VAlign};
use crate::paint::{AXIS_LABEL_EM, GRID, LEGEND_EDGE, LEGEND_EM, MUTED, PALETTE, TICK_EM, TITLE_EM};
use auvsim_core::tracks::{Mode, PlannedMission, TrackActivity, TrackEvent, TrackPoint};

/// What to draw: the plan and one episode's track points (merged order).
pub struct MissionMap<'a> {
    pub title: String,
    pub plan: &'a PlannedMission,
    pub points: &'a [TrackPoint],
}

const WIDTH: u32 = 1300;
const STRIP_ROW: i32 = 26;
const STRIP_GAP: i32 = 8;
/// Where the map's axes go (the legend is right of them).
const MAP_TOP: i32 = 58;
const MAP_BOTTOM: i32 = 600;
const MAP_LEFT: i32 = 80;
const MAP_RIGHT: i32 = 850;
const LEGEND_LEFT: i32 = 880;
/// The row of insets, when there are any.
const INSET_TOP: i32 = 690;
const INSET_HEIGHT: i32 = 200;
const INSET_WIDTH: i32 = 290;
const MAX_INSETS: usize = 4;
/// The strips' top: below the insets, or below the map when there are none.
const STRIP_TOP_INSETS: i32 = 960;
const STRIP_TOP_PLAIN: i32 = 690;

/// A map's cost follows what it shows, not how long the episode ran (a
/// failed episode that reached `run.max_sim_time_s` has hundreds of
/// thousands of points, issue 21): above this many items in one layer
/// (a vehicle's flown legs, its surfacings; the links, sessions, policy
/// markers), an item that falls on the same pixels as one already drawn
/// is drawn once, and at most this many distinct items are drawn.
pub const MAX_DRAWN: usize = 3000;
/// Policy runs labelled at most; the others are marked, not labelled.
pub const MAX_LABELS: usize = 40;
/// Above this many activity intervals, a vehicle's strip shows in each
/// pixel column the activity (and mode) that fills most of it.
pub const MAX_STRIP_INTERVALS: usize = 2 * WIDTH as usize;

/// The ocean's displacement arrows.
const OCEAN: RGBColor = RGBColor(0x17, 0xbe, 0xcf);
const LINK: RGBColor = RGBColor(0x2c, 0xa0, 0x2c);
const SATELLITE: RGBColor = RGBColor(0xd6, 0x27, 0x28);
const POLICY: RGBColor = RGBColor(0xbc, 0xbd, 0x22);
const PLANNER: RGBColor = RGBColor(0xe3, 0x77, 0xc2);
const RANGE: RGBColor = RGBColor(0x7f, 0x7f, 0x7f);

/// Vehicle colours: Okabe–Ito without the colours that mean something here
/// (green links, vermillion satellite, sky-blue ocean).
fn vehicle_color(k: usize) -> RGBColor {
    vehicle_style(k).color
}

/// How vehicle `k` is drawn: its colour, the marker of its END and its dash
/// on the surface, so two vehicles on nearly one path stay apart without
/// colour (issue 23). Colour and marker pairs repeat only after 20 vehicles.
pub fn vehicle_style(k: usize) -> crate::paint::Style {
    const ORDER: [usize; 5] = [0, 1, 4, 6, 7];
    const MARKERS: [crate::paint::Marker; 4] = [
        crate::paint::Marker::Square,
        crate::paint::Marker::Diamond,
        crate::paint::Marker::Triangle,
        crate::paint::Marker::TriangleDown,
    ];
    const DASHES: [&[f64]; 2] = [&[], &[12.0, 6.0]];
    crate::paint::Style {
        color: PALETTE[ORDER[k % ORDER.len()]],
        marker: MARKERS[k % MARKERS.len()],
        dash: DASHES[k % 2],
    }
}

/// A strip's colour for an activity (`None`: nothing drawn).
fn activity_color(a: TrackActivity) -> Option<RGBColor> {
    Some(match a {
        TrackActivity::Diving => RGBColor(0x1f, 0x3b, 0x73),
        TrackActivity::Transit => RGBColor(0x6b, 0xae, 0xd6),
        TrackActivity::Surfaced | TrackActivity::Surfacing => RGBColor(0xd0, 0xd0, 0xd0),
        TrackActivity::Listening => RGBColor(0xff, 0x7f, 0x0e),
        TrackActivity::Linked => LINK,
        TrackActivity::Satellite => SATELLITE,
        TrackActivity::Holding => RGBColor(0x94, 0x67, 0xbd),
        TrackActivity::Done => return None,
    })
}

/// The legend of the strips: (label, colour).
const STRIP_LEGEND: [(&str, TrackActivity); 7] = [
    ("diving (YOYO)", TrackActivity::Diving),
    ("surface transit (GOTO)", TrackActivity::Transit),
    ("surfaced", TrackActivity::Surfaced),
    ("listening", TrackActivity::Listening),
    ("linked", TrackActivity::Linked),
    ("satellite session", TrackActivity::Satellite),
    ("holding", TrackActivity::Holding),
];

/// One layer's items, thinned as [`MAX_DRAWN`] says: all of them when
/// they are few (a map of a normal episode is drawn exactly as it comes).
struct Layer {
    all: bool,
    seen: BTreeSet<[i32; 5]>,
}

impl Layer {
    fn new(items: usize) -> Layer {
        Layer { all: items <= MAX_DRAWN, seen: BTreeSet::new() }
    }

    /// Whether to draw the item whose pixels (and style) are `key`.
    fn admit(&mut self, key: [i32; 5]) -> bool {
        self.all || (self.seen.len() < MAX_DRAWN && self.seen.insert(key))
    }
}

/// The pixels of a segment from `a` to `b` drawn in `style`, as a [`Layer`] key.
fn key(a: (f64, f64), b: (f64, f64), style: i32) -> [i32; 5] {
    let (a, b) = (crate::paint::round(a), crate::paint::round(b));
    [a.0, a.1, b.0, b.1, style]
}

/// Renders the map to a PNG and an SVG of the same layout.
pub fn render(map: &MissionMap, png: &Path, svg: &Path) -> Result<()> {
    let layout = Layout::of(map);
    let bitmap = BitMapBackend::new(png, (WIDTH, layout.height)).into_drawing_area();
    paint(&bitmap, true, map, &layout).with_context(|| format!("rendering PNG {}", png.display()))?;
    drop(bitmap);
    let vector = SVGBackend::new(svg, (WIDTH, layout.height)).into_drawing_area();
    paint(&vector, false, map, &layout).with_context(|| format!("rendering SVG {}", svg.display()))?;
    drop(vector);
    crate::paint::ensure_written(png)?;
    crate::paint::ensure_written(svg)
}

/// A close-up: the window around a place where a rationale failed.
struct Inset {
    centre: (f64, f64),
    /// Half the window's height, km (its width follows the box's shape).
    half_km: f64,
}

/// Where things go, decided from the data before drawing.
struct Layout {
    height: u32,
    insets: Vec<Inset>,
    strip_top: i32,
}

impl Layout {
    fn of(map: &MissionMap) -> Layout {
        let insets = insets(map);
        let strip_top = if insets.is_empty() { STRIP_TOP_PLAIN } else { STRIP_TOP_INSETS };
        let n = map.plan.paths.len().max(1) as i32;
        let height = (strip_top + n * (STRIP_ROW + STRIP_GAP) + 110) as u32;
        Layout { height, insets, strip_top }
    }
}

/// Up to four places where rationales failed (their targets P), in the order they first failed.
fn insets(map: &MissionMap) -> Vec<Inset> {
    let r = map.plan.wifi_range_km;
    let mut out: Vec<Inset> = Vec::new();
    for pt in map.points.iter().filter(|q| q.track.event == TrackEvent::RationaleFailed) {
        let Some([x, y]) = pt.track.to else { continue };
        if out.iter().any(|i| (i.centre.0 - x).abs() < 1e-6 && (i.centre.1 - y).abs() < 1e-6) {
            continue;
        }
        if out.len() == MAX_INSETS {
            break;
        }
        // Everything the vehicles did within 1.5 km of P, with R's circle.
        let reach = map
            .points
            .iter()
            .map(|q| ((q.track.x - x).powi(2) + (q.track.y - y).powi(2)).sqrt())
            .filter(|d| *d <= 1.5)
            .fold(1.5 * r, f64::max);
        out.push(Inset { centre: (x, y), half_km: (reach * 1.2).clamp(0.02, 1.5) });
    }
    out
}

/// The vehicles' points, one list per vehicle in id order.
fn by_vehicle<'a>(map: &MissionMap<'a>) -> Vec<(u16, Vec<&'a TrackPoint>)> {
    map.plan.paths.iter().map(|(auv, _)| (*auv, map.points.iter().filter(|p| p.track.auv == *auv).collect())).collect()
}

fn paint<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    raster: bool,
    map: &MissionMap,
    layout: &Layout,
) -> Result<()>
where
    DB::ErrorType: 'static,
{
    let p = Painter { area, raster, fonts: crate::paint::fonts()? };
    area.fill(&WHITE)?;
    let mut title = TextSpec::new(TITLE_EM, HPos::Center, VAlign::Center);
    title.bold = true;
    p.text(&map.title, (WIDTH as i32 / 2, 28), title)?;
    let vehicles = by_vehicle(map);
    let (rect, x, y) = map_axes(map);
    let m = Mapper { rect, x: &x, y: &y };
    draw_map_axes(&p, &m)?;
    draw_scene(&p, &m, map, &vehicles, true)?;
    // Where the insets are, lettered.
    for (k, inset) in layout.insets.iter().enumerate() {
        let (hx, hy) = inset_half(inset);
        let a = m.map(inset.centre.0 - hx, inset.centre.1 + hy);
        let b = m.map(inset.centre.0 + hx, inset.centre.1 - hy);
        let c = Clipped { p: &p, rect };
        c.line(&[a, (b.0, a.1), b, (a.0, b.1), a], BLACK, 1.0)?;
        let at = crate::paint::round((a.0 - 3.0, a.1));
        if inside((f64::from(at.0) - 8.0, f64::from(at.1)), rect, 6.0) {
            let mut spec = TextSpec::new(TICK_EM, HPos::Right, VAlign::Center);
            spec.bold = true;
            p.text(&letter(k), at, spec)?;
        }
    }
    p.draw(&Rectangle::new([(rect.x0, rect.y0), (rect.x1, rect.y1)], BLACK.stroke_width(1)))?;
    if map.points.is_empty() {
        let mut spec = TextSpec::new(AXIS_LABEL_EM, HPos::Center, VAlign::Center);
        spec.color = MUTED;
        p.text("no track points", ((rect.x0 + rect.x1) / 2, (rect.y0 + rect.y1) / 2), spec)?;
    }
    draw_legend(&p, LEGEND_LEFT, &vehicles, map)?;
    draw_insets(&p, map, &vehicles, &layout.insets)?;
    draw_strips(&p, map, &vehicles, layout.strip_top)?;
    area.present()?;
    Ok(())
}

fn letter(k: usize) -> String {
    char::from(b'A' + k as u8).to_string()
}

/// An inset's half width and height, km (the box's shape, equal scale).
fn inset_half(i: &Inset) -> (f64, f64) {
    (i.half_km * f64::from(INSET_WIDTH) / f64::from(INSET_HEIGHT), i.half_km)
}

/// The row of insets: each a close-up of the scene at equal scale.
fn draw_insets<DB: DrawingBackend>(
    p: &Painter<DB>,
    map: &MissionMap,
    vehicles: &[(u16, Vec<&TrackPoint>)],
    insets: &[Inset],
) -> Result<()>
where
    DB::ErrorType: 'static,
{
    if insets.is_empty() {
        return Ok(());
    }
    let mut spec = TextSpec::new(AXIS_LABEL_EM, HPos::Center, VAlign::Center);
    spec.bold = true;
    p.text("close-ups where a rationale failed (same scale in x and y)", (WIDTH as i32 / 2, INSET_TOP - 22), spec)?;
    let gap = 20;
    let total = insets.len() as i32 * INSET_WIDTH + (insets.len() as i32 - 1) * gap;
    let mut x0 = (WIDTH as i32 - total) / 2;
    for (k, inset) in insets.iter().enumerate() {
        let rect = Rect { x0, y0: INSET_TOP, x1: x0 + INSET_WIDTH, y1: INSET_TOP + INSET_HEIGHT };
        let (hx, hy) = inset_half(inset);
        let (cx, cy) = inset.centre;
        let (ax, ay) =
            (Axis { lo: cx - hx, hi: cx + hx, ticks: vec![] }, Axis { lo: cy - hy, hi: cy + hy, ticks: vec![] });
        let m = Mapper { rect, x: &ax, y: &ay };
        draw_scene(p, &m, map, vehicles, true)?;
        p.draw(&Rectangle::new([(rect.x0, rect.y0), (rect.x1, rect.y1)], BLACK.stroke_width(1)))?;
        let mut spec = TextSpec::new(TICK_EM, HPos::Left, VAlign::Center);
        spec.bold = true;
        p.text(&format!("{}  P = ({}, {})", letter(k), short(cx), short(cy)), (rect.x0 + 6, rect.y0 + 11), spec)?;
        // A scale bar of a round length, bottom left.
        let km = nice_length(hx * 0.6);
        let px_per_km = f64::from(INSET_WIDTH) / (2.0 * hx);
        let (bx, by) = (f64::from(rect.x0 + 10), f64::from(rect.y1 - 12));
        p.polyline(&[(bx, by), (bx + km * px_per_km, by)], BLACK, 2.0)?;
        let label = if km < 1.0 { format!("{} m", short(km * 1000.0)) } else { format!("{} km", short(km)) };
        p.text(
            &label,
            ((bx + km * px_per_km) as i32 + 6, by as i32),
            TextSpec::new(TICK_EM, HPos::Left, VAlign::Center),
        )?;
        x0 += INSET_WIDTH + gap;
    }
    Ok(())
}

/// 1, 2 or 5 × 10^k not above `x`.
fn nice_length(x: f64) -> f64 {
    let mag = 10f64.powf(x.log10().floor());
    [5.0, 2.0, 1.0].into_iter().map(|m| m * mag).find(|v| *v <= x).unwrap_or(mag)
}

/// A number without trailing zeros (up to six decimals).
fn short(v: f64) -> String {
    let s = format!("{v:.6}");
    s.trim_end_matches('0').trim_end_matches('.').to_string()
}

/// The map's rectangle and axes: every point drawn, padded, at equal scale in x and y.
fn map_axes(map: &MissionMap) -> (Rect, Axis, Axis) {
    let (mut x0, mut x1, mut y0, mut y1) = (f64::INFINITY, f64::NEG_INFINITY, f64::INFINITY, f64::NEG_INFINITY);
    let mut add = |x: f64, y: f64| {
        if x.is_finite() && y.is_finite() {
            x0 = x0.min(x);
            x1 = x1.max(x);
            y0 = y0.min(y);
            y1 = y1.max(y);
        }
    };
    for (_, path) in &map.plan.paths {
        for &(x, y, _) in path {
            add(x, y);
        }
    }
    let r = map.plan.wifi_range_km;
    for (_, _, (x, y)) in &map.plan.rendezvous {
        add(x - r, y - r);
        add(x + r, y + r);
    }
    for pt in map.points {
        add(pt.track.x, pt.track.y);
        if let Some([x, y]) = pt.track.to {
            add(x, y);
        }
    }
    if !x0.is_finite() {
        (x0, x1, y0, y1) = (0.0, 1.0, 0.0, 1.0);
    }
    let pad = 0.05 * (x1 - x0).max(y1 - y0).max(0.2);
    let (mut x0, mut x1, mut y0, mut y1) = (x0 - pad, x1 + pad, y0 - pad, y1 + pad);
    // Equal scale: widen the shorter side of the data to the box's shape.
    let (w, h) = (f64::from(MAP_RIGHT - MAP_LEFT), f64::from(MAP_BOTTOM - MAP_TOP));
    let scale = (w / (x1 - x0)).min(h / (y1 - y0));
    let (need_x, need_y) = (w / scale, h / scale);
    let (cx, cy) = ((x0 + x1) / 2.0, (y0 + y1) / 2.0);
    (x0, x1) = (cx - need_x / 2.0, cx + need_x / 2.0);
    (y0, y1) = (cy - need_y / 2.0, cy + need_y / 2.0);
    let rect = Rect { x0: MAP_LEFT, y0: MAP_TOP, x1: MAP_RIGHT, y1: MAP_BOTTOM };
    (rect, Axis::new(x0, x1, false), Axis::new(y0, y1, false))
}

fn draw_map_axes<DB: DrawingBackend>(p: &Painter<DB>, m: &Mapper) -> Result<()>
where
    DB::ErrorType: 'static,
{
    let r = m.rect;
    for (v, label) in &m.x.ticks {
        let px = m.map(*v, m.y.lo).0.round() as i32;
        p.draw(&PathElement::new(vec![(px, r.y0), (px, r.y1)], GRID.stroke_width(1)))?;
        p.draw(&PathElement::new(vec![(px, r.y1), (px, r.y1 + 5)], BLACK.stroke_width(1)))?;
        p.text(label, (px, r.y1 + 10), TextSpec::new(TICK_EM, HPos::Center, VAlign::Top))?;
    }
    for (v, label) in &m.y.ticks {
        let py = m.map(m.x.lo, *v).1.round() as i32;
        p.draw(&PathElement::new(vec![(r.x0, py), (r.x1, py)], GRID.stroke_width(1)))?;
        p.draw(&PathElement::new(vec![(r.x0 - 5, py), (r.x0, py)], BLACK.stroke_width(1)))?;
        p.text(label, (r.x0 - 9, py), TextSpec::new(TICK_EM, HPos::Right, VAlign::Center))?;
    }
    let spec = TextSpec::new(AXIS_LABEL_EM, HPos::Center, VAlign::Center);
    p.text("x (km)", ((r.x0 + r.x1) / 2, r.y1 + 45), spec)?;
    p.text("y (km)", (20, (r.y0 + r.y1) / 2), TextSpec { rotated: true, ..spec })
}

/// A circle of radius `r` pixels as a closed polyline.
fn ring(c: (f64, f64), r: f64) -> Vec<(f64, f64)> {
    (0..=72)
        .map(|k| f64::from(k) * std::f64::consts::TAU / 72.0)
        .map(|a| (c.0 + r * a.cos(), c.1 + r * a.sin()))
        .collect()
}

/// The part of segment `a`–`b` inside `r` (Liang–Barsky), if any.
fn clip(a: (f64, f64), b: (f64, f64), r: Rect) -> Option<((f64, f64), (f64, f64))> {
    let (dx, dy) = (b.0 - a.0, b.1 - a.1);
    let (mut t0, mut t1) = (0.0_f64, 1.0_f64);
    let edges = [
        (-dx, a.0 - f64::from(r.x0)),
        (dx, f64::from(r.x1) - a.0),
        (-dy, a.1 - f64::from(r.y0)),
        (dy, f64::from(r.y1) - a.1),
    ];
    for (p, q) in edges {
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

fn inside(c: (f64, f64), r: Rect, margin: f64) -> bool {
    c.0 >= f64::from(r.x0) + margin
        && c.0 <= f64::from(r.x1) - margin
        && c.1 >= f64::from(r.y0) + margin
        && c.1 <= f64::from(r.y1) - margin
}

/// Draws primitives clipped to one rectangle (the map, or an inset).
struct Clipped<'p, 'a, DB: DrawingBackend> {
    p: &'p Painter<'a, DB>,
    rect: Rect,
}

impl<DB: DrawingBackend> Clipped<'_, '_, DB>
where
    DB::ErrorType: 'static,
{
    fn line(&self, pts: &[(f64, f64)], color: RGBColor, width: f64) -> Result<()> {
        for w in pts.windows(2) {
            if let Some((a, b)) = clip(w[0], w[1], self.rect) {
                self.p.polyline(&[a, b], color, width)?;
            }
        }
        Ok(())
    }

    /// A line through `pts` with a dash pattern (solid when empty).
    fn styled(&self, pts: &[(f64, f64)], dash: &[f64], color: RGBColor, width: f64) -> Result<()> {
        for run in crate::paint::dash_runs(pts, dash) {
            self.line(&run, color, width)?;
        }
        Ok(())
    }

    /// A vehicle's marker centred at `c` (only if it fits).
    fn marker(&self, marker: crate::paint::Marker, c: (f64, f64), color: RGBColor) -> Result<()> {
        if !inside(c, self.rect, 6.0) {
            return Ok(());
        }
        self.p.marker(marker, c, color)
    }

    /// A dashed line through `pts`: `on` pixels drawn, `off` left out.
    fn dashed(&self, pts: &[(f64, f64)], color: RGBColor, width: f64) -> Result<()> {
        let (on, off): (f64, f64) = (9.0, 6.0);
        let mut phase: f64 = 0.0;
        for w in pts.windows(2) {
            let (a, b) = (w[0], w[1]);
            let len = ((b.0 - a.0).powi(2) + (b.1 - a.1).powi(2)).sqrt();
            let at = |d: f64| (a.0 + (b.0 - a.0) * d / len, a.1 + (b.1 - a.1) * d / len);
            let mut d = 0.0;
            while d < len {
                let in_dash = phase < on;
                let left = if in_dash { on - phase } else { on + off - phase };
                let step = left.min(len - d);
                if in_dash {
                    self.line(&[at(d), at(d + step)], color, width)?;
                }
                d += step;
                phase = (phase + step) % (on + off);
            }
        }
        Ok(())
    }

    /// An arrow from `a` to `b` (head only when it is long enough to show).
    fn arrow(&self, a: (f64, f64), b: (f64, f64), color: RGBColor) -> Result<()> {
        let (dx, dy) = (b.0 - a.0, b.1 - a.1);
        let len = (dx * dx + dy * dy).sqrt();
        if len < 0.5 {
            return Ok(());
        }
        self.line(&[a, b], color, 1.5)?;
        if len >= 10.0 {
            let (ux, uy) = (dx / len, dy / len);
            let head = 7.0;
            let l = (b.0 - head * ux - 0.5 * head * uy, b.1 - head * uy + 0.5 * head * ux);
            let r = (b.0 - head * ux + 0.5 * head * uy, b.1 - head * uy - 0.5 * head * ux);
            self.line(&[l, b, r], color, 1.5)?;
        }
        Ok(())
    }

    /// A filled disc of radius `r` pixels (only if it fits).
    fn disc(&self, c: (f64, f64), r: f64, color: RGBColor) -> Result<()> {
        if !inside(c, self.rect, r) {
            return Ok(());
        }
        let pts: Vec<(i32, i32)> = ring(c, r).into_iter().map(crate::paint::round).collect();
        self.p.draw(&Polygon::new(pts, color.filled()))?;
        self.p.polyline(&ring(c, r), color, 1.0)
    }

    /// A filled triangle pointing up, centred at `c`.
    fn triangle(&self, c: (f64, f64), r: f64, color: RGBColor) -> Result<()> {
        if !inside(c, self.rect, r) {
            return Ok(());
        }
        let pts = [(c.0, c.1 - r), (c.0 - 0.87 * r, c.1 + 0.5 * r), (c.0 + 0.87 * r, c.1 + 0.5 * r), (c.0, c.1 - r)];
        self.p.draw(&Polygon::new(pts.iter().map(|&q| crate::paint::round(q)).collect::<Vec<_>>(), color.filled()))?;
        self.p.polyline(&pts, color, 1.0)
    }

    fn square(&self, c: (f64, f64), half: f64, color: RGBColor) -> Result<()> {
        if !inside(c, self.rect, half) {
            return Ok(());
        }
        let (a, b) = (crate::paint::round((c.0 - half, c.1 - half)), crate::paint::round((c.0 + half, c.1 + half)));
        self.p.draw(&Rectangle::new([a, b], color.filled()))
    }

    fn cross(&self, c: (f64, f64), half: f64, color: RGBColor) -> Result<()> {
        self.line(&[(c.0 - half, c.1), (c.0 + half, c.1)], color, 1.5)?;
        self.line(&[(c.0, c.1 - half), (c.0, c.1 + half)], color, 1.5)
    }

    /// Text on a light box, if its anchor is inside.
    fn label(&self, text: &str, at: (i32, i32), color: RGBColor) -> Result<()> {
        if !inside((f64::from(at.0), f64::from(at.1)), self.rect, 2.0) {
            return Ok(());
        }
        let w = self.p.text_width(text, TICK_EM, false).ceil() as i32;
        let w = w.min(self.rect.x1 - at.0 - 2);
        let half = TICK_EM as i32 / 2 + 2;
        self.p
            .draw(&Rectangle::new([(at.0 - 2, at.1 - half), (at.0 + w + 2, at.1 + half)], WHITE.mix(0.8).filled()))?;
        self.p.text(text, at, TextSpec { color, ..TextSpec::new(TICK_EM, HPos::Left, VAlign::Center) })
    }
}

/// Everything in the plane, mapped by `m` and clipped to its rectangle.
fn draw_scene<DB: DrawingBackend>(
    p: &Painter<DB>,
    m: &Mapper,
    map: &MissionMap,
    vehicles: &[(u16, Vec<&TrackPoint>)],
    labels: bool,
) -> Result<()>
where
    DB::ErrorType: 'static,
{
    let c = Clipped { p, rect: m.rect };
    let scale = m.map(1.0, 0.0).0 - m.map(0.0, 0.0).0;
    // Rendezvous with the wifi range.
    let radius = map.plan.wifi_range_km * scale;
    for (_, _, (x, y)) in &map.plan.rendezvous {
        let centre = m.map(*x, *y);
        if radius >= 1.0 {
            if inside(centre, m.rect, radius) {
                let pts: Vec<(i32, i32)> = ring(centre, radius).into_iter().map(crate::paint::round).collect();
                p.draw(&Polygon::new(pts, RANGE.mix(0.12).filled()))?;
            }
            c.line(&ring(centre, radius), RANGE, 1.0)?;
        }
        c.cross(centre, 4.0, BLACK)?;
    }
    // Planned paths, dashed.
    for (k, (_, path)) in map.plan.paths.iter().enumerate() {
        let pts: Vec<(f64, f64)> = path.iter().map(|&(x, y, _)| m.map(x, y)).collect();
        c.dashed(&pts, mix_white(vehicle_color(k), 0.35), 1.5)?;
    }
    // Flown legs: solid on the surface, light under water; a surfacing's
    // displacement is an ocean arrow, not a leg.
    for (k, (_, pts)) in vehicles.iter().enumerate() {
        let color = vehicle_color(k);
        let mut layer = Layer::new(pts.len());
        for w in pts.windows(2) {
            let (a, b) = (w[0], w[1]);
            let (pa, pb) = (m.map(a.track.x, a.track.y), m.map(b.track.x, b.track.y));
            if b.track.event != TrackEvent::Surfaced && pa != pb {
                let diving = a.track.activity == TrackActivity::Diving;
                if !layer.admit(key(pa, pb, i32::from(diving))) {
                    continue;
                }
                match diving {
                    true => c.line(&[pa, pb], mix_white(color, 0.45), 2.0)?,
                    false => c.styled(&[pa, pb], vehicle_style(k).dash, color, 3.0)?,
                }
            }
        }
    }
    // On top: a GOTO back to P runs along its displacement the other way.
    for (k, (_, pts)) in vehicles.iter().enumerate() {
        let mut layer = Layer::new(pts.len());
        for w in pts.windows(2).filter(|w| w[1].track.event == TrackEvent::Surfaced) {
            let (a, b) = (m.map(w[0].track.x, w[0].track.y), m.map(w[1].track.x, w[1].track.y));
            if layer.admit(key(a, b, 0)) {
                c.arrow(a, b, OCEAN)?;
                c.disc(b, 3.0, vehicle_color(k))?;
            }
        }
    }
    // Links: a segment between the two vehicles where the link formed.
    let mut layer = Layer::new(map.points.len());
    for pt in map.points.iter().filter(|q| q.track.event == TrackEvent::Linked) {
        let a = m.map(pt.track.x, pt.track.y);
        for other in pt.partners().iter().filter(|o| *o > pt.track.auv) {
            let theirs = vehicles.iter().find(|(auv, _)| *auv == other).map(|(_, pts)| pts.as_slice());
            if let Some((x, y)) = theirs.and_then(|pts| auvsim_core::tracks::position_in(pts, pt.t_us)) {
                let b = m.map(x, y);
                if layer.admit(key(a, b, 0)) {
                    c.line(&[a, b], LINK, 1.5)?;
                    c.line(&ring(((a.0 + b.0) / 2.0, (a.1 + b.1) / 2.0), 7.0), LINK, 2.0)?;
                }
            }
        }
    }
    // Start (black) and END (vehicle colour).
    for (k, (_, pts)) in vehicles.iter().enumerate() {
        if let Some(first) = pts.first() {
            c.square(m.map(first.track.x, first.track.y), 5.0, BLACK)?;
        }
        if let Some(end) = pts.iter().find(|q| q.track.event == TrackEvent::End) {
            c.marker(vehicle_style(k).marker, m.map(end.track.x, end.track.y), vehicle_color(k))?;
        }
    }
    // A lost vehicle (fault plan): a cross at its last known position.
    for pt in map.points.iter().filter(|q| q.track.event == TrackEvent::Lost) {
        let (x, y) = m.map(pt.track.x, pt.track.y);
        c.line(&[(x - 7.0, y - 7.0), (x + 7.0, y + 7.0)], BLACK, 2.5)?;
        c.line(&[(x - 7.0, y + 7.0), (x + 7.0, y - 7.0)], BLACK, 2.5)?;
    }
    // Satellite sessions, then policies on top.
    let mut layer = Layer::new(map.points.len());
    for pt in map.points.iter().filter(|q| q.track.event == TrackEvent::Satellite) {
        let at = m.map(pt.track.x, pt.track.y);
        if layer.admit(key(at, at, 0)) {
            c.triangle((at.0, at.1 - 9.0), 6.0, SATELLITE)?;
        }
    }
    let mut placed: Vec<(i32, i32)> = Vec::new();
    let mut layer = Layer::new(map.points.len());
    for pt in map.points.iter().filter(|q| q.track.event == TrackEvent::Policy) {
        let Mode::Policy(kind) = pt.track.mode else { continue };
        let at = m.map(pt.track.x, pt.track.y);
        if !layer.admit(key(at, at, 0)) {
            continue;
        }
        c.disc(at, 4.5, POLICY)?;
        if inside(at, m.rect, 4.5) {
            p.polyline(&ring(at, 4.5), BLACK, 1.0)?;
        }
        if labels && placed.len() < MAX_LABELS {
            // Labels at one place stack downwards, as far as the map goes.
            let mut spot = crate::paint::round((at.0 + 9.0, at.1 - 10.0));
            while spot.1 <= m.rect.y1 && placed.iter().any(|q| (q.0 - spot.0).abs() < 120 && (q.1 - spot.1).abs() < 16)
            {
                spot.1 += 16;
            }
            placed.push(spot);
            let k = vehicles.iter().position(|(a, _)| *a == pt.track.auv).unwrap_or(0);
            c.label(&format!("{} (auv:{})", kind.name(), pt.track.auv), spot, vehicle_color(k))?;
        }
    }
    Ok(())
}

/// The legend right of the map, then a few numbers of the episode.
fn draw_legend<DB: DrawingBackend>(
    p: &Painter<DB>,
    x0: i32,
    vehicles: &[(u16, Vec<&TrackPoint>)],
    map: &MissionMap,
) -> Result<()>
where
    DB::ErrorType: 'static,
{
    let x1 = WIDTH as i32 - 16;
    let row = 24;
    let items = vehicles.len() * 2 + 7;
    let y0 = MAP_TOP;
    let y1 = y0 + 12 + row * items as i32;
    p.draw(&Rectangle::new([(x0, y0), (x1, y1)], LEGEND_EDGE.stroke_width(1)))?;
    let c = Clipped { p, rect: Rect { x0, y0, x1, y1 } };
    let (sx0, sx1) = (f64::from(x0 + 10), f64::from(x0 + 44));
    let mid = (sx0 + sx1) / 2.0;
    let text_x = x0 + 52;
    let spec = TextSpec::new(LEGEND_EM, HPos::Left, VAlign::Center);
    let mut y = y0 + 6 + row / 2;
    let line = |label: &str, y: i32| p.text(label, (text_x, y), spec);
    for (k, (auv, _)) in vehicles.iter().enumerate() {
        let col = vehicle_color(k);
        let fy = f64::from(y);
        c.styled(&[(sx0, fy), (sx1, fy)], vehicle_style(k).dash, col, 2.5)?;
        c.marker(vehicle_style(k).marker, (mid, fy), col)?;
        line(&format!("auv:{auv} flown on the surface (GOTO)"), y)?;
        y += row;
        let fy = f64::from(y);
        c.line(&[(sx0, fy), (sx1, fy)], mix_white(col, 0.45), 2.0)?;
        line(&format!("auv:{auv} flown submerged (YOYO)"), y)?;
        y += row;
    }
    let fy = f64::from(y);
    c.dashed(&[(sx0, fy), (sx1, fy)], mix_white(MUTED, 0.2), 1.5)?;
    line("planned path", y)?;
    y += row;
    c.arrow((sx0 + 4.0, f64::from(y)), (sx1 - 4.0, f64::from(y)), OCEAN)?;
    line("surfacing: ocean displacement", y)?;
    y += row;
    let at = (mid, f64::from(y));
    c.line(&ring(at, 9.0), RANGE, 1.0)?;
    c.cross(at, 4.0, BLACK)?;
    line(&format!("rendezvous P, wifi range R = {} km", short(map.plan.wifi_range_km)), y)?;
    y += row;
    let at = (mid, f64::from(y));
    c.line(&[(sx0 + 8.0, at.1), (sx1 - 8.0, at.1)], LINK, 1.5)?;
    c.line(&ring(at, 7.0), LINK, 2.0)?;
    line("wifi link formed", y)?;
    y += row;
    c.triangle((mid, f64::from(y)), 6.0, SATELLITE)?;
    line("satellite session opened", y)?;
    y += row;
    c.disc((mid, f64::from(y)), 4.5, POLICY)?;
    p.polyline(&ring((mid, f64::from(y)), 4.5), BLACK, 1.0)?;
    line("replan policy started (labelled)", y)?;
    y += row;
    c.square((mid - 8.0, f64::from(y)), 5.0, BLACK)?;
    c.marker(vehicle_style(0).marker, (mid + 8.0, f64::from(y)), vehicle_color(0))?;
    line("start, END (the vehicle's marker)", y)?;

    // The episode in numbers.
    let mut y = y1 + 28;
    let count = |e: TrackEvent| map.points.iter().filter(|q| q.track.event == e).count();
    let end = map.points.iter().filter(|q| q.track.event == TrackEvent::End).map(|q| q.t_us).max();
    let mut facts = vec![match end {
        Some(t) => format!("team completion {:.1} s", t as f64 / 1e6),
        None => "not every vehicle reached END".to_string(),
    }];
    facts.push(format!("{} wifi links formed", count(TrackEvent::Linked) / 2));
    facts.push(format!("{} rationale failures", count(TrackEvent::RationaleFailed)));
    facts.push(format!("{} policy runs", count(TrackEvent::Policy)));
    facts.push(format!("{} satellite sessions", count(TrackEvent::Satellite)));
    for pt in map.points.iter().filter(|q| q.track.event == TrackEvent::Lost) {
        facts.push(format!("\u{2716} auv:{} lost at {:.1} s (fault plan)", pt.track.auv, pt.t_us as f64 / 1e6));
    }
    for f in facts {
        p.text(&f, (x0, y), spec)?;
        y += 20;
    }
    Ok(())
}

/// One strip per vehicle over simulated time, with the mode band on top.
fn draw_strips<DB: DrawingBackend>(
    p: &Painter<DB>,
    map: &MissionMap,
    vehicles: &[(u16, Vec<&TrackPoint>)],
    strip_top: i32,
) -> Result<()>
where
    DB::ErrorType: 'static,
{
    let mut spec = TextSpec::new(AXIS_LABEL_EM, HPos::Center, VAlign::Center);
    spec.bold = true;
    p.text("activity over simulated time", (WIDTH as i32 / 2, strip_top - 22), spec)?;
    let t_end = map.points.iter().map(|q| q.t_us).max().unwrap_or(0).max(1) as f64 / 1e6;
    let n = vehicles.len().max(1) as i32;
    let rect = Rect { x0: MAP_LEFT, y0: strip_top, x1: WIDTH as i32 - 30, y1: strip_top + n * (STRIP_ROW + STRIP_GAP) };
    let x = Axis::new(0.0, t_end, false);
    let y = Axis { lo: 0.0, hi: 1.0, ticks: vec![] };
    let m = Mapper { rect, x: &x, y: &y };
    for (v, label) in &x.ticks {
        let px = m.map(*v, 0.0).0.round() as i32;
        p.draw(&PathElement::new(vec![(px, rect.y0), (px, rect.y1)], GRID.stroke_width(1)))?;
        p.draw(&PathElement::new(vec![(px, rect.y1), (px, rect.y1 + 5)], BLACK.stroke_width(1)))?;
        p.text(label, (px, rect.y1 + 10), TextSpec::new(TICK_EM, HPos::Center, VAlign::Top))?;
    }
    let px = |t_us: i64| m.map(t_us as f64 / 1e6, 0.0).0.round() as i32;
    let end_us = map.points.iter().map(|q| q.t_us).max().unwrap_or(0);
    for (k, (auv, pts)) in vehicles.iter().enumerate() {
        let top = rect.y0 + STRIP_GAP / 2 + k as i32 * (STRIP_ROW + STRIP_GAP);
        let bottom = top + STRIP_ROW;
        let band = top + STRIP_ROW / 3;
        let mode_color = |mode: Mode| match mode {
            Mode::Plan => None,
            Mode::Policy(_) => Some(POLICY),
            Mode::Planner => Some(PLANNER),
        };
        if pts.len() > MAX_STRIP_INTERVALS {
            for (a, b, activity, mode) in strip_columns(pts, end_us, rect, &px) {
                if let Some(c) = activity.and_then(activity_color) {
                    p.draw(&Rectangle::new([(a, band), (b, bottom)], c.filled()))?;
                }
                if let Some(c) = mode.and_then(mode_color) {
                    p.draw(&Rectangle::new([(a, top), (b, band - 1)], c.filled()))?;
                }
            }
        } else {
            for (i, pt) in pts.iter().enumerate() {
                let until = pts.get(i + 1).map_or(end_us, |q| q.t_us);
                if until <= pt.t_us {
                    continue;
                }
                let (a, b) = (px(pt.t_us), px(until));
                if let Some(c) = activity_color(pt.track.activity) {
                    p.draw(&Rectangle::new([(a, band), (b.max(a + 1), bottom)], c.filled()))?;
                }
                if let Some(c) = mode_color(pt.track.mode) {
                    p.draw(&Rectangle::new([(a, top), (b.max(a + 1), band - 1)], c.filled()))?;
                }
            }
        }
        // Where a lost vehicle's strip ends: a cross and the word.
        for pt in pts.iter().filter(|q| q.track.event == TrackEvent::Lost) {
            let (x, mid) = (px(pt.t_us), (top + bottom) / 2);
            p.draw(&PathElement::new(vec![(x - 6, mid - 6), (x + 6, mid + 6)], BLACK.stroke_width(2)))?;
            p.draw(&PathElement::new(vec![(x - 6, mid + 6), (x + 6, mid - 6)], BLACK.stroke_width(2)))?;
            p.text("lost", (x + 10, mid), TextSpec::new(TICK_EM, HPos::Left, VAlign::Center))?;
        }
        let spec = TextSpec { color: vehicle_color(k), ..TextSpec::new(TICK_EM, HPos::Right, VAlign::Center) };
        p.text(&format!("auv:{auv}"), (rect.x0 - 8, (top + bottom) / 2), spec)?;
    }
    p.draw(&Rectangle::new([(rect.x0, rect.y0), (rect.x1, rect.y1)], BLACK.stroke_width(1)))?;
    let spec = TextSpec::new(AXIS_LABEL_EM, HPos::Center, VAlign::Center);
    p.text("simulated time (s)", ((rect.x0 + rect.x1) / 2, rect.y1 + 45), spec)?;
    // The strips' legend, one row.
    let mut items: Vec<(String, RGBColor)> =
        STRIP_LEGEND.iter().filter_map(|(l, a)| activity_color(*a).map(|c| (l.to_string(), c))).collect();
    items.push(("in a policy (upper band)".into(), POLICY));
    items.push(("planner's orders (upper band)".into(), PLANNER));
    let (swatch, gap, space) = (18, 5, 16);
    let em = LEGEND_EM - 1.0;
    let width: i32 = items.iter().map(|(l, _)| swatch + gap + p.text_width(l, em, false).ceil() as i32 + space).sum();
    let (mut lx, ly) = ((WIDTH as i32 - width + space) / 2, rect.y1 + 80);
    for (label, c) in items {
        p.draw(&Rectangle::new([(lx, ly - 6), (lx + swatch, ly + 6)], c.filled()))?;
        p.text(&label, (lx + swatch + gap, ly), TextSpec::new(em, HPos::Left, VAlign::Center))?;
        lx += swatch + gap + p.text_width(&label, em, false).ceil() as i32 + space;
    }
    Ok(())
}

/// A long strip in pixel columns: each column gets the activity and the
/// mode that fill most of its time, and runs of equal columns become one
/// span `(x0, x1, activity, mode)`: at most one span per column, whatever
/// the number of points.
fn strip_columns(
    pts: &[&TrackPoint],
    end_us: i64,
    rect: Rect,
    px: &dyn Fn(i64) -> i32,
) -> Vec<(i32, i32, Option<TrackActivity>, Option<Mode>)> {
    let cols = (rect.x1 - rect.x0 + 1).max(1) as usize;
    // Per column: time (µs) in each activity, and in each mode (0 plan, 1 policy, 2 planner).
    let mut acts = vec![[0i64; TrackActivity::ALL.len()]; cols];
    let mut modes = vec![[0i64; 3]; cols];
    let mut sample_mode: Vec<[Option<Mode>; 3]> = vec![[None; 3]; cols];
    let col = |x: i32| (x - rect.x0).clamp(0, cols as i32 - 1) as usize;
    for (i, pt) in pts.iter().enumerate() {
        let until = pts.get(i + 1).map_or(end_us, |q| q.t_us);
        if until <= pt.t_us {
            continue;
        }
        // Columns from the interval's start up to the one before its end's.
        let (a, b) = (col(px(pt.t_us)), col((px(until) - 1).max(px(pt.t_us))));
        let m = match pt.track.mode {
            Mode::Plan => 0,
            Mode::Policy(_) => 1,
            Mode::Planner => 2,
        };
        // The interval's time spread evenly over the columns it covers:
        // the intervals follow one another, so all of them together cover
        // each column boundary once (work: points + columns).
        let share = (until - pt.t_us) / (b - a + 1) as i64 + 1;
        for c in a..=b {
            acts[c][pt.track.activity as usize] += share;
            modes[c][m] += share;
            sample_mode[c][m] = Some(pt.track.mode);
        }
    }
    let argmax = |v: &[i64]| {
        let best = (0..v.len()).max_by_key(|i| (v[*i], std::cmp::Reverse(*i)))?;
        (v[best] > 0).then_some(best)
    };
    let mut spans: Vec<(i32, i32, Option<TrackActivity>, Option<Mode>)> = Vec::new();
    for c in 0..cols {
        let activity = argmax(&acts[c]).map(|i| TrackActivity::ALL[i]);
        let mode = argmax(&modes[c]).and_then(|i| sample_mode[c][i]);
        let x = rect.x0 + c as i32;
        match spans.last_mut() {
            Some(last) if last.1 == x && last.2 == activity && last.3 == mode => last.1 = x + 1,
            _ => spans.push((x, x + 1, activity, mode)),
        }
    }
    spans.retain(|s| s.2.is_some() || s.3.is_some());
    spans
}

#[cfg(test)]
mod tests {
    use super::*;
    use auvsim_core::tracks::Track;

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

    #[test]
    fn renders_a_small_episode_and_an_empty_one() {
        use TrackActivity as A;
        use TrackEvent as E;
        let plan = PlannedMission {
            paths: vec![(1, vec![(1.0, 3.0, false), (8.0, 4.0, true)]), (2, vec![(1.0, 3.0, false), (8.0, 4.0, true)])],
            rendezvous: vec![(0, vec![1, 2], (1.0, 3.0)), (1, vec![1, 2], (8.0, 4.0))],
            wifi_range_km: 0.1,
        };
        let goto = Mode::Policy(auvsim_core::policy::PolicyKind::Goto);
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
                pts.push(point(5234.0, auv, E::Arrived, A::Surfaced, goto, 8.0, 4.0));
            }
            pts.push(point(
                5234.0,
                auv,
                E::Listen,
                A::Listening,
                Mode::Plan,
                8.0,
                4.0 + if auv == 1 { dy } else { 0.0 },
            ));
            pts.push(point(5300.0, auv, E::End, A::Done, Mode::Plan, 8.0, 4.0));
        }
        auvsim_core::tracks::merge_tracks(&mut pts);
        let dir = std::env::temp_dir().join(format!("mission-map-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let map = MissionMap { title: "test".into(), plan: &plan, points: &pts };
        render(&map, &dir.join("m.png"), &dir.join("m.svg")).unwrap();
        assert!(std::fs::metadata(dir.join("m.png")).unwrap().len() > 10 * 1024);
        let svg = std::fs::read_to_string(dir.join("m.svg")).unwrap();
        assert!(svg.contains("R-GOTO (auv:2)") && svg.contains("activity over simulated time"));
        let empty = MissionMap { title: "empty".into(), plan: &PlannedMission::default(), points: &[] };
        render(&empty, &dir.join("e.png"), &dir.join("e.svg")).unwrap();
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn a_strip_of_many_intervals_shows_each_columns_dominant_activity() {
        use TrackActivity as A;
        use TrackEvent as E;
        let pts = [
            point(0.0, 1, E::Transit, A::Transit, Mode::Plan, 0.0, 0.0),
            point(90.0, 1, E::Listen, A::Listening, Mode::Plan, 0.0, 0.0),
        ];
        let refs: Vec<&TrackPoint> = pts.iter().collect();
        let rect = Rect { x0: 0, y0: 0, x1: 9, y1: 10 };
        let px = |t_us: i64| (t_us as f64 / 100e6 * 10.0).round() as i32;
        let spans = strip_columns(&refs, 100_000_000, rect, &px);
        assert_eq!(spans.len(), 2, "{spans:?}");
        assert_eq!((spans[0].0, spans[0].2), (0, Some(A::Transit)));
        assert_eq!((spans[1].1, spans[1].2), (10, Some(A::Listening)));
        assert!(spans.iter().all(|s| s.3 == Some(Mode::Plan)));
    }

    #[test]
    fn a_long_episode_is_drawn_within_the_named_bounds() {
        use TrackActivity as A;
        use TrackEvent as E;
        let plan = PlannedMission {
            paths: vec![(1, vec![(1.0, 3.0, false), (8.0, 4.0, true)]), (2, vec![(1.0, 3.0, false), (8.0, 4.0, true)])],
            rendezvous: vec![(0, vec![1, 2], (8.0, 4.0))],
            wifi_range_km: 0.1,
        };
        let star = Mode::Policy(auvsim_core::policy::PolicyKind::StarGoto);
        let mut pts = Vec::new();
        let n = 20_000;
        for auv in [1u16, 2] {
            for k in 0..n {
                // Round and round a circle of 0.1 km at P, as a star search does.
                let a = k as f64 * 2.399;
                let (x, y) = (8.0 + 0.1 * a.cos(), 4.0 + 0.1 * a.sin());
                let t = k as f64 * 500.0;
                pts.push(point(t, auv, E::Policy, A::Surfaced, star, x, y));
                pts.push(point(t, auv, E::Transit, A::Transit, star, x, y));
                pts.push(point(t + 200.0, auv, E::Satellite, A::Satellite, Mode::Planner, x, y));
                let mut f = point(t + 400.0, auv, E::RationaleFailed, A::Surfaced, Mode::Plan, x, y);
                f.track.to = Some([8.0, 4.0]);
                pts.push(f);
            }
        }
        auvsim_core::tracks::merge_tracks(&mut pts);
        let dir = std::env::temp_dir().join(format!("mission-map-long-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let map = MissionMap { title: "long".into(), plan: &plan, points: &pts };
        render(&map, &dir.join("m.png"), &dir.join("m.svg")).unwrap();
        let svg = std::fs::read_to_string(dir.join("m.svg")).unwrap();
        let elements = svg.matches('<').count() - svg.matches("</").count();
        // Two vehicles: the map and its inset, each layer at most MAX_DRAWN
        // items of a few elements; the strips at most a span per column.
        let bound = 2 * (2 * MAX_DRAWN + 2 * MAX_DRAWN + 3 * MAX_DRAWN + 3 * MAX_LABELS) + 4 * WIDTH as usize + 2_000;
        assert!(elements < bound, "{elements} elements for {} points, bound {bound}", pts.len());
        assert!(svg.matches("R-STAR-GOTO (auv:").count() <= MAX_LABELS);
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
