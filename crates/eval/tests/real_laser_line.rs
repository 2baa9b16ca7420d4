//! Real line-laser photographs (`../shared/data/laser-line/`, see its README): on/off pairs from
//! a Raspberry Pi camera with a red line laser 22.5 mm from it, and a calibration table.
//! Skips with a message when the data folder is absent (fails under `CI=true`).
//!
//! Measured (2026-12-13, `cargo test --release -p vcane-eval --test real_laser_line --
//! --nocapture`): on the on/off differences (red-minus-green-and-blue channel) the line is found
//! in 74.7 % of the columns, neighbouring rows agree within 2 px in 98.0 % of pairs, and 98.6 %
//! of the no-return columns carry no on/off mark above 40 grey levels (asserted: more than 30 %,
//! 85 % and 80 %). The range model fitted with one table entry left out predicts it within 3.1 % up to
//! 1 m and within 1.05 rows everywhere (asserted: 5 %, 1.5 rows; at 2.45 m one row is 20 % of
//! range).

use std::path::PathBuf;

use vcane_core::image::GrayView;
use vcane_core::ranging::difference;
use vcane_core::spot::stripe::{StripeConfig, StripeModel, find_in_column_with};
use vcane_io::frames::{Channel, read_frame};

fn data_dir() -> Option<PathBuf> {
    vcane_eval::suite::shared_data_for_test("laser-line")
}

/// `readings` and `distances` of calibrate.yml (a tiny reader: the format is two known keys).
fn calibration(dir: &std::path::Path) -> (Vec<i64>, Vec<(usize, f64)>, f64) {
    let text = std::fs::read_to_string(dir.join("calibrate.yml")).unwrap();
    let mut readings = Vec::new();
    let mut distances = Vec::new();
    let mut h = 0.0;
    let mut in_dist = false;
    for line in text.lines() {
        let t = line.trim();
        if let Some(rest) = t.strip_prefix("readings:") {
            readings =
                rest.trim().trim_matches(['[', ']']).split(',').map(|v| v.trim().parse().unwrap()).collect();
        } else if t.starts_with("distances:") {
            in_dist = true;
        } else if let Some(rest) = t.strip_prefix("h:") {
            h = rest.trim().parse().unwrap();
            in_dist = false;
        } else if in_dist && t.contains(':') {
            let (c, mm) = t.split_once(':').unwrap();
            distances.push((c.trim().parse().unwrap(), mm.trim().parse::<f64>().unwrap() / 1000.0));
        } else if t.is_empty() || t.starts_with('#') {
            in_dist = in_dist && t.is_empty();
        }
    }
    (readings, distances, h / 1000.0)
}

#[test]
fn stripe_mode_finds_the_line_where_visible_and_nothing_where_absorbed() {
    let Some(dir) = data_dir() else { return };
    let cfg = StripeConfig::default();
    let (mut found_total, mut cols_total, mut smooth, mut pairs) = (0usize, 0usize, 0usize, 0usize);
    let (mut quiet, mut quiet_total) = (0usize, 0usize);
    for n in 1..=10 {
        let off = read_frame(&dir.join(format!("sample{n}-a-0.jpg")), Channel::LaserRed).unwrap();
        let off_luma = read_frame(&dir.join(format!("sample{n}-a-0.jpg")), Channel::Luma).unwrap();
        let on = read_frame(&dir.join(format!("sample{n}-b-0.jpg")), Channel::LaserRed).unwrap();
        let (w, h) = (on.width, on.height);
        let mut diff = vec![0u8; w * h];
        let (von, voff) =
            (GrayView::packed(&on.data, w, h).unwrap(), GrayView::packed(&off.data, w, h).unwrap());
        assert!(difference(&von, &voff, &mut diff));
        let view = GrayView::packed(&diff, w, h).unwrap();
        let vo = GrayView::packed(&off_luma.data, w, h).unwrap();
        let rows: Vec<Option<f64>> =
            (0..w).map(|x| find_in_column_with(&view, Some(&vo), x, &cfg).map(|p| p.row)).collect();
        let found = rows.iter().flatten().count();
        // Where no return is reported, the laser should have left little mark: the column's
        // largest on-off difference stays low (absorbed, or nothing in view).
        for (x, r) in rows.iter().enumerate() {
            if r.is_none() {
                let column_max = (0..h).map(|y| diff[y * w + x]).max().unwrap() as f64;
                quiet_total += 1;
                quiet += (column_max < 4.0 * cfg.min_contrast) as usize;
            }
        }
        for k in 1..w {
            if let (Some(a), Some(b)) = (rows[k - 1], rows[k]) {
                pairs += 1;
                smooth += ((a - b).abs() <= 2.0) as usize;
            }
        }
        eprintln!("sample{n}: line found in {found} of {w} columns");
        found_total += found;
        cols_total += w;
    }
    let found_share = found_total as f64 / cols_total as f64;
    let smooth_share = smooth as f64 / pairs.max(1) as f64;
    let quiet_share = quiet as f64 / quiet_total.max(1) as f64;
    eprintln!(
        "line found in {:.1}% of columns; neighbouring rows within 2 px in {:.1}%; no-return columns without a strong mark {:.1}%",
        100.0 * found_share,
        100.0 * smooth_share,
        100.0 * quiet_share
    );
    assert!(found_share > 0.3, "{found_share}");
    assert!(smooth_share > 0.85, "{smooth_share}");
    assert!(quiet_share > 0.8, "{quiet_share}");
}

#[test]
fn stripe_range_model_calibrated_on_part_of_the_table_predicts_the_rest() {
    let Some(dir) = data_dir() else { return };
    let (readings, distances, h) = calibration(&dir);
    assert_eq!(readings.len(), 320);
    assert!((h - 0.0225).abs() < 1e-12);
    let pts: Vec<(f64, f64)> = distances.iter().map(|&(c, d)| (readings[c] as f64, d)).collect();
    // Leave each point out in turn, fit on the rest, predict it: within 5 % up to 1 m and
    // within 1.5 rows everywhere (one row is 20 % of range at 2.45 m, near infinity).
    let mut worst: f64 = 0.0;
    let mut worst_rows: f64 = 0.0;
    for k in 0..pts.len() {
        let train: Vec<(f64, f64)> =
            pts.iter().enumerate().filter(|&(i, _)| i != k).map(|(_, p)| *p).collect();
        let m = StripeModel::fit(&train, h).unwrap();
        let (row, d) = pts[k];
        let got = m.range_m(row).unwrap_or(f64::INFINITY);
        let rel = (got - d).abs() / d;
        let row_pred = m.row_at_infinity - (h / d).atan() / m.rad_per_px;
        eprintln!(
            "held out row {row} at {d} m: predicted {got:.3} m ({:+.1}%), row {row_pred:.2}",
            100.0 * (got - d) / d
        );
        if d <= 1.0 {
            worst = worst.max(rel);
        }
        worst_rows = worst_rows.max((row_pred - row).abs());
    }
    let all = StripeModel::fit(&pts, h).unwrap();
    eprintln!(
        "fit on all: {all:?}; worst held-out error up to 1 m {:.1}%, in rows {worst_rows:.2}",
        100.0 * worst
    );
    assert!(worst < 0.05, "worst held-out error {worst}");
    assert!(worst_rows < 1.5, "worst held-out row error {worst_rows}");
}
