//! What the tests share: `vcane` run as a process and its output as text; for the live-device
//! tests, pseudo-terminal boards and sensors, the symlink a board is replugged behind, a sweep
//! over a curb with the ranges a TF-Luna and the angles a BNO08x would report for it.
#![allow(dead_code)] // each test binary uses its own part

use std::io::{BufRead, BufReader, Read};
use std::path::Path;
use std::process::{Command, Output};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use serialport::TTYPort;

/// `vcane` with `args`, run to its end.
pub fn vcane(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_vcane")).args(args).output().expect("vcane runs")
}

/// Its standard output as text.
pub fn out(o: &Output) -> String {
    String::from_utf8_lossy(&o.stdout).into_owned()
}

/// Its standard error as text.
pub fn err(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

/// A path as an argument.
pub fn p(path: &Path) -> &str {
    path.to_str().unwrap()
}
use vcane_core::wire::bno08x::{ImuReading, STANDARD_GRAVITY_M_S2, encode_reading};

/// A TF-Luna frame's temperature field for 25 degrees C.
pub const T25: u16 = (25 + 256) * 8;
/// Sensor ahead of the wrist (the default configuration's offset), metres.
pub const OFFSET_M: f64 = 0.13;

/// A board that listens on a pty master in the background: what it got (each line with the
/// time its newline came), and a flag that closes the master (the board's cable pulled).
pub struct Board {
    pub got: Arc<Mutex<Vec<u8>>>,
    pub lines: Arc<Mutex<Vec<(Instant, String)>>>,
    pub close: Arc<AtomicBool>,
}

impl Board {
    pub fn listen(mut master: TTYPort) -> Board {
        let (got, close) = (Arc::new(Mutex::new(Vec::new())), Arc::new(AtomicBool::new(false)));
        let lines = Arc::new(Mutex::new(Vec::new()));
        let (g, c, l) = (got.clone(), close.clone(), lines.clone());
        std::thread::spawn(move || {
            let mut buf = [0u8; 512];
            let mut line = Vec::new();
            while !c.load(Ordering::Relaxed) {
                match master.read(&mut buf) {
                    Ok(n) => {
                        let now = Instant::now();
                        g.lock().unwrap().extend_from_slice(&buf[..n]);
                        for &b in &buf[..n] {
                            if b == b'\n' {
                                l.lock().unwrap().push((now, String::from_utf8_lossy(&line).into_owned()));
                                line.clear();
                            } else {
                                line.push(b);
                            }
                        }
                    }
                    Err(e) if e.kind() == std::io::ErrorKind::TimedOut => {}
                    Err(_) => std::thread::sleep(Duration::from_millis(10)),
                }
            }
        }); // the master is closed when the thread ends
        Board { got, lines, close }
    }

    pub fn text(&self) -> String {
        String::from_utf8_lossy(&self.got.lock().unwrap()).into_owned()
    }
}

/// A pty pair whose master the processes started later do not inherit: `TTYPort::pair` opens
/// it without close-on-exec, and a vcane holding a copy would keep the pty up when the test
/// closes its master (no hang-up, no write error at vcane's end).
pub fn pair() -> (TTYPort, TTYPort) {
    let (master, slave) = TTYPort::pair().expect("a pty pair");
    (master.try_clone_native().expect("a close-on-exec copy"), slave) // the original is closed
}

/// Point the symlink `link` at `target` (atomically).
pub fn point(link: &Path, target: &str) {
    let tmp = link.with_extension("new");
    let _ = std::fs::remove_file(&tmp);
    std::os::unix::fs::symlink(target, &tmp).unwrap();
    std::fs::rename(&tmp, link).unwrap();
}

/// vcane's stderr lines with the time each came, read in the background.
pub fn collect_lines(r: impl Read + Send + 'static) -> Arc<Mutex<Vec<(Instant, String)>>> {
    let lines = Arc::new(Mutex::new(Vec::new()));
    let l = lines.clone();
    std::thread::spawn(move || {
        for line in BufReader::new(r).lines().map_while(Result::ok) {
            l.lock().unwrap().push((Instant::now(), line));
        }
    });
    lines
}

pub fn first_line(lines: &[(Instant, String)], what: &str) -> Option<(Instant, String)> {
    lines.iter().find(|(_, l)| l.contains(what)).cloned()
}

/// The sweep: pitch between -60 and -25 degrees at 25 deg/s.
pub fn pitch_at(t_s: f64) -> f64 {
    let (lo, hi, speed) = (-60f64.to_radians(), -25f64.to_radians(), 25f64.to_radians());
    let half = (hi - lo) / speed;
    let u = (t_s / half) % 2.0;
    let u = if u < 1.0 { u } else { 2.0 - u };
    lo + u * (hi - lo)
}

/// Range from the sensor to a floor 1 m below the wrist, down a 15 cm curb 1.6 m ahead.
pub fn range_at(pitch: f64) -> f64 {
    let (s, c) = (-pitch).sin_cos();
    let (edge, h1, h2) = (1.6, 1.0, 1.15);
    let drop_at_edge = edge * s / c;
    let along = if drop_at_edge > h1 {
        h1 / s
    } else if drop_at_edge > h2 {
        edge / c // the curb's face
    } else {
        h2 / s
    };
    along - OFFSET_M
}

/// A BNO08x UART-RVC frame for the device at `pitch`, at rest in the sweep's slow rotation.
pub fn rvc_frame(index: u8, pitch: f64) -> [u8; 19] {
    let g = STANDARD_GRAVITY_M_S2;
    let r = ImuReading {
        index,
        yaw_rad: 0.3,
        pitch_rad: pitch,
        roll_rad: 0.0,
        // Gravity's reaction along up, in the IMU's axes.
        accel_m_s2: [g * pitch.sin(), 0.0, g * pitch.cos()],
    };
    encode_reading(&r).expect("in range")
}
