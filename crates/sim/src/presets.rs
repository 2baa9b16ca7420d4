//! Ready-made conditions: a cane user's walk and a MEMS IMU, as the demo (`vcane demo`) and the
//! live simulated walker (`vcane run --source sim-walk:SCENE`) use them. The evaluation draws
//! its own from wider ranges (`vcane_eval::suite`).

use crate::gait::{Gait, GaitParams};
use crate::ground::WalkedGround;
use crate::motion::{Hand, Motion, MotionConfig, Trajectory};
use crate::noise::{AccelNoise, ImuPart, PitchNoise};
use crate::{Scene, SimError};

/// The walk's speed, m/s (a cautious cane user's) ...
pub const WALK_M_S: f64 = 0.7;
/// ... the sweeps' angular speed, deg/s ...
pub const OMEGA_DEG_S: f64 = 30.0;
/// ... the step frequency, Hz, the hand's peak bob, metres, and its RMS pitch wobble, degrees.
pub const STEP_HZ: f64 = 1.9;
/// See [`STEP_HZ`].
pub const BOB_PEAK_M: f64 = 0.025;
/// See [`STEP_HZ`].
pub const WOBBLE_DEG: f64 = 2.0;
/// The body's forward surge at each step, peak, metres.
pub const SURGE_PEAK_M: f64 = 0.008;
/// The sensor ahead of the wrist, metres.
pub const OFFSET_M: f64 = 0.12;

/// A cane user walking through `scene` to `end_wrist_x_m` (the wrist's position as the last of
/// `sweeps` up-and-down sweeps ends), the body going up and down with the ground; the scene's
/// first floor is made to reach back under the whole walk. Refused when the walk would step
/// onto a face higher than a step.
pub fn cane_walk(scene: &mut Scene, end_wrist_x_m: f64, sweeps: u32, seed: u64) -> Result<Motion, SimError> {
    let d = scene.device;
    let config = |wrist_x_m: f64| MotionConfig {
        hand: Hand {
            wrist_x_m,
            wrist_height_m: d.wrist_height_m,
            offset_forward_m: OFFSET_M,
            offset_up_m: 0.0,
            walk_speed_m_s: WALK_M_S,
        },
        trajectory: Trajectory::Sweeps { count: sweeps },
        pitch_start_rad: d.pitch_start_deg.to_radians(),
        pitch_end_rad: d.pitch_end_deg.to_radians(),
        omega_rad_s: OMEGA_DEG_S.to_radians(),
        speed_variation: 0.15,
        speed_variation_period_s: 1.5,
        tremor_rms_rad: 0.03f64.to_radians(),
        tremor_band_hz: (6.0, 12.0),
        gait: Gait::Parametric(GaitParams {
            step_hz: STEP_HZ,
            vertical_peak_m: BOB_PEAK_M,
            harmonic: 0.25,
            surge_peak_m: SURGE_PEAK_M,
            pitch_rms_rad: WOBBLE_DEG.to_radians(),
            phases: [0.4, 1.9, 2.8, 5.1],
        }),
        seed,
    };
    let walked_m = WALK_M_S * Motion::new(config(0.0))?.duration_s();
    let start_m = end_wrist_x_m - walked_m;
    let first_m = scene.segments.first().map_or(start_m, |s| s.from[0]);
    scene.extend_start_m(first_m - start_m + 1.0);
    Motion::new(config(start_m))?.on_ground(WalkedGround::of_scene(scene))
}

/// A BMI160-class IMU with its fusion's pitch (a residual bias of 0.1 deg/s after a power-on
/// calibration, its angle random walk, 0.5 % scale error, readings 5 ms older than the range
/// sample's) and linear acceleration (0.05 m/s^2 of noise, a few hundredths of bias).
pub fn mems_imu() -> (PitchNoise, AccelNoise) {
    (
        PitchNoise {
            bias_rad_s: 0.1f64.to_radians(),
            sigma_rad: 0.02f64.to_radians(),
            arw_rad_s_rt_hz: ImuPart::Bmi160.gyro_density_rad_s_rt_hz(),
            scale_error: 0.005,
            lag_s: 0.005,
        },
        AccelNoise { sigma_m_s2: 0.05, bias_m_s2: [0.03, -0.02] },
    )
}
