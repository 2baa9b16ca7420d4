//! How far ahead the bob seen on a floor ([`FloorBob`]) carries: fed every sample's true
//! wrist height (the best case: a floor under the whole sweep, no noise), its prediction
//! 0.15-0.5 s past the last one against the change of the bob in that time, on the tuning
//! split's walking sweeps. `cargo run --release -p vcane-eval --example fitdiag [trace|gait]`.
use vcane_core::bob::FloorBob;
use vcane_eval::hazards::*;
use vcane_eval::suite::{HandClass, SensorClass, Split};

fn rms(v: &[f64]) -> f64 {
    (v.iter().map(|x| x * x).sum::<f64>() / v.len().max(1) as f64).sqrt()
}

fn main() {
    let hand = if std::env::args().nth(1).as_deref() == Some("gait") {
        HandClass::WalkGait
    } else {
        HandClass::WalkTrace
    };
    let runs =
        hazard_suite(hand, Split::Tune, &[20.0, 45.0], &[SensorClass::Camera15, SensorClass::Lidar100], 1);
    for ahead_s in [0.15, 0.3, 0.5] {
        let (mut fit, mut change) = (Vec::new(), Vec::new());
        for r in runs.iter().step_by(3) {
            let scene = generate_scene(r.class, r.run.split, r.run.seed).unwrap();
            let (profile, drawn, _) = r.run.simulate_in(scene).unwrap();
            // A return's height moves opposite to the wrist.
            let off: Vec<(f64, f64)> = profile
                .samples
                .iter()
                .map(|s| (s.t_s, -(s.origin[1] - drawn.offset_forward_m * s.true_pitch_rad.sin())))
                .collect();
            let mut bob = FloorBob::default();
            for (i, &(t, o)) in off.iter().enumerate() {
                let Some(&(tj, oj)) = off[i..].iter().find(|p| p.0 >= t + ahead_s) else { break };
                if t > 1.0 {
                    fit.push((bob.offset_m(tj) - bob.offset_m(t)) - (oj - o));
                    change.push(oj - o);
                }
                bob.observe(t, o - bob.offset_m(t));
            }
        }
        println!(
            "{hand:?} {ahead_s} s ahead: the bob changes by {:.1} cm rms, the fit is {:.1} cm off",
            100.0 * rms(&change),
            100.0 * rms(&fit)
        );
    }
}
