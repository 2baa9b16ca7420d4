//! The walking hand: how a device held in front of a walking person moves on top of its sweep.
//!
//! Two sources of that motion:
//! - [`GaitTrace`]: a real recording (the hand-imu traces in `../shared/data/hand-imu/`: a phone
//!   held in front of a walking person, 50 Hz accelerometer, gyroscope and rotation vector),
//!   turned into the pitch wobble of the device's forward axis and the vertical and forward
//!   displacement of the device (world-frame linear acceleration band-passed to 0.5-6 Hz and
//!   double-integrated, with the drift of each integration filtered out again);
//! - [`GaitParams`]: a parametric gait (step frequency, vertical amplitude with its second
//!   harmonic, forward surge, pitch wobble) for conditions the traces do not cover.
//!
//! [`Gait::offset`] is a smooth function of time (traces are interpolated with Catmull-Rom
//! splines), so the motion's acceleration can be differentiated from it.

use std::f64::consts::TAU;
use std::path::Path;
use std::sync::Arc;

/// Standard gravity, m/s^2 (Android's accelerometer includes it).
const GRAVITY_M_S2: f64 = 9.80665;
/// The band the gait's motion is kept in, hertz.
pub const GAIT_BAND_HZ: (f64, f64) = (0.5, 6.0);
/// Seconds cut from each end of a processed trace (filter transients, standing still).
const TRACE_MARGIN_S: f64 = 1.5;

/// The gait's displacement of the wrist and its pitch wobble at one instant.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct GaitOffset {
    /// Forward displacement about the steady walk, metres.
    pub forward_m: f64,
    /// Vertical displacement, metres.
    pub up_m: f64,
    /// Pitch wobble, radians.
    pub pitch_rad: f64,
}

/// A parametric gait.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct GaitParams {
    /// Step frequency, hertz (1.6-2.2 for a walk).
    pub step_hz: f64,
    /// Peak vertical amplitude at the step frequency, metres (0-0.04).
    pub vertical_peak_m: f64,
    /// Second harmonic's amplitude relative to the first (heel strikes sharpen the bob).
    pub harmonic: f64,
    /// Forward surge's peak amplitude, metres.
    pub surge_peak_m: f64,
    /// RMS pitch wobble, radians (0-4 deg); half at the step, half at the stride frequency.
    pub pitch_rms_rad: f64,
    /// Phases of the components, radians (drawn from the seed).
    pub phases: [f64; 4],
}

impl GaitParams {
    fn offset(&self, t_s: f64) -> GaitOffset {
        let w = TAU * self.step_hz * t_s;
        let p = self.phases;
        let up = self.vertical_peak_m * ((w + p[0]).sin() + self.harmonic * (2.0 * w + p[1]).sin());
        // The body is fastest forward between heel strikes: surge leads the bob by a quarter.
        let forward = self.surge_peak_m * (w + p[0] + 0.5 * std::f64::consts::PI).sin();
        // Each component of amplitude A has RMS A/sqrt(2); two of them at A give RMS A.
        let a = self.pitch_rms_rad;
        let pitch = a * ((w + p[2]).sin() + (0.5 * w + p[3]).sin());
        GaitOffset { forward_m: forward, up_m: up, pitch_rad: pitch }
    }
}

/// A processed real trace: the gait's offsets at a constant rate.
#[derive(Clone, Debug, PartialEq)]
pub struct GaitTrace {
    /// The trace's name (its file stem).
    pub name: String,
    /// Sample rate, hertz.
    pub rate_hz: f64,
    /// Offsets in time order.
    pub samples: Vec<GaitOffset>,
}

/// What a trace file could not give.
#[derive(Debug, thiserror::Error)]
pub enum TraceError {
    /// The file could not be read.
    #[error("{path}: {source}")]
    Io {
        /// The file.
        path: String,
        /// Why.
        source: std::io::Error,
    },
    /// A row is malformed.
    #[error("{path}:{line}: {message}")]
    Row {
        /// The file.
        path: String,
        /// 1-based line.
        line: usize,
        /// What is wrong.
        message: String,
    },
    /// Too short to use.
    #[error("{path}: {seconds:.1} s of walking is too short (need at least {need:.0} s)")]
    TooShort {
        /// The file.
        path: String,
        /// Its usable length.
        seconds: f64,
        /// What is needed.
        need: f64,
    },
}

/// Second-order Butterworth sections (RBJ biquads), run forward and backward (zero phase).
#[derive(Clone, Copy)]
struct Biquad {
    b: [f64; 3],
    a: [f64; 2],
}

impl Biquad {
    fn new(fc_hz: f64, fs_hz: f64, high_pass: bool) -> Biquad {
        let w0 = TAU * fc_hz / fs_hz;
        let (s, c) = w0.sin_cos();
        let alpha = s / std::f64::consts::SQRT_2; // Q = 1/sqrt(2)
        let a0 = 1.0 + alpha;
        let b = if high_pass {
            [(1.0 + c) / 2.0, -(1.0 + c), (1.0 + c) / 2.0]
        } else {
            [(1.0 - c) / 2.0, 1.0 - c, (1.0 - c) / 2.0]
        };
        Biquad { b: b.map(|v| v / a0), a: [-2.0 * c / a0, (1.0 - alpha) / a0] }
    }

    fn run(&self, x: &mut [f64]) {
        let (mut x1, mut x2, mut y1, mut y2) = (0.0, 0.0, 0.0, 0.0);
        if let Some(&first) = x.first() {
            // Start from the steady state of a constant input (no step transient for low-pass).
            let dc = (self.b[0] + self.b[1] + self.b[2]) / (1.0 + self.a[0] + self.a[1]);
            (x1, x2, y1, y2) = (first, first, first * dc, first * dc);
        }
        for v in x.iter_mut() {
            let y = self.b[0] * *v + self.b[1] * x1 + self.b[2] * x2 - self.a[0] * y1 - self.a[1] * y2;
            (x2, x1, y2, y1) = (x1, *v, y1, y);
            *v = y;
        }
    }

    fn filtfilt(&self, x: &mut [f64]) {
        self.run(x);
        x.reverse();
        self.run(x);
        x.reverse();
    }
}

/// Zero-phase band-pass of `x` sampled at `fs_hz` to `band`.
fn band_pass(x: &mut [f64], fs_hz: f64, band: (f64, f64)) {
    Biquad::new(band.0, fs_hz, true).filtfilt(x);
    Biquad::new(band.1, fs_hz, false).filtfilt(x);
}

/// Integrate `x` (rectangle rule) and remove the drift below the band.
fn integrate(x: &[f64], fs_hz: f64, band: (f64, f64)) -> Vec<f64> {
    let dt = 1.0 / fs_hz;
    let mut acc = 0.0;
    let mut out: Vec<f64> = x
        .iter()
        .map(|v| {
            acc += v * dt;
            acc
        })
        .collect();
    Biquad::new(band.0, fs_hz, true).filtfilt(&mut out);
    out
}

/// Rotate device-frame vector `v` into the world frame with the unit quaternion `(w, x, y, z)`.
fn rotate(q: [f64; 4], v: [f64; 3]) -> [f64; 3] {
    let [w, x, y, z] = q;
    [
        (1.0 - 2.0 * (y * y + z * z)) * v[0] + 2.0 * (x * y - w * z) * v[1] + 2.0 * (x * z + w * y) * v[2],
        2.0 * (x * y + w * z) * v[0] + (1.0 - 2.0 * (x * x + z * z)) * v[1] + 2.0 * (y * z - w * x) * v[2],
        2.0 * (x * z - w * y) * v[0] + 2.0 * (y * z + w * x) * v[1] + (1.0 - 2.0 * (x * x + y * y)) * v[2],
    ]
}

/// One raw row: time, acceleration (device frame, with gravity), rotation vector.
struct RawRow {
    t_s: f64,
    acc: [f64; 3],
    q: [f64; 3],
}

fn parse_rows(text: &str, path: &str) -> Result<Vec<RawRow>, TraceError> {
    let mut lines = text.lines().enumerate();
    let header: Vec<&str> =
        lines.next().map(|(_, l)| l.split(',').map(str::trim).collect()).unwrap_or_default();
    let col = |n: &str| {
        header.iter().position(|h| *h == n).ok_or_else(|| TraceError::Row {
            path: path.into(),
            line: 1,
            message: format!("missing column {n}"),
        })
    };
    let cols = [col("t_s")?, col("ax")?, col("ay")?, col("az")?, col("qx")?, col("qy")?, col("qz")?];
    let mut rows = Vec::new();
    for (i, line) in lines {
        if line.trim().is_empty() {
            continue;
        }
        let fields: Vec<&str> = line.split(',').map(str::trim).collect();
        let mut v = [0.0; 7];
        for (k, &c) in cols.iter().enumerate() {
            let text = fields.get(c).copied().unwrap_or("");
            v[k] = text.parse().ok().filter(|x: &f64| x.is_finite()).ok_or_else(|| TraceError::Row {
                path: path.into(),
                line: i + 1,
                message: format!("{:?} is not a number", text),
            })?;
        }
        if rows.last().is_some_and(|r: &RawRow| v[0] <= r.t_s) {
            return Err(TraceError::Row {
                path: path.into(),
                line: i + 1,
                message: "time does not increase".into(),
            });
        }
        rows.push(RawRow { t_s: v[0], acc: [v[1], v[2], v[3]], q: [v[4], v[5], v[6]] });
    }
    Ok(rows)
}

impl GaitTrace {
    /// Read and process a hand-imu trace (`site1_<id>.csv`; columns in its README).
    ///
    /// The device's forward axis is the phone's top edge (device `y`); its pitch is the angle of
    /// that axis above the horizontal; "forward" is that axis projected on the horizontal.
    pub fn load(path: &Path) -> Result<GaitTrace, TraceError> {
        let name = path.display().to_string();
        let text =
            std::fs::read_to_string(path).map_err(|source| TraceError::Io { path: name.clone(), source })?;
        let rows = parse_rows(&text, &name)?;
        let stem = path.file_stem().map_or(name.clone(), |s| s.to_string_lossy().into_owned());
        GaitTrace::from_rows(&rows, stem, &name)
    }

    fn from_rows(rows: &[RawRow], name: String, path: &str) -> Result<GaitTrace, TraceError> {
        let need = 2.0 * TRACE_MARGIN_S + 3.0;
        let span = rows.last().map_or(0.0, |r| r.t_s) - rows.first().map_or(0.0, |r| r.t_s);
        if rows.len() < 100 || span < need {
            return Err(TraceError::TooShort { path: path.into(), seconds: span, need });
        }
        let fs = (rows.len() - 1) as f64 / span;
        let (mut fwd, mut up, mut pitch) = (Vec::new(), Vec::new(), Vec::new());
        for r in rows {
            let [qx, qy, qz] = r.q;
            let qw = (1.0 - qx * qx - qy * qy - qz * qz).max(0.0).sqrt();
            let q = [qw, qx, qy, qz];
            let f = rotate(q, [0.0, 1.0, 0.0]);
            let horiz = f[0].hypot(f[1]).max(1e-9);
            let a = rotate(q, r.acc);
            pitch.push(f[2].atan2(horiz));
            fwd.push((a[0] * f[0] + a[1] * f[1]) / horiz);
            up.push(a[2] - GRAVITY_M_S2);
        }
        for x in [&mut fwd, &mut up, &mut pitch] {
            band_pass(x, fs, GAIT_BAND_HZ);
        }
        let fwd = integrate(&integrate(&fwd, fs, GAIT_BAND_HZ), fs, GAIT_BAND_HZ);
        let up = integrate(&integrate(&up, fs, GAIT_BAND_HZ), fs, GAIT_BAND_HZ);
        let cut = (TRACE_MARGIN_S * fs) as usize;
        let samples = (cut..rows.len() - cut)
            .map(|i| GaitOffset { forward_m: fwd[i], up_m: up[i], pitch_rad: pitch[i] })
            .collect();
        Ok(GaitTrace { name, rate_hz: fs, samples })
    }

    /// Every trace in a folder (`*.csv` files that are not waypoints), sorted by name.
    pub fn load_folder(dir: &Path) -> Result<Vec<GaitTrace>, TraceError> {
        let io = |source| TraceError::Io { path: dir.display().to_string(), source };
        let mut paths: Vec<_> = std::fs::read_dir(dir)
            .map_err(io)?
            .filter_map(|e| e.ok().map(|e| e.path()))
            .filter(|p| {
                let n = p.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
                n.ends_with(".csv") && !n.ends_with(".waypoints.csv")
            })
            .collect();
        paths.sort();
        paths.iter().map(|p| GaitTrace::load(p)).collect()
    }

    /// Duration of the processed trace, seconds.
    pub fn duration_s(&self) -> f64 {
        (self.samples.len().saturating_sub(1)) as f64 / self.rate_hz
    }

    /// RMS of each component, in metres and radians: (forward, up, pitch).
    pub fn rms(&self) -> GaitOffset {
        let n = self.samples.len().max(1) as f64;
        let r =
            |f: fn(&GaitOffset) -> f64| (self.samples.iter().map(|s| f(s).powi(2)).sum::<f64>() / n).sqrt();
        GaitOffset { forward_m: r(|s| s.forward_m), up_m: r(|s| s.up_m), pitch_rad: r(|s| s.pitch_rad) }
    }

    /// The offset at `t_s` from the trace's start (Catmull-Rom). A motion longer than the trace
    /// plays it back and forth (ping-pong), which keeps the displacement continuous.
    fn offset(&self, t_s: f64) -> GaitOffset {
        let n = self.samples.len();
        if n < 2 {
            return GaitOffset::default();
        }
        let len = (n - 1) as f64;
        let x = (t_s * self.rate_hz).abs() % (2.0 * len);
        let x = if x > len { 2.0 * len - x } else { x };
        let i = (x.floor() as usize).min(n.saturating_sub(2));
        let u = x - i as f64;
        let at = |k: isize| self.samples[(i as isize + k).clamp(0, n as isize - 1) as usize];
        let (p0, p1, p2, p3) = (at(-1), at(0), at(1), at(2));
        let cr = |f: fn(&GaitOffset) -> f64| {
            let (a, b, c, d) = (f(&p0), f(&p1), f(&p2), f(&p3));
            0.5 * (2.0 * b
                + (-a + c) * u
                + (2.0 * a - 5.0 * b + 4.0 * c - d) * u * u
                + (-a + 3.0 * b - 3.0 * c + d) * u * u * u)
        };
        GaitOffset { forward_m: cr(|s| s.forward_m), up_m: cr(|s| s.up_m), pitch_rad: cr(|s| s.pitch_rad) }
    }
}

/// The gait on top of the sweep.
#[derive(Clone, Debug, PartialEq, Default)]
pub enum Gait {
    /// A still wrist.
    #[default]
    None,
    /// A parametric gait.
    Parametric(GaitParams),
    /// A real trace, from `start_s` into it.
    Trace {
        /// The processed trace.
        trace: Arc<GaitTrace>,
        /// Where in the trace the motion's t = 0 falls, seconds.
        start_s: f64,
    },
}

impl Gait {
    /// The offset at motion time `t_s`.
    pub fn offset(&self, t_s: f64) -> GaitOffset {
        match self {
            Gait::None => GaitOffset::default(),
            Gait::Parametric(p) => p.offset(t_s),
            Gait::Trace { trace, start_s } => trace.offset(start_s + t_s),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn rms(x: &[f64]) -> f64 {
        (x.iter().map(|v| v * v).sum::<f64>() / x.len() as f64).sqrt()
    }

    #[test]
    fn band_pass_keeps_the_band_and_drops_the_rest() {
        let fs = 50.0;
        let sig = |f: f64| -> f64 {
            let mut x: Vec<f64> = (0..3000).map(|i| (TAU * f * i as f64 / fs).sin()).collect();
            band_pass(&mut x, fs, GAIT_BAND_HZ);
            rms(&x[500..2500]) * std::f64::consts::SQRT_2
        };
        assert!((sig(1.9) - 1.0).abs() < 0.05, "{}", sig(1.9));
        assert!(sig(0.05) < 0.02, "{}", sig(0.05));
        assert!(sig(20.0) < 0.05, "{}", sig(20.0));
    }

    #[test]
    fn double_integration_recovers_a_bob() {
        // A 3 cm bob at 1.9 Hz seen as its acceleration, with a gravity-like offset and a drift.
        let fs = 50.0;
        let w = TAU * 1.9;
        let acc: Vec<f64> =
            (0..3000).map(|i| -0.03 * w * w * (w * i as f64 / fs).sin() + 0.05 + 1e-5 * i as f64).collect();
        let mut a = acc.clone();
        band_pass(&mut a, fs, GAIT_BAND_HZ);
        let x = integrate(&integrate(&a, fs, GAIT_BAND_HZ), fs, GAIT_BAND_HZ);
        let peak = rms(&x[500..2500]) * std::f64::consts::SQRT_2;
        assert!((peak - 0.03).abs() < 0.003, "{peak}");
    }

    #[test]
    fn quaternion_rotation_is_right_handed() {
        // 90 deg about z: x -> y.
        let h = std::f64::consts::FRAC_1_SQRT_2;
        let v = rotate([h, 0.0, 0.0, h], [1.0, 0.0, 0.0]);
        assert!((v[0]).abs() < 1e-12 && (v[1] - 1.0).abs() < 1e-12, "{v:?}");
        // 30 deg about x (the phone's top edge tilts up): y -> (0, cos, sin).
        let (s, c) = (15f64.to_radians().sin(), 15f64.to_radians().cos());
        let v = rotate([c, s, 0.0, 0.0], [0.0, 1.0, 0.0]);
        assert!((v[2] - 0.5).abs() < 1e-12, "{v:?}");
    }

    #[test]
    fn parametric_gait_has_the_asked_amplitudes() {
        let p = GaitParams {
            step_hz: 1.9,
            vertical_peak_m: 0.03,
            harmonic: 0.0,
            surge_peak_m: 0.01,
            pitch_rms_rad: 2f64.to_radians(),
            phases: [0.3, 1.0, 2.0, 0.5],
        };
        let g = Gait::Parametric(p);
        let (up, pitch): (Vec<f64>, Vec<f64>) = (0..20000)
            .map(|i| {
                let o = g.offset(i as f64 * 0.001);
                (o.up_m, o.pitch_rad)
            })
            .unzip();
        assert!((rms(&up) * std::f64::consts::SQRT_2 - 0.03).abs() < 1e-3);
        assert!(
            (rms(&pitch) - 2f64.to_radians()).abs() < 0.1f64.to_radians(),
            "{}",
            rms(&pitch).to_degrees()
        );
    }

    #[test]
    fn trace_interpolation_passes_through_the_samples() {
        let samples: Vec<GaitOffset> = (0..50)
            .map(|i| GaitOffset { forward_m: 0.0, up_m: (i as f64 * 0.3).sin(), pitch_rad: i as f64 })
            .collect();
        let t = GaitTrace { name: "x".into(), rate_hz: 50.0, samples: samples.clone() };
        for i in [1, 10, 30] {
            let o = t.offset(i as f64 / 50.0);
            assert!((o.up_m - samples[i].up_m).abs() < 1e-12);
        }
        // A straight line stays straight between samples.
        assert!((t.offset(10.5 / 50.0).pitch_rad - 10.5).abs() < 1e-9);
    }
}
