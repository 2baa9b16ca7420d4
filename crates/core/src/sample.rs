//! The range sample: what every source (simulator, camera pipeline, serial lidar, replay) emits
//! and what the trackers and cues consume. Its CSV form is documented in `vcane-io`.

/// One range reading at one instant.
///
/// `range_m` is `None` when the sensor saw no return (nothing detected, out of range, an invalid
/// lidar reading): such samples are carried through the whole chain and never filled in.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RangeSample {
    /// Time of the reading, seconds from the start of the stream.
    pub t_s: f64,
    /// Measured range along the beam in metres, or `None` for "no return".
    pub range_m: Option<f64>,
    /// Pointing angle (pitch) of the beam in radians, positive up, when a gyro, an encoder or a
    /// scanner's bearing gives it.
    pub pitch_rad: Option<f64>,
    /// Linear acceleration of the sensor's optical centre, gravity removed, in the world frame:
    /// `[forward, up]` in m/s^2, forward being the horizontal direction the device points in
    /// (what a fusion IMU reports), when an IMU gives it: its mean over the time since the
    /// previous sample (the IMU's readings in between averaged, [`crate::imu_join`]), so that
    /// the velocity's change between two samples is exact. A single reading at a camera's
    /// 15-30 Hz would alias the hand's jolts (on the real hand traces a point reading is
    /// 0.8-4.1 m/s^2 RMS off the mean over the frame: `cargo run --release -p vcane-eval --example
    /// accdiag`).
    pub accel_m_s2: Option<[f64; 2]>,
}

impl RangeSample {
    /// A sample with a return and no pointing angle.
    pub const fn new(t_s: f64, range_m: f64) -> Self {
        Self { t_s, range_m: Some(range_m), pitch_rad: None, accel_m_s2: None }
    }

    /// A sample without a return.
    pub const fn no_return(t_s: f64) -> Self {
        Self { t_s, range_m: None, pitch_rad: None, accel_m_s2: None }
    }

    /// The same sample with its pointing angle set.
    pub const fn with_pitch(mut self, pitch_rad: f64) -> Self {
        self.pitch_rad = Some(pitch_rad);
        self
    }

    /// The same sample with the optical centre's acceleration `[forward, up]` set, m/s^2.
    pub const fn with_accel(mut self, accel_m_s2: [f64; 2]) -> Self {
        self.accel_m_s2 = Some(accel_m_s2);
        self
    }
}
