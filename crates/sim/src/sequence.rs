//! Camera frame sequences of a simulated pivot: the profile's true ranges rendered frame by
//! frame by [`crate::camera`], with the device's own light compensation choosing each frame's
//! exposure (as the firmware would, from the previous frame).

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use vcane_core::exposure::{Exposure, ExposureLimits, next_exposure};
use vcane_core::image::GrayView;
use vcane_core::spot::{EpipolarLine, SpotConfig, SpotDetector};

use crate::camera::{Device, DistractorField, FrameSpec, FrameTruth, render};
use crate::error::SimError;
use crate::profile::{Profile, SimSample};
use crate::scene::Scene;

/// Settings of a sequence.
#[derive(Clone, Debug)]
pub struct SequenceConfig {
    /// The device (design, camera, misalignment).
    pub device: Device,
    /// Ambient electrons per second per pixel behind the filter.
    pub ambient_e_per_s: f64,
    /// Relative ambient change across the image.
    pub ambient_gradient: f64,
    /// New distractors per frame (they last 1-5 frames).
    pub distractor_rate: f64,
    /// Seed of the noise and distractors.
    pub seed: u64,
    /// Rows to render with noise (`None` = all).
    pub rows: Option<(usize, usize)>,
}

/// One rendered frame.
pub struct SimFrame<'a> {
    /// Index in the sequence.
    pub index: usize,
    /// Time, seconds.
    pub t_s: f64,
    /// The 8-bit image, row-major.
    pub image: &'a [u8],
    /// The exposure it was taken with.
    pub exposure: Exposure,
    /// Truth of the spot.
    pub truth: FrameTruth,
    /// True range, `None` for no return.
    pub true_range_m: Option<f64>,
}

/// The true epipolar line of a device (through its returns at 0.6 m and 3 m, spot positions
/// growing towards near ranges), its origin at the principal point's column (row, for a steep
/// line).
pub fn true_line(dev: &Device) -> EpipolarLine {
    let c = dev.principal_point();
    match (dev.spot_position(0.6), dev.spot_position(3.0)) {
        (Some(a), Some(b)) => EpipolarLine::through(a, b, c).reversed(),
        _ => EpipolarLine::horizontal(dev.camera.width, c.1),
    }
}

/// Renders the frames of a profile one at a time (the exposure comes from outside: the device's
/// light compensation).
pub struct FrameRenderer {
    scene: Scene,
    cfg: SequenceConfig,
    rate_hz: f64,
    img: Vec<u8>,
    rng: ChaCha8Rng,
    field: DistractorField,
    line: EpipolarLine,
    last_spot: Option<(f64, f64)>,
}

impl FrameRenderer {
    /// A renderer for frames of `scene` at `rate_hz`.
    pub fn new(scene: &Scene, cfg: &SequenceConfig, rate_hz: f64) -> Self {
        let dev = cfg.device;
        FrameRenderer {
            scene: scene.clone(),
            img: vec![0u8; dev.camera.width * dev.camera.height],
            rng: ChaCha8Rng::seed_from_u64(cfg.seed),
            field: DistractorField::new(cfg.seed, cfg.distractor_rate),
            line: true_line(&dev),
            last_spot: None,
            cfg: cfg.clone(),
            rate_hz,
        }
    }

    /// Render the frame of one sample taken with `exposure`; returns the image and its truth.
    pub fn render(&mut self, s: &SimSample, exposure: Exposure) -> (&[u8], FrameTruth) {
        let dev = &self.cfg.device;
        let (w, h) = (dev.camera.width, dev.camera.height);
        let range = s.true_range_m;
        let seg = s.segment.map(|k| &self.scene.segments[k]);
        let spot = range.and_then(|r| dev.spot_position(r));
        let speed = match (spot, self.last_spot) {
            (Some(a), Some(b)) => (a.0 - b.0).abs() * self.rate_hz,
            _ => 0.0,
        };
        self.last_spot = spot;
        let reflectance = seg.map_or(0.3, |g| g.material.reflectance);
        let spot_e = dev.laser_e_per_s * reflectance / range.map_or(4.0, |r| r * r) / 9.0;
        let line = self.line;
        let spec = FrameSpec {
            range_m: range,
            reflectance,
            incidence_rad: s.incidence_rad.unwrap_or(0.0),
            spot_speed_px_s: speed,
            ambient_e_per_s: self.cfg.ambient_e_per_s * (0.5 + reflectance),
            ambient_gradient: self.cfg.ambient_gradient,
            distractors: self.field.next_along(w, h, &line, spot_e),
            exposure,
            rows: self.cfg.rows,
        };
        let truth = render(dev, &spec, &mut self.rng, &mut self.img);
        (&self.img, truth)
    }
}

/// Render the frames of `profile` (sampled in `scene`) and hand each to `sink`.
pub fn render_sequence<E: From<SimError>>(
    scene: &Scene,
    profile: &Profile,
    cfg: &SequenceConfig,
    rate_hz: f64,
    mut sink: impl FnMut(SimFrame) -> Result<(), E>,
) -> Result<(), E> {
    let dev = cfg.device;
    let (w, h) = (dev.camera.width, dev.camera.height);
    let line = true_line(&dev);
    let mut det = SpotDetector::new(SpotConfig::default());
    let lim = ExposureLimits { max_integration_s: 0.9 / rate_hz, ..ExposureLimits::default() };
    let mut exposure = Exposure { integration_s: 2e-3, gain: 1.0 };
    let mut r = FrameRenderer::new(scene, cfg, rate_hz);
    for s in &profile.samples {
        let (img, truth) = r.render(s, exposure);
        sink(SimFrame {
            index: s.index,
            t_s: s.t_s,
            image: img,
            exposure,
            truth,
            true_range_m: s.true_range_m,
        })?;
        let view = GrayView::packed(img, w, h).map_err(|e| SimError::invalid("camera", e.to_string()))?;
        let res = det.detect(&view, &line);
        exposure = next_exposure(exposure, &res.stats, &lim);
    }
    Ok(())
}

/// Frames of a flat wall at each of `distances_m` (head-on, `frames_each` frames each after the
/// exposure has settled): the calibration set of a device, with the truth to refine its range
/// model. Each frame goes to `sink` with its range.
pub fn render_walls<E: From<SimError>>(
    cfg: &SequenceConfig,
    distances_m: &[f64],
    frames_each: usize,
    mut sink: impl FnMut(SimFrame) -> Result<(), E>,
) -> Result<(), E> {
    let dev = &cfg.device;
    let (w, h) = (dev.camera.width, dev.camera.height);
    let mut img = vec![0u8; w * h];
    let mut rng = ChaCha8Rng::seed_from_u64(cfg.seed);
    let mut field = DistractorField::new(cfg.seed, cfg.distractor_rate);
    let line = true_line(dev);
    let mut det = SpotDetector::new(SpotConfig::default());
    let lim = ExposureLimits::default();
    let mut index = 0;
    for &r in distances_m {
        let mut exposure = Exposure { integration_s: 2e-3, gain: 1.0 };
        for k in 0..frames_each + 4 {
            let spot_e = dev.laser_e_per_s * 0.5 / (r * r) / 9.0;
            let spec = FrameSpec {
                range_m: Some(r),
                reflectance: 0.5,
                incidence_rad: 0.05,
                spot_speed_px_s: 0.0,
                ambient_e_per_s: cfg.ambient_e_per_s,
                ambient_gradient: cfg.ambient_gradient,
                distractors: field.next_along(w, h, &line, spot_e),
                exposure,
                rows: cfg.rows,
            };
            let truth = render(dev, &spec, &mut rng, &mut img);
            if k >= 4 {
                sink(SimFrame {
                    index,
                    t_s: index as f64,
                    image: &img,
                    exposure,
                    truth,
                    true_range_m: Some(r),
                })?;
                index += 1;
            }
            let view =
                GrayView::packed(&img, w, h).map_err(|e| SimError::invalid("camera", e.to_string()))?;
            exposure = next_exposure(exposure, &det.detect(&view, &line).stats, &lim);
        }
    }
    Ok(())
}
