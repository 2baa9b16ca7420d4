//! vcane-pipeline: the running device. Sources ([`source`]) feed range samples through the
//! tracker and the cue engine ([`run`], configured by [`config`]) into sinks ([`sink`]), each
//! stage on its own thread; sessions are recorded for exact replay. Live serial sensors are
//! timed by their frame clock ([`clock`]).
#![warn(missing_docs)]

pub mod calibration;
pub mod clock;
pub mod config;
pub mod imu;
pub mod latency;
pub mod run;
pub mod sink;
pub mod source;
pub mod validate;

pub use config::Config;
pub use run::{RunOptions, RunReport, process_offline, run};
