//! The processing configuration: tracker and cues. One TOML file holds it (every default is
//! printed by `vcane config --print-defaults`); the session header records it as JSON so that a
//! replay runs exactly the same processing.
//!
//! ```toml
//! [tracker]
//! model = "auto"            # auto (pitch-accel with pitch and acceleration, known-angle
//!                           # with pitch, else range-only) | pitch-accel | pitch-gait |
//!                           # known-angle | range-only | gamma-free
//! rule = "confirm"          # confirm | paper
//! # gate = 0.985            # gate probability; default per model: 0.985 known-angle,
//!                           # 0.999 range-only and gamma-free, 0.99 with the paper's rule
//! noise = "auto"            # auto (the source's: Eq 12 of a camera's calibrated sensor, a
//!                           # Benewake lidar's datasheet accuracy) | camera (Eq 12 of the
//!                           # prototype) | const:SIGMA_M[,REL] | max:SIGMA_M,REL
//! offset_forward_m = 0.13   # sensor ahead of the wrist axis
//! tremor_deg = 0.3          # range-only: hand tremor allowed
//! turn_jerk = 0.1           # range-only: how freely the hand's speed changes (1 = a smooth,
//!                           # steady pivot slowing into its turnarounds)
//!
//! [cue.range]               # the continuous range cue
//! near_m = 0.3
//! far_m = 4.0
//! gamma = 1.5
//! intensity = [0.8, 0.15]   # at near_m, at far_m
//! pulse_hz = [12.0, 2.0]
//! tone_hz = [1200.0, 200.0]
//!
//! [cue.patterns]            # each: a list of [duration_s, intensity 0..1, tone_hz]
//! jump_nearer = [[0.30, 1.0, 220.0]]
//! ...
//!
//! [cue.hazards]             # one per hazard class, the same lists; the tones are its earcon
//! step_up = [[0.08, 1.0, 440.0], [0.06, 0.0, 0.0], [0.22, 1.0, 660.0]]
//! ...                       # classes left out keep their defaults
//! ```

use std::collections::BTreeMap;

use serde::{Deserialize, Serialize};
use vcane_core::Sensor;
use vcane_core::cue::{HazardPatternError, Pattern, Patterns, RangeCue, Segment};
use vcane_core::discover::HazardClass;
use vcane_core::track::tuned::{self, ModelKind};
use vcane_core::track::{AnyModel, DecisionRule, ObservationNoise, Tracker};

use crate::source::DefaultNoise;
use crate::validate::{InvalidSetting, check, check_all, limits};

/// Tracker settings.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct TrackerSettings {
    /// `auto`, `known-angle`, `range-only` or `gamma-free`.
    pub model: String,
    /// `confirm` or `paper`.
    pub rule: String,
    /// Gate probability; `None` takes the tuned one for the model and rule
    /// ([`tuned::default_gate`]).
    pub gate: Option<f64>,
    /// `auto` (the source's own model, [`crate::source::Source::default_noise`]: Eq 12 for a
    /// camera source's calibrated sensor, the datasheet accuracy of a Benewake lidar; the
    /// prototype camera's Eq 12 for a source without one), `camera` (Eq 12 of the prototype),
    /// `camera:B_M,VERGENCE_RAD,F_M,PITCH_M`, `const:SIGMA_M[,REL]` or `max:SIGMA_M,REL`. A run
    /// records the model it settled on ([`Config::settle_noise`]).
    pub noise: String,
    /// Sensor ahead of the wrist axis, metres.
    pub offset_forward_m: f64,
    /// Tremor the range-only model allows, degrees.
    pub tremor_deg: f64,
    /// How freely the range-only model lets the hand's speed change.
    pub turn_jerk: f64,
}

impl Default for TrackerSettings {
    fn default() -> Self {
        TrackerSettings {
            model: "auto".into(),
            rule: "confirm".into(),
            gate: None,
            noise: "auto".into(),
            offset_forward_m: 0.13,
            tremor_deg: 0.3,
            turn_jerk: tuned::RANGE_ONLY_TURN_JERK,
        }
    }
}

/// The continuous range cue.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct RangeCueSettings {
    /// Nearest range of the mapping, metres.
    pub near_m: f64,
    /// Farthest, metres.
    pub far_m: f64,
    /// Curve shape.
    pub gamma: f64,
    /// Intensity at near and far.
    pub intensity: [f64; 2],
    /// Pulse rate at near and far, hertz.
    pub pulse_hz: [f64; 2],
    /// Tone at near and far, hertz.
    pub tone_hz: [f64; 2],
}

impl Default for RangeCueSettings {
    fn default() -> Self {
        let d = RangeCue::default();
        RangeCueSettings {
            near_m: d.near_m,
            far_m: d.far_m,
            gamma: d.gamma,
            intensity: [d.intensity.0, d.intensity.1],
            pulse_hz: [d.pulse_hz.0, d.pulse_hz.1],
            tone_hz: [d.tone_hz.0, d.tone_hz.1],
        }
    }
}

/// Patterns as `[duration_s, intensity, tone_hz]` lists.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct PatternSettings {
    /// Step up, obstacle.
    pub jump_nearer: Vec<[f64; 3]>,
    /// Drop-off.
    pub jump_farther: Vec<[f64; 3]>,
    /// Crease.
    pub crease: Vec<[f64; 3]>,
    /// No return.
    pub no_return: Vec<[f64; 3]>,
    /// Sensor fault.
    pub fault: Vec<[f64; 3]>,
}

fn to_list(p: &Pattern) -> Vec<[f64; 3]> {
    p.segments().iter().map(|s| [s.duration_s, s.intensity, s.tone_hz]).collect()
}

impl Default for PatternSettings {
    fn default() -> Self {
        let d = Patterns::defaults();
        PatternSettings {
            jump_nearer: to_list(&d.jump_nearer),
            jump_farther: to_list(&d.jump_farther),
            crease: to_list(&d.crease),
            no_return: to_list(&d.no_return),
            fault: to_list(&d.fault),
        }
    }
}

/// Cue settings.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct CueSettings {
    /// The range cue.
    pub range: RangeCueSettings,
    /// The patterns.
    pub patterns: PatternSettings,
    /// The hazard patterns by class name (`step_up`, ...); classes left out keep the default.
    pub hazards: BTreeMap<String, Vec<[f64; 3]>>,
}

impl Default for CueSettings {
    fn default() -> Self {
        let d = Patterns::defaults();
        let hazards =
            HazardClass::ALL.iter().map(|&c| (c.name().to_string(), to_list(d.hazards.get(c)))).collect();
        CueSettings { range: RangeCueSettings::default(), patterns: PatternSettings::default(), hazards }
    }
}

/// A hazard pattern error, naming the configuration keys.
/// Why a configuration is refused: each names the file or the key it is about.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum ConfigError {
    /// Not valid TOML, or a key or type the configuration does not have.
    #[error("{name}{}: {message}", line.map(|l| format!(":{l}")).unwrap_or_default())]
    Toml {
        /// The file.
        name: String,
        /// The line, where known.
        line: Option<usize>,
        /// What is wrong.
        message: String,
    },
    /// A valid file with a value that is not (`name: key ...`).
    #[error("{name}: {source}")]
    In {
        /// The file.
        name: String,
        /// The value's error.
        source: Box<ConfigError>,
    },
    /// A number that is not finite or out of its range.
    #[error(transparent)]
    Setting(#[from] InvalidSetting),
    /// A name that is not one of the allowed ones.
    #[error("{key} {value:?}: use {allowed}")]
    Choice {
        /// The key.
        key: &'static str,
        /// The value given.
        value: String,
        /// The names allowed.
        allowed: &'static str,
    },
    /// Any other value refused (a pattern, a noise model, a pair of ranges).
    #[error("{key}: {message}")]
    Value {
        /// The key (or keys).
        key: String,
        /// What is wrong.
        message: String,
    },
}

fn value(key: impl Into<String>, message: impl ToString) -> ConfigError {
    ConfigError::Value { key: key.into(), message: message.to_string() }
}

fn hazard_error(e: HazardPatternError) -> ConfigError {
    let key = format!("cue.hazards.{}", e.class().name());
    match e {
        HazardPatternError::SameRhythm { other, .. } => {
            value(format!("{key} and cue.hazards.{}", other.name()), e)
        }
        HazardPatternError::SameRhythmAsFeature { feature, .. } => {
            value(format!("{key} and cue.patterns.{feature}"), e)
        }
        _ => value(key, e),
    }
}

/// Everything the processing stage needs.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, Default)]
#[serde(deny_unknown_fields, default)]
pub struct Config {
    /// Tracker.
    pub tracker: TrackerSettings,
    /// Cues.
    pub cue: CueSettings,
}

impl Config {
    /// Parse a TOML configuration (errors name the line).
    pub fn from_toml(text: &str, name: &str) -> Result<Config, ConfigError> {
        let c: Config = toml::from_str(text).map_err(|e| ConfigError::Toml {
            name: name.into(),
            line: e.span().map(|s| text[..s.start.min(text.len())].lines().count().max(1)),
            message: e.message().trim().into(),
        })?;
        c.check().map_err(|e| ConfigError::In { name: name.into(), source: Box::new(e) })?;
        Ok(c)
    }

    /// Every default, as TOML.
    pub fn defaults_toml() -> String {
        let header = "# vcane configuration: every default (vcane config --print-defaults).\n\
                      # Patterns are lists of [duration_s, intensity 0..1, tone_hz] segments;\n\
                      # an intensity of 0 is a pause.\n\n";
        format!("{header}{}", toml::to_string(&Config::default()).unwrap_or_default())
    }

    /// Check values: every number finite and in its range ([`crate::validate::limits`], the
    /// same limits as the command line's), names and patterns known.
    pub fn check(&self) -> Result<(), ConfigError> {
        self.check_numbers()?;
        self.patterns()?;
        self.observation_noise()?;
        let t = &self.tracker;
        if !["auto", "pitch-accel", "pitch-gait", "known-angle", "range-only", "gamma-free"]
            .contains(&t.model.as_str())
        {
            return Err(ConfigError::Choice {
                key: "tracker.model",
                value: t.model.clone(),
                allowed: "auto, pitch-accel, pitch-gait, known-angle, range-only or gamma-free",
            });
        }
        if !["confirm", "paper"].contains(&t.rule.as_str()) {
            return Err(ConfigError::Choice {
                key: "tracker.rule",
                value: t.rule.clone(),
                allowed: "confirm or paper",
            });
        }
        let r = &self.cue.range;
        if r.far_m <= r.near_m {
            return Err(value("cue.range", format!("far_m {} must be beyond near_m {}", r.far_m, r.near_m)));
        }
        Ok(())
    }

    /// Every number of the tracker and the range cue against its limits.
    fn check_numbers(&self) -> Result<(), InvalidSetting> {
        let t = &self.tracker;
        if let Some(g) = t.gate {
            check("tracker.gate", g, limits::GATE)?;
        }
        check("tracker.offset_forward_m", t.offset_forward_m, limits::OFFSET_M)?;
        check("tracker.tremor_deg", t.tremor_deg, limits::TREMOR_DEG)?;
        check("tracker.turn_jerk", t.turn_jerk, limits::TURN_JERK)?;
        let r = &self.cue.range;
        check("cue.range.near_m", r.near_m, limits::CUE_RANGE_M)?;
        check("cue.range.far_m", r.far_m, limits::CUE_RANGE_M)?;
        check("cue.range.gamma", r.gamma, limits::CUE_GAMMA)?;
        check_all("cue.range.intensity", &r.intensity, limits::INTENSITY)?;
        check_all("cue.range.pulse_hz", &r.pulse_hz, limits::PULSE_HZ)?;
        check_all("cue.range.tone_hz", &r.tone_hz, limits::TONE_HZ)
    }

    /// The patterns.
    pub fn patterns(&self) -> Result<Patterns, ConfigError> {
        let mk = |name: &str, v: &[[f64; 3]]| {
            let segs: Vec<Segment> =
                v.iter().map(|s| Segment { duration_s: s[0], intensity: s[1], tone_hz: s[2] }).collect();
            Pattern::new(&segs).map_err(|e| value(format!("cue.patterns.{name}"), e))
        };
        let p = &self.cue.patterns;
        let mut out = Patterns {
            jump_nearer: mk("jump_nearer", &p.jump_nearer)?,
            jump_farther: mk("jump_farther", &p.jump_farther)?,
            crease: mk("crease", &p.crease)?,
            no_return: mk("no_return", &p.no_return)?,
            fault: mk("fault", &p.fault)?,
            hazards: Patterns::defaults().hazards,
        };
        for (name, v) in &self.cue.hazards {
            let Some(class) = HazardClass::from_name(name) else {
                let known: Vec<&str> = HazardClass::ALL.iter().map(|c| c.name()).collect();
                return Err(value(
                    format!("cue.hazards.{name}"),
                    format!("unknown hazard class; use {}", known.join(", ")),
                ));
            };
            let segs: Vec<Segment> =
                v.iter().map(|s| Segment { duration_s: s[0], intensity: s[1], tone_hz: s[2] }).collect();
            out.hazards.set(class, Pattern::new(&segs).map_err(|e| value(format!("cue.hazards.{name}"), e))?);
        }
        out.check().map_err(hazard_error)?;
        Ok(out)
    }

    /// The range cue.
    pub fn range_cue(&self) -> RangeCue {
        let r = &self.cue.range;
        RangeCue {
            near_m: r.near_m,
            far_m: r.far_m,
            gamma: r.gamma,
            intensity: (r.intensity[0], r.intensity[1]),
            pulse_hz: (r.pulse_hz[0], r.pulse_hz[1]),
            tone_hz: (r.tone_hz[0], r.tone_hz[1]),
        }
    }

    /// Settle `tracker.noise` for a run from `source`: a specification `given` on the command
    /// line wins, then one the configuration gives; `auto` becomes the source's default (the
    /// prototype camera's Eq 12 when the source has none). Returns the account of the choice
    /// (which model and why) for the session header and the summary.
    pub fn settle_noise(
        &mut self,
        given: Option<&str>,
        source: Option<DefaultNoise>,
    ) -> Result<String, ConfigError> {
        let t = &mut self.tracker;
        let account = match (given, t.noise.trim()) {
            (Some(g), _) => {
                t.noise = g.trim().to_string();
                format!("{}: given by --noise", t.noise)
            }
            (None, "auto") => match source {
                Some(d) => {
                    t.noise = d.spec;
                    format!("{}: the source's default, {}", t.noise, d.why)
                }
                None => {
                    t.noise = "camera".into();
                    "camera: Eq 12 of the prototype camera (the source has no noise model of its own)".into()
                }
            },
            (None, n) => format!("{n}: given by the configuration (tracker.noise)"),
        };
        self.observation_noise()?;
        Ok(account)
    }

    /// The observation noise (`auto` not settled by [`Config::settle_noise`], offline: the
    /// prototype camera's Eq 12).
    pub fn observation_noise(&self) -> Result<ObservationNoise, ConfigError> {
        let n = &self.tracker.noise;
        let spec = if n.trim() == "auto" { "camera" } else { n.as_str() };
        tuned::parse_noise(spec, Sensor::PROTOTYPE).map_err(|e| value(format!("tracker.noise {n:?}"), e))
    }

    /// The hazard finder for this device (its sensor's offset ahead of the wrist, its noise).
    pub fn hazard_finder(&self) -> Result<vcane_core::discover::HazardFinder, ConfigError> {
        let cfg = vcane_core::discover::DiscoverConfig {
            offset_forward_m: self.tracker.offset_forward_m,
            ..vcane_core::discover::DiscoverConfig::DEFAULT
        };
        Ok(vcane_core::discover::HazardFinder::new(cfg, self.observation_noise()?))
    }

    /// The tracker's model and its process noise for a source that does (`has_pitch`) or does
    /// not give pitch, and with pitch, the acceleration (`has_accel`): `auto` is then the
    /// tracker that follows a walking hand with its acceleration, else the known-angle one.
    pub fn model(&self, has_pitch: bool, has_accel: bool) -> (ModelKind, f64) {
        let t = &self.tracker;
        match (t.model.as_str(), has_pitch) {
            ("auto", true) if has_accel => (ModelKind::PitchAccel, tuned::PLANE_NOISE),
            ("known-angle", _) | ("auto", true) => (ModelKind::KnownAngle, tuned::PLANE_NOISE),
            ("pitch-gait", _) => (ModelKind::PitchGait, tuned::PLANE_NOISE),
            ("pitch-accel", _) => (ModelKind::PitchAccel, tuned::PLANE_NOISE),
            ("gamma-free", _) => (ModelKind::GammaFree, 0.3),
            _ => (ModelKind::RangeOnly, t.tremor_deg.to_radians()),
        }
    }

    /// The tracker (see [`Config::model`]).
    pub fn tracker(&self, has_pitch: bool, has_accel: bool) -> Result<Tracker<AnyModel>, ConfigError> {
        let t = &self.tracker;
        let noise = self.observation_noise()?;
        let (model, process_noise) = self.model(has_pitch, has_accel);
        let rule = if t.rule == "paper" { DecisionRule::FirstFailure } else { DecisionRule::Confirm };
        Ok(tuned::tracker(&tuned::Settings {
            model,
            rule,
            gate_probability: t.gate.unwrap_or(tuned::default_gate(model, rule)),
            process_noise,
            turn_jerk: t.turn_jerk,
            offset_forward_m: t.offset_forward_m,
            noise,
            pitch_sigma_rad: tuned::PITCH_SIGMA_RAD,
        }))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn defaults_round_trip_through_toml_and_errors_name_the_line() {
        let text = Config::defaults_toml();
        assert!(text.contains("[cue.patterns]") && text.contains("jump_farther"));
        assert_eq!(Config::from_toml(&text, "c.toml").unwrap(), Config::default());
        let e = Config::from_toml("[tracker]\ngate = \"high\"\n", "c.toml").unwrap_err().to_string();
        assert!(e.starts_with("c.toml:") && e.contains("gate") || e.contains("invalid type"), "{e}");
        let e = Config::from_toml("[cue.patterns]\ncrease = []\n", "c.toml").unwrap_err().to_string();
        assert!(e.contains("cue.patterns.crease"), "{e}");
        let e = Config::from_toml("[tracker]\nmodel = \"magic\"\n", "c.toml").unwrap_err().to_string();
        assert!(e.contains("tracker.model"), "{e}");
        let e = Config::from_toml("[tracker]\noffset_forward_m = nan\n", "c.toml").unwrap_err().to_string();
        assert!(e.contains("tracker.offset_forward_m") && e.contains("[-1, 1] m"), "{e}");
        let e = Config::from_toml("[cue.range]\ntone_hz = [1e9, -200]\n", "c.toml").unwrap_err().to_string();
        assert!(e.contains("cue.range.tone_hz[0]") && e.contains("[0, 20000] Hz"), "{e}");
    }

    #[test]
    fn the_noise_model_follows_the_source_unless_given() {
        let luna = DefaultNoise::lidar(vcane_core::wire::LidarModel::TfLuna);
        let mut c = Config::default();
        let why = c.settle_noise(None, Some(luna.clone())).unwrap();
        assert_eq!(c.tracker.noise, "max:0.06,0.02");
        assert!(why.contains("default") && why.contains("tfluna"), "{why}");
        assert_eq!(
            c.observation_noise().unwrap(),
            ObservationNoise::Datasheet { sigma_m: 0.06, relative: 0.02 }
        );
        let mut c = Config::default();
        assert!(c.settle_noise(Some("const:0.01,0.005"), Some(luna.clone())).unwrap().contains("--noise"));
        assert_eq!(c.tracker.noise, "const:0.01,0.005");
        let mut c = Config::default();
        c.tracker.noise = "camera".into();
        assert!(c.settle_noise(None, Some(luna)).unwrap().contains("configuration"));
        assert_eq!(c.tracker.noise, "camera");
        let mut c = Config::default();
        assert!(c.settle_noise(None, None).unwrap().starts_with("camera: Eq 12 of the prototype"));
        assert!(Config::default().settle_noise(Some("max:0.06"), None).is_err());
    }

    #[test]
    fn hazard_patterns_configure_by_class_and_bad_ones_name_the_key() {
        let text = Config::defaults_toml();
        assert!(text.contains("[cue.hazards]") && text.contains("stairs_down"), "{text}");
        // One class changed, the others keep their defaults.
        let c = Config::from_toml(
            "[cue.hazards]\nwall = [[0.4, 1.0, 150.0], [0.1, 0.0, 0.0], [0.4, 1.0, 150.0]]\n",
            "c",
        )
        .unwrap();
        let p = c.patterns().unwrap();
        assert_eq!(p.hazards.get(HazardClass::Wall).segments()[0].tone_hz, 150.0);
        assert_eq!(p.hazards.get(HazardClass::StepUp), Patterns::defaults().hazards.get(HazardClass::StepUp));
        let err = |t: &str| Config::from_toml(t, "c.toml").unwrap_err().to_string();
        let e = err("[cue.hazards]\nstair_up = [[0.1, 1.0, 440.0]]\n");
        assert!(e.contains("cue.hazards.stair_up: unknown hazard class") && e.contains("stairs_up"), "{e}");
        let e = err("[cue.hazards]\nobstacle = [[0.01, 1.0, 440.0], [0.1, 0.0, 0.0], [0.1, 1.0, 440.0]]\n");
        assert!(e.contains("cue.hazards.obstacle: obstacle: segment 1 lasts 0.01 s"), "{e}");
        let e = err("[cue.hazards]\nramp_down = [[0.25, 1.0, 300.0], [0.1, 0.0, 0.0], [0.25, 1.0, 300.0]]\n");
        assert!(e.contains("cue.hazards.ramp_down and cue.hazards.wall") && e.contains("same rhythm"), "{e}");
        let e = err("[cue.hazards]\nwall = [[0.3, 1.0, 300.0]]\n");
        assert!(e.contains("cue.hazards.wall and cue.patterns.jump_nearer"), "{e}");
        let e = err("[cue.hazards]\nwall = [[6.0, 1.0, 300.0]]\n");
        assert!(e.contains("cue.hazards.wall: segment durations must be in (0, 5] s"), "{e}");
        let e = err("[cue.hazards]\nwall = [[-0.2, 1.0, 300.0]]\n");
        assert!(e.contains("cue.hazards.wall"), "{e}");
        let e = err("[cue.hazards]\nwall = [[1.5, 1.0, 300.0], [0.5, 0.0, 0.0], [0.5, 1.0, 300.0]]\n");
        assert!(e.contains("cue.hazards.wall: wall: lasts 2.500 s"), "{e}");
    }
}
