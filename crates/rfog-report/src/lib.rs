//! Plots (SVG with an embedded font) and the self-contained HTML report of an RFOG scale-factor
//! test, from a plain-data [`ReportModel`].
//!
//! Everything but [`run`] is free of I/O: it returns the text it made. [`run`] reads a run
//! directory into a [`ReportModel`] and writes `report.html`.

#![forbid(unsafe_code)]

pub mod chart;
pub mod compare;
mod escape;
pub mod font;
pub mod format;
mod html;
pub mod model;
pub mod plots;
pub mod run;
pub mod scale;
mod svg;

pub use escape::escape;
pub use html::render_html;
pub use model::ReportModel;
pub use run::{model_from_run, write_report, ReportError};
