//! Why an evaluation cannot run or write its results.

use vcane_sim::{SceneError, SimError};

/// An evaluation's error.
#[derive(Debug, Clone, thiserror::Error)]
pub enum EvalError {
    /// A scene that does not load or parse.
    #[error(transparent)]
    Scene(#[from] SceneError),
    /// A simulation that cannot run.
    #[error(transparent)]
    Sim(#[from] SimError),
    /// The real hand traces that do not load.
    #[error("the hand traces: {0}")]
    Traces(String),
    /// A crossing run over a scene without a hazard.
    #[error("scene {0} has no hazard to walk over")]
    NothingToCross(&'static str),
    /// A chart that cannot be drawn.
    #[error("cannot draw {path}: {message}")]
    Draw {
        /// The SVG file.
        path: String,
        /// Why.
        message: String,
    },
    /// A rendered frame the detector cannot view (its size does not match its pixels).
    #[error("a rendered frame: {0}")]
    Frame(String),
    /// A calibration step of the ranging report that fails on its simulated frames.
    #[error("{stage} calibration: {message}")]
    Calibration {
        /// `epipolar` or `range`.
        stage: &'static str,
        /// Why.
        message: String,
    },
    /// An evaluation thread that panicked.
    #[error("an evaluation thread panicked")]
    Panicked,
    /// A measuring thread that panicked.
    #[error("a measuring thread for {distance_m} m panicked")]
    Worker {
        /// The distance it measured, metres.
        distance_m: f64,
    },
    /// A result file that cannot be written.
    #[error("cannot write {path}: {message}")]
    Write {
        /// The file.
        path: String,
        /// Why.
        message: String,
    },
}
