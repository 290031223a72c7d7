//! The close-ups: where a rationale failed (its target P), a window onto
//! the same scene at equal scale, in a row under the map, lettered on the
//! map where it lies. Up to [`MAX_INSETS`], in the order they first failed.

use anyhow::Result;
use plotters::prelude::*;
use plotters::style::text_anchor::HPos;

use super::clipped::{inside, Clipped};
use super::scene::draw_scene;
use super::{short, MissionMap, INSET_HEIGHT, INSET_TOP, INSET_WIDTH, MAX_INSETS, WIDTH};
use crate::axes;
use crate::paint::{round, Axis, Mapper, Painter, Rect, TextSpec, VAlign, AXIS_LABEL_EM, TICK_EM};
use auvsim_core::tracks::{TrackEvent, TrackPoint};

/// A close-up: the window around a place where a rationale failed.
pub(super) struct Inset {
    centre: (f64, f64),
    /// Half the window's height, km (its width follows the box's shape).
    half_km: f64,
}

/// Up to four places where rationales failed (their targets P), in the order they first failed.
pub(super) fn insets(map: &MissionMap) -> Vec<Inset> {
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

/// Where each inset lies on the map `m`: its window, lettered.
pub(super) fn mark_insets<DB: DrawingBackend>(p: &Painter<DB>, m: &Mapper, insets: &[Inset]) -> Result<()>
where
    DB::ErrorType: 'static,
{
    let rect = m.rect;
    for (k, inset) in insets.iter().enumerate() {
        let (hx, hy) = inset_half(inset);
        let a = m.map(inset.centre.0 - hx, inset.centre.1 + hy);
        let b = m.map(inset.centre.0 + hx, inset.centre.1 - hy);
        let c = Clipped { p, rect };
        c.line(&[a, (b.0, a.1), b, (a.0, b.1), a], BLACK, 1.0)?;
        let at = round((a.0 - 3.0, a.1));
        if inside((f64::from(at.0) - 8.0, f64::from(at.1)), rect, 6.0) {
            let mut spec = TextSpec::new(TICK_EM, HPos::Right, VAlign::Center);
            spec.bold = true;
            p.text(&letter(k), at, spec)?;
        }
    }
    Ok(())
}

/// The letter naming inset `k` (A, B, …).
fn letter(k: usize) -> String {
    char::from(b'A' + k as u8).to_string()
}

/// An inset's half width and height, km (the box's shape, equal scale).
fn inset_half(i: &Inset) -> (f64, f64) {
    (i.half_km * f64::from(INSET_WIDTH) / f64::from(INSET_HEIGHT), i.half_km)
}

/// The row of insets: each a close-up of the scene at equal scale.
pub(super) fn draw_insets<DB: DrawingBackend>(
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
        axes::frame(p, rect, None)?;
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
