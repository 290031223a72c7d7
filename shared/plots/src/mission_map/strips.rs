//! The activity strips under the map: one timeline per vehicle over
//! simulated time, its activity below and a band above while a policy or
//! the planner's orders command it. A strip of very many intervals is drawn
//! per pixel column ([`MAX_STRIP_INTERVALS`]), so its cost follows the
//! width, not the episode's length.

use anyhow::Result;
use plotters::prelude::*;
use plotters::style::text_anchor::HPos;

use super::{vehicle_color, MissionMap, LINK, MAP_LEFT, MAX_STRIP_INTERVALS, PLANNER, POLICY, SATELLITE, WIDTH};
use super::{STRIP_GAP, STRIP_ROW, X_TITLE_BELOW};
use crate::axes::{self, Axes};
use crate::legend::{Entry, Row};
use crate::paint::{Axis, Mapper, Painter, Rect, TextSpec, VAlign, AXIS_LABEL_EM, LEGEND_EM, TICK_EM};
use auvsim_core::tracks::{Mode, TrackActivity, TrackEvent, TrackPoint};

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

/// One strip per vehicle over simulated time, with the mode band on top.
pub(super) fn draw_strips<DB: DrawingBackend>(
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
    Axes { x_title: Some(("simulated time (s)", X_TITLE_BELOW)), ..Axes::default() }.draw(p, &m)?;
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
    axes::frame(p, rect, None)?;
    // The strips' legend, one row.
    let mut entries: Vec<Entry<DB>> =
        STRIP_LEGEND.iter().filter_map(|(l, a)| activity_color(*a).map(|c| Entry::patch(*l, c))).collect();
    entries.push(Entry::patch("in a policy (upper band)", POLICY));
    entries.push(Entry::patch("planner's orders (upper band)", PLANNER));
    let row = Row { cx: WIDTH as i32 / 2, y: rect.y1 + 80, swatch_w: 18, gap: 5, space: 16, em: LEGEND_EM - 1.0 };
    row.draw(p, &entries)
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
    use crate::mission_map::tests::point;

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
}
