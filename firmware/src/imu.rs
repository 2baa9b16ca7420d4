//! The BNO08x IMU joined to the lidar, as the host pipeline joins them (`vcane run --source
//! tfluna:PORT --imu bno08x-rvc:PORT`, `crates/pipeline/src/imu.rs`), without heap or threads.
//!
//! - The IMU's UART-RVC frames go through the core's parser ([`RvcParser`]); each good frame is
//!   timestamped on the lidar's clock by [`RvcClock`] (its arrival, smoothed with the frame index
//!   and the 100 Hz rate) and turned into the device's pose through the mount
//!   ([`vcane_core::pose::device_pose`]).
//! - A lidar sample waits (at most [`WAIT_S`]) for the IMU frame after it, then takes the pose
//!   interpolated at its own time, or the nearest frame within [`HOLD_S`], or none, and the
//!   frames' mean acceleration since the last sample ([`mean_accel_m_s2`]).
//! - The IMU is judged at every sample, as the pipeline judges it: **stalled** when no good frame
//!   came for more than [`STALL_S`] (or none within [`FIRST_FRAME_S`] of boot), **garbled** when
//!   [`GARBLED_FRAMES`] frames were rejected within [`GARBLED_WINDOW_S`]. Either one is an
//!   [`ImuEvent::Fault`], and from then on the samples carry no pitch and no acceleration (never a
//!   stale one) until [`RECOVER_FRAMES`] good frames came within [`STALL_S`] with no rejected one
//!   in the garbled window: [`ImuEvent::Recovered`].
//!
//! The constants and the frame clock are the core's ([`vcane_core::imu_join`]), which the
//! pipeline uses too; the host test `tests/qemu_firmware.rs` includes this file and feeds the
//! same session through this join and the pipeline's own processing stage.

use vcane_core::RangeSample;
use vcane_core::pose::{DevicePose, ImuMount, device_pose};
use vcane_core::wire::bno08x::{RvcParser, RvcStats};

pub use vcane_core::imu_join::{
    FIRST_FRAME_S, GARBLED_FRAMES, GARBLED_WINDOW_S, HOLD_S, MEAN_SPAN_MAX_S, RECOVER_FRAMES, RvcClock,
    STALL_S, WAIT_S, mean_accel_m_s2,
};

/// Good frames kept (the newest): 320 ms at 100 Hz, more than any rule here looks back.
pub const FRAMES_KEPT: usize = 32;
/// Lidar samples that can wait for the IMU at once (at 100 Hz, [`WAIT_S`] holds two or three).
pub const PENDING_MAX: usize = 8;

/// Why the IMU is not trusted.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Trouble {
    /// No good frame since boot, for longer than [`FIRST_FRAME_S`].
    NeverStarted,
    /// No good frame for longer than [`STALL_S`].
    Stalled,
    /// [`GARBLED_FRAMES`] frames rejected within [`GARBLED_WINDOW_S`].
    Garbled,
}

impl Trouble {
    /// Snake-case name, for reports.
    pub fn name(self) -> &'static str {
        match self {
            Trouble::NeverStarted => "never_started",
            Trouble::Stalled => "stalled",
            Trouble::Garbled => "garbled",
        }
    }
}

/// A change of the IMU's state, told just before the sample it was judged at.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum ImuEvent {
    /// The IMU is no longer trusted: track range-only, play the fault cue.
    Fault {
        /// The sample's time, seconds.
        t_s: f64,
        /// Why.
        trouble: Trouble,
    },
    /// The IMU is trusted again.
    Recovered {
        /// The sample's time, seconds.
        t_s: f64,
    },
}

/// A lidar sample released by the join, with the IMU's verdict at it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Joined {
    /// The IMU changed state at this sample (handle it before the sample).
    pub event: Option<ImuEvent>,
    /// The sample, with the pose at its time when the IMU is trusted.
    pub sample: RangeSample,
}

/// What one IMU byte completed.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Frame {
    /// A good frame.
    Good,
    /// A rejected frame (bad checksum or implausible field).
    Rejected,
}

#[derive(Clone, Copy, Debug)]
struct Waiting {
    t_s: f64,
    range_m: Option<f64>,
}

/// The IMU side of the device and the lidar samples waiting for it (no heap).
#[derive(Clone, Debug)]
pub struct ImuJoin {
    fitted: bool,
    mount: ImuMount,
    parser: RvcParser,
    clock: RvcClock,
    /// Good frames (time on the sample clock, pose), oldest first.
    frames: [(f64, DevicePose); FRAMES_KEPT],
    n_frames: usize,
    /// Arrival times of the last [`GARBLED_FRAMES`] rejected frames, oldest first.
    bad: [f64; GARBLED_FRAMES],
    n_bad: usize,
    last_index: Option<u8>,
    /// Frames the index says were lost.
    pub lost: u64,
    /// Faults declared.
    pub faults: u64,
    ok: bool,
    waiting: [Waiting; PENDING_MAX],
    n_waiting: usize,
    /// The last sample's time (its acceleration is averaged from there).
    last_sample_t_s: Option<f64>,
}

const NO_POSE: DevicePose = DevicePose { pitch_rad: 0.0, accel_m_s2: None };

fn lerp_angle(a: f64, b: f64, u: f64) -> f64 {
    use core::f64::consts::{PI, TAU};
    // `(b - a + PI).rem_euclid(TAU) - PI`, as the pipeline computes it.
    let r = (b - a + PI) % TAU;
    let r = if r < 0.0 { r + TAU } else { r };
    a + u * (r - PI)
}

impl ImuJoin {
    /// The join for a device with (`fitted`) or without an IMU mounted as `mount`. Without one,
    /// samples pass at once, without pitch, and no fault is ever raised.
    pub fn new(fitted: bool, mount: ImuMount) -> Self {
        ImuJoin {
            fitted,
            mount,
            parser: RvcParser::new(),
            clock: RvcClock::new(vcane_core::wire::bno08x::RATE_HZ),
            frames: [(0.0, NO_POSE); FRAMES_KEPT],
            n_frames: 0,
            bad: [0.0; GARBLED_FRAMES],
            n_bad: 0,
            last_index: None,
            lost: 0,
            faults: 0,
            ok: fitted,
            waiting: [Waiting { t_s: 0.0, range_m: None }; PENDING_MAX],
            n_waiting: 0,
            last_sample_t_s: None,
        }
    }

    /// Whether the device has an IMU.
    pub fn fitted(&self) -> bool {
        self.fitted
    }

    /// Whether the IMU is trusted now (false without one).
    pub fn trusted(&self) -> bool {
        self.ok
    }

    /// The IMU parser's counters.
    pub fn stats(&self) -> RvcStats {
        self.parser.stats()
    }

    /// Feed one byte from the IMU's UART, arrived at `arrival_s` (the lidar samples' clock).
    pub fn push_byte(&mut self, b: u8, arrival_s: f64) -> Option<Frame> {
        match self.parser.push_checked(b)? {
            Ok(r) => {
                if let Some(i) = self.last_index {
                    self.lost += (r.index.wrapping_sub(i).max(1) - 1) as u64;
                }
                self.last_index = Some(r.index);
                let t = self.clock.stamp(r.index, arrival_s);
                let pose = device_pose(&r, &self.mount);
                if self.n_frames == FRAMES_KEPT {
                    self.frames.copy_within(1.., 0);
                    self.n_frames -= 1;
                }
                self.frames[self.n_frames] = (t, pose);
                self.n_frames += 1;
                Some(Frame::Good)
            }
            Err(_) => {
                if self.n_bad == GARBLED_FRAMES {
                    self.bad.copy_within(1.., 0);
                    self.n_bad -= 1;
                }
                self.bad[self.n_bad] = arrival_s;
                self.n_bad += 1;
                Some(Frame::Rejected)
            }
        }
    }

    /// A lidar reading at `t_s`; it waits for the IMU (see [`ImuJoin::release`]).
    pub fn push_sample(&mut self, t_s: f64, range_m: Option<f64>) -> Option<Joined> {
        // Never more than PENDING_MAX waiting: the oldest goes with what there is.
        let forced = if self.n_waiting == PENDING_MAX { Some(self.take_first()) } else { None };
        self.waiting[self.n_waiting] = Waiting { t_s, range_m };
        self.n_waiting += 1;
        forced
    }

    fn frames(&self) -> &[(f64, DevicePose)] {
        &self.frames[..self.n_frames]
    }

    /// Whether the oldest waiting sample may go at `now_s`: the IMU has a frame at or after it,
    /// or its frames are too old to be waited for, or it has waited [`WAIT_S`].
    fn may_go(&self, w: &Waiting, now_s: f64) -> bool {
        if !self.fitted {
            return true;
        }
        match self.frames().last() {
            Some(&(t, _)) => !(t < w.t_s && w.t_s - t < 1.5 * HOLD_S && now_s < w.t_s + WAIT_S),
            None => true,
        }
    }

    /// The next sample ready at `now_s` (oldest first), with the IMU's verdict; call until
    /// `None` after every byte and reading fed and at every control tick.
    pub fn release(&mut self, now_s: f64) -> Option<Joined> {
        let w = *self.waiting[..self.n_waiting].first()?;
        if !self.may_go(&w, now_s) {
            return None;
        }
        Some(self.take_first())
    }

    /// Every waiting sample, now (the input has ended).
    pub fn flush(&mut self) -> Option<Joined> {
        (self.n_waiting > 0).then(|| self.take_first())
    }

    fn take_first(&mut self) -> Joined {
        let w = self.waiting[0];
        self.waiting.copy_within(1..self.n_waiting, 0);
        self.n_waiting -= 1;
        self.judge(w)
    }

    /// Why the IMU cannot be trusted at `t_s`, if it cannot.
    fn trouble(&self, t_s: f64) -> Option<Trouble> {
        match self.frames().last() {
            None if t_s > FIRST_FRAME_S => return Some(Trouble::NeverStarted),
            Some(&(t, _)) if t_s - t > STALL_S => return Some(Trouble::Stalled),
            _ => {}
        }
        // The newest rejected frames are the latest arrivals: GARBLED_FRAMES of them inside the
        // window is the pipeline's count reaching GARBLED_FRAMES.
        let bad = self.bad[..self.n_bad].iter().filter(|&&b| b > t_s - GARBLED_WINDOW_S).count();
        (bad >= GARBLED_FRAMES).then_some(Trouble::Garbled)
    }

    fn trusted_again(&self, t_s: f64) -> bool {
        let recent = self.frames().iter().rev().take_while(|f| f.0 > t_s - STALL_S).count();
        recent >= RECOVER_FRAMES && self.trouble(t_s).is_none()
    }

    /// The pose at `t_s`: interpolated between the frames around it, or the nearest one within
    /// [`HOLD_S`]; `None` without a frame that near.
    fn pose_at(&self, t_s: f64) -> Option<DevicePose> {
        let frames = self.frames();
        let k = frames.partition_point(|f| f.0 < t_s);
        let before = k.checked_sub(1).and_then(|i| frames.get(i));
        let after = frames.get(k);
        match (before, after) {
            (Some(a), Some(b)) if b.0 - a.0 <= 2.0 * HOLD_S + 1e-9 => {
                let u = if b.0 > a.0 { (t_s - a.0) / (b.0 - a.0) } else { 0.0 };
                let accel = match (a.1.accel_m_s2, b.1.accel_m_s2) {
                    (Some(x), Some(y)) => Some([x[0] + u * (y[0] - x[0]), x[1] + u * (y[1] - x[1])]),
                    _ => None,
                };
                Some(DevicePose { pitch_rad: lerp_angle(a.1.pitch_rad, b.1.pitch_rad, u), accel_m_s2: accel })
            }
            (a, b) => [a, b]
                .into_iter()
                .flatten()
                .filter(|f| (f.0 - t_s).abs() <= HOLD_S)
                .min_by(|x, y| (x.0 - t_s).abs().total_cmp(&(y.0 - t_s).abs()))
                .map(|f| f.1),
        }
    }

    /// A sample's acceleration, given its pose: the frames' mean since the last sample (at most
    /// [`MEAN_SPAN_MAX_S`]), as the pipeline's join gives it; the first sample's, at its time.
    fn accel_for(&self, t_s: f64, pose: &DevicePose) -> Option<[f64; 2]> {
        let Some(t0) = self.last_sample_t_s.filter(|&t0| t0 < t_s) else { return pose.accel_m_s2 };
        let from = t0.max(t_s - MEAN_SPAN_MAX_S);
        let frames = self.frames();
        let k = frames.partition_point(|f| f.0 < from).saturating_sub(1);
        mean_accel_m_s2(frames[k..].iter().map(|f| (f.0, f.1.accel_m_s2)), from, t_s)
    }

    fn judge(&mut self, w: Waiting) -> Joined {
        let mut sample = RangeSample { t_s: w.t_s, range_m: w.range_m, pitch_rad: None, accel_m_s2: None };
        if !self.fitted {
            return Joined { event: None, sample };
        }
        let t_s = w.t_s;
        let event = if self.ok {
            self.trouble(t_s).map(|trouble| ImuEvent::Fault { t_s, trouble })
        } else if self.trusted_again(t_s) {
            Some(ImuEvent::Recovered { t_s })
        } else {
            None
        };
        match event {
            Some(ImuEvent::Fault { .. }) => {
                self.ok = false;
                self.faults += 1;
            }
            Some(ImuEvent::Recovered { .. }) => self.ok = true,
            None => {}
        }
        if self.ok
            && let Some(p) = self.pose_at(w.t_s)
        {
            sample.pitch_rad = Some(p.pitch_rad);
            sample.accel_m_s2 = self.accel_for(w.t_s, &p);
        }
        self.last_sample_t_s = Some(w.t_s);
        Joined { event, sample }
    }
}
