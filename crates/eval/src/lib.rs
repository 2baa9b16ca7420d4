//! vcane-eval: figures, plots and (later) evaluation suites scored against the simulator's truth.
//!
//! - [`accuracy`]: the ranging accuracy report (the paper's Figure 3).
//! - [`plot`]: the one charting helper (SVG).
//! - [`figures`]: the paper's figures and the standard plots of profiles and designs.
//! - [`hazards`]: the hazard suite (generated scenes, the discoverer, class and error figures);
//!   [`approach`]: the same scenes over several sweeps; [`crossing`]: walking on over a curb.
//! - [`suite`]: the generated evaluation suite; [`score`]: matching detections to the truth;
//!   [`detectors`]: the detectors compared (the paper's filter, its extensions, baselines).
#![warn(missing_docs)]

pub mod accuracy;
pub mod approach;
pub mod crossing;
pub mod detectors;
pub mod error;
pub mod figures;
pub mod hazards;
pub mod plot;
pub mod report;
pub mod score;
pub mod suite;
