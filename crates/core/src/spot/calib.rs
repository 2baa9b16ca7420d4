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
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum FitError {
    /// Fewer points than the fit needs.
    TooFewPoints {
        /// Points given (or inliers found).
        got: usize,
        /// Points needed.
        need: usize,
    },
    /// The points do not spread along a line (all at one place).
    Degenerate,
    /// Every shot is at one range: the range model needs shots at different distances.
    OneRange {
        /// The range, metres.
        range_m: f64,
    },
    /// The spot does not move one way along the line as the range grows: between the shots at
    /// these two ranges it turns back (a shot mislabelled, or a spot found off the laser).
    NotMonotonic {
        /// The nearer range, metres.
        near_m: f64,
        /// The farther range, metres.
        far_m: f64,
    },
    /// No sensor of positive vergence (0 to 45 deg) fits the shots together with the given
    /// design value.
    NoSensor {
        /// The design value that fixed the fit (e.g. "--focal-mm").
        given: &'static str,
    },
    /// The shots fit a laser parallel to the camera axis (or diverging): the principal point
    /// cannot fix the scale; a focal length or a baseline must be given.
    NeedsScale,
}

impl core::fmt::Display for FitError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match *self {
            FitError::TooFewPoints { got, need } => write!(f, "{got} usable points, need at least {need}"),
            FitError::Degenerate => write!(f, "the points do not spread along a line"),
            FitError::OneRange { range_m } => {
                write!(f, "every shot is at {range_m:.3} m: need shots at three or more distances")
            }
            FitError::NotMonotonic { near_m, far_m } => write!(
                f,
                "the spot does not move one way along the line with range: it turns back between \
                 {near_m:.3} m and {far_m:.3} m"
            ),
            FitError::NoSensor { given } => {
                write!(f, "no sensor with a vergence of 0 to 45 deg fits the shots with the given {given}")
            }
            FitError::NeedsScale => write!(
                f,
                "the shots fit a laser parallel to the camera axis: the scale is not fixed by the \
                 principal point; give --focal-mm with --pixel-pitch-um, or --baseline-mm"
            ),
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

/// Fit the epipolar line to spot positions `(x, y)` (pixels), at any angle: RANSAC with
/// `tol_px` inlier tolerance, then total least squares on the inliers. `centre` is the principal
/// point `(column, row)`: the line's origin is its foot at the centre's column (a line within
/// 45 deg of the rows, spot positions growing with the column) or row (a steeper line, spot
/// positions growing down the image); [`EpipolarLine::reversed`] turns the sense.
pub fn fit_epipolar_line(
    points: &[(f64, f64)],
    tol_px: f64,
    centre: (f64, f64),
) -> Result<LineFit, FitError> {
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
    let line = if dir.0.abs() >= dir.1.abs() {
        // Shallow: the slope form (exactly as the horizontal layout has always been held).
        let slope = dir.1 / dir.0;
        EpipolarLine::from_slope(centre.0, c.1 + slope * (centre.0 - c.0), slope)
    } else {
        let d = if dir.1 < 0.0 { (-dir.0, -dir.1) } else { dir };
        let k = d.0 / d.1;
        EpipolarLine::new((c.0 + k * (centre.1 - c.1), centre.1), libm::atan2(d.1, d.0))
    };
    let (mut n, mut s2, mut mx) = (0usize, 0.0, 0.0f64);
    for &q in points {
        let e = dist(q, c, dir);
        if e <= tol_px {
            n += 1;
            s2 += e * e;
            mx = mx.max(e);
        }
    }
    Ok(LineFit { line, inliers: n, rms_px: libm::sqrt(s2 / n.max(1) as f64), max_px: mx })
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
        let f = fit_epipolar_line(&pts, 1.0, (511.5, 383.5)).unwrap();
        assert_eq!(f.inliers, 26);
        assert!((f.line.slope() - 0.02).abs() < 1e-3, "{f:?}");
        assert!((f.line.origin().1 - 380.0).abs() < 0.1, "{f:?}");
        assert!(f.rms_px < 0.2);
        assert!(matches!(fit_epipolar_line(&pts[..2], 1.0, (0.0, 0.0)), Err(FitError::TooFewPoints { .. })));
        assert!(fit_epipolar_line(&[(5.0, 5.0); 10], 1.0, (0.0, 0.0)).is_err());
    }

    #[test]
    fn vertical_and_tilted_lines_fit_too() {
        // The same points turned by 90 deg (a vertical line) and by 60 deg, with outliers.
        for turn in [90.0f64, -90.0, 60.0, 120.0, 30.0] {
            let (s, c) = turn.to_radians().sin_cos();
            let mut pts = [(0.0, 0.0); 40];
            for (i, p) in pts.iter_mut().enumerate() {
                let t = -200.0 + 10.0 * i as f64;
                let noise = 0.2 * (((i * 37) % 11) as f64 / 5.0 - 1.0);
                let across = 3.0 + noise + if i % 4 == 0 { 40.0 + i as f64 } else { 0.0 };
                *p = (320.0 + t * c - across * s, 240.0 + t * s + across * c);
            }
            let f = fit_epipolar_line(&pts, 1.0, (320.0, 240.0)).unwrap();
            assert_eq!(f.inliers, 30, "{turn}");
            // The direction, up to its sense.
            let a = f.line.angle_rad().to_degrees();
            let e = ((a - turn) % 180.0 + 540.0) % 180.0;
            assert!(e.min(180.0 - e) < 0.05, "{turn}: {a}");
            assert_eq!(f.line.is_steep(), turn.abs() > 45.0 && turn.abs() < 135.0);
            // The origin is on the line, 3 px off the centre.
            assert!((f.line.distance_px((320.0, 240.0)) - 3.0).abs() < 0.1, "{turn}: {f:?}");
            assert!(f.line.distance_px(f.line.origin()) < 1e-9);
            assert!(f.rms_px < 0.2);
        }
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

/// Eq (1) in its three-parameter (Moebius) form, in spot positions `u` (pixels along the line):
/// `D(u) = d_inf + k / (u - u_inf)`. Every sensor (baseline, vergence, focal length, pixel pitch,
/// principal point) maps to one of these, and the range depends on nothing else: three shots at
/// known distances fix it; the sensor's parameters then follow once one of them is known (the
/// four are interchangeable along one direction).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Moebius {
    /// Where the return of a surface at infinity lands, pixels.
    pub u_inf_px: f64,
    /// Scale, metre-pixels (about focal length in pixels times baseline).
    pub k_m_px: f64,
    /// The range the model tends to far from `u_inf` (the laser origin's offset), metres.
    pub d_inf_m: f64,
}

impl Moebius {
    /// The form of a range model.
    pub fn of(model: &crate::geometry::RangeModel) -> Moebius {
        let s = model.sensor;
        let f_px = s.focal_m / s.pixel_pitch_m;
        let (sn, cs) = (libm::sin(s.vergence_rad), libm::cos(s.vergence_rad));
        Moebius {
            u_inf_px: model.offset_px - f_px * sn / cs,
            k_m_px: f_px * (s.baseline_m - s.focal_m * sn) / (cs * cs),
            d_inf_m: s.focal_m / cs - s.baseline_m * sn / cs,
        }
    }

    /// Range for spot position `u`, `None` at or beyond infinity.
    pub fn range_m(&self, u: f64) -> Option<f64> {
        let r = self.d_inf_m + self.k_m_px / (u - self.u_inf_px);
        (u > self.u_inf_px && r.is_finite() && r > 0.0).then_some(r)
    }

    /// Spot position of a surface at `range_m`.
    pub fn spot_px(&self, range_m: f64) -> f64 {
        self.u_inf_px + self.k_m_px / (range_m - self.d_inf_m)
    }

    /// Derivatives of [`Moebius::spot_px`] by `(u_inf, k, d_inf)`.
    fn spot_grad(&self, range_m: f64) -> [f64; 3] {
        let e = range_m - self.d_inf_m;
        [1.0, 1.0 / e, self.k_m_px / (e * e)]
    }

    /// Derivatives of the range at the spot of a surface at `range_m` by `(u_inf, k, d_inf)`.
    fn range_grad(&self, range_m: f64) -> [f64; 3] {
        let e = range_m - self.d_inf_m;
        [e * e / self.k_m_px, e / self.k_m_px, 1.0]
    }
}

/// One calibration shot: the spot's mean position at a known range.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Shot {
    /// Hand-measured range, metres.
    pub range_m: f64,
    /// Spot position along the line, pixels.
    pub spot_px: f64,
    /// Standard error of `spot_px`, pixels (from the spread of the shot's frames).
    pub sigma_px: f64,
}

/// A range model fitted to shots, with its uncertainty.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ShotFit {
    /// The fitted form.
    pub moebius: Moebius,
    /// Covariance of `(u_inf, k, d_inf)` (zero row and column for a fixed `d_inf`).
    pub cov: [[f64; 3]; 3],
    /// Parameters fitted (3, or 2 with `d_inf` fixed by the design).
    pub params: usize,
    /// Distinct ranges used.
    pub shots: usize,
    /// RMS spot residual, pixels (0 when the shots are as many as the parameters).
    pub rms_px: f64,
    /// Largest relative range residual at a shot.
    pub max_rel_range: f64,
    /// Nearest and farthest shot, metres.
    pub span_m: (f64, f64),
}

impl ShotFit {
    /// Standard deviation of the calibrated range of a surface at `range_m` (the model's
    /// uncertainty, not the frame-to-frame noise), metres.
    pub fn range_sigma_m(&self, range_m: f64) -> f64 {
        let g = self.moebius.range_grad(range_m);
        let mut v = 0.0;
        for i in 0..3 {
            for j in 0..3 {
                v += g[i] * self.cov[i][j] * g[j];
            }
        }
        libm::sqrt(v.max(0.0))
    }
}

/// Fit the three-parameter form of Eq (1) to shots at known ranges (at least three distinct
/// ranges; two when `fixed_d_inf_m` gives the third parameter from the design) by weighted
/// least squares on the spot positions. Shots at one range are merged by the caller.
pub fn fit_shots(shots: &[Shot], fixed_d_inf_m: Option<f64>) -> Result<ShotFit, FitError> {
    use nalgebra::{Matrix3, Vector3};
    let need = if fixed_d_inf_m.is_some() { 2 } else { 3 };
    let n = shots.len();
    let (rmin, rmax) =
        shots.iter().fold((f64::MAX, f64::MIN), |(a, b), s| (a.min(s.range_m), b.max(s.range_m)));
    if n > 0 && !(rmax > rmin * 1.01) {
        return Err(FitError::OneRange { range_m: rmin });
    }
    if n < need {
        return Err(FitError::TooFewPoints { got: n, need });
    }
    // The spot must move one way: positions in range order decrease (the caller orients the
    // line so that far returns sit at smaller positions). Of the pairs out of order, the one
    // whose ranges are closest is named.
    let mut worst: Option<(f64, f64)> = None;
    for a in shots {
        for b in shots {
            if b.range_m > a.range_m && !(b.spot_px < a.spot_px) {
                let closer = worst.is_none_or(|(n, f)| b.range_m - a.range_m < f - n);
                if closer {
                    worst = Some((a.range_m, b.range_m));
                }
            }
        }
    }
    if let Some((near_m, far_m)) = worst {
        return Err(FitError::NotMonotonic { near_m, far_m });
    }
    if shots.iter().any(|s| !(s.sigma_px > 0.0 && s.sigma_px.is_finite() && s.spot_px.is_finite())) {
        return Err(FitError::Degenerate);
    }
    // Linear start: (D - d_inf)(u - u_inf) = k, i.e. D u = u_inf D + d_inf u + (k - d_inf u_inf).
    let mut m = match fixed_d_inf_m {
        None => {
            let (mut a, mut b) = (Matrix3::zeros(), Vector3::zeros());
            for s in shots {
                let row = Vector3::new(s.range_m, s.spot_px, 1.0);
                a += row * row.transpose();
                b += row * (s.range_m * s.spot_px);
            }
            let x = a.lu().solve(&b).ok_or(FitError::Degenerate)?;
            Moebius { u_inf_px: x[0], k_m_px: x[2] + x[1] * x[0], d_inf_m: x[1] }
        }
        Some(d) => {
            // (D - d) u = u_inf (D - d) + k.
            let (mut a, mut b) = (nalgebra::Matrix2::zeros(), nalgebra::Vector2::zeros());
            for s in shots {
                let row = nalgebra::Vector2::new(s.range_m - d, 1.0);
                a += row * row.transpose();
                b += row * ((s.range_m - d) * s.spot_px);
            }
            let x = a.lu().solve(&b).ok_or(FitError::Degenerate)?;
            Moebius { u_inf_px: x[0], k_m_px: x[1], d_inf_m: d }
        }
    };
    let p = need;
    let cost = |m: &Moebius| -> f64 {
        shots
            .iter()
            .map(|s| {
                let e = (m.spot_px(s.range_m) - s.spot_px) / s.sigma_px;
                e * e
            })
            .sum()
    };
    let valid = |m: &Moebius| m.k_m_px > 0.0 && shots.iter().all(|s| s.range_m > m.d_inf_m);
    if !valid(&m) {
        return Err(FitError::Degenerate);
    }
    // Gauss-Newton on the weighted spot residuals, step halving to stay valid and descend.
    let normal = |m: &Moebius| -> (Matrix3<f64>, Vector3<f64>) {
        let (mut jtj, mut jtr) = (Matrix3::zeros(), Vector3::zeros());
        for s in shots {
            let g = m.spot_grad(s.range_m);
            let mut j = Vector3::new(g[0], g[1], g[2]) / s.sigma_px;
            if p == 2 {
                j[2] = 0.0;
            }
            let e = (m.spot_px(s.range_m) - s.spot_px) / s.sigma_px;
            jtj += j * j.transpose();
            jtr += j * e;
        }
        if p == 2 {
            jtj[(2, 2)] = 1.0;
        }
        (jtj, jtr)
    };
    let mut c = cost(&m);
    for _ in 0..100 {
        let (jtj, jtr) = normal(&m);
        let Some(step) = jtj.lu().solve(&(-jtr)) else { break };
        let mut t = 1.0;
        let mut improved = false;
        while t > 1e-6 {
            let trial = Moebius {
                u_inf_px: m.u_inf_px + t * step[0],
                k_m_px: m.k_m_px + t * step[1],
                d_inf_m: m.d_inf_m + t * step[2],
            };
            let ct = cost(&trial);
            if valid(&trial) && ct <= c {
                let done = c - ct <= 1e-14 * (1.0 + c);
                m = trial;
                c = ct;
                improved = !done;
                break;
            }
            t *= 0.5;
        }
        if !improved {
            break;
        }
    }
    let (jtj, _) = normal(&m);
    let inv = jtj.try_inverse().ok_or(FitError::Degenerate)?;
    // With more shots than parameters, scale by the residuals when they exceed the stated errors.
    let scale = if n > p { (c / (n - p) as f64).max(1.0) } else { 1.0 };
    let mut cov = [[0.0; 3]; 3];
    for (i, row) in cov.iter_mut().enumerate().take(p) {
        for (j, v) in row.iter_mut().enumerate().take(p) {
            *v = inv[(i, j)] * scale;
        }
    }
    let (mut s2, mut worst) = (0.0, 0.0f64);
    for s in shots {
        let e = m.spot_px(s.range_m) - s.spot_px;
        s2 += e * e;
        let er = m.range_m(s.spot_px).map_or(1.0, |r| ((r - s.range_m) / s.range_m).abs());
        worst = worst.max(er);
    }
    Ok(ShotFit {
        moebius: m,
        cov,
        params: p,
        shots: n,
        rms_px: libm::sqrt(s2 / n as f64),
        max_rel_range: worst,
        span_m: (rmin, rmax),
    })
}

/// What the design gives about a sensor whose range model was fitted to shots: the pixel pitch
/// (the unit of the sensor plane), the pixel count along the line, the laser divergence, and
/// whichever of focal length, baseline and vergence are known.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Design {
    /// Pixel pitch, metres.
    pub pixel_pitch_m: f64,
    /// Pixels along the epipolar line.
    pub pixels: u32,
    /// Full laser divergence, radians.
    pub divergence_rad: f64,
    /// Focal length, metres, when known.
    pub focal_m: Option<f64>,
    /// Baseline, metres, when known.
    pub baseline_m: Option<f64>,
    /// Vergence, radians, when known.
    pub vergence_rad: Option<f64>,
}

/// Which known quantity fixed the sensor's free direction.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Gauge {
    /// The given focal length.
    Focal,
    /// The given baseline.
    Baseline,
    /// The given vergence.
    Vergence,
    /// The principal point at the line's origin (nothing else given).
    PrincipalPoint,
}

/// Bisection for the root of a continuous `f` with a sign change on `[a, b]`.
fn bisect(f: impl Fn(f64) -> f64, mut a: f64, mut b: f64) -> Option<f64> {
    let (mut fa, fb) = (f(a), f(b));
    if !(fa.is_finite() && fb.is_finite()) || fa * fb > 0.0 {
        return None;
    }
    for _ in 0..200 {
        let m = 0.5 * (a + b);
        let fm = f(m);
        if (fm < 0.0) == (fa < 0.0) {
            a = m;
            fa = fm;
        } else {
            b = m;
        }
        if b - a < 1e-15 {
            break;
        }
    }
    Some(0.5 * (a + b))
}

/// A sensor (baseline, vergence, focal length, principal-point offset) whose Eq (1) is the
/// fitted form `m`, with its free direction fixed by the first of the design's focal length,
/// baseline and vergence that is known, else by putting the principal point at the line's
/// origin. The range it gives is `m`'s whichever way the direction is fixed.
pub fn sensor_from_moebius(
    m: &Moebius,
    design: &Design,
) -> Result<(crate::geometry::RangeModel, Gauge), FitError> {
    use crate::geometry::RangeModel;
    let p = design.pixel_pitch_m;
    let (ui, k, di) = (m.u_inf_px, m.k_m_px, m.d_inf_m);
    let top = core::f64::consts::FRAC_PI_4;
    // (focal px, vergence, baseline m, offset px)
    let (f_px, beta, gauge) = if let Some(f_m) = design.focal_m {
        let f_px = f_m / p;
        // cos b (f - (k / F) sin b) = d_inf.
        let g = |b: f64| libm::cos(b) * (f_m - k / f_px * libm::sin(b)) - di;
        let beta = bisect(g, 0.0, top).ok_or(FitError::NoSensor { given: "--focal-mm" })?;
        (f_px, beta, Gauge::Focal)
    } else if let Some(b_m) = design.baseline_m {
        // k p = cos b (d_inf + B tan b)(B - d_inf tan b).
        let g = |b: f64| {
            let t = libm::tan(b);
            libm::cos(b) * (di + b_m * t) * (b_m - di * t) - k * p
        };
        let beta = bisect(g, 0.0, top).ok_or(FitError::NoSensor { given: "--baseline-mm" })?;
        let f_px = k / (b_m - libm::tan(beta) * di);
        (f_px, beta, Gauge::Baseline)
    } else if let Some(beta) = design.vergence_rad {
        let (s, c) = (libm::sin(beta), libm::cos(beta));
        let f_px = if s < 1e-9 {
            di / p
        } else {
            // (p c^2 / s) F^2 - (d_inf / t) F - k c^2 = 0.
            let (qa, qb, qc) = (p * c * c / s, -di * c / s, -k * c * c);
            (-qb + libm::sqrt(qb * qb - 4.0 * qa * qc)) / (2.0 * qa)
        };
        if !(f_px > 0.0) {
            return Err(FitError::NoSensor { given: "--vergence-deg" });
        }
        (f_px, beta, Gauge::Vergence)
    } else {
        // The principal point at the origin: F tan b = -u_inf, and
        // -p u_inf cos^2 b / sin b + k sin^2 b / u_inf = d_inf.
        if !(ui < -0.5) {
            return Err(FitError::NeedsScale);
        }
        let g = |b: f64| {
            let (s, c) = (libm::sin(b), libm::cos(b));
            -p * ui * c * c / s + k * s * s / ui - di
        };
        let beta = bisect(g, 1e-9, top).ok_or(FitError::NeedsScale)?;
        (-ui / libm::tan(beta), beta, Gauge::PrincipalPoint)
    };
    let (s, c) = (libm::sin(beta), libm::cos(beta));
    let focal_m = f_px * p;
    let baseline_m = k * c * c / f_px + focal_m * s;
    let offset_px = ui + f_px * s / c;
    let sensor = crate::Sensor {
        baseline_m,
        vergence_rad: beta,
        focal_m,
        pixel_pitch_m: p,
        pixels: design.pixels,
        divergence_rad: design.divergence_rad,
    };
    if !(baseline_m > 0.0 && focal_m > 0.0 && offset_px.is_finite()) {
        return Err(FitError::NoSensor {
            given: match gauge {
                Gauge::Focal => "--focal-mm",
                Gauge::Baseline => "--baseline-mm",
                Gauge::Vergence => "--vergence-deg",
                Gauge::PrincipalPoint => "principal point",
            },
        });
    }
    Ok((RangeModel { sensor, offset_px }, gauge))
}

#[cfg(test)]
mod shot_tests {
    use super::*;
    use crate::geometry::RangeModel;

    fn shots(model: &RangeModel, ranges: &[f64], sigma: f64) -> [Shot; 8] {
        let mut out = [Shot { range_m: 0.0, spot_px: 0.0, sigma_px: sigma }; 8];
        for (o, &r) in out.iter_mut().zip(ranges) {
            *o = Shot { range_m: r, spot_px: model.spot_px(r), sigma_px: sigma };
        }
        out
    }

    #[test]
    fn the_moebius_form_is_eq1() {
        let m = RangeModel { sensor: crate::Sensor::PROTOTYPE, offset_px: 4.0 };
        let f = Moebius::of(&m);
        assert!((f.u_inf_px - (4.0 - 253.1)).abs() < 0.06, "{f:?}");
        for r in [0.3, 0.5, 1.0, 3.0, 8.0] {
            assert!((f.spot_px(r) - m.spot_px(r)).abs() < 1e-9, "{r}");
            assert!((f.range_m(m.spot_px(r)).unwrap() - r).abs() < 1e-9 * r, "{r}");
        }
    }

    #[test]
    fn three_shots_give_the_range_and_each_gauge_gives_the_same_ranges() {
        // A small webcam design: 28 mm baseline, 3 deg vergence, 480 px at 3 um, 3.6 mm lens.
        let real = RangeModel {
            sensor: crate::Sensor {
                baseline_m: 0.028,
                vergence_rad: 3f64.to_radians(),
                focal_m: 0.0036,
                pixel_pitch_m: 3e-6,
                pixels: 480,
                divergence_rad: 0.002,
            },
            offset_px: 2.5,
        };
        let s = shots(&real, &[0.3, 0.5, 0.7], 0.1);
        let fit = fit_shots(&s[..3], None).unwrap();
        assert_eq!(fit.params, 3);
        assert!(fit.rms_px < 1e-6, "{fit:?}");
        for r in [0.2, 0.4, 0.8, 2.0] {
            let got = fit.moebius.range_m(real.spot_px(r)).unwrap();
            assert!((got - r).abs() < 1e-6 * r, "{r}: {got}");
        }
        // The uncertainty grows away from the shots.
        let (a, b) = (fit.range_sigma_m(0.5), fit.range_sigma_m(3.0));
        assert!(a > 0.0 && b > 20.0 * a, "{a} {b}");
        let design = Design {
            pixel_pitch_m: 3e-6,
            pixels: 480,
            divergence_rad: 0.002,
            focal_m: None,
            baseline_m: None,
            vergence_rad: None,
        };
        let cases = [
            (Design { focal_m: Some(0.0036), ..design }, Gauge::Focal),
            (Design { baseline_m: Some(0.028), ..design }, Gauge::Baseline),
            (Design { vergence_rad: Some(3f64.to_radians()), ..design }, Gauge::Vergence),
        ];
        for (d, g) in cases {
            let (model, gauge) = sensor_from_moebius(&fit.moebius, &d).unwrap();
            assert_eq!(gauge, g);
            // Given the true value of one, the others come back.
            let t = real.sensor;
            assert!((model.sensor.baseline_m - t.baseline_m).abs() < 1e-6, "{g:?} {model:?}");
            assert!((model.sensor.vergence_rad - t.vergence_rad).abs() < 1e-6, "{g:?} {model:?}");
            assert!((model.sensor.focal_m - t.focal_m).abs() < 1e-8, "{g:?} {model:?}");
            assert!((model.offset_px - 2.5).abs() < 1e-4, "{g:?} {model:?}");
        }
        // Nothing given: another sensor, the same ranges.
        let (model, gauge) = sensor_from_moebius(&fit.moebius, &design).unwrap();
        assert_eq!(gauge, Gauge::PrincipalPoint);
        assert!(model.offset_px.abs() < 1e-9);
        for r in [0.25, 0.6, 1.5, 5.0] {
            let got = model.range_m(real.spot_px(r)).unwrap();
            assert!((got - r).abs() < 1e-6 * r, "{r}: {got}");
        }
    }

    #[test]
    fn bad_shots_are_refused() {
        let real = RangeModel::nominal(crate::Sensor::PROTOTYPE);
        let s = shots(&real, &[0.5, 0.5, 0.5], 0.1);
        assert!(matches!(fit_shots(&s[..3], None), Err(FitError::OneRange { .. })));
        let s = shots(&real, &[0.5, 1.0], 0.1);
        assert!(matches!(fit_shots(&s[..2], None), Err(FitError::TooFewPoints { got: 2, need: 3 })));
        // Two shots with the third parameter from the design.
        let d = Moebius::of(&real).d_inf_m;
        let fit = fit_shots(&s[..2], Some(d)).unwrap();
        assert!((fit.moebius.range_m(real.spot_px(2.0)).unwrap() - 2.0).abs() < 1e-6);
        // A shot out of order: the spot turns back.
        let mut s = shots(&real, &[0.5, 1.0, 1.5, 2.0], 0.1);
        s.swap(1, 2);
        s[1].range_m = 1.0;
        s[2].range_m = 1.5;
        assert!(matches!(fit_shots(&s[..4], None), Err(FitError::NotMonotonic { near_m, far_m })
            if (near_m, far_m) == (1.0, 1.5)));
    }
}
