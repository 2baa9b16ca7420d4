//! The known-angle model: every sample carries its pitch (a gyro, an encoder, a scanner's
//! bearing), so the planar patch can be tracked directly without a constant-rate assumption.
//!
//! A plane in the pivot's frame is `alpha x + beta y = 1` (the pivot at the origin). The sensor
//! sits `a` ahead of the pivot along the beam and `b` above it, so at pitch `theta` (beam
//! `u = (cos, sin)`, normal `n = (-sin, cos)`) it is at `o = a u + b n` and measures
//! `h(theta) = (1 - alpha o_x - beta o_y) / (alpha cos + beta sin)`. With `a = b = 0` this is
//! `1/D = cos(theta - phi)/rho`, from which Eq (8) is the constant-step special case.

use nalgebra::{Matrix2, Vector2};

use super::{PlaneModel, Prediction};

/// The last prediction: pitch, its sine and cosine, gradient, predicted range and the
/// plane's covariance there.
#[derive(Clone, Copy, Debug, PartialEq)]
struct Pending {
    theta: f64,
    sin_cos: (f64, f64),
    grad: Vector2<f64>,
    h: f64,
    p: Matrix2<f64>,
}

/// EKF on the plane parameters `(alpha, beta)`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct KnownAngle {
    x: Vector2<f64>,
    p: Matrix2<f64>,
    /// The first initialisation point (pitch, range about the sensor, variance).
    first: Option<(f64, f64, f64)>,
    ready: bool,
    pending: Option<Pending>,
    last_theta: f64,
    /// Sensor ahead of the pivot along the beam, metres.
    pub offset_forward_m: f64,
    /// Sensor above the pivot, perpendicular to the beam, metres.
    pub offset_up_m: f64,
    /// Relative random walk of the plane per square root of radian swept (0 = a perfect plane):
    /// per radian, not per sample, so that it means the same at any sample rate.
    pub plane_noise: f64,
    /// Noise of the pitch readings, radians (adds `(dh/dtheta)^2 sigma^2` to the variance).
    pub pitch_sigma_rad: f64,
}

impl KnownAngle {
    /// A fresh model.
    pub fn new(offset_forward_m: f64, offset_up_m: f64, plane_noise: f64, pitch_sigma_rad: f64) -> Self {
        KnownAngle {
            x: Vector2::zeros(),
            p: Matrix2::zeros(),
            first: None,
            ready: false,
            pending: None,
            last_theta: 0.0,
            offset_forward_m,
            offset_up_m,
            plane_noise,
            pitch_sigma_rad,
        }
    }

    /// The point hit at `pitch_rad` and range `range_m`, in the pivot's frame.
    fn point(&self, pitch_rad: f64, range_m: f64) -> (Vector2<f64>, Vector2<f64>) {
        let (s, c) = (libm::sin(pitch_rad), libm::cos(pitch_rad));
        let u = Vector2::new(c, s);
        let n = Vector2::new(-s, c);
        (u * (self.offset_forward_m + range_m) + n * self.offset_up_m, u)
    }

    /// Predicted range, its gradient in `(alpha, beta)`, and its derivative in pitch, for a
    /// pitch given by its sine and cosine.
    fn observe(&self, (s, c): (f64, f64)) -> Option<(f64, Vector2<f64>, f64)> {
        let (al, be) = (self.x[0], self.x[1]);
        let m = al * c + be * s;
        if m <= 1e-9 {
            return None; // the beam does not meet the plane in front of the sensor
        }
        let w = be * c - al * s;
        let (a, b) = (self.offset_forward_m, self.offset_up_m);
        let num = 1.0 - b * w;
        // One division: the state's chain from sample to sample runs through it.
        let inv = 1.0 / m;
        let h = num * inv - a;
        if !(h > 0.0) {
            return None;
        }
        let inv2 = inv * inv;
        let grad = Vector2::new(b * s * inv - num * c * inv2, -b * c * inv - num * s * inv2);
        let dtheta = (-w + b * (m * m + w * w)) * inv2;
        Some((h, grad, dtheta))
    }
}

impl PlaneModel for KnownAngle {
    fn reset(&mut self) {
        self.first = None;
        self.ready = false;
        self.pending = None;
    }

    fn ready(&self) -> bool {
        self.ready
    }

    fn init(&mut self, pitch_rad: Option<f64>, z_m: f64, r_m2: f64) {
        let Some(theta) = pitch_rad else { return };
        let Some((t1, z1, r1)) = self.first else {
            self.first = Some((theta, z_m, r_m2));
            return;
        };
        let (p1, u1) = self.point(t1, z1);
        let (p2, u2) = self.point(theta, z_m);
        let a = Matrix2::new(p1[0], p1[1], p2[0], p2[1]);
        let solved = a.try_inverse().map(|inv| (inv, inv * Vector2::new(1.0, 1.0)));
        match solved {
            Some((inv, x)) if (theta - t1).abs() > 1e-6 && x.iter().all(|v| v.is_finite()) => {
                // d x / d z_i = -A^-1 e_i (u_i . x)
                let j1 = -inv.column(0) * u1.dot(&x);
                let j2 = -inv.column(1) * u2.dot(&x);
                self.x = x;
                self.p = j1 * j1.transpose() * r1 + j2 * j2.transpose() * r_m2;
                self.ready = true;
                self.first = None;
                self.last_theta = theta;
            }
            _ => self.first = Some((theta, z_m, r_m2)), // degenerate pair: start again from here
        }
    }

    fn predict(&mut self, pitch_rad: Option<f64>) -> Option<Prediction> {
        let theta = pitch_rad?;
        let sin_cos = libm::sincos(theta);
        let (h, grad, dtheta) = self.observe(sin_cos)?;
        // The plane's random walk from where it was last fitted to here (a coasted sample adds
        // nothing: the surface's departure from the plane depends on where the beam meets it,
        // not on the way the beam went).
        let q = self.plane_noise * self.plane_noise * (theta - self.last_theta).abs() * self.x.norm_squared();
        let p = self.p + Matrix2::identity() * q;
        let var =
            (grad.transpose() * p * grad)[0] + dtheta * dtheta * self.pitch_sigma_rad * self.pitch_sigma_rad;
        self.pending = Some(Pending { theta, sin_cos, grad, h, p });
        Some(Prediction { range_m: h, variance_m2: var, slope_m_rad: dtheta })
    }

    fn correct(&mut self, z_m: f64, r_m2: f64) -> f64 {
        let Some(Pending { theta, sin_cos, grad, h, p }) = self.pending.take() else { return z_m };
        let ph = p * grad;
        let s = grad.dot(&ph) + r_m2;
        let k = ph * (1.0 / s);
        self.x += k * (z_m - h);
        let p = p - k * ph.transpose();
        self.p = 0.5 * (p + p.transpose());
        self.last_theta = theta;
        self.observe(sin_cos).map_or(z_m, |o| o.0)
    }

    fn coast(&mut self) {
        self.pending = None;
    }

    fn pass(&mut self, _pitch_rad: Option<f64>) {
        // A prediction changes nothing but the pending one: there is nothing to advance.
        self.coast();
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn model(a: f64, b: f64) -> KnownAngle {
        KnownAngle::new(a, b, 0.0, 0.0)
    }

    /// Range from a sensor at offset (a, b) from a pivot at height `h` to the floor y = -h.
    fn floor_range(h: f64, a: f64, b: f64, theta: f64) -> f64 {
        let (s, c) = theta.sin_cos();
        let oy = a * s + b * c;
        (-h - oy) / s
    }

    #[test]
    fn predicts_a_floor_exactly_with_offsets_and_uneven_steps() {
        let (h, a, b) = (1.0, 0.13, 0.03);
        let mut m = model(a, b);
        m.init(Some(-1.0), floor_range(h, a, b, -1.0), 1e-6);
        m.init(Some(-0.93), floor_range(h, a, b, -0.93), 1e-6);
        assert!(m.ready());
        for th in [-0.9, -0.7, -0.4] {
            let p = m.predict(Some(th)).unwrap();
            assert!((p.range_m - floor_range(h, a, b, th)).abs() < 1e-9, "{th}");
            m.coast();
        }
    }

    #[test]
    fn a_coasted_prediction_leaves_the_planes_doubt_as_it_was() {
        let (h, a, b) = (1.0, 0.13, 0.03);
        let mut m = KnownAngle::new(a, b, 0.01, 0.0);
        m.init(Some(-1.0), floor_range(h, a, b, -1.0), 1e-6);
        m.init(Some(-0.95), floor_range(h, a, b, -0.95), 1e-6);
        let first = m.predict(Some(-0.7)).unwrap().variance_m2;
        m.coast();
        for th in [-0.9, -0.8, -0.75] {
            let _ = m.predict(Some(th));
            m.coast();
        }
        m.pass(Some(-0.72));
        // The plane's random walk reaches -0.7 from where it was fitted, however many samples
        // were coasted on the way.
        assert_eq!(m.predict(Some(-0.7)).unwrap().variance_m2, first);
    }

    #[test]
    fn gradient_matches_finite_differences() {
        let mut m = model(0.12, -0.02);
        m.x = Vector2::new(0.3, -0.9);
        let th = -0.6;
        let (h0, g, dth) = m.observe(libm::sincos(th)).unwrap();
        for i in 0..2 {
            let mut mp = m;
            mp.x[i] += 1e-7;
            let d = (mp.observe(libm::sincos(th)).unwrap().0 - h0) / 1e-7;
            assert!((d - g[i]).abs() < 1e-4 * (1.0 + d.abs()), "{i}: {d} vs {}", g[i]);
        }
        let d = (m.observe(libm::sincos(th + 1e-7)).unwrap().0 - h0) / 1e-7;
        assert!((d - dth).abs() < 1e-4 * (1.0 + d.abs()), "{d} vs {dth}");
    }
}
