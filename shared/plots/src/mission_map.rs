//! The mission map of one episode (`auvsim show`), in the manner of the
//! paper's Fig. 3: above, the plane in km at equal scale with each vehicle's
//! planned path (dashed) and flown path (solid: on the surface; light: under
//! water), every surfacing with the ocean's displacement, the rendezvous
//! points with the wifi range R drawn round them, the links formed, the
//! satellite sessions and the replan policies labelled where they started;
//! below, one timeline strip per vehicle over simulated time (its activity,
//! and a band while a policy or the planner's orders command it). Drawn with
//! the crate's painter, so fonts and colours match the other figures.
//!
//! Modules: `clipped` (the painter clipped to a rectangle), `scene` (what
//! the plane shows, on the map and each inset), `insets` (the close-ups),
//! `side_legend` (the key right of the map), `strips` (the timelines).

mod clipped;
mod insets;
mod scene;
mod side_legend;
mod strips;

use std::path::Path;

use anyhow::{Context, Result};
use plotters::coord::Shift;
use plotters::prelude::*;
use plotters::style::text_anchor::HPos;

use crate::axes::{self, Axes};
use crate::paint::{Axis, Mapper, Painter, Rect, TextSpec, VAlign, PALETTE, TITLE_EM};
use auvsim_core::tracks::{PlannedMission, TrackPoint};
use insets::Inset;

/// What to draw: the plan and one episode's track points (merged order).
pub struct MissionMap<'a> {
    /// Printed above the map.
    pub title: String,
    /// The planned paths, one per vehicle (which vehicles are drawn).
    pub plan: &'a PlannedMission,
    /// The recorded track points of the episode, all vehicles together.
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
/// Below the frame to the centre of the map's and the strips' x titles:
/// closer than the other figures' ([`axes::X_TITLE_BELOW`]), the map's
/// layout being tight.
const X_TITLE_BELOW: i32 = 45;
/// The column the map's rotated y title is centred on.
const Y_TITLE_AT: i32 = 20;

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

/// Where things go, decided from the data before drawing.
struct Layout {
    height: u32,
    insets: Vec<Inset>,
    strip_top: i32,
}

impl Layout {
    fn of(map: &MissionMap) -> Layout {
        let insets = insets::insets(map);
        let strip_top = if insets.is_empty() { STRIP_TOP_PLAIN } else { STRIP_TOP_INSETS };
        let n = map.plan.paths.len().max(1) as i32;
        let height = (strip_top + n * (STRIP_ROW + STRIP_GAP) + 110) as u32;
        Layout { height, insets, strip_top }
    }
}

/// The vehicles' points, one list per vehicle in id order.
fn by_vehicle<'a>(map: &MissionMap<'a>) -> Vec<(u16, Vec<&'a TrackPoint>)> {
    map.plan.paths.iter().map(|(auv, _)| (*auv, map.points.iter().filter(|p| p.track.auv == *auv).collect())).collect()
}

/// Draws the whole map on one backend and flushes it.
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
    let titles =
        Axes { x_title: Some(("x (km)", X_TITLE_BELOW)), y_title: Some(("y (km)", Y_TITLE_AT)), ..Axes::default() };
    titles.draw(&p, &m)?;
    scene::draw_scene(&p, &m, map, &vehicles, true)?;
    insets::mark_insets(&p, &m, &layout.insets)?;
    axes::frame(&p, rect, map.points.is_empty().then_some("no track points"))?;
    side_legend::draw_key(&p, LEGEND_LEFT, &vehicles, map)?;
    insets::draw_insets(&p, map, &vehicles, &layout.insets)?;
    strips::draw_strips(&p, map, &vehicles, layout.strip_top)?;
    area.present()?;
    Ok(())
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

#[cfg(test)]
mod tests {
    use super::*;
    use auvsim_core::tracks::Track;
    use auvsim_core::tracks::{Mode, TrackActivity, TrackEvent};

    /// A track point at `t_s` seconds.
    pub(super) fn point(
        t_s: f64,
        auv: u16,
        event: TrackEvent,
        activity: TrackActivity,
        mode: Mode,
        x: f64,
        y: f64,
    ) -> TrackPoint {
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
