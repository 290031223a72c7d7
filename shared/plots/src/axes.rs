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

/// Between the widest y tick label and the frame: the label's gap and a
/// pixel more.
pub(crate) const Y_TICK_ROOM: i32 = Y_TICK_LABEL_GAP + 1;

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
    Y_TITLE_INSET + AXIS_LABEL_EM as i32 + Y_TITLE_GAP + widest + Y_TICK_ROOM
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::svg_probe::{polylines, rects, svg, texts};

    fn axis(lo: f64, hi: f64, ticks: &[f64]) -> Axis {
        Axis { lo, hi, ticks: ticks.iter().map(|&v| (v, format!("{v}"))).collect() }
    }

    const RECT: Rect = Rect { x0: 100, y0: 50, x1: 300, y1: 250 };

    #[test]
    fn grid_ticks_labels_and_titles_sit_where_the_constants_say() {
        let (x, y) = (axis(0.0, 10.0, &[0.0, 5.0, 10.0]), axis(0.0, 2.0, &[1.0]));
        let out = svg(400, 320, |p| {
            let axes = Axes { x_title: Some(("time", 40)), y_title: Some(("count", 20)), x_minor: vec![2.5] };
            axes.draw(p, &Mapper { rect: RECT, x: &x, y: &y })
        });
        let grid = ["100,50 100,250", "200,50 200,250", "300,50 300,250", "100,150 300,150"];
        assert_eq!(polylines(&out, "#E0E0E0"), grid);
        let ticks = ["100,250 100,255", "200,250 200,255", "300,250 300,255", "150,250 150,253", "95,150 100,150"];
        assert_eq!(polylines(&out, "#000000"), ticks, "major ticks 5 px, the minor one 3 px, outside the frame");
        let t = texts(&out);
        let at = |s: &str| t.iter().find(|x| x.0 == s).map(|x| (x.1, x.3.as_str())).unwrap();
        assert_eq!([at("0"), at("5"), at("10")], [(100, "middle"), (200, "middle"), (300, "middle")]);
        assert_eq!(at("1"), (100 - Y_TICK_LABEL_GAP, "end"), "y labels end left of the tick");
        assert_eq!(at("time"), (200, "middle"), "the x title under the middle of the axis");
        let count = t.iter().find(|x| x.0 == "count").unwrap();
        assert_eq!(count.2, 150, "the y title centred on the axis' middle");
        assert!(count.5.starts_with("rotate(270"), "and reading upwards: {count:?}");
    }

    #[test]
    fn axes_without_ticks_or_titles_draw_nothing() {
        let none = axis(0.0, 1.0, &[]);
        let out = svg(400, 320, |p| Axes::default().draw(p, &Mapper { rect: RECT, x: &none, y: &none }));
        assert!(polylines(&out, "#E0E0E0").is_empty() && polylines(&out, "#000000").is_empty());
        assert!(texts(&out).is_empty(), "{out}");
    }

    #[test]
    fn the_left_margin_grows_with_the_widest_y_label() {
        svg(10, 10, |p| {
            let bare = left_margin(p, &axis(0.0, 1.0, &[]));
            assert_eq!(bare, Y_TITLE_INSET + AXIS_LABEL_EM as i32 + Y_TITLE_GAP + Y_TICK_ROOM);
            let wide = left_margin(p, &axis(0.0, 1000.0, &[1.0, 1000.0]));
            assert_eq!(wide - bare, p.text_width("1000", TICK_EM, false).ceil() as i32);
            assert_eq!(left_margin(p, &axis(0.0, 1000.0, &[1000.0])), wide, "the widest label counts");
            Ok(())
        });
    }

    #[test]
    fn the_frame_is_drawn_round_the_rectangle_with_its_note() {
        let out = svg(400, 320, |p| frame(p, RECT, Some("no data")));
        assert!(rects(&out).contains(&(100, 50, 200, 200, "none".into(), "#000000".into())), "{out}");
        let note = texts(&out).into_iter().find(|t| t.0 == "no data").unwrap();
        assert_eq!((note.1, note.3.as_str(), note.4.as_str()), (200, "middle", "#888888"));
        assert!(texts(&svg(400, 320, |p| frame(p, RECT, None))).is_empty());
    }
}
