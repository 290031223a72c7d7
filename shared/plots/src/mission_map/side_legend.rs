//! The map's key, right of the map: one entry per mark the scene draws
//! (each vehicle's surface and submerged legs, the planned path, ocean
//! displacement, rendezvous, links, sessions, policies, start and END) in
//! the crate's column legend, then the episode in a few numbers below it.

use anyhow::Result;
use plotters::prelude::*;
use plotters::style::text_anchor::HPos;

use super::clipped::{ring, Clipped};
use super::{short, vehicle_color, vehicle_style, MissionMap, LINK, MAP_TOP, OCEAN, POLICY, RANGE, SATELLITE, WIDTH};
use crate::legend::{Column, Entry, Swatch};
use crate::paint::{mix_white, Painter, TextSpec, VAlign, LEGEND_EM, MUTED};
use auvsim_core::tracks::{TrackEvent, TrackPoint};

/// Height of a key entry.
const ROW: i32 = 24;

/// The key from `x0` to the canvas' right margin, then a few numbers of the
/// episode.
pub(super) fn draw_key<DB: DrawingBackend>(
    p: &Painter<DB>,
    x0: i32,
    vehicles: &[(u16, Vec<&TrackPoint>)],
    map: &MissionMap,
) -> Result<()>
where
    DB::ErrorType: 'static,
{
    let mut entries: Vec<Entry<DB>> = Vec::new();
    for (k, (auv, _)) in vehicles.iter().enumerate() {
        let (col, style) = (vehicle_color(k), vehicle_style(k));
        let surface = move |p: &Painter<DB>, s: Swatch| {
            let c = Clipped { p, rect: s.frame };
            c.styled(&[(s.x0, s.y), (s.x1, s.y)], style.dash, col, 2.5)?;
            c.marker(style.marker, s.mid(), col)
        };
        entries.push(Entry::new(format!("auv:{auv} flown on the surface (GOTO)"), Box::new(surface)));
        let submerged = move |p: &Painter<DB>, s: Swatch| {
            Clipped { p, rect: s.frame }.line(&[(s.x0, s.y), (s.x1, s.y)], mix_white(col, 0.45), 2.0)
        };
        entries.push(Entry::new(format!("auv:{auv} flown submerged (YOYO)"), Box::new(submerged)));
    }
    let planned = |p: &Painter<DB>, s: Swatch| {
        Clipped { p, rect: s.frame }.dashed(&[(s.x0, s.y), (s.x1, s.y)], mix_white(MUTED, 0.2), 1.5)
    };
    entries.push(Entry::new("planned path", Box::new(planned)));
    let ocean =
        |p: &Painter<DB>, s: Swatch| Clipped { p, rect: s.frame }.arrow((s.x0 + 4.0, s.y), (s.x1 - 4.0, s.y), OCEAN);
    entries.push(Entry::new("surfacing: ocean displacement", Box::new(ocean)));
    let rendezvous = |p: &Painter<DB>, s: Swatch| {
        let c = Clipped { p, rect: s.frame };
        c.line(&ring(s.mid(), 9.0), RANGE, 1.0)?;
        c.cross(s.mid(), 4.0, BLACK)
    };
    let range = format!("rendezvous P, wifi range R = {} km", short(map.plan.wifi_range_km));
    entries.push(Entry::new(range, Box::new(rendezvous)));
    let link = |p: &Painter<DB>, s: Swatch| {
        let c = Clipped { p, rect: s.frame };
        c.line(&[(s.x0 + 8.0, s.y), (s.x1 - 8.0, s.y)], LINK, 1.5)?;
        c.line(&ring(s.mid(), 7.0), LINK, 2.0)
    };
    entries.push(Entry::new("wifi link formed", Box::new(link)));
    let satellite = |p: &Painter<DB>, s: Swatch| Clipped { p, rect: s.frame }.triangle(s.mid(), 6.0, SATELLITE);
    entries.push(Entry::new("satellite session opened", Box::new(satellite)));
    let policy = |p: &Painter<DB>, s: Swatch| {
        Clipped { p, rect: s.frame }.disc(s.mid(), 4.5, POLICY)?;
        p.polyline(&ring(s.mid(), 4.5), BLACK, 1.0)
    };
    entries.push(Entry::new("replan policy started (labelled)", Box::new(policy)));
    let ends = |p: &Painter<DB>, s: Swatch| {
        let (c, (x, y)) = (Clipped { p, rect: s.frame }, s.mid());
        c.square((x - 8.0, y), 5.0, BLACK)?;
        c.marker(vehicle_style(0).marker, (x + 8.0, y), vehicle_color(0))
    };
    entries.push(Entry::new("start, END (the vehicle's marker)", Box::new(ends)));
    let column = Column {
        x0,
        y0: MAP_TOP,
        width: WIDTH as i32 - 16 - x0,
        row: ROW,
        pad: 6,
        entry_h: ROW,
        em: LEGEND_EM,
        background: None,
    };
    let key = column.draw(p, &entries)?;

    // The episode in numbers.
    let mut y = key.y1 + 28;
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
    let spec = TextSpec::new(LEGEND_EM, HPos::Left, VAlign::Center);
    for f in facts {
        p.text(&f, (x0, y), spec)?;
        y += 20;
    }
    Ok(())
}
