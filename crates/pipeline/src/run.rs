//! The live pipeline: the source on its own thread, tracking and cues on another, each sink on
//! its own, joined by queues. The queue from the source is bounded: when processing falls behind
//! a live sensor, the *oldest* samples are dropped (and counted), never the cues. A live sensor
//! that stops delivering raises the fault cue within `fault_timeout_s`, then the run ends or
//! waits for it, as asked. Every run can record its inputs and outputs to a session file.
//!
//! Every sink is supervised: when one fails (a write error: its port closed, its disk full) the
//! processing stage says so on stderr at once, naming the sink and the error, records a `fault`
//! with `"sensor":"sink:NAME"` and a fault `cue`, and the other sinks play the fault cue; the
//! failed sink is tried again ([`crate::sink::Sink::reopen`]) every [`SINK_RETRY_S`], and when
//! it plays again a `recovered` record and a stderr line say so. A sink still failed at the end
//! makes the run end with an error.
//!
//! A run can be interrupted ([`RunOptions::interrupt`], set by the binary's SIGINT and SIGTERM
//! handlers): the source is stopped, what it had queued is processed, and the run ends as at the
//! end of its source: the sinks finish (a WAV is completed and moved into place), the session
//! gets its `end` record, the report comes back.

use std::collections::VecDeque;
use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::sync::mpsc;
use std::sync::{Arc, Condvar, Mutex};
use std::time::{Duration, Instant};

use vcane_core::RangeSample;
use vcane_core::cue::Event;
use vcane_core::track::Feature;
use vcane_io::features::{FeatureRecord, HazardRecord};
use vcane_io::session::{Header, Part, Record, SessionWriter};

use crate::config::Config;
use crate::latency::Histogram;
use crate::sink::{Msg, Sink, Timed};
use crate::source::{Source, Step};

/// How often a failed sink is tried again, seconds.
pub const SINK_RETRY_S: f64 = 0.5;

/// Run options.
#[derive(Clone, Debug)]
pub struct RunOptions {
    /// Stop after this long (sample clock), seconds.
    pub duration_s: Option<f64>,
    /// A live sensor silent this long is a fault, seconds.
    pub fault_timeout_s: f64,
    /// After a fault, wait for the sensor instead of ending.
    pub wait_for_sensor: bool,
    /// Record the session here.
    pub record: Option<PathBuf>,
    /// The source, as given (for the recording's header).
    pub source_name: String,
    /// Capacity of the source queue.
    pub queue: usize,
    /// Which noise model the tracker uses and why ([`Config::settle_noise`]), for the header.
    pub noise_model: Option<String>,
    /// Set to a non-zero value (the signal's number) to end the run cleanly.
    pub interrupt: Option<Arc<AtomicUsize>>,
    /// Stream the decided features here (JSON Lines), a line as each is decided; the file
    /// appears complete at the end of the run (also an interrupted one).
    pub features: Option<PathBuf>,
    /// Keep every feature and hazard in [`RunReport::features`] and [`RunReport::hazards`] (a
    /// bounded run, such as the demo's). Off, a live run's memory does not grow with its length.
    pub keep_events: bool,
}

impl Default for RunOptions {
    fn default() -> Self {
        RunOptions {
            duration_s: None,
            fault_timeout_s: 0.2,
            wait_for_sensor: false,
            record: None,
            source_name: String::new(),
            queue: 64,
            noise_model: None,
            interrupt: None,
            features: None,
            keep_events: false,
        }
    }
}

/// Latency of a stage.
#[derive(Clone, Debug, PartialEq)]
pub struct Latency {
    /// Stage name.
    pub stage: String,
    /// Median, seconds.
    pub median_s: f64,
    /// 99th percentile, seconds.
    pub p99_s: f64,
    /// Items measured.
    pub n: usize,
}

/// A cue sink's failure during a run.
#[derive(Clone, Debug, PartialEq)]
pub struct SinkFault {
    /// The sink, as named on the command line.
    pub sink: String,
    /// When it failed (sample clock), seconds.
    pub t_s: f64,
    /// What happened.
    pub message: String,
    /// When it played again, if it did (sample clock), seconds.
    pub recovered_t_s: Option<f64>,
}

/// What a run did.
#[derive(Clone, Debug, Default)]
pub struct RunReport {
    /// Samples processed.
    pub samples: u64,
    /// Samples dropped because processing fell behind.
    pub dropped: u64,
    /// Features decided.
    pub feature_count: u64,
    /// Hazards told (a refinement of one is told again with its id).
    pub hazard_count: u64,
    /// The features decided, with [`RunOptions::keep_events`].
    pub features: Vec<Feature>,
    /// The hazards told, with [`RunOptions::keep_events`].
    pub hazards: Vec<vcane_core::discover::Hazard>,
    /// Faults raised (the range source stopped delivering).
    pub faults: Vec<(f64, String)>,
    /// Pointing-angle faults (an IMU stalled or garbled; the run went on without the angle).
    pub pitch_faults: Vec<(f64, String)>,
    /// Cue sinks that failed (the run went on with the others).
    pub sink_faults: Vec<SinkFault>,
    /// Per-stage latency.
    pub latency: Vec<Latency>,
    /// The source's account.
    pub source: String,
    /// The sinks' accounts.
    pub sinks: Vec<String>,
    /// Warnings from the source.
    pub warnings: Vec<String>,
    /// Why the run ended with an error, if it did.
    pub error: Option<String>,
    /// The value of [`RunOptions::interrupt`] (the signal) that ended the run, if one did.
    pub interrupted: Option<usize>,
}

/// Records the recorder may hold while the disk is slow (about 20 s of a 100 Hz run's samples).
const RECORDER_QUEUE: usize = 4096;

/// The session's writer on its own thread: a disk that stalls for a moment (a write held up by
/// other programs' writeback) does not hold up the processing. Beyond [`RECORDER_QUEUE`]
/// records the processing waits: a record is never dropped.
struct Recorder {
    tx: Option<mpsc::SyncSender<Record>>,
    thread: Option<std::thread::JoinHandle<Result<(), vcane_io::session::SessionError>>>,
}

impl Recorder {
    fn start(mut w: SessionWriter) -> Recorder {
        let (tx, rx) = mpsc::sync_channel::<Record>(RECORDER_QUEUE);
        let thread = std::thread::spawn(move || {
            for r in rx {
                w.write(&r)?;
            }
            Ok(())
        });
        Recorder { tx: Some(tx), thread: Some(thread) }
    }

    /// Queue a record (a writer that failed is told by [`Recorder::finish`]).
    fn write(&self, r: Record) {
        if let Some(tx) = &self.tx {
            let _ = tx.send(r);
        }
    }

    /// Write what is queued; the first write error, if any.
    fn finish(mut self) -> Result<(), String> {
        drop(self.tx.take());
        match self.thread.take().map(|t| t.join()) {
            Some(Ok(Err(e))) => Err(e.to_string()),
            Some(Err(_)) => Err("the session recorder's thread panicked".into()),
            _ => Ok(()),
        }
    }
}

/// What goes through the queue: samples, and the pointing angle's faults in their place
/// between the samples.
#[derive(Debug)]
enum Item {
    Sample(RangeSample),
    PitchFault(f64, String),
    PitchRecovered(f64),
    Exposure { t_s: f64, exposure: vcane_core::exposure::Exposure, applied: bool },
}

/// The queue's contents: items with their arrival, whether the source is done, and how many
/// samples were dropped.
struct QueueState {
    items: VecDeque<(Item, Instant)>,
    closed: bool,
    dropped: u64,
}

/// The bounded queue from the source.
struct Queue {
    items: Mutex<QueueState>,
    cv: Condvar,
    cap: usize,
}

impl Queue {
    fn push(&self, s: Item, drop_oldest: bool) {
        let mut g = self.items.lock().unwrap_or_else(|e| e.into_inner());
        while g.items.len() >= self.cap {
            if drop_oldest {
                // The oldest sample goes; fault events are never dropped.
                match g.items.iter().position(|x| matches!(x.0, Item::Sample(_))) {
                    Some(i) => {
                        g.items.remove(i);
                        g.dropped += 1;
                    }
                    None => break,
                }
            } else {
                g = self.cv.wait(g).unwrap_or_else(|e| e.into_inner());
            }
        }
        g.items.push_back((s, Instant::now()));
        self.cv.notify_all();
    }
    fn close(&self) {
        self.items.lock().unwrap_or_else(|e| e.into_inner()).closed = true;
        self.cv.notify_all();
    }
    /// An item, `Ok(None)` on timeout, `Err(())` when closed and empty.
    fn pop(&self, timeout: Duration) -> Result<Option<(Item, Instant)>, ()> {
        let mut g = self.items.lock().unwrap_or_else(|e| e.into_inner());
        let deadline = Instant::now() + timeout;
        loop {
            if let Some(x) = g.items.pop_front() {
                self.cv.notify_all();
                return Ok(Some(x));
            }
            if g.closed {
                return Err(());
            }
            let now = Instant::now();
            if now >= deadline {
                return Ok(None);
            }
            g = self.cv.wait_timeout(g, deadline - now).unwrap_or_else(|e| e.into_inner()).0;
        }
    }
}

fn latency(stage: &str, h: &Histogram) -> Latency {
    Latency {
        stage: stage.into(),
        median_s: h.quantile_s(0.5),
        p99_s: h.quantile_s(0.99),
        n: h.len() as usize,
    }
}

/// Replace the tracker by the configured one with or without the pointing angle and the
/// acceleration (a new track).
fn switch_tracker(
    tracker: &mut vcane_core::track::Tracker<vcane_core::track::AnyModel>,
    config: &Config,
    with_pitch: bool,
    with_accel: bool,
) -> Result<(), crate::config::ConfigError> {
    *tracker = config.tracker(with_pitch, with_accel)?;
    Ok(())
}

/// What a sink's thread tells the processing stage.
#[derive(Debug)]
enum SinkEvent {
    /// Sink `.0` failed with `.1`.
    Failed(usize, String),
    /// Sink `.0` plays again.
    Recovered(usize),
}

/// A sink on its thread: a failure is told at once; the failed sink keeps its state with the
/// messages it cannot play and is tried again every [`SINK_RETRY_S`].
struct Supervised {
    sink: Box<dyn Sink>,
    index: usize,
    events: mpsc::Sender<SinkEvent>,
    /// Since when (the last try) the sink is failed.
    failed: Option<Instant>,
    latency: Histogram,
}

impl Supervised {
    fn run(mut self, rx: mpsc::Receiver<Timed>) -> (Result<String, String>, Histogram) {
        loop {
            match rx.recv_timeout(Duration::from_millis(50)) {
                Ok(m) => {
                    self.deliver(&m);
                    if m.msg == Msg::End {
                        break;
                    }
                }
                Err(mpsc::RecvTimeoutError::Timeout) => self.tick(),
                Err(mpsc::RecvTimeoutError::Disconnected) => break,
            }
        }
        (self.sink.finish().map_err(|e| e.to_string()), self.latency)
    }

    fn deliver(&mut self, m: &Timed) {
        self.retry();
        if self.failed.is_some() {
            self.sink.skip(m);
            return;
        }
        match self.sink.handle(m) {
            Ok(()) => self.latency.add(m.sent.elapsed().as_secs_f64()),
            Err(e) => self.fail(e),
        }
    }

    fn tick(&mut self) {
        self.retry();
        if self.failed.is_none()
            && let Err(e) = self.sink.idle()
        {
            self.fail(e);
        }
    }

    fn fail(&mut self, e: crate::sink::SinkError) {
        self.failed = Some(Instant::now());
        let _ = self.events.send(SinkEvent::Failed(self.index, e.to_string()));
    }

    fn retry(&mut self) {
        if self.failed.is_none_or(|at| at.elapsed().as_secs_f64() < SINK_RETRY_S) {
            return;
        }
        match self.sink.reopen() {
            Ok(()) => {
                self.failed = None;
                let _ = self.events.send(SinkEvent::Recovered(self.index));
            }
            Err(_) => self.failed = Some(Instant::now()),
        }
    }
}

/// What the processing stage does about a sink's event at sample time `t`: the stderr line and
/// the report here; the records to write and the messages for the sinks returned.
fn sink_event(ev: SinkEvent, names: &[String], t: f64, report: &mut RunReport) -> (Vec<Record>, Vec<Msg>) {
    match ev {
        SinkEvent::Failed(i, message) => {
            let sink = names.get(i).cloned().unwrap_or_default();
            eprintln!(
                "cue sink {sink} failed: {message}; the other cues go on, trying it again every {:.0} ms",
                SINK_RETRY_S * 1000.0
            );
            report.sink_faults.push(SinkFault {
                sink: sink.clone(),
                t_s: t,
                message: message.clone(),
                recovered_t_s: None,
            });
            let recs = vec![
                Record::Fault {
                    t_s: t,
                    message: format!("cue sink {sink}: {message}"),
                    sensor: Some(format!("sink:{sink}")),
                },
                Record::Cue { t_s: t, event: event_name(Event::Fault).into() },
            ];
            (recs, vec![Msg::SinkFault { sink, message }, Msg::Trigger(Event::Fault)])
        }
        SinkEvent::Recovered(i) => {
            let sink = names.get(i).cloned().unwrap_or_default();
            eprintln!("cue sink {sink} is back");
            if let Some(f) = report.sink_faults.iter_mut().rev().find(|f| f.sink == sink) {
                f.recovered_t_s = Some(t);
            }
            let recs = vec![Record::Recovered { t_s: t, sensor: Some(format!("sink:{sink}")) }];
            (recs, vec![Msg::SinkRecovered(sink)])
        }
    }
}

/// Spawn each sink on its supervised thread; returns the senders, the threads, the sinks'
/// names and the receiver of their events.
#[allow(clippy::type_complexity)]
fn spawn_sinks(
    sinks: Vec<Box<dyn Sink>>,
) -> (
    Vec<mpsc::Sender<Timed>>,
    Vec<std::thread::JoinHandle<(Result<String, String>, Histogram)>>,
    Vec<String>,
    mpsc::Receiver<SinkEvent>,
) {
    let (ev_tx, ev_rx) = mpsc::channel();
    let (mut txs, mut threads, mut names) = (Vec::new(), Vec::new(), Vec::new());
    for (index, sink) in sinks.into_iter().enumerate() {
        let (tx, rx) = mpsc::channel::<Timed>();
        names.push(sink.name());
        let s =
            Supervised { sink, index, events: ev_tx.clone(), failed: None, latency: Histogram::default() };
        txs.push(tx);
        threads.push(std::thread::spawn(move || s.run(rx)));
    }
    (txs, threads, names, ev_rx)
}

fn event_name(e: Event) -> &'static str {
    vcane_io::actuator::pattern_name(e)
}

/// A hazard's line in the features file, beside the features (as `vcane detect` writes them).
fn write_hazard(
    out: &mut Option<vcane_io::atomic::AtomicFile>,
    h: &vcane_core::discover::Hazard,
    report: &mut RunReport,
) {
    if let Some(out) = out.as_mut()
        && let Err(e) = vcane_io::features::write_hazard_line(out.writer(), h)
    {
        report.error.get_or_insert(format!("cannot write the features: {e}"));
    }
}

/// Features, cue triggers `(time, event)` and hazards told of an offline run.
pub type Outputs = (Vec<Feature>, Vec<(f64, Event)>, Vec<vcane_core::discover::Hazard>);

/// The processing stage alone, offline: what `vcane replay` and the tests run. Feeds samples
/// (and faults, with their sample-clock times) through the tracker and the hazard finder and
/// returns the features, the cue triggers and the hazards told, in order.
pub fn process_offline(
    config: &Config,
    has_pitch: bool,
    has_accel: bool,
    inputs: &[Record],
) -> Result<Outputs, crate::config::ConfigError> {
    let mut tracker = config.tracker(has_pitch, has_accel)?;
    let mut finder = config.hazard_finder()?;
    let (mut feats, mut cues, mut hazards) = (Vec::new(), Vec::new(), Vec::new());
    let mut last_t: Option<f64> = None;
    for r in inputs {
        match r {
            // A cue sink failed: the others played the fault cue; tracking went on.
            Record::Fault { t_s, sensor: Some(s), .. } if matches!(Part::of(Some(s)), Part::Sink(_)) => {
                cues.push((*t_s, Event::Fault))
            }
            Record::Recovered { sensor: Some(s), .. } if matches!(Part::of(Some(s)), Part::Sink(_)) => {}
            // The pointing angle lost and back: the live run switched trackers there.
            Record::Fault { t_s, sensor: Some(_), .. } => {
                cues.push((*t_s, Event::Fault));
                if has_pitch {
                    tracker = config.tracker(false, false)?;
                }
            }
            Record::Recovered { sensor: Some(_), .. } if has_pitch => {
                tracker = config.tracker(true, has_accel)?
            }
            Record::Sample { t_s, range_m, pitch_rad, accel_m_s2 } => {
                last_t = Some(*t_s);
                let s = RangeSample {
                    t_s: *t_s,
                    range_m: *range_m,
                    pitch_rad: if has_pitch { *pitch_rad } else { None },
                    accel_m_s2: if has_pitch { *accel_m_s2 } else { None },
                };
                let step = tracker.push(&s);
                if let Some(f) = step.feature {
                    feats.push(f);
                    cues.push((f.decided_t_s, Event::of(f.kind)));
                }
                for h in finder.push(&s).iter() {
                    cues.push((s.t_s, Event::Hazard(h.class)));
                    hazards.push(*h);
                }
            }
            Record::Fault { t_s, .. } => cues.push((*t_s, Event::Fault)),
            _ => {}
        }
    }
    if let Some(t_s) = last_t {
        for h in finder.finish().iter() {
            cues.push((t_s, Event::Hazard(h.class)));
            hazards.push(*h);
        }
    }
    Ok((feats, cues, hazards))
}

/// Run `source` through the processing into `sinks`.
pub fn run(
    mut source: Box<dyn Source>,
    sinks: Vec<Box<dyn Sink>>,
    config: &Config,
    opts: &RunOptions,
) -> RunReport {
    let live = source.live();
    let drop_oldest = source.drops_when_behind();
    let has_pitch = source.has_pitch();
    let has_accel = has_pitch && source.has_accel();
    let mut report = RunReport::default();
    let mut tracker = match config.tracker(has_pitch, has_accel) {
        Ok(t) => t,
        Err(e) => {
            report.error = Some(e.to_string());
            return report;
        }
    };
    let mut finder = match config.hazard_finder() {
        Ok(f) => f,
        Err(e) => {
            report.error = Some(e.to_string());
            return report;
        }
    };
    let rec = match &opts.record {
        Some(p) => {
            let header = Header {
                vcane_session: vcane_io::session::VERSION,
                source: opts.source_name.clone(),
                config: serde_json::to_value(config).unwrap_or_default(),
                noise_model: opts.noise_model.clone(),
            };
            match SessionWriter::create(p, &header) {
                Ok(w) => Some(Recorder::start(w)),
                Err(e) => {
                    report.error = Some(e.to_string());
                    return report;
                }
            }
        }
        None => None,
    };
    // Features stream to their file as they are decided: nothing of them is kept in memory.
    let mut features_out = match &opts.features {
        Some(p) => match vcane_io::atomic::AtomicFile::create(p) {
            Ok(f) => Some(f),
            Err(e) => {
                report.error = Some(format!("cannot write {}: {e}", p.display()));
                return report;
            }
        },
        None => None,
    };
    let queue = Arc::new(Queue {
        items: Mutex::new(QueueState { items: VecDeque::new(), closed: false, dropped: 0 }),
        cv: Condvar::new(),
        cap: opts.queue.max(2),
    });
    let stop = Arc::new(AtomicBool::new(false));
    let (warn_tx, warn_rx) = mpsc::channel::<Result<String, String>>();
    let source_thread = {
        let (q, stop) = (queue.clone(), stop.clone());
        std::thread::spawn(move || {
            while !stop.load(Ordering::Relaxed) {
                match source.next() {
                    Step::Sample(s) => q.push(Item::Sample(s), drop_oldest),
                    Step::PitchFault { t_s, message } => q.push(Item::PitchFault(t_s, message), drop_oldest),
                    Step::PitchRecovered { t_s } => q.push(Item::PitchRecovered(t_s), drop_oldest),
                    Step::Exposure { t_s, exposure, applied } => {
                        q.push(Item::Exposure { t_s, exposure, applied }, drop_oldest)
                    }
                    Step::Idle => {}
                    Step::Warning(w) => {
                        let _ = warn_tx.send(Ok(w));
                    }
                    Step::End => break,
                    Step::Error(e) => {
                        let _ = warn_tx.send(Err(e));
                        break;
                    }
                }
            }
            q.close();
            source.report()
        })
    };
    // Sinks, each on its supervised thread.
    let (sink_tx, sink_threads, sink_names, sink_rx) = spawn_sinks(sinks);
    let send = |t_s: f64, msg: Msg| {
        let m = Timed { t_s, sent: Instant::now(), msg };
        for tx in &sink_tx {
            let _ = tx.send(m.clone());
        }
    };
    let record = |r: Record, _: &mut RunReport| {
        if let Some(w) = rec.as_ref() {
            w.write(r);
        }
    };
    // The processing stage.
    let mut proc_lat = Histogram::default();
    let mut last_t = 0.0f64;
    let mut first_t: Option<f64> = None;
    let run_start = Instant::now();
    let mut last_arrival = Instant::now();
    let mut in_fault = false;
    // Whether samples carry a trustworthy pointing angle now (an IMU can come and go).
    let mut pitch_ok = has_pitch;
    loop {
        if report.interrupted.is_none()
            && let Some(sig) = opts.interrupt.as_ref().map(|f| f.load(Ordering::Relaxed)).filter(|&s| s != 0)
        {
            // Stop the source; what it queued is still processed, then the queue closes.
            report.interrupted = Some(sig);
            stop.store(true, Ordering::Relaxed);
        }
        while let Ok(w) = warn_rx.try_recv() {
            match w {
                Ok(w) => {
                    eprintln!("warning: {w}");
                    report.warnings.push(w);
                }
                Err(e) => {
                    eprintln!("error: {e}");
                    report.error.get_or_insert(e);
                }
            }
        }
        while let Ok(ev) = sink_rx.try_recv() {
            let (recs, msgs) = sink_event(ev, &sink_names, last_t, &mut report);
            for r in recs {
                record(r, &mut report);
            }
            for m in msgs {
                send(last_t, m);
            }
        }
        match queue.pop(Duration::from_millis(20)) {
            Ok(Some((Item::PitchFault(t, msg), _))) => {
                // Degrade to the range-only tracker (a new track), with the fault cue.
                eprintln!("pointing-angle fault: {msg}; tracking without the angle");
                report.pitch_faults.push((t, msg.clone()));
                record(
                    Record::Fault { t_s: t, message: msg.clone(), sensor: Some("imu".into()) },
                    &mut report,
                );
                record(Record::Cue { t_s: t, event: event_name(Event::Fault).into() }, &mut report);
                send(t, Msg::Fault(msg));
                send(t, Msg::Trigger(Event::Fault));
                if pitch_ok {
                    pitch_ok = false;
                    if let Err(e) = switch_tracker(&mut tracker, config, false, false) {
                        report.error.get_or_insert(e.to_string());
                        break;
                    }
                }
            }
            Ok(Some((Item::PitchRecovered(t), _))) => {
                eprintln!("pointing angle back: tracking with it again");
                record(Record::Recovered { t_s: t, sensor: Some("imu".into()) }, &mut report);
                send(t, Msg::Recovered);
                if has_pitch && !pitch_ok {
                    pitch_ok = true;
                    if let Err(e) = switch_tracker(&mut tracker, config, true, has_accel) {
                        report.error.get_or_insert(e.to_string());
                        break;
                    }
                }
            }
            Ok(Some((Item::Exposure { t_s, exposure, applied }, _))) => record(
                Record::Exposure { t_s, integration_s: exposure.integration_s, gain: exposure.gain, applied },
                &mut report,
            ),
            Ok(Some((Item::Sample(s), arrived))) => {
                if in_fault {
                    in_fault = false;
                    record(Record::Recovered { t_s: s.t_s, sensor: None }, &mut report);
                    send(s.t_s, Msg::Recovered);
                }
                last_arrival = Instant::now();
                let t0 = *first_t.get_or_insert(s.t_s);
                if opts.duration_s.is_some_and(|d| s.t_s - t0 > d) {
                    break;
                }
                record(
                    Record::Sample {
                        t_s: s.t_s,
                        range_m: s.range_m,
                        pitch_rad: s.pitch_rad,
                        accel_m_s2: s.accel_m_s2,
                    },
                    &mut report,
                );
                let sample = if has_pitch && pitch_ok {
                    s
                } else {
                    RangeSample { pitch_rad: None, accel_m_s2: None, ..s }
                };
                let step = tracker.push(&sample);
                send(s.t_s, Msg::Range(s.range_m));
                if let Some(f) = step.feature {
                    report.feature_count += 1;
                    if opts.keep_events {
                        report.features.push(f);
                    }
                    if let Some(out) = features_out.as_mut()
                        && let Err(e) = vcane_io::features::write_feature_line(out.writer(), &f)
                    {
                        report.error.get_or_insert(format!("cannot write the features: {e}"));
                    }
                    record(Record::Feature(FeatureRecord::from(&f)), &mut report);
                    record(
                        Record::Cue { t_s: s.t_s, event: event_name(Event::of(f.kind)).into() },
                        &mut report,
                    );
                    send(s.t_s, Msg::Feature(f));
                    send(s.t_s, Msg::Trigger(Event::of(f.kind)));
                }
                for h in finder.push(&sample).iter() {
                    report.hazard_count += 1;
                    if opts.keep_events {
                        report.hazards.push(*h);
                    }
                    write_hazard(&mut features_out, h, &mut report);
                    record(Record::Hazard(HazardRecord::from(h)), &mut report);
                    record(
                        Record::Cue { t_s: s.t_s, event: event_name(Event::Hazard(h.class)).into() },
                        &mut report,
                    );
                    send(s.t_s, Msg::Hazard(*h));
                }
                report.samples += 1;
                last_t = s.t_s;
                proc_lat.add(arrived.elapsed().as_secs_f64());
            }
            Ok(None) if report.interrupted.is_some() => {}
            Ok(None) => {
                // Before the first sample a sensor gets a second to start delivering.
                let limit =
                    if first_t.is_some() { opts.fault_timeout_s } else { opts.fault_timeout_s.max(1.0) };
                if live && !in_fault && last_arrival.elapsed().as_secs_f64() > limit {
                    in_fault = true;
                    let t = last_t + last_arrival.elapsed().as_secs_f64();
                    let msg = format!(
                        "no data from {} for {:.0} ms",
                        opts.source_name,
                        1000.0 * last_arrival.elapsed().as_secs_f64()
                    );
                    eprintln!("sensor fault: {msg}");
                    report.faults.push((t, msg.clone()));
                    record(Record::Fault { t_s: t, message: msg.clone(), sensor: None }, &mut report);
                    record(Record::Cue { t_s: t, event: event_name(Event::Fault).into() }, &mut report);
                    send(t, Msg::Fault(msg));
                    send(t, Msg::Trigger(Event::Fault));
                    last_t = t;
                    if !opts.wait_for_sensor {
                        break;
                    }
                }
                if live
                    && let (Some(d), Some(_)) = (opts.duration_s, first_t)
                    && last_arrival.elapsed().as_secs_f64() > d
                {
                    break;
                }
                // Nothing valid ever arrived (only garbage, or silence): the duration is up all
                // the same, and the run ends with an error saying so.
                if live
                    && first_t.is_none()
                    && let Some(d) = opts.duration_s
                    && run_start.elapsed().as_secs_f64() > d
                {
                    report.error.get_or_insert(format!(
                        "no valid sample from {} in {:.1} s (--duration-s)",
                        opts.source_name,
                        run_start.elapsed().as_secs_f64()
                    ));
                    break;
                }
            }
            Err(()) => break,
        }
    }
    stop.store(true, Ordering::Relaxed);
    // Drain what the source still holds so that it can finish.
    while let Ok(Some(_)) = queue.pop(Duration::from_millis(1)) {}
    report.dropped = queue.items.lock().map(|g| g.dropped).unwrap_or(0);
    // The sweep the run ended in (a face it ended on is a wall).
    for h in finder.finish().iter() {
        report.hazard_count += 1;
        if opts.keep_events {
            report.hazards.push(*h);
        }
        write_hazard(&mut features_out, h, &mut report);
        record(Record::Hazard(HazardRecord::from(h)), &mut report);
        record(Record::Cue { t_s: last_t, event: event_name(Event::Hazard(h.class)).into() }, &mut report);
        send(last_t, Msg::Hazard(*h));
    }
    record(Record::End { t_s: last_t, samples: report.samples }, &mut report);
    if let Some(Err(e)) = rec.map(Recorder::finish) {
        report.error.get_or_insert(e);
    }
    send(last_t, Msg::End);
    drop(sink_tx);
    report.source = source_thread.join().unwrap_or_else(|_| "source thread panicked".into());
    while let Ok(w) = warn_rx.try_recv() {
        if let Err(e) = w {
            report.error.get_or_insert(e);
        }
    }
    if let Some(out) = features_out
        && let Err(e) = out.commit()
    {
        report.error.get_or_insert(format!("cannot write the features: {e}"));
    }
    report.latency.push(latency("source queue + tracking + cue decision", &proc_lat));
    for (i, h) in sink_threads.into_iter().enumerate() {
        match h.join() {
            Ok((Ok(s), lat)) => {
                let name = sink_names.get(i).map_or("?", String::as_str);
                report.latency.push(latency(&format!("sink {i} ({name})"), &lat));
                if !s.is_empty() {
                    report.sinks.push(s);
                }
            }
            Ok((Err(e), _)) => {
                report.error.get_or_insert(e);
            }
            Err(_) => {
                report.error.get_or_insert("a sink thread panicked".into());
            }
        }
    }
    // Failures at the very end (the last message), and sinks that never came back.
    while let Ok(ev) = sink_rx.try_recv() {
        let _ = sink_event(ev, &sink_names, last_t, &mut report);
    }
    if let Some(f) = report.sink_faults.iter().find(|f| f.recovered_t_s.is_none()) {
        let e = format!("cue sink {} failed at {:.2} s and did not come back: {}", f.sink, f.t_s, f.message);
        report.error.get_or_insert(e);
    }
    report
}
