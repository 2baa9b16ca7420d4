//! The calibration file (`calib.json`) written by `vcane calibrate` and read by `vcane range`:
//!
//! ```json
//! {
//!   "image": { "width": 1024, "height": 768 },
//!   "epipolar_line": { "cx": 511.5, "y_at_cx": 383.7, "slope": 0.0178, "inliers": 24, "rms_px": 0.43 },
//!   "range_model": { "baseline_m": 0.08, "vergence_rad": 0.1937, "focal_m": 0.006,
//!                    "pixel_pitch_m": 4.65e-6, "pixels": 1024, "divergence_rad": 0.002,
//!                    "offset_px": 0.0, "fitted": false, "rms_px": null }
//! }
//! ```
//! `range_model.fitted` says whether the model was refined from frames at known distances
//! (otherwise it is the nominal design).

use serde::{Deserialize, Serialize};
use vcane_core::spot::EpipolarLine;
use vcane_core::{RangeModel, Sensor};

/// Image size the calibration holds for.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct ImageSize {
    /// Width, pixels.
    pub width: usize,
    /// Height, pixels.
    pub height: usize,
}

/// The epipolar line.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct LineJson {
    /// Principal point column.
    pub cx: f64,
    /// Row at `cx`.
    pub y_at_cx: f64,
    /// Rows per column.
    pub slope: f64,
    /// RANSAC inliers.
    pub inliers: usize,
    /// RMS perpendicular residual, pixels.
    pub rms_px: f64,
}

/// The range model.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct ModelJson {
    /// Baseline, metres.
    pub baseline_m: f64,
    /// Vergence, radians.
    pub vergence_rad: f64,
    /// Focal length, metres.
    pub focal_m: f64,
    /// Pixel pitch, metres.
    pub pixel_pitch_m: f64,
    /// Pixels along the baseline.
    pub pixels: u32,
    /// Laser divergence, radians.
    pub divergence_rad: f64,
    /// Principal-point offset, pixels.
    pub offset_px: f64,
    /// Refined from frames at known distances.
    pub fitted: bool,
    /// RMS spot residual of the fit, pixels.
    pub rms_px: Option<f64>,
}

/// The whole file.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Calibration {
    /// Image size.
    pub image: ImageSize,
    /// Epipolar line.
    pub epipolar_line: LineJson,
    /// Range model.
    pub range_model: ModelJson,
}

impl Calibration {
    /// The core line.
    pub fn line(&self) -> EpipolarLine {
        EpipolarLine {
            cx: self.epipolar_line.cx,
            y_at_cx: self.epipolar_line.y_at_cx,
            slope: self.epipolar_line.slope,
        }
    }

    /// The core range model.
    pub fn model(&self) -> RangeModel {
        let m = self.range_model;
        RangeModel {
            sensor: Sensor {
                baseline_m: m.baseline_m,
                vergence_rad: m.vergence_rad,
                focal_m: m.focal_m,
                pixel_pitch_m: m.pixel_pitch_m,
                pixels: m.pixels,
                divergence_rad: m.divergence_rad,
            },
            offset_px: m.offset_px,
        }
    }

    /// Build from core types.
    pub fn new(
        size: ImageSize,
        line: LineJson,
        model: RangeModel,
        fitted: bool,
        rms_px: Option<f64>,
    ) -> Self {
        let s = model.sensor;
        Calibration {
            image: size,
            epipolar_line: line,
            range_model: ModelJson {
                baseline_m: s.baseline_m,
                vergence_rad: s.vergence_rad,
                focal_m: s.focal_m,
                pixel_pitch_m: s.pixel_pitch_m,
                pixels: s.pixels,
                divergence_rad: s.divergence_rad,
                offset_px: model.offset_px,
                fitted,
                rms_px,
            },
        }
    }

    /// Read and check a calibration file.
    pub fn read(path: &std::path::Path) -> Result<Calibration, String> {
        let text =
            std::fs::read_to_string(path).map_err(|e| format!("{}: cannot read: {e}", path.display()))?;
        let c: Calibration =
            serde_json::from_str(&text).map_err(|e| format!("{}:{}: {e}", path.display(), e.line()))?;
        c.model().sensor.validate().map_err(|e| format!("{}: range model: {e}", path.display()))?;
        if !(c.epipolar_line.y_at_cx.is_finite() && c.epipolar_line.slope.is_finite()) {
            return Err(format!("{}: epipolar line is not finite", path.display()));
        }
        Ok(c)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn round_trip_and_errors() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("c.json");
        let c = Calibration::new(
            ImageSize { width: 1024, height: 768 },
            LineJson { cx: 511.5, y_at_cx: 383.0, slope: 0.01, inliers: 20, rms_px: 0.3 },
            RangeModel::nominal(Sensor::PROTOTYPE),
            false,
            None,
        );
        crate::write_json_atomic(&p, &c).unwrap();
        assert_eq!(Calibration::read(&p).unwrap(), c);
        std::fs::write(&p, "{\"image\": 3}").unwrap();
        assert!(Calibration::read(&p).unwrap_err().contains("c.json:1"));
    }
}
