//! Where the cues go. `SINK` on the command line: `wav:FILE`, `serial:PORT` (the vibration
//! board, see `vcane_io::actuator`), `terminal`, `none`, and `audio` (live sound through the
//! sound card, in builds with the `audio` feature).
//!
//! Every sink keeps its own replica of the cue engine and feeds it the same messages in the same
//! order, so all of them play the same cue track.
//!
//! Each sink runs supervised ([`crate::run`]): when one fails (its port closed, its disk full)
//! the failure is told at once, the other sinks play the fault cue, and the failed one is given
//! the messages it cannot play ([`Sink::skip`], to keep its cue engine in step) and tried again
//! ([`Sink::reopen`]) every [`crate::run::SINK_RETRY_S`]. What can be checked before the run (a
//! WAV's folder) is checked when the sink is opened.

use std::io::Write;
use std::path::Path;
use std::time::Instant;

use thiserror::Error;
use vcane_core::cue::{CueEngine, Event, Patterns, RangeCue};
use vcane_core::discover::Hazard;
use vcane_core::track::Feature;
use vcane_io::actuator::Encoder;
use vcane_io::wav::WavCue;

/// What the processing stage tells the sinks.
#[derive(Clone, Debug, PartialEq)]
pub enum Msg {
    /// A range reading (or no return).
    Range(Option<f64>),
    /// A feature was decided (its pattern is triggered by the `Trigger` that follows).
    Feature(Feature),
    /// A pattern starts.
    Trigger(Event),
    /// A hazard was told: its pattern, with its urgency, starts.
    Hazard(Hazard),
    /// The sensor stopped delivering.
    Fault(String),
    /// The sensor is back.
    Recovered,
    /// A cue sink failed (the others go on, and play the fault cue that follows).
    SinkFault {
        /// The sink, as named on the command line.
        sink: String,
        /// What happened.
        message: String,
    },
    /// A failed cue sink is back.
    SinkRecovered(String),
    /// The run is over.
    End,
}

/// The errors of opening and supervising sinks.
#[derive(Debug, Error)]
pub enum SinkError {
    /// A WAV file's folder does not exist (found when the sink is opened, before the run).
    #[error("cue sink wav:{path}: the folder {folder} does not exist")]
    MissingFolder {
        /// The WAV file, as given.
        path: String,
        /// Its folder.
        folder: String,
    },
    /// A WAV file's path names a folder.
    #[error("cue sink wav:{path}: is a folder, not a file")]
    IsAFolder {
        /// The path, as given.
        path: String,
    },
    /// A WAV whose writing failed cannot be resumed (its audio would no longer match its times).
    #[error("{path}: a WAV cannot be resumed after a failed write")]
    CannotResume {
        /// The WAV file.
        path: String,
    },
    /// A sink's port is not open (it failed and was not reopened yet).
    #[error("{path}: the port is closed since it failed")]
    NotOpen {
        /// The port.
        path: String,
    },
    /// The cue track's WAV cannot be written.
    #[error(transparent)]
    Wav(#[from] vcane_io::wav::WavError),
    /// A port cannot be opened (the error says which and why).
    #[error(transparent)]
    Port(#[from] crate::source::SourceError),
    /// A write to a device failed.
    #[error("{path}: cannot write to {what}: {source}")]
    Write {
        /// The device (a port path, or stderr).
        path: String,
        /// What it is ("the vibration board", "the terminal").
        what: &'static str,
        /// Why.
        source: std::io::Error,
    },
    /// A sink name this vcane does not know.
    #[error("cue sink {spec:?}: use wav:FILE, audio, serial:PORT, terminal or none")]
    Unknown {
        /// The name, as given.
        spec: String,
    },
    /// Live sound is not available or failed.
    #[error("cue sink audio: {0}")]
    Audio(String),
}

/// A message with its time on the sample clock and when it left the processing stage.
#[derive(Clone, Debug)]
pub struct Timed {
    /// Sample-clock time, seconds.
    pub t_s: f64,
    /// Wall-clock time it was sent.
    pub sent: Instant,
    /// The message.
    pub msg: Msg,
}

/// A cue sink.
pub trait Sink: Send {
    /// The sink as named on the command line (`serial:/dev/ttyACM0`), for messages and records.
    fn name(&self) -> String;
    /// Handle a message.
    fn handle(&mut self, m: &Timed) -> Result<(), SinkError>;
    /// Called about every 50 ms when no message came (heartbeats, live displays).
    fn idle(&mut self) -> Result<(), SinkError> {
        Ok(())
    }
    /// A message that came while the sink was failed: keep the state in step, write nothing.
    fn skip(&mut self, m: &Timed) {
        let _ = m;
    }
    /// Try to bring a failed sink back (reopen its device); `Ok` when it can play again.
    fn reopen(&mut self) -> Result<(), SinkError> {
        Ok(())
    }
    /// Close; a line for the summary.
    fn finish(self: Box<Self>) -> Result<String, SinkError>;
}

fn apply(engine: &mut CueEngine, m: &Timed) {
    match &m.msg {
        Msg::Range(r) => engine.range(m.t_s, *r),
        Msg::Trigger(e) => engine.trigger(m.t_s, *e),
        Msg::Hazard(h) => engine.hazard(m.t_s, h),
        _ => {}
    }
}

/// The cue track rendered as audio.
pub struct WavSink {
    engine: CueEngine,
    wav: Option<WavCue>,
    path: String,
    last_t: f64,
}

impl WavSink {
    /// A WAV file at 22.05 kHz; its folder must exist (checked now, not at the first write).
    pub fn new(path: &Path, patterns: Patterns, range: RangeCue) -> Result<Self, SinkError> {
        let folder = path.parent().filter(|f| !f.as_os_str().is_empty()).unwrap_or(Path::new("."));
        if !folder.is_dir() {
            let (path, folder) = (path.display().to_string(), folder.display().to_string());
            return Err(SinkError::MissingFolder { path, folder });
        }
        if path.is_dir() {
            return Err(SinkError::IsAFolder { path: path.display().to_string() });
        }
        Ok(WavSink {
            engine: CueEngine::new(patterns, range),
            wav: None,
            path: path.display().to_string(),
            last_t: 0.0,
        })
    }
}

impl Sink for WavSink {
    fn name(&self) -> String {
        format!("wav:{}", self.path)
    }
    fn skip(&mut self, m: &Timed) {
        apply(&mut self.engine, m);
    }
    fn reopen(&mut self) -> Result<(), SinkError> {
        Err(SinkError::CannotResume { path: self.path.clone() })
    }
    fn handle(&mut self, m: &Timed) -> Result<(), SinkError> {
        if self.wav.is_none() {
            self.wav = Some(WavCue::create(Path::new(&self.path), 22_050, m.t_s)?);
        }
        let wav = self.wav.as_mut().unwrap_or_else(|| unreachable!());
        let end = if m.msg == Msg::End { m.t_s + 0.6 } else { m.t_s };
        wav.render_until(end, &mut self.engine)?;
        self.last_t = end;
        apply(&mut self.engine, m);
        Ok(())
    }
    fn finish(self: Box<Self>) -> Result<String, SinkError> {
        match self.wav {
            Some(w) => {
                let n = w.samples();
                w.finish()?;
                Ok(format!("wav {}: {:.2} s of cue track", self.path, n as f64 / 22_050.0))
            }
            None => Ok(format!("wav {}: nothing to write", self.path)),
        }
    }
}

/// The vibration board on a serial port.
pub struct SerialSink {
    engine: CueEngine,
    port: Option<Box<dyn serialport::SerialPort>>,
    enc: Encoder,
    path: String,
    lines: u64,
    start: Instant,
    last_t: f64,
}

impl SerialSink {
    /// Open the board's port (115200 8N1).
    pub fn open(path: &str, patterns: Patterns, range: RangeCue) -> Result<Self, SinkError> {
        let port = crate::source::open_port(path, 115_200).map_err(SinkError::Port)?;
        Ok(SerialSink {
            engine: CueEngine::new(patterns, range),
            port: Some(port),
            enc: Encoder::default(),
            path: path.to_string(),
            lines: 0,
            start: Instant::now(),
            last_t: 0.0,
        })
    }

    fn send(&mut self, t_s: f64) -> Result<(), SinkError> {
        let cmd = self.engine.command(t_s);
        for l in self.enc.lines(self.start.elapsed().as_secs_f64(), &cmd) {
            self.write_line(&format!("{l}\n"))?;
            self.lines += 1;
        }
        Ok(())
    }

    /// Write a line; a port that fails is closed (to be reopened by [`Sink::reopen`]).
    fn write_line(&mut self, line: &str) -> Result<(), SinkError> {
        let port = self.port.as_mut().ok_or_else(|| SinkError::NotOpen { path: self.path.clone() })?;
        if let Err(source) = port.write_all(line.as_bytes()) {
            self.port = None;
            return Err(SinkError::Write { path: self.path.clone(), what: "the vibration board", source });
        }
        Ok(())
    }
}

impl Sink for SerialSink {
    fn handle(&mut self, m: &Timed) -> Result<(), SinkError> {
        apply(&mut self.engine, m);
        self.last_t = m.t_s;
        if m.msg == Msg::End {
            // Motor off on the way out.
            self.engine.range(m.t_s, None);
            return self.write_line("I 0\n");
        }
        self.send(m.t_s)
    }
    fn name(&self) -> String {
        format!("serial:{}", self.path)
    }
    fn skip(&mut self, m: &Timed) {
        apply(&mut self.engine, m);
        self.last_t = m.t_s;
    }
    fn reopen(&mut self) -> Result<(), SinkError> {
        self.port = Some(crate::source::open_port(&self.path, 115_200).map_err(SinkError::Port)?);
        self.enc = Encoder::default(); // hello and the whole state again
        Ok(())
    }
    fn idle(&mut self) -> Result<(), SinkError> {
        let t = self.last_t;
        self.send(t)
    }
    fn finish(self: Box<Self>) -> Result<String, SinkError> {
        Ok(format!("serial {}: {} protocol lines", self.path, self.lines))
    }
}

/// A live view on the terminal (stderr): range bar, features, sensor state.
pub struct TerminalSink {
    last_draw: Option<Instant>,
    features: u64,
    hazards: u64,
}

/// A hazard for people: "step up 15 cm at 1.8 m", "stairs down 4 x 17 cm at 2.1 m" (and, seen
/// again, on how many sweeps).
pub fn describe(h: &Hazard) -> String {
    let what = h.class.name().replace('_', " ");
    let size = match (h.steps, h.height_m, h.slope_rad) {
        (Some(n), Some(r), _) => format!(" {n} x {:.0} cm", 100.0 * r.abs()),
        (None, Some(r), _) => format!(" {:.0} cm", 100.0 * r.abs()),
        (_, None, Some(s)) => format!(" {:.1} deg", s.abs().to_degrees()),
        _ => String::new(),
    };
    let again = if h.sightings > 1 { format!(", seen on {} sweeps", h.sightings) } else { String::new() };
    format!("{what}{size} at {:.1} m (confidence {:.2}{again})", h.distance_m, h.confidence)
}

impl TerminalSink {
    /// A terminal view.
    pub fn new() -> Self {
        TerminalSink { last_draw: None, features: 0, hazards: 0 }
    }
}

impl Default for TerminalSink {
    fn default() -> Self {
        Self::new()
    }
}

impl Sink for TerminalSink {
    fn name(&self) -> String {
        "terminal".into()
    }
    fn handle(&mut self, m: &Timed) -> Result<(), SinkError> {
        let mut err = std::io::stderr().lock();
        let w =
            |source: std::io::Error| SinkError::Write { path: "stderr".into(), what: "the terminal", source };
        match &m.msg {
            Msg::Range(r) => {
                if self.last_draw.is_none_or(|t| t.elapsed().as_millis() >= 100) {
                    self.last_draw = Some(Instant::now());
                    let line = match r {
                        Some(r) => {
                            let n = ((4.0 - r.min(4.0)) / 4.0 * 40.0).round() as usize;
                            format!("{:7.2} s  {:5.2} m  |{:<40}|", m.t_s, r, "#".repeat(n))
                        }
                        None => format!("{:7.2} s   ---    |{:<40}| no return", m.t_s, ""),
                    };
                    write!(err, "\r{line}").map_err(w)?;
                }
            }
            Msg::Feature(f) => {
                self.features += 1;
                writeln!(
                    err,
                    "\r{:7.2} s  FEATURE {} at {:.2} m (was {:.2} m)",
                    f.decided_t_s,
                    f.kind.name(),
                    f.range_after_m,
                    f.range_before_m
                )
                .map_err(w)?;
            }
            Msg::Hazard(h) => {
                self.hazards += 1;
                writeln!(err, "\r{:7.2} s  HAZARD {}", h.decided_t_s, describe(h)).map_err(w)?;
            }
            Msg::Fault(s) => writeln!(err, "\r{:7.2} s  SENSOR FAULT: {s}", m.t_s).map_err(w)?,
            Msg::Recovered => writeln!(err, "\r{:7.2} s  sensor back", m.t_s).map_err(w)?,
            Msg::SinkFault { sink, message } => {
                writeln!(err, "\r{:7.2} s  CUE SINK FAULT: {sink}: {message}", m.t_s).map_err(w)?
            }
            Msg::SinkRecovered(sink) => {
                writeln!(err, "\r{:7.2} s  cue sink {sink} back", m.t_s).map_err(w)?
            }
            Msg::End => writeln!(err).map_err(w)?,
            Msg::Trigger(_) => {}
        }
        Ok(())
    }
    fn finish(self: Box<Self>) -> Result<String, SinkError> {
        Ok(format!("terminal: {} features and {} hazards shown", self.features, self.hazards))
    }
}

/// Discards everything.
pub struct NoneSink;

impl Sink for NoneSink {
    fn name(&self) -> String {
        "none".into()
    }
    fn handle(&mut self, _: &Timed) -> Result<(), SinkError> {
        Ok(())
    }
    fn finish(self: Box<Self>) -> Result<String, SinkError> {
        Ok(String::new())
    }
}

/// Build the sink named by `spec`.
pub fn open(spec: &str, patterns: Patterns, range: RangeCue) -> Result<Box<dyn Sink>, SinkError> {
    let (kind, arg) = spec.split_once(':').unwrap_or((spec, ""));
    Ok(match kind {
        "wav" if !arg.is_empty() => Box::new(WavSink::new(Path::new(arg), patterns, range)?),
        "serial" if !arg.is_empty() => Box::new(SerialSink::open(arg, patterns, range)?),
        "terminal" => Box::new(TerminalSink::new()),
        "none" => Box::new(NoneSink),
        #[cfg(feature = "audio")]
        "audio" => Box::new(audio::AudioSink::open(patterns, range)?),
        #[cfg(not(feature = "audio"))]
        "audio" => {
            return Err(SinkError::Audio(
                "this vcane was built without live sound; rebuild with `--features audio` \
                 (needs libasound2-dev), or use wav:FILE"
                    .into(),
            ));
        }
        _ => return Err(SinkError::Unknown { spec: spec.into() }),
    })
}

/// Live sound through the sound card (cpal). The stream lives on its own thread (a cpal stream
/// may not move between threads); the cue engine is shared with the audio callback, which plays
/// the cue at the sample-clock time that corresponds to now.
#[cfg(feature = "audio")]
mod audio {
    use std::sync::atomic::{AtomicBool, Ordering};
    use std::sync::{Arc, Mutex, mpsc};
    use std::time::{Duration, Instant};

    use cpal::traits::{DeviceTrait, HostTrait, StreamTrait};
    use vcane_core::cue::{CueEngine, Patterns, RangeCue};

    use super::{Msg, Sink, SinkError, Timed, apply};

    struct Shared {
        engine: CueEngine,
        clock: Option<(f64, Instant)>, // (sample time, wall time) of the latest message
    }

    pub struct AudioSink {
        shared: Arc<Mutex<Shared>>,
        stop: Arc<AtomicBool>,
        thread: Option<std::thread::JoinHandle<()>>,
        rate: u32,
    }

    impl AudioSink {
        pub fn open(patterns: Patterns, range: RangeCue) -> Result<Self, SinkError> {
            let shared =
                Arc::new(Mutex::new(Shared { engine: CueEngine::new(patterns, range), clock: None }));
            let stop = Arc::new(AtomicBool::new(false));
            let (tx, rx) = mpsc::channel::<Result<u32, String>>();
            let (sh, st) = (shared.clone(), stop.clone());
            let thread = std::thread::spawn(move || {
                let host = cpal::default_host();
                let Some(dev) = host.default_output_device() else {
                    let _ = tx.send(Err("no sound output device".to_string()));
                    return;
                };
                let cfg = match dev.default_output_config() {
                    Ok(c) => c,
                    Err(e) => {
                        let _ = tx.send(Err(e.to_string()));
                        return;
                    }
                };
                let channels = cfg.channels() as usize;
                let cfg: cpal::StreamConfig = cfg.into();
                let rate = cfg.sample_rate;
                let dt = 1.0 / rate as f64;
                let mut phase = 0.0f64;
                let stream = dev.build_output_stream(
                    cfg,
                    move |data: &mut [f32], _: &cpal::OutputCallbackInfo| {
                        let mut g = match sh.lock() {
                            Ok(g) => g,
                            Err(e) => e.into_inner(),
                        };
                        let Some((t0, w0)) = g.clock else {
                            data.fill(0.0);
                            return;
                        };
                        let start = t0 + w0.elapsed().as_secs_f64();
                        for (k, frame) in data.chunks_mut(channels).enumerate() {
                            let c = g.engine.command(start + k as f64 * dt);
                            phase = (phase + c.tone_hz * dt).fract();
                            let v = if c.tone_hz > 0.0 {
                                (c.intensity * (std::f64::consts::TAU * phase).sin() * 0.5) as f32
                            } else {
                                0.0
                            };
                            frame.fill(v);
                        }
                    },
                    |e| eprintln!("audio: {e}"),
                    None,
                );
                let stream = match stream {
                    Ok(s) => s,
                    Err(e) => {
                        let _ = tx.send(Err(e.to_string()));
                        return;
                    }
                };
                if let Err(e) = stream.play() {
                    let _ = tx.send(Err(e.to_string()));
                    return;
                }
                let _ = tx.send(Ok(rate));
                while !st.load(Ordering::Relaxed) {
                    std::thread::sleep(Duration::from_millis(20));
                }
            });
            let rate = rx
                .recv()
                .map_err(|_| SinkError::Audio("the audio thread failed".into()))?
                .map_err(SinkError::Audio)?;
            Ok(AudioSink { shared, stop, thread: Some(thread), rate })
        }
    }

    impl Sink for AudioSink {
        fn name(&self) -> String {
            "audio".into()
        }
        fn handle(&mut self, m: &Timed) -> Result<(), SinkError> {
            let mut g = self.shared.lock().map_err(|_| SinkError::Audio("its state was poisoned".into()))?;
            g.clock = Some((m.t_s, Instant::now()));
            apply(&mut g.engine, m);
            if m.msg == Msg::End {
                g.engine.range(m.t_s, None);
            }
            Ok(())
        }
        fn finish(mut self: Box<Self>) -> Result<String, SinkError> {
            // Let the last pattern play out.
            std::thread::sleep(Duration::from_millis(600));
            self.stop.store(true, Ordering::Relaxed);
            if let Some(t) = self.thread.take() {
                let _ = t.join();
            }
            Ok(format!("audio: played at {} Hz", self.rate))
        }
    }
}
