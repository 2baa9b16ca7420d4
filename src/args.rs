//! Option groups shared by several subcommands, and their conversion to library types.

use anyhow::{Context, Result, bail};
use clap::Args;
use vcane_core::Sensor;
use vcane_pipeline::validate::{Limits, limits, parse};
use vcane_sim::{
    AccelNoise, Gait, GaitParams, GaitTrace, Hand, ImuPart, Motion, MotionConfig, NoiseConfig, PitchNoise,
    RangeNoise, SamplingConfig, Scene, Trajectory, library,
};

/// Parse a comma-separated list of numbers.
pub fn parse_list(text: &str) -> Result<Vec<f64>, String> {
    text.split(',')
        .map(|t| t.trim())
        .filter(|t| !t.is_empty())
        .map(|t| t.parse::<f64>().map_err(|_| format!("{t:?} is not a number")))
        .collect()
}

/// A clap value parser that checks a number against its limits: the same
/// [`vcane_pipeline::validate`] code as the configuration file's, so the error names the option
/// and the allowed range.
#[derive(Clone, Copy, Debug)]
pub struct InRange(pub Limits);

impl clap::builder::TypedValueParser for InRange {
    type Value = f64;

    fn parse_ref(
        &self,
        _cmd: &clap::Command,
        arg: Option<&clap::Arg>,
        value: &std::ffi::OsStr,
    ) -> Result<f64, clap::Error> {
        let name = arg.and_then(|a| a.get_long()).map_or("value".to_string(), |l| format!("--{l}"));
        parse(&name, &value.to_string_lossy(), self.0)
            .map_err(|e| clap::Error::raw(clap::error::ErrorKind::ValueValidation, format!("{e}\n")))
    }
}

/// The triangulation sensor. Every option left out takes the paper's prototype value.
#[derive(Args, Clone, Debug, Default)]
pub struct SensorArgs {
    /// Baseline between laser and camera, millimetres [prototype: 80].
    #[arg(long, value_name = "MM", value_parser = InRange(limits::BASELINE_MM))]
    pub baseline_mm: Option<f64>,
    /// Vergence of the laser towards the camera axis, degrees [prototype: 11.1].
    #[arg(long, value_name = "DEG", value_parser = InRange(limits::VERGENCE_DEG))]
    pub vergence_deg: Option<f64>,
    /// Focal length, millimetres [prototype: 6].
    #[arg(long, value_name = "MM", value_parser = InRange(limits::FOCAL_MM))]
    pub focal_mm: Option<f64>,
    /// Pixel pitch, micrometres [prototype: 4.65].
    #[arg(long, value_name = "UM", value_parser = InRange(limits::PIXEL_PITCH_UM))]
    pub pixel_pitch_um: Option<f64>,
    /// Pixels along the baseline (epipolar) direction [prototype: 1024].
    #[arg(long, value_name = "N", value_parser = clap::value_parser!(u32).range(1..))]
    pub pixels: Option<u32>,
    /// Full divergence of the laser beam, milliradians [prototype: 2].
    #[arg(long, value_name = "MRAD", value_parser = InRange(limits::DIVERGENCE_MRAD))]
    pub divergence_mrad: Option<f64>,
}

impl SensorArgs {
    /// The options as given, nothing filled in (for calibration, which derives the rest).
    pub fn given(&self) -> vcane_pipeline::calibration::DesignGiven {
        vcane_pipeline::calibration::DesignGiven {
            baseline_m: self.baseline_mm.map(|v| v * 1e-3),
            vergence_rad: self.vergence_deg.map(f64::to_radians),
            focal_m: self.focal_mm.map(|v| v * 1e-3),
            pixel_pitch_m: self.pixel_pitch_um.map(|v| v * 1e-6),
            pixels: self.pixels,
            divergence_rad: self.divergence_mrad.map(|v| v * 1e-3),
        }
    }

    /// The options not given, by name.
    pub fn absent(&self) -> Vec<&'static str> {
        [
            (self.baseline_mm.is_none(), "--baseline-mm"),
            (self.vergence_deg.is_none(), "--vergence-deg"),
            (self.focal_mm.is_none(), "--focal-mm"),
            (self.pixel_pitch_um.is_none(), "--pixel-pitch-um"),
            (self.pixels.is_none(), "--pixels"),
            (self.divergence_mrad.is_none(), "--divergence-mrad"),
        ]
        .into_iter()
        .filter_map(|(a, n)| a.then_some(n))
        .collect()
    }

    /// [`SensorArgs::sensor`], validated: when only some options were given, the error (or, for
    /// a valid mix, a note on standard error) names the ones that took the prototype's values,
    /// so that a different device never gets them silently.
    pub fn checked(&self, what: &str) -> Result<Sensor> {
        let s = self.sensor();
        let absent = self.absent();
        let partial = !absent.is_empty() && absent.len() < 6;
        if let Err(e) = s.validate() {
            if partial {
                bail!(
                    "{what}: impossible sensor: {e}; {} not given and took the paper's prototype's \
                     values: give them for this device",
                    absent.join(", ")
                );
            }
            bail!("{what}: impossible sensor: {e}");
        }
        if partial {
            eprintln!(
                "note: {what}: {} not given: the paper's prototype's values are used",
                absent.join(", ")
            );
        }
        Ok(s)
    }

    /// The sensor, with the prototype's values where options are absent (not validated).
    pub fn sensor(&self) -> Sensor {
        let p = Sensor::PROTOTYPE;
        Sensor {
            baseline_m: self.baseline_mm.map_or(p.baseline_m, |v| v * 1e-3),
            vergence_rad: self.vergence_deg.map_or(p.vergence_rad, f64::to_radians),
            focal_m: self.focal_mm.map_or(p.focal_m, |v| v * 1e-3),
            pixel_pitch_m: self.pixel_pitch_um.map_or(p.pixel_pitch_m, |v| v * 1e-6),
            pixels: self.pixels.unwrap_or(p.pixels),
            divergence_rad: self.divergence_mrad.map_or(p.divergence_rad, |v| v * 1e-3),
        }
    }
}

/// A simulated pivot: scene, hand, trajectory, sampling and sensor noise.
#[derive(Args, Clone, Debug)]
pub struct SimArgs {
    /// Built-in scene name (see `vcane scenes`) or path to a scene TOML file.
    #[arg(long, value_name = "NAME|FILE")]
    pub scene: String,
    /// Sample rate, hertz (10-1000; a camera runs at 15-30, a 1-D lidar at 100 and more).
    #[arg(long, default_value_t = 15.0, value_name = "HZ", value_parser = InRange(limits::RATE_HZ))]
    pub rate_hz: f64,
    /// Mean angular speed of the pivot, degrees per second (2-120).
    #[arg(long, default_value_t = 20.0, value_name = "DEG_S")]
    pub omega_deg_s: f64,
    /// Pitch trajectory: `up` (one upward pivot), `up-down`, or `sweeps:N` (N up-and-down cycles).
    #[arg(long, default_value = "up", value_name = "SHAPE")]
    pub trajectory: String,
    /// Seed of every random part (tremor, speed variation, noise); the same seed gives the same
    /// profile.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Start pitch, degrees (negative is down) [default: the scene's suggestion].
    #[arg(long, value_name = "DEG", allow_hyphen_values = true)]
    pub pitch_start_deg: Option<f64>,
    /// End pitch of the upward pivot, degrees [default: the scene's suggestion].
    #[arg(long, value_name = "DEG", allow_hyphen_values = true)]
    pub pitch_end_deg: Option<f64>,
    /// Height of the wrist (pivot) axis above the floor, metres [default: the scene's].
    #[arg(long, value_name = "M")]
    pub wrist_height_m: Option<f64>,
    /// Horizontal position of the wrist axis, metres [default: the scene's].
    #[arg(long, value_name = "M", allow_hyphen_values = true)]
    pub wrist_x_m: Option<f64>,
    /// Sensor optical centre ahead of the wrist axis, metres (a hand holds it 0.08-0.18 ahead).
    #[arg(long, default_value_t = 0.0, value_name = "M", allow_hyphen_values = true, value_parser = InRange(limits::OFFSET_M))]
    pub offset_forward_m: f64,
    /// Sensor optical centre above the wrist axis, metres.
    #[arg(long, default_value_t = 0.0, value_name = "M", allow_hyphen_values = true, value_parser = InRange(limits::OFFSET_M))]
    pub offset_up_m: f64,
    /// Forward walking speed during the pivot, metres per second (a walk: 0.5-1.5).
    #[arg(long, default_value_t = 0.0, value_name = "M_S", value_parser = InRange(limits::WALK_M_S))]
    pub walk_m_s: f64,
    /// The walking hand's motion on top of the sweep: `none`, `model:STEP_HZ,BOB_CM,WOBBLE_DEG`
    /// (a parametric gait: step frequency, peak vertical bob and RMS pitch wobble; a walk is
    /// 1.6-2.2 Hz, 0-4 cm, 0-4 deg) or `trace:FILE[,START_S]` (a real hand-imu recording, its
    /// bob, surge and wobble band-passed to 0.5-6 Hz, from START_S seconds into it).
    #[arg(long, default_value = "none", value_name = "GAIT")]
    pub gait: String,
    /// The walker's body goes up and down with the ground under the feet (a curb stepped onto
    /// lifts the wrist by its height over a stride); without, the wrist keeps its height.
    #[arg(long)]
    pub follow_ground: bool,
    /// RMS hand tremor in pitch, degrees, at 8-12 Hz (measured: a few hundredths; 0.2-0.4 is a
    /// shaky hand).
    #[arg(long, default_value_t = 0.0, value_name = "DEG", value_parser = InRange(limits::TREMOR_DEG))]
    pub tremor_deg: f64,
    /// Relative variation of angular speed within a sweep (0.2 = +-20%).
    #[arg(long, default_value_t = 0.0, value_name = "FRACTION")]
    pub speed_variation: f64,
    /// Range noise: `none`, `camera:SIGMA_PX[,quantise]` (noise on the spot position, through
    /// Eq 1 of the sensor given by the sensor options) or `lidar:SIGMA_M[,REL]` (sigma =
    /// SIGMA_M + REL x range).
    #[arg(long, default_value = "camera:0.25", value_name = "MODEL")]
    pub noise: String,
    /// Probability of a spurious return per sample.
    #[arg(long, default_value_t = 0.0, value_name = "P")]
    pub outliers: f64,
    /// Probability of a dropped return per sample.
    #[arg(long, default_value_t = 0.0, value_name = "P")]
    pub dropouts: f64,
    /// Gyro rate bias integrated into the reported pitch, degrees per second.
    #[arg(long, default_value_t = 0.0, value_name = "DEG_S", allow_hyphen_values = true)]
    pub gyro_bias_deg_s: f64,
    /// White noise on the reported pitch, degrees.
    #[arg(long, default_value_t = 0.0, value_name = "DEG")]
    pub gyro_noise_deg: f64,
    /// The gyro whose angle random walk the reported pitch gets, from its datasheet's noise
    /// density: `bmi160` (0.007 deg/s/sqrt(Hz)), `bmi088` (0.014), `icm42688` (0.0028), `none`.
    #[arg(long, default_value = "none", value_name = "PART")]
    pub imu: String,
    /// The gyro's scale error (0.01: the pitch's change read 1 % too large), at most 0.1.
    #[arg(long, default_value_t = 0.0, value_name = "FRACTION", allow_hyphen_values = true, value_parser = InRange(limits::GYRO_SCALE_ERROR))]
    pub gyro_scale_error: f64,
    /// How much older the IMU's readings are than the range sample they come with,
    /// milliseconds (at most 100).
    #[arg(long, default_value_t = 0.0, value_name = "MS", allow_hyphen_values = true, value_parser = InRange(limits::IMU_LAG_MS))]
    pub imu_lag_ms: f64,
    /// Also write the optical centre's linear acceleration (`acc_fwd_m_s2`, `acc_up_m_s2`, as a
    /// fusion IMU reports it, gravity removed) with this white noise, m/s^2 (a MEMS part: 0.05).
    #[arg(long, value_name = "SIGMA", value_parser = InRange(limits::ACCEL_NOISE_M_S2))]
    pub accel_noise_m_s2: Option<f64>,
    /// The accelerometer's bias, forward and up, m/s^2 (with `--accel-noise-m-s2`).
    #[arg(long, default_value = "0,0", value_name = "FWD,UP", allow_hyphen_values = true)]
    pub accel_bias_m_s2: String,
    /// No return beyond this range, metres.
    #[arg(long, default_value_t = 8.0, value_name = "M")]
    pub max_range_m: f64,
    #[command(flatten)]
    pub sensor: SensorArgs,
}

/// Everything needed to run the simulator.
pub struct SimSetup {
    pub scene: Scene,
    pub motion: Motion,
    pub sampling: SamplingConfig,
    pub noise: NoiseConfig,
}

impl SimArgs {
    /// Parse the noise model.
    pub fn range_noise(&self) -> Result<RangeNoise> {
        let (kind, params) = self.noise.split_once(':').unwrap_or((self.noise.as_str(), ""));
        let nums = |p: &str| -> Result<Vec<f64>> {
            parse_list(&p.replace(",quantise", ""))
                .map_err(|e| anyhow::anyhow!("--noise {}: {e}", self.noise))
        };
        Ok(match kind {
            "none" | "exact" => RangeNoise::Exact,
            "camera" => {
                let v = nums(params)?;
                RangeNoise::Camera {
                    sensor: self.sensor.sensor(),
                    sigma_px: v.first().copied().unwrap_or(0.25),
                    quantise: params.contains("quantise"),
                }
            }
            "lidar" => {
                let v = nums(params)?;
                RangeNoise::Lidar {
                    sigma_m: v.first().copied().unwrap_or(0.01),
                    relative: v.get(1).copied().unwrap_or(0.0),
                }
            }
            _ => bail!(
                "--noise {}: unknown model (use none, camera:SIGMA_PX or lidar:SIGMA_M[,REL])",
                self.noise
            ),
        })
    }

    /// Load the scene and build the motion, sampling and noise.
    pub fn setup(&self) -> Result<SimSetup> {
        let scene = library::load(&self.scene)?;
        let d = scene.device;
        let trajectory = Trajectory::parse(&self.trajectory).map_err(anyhow::Error::msg)?;
        let cfg = MotionConfig {
            hand: Hand {
                wrist_x_m: self.wrist_x_m.unwrap_or(d.wrist_x_m),
                wrist_height_m: self.wrist_height_m.unwrap_or(d.wrist_height_m),
                offset_forward_m: self.offset_forward_m,
                offset_up_m: self.offset_up_m,
                walk_speed_m_s: self.walk_m_s,
            },
            trajectory,
            pitch_start_rad: self.pitch_start_deg.unwrap_or(d.pitch_start_deg).to_radians(),
            pitch_end_rad: self.pitch_end_deg.unwrap_or(d.pitch_end_deg).to_radians(),
            omega_rad_s: self.omega_deg_s.to_radians(),
            speed_variation: self.speed_variation,
            speed_variation_period_s: 1.5,
            tremor_rms_rad: self.tremor_deg.to_radians(),
            tremor_band_hz: (8.0, 12.0),
            gait: self.gait()?,
            seed: self.seed,
        };
        let mut motion = Motion::new(cfg).map_err(anyhow::Error::msg).context("bad motion")?;
        if self.follow_ground {
            motion = motion
                .on_ground(vcane_sim::WalkedGround::of_scene(&scene))
                .map_err(anyhow::Error::msg)
                .context("--follow-ground")?;
        }
        let sampling =
            SamplingConfig { rate_hz: self.rate_hz, max_range_m: self.max_range_m, ..Default::default() };
        let noise = NoiseConfig {
            range: self.range_noise()?,
            outlier_rate: self.outliers,
            dropout_rate: self.dropouts,
            pitch: PitchNoise {
                bias_rad_s: self.gyro_bias_deg_s.to_radians(),
                sigma_rad: self.gyro_noise_deg.to_radians(),
                arw_rad_s_rt_hz: self.imu_part()?.map_or(0.0, ImuPart::gyro_density_rad_s_rt_hz),
                scale_error: self.gyro_scale_error,
                lag_s: 1e-3 * self.imu_lag_ms,
            },
            accel: self.accel()?,
            seed: self.seed,
        };
        noise.validate().map_err(anyhow::Error::msg)?;
        Ok(SimSetup { scene, motion, sampling, noise })
    }

    /// `--gait`.
    fn gait(&self) -> Result<Gait> {
        let bad = |why: String| anyhow::anyhow!("--gait {}: {why}", self.gait);
        let (kind, params) = self.gait.split_once(':').unwrap_or((self.gait.as_str(), ""));
        Ok(match kind {
            "none" if params.is_empty() => Gait::None,
            "model" => {
                let v = parse_list(params).map_err(bad)?;
                let [step_hz, bob_cm, wobble_deg] = v[..] else {
                    return Err(bad("expected model:STEP_HZ,BOB_CM,WOBBLE_DEG".into()));
                };
                for (what, value, lo, hi) in [
                    ("step frequency", step_hz, 0.5, 4.0),
                    ("bob", bob_cm, 0.0, 10.0),
                    ("wobble", wobble_deg, 0.0, 10.0),
                ] {
                    if !(lo..=hi).contains(&value) {
                        return Err(bad(format!("{what} {value} is outside {lo}..={hi}")));
                    }
                }
                // Phases from the seed, the harmonic and surge as the evaluation's gait model.
                let phase = |k: u64| ((self.seed.wrapping_mul(0x9e37_79b9) >> (8 * k)) % 628) as f64 / 100.0;
                let bob_m = 0.01 * bob_cm;
                Gait::Parametric(GaitParams {
                    step_hz,
                    vertical_peak_m: bob_m,
                    harmonic: 0.25,
                    surge_peak_m: 0.35 * bob_m,
                    pitch_rms_rad: wobble_deg.to_radians(),
                    phases: [phase(0), phase(1), phase(2), phase(3)],
                })
            }
            "trace" => {
                let (file, start) = params.rsplit_once(',').map_or((params, None), |(f, s)| (f, Some(s)));
                let start_s = start
                    .map_or(Ok(0.0), |s| parse_list(s).map(|v| v.first().copied().unwrap_or(0.0)))
                    .map_err(bad)?;
                let trace = GaitTrace::load(std::path::Path::new(file)).map_err(|e| bad(e.to_string()))?;
                if !(0.0..trace.duration_s()).contains(&start_s) {
                    return Err(bad(format!(
                        "start {start_s} s is outside the trace's {:.1} s",
                        trace.duration_s()
                    )));
                }
                Gait::Trace { trace: std::sync::Arc::new(trace), start_s }
            }
            _ => return Err(bad("use none, model:STEP_HZ,BOB_CM,WOBBLE_DEG or trace:FILE[,START_S]".into())),
        })
    }

    /// `--imu`.
    fn imu_part(&self) -> Result<Option<ImuPart>> {
        match self.imu.as_str() {
            "none" => Ok(None),
            p => ImuPart::parse(p).map(Some).ok_or_else(|| {
                anyhow::anyhow!("--imu {p}: unknown part (use bmi160, bmi088, icm42688 or none)")
            }),
        }
    }

    /// `--accel-noise-m-s2` and `--accel-bias-m-s2`.
    fn accel(&self) -> Result<Option<AccelNoise>> {
        let bias = parse_list(&self.accel_bias_m_s2)
            .map_err(|e| anyhow::anyhow!("--accel-bias-m-s2 {}: {e}", self.accel_bias_m_s2))?;
        let [fwd, up] = bias[..] else {
            bail!("--accel-bias-m-s2 {}: expected FWD,UP", self.accel_bias_m_s2);
        };
        if !(fwd.abs() <= 10.0 && up.abs() <= 10.0) {
            bail!("--accel-bias-m-s2 {}: each must be within -10..=10 m/s^2", self.accel_bias_m_s2);
        }
        if self.accel_noise_m_s2.is_none() && (fwd, up) != (0.0, 0.0) {
            bail!("--accel-bias-m-s2 needs --accel-noise-m-s2 (the acceleration columns)");
        }
        Ok(self.accel_noise_m_s2.map(|sigma_m_s2| AccelNoise { sigma_m_s2, bias_m_s2: [fwd, up] }))
    }
}
