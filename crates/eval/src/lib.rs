//! vcane-eval: figures, plots and (later) evaluation suites scored against the simulator's truth.
//!
//! - [`plot`]: the one charting helper (SVG).
//! - [`figures`]: the paper's figures and the standard plots of profiles and designs.
#![warn(missing_docs)]

pub mod figures;
pub mod plot;
