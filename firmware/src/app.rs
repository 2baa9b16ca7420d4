//! The device's logic, shared by every board: TF-Luna frames from the lidar's UART through the
//! core's parser; with a BNO08x on the second UART, its UART-RVC frames through the core's
//! parser and each lidar reading joined to the pitch at its time ([`crate::imu`], as the host
//! pipeline joins them); each sample through the core's tuned tracker (known-angle while the
//! IMU is trusted, range-only without one or while it is in a fault, [`crate::settings`]);
//! features and range into the core's cue engine; the cue's intensity onto the motor's PWM duty.
//!
//! A watchdog turns a lidar UART that delivers nothing, or nothing but garbage, for more than
//! [`FAULT_TIMEOUT_US`] into a fault: the range cue is dropped (never a stale range) and the
//! fault pattern plays, over and over, until a good frame arrives again.
//!
//! An IMU that stalls or garbles is judged as the pipeline judges it ([`crate::imu`]): the fault
//! pattern plays once, the samples lose their pitch (never a stale one) and the range-only
//! tracker takes over with a new track; when the IMU is trusted again, the known-angle tracker
//! comes back, with a new track. (The pipeline does the same: `vcane run` switches trackers at
//! the IMU's fault and recovery.)

use core::fmt;

use vcane_core::RangeSample;
use vcane_core::cue::{CueEngine, Event, Patterns, RangeCue};
use vcane_core::track::{AnyModel, Tracker, tuned};
use vcane_core::wire::bno08x::RvcStats;
use vcane_core::wire::{BenewakeParser, LidarModel, ParserStats};

use crate::board::Board;
use crate::imu::{Frame, ImuEvent, ImuJoin, Joined};
use crate::session::seconds;
use crate::settings;

/// A lidar UART silent (or garbled) for longer than this is a fault, microseconds.
pub const FAULT_TIMEOUT_US: u64 = 200_000;

/// What a run did.
#[derive(Clone, Copy, Debug, Default)]
pub struct Summary {
    /// Lidar readings processed (with or without a return).
    pub samples: u64,
    /// Readings without a return.
    pub no_return: u64,
    /// Samples that carried the IMU's pitch.
    pub with_pitch: u64,
    /// Samples with a pitch while the IMU was in a fault (must stay 0: never a stale pitch).
    pub pitch_in_imu_fault: u64,
    /// Features decided.
    pub features: u64,
    /// Faults (the lidar UART silent or garbled for longer than [`FAULT_TIMEOUT_US`]).
    pub faults: u64,
    /// IMU faults (stalled, garbled, never started).
    pub imu_faults: u64,
    /// IMU recoveries.
    pub imu_recoveries: u64,
    /// Bytes received from the IMU's UART.
    pub imu_bytes: u64,
    /// Cycles spent on the samples (the IMU join, tracker and cue decisions), in all.
    pub sample_cycles: u64,
    /// Most cycles one sample took.
    pub max_sample_cycles: u64,
    /// Cycles spent on the IMU's bytes (parsing, time stamps, poses), in all.
    pub imu_cycles: u64,
    /// Most cycles one IMU frame's bytes took.
    pub max_imu_frame_cycles: u64,
    /// The lidar parser's counters.
    pub parser: ParserStats,
    /// The IMU parser's counters.
    pub imu_parser: RvcStats,
    /// Frames the IMU's index says were lost.
    pub imu_lost: u64,
    /// Control ticks (loop passes).
    pub ticks: u64,
    /// Ticks spent in a fault.
    pub fault_ticks: u64,
    /// Ticks in a fault when anything but the fault pattern drove the motor (must stay 0).
    pub fault_ticks_not_fault_pattern: u64,
    /// Patterns started, by event: jump nearer, jump farther, crease, no return, fault, hazard.
    pub patterns: [u64; 6],
    /// Largest duty set.
    pub max_duty: u16,
}

fn event_slot(e: Event) -> usize {
    match e {
        Event::JumpNearer => 0,
        Event::JumpFarther => 1,
        Event::Crease => 2,
        Event::NoReturn => 3,
        Event::Fault => 4,
        Event::Hazard(_) => 5,
    }
}

/// Names of the pattern slots of [`Summary::patterns`].
pub const PATTERN_NAMES: [&str; 6] =
    ["jump_nearer", "jump_farther", "crease", "no_return", "fault", "hazard"];

/// The duty for an intensity (clamped to 0..=1; NaN is off).
pub fn duty(intensity: f64, top: u16) -> u16 {
    let i = if intensity > 0.0 { intensity.min(1.0) } else { 0.0 };
    (i * top as f64 + 0.5) as u16
}

/// The tracker for a device with a trusted IMU (`pitch`) or without.
pub fn tracker(pitch: bool) -> Tracker<AnyModel> {
    tuned::tracker(&if pitch { settings::with_imu() } else { settings::range_only() })
}

/// The tracking side: the tracker, the cue engine and the counters.
struct Device {
    tracker: Tracker<AnyModel>,
    /// Index (over all samples) of the tracker's first sample: features are reported in it.
    base: u64,
    cue: CueEngine,
    s: Summary,
}

impl Device {
    /// The device at boot (not inlined, as [`Device::switch`]).
    #[inline(never)]
    fn new(imu_fitted: bool) -> Device {
        Device {
            tracker: tracker(imu_fitted),
            base: 0,
            cue: CueEngine::new(Patterns::defaults(), RangeCue::default()),
            s: Summary::default(),
        }
    }

    /// A new track with the tracker for a trusted IMU (`pitch`) or without. Not inlined: the new
    /// tracker (about 9 KB) is built in this call's frame only, not in every sample's.
    #[inline(never)]
    fn switch(&mut self, pitch: bool) {
        self.tracker = tracker(pitch);
        self.base = self.s.samples;
    }

    /// One sample released by the join, `c0` the cycle count when its release began.
    fn sample<B: Board>(&mut self, board: &mut B, j: Joined, c0: u64, imu_ok: bool) {
        let t_s = j.sample.t_s;
        // A tracker switch is part of the sample's cost; its report line is not.
        let mut reported = 0;
        match j.event {
            Some(ImuEvent::Fault { trouble, .. }) => {
                self.s.imu_faults += 1;
                self.switch(false);
                self.cue.trigger(t_s, Event::Fault);
                let r0 = board.cycles();
                board.report(format_args!("imu_fault t_s={t_s:.6} trouble={}", trouble.name()));
                reported = board.cycles() - r0;
            }
            Some(ImuEvent::Recovered { .. }) => {
                self.s.imu_recoveries += 1;
                self.switch(true);
                let r0 = board.cycles();
                board.report(format_args!("imu_recovered t_s={t_s:.6}"));
                reported = board.cycles() - r0;
            }
            None => {}
        }
        let sample: RangeSample = j.sample;
        let step = self.tracker.push(&sample);
        self.cue.range(t_s, sample.range_m);
        if let Some(f) = step.feature {
            self.cue.trigger(t_s, Event::of(f.kind));
        }
        // The cost of a sample: the join, tracking and the cue decision (reports excluded).
        let c = board.cycles().saturating_sub(c0).saturating_sub(reported);
        let s = &mut self.s;
        s.sample_cycles += c;
        s.max_sample_cycles = s.max_sample_cycles.max(c);
        s.samples += 1;
        s.no_return += sample.range_m.is_none() as u64;
        s.with_pitch += sample.pitch_rad.is_some() as u64;
        s.pitch_in_imu_fault += (sample.pitch_rad.is_some() && !imu_ok) as u64;
        if let Some(f) = step.feature {
            s.features += 1;
            board.report(format_args!(
                "feature index={} kind={} decided={} range_m={:.3} t_s={:.6}",
                self.base + f.index,
                f.kind.name(),
                self.base + f.decided_index,
                f.range_after_m,
                f.t_s
            ));
        }
    }

    /// Every sample the join lets go at `now_s` (all of them when `flush`).
    fn drain<B: Board>(&mut self, board: &mut B, join: &mut ImuJoin, now_s: f64, flush: bool) {
        loop {
            let c0 = board.cycles();
            let next = if flush { join.flush() } else { join.release(now_s) };
            let Some(j) = next else { break };
            let ok = join.trusted() || !join.fitted();
            self.sample(board, j, c0, ok);
        }
    }
}

/// Run until the board's input ends; reports one line per feature, fault and recovery.
pub fn run<B: Board>(board: &mut B) -> Summary {
    let fitted = board.imu_fitted();
    let mut join = ImuJoin::new(fitted, settings::IMU_MOUNT);
    let mut dev = Device::new(fitted);
    let mut parser = BenewakeParser::new(LidarModel::TfLuna);
    let mut buf = [0u8; 64];
    let mut last_good_us = board.now_us();
    let mut faulted = false;
    let mut duty_now = 0u16;
    let mut pattern_now: Option<Event> = None;
    let mut frame_cycles = 0u64;
    board.set_motor_duty(0);
    loop {
        let now = board.now_us();
        let t_s = seconds(now);
        dev.drain(board, &mut join, t_s, false);
        // The IMU: every good frame may let a waiting sample go.
        loop {
            let n = board.read_imu(&mut buf);
            if n == 0 {
                break;
            }
            dev.s.imu_bytes += n as u64;
            let mut c0 = board.cycles();
            for &b in &buf[..n.min(buf.len())] {
                let Some(frame) = join.push_byte(b, t_s) else { continue };
                let c = board.cycles();
                frame_cycles += c.saturating_sub(c0);
                dev.s.imu_cycles += c.saturating_sub(c0);
                dev.s.max_imu_frame_cycles = dev.s.max_imu_frame_cycles.max(frame_cycles);
                frame_cycles = 0;
                if frame == Frame::Good {
                    dev.drain(board, &mut join, t_s, false);
                }
                c0 = board.cycles();
            }
            let c = board.cycles().saturating_sub(c0);
            frame_cycles += c;
            dev.s.imu_cycles += c;
        }
        // The lidar: every complete frame is a sample, waiting for the IMU's pitch.
        loop {
            let n = board.read_lidar(&mut buf);
            if n == 0 {
                break;
            }
            for &b in &buf[..n.min(buf.len())] {
                let Some(reading) = parser.push(b) else { continue };
                last_good_us = now;
                if faulted {
                    faulted = false;
                    board.report(format_args!("recovered t_us={now}"));
                }
                let c0 = board.cycles();
                if let Some(j) = join.push_sample(t_s, reading.range_m) {
                    let ok = join.trusted() || !join.fitted();
                    dev.sample(board, j, c0, ok);
                }
                dev.drain(board, &mut join, t_s, false);
            }
        }
        // The watchdog: nothing good for too long is a fault, never a stale range.
        if !faulted && now.saturating_sub(last_good_us) > FAULT_TIMEOUT_US {
            faulted = true;
            dev.s.faults += 1;
            board.report(format_args!("fault t_us={now} silent_us={}", now - last_good_us));
            dev.cue.trigger(t_s, Event::Fault);
            dev.cue.range(t_s, None);
        }
        // The cue onto the motor.
        let mut cmd = dev.cue.command(t_s);
        if faulted && cmd.pattern != Some(Event::Fault) {
            dev.cue.trigger(t_s, Event::Fault);
            cmd = dev.cue.command(t_s);
        }
        let s = &mut dev.s;
        if cmd.pattern != pattern_now {
            if let Some(e) = cmd.pattern {
                s.patterns[event_slot(e)] += 1;
            }
            pattern_now = cmd.pattern;
        }
        let d = duty(cmd.intensity, B::PWM_TOP);
        if d != duty_now {
            board.set_motor_duty(d);
            duty_now = d;
            s.max_duty = s.max_duty.max(d);
        }
        s.ticks += 1;
        if faulted {
            s.fault_ticks += 1;
            s.fault_ticks_not_fault_pattern += (cmd.pattern != Some(Event::Fault)) as u64;
        }
        if !board.wait() {
            break;
        }
    }
    let t_s = seconds(board.now_us());
    dev.drain(board, &mut join, t_s, true);
    board.set_motor_duty(0);
    let mut s = dev.s;
    s.parser = parser.stats();
    s.imu_parser = join.stats();
    s.imu_lost = join.lost;
    s
}

/// Print the summary lines.
pub fn report_summary<B: Board>(board: &mut B, s: &Summary) {
    let per = s.sample_cycles.checked_div(s.samples).unwrap_or(0);
    board.report(format_args!(
        "summary samples={} no_return={} features={} faults={} cycles_per_sample={} max_cycles_per_sample={}",
        s.samples, s.no_return, s.features, s.faults, per, s.max_sample_cycles
    ));
    let frames = s.imu_parser.frames + s.imu_parser.checksum_errors + s.imu_parser.implausible;
    board.report(format_args!(
        "imu fitted={} frames={} checksum_errors={} implausible={} skipped_bytes={} lost={} faults={} recoveries={} with_pitch={} pitch_in_imu_fault={} cycles_per_frame={} max_cycles_per_frame={}",
        board.imu_fitted() as u8,
        s.imu_parser.frames,
        s.imu_parser.checksum_errors,
        s.imu_parser.implausible,
        s.imu_parser.skipped_bytes,
        s.imu_lost,
        s.imu_faults,
        s.imu_recoveries,
        s.with_pitch,
        s.pitch_in_imu_fault,
        s.imu_cycles.checked_div(frames).unwrap_or(0),
        s.max_imu_frame_cycles
    ));
    board.report(format_args!(
        "parser frames={} checksum_errors={} skipped_bytes={} invalid={} imu_bytes={}",
        s.parser.frames, s.parser.checksum_errors, s.parser.skipped_bytes, s.parser.invalid, s.imu_bytes
    ));
    board.report(format_args!(
        "motor ticks={} fault_ticks={} fault_ticks_not_fault_pattern={} max_duty={}/{}",
        s.ticks,
        s.fault_ticks,
        s.fault_ticks_not_fault_pattern,
        s.max_duty,
        B::PWM_TOP
    ));
    board.report(format_args!("patterns {}", Patterns5(&s.patterns)));
}

struct Patterns5<'a>(&'a [u64; 6]);

impl fmt::Display for Patterns5<'_> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        for (k, (name, n)) in PATTERN_NAMES.iter().zip(self.0).enumerate() {
            if k > 0 {
                f.write_str(" ")?;
            }
            write!(f, "{name}={n}")?;
        }
        Ok(())
    }
}
