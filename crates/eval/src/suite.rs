//! The evaluation suite: generated sweeps over built-in scenes, trajectories, angular speeds,
//! sensors and hands, each scored against the simulator's truth for every detector.

use crate::error::EvalError;
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::Serialize;
use std::sync::{Arc, OnceLock};
use vcane_core::Sensor;
use vcane_core::track::ObservationNoise;

use vcane_sim::{
    AccelNoise, Gait, GaitParams, GaitTrace, Hand, ImuPart, Motion, MotionConfig, NoiseConfig, PitchNoise,
    Profile, RangeNoise, SamplingConfig, Trajectory, library, simulate,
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
    /// A real hand, standing: sensor 8-18 cm ahead of the wrist, tremor of 0.2-0.4 deg RMS at
    /// 8-12 Hz, +-20 % speed variation, gyro drift, 0.4 % spurious returns and 1 % dropouts.
    Real,
    /// The paper's lab conditions: steady pivot, sensor within 3 cm of the pivot at 50 cm
    /// height, the same spurious returns and dropouts.
    Paper,
    /// A walking person, the hand's motion from a real hand-imu trace (bob, surge, pitch wobble),
    /// forward progression at 0.5-1.5 m/s, tremor as measured (a few hundredths of a degree).
    WalkTrace,
    /// A walking person, the hand's motion from the parametric gait (step 1.6-2.2 Hz, bob
    /// 0-4 cm peak, pitch wobble 0-4 deg RMS).
    WalkGait,
}

impl HandClass {
    /// All of them.
    pub const ALL: [HandClass; 4] =
        [HandClass::Real, HandClass::Paper, HandClass::WalkTrace, HandClass::WalkGait];

    /// Name for tables.
    pub fn name(self) -> &'static str {
        match self {
            HandClass::Real => "real-hand",
            HandClass::Paper => "paper",
            HandClass::WalkTrace => "walking (traces)",
            HandClass::WalkGait => "walking (gait model)",
        }
    }

    /// Whether the hand walks.
    pub fn walks(self) -> bool {
        matches!(self, HandClass::WalkTrace | HandClass::WalkGait)
    }
}

/// Which part of the data a run belongs to: the tuning set, or the held-out set (other seeds,
/// other traces, conditions drawn from wider ranges). The README's figures are held-out ones.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum Split {
    /// Tuned on.
    Tune,
    /// Reported.
    HeldOut,
}

impl Split {
    /// Whether trace `i` (of the folder's sorted list) is held out: every third one (4 of 12).
    pub fn holds_trace(self, i: usize) -> bool {
        (i % 3 == 2) == (self == Split::HeldOut)
    }

    /// A range drawn for this split: the tuning set draws from `tune`, the held-out set from the
    /// wider `held_out`.
    fn range(self, tune: (f64, f64), held_out: (f64, f64)) -> (f64, f64) {
        if self == Split::Tune { tune } else { held_out }
    }
}

/// Where a folder of the real recorded data is: `$VCANE_DATA/<sub>`, else
/// `../shared/data/<sub>` from the working folder or from the workspace.
pub fn shared_data_dir(sub: &str) -> Option<std::path::PathBuf> {
    let mut candidates = Vec::new();
    if let Ok(d) = std::env::var("VCANE_DATA") {
        candidates.push(std::path::PathBuf::from(d).join(sub));
    }
    candidates.push(std::path::PathBuf::from("../shared/data").join(sub));
    candidates
        .push(std::path::PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../../shared/data").join(sub));
    candidates.into_iter().find(|p| p.is_dir())
}

/// For tests on real data: the folder, or `None` after a visible message when it is absent;
/// a panic when it is absent under `CI=true` (CI always has the data, so a test there must not
/// pass by skipping).
pub fn shared_data_for_test(sub: &str) -> Option<std::path::PathBuf> {
    let found = shared_data_dir(sub);
    if found.is_none() {
        assert!(std::env::var("CI").as_deref() != Ok("true"), "CI=true but ../shared/data/{sub} is absent");
        eprintln!("SKIPPED: ../shared/data/{sub} is absent");
    }
    found
}

/// Where the real walking traces are (see [`shared_data_dir`]).
pub fn hand_imu_dir() -> Option<std::path::PathBuf> {
    shared_data_dir("hand-imu")
}

/// The real traces, loaded once (`None` when the folder is absent).
pub fn traces() -> Result<Option<&'static [Arc<GaitTrace>]>, EvalError> {
    static TRACES: OnceLock<Result<Option<Vec<Arc<GaitTrace>>>, String>> = OnceLock::new();
    TRACES
        .get_or_init(|| match hand_imu_dir() {
            None => Ok(None),
            Some(d) => GaitTrace::load_folder(&d)
                .map(|v| Some(v.into_iter().map(Arc::new).collect()))
                .map_err(|e| e.to_string()),
        })
        .as_ref()
        .map(|o| o.as_deref())
        .map_err(|e| EvalError::Traces(e.clone()))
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
    /// Tuning or held-out set.
    pub split: Split,
    /// Seed.
    pub seed: u64,
    /// Walking hands: scale the gait's vertical bob to this peak amplitude, metres (the
    /// robustness curve); `None` draws it.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub bob_peak_m: Option<f64>,
    /// Walking hands: set the gait's pitch wobble to this RMS, radians (the robustness curve);
    /// `None` draws it.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub wobble_rms_rad: Option<f64>,
    /// Walking hands: walk on over the scene's first hazard, the body going up and down with
    /// the ground, the feet reaching its edge this long before the walk ends, seconds (the
    /// crossing suite); `None`: the walk ends at the scene's standing spot, every hazard ahead.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub cross_for_s: Option<f64>,
}

/// What a run's draw of the hand turned out to be.
#[derive(Clone, Debug, Serialize)]
pub struct Drawn {
    /// True forward offset, metres.
    pub offset_forward_m: f64,
    /// Tremor RMS, degrees.
    pub tremor_deg: f64,
    /// Walking speed, m/s.
    pub walk_m_s: f64,
    /// The trace driving the hand, if any.
    pub trace: Option<String>,
    /// The first sample of each leg of the trajectory (a turnaround starts the next).
    #[serde(skip)]
    pub leg_starts: Vec<usize>,
    /// A crossing: when the walker's feet reached the first hazard's edge, seconds.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub cross_t_s: Option<f64>,
}

fn draw(rng: &mut ChaCha8Rng, (lo, hi): (f64, f64)) -> f64 {
    lo + (hi - lo) * rng.random::<f64>()
}

/// A realistic IMU: one of the parts, its residual gyro bias, scale error, lag and accelerometer.
fn imu(rng: &mut ChaCha8Rng, split: Split) -> (PitchNoise, AccelNoise) {
    let part = ImuPart::ALL[rng.random_range(0..ImuPart::ALL.len())];
    let sign = |rng: &mut ChaCha8Rng| if rng.random::<bool>() { 1.0 } else { -1.0 };
    let bias = split.range((0.0, 0.2), (0.0, 0.3));
    let pitch = PitchNoise {
        bias_rad_s: sign(rng) * draw(rng, bias).to_radians(),
        sigma_rad: 0.02f64.to_radians(),
        arw_rad_s_rt_hz: part.gyro_density_rad_s_rt_hz(),
        scale_error: sign(rng) * draw(rng, split.range((0.0, 0.007), (0.0, 0.01))),
        lag_s: draw(rng, split.range((0.0, 0.007), (0.0, 0.01))),
    };
    let b = split.range((0.0, 0.04), (0.0, 0.05));
    let accel =
        AccelNoise { sigma_m_s2: 0.05, bias_m_s2: [sign(rng) * draw(rng, b), sign(rng) * draw(rng, b)] };
    (pitch, accel)
}

impl RunSpec {
    /// Simulate the run.
    pub fn simulate(&self) -> Result<(Profile, Drawn), EvalError> {
        let scene = library::builtin(self.scene)?;
        self.simulate_in(scene).map(|(p, d, _)| (p, d))
    }

    /// Simulate the run in a given scene (its pivot hint is used); also returns the scene as
    /// simulated (a walking run extends its first floor back under the walk).
    pub fn simulate_in(
        &self,
        mut scene: vcane_sim::Scene,
    ) -> Result<(Profile, Drawn, vcane_sim::Scene), EvalError> {
        let d = scene.device;
        let mut rng = ChaCha8Rng::seed_from_u64(self.seed.wrapping_mul(0x9e37_79b9_7f4a_7c15) ^ 0x5eed);
        let span = (d.pitch_end_deg - d.pitch_start_deg).to_radians();
        let omega = self.omega_deg_s.to_radians();
        let split = self.split;
        let (imu_pitch, accel) = imu(&mut rng, split);
        let mut walk_m_s = 0.0;
        let mut trace_name = None;
        let (hand, tremor, band, variation, pitch, gait) = match self.hand {
            HandClass::Real => (
                Hand {
                    wrist_x_m: 0.0,
                    wrist_height_m: 0.85 + 0.25 * rng.random::<f64>(),
                    offset_forward_m: 0.08 + 0.10 * rng.random::<f64>(),
                    offset_up_m: -0.02 + 0.04 * rng.random::<f64>(),
                    walk_speed_m_s: 0.0,
                },
                (0.2 + 0.2 * rng.random::<f64>()).to_radians(),
                (8.0, 12.0),
                0.2,
                imu_pitch,
                Gait::None,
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
                (8.0, 12.0),
                0.0,
                PitchNoise { bias_rad_s: 0.0, sigma_rad: 0.02f64.to_radians(), ..imu_pitch },
                Gait::None,
            ),
            HandClass::WalkTrace | HandClass::WalkGait => {
                walk_m_s = draw(&mut rng, split.range((0.7, 1.3), (0.5, 1.5)));
                let gait = if self.hand == HandClass::WalkTrace {
                    let all = traces()?
                        .ok_or_else(|| EvalError::Traces("absent (../shared/data/hand-imu)".into()))?;
                    let mine: Vec<&Arc<GaitTrace>> = all
                        .iter()
                        .enumerate()
                        .filter(|(i, _)| split.holds_trace(*i))
                        .map(|(_, t)| t)
                        .collect();
                    let t = mine[rng.random_range(0..mine.len())].clone();
                    trace_name = Some(t.name.clone());
                    let start_s = rng.random::<f64>() * t.duration_s();
                    Gait::Trace { trace: t, start_s }
                } else {
                    let vertical = draw(&mut rng, split.range((0.01, 0.03), (0.0, 0.04)));
                    Gait::Parametric(GaitParams {
                        step_hz: draw(&mut rng, split.range((1.7, 2.1), (1.6, 2.2))),
                        vertical_peak_m: vertical,
                        harmonic: draw(&mut rng, (0.1, 0.4)),
                        surge_peak_m: vertical * draw(&mut rng, (0.2, 0.5)),
                        pitch_rms_rad: draw(&mut rng, split.range((0.5, 3.0), (0.0, 4.0))).to_radians(),
                        phases: [0.0; 4].map(|_: f64| rng.random::<f64>() * std::f64::consts::TAU),
                    })
                };
                let gait = match gait {
                    Gait::Parametric(mut p) => {
                        if let Some(b) = self.bob_peak_m {
                            p.vertical_peak_m = b;
                            p.surge_peak_m = 0.35 * b;
                        }
                        if let Some(w) = self.wobble_rms_rad {
                            p.pitch_rms_rad = w;
                        }
                        Gait::Parametric(p)
                    }
                    g => g,
                };
                let (lo, hi) = split.range((0.09, 0.17), (0.06, 0.2));
                (
                    Hand {
                        wrist_x_m: 0.0,
                        wrist_height_m: 0.85 + 0.25 * rng.random::<f64>(),
                        offset_forward_m: draw(&mut rng, (lo, hi)),
                        offset_up_m: -0.02 + 0.04 * rng.random::<f64>(),
                        walk_speed_m_s: walk_m_s,
                    },
                    draw(&mut rng, (0.02, 0.05)).to_radians(),
                    (6.0, 12.0),
                    0.2,
                    imu_pitch,
                    gait,
                )
            }
        };
        let mut cfg = MotionConfig {
            hand,
            trajectory: Trajectory::parse(self.trajectory)?,
            pitch_start_rad: d.pitch_start_deg.to_radians(),
            pitch_end_rad: d.pitch_end_deg.to_radians(),
            omega_rad_s: omega,
            speed_variation: variation,
            speed_variation_period_s: span / omega,
            tremor_rms_rad: tremor,
            tremor_band_hz: band,
            gait,
            seed: self.seed,
        };
        let mut cross_t_s = None;
        if self.hand.walks() {
            // The walker arrives at the scene's standing spot as the sweep ends, so every hazard
            // stays ahead of the walk; or, crossing, walks on over the first hazard. The scene's
            // first floor reaches back under the whole walk.
            let duration = Motion::new(cfg.clone())?.duration_s();
            let end_x_m = match self.cross_for_s {
                Some(after_s) => {
                    let edge_x_m = vcane_sim::hazards::scene_hazards(&scene)
                        .first()
                        .map(|h| h.edge_x_m)
                        .ok_or(EvalError::NothingToCross(self.scene))?;
                    cross_t_s = Some(duration - after_s);
                    edge_x_m + vcane_sim::ground::FEET_BEHIND_WRIST_M + walk_m_s * after_s
                }
                None => d.wrist_x_m,
            };
            cfg.hand.wrist_x_m = end_x_m - walk_m_s * duration;
            scene.extend_start_m(d.wrist_x_m - cfg.hand.wrist_x_m + 1.0);
        }
        let mut motion = Motion::new(cfg)?;
        if self.cross_for_s.is_some() {
            motion = motion.on_ground(vcane_sim::WalkedGround::of_scene(&scene))?;
        }
        let sampling = SamplingConfig { rate_hz: self.sensor.rate_hz(), ..Default::default() };
        let noise = NoiseConfig {
            range: self.sensor.range_noise(),
            outlier_rate: 0.004,
            dropout_rate: 0.01,
            pitch,
            accel: Some(accel),
            seed: self.seed ^ 0xa5a5,
        };
        let p = simulate(&scene, &motion, &sampling, &noise)?;
        let leg_starts = leg_starts(&motion, &p);
        Ok((
            p,
            Drawn {
                offset_forward_m: hand.offset_forward_m,
                tremor_deg: tremor.to_degrees(),
                walk_m_s,
                trace: trace_name,
                leg_starts,
                cross_t_s,
            },
            scene,
        ))
    }
}

/// The first sample of each leg: where the trajectory's nominal pitch (without tremor or
/// wobble) turns round.
fn leg_starts(motion: &Motion, p: &Profile) -> Vec<usize> {
    let mut out = vec![0];
    let mut dir = 0.0;
    for w in p.samples.windows(2) {
        let d = motion.nominal_pitch_rad(w[1].t_s) - motion.nominal_pitch_rad(w[0].t_s);
        if d != 0.0 {
            if dir != 0.0 && d.signum() != dir {
                out.push(w[1].index);
            }
            dir = d.signum();
        }
    }
    out
}

/// The seed before a suite's first run for a hand and split: each suite (`suite_base`, a
/// multiple of 10,000) and hand has its own thousand, and the held-out split's are a million on,
/// so no two suites, hands or splits share a seed.
pub fn first_seed(hand: HandClass, split: Split, suite_base: u64) -> u64 {
    let hand_k = match hand {
        HandClass::Real => 1,
        HandClass::Paper => 2,
        HandClass::WalkTrace => 3,
        HandClass::WalkGait => 4,
    };
    suite_base + 1000 * hand_k + if split == Split::HeldOut { 1_000_000 } else { 0 }
}

/// The generated suite: scenes x trajectories (up, up-down) x angular speeds x sensors, with
/// `seeds` seeds each; the seeds of the two splits never overlap.
pub fn suite(
    hand: HandClass,
    split: Split,
    omegas_deg_s: &[f64],
    sensors: &[SensorClass],
    seeds: u64,
) -> Vec<RunSpec> {
    let mut out = Vec::new();
    let mut seed = first_seed(hand, split, 0);
    for &scene in &SCENES {
        for trajectory in ["up", "up-down"] {
            for &omega in omegas_deg_s {
                for &sensor in sensors {
                    for _ in 0..seeds {
                        seed += 1;
                        out.push(RunSpec {
                            scene,
                            trajectory,
                            omega_deg_s: omega,
                            sensor,
                            hand,
                            split,
                            seed,
                            bob_peak_m: None,
                            wobble_rms_rad: None,
                            cross_for_s: None,
                        });
                    }
                }
            }
        }
    }
    out
}

/// A named detector: one setting for every hand (a detector gets no hint of which generator
/// made its input).
#[derive(Clone, Debug)]
pub struct NamedDetector {
    /// Name for tables.
    pub name: &'static str,
    /// The spec.
    pub spec: DetectorSpec,
}

impl NamedDetector {
    /// A named detector.
    pub fn new(name: &'static str, spec: DetectorSpec) -> Self {
        NamedDetector { name, spec }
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
    /// The real trace that drove the hand, if any.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub trace: Option<String>,
    /// The score.
    pub score: RunScore,
}

/// `f` over every item, on all cores (up to 8 threads), the results in order; the first error
/// wins.
pub fn parallel_map<T: Sync, R: Send>(
    items: &[T],
    f: impl Fn(&T) -> Result<Vec<R>, EvalError> + Sync,
) -> Result<Vec<R>, EvalError> {
    let threads = std::thread::available_parallelism().map_or(1, |n| n.get()).min(8);
    let chunk = items.len().div_ceil(threads).max(1);
    let f = &f;
    let parts: Vec<Result<Vec<R>, EvalError>> = std::thread::scope(|s| {
        let handles: Vec<_> = items
            .chunks(chunk)
            .map(|part| {
                s.spawn(move || {
                    let mut out = Vec::new();
                    for item in part {
                        out.extend(f(item)?);
                    }
                    Ok(out)
                })
            })
            .collect();
        handles.into_iter().map(|h| h.join().unwrap_or(Err(EvalError::Panicked))).collect()
    });
    let mut all = Vec::new();
    for p in parts {
        all.extend(p?);
    }
    Ok(all)
}

/// Run every detector on every run (on all cores).
pub fn evaluate(runs: &[RunSpec], detectors: &[NamedDetector]) -> Result<Vec<RunResult>, EvalError> {
    parallel_map(runs, |run| {
        let (profile, drawn) = run.simulate()?;
        let samples = profile.measured();
        let noise = run.sensor.observation_noise();
        Ok(detectors
            .iter()
            .map(|d| {
                let feats = run_detector(&d.spec, &samples, noise);
                RunResult {
                    detector: d.name,
                    run: run.clone(),
                    samples: samples.len(),
                    trace: drawn.trace.clone(),
                    score: score(&profile.transitions, &feats, run.sensor.rate_hz(), samples.len()),
                }
            })
            .collect())
    })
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
    /// The same for the edges nearer than [`NEAR_EDGE_M`] (the nearer side's true range).
    pub recall_near: f64,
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
    /// Extra features on a hazard already found, per sweep (a user feels them as repeats).
    pub duplicates_per_sweep: f64,
    /// Features on neutral transitions (gentle creases, lost and regained returns), per sweep.
    pub neutral_per_sweep: f64,
}

/// The median (sorts `v`); `None` when empty.
pub fn median(v: &mut [f64]) -> Option<f64> {
    if v.is_empty() {
        return None;
    }
    v.sort_by(f64::total_cmp);
    let n = v.len();
    Some(if n % 2 == 1 { v[n / 2] } else { 0.5 * (v[n / 2 - 1] + v[n / 2]) })
}

/// The far end of the ranging's working range, metres (the camera's figure-3 range, 0.5-3.5
/// m): [`Summary::recall_near`] counts the edges nearer than this.
pub const NEAR_EDGE_M: f64 = 3.5;

/// Summarise results (all of them: filter first).
pub fn summarise<'a>(results: impl IntoIterator<Item = &'a RunResult>) -> Summary {
    let mut s = Summary::default();
    let (mut near, mut near_found) = (0usize, 0usize);
    let (mut dj, mut dc) = (Vec::new(), Vec::new());
    let mut kind_ok = 0;
    for r in results {
        s.runs += 1;
        s.false_alarms += r.score.false_alarms;
        s.duplicates_per_sweep += r.score.duplicates as f64;
        s.neutral_per_sweep += r.score.neutral as f64;
        for h in &r.score.hazards {
            s.hazards += 1;
            let is_near = h.range_m.is_some_and(|d| d < NEAR_EDGE_M);
            near += is_near as usize;
            near_found += (is_near && h.found) as usize;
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
    s.recall_near = if near > 0 { near_found as f64 / near as f64 } else { 1.0 };
    let per = |v: f64| if s.runs > 0 { v / s.runs as f64 } else { 0.0 };
    s.false_alarms_per_sweep = per(s.false_alarms as f64);
    s.duplicates_per_sweep = per(s.duplicates_per_sweep);
    s.neutral_per_sweep = per(s.neutral_per_sweep);
    s.median_delay_jump_samples = median(&mut dj);
    s.median_delay_crease_ms = median(&mut dc);
    s.kind_accuracy = if s.found > 0 { kind_ok as f64 / s.found as f64 } else { 1.0 };
    s
}
