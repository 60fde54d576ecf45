//! The report's plots, drawn with the [`plotters`] crate's SVG backend behind a small front:
//! [`Plot`] (numeric axes, [`Layer`]s), [`BarChart`] (categories) and [`Plot3d`] (paths in a 3D
//! box).
//!
//! What plotters does: the coordinate mapping (linear and log10 axes, the 3D projection), the
//! ticks and their grid, the axis panels of the 3D view, and the serialisation of every element
//! (lines, polygons, rectangles, circles, texts).
//!
//! What is kept here, and why:
//! - [`canvas`]: plotters' SVG output carries no per-element `<title>` (the hover texts of
//!   scatter points, bars and cut category labels), no fractional stroke widths or dash
//!   patterns, no clipping, and its `<svg>` element has none of the page's hooks (`data-plot`,
//!   `data-empty`, `class="plot"`, the accessible name and `<title>` that the page check and the
//!   Chromium test read). The canvas is a plotters backend that hands each primitive to
//!   plotters' `SVGBackend` and adds those attributes to the one element it wrote; a finished
//!   document is never searched or rewritten.
//! - [`style`]: the legend is laid out in rows above the plotting area (plotters' legend is one
//!   column inside it, which covers the curves of these small panels), drawn with plotters
//!   elements; the title line and the "no data" panel likewise.
//! - [`numbers`]: escaping, names, "nice" domains, tick and value formatting, the empirical CDF,
//!   histograms and decimation; plotters has none of these for `f64` data.
//!
//! Text is drawn as SVG `<text>` in the page's system fonts (plotters' `ttf` feature is off), so
//! the page stays self-contained: nothing is embedded or fetched.

pub mod bars;
pub mod canvas;
pub mod numbers;
pub mod plot;
pub mod style;
pub mod view3d;

pub use bars::{BarChart, BarSeries};
pub use numbers::{
    decimate, ecdf, escape, finite_extent, fmt_sig, fmt_tick, histogram, nice_domain, nice_step,
    slug,
};
pub use plot::{Layer, Plot};
pub use style::{color, Stroke, PALETTE};
pub use view3d::{Path3, Plot3d};
