//! The detectors compared on the evaluation suite: the paper's filter and its extensions (all
//! built from `vcane_core::track`), and a plain second-difference baseline.

use serde::Serialize;
use vcane_core::RangeSample;
use vcane_core::track::tuned::{self, ModelKind};
use vcane_core::track::{DecisionRule, Feature, FeatureKind, ObservationNoise};

/// Which plane model a tracker runs.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum ModelChoice {
    /// Range only (Eq 9-10).
    GammaFree,
    /// Pitch known for every sample.
    KnownAngle,
    /// Range only, with angle, rate and tremor modelled.
    RangeOnly,
    /// Pitch and acceleration over a moving pivot.
    PitchAccel,
    /// Pitch only over a moving pivot (gait dynamics, offset learned online).
    PitchGait,
}

/// A detector configuration.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub enum DetectorSpec {
    /// Feature where `|D[n] - 2 D[n-1] + D[n-2]|` exceeds `k` times its noise.
    SecondDifference {
        /// Threshold in standard deviations.
        k: f64,
    },
    /// A tracker.
    Tracker {
        /// Plane model.
        model: ModelChoice,
        /// Decision rule.
        rule: DecisionRuleChoice,
        /// Gate probability.
        gate: f64,
        /// Process noise (relative step noise for gamma-free, plane random walk for known-angle,
        /// tremor for range-only).
        process_noise: f64,
        /// Range-only: how freely the hand's speed changes.
        turn_jerk: f64,
        /// Pivot offset assumed, metres (forward).
        offset_forward_m: f64,
    },
}

/// Serializable mirror of [`DecisionRule`].
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum DecisionRuleChoice {
    /// The paper's.
    FirstFailure,
    /// With confirmation.
    Confirm,
}

impl DecisionRuleChoice {
    /// The core rule.
    pub fn rule(self) -> DecisionRule {
        match self {
            DecisionRuleChoice::FirstFailure => DecisionRule::FirstFailure,
            DecisionRuleChoice::Confirm => DecisionRule::Confirm,
        }
    }
}

impl From<ModelChoice> for ModelKind {
    fn from(m: ModelChoice) -> Self {
        match m {
            ModelChoice::GammaFree => ModelKind::GammaFree,
            ModelChoice::KnownAngle => ModelKind::KnownAngle,
            ModelChoice::RangeOnly => ModelKind::RangeOnly,
            ModelChoice::PitchAccel => ModelKind::PitchAccel,
            ModelChoice::PitchGait => ModelKind::PitchGait,
        }
    }
}

/// Run a detector over samples.
pub fn run_detector(spec: &DetectorSpec, samples: &[RangeSample], noise: ObservationNoise) -> Vec<Feature> {
    match *spec {
        DetectorSpec::SecondDifference { k } => second_difference(samples, noise, k),
        DetectorSpec::Tracker { model, rule, gate, process_noise, turn_jerk, offset_forward_m } => {
            let mut t = tuned::tracker(&tuned::Settings {
                model: model.into(),
                rule: rule.rule(),
                gate_probability: gate,
                process_noise,
                turn_jerk,
                offset_forward_m,
                noise,
                pitch_sigma_rad: tuned::PITCH_SIGMA_RAD,
            });
            let kind = ModelKind::from(model);
            let (pitch, accel) = (kind.needs_pitch(), kind == ModelKind::PitchAccel);
            samples
                .iter()
                .filter_map(|s| {
                    let s = RangeSample {
                        pitch_rad: s.pitch_rad.filter(|_| pitch),
                        accel_m_s2: s.accel_m_s2.filter(|_| accel),
                        ..*s
                    };
                    t.push(&s).feature
                })
                .collect()
        }
    }
}

/// The baseline: a second-difference threshold with a refractory period of two samples.
pub fn second_difference(samples: &[RangeSample], noise: ObservationNoise, k: f64) -> Vec<Feature> {
    let mut out = Vec::new();
    let mut last_fire: Option<usize> = None;
    for i in 2..samples.len() {
        let (Some(a), Some(b), Some(c)) =
            (samples[i - 2].range_m, samples[i - 1].range_m, samples[i].range_m)
        else {
            continue;
        };
        let dd = c - 2.0 * b + a;
        // Variance of the second difference of independent readings: 1 + 4 + 1.
        let sigma = (noise.variance_m2(a) + 4.0 * noise.variance_m2(b) + noise.variance_m2(c)).sqrt();
        if dd.abs() > k * sigma && last_fire.is_none_or(|l| i > l + 2) {
            last_fire = Some(i);
            let kind = if (c - b).abs() > 2.0 * (b - a).abs() + 3.0 * sigma {
                if c > b { FeatureKind::JumpFarther } else { FeatureKind::JumpNearer }
            } else {
                FeatureKind::Crease
            };
            out.push(Feature {
                index: i as u64,
                decided_index: i as u64,
                t_s: samples[i].t_s,
                decided_t_s: samples[i].t_s,
                kind,
                range_before_m: 2.0 * b - a,
                range_after_m: c,
                pitch_rad: samples[i].pitch_rad,
            });
        }
    }
    out
}

use crate::suite::NamedDetector;

/// The sensor's offset ahead of the wrist a detector assumes (the middle of a hand-held
/// device's 8-18 cm; the moving-pivot models only start from it and learn the real one).
pub const NOMINAL_OFFSET_M: f64 = 0.13;

/// A tracker spec with the shared defaults.
fn tracker(model: ModelChoice, rule: DecisionRuleChoice, gate: f64, process_noise: f64) -> DetectorSpec {
    let offset_forward_m = if model == ModelChoice::GammaFree && rule == DecisionRuleChoice::FirstFailure {
        0.0 // the paper's filter as published: a pivot about the sensor
    } else {
        NOMINAL_OFFSET_M
    };
    DetectorSpec::Tracker {
        model,
        rule,
        gate,
        process_noise,
        turn_jerk: tuned::RANGE_ONLY_TURN_JERK,
        offset_forward_m,
    }
}

/// The detectors `vcane eval` compares, baselines first; one setting each for every hand.
pub fn standard_detectors() -> Vec<NamedDetector> {
    use DecisionRuleChoice::{Confirm, FirstFailure};
    vec![
        NamedDetector::new("second-difference", DetectorSpec::SecondDifference { k: 4.0 }),
        NamedDetector::new("paper", tracker(ModelChoice::GammaFree, FirstFailure, 0.99, 0.0)),
        NamedDetector::new(
            "range-only",
            tracker(ModelChoice::RangeOnly, Confirm, 0.999, 0.3f64.to_radians()),
        ),
        NamedDetector::new(
            "known-angle+confirm",
            tracker(ModelChoice::KnownAngle, Confirm, 0.985, tuned::PLANE_NOISE),
        ),
        NamedDetector::new("pitch-gait", tracker(ModelChoice::PitchGait, Confirm, 0.985, tuned::PLANE_NOISE)),
        NamedDetector::new(
            "pitch-accel",
            tracker(ModelChoice::PitchAccel, Confirm, 0.985, tuned::PLANE_NOISE),
        ),
    ]
}
