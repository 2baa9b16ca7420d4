//! Calibrating a triangulation device from frames: what `vcane calibrate` and the demo share.
//!
//! 1. **The epipolar line**, at any angle: every frame is searched image-wide twice, along the
//!    rows (each column's brightest pixel, for a line that runs across the image) and down the
//!    columns (each row's, for a line that runs up and down), without assuming where the spot
//!    is; RANSAC and a total-least-squares fit on each set of detections; the fit whose direction
//!    agrees with its search wins (a shallow line from the row search, else a steep one from the
//!    column search).
//! 2. **The range model**, from shots at known distances: each frame at a known distance is
//!    searched along the fitted line, the shots at one distance merged (the trimmed mean of their
//!    positions, its standard error from their spread); the line is oriented so that far returns
//!    sit at smaller positions; the three-parameter form of Eq (1) is fitted (three distances are
//!    enough, more refine it), and the sensor recovered from it with whichever design value is
//!    given ([`vcane_core::spot::calib::sensor_from_moebius`]). Its uncertainty is reported at the
//!    shots and across the working range.
//!
//! A design option that was not given is derived (the pixel count from the frames along the
//! line, the baseline, vergence and focal length from the shots) or the error names it; the
//! prototype's values are used only when asked for.

use vcane_core::RangeModel;
use vcane_core::Sensor;
use vcane_core::image::GrayView;
use vcane_core::spot::calib::{
    Design, FitError, Gauge, LineFit, Moebius, Shot, ShotFit, fit_epipolar_line, fit_shots,
    sensor_from_moebius,
};
use vcane_core::spot::{SpotConfig, SpotDetector};
use vcane_io::calib::{Calibration, ImageSize, LineJson};

/// What is known of the device's design: every field left `None` is derived from the frames
/// and shots, or named in the error when it cannot be.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct DesignGiven {
    /// Baseline, metres.
    pub baseline_m: Option<f64>,
    /// Vergence, radians.
    pub vergence_rad: Option<f64>,
    /// Focal length, metres.
    pub focal_m: Option<f64>,
    /// Pixel pitch, metres.
    pub pixel_pitch_m: Option<f64>,
    /// Pixels along the epipolar line.
    pub pixels: Option<u32>,
    /// Full laser divergence, radians.
    pub divergence_rad: Option<f64>,
}

impl DesignGiven {
    /// Every value of a sensor given.
    pub fn full(s: Sensor) -> Self {
        DesignGiven {
            baseline_m: Some(s.baseline_m),
            vergence_rad: Some(s.vergence_rad),
            focal_m: Some(s.focal_m),
            pixel_pitch_m: Some(s.pixel_pitch_m),
            pixels: Some(s.pixels),
            divergence_rad: Some(s.divergence_rad),
        }
    }

    /// The values not given taken from `s` (an explicit choice: the prototype's, say).
    pub fn or(self, s: Sensor) -> Self {
        let f = DesignGiven::full(s);
        DesignGiven {
            baseline_m: self.baseline_m.or(f.baseline_m),
            vergence_rad: self.vergence_rad.or(f.vergence_rad),
            focal_m: self.focal_m.or(f.focal_m),
            pixel_pitch_m: self.pixel_pitch_m.or(f.pixel_pitch_m),
            pixels: self.pixels.or(f.pixels),
            divergence_rad: self.divergence_rad.or(f.divergence_rad),
        }
    }

    /// The command-line names of the geometry options not given (baseline, vergence, focal
    /// length, pixel pitch).
    pub fn missing(&self) -> Vec<&'static str> {
        let mut m = Vec::new();
        for (given, name) in [
            (self.baseline_m.is_some(), "--baseline-mm"),
            (self.vergence_rad.is_some(), "--vergence-deg"),
            (self.focal_m.is_some(), "--focal-mm"),
            (self.pixel_pitch_m.is_some(), "--pixel-pitch-um"),
        ] {
            if !given {
                m.push(name);
            }
        }
        m
    }
}

/// Why a calibration failed. Each names the frames or shots concerned.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum CalibrationError {
    /// No frames were added.
    #[error("no frames")]
    NoFrames,
    /// A frame of another size than the first.
    #[error("{name}: {width}x{height} frame, the others are {first_w}x{first_h}")]
    FrameSize {
        /// The frame.
        name: String,
        /// Its width.
        width: usize,
        /// Its height.
        height: usize,
        /// The first frame's width.
        first_w: usize,
        /// The first frame's height.
        first_h: usize,
    },
    /// A frame wider (or, for a steep line, taller) than the detector handles.
    #[error("{width}x{height} frames: the detector handles at most {max} pixels along the line")]
    TooLarge {
        /// Width.
        width: usize,
        /// Height.
        height: usize,
        /// The limit.
        max: usize,
    },
    /// No line fits the detections.
    #[error(
        "epipolar line from {rows} detections searching along the rows and {cols} searching down \
         the columns, in {frames} frames: {reason}"
    )]
    Line {
        /// Detections of the row search.
        rows: usize,
        /// Detections of the column search.
        cols: usize,
        /// Frames.
        frames: usize,
        /// Why the fit failed.
        reason: String,
    },
    /// The spot is off the line in more than a third of the frames: it does not stay on one line.
    #[error(
        "the spot stays on one line in only {inliers} of {found} frames where it was found (off \
         the line: {names}): the line is not fixed (the laser or camera moved between frames?)"
    )]
    LineFlips {
        /// Frames on the line.
        inliers: usize,
        /// Frames with a detection.
        found: usize,
        /// Frames off the line.
        names: String,
    },
    /// A shot at a distance where the spot was not found in most frames.
    #[error("no return on the epipolar line in {missing} of {total} frames at {range_m:.3} m ({names})")]
    SpotMissing {
        /// The distance.
        range_m: f64,
        /// Frames without a return.
        missing: usize,
        /// Frames at that distance.
        total: usize,
        /// Their names.
        names: String,
    },
    /// The range model cannot be fitted to the shots.
    #[error("range model from {shots} distances ({names}): {reason}")]
    Range {
        /// Distinct distances.
        shots: usize,
        /// The shots' frames, by distance.
        names: String,
        /// Why.
        reason: String,
    },
    /// A design option is needed and missing.
    #[error("{0}")]
    Design(String),
    /// A frame that cannot be viewed as an image (its size does not match its pixels).
    #[error("a frame: {0}")]
    Frame(#[from] vcane_core::image::ImageError),
    /// The simulated device's frames cannot be rendered.
    #[cfg(feature = "sim")]
    #[error(transparent)]
    Sim(#[from] vcane_sim::SimError),
}

/// One distance of the calibration shots.
#[derive(Clone, Debug, PartialEq)]
pub struct ShotReport {
    /// Hand-measured range, metres.
    pub range_m: f64,
    /// Frames at this distance.
    pub frames: usize,
    /// Frames with a return on the line.
    pub found: usize,
    /// Trimmed-mean spot position, pixels along the line.
    pub spot_px: f64,
    /// Its standard error, pixels.
    pub sigma_px: f64,
    /// The calibrated model's range for `spot_px`, metres.
    pub model_range_m: f64,
    /// The model's standard deviation there, metres.
    pub sigma_m: f64,
}

/// Everything a calibration found.
#[derive(Clone, Debug)]
pub struct Fitted {
    /// What goes in `calib.json`.
    pub calibration: Calibration,
    /// The line fit.
    pub line: LineFit,
    /// Whether the line was found by the search down the columns (a steep line).
    pub column_search: bool,
    /// Frames searched.
    pub frames: usize,
    /// The shots by distance (empty without known distances).
    pub shots: Vec<ShotReport>,
    /// The range fit, when shots were given.
    pub fit: Option<ShotFit>,
    /// What fixed the sensor's free direction.
    pub gauge: Option<Gauge>,
    /// The model's standard deviation across the working range, `(range, sigma)` metres.
    pub sigma_across: Vec<(f64, f64)>,
    /// Notes and warnings (assumed values, extrapolation, disagreeing design values, frames
    /// off the line).
    pub notes: Vec<String>,
}

impl Fitted {
    /// The calibrated range model.
    pub fn model(&self) -> RangeModel {
        self.calibration.model()
    }
}

struct FrameRec {
    name: String,
    range_m: Option<f64>,
    rows: Option<(f64, f64)>,
    cols: Option<(f64, f64)>,
    data: Option<Vec<u8>>,
}

/// Collects frames and their image-wide detections.
pub struct Calibrator {
    det: SpotDetector,
    size: Option<(usize, usize)>,
    frames: Vec<FrameRec>,
}

impl Default for Calibrator {
    fn default() -> Self {
        Self::new()
    }
}

/// The frames at one distance: the range, the spot positions found (with their frames' names),
/// the frames without a return.
type ByRange<'a> = (f64, Vec<(f64, &'a str)>, Vec<&'a str>);

/// A list of names, shortened after a few.
fn names(v: &[&str]) -> String {
    let mut s = v.iter().take(6).copied().collect::<Vec<_>>().join(", ");
    if v.len() > 6 {
        s += &format!(" and {} more", v.len() - 6);
    }
    s
}

impl Calibrator {
    /// An empty calibrator.
    pub fn new() -> Self {
        Calibrator { det: SpotDetector::new(SpotConfig::default()), size: None, frames: Vec::new() }
    }

    /// Add a frame, at a known range when given. Frames must all have one size.
    pub fn add(&mut self, view: &GrayView, range_m: Option<f64>) -> Result<(), CalibrationError> {
        let name = format!("frame {}", self.frames.len());
        self.add_named(view, range_m, &name)
    }

    /// Add a frame named `name` (in errors), at a known range when given.
    pub fn add_named(
        &mut self,
        view: &GrayView,
        range_m: Option<f64>,
        name: &str,
    ) -> Result<(), CalibrationError> {
        let s = (view.width(), view.height());
        match self.size {
            None => self.size = Some(s),
            Some(z) if z != s => {
                return Err(CalibrationError::FrameSize {
                    name: name.to_string(),
                    width: s.0,
                    height: s.1,
                    first_w: z.0,
                    first_h: z.1,
                });
            }
            _ => {}
        }
        let at = |d: vcane_core::spot::Detection| (d.x_px, d.y_px);
        let rows = if s.0 <= vcane_core::spot::MAX_WIDTH {
            self.det.detect_anywhere_along(view, false).map(at)
        } else {
            None
        };
        // The column search's column is the winning pixel's: locate it to sub-pixel precision
        // across the line too (a steep line is often short: 60 px of travel, where a whole-pixel
        // column would tilt it by half a degree).
        let cols = if s.1 <= vcane_core::spot::MAX_WIDTH {
            self.det
                .detect_anywhere_along(view, true)
                .map(|d| (across_centroid(view, d.x_px, d.y_px), d.y_px))
        } else {
            None
        };
        let data = range_m.map(|_| {
            let mut data = Vec::with_capacity(s.0 * s.1);
            for y in 0..s.1 {
                data.extend_from_slice(view.row(y));
            }
            data
        });
        self.frames.push(FrameRec { name: name.to_string(), range_m, rows, cols, data });
        Ok(())
    }

    /// Fit the line, and the range model when frames at known ranges were given (else the
    /// design, which must then be given whole). `working_m` is the range the device will be
    /// used over (the uncertainty is reported across it, with a warning when the shots do not
    /// span it).
    pub fn finish(
        self,
        design: DesignGiven,
        tol_px: f64,
        working_m: (f64, f64),
    ) -> Result<Fitted, CalibrationError> {
        let (w, h) = self.size.ok_or(CalibrationError::NoFrames)?;
        let centre = ((w as f64 - 1.0) / 2.0, (h as f64 - 1.0) / 2.0);
        let mut notes = Vec::new();
        // 1. The line: the search whose fit agrees with its own direction.
        let rows: Vec<(f64, f64)> = self.frames.iter().filter_map(|f| f.rows).collect();
        let cols: Vec<(f64, f64)> = self.frames.iter().filter_map(|f| f.cols).collect();
        let fr = fit_epipolar_line(&rows, tol_px, centre);
        let fc = fit_epipolar_line(&cols, tol_px, centre);
        let (fit, column_search) = match (fr, fc) {
            (Ok(a), _) if !a.line.is_steep() => (a, false),
            (_, Ok(b)) if b.line.is_steep() => (b, true),
            (Ok(a), Ok(b)) => {
                if a.inliers >= b.inliers {
                    (a, false)
                } else {
                    (b, true)
                }
            }
            (Ok(a), Err(_)) => (a, false),
            (Err(_), Ok(b)) => (b, true),
            (Err(e), Err(_)) => {
                return Err(CalibrationError::Line {
                    rows: rows.len(),
                    cols: cols.len(),
                    frames: self.frames.len(),
                    reason: e.to_string(),
                });
            }
        };
        let max_along = if fit.line.is_steep() { h } else { w };
        if max_along > vcane_core::spot::MAX_WIDTH {
            return Err(CalibrationError::TooLarge { width: w, height: h, max: vcane_core::spot::MAX_WIDTH });
        }
        // Frames whose spot is off the line.
        let mut off = Vec::new();
        let mut found = 0;
        for f in &self.frames {
            if let Some(p) = if column_search { f.cols } else { f.rows } {
                found += 1;
                if fit.line.distance_px(p) > tol_px {
                    off.push(f.name.as_str());
                }
            }
        }
        if 3 * fit.inliers < 2 * found {
            return Err(CalibrationError::LineFlips { inliers: fit.inliers, found, names: names(&off) });
        }
        if !off.is_empty() {
            notes.push(format!(
                "{} of {found} frames have their brightest spot off the line (a highlight, or no return): {}",
                off.len(),
                names(&off)
            ));
        }
        let mut line = fit.line;
        // 2. The pixels along the line: given, or the line's chord across the frame.
        let chord = line.chord_px(w, h).round().max(1.0) as u32;
        let pixels = match design.pixels {
            Some(n) => {
                if (n as f64 - chord as f64).abs() > 0.02 * chord as f64 {
                    notes.push(format!(
                        "--pixels {n} given; the line crosses {chord} pixels of these {w}x{h} frames (cut \
                         frames: the sensor is larger than the frame)"
                    ));
                }
                n
            }
            None => chord,
        };
        // 3. The shots.
        let mut by_range: Vec<ByRange> = Vec::new();
        let mut det = SpotDetector::new(SpotConfig::default());
        for f in &self.frames {
            let (Some(r), Some(data)) = (f.range_m, f.data.as_ref()) else { continue };
            let view = GrayView::packed(data, w, h).expect("stored with its size");
            det.reset();
            let d = det.detect(&view, &line).detection;
            let k = match by_range.iter().position(|k| (k.0 - r).abs() < 1e-9) {
                Some(k) => k,
                None => {
                    by_range.push((r, Vec::new(), Vec::new()));
                    by_range.len() - 1
                }
            };
            match d {
                Some(d) => by_range[k].1.push((d.spot_px, f.name.as_str())),
                None => by_range[k].2.push(f.name.as_str()),
            }
        }
        by_range.sort_by(|a, b| a.0.total_cmp(&b.0));
        let all_names = |by: &[ByRange]| -> String {
            by.iter()
                .map(|(r, a, b)| {
                    let mut v: Vec<&str> = a.iter().map(|x| x.1).chain(b.iter().copied()).collect();
                    v.sort();
                    format!("{r:.3} m: {}", names(&v))
                })
                .collect::<Vec<_>>()
                .join("; ")
        };
        let pitch = match design.pixel_pitch_m {
            Some(p) => p,
            None => {
                if design.focal_m.is_some() {
                    return Err(CalibrationError::Design(
                        "--focal-mm needs --pixel-pitch-um (the focal length in pixels is their ratio)"
                            .into(),
                    ));
                }
                Sensor::PROTOTYPE.pixel_pitch_m
            }
        };
        let divergence = design.divergence_rad.unwrap_or(Sensor::PROTOTYPE.divergence_rad);
        if by_range.is_empty() {
            // The design alone.
            let missing = design.missing();
            if !missing.is_empty() {
                return Err(CalibrationError::Design(format!(
                    "without --distances the range model is the design, and {} {} not given \
                     (give them, or --distances with frames at three known distances, or \
                     --prototype for the paper's values)",
                    missing.join(", "),
                    if missing.len() == 1 { "is" } else { "are" }
                )));
            }
            let sensor = Sensor {
                baseline_m: design.baseline_m.unwrap_or_default(),
                vergence_rad: design.vergence_rad.unwrap_or_default(),
                focal_m: design.focal_m.unwrap_or_default(),
                pixel_pitch_m: pitch,
                pixels,
                divergence_rad: divergence,
            };
            sensor.validate().map_err(|e| CalibrationError::Design(format!("impossible sensor: {e}")))?;
            if design.divergence_rad.is_none() {
                notes.push("laser divergence not given: 2 mrad assumed (Eq 6 spot size only)".into());
            }
            if line.is_steep() || line.spot_px_at(line.along_origin() + 1.0) < 0.0 {
                notes.push(
                    "without known distances the line's sense is a guess (spot positions grow down \
                     the image): give --distances to fix it"
                        .into(),
                );
            }
            let cal = Calibration::new(
                ImageSize { width: w, height: h },
                LineJson::from_line(&line, fit.inliers, fit.rms_px),
                RangeModel::nominal(sensor),
                false,
                None,
            );
            return Ok(Fitted {
                calibration: cal,
                line: LineFit { line, ..fit },
                column_search,
                frames: self.frames.len(),
                shots: Vec::new(),
                fit: None,
                gauge: None,
                sigma_across: Vec::new(),
                notes,
            });
        }
        // A distance where most frames have no return: name them.
        for (r, hit, miss) in &by_range {
            if 2 * hit.len() < hit.len() + miss.len() || hit.is_empty() {
                return Err(CalibrationError::SpotMissing {
                    range_m: *r,
                    missing: miss.len(),
                    total: hit.len() + miss.len(),
                    names: names(miss),
                });
            }
        }
        // Merge each distance: trimmed mean, standard error from the spread.
        let mut assumed_sigma = false;
        let mut shots: Vec<Shot> = by_range
            .iter_mut()
            .map(|(r, hit, _)| {
                let mut xs: Vec<f64> = hit.iter().map(|x| x.0).collect();
                xs.sort_by(f64::total_cmp);
                let q = xs.len() / 4;
                let mid = &xs[q..xs.len() - q];
                let n = mid.len() as f64;
                let mean = mid.iter().sum::<f64>() / n;
                let sigma = if mid.len() >= 2 {
                    let var = mid.iter().map(|x| (x - mean) * (x - mean)).sum::<f64>() / (n - 1.0);
                    (var.sqrt() / n.sqrt()).max(0.05)
                } else {
                    assumed_sigma = true;
                    0.3
                };
                Shot { range_m: *r, spot_px: mean, sigma_px: sigma }
            })
            .collect();
        if assumed_sigma {
            notes.push(
                "a distance with a single frame: its spot error is taken as 0.3 px (more frames per \
                 distance measure it)"
                    .into(),
            );
        }
        // Orient the line: far returns at smaller positions (as Eq 1 has them).
        let (first, last) = (shots[0], shots[shots.len() - 1]);
        if shots.len() >= 2 && last.spot_px > first.spot_px {
            line = line.reversed();
            for s in &mut shots {
                s.spot_px = -s.spot_px;
            }
        }
        let range_err = |reason: String| CalibrationError::Range {
            shots: shots.len(),
            names: all_names(&by_range),
            reason,
        };
        // Two distances: the third parameter from a whole design.
        let fixed = if shots.len() == 2 {
            match (design.baseline_m, design.vergence_rad, design.focal_m) {
                (Some(b), Some(v), Some(f)) => Some(f / v.cos() - b * v.tan()),
                _ => {
                    return Err(range_err(format!(
                        "two distances fix two of Eq (1)'s three parameters: add a third distance, \
                         or give {} for the third",
                        design
                            .missing()
                            .into_iter()
                            .filter(|m| *m != "--pixel-pitch-um")
                            .collect::<Vec<_>>()
                            .join(", ")
                    )));
                }
            }
        } else {
            None
        };
        let sfit = fit_shots(&shots, fixed).map_err(|e| {
            range_err(match e {
                FitError::TooFewPoints { got, .. } => {
                    format!("{got} distances, need at least three (the three parameters of Eq 1)")
                }
                _ => e.to_string(),
            })
        })?;
        let d = Design {
            pixel_pitch_m: pitch,
            pixels,
            divergence_rad: divergence,
            focal_m: design.focal_m,
            baseline_m: design.baseline_m,
            vergence_rad: design.vergence_rad,
        };
        let (model, gauge) = sensor_from_moebius(&sfit.moebius, &d).map_err(|e| range_err(e.to_string()))?;
        model.sensor.validate().map_err(|e| {
            range_err(format!(
                "the fitted sensor ({pixels} pixels along the line) is impossible: {e}; check --pixels \
                 (the sensor's pixels along the line, not the frame's if the frames were cut)"
            ))
        })?;
        if design.pixel_pitch_m.is_none() {
            notes.push(format!(
                "pixel pitch not given: {:.2} um written as the sensor-plane unit (ranges do not depend \
                 on it; the baseline, vergence and focal length below hold for it)",
                pitch * 1e6
            ));
        }
        if design.divergence_rad.is_none() {
            notes.push("laser divergence not given: 2 mrad assumed (Eq 6 spot size only)".into());
        }
        // Given values the gauge did not use: compare them with what the shots imply.
        let s = model.sensor;
        for (given, fitted, name, unit, scale, tol) in [
            (design.focal_m, s.focal_m, "--focal-mm", "mm", 1e3, 0.1),
            (design.baseline_m, s.baseline_m, "--baseline-mm", "mm", 1e3, 0.1),
            (design.vergence_rad, s.vergence_rad, "--vergence-deg", "deg", 180.0 / std::f64::consts::PI, 0.0),
        ] {
            let Some(g) = given else { continue };
            let used = matches!(
                (gauge, name),
                (Gauge::Focal, "--focal-mm")
                    | (Gauge::Baseline, "--baseline-mm")
                    | (Gauge::Vergence, "--vergence-deg")
            );
            if used {
                continue;
            }
            let off = if unit == "deg" {
                (g - fitted).abs() > 1f64.to_radians()
            } else {
                (g - fitted).abs() > tol * g
            };
            notes.push(format!(
                "{}{name} {:.3} given; with {} the shots imply {:.3} {unit}{}",
                if off { "warning: " } else { "" },
                g * scale,
                match gauge {
                    Gauge::Focal => "--focal-mm",
                    Gauge::Baseline => "--baseline-mm",
                    Gauge::Vergence => "--vergence-deg",
                    Gauge::PrincipalPoint => "the principal point",
                },
                fitted * scale,
                if off {
                    " (the design and the shots disagree: a mislabelled shot, or a wrong value?)"
                } else {
                    ""
                }
            ));
        }
        let m = Moebius::of(&model);
        let reports: Vec<ShotReport> = by_range
            .iter()
            .zip(&shots)
            .map(|((r, hit, miss), s)| ShotReport {
                range_m: *r,
                frames: hit.len() + miss.len(),
                found: hit.len(),
                spot_px: s.spot_px,
                sigma_px: s.sigma_px,
                model_range_m: m.range_m(s.spot_px).unwrap_or(f64::NAN),
                sigma_m: sfit.range_sigma_m(*r),
            })
            .collect();
        // Across the working range: 8 log-spaced ranges.
        let (a, b) = working_m;
        let sigma_across: Vec<(f64, f64)> = (0..8)
            .map(|i| {
                let r = a * (b / a).powf(i as f64 / 7.0);
                (r, sfit.range_sigma_m(r))
            })
            .collect();
        let (lo, hi) = sfit.span_m;
        if a < 0.95 * lo || b > 1.05 * hi {
            let worst = sigma_across
                .iter()
                .copied()
                .fold((1.0f64, 0.0f64), |w, x| if x.1 / x.0 > w.1 / w.0 { x } else { w });
            notes.push(format!(
                "warning: the shots span {lo:.2}-{hi:.2} m but the working range is {a:.2}-{b:.2} m: \
                 outside the shots the model is extrapolated (predicted sigma {:.1} mm = {:.2} % at {:.2} m); \
                 add shots near {:.2} m or set --working-range-m",
                worst.1 * 1e3,
                100.0 * worst.1 / worst.0,
                worst.0,
                worst.0
            ));
        }
        let mut cal = Calibration::new(
            ImageSize { width: w, height: h },
            LineJson::from_line(&line, fit.inliers, fit.rms_px),
            model,
            true,
            Some(sfit.rms_px),
        );
        cal.range_model.shots_span_m = Some([lo, hi]);
        cal.range_model.shots = Some(sfit.shots);
        Ok(Fitted {
            calibration: cal,
            line: LineFit { line, ..fit },
            column_search,
            frames: self.frames.len(),
            shots: reports,
            fit: Some(sfit),
            gauge: Some(gauge),
            sigma_across,
            notes,
        })
    }
}

/// Sub-pixel column of a spot found at column `x` (whole) and row `y`: the intensity centroid of
/// its five rows' sums over nine columns, above their lowest.
fn across_centroid(view: &GrayView, x: f64, y: f64) -> f64 {
    let (w, h) = (view.width() as i64, view.height() as i64);
    let (xc, yc) = (x.round() as i64, y.round() as i64);
    let mut cols = Vec::with_capacity(9);
    for c in (xc - 4..=xc + 4).filter(|c| (0..w).contains(c)) {
        let s: f64 = (yc - 2..=yc + 2)
            .filter(|r| (0..h).contains(r))
            .map(|r| view.get(c as usize, r as usize) as f64)
            .sum();
        cols.push((c as f64, s));
    }
    let bg = cols.iter().map(|v| v.1).fold(f64::INFINITY, f64::min);
    let peak = cols.iter().map(|v| v.1).fold(f64::NEG_INFINITY, f64::max);
    let (mut sw, mut swx) = (0.0, 0.0);
    for &(c, s) in &cols {
        let v = s - bg;
        if v > 0.1 * (peak - bg) {
            sw += v;
            swx += v * c;
        }
    }
    if sw > 0.0 { swx / sw } else { x }
}

#[cfg(feature = "sim")]
/// A simulated device, built with a small misalignment, that has calibrated itself on a wall at
/// 13 known distances from 0.5 to 3.5 m (3 frames each): the sequence settings to render its
/// frames, its calibration, and how well the fits went.
pub fn simulated_device(
    seed: u64,
) -> Result<(vcane_sim::sequence::SequenceConfig, Fitted), CalibrationError> {
    use vcane_sim::camera::Device;
    use vcane_sim::sequence::{SequenceConfig, render_walls};
    let device = Device::misaligned(Sensor::PROTOTYPE, 7);
    let cfg = SequenceConfig {
        device,
        ambient_e_per_s: 1e5,
        ambient_gradient: 0.3,
        distractor_rate: 0.05,
        seed,
        rows: None,
    };
    let (w, h) = (device.camera.width, device.camera.height);
    let mut cal = Calibrator::new();
    let distances: Vec<f64> = (0..13).map(|i| 0.5 + 0.25 * i as f64).collect();
    render_walls(&cfg, &distances, 3, |f| cal.add(&GrayView::packed(f.image, w, h)?, f.true_range_m))?;
    let fitted = cal.finish(DesignGiven::full(Sensor::PROTOTYPE), 1.5, (0.5, 3.5))?;
    Ok((cfg, fitted))
}

#[cfg(test)]
mod tests {
    use super::*;
    use vcane_sim::camera::Device;
    use vcane_sim::sequence::{SequenceConfig, render_walls, true_line};

    /// A small webcam design (28 mm baseline, 3 deg, 3.6 mm lens, 3 um pixels, 480 along the line).
    const WEBCAM: Sensor = Sensor {
        baseline_m: 0.028,
        vergence_rad: 3.0 * std::f64::consts::PI / 180.0,
        focal_m: 0.0036,
        pixel_pitch_m: 3e-6,
        pixels: 480,
        divergence_rad: 0.002,
    };

    fn device(roll_deg: f64, w: usize, h: usize) -> SequenceConfig {
        let mut device = Device::misaligned(WEBCAM, 7);
        device.roll_rad += roll_deg.to_radians();
        device.camera.width = w;
        device.camera.height = h;
        SequenceConfig {
            device,
            ambient_e_per_s: 1e5,
            ambient_gradient: 0.3,
            distractor_rate: 0.02,
            seed: 3,
            rows: None,
        }
    }

    fn walls(cfg: &SequenceConfig, d: &[f64], each: usize) -> Vec<(Vec<u8>, f64)> {
        let mut out = Vec::new();
        render_walls(cfg, d, each, |f| {
            out.push((f.image.to_vec(), f.true_range_m.unwrap()));
            Ok::<(), vcane_sim::SimError>(())
        })
        .unwrap();
        out
    }

    fn calibrate(cfg: &SequenceConfig, design: DesignGiven) -> Result<Fitted, CalibrationError> {
        let (w, h) = (cfg.device.camera.width, cfg.device.camera.height);
        let mut cal = Calibrator::new();
        for (i, (img, r)) in walls(cfg, &[0.3, 0.5, 0.7], 4).iter().enumerate() {
            cal.add_named(&GrayView::packed(img, w, h).unwrap(), Some(*r), &format!("f{i}.pgm"))?;
        }
        cal.finish(design, 1.5, (0.2, 0.8))
    }

    /// Vertical (the laser below the camera, 21-pixel strips) and tilted lines, three
    /// distances: the line within 0.5 deg of the truth, every held-out frame from 0.2 to 0.8 m
    /// within 2 % (measured: 0.6 %).
    #[test]
    fn vertical_and_tilted_lines_from_three_distances() {
        for (roll, w, h, design) in [
            (90.0, 21, 480, DesignGiven { pixels: Some(480), baseline_m: Some(0.028), ..Default::default() }),
            (30.0, 640, 480, DesignGiven::default()),
            (
                -60.0,
                480,
                640,
                DesignGiven { focal_m: Some(0.0036), pixel_pitch_m: Some(3e-6), ..Default::default() },
            ),
        ] {
            let cfg = device(roll, w, h);
            let fit = calibrate(&cfg, design).unwrap_or_else(|e| panic!("{roll}: {e}"));
            let truth = true_line(&cfg.device);
            let (a, t) = (fit.line.line.angle_rad().to_degrees(), truth.angle_rad().to_degrees());
            let e = ((a - t) % 360.0 + 540.0) % 360.0 - 180.0;
            assert!(e.abs() < 0.5, "{roll}: line at {a} deg, true {t}");
            assert_eq!(fit.line.line.is_steep(), roll.abs() > 45.0, "{roll}");
            let model = fit.model();
            let sf = fit.fit.unwrap();
            assert_eq!((sf.shots, sf.params), (3, 3));
            // The uncertainty is reported and grows outside the shots.
            assert!(fit.sigma_across.len() == 8 && fit.sigma_across[7].1 > fit.shots[2].sigma_m);
            assert!(fit.notes.iter().any(|n| n.contains("extrapolated")), "{:?}", fit.notes);
            // Held-out frames, another noise seed, ranged as `vcane range` does.
            let test = SequenceConfig { seed: 11, ..cfg.clone() };
            let mut ranger = vcane_core::ranging::Ranger::new(
                SpotConfig::default(),
                fit.calibration.line(),
                model,
                vcane_core::ranging::RangeWindow { min_m: 0.15, max_m: 10.0 },
                vcane_core::exposure::Exposure { integration_s: 5e-3, gain: 1.0 },
            );
            let mut worst = 0.0f64;
            for (img, r) in walls(&test, &[0.2, 0.25, 0.4, 0.6, 0.8], 3) {
                let got = ranger.process(&GrayView::packed(&img, w, h).unwrap()).range_m;
                let got = got.unwrap_or_else(|| panic!("{roll}: no return at {r}"));
                worst = worst.max((got - r).abs() / r);
            }
            eprintln!(
                "roll {roll}: line at {a:.3} deg (true {t:.3}); worst held-out error {:.2} %",
                100.0 * worst
            );
            assert!(worst < 0.02, "{roll}: worst held-out error {:.2} %", 100.0 * worst);
        }
    }

    #[test]
    fn bad_shots_are_named() {
        let cfg = device(90.0, 21, 480);
        let (w, h) = (21, 480);
        let frames = walls(&cfg, &[0.3, 0.5, 0.7], 2);
        let run = |pick: &dyn Fn(usize, f64) -> Option<(Vec<u8>, f64)>, design: DesignGiven| {
            let mut cal = Calibrator::new();
            for (i, (img, r)) in frames.iter().enumerate() {
                if let Some((img, r)) = pick(i, *r).or(Some((img.clone(), *r))).filter(|_| true) {
                    cal.add_named(&GrayView::packed(&img, w, h).unwrap(), Some(r), &format!("f{i}.pgm"))
                        .unwrap();
                }
            }
            match cal.finish(design, 1.5, (0.2, 0.8)) {
                Ok(f) => format!("no error: {:?} {:?}", f.shots, f.notes),
                Err(e) => e.to_string(),
            }
        };
        let none = DesignGiven::default();
        // All labelled at one distance.
        let e = run(&|i, _| Some((frames[i].0.clone(), 0.5)), none);
        assert!(
            e.contains("every shot is at 0.500 m") && e.contains("f0.pgm") && e.contains("f5.pgm"),
            "{e}"
        );
        // Two distances without the design's third parameter.
        let e = run(&|i, r| Some((frames[i].0.clone(), if r > 0.6 { 0.5 } else { r })), none);
        assert!(e.contains("two distances") && e.contains("--baseline-mm"), "{e}");
        // No spot in most frames at one distance (the laser off: a blank frame).
        let blank = vec![frames[0].0[0]; w * h];
        let e = run(&|i, r| (r > 0.6).then(|| (blank.clone(), r)).or(Some((frames[i].0.clone(), r))), none);
        assert!(e.contains("0.700 m") && e.contains("f4.pgm") && e.contains("f5.pgm"), "{e}");
        // Mislabelled: the spot turns back.
        let e = run(&|i, r| Some((frames[i].0.clone(), if (r - 0.5).abs() < 0.01 { 0.9 } else { r })), none);
        assert!(e.contains("turns back") && e.contains("f2.pgm"), "{e}");
        // The line flips: in square frames, half of them from the device with its laser turned
        // beside the camera.
        let (sq, other) = (
            walls(&device(90.0, 480, 480), &[0.3, 0.5, 0.7], 2),
            walls(&device(0.0, 480, 480), &[0.3, 0.5, 0.7], 2),
        );
        let mut cal = Calibrator::new();
        for i in 0..6 {
            let img = if i % 2 == 1 { &other[i].0 } else { &sq[i].0 };
            cal.add_named(&GrayView::packed(img, 480, 480).unwrap(), Some(sq[i].1), &format!("s{i}.pgm"))
                .unwrap();
        }
        let e = cal.finish(none, 1.5, (0.2, 0.8)).unwrap_err().to_string();
        assert!(e.contains("stays on one line in only 3 of 6 frames"), "{e}");
        assert!(
            ["s1.pgm", "s3.pgm", "s5.pgm"].iter().all(|n| e.contains(n))
                || ["s0.pgm", "s2.pgm", "s4.pgm"].iter().all(|n| e.contains(n)),
            "{e}"
        );
        // Only some design options without shots: the missing ones named.
        let mut cal = Calibrator::new();
        cal.add_named(&GrayView::packed(&frames[0].0, w, h).unwrap(), None, "a.pgm").unwrap();
        cal.add_named(&GrayView::packed(&frames[3].0, w, h).unwrap(), None, "b.pgm").unwrap();
        cal.add_named(&GrayView::packed(&frames[5].0, w, h).unwrap(), None, "c.pgm").unwrap();
        let e = cal
            .finish(
                DesignGiven { pixels: Some(480), baseline_m: Some(0.028), ..Default::default() },
                1.5,
                (0.2, 0.8),
            )
            .unwrap_err()
            .to_string();
        assert!(e.contains("--vergence-deg, --focal-mm, --pixel-pitch-um are not given"), "{e}");
    }
}
