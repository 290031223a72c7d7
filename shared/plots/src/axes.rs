//! The axes round a plot rectangle, drawn one way for every figure (the
//! line figures, both timing panels, the mission map and its activity
//! strips): grid lines, tick marks and tick labels from each [`Axis`]'s
//! ticks, unlabelled minor ticks, the axis titles, and the frame drawn on
//! top of the data. A figure says only what its axes show and where the
//! titles go; how a tick looks is decided here, once.

use anyhow::Result;
use plotters::prelude::*;
use plotters::style::text_anchor::HPos;

use crate::paint::{Axis, Mapper, Painter, Rect, TextSpec, VAlign, AXIS_LABEL_EM, GRID, MUTED, TICK_EM};

/// Length (pixels) of a tick mark outside the frame.
pub(crate) const TICK_LEN: i32 = 5;

/// Length of an unlabelled minor tick.
pub(crate) const MINOR_TICK_LEN: i32 = 3;

/// From the frame to the top of an x tick label.
pub(crate) const X_TICK_LABEL_GAP: i32 = 10;

/// From the frame to the right end of a y tick label.
pub(crate) const Y_TICK_LABEL_GAP: i32 = 9;

/// Below the frame to the centre of the x title, when the figure has room.
pub(crate) const X_TITLE_BELOW: i32 = 52;

/// From a panel's left edge to the centre of its rotated y title.
pub(crate) const Y_TITLE_INSET: i32 = 16;

/// Between the y title and the widest y tick label.
pub(crate) const Y_TITLE_GAP: i32 = 14;

/// What the axes of one plot rectangle show besides their ticks.
#[derive(Default)]
pub(crate) struct Axes<'a> {
    /// The title under the x tick labels, and how far below the frame its
    /// centre lies ([`X_TITLE_BELOW`] unless the figure is tight).
    pub(crate) x_title: Option<(&'a str, i32)>,
    /// The y title, rotated to read upwards, and the pixel column its
    /// centre is on (a panel's left edge + [`Y_TITLE_INSET`], usually).
    pub(crate) y_title: Option<(&'a str, i32)>,
    /// Unlabelled minor ticks on the x axis (data values).
    pub(crate) x_minor: Vec<f64>,
}

impl Axes<'_> {
    /// Grid lines, tick marks and labels of both axes of `m` (an axis
    /// without ticks draws none), the minor ticks, then the titles.
    pub(crate) fn draw<DB: DrawingBackend>(&self, p: &Painter<DB>, m: &Mapper) -> Result<()>
    where
        DB::ErrorType: 'static,
    {
        let r = m.rect;
        let (grid, tick) = (GRID.stroke_width(1), BLACK.stroke_width(1));
        for (v, label) in &m.x.ticks {
            let px = m.map(*v, m.y.lo).0.round() as i32;
            p.draw(&PathElement::new(vec![(px, r.y0), (px, r.y1)], grid))?;
            p.draw(&PathElement::new(vec![(px, r.y1), (px, r.y1 + TICK_LEN)], tick))?;
            let spec = TextSpec::new(TICK_EM, HPos::Center, VAlign::Top);
            p.text(label, (px, r.y1 + X_TICK_LABEL_GAP), spec)?;
        }
        for v in &self.x_minor {
            let px = m.map(*v, m.y.lo).0.round() as i32;
            p.draw(&PathElement::new(vec![(px, r.y1), (px, r.y1 + MINOR_TICK_LEN)], tick))?;
        }
        for (v, label) in &m.y.ticks {
            let py = m.map(m.x.lo, *v).1.round() as i32;
            p.draw(&PathElement::new(vec![(r.x0, py), (r.x1, py)], grid))?;
            p.draw(&PathElement::new(vec![(r.x0 - TICK_LEN, py), (r.x0, py)], tick))?;
            let spec = TextSpec::new(TICK_EM, HPos::Right, VAlign::Center);
            p.text(label, (r.x0 - Y_TICK_LABEL_GAP, py), spec)?;
        }
        let spec = TextSpec::new(AXIS_LABEL_EM, HPos::Center, VAlign::Center);
        if let Some((title, below)) = self.x_title {
            p.text(title, ((r.x0 + r.x1) / 2, r.y1 + below), spec)?;
        }
        if let Some((title, column)) = self.y_title {
            p.text(title, (column, (r.y0 + r.y1) / 2), TextSpec { rotated: true, ..spec })?;
        }
        Ok(())
    }
}

/// How far right of a panel's left edge the plot rectangle starts, to fit
/// the rotated y title and `y`'s widest tick label.
pub(crate) fn left_margin<DB: DrawingBackend>(p: &Painter<DB>, y: &Axis) -> i32
where
    DB::ErrorType: 'static,
{
    let widest = y.ticks.iter().map(|(_, s)| p.text_width(s, TICK_EM, false)).fold(0.0, f64::max).ceil() as i32;
    Y_TITLE_INSET + AXIS_LABEL_EM as i32 + Y_TITLE_GAP + widest + Y_TICK_LABEL_GAP + 1
}

/// The frame round `r`, drawn on top of the data (like matplotlib's
/// spines), with a muted `note` in the middle if given ("no data").
pub(crate) fn frame<DB: DrawingBackend>(p: &Painter<DB>, r: Rect, note: Option<&str>) -> Result<()>
where
    DB::ErrorType: 'static,
{
    p.draw(&Rectangle::new([(r.x0, r.y0), (r.x1, r.y1)], BLACK.stroke_width(1)))?;
    if let Some(note) = note {
        let spec = TextSpec { color: MUTED, ..TextSpec::new(AXIS_LABEL_EM, HPos::Center, VAlign::Center) };
        p.text(note, ((r.x0 + r.x1) / 2, (r.y0 + r.y1) / 2), spec)?;
    }
    Ok(())
}
