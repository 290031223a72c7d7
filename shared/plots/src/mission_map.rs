//! The mission map of one episode (`auvsim show`), in the manner of the
//! paper's Fig. 3: above, the plane in km at equal scale with each vehicle's
//! planned path (dashed) and flown path (solid: on the surface; light: under
//! water), every surfacing with the ocean's displacement, the rendezvous
//! points with the wifi range R drawn round them, the links formed, the
//! satellite sessions and the replan policies labelled where they started;
//! below, one timeline strip per vehicle over simulated time (its activity,
//! and a band while a policy or the planner's orders command it). Drawn with
//! the crate's painter, so fonts and colours match the other figures.

use std::path::Path;

use anyhow::{Context, Result};
use plotters::coord::Shift;
use plotters::prelude::*;
use plotters::style::text_anchor::HPos;

use crate::{mix_white, Axis, Mapper, Painter, Rect, TextSpec, VAlign};
use crate::{AXIS_LABEL_EM, GRID, LEGEND_EDGE, LEGEND_EM, MUTED, PALETTE, TICK_EM, TITLE_EM};
use auvsim_core::tracks::{position_at, Mode, PlannedMission, TrackActivity, TrackEvent, TrackPoint};

/// What to draw: the plan and one episode's track points (merged order).
pub struct MissionMap<'a> {
    pub title: String,
    pub plan: &'a PlannedMission,
    pub points: &'a [TrackPoint],
}

const WIDTH: u32 = 1200;
/// Height of everything but the strips.
const BASE_HEIGHT: i32 = 820;
const STRIP_ROW: i32 = 26;
const STRIP_GAP: i32 = 8;
/// Where the map's axes may go (the legend is right of them).
const MAP_TOP: i32 = 58;
const MAP_BOTTOM: i32 = 600;
const MAP_LEFT: i32 = 90;
const MAP_RIGHT: i32 = 860;
/// Space above the strips for their title.
const STRIP_TOP: i32 = 690;

/// The ocean's displacement arrows.
const OCEAN: RGBColor = RGBColor(0x17, 0xbe, 0xcf);
const LINK: RGBColor = RGBColor(0x2c, 0xa0, 0x2c);
const SATELLITE: RGBColor = RGBColor(0xd6, 0x27, 0x28);
const POLICY: RGBColor = RGBColor(0xbc, 0xbd, 0x22);
const PLANNER: RGBColor = RGBColor(0xe3, 0x77, 0xc2);
const RANGE: RGBColor = RGBColor(0x7f, 0x7f, 0x7f);

/// Vehicle colours: tab10 without the colours that mean something here.
fn vehicle_color(k: usize) -> RGBColor {
    const ORDER: [usize; 5] = [0, 1, 4, 5, 7];
    PALETTE[ORDER[k % ORDER.len()]]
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

/// Renders the map to a PNG and an SVG of the same layout.
pub fn render(map: &MissionMap, png: &Path, svg: &Path) -> Result<()> {
    let height = height(map);
    let bitmap = BitMapBackend::new(png, (WIDTH, height)).into_drawing_area();
    paint(&bitmap, true, map).with_context(|| format!("rendering PNG {}", png.display()))?;
    drop(bitmap);
    let vector = SVGBackend::new(svg, (WIDTH, height)).into_drawing_area();
    paint(&vector, false, map).with_context(|| format!("rendering SVG {}", svg.display()))?;
    drop(vector);
    crate::ensure_written(png)?;
    crate::ensure_written(svg)
}

fn height(map: &MissionMap) -> u32 {
    let n = map.plan.paths.len().max(1) as i32;
    (BASE_HEIGHT + n * (STRIP_ROW + STRIP_GAP)) as u32
}

/// The vehicles' points, one list per vehicle in id order.
fn by_vehicle<'a>(map: &MissionMap<'a>) -> Vec<(u16, Vec<&'a TrackPoint>)> {
    map.plan.paths.iter().map(|(auv, _)| (*auv, map.points.iter().filter(|p| p.track.auv == *auv).collect())).collect()
}

fn paint<DB: DrawingBackend>(area: &DrawingArea<DB, Shift>, raster: bool, map: &MissionMap) -> Result<()>
where
    DB::ErrorType: 'static,
{
    let p = Painter { area, raster, fonts: crate::fonts()? };
    area.fill(&WHITE)?;
    let mut title = TextSpec::new(TITLE_EM, HPos::Center, VAlign::Center);
    title.bold = true;
    p.text(&map.title, (WIDTH as i32 / 2, 28), title)?;
    let vehicles = by_vehicle(map);
    let m = map_axes(map);
    let mapper = Mapper { rect: m.0, x: &m.1, y: &m.2 };
    draw_map_axes(&p, &mapper)?;
    draw_plan(&p, &mapper, map.plan)?;
    draw_flown(&p, &mapper, &vehicles)?;
    draw_events(&p, &mapper, map, &vehicles)?;
    let r = mapper.rect;
    p.draw(&Rectangle::new([(r.x0, r.y0), (r.x1, r.y1)], BLACK.stroke_width(1)))?;
    if map.points.is_empty() {
        let mut spec = TextSpec::new(AXIS_LABEL_EM, HPos::Center, VAlign::Center);
        spec.color = MUTED;
        p.text("no track points", ((r.x0 + r.x1) / 2, (r.y0 + r.y1) / 2), spec)?;
    }
    draw_legend(&p, r.x1 + 24, &vehicles, map)?;
    draw_strips(&p, map, &vehicles)?;
    area.present()?;
    Ok(())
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

/// A circle of radius `r` pixels as a closed polyline (anti-aliased on bitmaps).
fn ring(c: (f64, f64), r: f64) -> Vec<(f64, f64)> {
    (0..=72)
        .map(|k| f64::from(k) * std::f64::consts::TAU / 72.0)
        .map(|a| (c.0 + r * a.cos(), c.1 + r * a.sin()))
        .collect()
}

/// A dashed line through `pts`: `on` pixels drawn, `off` left out.
fn dashed<DB: DrawingBackend>(p: &Painter<DB>, pts: &[(f64, f64)], color: RGBColor, width: f64) -> Result<()>
where
    DB::ErrorType: 'static,
{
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
                p.polyline(&[at(d), at(d + step)], color, width)?;
            }
            d += step;
            phase = (phase + step) % (on + off);
        }
    }
    Ok(())
}

/// An arrow from `a` to `b` (head only when it is long enough to show).
fn arrow<DB: DrawingBackend>(p: &Painter<DB>, a: (f64, f64), b: (f64, f64), color: RGBColor) -> Result<()>
where
    DB::ErrorType: 'static,
{
    let (dx, dy) = (b.0 - a.0, b.1 - a.1);
    let len = (dx * dx + dy * dy).sqrt();
    if len < 0.5 {
        return Ok(());
    }
    p.polyline(&[a, b], color, 2.0)?;
    if len >= 8.0 {
        let (ux, uy) = (dx / len, dy / len);
        let head = 6.0;
        let l = (b.0 - head * ux - 0.5 * head * uy, b.1 - head * uy + 0.5 * head * ux);
        let r = (b.0 - head * ux + 0.5 * head * uy, b.1 - head * uy - 0.5 * head * ux);
        p.polyline(&[l, b, r], color, 2.0)?;
    }
    Ok(())
}

/// A filled disc of radius `r` pixels.
fn disc<DB: DrawingBackend>(p: &Painter<DB>, c: (f64, f64), r: f64, color: RGBColor) -> Result<()>
where
    DB::ErrorType: 'static,
{
    let pts: Vec<(i32, i32)> = ring(c, r).into_iter().map(crate::round).collect();
    p.draw(&Polygon::new(pts, color.filled()))?;
    p.polyline(&ring(c, r), color, 1.0)
}

/// A filled triangle pointing up, centred at `c`.
fn triangle<DB: DrawingBackend>(p: &Painter<DB>, c: (f64, f64), r: f64, color: RGBColor) -> Result<()>
where
    DB::ErrorType: 'static,
{
    let pts = [(c.0, c.1 - r), (c.0 - 0.87 * r, c.1 + 0.5 * r), (c.0 + 0.87 * r, c.1 + 0.5 * r), (c.0, c.1 - r)];
    p.draw(&Polygon::new(pts.iter().map(|&q| crate::round(q)).collect::<Vec<_>>(), color.filled()))?;
    p.polyline(&pts, color, 1.0)
}

fn draw_plan<DB: DrawingBackend>(p: &Painter<DB>, m: &Mapper, plan: &PlannedMission) -> Result<()>
where
    DB::ErrorType: 'static,
{
    let scale = m.map(1.0, 0.0).0 - m.map(0.0, 0.0).0;
    let radius = plan.wifi_range_km * scale;
    for (_, _, (x, y)) in &plan.rendezvous {
        let c = m.map(*x, *y);
        if radius >= 1.0 {
            let pts: Vec<(i32, i32)> = ring(c, radius).into_iter().map(crate::round).collect();
            p.draw(&Polygon::new(pts, RANGE.mix(0.12).filled()))?;
            p.polyline(&ring(c, radius), RANGE, 1.0)?;
        }
        p.polyline(&[(c.0 - 4.0, c.1), (c.0 + 4.0, c.1)], BLACK, 1.5)?;
        p.polyline(&[(c.0, c.1 - 4.0), (c.0, c.1 + 4.0)], BLACK, 1.5)?;
    }
    for (k, (_, path)) in plan.paths.iter().enumerate() {
        let pts: Vec<(f64, f64)> = path.iter().map(|&(x, y, _)| m.map(x, y)).collect();
        dashed(p, &pts, mix_white(vehicle_color(k), 0.35), 1.5)?;
    }
    Ok(())
}

/// Each vehicle's flown legs: solid on the surface, light under water; a
/// surfacing's displacement is an ocean arrow, not a leg.
fn draw_flown<DB: DrawingBackend>(p: &Painter<DB>, m: &Mapper, vehicles: &[(u16, Vec<&TrackPoint>)]) -> Result<()>
where
    DB::ErrorType: 'static,
{
    for (k, (_, pts)) in vehicles.iter().enumerate() {
        let color = vehicle_color(k);
        for w in pts.windows(2) {
            let (a, b) = (w[0], w[1]);
            let (pa, pb) = (m.map(a.track.x, a.track.y), m.map(b.track.x, b.track.y));
            if b.track.event == TrackEvent::Surfaced {
                arrow(p, pa, pb, OCEAN)?;
            } else if pa != pb {
                match a.track.activity {
                    TrackActivity::Diving => p.polyline(&[pa, pb], mix_white(color, 0.45), 2.0)?,
                    _ => p.polyline(&[pa, pb], color, 2.5)?,
                }
            }
        }
        for pt in pts.iter().filter(|q| q.track.event == TrackEvent::Surfaced) {
            disc(p, m.map(pt.track.x, pt.track.y), 3.0, color)?;
        }
    }
    Ok(())
}

fn draw_events<DB: DrawingBackend>(
    p: &Painter<DB>,
    m: &Mapper,
    map: &MissionMap,
    vehicles: &[(u16, Vec<&TrackPoint>)],
) -> Result<()>
where
    DB::ErrorType: 'static,
{
    // Links: a segment between the two vehicles where the link formed.
    for pt in map.points.iter().filter(|q| q.track.event == TrackEvent::Linked) {
        let a = m.map(pt.track.x, pt.track.y);
        for other in pt.partners().iter().filter(|o| *o > pt.track.auv) {
            if let Some((x, y)) = position_at(map.points, other, pt.t_us) {
                let b = m.map(x, y);
                p.polyline(&[a, b], LINK, 3.0)?;
                p.polyline(&ring(((a.0 + b.0) / 2.0, (a.1 + b.1) / 2.0), 7.0), LINK, 2.0)?;
            }
        }
    }
    // Start and end of each vehicle.
    for (k, (_, pts)) in vehicles.iter().enumerate() {
        let color = vehicle_color(k);
        if let Some(first) = pts.first() {
            let c = m.map(first.track.x, first.track.y);
            p.draw(&Rectangle::new(
                [crate::round((c.0 - 5.0, c.1 - 5.0)), crate::round((c.0 + 5.0, c.1 + 5.0))],
                BLACK.filled(),
            ))?;
        }
        if let Some(end) = pts.iter().find(|q| q.track.event == TrackEvent::End) {
            let c = m.map(end.track.x, end.track.y);
            p.draw(&Rectangle::new(
                [crate::round((c.0 - 5.0, c.1 - 5.0)), crate::round((c.0 + 5.0, c.1 + 5.0))],
                color.filled(),
            ))?;
            p.text(
                &format!("END auv:{}", end.track.auv),
                crate::round((c.0 + 9.0, c.1 + 12.0 * k as f64)),
                TextSpec { color, ..TextSpec::new(TICK_EM, HPos::Left, VAlign::Center) },
            )?;
        }
    }
    if let Some(first) = map.points.first() {
        let c = m.map(first.track.x, first.track.y);
        p.text("start", crate::round((c.0 + 9.0, c.1)), TextSpec::new(TICK_EM, HPos::Left, VAlign::Center))?;
    }
    // Satellite sessions, then policies on top, labelled.
    for pt in map.points.iter().filter(|q| q.track.event == TrackEvent::Satellite) {
        let c = m.map(pt.track.x, pt.track.y);
        triangle(p, (c.0, c.1 - 9.0), 6.0, SATELLITE)?;
    }
    // Labels at one place stack downwards.
    let mut placed: Vec<(i32, i32)> = Vec::new();
    for pt in map.points.iter().filter(|q| q.track.event == TrackEvent::Policy) {
        let Mode::Policy(kind) = pt.track.mode else { continue };
        let c = m.map(pt.track.x, pt.track.y);
        disc(p, c, 4.5, POLICY)?;
        p.polyline(&ring(c, 4.5), BLACK, 1.0)?;
        let k = vehicles.iter().position(|(a, _)| *a == pt.track.auv).unwrap_or(0);
        let mut at = crate::round((c.0 + 9.0, c.1 - 10.0));
        while placed.iter().any(|q| (q.0 - at.0).abs() < 120 && (q.1 - at.1).abs() < 16) {
            at.1 += 16;
        }
        placed.push(at);
        let label = format!("{} (auv:{})", kind.name(), pt.track.auv);
        let w = p.text_width(&label, TICK_EM, false).ceil() as i32;
        let half = TICK_EM as i32 / 2 + 2;
        p.draw(&Rectangle::new([(at.0 - 2, at.1 - half), (at.0 + w + 2, at.1 + half)], WHITE.mix(0.8).filled()))?;
        let spec = TextSpec { color: vehicle_color(k), ..TextSpec::new(TICK_EM, HPos::Left, VAlign::Center) };
        p.text(&label, at, spec)?;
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
    let (sx0, sx1) = (f64::from(x0 + 10), f64::from(x0 + 44));
    let text_x = x0 + 52;
    let spec = TextSpec::new(LEGEND_EM, HPos::Left, VAlign::Center);
    let mut y = y0 + 6 + row / 2;
    let line = |p: &Painter<DB>, label: &str, y: i32| p.text(label, (text_x, y), spec);
    for (k, (auv, _)) in vehicles.iter().enumerate() {
        let c = vehicle_color(k);
        let fy = f64::from(y);
        p.polyline(&[(sx0, fy), (sx1, fy)], c, 2.5)?;
        line(p, &format!("auv:{auv} flown, surface (GOTO)"), y)?;
        y += row;
        let fy = f64::from(y);
        p.polyline(&[(sx0, fy), (sx1, fy)], mix_white(c, 0.45), 2.0)?;
        line(p, &format!("auv:{auv} flown, submerged (YOYO)"), y)?;
        y += row;
    }
    let fy = f64::from(y);
    dashed(p, &[(sx0, fy), (sx1, fy)], mix_white(MUTED, 0.2), 1.5)?;
    line(p, "planned path", y)?;
    y += row;
    arrow(p, (sx0 + 8.0, f64::from(y)), (sx1 - 4.0, f64::from(y)), OCEAN)?;
    line(p, "surfacing: ocean displacement", y)?;
    y += row;
    let c = ((sx0 + sx1) / 2.0, f64::from(y));
    p.polyline(&ring(c, 9.0), RANGE, 1.0)?;
    p.polyline(&[(c.0 - 4.0, c.1), (c.0 + 4.0, c.1)], BLACK, 1.5)?;
    p.polyline(&[(c.0, c.1 - 4.0), (c.0, c.1 + 4.0)], BLACK, 1.5)?;
    line(p, &format!("rendezvous P, wifi range R = {} km", map.plan.wifi_range_km), y)?;
    y += row;
    p.polyline(&[(sx0 + 8.0, f64::from(y)), (sx1 - 8.0, f64::from(y))], LINK, 3.0)?;
    p.polyline(&ring(c_at(sx0, sx1, y), 7.0), LINK, 2.0)?;
    line(p, "wifi link formed", y)?;
    y += row;
    triangle(p, c_at(sx0, sx1, y), 6.0, SATELLITE)?;
    line(p, "satellite session opened", y)?;
    y += row;
    disc(p, c_at(sx0, sx1, y), 4.5, POLICY)?;
    p.polyline(&ring(c_at(sx0, sx1, y), 4.5), BLACK, 1.0)?;
    line(p, "replan policy started", y)?;
    y += row;
    let c = c_at(sx0, sx1, y);
    p.draw(&Rectangle::new(
        [crate::round((c.0 - 5.0, c.1 - 5.0)), crate::round((c.0 + 5.0, c.1 + 5.0))],
        BLACK.filled(),
    ))?;
    line(p, "start / END (vehicle colour)", y)?;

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
    for f in facts {
        p.text(&f, (x0, y), spec)?;
        y += 20;
    }
    Ok(())
}

fn c_at(sx0: f64, sx1: f64, y: i32) -> (f64, f64) {
    ((sx0 + sx1) / 2.0, f64::from(y))
}

/// One strip per vehicle over simulated time, with the mode band on top.
fn draw_strips<DB: DrawingBackend>(
    p: &Painter<DB>,
    map: &MissionMap,
    vehicles: &[(u16, Vec<&TrackPoint>)],
) -> Result<()>
where
    DB::ErrorType: 'static,
{
    let mut spec = TextSpec::new(AXIS_LABEL_EM, HPos::Center, VAlign::Center);
    spec.bold = true;
    p.text("activity over simulated time", (WIDTH as i32 / 2, STRIP_TOP - 26), spec)?;
    let t_end = map.points.iter().map(|q| q.t_us).max().unwrap_or(0).max(1) as f64 / 1e6;
    let n = vehicles.len().max(1) as i32;
    let rect = Rect { x0: MAP_LEFT, y0: STRIP_TOP, x1: WIDTH as i32 - 30, y1: STRIP_TOP + n * (STRIP_ROW + STRIP_GAP) };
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
        for (i, pt) in pts.iter().enumerate() {
            let until = pts.get(i + 1).map_or(end_us, |q| q.t_us);
            let (a, b) = (px(pt.t_us), px(until));
            if let Some(c) = activity_color(pt.track.activity) {
                if until > pt.t_us {
                    p.draw(&Rectangle::new([(a, band), (b.max(a + 1), bottom)], c.filled()))?;
                }
            }
            let mode = match pt.track.mode {
                Mode::Plan => None,
                Mode::Policy(_) => Some(POLICY),
                Mode::Planner => Some(PLANNER),
            };
            if let (Some(c), true) = (mode, until > pt.t_us) {
                p.draw(&Rectangle::new([(a, top), (b.max(a + 1), band - 1)], c.filled()))?;
            }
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
    items.push(("in a policy (band)".into(), POLICY));
    items.push(("planner's orders (band)".into(), PLANNER));
    let (swatch, gap, space) = (18, 5, 16);
    let em = LEGEND_EM - 1.0;
    let width: i32 = items.iter().map(|(l, _)| swatch + gap + p.text_width(l, em, false).ceil() as i32 + space).sum();
    let (mut lx, ly) = ((WIDTH as i32 - width + space) / 2, rect.y1 + 78);
    for (label, c) in items {
        p.draw(&Rectangle::new([(lx, ly - 6), (lx + swatch, ly + 6)], c.filled()))?;
        p.text(&label, (lx + swatch + gap, ly), TextSpec::new(em, HPos::Left, VAlign::Center))?;
        lx += swatch + gap + p.text_width(&label, em, false).ceil() as i32 + space;
    }
    Ok(())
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
}
