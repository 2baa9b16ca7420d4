//! Why a simulation cannot run: a setting out of its range, a trajectory that does not parse,
//! or a motion that would put the sensor inside the ground.

/// A simulation's error.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum SimError {
    /// A setting out of its range; `config` names the settings it belongs to.
    #[error("{message}")]
    Invalid {
        /// `motion`, `trajectory`, `noise` or `sampling`.
        config: &'static str,
        /// What is wrong, with the value and the allowed range.
        message: String,
    },
    /// The sensor would be outside the scene or inside the ground.
    #[error("impossible geometry at t = {t_s:.3} s: the sensor {source}")]
    Geometry {
        /// When, seconds.
        t_s: f64,
        /// Where it would be.
        source: FreeSpaceError,
    },
}

impl SimError {
    pub(crate) fn invalid(config: &'static str, message: impl Into<String>) -> SimError {
        SimError::Invalid { config, message: message.into() }
    }
}

/// A point that is not in a scene's free space.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum FreeSpaceError {
    /// Beyond the scene's ends.
    #[error("point ({x_m:.3}, {y_m:.3}) m is outside the scene, which spans x = {from_m:.3} .. {to_m:.3} m")]
    Outside {
        /// The point, metres.
        x_m: f64,
        /// The point, metres.
        y_m: f64,
        /// The scene's first x, metres.
        from_m: f64,
        /// The scene's last x, metres.
        to_m: f64,
    },
    /// Inside the ground.
    #[error("point ({x_m:.3}, {y_m:.3}) m is inside the ground (ground height there is {ground_m:.3} m)")]
    InsideGround {
        /// The point, metres.
        x_m: f64,
        /// The point, metres.
        y_m: f64,
        /// The ground's height there, metres.
        ground_m: f64,
    },
}
