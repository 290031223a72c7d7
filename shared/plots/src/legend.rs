//! The legends of every figure, laid out one way: each entry is a swatch
//! (drawn by the figure, since only it knows what its marks look like) and
//! a label, either stacked in a box ([`Column`]: the line figures, the
//! mission map's key) or strung along one centred line ([`Row`]: the
//! timing bars, the activity strips). Where swatch, label and box go is
//! decided here, once.

use anyhow::Result;
use plotters::prelude::*;
use plotters::style::text_anchor::HPos;

use crate::paint::{Painter, Rect, TextSpec, VAlign, LEGEND_EDGE, MUTED, TEXT};

/// Draws an entry's swatch.
pub(crate) type DrawSwatch<'a, DB> = Box<dyn Fn(&Painter<DB>, Swatch) -> Result<()> + 'a>;

/// Where an entry's swatch goes: from `x0` to `x1` along the entry's centre
/// line `y`, inside the legend's `frame` (a swatch may clip to it).
#[derive(Clone, Copy)]
pub(crate) struct Swatch {
    pub(crate) x0: f64,
    pub(crate) x1: f64,
    pub(crate) y: f64,
    pub(crate) frame: Rect,
}

impl Swatch {
    /// The middle of the swatch.
    pub(crate) fn mid(self) -> (f64, f64) {
        ((self.x0 + self.x1) / 2.0, self.y)
    }
}

/// One row of a legend: a swatch and its label. Without a swatch the label
/// starts where the swatch would (a note, such as what the bands are).
pub(crate) struct Entry<'a, DB: DrawingBackend> {
    pub(crate) label: String,
    pub(crate) color: RGBColor,
    pub(crate) swatch: Option<DrawSwatch<'a, DB>>,
}

impl<'a, DB: DrawingBackend> Entry<'a, DB>
where
    DB::ErrorType: 'static,
{
    /// A swatch and its label.
    pub(crate) fn new(label: impl Into<String>, swatch: DrawSwatch<'a, DB>) -> Self {
        Self { label: label.into(), color: TEXT, swatch: Some(swatch) }
    }

    /// A muted line of text without a swatch.
    pub(crate) fn note(label: impl Into<String>) -> Self {
        Self { label: label.into(), color: MUTED, swatch: None }
    }

    /// A filled patch of `color`, 12 px high (a bar's or an activity's colour).
    pub(crate) fn patch(label: impl Into<String>, color: RGBColor) -> Self {
        Self::new(
            label,
            Box::new(move |p: &Painter<DB>, s: Swatch| {
                let (x0, x1, y) = (s.x0.round() as i32, s.x1.round() as i32, s.y.round() as i32);
                p.draw(&Rectangle::new([(x0, y - 6), (x1, y + 6)], color.filled()))
            }),
        )
    }

    /// A short vertical tick of `color` in the middle of the swatch (a mark
    /// drawn across a bar, such as the CPU time).
    pub(crate) fn tick(label: impl Into<String>, color: RGBColor) -> Self {
        Self::new(
            label,
            Box::new(move |p: &Painter<DB>, s: Swatch| {
                let (x, y) = s.mid();
                p.polyline(&[(x, y - 8.0), (x, y + 8.0)], color, 2.0)
            }),
        )
    }
}

/// Left of the box to the swatch, and the box's padding.
pub(crate) const COLUMN_PAD: i32 = 10;

/// A column legend's swatch width.
pub(crate) const COLUMN_SWATCH_W: i32 = 34;

/// Between a column legend's swatch and its label.
pub(crate) const COLUMN_SWATCH_GAP: i32 = 8;

/// Entries stacked in a box: each `entry_h` tall and `row` apart, with
/// `pad` between the box's top and the first, and between the last and its
/// bottom.
pub(crate) struct Column {
    pub(crate) x0: i32,
    pub(crate) y0: i32,
    pub(crate) width: i32,
    pub(crate) row: i32,
    pub(crate) pad: i32,
    pub(crate) entry_h: i32,
    /// Text size of the labels.
    pub(crate) em: f64,
    /// A white background at this opacity under the box (`None`: none).
    pub(crate) background: Option<f64>,
}

impl Column {
    /// Height of a box of `n` entries.
    pub(crate) fn height(&self, n: usize) -> i32 {
        2 * self.pad + (n.max(1) as i32 - 1) * self.row + self.entry_h
    }

    /// The box of `n` entries.
    pub(crate) fn rect(&self, n: usize) -> Rect {
        Rect { x0: self.x0, y0: self.y0, x1: self.x0 + self.width, y1: self.y0 + self.height(n) }
    }

    /// The width of a box that fits `entries` at text size `em`.
    pub(crate) fn width_for<DB: DrawingBackend>(p: &Painter<DB>, entries: &[Entry<DB>], em: f64) -> i32
    where
        DB::ErrorType: 'static,
    {
        let swatch = COLUMN_SWATCH_W + COLUMN_SWATCH_GAP;
        let text = |e: &Entry<DB>| p.text_width(&e.label, em, false).ceil() as i32;
        let widest = entries.iter().map(|e| text(e) - if e.swatch.is_some() { 0 } else { swatch }).max();
        2 * COLUMN_PAD + swatch + widest.unwrap_or(0)
    }

    /// Draws the box and its entries; returns the box.
    pub(crate) fn draw<DB: DrawingBackend>(&self, p: &Painter<DB>, entries: &[Entry<DB>]) -> Result<Rect>
    where
        DB::ErrorType: 'static,
    {
        let r = self.rect(entries.len());
        let corners = [(r.x0, r.y0), (r.x1, r.y1)];
        if let Some(alpha) = self.background {
            p.draw(&Rectangle::new(corners, WHITE.mix(alpha).filled()))?;
        }
        p.draw(&Rectangle::new(corners, LEGEND_EDGE.stroke_width(1)))?;
        let (sx0, sx1) = (r.x0 + COLUMN_PAD, r.x0 + COLUMN_PAD + COLUMN_SWATCH_W);
        for (i, e) in entries.iter().enumerate() {
            let cy = r.y0 + self.pad + self.entry_h / 2 + self.row * i as i32;
            let tx = match &e.swatch {
                Some(draw) => {
                    draw(p, Swatch { x0: f64::from(sx0), x1: f64::from(sx1), y: f64::from(cy), frame: r })?;
                    sx1 + COLUMN_SWATCH_GAP
                }
                None => sx0,
            };
            let spec = TextSpec { color: e.color, ..TextSpec::new(self.em, HPos::Left, VAlign::Center) };
            p.text(&e.label, (tx, cy), spec)?;
        }
        Ok(r)
    }
}

/// Entries strung along one line centred on `cx` (starting at `cx - width / 2`),
/// each its swatch, `gap`, its label, then `space` before the next.
pub(crate) struct Row {
    pub(crate) cx: i32,
    pub(crate) y: i32,
    pub(crate) swatch_w: i32,
    pub(crate) gap: i32,
    pub(crate) space: i32,
    pub(crate) em: f64,
}

impl Row {
    /// Draws the entries.
    pub(crate) fn draw<DB: DrawingBackend>(&self, p: &Painter<DB>, entries: &[Entry<DB>]) -> Result<()>
    where
        DB::ErrorType: 'static,
    {
        let swatch = |e: &Entry<DB>| if e.swatch.is_some() { self.swatch_w + self.gap } else { 0 };
        let advance = |e: &Entry<DB>| swatch(e) + p.text_width(&e.label, self.em, false).ceil() as i32;
        let width = entries.iter().map(|e| advance(e) + self.space).sum::<i32>() - self.space;
        let (half, x0) = (self.em as i32, self.cx - width / 2);
        let frame = Rect { x0, y0: self.y - half, x1: x0 + width, y1: self.y + half };
        let mut x = frame.x0;
        for e in entries {
            let tx = match &e.swatch {
                Some(draw) => {
                    let s = Swatch { x0: f64::from(x), x1: f64::from(x + self.swatch_w), y: f64::from(self.y), frame };
                    draw(p, s)?;
                    x + self.swatch_w + self.gap
                }
                None => x,
            };
            let spec = TextSpec { color: e.color, ..TextSpec::new(self.em, HPos::Left, VAlign::Center) };
            p.text(&e.label, (tx, self.y), spec)?;
            x += advance(e) + self.space;
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::svg_probe::{polylines, rects, svg, texts};

    const RED: RGBColor = RGBColor(0xff, 0, 0);
    const BLUE: RGBColor = RGBColor(0, 0, 0xff);

    #[test]
    fn a_column_stacks_its_entries_in_its_box() {
        let column =
            Column { x0: 10, y0: 20, width: 200, row: 24, pad: 10, entry_h: 14, em: 14.0, background: Some(0.85) };
        assert_eq!(column.height(3), 2 * 10 + 2 * 24 + 14);
        assert_eq!(Column { entry_h: 11, ..column }.height(3), 2 * 10 + 2 * 24 + 11, "odd text sizes too");
        let mut drawn = None;
        let out = svg(300, 200, |p| {
            let entries = [Entry::patch("a", RED), Entry::patch("b", BLUE), Entry::note("n")];
            drawn = Some(column.draw(p, &entries)?);
            Ok(())
        });
        let r = drawn.unwrap();
        assert_eq!((r.x0, r.y0, r.x1, r.y1), (10, 20, 210, 20 + 82));
        let boxes = rects(&out);
        assert!(boxes.contains(&(10, 20, 200, 82, "#FFFFFF".into(), "none".into())), "background: {boxes:?}");
        assert!(boxes.contains(&(10, 20, 200, 82, "none".into(), "#CCCCCC".into())), "edge: {boxes:?}");
        // Swatches from x0 + pad, 34 wide, centred on rows 17 and 41 below the top.
        assert!(boxes.contains(&(20, 20 + 17 - 6, 34, 12, "#FF0000".into(), "none".into())), "{boxes:?}");
        assert!(boxes.contains(&(20, 20 + 41 - 6, 34, 12, "#0000FF".into(), "none".into())), "{boxes:?}");
        let t = texts(&out);
        let x_of = |s: &str| t.iter().find(|x| x.0 == s).map(|x| (x.1, x.4.as_str())).unwrap();
        assert_eq!(x_of("a"), (10 + COLUMN_PAD + COLUMN_SWATCH_W + COLUMN_SWATCH_GAP, "#1A1A1A"));
        assert_eq!(x_of("b"), x_of("a"));
        assert_eq!(x_of("n"), (10 + COLUMN_PAD, "#888888"), "a note starts where the swatches do, muted");
    }

    #[test]
    fn a_box_fits_its_widest_label_and_a_note_may_use_the_swatch_room() {
        svg(10, 10, |p| {
            let w = |s: &str| p.text_width(s, 14.0, false).ceil() as i32;
            let swatched = [Entry::patch("short", RED), Entry::patch("a longer label", BLUE)];
            let base = 2 * COLUMN_PAD + COLUMN_SWATCH_W + COLUMN_SWATCH_GAP;
            assert_eq!(Column::width_for(p, &swatched, 14.0), base + w("a longer label"));
            let note = [Entry::patch("x", RED), Entry::note("a note much longer than any label")];
            let room = COLUMN_SWATCH_W + COLUMN_SWATCH_GAP;
            assert_eq!(Column::width_for(p, &note, 14.0), base + w("a note much longer than any label") - room);
            Ok(())
        });
    }

    #[test]
    fn a_row_is_centred_and_keeps_its_spacing() {
        let row = Row { cx: 200, y: 100, swatch_w: 22, gap: 6, space: 22, em: 14.0 };
        let mut widths = (0, 0);
        let out = svg(400, 200, |p| {
            widths = (p.text_width("busy", 14.0, false).ceil() as i32, p.text_width("cpu", 14.0, false).ceil() as i32);
            row.draw(p, &[Entry::patch("busy", RED), Entry::tick("cpu", BLUE)])
        });
        let (wb, wc) = widths;
        let width = 22 + 6 + wb + 22 + 22 + 6 + wc;
        let x0 = 200 - width / 2;
        assert!(rects(&out).contains(&(x0, 94, 22, 12, "#FF0000".into(), "none".into())), "{out}");
        let mid = x0 + 22 + 6 + wb + 22 + 11;
        assert_eq!(polylines(&out, "#0000FF"), [format!("{mid},92 {mid},108")], "the tick in its swatch's middle");
        let t = texts(&out);
        let x_of = |s: &str| t.iter().find(|x| x.0 == s).map(|x| x.1).unwrap();
        assert_eq!((x_of("busy"), x_of("cpu")), (x0 + 28, x0 + 28 + wb + 22 + 28));
    }
}
