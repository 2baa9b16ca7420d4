//! Where the cues go. `SINK` on the command line: `wav:FILE`, `serial:PORT` (the vibration
//! board, see `vcane_io::actuator`), `terminal`, `none` (and `audio`, live sound, in builds with
//! the `audio` feature).
//!
//! Every sink keeps its own replica of the cue engine and feeds it the same messages in the same
//! order, so all of them play the same cue track.

use std::io::Write;
use std::path::Path;
use std::time::Instant;

use vcane_core::cue::{CueEngine, Event, Patterns, RangeCue};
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
    /// The sensor stopped delivering.
    Fault(String),
    /// The sensor is back.
    Recovered,
    /// The run is over.
    End,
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
    /// Handle a message.
    fn handle(&mut self, m: &Timed) -> Result<(), String>;
    /// Called about every 50 ms when no message came (heartbeats, live displays).
    fn idle(&mut self) -> Result<(), String> {
        Ok(())
    }
    /// Close; a line for the summary.
    fn finish(self: Box<Self>) -> Result<String, String>;
}

fn apply(engine: &mut CueEngine, m: &Timed) {
    match &m.msg {
        Msg::Range(r) => engine.range(m.t_s, *r),
        Msg::Trigger(e) => engine.trigger(m.t_s, *e),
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
    /// A WAV file at 22.05 kHz.
    pub fn new(path: &Path, patterns: Patterns, range: RangeCue) -> Result<Self, String> {
        Ok(WavSink {
            engine: CueEngine::new(patterns, range),
            wav: None,
            path: path.display().to_string(),
            last_t: 0.0,
        })
    }
}

impl Sink for WavSink {
    fn handle(&mut self, m: &Timed) -> Result<(), String> {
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
    fn finish(self: Box<Self>) -> Result<String, String> {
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
    port: Box<dyn serialport::SerialPort>,
    enc: Encoder,
    path: String,
    lines: u64,
    start: Instant,
    last_t: f64,
}

impl SerialSink {
    /// Open the board's port (115200 8N1).
    pub fn open(path: &str, patterns: Patterns, range: RangeCue) -> Result<Self, String> {
        let port = crate::source::open_port(path, 115_200)?;
        Ok(SerialSink {
            engine: CueEngine::new(patterns, range),
            port,
            enc: Encoder::default(),
            path: path.to_string(),
            lines: 0,
            start: Instant::now(),
            last_t: 0.0,
        })
    }

    fn send(&mut self, t_s: f64) -> Result<(), String> {
        let cmd = self.engine.command(t_s);
        for l in self.enc.lines(self.start.elapsed().as_secs_f64(), &cmd) {
            self.port
                .write_all(format!("{l}\n").as_bytes())
                .map_err(|e| format!("{}: cannot write to the vibration board: {e}", self.path))?;
            self.lines += 1;
        }
        Ok(())
    }
}

impl Sink for SerialSink {
    fn handle(&mut self, m: &Timed) -> Result<(), String> {
        apply(&mut self.engine, m);
        self.last_t = m.t_s;
        if m.msg == Msg::End {
            // Motor off on the way out.
            self.engine.range(m.t_s, None);
            self.port.write_all(b"I 0\n").map_err(|e| format!("{}: {e}", self.path))?;
            return Ok(());
        }
        self.send(m.t_s)
    }
    fn idle(&mut self) -> Result<(), String> {
        let t = self.last_t;
        self.send(t)
    }
    fn finish(self: Box<Self>) -> Result<String, String> {
        Ok(format!("serial {}: {} protocol lines", self.path, self.lines))
    }
}

/// A live view on the terminal (stderr): range bar, features, sensor state.
pub struct TerminalSink {
    last_draw: Option<Instant>,
    features: u64,
}

impl TerminalSink {
    /// A terminal view.
    pub fn new() -> Self {
        TerminalSink { last_draw: None, features: 0 }
    }
}

impl Default for TerminalSink {
    fn default() -> Self {
        Self::new()
    }
}

impl Sink for TerminalSink {
    fn handle(&mut self, m: &Timed) -> Result<(), String> {
        let mut err = std::io::stderr().lock();
        let w = |e: std::io::Error| e.to_string();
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
            Msg::Fault(s) => writeln!(err, "\r{:7.2} s  SENSOR FAULT: {s}", m.t_s).map_err(w)?,
            Msg::Recovered => writeln!(err, "\r{:7.2} s  sensor back", m.t_s).map_err(w)?,
            Msg::End => writeln!(err).map_err(w)?,
            Msg::Trigger(_) => {}
        }
        Ok(())
    }
    fn finish(self: Box<Self>) -> Result<String, String> {
        Ok(format!("terminal: {} features shown", self.features))
    }
}

/// Discards everything.
pub struct NoneSink;

impl Sink for NoneSink {
    fn handle(&mut self, _: &Timed) -> Result<(), String> {
        Ok(())
    }
    fn finish(self: Box<Self>) -> Result<String, String> {
        Ok(String::new())
    }
}

/// Build the sink named by `spec`.
pub fn open(spec: &str, patterns: Patterns, range: RangeCue) -> Result<Box<dyn Sink>, String> {
    let (kind, arg) = spec.split_once(':').unwrap_or((spec, ""));
    Ok(match kind {
        "wav" if !arg.is_empty() => Box::new(WavSink::new(Path::new(arg), patterns, range)?),
        "serial" if !arg.is_empty() => Box::new(SerialSink::open(arg, patterns, range)?),
        "terminal" => Box::new(TerminalSink::new()),
        "none" => Box::new(NoneSink),
        "audio" => {
            return Err(
                "cue sink audio: this vcane was built without live sound (the `audio` feature); use wav:FILE"
                    .into(),
            );
        }
        _ => return Err(format!("cue sink {spec:?}: use wav:FILE, audio, serial:PORT, terminal or none")),
    })
}
