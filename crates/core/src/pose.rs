//! The device's pose from a fusion IMU: how the IMU sits in the device ([`ImuMount`]), and an
//! IMU reading turned into what the trackers use ([`device_pose`]): the beam's pointing angle
//! (`pitch_rad`, positive up, as in [`crate::RangeSample::pitch_rad`]) and the device's linear
//! acceleration in the world frame, gravity removed, `[forward, up]` in m/s^2 (forward being the
//! horizontal direction the beam points in).
//!
//! Convention: the IMU's angles are read as intrinsic Z-Y-X Euler angles (yaw about Z, then
//! pitch about the new Y, then roll about the new X, the order the BNO08x datasheet gives), with
//! the world's Z up, pitch positive when it raises the X axis above the horizon and roll positive
//! when it raises the Y axis. The world's "up" seen in the IMU's axes is then
//! `u = [sin pitch, cos pitch sin roll, cos pitch cos roll]`; yaw does not enter (the forward
//! direction is the beam's own). An IMU whose pitch (or roll) has the other sign is described by
//! [`ImuMount::flip`]; the mount must be checked once on the device by tilting it. The
//! accelerometer measures the specific force `f = a + g u` (gravity's reaction included), so
//! `a_up = f . u - g` and `a_forward = f . h`, `h` the unit horizontal projection of the beam.

use crate::wire::bno08x::{ImuReading, STANDARD_GRAVITY_M_S2};

/// Which of the IMU's axes points along the beam.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum BeamAxis {
    /// The IMU's X axis: the beam's angle is the IMU's pitch.
    #[default]
    X,
    /// The IMU's Y axis: the beam's angle is the IMU's roll.
    Y,
}

/// How the IMU is mounted in the device (plain data).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ImuMount {
    /// The IMU axis along the beam.
    pub beam_axis: BeamAxis,
    /// The IMU's angle about the beam's elevation axis (its pitch for [`BeamAxis::X`], its roll
    /// for [`BeamAxis::Y`]) grows when the beam goes *down*: flip its sign.
    pub flip: bool,
    /// The beam's angle above the IMU's beam axis, radians (a mounting misalignment, measured
    /// in the plane of that axis and the IMU's Z axis).
    pub pitch_offset_rad: f64,
    /// The IMU's accelerations include gravity (the BNO08x UART-RVC ones do): remove it.
    pub accel_includes_gravity: bool,
}

impl Default for ImuMount {
    /// The IMU's X axis along the beam, its pitch the beam's angle positive up, no offset,
    /// gravity in the accelerations.
    fn default() -> Self {
        ImuMount { beam_axis: BeamAxis::X, flip: false, pitch_offset_rad: 0.0, accel_includes_gravity: true }
    }
}

/// What the trackers need from an IMU reading.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct DevicePose {
    /// The beam's angle above the horizon, radians, positive up.
    pub pitch_rad: f64,
    /// The device's linear acceleration in the world frame, `[forward, up]`, m/s^2, gravity
    /// removed; `None` when the beam points straight up or down (no forward direction).
    pub accel_m_s2: Option<[f64; 2]>,
}

fn dot(a: [f64; 3], b: [f64; 3]) -> f64 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}

/// The world's up direction in the IMU's axes, for the reading's angles as the mount reads them.
pub fn up_in_imu(r: &ImuReading, mount: &ImuMount) -> [f64; 3] {
    let s = if mount.flip { -1.0 } else { 1.0 };
    let (pitch, roll) = match mount.beam_axis {
        BeamAxis::X => (s * r.pitch_rad, r.roll_rad),
        BeamAxis::Y => (r.pitch_rad, s * r.roll_rad),
    };
    let (sp, cp) = libm::sincos(pitch);
    let (sr, cr) = libm::sincos(roll);
    [sp, cp * sr, cp * cr]
}

/// The beam's direction in the IMU's axes (unit vector).
pub fn beam_in_imu(mount: &ImuMount) -> [f64; 3] {
    let (so, co) = libm::sincos(mount.pitch_offset_rad);
    match mount.beam_axis {
        BeamAxis::X => [co, 0.0, so],
        BeamAxis::Y => [0.0, co, so],
    }
}

/// The device's pointing angle and world-frame linear acceleration from an IMU reading.
///
/// With the IMU level in bank (no roll about the beam), the pitch is the mount's angle plus
/// [`ImuMount::pitch_offset_rad`]; in general it is the elevation of the beam direction.
pub fn device_pose(r: &ImuReading, mount: &ImuMount) -> DevicePose {
    let u = up_in_imu(r, mount);
    let b = beam_in_imu(mount);
    let sin_el = dot(b, u).clamp(-1.0, 1.0);
    let pitch_rad = libm::asin(sin_el);
    let f = r.accel_m_s2;
    let g = if mount.accel_includes_gravity { STANDARD_GRAVITY_M_S2 } else { 0.0 };
    let up = dot(f, u) - g;
    // The beam's horizontal projection, of length cos(pitch).
    let h = [b[0] - sin_el * u[0], b[1] - sin_el * u[1], b[2] - sin_el * u[2]];
    let n = libm::sqrt(dot(h, h));
    let accel_m_s2 = (n > 1e-6 && f.iter().all(|x| x.is_finite())).then(|| [dot(f, h) / n, up]);
    DevicePose { pitch_rad, accel_m_s2 }
}

#[cfg(test)]
mod tests {
    use super::*;

    const G: f64 = STANDARD_GRAVITY_M_S2;

    fn reading(yaw_deg: f64, pitch_deg: f64, roll_deg: f64, accel: [f64; 3]) -> ImuReading {
        ImuReading {
            index: 0,
            yaw_rad: yaw_deg.to_radians(),
            pitch_rad: pitch_deg.to_radians(),
            roll_rad: roll_deg.to_radians(),
            accel_m_s2: accel,
        }
    }

    fn close(p: DevicePose, pitch_deg: f64, accel: [f64; 2]) {
        assert!((p.pitch_rad - pitch_deg.to_radians()).abs() < 1e-9, "{p:?}");
        let a = p.accel_m_s2.expect("a forward direction");
        assert!((a[0] - accel[0]).abs() < 1e-9 && (a[1] - accel[1]).abs() < 1e-9, "{p:?} vs {accel:?}");
    }

    #[test]
    fn level_and_still_is_no_acceleration_whatever_the_yaw() {
        for yaw in [0.0, 37.0, -170.0] {
            close(device_pose(&reading(yaw, 0.0, 0.0, [0.0, 0.0, G]), &ImuMount::default()), 0.0, [0.0, 0.0]);
        }
    }

    #[test]
    fn pitched_30_deg_and_still() {
        // At rest the accelerometer reads g along up: u = [sin 30, 0, cos 30] = [0.5, 0, 0.866].
        let r = reading(10.0, 30.0, 0.0, [0.5 * G, 0.0, 0.75f64.sqrt() * G]);
        close(device_pose(&r, &ImuMount::default()), 30.0, [0.0, 0.0]);
        // Banked 20 deg about the beam as well: u = [0.5, 0.866 sin 20, 0.866 cos 20].
        let (s, c) = 20f64.to_radians().sin_cos();
        let k = 0.75f64.sqrt();
        let r = reading(0.0, 30.0, 20.0, [0.5 * G, k * s * G, k * c * G]);
        close(device_pose(&r, &ImuMount::default()), 30.0, [0.0, 0.0]);
    }

    #[test]
    fn known_linear_accelerations() {
        // Level, 1.5 m/s^2 forward and 0.5 up: f = [1.5, 0, g + 0.5].
        let r = reading(0.0, 0.0, 0.0, [1.5, 0.0, G + 0.5]);
        close(device_pose(&r, &ImuMount::default()), 0.0, [1.5, 0.5]);
        // Pitched 30 deg up, 2 m/s^2 forward (horizontal): in the IMU's axes forward is
        // h = [cos 30, 0, -sin 30] and up u = [sin 30, 0, cos 30], so f = 2 h + g u.
        let k = 0.75f64.sqrt();
        let r = reading(0.0, 30.0, 0.0, [2.0 * k + 0.5 * G, 0.0, -1.0 + k * G]);
        close(device_pose(&r, &ImuMount::default()), 30.0, [2.0, 0.0]);
        // Straight up 1 m/s^2 while pitched 30 deg: f = (g + 1) u.
        let r = reading(0.0, 30.0, 0.0, [0.5 * (G + 1.0), 0.0, k * (G + 1.0)]);
        close(device_pose(&r, &ImuMount::default()), 30.0, [0.0, 1.0]);
    }

    #[test]
    fn mounts_flip_offset_axis_and_gravity() {
        let k = 0.75f64.sqrt();
        // Flipped: the IMU says -30 for a beam 30 deg up; physically its X axis is raised.
        let flip = ImuMount { flip: true, ..Default::default() };
        close(device_pose(&reading(0.0, -30.0, 0.0, [0.5 * G, 0.0, k * G]), &flip), 30.0, [0.0, 0.0]);
        // Beam along Y: the roll is the beam's angle.
        let y = ImuMount { beam_axis: BeamAxis::Y, ..Default::default() };
        close(device_pose(&reading(0.0, 0.0, 30.0, [0.0, 0.5 * G, k * G]), &y), 30.0, [0.0, 0.0]);
        // Beam 10 deg above the IMU's X axis; the IMU level.
        let off = ImuMount { pitch_offset_rad: 10f64.to_radians(), ..Default::default() };
        close(device_pose(&reading(0.0, 0.0, 0.0, [0.0, 0.0, G]), &off), 10.0, [0.0, 0.0]);
        // An IMU that reports linear acceleration already.
        let lin = ImuMount { accel_includes_gravity: false, ..Default::default() };
        close(device_pose(&reading(0.0, 0.0, 0.0, [0.3, 0.0, -0.2]), &lin), 0.0, [0.3, -0.2]);
    }

    #[test]
    fn straight_down_has_no_forward() {
        let p = device_pose(&reading(0.0, -90.0, 0.0, [-G, 0.0, 0.0]), &ImuMount::default());
        assert!((p.pitch_rad + core::f64::consts::FRAC_PI_2).abs() < 1e-6);
        assert_eq!(p.accel_m_s2, None);
    }
}
