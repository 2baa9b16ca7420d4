//! Dump missed hazards and false alarms of one detector:
//! `cargo run --release -p vcane-eval --example diag -- SCENE SENSOR OMEGA HAND SEEDS`.
use vcane_eval::detectors::{DecisionRuleChoice as R, DetectorSpec, ModelChoice as M, run_detector};
use vcane_eval::score::score;
use vcane_eval::suite::{HandClass, SensorClass, Split, suite};

fn main() {
    let a: Vec<String> = std::env::args().collect();
    let scene = a.get(1).map(String::as_str).unwrap_or("all");
    let sensor = match a.get(2).map(String::as_str) {
        Some("c30") => SensorClass::Camera30,
        Some("l100") => SensorClass::Lidar100,
        _ => SensorClass::Camera15,
    };
    let omega: f64 = a.get(3).and_then(|s| s.parse().ok()).unwrap_or(20.0);
    let hand = match a.get(4).map(String::as_str) {
        Some("paper") => HandClass::Paper,
        Some("walk-trace") => HandClass::WalkTrace,
        Some("walk-gait") => HandClass::WalkGait,
        _ => HandClass::Real,
    };
    let seeds: u64 = a.get(5).and_then(|s| s.parse().ok()).unwrap_or(2);
    let model = match std::env::var("DET").as_deref() {
        Ok("ro") => M::RangeOnly,
        Ok("gf") => M::GammaFree,
        Ok("pg") => M::PitchGait,
        Ok("pa") => M::PitchAccel,
        _ => M::KnownAngle,
    };
    let pn: f64 = std::env::var("PN").ok().and_then(|s| s.parse().ok()).unwrap_or(0.002);
    let spec = DetectorSpec::Tracker {
        model,
        rule: R::Confirm,
        gate: std::env::var("GATE").ok().and_then(|s| s.parse().ok()).unwrap_or(0.985),
        process_noise: pn,
        turn_jerk: std::env::var("JERK")
            .ok()
            .and_then(|s| s.parse().ok())
            .unwrap_or(vcane_core::track::tuned::RANGE_ONLY_TURN_JERK),
        offset_forward_m: vcane_eval::detectors::NOMINAL_OFFSET_M,
    };
    for run in suite(hand, Split::Tune, &[omega], &[sensor], seeds) {
        if scene != "all" && run.scene != scene {
            continue;
        }
        let (p, drawn) = run.simulate().unwrap();
        let samples = p.measured();
        let feats = run_detector(&spec, &samples, sensor.observation_noise());
        let sc = score(&p.transitions, &feats, sensor.rate_hz(), samples.len());
        let missed: Vec<_> = sc.hazards.iter().filter(|h| !h.found).collect();
        if (missed.is_empty() || std::env::var("FA").is_ok()) && sc.false_alarms == 0 {
            continue;
        }
        println!(
            "== {} {} seed {} offset {:.3} tremor {:.2}: missed {} FA {}",
            run.scene,
            run.trajectory,
            run.seed,
            drawn.offset_forward_m,
            drawn.tremor_deg,
            missed.len(),
            sc.false_alarms
        );
        for t in &p.transitions {
            println!(
                "   truth {:>4} {:?} hazard={} angle={:.1}",
                t.index,
                t.kind,
                t.hazard,
                t.crease_angle_rad.to_degrees()
            );
        }
        for f in &feats {
            println!(
                "   feat  {:>4} decided {:>4} {:?} {:.3}->{:.3}",
                f.index, f.decided_index, f.kind, f.range_before_m, f.range_after_m
            );
        }
        for h in &missed {
            println!("   MISSED {:>4} {:?}", h.index, h.class);
            if std::env::var("DUMP").is_ok() {
                let lo = h.index.saturating_sub(4) as usize;
                for s in &p.samples[lo..(lo + 14).min(p.samples.len())] {
                    println!(
                        "      {:>4} pitch {:7.2} true {:?} meas {:?} seg {:?} inc {:.1}",
                        s.index,
                        s.true_pitch_rad.to_degrees(),
                        s.true_range_m.map(|r| (r * 1000.0).round() / 1000.0),
                        s.measured.range_m.map(|r| (r * 1000.0).round() / 1000.0),
                        s.segment,
                        s.incidence_rad.unwrap_or(0.0).to_degrees()
                    );
                }
            }
        }
    }
}
