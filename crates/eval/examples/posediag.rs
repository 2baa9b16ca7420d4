//! How well the discoverer's vertical displacement ([`Bob`]) follows the truth on the tuning
//! split's walking sweeps: the error of a point's height difference over 0.3 s, with the
//! accelerometer's displacement and without any.
//! `cargo run --release -p vcane-eval --example posediag [trace|gait|real]`.
use vcane_core::bob::Bob;
use vcane_core::discover::DiscoverConfig;
use vcane_eval::hazards::*;
use vcane_eval::suite::{HandClass, SensorClass, Split};

fn rms(v: &[f64]) -> f64 {
    (v.iter().map(|x| x * x).sum::<f64>() / v.len().max(1) as f64).sqrt()
}

fn main() {
    let hand = match std::env::args().nth(1).as_deref() {
        Some("gait") => HandClass::WalkGait,
        Some("real") => HandClass::Real,
        _ => HandClass::WalkTrace,
    };
    let cfg = DiscoverConfig::DEFAULT;
    for sensor in [SensorClass::Camera15, SensorClass::Camera30, SensorClass::Lidar100] {
        let runs = hazard_suite(hand, Split::Tune, &[20.0, 45.0], &[sensor], 1);
        let (mut with, mut without) = (Vec::new(), Vec::new());
        for r in &runs {
            let scene = generate_scene(r.class, r.run.split, r.run.seed).unwrap();
            let (profile, _, _) = r.run.simulate_in(scene).unwrap();
            let mut bob = Bob::default();
            // The optical centre's height as the discoverer places it (`a sin(theta) + dz`)
            // against the truth, from 1 s on.
            let mut z = Vec::new();
            for s in &profile.samples {
                let m = &s.measured;
                let (Some(p), Some([_, up])) = (m.pitch_rad, m.accel_m_s2) else { continue };
                let lever = cfg.offset_forward_m * p.sin();
                let dz = bob.update(m.t_s, up, lever, cfg.bob_time_constant_s);
                if m.t_s > 1.0 {
                    z.push((lever + dz, lever, s.origin[1]));
                }
            }
            let lag = (0.3 * sensor.rate_hz()) as usize;
            for i in lag..z.len() {
                let truth = z[i].2 - z[i - lag].2;
                with.push(z[i].0 - z[i - lag].0 - truth);
                without.push(z[i].1 - z[i - lag].1 - truth);
            }
        }
        println!(
            "{hand:?} {sensor:?}: height difference over 0.3 s, rms error {:.1} cm with the accelerometer, {:.1} cm without",
            100.0 * rms(&with),
            100.0 * rms(&without)
        );
    }
}
