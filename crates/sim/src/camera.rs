//! The camera renderer: 8-bit frames of the laser return as a real device would record them.
//!
//! - A pinhole camera (default 1024 x 768, 4.65 um pixels, 6 mm lens, optional radial
//!   distortion) at the origin of its frame (x right along the baseline, y down, z forward).
//! - The laser of the sensor design, placed so that Eq (1) holds exactly for a perfect device
//!   (origin `(B cos b, 0, B sin b - f)`, direction `(-sin b, 0, cos b)`), then mounted with a small
//!   random misalignment per simulated device, so the epipolar line is not where the nominal
//!   design puts it.
//! - A spot whose width follows Eq (6), blurred by the optics, smeared by motion at high angular
//!   speed, grainy with laser speckle, its energy falling with range squared and with the surface's reflectance and
//!   incidence.
//! - Ambient light behind the narrow-band filter (uniform plus a gradient), specular highlights
//!   and lamps (some brighter than the spot, on and off the epipolar band, lasting a few frames),
//!   shot and read noise, gain, 8-bit quantisation and saturation.

use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};
use vcane_core::Sensor;
use vcane_core::exposure::Exposure;

/// The camera.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CameraModel {
    /// Image width, pixels (along the baseline).
    pub width: usize,
    /// Image height, pixels.
    pub height: usize,
    /// Radial distortion `k1` (`x_d = x (1 + k1 r^2)`, `r` in units of the focal length).
    pub k1: f64,
    /// Optics blur (Gaussian sigma), pixels.
    pub blur_px: f64,
    /// Electrons per grey level at gain 1.
    pub e_per_dn: f64,
    /// Read noise, electrons.
    pub read_noise_e: f64,
    /// Laser speckle: relative standard deviation of the spot's light in each pixel, fresh in
    /// every frame as the device moves (partially developed speckle averaged over a pixel).
    pub speckle: f64,
}

impl Default for CameraModel {
    fn default() -> Self {
        CameraModel {
            width: 1024,
            height: 768,
            k1: 0.0,
            blur_px: 0.6,
            e_per_dn: 40.0,
            read_noise_e: 8.0,
            speckle: 0.3,
        }
    }
}

/// How one simulated device is assembled.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Device {
    /// The design (baseline, vergence, lens, pixels, laser divergence).
    pub sensor: Sensor,
    /// The camera.
    pub camera: CameraModel,
    /// Laser yaw error (about the camera's y axis: moves the return along the line), radians.
    pub yaw_rad: f64,
    /// Laser pitch error (about the x axis: moves the epipolar line up or down), radians.
    pub pitch_rad: f64,
    /// Laser roll error of the mount (tilts the epipolar line), radians.
    pub roll_rad: f64,
    /// Laser origin error, metres (camera frame).
    pub origin_error_m: [f64; 3],
    /// Laser electrons per second reaching the sensor from a white surface at 1 m, head-on.
    pub laser_e_per_s: f64,
}

impl Device {
    /// A perfect device of `sensor`'s design with the default camera.
    pub fn perfect(sensor: Sensor) -> Device {
        Device {
            sensor,
            camera: CameraModel { width: sensor.pixels as usize, ..CameraModel::default() },
            yaw_rad: 0.0,
            pitch_rad: 0.0,
            roll_rad: 0.0,
            origin_error_m: [0.0; 3],
            laser_e_per_s: 6.0e7,
        }
    }

    /// A device with a random mechanical misalignment (a few tenths of a degree, a millimetre).
    pub fn misaligned(sensor: Sensor, seed: u64) -> Device {
        let mut rng = ChaCha8Rng::seed_from_u64(seed ^ 0xdead_beef);
        let mut u = |s: f64| s * (2.0 * rng.random::<f64>() - 1.0);
        Device {
            yaw_rad: u(0.3f64.to_radians()),
            pitch_rad: u(0.5f64.to_radians()),
            roll_rad: u(1.0f64.to_radians()),
            origin_error_m: [u(0.001), u(0.002), u(0.001)],
            ..Device::perfect(sensor)
        }
    }

    /// Principal point (column, row).
    pub fn principal_point(&self) -> (f64, f64) {
        ((self.camera.width as f64 - 1.0) / 2.0, (self.camera.height as f64 - 1.0) / 2.0)
    }

    /// The laser's origin and unit direction in the camera frame.
    fn beam(&self) -> ([f64; 3], [f64; 3]) {
        let (b, v, f) = (self.sensor.baseline_m, self.sensor.vergence_rad, self.sensor.focal_m);
        let o = [
            b * v.cos() + self.origin_error_m[0],
            self.origin_error_m[1],
            b * v.sin() - f + self.origin_error_m[2],
        ];
        // Nominal direction, then yaw (about y), pitch (about x), roll of the mount (about z,
        // through the camera centre: moves the origin too).
        let mut d = [-(v + self.yaw_rad).sin(), 0.0, (v + self.yaw_rad).cos()];
        let (sp, cp) = self.pitch_rad.sin_cos();
        d = [d[0], d[1] * cp - d[2] * sp, d[1] * sp + d[2] * cp];
        let (sr, cr) = self.roll_rad.sin_cos();
        let rot = |p: [f64; 3]| [p[0] * cr - p[1] * sr, p[0] * sr + p[1] * cr, p[2]];
        (rot(o), rot(d))
    }

    /// Where the return of a surface at `range_m` (along the beam) lands, pixels `(x, y)`.
    pub fn spot_position(&self, range_m: f64) -> Option<(f64, f64)> {
        let (o, d) = self.beam();
        let p = [o[0] + range_m * d[0], o[1] + range_m * d[1], o[2] + range_m * d[2]];
        if p[2] <= 1e-6 {
            return None;
        }
        let f = self.sensor.focal_m;
        let (mut x, mut y) = (f * p[0] / p[2], f * p[1] / p[2]);
        if self.camera.k1 != 0.0 {
            let r2 = (x * x + y * y) / (f * f);
            x *= 1.0 + self.camera.k1 * r2;
            y *= 1.0 + self.camera.k1 * r2;
        }
        let (cx, cy) = self.principal_point();
        let pitch = self.sensor.pixel_pitch_m;
        let (u, v) = (cx + x / pitch, cy + y / pitch);
        let inside = u >= 0.0
            && v >= 0.0
            && u <= self.camera.width as f64 - 1.0
            && v <= self.camera.height as f64 - 1.0;
        inside.then_some((u, v))
    }
}

/// A bright thing in view that is not the laser.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize)]
pub struct Distractor {
    /// Centre column.
    pub x: f64,
    /// Centre row.
    pub y: f64,
    /// Gaussian sigma, pixels (a highlight is compact, a lamp is broad).
    pub sigma_px: f64,
    /// Electrons per second at its centre.
    pub peak_e_per_s: f64,
}

/// Everything about one frame.
#[derive(Clone, Debug, PartialEq)]
pub struct FrameSpec {
    /// True range along the beam, or `None` (no surface in range).
    pub range_m: Option<f64>,
    /// Diffuse reflectance of the surface the laser hits.
    pub reflectance: f64,
    /// Angle between the beam and the surface normal, radians.
    pub incidence_rad: f64,
    /// Speed of the spot along the line during the exposure, pixels per second (motion blur).
    pub spot_speed_px_s: f64,
    /// Ambient electrons per second per pixel (behind the optical filter).
    pub ambient_e_per_s: f64,
    /// Relative change of the ambient light across the image width.
    pub ambient_gradient: f64,
    /// Distractors in view.
    pub distractors: Vec<Distractor>,
    /// Exposure for this frame.
    pub exposure: Exposure,
    /// Rows to render with noise (others get the mean level); `None` for the whole frame.
    pub rows: Option<(usize, usize)>,
}

/// What was rendered (the truth of a frame).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FrameTruth {
    /// Spot centre, pixels, when the laser return is on the sensor.
    pub spot: Option<(f64, f64)>,
    /// Spot peak before saturation, grey levels.
    pub spot_peak_dn: f64,
}

/// Render a frame into `out` (`width * height` bytes, row-major).
pub fn render(dev: &Device, spec: &FrameSpec, rng: &mut ChaCha8Rng, out: &mut [u8]) -> FrameTruth {
    let cam = dev.camera;
    let (w, h) = (cam.width, cam.height);
    let t = spec.exposure.integration_s;
    let k = spec.exposure.gain / cam.e_per_dn; // grey levels per electron
    // The spot.
    let spot = spec.range_m.and_then(|r| dev.spot_position(r).map(|p| (p, r)));
    let (mut sx, mut sy, mut amp) = (0.0, 0.0, 0.0);
    let pitch = dev.sensor.pixel_pitch_m;
    let width_px = spec
        .range_m
        .map_or(2.6, |r| dev.sensor.spot_width_m(r, spec.incidence_rad.min(1.4)) / pitch)
        .max(0.5);
    let sigma_x = ((width_px / 2.355).powi(2) + cam.blur_px * cam.blur_px).sqrt();
    let sigma_y = ((2.0 * dev.sensor.focal_m * (dev.sensor.divergence_rad / 2.0).tan() / pitch / 2.355)
        .powi(2)
        + cam.blur_px * cam.blur_px)
        .sqrt();
    let smear = (spec.spot_speed_px_s * t).abs();
    if let Some(((x, y), r)) = spot {
        sx = x;
        sy = y;
        let energy = dev.laser_e_per_s * spec.reflectance * spec.incidence_rad.cos().max(0.0) / (r * r) * t;
        amp = energy / (std::f64::consts::TAU * sigma_x * sigma_y);
    }
    let (r0, r1) = spec.rows.unwrap_or((0, h));
    let (r0, r1) = (r0.min(h), r1.min(h));
    let amb = spec.ambient_e_per_s * t;
    let mean_dn = (amb * k).round().clamp(0.0, 255.0) as u8;
    out[..w * h].fill(mean_dn);
    let read = cam.read_noise_e;
    // Pre-compute the spot's column profile (with motion smear as a box of `smear` pixels).
    let spot_cols = |x: f64| -> f64 {
        if smear < 0.5 {
            (-0.5 * ((x - sx) / sigma_x).powi(2)).exp()
        } else {
            let n = (smear.ceil() as usize).max(2);
            (0..=n)
                .map(|i| {
                    let c = sx - smear / 2.0 + smear * i as f64 / n as f64;
                    (-0.5 * ((x - c) / sigma_x).powi(2)).exp()
                })
                .sum::<f64>()
                / (n + 1) as f64
        }
    };
    let col_w: Vec<f64> = if amp > 0.0 { (0..w).map(|x| spot_cols(x as f64)).collect() } else { Vec::new() };
    for y in r0..r1 {
        let row = &mut out[y * w..(y + 1) * w];
        let wy = if amp > 0.0 { (-0.5 * ((y as f64 - sy) / sigma_y).powi(2)).exp() } else { 0.0 };
        for (x, px) in row.iter_mut().enumerate() {
            let g = 1.0 + spec.ambient_gradient * (x as f64 / w as f64 - 0.5);
            let mut e = amb * g;
            if wy > 1e-6 && amp > 0.0 {
                let sp = amp * wy * col_w[x];
                if sp > 1e-3 * amp {
                    let n: f64 = StandardNormal.sample(rng);
                    e += sp * (1.0 + cam.speckle * n).max(0.0);
                }
            }
            for d in &spec.distractors {
                let (dx, dy) = (x as f64 - d.x, y as f64 - d.y);
                let q = (dx * dx + dy * dy) / (d.sigma_px * d.sigma_px);
                if q < 30.0 {
                    e += d.peak_e_per_s * t * (-0.5 * q).exp();
                }
            }
            let n: f64 = StandardNormal.sample(rng);
            let e = e + n * (e + read * read).sqrt();
            *px = (e * k).round().clamp(0.0, 255.0) as u8;
        }
    }
    FrameTruth { spot: spot.map(|(p, _)| p), spot_peak_dn: amp * k }
}

/// Random distractors that persist over a few frames, as shiny objects and lamps pass through
/// the view.
#[derive(Clone, Debug)]
pub struct DistractorField {
    rng: ChaCha8Rng,
    live: Vec<(Distractor, u32, f64)>, // (distractor, frames left, drift px/frame)
    /// Probability that a new distractor appears in a frame.
    pub rate: f64,
    /// Share of new distractors placed on the epipolar band.
    pub on_band: f64,
}

impl DistractorField {
    /// A field with about `rate` new distractors per frame.
    pub fn new(seed: u64, rate: f64) -> Self {
        DistractorField {
            rng: ChaCha8Rng::seed_from_u64(seed ^ 0x0d15_7ac7),
            live: Vec::new(),
            rate,
            on_band: 0.5,
        }
    }

    /// Distractors for the next frame; `line_y(x)` is the true epipolar row and `spot_e_per_s`
    /// the spot's peak (distractors range from a third of it to five times it).
    pub fn next(
        &mut self,
        width: usize,
        height: usize,
        line_y: impl Fn(f64) -> f64,
        spot_e_per_s: f64,
    ) -> Vec<Distractor> {
        self.next_impl(width, height, false, line_y, spot_e_per_s)
    }

    /// [`DistractorField::next`] for a line at any angle: on-band distractors sit near `line`
    /// (for a line within 45 deg of the rows, exactly as `next` with its row).
    pub fn next_along(
        &mut self,
        width: usize,
        height: usize,
        line: &vcane_core::spot::EpipolarLine,
        spot_e_per_s: f64,
    ) -> Vec<Distractor> {
        self.next_impl(width, height, line.is_steep(), |u| line.across_at(u), spot_e_per_s)
    }

    fn next_impl(
        &mut self,
        width: usize,
        height: usize,
        steep: bool,
        line_y: impl Fn(f64) -> f64,
        spot_e_per_s: f64,
    ) -> Vec<Distractor> {
        // Along the line's axis and across it (columns and rows, or rows and columns).
        let (width, height) = if steep { (height, width) } else { (width, height) };
        for d in &mut self.live {
            d.1 = d.1.saturating_sub(1);
            d.0.x += d.2;
        }
        self.live.retain(|d| d.1 > 0);
        if self.rng.random::<f64>() < self.rate {
            let x = self.rng.random::<f64>() * width as f64;
            let on = self.rng.random::<f64>() < self.on_band;
            let y = if on {
                line_y(x) + (self.rng.random::<f64>() * 2.0 - 1.0) * 9.0
            } else {
                self.rng.random::<f64>() * height as f64
            };
            let lamp = self.rng.random::<f64>() < 0.3;
            let sigma_px = if lamp {
                6.0 + 20.0 * self.rng.random::<f64>()
            } else {
                0.8 + 2.5 * self.rng.random::<f64>()
            };
            let brightness = (self.rng.random::<f64>() * (15.0f64).ln()).exp() / 3.0; // 1/3 .. 5
            let (x, y) = if steep { (y, x) } else { (x, y) };
            let d = Distractor { x, y, sigma_px, peak_e_per_s: spot_e_per_s.max(2e5) * brightness };
            let life = 1 + (self.rng.random::<f64>() * 5.0) as u32;
            let drift = (self.rng.random::<f64>() * 2.0 - 1.0) * 6.0;
            self.live.push((d, life, drift));
        }
        self.live.iter().map(|d| d.0).collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_perfect_device_follows_eq1_on_the_principal_row() {
        let dev = Device::perfect(Sensor::PROTOTYPE);
        let (cx, cy) = dev.principal_point();
        for r in [0.5, 1.0, 2.0, 3.0] {
            let (x, y) = dev.spot_position(r).unwrap();
            assert!((x - cx - Sensor::PROTOTYPE.offset_px(r)).abs() < 1e-9, "{r}");
            assert!((y - cy).abs() < 1e-9);
        }
    }

    #[test]
    fn misalignment_moves_and_tilts_the_epipolar_line() {
        let dev = Device::misaligned(Sensor::PROTOTYPE, 3);
        let (_, cy) = dev.principal_point();
        let a = dev.spot_position(0.6).unwrap();
        let b = dev.spot_position(3.0).unwrap();
        assert!((a.1 - cy).abs() > 1.0 || (b.1 - cy).abs() > 1.0, "{a:?} {b:?}");
        // Still a straight line: a third point is collinear.
        let c = dev.spot_position(1.2).unwrap();
        let cross = (b.0 - a.0) * (c.1 - a.1) - (b.1 - a.1) * (c.0 - a.0);
        assert!(cross.abs() < 1e-6 * (b.0 - a.0).abs(), "{cross}");
    }

    #[test]
    fn renders_a_spot_where_the_truth_says() {
        let dev = Device::perfect(Sensor::PROTOTYPE);
        let mut out = vec![0u8; 1024 * 768];
        let spec = FrameSpec {
            range_m: Some(1.5),
            reflectance: 0.5,
            incidence_rad: 0.2,
            spot_speed_px_s: 0.0,
            ambient_e_per_s: 2e4,
            ambient_gradient: 0.3,
            distractors: vec![],
            exposure: Exposure { integration_s: 0.01, gain: 1.0 },
            rows: Some((350, 420)),
        };
        let mut rng = ChaCha8Rng::seed_from_u64(1);
        let t = render(&dev, &spec, &mut rng, &mut out);
        let (x, y) = t.spot.unwrap();
        let v = out[y.round() as usize * 1024 + x.round() as usize];
        assert!(v > 100, "{v} peak {}", t.spot_peak_dn);
        assert!(out[10 * 1024 + 10] < 20);
    }
}
