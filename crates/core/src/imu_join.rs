//! The rules by which a fusion IMU's frames are joined to the range samples, shared by the host
//! pipeline (`vcane run --imu`) and the firmware so that both judge and time the IMU alike: how
//! long a silence is a stall, how many rejected frames make it garbled, how near a frame must be
//! to a sample to give it a pose, and the clock that times each frame on the range source's clock.

/// No valid frame for longer than this is a stall, seconds.
pub const STALL_S: f64 = 0.1;
/// The first valid frame must come this soon after the IMU is opened, seconds.
pub const FIRST_FRAME_S: f64 = 0.5;
/// This many rejected frames within [`GARBLED_WINDOW_S`] make the IMU garbled.
pub const GARBLED_FRAMES: usize = 2;
/// The window over which rejected frames are counted, seconds.
pub const GARBLED_WINDOW_S: f64 = 0.25;
/// Good frames within [`STALL_S`] needed to trust the IMU again after a fault.
pub const RECOVER_FRAMES: usize = 5;
/// A sample's pose is taken from frames at most this far from it in time, seconds (two frame
/// periods at 100 Hz); with no frame that near, the sample carries no pitch.
pub const HOLD_S: f64 = 0.02;
/// How long a sample waits for the IMU frame after it (to interpolate rather than hold), seconds.
pub const WAIT_S: f64 = 0.02;

/// The clock of a 100 Hz frame stream on the receiver's clock: each frame's time is the previous
/// one plus the frame periods its index says have passed, pulled a little towards its arrival
/// (the two clocks' rates differ slightly) and never later than it, so that several frames read
/// at once get their own times. A gap or an index that disagrees with the arrival times by more
/// than [`RvcClock::RESET_S`] starts again from the arrival.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RvcClock {
    period_s: f64,
    last: Option<(f64, u8)>,
}

impl RvcClock {
    /// Weight of the arrival time against the prediction.
    pub const GAIN: f64 = 0.05;
    /// Disagreement that restarts the clock, seconds.
    pub const RESET_S: f64 = 0.25;

    /// A clock for frames at `rate_hz`.
    pub fn new(rate_hz: f64) -> Self {
        RvcClock { period_s: 1.0 / rate_hz, last: None }
    }

    /// The time of the frame with `index` that arrived at `arrival_s` (same clock as the result).
    pub fn stamp(&mut self, index: u8, arrival_s: f64) -> f64 {
        let t = match self.last {
            Some((t_prev, i_prev)) => {
                let frames = index.wrapping_sub(i_prev).max(1) as f64;
                let predicted = t_prev + frames * self.period_s;
                if libm::fabs(arrival_s - predicted) > Self::RESET_S {
                    arrival_s
                } else {
                    (predicted + Self::GAIN * (arrival_s - predicted)).min(arrival_s)
                }
            }
            None => arrival_s,
        };
        self.last = Some((t, index));
        t
    }
}
