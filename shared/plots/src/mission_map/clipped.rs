//! The map's clipped painter: lines, marks and labels drawn only within
//! one rectangle (the map, an inset, the key's box), since the map's data
//! run past its axes (an inset is a window onto the same scene). Lines are
//! cut with [`crate::paint::clip`]; marks and labels that would not fit
//! are left out.

use anyhow::Result;
use plotters::prelude::*;
use plotters::style::text_anchor::HPos;

use crate::paint::{clip, dash_runs, round, Marker, Painter, Rect, TextSpec, VAlign, TICK_EM};

/// A circle of radius `r` pixels as a closed polyline.
pub(super) fn ring(c: (f64, f64), r: f64) -> Vec<(f64, f64)> {
    (0..=72)
        .map(|k| f64::from(k) * std::f64::consts::TAU / 72.0)
        .map(|a| (c.0 + r * a.cos(), c.1 + r * a.sin()))
        .collect()
}

/// Whether `c` lies inside `r` by at least `margin` pixels.
pub(super) fn inside(c: (f64, f64), r: Rect, margin: f64) -> bool {
    c.0 >= f64::from(r.x0) + margin
        && c.0 <= f64::from(r.x1) - margin
        && c.1 >= f64::from(r.y0) + margin
        && c.1 <= f64::from(r.y1) - margin
}

/// Draws primitives clipped to one rectangle (the map, or an inset).
pub(super) struct Clipped<'p, 'a, DB: DrawingBackend> {
    pub(super) p: &'p Painter<'a, DB>,
    pub(super) rect: Rect,
}

impl<DB: DrawingBackend> Clipped<'_, '_, DB>
where
    DB::ErrorType: 'static,
{
    pub(super) fn line(&self, pts: &[(f64, f64)], color: RGBColor, width: f64) -> Result<()> {
        for w in pts.windows(2) {
            if let Some((a, b)) = clip(w[0], w[1], self.rect.bounds(0.0)) {
                self.p.polyline(&[a, b], color, width)?;
            }
        }
        Ok(())
    }

    /// A line through `pts` with a dash pattern (solid when empty).
    pub(super) fn styled(&self, pts: &[(f64, f64)], dash: &[f64], color: RGBColor, width: f64) -> Result<()> {
        for run in dash_runs(pts, dash) {
            self.line(&run, color, width)?;
        }
        Ok(())
    }

    /// A vehicle's marker centred at `c` (only if it fits).
    pub(super) fn marker(&self, marker: Marker, c: (f64, f64), color: RGBColor) -> Result<()> {
        if !inside(c, self.rect, 6.0) {
            return Ok(());
        }
        self.p.marker(marker, c, color)
    }

    /// A dashed line through `pts`: `on` pixels drawn, `off` left out.
    pub(super) fn dashed(&self, pts: &[(f64, f64)], color: RGBColor, width: f64) -> Result<()> {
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
    pub(super) fn arrow(&self, a: (f64, f64), b: (f64, f64), color: RGBColor) -> Result<()> {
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
    pub(super) fn disc(&self, c: (f64, f64), r: f64, color: RGBColor) -> Result<()> {
        if !inside(c, self.rect, r) {
            return Ok(());
        }
        let pts: Vec<(i32, i32)> = ring(c, r).into_iter().map(round).collect();
        self.p.draw(&Polygon::new(pts, color.filled()))?;
        self.p.polyline(&ring(c, r), color, 1.0)
    }

    /// A filled triangle pointing up, centred at `c`.
    pub(super) fn triangle(&self, c: (f64, f64), r: f64, color: RGBColor) -> Result<()> {
        if !inside(c, self.rect, r) {
            return Ok(());
        }
        let pts = [(c.0, c.1 - r), (c.0 - 0.87 * r, c.1 + 0.5 * r), (c.0 + 0.87 * r, c.1 + 0.5 * r), (c.0, c.1 - r)];
        self.p.draw(&Polygon::new(pts.iter().map(|&q| round(q)).collect::<Vec<_>>(), color.filled()))?;
        self.p.polyline(&pts, color, 1.0)
    }

    /// A filled square of half side `half` (only if it fits).
    pub(super) fn square(&self, c: (f64, f64), half: f64, color: RGBColor) -> Result<()> {
        if !inside(c, self.rect, half) {
            return Ok(());
        }
        let (a, b) = (round((c.0 - half, c.1 - half)), round((c.0 + half, c.1 + half)));
        self.p.draw(&Rectangle::new([a, b], color.filled()))
    }

    /// An upright cross of half arm `half`, clipped.
    pub(super) fn cross(&self, c: (f64, f64), half: f64, color: RGBColor) -> Result<()> {
        self.line(&[(c.0 - half, c.1), (c.0 + half, c.1)], color, 1.5)?;
        self.line(&[(c.0, c.1 - half), (c.0, c.1 + half)], color, 1.5)
    }

    /// Text on a light box, if its anchor is inside.
    pub(super) fn label(&self, text: &str, at: (i32, i32), color: RGBColor) -> Result<()> {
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
