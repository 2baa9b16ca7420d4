//! Detector tests on small synthetic frames (the realistic ones come from the simulator).
use super::*;
use std::vec;
use std::vec::Vec;

const W: usize = 256;
const H: usize = 64;

fn frame(spots: &[(f64, f64, f64, f64)], bg: f64) -> Vec<u8> {
    // spots: (x, y, sigma_px, peak)
    let mut img = vec![0u8; W * H];
    for y in 0..H {
        for x in 0..W {
            let mut v = bg + ((x * 31 + y * 17) % 7) as f64 - 3.0;
            for &(sx, sy, s, a) in spots {
                let d2 = (x as f64 - sx).powi(2) + (y as f64 - sy).powi(2);
                v += a * (-0.5 * d2 / (s * s)).exp();
            }
            img[y * W + x] = v.round().clamp(0.0, 255.0) as u8;
        }
    }
    img
}

#[test]
fn finds_a_spot_to_sub_pixel_precision() {
    let line = EpipolarLine::horizontal(W, 32.0);
    let mut det = SpotDetector::new(SpotConfig::default());
    for sx in [60.0, 100.3, 150.7, 181.5] {
        let img = frame(&[(sx, 32.0, 1.2, 150.0)], 30.0);
        let view = GrayView::packed(&img, W, H).unwrap();
        let r = det.detect(&view, &line);
        let d = r.detection.expect("a return");
        assert!((d.x_px - sx).abs() < 0.05, "{sx}: {d:?}");
        assert!((d.spot_px - (sx - line.cx)).abs() < 0.05);
    }
}

#[test]
fn no_return_on_an_empty_band_and_off_band_lamps_lose() {
    let line = EpipolarLine::horizontal(W, 32.0);
    let mut det = SpotDetector::new(SpotConfig::default());
    let img = frame(&[], 40.0);
    let r = det.detect(&GrayView::packed(&img, W, H).unwrap(), &line);
    assert!(r.detection.is_none());
    assert_eq!(r.stats.n1, 0);
    // A brighter compact highlight 8 rows off the line, a broad lamp, and the spot.
    let img = frame(&[(70.0, 40.0, 1.3, 220.0), (200.0, 30.0, 9.0, 200.0), (130.2, 32.0, 1.2, 120.0)], 30.0);
    let d = det.detect(&GrayView::packed(&img, W, H).unwrap(), &line).detection.unwrap();
    assert!((d.x_px - 130.2).abs() < 0.1, "{d:?}");
    // The reference detector takes the brightest pixel: the highlight.
    let b = brightest_pixel(&GrayView::packed(&img, W, H).unwrap(), &line, 10, 12.0).unwrap();
    assert!((b.x_px - 70.0).abs() < 1.0, "{b:?}");
}

#[test]
fn counts_saturation_for_light_compensation() {
    let line = EpipolarLine::horizontal(W, 32.0);
    let mut det = SpotDetector::new(SpotConfig::default());
    let img = frame(&[(100.0, 32.0, 2.0, 300.0)], 30.0);
    let r = det.detect(&GrayView::packed(&img, W, H).unwrap(), &line);
    assert!(r.stats.n1 > 0);
    assert_eq!(r.stats.max, 255);
    assert_eq!(r.stats.pixels, 33 * 21, "counted around the spot");
}
