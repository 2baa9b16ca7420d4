//! `vcane run`, `vcane replay` and `vcane config`: the running device.

use std::io::Write;
use std::path::PathBuf;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, AtomicUsize};

use anyhow::{Context, Result, bail};
use clap::Args;
use vcane_core::track::tuned::ModelKind;
use vcane_io::session::{Part, Record, read_session};
use vcane_pipeline::source::SourceOptions;
use vcane_pipeline::validate::limits;
use vcane_pipeline::{Config, RunOptions, RunReport};

use crate::Exit;
use crate::args::InRange;

/// Run the device: a source of range samples through tracking and cues into one or more sinks,
/// each stage on its own thread. On exit, prints per-stage latency (median, 99th percentile) and
/// drop counts.
///
/// Ctrl-C (SIGINT) or SIGTERM ends the run cleanly: the source stops, what it queued is
/// processed, the WAV, the features and the session's `end` record are written and the summary
/// printed; the exit status is 0, or 130 when no sample had arrived yet. A second signal ends
/// vcane at once.
///
/// SRC: `sim:SCENE` (a standing hand), `sim-walk:SCENE` (a walker with an IMU's acceleration), `sim-camera:SCENE`, `frames:DIR` or `raw:WxH` (with `--calib`), `csv:FILE`, `tfluna:PORT`,
/// `tfmini-s:PORT`, `tfmini-plus:PORT` (serial 1-D lidars, e.g. /dev/ttyUSB0), `replay:FILE`.
/// SINK: `wav:FILE`, `audio`, `serial:PORT` (vibration board), `terminal`, `none`.
#[derive(Args)]
pub struct RunArgs {
    /// The source.
    #[arg(long, value_name = "SRC")]
    source: String,
    /// A cue sink (repeat for several).
    #[arg(long = "cue", value_name = "SINK", default_value = "terminal")]
    cues: Vec<String>,
    /// Record inputs and outputs to this session file (JSON Lines) for `vcane replay`.
    #[arg(long, value_name = "FILE")]
    record: Option<PathBuf>,
    /// Write detected features and the hazards told here (JSON Lines, as `vcane detect` writes
    /// them).
    #[arg(long, value_name = "FILE.jsonl")]
    features: Option<PathBuf>,
    /// Stop after this many seconds.
    #[arg(long, value_name = "S", value_parser = InRange(limits::DURATION_S))]
    duration_s: Option<f64>,
    /// Processing configuration (TOML; see `vcane config --print-defaults`).
    #[arg(long, value_name = "FILE.toml")]
    config: Option<PathBuf>,
    /// Observation noise of the tracker, overriding the configuration's `tracker.noise`:
    /// `camera`, `const:SIGMA_M[,REL]`, `max:SIGMA_M,REL`. Default: the source's own (Eq 12 for
    /// a camera's calibrated sensor; a Benewake lidar's datasheet accuracy, e.g. the TF-Luna's
    /// `max:0.06,0.02`: +-6 cm, or 2 % of the range beyond 3 m). The run prints and records
    /// which it used.
    #[arg(long, value_name = "MODEL")]
    noise: Option<String>,
    /// Calibration for camera sources.
    #[arg(long, value_name = "FILE.json")]
    calib: Option<PathBuf>,
    /// Frame rate of camera sources without timestamps; for a serial lidar, the frame rate it
    /// is configured to stream at (default 100 Hz), on which its frames are timed.
    #[arg(long, value_name = "HZ", value_parser = InRange(limits::RATE_HZ))]
    rate_hz: Option<f64>,
    /// A live sensor silent this long raises the fault cue, milliseconds.
    #[arg(long, default_value_t = 200, value_name = "MS")]
    fault_timeout_ms: u64,
    /// After a sensor fault, wait for it to come back instead of ending the run.
    #[arg(long)]
    wait_for_sensor: bool,
    /// Keep going over bad frames or rows.
    #[arg(long)]
    keep_going: bool,
    /// A pointing-angle stream for the known-angle tracker: `csv:FILE` (columns `t_s`,
    /// `pitch_rad`) or `serial:PORT` (a gyro board: lines `P <pitch_rad>`, `R <rate_rad_s>`,
    /// `Z <pitch_rad>`).
    #[arg(long, value_name = "SRC")]
    pitch: Option<String>,
    /// A fusion IMU on its own serial port for the pointing angle and the hand's acceleration:
    /// `bno08x-rvc:PORT` (a BNO080/085/086 in UART-RVC mode, 115200 8N1, 100 Hz). Needs a live
    /// range source (`tfluna:PORT`, ...). A stalled (no valid frame for 100 ms) or garbled IMU
    /// raises the fault cue and the run goes on with the range-only tracker until it is back.
    #[arg(long, value_name = "IMU", conflicts_with = "pitch")]
    imu: Option<String>,
    /// How the IMU sits in the device: comma-separated `axis=x|y` (the IMU axis along the
    /// beam; x: its pitch is the beam's angle, y: its roll), `flip` (that angle grows when the
    /// beam goes down), `offset-deg=DEG` (the beam's angle above that axis),
    /// `gravity=included|removed` (what the IMU's accelerations hold; the BNO08x's include
    /// gravity). Default: `axis=x,offset-deg=0,gravity=included`.
    #[arg(long, value_name = "MOUNT", requires = "imu")]
    imu_mount: Option<String>,
}

/// Load the configuration file, or the defaults.
pub fn load_config(path: Option<&PathBuf>) -> Result<Config> {
    match path {
        Some(p) => {
            let text = std::fs::read_to_string(p).with_context(|| format!("cannot read {}", p.display()))?;
            Config::from_toml(&text, &p.display().to_string()).map_err(anyhow::Error::msg)
        }
        None => Ok(Config::default()),
    }
}

fn print_report(r: &RunReport) {
    eprintln!(
        "{} samples processed, {} dropped (processing behind), {} features, {} hazards told, {} faults, {} pointing-angle faults, {} cue sink faults",
        r.samples,
        r.dropped,
        r.feature_count,
        r.hazard_count,
        r.faults.len(),
        r.pitch_faults.len(),
        r.sink_faults.len()
    );
    for f in &r.sink_faults {
        let back = f.recovered_t_s.map_or("not back".to_string(), |t| format!("back at {t:.2} s"));
        eprintln!("  cue sink {}: failed at {:.2} s ({}), {back}", f.sink, f.t_s, f.message);
    }
    if !r.source.is_empty() {
        eprintln!("  source: {}", r.source);
    }
    for s in &r.sinks {
        eprintln!("  {s}");
    }
    for l in &r.latency {
        if l.n > 0 {
            eprintln!(
                "  latency {}: median {:.3} ms, p99 {:.3} ms ({} items)",
                l.stage,
                l.median_s * 1e3,
                l.p99_s * 1e3,
                l.n
            );
        }
    }
}

/// SIGINT and SIGTERM set the returned flag to the signal's number (the run then ends cleanly);
/// a second one ends the process at once with status 128 + its number.
fn on_signals() -> Result<Arc<AtomicUsize>> {
    use signal_hook::consts::{SIGINT, SIGTERM};
    let which = Arc::new(AtomicUsize::new(0));
    let armed = Arc::new(AtomicBool::new(false));
    for sig in [SIGINT, SIGTERM] {
        signal_hook::flag::register_conditional_shutdown(sig, 128 + sig, armed.clone())
            .and_then(|_| signal_hook::flag::register(sig, armed.clone()))
            .and_then(|_| signal_hook::flag::register_usize(sig, which.clone(), sig as usize))
            .context("cannot install the SIGINT/SIGTERM handlers")?;
    }
    Ok(which)
}

fn signal_name(sig: usize) -> &'static str {
    match sig as i32 {
        signal_hook::consts::SIGINT => "SIGINT",
        signal_hook::consts::SIGTERM => "SIGTERM",
        _ => "a signal",
    }
}

/// An output file whose folder does not exist fails now, not at the end of the run.
fn check_folder(what: &str, path: &std::path::Path) -> Result<()> {
    let folder = path.parent().filter(|f| !f.as_os_str().is_empty()).unwrap_or(std::path::Path::new("."));
    if !folder.is_dir() {
        bail!("{what} {}: the folder {} does not exist", path.display(), folder.display());
    }
    Ok(())
}

pub fn run(a: RunArgs) -> Result<()> {
    let interrupt = on_signals()?;
    let mut config = load_config(a.config.as_ref())?;
    if let Some(p) = &a.features {
        check_folder("--features", p)?;
    }
    // The sinks first: a cue sink that cannot work fails before any sensor is opened.
    let patterns = config.patterns().map_err(anyhow::Error::msg)?;
    let mut sinks = Vec::new();
    for c in &a.cues {
        sinks.push(vcane_pipeline::sink::open(c, patterns, config.range_cue()).map_err(anyhow::Error::msg)?);
    }
    let opts = SourceOptions {
        calib: a.calib.clone(),
        rate_hz: a.rate_hz,
        keep_going: a.keep_going,
        wait_for_sensor: a.wait_for_sensor,
    };
    let mut source = vcane_pipeline::source::open(&a.source, &opts).map_err(anyhow::Error::msg)?;
    if let Some(p) = &a.pitch {
        source = Box::new(vcane_pipeline::source::WithPitch::open(source, p).map_err(anyhow::Error::msg)?);
    }
    if let Some(imu) = &a.imu {
        let mount = vcane_pipeline::imu::parse_mount(a.imu_mount.as_deref().unwrap_or(""))
            .map_err(anyhow::Error::msg)?;
        source =
            Box::new(vcane_pipeline::imu::WithImu::open(source, imu, mount).map_err(anyhow::Error::msg)?);
    }
    let noise_model =
        config.settle_noise(a.noise.as_deref(), source.default_noise()).map_err(anyhow::Error::msg)?;
    eprintln!("noise model: {noise_model}");
    let has_pitch = source.has_pitch();
    let (model, _) = config.model(has_pitch, has_pitch && source.has_accel());
    let why = match (config.tracker.model.as_str(), model) {
        ("auto", ModelKind::PitchAccel) => " (auto: the samples carry the pitch and the acceleration)",
        ("auto", ModelKind::KnownAngle) => " (auto: the samples carry the pitch)",
        ("auto", _) => " (auto: range only)",
        _ => "",
    };
    eprintln!("tracker: {}{why}", model.name());
    let ro = RunOptions {
        duration_s: a.duration_s,
        fault_timeout_s: a.fault_timeout_ms as f64 / 1000.0,
        wait_for_sensor: a.wait_for_sensor,
        record: a.record.clone(),
        source_name: a.source.clone(),
        queue: 64,
        noise_model: Some(noise_model),
        interrupt: Some(interrupt),
        features: a.features.clone(),
        keep_events: false,
    };
    let report = vcane_pipeline::run(source, sinks, &config, &ro);
    print_report(&report);
    if let Some(e) = &report.error {
        bail!("{e}");
    }
    if let Some(sig) = report.interrupted {
        if report.samples == 0 {
            return Err(Exit::interrupted(format!(
                "interrupted by {} before any sample arrived",
                signal_name(sig)
            )));
        }
        eprintln!("interrupted by {}: outputs complete", signal_name(sig));
    }
    if !report.faults.is_empty() && !a.wait_for_sensor {
        bail!("sensor fault: {} (use --wait-for-sensor to wait for it)", report.faults[0].1);
    }
    Ok(())
}

/// Replay a recorded session: feed its recorded inputs through the recorded configuration and
/// check that the same features and the same cue triggers come out (exit status 1 if not).
/// Cue sinks render the replayed cue track.
#[derive(Args)]
pub struct ReplayArgs {
    /// The session file.
    session: PathBuf,
    /// A cue sink (repeat for several), e.g. `wav:replay.wav`.
    #[arg(long = "cue", value_name = "SINK")]
    cues: Vec<String>,
    /// Write the replayed features and hazards here (JSON Lines, as `vcane detect` writes them).
    #[arg(long, value_name = "FILE.jsonl")]
    features: Option<PathBuf>,
}

pub fn replay(a: ReplayArgs) -> Result<()> {
    let s = read_session(&a.session).map_err(anyhow::Error::msg)?;
    if s.truncated {
        eprintln!("{}: cut short; replaying up to its last complete record", a.session.display());
    }
    let config: Config = serde_json::from_value(s.header.config.clone())
        .with_context(|| format!("{}: the header's config", a.session.display()))?;
    config.check().map_err(anyhow::Error::msg)?;
    // A run with an IMU had a pitch source even if the IMU never delivered (its faults say so).
    let has_pitch = s.records.iter().any(|r| {
        matches!(r, Record::Sample { pitch_rad: Some(_), .. })
            || matches!(r, Record::Fault { sensor: Some(s), .. } if Part::of(Some(s)) == Part::Imu)
    });
    let has_accel = has_pitch
        && s.records.iter().any(|r| {
            matches!(r, Record::Sample { accel_m_s2: Some(_), .. })
                || matches!(r, Record::Fault { sensor: Some(s), .. } if Part::of(Some(s)) == Part::Imu)
        });
    let (feats, cues, hazards) = vcane_pipeline::process_offline(&config, has_pitch, has_accel, &s.records)
        .map_err(anyhow::Error::msg)?;
    let rec_feats: Vec<_> = s
        .records
        .iter()
        .filter_map(|r| if let Record::Feature(f) = r { f.to_feature() } else { None })
        .collect();
    let rec_cues: Vec<(f64, String)> = s
        .records
        .iter()
        .filter_map(|r| if let Record::Cue { t_s, event } = r { Some((*t_s, event.clone())) } else { None })
        .collect();
    let got_cues: Vec<(f64, String)> =
        cues.iter().map(|(t, e)| (*t, vcane_io::actuator::pattern_name(*e).to_string())).collect();
    // Render the replay into the sinks.
    if !a.cues.is_empty() {
        let samples: Vec<_> = s
            .records
            .iter()
            .filter_map(|r| {
                if let Record::Sample { t_s, range_m, pitch_rad, accel_m_s2 } = r {
                    Some(vcane_core::RangeSample {
                        t_s: *t_s,
                        range_m: *range_m,
                        pitch_rad: *pitch_rad,
                        accel_m_s2: *accel_m_s2,
                    })
                } else {
                    None
                }
            })
            .collect();
        let patterns = config.patterns().map_err(anyhow::Error::msg)?;
        let mut sinks = Vec::new();
        for c in &a.cues {
            sinks.push(
                vcane_pipeline::sink::open(c, patterns, config.range_cue()).map_err(anyhow::Error::msg)?,
            );
        }
        let src = Box::new(vcane_pipeline::source::VecSource::new(samples, has_pitch));
        let r = vcane_pipeline::run(
            src,
            sinks,
            &config,
            &RunOptions { source_name: s.header.source.clone(), ..Default::default() },
        );
        for l in &r.sinks {
            eprintln!("  {l}");
        }
    }
    if let Some(p) = &a.features {
        vcane_io::atomic::write_atomic_with(p, |w| vcane_io::features::write_events(w, &feats, &hazards))?;
    }
    let same_features = feats.len() == rec_feats.len() && feats.iter().zip(&rec_feats).all(|(a, b)| a == b);
    let same_cues = got_cues.len() == rec_cues.len()
        && got_cues.iter().zip(&rec_cues).all(|(a, b)| (a.0 - b.0).abs() < 1e-9 && a.1 == b.1);
    let samples = s.records.iter().filter(|r| matches!(r, Record::Sample { .. })).count();
    println!(
        "{}: {} samples from {}; {} features ({} recorded), {} cue triggers ({} recorded)",
        a.session.display(),
        samples,
        s.header.source,
        feats.len(),
        rec_feats.len(),
        got_cues.len(),
        rec_cues.len()
    );
    if same_features && same_cues {
        println!("reproduced exactly");
        Ok(())
    } else {
        let mut out = std::io::stdout().lock();
        let _ = writeln!(out, "replay differs from the recording");
        bail!("replay differs from the recording")
    }
}

/// Print the processing configuration (tracker, cue mapping and patterns) with every default
/// written out, as TOML for `--config`.
#[derive(Args)]
pub struct ConfigArgs {
    /// Print every default.
    #[arg(long)]
    print_defaults: bool,
    /// Check a configuration file instead.
    #[arg(long, value_name = "FILE.toml")]
    check: Option<PathBuf>,
}

pub fn config(a: ConfigArgs) -> Result<()> {
    if let Some(p) = &a.check {
        load_config(Some(p))?;
        println!("{}: ok", p.display());
        return Ok(());
    }
    if a.print_defaults {
        print!("{}", Config::defaults_toml());
        return Ok(());
    }
    bail!("use --print-defaults or --check FILE.toml")
}
