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
    /// A chart that cannot be drawn.
    #[error("cannot draw {path}: {message}")]
    Draw {
        /// The SVG file.
        path: String,
        /// Why.
        message: String,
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

/// The parallel runners still pass errors on as text.
impl From<EvalError> for String {
    fn from(e: EvalError) -> String {
        e.to_string()
    }
}
