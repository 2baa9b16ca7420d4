//! The evaluation suite: generated sweeps over built-in scenes, trajectories, angular speeds,
//! sensors and hands, each scored against the simulator's truth for every detector.

use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::Serialize;
use vcane_core::Sensor;
use vcane_core::track::ObservationNoise;
use vcane_sim::{
    Hand, Motion, MotionConfig, NoiseConfig, PitchNoise, Profile, RangeNoise, SamplingConfig, Trajectory,
    library, simulate,
};

use crate::detectors::{DetectorSpec, run_detector};
use crate::score::{Class, RunScore, score};

/// The range sensor of a run.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum SensorClass {
    /// The triangulation camera at 15 Hz, a quarter pixel of noise.
    Camera15,
    /// The same at 30 Hz.
    Camera30,
    /// The same at 50 Hz (a fast camera).
    Camera50,
    /// A 1-D lidar at 100 Hz, 1 cm + 0.5 % noise.
    Lidar100,
}

impl SensorClass {
    /// All of them.
    pub const ALL: [SensorClass; 4] =
        [SensorClass::Camera15, SensorClass::Camera30, SensorClass::Camera50, SensorClass::Lidar100];

    /// Sample rate, hertz.
    pub fn rate_hz(self) -> f64 {
        match self {
            SensorClass::Camera15 => 15.0,
            SensorClass::Camera30 => 30.0,
            SensorClass::Camera50 => 50.0,
            SensorClass::Lidar100 => 100.0,
        }
    }

    fn range_noise(self) -> RangeNoise {
        match self {
            SensorClass::Camera15 | SensorClass::Camera30 | SensorClass::Camera50 => {
                RangeNoise::Camera { sensor: Sensor::PROTOTYPE, sigma_px: 0.25, quantise: false }
            }
            SensorClass::Lidar100 => RangeNoise::Lidar { sigma_m: 0.01, relative: 0.005 },
        }
    }

    /// The noise model a detector configured for this sensor uses (Eq 12 for the camera).
    pub fn observation_noise(self) -> ObservationNoise {
        match self {
            SensorClass::Camera15 | SensorClass::Camera30 | SensorClass::Camera50 => {
                ObservationNoise::eq12(Sensor::PROTOTYPE)
            }
            SensorClass::Lidar100 => ObservationNoise::Constant { sigma_m: 0.01, relative: 0.005 },
        }
    }

    /// Name for tables.
    pub fn name(self) -> &'static str {
        match self {
            SensorClass::Camera15 => "camera-15Hz",
            SensorClass::Camera30 => "camera-30Hz",
            SensorClass::Camera50 => "camera-50Hz",
            SensorClass::Lidar100 => "lidar-100Hz",
        }
    }
}

/// How the device is held.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum HandClass {
    /// A real hand: sensor 8-18 cm ahead of the wrist, tremor of 0.2-0.4 deg RMS at 8-12 Hz,
    /// +-20 % speed variation, gyro drift, 0.4 % spurious returns and 1 % dropouts.
    Real,
    /// The paper's lab conditions: steady pivot, sensor within 3 cm of the pivot at 50 cm
    /// height, the same spurious returns and dropouts.
    Paper,
}

impl HandClass {
    /// The pivot offset a detector is configured with for this hand (the real one is not known
    /// exactly: it is drawn from 8-18 cm).
    pub fn nominal_offset_m(self) -> f64 {
        match self {
            HandClass::Real => 0.13,
            HandClass::Paper => 0.015,
        }
    }

    /// Name for tables.
    pub fn name(self) -> &'static str {
        match self {
            HandClass::Real => "real-hand",
            HandClass::Paper => "paper",
        }
    }
}

/// Scenes with hazards (and the ramp, whose gentle creases are neutral).
pub const SCENES: [&str; 9] =
    ["wall", "step-up", "step-down", "curb-up", "curb-down", "stairs-up", "stairs-down", "ramp", "obstacle"];

/// One simulated sweep.
#[derive(Clone, Debug, Serialize)]
pub struct RunSpec {
    /// Scene name.
    pub scene: &'static str,
    /// `up` or `up-down`.
    pub trajectory: &'static str,
    /// Mean angular speed, deg/s.
    pub omega_deg_s: f64,
    /// Sensor.
    pub sensor: SensorClass,
    /// Hand.
    pub hand: HandClass,
    /// Seed.
    pub seed: u64,
}

/// What a run's draw of the hand turned out to be.
#[derive(Clone, Debug, Serialize)]
pub struct Drawn {
    /// True forward offset, metres.
    pub offset_forward_m: f64,
    /// Tremor RMS, degrees.
    pub tremor_deg: f64,
}

impl RunSpec {
    /// Simulate the run.
    pub fn simulate(&self) -> Result<(Profile, Drawn), String> {
        let scene = library::builtin(self.scene).map_err(|e| e.to_string())?;
        let d = scene.device;
        let mut rng = ChaCha8Rng::seed_from_u64(self.seed.wrapping_mul(0x9e37_79b9_7f4a_7c15) ^ 0x5eed);
        let span = (d.pitch_end_deg - d.pitch_start_deg).to_radians();
        let omega = self.omega_deg_s.to_radians();
        let (hand, tremor, variation, pitch) = match self.hand {
            HandClass::Real => (
                Hand {
                    wrist_x_m: 0.0,
                    wrist_height_m: 0.85 + 0.25 * rng.random::<f64>(),
                    offset_forward_m: 0.08 + 0.10 * rng.random::<f64>(),
                    offset_up_m: -0.02 + 0.04 * rng.random::<f64>(),
                    walk_speed_m_s: 0.0,
                },
                (0.2 + 0.2 * rng.random::<f64>()).to_radians(),
                0.2,
                PitchNoise {
                    bias_rad_s: (-0.2 + 0.4 * rng.random::<f64>()).to_radians(),
                    sigma_rad: 0.02f64.to_radians(),
                    ..Default::default()
                },
            ),
            HandClass::Paper => (
                Hand {
                    wrist_x_m: 0.0,
                    wrist_height_m: 0.5,
                    offset_forward_m: 0.03 * rng.random::<f64>(),
                    offset_up_m: 0.0,
                    walk_speed_m_s: 0.0,
                },
                0.0,
                0.0,
                PitchNoise { bias_rad_s: 0.0, sigma_rad: 0.02f64.to_radians(), ..Default::default() },
            ),
        };
        let cfg = MotionConfig {
            hand,
            trajectory: Trajectory::parse(self.trajectory)?,
            pitch_start_rad: d.pitch_start_deg.to_radians(),
            pitch_end_rad: d.pitch_end_deg.to_radians(),
            omega_rad_s: omega,
            speed_variation: variation,
            speed_variation_period_s: span / omega,
            tremor_rms_rad: tremor,
            tremor_band_hz: (8.0, 12.0),
            gait: vcane_sim::Gait::None,
            seed: self.seed,
        };
        let motion = Motion::new(cfg)?;
        let sampling = SamplingConfig { rate_hz: self.sensor.rate_hz(), ..Default::default() };
        let noise = NoiseConfig {
            range: self.sensor.range_noise(),
            outlier_rate: 0.004,
            dropout_rate: 0.01,
            pitch,
            accel: None,
            seed: self.seed ^ 0xa5a5,
        };
        let p = simulate(&scene, &motion, &sampling, &noise)?;
        Ok((p, Drawn { offset_forward_m: hand.offset_forward_m, tremor_deg: tremor.to_degrees() }))
    }
}

/// The generated suite: scenes x trajectories (up, up-down) x angular speeds x sensors, with
/// `seeds` seeds each.
pub fn suite(hand: HandClass, omegas_deg_s: &[f64], sensors: &[SensorClass], seeds: u64) -> Vec<RunSpec> {
    let mut out = Vec::new();
    let mut seed = match hand {
        HandClass::Real => 1000,
        HandClass::Paper => 2000,
    };
    for &scene in &SCENES {
        for trajectory in ["up", "up-down"] {
            for &omega in omegas_deg_s {
                for &sensor in sensors {
                    for _ in 0..seeds {
                        seed += 1;
                        out.push(RunSpec { scene, trajectory, omega_deg_s: omega, sensor, hand, seed });
                    }
                }
            }
        }
    }
    out
}

/// A named detector, with the pivot offset filled in per hand.
#[derive(Clone, Debug)]
pub struct NamedDetector {
    /// Name for tables.
    pub name: &'static str,
    /// The spec for a real hand.
    pub real: DetectorSpec,
    /// The spec for the paper's conditions (the configured offset and hand model differ).
    pub paper: DetectorSpec,
}

impl NamedDetector {
    /// A detector whose spec `spec` gives for each hand.
    pub fn new(name: &'static str, spec: impl Fn(HandClass) -> DetectorSpec) -> Self {
        NamedDetector { name, real: spec(HandClass::Real), paper: spec(HandClass::Paper) }
    }

    /// The spec for a hand.
    pub fn spec(&self, hand: HandClass) -> &DetectorSpec {
        match hand {
            HandClass::Real => &self.real,
            HandClass::Paper => &self.paper,
        }
    }
}

/// The result of one run for one detector.
#[derive(Clone, Debug, Serialize)]
pub struct RunResult {
    /// Detector name.
    pub detector: &'static str,
    /// The run.
    pub run: RunSpec,
    /// Samples in the run.
    pub samples: usize,
    /// The score.
    pub score: RunScore,
}

/// Run every detector on every run (on all cores).
pub fn evaluate(runs: &[RunSpec], detectors: &[NamedDetector]) -> Result<Vec<RunResult>, String> {
    let threads = std::thread::available_parallelism().map_or(1, |n| n.get()).min(8);
    let chunk = runs.len().div_ceil(threads).max(1);
    let results: Vec<Result<Vec<RunResult>, String>> = std::thread::scope(|s| {
        let handles: Vec<_> = runs
            .chunks(chunk)
            .map(|part| {
                s.spawn(move || {
                    let mut out = Vec::new();
                    for run in part {
                        let (profile, _) = run.simulate()?;
                        let samples = profile.measured();
                        let noise = run.sensor.observation_noise();
                        for d in detectors {
                            let feats = run_detector(d.spec(run.hand), &samples, noise);
                            out.push(RunResult {
                                detector: d.name,
                                run: run.clone(),
                                samples: samples.len(),
                                score: score(
                                    &profile.transitions,
                                    &feats,
                                    run.sensor.rate_hz(),
                                    samples.len(),
                                ),
                            });
                        }
                    }
                    Ok(out)
                })
            })
            .collect();
        handles.into_iter().map(|h| h.join().unwrap_or_else(|_| Err("worker panicked".into()))).collect()
    });
    let mut all = Vec::new();
    for r in results {
        all.extend(r?);
    }
    Ok(all)
}

/// Aggregate figures for a group of runs.
#[derive(Clone, Debug, Default, Serialize)]
pub struct Summary {
    /// Runs (sweeps).
    pub runs: usize,
    /// Hazards.
    pub hazards: usize,
    /// Hazards found.
    pub found: usize,
    /// found / hazards.
    pub recall: f64,
    /// False alarms.
    pub false_alarms: u32,
    /// False alarms per sweep.
    pub false_alarms_per_sweep: f64,
    /// Median delay of jump detections, samples.
    pub median_delay_jump_samples: Option<f64>,
    /// Median delay of crease detections, milliseconds.
    pub median_delay_crease_ms: Option<f64>,
    /// Share of found hazards whose kind was right.
    pub kind_accuracy: f64,
}

fn median(v: &mut [f64]) -> Option<f64> {
    if v.is_empty() {
        return None;
    }
    v.sort_by(f64::total_cmp);
    let n = v.len();
    Some(if n % 2 == 1 { v[n / 2] } else { 0.5 * (v[n / 2 - 1] + v[n / 2]) })
}

/// Summarise results (all of them: filter first).
pub fn summarise<'a>(results: impl IntoIterator<Item = &'a RunResult>) -> Summary {
    let mut s = Summary::default();
    let (mut dj, mut dc) = (Vec::new(), Vec::new());
    let mut kind_ok = 0;
    for r in results {
        s.runs += 1;
        s.false_alarms += r.score.false_alarms;
        for h in &r.score.hazards {
            s.hazards += 1;
            if h.found {
                s.found += 1;
                if h.kind_correct == Some(true) {
                    kind_ok += 1;
                }
                let d = h.delay_samples.unwrap_or(0) as f64;
                if h.class == Class::Crease {
                    dc.push(d * 1000.0 / r.run.sensor.rate_hz());
                } else {
                    dj.push(d);
                }
            }
        }
    }
    s.recall = if s.hazards > 0 { s.found as f64 / s.hazards as f64 } else { 1.0 };
    s.false_alarms_per_sweep = if s.runs > 0 { s.false_alarms as f64 / s.runs as f64 } else { 0.0 };
    s.median_delay_jump_samples = median(&mut dj);
    s.median_delay_crease_ms = median(&mut dc);
    s.kind_accuracy = if s.found > 0 { kind_ok as f64 / s.found as f64 } else { 1.0 };
    s
}
