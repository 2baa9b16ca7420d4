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
//!
//! The line is held in one of two forms. A line within 45 deg of the rows whose spot positions
//! grow with the column is written as before, `cx`, `y_at_cx`, `slope` (`y = y_at_cx + slope
//! (x - cx)`, positions measured from `(cx, y_at_cx)`); any other line (the laser above or below
//! the camera, a steep tilt, positions growing the other way) as its origin and direction:
//! `"x0": 10.2, "y0": 239.5, "angle_deg": 90.3` (degrees from +x towards +y, image rows down).
//! Both forms are read.

use serde::{Deserialize, Serialize};
use vcane_core::spot::EpipolarLine;
use vcane_core::{RangeModel, Sensor};

use crate::frames::{MAX_FRAME_PIXELS, MAX_FRAME_SIDE_PX};

/// A calibration file that could not be used.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum CalibError {
    /// The file could not be read.
    #[error("{source_name}: cannot read: {message}")]
    Read {
        /// The file.
        source_name: String,
        /// The I/O error.
        message: String,
    },
    /// Not the calibration JSON.
    #[error("{source_name}:{line}: {message}")]
    Json {
        /// The file.
        source_name: String,
        /// 1-based line of the problem.
        line: usize,
        /// What is wrong.
        message: String,
    },
    /// The image size is zero or beyond the frame limits ([`MAX_FRAME_SIDE_PX`] a side,
    /// [`MAX_FRAME_PIXELS`] in all).
    #[error(
        "{source_name}: image size {width}x{height} is not supported: each side must be 1 to \
         {MAX_FRAME_SIDE_PX} pixels and the image at most {MAX_FRAME_PIXELS} pixels"
    )]
    ImageSize {
        /// The file.
        source_name: String,
        /// Width, pixels.
        width: usize,
        /// Height, pixels.
        height: usize,
    },
    /// The range model is not a valid sensor.
    #[error("{source_name}: range model: {message}")]
    RangeModel {
        /// The file.
        source_name: String,
        /// Why.
        message: String,
    },
    /// The epipolar line has a non-finite field.
    #[error("{source_name}: epipolar line is not finite")]
    LineNotFinite {
        /// The file.
        source_name: String,
    },
    /// The epipolar line has neither (or both) of its forms.
    #[error("{source_name}: epipolar_line needs either cx, y_at_cx and slope, or x0, y0 and angle_deg")]
    LineForm {
        /// The file.
        source_name: String,
    },
}

impl ImageSize {
    /// Whether frames of this size are within [`MAX_FRAME_SIDE_PX`] and [`MAX_FRAME_PIXELS`]
    /// (and not empty).
    pub fn is_supported(&self) -> bool {
        let side = |v: usize| (1..=MAX_FRAME_SIDE_PX as usize).contains(&v);
        side(self.width) && side(self.height) && (self.width * self.height) as u64 <= MAX_FRAME_PIXELS
    }
}

/// Image size the calibration holds for.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct ImageSize {
    /// Width, pixels.
    pub width: usize,
    /// Height, pixels.
    pub height: usize,
}

/// The epipolar line, in the slope form (`cx`, `y_at_cx`, `slope`) or the general one (`x0`,
/// `y0`, `angle_deg`).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct LineJson {
    /// Slope form: principal point column.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub cx: Option<f64>,
    /// Slope form: row at `cx`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub y_at_cx: Option<f64>,
    /// Slope form: rows per column.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub slope: Option<f64>,
    /// General form: origin column.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub x0: Option<f64>,
    /// General form: origin row.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub y0: Option<f64>,
    /// General form: direction in which spot positions grow, degrees from +x towards +y.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub angle_deg: Option<f64>,
    /// RANSAC inliers.
    pub inliers: usize,
    /// RMS perpendicular residual, pixels.
    pub rms_px: f64,
}

impl LineJson {
    /// The JSON of a core line: the slope form when it fits (a shallow line, positions growing
    /// with the column), else the general one.
    pub fn from_line(line: &EpipolarLine, inliers: usize, rms_px: f64) -> Self {
        let (x, y) = line.origin();
        let empty = LineJson {
            cx: None,
            y_at_cx: None,
            slope: None,
            x0: None,
            y0: None,
            angle_deg: None,
            inliers,
            rms_px,
        };
        if !line.is_steep() && line.spot_px_at(x + 1.0) > 0.0 {
            LineJson { cx: Some(x), y_at_cx: Some(y), slope: Some(line.slope()), ..empty }
        } else {
            LineJson { x0: Some(x), y0: Some(y), angle_deg: Some(line.angle_rad().to_degrees()), ..empty }
        }
    }

    /// The core line, `None` when the fields hold neither form (or both).
    pub fn line(&self) -> Option<EpipolarLine> {
        match (self.cx, self.y_at_cx, self.slope, self.x0, self.y0, self.angle_deg) {
            (Some(cx), Some(y), Some(s), None, None, None) => Some(EpipolarLine::from_slope(cx, y, s)),
            (None, None, None, Some(x), Some(y), Some(a)) => Some(EpipolarLine::new((x, y), a.to_radians())),
            _ => None,
        }
    }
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
    /// Nearest and farthest calibration shot, metres (files before shots were counted: absent).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub shots_span_m: Option<[f64; 2]>,
    /// Distinct calibration distances.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub shots: Option<usize>,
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
    /// The core line (checked when the file was read; a line in neither form is horizontal
    /// through the image's middle).
    pub fn line(&self) -> EpipolarLine {
        self.epipolar_line.line().unwrap_or_else(|| {
            EpipolarLine::horizontal(self.image.width, (self.image.height as f64 - 1.0) / 2.0)
        })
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
                shots_span_m: None,
                shots: None,
            },
        }
    }

    /// Read and check a calibration file.
    pub fn read(path: &std::path::Path) -> Result<Calibration, CalibError> {
        let name = path.display().to_string();
        let text = std::fs::read_to_string(path)
            .map_err(|e| CalibError::Read { source_name: name.clone(), message: e.to_string() })?;
        Calibration::from_json(&text, &name)
    }

    /// Parse and check a calibration from its JSON text; `source_name` names it in errors.
    pub fn from_json(text: &str, source_name: &str) -> Result<Calibration, CalibError> {
        let source_name = source_name.to_string();
        let c: Calibration = serde_json::from_str(text).map_err(|e| CalibError::Json {
            source_name: source_name.clone(),
            line: e.line(),
            message: e.to_string(),
        })?;
        if !c.image.is_supported() {
            return Err(CalibError::ImageSize { source_name, width: c.image.width, height: c.image.height });
        }
        if let Err(e) = c.model().sensor.validate() {
            return Err(CalibError::RangeModel { source_name, message: e.to_string() });
        }
        let Some(l) = c.epipolar_line.line() else { return Err(CalibError::LineForm { source_name }) };
        if !l.is_finite() {
            return Err(CalibError::LineNotFinite { source_name });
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
            LineJson::from_line(&EpipolarLine::from_slope(511.5, 383.0, 0.01), 20, 0.3),
            RangeModel::nominal(Sensor::PROTOTYPE),
            false,
            None,
        );
        crate::write_json_atomic(&p, &c).unwrap();
        assert_eq!(Calibration::read(&p).unwrap(), c);
        // A vertical line, and a horizontal one whose positions grow to the left: the general form.
        for l in [
            EpipolarLine::new((10.25, 239.5), 91.0f64.to_radians()),
            EpipolarLine::from_slope(511.5, 383.0, 0.01).reversed(),
        ] {
            let c = Calibration { epipolar_line: LineJson::from_line(&l, 20, 0.3), ..c };
            crate::write_json_atomic(&p, &c).unwrap();
            let text = std::fs::read_to_string(&p).unwrap();
            assert!(text.contains("angle_deg") && !text.contains("slope"), "{text}");
            let back = Calibration::read(&p).unwrap().line();
            assert!((back.angle_rad() - l.angle_rad()).abs() < 1e-12 && back.origin() == l.origin());
            assert!((back.spot_px_at(100.0) - l.spot_px_at(100.0)).abs() < 1e-9);
        }
        // A file written before the general form (no shot fields) still reads, the same line.
        let old = r#"{"image":{"width":1024,"height":768},
            "epipolar_line":{"cx":511.5,"y_at_cx":383.7,"slope":0.0178,"inliers":24,"rms_px":0.43},
            "range_model":{"baseline_m":0.08,"vergence_rad":0.1937,"focal_m":0.006,"pixel_pitch_m":4.65e-6,
            "pixels":1024,"divergence_rad":0.002,"offset_px":0.0,"fitted":false,"rms_px":null}}"#;
        let c = Calibration::from_json(old, "old.json").unwrap();
        assert_eq!(c.line(), EpipolarLine::from_slope(511.5, 383.7, 0.0178));
        // Both forms, or half of one: an error naming the file.
        let both = old.replace("\"slope\":0.0178", "\"slope\":0.0178,\"angle_deg\":1.0");
        let e = Calibration::from_json(&both, "both.json").unwrap_err();
        assert!(matches!(e, CalibError::LineForm { .. }) && e.to_string().contains("both.json"), "{e}");
        let half = old.replace("\"slope\":0.0178,", "");
        assert!(matches!(Calibration::from_json(&half, "h.json"), Err(CalibError::LineForm { .. })));
        std::fs::write(&p, "{\"image\": 3}").unwrap();
        assert!(Calibration::read(&p).unwrap_err().to_string().contains("c.json:1"));
    }

    /// A huge image size used to abort the process (a frame buffer of width x height bytes
    /// could not be allocated): it is an error naming the limit now.
    #[test]
    fn huge_or_empty_image_size_is_an_error_naming_the_limit() {
        let good = Calibration::new(
            ImageSize { width: 1024, height: 768 },
            LineJson::from_line(&EpipolarLine::from_slope(511.5, 383.0, 0.01), 20, 0.3),
            RangeModel::nominal(Sensor::PROTOTYPE),
            false,
            None,
        );
        let text = serde_json::to_string(&good).unwrap();
        assert_eq!(Calibration::from_json(&text, "c.json").unwrap(), good);
        let huge = usize::MAX / 2;
        for (w, h) in [(huge, huge), (1 << 20, 768), (1024, 0), (0, 0), (16384, 16384)] {
            let bad = text.replacen("\"width\":1024", &format!("\"width\":{w}"), 1).replacen(
                "\"height\":768",
                &format!("\"height\":{h}"),
                1,
            );
            let e = Calibration::from_json(&bad, "c.json").unwrap_err();
            assert!(
                matches!(e, CalibError::ImageSize { width, height, .. } if (width, height) == (w, h)),
                "{e}"
            );
            let m = e.to_string();
            assert!(m.contains("c.json") && m.contains(&MAX_FRAME_SIDE_PX.to_string()), "{m}");
        }
        // The largest supported sizes pass.
        let ok = text.replacen("\"width\":1024", "\"width\":16384", 1);
        assert!(Calibration::from_json(&ok, "c.json").is_ok());
    }
}
