//! vcane firmware for a Cortex-M4F (thumbv7em-none-eabihf), no heap: the hand-held virtual white
//! cane with a TF-Luna lidar on a UART, an optional BNO08x IMU (UART-RVC) on another, and a vibration
//! motor on a PWM pin. The logic is in [`app`] and board-independent behind [`board::Board`];
//! this build runs it on the emulated board ([`qemu`]) and prints what the device decided and
//! what it cost.
#![no_std]
#![no_main]
#![deny(unsafe_code)]
#![warn(missing_docs)]

pub mod app;
pub mod board;
pub mod imu;
pub mod qemu;
pub mod session;
pub mod settings;

use cortex_m_rt::entry;
use cortex_m_semihosting::debug;
use panic_semihosting as _;

use board::Board;
use qemu::{HostFile, QemuBoard};

/// The session file's name: the last word of the command line, or `session.vfs`.
fn session_name(cmdline: &[u8]) -> &[u8] {
    let mut words = cmdline.split(|&c| c == b' ').filter(|w| !w.is_empty());
    let n = words.clone().count();
    match words.next_back() {
        Some(w) if n >= 2 => w,
        _ => b"session.vfs",
    }
}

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

fn exit(ok: bool) -> ! {
    debug::exit(if ok { debug::EXIT_SUCCESS } else { debug::EXIT_FAILURE });
    loop {
        cortex_m::asm::wfi();
    }
}
