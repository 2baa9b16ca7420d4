//! One validation layer for every numeric setting: the command line (through the binary's clap
//! value parsers), the TOML configuration, `vcane config --check` and a session header's
//! configuration all check a value against the same [`Limits`] here, so a NaN, an infinity or an
//! out-of-range value is refused the same way wherever it comes from, with the setting's name and
//! the allowed range in the error.

use std::fmt;

use thiserror::Error;

/// The allowed values of a setting: a finite interval, each end open or closed, with its unit.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Limits {
    /// Lower end.
    pub min: f64,
    /// Upper end.
    pub max: f64,
    /// Whether `min` itself is excluded.
    pub min_open: bool,
    /// Whether `max` itself is excluded.
    pub max_open: bool,
    /// The unit, for the error message (`""` for none).
    pub unit: &'static str,
}

impl Limits {
    /// `[min, max]`.
    pub const fn closed(min: f64, max: f64, unit: &'static str) -> Limits {
        Limits { min, max, min_open: false, max_open: false, unit }
    }

    /// `(min, max]`: for settings that must be above `min` (usually 0).
    pub const fn above(min: f64, max: f64, unit: &'static str) -> Limits {
        Limits { min, max, min_open: true, max_open: false, unit }
    }

    /// `(min, max)`.
    pub const fn open(min: f64, max: f64, unit: &'static str) -> Limits {
        Limits { min, max, min_open: true, max_open: true, unit }
    }

    /// Whether `v` is allowed (never NaN or infinite).
    pub fn contains(&self, v: f64) -> bool {
        let lo = if self.min_open { v > self.min } else { v >= self.min };
        let hi = if self.max_open { v < self.max } else { v <= self.max };
        v.is_finite() && lo && hi
    }
}

impl fmt::Display for Limits {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let (l, r) = (if self.min_open { '(' } else { '[' }, if self.max_open { ')' } else { ']' });
        write!(f, "{l}{}, {}{r}", self.min, self.max)?;
        if !self.unit.is_empty() {
            write!(f, " {}", self.unit)?;
        }
        Ok(())
    }
}

/// A refused setting.
#[derive(Clone, Debug, PartialEq, Error)]
pub enum InvalidSetting {
    /// Not a number at all.
    #[error("{name} {text:?}: not a number (allowed: {limits})")]
    NotANumber {
        /// The setting, as the user wrote it (`--rate-hz`, `tracker.offset_forward_m`).
        name: String,
        /// What was given.
        text: String,
        /// What is allowed.
        limits: Limits,
    },
    /// NaN or infinite.
    #[error("{name} {value}: not a finite number (allowed: {limits})")]
    NotFinite {
        /// The setting.
        name: String,
        /// What was given.
        value: f64,
        /// What is allowed.
        limits: Limits,
    },
    /// Finite but outside the limits.
    #[error("{name} {value}: out of range (allowed: {limits})")]
    OutOfRange {
        /// The setting.
        name: String,
        /// What was given.
        value: f64,
        /// What is allowed.
        limits: Limits,
    },
}

/// Check `value` of the setting `name` against `limits`.
pub fn check(name: &str, value: f64, limits: Limits) -> Result<f64, InvalidSetting> {
    if limits.contains(value) {
        return Ok(value);
    }
    let name = name.to_string();
    if value.is_finite() {
        Err(InvalidSetting::OutOfRange { name, value, limits })
    } else {
        Err(InvalidSetting::NotFinite { name, value, limits })
    }
}

/// Parse `text` as the setting `name` and check it against `limits`.
pub fn parse(name: &str, text: &str, limits: Limits) -> Result<f64, InvalidSetting> {
    let value = text.trim().parse::<f64>().map_err(|_| InvalidSetting::NotANumber {
        name: name.to_string(),
        text: text.to_string(),
        limits,
    })?;
    check(name, value, limits)
}

/// Check every element of a list setting (`cue.range.intensity = [near, far]`), naming the
/// element that fails (`cue.range.intensity[1]`).
pub fn check_all(name: &str, values: &[f64], limits: Limits) -> Result<(), InvalidSetting> {
    for (i, v) in values.iter().enumerate() {
        check(&format!("{name}[{i}]"), *v, limits)?;
    }
    Ok(())
}

/// The limits of each setting, shared by the command line and the configuration.
pub mod limits {
    use super::Limits;

    /// Sensor ahead of (negative: behind) the wrist axis.
    pub const OFFSET_M: Limits = Limits::closed(-1.0, 1.0, "m");
    /// A simulated walker's speed.
    pub const WALK_M_S: Limits = Limits::closed(0.0, 3.0, "m/s");
    /// A simulated gyro's scale error.
    pub const GYRO_SCALE_ERROR: Limits = Limits::closed(-0.1, 0.1, "");
    /// How late a simulated IMU's readings are.
    pub const IMU_LAG_MS: Limits = Limits::closed(-100.0, 100.0, "ms");
    /// A simulated accelerometer's white noise.
    pub const ACCEL_NOISE_M_S2: Limits = Limits::closed(0.0, 10.0, "m/s^2");
    /// Hand tremor a model allows or a simulation adds.
    pub const TREMOR_DEG: Limits = Limits::closed(0.0, 10.0, "deg");
    /// A tracker's process noise (relative step noise, or plane random walk per sqrt(rad)).
    pub const PROCESS_NOISE: Limits = Limits::above(0.0, 10.0, "");
    /// How freely the range-only model lets the hand's speed change.
    pub const TURN_JERK: Limits = Limits::closed(0.0, vcane_core::track::tuned::TURN_JERK_MAX, "");
    /// Gate probability.
    pub const GATE: Limits = Limits::open(0.5, 1.0, "");
    /// A sample or frame rate.
    pub const RATE_HZ: Limits = Limits::above(0.0, 10_000.0, "Hz");
    /// A run's duration.
    pub const DURATION_S: Limits = Limits::above(0.0, 1e7, "s");
    /// Cue intensity.
    pub const INTENSITY: Limits = Limits::closed(0.0, 1.0, "");
    /// Cue tone (the patterns' limit too).
    pub const TONE_HZ: Limits = Limits::closed(0.0, 20_000.0, "Hz");
    /// Cue pulse rate.
    pub const PULSE_HZ: Limits = Limits::closed(0.0, 100.0, "Hz");
    /// The range cue's near and far ends.
    pub const CUE_RANGE_M: Limits = Limits::above(0.0, 100.0, "m");
    /// The range cue's curve shape.
    pub const CUE_GAMMA: Limits = Limits::above(0.0, 10.0, "");
    /// Triangulation baseline.
    pub const BASELINE_MM: Limits = Limits::above(0.0, 2000.0, "mm");
    /// Laser vergence.
    pub const VERGENCE_DEG: Limits = Limits::closed(0.0, 89.0, "deg");
    /// Lens focal length.
    pub const FOCAL_MM: Limits = Limits::above(0.0, 1000.0, "mm");
    /// Pixel pitch.
    pub const PIXEL_PITCH_UM: Limits = Limits::above(0.0, 100.0, "um");
    /// Laser divergence.
    pub const DIVERGENCE_MRAD: Limits = Limits::closed(0.0, 100.0, "mrad");
    /// RANSAC inlier tolerance of the line fit.
    pub const TOLERANCE_PX: Limits = Limits::above(0.0, 100.0, "px");
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn nan_infinity_and_out_of_range_are_refused_with_name_and_range() {
        let l = limits::RATE_HZ;
        assert_eq!(parse("--rate-hz", "15", l), Ok(15.0));
        for bad in ["0", "NaN", "inf", "-3", "1e9", "fast"] {
            let e = parse("--rate-hz", bad, l).unwrap_err().to_string();
            assert!(e.contains("--rate-hz") && e.contains("(0, 10000] Hz"), "{e}");
        }
        let e = check_all("cue.range.intensity", &[0.5, -3.0], limits::INTENSITY).unwrap_err();
        assert!(e.to_string().contains("cue.range.intensity[1] -3: out of range (allowed: [0, 1])"), "{e}");
        assert!(limits::GATE.contains(0.99) && !limits::GATE.contains(1.0) && !limits::GATE.contains(0.5));
    }
}
