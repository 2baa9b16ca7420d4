//! Calibrating a triangulation device from frames: what `vcane calibrate` and the demo share.
//! Frames at different distances give the epipolar line (image-wide search, RANSAC, TLS); frames
//! at known distances also give the range model (a trimmed mean of the spot position at each
//! distance, then the least-squares fit of Eq 1).

use vcane_core::RangeModel;
use vcane_core::Sensor;
use vcane_core::image::GrayView;
use vcane_core::spot::calib::{LineFit, RangeFit, fit_epipolar_line, fit_range_model};
use vcane_core::spot::{SpotConfig, SpotDetector};
use vcane_io::calib::{Calibration, ImageSize, LineJson};

/// A calibration with the line fit and, when frames at known ranges were given, the range fit.
pub type Fitted = (Calibration, LineFit, Option<RangeFit>);

/// Collects detections frame by frame.
pub struct Calibrator {
    det: SpotDetector,
    points: Vec<(f64, f64)>,
    known: Vec<(f64, Vec<f64>)>, // range -> spot positions (found with the fitted line)
    size: Option<(usize, usize)>,
    frames: usize,
    known_frames: Vec<(Vec<u8>, usize, usize, f64)>,
}

impl Default for Calibrator {
    fn default() -> Self {
        Self::new()
    }
}

impl Calibrator {
    /// An empty calibrator.
    pub fn new() -> Self {
        Calibrator {
            det: SpotDetector::new(SpotConfig::default()),
            points: Vec::new(),
            known: Vec::new(),
            size: None,
            frames: 0,
            known_frames: Vec::new(),
        }
    }

    /// Add a frame, at a known range when given. Frames must all have one size.
    pub fn add(&mut self, view: &GrayView, range_m: Option<f64>) -> Result<(), String> {
        let s = (view.width(), view.height());
        match self.size {
            None => self.size = Some(s),
            Some(z) if z != s => {
                return Err(format!("{}x{} frame, the others are {}x{}", s.0, s.1, z.0, z.1));
            }
            _ => {}
        }
        self.frames += 1;
        if let Some(d) = self.det.detect_anywhere(view) {
            self.points.push((d.x_px, d.y_px));
        }
        if let Some(r) = range_m {
            let mut data = Vec::with_capacity(s.0 * s.1);
            for y in 0..s.1 {
                data.extend_from_slice(view.row(y));
            }
            self.known_frames.push((data, s.0, s.1, r));
        }
        Ok(())
    }

    /// Fit: the line always; the range model when frames at known ranges were given (else the
    /// nominal `sensor`).
    pub fn finish(
        mut self,
        sensor: Sensor,
        tol_px: f64,
    ) -> Result<(Calibration, LineFit, Option<RangeFit>), String> {
        let (w, h) = self.size.ok_or("no frames")?;
        let cx = (w as f64 - 1.0) / 2.0;
        let fit = fit_epipolar_line(&self.points, tol_px, cx).map_err(|e| {
            format!("epipolar line from {} detections in {} frames: {e}", self.points.len(), self.frames)
        })?;
        let mut model = RangeModel::nominal(sensor);
        let mut rfit = None;
        if !self.known_frames.is_empty() {
            for (data, fw, fh, r) in std::mem::take(&mut self.known_frames) {
                let view = GrayView::packed(&data, fw, fh).map_err(|e| e.to_string())?;
                self.det.reset();
                if let Some(d) = self.det.detect(&view, &fit.line).detection {
                    match self.known.iter_mut().find(|k| (k.0 - r).abs() < 1e-9) {
                        Some(k) => k.1.push(d.spot_px),
                        None => self.known.push((r, vec![d.spot_px])),
                    }
                }
            }
            let pts: Vec<(f64, f64)> = self
                .known
                .iter_mut()
                .map(|(r, xs)| {
                    xs.sort_by(f64::total_cmp);
                    let q = xs.len() / 4;
                    let mid = &xs[q..xs.len() - q];
                    (mid.iter().sum::<f64>() / mid.len() as f64, *r)
                })
                .collect();
            let f = fit_range_model(&pts, sensor)
                .map_err(|e| format!("range model from {} distances: {e}", pts.len()))?;
            model = f.model;
            rfit = Some(f);
        }
        let cal = Calibration::new(
            ImageSize { width: w, height: h },
            LineJson {
                cx,
                y_at_cx: fit.line.y_at_cx,
                slope: fit.line.slope,
                inliers: fit.inliers,
                rms_px: fit.rms_px,
            },
            model,
            rfit.is_some(),
            rfit.map(|f| f.rms_px),
        );
        Ok((cal, fit, rfit))
    }
}

#[cfg(feature = "sim")]
/// A simulated device, built with a small misalignment, that has calibrated itself on a wall at
/// 13 known distances from 0.5 to 3.5 m (3 frames each): the sequence settings to render its
/// frames, its calibration, and how well the fits went.
pub fn simulated_device(seed: u64) -> Result<(vcane_sim::sequence::SequenceConfig, Fitted), String> {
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
    render_walls(&cfg, &distances, 3, |f| {
        let view = GrayView::packed(f.image, w, h).map_err(|e| e.to_string())?;
        cal.add(&view, f.true_range_m)
    })?;
    Ok((cfg, cal.finish(Sensor::PROTOTYPE, 1.5)?))
}
