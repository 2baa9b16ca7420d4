//! The trackers as `vcane eval` tuned them: one place that turns a model choice, a decision
//! rule and a gate into a ready [`Tracker`], shared by the evaluation, `vcane detect` and the
//! live pipeline (so that what is measured is what runs).

use super::moving::{GaitBank, Motion, MovingConfig};
use super::{
    AnyModel, Cusum, DecisionRule, GammaFree, KnownAngle, ObservationNoise, RangeOnly, Tracker, TrackerConfig,
};
use crate::geometry::Sensor;

/// Which plane model a tracker runs.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ModelKind {
    /// Range only, the paper's Eq (9)-(10).
    GammaFree,
    /// Pitch known for every sample.
    KnownAngle,
    /// Range only, with angle, rate and tremor modelled.
    RangeOnly,
    /// Pitch and the optical centre's acceleration, over a moving pivot: a bank of a still and a
    /// walking hand ([`GaitBank`]).
    PitchAccel,
    /// Pitch only, over a moving pivot: a bank of a still and a walking wrist ([`GaitBank`]).
    PitchGait,
}

impl ModelKind {
    /// The name used on the command line and in configurations.
    pub fn name(self) -> &'static str {
        match self {
            ModelKind::GammaFree => "gamma-free",
            ModelKind::KnownAngle => "known-angle",
            ModelKind::RangeOnly => "range-only",
            ModelKind::PitchAccel => "pitch-accel",
            ModelKind::PitchGait => "pitch-gait",
        }
    }

    /// Whether the model needs the pitch of every sample.
    pub fn needs_pitch(self) -> bool {
        matches!(self, ModelKind::KnownAngle | ModelKind::PitchAccel | ModelKind::PitchGait)
    }
}

/// Unmodelled acceleration of the optical centre when the accelerometer gives it, m^2/s^3: its
/// noise and bias drift, and its misalignment in time against the range sensor (a few ms of a
/// gait's 40 m/s^3 jerk). Since the pitch's lag widens each prediction by its doubt
/// ([`crate::track::lag`]) half of the 0.02 it was is enough (`vcane eval --split tune`: recall
/// standing 93.4 to 94.5 %, in the paper's conditions 93.1 to 96.3 %, on the walking traces
/// 91.5 to 92.0 % at 0.08 to 0.07 false features a sweep; 0.005 gains 0.1-0.3 points more for
/// more false features walking).
pub const WALK_ACCEL_DENSITY: f64 = 0.01;

/// How much the walking model's unmodelled acceleration grows with the change of the
/// acceleration between two samples (see [`MovingConfig::accel_change_gain`]).
pub const WALK_ACCEL_CHANGE_GAIN: f64 = 0.05;

/// The wrist's acceleration along a surface's normal as a white process, m^2/s^3: a 2.4 cm RMS
/// bob at 1.9 Hz accelerates at about 3.4 m/s^2 RMS (`vcane eval --split tune`: the fewest false
/// features a walking sweep for at most 2 points of recall lost on either walking hand; 0.4 to
/// 0.5 took them from 0.57 and 0.61 to 0.51 and 0.46 a sweep).
pub const WALK_GAIT_DENSITY: f64 = 0.5;

/// Forward speed of the device before a wall has shown it, m/s: the middle of standing still
/// and walking at up to 1.5 m/s (never backwards), with [`WALK_SPEED_SIGMA_M_S`].
pub const WALK_FORWARD_SPEED_M_S: f64 = 0.6;

/// Uncertainty of that forward speed, m/s.
pub const WALK_SPEED_SIGMA_M_S: f64 = 0.6;

/// A new surface's direction about the nearest axis (level floors, plumb walls), radians.
pub const AXIS_PRIOR_SIGMA_RAD: f64 = 0.15;

/// Vertical speed of the device between tracks when the accelerometer's integral gives it, m/s.
pub const WALK_VERTICAL_SPEED_SIGMA_ACCEL_M_S: f64 = 0.1;

/// Vertical speed of the device between tracks from pitch alone, m/s: a 2.4 cm RMS bob at
/// 1.9 Hz moves at about 0.3 m/s RMS.
pub const WALK_VERTICAL_SPEED_SIGMA_GAIT_M_S: f64 = 0.35;

/// The still hand of the pitch-only bank ([`GaitBank`]): its wrist's unmodelled acceleration,
/// m^2/s^3 (a hand held still, or a steady rig).
pub const STILL_DENSITY: f64 = 0.005;

/// The same with the accelerometer: what is left unexplained of a still hand's motion, m^2/s^3
/// (`vcane eval --split tune`: the bank takes the paper's slow pivot from 68 % to 89 % recall).
pub const STILL_ACCEL_DENSITY: f64 = 0.001;

/// The still hand's speed between tracks, m/s.
pub const STILL_SPEED_SIGMA_M_S: f64 = 0.05;

/// Uncertainty of the sensor's forward offset from the wrist before it is learned, metres.
pub const OFFSET_SIGMA_M: f64 = 0.05;

/// Accelerometer bias along a surface's normal before it is learned, m/s^2.
pub const ACCEL_BIAS_SIGMA_M_S2: f64 = 0.05;

/// The gate the sample after a candidate must fail too (with [`DecisionRule::Confirm`]).
pub const CONFIRM_GATE: f64 = 0.999;

/// How long the old surface's track is kept after a feature, seconds (a walking hand's wobble
/// and a turnaround carry the beam back across an edge within a few frames).
pub const RETURN_WINDOW_S: f64 = 0.3;

/// Farthest edge the range-only model reports, metres: the design's Dmax (beyond it one pixel
/// spans more than 10 cm, and a floor seen that far is at a grazing angle).
pub const RANGE_ONLY_MAX_M: f64 = 3.0;

/// Relative change of the angular speed over a second (as a random walk) the range-only model
/// allows (the hand's speed varies by about 20 % over a sweep; `vcane eval`: 0.15 loses 3
/// points of recall, 0.04 doubles the false alarms at 100 Hz).
pub const RANGE_ONLY_RATE_NOISE: f64 = 0.07;

/// First guess of the angular speed, radians per second, before a track has learned it, taken
/// with a 100 % uncertainty: 17 deg/s, the geometric middle of the 5-60 deg/s a cane is swung
/// at (`vcane eval`: 8.6 deg/s loses 4 points of recall).
pub const RANGE_ONLY_FIRST_SPEED_RAD_S: f64 = 0.3;

/// How hard the range-only model lets the hand's angular acceleration change for a real hand
/// ([`RangeOnly::new`]'s `turn_jerk`): more follows turnarounds but absorbs short creases
/// (`vcane eval`: 0.1 cuts false alarms by a third for 3 points of recall).
pub const RANGE_ONLY_TURN_JERK: f64 = 0.1;

/// Largest `turn_jerk` a configuration may ask for (beyond it the speed is no longer a state
/// worth tracking).
pub const TURN_JERK_MAX: f64 = 100.0;

/// The plane's random walk per square root of radian swept for the models that know the pitch
/// (`vcane eval`).
pub const PLANE_NOISE: f64 = 0.002;

/// Noise of a known pitch the known-angle model assumes, radians (a gyro-integrated pitch
/// drifts a little between samples).
pub const PITCH_SIGMA_RAD: f64 = 0.0005;

/// The same for a steady pivot (a lab rig or a practised, smooth sweep): its turnarounds are
/// its only changes of speed.
pub const RANGE_ONLY_TURN_JERK_STEADY: f64 = 1.0;

/// The gate probability `vcane eval` tuned for a model and rule: the paper's 0.99 with its rule;
/// with confirmation 0.985 for the known-angle model, 0.999 for the range-only models (whose
/// predictions are looser, so a wider gate keeps their false alarms down).
pub fn default_gate(model: ModelKind, rule: DecisionRule) -> f64 {
    match (rule, model) {
        (DecisionRule::FirstFailure, _) => 0.99,
        (DecisionRule::Confirm, ModelKind::KnownAngle | ModelKind::PitchAccel | ModelKind::PitchGait) => {
            0.985
        }
        (DecisionRule::Confirm, _) => 0.999,
    }
}

/// Everything that defines a tuned tracker.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Settings {
    /// The plane model.
    pub model: ModelKind,
    /// The decision rule.
    pub rule: DecisionRule,
    /// Probability that a sample on the tracked plane passes the gate.
    pub gate_probability: f64,
    /// Per model: the relative step noise of the gamma-free model, the plane's random walk for
    /// the known-angle model (metres and radians per sample), the RMS tremor angle (8-12 Hz) for
    /// the range-only model (radians).
    pub process_noise: f64,
    /// Range-only: how freely the hand's speed changes ([`RANGE_ONLY_TURN_JERK`]).
    pub turn_jerk: f64,
    /// The sensor's assumed offset ahead of the pivot, metres.
    pub offset_forward_m: f64,
    /// The observation noise.
    pub noise: ObservationNoise,
    /// Known-angle: the noise of a known pitch, radians.
    pub pitch_sigma_rad: f64,
}

/// The moving-pivot model's tuning for a model kind (`PitchAccel` or `PitchGait`).
fn moving_config(s: &Settings) -> MovingConfig {
    let accel = s.model == ModelKind::PitchAccel;
    MovingConfig {
        motion: if accel { Motion::Accel } else { Motion::Gait },
        accel_density_m2_s3: if accel { WALK_ACCEL_DENSITY } else { WALK_GAIT_DENSITY },
        gait_density_m2_s3: WALK_GAIT_DENSITY,
        accel_change_gain: WALK_ACCEL_CHANGE_GAIN,
        plane_noise: s.process_noise,
        pitch_sigma_rad: s.pitch_sigma_rad,
        forward_speed_prior_m_s: (WALK_FORWARD_SPEED_M_S, WALK_SPEED_SIGMA_M_S),
        axis_prior_sigma_rad: AXIS_PRIOR_SIGMA_RAD,
        vertical_speed_sigma_m_s: if accel {
            WALK_VERTICAL_SPEED_SIGMA_ACCEL_M_S
        } else {
            WALK_VERTICAL_SPEED_SIGMA_GAIT_M_S
        },
        first_vertical_speed_sigma_m_s: WALK_VERTICAL_SPEED_SIGMA_GAIT_M_S,
        offset_prior_m: (s.offset_forward_m, OFFSET_SIGMA_M),
        bias_sigma_m_s2: ACCEL_BIAS_SIGMA_M_S2,
    }
}

/// A tracker.
pub fn tracker(s: &Settings) -> Tracker<AnyModel> {
    let m = match s.model {
        ModelKind::GammaFree => AnyModel::GammaFree(GammaFree::new(s.offset_forward_m, s.process_noise)),
        ModelKind::KnownAngle => {
            AnyModel::KnownAngle(KnownAngle::new(s.offset_forward_m, 0.0, s.process_noise, s.pitch_sigma_rad))
        }
        ModelKind::RangeOnly => AnyModel::RangeOnly(RangeOnly::new(
            s.offset_forward_m,
            s.process_noise,
            RANGE_ONLY_RATE_NOISE,
            RANGE_ONLY_FIRST_SPEED_RAD_S,
            s.turn_jerk,
        )),
        ModelKind::PitchAccel | ModelKind::PitchGait => {
            let walk = moving_config(s);
            let still = MovingConfig {
                accel_density_m2_s3: if s.model == ModelKind::PitchAccel {
                    STILL_ACCEL_DENSITY
                } else {
                    STILL_DENSITY
                },
                vertical_speed_sigma_m_s: STILL_SPEED_SIGMA_M_S,
                accel_change_gain: 0.0,
                first_vertical_speed_sigma_m_s: STILL_SPEED_SIGMA_M_S,
                forward_speed_prior_m_s: (0.0, STILL_SPEED_SIGMA_M_S),
                ..walk
            };
            AnyModel::GaitBank(GaitBank::new(still, walk))
        }
    };
    Tracker::new(
        m,
        TrackerConfig {
            noise: s.noise,
            gate_probability: s.gate_probability,
            confirm_gate_probability: s.gate_probability.max(CONFIRM_GATE),
            rule: s.rule,
            max_gap_samples: 2,
            cusum: Cusum::DEFAULT,
            max_feature_range_m: if s.model == ModelKind::RangeOnly {
                RANGE_ONLY_MAX_M
            } else {
                f64::INFINITY
            },
            return_window_s: RETURN_WINDOW_S,
            learn_lag: true,
        },
    )
}

/// What is wrong with a noise specification.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum NoiseSpecError {
    /// Neither `camera` nor `const:...` nor `max:...`.
    UnknownKind,
    /// A field after the kind is not a number, or there are too many or too few.
    NotNumbers,
    /// `SIGMA_M` is not positive or `REL` is negative (or a camera's sensor is not positive).
    OutOfRange,
}

impl core::fmt::Display for NoiseSpecError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.write_str(match self {
            NoiseSpecError::UnknownKind => {
                "use camera[:BASELINE_M,VERGENCE_RAD,FOCAL_M,PIXEL_PITCH_M], const:SIGMA_M[,REL] or max:SIGMA_M,REL"
            }
            NoiseSpecError::NotNumbers => {
                "const: takes SIGMA_M[,REL], max: SIGMA_M,REL, camera: four sensor numbers"
            }
            NoiseSpecError::OutOfRange => "SIGMA_M must be positive and REL non-negative",
        })
    }
}

/// Up to `N` comma-separated finite numbers; returns them and how many there were (at least
/// `min`).
fn numbers<const N: usize>(list: &str, min: usize) -> Result<([f64; N], usize), NoiseSpecError> {
    let mut v = [0.0f64; N];
    let mut n = 0;
    for field in list.split(',') {
        if n == N {
            return Err(NoiseSpecError::NotNumbers);
        }
        v[n] = field.trim().parse().map_err(|_| NoiseSpecError::NotNumbers)?;
        if !v[n].is_finite() {
            return Err(NoiseSpecError::OutOfRange);
        }
        n += 1;
    }
    if n < min {
        return Err(NoiseSpecError::NotNumbers);
    }
    Ok((v, n))
}

/// Parse a noise specification: `camera` (Eq 12 for `camera`), `camera:B_M,VERGENCE_RAD,F_M,
/// PITCH_M` (Eq 12 for that sensor), `const:SIGMA_M[,REL]` (`sigma = SIGMA_M + REL * range`, for
/// 1-D lidars and scanners) or `max:SIGMA_M,REL` (`sigma = max(SIGMA_M, REL * range)`: a
/// lidar's datasheet accuracy, see [`ObservationNoise::Datasheet`]).
pub fn parse_noise(spec: &str, camera: Sensor) -> Result<ObservationNoise, NoiseSpecError> {
    let spec = spec.trim();
    if spec == "camera" {
        return Ok(ObservationNoise::eq12(camera));
    }
    let (kind, list) = spec.split_once(':').ok_or(NoiseSpecError::UnknownKind)?;
    if kind == "camera" {
        let ([b, v, f, p], _) = numbers::<4>(list, 4)?;
        let sensor = Sensor { baseline_m: b, vergence_rad: v, focal_m: f, pixel_pitch_m: p, ..camera };
        if !(b > 0.0 && v >= 0.0 && f > 0.0 && p > 0.0) {
            return Err(NoiseSpecError::OutOfRange);
        }
        return Ok(ObservationNoise::eq12(sensor));
    }
    let min = match kind {
        "const" => 1,
        "max" => 2,
        _ => return Err(NoiseSpecError::UnknownKind),
    };
    let ([sigma_m, relative], _) = numbers::<2>(list, min)?;
    if !(sigma_m > 0.0 && relative >= 0.0) {
        return Err(NoiseSpecError::OutOfRange);
    }
    Ok(if kind == "max" {
        ObservationNoise::Datasheet { sigma_m, relative }
    } else {
        ObservationNoise::Constant { sigma_m, relative }
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn noise_specifications() {
        let p = Sensor::PROTOTYPE;
        assert_eq!(parse_noise("camera", p), Ok(ObservationNoise::eq12(p)));
        assert_eq!(
            parse_noise("const:0.01,0.005", p),
            Ok(ObservationNoise::Constant { sigma_m: 0.01, relative: 0.005 })
        );
        assert_eq!(
            parse_noise(" const:0.02 ", p),
            Ok(ObservationNoise::Constant { sigma_m: 0.02, relative: 0.0 })
        );
        assert_eq!(parse_noise("lidar", p), Err(NoiseSpecError::UnknownKind));
        assert_eq!(parse_noise("const:", p), Err(NoiseSpecError::NotNumbers));
        assert_eq!(parse_noise("const:a", p), Err(NoiseSpecError::NotNumbers));
        assert_eq!(parse_noise("const:1,2,3", p), Err(NoiseSpecError::NotNumbers));
        assert_eq!(parse_noise("const:0,0.1", p), Err(NoiseSpecError::OutOfRange));
        assert_eq!(parse_noise("const:0.01,-1", p), Err(NoiseSpecError::OutOfRange));
        assert_eq!(parse_noise("const:NaN", p), Err(NoiseSpecError::OutOfRange));
        assert_eq!(
            parse_noise("max:0.06,0.02", p),
            Ok(ObservationNoise::Datasheet { sigma_m: 0.06, relative: 0.02 })
        );
        assert_eq!(parse_noise("max:0.06", p), Err(NoiseSpecError::NotNumbers));
        let q = Sensor { baseline_m: 0.1, ..p };
        assert_eq!(
            parse_noise("camera:0.1,0.19373154697137057,0.006,4.65e-6", p),
            Ok(ObservationNoise::eq12(q))
        );
        assert_eq!(parse_noise("camera:0.1,0.2,0.006", p), Err(NoiseSpecError::NotNumbers));
        assert_eq!(parse_noise("camera:-0.1,0.2,0.006,4.65e-6", p), Err(NoiseSpecError::OutOfRange));
    }

    #[test]
    fn range_only_edges_are_reported_within_the_design_range_only() {
        let n = ObservationNoise::Constant { sigma_m: 0.01, relative: 0.0 };
        let mut s = Settings {
            model: ModelKind::RangeOnly,
            rule: DecisionRule::Confirm,
            gate_probability: 0.999,
            process_noise: 0.005,
            turn_jerk: RANGE_ONLY_TURN_JERK,
            offset_forward_m: 0.1,
            noise: n,
            pitch_sigma_rad: 0.0,
        };
        let t = tracker(&s);
        assert_eq!(t.config().max_feature_range_m, RANGE_ONLY_MAX_M);
        s.model = ModelKind::KnownAngle;
        s.gate_probability = 0.985;
        let t = tracker(&s);
        assert_eq!(t.config().max_feature_range_m, f64::INFINITY);
        assert_eq!(t.config().confirm_gate_probability, CONFIRM_GATE);
    }
}
