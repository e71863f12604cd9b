//! Plots (SVG with an embedded font) and the self-contained HTML report of an RFOG scale-factor
//! test, from a plain-data [`ReportModel`].
//!
//! No I/O: every function returns the text it made; the caller writes it where it wants.

pub mod chart;
mod escape;
pub mod font;
mod format;
mod html;
pub mod model;
pub mod plots;
pub mod scale;
mod svg;
pub mod verdict;

pub use escape::escape;
pub use html::render_html;
pub use model::ReportModel;
