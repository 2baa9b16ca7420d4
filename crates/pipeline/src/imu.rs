//! The live IMU: a BNO08x in UART-RVC mode on its own serial port (`--imu bno08x-rvc:PORT`),
//! joined to a live range source so that each range sample carries the pointing angle and the
//! device's world-frame acceleration *at its own time*.
//!
//! A thread reads the port, parses the frames ([`vcane_core::wire::bno08x::RvcParser`]),
//! timestamps each one on the range source's clock ([`RvcClock`]: the host's arrival time,
//! smoothed with the frame index and the known 100 Hz rate, so that several frames read at once
//! get their own times), and turns it into the device's pose through the mount
//! ([`vcane_core::pose::device_pose`]). [`WithImu`] interpolates the pose at each range sample's
//! time (never further than [`HOLD_S`] from a frame), and gives it the frames' mean acceleration
//! since the last sample ([`mean_accel_m_s2`]: a single frame's at a camera's 15-30 Hz would
//! alias the hand's jolts).
//!
//! The IMU is judged at every sample: **stalled** when no valid frame came for more than
//! [`STALL_S`] (or none at all within [`FIRST_FRAME_S`] of opening), **garbled** when at least
//! [`GARBLED_FRAMES`] frames were rejected (checksum, implausible field) within
//! [`GARBLED_WINDOW_S`]. Either one raises [`Step::PitchFault`] and from then on the samples
//! carry no pitch and no acceleration (the run switches to the range-only tracker and plays the
//! fault cue); [`Step::PitchRecovered`] follows once [`RECOVER_FRAMES`] good frames came within
//! [`STALL_S`] without a rejected one in the garbled window.

use std::collections::VecDeque;
use std::io::Read;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use vcane_core::pose::{BeamAxis, DevicePose, ImuMount, device_pose};
use vcane_core::wire::bno08x::{self, RvcParser, RvcStats};

use crate::source::{Source, Step, open_port};

pub use vcane_core::imu_join::{
    FIRST_FRAME_S, GARBLED_FRAMES, GARBLED_WINDOW_S, HOLD_S, MEAN_SPAN_MAX_S, RECOVER_FRAMES, RvcClock,
    STALL_S, WAIT_S, mean_accel_m_s2,
};

/// What the reader thread shares with [`WithImu`].
#[derive(Default)]
struct Shared {
    /// Good frames: (time on the sample clock, pose), oldest first, the last few seconds.
    frames: VecDeque<(f64, DevicePose)>,
    /// Arrival times of rejected frames.
    bad: VecDeque<f64>,
    stats: RvcStats,
    /// Frames the index says were lost.
    lost: u64,
    /// Port trouble to report.
    warnings: Vec<String>,
}

/// Why an IMU cannot be used: each names the option and the value.
#[derive(Debug, thiserror::Error)]
pub enum ImuError {
    /// An `--imu-mount` item that is not one of the known ones, or out of range.
    #[error("--imu-mount {spec:?}: {item:?}: {why}")]
    Mount {
        /// The whole value.
        spec: String,
        /// The item refused.
        item: String,
        /// Why.
        why: &'static str,
    },
    /// An `--imu` value that is not `bno08x-rvc:PORT`.
    #[error("--imu {spec:?}: {why}")]
    Spec {
        /// The value.
        spec: String,
        /// Why.
        why: String,
    },
    /// The IMU's port cannot be opened.
    #[error("--imu: {0}")]
    Port(#[from] crate::source::SourceError),
}

/// Parse an `--imu-mount` value: comma-separated `axis=x|y`, `flip`, `offset-deg=DEG`,
/// `gravity=included|removed` (what the IMU's accelerations hold); the empty string is the
/// default mount.
pub fn parse_mount(spec: &str) -> Result<ImuMount, ImuError> {
    let mut m = ImuMount::default();
    for item in spec.split(',').map(str::trim).filter(|s| !s.is_empty()) {
        let bad = |why| ImuError::Mount { spec: spec.into(), item: item.into(), why };
        let (k, v) = item.split_once('=').map_or((item, None), |(k, v)| (k.trim(), Some(v.trim())));
        match (k, v) {
            ("axis", Some("x")) => m.beam_axis = BeamAxis::X,
            ("axis", Some("y")) => m.beam_axis = BeamAxis::Y,
            ("flip", None) => m.flip = true,
            ("offset-deg", Some(d)) => {
                let d: f64 = d
                    .parse()
                    .ok()
                    .filter(|d: &f64| d.is_finite() && d.abs() <= 90.0)
                    .ok_or(bad("expected degrees within +-90"))?;
                m.pitch_offset_rad = d.to_radians();
            }
            ("gravity", Some("included")) => m.accel_includes_gravity = true,
            ("gravity", Some("removed")) => m.accel_includes_gravity = false,
            _ => {
                return Err(bad(
                    "not one of axis=x, axis=y, flip, offset-deg=DEG, gravity=included, gravity=removed",
                ));
            }
        }
    }
    Ok(m)
}

/// A live range source with a BNO08x UART-RVC IMU on a second serial port.
pub struct WithImu {
    inner: Box<dyn Source>,
    path: String,
    shared: Arc<Mutex<Shared>>,
    stop: Arc<AtomicBool>,
    open_t_s: f64,
    ok: bool,
    faults: u64,
    pending: VecDeque<Step>,
    thread: Option<std::thread::JoinHandle<()>>,
    /// The last range sample's time (its acceleration is averaged from there).
    last_sample_t_s: Option<f64>,
}

/// A sample's acceleration at `t_s`, given its pose there: the frames' mean since the last
/// sample, at `last_t_s` (at most [`MEAN_SPAN_MAX_S`]); the first sample's, the pose's own.
fn sample_accel(
    frames: &VecDeque<(f64, DevicePose)>,
    last_t_s: Option<f64>,
    t_s: f64,
    pose: &DevicePose,
) -> Option<[f64; 2]> {
    let Some(t0) = last_t_s.filter(|&t0| t0 < t_s) else { return pose.accel_m_s2 };
    let from = t0.max(t_s - MEAN_SPAN_MAX_S);
    let k = frames.partition_point(|f| f.0 < from).saturating_sub(1);
    mean_accel_m_s2(frames.range(k..).map(|f| (f.0, f.1.accel_m_s2)), from, t_s)
}

fn lerp_angle(a: f64, b: f64, u: f64) -> f64 {
    let d = (b - a + std::f64::consts::PI).rem_euclid(std::f64::consts::TAU) - std::f64::consts::PI;
    a + u * d
}

impl WithImu {
    /// Join the live source `inner` with the IMU `spec` (`bno08x-rvc:PORT`) mounted as `mount`.
    pub fn open(inner: Box<dyn Source>, spec: &str, mount: ImuMount) -> Result<WithImu, ImuError> {
        let bad = |why: String| ImuError::Spec { spec: spec.into(), why };
        let (kind, path) = spec.split_once(':').ok_or_else(|| bad("use bno08x-rvc:PORT".into()))?;
        if kind != "bno08x-rvc" {
            return Err(bad(format!("unknown IMU {kind:?} (use bno08x-rvc:PORT)")));
        }
        let epoch = inner.epoch().ok_or_else(|| {
            bad("needs a live range source on the same clock (tfluna:PORT, tfmini-s:PORT, tfmini-plus:PORT)".into())
        })?;
        let port = open_port(path, bno08x::BAUD).map_err(ImuError::Port)?;
        let shared = Arc::new(Mutex::new(Shared::default()));
        let stop = Arc::new(AtomicBool::new(false));
        let thread = {
            let (shared, stop, path) = (shared.clone(), stop.clone(), path.to_string());
            std::thread::spawn(move || read_imu(port, &path, epoch, mount, &shared, &stop))
        };
        Ok(WithImu {
            inner,
            path: path.to_string(),
            shared,
            stop,
            open_t_s: epoch.elapsed().as_secs_f64(),
            ok: true,
            faults: 0,
            last_sample_t_s: None,
            pending: VecDeque::new(),
            thread: Some(thread),
        })
    }

    /// Why the IMU cannot be trusted at `t_s`, if it cannot.
    fn trouble(&self, g: &Shared, t_s: f64) -> Option<String> {
        match g.frames.back() {
            None if t_s - self.open_t_s > FIRST_FRAME_S => {
                return Some(format!(
                    "IMU {}: no valid frame in the {:.0} ms since it was opened",
                    self.path,
                    1000.0 * (t_s - self.open_t_s)
                ));
            }
            Some(&(t, _)) if t_s - t > STALL_S => {
                return Some(format!("IMU {}: no valid frame for {:.0} ms", self.path, 1000.0 * (t_s - t)));
            }
            _ => {}
        }
        let bad = g.bad.iter().filter(|&&b| b > t_s - GARBLED_WINDOW_S).count();
        (bad >= GARBLED_FRAMES).then(|| {
            format!(
                "IMU {}: garbled ({bad} frames rejected in {:.0} ms: bad checksums or fields)",
                self.path,
                1000.0 * GARBLED_WINDOW_S
            )
        })
    }

    fn trusted_again(&self, g: &Shared, t_s: f64) -> bool {
        let recent = g.frames.iter().rev().take_while(|f| f.0 > t_s - STALL_S).count();
        recent >= RECOVER_FRAMES && self.trouble(g, t_s).is_none()
    }

    /// The pose at `t_s`: interpolated between the frames around it, or the nearest one within
    /// [`HOLD_S`]; `None` without a frame that near.
    fn pose_at(g: &Shared, t_s: f64) -> Option<DevicePose> {
        let k = g.frames.partition_point(|f| f.0 < t_s);
        let before = k.checked_sub(1).and_then(|i| g.frames.get(i));
        let after = g.frames.get(k);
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

    fn lock(&self) -> std::sync::MutexGuard<'_, Shared> {
        self.shared.lock().unwrap_or_else(|e| e.into_inner())
    }

    /// Wait (at most [`WAIT_S`]) for a frame at or after `t_s` when the IMU is flowing.
    fn wait_for_frame_after(&self, t_s: f64) {
        let deadline = Instant::now() + Duration::from_secs_f64(WAIT_S);
        loop {
            let latest = self.lock().frames.back().map(|f| f.0);
            match latest {
                Some(t) if t < t_s && t_s - t < 1.5 * HOLD_S && Instant::now() < deadline => {
                    std::thread::sleep(Duration::from_millis(1))
                }
                _ => return,
            }
        }
    }
}

/// The reader thread: frames to poses on the sample clock, until `stop`.
fn read_imu(
    port: Box<dyn serialport::SerialPort>,
    path: &str,
    epoch: Instant,
    mount: ImuMount,
    shared: &Mutex<Shared>,
    stop: &AtomicBool,
) {
    let mut port = Some(port);
    let mut parser = RvcParser::new();
    let mut clock = RvcClock::new(bno08x::RATE_HZ);
    let mut last_index: Option<u8> = None;
    let mut buf = [0u8; 512];
    let mut last_open_try = Instant::now();
    while !stop.load(Ordering::Relaxed) {
        let Some(p) = port.as_mut() else {
            if last_open_try.elapsed() > Duration::from_millis(200) {
                last_open_try = Instant::now();
                port = open_port(path, bno08x::BAUD).ok();
            }
            std::thread::sleep(Duration::from_millis(20));
            continue;
        };
        let n = match p.read(&mut buf) {
            Ok(n) => n,
            Err(e) if matches!(e.kind(), std::io::ErrorKind::TimedOut | std::io::ErrorKind::Interrupted) => 0,
            Err(e) => {
                let mut g = shared.lock().unwrap_or_else(|e| e.into_inner());
                g.warnings.push(format!("IMU {path}: read failed: {e}; waiting for it"));
                port = None;
                last_open_try = Instant::now();
                continue;
            }
        };
        if n == 0 {
            continue;
        }
        let arrival_s = epoch.elapsed().as_secs_f64();
        let mut g = shared.lock().unwrap_or_else(|e| e.into_inner());
        for &b in &buf[..n] {
            match parser.push_checked(b) {
                Some(Ok(r)) => {
                    if let Some(i) = last_index {
                        g.lost += (r.index.wrapping_sub(i).max(1) - 1) as u64;
                    }
                    last_index = Some(r.index);
                    let t = clock.stamp(r.index, arrival_s);
                    g.frames.push_back((t, device_pose(&r, &mount)));
                    if g.frames.len() > 512 {
                        g.frames.pop_front();
                    }
                }
                Some(Err(_)) => {
                    g.bad.push_back(arrival_s);
                    if g.bad.len() > 64 {
                        g.bad.pop_front();
                    }
                }
                None => {}
            }
        }
        g.stats = parser.stats();
    }
}

impl Source for WithImu {
    fn next(&mut self) -> Step {
        if let Some(s) = self.pending.pop_front() {
            return s;
        }
        let warnings = std::mem::take(&mut self.lock().warnings);
        if let Some(w) = warnings.into_iter().next() {
            return Step::Warning(w);
        }
        match self.inner.next() {
            Step::Sample(mut s) => {
                self.wait_for_frame_after(s.t_s);
                let g = self.lock();
                let mut event = None;
                if self.ok {
                    if let Some(message) = self.trouble(&g, s.t_s) {
                        event = Some(Step::PitchFault { t_s: s.t_s, message });
                    }
                } else if self.trusted_again(&g, s.t_s) {
                    event = Some(Step::PitchRecovered { t_s: s.t_s });
                }
                let ok = match &event {
                    Some(Step::PitchFault { .. }) => false,
                    Some(_) => true,
                    None => self.ok,
                };
                let pose = if ok { Self::pose_at(&g, s.t_s) } else { None };
                let accel = pose.and_then(|p| sample_accel(&g.frames, self.last_sample_t_s, s.t_s, &p));
                drop(g);
                s.pitch_rad = pose.map(|p| p.pitch_rad);
                s.accel_m_s2 = accel;
                self.last_sample_t_s = Some(s.t_s);
                self.ok = ok;
                match event {
                    Some(e) => {
                        self.faults += matches!(e, Step::PitchFault { .. }) as u64;
                        self.pending.push_back(Step::Sample(s));
                        e
                    }
                    None => Step::Sample(s),
                }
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
    fn has_accel(&self) -> bool {
        // UART-RVC reports the acceleration with every angle.
        true
    }
    fn epoch(&self) -> Option<Instant> {
        self.inner.epoch()
    }
    fn default_noise(&self) -> Option<crate::source::DefaultNoise> {
        self.inner.default_noise()
    }
    fn report(&self) -> String {
        let g = self.lock();
        let s = g.stats;
        format!(
            "{}; IMU bno08x-rvc {}: {} frames, {} checksum errors, {} implausible frames, {} garbage bytes skipped, {} frames lost (index gaps), {} faults",
            self.inner.report(),
            self.path,
            s.frames,
            s.checksum_errors,
            s.implausible,
            s.skipped_bytes,
            g.lost,
            self.faults
        )
    }
}

impl Drop for WithImu {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::Relaxed);
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn clock_spreads_a_burst_and_never_stamps_after_arrival() {
        let mut c = RvcClock::new(100.0);
        assert_eq!(c.stamp(10, 1.000), 1.000);
        // Three frames read at once, 30 ms later.
        let t: Vec<f64> = [11u8, 12, 13].iter().map(|&i| c.stamp(i, 1.031)).collect();
        assert!(t[0] < t[1] && t[1] < t[2] && t[2] <= 1.031, "{t:?}");
        assert!((t[1] - t[0] - 0.01).abs() < 0.002 && (t[0] - 1.01).abs() < 0.002, "{t:?}");
        // An index that wraps, and a lost frame: 255 -> 1 is two periods.
        let mut c = RvcClock::new(100.0);
        c.stamp(254, 0.0);
        let a = c.stamp(255, 0.0105);
        let b = c.stamp(1, 0.0305);
        assert!((b - a - 0.02).abs() < 0.002, "{a} {b}");
        // A long gap restarts from the arrival.
        assert_eq!(c.stamp(2, 5.0), 5.0);
    }

    #[test]
    fn a_sample_carries_the_mean_acceleration_since_the_last_one() {
        // 100 Hz frames whose vertical acceleration is 10 m/s^2 at one frame (a jolt, at
        // 0.07 s) and 0 otherwise; camera samples at 15 Hz.
        let frames: VecDeque<(f64, DevicePose)> = (0..40)
            .map(|k| {
                let a = if k == 7 { 10.0 } else { 0.0 };
                (k as f64 * 0.01, DevicePose { pitch_rad: -0.5, accel_m_s2: Some([0.0, a]) })
            })
            .collect();
        let pose = |t: f64| DevicePose {
            pitch_rad: -0.5,
            accel_m_s2: Some([0.0, if t == 0.1 { 10.0 } else { 0.0 }]),
        };
        // The first sample has nothing before it: its own reading.
        assert_eq!(sample_accel(&frames, None, 0.1, &pose(0.1)), Some([0.0, 10.0]));
        // A frame later: the jolt is a tenth of a 1/15 s frame's share, not the whole.
        let (t0, t1) = (0.1 - 1.0 / 15.0, 0.1);
        let m = sample_accel(&frames, Some(t0), t1, &pose(t1)).unwrap();
        assert!((m[1] - 10.0 * 0.01 * 15.0).abs() < 1e-9, "{m:?}");
        // Past the frames' end (a stall) there is none.
        assert_eq!(sample_accel(&frames, Some(0.40), 0.45, &pose(0.45)), None);
    }

    #[test]
    fn mounts_parse_and_errors_name_the_item() {
        assert_eq!(parse_mount("").unwrap(), ImuMount::default());
        let m = parse_mount("axis=y, flip,offset-deg=-2.5,gravity=removed").unwrap();
        assert_eq!(m.beam_axis, BeamAxis::Y);
        assert!(m.flip && !m.accel_includes_gravity);
        assert!((m.pitch_offset_rad - (-2.5f64).to_radians()).abs() < 1e-12);
        let e = parse_mount("axis=z").unwrap_err().to_string();
        assert!(e.contains("axis=z"), "{e}");
        assert!(parse_mount("offset-deg=nan").unwrap_err().to_string().contains("offset-deg"));
    }

    #[test]
    fn poses_interpolate_and_do_not_reach_far() {
        let p = |x: f64| DevicePose { pitch_rad: x, accel_m_s2: Some([x, -x]) };
        let g =
            Shared { frames: [(1.00, p(0.1)), (1.01, p(0.2)), (1.10, p(0.5))].into(), ..Default::default() };
        let a = WithImu::pose_at(&g, 1.005).unwrap();
        assert!((a.pitch_rad - 0.15).abs() < 1e-9 && (a.accel_m_s2.unwrap()[1] + 0.15).abs() < 1e-9);
        assert_eq!(WithImu::pose_at(&g, 1.05), None, "40 ms from the nearest frame");
        assert_eq!(WithImu::pose_at(&g, 1.025).map(|p| p.pitch_rad), Some(0.2), "held 15 ms");
        assert_eq!(WithImu::pose_at(&g, 0.9), None);
        assert!((lerp_angle(3.1, -3.1, 0.5).abs() - std::f64::consts::PI).abs() < 0.01);
    }
}
