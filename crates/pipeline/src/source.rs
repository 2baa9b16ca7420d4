//! Where range samples come from. Every source ends in the same [`RangeSample`] stream; the
//! tracker and cues never know which one it was.
//!
//! `SRC` on the command line: `sim:SCENE` (the simulator, direct range, a standing hand),
//! `sim-walk:SCENE` (the same for a walker with an IMU's pitch and acceleration), `sim-camera:SCENE` (the
//! simulator's camera frames through the ranging pipeline of a self-calibrated device), `csv:FILE` (a
//! range-profile CSV), `frames:DIR` and `raw:WxH` (camera frames through the ranging pipeline,
//! with `--calib`), `tfluna:PORT`, `tfmini-s:PORT`, `tfmini-plus:PORT` (serial 1-D lidars),
//! `replay:FILE` (the inputs of a recorded session).

use std::io::Read;
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use crate::clock::SampleClock;
use vcane_core::RangeSample;
use vcane_core::exposure::Exposure;
use vcane_core::image::GrayView;
use vcane_core::ranging::{RangeWindow, Ranger};
use vcane_core::spot::SpotConfig;
use vcane_core::wire::{BenewakeParser, LidarModel};
use vcane_io::calib::Calibration;
use vcane_io::frames::{Channel, Frame, FrameError, RawFrames, list_frames, read_frame, read_sequence};

/// What a source gives next.
#[derive(Debug, Clone, PartialEq)]
pub enum Step {
    /// A sample.
    Sample(RangeSample),
    /// Nothing yet (a live source waiting for bytes).
    Idle,
    /// A problem worth telling, but the source goes on (garbage, a bad frame).
    Warning(String),
    /// The source is over.
    End,
    /// The source failed (unplugged, unreadable); the message says where.
    Error(String),
    /// The pointing angle is lost from this time on (sample clock, seconds): an IMU stalled or
    /// garbled. Samples carry no pitch until [`Step::PitchRecovered`]; the range source goes on.
    PitchFault {
        /// Time on the sample clock, seconds.
        t_s: f64,
        /// What happened, naming the port.
        message: String,
    },
    /// The pointing angle is back (sample clock, seconds).
    PitchRecovered {
        /// Time on the sample clock, seconds.
        t_s: f64,
    },
    /// A camera's exposure changed (light compensation, paper 2.2.3), from `t_s` on.
    Exposure {
        /// Time on the sample clock, seconds.
        t_s: f64,
        /// The exposure.
        exposure: Exposure,
        /// Whether the frames are taken with it (a simulated camera), or it is only a request.
        applied: bool,
    },
}

/// The noise model a source's readings follow unless one is given: a `tracker.noise`
/// specification (see [`crate::config::TrackerSettings::noise`]) and why.
#[derive(Clone, Debug, PartialEq)]
pub struct DefaultNoise {
    /// The specification, e.g. `max:0.06,0.02`.
    pub spec: String,
    /// Why, for the session header and the summary.
    pub why: String,
}

impl DefaultNoise {
    /// A Benewake lidar's datasheet accuracy.
    pub fn lidar(model: LidarModel) -> Self {
        let (sigma_m, relative) = model.accuracy();
        DefaultNoise {
            spec: format!("max:{sigma_m},{relative}"),
            why: format!(
                "the {} datasheet's accuracy, +-{:.0} cm or {:.0} % of the range, whichever is larger",
                model.name(),
                sigma_m * 100.0,
                relative * 100.0
            ),
        }
    }

    /// Eq 12 for a camera source's sensor (its calibration's range model).
    pub fn camera(sensor: vcane_core::Sensor, whose: &str) -> Self {
        let s = sensor;
        DefaultNoise {
            spec: format!("camera:{},{},{},{}", s.baseline_m, s.vergence_rad, s.focal_m, s.pixel_pitch_m),
            why: format!("Eq 12 for {whose}"),
        }
    }
}

/// Why a source cannot be opened: each names the source, the port or the file.
#[derive(Debug, thiserror::Error)]
pub enum SourceError {
    /// A source specification this vcane cannot use (`source SPEC: why`).
    #[error("source {spec}: {why}")]
    Spec {
        /// The `--source` value.
        spec: String,
        /// What is wrong.
        why: String,
    },
    /// A serial port that cannot be opened.
    #[error("{path}: {why}")]
    Port {
        /// The port.
        path: String,
        /// What is wrong (no such port, busy, permission), with the system's message.
        why: String,
    },
    /// A pointing-angle stream (`--pitch`) that cannot be used.
    #[error("pitch {spec:?}: {why}")]
    Pitch {
        /// The `--pitch` value.
        spec: String,
        /// What is wrong.
        why: String,
    },
    /// A pitch table that cannot be read.
    #[error("{path}{}: {why}", line.map(|l| format!(":{l}")).unwrap_or_default())]
    PitchTable {
        /// The file.
        path: String,
        /// The line, where known.
        line: Option<usize>,
        /// What is wrong.
        why: String,
    },
    /// The camera's calibration.
    #[error(transparent)]
    Calib(#[from] vcane_io::calib::CalibError),
    /// A frame folder or its sequence.
    #[error(transparent)]
    Frames(#[from] FrameError),
    /// A range-profile CSV.
    #[error(transparent)]
    Csv(#[from] vcane_io::profile_csv::CsvError),
    /// A recorded session.
    #[error(transparent)]
    Session(#[from] vcane_io::session::SessionError),
    /// A simulated scene.
    #[cfg(feature = "sim")]
    #[error(transparent)]
    Scene(#[from] vcane_sim::SceneError),
    /// A simulation.
    #[cfg(feature = "sim")]
    #[error(transparent)]
    Sim(#[from] vcane_sim::SimError),
}

/// A source of range samples.
pub trait Source: Send {
    /// The next step; a live source returns [`Step::Idle`] within about 50 ms when no data came.
    fn next(&mut self) -> Step;
    /// A live device: it runs in real time, its stalls are faults, and old samples may be
    /// dropped when processing falls behind. Offline sources are processed completely.
    fn live(&self) -> bool {
        false
    }
    /// Whether old samples are dropped when processing falls behind (a live sensor that cannot
    /// be held back); a live pipe that can be held back (raw camera frames) keeps them all.
    fn drops_when_behind(&self) -> bool {
        self.live()
    }
    /// Whether samples carry a pitch.
    fn has_pitch(&self) -> bool;
    /// Whether samples carry the optical centre's acceleration (an IMU that reports it): the
    /// `auto` tracker is then the one that follows a walking hand with it.
    fn has_accel(&self) -> bool {
        false
    }
    /// For a live source, the instant its sample clock reads zero (so that a second sensor can
    /// be put on the same clock); `None` for offline sources.
    fn epoch(&self) -> Option<Instant> {
        None
    }
    /// A one-line account at the end (counts of garbage, bad frames, ...).
    fn report(&self) -> String {
        String::new()
    }
    /// The noise model of this source's readings, `None` when it is not known (a CSV file).
    fn default_noise(&self) -> Option<DefaultNoise> {
        None
    }
}

/// Samples already in memory (simulator, CSV, replay).
pub struct VecSource {
    samples: std::vec::IntoIter<RangeSample>,
    has_pitch: bool,
    has_accel: bool,
    noise: Option<DefaultNoise>,
}

impl VecSource {
    /// A source over `samples`.
    pub fn new(samples: Vec<RangeSample>, has_pitch: bool) -> Self {
        let has_accel = has_pitch && samples.iter().any(|s| s.accel_m_s2.is_some());
        VecSource { samples: samples.into_iter(), has_pitch, has_accel, noise: None }
    }

    /// The same, with the noise model its samples follow.
    pub fn with_noise(mut self, noise: DefaultNoise) -> Self {
        self.noise = Some(noise);
        self
    }
}

impl Source for VecSource {
    fn next(&mut self) -> Step {
        self.samples.next().map_or(Step::End, Step::Sample)
    }
    fn has_pitch(&self) -> bool {
        self.has_pitch
    }
    fn has_accel(&self) -> bool {
        self.has_accel
    }
    fn default_noise(&self) -> Option<DefaultNoise> {
        self.noise.clone()
    }
}

type FrameIter = Box<dyn Iterator<Item = (String, Result<Frame, FrameError>)> + Send>;

/// A live frame pipe read on its own thread, so that a pipe that stalls is seen as a stall (the
/// run's fault cue) rather than a read that blocks forever.
struct LivePipe {
    frames: std::sync::mpsc::Receiver<(Instant, String, Result<Frame, FrameError>)>,
    /// Arrival of the last frame.
    last: Option<Instant>,
    /// Time added to the frame clock by the stalls so far, seconds (a gap is kept as a gap).
    stalled_s: f64,
}

/// A silence longer than this many frame periods is a gap in the frame clock.
const PIPE_GAP_PERIODS: f64 = 5.0;

/// Camera frames through the ranging pipeline.
pub struct FramesSource {
    frames: FrameIter,
    pipe: Option<LivePipe>,
    times: Option<Vec<f64>>,
    rate_hz: f64,
    ranger: Ranger,
    size: (usize, usize),
    index: usize,
    bad: usize,
    keep_going: bool,
    noise: DefaultNoise,
    /// The exposure light compensation asked for after the last frame.
    exposure: Exposure,
    /// The exposure last told ([`Step::Exposure`]), and the step that tells a new one.
    told_exposure: Option<Exposure>,
    pending: Option<Step>,
}

impl FramesSource {
    /// Frames from a folder (times from its `sequence.json`, else `rate_hz`).
    pub fn folder(
        dir: &Path,
        calib: &Calibration,
        rate_hz: f64,
        channel: Channel,
        keep_going: bool,
    ) -> Result<Self, SourceError> {
        let files = list_frames(dir)?;
        let times = read_sequence(dir)?.map(|s| s.frames.iter().map(|f| f.t_s).collect());
        let it = files.into_iter().map(move |p| (p.display().to_string(), read_frame(&p, channel)));
        Ok(Self::with(Box::new(it), times, calib, rate_hz, keep_going))
    }

    /// Raw frames from a live pipe (a camera through `ffmpeg ... -f rawvideo -`), read on their
    /// own thread. Frames are timed by their index at `rate_hz` (the camera's rate), and a
    /// silence of more than [`PIPE_GAP_PERIODS`] periods is kept as a gap; the source is live,
    /// so a pipe that stalls is a fault, but every frame that comes is processed (the pipe is
    /// held back, never emptied of old frames).
    pub fn raw(
        reader: impl Read + Send + 'static,
        calib: &Calibration,
        rate_hz: f64,
        keep_going: bool,
    ) -> Self {
        let (w, h) = (calib.image.width, calib.image.height);
        let (tx, rx) = std::sync::mpsc::sync_channel(2);
        std::thread::spawn(move || {
            for (i, f) in RawFrames::new(reader, w, h).enumerate() {
                if tx.send((Instant::now(), format!("stdin frame {i}"), f)).is_err() {
                    break;
                }
            }
        });
        let mut s = Self::with(Box::new(std::iter::empty()), None, calib, rate_hz, keep_going);
        s.pipe = Some(LivePipe { frames: rx, last: None, stalled_s: 0.0 });
        s
    }

    /// The next frame: from the pipe (`Err(Step::Idle)` after 50 ms without one) or the list.
    fn next_frame(&mut self) -> Result<(String, Result<Frame, FrameError>), Step> {
        let period_s = 1.0 / self.rate_hz;
        let Some(p) = self.pipe.as_mut() else { return self.frames.next().ok_or(Step::End) };
        match p.frames.recv_timeout(Duration::from_millis(50)) {
            Ok((at, name, f)) => {
                if let Some(gap_s) =
                    p.last.map(|l| (at - l).as_secs_f64()).filter(|&g| g > PIPE_GAP_PERIODS * period_s)
                {
                    p.stalled_s += gap_s - period_s;
                }
                p.last = Some(at);
                Ok((name, f))
            }
            Err(std::sync::mpsc::RecvTimeoutError::Timeout) => Err(Step::Idle),
            Err(std::sync::mpsc::RecvTimeoutError::Disconnected) => Err(Step::End),
        }
    }

    fn with(
        frames: FrameIter,
        times: Option<Vec<f64>>,
        calib: &Calibration,
        rate_hz: f64,
        keep_going: bool,
    ) -> Self {
        let ranger = Ranger::new(
            SpotConfig::default(),
            calib.line(),
            calib.model(),
            RangeWindow::default(),
            Exposure { integration_s: 5e-3, gain: 1.0 },
        );
        FramesSource {
            frames,
            pipe: None,
            times,
            rate_hz,
            ranger,
            size: (calib.image.width, calib.image.height),
            index: 0,
            bad: 0,
            keep_going,
            noise: DefaultNoise::camera(calib.model().sensor, "the calibration's sensor"),
            exposure: Exposure { integration_s: 5e-3, gain: 1.0 },
            told_exposure: None,
            pending: None,
        }
    }
}

impl Source for FramesSource {
    fn next(&mut self) -> Step {
        if let Some(s) = self.pending.take() {
            return s;
        }
        let (name, frame) = match self.next_frame() {
            Ok(x) => x,
            Err(step) => return step,
        };
        let i = self.index;
        self.index += 1;
        let stalled_s = self.pipe.as_ref().map_or(0.0, |p| p.stalled_s);
        let t_s = self
            .times
            .as_ref()
            .and_then(|t| t.get(i).copied())
            .unwrap_or(i as f64 / self.rate_hz + stalled_s);
        let (w, h) = self.size;
        let checked = frame.map_err(|e| e.to_string()).and_then(|f| {
            if (f.width, f.height) == (w, h) {
                Ok(f)
            } else {
                Err(format!("{name}: {}x{} frame, but the calibration is for {w}x{h}", f.width, f.height))
            }
        });
        match checked {
            Ok(f) => match GrayView::packed(&f.data, w, h) {
                Ok(view) => {
                    let r = self.ranger.process(&view);
                    self.exposure = r.next_exposure;
                    if self.told_exposure != Some(r.next_exposure) {
                        self.told_exposure = Some(r.next_exposure);
                        self.pending =
                            Some(Step::Exposure { t_s, exposure: r.next_exposure, applied: false });
                    }
                    Step::Sample(RangeSample { range_m: r.range_m, ..RangeSample::no_return(t_s) })
                }
                Err(e) => Step::Error(format!("{name}: {e}")),
            },
            Err(e) if self.keep_going => {
                self.bad += 1;
                // Reported, and the sample is a no-return: never a guessed range.
                let _ = e;
                Step::Sample(RangeSample::no_return(t_s))
            }
            Err(e) => Step::Error(e),
        }
    }
    fn has_pitch(&self) -> bool {
        false
    }
    fn live(&self) -> bool {
        self.pipe.is_some()
    }
    fn drops_when_behind(&self) -> bool {
        false
    }
    fn report(&self) -> String {
        let gaps = self
            .pipe
            .as_ref()
            .map_or(String::new(), |p| format!(", {:.2} s of stalls kept as gaps", p.stalled_s));
        // Frames from a folder or a pipe cannot take the exposure back: say what light
        // compensation (N1/N2, paper 2.2.3) asked for, for the camera's own controls.
        format!(
            "{} frames, {} bad{gaps}; light compensation's last request: integration {:.2} ms, gain {:.2} \
             (not applied to frames from a file or a pipe: set the camera's exposure and gain, e.g. \
             v4l2-ctl -c exposure_time_absolute=..,gain=..)",
            self.index,
            self.bad,
            self.exposure.integration_s * 1e3,
            self.exposure.gain
        )
    }
    fn default_noise(&self) -> Option<DefaultNoise> {
        Some(self.noise.clone())
    }
}

/// The frame rate a Benewake lidar streams at unless it was configured otherwise, hertz (the
/// TF-Luna, TFmini-S and TFmini Plus all default to 100 Hz).
pub const LIDAR_DEFAULT_RATE_HZ: f64 = 100.0;

/// A serial 1-D lidar (Benewake 9-byte frames). Each frame gets its own time on the sensor's
/// frame clock ([`SampleClock`]), reconstructed from the arrivals and the configured frame rate,
/// so frames that a USB adapter delivers together are not lumped at one time.
pub struct SerialLidar {
    path: String,
    model: LidarModel,
    port: Option<Box<dyn serialport::SerialPort>>,
    parser: BenewakeParser,
    start: Instant,
    clock: SampleClock,
    pending: std::collections::VecDeque<Step>,
    wait: bool,
    last_open_try: Instant,
    rate_told: bool,
}

/// Open a serial port with an error that says what is wrong.
pub fn open_port(path: &str, baud: u32) -> Result<Box<dyn serialport::SerialPort>, SourceError> {
    let port = |why: String| SourceError::Port { path: path.into(), why };
    if !Path::new(path).exists() {
        return Err(port("no such serial port (is the sensor plugged in?)".into()));
    }
    serialport::new(path, baud).timeout(Duration::from_millis(50)).open().map_err(|e| {
        let what = match e.kind() {
            serialport::ErrorKind::NoDevice => "device busy or gone",
            serialport::ErrorKind::Io(std::io::ErrorKind::PermissionDenied) => {
                "permission denied (add yourself to the dialout group)"
            }
            serialport::ErrorKind::Io(std::io::ErrorKind::ResourceBusy) => {
                "port busy (another program has it open)"
            }
            _ => "cannot open",
        };
        port(format!("{what}: {e}"))
    })
}

impl SerialLidar {
    /// Open `path` for `model` at 115200 8N1, streaming at `rate_hz` (its configured frame
    /// rate). With `wait`, a sensor that goes away is waited for (the port is reopened);
    /// without, its loss ends the source with an error.
    pub fn open(path: &str, model: LidarModel, rate_hz: f64, wait: bool) -> Result<Self, SourceError> {
        let clock = SampleClock::new(rate_hz)
            .map_err(|e| SourceError::Port { path: path.into(), why: e.to_string() })?;
        let port = open_port(path, 115_200)?;
        Ok(SerialLidar {
            path: path.to_string(),
            model,
            port: Some(port),
            parser: BenewakeParser::new(model),
            start: Instant::now(),
            clock,
            pending: Default::default(),
            wait,
            last_open_try: Instant::now(),
            rate_told: false,
        })
    }

    /// Parse a read that arrived now; its samples (and a warning, once, when the frames come at
    /// another rate than configured) go to `pending`.
    fn take(&mut self, bytes: &[u8]) {
        let arrival_s = self.start.elapsed().as_secs_f64();
        let lost_before = self.parser.stats().checksum_errors;
        let mut ranges = Vec::new();
        self.parser.feed(bytes, |r| ranges.push(r.range_m));
        self.clock.lose(self.parser.stats().checksum_errors - lost_before);
        let times = self.clock.stamp(arrival_s, ranges.len());
        for (t_s, range_m) in times.into_iter().zip(ranges) {
            self.pending.push_back(Step::Sample(RangeSample { range_m, ..RangeSample::no_return(t_s) }));
        }
        if let Some(hz) = self.clock.rate_mismatch().filter(|_| !self.rate_told) {
            self.rate_told = true;
            self.pending.push_back(Step::Warning(format!(
                "{}: frames arrive at {hz:.0} Hz, not the configured {:.0} Hz: give the sensor's rate with --rate-hz",
                self.path,
                1.0 / self.clock.nominal_period_s()
            )));
        }
    }
}

impl Source for SerialLidar {
    fn next(&mut self) -> Step {
        if let Some(s) = self.pending.pop_front() {
            return s;
        }
        let Some(port) = self.port.as_mut() else {
            // Waiting for the sensor to come back.
            if self.last_open_try.elapsed() > Duration::from_millis(200) {
                self.last_open_try = Instant::now();
                if let Ok(p) = open_port(&self.path, 115_200) {
                    self.port = Some(p);
                }
            }
            std::thread::sleep(Duration::from_millis(50));
            return Step::Idle;
        };
        let mut buf = [0u8; 256];
        match port.read(&mut buf) {
            Ok(0) => Step::Idle,
            Ok(n) => {
                self.take(&buf[..n]);
                self.pending.pop_front().unwrap_or(Step::Idle)
            }
            Err(e) if e.kind() == std::io::ErrorKind::TimedOut => Step::Idle,
            Err(e) if e.kind() == std::io::ErrorKind::Interrupted => Step::Idle,
            Err(e) => {
                self.port = None;
                if self.wait {
                    Step::Warning(format!("{}: {e}; waiting for the sensor", self.path))
                } else {
                    Step::Error(format!("{}: read failed: {e} (unplugged?)", self.path))
                }
            }
        }
    }
    fn live(&self) -> bool {
        true
    }
    fn has_pitch(&self) -> bool {
        false
    }
    fn epoch(&self) -> Option<Instant> {
        Some(self.start)
    }
    fn default_noise(&self) -> Option<DefaultNoise> {
        Some(DefaultNoise::lidar(self.model))
    }
    fn report(&self) -> String {
        let s = self.parser.stats();
        let c = &self.clock;
        format!(
            "{} {}: {} frames, {} invalid readings (no return), {} checksum errors, {} garbage bytes skipped; \
             frame clock {:.2} Hz (configured {:.0} Hz), {} gaps",
            self.model.name(),
            self.path,
            s.frames,
            s.invalid,
            s.checksum_errors,
            s.skipped_bytes,
            1.0 / c.period_s(),
            1.0 / c.nominal_period_s(),
            c.gaps()
        )
    }
}

/// Options that some sources need.
#[derive(Clone, Debug, Default)]
pub struct SourceOptions {
    /// Calibration file for camera sources.
    pub calib: Option<PathBuf>,
    /// Frame rate for sources without timestamps, and the configured frame rate of a serial
    /// lidar (its sample clock, default [`LIDAR_DEFAULT_RATE_HZ`]), hertz.
    pub rate_hz: Option<f64>,
    /// Keep going over bad frames.
    pub keep_going: bool,
    /// Wait for an unplugged sensor instead of ending.
    pub wait_for_sensor: bool,
}

#[cfg(feature = "sim")]
/// A simulated hand-held sweep in front of `scene`: three cane-like sweeps at 20 deg/s, sensor
/// 12 cm ahead of the wrist, tremor, pitch from a slightly drifting gyro; with `range_noise`,
/// camera noise, 0.4 % spurious returns and 1 % dropouts (without, the exact ranges, for the
/// camera renderer to measure).
pub fn simulated_profile(
    scene: &vcane_sim::Scene,
    seed: u64,
    range_noise: bool,
) -> Result<vcane_sim::Profile, SourceError> {
    use vcane_sim::{Hand, Motion, MotionConfig, NoiseConfig, PitchNoise, SamplingConfig, Trajectory};
    let d = scene.device;
    let motion = Motion::new(MotionConfig {
        hand: Hand {
            wrist_x_m: d.wrist_x_m,
            wrist_height_m: d.wrist_height_m,
            offset_forward_m: 0.12,
            offset_up_m: 0.0,
            walk_speed_m_s: 0.0,
        },
        trajectory: Trajectory::Sweeps { count: 3 },
        pitch_start_rad: d.pitch_start_deg.to_radians(),
        pitch_end_rad: d.pitch_end_deg.to_radians(),
        omega_rad_s: 20f64.to_radians(),
        speed_variation: 0.15,
        speed_variation_period_s: 2.0,
        tremor_rms_rad: 0.2f64.to_radians(),
        tremor_band_hz: (8.0, 12.0),
        gait: vcane_sim::Gait::None,
        seed,
    })?;
    let pitch =
        PitchNoise { bias_rad_s: 0.1f64.to_radians(), sigma_rad: 0.02f64.to_radians(), ..Default::default() };
    let noise = if range_noise {
        camera_noise(pitch, None, seed)
    } else {
        NoiseConfig { pitch, seed, ..NoiseConfig::EXACT }
    };
    Ok(vcane_sim::simulate(scene, &motion, &SamplingConfig::default(), &noise)?)
}

#[cfg(feature = "sim")]
/// The simulated sources' measurement noise: the prototype camera's (0.25 px), 0.4 % spurious
/// returns, 1 % dropouts, and the IMU's.
fn camera_noise(
    pitch: vcane_sim::PitchNoise,
    accel: Option<vcane_sim::AccelNoise>,
    seed: u64,
) -> vcane_sim::NoiseConfig {
    vcane_sim::NoiseConfig {
        range: vcane_sim::RangeNoise::Camera {
            sensor: vcane_core::Sensor::PROTOTYPE,
            sigma_px: 0.25,
            quantise: false,
        },
        outlier_rate: 0.004,
        dropout_rate: 0.01,
        pitch,
        accel,
        seed,
    }
}

#[cfg(feature = "sim")]
/// A simulated cane user walking up to `scene`'s standing spot, six sweeps
/// ([`vcane_sim::presets`]: bob, wobble, the body going up and down with the ground, a MEMS
/// IMU's pitch and acceleration); camera noise, 0.4 % spurious returns and 1 % dropouts.
pub fn simulated_walk(scene: &vcane_sim::Scene, seed: u64) -> Result<vcane_sim::Profile, SourceError> {
    use vcane_sim::{SamplingConfig, presets};
    let mut scene = scene.clone();
    let end_m = scene.device.wrist_x_m;
    let motion = presets::cane_walk(&mut scene, end_m, 3, seed)?;
    let (pitch, accel) = presets::mems_imu();
    let noise = camera_noise(pitch, Some(accel), seed);
    Ok(vcane_sim::simulate(&scene, &motion, &SamplingConfig::default(), &noise)?)
}

/// Build the source named by `spec`.
pub fn open(spec: &str, opts: &SourceOptions) -> Result<Box<dyn Source>, SourceError> {
    let bad = |why: &str| SourceError::Spec { spec: spec.into(), why: why.into() };
    let (kind, arg) = spec.split_once(':').ok_or_else(|| {
        bad("use sim:SCENE, sim-walk:SCENE, sim-camera:SCENE, csv:FILE, frames:DIR, raw:WxH, tfluna:PORT, tfmini-s:PORT, tfmini-plus:PORT or replay:FILE")
    })?;
    let calib = || -> Result<Calibration, SourceError> {
        let p = opts.calib.as_ref().ok_or_else(|| bad("camera sources need --calib FILE.json"))?;
        Ok(Calibration::read(p)?)
    };
    let rate = opts.rate_hz.unwrap_or(15.0);
    Ok(match kind {
        #[cfg(not(feature = "sim"))]
        "sim" | "sim-walk" | "sim-camera" => {
            return Err(bad("this vcane was built without the simulator (feature `sim`)"));
        }
        #[cfg(feature = "sim")]
        "sim" => {
            let sc = vcane_sim::library::load(arg)?;
            let noise = DefaultNoise::camera(vcane_core::Sensor::PROTOTYPE, "the simulated prototype camera");
            Box::new(VecSource::new(simulated_profile(&sc, 1, true)?.measured(), true).with_noise(noise))
        }
        #[cfg(feature = "sim")]
        "sim-walk" => {
            let sc = vcane_sim::library::load(arg)?;
            let noise = DefaultNoise::camera(vcane_core::Sensor::PROTOTYPE, "the simulated prototype camera");
            Box::new(VecSource::new(simulated_walk(&sc, 1)?.measured(), true).with_noise(noise))
        }
        #[cfg(feature = "sim")]
        "sim-camera" => {
            // The whole device: a self-calibrated simulated camera, frames ranged one by one.
            let sc = vcane_sim::library::load(arg)?;
            let (cfg, fitted) = crate::calibration::simulated_device(1).map_err(|e| bad(&e.to_string()))?;
            let calib = fitted.calibration;
            let profile = simulated_profile(&sc, 1, false)?;
            let timings = std::sync::Arc::new(std::sync::Mutex::new((Vec::new(), Vec::new())));
            Box::new(SimCamera::new(&sc, profile, &cfg, 15.0, &calib, Box::new(|| {}), timings))
        }
        "csv" => {
            let r = vcane_io::read_profile(Path::new(arg), opts.keep_going)?;
            for e in &r.skipped {
                eprintln!("skipped: {e}");
            }
            Box::new(VecSource::new(r.rows.iter().map(|x| x.sample).collect(), r.has_pitch))
        }
        "frames" => {
            Box::new(FramesSource::folder(Path::new(arg), &calib()?, rate, Channel::Luma, opts.keep_going)?)
        }
        "raw" => {
            let c = calib()?;
            let (w, h) = arg
                .split_once('x')
                .and_then(|(w, h)| Some((w.parse::<usize>().ok()?, h.parse::<usize>().ok()?)))
                .ok_or_else(|| bad("expected raw:WIDTHxHEIGHT"))?;
            if (w, h) != (c.image.width, c.image.height) {
                return Err(bad(&format!("the calibration is for {}x{}", c.image.width, c.image.height)));
            }
            Box::new(FramesSource::raw(std::io::stdin(), &c, rate, opts.keep_going))
        }
        "tfluna" | "tfmini-s" | "tfmini-plus" => {
            let model = match kind {
                "tfluna" => LidarModel::TfLuna,
                "tfmini-s" => LidarModel::TfMiniS,
                _ => LidarModel::TfMiniPlus,
            };
            let rate = opts.rate_hz.unwrap_or(LIDAR_DEFAULT_RATE_HZ);
            Box::new(SerialLidar::open(arg, model, rate, opts.wait_for_sensor)?)
        }
        "replay" => {
            let s = vcane_io::session::read_session(Path::new(arg))?;
            let samples: Vec<RangeSample> = s
                .records
                .iter()
                .filter_map(|r| match r {
                    vcane_io::session::Record::Sample { t_s, range_m, pitch_rad, accel_m_s2 } => {
                        Some(RangeSample {
                            t_s: *t_s,
                            range_m: *range_m,
                            pitch_rad: *pitch_rad,
                            accel_m_s2: *accel_m_s2,
                        })
                    }
                    _ => None,
                })
                .collect();
            let pitch = samples.iter().any(|s| s.pitch_rad.is_some());
            Box::new(VecSource::new(samples, pitch))
        }
        _ => return Err(bad(&format!("unknown kind {kind:?} (unknown sensor model?)"))),
    })
}

#[cfg(feature = "sim")]
/// The simulator's camera: frames of a simulated pivot rendered one by one, and ranged by the
/// device's calibrated pipeline (light compensation included), with the gyro's pitch. The whole
/// chain of the real device, fed by the renderer instead of a camera.
pub struct SimCamera {
    renderer: vcane_sim::sequence::FrameRenderer,
    samples: std::vec::IntoIter<vcane_sim::SimSample>,
    ranger: Ranger,
    size: (usize, usize),
    on_frame: Box<dyn FnMut() + Send>,
    shared: std::sync::Arc<std::sync::Mutex<(Vec<f64>, Vec<f64>)>>,
    noise: DefaultNoise,
    /// The exposure last told, and a sample held back while a new one is told first.
    told_exposure: Option<Exposure>,
    held: Option<vcane_sim::SimSample>,
    /// Whether the simulated IMU reports the acceleration too.
    has_accel: bool,
}

#[cfg(feature = "sim")]
impl SimCamera {
    /// Frames of `profile` in `scene` through `calib`; `on_frame` is called after each frame
    /// (progress); `timings` receives (render, ranging) seconds per frame.
    pub fn new(
        scene: &vcane_sim::Scene,
        profile: vcane_sim::Profile,
        cfg: &vcane_sim::sequence::SequenceConfig,
        rate_hz: f64,
        calib: &Calibration,
        on_frame: Box<dyn FnMut() + Send>,
        timings: std::sync::Arc<std::sync::Mutex<(Vec<f64>, Vec<f64>)>>,
    ) -> Self {
        let mut ranger = Ranger::new(
            SpotConfig::default(),
            calib.line(),
            calib.model(),
            RangeWindow::default(),
            Exposure { integration_s: 2e-3, gain: 1.0 },
        );
        ranger.set_limits(vcane_core::exposure::ExposureLimits {
            max_integration_s: 0.9 / rate_hz,
            ..Default::default()
        });
        let has_accel = profile.samples.iter().any(|s| s.measured.accel_m_s2.is_some());
        SimCamera {
            renderer: vcane_sim::sequence::FrameRenderer::new(scene, cfg, rate_hz),
            samples: profile.samples.into_iter(),
            ranger,
            size: (cfg.device.camera.width, cfg.device.camera.height),
            on_frame,
            shared: timings,
            noise: DefaultNoise::camera(calib.model().sensor, "the calibration's sensor"),
            told_exposure: None,
            held: None,
            has_accel,
        }
    }
}

#[cfg(feature = "sim")]
impl Source for SimCamera {
    fn next(&mut self) -> Step {
        let Some(s) = self.held.take().or_else(|| self.samples.next()) else { return Step::End };
        let exposure = self.ranger.exposure();
        if self.told_exposure != Some(exposure) {
            // The frame about to be taken is taken with a new exposure: say so first.
            self.told_exposure = Some(exposure);
            let t_s = s.measured.t_s;
            self.held = Some(s);
            return Step::Exposure { t_s, exposure, applied: true };
        }
        let t0 = Instant::now();
        let (img, _) = self.renderer.render(&s, exposure);
        let t1 = Instant::now();
        let view = match GrayView::packed(img, self.size.0, self.size.1) {
            Ok(v) => v,
            Err(e) => return Step::Error(e.to_string()),
        };
        let r = self.ranger.process(&view);
        let t2 = Instant::now();
        if let Ok(mut g) = self.shared.lock() {
            g.0.push((t1 - t0).as_secs_f64());
            g.1.push((t2 - t1).as_secs_f64());
        }
        (self.on_frame)();
        Step::Sample(RangeSample { range_m: r.range_m, ..s.measured })
    }
    fn has_pitch(&self) -> bool {
        true
    }
    fn has_accel(&self) -> bool {
        self.has_accel
    }
    fn default_noise(&self) -> Option<DefaultNoise> {
        Some(self.noise.clone())
    }
}

/// A pointing-angle stream joined to a range source, so the known-angle tracker can run live:
/// a table of `(t_s, pitch_rad)` (a CSV, interpolated at each sample's time), or a gyro board on
/// a second serial line. The board's protocol is line-based ASCII: `P <pitch_rad>` (an absolute
/// pitch, e.g. from an IMU's fusion) or `R <rate_rad_s>` (a rate, integrated by the host between
/// lines; `Z <pitch_rad>` sets the starting pitch). A pitch older than 200 ms is not used: the
/// sample then carries no pitch (never an invented one).
pub struct WithPitch {
    inner: Box<dyn Source>,
    feed: PitchFeed,
}

enum PitchFeed {
    Table(Vec<(f64, f64)>),
    Live(
        std::sync::Arc<std::sync::Mutex<Option<(Instant, f64)>>>,
        std::sync::Arc<std::sync::atomic::AtomicBool>,
    ),
}

/// Parse one gyro line: `Some(Ok(pitch))` for `P`, `Some(Err(rate))` for `R`, with `Z` as an
/// absolute pitch too; `None` for anything else.
pub fn parse_gyro_line(line: &str) -> Option<Result<f64, f64>> {
    let (k, v) = line.trim().split_once(' ')?;
    let v: f64 = v.trim().parse().ok().filter(|x: &f64| x.is_finite())?;
    match k {
        "P" | "Z" => Some(Ok(v)),
        "R" => Some(Err(v)),
        _ => None,
    }
}

impl WithPitch {
    /// Join `inner` with the pitch stream `spec` (`csv:FILE` or `serial:PORT`).
    pub fn open(inner: Box<dyn Source>, spec: &str) -> Result<WithPitch, SourceError> {
        let bad = || SourceError::Pitch { spec: spec.into(), why: "use csv:FILE or serial:PORT".into() };
        let (kind, arg) = spec.split_once(':').ok_or_else(bad)?;
        let feed = match kind {
            "csv" => {
                let mut rdr = csv_rows(Path::new(arg))?;
                rdr.sort_by(|a, b| a.0.total_cmp(&b.0));
                PitchFeed::Table(rdr)
            }
            "serial" => {
                let mut port = open_port(arg, 115_200)?;
                let latest = std::sync::Arc::new(std::sync::Mutex::new(None));
                let stop = std::sync::Arc::new(std::sync::atomic::AtomicBool::new(false));
                let (l2, s2) = (latest.clone(), stop.clone());
                let path = arg.to_string();
                std::thread::spawn(move || {
                    let mut buf = Vec::new();
                    let mut pitch: Option<f64> = None;
                    let mut last_rate_at: Option<Instant> = None;
                    let mut chunk = [0u8; 256];
                    while !s2.load(std::sync::atomic::Ordering::Relaxed) {
                        match port.read(&mut chunk) {
                            Ok(n) if n > 0 => buf.extend_from_slice(&chunk[..n]),
                            Ok(_) => continue,
                            Err(e) if e.kind() == std::io::ErrorKind::TimedOut => continue,
                            Err(e) => {
                                eprintln!("warning: gyro {path}: {e}");
                                return;
                            }
                        }
                        while let Some(i) = buf.iter().position(|&b| b == b'\n') {
                            let line: Vec<u8> = buf.drain(..=i).collect();
                            let now = Instant::now();
                            match parse_gyro_line(&String::from_utf8_lossy(&line)) {
                                Some(Ok(p)) => {
                                    pitch = Some(p);
                                    last_rate_at = Some(now);
                                }
                                Some(Err(rate)) => {
                                    if let (Some(p), Some(t)) = (pitch, last_rate_at) {
                                        pitch = Some(p + rate * (now - t).as_secs_f64());
                                    }
                                    last_rate_at = Some(now);
                                }
                                None => continue,
                            }
                            if let (Some(p), Ok(mut g)) = (pitch, l2.lock()) {
                                *g = Some((now, p));
                            }
                        }
                        if buf.len() > 4096 {
                            buf.clear(); // garbage without newlines
                        }
                    }
                });
                PitchFeed::Live(latest, stop)
            }
            _ => return Err(bad()),
        };
        Ok(WithPitch { inner, feed })
    }

    fn pitch_at(&self, t_s: f64) -> Option<f64> {
        match &self.feed {
            PitchFeed::Table(rows) => {
                let k = rows.partition_point(|r| r.0 < t_s);
                if rows.get(k).is_some_and(|r| r.0 == t_s) {
                    return Some(rows[k].1); // the pitch of this very instant
                }
                let (a, b) = (rows.get(k.checked_sub(1)?)?, rows.get(k)?);
                if b.0 - a.0 > 0.2 {
                    return None; // a gap in the pitch record: no pitch rather than a guess
                }
                let u = if b.0 > a.0 { (t_s - a.0) / (b.0 - a.0) } else { 0.0 };
                Some(a.1 + u * (b.1 - a.1))
            }
            PitchFeed::Live(latest, _) => {
                let g = latest.lock().ok()?;
                g.filter(|(at, _)| at.elapsed() < Duration::from_millis(200)).map(|(_, p)| p)
            }
        }
    }
}

/// `(t_s, pitch_rad)` rows of a CSV with those columns.
fn csv_rows(path: &Path) -> Result<Vec<(f64, f64)>, SourceError> {
    let at = |line: Option<usize>, why: String| SourceError::PitchTable {
        path: path.display().to_string(),
        line,
        why,
    };
    let text = std::fs::read_to_string(path).map_err(|e| at(None, format!("cannot read: {e}")))?;
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().unwrap_or("").split(',').map(str::trim).collect();
    let col = |n: &str| {
        header.iter().position(|h| *h == n).ok_or_else(|| at(Some(1), format!("missing column {n}")))
    };
    let (ct, cp) = (col("t_s")?, col("pitch_rad")?);
    let mut out = Vec::new();
    for (i, l) in lines.enumerate() {
        let cells: Vec<&str> = l.split(',').map(str::trim).collect();
        let num = |c: usize| cells.get(c).and_then(|v| v.parse::<f64>().ok()).filter(|v| v.is_finite());
        match (num(ct), num(cp)) {
            (Some(t), Some(p)) => out.push((t, p)),
            _ if cells.get(cp).is_some_and(|v| v.is_empty()) => {}
            _ => return Err(at(Some(i + 2), "t_s and pitch_rad must be numbers".into())),
        }
    }
    Ok(out)
}

impl Source for WithPitch {
    fn next(&mut self) -> Step {
        match self.inner.next() {
            Step::Sample(mut s) => {
                s.pitch_rad = self.pitch_at(s.t_s);
                Step::Sample(s)
            }
            other => other,
        }
    }
    fn live(&self) -> bool {
        self.inner.live()
    }
    fn drops_when_behind(&self) -> bool {
        self.inner.drops_when_behind()
    }
    fn has_pitch(&self) -> bool {
        true
    }
    fn epoch(&self) -> Option<Instant> {
        self.inner.epoch()
    }
    fn report(&self) -> String {
        self.inner.report()
    }
    fn default_noise(&self) -> Option<DefaultNoise> {
        self.inner.default_noise()
    }
}

impl Drop for WithPitch {
    fn drop(&mut self) {
        if let PitchFeed::Live(_, stop) = &self.feed {
            stop.store(true, std::sync::atomic::Ordering::Relaxed);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn gyro_lines() {
        assert_eq!(parse_gyro_line("P -0.52\n"), Some(Ok(-0.52)));
        assert_eq!(parse_gyro_line("R 0.3"), Some(Err(0.3)));
        assert_eq!(parse_gyro_line("Z 0"), Some(Ok(0.0)));
        assert_eq!(parse_gyro_line("P nan"), None);
        assert_eq!(parse_gyro_line("hello"), None);
    }

    #[test]
    fn pitch_table_interpolates_and_leaves_gaps_empty() {
        let w = WithPitch {
            inner: Box::new(VecSource::new(vec![], false)),
            feed: PitchFeed::Table(vec![(0.0, 0.0), (0.1, 0.1), (1.0, 1.0)]),
        };
        assert!((w.pitch_at(0.05).unwrap() - 0.05).abs() < 1e-12);
        assert_eq!(w.pitch_at(0.5), None, "0.9 s gap");
        assert_eq!(w.pitch_at(2.0), None);
    }
}
