//! Figures rendered to PNG and SVG: the paper-style line figures (mean ± 1
//! sd bands) described here, plus the mission map (`mission_map`) and the
//! timing figure (`timing_plot`).
//!
//! Built on `plotters` for the PNG and SVG backends. Text, lines and markers
//! in the PNG are anti-aliased by this module itself, with DejaVu Sans
//! embedded from the `dejavu` crate and rasterised by `ab_glyph` (plotters'
//! own `ab_glyph` text drops glyph side bearings, giving uneven spacing).
//! Nothing needs fontconfig, freetype or an installed font, at build time or
//! at run time. The SVG names `DejaVu Sans, sans-serif` and leaves text
//! rendering to the viewer.
//!
//! Cargo dependencies:
//!
//! ```toml
//! auvsim-core = { path = "../core" }  # the mission map's track types
//! plotters = { version = "0.3", default-features = false, features = ["bitmap_backend", "bitmap_encoder", "svg_backend"] }
//! ab_glyph = "0.2"
//! dejavu = "2.37"
//! anyhow = "1"
//! ```
//!
//! Data handling:
//! - points with a non-finite x or mean are dropped, a non-finite sd counts
//!   as 0 and a negative sd as its absolute value; points are sorted by x;
//! - a series without usable points is listed in the legend with
//!   "(no data)" and draws nothing; a series with one point gets an error bar
//!   instead of a band;
//! - a figure without any usable point is not an error: it renders an empty
//!   frame (title, axis labels, 0–1 axes) with "no data" in the middle.
//!
//! Layout: x spans exactly the data; y spans every band plus 5 %. Up to six
//! series, the legend goes inside the axes at the first of upper left, upper
//! right, lower left, lower right, centre left, centre right, upper centre,
//! lower centre that crosses no line and covers little band area (least band
//! area wins); otherwise it goes outside, right of the axes.
//!
//! Style: series `i` gets colour `i mod 8` of the colour-blind-safe
//! Okabe–Ito palette, marker `i mod 5` and dash pattern `i mod 4`
//! ([`style`]), so no two of the first 40 series share colour and marker and
//! neighbours differ in all three. A series whose means fall within
//! [`COINCIDE_PX`] of an earlier one's at every x is drawn with its markers
//! shifted sideways and says in the legend which line it coincides with. The
//! legend's last row says what the shaded bands are.
//!
//! Modules: `paint` (the toolkit every figure draws with: text sizes,
//! palette, markers, dashes, fonts, the anti-aliased painter, axis ranges
//! and ticks, the segment clip), `axes` (grid, ticks, tick labels, axis
//! titles and frame, drawn one way for all figures), `legend` (column and
//! row legends, laid out one way for all figures), `line_figure` (this
//! figure), `mission_map`, `timing_plot`.

mod axes;
mod legend;
pub mod line_figure;
pub mod mission_map;
pub mod paint;
#[cfg(test)]
mod svg_probe;
pub mod timing_plot;

pub use line_figure::{render, Figure, Scale, Series, BAND_NOTE, COINCIDE_PX};
pub use paint::{style, Marker, Style};
