//! vcane firmware for a Cortex-M4F (thumbv7em-none-eabihf), no heap: the hand-held virtual white
//! cane with a TF-Luna lidar on a UART, an optional BNO08x IMU (UART-RVC) on another, and a vibration
//! motor on a PWM pin. The logic is in [`app`] and board-independent behind [`board::Board`];
//! the `qemu` build (the default) runs it on the emulated board ([`qemu`]) and prints what the
//! device decided and what it cost; the `nrf52840` build runs it on the real board ([`nrf52840`]).
#![no_std]
#![no_main]
#![deny(unsafe_code)]
#![warn(missing_docs)]

#[cfg(all(feature = "qemu", feature = "nrf52840"))]
compile_error!("pick one board: `qemu` (the default) or `--no-default-features --features nrf52840`");
#[cfg(not(any(feature = "qemu", feature = "nrf52840")))]
compile_error!("no board: enable the feature `qemu` (the default) or `nrf52840`");

pub mod app;
pub mod board;
pub mod imu;
#[cfg(feature = "nrf52840")]
pub mod nrf52840;
#[cfg(feature = "qemu")]
pub mod qemu;
pub mod session;
pub mod settings;

use cortex_m_rt::entry;
#[cfg(feature = "qemu")]
use cortex_m_semihosting::debug;
#[cfg(feature = "qemu")]
use panic_semihosting as _;

use board::Board;
#[cfg(feature = "qemu")]
use qemu::{HostFile, QemuBoard};

/// The session file's name: the last word of the command line, or `session.vfs`.
#[cfg(feature = "qemu")]
fn session_name(cmdline: &[u8]) -> &[u8] {
    let mut words = cmdline.split(|&c| c == b' ').filter(|w| !w.is_empty());
    let n = words.clone().count();
    match words.next_back() {
        Some(w) if n >= 2 => w,
        _ => b"session.vfs",
    }
}

#[cfg(feature = "qemu")]
#[entry]
fn main() -> ! {
    qemu::paint_stack();
    let Some(p) = cortex_m::Peripherals::take() else { exit(false) };
    let mut line = [0u8; 256];
    let name = session_name(qemu::command_line(&mut line));
    let file = match HostFile::open(name) {
        Ok(f) => f,
        Err(_) => {
            cortex_m_semihosting::hprintln!(
                "error: cannot open the session {:?}",
                core::str::from_utf8(name).unwrap_or("?")
            );
            exit(false)
        }
    };
    let mut board = QemuBoard::new(p.SYST, file);
    let c0 = board.cycles();
    let summary = app::run(&mut board);
    let total = board.cycles() - c0;
    app::report_summary(&mut board, &summary);
    let stack = qemu::stack_used();
    let changes = board.duty_changes;
    board.report(format_args!(
        "memory static_ram_bytes={} stack_used_bytes={} duty_changes={} total_insns={}",
        qemu::static_ram(),
        stack,
        changes,
        total
    ));
    let ok = match board.error {
        None => true,
        Some(e) => {
            board.report(format_args!("error: session {e:?}"));
            false
        }
    };
    exit(ok)
}

#[cfg(feature = "qemu")]
fn exit(ok: bool) -> ! {
    debug::exit(if ok { debug::EXIT_SUCCESS } else { debug::EXIT_FAILURE });
    loop {
        cortex_m::asm::wfi();
    }
}

/// The nRF52840: the board, then the shared logic for good. `app::run` returns only when
/// `wait()` says the input has ended, which a real board never does; if it ever did, the summary
/// is reported and the device runs again (the motor was left off by `app::run`).
#[cfg(feature = "nrf52840")]
#[entry]
fn main() -> ! {
    let (Some(core), Some(device)) = (cortex_m::Peripherals::take(), nrf52840::Device::take()) else {
        panic!("peripherals taken twice")
    };
    let mut board = nrf52840::Nrf52840Board::new(core, device, settings::IMU_FITTED);
    loop {
        let summary = app::run(&mut board);
        app::report_summary(&mut board, &summary);
        let stats = board.stats();
        board.report(format_args!(
            "board lidar_overruns={} imu_overruns={} lidar_uart_errors={} imu_uart_errors={} report_lines_dropped={}",
            stats.lidar_overruns,
            stats.imu_overruns,
            stats.lidar_uart_errors,
            stats.imu_uart_errors,
            stats.report_lines_dropped
        ));
    }
}
