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
        assert!((d.spot_px - (sx - line.origin().0)).abs() < 0.05);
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

/// The frame of `frame` turned by 90 deg: `H` columns, `W` rows (the spot's (x, y) becomes (y, x)).
fn transposed(img: &[u8]) -> Vec<u8> {
    let mut out = vec![0u8; W * H];
    for y in 0..H {
        for x in 0..W {
            out[x * H + y] = img[y * W + x];
        }
    }
    out
}

#[test]
fn a_vertical_line_finds_what_the_horizontal_one_does() {
    // The same frames, turned: the detector walks the rows and gives the same positions.
    let line = EpipolarLine::horizontal(W, 32.0);
    let vline = EpipolarLine::new((32.0, (W as f64 - 1.0) / 2.0), core::f64::consts::FRAC_PI_2);
    assert!(vline.is_steep());
    let (mut det, mut vdet) =
        (SpotDetector::new(SpotConfig::default()), SpotDetector::new(SpotConfig::default()));
    for spots in [
        vec![(60.0, 32.0, 1.2, 150.0)],
        vec![(150.7, 32.0, 1.2, 150.0)],
        vec![(70.0, 40.0, 1.3, 220.0), (200.0, 30.0, 9.0, 200.0), (130.2, 32.0, 1.2, 120.0)],
        vec![(100.0, 32.0, 2.0, 300.0)],
        vec![],
    ] {
        let img = frame(&spots, 30.0);
        let timg = transposed(&img);
        let a = det.detect(&GrayView::packed(&img, W, H).unwrap(), &line);
        let b = vdet.detect(&GrayView::packed(&timg, H, W).unwrap(), &vline);
        assert_eq!(a.stats, b.stats, "{spots:?}");
        match (a.detection, b.detection) {
            (Some(a), Some(b)) => {
                assert_eq!((a.x_px, a.y_px), (b.y_px, b.x_px));
                assert_eq!(a.spot_px, b.spot_px);
                assert_eq!(a.score, b.score);
            }
            (None, None) => {}
            other => panic!("{spots:?}: {other:?}"),
        }
        let (a, b) = (
            brightest_pixel(&GrayView::packed(&img, W, H).unwrap(), &line, 10, 12.0),
            brightest_pixel(&GrayView::packed(&timg, H, W).unwrap(), &vline, 10, 12.0),
        );
        assert_eq!(a.map(|d| (d.x_px, d.spot_px)), b.map(|d| (d.y_px, d.spot_px)));
    }
    // The image-wide search down the columns finds the turned spot.
    let img = transposed(&frame(&[(100.3, 20.0, 1.2, 150.0)], 30.0));
    let d = vdet.detect_anywhere_along(&GrayView::packed(&img, H, W).unwrap(), true).unwrap();
    assert!((d.y_px - 100.3).abs() < 0.05 && d.x_px == 20.0, "{d:?}");
}

#[test]
fn a_tilted_line_is_followed() {
    // A line at 60 deg through (128, 128) of a 256 x 256 frame, spots along it.
    let n = 256usize;
    let a = 60f64.to_radians();
    let line = EpipolarLine::new((128.0, 128.0), a);
    let mut det = SpotDetector::new(SpotConfig::default());
    for t in [-80.0, -20.5, 35.2, 90.0] {
        let (sx, sy) = line.point_at(t);
        let mut img = vec![0u8; n * n];
        for y in 0..n {
            for x in 0..n {
                let d2 = (x as f64 - sx).powi(2) + (y as f64 - sy).powi(2);
                img[y * n + x] = (30.0 + ((x * 31 + y * 17) % 7) as f64 - 3.0
                    + 150.0 * (-0.5 * d2 / 1.44).exp())
                .round() as u8;
            }
        }
        let d = det.detect(&GrayView::packed(&img, n, n).unwrap(), &line).detection.expect("a return");
        assert!((d.spot_px - t).abs() < 0.1, "{t}: {d:?}");
    }
}

#[test]
fn line_forms_agree() {
    let l = EpipolarLine::from_slope(511.5, 383.7, 0.0178);
    assert!(!l.is_steep() && l.slope() == 0.0178 && l.origin() == (511.5, 383.7));
    assert_eq!(l.y_at(600.0), 383.7 + 0.0178 * (600.0 - 511.5));
    assert_eq!(l.spot_px_at(600.0), (600.0 - 511.5) * (1.0f64 + 0.0178 * 0.0178).sqrt());
    let r = l.reversed();
    assert_eq!(r.spot_px_at(600.0), -l.spot_px_at(600.0));
    assert!((r.angle_rad() - l.angle_rad()).abs() - core::f64::consts::PI < 1e-12);
    // Through two points, the sense from the first to the second, any angle.
    for deg in [0.0f64, 30.0, 89.0, 90.0, 135.0, 180.0, -60.0] {
        let (s, c) = deg.to_radians().sin_cos();
        let a = (100.0 + 5.0 * c, 50.0 + 5.0 * s);
        let b = (100.0 + 50.0 * c, 50.0 + 50.0 * s);
        let l = EpipolarLine::through(a, b, (100.0, 50.0));
        assert!(
            l.spot_px_at(if l.is_steep() { b.1 } else { b.0 })
                > l.spot_px_at(if l.is_steep() { a.1 } else { a.0 }),
            "{deg}"
        );
        let (x, y) = l.point_at(50.0);
        assert!((x - b.0).abs() < 1e-9 && (y - b.1).abs() < 1e-9, "{deg}: {l:?}");
        assert!((l.along_at(l.spot_px_at(7.0)) - 7.0).abs() < 1e-9);
    }
    // Chord: a horizontal line across 1024 columns, a vertical one down 480 rows, a diagonal.
    assert!((EpipolarLine::horizontal(1024, 10.0).chord_px(1024, 768) - 1024.0).abs() < 1e-9);
    let v = EpipolarLine::new((10.0, 240.0), core::f64::consts::FRAC_PI_2);
    assert!((v.chord_px(21, 480) - 480.0).abs() < 1e-6);
    let d = EpipolarLine::new((50.0, 50.0), core::f64::consts::FRAC_PI_4);
    assert!((d.chord_px(100, 100) - 100.0 * 2f64.sqrt()).abs() < 1e-6);
}
