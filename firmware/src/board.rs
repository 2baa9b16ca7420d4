//! What the firmware needs from a board, and nothing more: the lidar's and the IMU's UART
//! receive streams, a PWM output for the vibration motor, a monotonic clock, a cycle counter
//! for profiling, a way to wait for the next event, and a line-oriented report channel.
//!
//! The emulated board ([`crate::qemu`]) and a real one implement this trait; everything else
//! (parsing, tracking, cues, the fault watchdog) is shared and lives in [`crate::app`].

use core::fmt;

/// Board support.
pub trait Board {
    /// Duty values run from 0 (motor off) to this value (fully on).
    const PWM_TOP: u16;

    /// Microseconds since boot, monotonic.
    fn now_us(&mut self) -> u64;

    /// CPU cycles since boot (for profiling; on the emulator, instructions executed).
    fn cycles(&mut self) -> u64;

    /// Copy the bytes the lidar's UART received since the last call into `buf`; returns how
    /// many (0 when none are waiting).
    fn read_lidar(&mut self, buf: &mut [u8]) -> usize;

    /// Whether the device has an IMU on its second UART (a build or board setting: an IMU that
    /// is fitted but silent is a fault, one that is not fitted is never looked for).
    fn imu_fitted(&self) -> bool {
        false
    }

    /// The same as [`Board::read_lidar`] for the IMU's UART (always 0 without one).
    fn read_imu(&mut self, buf: &mut [u8]) -> usize {
        let _ = buf;
        0
    }

    /// Set the motor's PWM duty, `0..=PWM_TOP` (larger values are clamped).
    fn set_motor_duty(&mut self, duty: u16);

    /// Sleep until the next control tick or received byte. Returns `false` when the input has
    /// ended for good (a recorded session played to its end; a real board never ends).
    fn wait(&mut self) -> bool;

    /// Write one line of report (semihosting on the emulator, a debug UART or RTT on a board).
    fn report(&mut self, line: fmt::Arguments<'_>);
}
