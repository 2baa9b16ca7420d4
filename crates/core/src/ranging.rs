//! The per-frame ranging pipeline of the triangulation sensor: detect the return near the
//! calibrated line, turn its position into a range with the calibrated Eq (1), and choose the
//! exposure of the next frame. Fixed-size, allocation-free.

use crate::exposure::{Exposure, ExposureLimits, next_exposure};
use crate::geometry::RangeModel;
use crate::image::GrayView;
use crate::spot::{Detection, EpipolarLine, SpotConfig, SpotDetector};

/// Where ranges may come from: returns outside this interval are not searched for.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RangeWindow {
    /// Nearest plausible range, metres.
    pub min_m: f64,
    /// Farthest plausible range, metres.
    pub max_m: f64,
}

impl Default for RangeWindow {
    fn default() -> Self {
        RangeWindow { min_m: 0.25, max_m: 10.0 }
    }
}

/// One frame's reading.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Reading {
    /// Range, metres, or `None` for no return.
    pub range_m: Option<f64>,
    /// The detection behind it.
    pub detection: Option<Detection>,
    /// The exposure to use for the next frame.
    pub next_exposure: Exposure,
}

/// Frame-to-range pipeline state.
#[derive(Clone, Debug)]
pub struct Ranger {
    detector: SpotDetector,
    line: EpipolarLine,
    model: RangeModel,
    limits: ExposureLimits,
    exposure: Exposure,
}

impl Ranger {
    /// A pipeline for a calibrated device.
    pub fn new(
        cfg: SpotConfig,
        line: EpipolarLine,
        model: RangeModel,
        window: RangeWindow,
        exposure: Exposure,
    ) -> Self {
        let mut detector = SpotDetector::new(cfg);
        let col = |r: f64| line.along_at(model.spot_px(r));
        detector.set_search_columns(col(window.max_m) - 6.0, col(window.min_m) + 6.0);
        Ranger { detector, line, model, limits: ExposureLimits::default(), exposure }
    }

    /// Exposure limits (integration time at most the frame period).
    pub fn set_limits(&mut self, limits: ExposureLimits) {
        self.limits = limits;
    }

    /// The exposure the next frame should be taken with.
    pub fn exposure(&self) -> Exposure {
        self.exposure
    }

    /// Process a frame taken with [`Ranger::exposure`].
    pub fn process(&mut self, img: &GrayView) -> Reading {
        let res = self.detector.detect(img, &self.line);
        self.exposure = next_exposure(self.exposure, &res.stats, &self.limits);
        let range_m = res.detection.and_then(|d| self.model.range_m(d.spot_px));
        Reading {
            range_m,
            detection: res.detection.filter(|_| range_m.is_some()),
            next_exposure: self.exposure,
        }
    }

    /// The detector (for its settings).
    pub fn detector(&self) -> &SpotDetector {
        &self.detector
    }
}

/// On/off modulation: the laser blinks with the frame clock, so `on - off` (clipped at 0)
/// leaves the return and removes steady light. Writes into `out` (same size as the frames).
pub fn difference(on: &GrayView, off: &GrayView, out: &mut [u8]) -> bool {
    if on.width() != off.width() || on.height() != off.height() || out.len() < on.width() * on.height() {
        return false;
    }
    let w = on.width();
    for y in 0..on.height() {
        let (a, b) = (on.row(y), off.row(y));
        for x in 0..w {
            out[y * w + x] = a[x].saturating_sub(b[x]);
        }
    }
    true
}
