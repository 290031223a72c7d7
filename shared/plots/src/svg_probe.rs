//! Tests only: draws on an in-memory SVG and reads back where the lines,
//! boxes and texts went, so the drawing helpers (`axes`, `legend`) can be
//! checked against the geometry they promise, in exact pixels.

use anyhow::Result;
use plotters::prelude::*;

use crate::paint::{fonts, Painter};

/// The SVG that `draw` makes on a `w`×`h` canvas.
pub(crate) fn svg(w: u32, h: u32, draw: impl FnOnce(&Painter<SVGBackend>) -> Result<()>) -> String {
    let mut out = String::new();
    {
        let root = SVGBackend::with_string(&mut out, (w, h)).into_drawing_area();
        let p = Painter { area: &root, raster: false, fonts: fonts().unwrap() };
        draw(&p).unwrap();
        root.present().unwrap();
    }
    out
}

/// The value of attribute `name` in the tag `tag`.
fn attr<'t>(tag: &'t str, name: &str) -> Option<&'t str> {
    let at = tag.find(&format!(" {name}=\""))? + name.len() + 3;
    tag[at..].split('"').next()
}

/// The polylines stroked in `stroke` (`#RRGGBB`), as their `points`.
pub(crate) fn polylines(svg: &str, stroke: &str) -> Vec<String> {
    let tags = svg.lines().filter(|l| l.starts_with("<polyline") && attr(l, "stroke") == Some(stroke));
    tags.filter_map(|l| attr(l, "points")).map(|p| p.trim().to_string()).collect()
}

/// The rectangles, as (x, y, width, height, fill, stroke).
pub(crate) fn rects(svg: &str) -> Vec<(i32, i32, i32, i32, String, String)> {
    let num = |l: &str, n: &str| attr(l, n).and_then(|v| v.parse().ok()).unwrap_or(i32::MIN);
    let text = |l: &str, n: &str| attr(l, n).unwrap_or("").to_string();
    let tags = svg.lines().filter(|l| l.starts_with("<rect"));
    tags.map(|l| (num(l, "x"), num(l, "y"), num(l, "width"), num(l, "height"), text(l, "fill"), text(l, "stroke")))
        .collect()
}

/// The texts, as (content, x, y, anchor, fill, transform).
pub(crate) fn texts(svg: &str) -> Vec<(String, i32, i32, String, String, String)> {
    let lines: Vec<&str> = svg.lines().collect();
    let num = |l: &str, n: &str| attr(l, n).and_then(|v| v.parse().ok()).unwrap_or(i32::MIN);
    let text = |l: &str, n: &str| attr(l, n).unwrap_or("").to_string();
    (0..lines.len())
        .filter(|&i| lines[i].starts_with("<text"))
        .map(|i| {
            let l = lines[i];
            let content = lines.get(i + 1).unwrap_or(&"").to_string();
            (content, num(l, "x"), num(l, "y"), text(l, "text-anchor"), text(l, "fill"), text(l, "transform"))
        })
        .collect()
}
