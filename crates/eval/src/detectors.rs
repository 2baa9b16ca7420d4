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
            let strip = model != ModelChoice::KnownAngle;
            samples
                .iter()
                .filter_map(|s| {
                    let s = if strip { RangeSample { pitch_rad: None, ..*s } } else { *s };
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

use crate::suite::{HandClass, NamedDetector};

/// The detectors `vcane eval` compares, baselines first.
pub fn standard_detectors() -> Vec<NamedDetector> {
    vec![
        NamedDetector::new("second-difference", |_| DetectorSpec::SecondDifference { k: 4.0 }),
        NamedDetector::new("paper", |_| DetectorSpec::Tracker {
            model: ModelChoice::GammaFree,
            rule: DecisionRuleChoice::FirstFailure,
            gate: 0.99,
            process_noise: 0.0,
            turn_jerk: 0.0,
            offset_forward_m: 0.0,
        }),
        NamedDetector::new("paper+process-noise", |_| DetectorSpec::Tracker {
            model: ModelChoice::GammaFree,
            rule: DecisionRuleChoice::FirstFailure,
            gate: 0.99,
            process_noise: 0.3,
            turn_jerk: 0.0,
            offset_forward_m: 0.0,
        }),
        NamedDetector::new("gamma-free+confirm", |h| DetectorSpec::Tracker {
            model: ModelChoice::GammaFree,
            rule: DecisionRuleChoice::Confirm,
            gate: 0.999,
            process_noise: 0.3,
            turn_jerk: 0.0,
            offset_forward_m: h.nominal_offset_m(),
        }),
        NamedDetector::new("range-only", |h| DetectorSpec::Tracker {
            model: ModelChoice::RangeOnly,
            rule: DecisionRuleChoice::Confirm,
            gate: 0.999,
            process_noise: match h {
                HandClass::Real => 0.3f64.to_radians(),
                HandClass::Paper => 0.02f64.to_radians(),
            },
            turn_jerk: match h {
                HandClass::Real => tuned::RANGE_ONLY_TURN_JERK,
                HandClass::Paper => tuned::RANGE_ONLY_TURN_JERK_STEADY,
            },
            offset_forward_m: h.nominal_offset_m(),
        }),
        NamedDetector::new("known-angle, paper rule", |h| DetectorSpec::Tracker {
            model: ModelChoice::KnownAngle,
            rule: DecisionRuleChoice::FirstFailure,
            gate: 0.99,
            process_noise: 0.0,
            turn_jerk: 0.0,
            offset_forward_m: h.nominal_offset_m(),
        }),
        NamedDetector::new("known-angle+confirm", |h| DetectorSpec::Tracker {
            model: ModelChoice::KnownAngle,
            rule: DecisionRuleChoice::Confirm,
            gate: 0.985,
            process_noise: 0.002,
            turn_jerk: 0.0,
            offset_forward_m: h.nominal_offset_m(),
        }),
    ]
}
