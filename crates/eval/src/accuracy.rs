//! The ranging accuracy report (the paper's Figure 3 and more): a simulated, misaligned device
//! self-calibrates its epipolar line from image-wide detections, refines its range model from
//! frames at known distances, then measures walls at distances from 0.5 to 3.5 m. Reported per
//! distance: standard deviation and bias of the range error (against DeltaD/sqrt(12)), and gross
//! errors with the matched-filter detector and with the brightest-pixel reference, on frames of
//! which about a fifth hold a distractor (highlights and lamps, some brighter than the spot).

use crate::error::EvalError;
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::Serialize;
use vcane_core::exposure::{Exposure, ExposureLimits, next_exposure};
use vcane_core::image::GrayView;
use vcane_core::spot::calib::{fit_epipolar_line, fit_range_model};
use vcane_core::spot::{EpipolarLine, SpotConfig, SpotDetector, brightest_pixel};
use vcane_core::{RangeModel, Sensor};
use vcane_sim::camera::{Device, DistractorField, FrameSpec, render};

/// Settings of the report.
#[derive(Clone, Debug)]
pub struct AccuracyConfig {
    /// Distances measured, metres.
    pub distances_m: Vec<f64>,
    /// Frames per distance.
    pub frames: usize,
    /// Probability that a new distractor appears in a frame (they last 1-5 frames).
    pub distractor_rate: f64,
    /// Share of frames with no laser return at all (absorbed, out of range).
    pub no_return_rate: f64,
    /// Seed of the device's misalignment.
    pub device_seed: u64,
    /// Seed of everything else.
    pub seed: u64,
}

impl Default for AccuracyConfig {
    fn default() -> Self {
        AccuracyConfig {
            distances_m: (0..13).map(|i| 0.5 + 0.25 * i as f64).collect(),
            frames: 500,
            distractor_rate: 0.07,
            no_return_rate: 0.02,
            device_seed: 7,
            seed: 1,
        }
    }
}

/// Results at one distance.
#[derive(Clone, Debug, Serialize)]
pub struct DistanceResult {
    /// True range, metres.
    pub range_m: f64,
    /// Frames rendered.
    pub frames: usize,
    /// Frames holding at least one distractor.
    pub frames_with_distractor: usize,
    /// Standard deviation of the range error (gross errors excluded), metres.
    pub std_m: f64,
    /// Mean range error (gross errors excluded), metres.
    pub bias_m: f64,
    /// DeltaD/sqrt(12) of the design at this range, metres.
    pub quantisation_sigma_m: f64,
    /// Gross errors of the detector: off by more than max(5 DeltaD/sqrt(12), 3 cm), or a range
    /// where there was no return.
    pub gross: usize,
    /// Frames with a return where the detector reported none (not gross: not invented).
    pub missed: usize,
    /// Gross errors of the brightest-pixel reference.
    pub gross_reference: usize,
    /// Gross errors on frames with a distractor (detector / reference).
    pub gross_with_distractor: (usize, usize),
}

/// The whole report.
#[derive(Clone, Debug, Serialize)]
pub struct AccuracyReport {
    /// The fitted epipolar line and its residuals.
    pub line: EpipolarLineReport,
    /// RMS spot residual of the range-model fit, pixels.
    pub range_fit_rms_px: f64,
    /// Per distance.
    pub results: Vec<DistanceResult>,
}

/// The self-calibrated line.
#[derive(Clone, Debug, Serialize)]
pub struct EpipolarLineReport {
    /// Row at the principal point's column.
    pub y_at_cx: f64,
    /// Slope, rows per column.
    pub slope: f64,
    /// The true line's row at the principal point's column.
    pub true_y_at_cx: f64,
    /// True slope.
    pub true_slope: f64,
    /// Inliers of the RANSAC fit.
    pub inliers: usize,
    /// Frames searched.
    pub frames: usize,
    /// RMS perpendicular residual, pixels.
    pub rms_px: f64,
}

impl AccuracyReport {
    /// Gross-error rate of the detector over all frames.
    pub fn gross_rate(&self) -> f64 {
        let n: usize = self.results.iter().map(|r| r.frames).sum();
        self.results.iter().map(|r| r.gross).sum::<usize>() as f64 / n.max(1) as f64
    }
    /// Gross-error rate of the reference on frames with a distractor.
    pub fn reference_gross_rate_with_distractor(&self) -> f64 {
        let n: usize = self.results.iter().map(|r| r.frames_with_distractor).sum();
        self.results.iter().map(|r| r.gross_with_distractor.1).sum::<usize>() as f64 / n.max(1) as f64
    }
    /// Gross-error rate of the detector on frames with a distractor.
    pub fn gross_rate_with_distractor(&self) -> f64 {
        let n: usize = self.results.iter().map(|r| r.frames_with_distractor).sum();
        self.results.iter().map(|r| r.gross_with_distractor.0).sum::<usize>() as f64 / n.max(1) as f64
    }
}

/// A wall scene at one distance, as the camera sees it.
struct Wall {
    reflectance: f64,
    incidence: f64,
    ambient: f64,
    gradient: f64,
}

fn spec(range: Option<f64>, wall: &Wall, exposure: Exposure, rows: Option<(usize, usize)>) -> FrameSpec {
    FrameSpec {
        range_m: range,
        reflectance: wall.reflectance,
        incidence_rad: wall.incidence,
        spot_speed_px_s: 0.0,
        ambient_e_per_s: wall.ambient,
        ambient_gradient: wall.gradient,
        distractors: Vec::new(),
        exposure,
        rows,
    }
}

fn random_wall(rng: &mut ChaCha8Rng) -> Wall {
    // Mostly ordinary surfaces, some dark ones that return a weak spot.
    let dark = rng.random::<f64>() < 0.15;
    Wall {
        reflectance: if dark { 0.04 + 0.06 * rng.random::<f64>() } else { 0.15 + 0.75 * rng.random::<f64>() },
        incidence: (50.0 * rng.random::<f64>()).to_radians(),
        ambient: 3e4 + 3e5 * rng.random::<f64>(),
        gradient: 0.8 * (rng.random::<f64>() - 0.5),
    }
}

/// Run the report.
pub fn run(cfg: &AccuracyConfig) -> Result<AccuracyReport, EvalError> {
    let sensor = Sensor::PROTOTYPE;
    let dev = Device::misaligned(sensor, cfg.device_seed);
    let (w, h) = (dev.camera.width, dev.camera.height);
    let (cx, cy) = dev.principal_point();
    let lim = ExposureLimits::default();
    let mut rng = ChaCha8Rng::seed_from_u64(cfg.seed);
    let mut img = vec![0u8; w * h];
    let mut det = SpotDetector::new(SpotConfig::default());
    // 1. Epipolar self-calibration: image-wide search on frames at random distances (with the
    //    distractors of ordinary use).
    let mut field = DistractorField::new(cfg.seed ^ 1, cfg.distractor_rate);
    let true_line = |x: f64| -> f64 {
        let (a, b) = (dev.spot_position(0.6).unwrap(), dev.spot_position(3.0).unwrap());
        a.1 + (b.1 - a.1) * (x - a.0) / (b.0 - a.0)
    };
    let mut pts = Vec::new();
    let cal_frames = 30;
    for i in 0..cal_frames {
        let r = 0.5 + 3.0 * i as f64 / (cal_frames - 1) as f64;
        let wall = random_wall(&mut rng);
        let mut e = Exposure { integration_s: 2e-3, gain: 1.0 };
        // Let the exposure settle on the spot (three frames), as the device would.
        for _ in 0..3 {
            let mut s = spec(Some(r), &wall, e, Some((0, h)));
            s.distractors = field.next(w, h, true_line, 0.0);
            render(&dev, &s, &mut rng, &mut img);
            let view = GrayView::packed(&img, w, h).map_err(|e| EvalError::Frame(e.to_string()))?;
            if let Some(d) = det.detect_anywhere(&view) {
                let line = EpipolarLine::horizontal(w, d.y_px);
                let st = det.detect(&view, &line).stats;
                e = next_exposure(e, &st, &lim);
            }
        }
        let mut s = spec(Some(r), &wall, e, None);
        s.distractors = field.next(w, h, true_line, 0.0);
        render(&dev, &s, &mut rng, &mut img);
        let view = GrayView::packed(&img, w, h).map_err(|e| EvalError::Frame(e.to_string()))?;
        if let Some(d) = det.detect_anywhere(&view) {
            pts.push((d.x_px, d.y_px));
        }
    }
    let fit = fit_epipolar_line(&pts, 1.5, (cx, cy))
        .map_err(|e| EvalError::Calibration { stage: "epipolar", message: e.to_string() })?;
    let line = fit.line;
    // 2. Range model from frames at known distances (median of a few frames each).
    let mut known = Vec::new();
    for i in 0..12 {
        let r = 0.5 + 3.0 * i as f64 / 11.0;
        let wall = Wall { reflectance: 0.5, incidence: 0.1, ambient: 1e5, gradient: 0.0 };
        let mut e = Exposure { integration_s: 2e-3, gain: 1.0 };
        let mut xs = Vec::new();
        det.reset();
        for k in 0..24 {
            let yl = line.y_at(cx).round() as usize;
            let s = spec(Some(r), &wall, e, Some((yl.saturating_sub(40), (yl + 40).min(h))));
            render(&dev, &s, &mut rng, &mut img);
            let view = GrayView::packed(&img, w, h).map_err(|e| EvalError::Frame(e.to_string()))?;
            let res = det.detect(&view, &line);
            e = next_exposure(e, &res.stats, &lim);
            if k >= 4
                && let Some(d) = res.detection
            {
                xs.push(d.spot_px);
            }
        }
        if xs.len() >= 4 {
            // Trimmed mean: the middle half.
            xs.sort_by(f64::total_cmp);
            let q = xs.len() / 4;
            let mid = &xs[q..xs.len() - q];
            known.push((mid.iter().sum::<f64>() / mid.len() as f64, r));
        }
    }
    let rfit = fit_range_model(&known, sensor)
        .map_err(|e| EvalError::Calibration { stage: "range", message: e.to_string() })?;
    let model = rfit.model;
    // 3. Measurements, one thread per distance.
    let results: Vec<Result<DistanceResult, EvalError>> = std::thread::scope(|sc| {
        let handles: Vec<_> = cfg
            .distances_m
            .iter()
            .enumerate()
            .map(|(i, &r)| {
                let dev = &dev;
                sc.spawn(move || measure(dev, &line, &model, r, cfg, cfg.seed.wrapping_add(100 + i as u64)))
            })
            .collect();
        handles
            .into_iter()
            .zip(&cfg.distances_m)
            .map(|(h, &distance_m)| h.join().unwrap_or(Err(EvalError::Worker { distance_m })))
            .collect()
    });
    let results = results.into_iter().collect::<Result<Vec<_>, _>>()?;
    Ok(AccuracyReport {
        line: EpipolarLineReport {
            y_at_cx: line.origin().1,
            slope: line.slope(),
            true_y_at_cx: true_line(cx),
            true_slope: (true_line(cx + 100.0) - true_line(cx)) / 100.0,
            inliers: fit.inliers,
            frames: cal_frames,
            rms_px: fit.rms_px,
        },
        range_fit_rms_px: rfit.rms_px,
        results,
    })
}

/// Search only where ranges from 0.25 m to 10 m land.
pub fn set_columns(det: &mut SpotDetector, model: &RangeModel, line: &EpipolarLine) {
    let c = |r: f64| line.along_at(model.spot_px(r));
    det.set_search_columns(c(10.0) - 6.0, c(0.25) + 6.0);
}

fn measure(
    dev: &Device,
    line: &EpipolarLine,
    model: &RangeModel,
    r: f64,
    cfg: &AccuracyConfig,
    seed: u64,
) -> Result<DistanceResult, EvalError> {
    let (w, h) = (dev.camera.width, dev.camera.height);
    let (cx, _) = dev.principal_point();
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut field = DistractorField::new(seed ^ 7, cfg.distractor_rate);
    let lim = ExposureLimits::default();
    let mut img = vec![0u8; w * h];
    let mut det = SpotDetector::new(SpotConfig::default());
    set_columns(&mut det, model, line);
    let sigma_q = dev.sensor.quantisation_sigma_m(r);
    let gross_tol = (5.0 * sigma_q).max(0.03);
    let yl = line.y_at(cx).round() as usize;
    let rows = Some((yl.saturating_sub(48), (yl + 48).min(h)));
    let mut e = Exposure { integration_s: 5e-3, gain: 1.0 };
    let (mut errs, mut gross, mut missed, mut gross_ref, mut with_d, mut gd, mut gdr) =
        (Vec::new(), 0, 0, 0, 0, 0, 0);
    // A new surface every 50 frames (the same distance, another material and light).
    let mut wall = random_wall(&mut rng);
    let spot_line = |x: f64| line.y_at(x);
    for k in 0..cfg.frames {
        if k % 50 == 0 {
            wall = random_wall(&mut rng);
        }
        let has_return = rng.random::<f64>() >= cfg.no_return_rate;
        let mut s = spec(has_return.then_some(r), &wall, e, rows);
        // Distractors relative to a typical spot brightness at this exposure.
        let spot_e = dev.laser_e_per_s * wall.reflectance / (r * r) / (std::f64::consts::TAU * 1.4);
        s.distractors = field.next(w, h, spot_line, spot_e);
        let distracted = !s.distractors.is_empty();
        render(dev, &s, &mut rng, &mut img);
        let view = GrayView::packed(&img, w, h).map_err(|e| EvalError::Frame(e.to_string()))?;
        let res = det.detect(&view, line);
        e = next_exposure(e, &res.stats, &lim);
        let got = res.detection.and_then(|d| model.range_m(d.spot_px));
        let reference = brightest_pixel(&view, line, 10, 12.0).and_then(|d| model.range_m(d.spot_px));
        // Gross: a range off by more than the tolerance, or a range where there was no return.
        // (A missed return is counted apart: it is reported, as "no return", not invented.)
        let bad = |x: Option<f64>| match (has_return, x) {
            (true, Some(v)) => (v - r).abs() > gross_tol,
            (false, Some(_)) => true,
            (_, None) => false,
        };
        if k < 5 {
            continue; // exposure settling on the first frames of the run
        }
        with_d += distracted as usize;
        missed += (has_return && got.is_none()) as usize;
        if bad(got) {
            gross += 1;
            gd += distracted as usize;
            if std::env::var("VCANE_DEBUG_GROSS").is_ok() {
                eprintln!(
                    "gross at {r} m frame {k}: return {has_return} got {got:?} det {:?} distractors {:?}",
                    res.detection.map(|d| (d.x_px, d.y_px, d.score, d.contrast)),
                    s.distractors
                );
            }
        } else if let Some(v) = got {
            if std::env::var("VCANE_DEBUG_ERR").is_ok() && (v - r).abs() > 2.0 * sigma_q {
                eprintln!(
                    "large error at {r} m frame {k}: {:+.1} mm, refl {:.2} inc {:.0} amb {:.0}, det {:?}, distractors {:?}",
                    (v - r) * 1e3,
                    wall.reflectance,
                    wall.incidence.to_degrees(),
                    wall.ambient,
                    res.detection.map(|d| (d.x_px, d.contrast, d.score)),
                    s.distractors
                );
            }
            errs.push(v - r);
        }
        if bad(reference) {
            gross_ref += 1;
            gdr += distracted as usize;
        }
    }
    let n = errs.len().max(1) as f64;
    let mean = errs.iter().sum::<f64>() / n;
    let var = errs.iter().map(|e| (e - mean) * (e - mean)).sum::<f64>() / (n - 1.0).max(1.0);
    Ok(DistanceResult {
        range_m: r,
        frames: cfg.frames - 5,
        frames_with_distractor: with_d,
        std_m: var.sqrt(),
        bias_m: mean,
        quantisation_sigma_m: sigma_q,
        gross,
        missed,
        gross_reference: gross_ref,
        gross_with_distractor: (gd, gdr),
    })
}
