//! The real board: a Nordic nRF52840 (Cortex-M4F at 64 MHz; the nRF52840-DK or a Feather
//! nRF52840) with the README's wiring, register-level through `nrf52840-pac`. Built in CI
//! (`--no-default-features --features nrf52840`) but not run on hardware here: QEMU has no nRF52
//! machine, so none of this has been tested on a board.
//!
//! - Clocks: the 32 MHz crystal (HFXO) is started at boot, so the UART baud rates are as exact
//!   as the crystal; if it does not start in time the board goes on with the internal RC
//!   oscillator and says so in its boot line (`hfxo=0`).
//! - The UARTs (115200 8N1): UARTE0 receives the TF-Luna on P0.08 (its TXD on P0.06 idles high,
//!   nothing is sent), UARTE1 the BNO085 on P0.26 (started only when an IMU is fitted). EasyDMA
//!   receives continuously into two chunks of [`RX_CHUNK`] bytes with the ENDRX->STARTRX short;
//!   the interrupt handler points RXD.PTR at the other chunk on RXSTARTED and copies RXD.AMOUNT
//!   bytes of each finished chunk (ENDRX) into a lock-free single-producer single-consumer ring
//!   ([`RING`] bytes, statics and atomics, no heap) that [`Board::read_lidar`] and
//!   [`Board::read_imu`] drain. A full ring drops the bytes and counts them ([`Stats`]); UART
//!   errors (framing, break, overrun) are counted too. Latency: a chunk completes only when it
//!   is full, so a byte waits for `RX_CHUNK - 1` more. At 115200 8N1 a byte takes 86.8 us, and
//!   8-byte chunks would add up to 7 bytes (0.61 ms) on a continuous stream; but both sensors send
//!   bursts, 9-byte TF-Luna frames and 19-byte UART-RVC frames at 100 Hz, so the tail of most
//!   frames would wait for the next frame's bytes: 10 ms, a whole sample period, late and
//!   jittering time stamps for the tracker and the IMU join. The chunks are therefore 1 byte: no
//!   added latency (each byte is in the ring about 87 us after its start bit), at the cost of one
//!   interrupt per byte (2800 a second with both sensors, well under 1 % of the CPU) and of a
//!   deadline: the handler must answer RXSTARTED within one byte time (86.8 us, 5500 cycles),
//!   which holds as long as nothing masks interrupts that long (the report channel formats
//!   outside any critical section for this reason).
//! - `now_us`: TIMER0 at 1 MHz (16 MHz / 2^4), 32 bits, read with a capture task, extended to 64
//!   bits in software (wraps every 71.6 minutes; [`Board::wait`] reads it at every wake-up).
//! - `cycles`: DWT.CYCCNT (64 MHz, wraps every 67 s), extended the same way.
//! - The motor: PWM0 channel 0 on P0.03 at 20 kHz (16 MHz / 800), a one-value sequence in RAM.
//!   The duty `0..=PWM_TOP` (1000, as on the emulated board) is scaled to the 800 counts.
//! - `wait`: SysTick at 1 kHz is the control tick; the core sleeps in WFI until the tick or a
//!   received byte. It always returns `true`: a real board never ends.
//! - `report`: one line over RTT up channel 0 (`probe-rs run` shows it); without a probe attached
//!   the lines that do not fit are dropped, never waited for.
//! - A panic or a hard fault turns the motor off and resets the device (see [`panic`]).
//!
//! Flash: the image uses no SoftDevice and `probe-rs run` writes it from address 0 (on the
//! nRF52840-DK, which ships without a SoftDevice, nothing else is needed; on a Feather it
//! replaces the MBR and SoftDevice its UF2 bootloader needs), so `memory.x`'s flash origin 0 is
//! right (256 KiB at 0 and 64 KiB of RAM at 0x2000_0000, within the chip's 1 MiB and 256 KiB).
//!
//! Not checked on a board: on the nRF52840-DK, P0.06 and P0.08 are also wired (through an analog
//! switch) to the interface MCU's virtual COM port, which may drive P0.08 (a Nordic DevZone
//! thread, 116212, reports that line held high on a v3.0.0 DK); if the lidar's bytes never
//! arrive there, move it to free pins ([`LIDAR_RXD`], [`LIDAR_TXD`]).
#![allow(unsafe_code)]

use core::cell::UnsafeCell;
use core::fmt::{self, Write};
use core::panic::PanicInfo;
use core::sync::atomic::{AtomicBool, AtomicU8, AtomicU16, AtomicU32, Ordering, compiler_fence};

use cortex_m::peripheral::syst::SystClkSource;
use cortex_m::peripheral::{DWT, NVIC, SCB, SYST};
use cortex_m_rt::{ExceptionFrame, exception};
use nrf52840_pac::{self as pac, Interrupt, interrupt};
use rtt_target::{ChannelMode, UpChannel, rtt_init};

use crate::board::Board;

/// The device's peripherals (the PAC's), for [`Nrf52840Board::new`].
pub use pac::Peripherals as Device;

/// The core clock, Hz.
pub const CORE_HZ: u32 = 64_000_000;

/// The control tick, Hz.
pub const TICK_HZ: u32 = 1_000;

/// Bytes per EasyDMA receive chunk (two per UART); see the module's notes on latency.
pub const RX_CHUNK: usize = 1;

/// Bytes of each UART's receive ring (a power of two): 22 ms of a continuous 115200 stream,
/// more than 100 ms of either sensor's traffic.
pub const RING: usize = 256;

/// PWM0's counter top: 16 MHz / 800 = 20 kHz.
pub const PWM_COUNTERTOP: u16 = 800;

/// Bit 15 of a PWM sequence value, POLARITY = FallingEdge: the output starts the period high and
/// falls at the compare value, so the value is the high time and 0 is always low (motor off).
/// The nRF52 PWM's wave counter description: "When the MSB bit is high (FallingEdge polarity),
/// OUT[n] starts high to become low during the given PWM cycle, whereas the inverse occurs for
/// RisingEdge polarity" (Nordic's product specification, PWM chapter); embassy-rs/embassy issue
/// #4645 shows the other choice on an nRF52840: with bit 15 clear a higher value gives a lower
/// duty, so 0 would be the motor fully on.
const PWM_FALLING_EDGE: u16 = 0x8000;

/// The lidar's UART receive pin (port 0), the README's wiring table.
pub const LIDAR_RXD: u8 = 8;
/// The lidar's UART transmit pin (port 0; idles high, nothing is sent).
pub const LIDAR_TXD: u8 = 6;
/// The IMU's UART receive pin (port 0).
pub const IMU_RXD: u8 = 26;
/// The motor's PWM pin (port 0).
pub const MOTOR_PIN: u8 = 3;

/// Busy-wait iterations for the HFXO to start (it takes about 0.3 ms; this is several ms).
const HFXO_SPINS: u32 = 200_000;

/// Bytes of one report line, the newline included (longer lines are cut).
const REPORT_LINE: usize = 320;

/// Bytes of the RTT up channel's buffer.
const RTT_BUFFER: usize = 2048;

/// A single-producer single-consumer byte ring: the producer is one UARTE's interrupt handler,
/// the consumer the board in thread mode.
struct Ring {
    buf: UnsafeCell<[u8; RING]>,
    /// Bytes written so far (wrapping); only the producer stores it.
    head: AtomicU32,
    /// Bytes read so far (wrapping); only the consumer stores it.
    tail: AtomicU32,
    /// Bytes dropped because the ring was full.
    overruns: AtomicU32,
}

// SAFETY: the producer writes only the free slots between `head` and `tail + RING` and then
// publishes them with a release store of `head`; the consumer reads only the slots between
// `tail` and `head` (acquired) and then frees them with a release store of `tail`. There is one
// producer (one interrupt handler) and one consumer (the board, which `&mut self` makes unique),
// so no slot is ever written and read at once.
unsafe impl Sync for Ring {}

impl Ring {
    const fn new() -> Ring {
        Ring {
            buf: UnsafeCell::new([0; RING]),
            head: AtomicU32::new(0),
            tail: AtomicU32::new(0),
            overruns: AtomicU32::new(0),
        }
    }

    /// Producer: append `bytes`, dropping (and counting) what does not fit.
    fn push(&self, bytes: &[u8]) {
        let head = self.head.load(Ordering::Relaxed);
        let tail = self.tail.load(Ordering::Acquire);
        let free = RING - head.wrapping_sub(tail) as usize;
        let n = bytes.len().min(free);
        for (k, &b) in bytes[..n].iter().enumerate() {
            let slot = head.wrapping_add(k as u32) as usize % RING;
            // SAFETY: `slot` is free (see `impl Sync`); the pointer stays inside the array.
            unsafe { self.buf.get().cast::<u8>().add(slot).write(b) };
        }
        self.head.store(head.wrapping_add(n as u32), Ordering::Release);
        if n < bytes.len() {
            self.overruns.fetch_add((bytes.len() - n) as u32, Ordering::Relaxed);
        }
    }

    /// Consumer: move up to `out.len()` bytes into `out`; returns how many.
    fn pop(&self, out: &mut [u8]) -> usize {
        let tail = self.tail.load(Ordering::Relaxed);
        let head = self.head.load(Ordering::Acquire);
        let n = (head.wrapping_sub(tail) as usize).min(out.len());
        for (k, o) in out[..n].iter_mut().enumerate() {
            let slot = tail.wrapping_add(k as u32) as usize % RING;
            // SAFETY: `slot` holds a published byte (see `impl Sync`); inside the array.
            *o = unsafe { self.buf.get().cast::<u8>().add(slot).read() };
        }
        self.tail.store(tail.wrapping_add(n as u32), Ordering::Release);
        n
    }

    fn is_empty(&self) -> bool {
        self.head.load(Ordering::Acquire) == self.tail.load(Ordering::Relaxed)
    }
}

/// One UART's receive side: the two EasyDMA chunks, which one the DMA fills, the ring.
struct UartRx {
    /// EasyDMA's target (a static, so in RAM, where EasyDMA must write).
    dma: UnsafeCell<[[u8; RX_CHUNK]; 2]>,
    /// The chunk the DMA is filling now (the one the last RXSTARTED latched).
    filling: AtomicU8,
    ring: Ring,
    /// UART errors seen (ERRORSRC: overrun, parity, framing, break).
    errors: AtomicU32,
}

// SAFETY: `dma` is written by the UARTE's EasyDMA and read only by that UARTE's interrupt
// handler, and only in the chunk the DMA has finished (see `on_rx`); `ring` is `Sync` on its own.
unsafe impl Sync for UartRx {}

impl UartRx {
    const fn new() -> UartRx {
        UartRx {
            dma: UnsafeCell::new([[0; RX_CHUNK]; 2]),
            filling: AtomicU8::new(0),
            ring: Ring::new(),
            errors: AtomicU32::new(0),
        }
    }

    fn chunk(&self, i: u8) -> *mut u8 {
        // SAFETY: `i` is 0 or 1, inside the array; only the address is taken.
        unsafe { self.dma.get().cast::<u8>().add(i as usize * RX_CHUNK) }
    }
}

static LIDAR: UartRx = UartRx::new();
static IMU: UartRx = UartRx::new();

/// Set by SysTick at every control tick, taken by `wait`.
static TICK: AtomicBool = AtomicBool::new(false);

/// The PWM sequence, one value (EasyDMA reads it from RAM; an atomic so that no `static mut` is
/// needed: its one halfword store is all the DMA can see of an update).
static PWM_SEQ: AtomicU16 = AtomicU16::new(PWM_FALLING_EDGE);

#[exception]
fn SysTick() {
    TICK.store(true, Ordering::Release);
}

#[interrupt]
fn UARTE0_UART0() {
    // SAFETY: after `Nrf52840Board::new` has started UARTE0 only this handler touches it (the
    // board keeps the peripheral and never uses it again).
    on_rx(unsafe { &*pac::UARTE0::ptr() }, &LIDAR);
}

#[interrupt]
fn UARTE1() {
    // SAFETY: as for UARTE0.
    on_rx(unsafe { &*pac::UARTE1::ptr() }, &IMU);
}

/// A UARTE's interrupt: copy finished chunks into the ring, point RXD.PTR at the next chunk.
///
/// With the ENDRX->STARTRX short every ENDRX (chunk `filling` full) is followed by an RXSTARTED
/// (the other chunk latched from RXD.PTR, which is double-buffered: it may be rewritten as soon
/// as RXSTARTED is seen). RXSTARTED is read before ENDRX, so an ENDRX that precedes a seen
/// RXSTARTED is always seen with it and handled first (its chunk is `filling` until the flip).
/// Each pass reads the events back after clearing them, which also makes sure the clears have
/// reached the peripheral before the handler returns (else the interrupt fires again).
fn on_rx(uarte: &pac::uarte0::RegisterBlock, rx: &UartRx) {
    loop {
        let started = uarte.events_rxstarted.read().bits() != 0;
        let ended = uarte.events_endrx.read().bits() != 0;
        if uarte.events_error.read().bits() != 0 {
            uarte.events_error.reset();
            let src = uarte.errorsrc.read().bits();
            // SAFETY: ERRORSRC is write-one-to-clear; writing back what was read clears it.
            uarte.errorsrc.write(|w| unsafe { w.bits(src) });
            rx.errors.fetch_add(1, Ordering::Relaxed);
        }
        if !started && !ended {
            break;
        }
        if ended {
            uarte.events_endrx.reset();
            let n = (uarte.rxd.amount.read().amount().bits() as usize).min(RX_CHUNK);
            compiler_fence(Ordering::Acquire);
            let chunk = rx.chunk(rx.filling.load(Ordering::Relaxed));
            let mut bytes = [0u8; RX_CHUNK];
            for (k, b) in bytes[..n].iter_mut().enumerate() {
                // SAFETY: the chunk is finished (ENDRX) and the DMA now fills the other one; it
                // comes back to this one only after the next RXSTARTED, which this handler
                // answers first. Volatile: EasyDMA wrote it behind the compiler's back.
                *b = unsafe { chunk.add(k).read_volatile() };
            }
            rx.ring.push(&bytes[..n]);
        }
        if started {
            uarte.events_rxstarted.reset();
            let now = rx.filling.load(Ordering::Relaxed) ^ 1;
            rx.filling.store(now, Ordering::Relaxed);
            // SAFETY: the address of a static chunk in RAM, RX_CHUNK bytes (= RXD.MAXCNT).
            uarte.rxd.ptr.write(|w| unsafe { w.ptr().bits(rx.chunk(now ^ 1) as u32) });
        }
    }
}

/// Start receiving on a UARTE: `rxd` (and `txd`, idle high, when given) on port 0, 115200 8N1,
/// the double-buffered EasyDMA chunks, the interrupts on RXSTARTED and ENDRX.
fn start_rx(
    uarte: &pac::uarte0::RegisterBlock,
    p0: &pac::p0::RegisterBlock,
    rx: &UartRx,
    rxd: u8,
    txd: Option<u8>,
) {
    // The RXD pin: an input with a pull-up, so that an unplugged sensor reads as an idle line.
    p0.pin_cnf[rxd as usize].write(|w| w.dir().input().input().connect().pull().pullup());
    // SAFETY (all PSEL writes): a pin number of port 0 (< 32) in PIN, PORT 0.
    uarte.psel.rxd.write(|w| unsafe { w.pin().bits(rxd).port().clear_bit().connect().connected() });
    if let Some(txd) = txd {
        // SAFETY: one bit of port 0's OUTSET, the pin's idle level (high) before it is an output.
        p0.outset.write(|w| unsafe { w.bits(1 << txd) });
        p0.pin_cnf[txd as usize].write(|w| w.dir().output().input().disconnect());
        uarte.psel.txd.write(|w| unsafe { w.pin().bits(txd).port().clear_bit().connect().connected() });
    }
    uarte.baudrate.write(|w| w.baudrate().baud115200());
    uarte.config.write(|w| w.hwfc().disabled().parity().excluded().stop().one());
    // SAFETY: RX_CHUNK fits MAXCNT (16 bits); the first chunk is a static in RAM.
    uarte.rxd.maxcnt.write(|w| unsafe { w.maxcnt().bits(RX_CHUNK as u16) });
    uarte.rxd.ptr.write(|w| unsafe { w.ptr().bits(rx.chunk(0) as u32) });
    // The first RXSTARTED flips `filling` from 1 to chunk 0 and points RXD.PTR at chunk 1.
    rx.filling.store(1, Ordering::Relaxed);
    uarte.shorts.write(|w| w.endrx_startrx().enabled());
    uarte.events_rxstarted.reset();
    uarte.events_endrx.reset();
    uarte.events_error.reset();
    uarte.intenset.write(|w| w.rxstarted().set().endrx().set());
    uarte.enable.write(|w| w.enable().enabled());
    uarte.tasks_startrx.write(|w| w.tasks_startrx().set_bit());
}

/// Stop driving the motor: PWM0 off gives P0.03 back to its GPIO setting, an output at 0 (or,
/// before the board was set up, a floating input that the gate's pull-down holds low).
fn motor_off() {
    // SAFETY: a single register write, wanted from any state (panic, fault); PWM0 is not used
    // afterwards by anything but a reset.
    let pwm = unsafe { &*pac::PWM0::ptr() };
    pwm.enable.write(|w| w.enable().disabled());
}

/// The panic handler: motor off, the message over RTT (if RTT is up), then a reset.
///
/// Why not `panic-rtt-target`: it switches the channel to blocking and then spins forever; on a
/// device without a probe attached the device would hang silently, and a hanging cane is worse
/// than one that restarts: the PWM peripheral keeps driving the motor at its last duty by itself,
/// and no fault pattern could ever play again. So: the motor off at once, the message written
/// without blocking (trimmed if the buffer is full), about 100 ms for an attached probe to read
/// it, then `SCB::sys_reset`, which also resets every peripheral. A panic at every boot would
/// restart the device over and over, with the motor off.
#[panic_handler]
fn panic(info: &PanicInfo<'_>) -> ! {
    cortex_m::interrupt::disable();
    motor_off();
    // SAFETY: interrupts are off for good and nothing else runs until the reset, so this is the
    // channel's only user (what `conjure` requires); `None` before RTT was set up.
    if let Some(mut ch) = unsafe { UpChannel::conjure(0) } {
        ch.set_mode(ChannelMode::NoBlockTrim);
        let _ = writeln!(ch, "panic: {info}");
    }
    cortex_m::asm::delay(CORE_HZ / 10);
    SCB::sys_reset()
}

#[exception]
unsafe fn HardFault(_frame: &ExceptionFrame) -> ! {
    // The same reasoning as the panic handler: the motor off and a restart, not a silent hang.
    motor_off();
    SCB::sys_reset()
}

/// Counters of what the board dropped or saw go wrong.
#[derive(Clone, Copy, Debug, Default)]
pub struct Stats {
    /// Lidar bytes dropped because its ring was full.
    pub lidar_overruns: u32,
    /// IMU bytes dropped because its ring was full.
    pub imu_overruns: u32,
    /// UART errors on the lidar's UARTE.
    pub lidar_uart_errors: u32,
    /// UART errors on the IMU's UARTE.
    pub imu_uart_errors: u32,
    /// Report lines dropped because the RTT buffer was full (no probe reading it).
    pub report_lines_dropped: u32,
}

/// A counter of 32 bits extended to 64 in software: each read after a wrap adds 2^32 (so it
/// must be read at least once per wrap).
#[derive(Default)]
struct Extend {
    last: u32,
    high: u32,
}

impl Extend {
    fn update(&mut self, now: u32) -> u64 {
        if now < self.last {
            self.high = self.high.wrapping_add(1);
        }
        self.last = now;
        ((self.high as u64) << 32) | now as u64
    }
}

/// The nRF52840 board.
pub struct Nrf52840Board {
    timer: pac::TIMER0,
    pwm: pac::PWM0,
    // Kept so that nothing else can take them: the interrupt handlers own them now.
    _uarte0: pac::UARTE0,
    _uarte1: pac::UARTE1,
    _syst: SYST,
    _dwt: DWT,
    rtt: UpChannel,
    imu_fitted: bool,
    /// Whether the 32 MHz crystal started (else the UARTs run on the RC oscillator).
    pub hfxo: bool,
    us: Extend,
    cycles: Extend,
    report_lines_dropped: u32,
}

impl Nrf52840Board {
    /// Set the board up and start it: clocks, the UARTs (the IMU's only when `imu_fitted`, the
    /// setting [`crate::settings::IMU_FITTED`]), the motor's PWM at duty 0, the tick; reports
    /// one boot line.
    pub fn new(core: cortex_m::Peripherals, device: Device, imu_fitted: bool) -> Nrf52840Board {
        let channels = rtt_init! { up: { 0: { size: RTT_BUFFER, name: "Terminal" } } };
        let mut rtt = channels.up.0;
        rtt.set_mode(ChannelMode::NoBlockSkip);

        // HFXO: accurate baud rates (the RC oscillator is only good to a few per cent).
        let clock = &device.CLOCK;
        clock.events_hfclkstarted.reset();
        clock.tasks_hfclkstart.write(|w| w.tasks_hfclkstart().set_bit());
        let mut spins = 0;
        while clock.events_hfclkstarted.read().bits() == 0 && spins < HFXO_SPINS {
            spins += 1;
        }
        let hfxo = clock.hfclkstat.read().src().is_xtal();

        // Cycles: DWT.CYCCNT, which needs the trace block enabled.
        let mut dcb = core.DCB;
        let mut dwt = core.DWT;
        dcb.enable_trace();
        dwt.enable_cycle_counter();

        // Microseconds: TIMER0, 32 bits at 16 MHz / 2^4.
        let timer = device.TIMER0;
        timer.tasks_stop.write(|w| w.tasks_stop().set_bit());
        timer.mode.write(|w| w.mode().timer());
        timer.bitmode.write(|w| w.bitmode()._32bit());
        // SAFETY: 4 is a valid prescaler (0..=9).
        timer.prescaler.write(|w| unsafe { w.prescaler().bits(4) });
        timer.tasks_clear.write(|w| w.tasks_clear().set_bit());
        timer.tasks_start.write(|w| w.tasks_start().set_bit());

        // The motor: P0.03 an output at 0 (its level whenever PWM0 is off), then PWM0 on it.
        let p0 = &device.P0;
        // SAFETY: one bit of port 0's OUTCLR.
        p0.outclr.write(|w| unsafe { w.bits(1 << MOTOR_PIN) });
        p0.pin_cnf[MOTOR_PIN as usize].write(|w| w.dir().output().input().disconnect());
        let pwm = device.PWM0;
        // SAFETY (PSEL, COUNTERTOP, SEQ): a pin of port 0; 800 fits the 15-bit COUNTERTOP; the
        // sequence is one value in a static in RAM, played once per start (LOOP = 0), no refresh
        // or end delay. After the sequence the wave counter keeps its last value until the next
        // start (nrf-hal's one-shot `set_duty_*` relies on the same).
        pwm.psel.out[0]
            .write(|w| unsafe { w.pin().bits(MOTOR_PIN).port().clear_bit().connect().connected() });
        pwm.mode.write(|w| w.updown().up());
        pwm.prescaler.write(|w| w.prescaler().div_1());
        pwm.countertop.write(|w| unsafe { w.countertop().bits(PWM_COUNTERTOP) });
        pwm.decoder.write(|w| w.load().common().mode().refresh_count());
        pwm.loop_.write(|w| w.cnt().disabled());
        pwm.seq0.ptr.write(|w| unsafe { w.ptr().bits(PWM_SEQ.as_ptr() as u32) });
        pwm.seq0.cnt.write(|w| unsafe { w.cnt().bits(1) });
        pwm.seq0.refresh.write(|w| unsafe { w.cnt().bits(0) });
        pwm.seq0.enddelay.write(|w| unsafe { w.cnt().bits(0) });
        pwm.enable.write(|w| w.enable().enabled());

        // The UARTs.
        start_rx(&device.UARTE0, p0, &LIDAR, LIDAR_RXD, Some(LIDAR_TXD));
        if imu_fitted {
            start_rx(&device.UARTE1, p0, &IMU, IMU_RXD, None);
        }
        // SAFETY: the handlers touch only their own UARTE and statics, all set up above.
        unsafe {
            NVIC::unmask(Interrupt::UARTE0_UART0);
            if imu_fitted {
                NVIC::unmask(Interrupt::UARTE1);
            }
        }

        // The control tick.
        let mut syst = core.SYST;
        syst.set_clock_source(SystClkSource::Core);
        syst.set_reload(CORE_HZ / TICK_HZ - 1);
        syst.clear_current();
        syst.enable_interrupt();
        syst.enable_counter();

        let mut board = Nrf52840Board {
            timer,
            pwm,
            _uarte0: device.UARTE0,
            _uarte1: device.UARTE1,
            _syst: syst,
            _dwt: dwt,
            rtt,
            imu_fitted,
            hfxo,
            us: Extend::default(),
            cycles: Extend::default(),
            report_lines_dropped: 0,
        };
        board.set_motor_duty(0);
        board.report(format_args!(
            "board nrf52840 hfxo={} imu_fitted={} rx_chunk_bytes={} pwm_hz={}",
            hfxo as u8,
            imu_fitted as u8,
            RX_CHUNK,
            16_000_000 / PWM_COUNTERTOP as u32
        ));
        board
    }

    /// What the board dropped or saw go wrong so far.
    pub fn stats(&self) -> Stats {
        Stats {
            lidar_overruns: LIDAR.ring.overruns.load(Ordering::Relaxed),
            imu_overruns: IMU.ring.overruns.load(Ordering::Relaxed),
            lidar_uart_errors: LIDAR.errors.load(Ordering::Relaxed),
            imu_uart_errors: IMU.errors.load(Ordering::Relaxed),
            report_lines_dropped: self.report_lines_dropped,
        }
    }
}

impl Board for Nrf52840Board {
    const PWM_TOP: u16 = 1000;

    fn now_us(&mut self) -> u64 {
        // CAPTURE[0] copies the running counter into CC[0].
        self.timer.tasks_capture[0].write(|w| w.tasks_capture().set_bit());
        let now = self.timer.cc[0].read().bits();
        self.us.update(now)
    }

    fn cycles(&mut self) -> u64 {
        self.cycles.update(DWT::cycle_count())
    }

    fn read_lidar(&mut self, buf: &mut [u8]) -> usize {
        LIDAR.ring.pop(buf)
    }

    fn imu_fitted(&self) -> bool {
        self.imu_fitted
    }

    fn read_imu(&mut self, buf: &mut [u8]) -> usize {
        if self.imu_fitted { IMU.ring.pop(buf) } else { 0 }
    }

    fn set_motor_duty(&mut self, duty: u16) {
        let d = duty.min(Self::PWM_TOP) as u32;
        let compare = ((d * PWM_COUNTERTOP as u32 + Self::PWM_TOP as u32 / 2) / Self::PWM_TOP as u32) as u16;
        PWM_SEQ.store(PWM_FALLING_EDGE | compare, Ordering::Release);
        compiler_fence(Ordering::SeqCst);
        // SEQSTART[0] loads the value (from RAM, by EasyDMA) and plays it.
        self.pwm.tasks_seqstart[0].write(|w| w.tasks_seqstart().set_bit());
    }

    fn wait(&mut self) -> bool {
        loop {
            // Check and sleep with interrupts masked: an interrupt that comes after the check
            // still ends the WFI (it is pending), and runs once they are unmasked.
            cortex_m::interrupt::disable();
            let ready = TICK.swap(false, Ordering::Acquire) || !LIDAR.ring.is_empty() || !IMU.ring.is_empty();
            if !ready {
                cortex_m::asm::wfi();
            }
            // SAFETY: unmasks what was masked above: thread mode, no critical section is open.
            unsafe { cortex_m::interrupt::enable() };
            if ready {
                break;
            }
        }
        // At least one read per tick keeps the 64-bit extensions right.
        self.now_us();
        self.cycles();
        true
    }

    fn report(&mut self, line: fmt::Arguments<'_>) {
        // Formatted here, outside any critical section (the UART handlers have an 87 us
        // deadline), then written in one piece: a line fits whole or is dropped, never waited on.
        let mut out = Line { buf: [0; REPORT_LINE], len: 0 };
        let _ = out.write_fmt(line);
        let n = out.len.min(REPORT_LINE - 1);
        out.buf[n] = b'\n';
        if self.rtt.write(&out.buf[..=n]) == 0 {
            self.report_lines_dropped = self.report_lines_dropped.wrapping_add(1);
        }
    }
}

/// A report line being formatted (cut at `REPORT_LINE - 1` bytes, the newline's place kept).
struct Line {
    buf: [u8; REPORT_LINE],
    len: usize,
}

impl Write for Line {
    fn write_str(&mut self, s: &str) -> fmt::Result {
        let room = REPORT_LINE - 1 - self.len;
        let n = s.len().min(room);
        self.buf[self.len..self.len + n].copy_from_slice(&s.as_bytes()[..n]);
        self.len += n;
        Ok(())
    }
}
