//! The paper's filter model (Eq 9-11): state `[D_{n-2}, D_{n-1}, D_n]`, no knowledge of the
//! angular step.

use nalgebra::{Matrix3, Vector3};

use super::{PlaneModel, Prediction};

/// Eq (10): the gamma-free planar state update.
pub fn eq10(x: &Vector3<f64>) -> Option<Vector3<f64>> {
    let g = x[1] / x[0] + x[1] / x[2] - x[2] / x[1];
    let next = x[2] / g;
    (g > 0.0 && next.is_finite()).then(|| Vector3::new(x[1], x[2], next))
}

/// Analytic Jacobian of [`eq10`].
pub fn eq10_jacobian(x: &Vector3<f64>) -> Matrix3<f64> {
    let (x1, x2, x3) = (x[0], x[1], x[2]);
    let g = x2 / x1 + x2 / x3 - x3 / x2;
    let g1 = -x2 / (x1 * x1);
    let g2 = 1.0 / x1 + 1.0 / x3 + x3 / (x2 * x2);
    let g3 = -x2 / (x3 * x3) - 1.0 / x2;
    let gg = g * g;
    Matrix3::new(0.0, 1.0, 0.0, 0.0, 0.0, 1.0, -x3 * g1 / gg, -x3 * g2 / gg, 1.0 / g - x3 * g3 / gg)
}

/// [`eq10`] and the last row of [`eq10_jacobian`] at once, with four divisions instead of
/// fourteen (division dominates the per-sample cost).
fn eq10_step(x: &Vector3<f64>) -> Option<(Vector3<f64>, Vector3<f64>)> {
    let (x1, x2, x3) = (x[0], x[1], x[2]);
    let (i1, i2, i3) = (1.0 / x1, 1.0 / x2, 1.0 / x3);
    let g = x2 * i1 + x2 * i3 - x3 * i2;
    let ig = 1.0 / g;
    let next = x3 * ig;
    if !(g > 0.0 && next.is_finite()) {
        return None;
    }
    let g1 = -x2 * i1 * i1;
    let g2 = i1 + i3 + x3 * i2 * i2;
    let g3 = -x2 * i3 * i3 - i2;
    let k = -x3 * ig * ig;
    Some((Vector3::new(x2, x3, next), Vector3::new(k * g1, k * g2, ig + k * g3)))
}

/// EKF on Eq (10) with observation Eq (11), `z = x_3 + w`.
///
/// Ranges are tracked about the pivot: a sensor `offset_forward_m` ahead of the wrist along the
/// beam measures `D - offset`, so the offset is added before Eq (9) applies. Process noise models
/// an angular step that is not quite constant: a relative step uncertainty `step_noise` adds
/// variance `(step_noise * (x3 - x2))^2` to the predicted range.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct GammaFree {
    x: Vector3<f64>,
    p: Matrix3<f64>,
    prior: Option<(Vector3<f64>, Matrix3<f64>)>,
    filled: u8,
    /// Sensor ahead of the pivot, metres.
    pub offset_forward_m: f64,
    /// Relative uncertainty of the angular step (0 = the paper's noiseless update).
    pub step_noise: f64,
}

impl GammaFree {
    /// A fresh model.
    pub fn new(offset_forward_m: f64, step_noise: f64) -> Self {
        GammaFree {
            x: Vector3::zeros(),
            p: Matrix3::zeros(),
            prior: None,
            filled: 0,
            offset_forward_m,
            step_noise,
        }
    }
}

impl PlaneModel for GammaFree {
    fn reset(&mut self) {
        self.filled = 0;
        self.prior = None;
    }

    fn ready(&self) -> bool {
        self.filled >= 3
    }

    fn init(&mut self, _pitch_rad: Option<f64>, z_m: f64, r_m2: f64) {
        let z = z_m + self.offset_forward_m;
        self.x = Vector3::new(self.x[1], self.x[2], z);
        let mut p = Matrix3::zeros();
        p[(0, 0)] = self.p[(1, 1)];
        p[(1, 1)] = self.p[(2, 2)];
        p[(2, 2)] = r_m2;
        self.p = p;
        self.filled = (self.filled + 1).min(3);
    }

    fn predict(&mut self, _pitch_rad: Option<f64>) -> Option<Prediction> {
        let (xp, j) = eq10_step(&self.x)?;
        // F shifts the state and puts the Jacobian row last: F P F' is P shifted up and left,
        // with the last row and column from that row (cheaper than the dense product).
        let pj = self.p * j;
        let mut pp = Matrix3::zeros();
        for r in 0..2 {
            for c in 0..2 {
                pp[(r, c)] = self.p[(r + 1, c + 1)];
            }
            pp[(r, 2)] = pj[r + 1];
            pp[(2, r)] = pj[r + 1];
        }
        pp[(2, 2)] = j.dot(&pj);
        let q = self.step_noise * (self.x[2] - self.x[1]);
        pp[(2, 2)] += q * q;
        self.prior = Some((xp, pp));
        Some(Prediction { range_m: xp[2] - self.offset_forward_m, variance_m2: pp[(2, 2)], slope_m_rad: 0.0 })
    }

    fn correct(&mut self, z_m: f64, r_m2: f64) -> f64 {
        let Some((xp, pp)) = self.prior.take() else { return z_m };
        let s = pp[(2, 2)] + r_m2;
        let k = pp.column(2) / s;
        let nu = z_m + self.offset_forward_m - xp[2];
        self.x = xp + k * nu;
        // (I - k e3') P, a rank-one update for a scalar observation of the last component.
        let p = pp - k * pp.row(2);
        self.p = 0.5 * (p + p.transpose());
        self.x[2] - self.offset_forward_m
    }

    fn coast(&mut self) {
        if let Some((xp, pp)) = self.prior.take() {
            self.x = xp;
            self.p = pp;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_fast_step_matches_eq10_and_its_jacobian() {
        for x in [Vector3::new(1.0, 1.05, 1.11), Vector3::new(2.3, 2.2, 2.15), Vector3::new(0.8, 0.9, 1.2)] {
            let (next, row) = eq10_step(&x).unwrap();
            assert!((next - eq10(&x).unwrap()).norm() < 1e-12);
            assert!((row - eq10_jacobian(&x).row(2).transpose()).norm() < 1e-9 * row.norm());
        }
        assert!(eq10_step(&Vector3::new(1.0, 2.0, 8.0)).is_none()); // g <= 0: no planar step
    }

    #[test]
    fn jacobian_matches_finite_differences() {
        for x in [Vector3::new(1.0, 1.05, 1.11), Vector3::new(2.3, 2.2, 2.15), Vector3::new(0.8, 0.9, 1.2)] {
            let j = eq10_jacobian(&x);
            for c in 0..3 {
                let h = 1e-6 * x[c];
                let mut xp = x;
                xp[c] += h;
                let mut xm = x;
                xm[c] -= h;
                let d = (eq10(&xp).unwrap() - eq10(&xm).unwrap()) / (2.0 * h);
                for r in 0..3 {
                    assert!((j[(r, c)] - d[r]).abs() < 1e-6 * (1.0 + d[r].abs()), "{r},{c}");
                }
            }
        }
    }

    #[test]
    fn eq10_is_eq9() {
        let x = Vector3::new(1.0, 1.05, 1.11);
        let p = crate::plane::predict_eq9(1.0, 1.05, 1.11).unwrap();
        assert!((eq10(&x).unwrap()[2] - p).abs() < 1e-15);
    }
}
