//! The trackers the firmware runs, the ones the host pipeline picks with `model = "auto"`, the
//! default `rule`, `offset_forward_m`, `tremor_deg` and `turn_jerk`, and `noise =
//! "const:0.01,0.005"` (the TF-Luna's 1 cm + 0.5 %):
//!
//! - with the BNO08x (`vcane run --source tfluna:PORT --imu bno08x-rvc:PORT`): the known-angle
//!   model ([`with_imu`]), the IMU mounted as [`IMU_MOUNT`] (the pipeline's default
//!   `--imu-mount`);
//! - without it, or while the IMU is in a fault: the range-only model ([`range_only`]).
//!
//! The host test `tests/qemu_firmware.rs` includes this file and checks it against the
//! pipeline's configuration, so host and firmware run the same trackers.

use vcane_core::pose::{BeamAxis, ImuMount};
use vcane_core::track::tuned::{self, ModelKind, Settings};
use vcane_core::track::{DecisionRule, ObservationNoise};

/// The sensor's offset ahead of the wrist axis the tracker assumes, metres (the pipeline's
/// default `tracker.offset_forward_m`).
pub const OFFSET_FORWARD_M: f64 = 0.13;

/// RMS tremor the range-only model allows, degrees (the pipeline's default `tracker.tremor_deg`).
pub const TREMOR_DEG: f64 = 0.3;

/// The TF-Luna's range noise: `sigma = SIGMA_M + RELATIVE * range`.
pub const LIDAR_NOISE: ObservationNoise = ObservationNoise::Constant { sigma_m: 0.01, relative: 0.005 };

/// How the BNO08x sits in the device: its X axis along the beam, its pitch the beam's angle
/// (positive up), no offset, gravity in its accelerations (the pipeline's default mount).
pub const IMU_MOUNT: ImuMount =
    ImuMount { beam_axis: BeamAxis::X, flip: false, pitch_offset_rad: 0.0, accel_includes_gravity: true };

/// Whether the device has a BNO08x on its second UART: the real board's setting (passed to
/// `Nrf52840Board::new`); the emulated board takes it from the session's header instead.
pub const IMU_FITTED: bool = true;

/// The settings of the tracker with the IMU's pitch: the known-angle model.
pub fn with_imu() -> Settings {
    let model = ModelKind::KnownAngle;
    let rule = DecisionRule::Confirm;
    Settings {
        model,
        rule,
        gate_probability: tuned::default_gate(model, rule),
        process_noise: tuned::PLANE_NOISE,
        turn_jerk: tuned::RANGE_ONLY_TURN_JERK,
        offset_forward_m: OFFSET_FORWARD_M,
        noise: LIDAR_NOISE,
        pitch_sigma_rad: tuned::PITCH_SIGMA_RAD,
    }
}

/// The settings of the range-only tracker (no IMU, so no pitch).
pub fn range_only() -> Settings {
    let model = ModelKind::RangeOnly;
    let rule = DecisionRule::Confirm;
    Settings {
        model,
        rule,
        gate_probability: tuned::default_gate(model, rule),
        process_noise: TREMOR_DEG.to_radians(),
        turn_jerk: tuned::RANGE_ONLY_TURN_JERK,
        offset_forward_m: OFFSET_FORWARD_M,
        noise: LIDAR_NOISE,
        pitch_sigma_rad: tuned::PITCH_SIGMA_RAD,
    }
}
