//! The BNO08x (BNO080, BNO085, BNO086) UART-RVC frame: the fusion IMU's simplest output, a fixed
//! 19-byte frame streamed at 100 Hz over a 115200 8N1 UART once the chip has booted with PS1 low
//! and PS0 high ("Robot Vacuum Cleaner" mode; no commands, no configuration).
//!
//! ```text
//! byte  0-1   0xAA 0xAA          header
//! byte  2     index              u8, +1 per frame (wraps at 255)
//! byte  3-4   yaw                i16 LE, 0.01 deg, +-180 deg
//! byte  5-6   pitch              i16 LE, 0.01 deg, +-90 deg
//! byte  7-8   roll               i16 LE, 0.01 deg, +-180 deg
//! byte  9-10  x acceleration     i16 LE, mg
//! byte 11-12  y acceleration     i16 LE, mg
//! byte 13-14  z acceleration     i16 LE, mg
//! byte 15     MI                 motion intent (reserved, 0, on the BNO080)
//! byte 16     MR                 motion request (reserved, 0, on the BNO080)
//! byte 17     reserved           0
//! byte 18     checksum           low 8 bits of the sum of bytes 2..=17
//! ```
//!
//! What was checked, and where (facts only; no code was taken from these):
//!
//! - **Layout, units, rate, UART settings**: BNO080 datasheet 1000-3927 (Hillcrest Labs,
//!   October 2017), section 1.3.5 "UART-RVC" and figure 1-25 (the same text is in CEVA's
//!   BNO080/85/86 datasheet rev 1.11): header 0xAAAA, index, yaw, pitch, roll, x/y/z acceleration
//!   in mg, three reserved bytes, checksum; 100 Hz; 115200 b/s, 8 data bits, 1 stop bit, no
//!   parity. Ranges: yaw +-180, pitch +-90, roll +-180 degrees in 0.01 degree steps. CEVA's own
//!   reference host code (`rvc_hal.c`, Copyright CEVA, Apache-2.0, as vendored in
//!   github.com/N3b3x/hf-bno08x-driver `src/rvc/`) gives the same byte offsets and names bytes
//!   15-17 MI, MR and reserved. Adafruit's Arduino `Adafruit_BNO08x_RVC` reads yaw, pitch, roll
//!   in this order at the same offsets and scales mg by 0.0098067 to m/s^2.
//! - **Checksum**: the datasheet says the index, angle, acceleration and reserved bytes are
//!   summed; its example frame `AA AA DE 01 00 92 FF 25 08 8D FE EC FF D1 03 00 00 00 E7` sums
//!   bytes 2..=17 to 0x6E7, whose low byte is the checksum 0xE7 (verified; it is a unit test
//!   below). CEVA's `rvc_hal.c` sums bytes 2..=17 and compares with byte 18; both Adafruit
//!   drivers (Arduino and CircuitPython `adafruit_bno08x_rvc`) sum the 16 bytes after the header
//!   and compare with the last.
//! - **Gravity is included** in the acceleration: the datasheet calls it "the acceleration along
//!   the X-axis" (not the linear-acceleration report of the SH-2 interface), and its example
//!   frame, which looks like a device at rest tilted by about 21 degrees, reads
//!   (-371, -20, 977) mg: a magnitude of 1045 mg, i.e. one g plus sensor error. A user sketch
//!   built on the Arduino driver rotates these accelerations into the world frame to read an
//!   "acc down" of about one g. [`crate::pose`] therefore removes gravity (and can be told not
//!   to, [`crate::pose::ImuMount::accel_includes_gravity`]).
//! - **Caveat, the names of bytes 5-8**: CircuitPython's `adafruit_bno08x_rvc` unpacks bytes 5-6
//!   as *roll* and 7-8 as *pitch*, against the datasheet, CEVA's code and the Arduino driver.
//!   The datasheet's own example is ambiguous: its 20.85 degree "roll" goes with a -371 mg X
//!   acceleration, which is what a tilt of the X axis (a pitch, by the datasheet's own axis
//!   definitions) would show. This module names the fields as the datasheet does; which field
//!   follows the beam on a given board, and with which sign, is the mount's business
//!   ([`crate::pose::ImuMount`]: beam along `x` uses bytes 5-6, along `y` bytes 7-8, `flip`
//!   changes the sign) and must be checked once on the real device by tilting it.
//!
//! [`RvcParser`] resynchronises byte by byte after garbage, counts checksum failures,
//! implausible frames and skipped bytes, and turns good frames into [`ImuReading`]s in SI units
//! (the wire/representation split: [`Bno08xFrameView`] is the bytes, [`ImuReading`] the
//! meaning). Nothing here allocates.

use core::fmt;

/// Length of a frame, bytes.
pub const FRAME_LEN: usize = 19;
/// Each of the two header bytes.
pub const HEADER: u8 = 0xAA;
/// The frame rate of UART-RVC mode, hertz.
pub const RATE_HZ: f64 = 100.0;
/// The baud rate of UART-RVC mode (8N1).
pub const BAUD: u32 = 115_200;
/// Standard gravity, m/s^2 (the acceleration unit "g" of the frames).
pub const STANDARD_GRAVITY_M_S2: f64 = 9.80665;
/// Largest |yaw| and |roll| the datasheet allows, 0.01 degree.
pub const MAX_YAW_ROLL_CENTIDEG: i16 = 18_000;
/// Largest |pitch| the datasheet allows, 0.01 degree.
pub const MAX_PITCH_CENTIDEG: i16 = 9_000;
/// Largest |acceleration| on any axis accepted, mg: a plausibility guard against frames that
/// pass the checksum by chance (a hand-held device does not see 16 g).
pub const MAX_ACCEL_MG: i16 = 16_000;

const CENTIDEG_TO_RAD: f64 = core::f64::consts::PI / 18_000.0;
const MG_TO_M_S2: f64 = STANDARD_GRAVITY_M_S2 / 1000.0;

/// Why bytes are not a usable frame.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum FrameError {
    /// The first two bytes are not 0xAA 0xAA.
    Header,
    /// The checksum byte does not match the sum of bytes 2..=17.
    Checksum {
        /// The checksum in the frame.
        got: u8,
        /// The checksum of its bytes.
        computed: u8,
    },
    /// The checksum is right but a field is outside what the sensor can report.
    Implausible(Field),
}

/// A field of the frame, for error messages.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Field {
    /// Yaw beyond +-180 degrees.
    Yaw,
    /// Pitch beyond +-90 degrees.
    Pitch,
    /// Roll beyond +-180 degrees.
    Roll,
    /// An acceleration beyond [`MAX_ACCEL_MG`].
    Accel,
}

impl fmt::Display for FrameError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            FrameError::Header => write!(f, "BNO08x RVC frame: header is not 0xAA 0xAA"),
            FrameError::Checksum { got, computed } => {
                write!(f, "BNO08x RVC frame: checksum 0x{got:02X}, bytes 2-17 sum to 0x{computed:02X}")
            }
            FrameError::Implausible(field) => {
                let what = match field {
                    Field::Yaw => "yaw beyond +-180 deg",
                    Field::Pitch => "pitch beyond +-90 deg",
                    Field::Roll => "roll beyond +-180 deg",
                    Field::Accel => "acceleration beyond 16 g",
                };
                write!(f, "BNO08x RVC frame: {what}")
            }
        }
    }
}

/// A borrowed, checked 19-byte UART-RVC frame.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Bno08xFrameView<'a>(&'a [u8; FRAME_LEN]);

impl<'a> Bno08xFrameView<'a> {
    /// View `bytes` as a frame if the header and checksum are right and every field is within
    /// what the sensor reports (angles within the datasheet's ranges, accelerations within
    /// [`MAX_ACCEL_MG`]); `None` otherwise ([`Bno08xFrameView::check`] says why).
    pub fn new(bytes: &'a [u8; FRAME_LEN]) -> Option<Self> {
        Self::check(bytes).ok()
    }

    /// As [`Bno08xFrameView::new`], with the reason for a rejection.
    pub fn check(bytes: &'a [u8; FRAME_LEN]) -> Result<Self, FrameError> {
        if bytes[0] != HEADER || bytes[1] != HEADER {
            return Err(FrameError::Header);
        }
        let computed = checksum(bytes);
        if computed != bytes[18] {
            return Err(FrameError::Checksum { got: bytes[18], computed });
        }
        let f = Bno08xFrameView(bytes);
        if f.yaw_raw().unsigned_abs() > MAX_YAW_ROLL_CENTIDEG as u16 {
            return Err(FrameError::Implausible(Field::Yaw));
        }
        if f.pitch_raw().unsigned_abs() > MAX_PITCH_CENTIDEG as u16 {
            return Err(FrameError::Implausible(Field::Pitch));
        }
        if f.roll_raw().unsigned_abs() > MAX_YAW_ROLL_CENTIDEG as u16 {
            return Err(FrameError::Implausible(Field::Roll));
        }
        if f.accel_raw().iter().any(|a| a.unsigned_abs() > MAX_ACCEL_MG as u16) {
            return Err(FrameError::Implausible(Field::Accel));
        }
        Ok(f)
    }

    fn i16_at(&self, i: usize) -> i16 {
        i16::from_le_bytes([self.0[i], self.0[i + 1]])
    }

    /// The frame counter (+1 per frame, wrapping).
    pub fn index(&self) -> u8 {
        self.0[2]
    }

    /// Yaw, 0.01 degree (rotation about Z since reset).
    pub fn yaw_raw(&self) -> i16 {
        self.i16_at(3)
    }

    /// Pitch, 0.01 degree (rotation about Y, +-90 degrees; bytes 5-6, see the module's caveat).
    pub fn pitch_raw(&self) -> i16 {
        self.i16_at(5)
    }

    /// Roll, 0.01 degree (rotation about X, +-180 degrees; bytes 7-8).
    pub fn roll_raw(&self) -> i16 {
        self.i16_at(7)
    }

    /// X, Y, Z acceleration in the sensor's frame, mg, gravity included.
    pub fn accel_raw(&self) -> [i16; 3] {
        [self.i16_at(9), self.i16_at(11), self.i16_at(13)]
    }

    /// Yaw, radians.
    pub fn yaw_rad(&self) -> f64 {
        self.yaw_raw() as f64 * CENTIDEG_TO_RAD
    }

    /// Pitch, radians.
    pub fn pitch_rad(&self) -> f64 {
        self.pitch_raw() as f64 * CENTIDEG_TO_RAD
    }

    /// Roll, radians.
    pub fn roll_rad(&self) -> f64 {
        self.roll_raw() as f64 * CENTIDEG_TO_RAD
    }

    /// X, Y, Z acceleration in the sensor's frame, m/s^2 (1 mg = 9.80665e-3 m/s^2), gravity
    /// included.
    pub fn accel_m_s2(&self) -> [f64; 3] {
        self.accel_raw().map(|a| a as f64 * MG_TO_M_S2)
    }

    /// The motion-intent byte (BNO085/086; 0 on the BNO080).
    pub fn motion_intent(&self) -> u8 {
        self.0[15]
    }

    /// The motion-request byte (BNO085/086; 0 on the BNO080).
    pub fn motion_request(&self) -> u8 {
        self.0[16]
    }

    /// The frame's meaning, in SI units.
    pub fn reading(&self) -> ImuReading {
        ImuReading {
            index: self.index(),
            yaw_rad: self.yaw_rad(),
            pitch_rad: self.pitch_rad(),
            roll_rad: self.roll_rad(),
            accel_m_s2: self.accel_m_s2(),
        }
    }
}

/// Low 8 bits of the sum of bytes 2..=17 (everything between the header and the checksum).
pub fn checksum(bytes: &[u8; FRAME_LEN]) -> u8 {
    bytes[2..18].iter().fold(0u8, |a, &b| a.wrapping_add(b))
}

/// Encode a frame from raw fields (for simulators and tests): angles `[yaw, pitch, roll]` in
/// 0.01 degree, accelerations `[x, y, z]` in mg; MI, MR and the reserved byte are zero. Values
/// out of the sensor's ranges are encoded as given (so tests can make implausible frames).
pub fn encode(index: u8, angles_centideg: [i16; 3], accel_mg: [i16; 3]) -> [u8; FRAME_LEN] {
    let mut f = [0u8; FRAME_LEN];
    f[0] = HEADER;
    f[1] = HEADER;
    f[2] = index;
    for (k, v) in angles_centideg.iter().chain(accel_mg.iter()).enumerate() {
        let b = v.to_le_bytes();
        f[3 + 2 * k] = b[0];
        f[4 + 2 * k] = b[1];
    }
    f[18] = checksum(&f);
    f
}

/// Encode a reading in SI units, rounded to the frame's resolution; `None` when a value is not
/// finite or outside the sensor's ranges (angles within +-180 / +-90 / +-180 degrees,
/// accelerations within [`MAX_ACCEL_MG`]).
pub fn encode_reading(r: &ImuReading) -> Option<[u8; FRAME_LEN]> {
    let cdeg = |x: f64, max: i16| {
        let v = libm::round(x / CENTIDEG_TO_RAD);
        (v.is_finite() && libm::fabs(v) <= max as f64).then_some(v as i16)
    };
    let mg = |x: f64| {
        let v = libm::round(x / MG_TO_M_S2);
        (v.is_finite() && libm::fabs(v) <= MAX_ACCEL_MG as f64).then_some(v as i16)
    };
    let angles = [
        cdeg(r.yaw_rad, MAX_YAW_ROLL_CENTIDEG)?,
        cdeg(r.pitch_rad, MAX_PITCH_CENTIDEG)?,
        cdeg(r.roll_rad, MAX_YAW_ROLL_CENTIDEG)?,
    ];
    let a = r.accel_m_s2;
    Some(encode(r.index, angles, [mg(a[0])?, mg(a[1])?, mg(a[2])?]))
}

/// A decoded UART-RVC frame in SI units (the representation of a [`Bno08xFrameView`]).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ImuReading {
    /// The frame counter (+1 per frame, wrapping at 255): gaps show lost frames.
    pub index: u8,
    /// Yaw (about Z since reset), radians.
    pub yaw_rad: f64,
    /// Pitch (bytes 5-6, about Y by the datasheet), radians, within +-pi/2.
    pub pitch_rad: f64,
    /// Roll (bytes 7-8, about X by the datasheet), radians, within +-pi.
    pub roll_rad: f64,
    /// X, Y, Z acceleration in the sensor's frame, m/s^2, gravity included.
    pub accel_m_s2: [f64; 3],
}

/// Parser counters.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct RvcStats {
    /// Good frames.
    pub frames: u64,
    /// Frames with a right header and a wrong checksum.
    pub checksum_errors: u64,
    /// Frames with a right checksum and a field out of range.
    pub implausible: u64,
    /// Bytes skipped while looking for a frame (garbage, and the bytes of rejected frames).
    pub skipped_bytes: u64,
}

/// Streaming UART-RVC parser: feed bytes as they arrive, in any chunks; it finds the frames,
/// resynchronising byte by byte after garbage or a rejected frame. No allocation.
#[derive(Clone, Debug)]
pub struct RvcParser {
    framer: super::Framer<FRAME_LEN>,
    stats: RvcStats,
}

impl Default for RvcParser {
    fn default() -> Self {
        Self::new()
    }
}

impl RvcParser {
    /// A parser waiting for a header.
    pub fn new() -> Self {
        RvcParser { framer: super::Framer::new(HEADER), stats: RvcStats::default() }
    }

    /// Counters so far.
    pub fn stats(&self) -> RvcStats {
        self.stats
    }

    /// Feed one byte; returns a reading when a good frame completes, or the reason when a
    /// candidate frame (right header) is rejected.
    pub fn push_checked(&mut self, b: u8) -> Option<Result<ImuReading, FrameError>> {
        let frame = self.framer.push(b, &mut self.stats.skipped_bytes)?;
        match Bno08xFrameView::check(&frame) {
            Ok(f) => {
                self.stats.frames += 1;
                Some(Ok(f.reading()))
            }
            Err(e) => {
                match e {
                    FrameError::Implausible(_) => self.stats.implausible += 1,
                    _ => self.stats.checksum_errors += 1,
                }
                // The frame may have started later: replay bytes 1.. through the header search.
                // They are fewer than a frame, so no frame can complete while replaying.
                self.stats.skipped_bytes += 1;
                let tail = frame;
                for &c in &tail[1..] {
                    let _ = self.push_checked(c);
                }
                Some(Err(e))
            }
        }
    }

    /// Feed one byte; returns a reading when a good frame completes.
    pub fn push(&mut self, b: u8) -> Option<ImuReading> {
        self.push_checked(b)?.ok()
    }

    /// Feed a chunk; calls `f` for each good reading.
    pub fn feed(&mut self, bytes: &[u8], mut f: impl FnMut(ImuReading)) {
        for &b in bytes {
            if let Some(r) = self.push(b) {
                f(r);
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;
    use std::vec::Vec;

    /// The example frame of the BNO080 datasheet, figure 1-25's text.
    const DATASHEET_EXAMPLE: [u8; FRAME_LEN] = [
        0xAA, 0xAA, 0xDE, 0x01, 0x00, 0x92, 0xFF, 0x25, 0x08, 0x8D, 0xFE, 0xEC, 0xFF, 0xD1, 0x03, 0x00, 0x00,
        0x00, 0xE7,
    ];

    #[test]
    fn decodes_the_datasheet_example() {
        let v = Bno08xFrameView::new(&DATASHEET_EXAMPLE).expect("the datasheet's frame checks");
        assert_eq!(checksum(&DATASHEET_EXAMPLE), 0xE7);
        assert_eq!(v.index(), 222);
        assert_eq!((v.yaw_raw(), v.pitch_raw(), v.roll_raw()), (1, -110, 2085));
        assert_eq!(v.accel_raw(), [-371, -20, 977]);
        assert!((v.pitch_rad() - (-1.10f64).to_radians()).abs() < 1e-12);
        assert!((v.roll_rad() - 20.85f64.to_radians()).abs() < 1e-12);
        // "-371 mg = -3.638 m/s^2" in the datasheet.
        assert!((v.accel_m_s2()[0] - -3.638).abs() < 1e-3);
        // One g, give or take: gravity is in the acceleration.
        let a = v.accel_m_s2();
        let g = (a[0] * a[0] + a[1] * a[1] + a[2] * a[2]).sqrt();
        assert!((g / STANDARD_GRAVITY_M_S2 - 1.0).abs() < 0.06, "{g}");
        assert_eq!(encode(222, [1, -110, 2085], [-371, -20, 977]), DATASHEET_EXAMPLE);
    }

    #[test]
    fn rejects_bad_headers_checksums_and_implausible_fields() {
        let mut bad = DATASHEET_EXAMPLE;
        bad[18] ^= 1;
        assert_eq!(Bno08xFrameView::check(&bad), Err(FrameError::Checksum { got: 0xE6, computed: 0xE7 }));
        let mut bad = DATASHEET_EXAMPLE;
        bad[1] = 0xAB;
        assert_eq!(Bno08xFrameView::check(&bad), Err(FrameError::Header));
        let e = |a: [i16; 3], acc: [i16; 3]| Bno08xFrameView::check(&encode(0, a, acc)).err();
        assert_eq!(e([18_000, 9_000, -18_000], [16_000, -16_000, 0]), None, "the bounds themselves");
        assert_eq!(e([18_001, 0, 0], [0; 3]), Some(FrameError::Implausible(Field::Yaw)));
        assert_eq!(e([0, -9_001, 0], [0; 3]), Some(FrameError::Implausible(Field::Pitch)));
        assert_eq!(e([0, 0, i16::MIN], [0; 3]), Some(FrameError::Implausible(Field::Roll)));
        assert_eq!(e([0; 3], [0, 0, 16_001]), Some(FrameError::Implausible(Field::Accel)));
        assert!(FrameError::Implausible(Field::Pitch).to_string().contains("pitch"));
    }

    #[test]
    fn resynchronises_and_counts() {
        let good = |i| encode(i, [100, 200, 300], [0, 0, 1000]);
        let mut bytes = Vec::new();
        bytes.extend_from_slice(&[0x00, 0xAA, 0x13, 0xAA]);
        bytes.extend_from_slice(&good(1));
        let mut bad = good(2);
        bad[18] = bad[18].wrapping_add(1);
        bytes.extend_from_slice(&bad);
        bytes.extend_from_slice(&encode(3, [0, 9_500, 0], [0; 3])); // implausible pitch
        bytes.extend_from_slice(&good(4));
        let mut p = RvcParser::new();
        let mut got = Vec::new();
        p.feed(&bytes, |r| got.push(r.index));
        assert_eq!(got, [1, 4]);
        let s = p.stats();
        assert_eq!((s.frames, s.checksum_errors, s.implausible), (2, 2, 1), "{s:?}");
    }

    fn angles() -> impl Strategy<Value = [i16; 3]> {
        (-18_000i16..=18_000, -9_000i16..=9_000, -18_000i16..=18_000).prop_map(|(y, p, r)| [y, p, r])
    }

    fn accels() -> impl Strategy<Value = [i16; 3]> {
        proptest::array::uniform3(-16_000i16..=16_000)
    }

    /// A part of a stream: a good frame, garbage, or a frame with a wrong checksum. Garbage and
    /// the bad frames hold no 0xAA after their header, so that nothing in them can start a frame
    /// that swallows a good one: the stream's good frames are then exactly what must come out.
    #[derive(Clone, Debug)]
    enum Part {
        Good([u8; FRAME_LEN]),
        Garbage(Vec<u8>),
        BadChecksum([u8; FRAME_LEN]),
    }

    fn part() -> impl Strategy<Value = Part> {
        prop_oneof![
            (any::<u8>(), angles(), accels()).prop_map(|(i, a, acc)| Part::Good(encode(i, a, acc))),
            proptest::collection::vec(any::<u8>().prop_filter("no header byte", |b| *b != HEADER), 0..40)
                .prop_map(Part::Garbage),
            (any::<u8>(), angles(), accels(), 1u8..=255)
                .prop_map(|(i, a, acc, d)| {
                    let mut f = encode(i, a, acc);
                    f[18] = f[18].wrapping_add(d);
                    f
                })
                .prop_filter("no header byte inside", |f| !f[2..].contains(&HEADER))
                .prop_map(Part::BadChecksum),
        ]
    }

    fn feed_split(bytes: &[u8], cuts: &[usize]) -> (Vec<ImuReading>, RvcStats) {
        let mut cuts: Vec<usize> = cuts.iter().map(|&c| c.min(bytes.len())).collect();
        cuts.sort();
        let mut p = RvcParser::new();
        let mut v = Vec::new();
        let mut start = 0;
        for c in cuts.into_iter().chain([bytes.len()]) {
            p.feed(&bytes[start..c], |r| v.push(r));
            start = c;
        }
        (v, p.stats())
    }

    proptest! {
        #[test]
        fn encode_then_parse_round_trips(i in any::<u8>(), a in angles(), acc in accels()) {
            let f = encode(i, a, acc);
            let v = Bno08xFrameView::new(&f).expect("in-range fields check");
            prop_assert_eq!((v.index(), [v.yaw_raw(), v.pitch_raw(), v.roll_raw()], v.accel_raw()), (i, a, acc));
            let r = v.reading();
            prop_assert_eq!(encode_reading(&r), Some(f));
            let mut p = RvcParser::new();
            let mut got = Vec::new();
            p.feed(&f, |r| got.push(r));
            prop_assert_eq!(got, vec![r]);
        }

        #[test]
        fn any_split_of_a_stream_with_garbage_yields_exactly_the_good_frames(
            parts in proptest::collection::vec(part(), 0..30),
            cuts in proptest::collection::vec(0usize..800, 0..10),
        ) {
            let mut bytes = Vec::new();
            let mut want = Vec::new();
            let (mut garbage, mut bad) = (0u64, 0u64);
            for p in &parts {
                match p {
                    Part::Good(f) => {
                        bytes.extend_from_slice(f);
                        want.push(Bno08xFrameView::new(f).unwrap().reading());
                    }
                    Part::Garbage(g) => {
                        bytes.extend_from_slice(g);
                        garbage += g.len() as u64;
                    }
                    Part::BadChecksum(f) => {
                        bytes.extend_from_slice(f);
                        bad += 1;
                    }
                }
            }
            let (got, stats) = feed_split(&bytes, &cuts);
            prop_assert_eq!(&got, &want);
            prop_assert_eq!(stats, RvcStats {
                frames: want.len() as u64,
                checksum_errors: bad,
                implausible: 0,
                skipped_bytes: garbage + bad * FRAME_LEN as u64,
            });
        }

        #[test]
        fn random_bytes_never_panic_and_splitting_changes_nothing(
            bytes in proptest::collection::vec(
                prop_oneof![Just(HEADER), any::<u8>()], 0..600),
            cuts in proptest::collection::vec(0usize..600, 0..10),
        ) {
            let whole = feed_split(&bytes, &[]);
            let split = feed_split(&bytes, &cuts);
            prop_assert_eq!(&whole, &split);
            let s = whole.1;
            // Every byte is accounted for: in a good frame, skipped, or still pending.
            let used = s.frames * FRAME_LEN as u64 + s.skipped_bytes;
            prop_assert!(used <= bytes.len() as u64 && bytes.len() as u64 - used < FRAME_LEN as u64);
            for r in &whole.0 {
                prop_assert!(r.pitch_rad.abs() <= core::f64::consts::FRAC_PI_2 + 1e-12);
                prop_assert!(r.yaw_rad.abs() <= core::f64::consts::PI + 1e-12);
            }
        }
    }
}
