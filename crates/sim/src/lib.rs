//! vcane-sim: the simulator that stands in for hardware.
//!
//! - [`scene`]: the world as a vertical section (TOML format documented there);
//!   [`library`]: the built-in scenes.
//! - [`motion`]: the hand pivoting the device (trajectory, wrist offset, tremor, walking).
//! - [`gait`]: the walking hand's bob, surge and pitch wobble (real traces or parametric);
//!   [`ground`]: the curbs and steps a walker's body goes up and down with.
//! - [`raycast`]: where the beam meets the scene.
//! - [`noise`]: what a real sensor makes of the true range and pitch; [`presets`]: a cane
//!   user's walk and a MEMS IMU, ready-made.
//! - [`profile`]: sampled range profiles with their ground truth; [`hazards`]: the hazards a
//!   scene holds and which of them a sweep reaches.
//! - [`camera`]: 8-bit camera frames of the laser return (renderer, misaligned devices,
//!   distractors); [`sequence`]: frame sequences of a pivot with the device's light compensation.
#![warn(missing_docs)]

pub mod camera;
pub mod error;
pub mod gait;
pub mod ground;
pub mod hazards;
pub mod library;
pub mod motion;
pub mod noise;
pub mod presets;
pub mod profile;
pub mod raycast;
pub mod scene;
pub mod sequence;

pub use error::{FreeSpaceError, SimError};
pub use gait::{Gait, GaitParams, GaitTrace};
pub use ground::WalkedGround;
pub use motion::{Hand, Motion, MotionConfig, Pose, Trajectory};
pub use noise::{AccelNoise, ImuPart, NoiseConfig, PitchNoise, RangeNoise};
pub use profile::{Profile, SamplingConfig, SimSample, Transition, TransitionKind, simulate};
pub use scene::{Scene, SceneError, SurfaceKind};
