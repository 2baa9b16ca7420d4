//! Epipolar self-calibration (paper section 2.2.1): image-wide detections at several distances,
//! RANSAC to drop the outliers, then a total-least-squares line fit (perpendicular distances).

use super::EpipolarLine;

/// Result of a line fit.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LineFit {
    /// The fitted line.
    pub line: EpipolarLine,
    /// Points within the inlier tolerance.
    pub inliers: usize,
    /// RMS perpendicular distance of the inliers, pixels.
    pub rms_px: f64,
    /// Largest perpendicular distance of an inlier, pixels.
    pub max_px: f64,
}

/// Why a fit failed.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum FitError {
    /// Fewer points than the fit needs.
    TooFewPoints {
        /// Points given (or inliers found).
        got: usize,
        /// Points needed.
        need: usize,
    },
    /// The points do not spread along a line (all at one place, or the line is vertical).
    Degenerate,
}

impl core::fmt::Display for FitError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match *self {
            FitError::TooFewPoints { got, need } => write!(f, "{got} usable points, need at least {need}"),
            FitError::Degenerate => write!(f, "the points do not spread along a line"),
        }
    }
}

impl core::error::Error for FitError {}

/// A small deterministic generator for RANSAC (xorshift64*).
struct Rng(u64);

impl Rng {
    fn below(&mut self, n: usize) -> usize {
        self.0 ^= self.0 >> 12;
        self.0 ^= self.0 << 25;
        self.0 ^= self.0 >> 27;
        (self.0.wrapping_mul(0x2545_f491_4f6c_dd1d) >> 33) as usize % n
    }
}

/// Total-least-squares line through `points` (those for which `keep` holds): returns
/// `(centroid, unit direction)`.
/// A point and a unit direction.
type Line2 = ((f64, f64), (f64, f64));

fn tls(points: &[(f64, f64)], keep: impl Fn(usize) -> bool) -> Option<Line2> {
    let (mut n, mut mx, mut my) = (0usize, 0.0, 0.0);
    for (i, p) in points.iter().enumerate() {
        if keep(i) {
            n += 1;
            mx += p.0;
            my += p.1;
        }
    }
    if n < 2 {
        return None;
    }
    let (mx, my) = (mx / n as f64, my / n as f64);
    let (mut sxx, mut sxy, mut syy) = (0.0, 0.0, 0.0);
    for (i, p) in points.iter().enumerate() {
        if keep(i) {
            let (dx, dy) = (p.0 - mx, p.1 - my);
            sxx += dx * dx;
            sxy += dx * dy;
            syy += dy * dy;
        }
    }
    // Principal direction of the 2x2 scatter matrix: minimises perpendicular distances.
    let angle = 0.5 * libm::atan2(2.0 * sxy, sxx - syy);
    Some(((mx, my), (libm::cos(angle), libm::sin(angle))))
}

fn dist(p: (f64, f64), c: (f64, f64), d: (f64, f64)) -> f64 {
    ((p.0 - c.0) * d.1 - (p.1 - c.1) * d.0).abs()
}

/// Fit the epipolar line to spot positions `(x, y)` (pixels): RANSAC with `tol_px` inlier
/// tolerance, then total least squares on the inliers. `cx` is the principal point's column.
pub fn fit_epipolar_line(points: &[(f64, f64)], tol_px: f64, cx: f64) -> Result<LineFit, FitError> {
    const NEED: usize = 3;
    if points.len() < NEED {
        return Err(FitError::TooFewPoints { got: points.len(), need: NEED });
    }
    let mut rng = Rng(0x9e37_79b9_7f4a_7c15 ^ points.len() as u64);
    let (mut best_n, mut best) = (0usize, None);
    for _ in 0..200 {
        let (i, j) = (rng.below(points.len()), rng.below(points.len()));
        let (p, q) = (points[i], points[j]);
        let len = libm::hypot(q.0 - p.0, q.1 - p.1);
        if i == j || len < 1.0 {
            continue;
        }
        let d = ((q.0 - p.0) / len, (q.1 - p.1) / len);
        let n = points.iter().filter(|&&r| dist(r, p, d) <= tol_px).count();
        if n > best_n {
            best_n = n;
            best = Some((p, d));
        }
    }
    let Some((p, d)) = best else { return Err(FitError::Degenerate) };
    if best_n < NEED {
        return Err(FitError::TooFewPoints { got: best_n, need: NEED });
    }
    // Refine: TLS on the inliers, then once more on the inliers of the refined line.
    let (mut c, mut dir) = (p, d);
    for _ in 0..2 {
        let (c0, d0) = (c, dir);
        let Some((c1, d1)) = tls(points, |i| dist(points[i], c0, d0) <= tol_px) else {
            return Err(FitError::Degenerate);
        };
        c = c1;
        dir = d1;
    }
    if dir.0.abs() < 1e-6 {
        return Err(FitError::Degenerate);
    }
    let slope = dir.1 / dir.0;
    let (mut n, mut s2, mut mx) = (0usize, 0.0, 0.0f64);
    for &q in points {
        let e = dist(q, c, dir);
        if e <= tol_px {
            n += 1;
            s2 += e * e;
            mx = mx.max(e);
        }
    }
    Ok(LineFit {
        line: EpipolarLine { cx, y_at_cx: c.1 + slope * (cx - c.0), slope },
        inliers: n,
        rms_px: libm::sqrt(s2 / n.max(1) as f64),
        max_px: mx,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ransac_drops_outliers_and_tls_fits_the_line() {
        // y = 380 + 0.02 (x - 511.5), small deterministic noise, and 30 % gross outliers.
        let mut pts = [(0.0, 0.0); 40];
        for (i, p) in pts.iter_mut().enumerate() {
            let x = 100.0 + 20.0 * i as f64;
            let noise = 0.2 * (((i * 37) % 11) as f64 / 5.0 - 1.0);
            *p = (x, 380.0 + 0.02 * (x - 511.5) + noise);
            if i % 3 == 0 {
                p.1 += 50.0 + i as f64;
            }
        }
        let f = fit_epipolar_line(&pts, 1.0, 511.5).unwrap();
        assert_eq!(f.inliers, 26);
        assert!((f.line.slope - 0.02).abs() < 1e-3, "{f:?}");
        assert!((f.line.y_at_cx - 380.0).abs() < 0.1, "{f:?}");
        assert!(f.rms_px < 0.2);
        assert!(matches!(fit_epipolar_line(&pts[..2], 1.0, 0.0), Err(FitError::TooFewPoints { .. })));
        assert!(fit_epipolar_line(&[(5.0, 5.0); 10], 1.0, 0.0).is_err());
    }
}

/// How well a range model fits the frames at known distances.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RangeFit {
    /// The fitted model.
    pub model: crate::geometry::RangeModel,
    /// RMS of the spot-position residuals, pixels.
    pub rms_px: f64,
    /// RMS of the relative range residuals (range error / range).
    pub rms_rel_range: f64,
    /// Points used.
    pub points: usize,
}

/// Refine Eq (1)'s baseline, vergence, focal length and principal-point offset from spot
/// positions at known ranges `(spot_px, range_m)`, by damped Gauss-Newton (Levenberg-Marquardt)
/// on the spot residuals, with a weak pull towards `initial` (the parameters are nearly
/// interchangeable: a baseline error is almost a focal-length error). Needs at least five
/// points at three or more distinct ranges.
pub fn fit_range_model(points: &[(f64, f64)], initial: crate::Sensor) -> Result<RangeFit, FitError> {
    use crate::geometry::{RangeModel, offset_eq1_inverse};
    use nalgebra::{Matrix4, Vector4};
    if points.len() < 5 {
        return Err(FitError::TooFewPoints { got: points.len(), need: 5 });
    }
    let (rmin, rmax) = points.iter().fold((f64::MAX, f64::MIN), |(a, b), p| (a.min(p.1), b.max(p.1)));
    if !(rmax > rmin * 1.2) {
        return Err(FitError::Degenerate);
    }
    let pitch = initial.pixel_pitch_m;
    // Parameters: baseline (m), vergence (rad), focal length (px), offset (px).
    let p0 = Vector4::new(initial.baseline_m, initial.vergence_rad, initial.focal_m / pitch, 0.0);
    let scale = Vector4::new(0.2 * p0[0], 0.05, 0.1 * p0[2], 50.0); // prior spread
    let model = |p: &Vector4<f64>, range: f64| -> f64 {
        offset_eq1_inverse(range, p[0], p[1], p[2] * pitch) / pitch + p[3]
    };
    let cost_and = |p: &Vector4<f64>| -> f64 {
        let mut c = 0.0;
        for &(d, r) in points {
            let e = model(p, r) - d;
            c += e * e;
        }
        for k in 0..4 {
            let e = (p[k] - p0[k]) / scale[k] * 0.01;
            c += e * e;
        }
        c
    };
    let mut p = p0;
    let mut lambda = 1e-3;
    let mut cost = cost_and(&p);
    for _ in 0..100 {
        let mut jtj = Matrix4::zeros();
        let mut jtr = Vector4::zeros();
        for &(d, r) in points {
            let e = model(&p, r) - d;
            let mut j = Vector4::zeros();
            for k in 0..4 {
                let h = 1e-6 * (p[k].abs() + 1e-3);
                let mut pp = p;
                pp[k] += h;
                let mut pm = p;
                pm[k] -= h;
                j[k] = (model(&pp, r) - model(&pm, r)) / (2.0 * h);
            }
            jtj += j * j.transpose();
            jtr += j * e;
        }
        for k in 0..4 {
            let w = 0.01 / scale[k];
            jtj[(k, k)] += w * w;
            jtr[k] += w * w * (p[k] - p0[k]);
        }
        let mut damped = jtj;
        for k in 0..4 {
            damped[(k, k)] *= 1.0 + lambda;
        }
        let Some(step) = damped.lu().solve(&(-jtr)) else { return Err(FitError::Degenerate) };
        let trial = p + step;
        let c = cost_and(&trial);
        if c < cost {
            p = trial;
            lambda = (lambda * 0.3).max(1e-9);
            let converged = (cost - c) < 1e-12 * (1.0 + cost);
            cost = c;
            if converged {
                break;
            }
        } else {
            lambda *= 10.0;
            if lambda > 1e9 {
                break;
            }
        }
    }
    let sensor = crate::Sensor { baseline_m: p[0], vergence_rad: p[1], focal_m: p[2] * pitch, ..initial };
    let fitted = RangeModel { sensor, offset_px: p[3] };
    let (mut s2, mut sr) = (0.0, 0.0);
    for &(d, r) in points {
        let e = model(&p, r) - d;
        s2 += e * e;
        let er = fitted.range_m(d).map_or(1.0, |x| (x - r) / r);
        sr += er * er;
    }
    let n = points.len() as f64;
    Ok(RangeFit {
        model: fitted,
        rms_px: libm::sqrt(s2 / n),
        rms_rel_range: libm::sqrt(sr / n),
        points: points.len(),
    })
}

#[cfg(test)]
mod range_tests {
    use super::*;
    use crate::geometry::RangeModel;

    #[test]
    fn refines_a_misassembled_sensor() {
        // The real device: vergence 0.3 deg off, baseline 2 mm long, principal point 3 px off.
        let nominal = crate::Sensor::PROTOTYPE;
        let real = RangeModel {
            sensor: crate::Sensor {
                vergence_rad: nominal.vergence_rad + 0.3f64.to_radians(),
                baseline_m: nominal.baseline_m + 0.002,
                ..nominal
            },
            offset_px: 3.0,
        };
        let mut pts = [(0.0, 0.0); 12];
        for (i, p) in pts.iter_mut().enumerate() {
            let r = 0.5 + 0.25 * i as f64;
            *p = (real.spot_px(r), r);
        }
        // Nominal model: biased by percents.
        let nom = RangeModel::nominal(nominal);
        let bias = (nom.range_m(real.spot_px(3.0)).unwrap() - 3.0).abs() / 3.0;
        assert!(bias > 0.01, "{bias}");
        let fit = fit_range_model(&pts, nominal).unwrap();
        for r in [0.6, 1.7, 3.3] {
            let got = fit.model.range_m(real.spot_px(r)).unwrap();
            assert!((got - r).abs() < 1e-3 * r, "{r}: {got}");
        }
        assert!(fit.rms_px < 0.01, "{fit:?}");
        assert!(fit_range_model(&pts[..4], nominal).is_err());
    }
}
