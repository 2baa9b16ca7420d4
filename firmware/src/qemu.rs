//! The emulated board: QEMU's MPS2-AN386 (a Cortex-M4 with FPU) playing back a recorded session.
//!
//! - The UARTs are the session's records (its header says whether an IMU is fitted) ([`crate::session`]), read from a host file through
//!   semihosting (its name is the last word of the command line, QEMU's `-append`; default
//!   `session.vfs`), each delivered when its time comes.
//! - The clock is virtual: [`Board::wait`] jumps to the next record or control tick, whichever
//!   comes first (as a real board's WFI wakes on a UART interrupt or the tick timer).
//! - Cycles come from SysTick, which QEMU clocks at 25 MHz from its virtual time; with
//!   `-icount shift=0` QEMU executes one instruction per virtual nanosecond, so one SysTick
//!   count is [`INSNS_PER_TICK`] instructions. (QEMU models no DWT cycle counter; a real
//!   Cortex-M4 reads `DWT.CYCCNT` instead.)
//! - The motor's duty is kept and counted; reports go to the host's stdout.
#![allow(unsafe_code)]

use core::fmt::{self, Write};
use core::sync::atomic::{AtomicU32, Ordering};

use cortex_m::peripheral::SYST;
use cortex_m::peripheral::syst::SystClkSource;
use cortex_m_rt::exception;
use cortex_m_semihosting::{hio, nr, syscall};

use crate::board::Board;
use crate::session::{ByteSource, CHANNEL_IMU, CHANNEL_LIDAR, Reader, Record, SessionError};

/// Control tick, microseconds: the cue is refreshed at least this often.
pub const TICK_US: u64 = 1_000;

/// Instructions per SysTick count: a 25 MHz SysTick against 1 instruction per nanosecond.
pub const INSNS_PER_TICK: u64 = 40;

/// SysTick reload: the full 24 bits.
const RELOAD: u32 = 0x00FF_FFFF;

/// SysTick wraps so far.
static WRAPS: AtomicU32 = AtomicU32::new(0);

#[exception]
fn SysTick() {
    WRAPS.fetch_add(1, Ordering::Relaxed);
}

/// A host file opened through semihosting.
pub struct HostFile(usize);

impl HostFile {
    /// Open `path` (without a NUL) for binary reading.
    pub fn open(path: &[u8]) -> Result<HostFile, SessionError> {
        let mut name = [0u8; 256];
        if path.is_empty() || path.len() >= name.len() {
            return Err(SessionError::Io);
        }
        name[..path.len()].copy_from_slice(path);
        // SAFETY: SYS_OPEN reads `path.len()` bytes of the NUL-terminated name, which lives on
        // this stack frame for the duration of the call.
        let fd = unsafe { syscall!(OPEN, name.as_ptr(), nr::open::R_BINARY, path.len()) };
        if fd as isize == -1 { Err(SessionError::Io) } else { Ok(HostFile(fd)) }
    }
}

impl ByteSource for HostFile {
    fn read(&mut self, buf: &mut [u8]) -> Result<usize, SessionError> {
        // SAFETY: SYS_READ writes at most `buf.len()` bytes into `buf`.
        let left = unsafe { syscall!(READ, self.0, buf.as_mut_ptr(), buf.len()) };
        if left > buf.len() { Err(SessionError::Io) } else { Ok(buf.len() - left) }
    }
}

impl Drop for HostFile {
    fn drop(&mut self) {
        // SAFETY: closes the descriptor this value owns.
        unsafe {
            syscall!(CLOSE, self.0);
        }
    }
}

/// The command line QEMU passes (`-kernel` file name, then the `-append` text).
pub fn command_line(buf: &mut [u8]) -> &[u8] {
    let mut block = [buf.as_mut_ptr() as usize, buf.len()];
    // SAFETY: SYS_GET_CMDLINE writes at most `buf.len()` bytes into `buf` and the length into
    // `block[1]`.
    let r = unsafe { cortex_m_semihosting::syscall1(nr::GET_CMDLINE, block.as_mut_ptr() as usize) };
    if r != 0 {
        return &[];
    }
    &buf[..block[1].min(buf.len())]
}

/// The emulated board.
pub struct QemuBoard {
    syst: SYST,
    session: Reader<HostFile>,
    next: Option<Record>,
    /// Bytes of `next` already delivered.
    taken: usize,
    now_us: u64,
    ended: bool,
    /// The session's error, if it ended on one.
    pub error: Option<SessionError>,
    /// The motor's duty now.
    pub duty: u16,
    /// How often the duty changed.
    pub duty_changes: u64,
    out: Option<hio::HostStream>,
}

impl QemuBoard {
    /// The board, playing `file`.
    pub fn new(mut syst: SYST, file: HostFile) -> QemuBoard {
        syst.set_clock_source(SystClkSource::Core);
        syst.set_reload(RELOAD);
        syst.clear_current();
        syst.enable_interrupt();
        syst.enable_counter();
        let mut b = QemuBoard {
            syst,
            session: Reader::new(file),
            next: None,
            taken: 0,
            now_us: 0,
            ended: false,
            error: None,
            duty: 0,
            duty_changes: 0,
            out: hio::hstdout().ok(),
        };
        b.advance_record();
        b
    }

    fn advance_record(&mut self) {
        self.taken = 0;
        self.next = match self.session.next_record() {
            Ok(r) => r,
            Err(e) => {
                self.error = Some(e);
                None
            }
        };
        self.ended = self.next.is_none();
    }

    /// Deliver bytes of the due record of `channel`, if any.
    fn read_channel(&mut self, channel: u8, buf: &mut [u8]) -> usize {
        let Some(r) = &self.next else { return 0 };
        if r.t_us > self.now_us || r.channel != channel {
            return 0;
        }
        let rest = &r.bytes()[self.taken..];
        let n = rest.len().min(buf.len());
        buf[..n].copy_from_slice(&rest[..n]);
        self.taken += n;
        if self.taken == r.bytes().len() {
            self.advance_record();
        }
        n
    }
}

impl Board for QemuBoard {
    const PWM_TOP: u16 = 1000;

    fn now_us(&mut self) -> u64 {
        self.now_us
    }

    fn cycles(&mut self) -> u64 {
        loop {
            let w = WRAPS.load(Ordering::Relaxed);
            let v = SYST::get_current();
            if WRAPS.load(Ordering::Relaxed) == w {
                let ticks = ((w as u64) << 24) + (RELOAD - v) as u64;
                return ticks * INSNS_PER_TICK;
            }
        }
    }

    fn read_lidar(&mut self, buf: &mut [u8]) -> usize {
        self.read_channel(CHANNEL_LIDAR, buf)
    }

    fn imu_fitted(&self) -> bool {
        self.session.imu_fitted()
    }

    fn read_imu(&mut self, buf: &mut [u8]) -> usize {
        self.read_channel(CHANNEL_IMU, buf)
    }

    fn set_motor_duty(&mut self, duty: u16) {
        let d = duty.min(Self::PWM_TOP);
        self.duty_changes += (d != self.duty) as u64;
        self.duty = d;
    }

    fn wait(&mut self) -> bool {
        let _ = &self.syst;
        match &self.next {
            None => !self.ended,
            Some(r) if r.t_us <= self.now_us => true,
            Some(r) => {
                let tick = (self.now_us / TICK_US + 1) * TICK_US;
                self.now_us = r.t_us.min(tick);
                true
            }
        }
    }

    fn report(&mut self, line: fmt::Arguments<'_>) {
        if let Some(out) = &mut self.out {
            let _ = out.write_fmt(line);
            let _ = out.write_str("\n");
        }
    }
}

unsafe extern "C" {
    static mut __sheap: u32;
    static _stack_start: u32;
}

/// Pattern painted over the free stack.
const PAINT: u32 = 0x5AA5_C33C;

/// Paint the stack between the end of the static data and a little below the current stack
/// pointer, for [`stack_used`].
pub fn paint_stack() {
    let sp = cortex_m::register::msp::read() as usize;
    let bottom = core::ptr::addr_of_mut!(__sheap) as usize;
    let mut p = bottom;
    while p + 4 < sp.saturating_sub(64) {
        // SAFETY: between the end of .bss/.uninit and the live stack nothing is in use.
        unsafe { core::ptr::write_volatile(p as *mut u32, PAINT) };
        p += 4;
    }
}

/// Bytes of stack ever used since [`paint_stack`] (its high-water mark).
pub fn stack_used() -> usize {
    let bottom = core::ptr::addr_of_mut!(__sheap) as usize;
    let top = core::ptr::addr_of!(_stack_start) as usize;
    let mut p = bottom;
    // SAFETY: reads words of the painted region, all inside RAM.
    while p < top && unsafe { core::ptr::read_volatile(p as *const u32) } == PAINT {
        p += 4;
    }
    top - p
}

/// Bytes of RAM the static data takes (.data, .bss, .uninit).
pub fn static_ram() -> usize {
    unsafe extern "C" {
        static __sdata: u32;
    }
    core::ptr::addr_of_mut!(__sheap) as usize - core::ptr::addr_of!(__sdata) as usize
}
