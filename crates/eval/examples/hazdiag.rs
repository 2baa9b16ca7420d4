//! Diagnostics of the hazard suite: `cargo run --release -p vcane-eval --example hazdiag [tune|held-out] [hand] [class]`.
//! `SEEDS=N` runs N seeds per combination instead of 2 (a larger sample of the split), `BY=1`
//! adds the share right by the edge's distance at reach, sensor, speed and trajectory, `V=1`
//! lists the sweeps that went wrong; `SEED=N HAND=trace|gait [PITCH=1]` dumps one sweep sample
//! by sample (with the gait detector's levels), `GAIT=1 [LV=1]` the gait detector's shares.
use vcane_eval::hazards::*;
use vcane_eval::suite::{HandClass, SensorClass, Split};

fn main() {
    let args: Vec<String> = std::env::args().collect();
    if std::env::var("GAIT").is_ok() {
        for hand in [HandClass::Real, HandClass::WalkTrace, HandClass::WalkGait] {
            let runs = hazard_suite(
                hand,
                Split::Tune,
                &[20.0, 45.0],
                &[SensorClass::Camera15, SensorClass::Camera30, SensorClass::Lidar100],
                1,
            );
            for accel in [true, false] {
                let (mut n, mut w) = (0usize, 0usize);
                let mut per_run = Vec::new();
                for r in &runs {
                    let scene = generate_scene(r.class, r.run.split, r.run.seed).unwrap();
                    let (profile, _, _) = r.run.simulate_in(scene).unwrap();
                    let mut g = if std::env::var("QUICK").is_ok() {
                        vcane_core::discover::GaitDetector::quick()
                    } else {
                        vcane_core::discover::GaitDetector::default()
                    };
                    let (mut rn, mut rw) = (0, 0);
                    let mut lv = Vec::new();
                    for s in profile.measured() {
                        if let Some(p) = s.pitch_rad {
                            g.update(s.t_s, p, if accel { s.accel_m_s2 } else { None });
                            rn += 1;
                            if g.walking() {
                                rw += 1;
                            }
                            if s.t_s > 1.0 {
                                lv.push(g.levels()[if accel { 1 } else { 0 }]);
                            }
                        }
                    }
                    lv.sort_by(f64::total_cmp);
                    if !lv.is_empty() && std::env::var("LV").is_ok() {
                        println!("  {:?} {:.3} {:.3}", r.run.sensor, lv[lv.len() / 2], lv[lv.len() * 9 / 10]);
                    }
                    n += rn;
                    w += rw;
                    per_run.push(rw as f64 / rn.max(1) as f64);
                }
                per_run.sort_by(f64::total_cmp);
                println!(
                    "{hand:?} accel {accel}: walking {:.1}% of samples; per-run p10 {:.2} p50 {:.2} p90 {:.2}",
                    100.0 * w as f64 / n as f64,
                    per_run[per_run.len() / 10],
                    per_run[per_run.len() / 2],
                    per_run[per_run.len() * 9 / 10]
                );
            }
        }
        return;
    }
    if let Ok(seed) = std::env::var("SEED") {
        let seed: u64 = seed.parse().unwrap();
        let hand = match std::env::var("HAND").as_deref() {
            Ok("trace") => HandClass::WalkTrace,
            Ok("gait") => HandClass::WalkGait,
            _ => HandClass::Real,
        };
        dump(seed, hand);
        return;
    }
    let split =
        if args.get(1).map(String::as_str) == Some("held-out") { Split::HeldOut } else { Split::Tune };
    let hands: Vec<HandClass> = match args.get(2).map(String::as_str) {
        Some("real") => vec![HandClass::Real],
        Some("trace") => vec![HandClass::WalkTrace],
        Some("gait") => vec![HandClass::WalkGait],
        _ => vec![HandClass::Real, HandClass::WalkTrace, HandClass::WalkGait],
    };
    let only = args.get(3).cloned();
    let verbose = std::env::var("V").is_ok();
    let sensors = [SensorClass::Camera15, SensorClass::Camera30, SensorClass::Lidar100];
    for hand in hands {
        // `SEEDS=N`: more seeds per combination (a larger sample of the same split).
        let seeds = std::env::var("SEEDS").ok().and_then(|v| v.parse().ok()).unwrap_or(2);
        let mut runs = hazard_suite(hand, split, &[20.0, 45.0], &sensors, seeds);
        if let Some(c) = &only {
            runs.retain(|r| r.class.name() == c);
        }
        let scores = evaluate_hazards(&runs, &[Input::PitchAccel, Input::Pitch]).unwrap();
        for input in [Input::PitchAccel, Input::Pitch] {
            let mine: Vec<&HazardScore> = scores.iter().filter(|s| s.input == input).collect();
            let s = summarise_hazards(mine.iter().copied());
            println!(
                "{:?} {:12} first-right {:5.1}% final {:5.1}% ({}/{}) floor-quiet {:5.1}% height {:?} dist {:?} lat {:?} <=300ms {:4.1}% dup {:.2} false {:.2}",
                hand,
                input.name(),
                100.0 * s.first_right_share,
                100.0 * s.final_right_share,
                s.final_right,
                s.hazard_sweeps,
                100.0 * s.floor_quiet_share,
                s.median_height_error_m.map(|v| (v * 1000.0).round() / 10.0),
                s.median_distance_error_m.map(|v| (v * 1000.0).round() / 10.0),
                s.median_latency_s.map(|v| (v * 1000.0).round()),
                100.0 * s.within_300ms_share,
                s.duplicates_per_sweep,
                s.false_per_sweep
            );
            let mut rows: Vec<String> = confusion(mine.iter().copied())
                .into_iter()
                .filter(|(a, b, _)| a != b && !(a == "floor" && b == "nothing"))
                .map(|(a, b, n)| format!("{a}->{b}:{n}"))
                .collect();
            rows.sort();
            println!("   wrong: {}", rows.join(" "));
            // The first hazard's truth against the class its first announcement ended with.
            let mut firsts: std::collections::BTreeMap<String, usize> = Default::default();
            for m in mine.iter().filter(|m| !m.final_right()) {
                let truth = m.first_truth().map_or("floor", |h| h.hazard.class.name());
                let told =
                    match m.told.first() {
                        Some(t) if t.matched != Some(0) && m.first_truth().is_some() => {
                            if t.matched.is_some() { "later" } else { t.class.name() }
                        }
                        Some(_) => m.first_final().map_or("nothing", |c| c.name()),
                        None => "nothing",
                    };
                let phantom =
                    m.told.first().is_some_and(|t| t.matched.is_none()) && m.first_truth().is_some();
                let key =
                    if phantom { format!("{truth}->phantom:{told}") } else { format!("{truth}->{told}") };
                *firsts.entry(key).or_default() += 1;
            }
            let firsts: Vec<String> = firsts.iter().map(|(k, n)| format!("{k}:{n}")).collect();
            println!("   first wrong: {}", firsts.join(" "));
            let mut per: std::collections::BTreeMap<&str, Vec<f64>> = Default::default();
            for m in &mine {
                if let (Some(l), Some(h)) = (m.latency_s(), m.first_truth()) {
                    per.entry(h.hazard.class.name()).or_default().push(l);
                }
            }
            for (k, mut v) in per {
                v.sort_by(f64::total_cmp);
                println!(
                    "   latency {k:12} n {:3} median {:4.0} ms  p90 {:4.0} ms",
                    v.len(),
                    1000.0 * v[v.len() / 2],
                    1000.0 * v[v.len() * 9 / 10]
                );
            }
            if std::env::var("BY").is_ok() {
                // Share right by sensor, speed and trajectory (sweeps with a hazard).
                let mut by: std::collections::BTreeMap<String, (usize, usize)> = Default::default();
                for m in mine.iter().filter(|m| m.first_truth().is_some()) {
                    let d = reach_distance_m(m).unwrap();
                    let bucket = if d < 3.0 {
                        "<3m"
                    } else if d < 3.5 {
                        "3-3.5m"
                    } else {
                        ">=3.5m"
                    };
                    for key in [
                        bucket.to_string(),
                        format!("{:?}", m.run.run.sensor),
                        format!("{} deg/s", m.run.run.omega_deg_s),
                        m.run.run.trajectory.to_string(),
                    ] {
                        let e = by.entry(key).or_default();
                        e.0 += m.final_right() as usize;
                        e.1 += 1;
                    }
                }
                let rows: Vec<String> = by
                    .iter()
                    .map(|(k, (r, n))| format!("{k} {:.0}% of {n}", 100.0 * *r as f64 / *n as f64))
                    .collect();
                println!("   by: {}", rows.join(", "));
            }
            if verbose {
                for m in &mine {
                    if !m.final_right() {
                        let d = reach_distance_m(m);
                        println!(
                            "   seed {} at {:.2?} m {} {} {:?} {} told {:?}",
                            m.run.run.seed,
                            d,
                            m.run.class.name(),
                            m.run.run.trajectory,
                            m.run.run.sensor,
                            m.run.run.omega_deg_s,
                            m.told
                                .iter()
                                .map(|t| (
                                    t.class.name(),
                                    (t.distance_m * 100.0).round() / 100.0,
                                    t.height_m.map(|h| (h * 100.0).round() / 100.0),
                                    t.matched,
                                    t.true_distance_m.map(|d| (d * 100.0).round() / 100.0)
                                ))
                                .collect::<Vec<_>>()
                        );
                    }
                }
            }
        }
    }
}

/// Print one run's hazards and samples (`SEED=n [HAND=trace|gait] [HELD=1] [PITCH=1] hazdiag`).
/// The first hazard's edge distance from the wrist when the beam first reached it, metres (the
/// sweep simulated again).
fn reach_distance_m(m: &HazardScore) -> Option<f64> {
    let h = m.first_truth()?;
    let scene = generate_scene(m.run.class, m.run.run.split, m.run.run.seed).unwrap();
    let (profile, _, _) = m.run.run.simulate_in(scene).unwrap();
    Some(h.hazard.edge_x_m - profile.samples[h.reach_index].origin[0])
}

fn dump(seed: u64, hand: HandClass) {
    let runs = hazard_suite(
        hand,
        if std::env::var("HELD").is_ok() { Split::HeldOut } else { Split::Tune },
        &[20.0, 45.0],
        &[SensorClass::Camera15, SensorClass::Camera30, SensorClass::Lidar100],
        std::env::var("SEEDS").ok().and_then(|v| v.parse().ok()).unwrap_or(2),
    );
    let r = runs.iter().find(|r| r.run.seed == seed).expect("seed");
    let scene = generate_scene(r.class, r.run.split, r.run.seed).unwrap();
    let (profile, _, _) = r.run.simulate_in(scene).unwrap();
    let samples = profile.measured();
    let input = if std::env::var("PITCH").is_ok() { Input::Pitch } else { Input::PitchAccel };
    for h in discover(&samples, input, r.run.sensor) {
        println!(
            "told {} id {} idx {} decided {} d {:.2} h {:?}",
            h.class.name(),
            h.id,
            h.index,
            h.decided_index,
            h.distance_m,
            h.height_m
        );
    }
    println!(
        "seen {:?}",
        vcane_sim::hazards::seen_hazards(
            &generate_scene(r.class, r.run.split, r.run.seed).unwrap(),
            &profile
        )
        .iter()
        .map(|h| (h.hazard.class.name(), h.reach_index, (h.hazard.edge_x_m * 100.0).round() / 100.0))
        .collect::<Vec<_>>()
    );
    let cfg = vcane_core::discover::DiscoverConfig {
        offset_forward_m: 0.13,
        ..vcane_core::discover::DiscoverConfig::DEFAULT
    };
    let mut finder = vcane_core::discover::HazardFinder::new(cfg, r.run.sensor.observation_noise());
    let mut gait = vcane_core::discover::GaitDetector::default();
    for (i, s) in samples.iter().enumerate() {
        let s =
            vcane_core::RangeSample { accel_m_s2: s.accel_m_s2.filter(|_| input == Input::PitchAccel), ..*s };
        if let Some(p) = s.pitch_rad {
            gait.update(s.t_s, p, s.accel_m_s2);
            print!("gait {:.3} {:.3} {} ", gait.levels()[0], gait.levels()[1], gait.walking() as u8);
        }
        let told = finder.push(&s);

        let st = finder.last_step().map(|st| format!("{:?}", st.status)).unwrap_or_default();
        for h in told.iter() {
            println!("     -> {} id {}", h.class.name(), h.id);
        }
        print!(
            "{st:12} walked {:.3} dz {:+.4} base {:?} ",
            finder.discoverer().walked_m(),
            finder.last_displacement_m(),
            finder.discoverer().reference().map(|b| (b.points(), (b.mean_z_m() * 1000.0).round() / 1000.0))
        );
        if let (Some(p), Some(rg)) = (s.pitch_rad, s.range_m) {
            let rr = rg + 0.13;
            println!(
                "{i:4} t {:.3} wrist {:.3},{:.3} x {:.3} z {:.3} seg {:?}",
                s.t_s,
                profile.samples[i].origin[0],
                profile.samples[i].origin[1],
                rr * p.cos(),
                rr * p.sin(),
                profile.samples[i].segment
            );
        }
    }
}
