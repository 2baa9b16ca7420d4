//! A range-only model that tolerates a real hand: the angle and the angular rate are hidden
//! states, and hand tremor is an angle noise seen through the local slope of the profile.
//!
//! About the pivot, a plane at distance `rho` gives `D = rho / cos(psi)`, with `psi` the angle
//! between the beam and the plane's normal (this is the identity behind Eq 8 and 9). The state is
//! `[rho, psi, omega]`: `psi` advances by `omega` each sample (the unknown angular step `gamma` of
//! Eq 8), `omega` wanders slowly (speed varies within a sweep). Tremor perturbs each sample's
//! angle by a white noise of `tremor_rad`, which adds `(dD/dpsi * tremor)^2` to the observation
//! variance: large on a floor seen at a shallow angle, small on a wall seen head-on. The paper's
//! Eq (9) model is the special case of a constant `omega` and no tremor.

use nalgebra::{Matrix3, Vector3};

use super::{PlaneModel, Prediction};

/// EKF on `[rho, psi, omega]`.
///
/// The angular step is a property of the hand, not of the surface: it is carried from one track
/// to the next (its magnitude and variance), so a new track starts from two samples.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RangeOnly {
    x: Vector3<f64>,
    p: Matrix3<f64>,
    first: Option<(f64, f64)>, // (pivot-frame range, variance)
    ready: bool,
    omega: f64,
    omega_var: f64,
    prior: Option<Prior>,
    /// Sensor ahead of the pivot along the beam, metres.
    pub offset_forward_m: f64,
    /// RMS angle noise per sample from hand tremor, radians.
    pub tremor_rad: f64,
    /// Relative change of the angular step per sample (speed variation).
    pub rate_noise: f64,
}

/// The prior of the last prediction.
#[derive(Clone, Copy, Debug, PartialEq)]
struct Prior {
    x: Vector3<f64>,
    p: Matrix3<f64>,
    grad: Vector3<f64>,
    h: f64,
}

/// `[rho, psi, omega]` for the second of two pivot-frame ranges one step `omega` apart:
/// `D2 / D1 = cos(psi - omega) / cos(psi) = cos(omega) + tan(psi) sin(omega)`.
fn solve2(d1: f64, d2: f64, omega: f64) -> Option<Vector3<f64>> {
    let w = omega.abs().max(1e-5);
    let psi = libm::atan((d2 / d1 - libm::cos(w)) / libm::sin(w));
    let rho = d2 * libm::cos(psi);
    (rho > 0.0 && rho.is_finite()).then_some(Vector3::new(rho, psi, w))
}

impl RangeOnly {
    /// A fresh model; `omega0` is the first guess of the angular step per sample, radians
    /// (taken with a 100 % uncertainty, then learned).
    pub fn new(offset_forward_m: f64, tremor_rad: f64, rate_noise: f64, omega0: f64) -> Self {
        RangeOnly {
            x: Vector3::zeros(),
            p: Matrix3::zeros(),
            first: None,
            ready: false,
            omega: omega0,
            omega_var: omega0 * omega0,
            prior: None,
            offset_forward_m,
            tremor_rad,
            rate_noise,
        }
    }

    fn observe(&self, x: &Vector3<f64>) -> Option<(f64, Vector3<f64>)> {
        let (rho, psi) = (x[0], x[1]);
        let c = libm::cos(psi);
        if c < 0.03 {
            return None; // grazing: the plane is nearly edge-on
        }
        let h = rho / c - self.offset_forward_m;
        let slope = rho * libm::sin(psi) / (c * c);
        (h > 0.0).then_some((h, Vector3::new(1.0 / c, slope, 0.0)))
    }
}

impl PlaneModel for RangeOnly {
    fn reset(&mut self) {
        self.first = None;
        self.ready = false;
        self.prior = None;
    }

    fn ready(&self) -> bool {
        self.ready
    }

    fn init(&mut self, _pitch_rad: Option<f64>, z_m: f64, r_m2: f64) {
        let d2 = z_m + self.offset_forward_m;
        let Some((d1, r1)) = self.first else {
            self.first = Some((d2, r_m2));
            return;
        };
        let Some(x) = solve2(d1, d2, self.omega) else {
            self.first = Some((d2, r_m2));
            return;
        };
        // Covariance from the readings' noise and the step's uncertainty (numerical Jacobian),
        // plus the tremor's angle noise on psi.
        let (s1, s2, sw) = (libm::sqrt(r1).max(1e-7), libm::sqrt(r_m2).max(1e-7), libm::sqrt(self.omega_var));
        let mut p = Matrix3::zeros();
        for (a, b, w) in [(d1 + s1, d2, self.omega), (d1, d2 + s2, self.omega), (d1, d2, self.omega + sw)] {
            if let Some(xk) = solve2(a, b, w) {
                let dx = xk - x;
                p += dx * dx.transpose();
            }
        }
        p[(1, 1)] += 2.0 * self.tremor_rad * self.tremor_rad;
        self.x = x;
        self.p = p;
        self.ready = true;
        self.first = None;
    }

    fn predict(&mut self, _pitch_rad: Option<f64>) -> Option<Prediction> {
        let f = Matrix3::new(1.0, 0.0, 0.0, 0.0, 1.0, 1.0, 0.0, 0.0, 1.0);
        let xp = f * self.x;
        let mut pp = f * self.p * f.transpose();
        let q = self.rate_noise * xp[2];
        pp[(2, 2)] += q * q;
        let (h, hv) = self.observe(&xp)?;
        let var = (hv.transpose() * pp * hv)[0] + hv[1] * hv[1] * self.tremor_rad * self.tremor_rad;
        self.prior = Some(Prior { x: xp, p: pp, grad: hv, h });
        Some(Prediction { range_m: h, variance_m2: var })
    }

    fn correct(&mut self, z_m: f64, r_m2: f64) -> f64 {
        let Some(Prior { x: xp, p: pp, grad: hv, h }) = self.prior.take() else { return z_m };
        let r = r_m2 + hv[1] * hv[1] * self.tremor_rad * self.tremor_rad;
        let ph = pp * hv;
        let s = hv.dot(&ph) + r;
        let k = ph / s;
        self.x = xp + k * (z_m - h);
        let p = pp - k * ph.transpose();
        self.p = 0.5 * (p + p.transpose());
        self.omega = self.x[2].abs();
        self.omega_var = self.p[(2, 2)] + (self.rate_noise * self.omega) * (self.rate_noise * self.omega);
        self.observe(&self.x).map_or(z_m, |o| o.0)
    }

    fn coast(&mut self) {
        if let Some(Prior { x: xp, p: pp, .. }) = self.prior.take() {
            self.x = xp;
            self.p = pp;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn two_ranges_and_the_step_give_the_plane() {
        let (rho, psi0, w) = (1.0f64, 0.9f64, 0.02f64);
        let x = solve2(rho / psi0.cos(), rho / (psi0 + w).cos(), w).unwrap();
        assert!((x[0] - rho).abs() < 1e-9, "{x:?}");
        assert!((x[1] - (psi0 + w)).abs() < 1e-9);
    }

    #[test]
    fn predicts_a_steady_pivot_exactly() {
        let (rho, psi0, w) = (1.0f64, 0.7f64, 0.015f64);
        // A first guess of the step 50 % off: the filter learns it.
        let mut m = RangeOnly::new(0.0, 0.0, 0.0, 1.5 * w);
        for i in 0..2 {
            m.init(None, rho / (psi0 + w * i as f64).cos(), 1e-8);
        }
        for i in 2..40 {
            let truth = rho / (psi0 + w * i as f64).cos();
            let p = m.predict(None).unwrap();
            if i > 25 {
                assert!((p.range_m - truth).abs() < 2e-3 * truth, "{i}: {} vs {truth}", p.range_m);
            }
            m.correct(truth, 1e-8);
        }
    }
}
