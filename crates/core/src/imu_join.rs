//! The rules by which a fusion IMU's frames are joined to the range samples, shared by the host
//! pipeline (`vcane run --imu`) and the firmware so that both judge and time the IMU alike: how
//! long a silence is a stall, how many rejected frames make it garbled, how near a frame must be
//! to a sample to give it a pose, how its acceleration is averaged over the time since the last
//! sample, and the clock that times each frame on the range source's clock.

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
/// Longest time before a sample its acceleration is averaged over, seconds (the slowest
/// camera's frame period and a dropped frame): after a longer gap, over its last part only.
pub const MEAN_SPAN_MAX_S: f64 = 0.15;

/// The mean acceleration over `[from_s, to_s]` of frames given as `(time, acceleration)`,
/// oldest first, m/s^2 ([`crate::RangeSample::accel_m_s2`]): taken as linear between two frames
/// and held for at most [`HOLD_S`] before the first and after the last. `None` if a frame over
/// the interval lacks the acceleration, two of them are more than two [`HOLD_S`] apart (a stall)
/// or none is that near an end, or the interval is empty.
pub fn mean_accel_m_s2(
    frames: impl IntoIterator<Item = (f64, Option<[f64; 2]>)>,
    from_s: f64,
    to_s: f64,
) -> Option<[f64; 2]> {
    let span = to_s - from_s;
    if !(span > 0.0) {
        return None;
    }
    let mut sum = [0.0; 2];
    let mut reached = from_s;
    let mut last: Option<(f64, Option<[f64; 2]>)> = None;
    for (t, a) in frames {
        match last {
            Some((t0, a0)) => {
                let (lo, hi) = (t0.max(from_s), t.min(to_s));
                if hi > lo {
                    if t - t0 > 2.0 * HOLD_S + 1e-9 {
                        return None;
                    }
                    let (a0, a1) = (a0?, a?);
                    // Linear over the overlap: its mean is the value at the overlap's middle
                    // (one division: the firmware's doubles are software).
                    let u = (0.5 * (lo + hi) - t0) / (t - t0);
                    for i in 0..2 {
                        sum[i] += (hi - lo) * (a0[i] + (a1[i] - a0[i]) * u);
                    }
                    reached = hi;
                }
            }
            // The first frame comes after the interval starts: held back to it.
            None if t > from_s => {
                if t - from_s > HOLD_S {
                    return None;
                }
                let a = a?;
                let hi = t.min(to_s);
                for i in 0..2 {
                    sum[i] += a[i] * (hi - from_s);
                }
                reached = hi;
            }
            None => {}
        }
        last = Some((t, a));
        if t >= to_s {
            break;
        }
    }
    if reached < to_s {
        // The last frame is older than the interval's end: held on to it.
        let (t, a) = last?;
        if to_s - t > HOLD_S {
            return None;
        }
        let a = a?;
        for i in 0..2 {
            sum[i] += a[i] * (to_s - reached);
        }
    }
    Some([sum[0] / span, sum[1] / span])
}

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

#[cfg(test)]
mod mean_tests {
    use super::*;

    fn frames(
        rate_hz: f64,
        n: usize,
        f: impl Fn(f64) -> f64,
    ) -> impl Iterator<Item = (f64, Option<[f64; 2]>)> {
        (0..n).map(move |k| {
            let t = k as f64 / rate_hz;
            (t, Some([0.0, f(t)]))
        })
    }

    #[test]
    fn a_linear_acceleration_averages_to_its_middle_value() {
        let m = mean_accel_m_s2(frames(100.0, 50, |t| 2.0 * t), 0.103, 0.17).unwrap();
        assert!((m[1] - (0.103 + 0.17)).abs() < 1e-12, "{m:?}");
    }

    #[test]
    fn a_jolt_between_two_samples_counts_for_its_share_of_the_interval() {
        // 10 m/s^2 for one 10 ms frame in a 1/15 s camera frame: not 10, not 0.
        let m = mean_accel_m_s2(
            frames(100.0, 20, |t| if (t - 0.05).abs() < 1e-9 { 10.0 } else { 0.0 }),
            0.0,
            1.0 / 15.0,
        )
        .unwrap();
        assert!((m[1] - 10.0 * 0.01 * 15.0).abs() < 1e-9, "{m:?}");
    }

    #[test]
    fn the_ends_are_held_only_briefly_and_a_stall_gives_nothing() {
        // Frames from 0 to 0.1 s: an interval to 0.115 s is held on the last one, to 0.13 s not.
        assert!(mean_accel_m_s2(frames(100.0, 11, |_| 1.0), 0.05, 0.115).is_some());
        assert_eq!(mean_accel_m_s2(frames(100.0, 11, |_| 1.0), 0.05, 0.13), None);
        let gappy = [(0.0, Some([0.0, 1.0])), (0.01, Some([0.0, 1.0])), (0.08, Some([0.0, 1.0]))];
        assert_eq!(mean_accel_m_s2(gappy, 0.0, 0.07), None);
        let missing = [(0.0, Some([0.0, 1.0])), (0.01, None), (0.02, Some([0.0, 1.0]))];
        assert_eq!(mean_accel_m_s2(missing, 0.0, 0.02), None);
        assert_eq!(mean_accel_m_s2(frames(100.0, 11, |_| 1.0), 0.05, 0.05), None);
    }
}
