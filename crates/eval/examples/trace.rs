//! Print a tracker's steps on one suite run: `trace SCENE TRAJ OMEGA HAND SEEDIDX MODEL PN`.
use vcane_core::RangeSample;
use vcane_core::track::DecisionRule;
use vcane_core::track::tuned::{self, ModelKind as M};
use vcane_eval::suite::{HandClass, SensorClass, suite};

fn main() {
    let a: Vec<String> = std::env::args().collect();
    let hand = if a[4] == "paper" { HandClass::Paper } else { HandClass::Real };
    let omega: f64 = a[3].parse().unwrap();
    let k: usize = a[5].parse().unwrap();
    let model = match a[6].as_str() {
        "ro" => M::RangeOnly,
        "gf" => M::GammaFree,
        _ => M::KnownAngle,
    };
    let pn: f64 = a[7].parse().unwrap();
    let runs: Vec<_> = suite(hand, &[omega], &[SensorClass::Camera15], 4)
        .into_iter()
        .filter(|r| r.scene == a[1] && r.trajectory == a[2])
        .collect();
    let run = &runs[k];
    let (p, _) = run.simulate().unwrap();
    let jerk: f64 = a.get(8).map_or(tuned::RANGE_ONLY_TURN_JERK, |j| j.parse().unwrap());
    let mut t = tuned::tracker(&tuned::Settings {
        model,
        rule: DecisionRule::Confirm,
        gate_probability: 0.999,
        process_noise: pn,
        turn_jerk: jerk,
        offset_forward_m: hand.nominal_offset_m(),
        noise: SensorClass::Camera15.observation_noise(),
        pitch_sigma_rad: tuned::PITCH_SIGMA_RAD,
    });
    for s in &p.samples {
        let m =
            if model == M::KnownAngle { s.measured } else { RangeSample { pitch_rad: None, ..s.measured } };
        let st = t.push(&m);
        println!(
            "{:>4} seed {} seg {:?} th {:7.2} z {:?} pred {:?} nis {:?} {:?} {}",
            s.index,
            run.seed,
            s.segment,
            s.true_pitch_rad.to_degrees(),
            s.measured.range_m.map(|r| (r * 1e4).round() / 1e4),
            st.predicted_m.map(|r| (r * 1e4).round() / 1e4),
            st.nis.map(|r| (r * 10.0).round() / 10.0),
            st.status,
            st.feature.map_or(String::new(), |f| format!("FEATURE {:?} at {}", f.kind, f.index))
        );
        if let vcane_core::track::AnyModel::RangeOnly(m) = t.model() {
            let (w, v) = m.step_estimate();
            let long = m.long_run_step().map(|l| (l.to_degrees() * 1e4).round() / 1e4);
            println!(
                "      step {:.4} deg +- {:.4}, long-run {long:?}",
                w.to_degrees(),
                v.sqrt().to_degrees()
            );
        }
    }
}
