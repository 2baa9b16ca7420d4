//! Ranging on simulated frames: accuracy (the Figure 3 report at a reduced frame count), light
//! compensation in closed loop with the renderer, and the frames-to-profile pipeline.

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use vcane_core::Sensor;
use vcane_core::exposure::{Exposure, ExposureLimits, next_exposure};
use vcane_core::image::GrayView;
use vcane_core::spot::{SpotConfig, SpotDetector};
use vcane_eval::accuracy::{AccuracyConfig, run};
use vcane_sim::camera::{Device, FrameSpec, render};
use vcane_sim::sequence::true_line;

#[test]
fn accuracy_meets_the_targets_with_distractors() {
    let cfg = AccuracyConfig { frames: 200, ..Default::default() };
    let r = run(&cfg).unwrap();
    let frames: usize = r.results.iter().map(|d| d.frames).sum();
    let with_d: usize = r.results.iter().map(|d| d.frames_with_distractor).sum();
    let share = with_d as f64 / frames as f64;
    assert!((0.12..0.35).contains(&share), "distractors in {share} of frames");
    assert!(r.gross_rate() < 0.005, "gross errors {}", r.gross_rate());
    // The brightest-pixel reference is much worse on frames with a distractor.
    assert!(r.reference_gross_rate_with_distractor() > 0.1, "{}", r.reference_gross_rate_with_distractor());
    for d in &r.results {
        assert!(
            d.std_m < 0.4 * d.quantisation_sigma_m,
            "{} m: std {} vs {}",
            d.range_m,
            d.std_m,
            d.quantisation_sigma_m
        );
        assert!(d.bias_m.abs() < 0.002 * d.range_m, "{} m: bias {}", d.range_m, d.bias_m);
    }
    // Self-calibration finds the misaligned device's line.
    assert!((r.line.y_at_cx - r.line.true_y_at_cx).abs() < 0.5, "{:?}", r.line);
}

/// Frames of a wall at 1.5 m under `ambient`; returns the band maximum and N1 after each frame.
fn closed_loop(start: Exposure, ambient: impl Fn(usize) -> f64, n: usize) -> Vec<(u8, u32, Exposure)> {
    let dev = Device::misaligned(Sensor::PROTOTYPE, 3);
    let line = true_line(&dev);
    let (w, h) = (dev.camera.width, dev.camera.height);
    let mut img = vec![0u8; w * h];
    let mut rng = ChaCha8Rng::seed_from_u64(5);
    let mut det = SpotDetector::new(SpotConfig::default());
    let lim = ExposureLimits::default();
    let mut e = start;
    let yl = line.origin().1.round() as usize;
    let mut out = Vec::new();
    for k in 0..n {
        let spec = FrameSpec {
            range_m: Some(1.5),
            reflectance: 0.5,
            incidence_rad: 0.1,
            spot_speed_px_s: 0.0,
            ambient_e_per_s: ambient(k),
            ambient_gradient: 0.2,
            distractors: vec![],
            exposure: e,
            rows: Some((yl - 30, yl + 30)),
        };
        render(&dev, &spec, &mut rng, &mut img);
        let res = det.detect(&GrayView::packed(&img, w, h).unwrap(), &line);
        out.push((res.stats.max, res.stats.n1, e));
        e = next_exposure(e, &res.stats, &lim);
    }
    out
}

#[test]
fn light_compensation_recovers_and_stays_stable() {
    // Badly over-exposed (50 ms) and badly under-exposed (20 us) starts.
    for start in [Exposure { integration_s: 0.05, gain: 4.0 }, Exposure { integration_s: 20e-6, gain: 1.0 }] {
        let run = closed_loop(start, |_| 1e5, 12);
        let settled = run
            .iter()
            .position(|&(max, n1, _)| n1 == 0 && max as f64 >= vcane_core::exposure::HOLD_FROM)
            .expect("settles");
        assert!(settled <= 5, "from {start:?}: settled after {settled} frames: {run:?}");
        for &(max, n1, _) in &run[settled..] {
            assert!(n1 < 10 && max >= 110, "{run:?}");
        }
    }
    // Ambient light rising tenfold and falling back: the spot stays exposed, not saturated.
    let run = closed_loop(
        Exposure { integration_s: 2e-3, gain: 1.0 },
        |k| if (10..20).contains(&k) { 1e6 } else { 1e5 },
        30,
    );
    for (k, &(max, n1, _)) in run.iter().enumerate().skip(6) {
        assert!(max >= 110 && n1 < 40, "frame {k}: {run:?}");
    }
}
