//! The plane's scene, drawn the same on the map and on each inset: the
//! rendezvous with their wifi range, the planned and flown paths, the
//! surfacings' displacement, the links, sessions and policies (labelled).
//! Thinned per layer ([`MAX_DRAWN`]) so a long episode costs what it shows.

use std::collections::BTreeSet;

use anyhow::Result;
use plotters::prelude::*;

use super::clipped::{inside, ring, Clipped};
use super::{vehicle_color, vehicle_style, MissionMap, LINK, MAX_DRAWN, MAX_LABELS, OCEAN, POLICY, RANGE, SATELLITE};
use crate::paint::{mix_white, round, Mapper, Painter};
use auvsim_core::tracks::{Mode, TrackActivity, TrackEvent, TrackPoint};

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
    let (a, b) = (round(a), round(b));
    [a.0, a.1, b.0, b.1, style]
}

/// Everything in the plane, mapped by `m` and clipped to its rectangle.
pub(super) fn draw_scene<DB: DrawingBackend>(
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
                let pts: Vec<(i32, i32)> = ring(centre, radius).into_iter().map(round).collect();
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
            let mut spot = round((at.0 + 9.0, at.1 - 10.0));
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
