//! Laser-return detection on a 1024x768 frame: `cargo bench -p vcane-core --bench spot`.
//! Targets (ranging issue): at least 50,000 frames per second (20 us) with a known epipolar
//! line; under 2 ms for the image-wide search of self-calibration; the brightest-pixel
//! reference for comparison.

use criterion::{Criterion, criterion_group, criterion_main};
use std::hint::black_box;
use vcane_core::image::GrayView;
use vcane_core::spot::{EpipolarLine, SpotConfig, SpotDetector, brightest_pixel};

const W: usize = 1024;
const H: usize = 768;

/// A frame with a background gradient, pseudo-random noise, a spot, and a highlight off the line.
fn frame() -> Vec<u8> {
    let mut img = vec![0u8; W * H];
    let mut s = 12345u32;
    for y in 0..H {
        for x in 0..W {
            s = s.wrapping_mul(1_664_525).wrapping_add(1_013_904_223);
            let noise = (s >> 28) as f64 - 8.0;
            let mut v = 20.0 + 20.0 * x as f64 / W as f64 + noise;
            let d2 = (x as f64 - 361.3).powi(2) + (y as f64 - 383.6).powi(2);
            v += 180.0 * (-0.5 * d2 / 1.4).exp();
            let d2 = (x as f64 - 700.0).powi(2) + (y as f64 - 200.0).powi(2);
            v += 250.0 * (-0.5 * d2 / 2.0).exp();
            img[y * W + x] = v.clamp(0.0, 255.0) as u8;
        }
    }
    img
}

fn bench(c: &mut Criterion) {
    let img = frame();
    let view = GrayView::packed(&img, W, H).unwrap();
    let line = EpipolarLine::from_slope(511.5, 383.6, 0.004);
    let mut det = SpotDetector::new(SpotConfig::default());
    assert!(det.detect(&view, &line).detection.is_some());
    let mut g = c.benchmark_group("spot 1024x768");
    g.bench_function("matched filters, known line", |b| b.iter(|| det.detect(black_box(&view), &line)));
    g.bench_function("brightest pixel + centroid (reference)", |b| {
        b.iter(|| brightest_pixel(black_box(&view), &line, 10, 12.0))
    });
    g.bench_function("image-wide search (calibration)", |b| b.iter(|| det.detect_anywhere(black_box(&view))));
    g.finish();
    // The same frame turned by 90 deg: a vertical line, walked row by row.
    let mut t = vec![0u8; W * H];
    for y in 0..H {
        for x in 0..W {
            t[x * H + y] = img[y * W + x];
        }
    }
    let tview = GrayView::packed(&t, H, W).unwrap();
    let vline = EpipolarLine::new((383.6, 511.5), core::f64::consts::FRAC_PI_2 - 0.004);
    assert!(det.detect(&tview, &vline).detection.is_some());
    let mut g = c.benchmark_group("spot 768x1024, vertical line");
    g.bench_function("matched filters, known line", |b| b.iter(|| det.detect(black_box(&tview), &vline)));
    g.bench_function("image-wide search down the columns (calibration)", |b| {
        b.iter(|| det.detect_anywhere_along(black_box(&tview), true))
    });
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
