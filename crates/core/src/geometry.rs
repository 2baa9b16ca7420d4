//! Triangulation geometry of the point-laser / camera range sensor (paper section 2.1).
//!
//! The laser beam and the camera's optical centre are `B` (baseline) apart; the beam is tilted
//! towards the camera by the vergence angle `beta`. The laser return lands on the sensor at a
//! displacement `d` (metres on the sensor, along the epipolar direction, from the principal
//! point). Eq (1) maps `d` to the range `D`; everything else here follows from it.

use core::fmt;

/// Why a sensor design or a geometric query is impossible.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum GeometryError {
    /// A parameter that must be a positive finite number is not.
    NotPositive {
        /// Which parameter.
        name: &'static str,
        /// Its value.
        value: f64,
    },
    /// The vergence is beyond the bound of Eq (4): the return at infinity falls off the sensor.
    VergenceTooLarge {
        /// The configured vergence, radians.
        vergence_rad: f64,
        /// The largest allowed by Eq (4), radians.
        max_rad: f64,
    },
    /// The vergence is negative: the beam diverges from the camera axis.
    NegativeVergence {
        /// The configured vergence, radians.
        vergence_rad: f64,
    },
}

impl fmt::Display for GeometryError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match *self {
            GeometryError::NotPositive { name, value } => {
                write!(f, "{name} must be a positive finite number, got {value}")
            }
            GeometryError::VergenceTooLarge { vergence_rad, max_rad } => write!(
                f,
                "vergence {:.3} deg exceeds the Eq (4) bound atan(h/2f) = {:.3} deg: \
                 the return of far surfaces would fall off the sensor",
                vergence_rad.to_degrees(),
                max_rad.to_degrees()
            ),
            GeometryError::NegativeVergence { vergence_rad } => {
                write!(f, "vergence {:.3} deg is negative", vergence_rad.to_degrees())
            }
        }
    }
}

impl core::error::Error for GeometryError {}

/// Eq (1): range `D` from the displacement `d` of the return on the sensor, for baseline `b`,
/// vergence `beta` and focal length `f` (all SI). The raw formula: it is negative or infinite
/// for displacements the geometry cannot produce; see [`Sensor::range_from_offset`].
pub fn range_eq1(d_m: f64, baseline_m: f64, vergence_rad: f64, focal_m: f64) -> f64 {
    let (s, c) = (libm::sin(vergence_rad), libm::cos(vergence_rad));
    (focal_m * baseline_m * c - d_m * baseline_m * s + d_m * focal_m) / (d_m * c + focal_m * s)
}

/// Inverse of Eq (1): displacement `d` on the sensor for a surface at range `D`.
pub fn offset_eq1_inverse(range_m: f64, baseline_m: f64, vergence_rad: f64, focal_m: f64) -> f64 {
    let (s, c) = (libm::sin(vergence_rad), libm::cos(vergence_rad));
    (focal_m * baseline_m * c - range_m * focal_m * s) / (range_m * c + baseline_m * s - focal_m)
}

/// Eq (2): the largest baseline for which a surface at `min_range_m` still lands on a sensor of
/// width `width_m` (at `d = +h/2`). The bound is tight: Eq (1) at `d = h/2` with this baseline
/// gives exactly `min_range_m`.
pub fn max_baseline_eq2(min_range_m: f64, vergence_rad: f64, focal_m: f64, width_m: f64) -> f64 {
    let (s, c) = (libm::sin(vergence_rad), libm::cos(vergence_rad));
    (min_range_m * (width_m * c + 2.0 * focal_m * s) - width_m * focal_m) / (2.0 * focal_m * c - width_m * s)
}

/// Eq (4): the largest vergence that keeps the return of a surface at infinity (at
/// `d = -f tan(beta)`) on a sensor of width `width_m`.
pub fn max_vergence_eq4(focal_m: f64, width_m: f64) -> f64 {
    libm::atan(width_m / (2.0 * focal_m))
}

/// Eq (6): width of the laser spot on the image plane, metres, for a surface at range `D` whose
/// trace in the epipolar plane makes the angle `slant_rad` (phi) with the baseline, for a laser
/// of full divergence `divergence_rad` (alpha). Assumes zero vergence and a point-like beam
/// waist, as the paper does.
pub fn spot_width_eq6(
    range_m: f64,
    slant_rad: f64,
    divergence_rad: f64,
    baseline_m: f64,
    focal_m: f64,
) -> f64 {
    let ha = divergence_rad / 2.0;
    let t = libm::tan(ha);
    2.0 * focal_m * t
        + focal_m * baseline_m / range_m
            * (1.0 + t * libm::tan(slant_rad))
            * (libm::cos(ha + slant_rad) / libm::cos(ha - slant_rad) - 1.0)
}

/// Description of a triangulation sensor: the quantities of the paper's Figure 2.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Sensor {
    /// Baseline `B` between the laser beam and the camera's optical centre, metres.
    pub baseline_m: f64,
    /// Vergence `beta` of the laser towards the camera axis, radians.
    pub vergence_rad: f64,
    /// Focal length `f`, metres.
    pub focal_m: f64,
    /// Pixel pitch (the paper's d-bar), metres.
    pub pixel_pitch_m: f64,
    /// Number of pixels along the baseline (epipolar) direction.
    pub pixels: u32,
    /// Full divergence `alpha` of the laser beam, radians.
    pub divergence_rad: f64,
}

impl Sensor {
    /// The paper's prototype: B = 80 mm, beta = 11.1 deg, f = 6 mm, a 1024-pixel-wide sensor with
    /// 4.65 um pixels (PointGrey Dragonfly), laser divergence 2 mrad.
    pub const PROTOTYPE: Sensor = Sensor {
        baseline_m: 0.080,
        vergence_rad: 11.1 * core::f64::consts::PI / 180.0,
        focal_m: 0.006,
        pixel_pitch_m: 4.65e-6,
        pixels: 1024,
        divergence_rad: 0.002,
    };

    /// Width `h` of the sensor along the epipolar direction, metres.
    pub fn width_m(&self) -> f64 {
        self.pixel_pitch_m * self.pixels as f64
    }

    /// Check that the design is physically possible: positive dimensions and a vergence within
    /// `0 ..= Eq (4)`.
    pub fn validate(&self) -> Result<(), GeometryError> {
        let positive = [
            ("baseline", self.baseline_m),
            ("focal length", self.focal_m),
            ("pixel pitch", self.pixel_pitch_m),
            ("pixel count", self.pixels as f64),
        ];
        for (name, value) in positive {
            if !(value.is_finite() && value > 0.0) {
                return Err(GeometryError::NotPositive { name, value });
            }
        }
        if !(self.divergence_rad.is_finite() && self.divergence_rad >= 0.0) {
            return Err(GeometryError::NotPositive { name: "laser divergence", value: self.divergence_rad });
        }
        if !self.vergence_rad.is_finite() || self.vergence_rad < 0.0 {
            return Err(GeometryError::NegativeVergence { vergence_rad: self.vergence_rad });
        }
        let max_rad = self.max_vergence_rad();
        if self.vergence_rad > max_rad {
            return Err(GeometryError::VergenceTooLarge { vergence_rad: self.vergence_rad, max_rad });
        }
        Ok(())
    }

    /// Eq (1) for this sensor, restricted to what it can measure: `None` when `d` is off the
    /// sensor (`|d| > h/2`) or would need a range at or beyond infinity.
    pub fn range_from_offset(&self, d_m: f64) -> Option<f64> {
        if !d_m.is_finite() || d_m.abs() > self.width_m() / 2.0 + 1e-15 {
            return None;
        }
        if d_m <= self.offset_at_infinity_m() {
            return None;
        }
        let r = range_eq1(d_m, self.baseline_m, self.vergence_rad, self.focal_m);
        (r.is_finite() && r > 0.0).then_some(r)
    }

    /// Inverse of Eq (1): displacement on the sensor, metres, for a surface at `range_m`. The
    /// result may lie off the sensor for ranges nearer than [`Sensor::nearest_range_m`].
    pub fn offset_from_range(&self, range_m: f64) -> f64 {
        offset_eq1_inverse(range_m, self.baseline_m, self.vergence_rad, self.focal_m)
    }

    /// [`Sensor::offset_from_range`] in pixels from the principal point.
    pub fn offset_px(&self, range_m: f64) -> f64 {
        self.offset_from_range(range_m) / self.pixel_pitch_m
    }

    /// Eq (1) with the displacement in pixels from the principal point.
    pub fn range_from_offset_px(&self, d_px: f64) -> Option<f64> {
        self.range_from_offset(d_px * self.pixel_pitch_m)
    }

    /// Eq (3): the range interval `DeltaD` subtended by one pixel at `range_m`, metres. Computed
    /// exactly as the paper's closed form is derived: the one-pixel finite difference
    /// `|D(d) - D(d + p)|` of Eq (1) at `d = d(D)`.
    pub fn range_step_m(&self, range_m: f64) -> f64 {
        let d = self.offset_from_range(range_m);
        let (b, v, f) = (self.baseline_m, self.vergence_rad, self.focal_m);
        (range_eq1(d, b, v, f) - range_eq1(d + self.pixel_pitch_m, b, v, f)).abs()
    }

    /// Eq (3) in the paper's closed form (`1/DeltaD`, inverted). Equal to
    /// [`Sensor::range_step_m`]; kept to check the paper's algebra.
    pub fn range_step_closed_form_m(&self, range_m: f64) -> f64 {
        let (b, f, p, dd) = (self.baseline_m, self.focal_m, self.pixel_pitch_m, range_m);
        let (s, c) = (libm::sin(self.vergence_rad), libm::cos(self.vergence_rad));
        let num = f * f * s - f * b - b * p * s * c - p * dd * c * c + p * f * c;
        let den = p * (b * s + dd * c - f) * (b * s + dd * c - f);
        (den / num).abs()
    }

    /// Quantisation noise of a whole-pixel reading, `DeltaD / sqrt(12)` (the "high resolution"
    /// hypothesis; the standard deviation of Eq (12)), metres.
    pub fn quantisation_sigma_m(&self, range_m: f64) -> f64 {
        self.range_step_m(range_m) / libm::sqrt(12.0)
    }

    /// Eq (12): observation variance `DeltaD(D)^2 / 12`, square metres.
    pub fn observation_variance_m2(&self, range_m: f64) -> f64 {
        let s = self.range_step_m(range_m);
        s * s / 12.0
    }

    /// Eq (2) for this sensor's vergence, focal length and width.
    pub fn max_baseline_m(&self, min_range_m: f64) -> f64 {
        max_baseline_eq2(min_range_m, self.vergence_rad, self.focal_m, self.width_m())
    }

    /// Eq (4) for this sensor's focal length and width.
    pub fn max_vergence_rad(&self) -> f64 {
        max_vergence_eq4(self.focal_m, self.width_m())
    }

    /// Eq (6) for this sensor: spot width on the image plane, metres.
    pub fn spot_width_m(&self, range_m: f64, slant_rad: f64) -> f64 {
        spot_width_eq6(range_m, slant_rad, self.divergence_rad, self.baseline_m, self.focal_m)
    }

    /// The nearest measurable range: the return at the sensor's edge, `d = +h/2`.
    pub fn nearest_range_m(&self) -> f64 {
        range_eq1(self.width_m() / 2.0, self.baseline_m, self.vergence_rad, self.focal_m)
    }

    /// Where the return of a surface at infinity lands: `d = -f tan(beta)`, metres.
    pub fn offset_at_infinity_m(&self) -> f64 {
        -self.focal_m * libm::tan(self.vergence_rad)
    }
}

/// A calibrated range model: Eq (1) for a (possibly refined) sensor, with the spot position
/// measured from a principal point that may sit `offset_px` off the nominal one.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RangeModel {
    /// The sensor whose baseline, vergence and focal length Eq (1) uses.
    pub sensor: Sensor,
    /// Where `d = 0` falls in measured spot coordinates, pixels.
    pub offset_px: f64,
}

impl RangeModel {
    /// The uncalibrated model of a design.
    pub fn nominal(sensor: Sensor) -> Self {
        RangeModel { sensor, offset_px: 0.0 }
    }

    /// Range for a spot `spot_px` pixels from the nominal principal point, Eq (1); `None` when
    /// that position cannot come from a surface in front of the sensor.
    pub fn range_m(&self, spot_px: f64) -> Option<f64> {
        let d = (spot_px - self.offset_px) * self.sensor.pixel_pitch_m;
        if !d.is_finite() || d <= self.sensor.offset_at_infinity_m() {
            return None;
        }
        let r = range_eq1(d, self.sensor.baseline_m, self.sensor.vergence_rad, self.sensor.focal_m);
        (r.is_finite() && r > 0.0).then_some(r)
    }

    /// Spot position for a range (inverse of [`RangeModel::range_m`]), pixels.
    pub fn spot_px(&self, range_m: f64) -> f64 {
        self.sensor.offset_px(range_m) + self.offset_px
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    const P: Sensor = Sensor::PROTOTYPE;

    fn close(a: f64, b: f64, tol: f64) -> bool {
        (a - b).abs() <= tol
    }

    #[test]
    fn prototype_matches_the_checked_table() {
        // (D m, d px, DeltaD mm, DeltaD/sqrt(12) mm) from NOTES.md.
        let table = [
            (0.5, -45.8, 2.45, 0.71),
            (1.0, -148.5, 9.56, 2.76),
            (2.0, -200.6, 37.51, 10.83),
            (3.0, -218.0, 83.36, 24.06),
            (4.0, -226.8, 146.60, 42.32),
        ];
        for (d, px, step_mm, sigma_mm) in table {
            assert!(close(P.offset_px(d), px, 0.05), "offset at {d}: {}", P.offset_px(d));
            assert!(close(P.range_step_m(d) * 1e3, step_mm, 0.005), "step at {d}");
            assert!(close(P.quantisation_sigma_m(d) * 1e3, sigma_mm, 0.005), "sigma at {d}");
        }
    }

    #[test]
    fn prototype_design_figures() {
        assert!(close(P.max_baseline_m(0.5) * 1e3, 318.9, 0.05));
        assert!(close(range_eq1(0.0, P.baseline_m, P.vergence_rad, P.focal_m), 0.408, 0.0005));
        assert!(close(P.offset_at_infinity_m() * 1e3, -1.177, 0.0005));
        assert!(close(P.offset_at_infinity_m() / P.pixel_pitch_m, -253.1, 0.06));
        assert!(close(P.nearest_range_m(), 0.128, 0.0005));
        assert!(close(P.offset_px(0.5) - P.offset_px(3.0), 172.0, 0.5));
        assert!(P.validate().is_ok());
    }

    #[test]
    fn spot_width_eq6_figures() {
        let px = |m: f64| m / P.pixel_pitch_m;
        assert!(close(P.spot_width_m(1.0, 0.0) * 1e6, 12.0, 0.01));
        assert!(close(px(P.spot_width_m(3.0, 0.0)), 2.58, 0.005));
        assert!(close(px(P.spot_width_m(0.5, 60f64.to_radians())), 1.87, 0.01));
    }

    #[test]
    fn closed_form_eq3_equals_finite_difference_at_3m() {
        // The derivative differs from the finite difference by ~3% at 3 m; the paper's closed
        // form is the finite difference.
        let fd = P.range_step_m(3.0);
        assert!(close(P.range_step_closed_form_m(3.0), fd, 1e-9 * fd));
        let h = 1e-9;
        let deriv = (range_eq1(P.offset_from_range(3.0) + h, P.baseline_m, P.vergence_rad, P.focal_m)
            - range_eq1(P.offset_from_range(3.0), P.baseline_m, P.vergence_rad, P.focal_m))
        .abs()
            / h
            * P.pixel_pitch_m;
        assert!((deriv / fd - 1.0).abs() > 0.02);
    }

    #[test]
    fn impossible_designs_are_rejected() {
        let mut s = P;
        s.vergence_rad = 25f64.to_radians();
        assert!(matches!(s.validate(), Err(GeometryError::VergenceTooLarge { .. })));
        s = P;
        s.baseline_m = -0.01;
        assert!(matches!(s.validate(), Err(GeometryError::NotPositive { name: "baseline", .. })));
        s = P;
        s.focal_m = f64::NAN;
        assert!(s.validate().is_err());
        assert_eq!(P.range_from_offset(P.width_m()), None);
        assert_eq!(P.range_from_offset(P.offset_at_infinity_m() - 1e-6), None);
    }

    /// Random valid designs: baseline 2-300 mm, focal 2-25 mm, 2-10 um pixels, 256-4096 px,
    /// vergence anywhere up to Eq (4).
    fn design() -> impl Strategy<Value = Sensor> {
        (0.002f64..0.3, 0.002f64..0.025, 2e-6f64..10e-6, 256u32..4096, 0.0f64..1.0).prop_map(
            |(b, f, p, n, frac)| {
                let h = p * n as f64;
                Sensor {
                    baseline_m: b,
                    vergence_rad: frac * max_vergence_eq4(f, h),
                    focal_m: f,
                    pixel_pitch_m: p,
                    pixels: n,
                    divergence_rad: 0.002,
                }
            },
        )
    }

    proptest! {
        #[test]
        fn round_trip_range_offset_range(s in design(), range in 0.2f64..10.0) {
            let d = s.offset_from_range(range);
            let back = range_eq1(d, s.baseline_m, s.vergence_rad, s.focal_m);
            prop_assert!((back - range).abs() <= 1e-9 * range, "{range} -> {d} -> {back}");
        }

        #[test]
        fn eq3_is_the_one_pixel_difference_of_eq1(s in design(), range in 0.2f64..10.0) {
            let d = s.offset_from_range(range);
            let fd = (range_eq1(d, s.baseline_m, s.vergence_rad, s.focal_m)
                - range_eq1(d + s.pixel_pitch_m, s.baseline_m, s.vergence_rad, s.focal_m)).abs();
            prop_assert!((s.range_step_m(range) - fd).abs() <= 1e-12 * fd.max(1e-9));
            let cf = s.range_step_closed_form_m(range);
            prop_assert!((cf - fd).abs() <= 1e-6 * fd, "closed form {cf} vs {fd}");
        }

        #[test]
        fn eq2_is_tight(s in design(), dmin in 0.2f64..2.0) {
            let bmax = s.max_baseline_m(dmin);
            prop_assume!(bmax > 1e-4);
            let at_edge = range_eq1(s.width_m() / 2.0, bmax, s.vergence_rad, s.focal_m);
            prop_assert!((at_edge - dmin).abs() <= 1e-9 * dmin);
            // A slightly larger baseline pushes dmin off the sensor.
            let bigger = Sensor { baseline_m: bmax * 1.01, ..s };
            prop_assert!(bigger.offset_from_range(dmin) > s.width_m() / 2.0);
        }
    }
}
