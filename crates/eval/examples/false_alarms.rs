//! Where a moving-pivot tracker's false features fall, on the tuning split only:
//! `cargo run --release -p vcane-eval --example false_alarms` (`HAND=gait` for the parametric
//! gait model instead of the real traces, `HAND=real` for the standing hand, `HAND=paper` for
//! the paper's conditions (15 Hz, 7 deg/s, 6 seeds), `DET=pg` for pitch only, `DET=ro` for range
//! only, `MISSES=1` to list the missed hazards instead, `DUMP=1` for the samples around each
//! false feature or miss). One line per
//! false feature (trace, sensor, scene, seed, sample, whether it came before the sweep's first
//! true transition, the true range and incidence there, the feature), then the counts: how many
//! came before the first transition (on the floor the sweep starts on), how many beyond 2.5 m,
//! and how many the CUSUM decided (the normalised innovation inside the gate).

use vcane_core::track::{DecisionRule, tuned};
use vcane_eval::detectors::NOMINAL_OFFSET_M;
use vcane_eval::score::score;
use vcane_eval::suite::{HandClass, SensorClass, Split, suite};

fn main() {
    let hand = match std::env::var("HAND").as_deref() {
        Ok("gait") => HandClass::WalkGait,
        Ok("real") => HandClass::Real,
        Ok("paper") => HandClass::Paper,
        _ => HandClass::WalkTrace,
    };
    let model = match std::env::var("DET").as_deref() {
        Ok("pg") => tuned::ModelKind::PitchGait,
        Ok("ro") => tuned::ModelKind::RangeOnly,
        _ => tuned::ModelKind::PitchAccel,
    };
    let misses = std::env::var("MISSES").is_ok();
    let gate = 0.985;
    let gate_nis = vcane_core::track::stats::chi2_1dof_threshold(gate);
    let sensors = match hand {
        HandClass::Paper => vec![SensorClass::Camera15],
        _ => vec![SensorClass::Camera15, SensorClass::Camera30, SensorClass::Lidar100],
    };
    let (mut runs, mut false_alarms, mut first, mut far, mut cusum) = (0u32, 0u32, 0u32, 0u32, 0u32);
    let mut walk_share = (0usize, 0usize);
    let mut gait_share = (0usize, 0usize);
    let mut by_time = [(0usize, 0usize); 6];
    let mut per_sensor: std::collections::BTreeMap<String, (usize, usize)> = Default::default();
    let (omegas, seeds) = if hand == HandClass::Paper { (vec![7.0], 6) } else { (vec![20.0, 45.0], 2) };
    for run in suite(hand, Split::Tune, &omegas, &sensors, seeds) {
        let sensor = run.sensor;
        let (p, drawn) = run.simulate().expect("the suite simulates");
        let samples = p.measured();
        let mut tracker = tuned::tracker(&tuned::Settings {
            model,
            rule: DecisionRule::Confirm,
            gate_probability: gate,
            process_noise: tuned::PLANE_NOISE,
            turn_jerk: tuned::RANGE_ONLY_TURN_JERK,
            offset_forward_m: NOMINAL_OFFSET_M,
            noise: sensor.observation_noise(),
            pitch_sigma_rad: tuned::PITCH_SIGMA_RAD,
        });
        let mut p_walk = Vec::new();
        let mut seen = 0usize;
        let steps: Vec<_> = samples
            .iter()
            .map(|s| {
                let st = tracker.push(s);
                if let vcane_core::track::AnyModel::GaitBank(b) = tracker.model() {
                    seen += b.gait_seen() as usize;
                }
                p_walk.push(match tracker.model() {
                    vcane_core::track::AnyModel::GaitBank(b) => b.p_walk(),
                    _ => 0.0,
                });
                st
            })
            .collect();
        let feats: Vec<_> = steps.iter().filter_map(|s| s.feature).collect();
        walk_share.0 += p_walk.iter().filter(|&&p| p > 0.4).count();
        walk_share.1 += p_walk.len();
        let e = per_sensor.entry(format!("{sensor:?}")).or_insert((0usize, 0usize));
        e.0 += p_walk.iter().filter(|&&p| p > 0.4).count();
        e.1 += p_walk.len();
        gait_share.0 += seen;
        for (s, &pw) in samples.iter().zip(&p_walk) {
            let b = (s.t_s / 0.5).min(5.0) as usize;
            by_time[b].0 += (pw > 0.4) as usize;
            by_time[b].1 += 1;
        }
        gait_share.1 += p_walk.len();
        let sc = score(&p.transitions, &feats, sensor.rate_hz(), samples.len());
        runs += 1;
        let trace = drawn.trace.as_deref().unwrap_or("-");
        let here = |i: u64| {
            let s = &p.samples[i as usize];
            (s.true_range_m.unwrap_or(0.0), s.incidence_rad.unwrap_or(0.0).to_degrees())
        };
        // The samples around `center`, with what the tracker did (`DUMP=1`).
        let dump = |center: u64| {
            if std::env::var("DUMP").is_err() {
                return;
            }
            let lo = center.saturating_sub(8) as usize;
            let hi = (center as usize + 6).min(samples.len());
            for (i, (s, st)) in p.samples.iter().zip(&steps).enumerate().take(hi).skip(lo) {
                println!(
                    "   {i:>4} seg {:?} pitch {:7.2} true {:?} meas {:?} pred {:?} nis {:?} {:?}{}",
                    s.segment,
                    s.true_pitch_rad.to_degrees(),
                    s.true_range_m.map(|r| (r * 1000.0).round() / 1000.0),
                    s.measured.range_m.map(|r| (r * 1000.0).round() / 1000.0),
                    st.predicted_m.map(|r| (r * 1000.0).round() / 1000.0),
                    st.nis.map(|n| (n * 10.0).round() / 10.0),
                    st.status,
                    st.feature.map_or(String::new(), |f| format!(" FEATURE at {} {:?}", f.index, f.kind)),
                );
            }
        };
        if misses {
            for h in sc.hazards.iter().filter(|h| !h.found) {
                let next =
                    feats.iter().filter(|f| f.decided_index + 3 >= h.index).min_by_key(|f| f.decided_index);
                let (r, inc) = here(h.index);
                println!(
                    "missed {trace} {sensor:?} {} {} seed {} at {} {:?} range {r:.2} m incidence {inc:.0} deg p_walk {:.2}; next feature {:?}",
                    run.scene,
                    run.trajectory,
                    run.seed,
                    h.index,
                    h.class,
                    p_walk[h.index as usize],
                    next.map(|f| (f.decided_index as i64 - h.index as i64, f.kind)),
                );
                dump(h.index);
            }
            continue;
        }
        let first_transition = p.transitions.iter().map(|t| t.index as u64).min().unwrap_or(u64::MAX);
        for &d in &sc.false_alarm_indices {
            let (r, inc) = here(d);
            let before = d < first_transition;
            let by_cusum = steps[d as usize].nis.is_some_and(|n| n <= gate_nis);
            false_alarms += 1;
            first += before as u32;
            far += (r > 2.5) as u32;
            cusum += by_cusum as u32;
            let f = feats.iter().find(|f| f.decided_index == d).expect("a false alarm is a feature");
            println!(
                "false {trace} {sensor:?} {} {} seed {} at {d}/{} first-track {before} range {r:.2} m incidence {inc:.0} deg {:?} {:.2} -> {:.2} m cusum {by_cusum}",
                run.scene,
                run.trajectory,
                run.seed,
                samples.len(),
                f.kind,
                f.range_before_m,
                f.range_after_m,
            );
            dump(d);
        }
    }
    if !misses {
        println!(
            "{runs} sweeps, {false_alarms} false features ({:.3} a sweep): {first} before the first transition, {far} beyond 2.5 m, {cusum} decided by the CUSUM",
            f64::from(false_alarms) / f64::from(runs.max(1))
        );
    }
    println!(
        "the walking model decides at {:.1} % of samples",
        100.0 * walk_share.0 as f64 / walk_share.1.max(1) as f64
    );
    println!(
        "the gait detector sees a walk at {:.1} % of samples",
        100.0 * gait_share.0 as f64 / gait_share.1.max(1) as f64
    );
    let shares: Vec<String> =
        by_time.iter().map(|(w, n)| format!("{:.0} %", 100.0 * *w as f64 / (*n).max(1) as f64)).collect();
    println!("  by half-second since the sweep's start: {}", shares.join(", "));
    for (k, (w, n)) in per_sensor {
        println!("  {k}: {:.1} %", 100.0 * w as f64 / n.max(1) as f64);
    }
}
