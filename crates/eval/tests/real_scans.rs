//! Real 2-D laser scans (`../shared/data/scans/`, see its README): with the known-angle model,
//! the tracker's residuals on straight walls stay near the sensor noise and its detections fall
//! at corners and jumps. Skips with a message when the data folder is absent (fails under `CI=true`).
//!
//! Asserted (measured on 2026-12-13, `cargo test --release -p vcane-eval --test real_scans --
//! --nocapture`): RMS normalised innovation on tracked beams below 1.6 (measured 0.73 Intel,
//! 1.31 ACES, 1.18 and 1.07 kam3k); clear jumps (> 0.3 m and 15 %) found within 2 beams at
//! least 90 % (Intel 92.5 %, ACES 92.0 %) and 80 % for kam3k (100 %); fewer than 0.15 features
//! per beam; at least 90 % of features within 2 beams of a corner (20 deg), a clear jump or a
//! no-return beam (96.9 %, 94.8 %, 97.2 %, 96.4 %).

use std::path::PathBuf;

use vcane_core::RangeSample;
use vcane_core::track::DecisionRule;
use vcane_core::track::tuned::{self, ModelKind};
use vcane_core::track::{ObservationNoise, Status};

fn data_dir() -> Option<PathBuf> {
    vcane_eval::suite::shared_data_for_test("scans")
}

/// SICK LMS: about 1 cm, plus the log's 1 cm rounding.
const SICK: ObservationNoise = ObservationNoise::Constant { sigma_m: 0.012, relative: 0.002 };

#[derive(Default, Debug)]
struct Stats {
    scans: usize,
    beams: usize,
    tracked: usize,
    sum_e2: f64,
    big_jumps: usize,
    jumps_found: usize,
    features: usize,
    explained: usize,
}

impl Stats {
    fn rms_normalised(&self) -> f64 {
        (self.sum_e2 / self.tracked.max(1) as f64).sqrt()
    }
    fn jump_recall(&self) -> f64 {
        self.jumps_found as f64 / self.big_jumps.max(1) as f64
    }
    fn features_per_beam(&self) -> f64 {
        self.features as f64 / self.beams.max(1) as f64
    }
    fn precision(&self) -> f64 {
        self.explained as f64 / self.features.max(1) as f64
    }
}

/// Beams at a corner: the directions of the four points before and the four after differ by
/// more than 20 deg (points in the scan plane, independent of the tracker).
fn corners(scan: &[RangeSample]) -> Vec<usize> {
    let pt = |k: usize| {
        let s = scan[k];
        s.range_m.map(|r| {
            let b = s.pitch_rad.unwrap();
            (r * b.cos(), r * b.sin())
        })
    };
    let dir = |a: usize, b: usize| -> Option<f64> {
        let (p, q) = (pt(a)?, pt(b)?);
        for k in a..=b {
            pt(k)?;
        }
        Some((q.1 - p.1).atan2(q.0 - p.0))
    };
    let mut out = Vec::new();
    for k in 4..scan.len().saturating_sub(4) {
        if let (Some(d1), Some(d2)) = (dir(k - 4, k), dir(k, k + 4)) {
            let mut d = (d2 - d1).abs() % std::f64::consts::TAU;
            if d > std::f64::consts::PI {
                d = std::f64::consts::TAU - d;
            }
            if d > 20f64.to_radians() {
                out.push(k);
            }
        }
    }
    out
}

fn run(scans: &[Vec<RangeSample>], st: &mut Stats) {
    for scan in scans {
        let mut t = tuned::tracker(&tuned::Settings {
            model: ModelKind::KnownAngle,
            rule: DecisionRule::Confirm,
            gate_probability: 0.99,
            process_noise: 0.002,
            turn_jerk: 0.0,
            offset_forward_m: 0.0,
            noise: SICK,
            pitch_sigma_rad: 0.0,
        });
        let mut feats = Vec::new();
        for s in scan {
            let step = t.push(s);
            if step.status == Status::Tracking
                && let (Some(p), Some(nis)) = (step.predicted_m, step.nis)
            {
                let _ = p;
                // Normalised innovation, clipped so that a handful of edge samples do not
                // dominate the wall statistics.
                st.sum_e2 += nis.min(25.0);
                st.tracked += 1;
            }
            feats.extend(step.feature);
        }
        // Clear jumps, found independently of the tracker: consecutive valid beams more than
        // 0.3 m and 15 % apart.
        for k in 1..scan.len() {
            let (Some(a), Some(b)) = (scan[k - 1].range_m, scan[k].range_m) else { continue };
            if (b - a).abs() > 0.3f64.max(0.15 * a.min(b)) {
                st.big_jumps += 1;
                if feats.iter().any(|f| (f.index as i64 - k as i64).abs() <= 2) {
                    st.jumps_found += 1;
                }
            }
        }
        let corner = corners(scan);
        let near = |k: usize, i: u64| (k as i64 - i as i64).abs() <= 2;
        for f in &feats {
            let i = f.index;
            let jump = (1..scan.len()).any(|k| {
                near(k, i)
                    && match (scan[k - 1].range_m, scan[k].range_m) {
                        (Some(a), Some(b)) => (b - a).abs() > 0.3f64.max(0.15 * a.min(b)),
                        _ => true, // next to a no-return beam: the surface ends there
                    }
            });
            if jump || corner.iter().any(|&k| near(k, i)) {
                st.explained += 1;
            }
        }
        st.features += feats.len();
        st.beams += scan.len();
        st.scans += 1;
    }
}

/// Print the measured figures and assert them (`min_recall` of the clear jumps).
fn check(name: &str, st: &Stats, min_recall: f64) {
    eprintln!(
        "{name}: {} scans, RMS normalised innovation on tracked beams {:.2}, clear jumps {} found {:.1}%, \
         features per beam {:.3}, at corners or jumps {:.1}%",
        st.scans,
        st.rms_normalised(),
        st.big_jumps,
        100.0 * st.jump_recall(),
        st.features_per_beam(),
        100.0 * st.precision()
    );
    assert!(st.rms_normalised() < 1.6, "{name}: residuals {:.2} sigma", st.rms_normalised());
    assert!(st.jump_recall() >= min_recall, "{name}: jump recall {:.3}", st.jump_recall());
    assert!(st.features_per_beam() < 0.15, "{name}: {:.3} features per beam", st.features_per_beam());
    assert!(st.precision() >= 0.9, "{name}: {:.3} of features at corners or jumps", st.precision());
}

#[test]
fn carmen_logs_walls_fit_and_jumps_are_found() {
    let Some(dir) = data_dir() else { return };
    for name in ["intel-corrected.log.gz", "aces-corrected.log.gz"] {
        let scans = vcane_io::scans::read_carmen(&dir.join(name), 49.9).unwrap();
        assert!(scans.len() > 400, "{name}: {} scans", scans.len());
        let mut st = Stats::default();
        run(&scans, &mut st);
        check(name, &st, 0.9);
    }
}

#[test]
fn kam3k_scans_walls_fit_and_jumps_are_found() {
    let Some(dir) = data_dir() else { return };
    for name in ["kam3k_laser_scan_1.json", "kam3k_laser_scan_2.json"] {
        // Readings near 0.1 m are the robot's own body.
        let scan = vcane_io::scans::read_json_scan(&dir.join(name), 0.2).unwrap();
        assert_eq!(scan.len(), 541);
        let mut st = Stats::default();
        run(&[scan], &mut st);
        check(name, &st, 0.8);
    }
}
