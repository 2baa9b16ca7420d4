//! vcane-core: the algorithms of the virtual white cane, free of I/O and allocation.
//!
//! Everything here builds with `#![no_std]` (disable the default `std` feature) so that it can run
//! on a microcontroller-class processor. Modules, in data-flow order:
//!
//! - [`geometry`]: the triangulation sensor of the paper's section 2.1 (Eq 1-4, 6, 12).
//! - [`sample`]: the one range-sample type every source produces and every consumer reads.
//! - [`plane`]: the planar-patch range identities of section 3 (Eq 8, 9) shared by the
//!   simulator's tests and the trackers.
//! - [`track`]: EKF trackers of the range profile and feature detection (section 3).
#![cfg_attr(not(feature = "std"), no_std)]
#![forbid(unsafe_code)]
#![warn(missing_docs)]

pub mod geometry;
pub mod plane;
pub mod sample;
pub mod track;

pub use geometry::{GeometryError, Sensor};
pub use sample::RangeSample;
