//! vcane-core: the algorithms of the virtual white cane, free of I/O and allocation.
//!
//! Everything here builds with `#![no_std]` (disable the default `std` feature) so that it can run
//! on a microcontroller-class processor. Modules, in data-flow order:
//!
//! - [`geometry`]: the triangulation sensor of the paper's section 2.1 (Eq 1-4, 6, 12).
//! - [`image`]: zero-copy views of 8-bit frames; [`spot`]: the laser return in a frame
//!   (section 2.2: band, matched filters, sub-pixel, epipolar self-calibration);
//!   [`exposure`]: light compensation (section 2.2.2); [`ranging`]: frame to range.
//! - [`sample`]: the one range-sample type every source produces and every consumer reads.
//! - [`plane`]: the planar-patch range identities of section 3 (Eq 8, 9) shared by the
//!   simulator's tests and the trackers.
//! - [`track`]: EKF trackers of the range profile and feature detection (section 3).
//! - [`discover`]: surfaces and edges to hazards (step, stairs, wall, obstacle, ramp).
//! - [`cue`]: the continuous range cue and the feature patterns for the hand or the ear.
//! - [`pose`]: an IMU's mounting, and its readings as the device's pointing angle and the
//!   world-frame acceleration of the walking hand; [`imu_join`]: the rules and the frame clock
//!   by which the IMU's frames are joined to the range samples; [`gait`]: whether the user walks.
//! - [`wire`]: byte-level frames of serial 1-D lidars (Benewake TF-Luna, TFmini-S, TFmini Plus)
//!   and of the BNO08x IMU's UART-RVC mode.
#![cfg_attr(not(feature = "std"), no_std)]
#![forbid(unsafe_code)]
#![warn(missing_docs)]

pub mod bob;
pub mod cue;
pub mod discover;
pub mod exposure;
pub mod gait;
pub mod geometry;
pub mod image;
pub mod imu_join;
pub mod plane;
pub mod pose;
pub mod ranging;
pub mod sample;
pub mod spot;
pub mod track;
pub mod wire;

pub use geometry::{GeometryError, RangeModel, Sensor};
pub use sample::RangeSample;
