//! The recorded-session format the emulated board plays back: what the UARTs received, with
//! the time each chunk arrived. The host writes it (`tests/qemu_firmware.rs`, which includes
//! this file) and the firmware reads it through semihosting.
//!
//! ```text
//! magic  "VCSESS02"                                  8 bytes
//! flags  u8: bit 0 set when the device has an IMU    1 byte (the other bits are 0)
//! record t_us: u32 LE | channel: u8 | len: u8 | len bytes   (repeated to the end of the file)
//! ```
//! `t_us` is the arrival time of the chunk's last byte in microseconds since boot, never
//! decreasing; `channel` is [`CHANNEL_LIDAR`] or [`CHANNEL_IMU`]; `len` is 1 to 255. The first
//! version, magic [`MAGIC_V1`] and no flags byte, is read as a device without IMU.
//!
//! Whether the IMU is fitted is the device's build, not something the firmware guesses from the
//! bytes: a device with an IMU whose UART stays silent is an IMU fault (the range-only tracker
//! and the fault cue), one without never looks for it.

/// The file's first bytes.
pub const MAGIC: &[u8; 8] = b"VCSESS02";
/// The first version's magic (no flags byte: no IMU).
pub const MAGIC_V1: &[u8; 8] = b"VCSESS01";
/// Flag: the device has an IMU on its second UART.
pub const FLAG_IMU: u8 = 1;
/// Bytes from the lidar's UART.
pub const CHANNEL_LIDAR: u8 = 0;
/// Bytes from the IMU's UART.
pub const CHANNEL_IMU: u8 = 1;
/// Length of a record's header.
pub const HEADER_LEN: usize = 6;
/// Longest payload of a record.
pub const MAX_PAYLOAD: usize = 255;

/// The file's header: [`MAGIC`] and the flags byte.
pub fn header(imu_fitted: bool) -> [u8; 9] {
    let mut h = [0u8; 9];
    h[..8].copy_from_slice(MAGIC);
    h[8] = if imu_fitted { FLAG_IMU } else { 0 };
    h
}

/// Seconds from microseconds, the one conversion host and firmware share (so that their
/// samples' times agree to the bit).
pub fn seconds(t_us: u64) -> f64 {
    t_us as f64 / 1_000_000.0
}

/// A record of the session.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Record {
    /// Arrival time, microseconds since boot.
    pub t_us: u64,
    /// [`CHANNEL_LIDAR`] or [`CHANNEL_IMU`].
    pub channel: u8,
    len: u8,
    data: [u8; MAX_PAYLOAD],
}

impl Record {
    /// A record (at most [`MAX_PAYLOAD`] bytes of `bytes` are kept).
    pub fn new(t_us: u64, channel: u8, bytes: &[u8]) -> Record {
        let n = bytes.len().min(MAX_PAYLOAD);
        let mut data = [0; MAX_PAYLOAD];
        data[..n].copy_from_slice(&bytes[..n]);
        Record { t_us, channel, len: n as u8, data }
    }

    /// The bytes received.
    pub fn bytes(&self) -> &[u8] {
        &self.data[..self.len as usize]
    }

    /// The record as stored in a file (its time cut to 32 bits).
    pub fn encode(&self, out: &mut [u8; HEADER_LEN + MAX_PAYLOAD]) -> usize {
        out[..4].copy_from_slice(&(self.t_us as u32).to_le_bytes());
        out[4] = self.channel;
        out[5] = self.len;
        out[HEADER_LEN..HEADER_LEN + self.len as usize].copy_from_slice(self.bytes());
        HEADER_LEN + self.len as usize
    }
}

/// What is wrong with a session file.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum SessionError {
    /// The file does not start with [`MAGIC`] and a known flags byte (or [`MAGIC_V1`]).
    BadMagic,
    /// The file ends inside a record.
    Truncated,
    /// A record with no bytes, an unknown channel, or a time earlier than the one before.
    BadRecord,
    /// The file could not be read.
    Io,
}

/// Something bytes are read from (a semihosting file, a slice).
pub trait ByteSource {
    /// Fill `buf` as far as possible; returns how many bytes were read (0 at the end).
    fn read(&mut self, buf: &mut [u8]) -> Result<usize, SessionError>;
}

impl ByteSource for &[u8] {
    fn read(&mut self, buf: &mut [u8]) -> Result<usize, SessionError> {
        let n = buf.len().min(self.len());
        buf[..n].copy_from_slice(&self[..n]);
        *self = &self[n..];
        Ok(n)
    }
}

/// Reads records from a [`ByteSource`] through a fixed buffer (no allocation).
pub struct Reader<S: ByteSource> {
    src: S,
    buf: [u8; 512],
    start: usize,
    end: usize,
    eof: bool,
    last_t_us: u64,
    started: bool,
    imu: bool,
}

impl<S: ByteSource> Reader<S> {
    /// A reader over `src` (the magic is checked by the first [`Reader::next_record`]).
    pub fn new(src: S) -> Self {
        Reader { src, buf: [0; 512], start: 0, end: 0, eof: false, last_t_us: 0, started: false, imu: false }
    }

    /// Whether the session's device has an IMU (known once the header is read: after the first
    /// [`Reader::next_record`]).
    pub fn imu_fitted(&self) -> bool {
        self.imu
    }

    /// Make at least `n` bytes available (fewer only at the end of the input).
    fn fill(&mut self, n: usize) -> Result<(), SessionError> {
        while self.end - self.start < n && !self.eof {
            if self.start > 0 {
                self.buf.copy_within(self.start..self.end, 0);
                self.end -= self.start;
                self.start = 0;
            }
            let got = self.src.read(&mut self.buf[self.end..])?;
            self.eof = got == 0;
            self.end += got;
        }
        Ok(())
    }

    /// The next record, `Ok(None)` at the end of the session.
    pub fn next_record(&mut self) -> Result<Option<Record>, SessionError> {
        if !self.started {
            self.fill(MAGIC.len() + 1)?;
            let head = &self.buf[self.start..self.end];
            if head.get(..MAGIC.len()) == Some(&MAGIC_V1[..]) {
                self.start += MAGIC.len();
            } else if head.get(..MAGIC.len()) == Some(&MAGIC[..]) {
                match head.get(MAGIC.len()) {
                    Some(&f) if f & !FLAG_IMU == 0 => self.imu = f & FLAG_IMU != 0,
                    _ => return Err(SessionError::BadMagic),
                }
                self.start += MAGIC.len() + 1;
            } else {
                return Err(SessionError::BadMagic);
            }
            self.started = true;
        }
        self.fill(HEADER_LEN)?;
        let avail = self.end - self.start;
        if avail == 0 {
            return Ok(None);
        }
        if avail < HEADER_LEN {
            return Err(SessionError::Truncated);
        }
        let h = &self.buf[self.start..self.start + HEADER_LEN];
        let t_us = u32::from_le_bytes([h[0], h[1], h[2], h[3]]) as u64;
        let (channel, len) = (h[4], h[5] as usize);
        if len == 0 || channel > CHANNEL_IMU || t_us < self.last_t_us {
            return Err(SessionError::BadRecord);
        }
        self.fill(HEADER_LEN + len)?;
        if self.end - self.start < HEADER_LEN + len {
            return Err(SessionError::Truncated);
        }
        let p = self.start + HEADER_LEN;
        let r = Record::new(t_us, channel, &self.buf[p..p + len]);
        self.start = p + len;
        self.last_t_us = t_us;
        Ok(Some(r))
    }
}
