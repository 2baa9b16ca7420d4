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
    let sensor = match std::env::var("SENSOR").as_deref() {
        Ok("camera30") => SensorClass::Camera30,
        Ok("camera50") => SensorClass::Camera50,
        Ok("lidar100") => SensorClass::Lidar100,
        _ => SensorClass::Camera15,
    };
    // The same suite as `vcane eval --seeds 4`; SEED picks a run by its seed.
    let all = match hand {
        HandClass::Real => suite(hand, &[7.0, 20.0, 45.0], &SensorClass::ALL, 4),
        HandClass::Paper => suite(hand, &[7.0], &[SensorClass::Camera15], 12),
    };
    let runs: Vec<_> = match std::env::var("SEED").ok().and_then(|v| v.parse::<u64>().ok()) {
        Some(seed) => all.into_iter().filter(|r| r.seed == seed).collect(),
        None => all
            .into_iter()
            .filter(|r| {
                r.scene == a[1] && r.trajectory == a[2] && r.omega_deg_s == omega && r.sensor == sensor
            })
            .collect(),
    };
    let run = &runs[if std::env::var("SEED").is_ok() { 0 } else { k }];
    let sensor = run.sensor;
    let (p, drawn) = run.simulate().unwrap();
    eprintln!(
        "{} {} {} {:?} seed {} {drawn:?}",
        run.scene, run.trajectory, run.omega_deg_s, run.sensor, run.seed
    );
    let jerk: f64 = a.get(8).map_or(tuned::RANGE_ONLY_TURN_JERK, |j| j.parse().unwrap());
    let mut t = tuned::tracker(&tuned::Settings {
        model,
        rule: DecisionRule::Confirm,
        gate_probability: 0.999,
        process_noise: pn,
        turn_jerk: jerk,
        offset_forward_m: hand.nominal_offset_m(),
        noise: sensor.observation_noise(),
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
            let (w, v) = m.speed_estimate();
            let long = m.long_run_speed().map(|l| (l.to_degrees() * 1e4).round() / 1e4);
            println!(
                "      speed {:.4} deg/s +- {:.4}, long-run {long:?}",
                w.to_degrees(),
                v.sqrt().to_degrees()
            );
        }
    }
}
