//! `vcane demo`: the README's main command. A simulated walk up to a curb and then a staircase,
//! through the whole chain of the device: camera frames -> ranges -> features -> cues.

use std::path::PathBuf;
use std::sync::{Arc, Mutex};

use anyhow::{Context, Result};
use clap::Args;
use vcane_core::discover::Hazard;
use vcane_pipeline::source::SimCamera;
use vcane_pipeline::{Config, RunOptions};
use vcane_sim::hazards::{SeenHazard, TrueHazard};
use vcane_sim::sequence::{SequenceConfig, true_line};
use vcane_sim::{NoiseConfig, Profile, SamplingConfig, TransitionKind, presets};

use crate::cmd::hazard_cues::{self, Discovery};

/// Run the demonstration on built-in simulated data: a person walks towards a 15 cm curb, up
/// onto it and on towards five steps up, sweeping a hand-held device like a cane (their hand
/// bobbing and wobbling with each step, the sensor 12 cm ahead of the wrist, an IMU's drifting
/// pitch and its acceleration). The simulated device is assembled with a small misalignment; it
/// first calibrates itself on a wall at known distances, then every camera frame of the walk
/// goes through spot detection, light compensation and ranging, the range profile through the
/// tracker that follows a walking hand (`pitch-accel`), and the features and hazards become
/// cues.
///
/// Writes into `--out`: `cues.wav` (the cue track), `hazard-cues.wav` (the same with the
/// hazards' patterns), `profile.svg` (ranges, features, truth), `session.jsonl` (the recording
/// `vcane replay` reproduces), `features.jsonl` (features and hazards), `calib.json`; prints
/// what was detected and the hazards told against the truth, and how long each stage took.
#[derive(Args)]
pub struct DemoArgs {
    /// Output folder (created if needed).
    #[arg(long, default_value = "vcane-demo", value_name = "DIR")]
    out: PathBuf,
    /// Seed of the simulated walk.
    #[arg(long, default_value_t = 1)]
    seed: u64,
}

/// The walk ([`vcane_sim::presets`]): its sweeps, and where it stops: this far before the
/// stairs' first riser (at `DEMO_STAIRS_X_M` in the built-in scene), metres.
const DEMO_SWEEPS: u32 = 5;
const DEMO_STOP_M: f64 = 1.0;
const DEMO_STAIRS_X_M: f64 = 8.0;

/// A told hazard's edge farther than this from a true one is not it, metres.
const MATCH_M: f64 = 0.5;

/// A true hazard in words: "step up 15 cm", "stairs up 5 x 17 cm", "ramp up 6 deg".
fn truth_words(h: &TrueHazard) -> String {
    let words = vcane_io::speech::class_words(h.class);
    let cm = |m: f64| format!("{:.0} cm", 100.0 * m.abs());
    match (h.steps, h.height_m, h.slope_rad) {
        (Some(n), Some(rise), _) => format!("{words} {n} x {}", cm(rise)),
        (_, _, Some(a)) => format!("{words} {:.0} deg", a.to_degrees().abs()),
        (_, Some(z), _) => format!("{words} {}", cm(z)),
        _ => words.to_string(),
    }
}

/// Print the hazards told against the ones the walk reached: "step up 15 cm at 1.8 m: told
/// step_up 14 cm at 1.76 m after 210 ms".
fn print_hazards(seen: &[SeenHazard], told: &[Hazard], profile: &Profile, offset_m: f64) {
    let wrist_x = |t_s: f64| {
        let i = profile.samples.partition_point(|s| s.t_s < t_s).min(profile.samples.len().saturating_sub(1));
        profile.samples.get(i).map_or(0.0, |s| s.origin[0] - offset_m * s.true_pitch_rad.cos())
    };
    let edge = |h: &Hazard| h.distance_m + wrist_x(h.decided_t_s);
    println!("\n  hazards the walk reached and what the device told (discoverer on the recorded samples):");
    let mut matched_ids: Vec<u32> = Vec::new();
    for s in seen {
        let near = |h: &&Hazard| (edge(h) - s.hazard.edge_x_m).abs() <= MATCH_M;
        let first = told.iter().filter(near).find(|h| h.decided_t_s >= s.reach_t_s - 0.2);
        let Some(h) = first else {
            println!("    {}: NOT TOLD", truth_words(&s.hazard));
            continue;
        };
        matched_ids.extend(told.iter().filter(near).map(|h| h.id));
        let true_d = s.hazard.edge_x_m - wrist_x(h.decided_t_s);
        let later: Vec<String> = told
            .iter()
            .filter(|k| k.id == h.id && k.class != h.class)
            .map(vcane_eval::figures::hazard_label)
            .collect();
        // Seen again on later sweeps: the same id told again, nearer as the walk goes on.
        let again: Vec<&Hazard> = told.iter().filter(|k| k.id == h.id && k.sightings > 1).collect();
        let again = again.last().map_or(String::new(), |last| {
            format!("; seen again {} time(s), last at {:.2} m", again.len(), last.distance_m)
        });
        println!(
            "    {} at {:.2} m: told {} at {:.2} m after {:.0} ms{}{again}",
            truth_words(&s.hazard),
            true_d,
            vcane_eval::figures::hazard_label(h),
            h.distance_m,
            1e3 * (h.decided_t_s - s.reach_t_s),
            if later.is_empty() { String::new() } else { format!(", then {}", later.join(", then ")) }
        );
    }
    let told_ids = |f: &dyn Fn(u32) -> bool| {
        let mut ids: Vec<u32> = told.iter().map(|h| h.id).filter(|&id| f(id)).collect();
        ids.sort_unstable();
        ids.dedup();
        ids.len()
    };
    let told_right =
        seen.iter().filter(|s| told.iter().any(|h| (edge(h) - s.hazard.edge_x_m).abs() <= MATCH_M)).count();
    println!(
        "  {told_right} of {} hazards told; {} hazard(s) told in all (sweep after sweep), {} matching none",
        seen.len(),
        told_ids(&|_| true),
        told_ids(&|id| !matched_ids.contains(&id)),
    );
}

fn ms(v: &mut [f64], q: f64) -> f64 {
    if v.is_empty() {
        return 0.0;
    }
    v.sort_by(f64::total_cmp);
    1e3 * v[((v.len() - 1) as f64 * q).round() as usize]
}

pub fn run(a: DemoArgs) -> Result<()> {
    let t_start = std::time::Instant::now();
    std::fs::create_dir_all(&a.out).with_context(|| format!("cannot create {}", a.out.display()))?;
    let mut scene = vcane_sim::library::builtin("walk-curb-stairs")?;
    println!("vcane demo: {}", scene.description);
    // The device and its self-calibration.
    let (cfg, fitted) = vcane_pipeline::calibration::simulated_device(a.seed)?;
    let calib = fitted.calibration;
    let device = cfg.device;
    let line = true_line(&device);
    let band = {
        let y = line.origin().1.round() as usize;
        Some((y.saturating_sub(60), (y + 60).min(device.camera.height)))
    };
    vcane_io::write_json_atomic(&a.out.join("calib.json"), &calib)?;
    println!(
        "  calibration: epipolar line at row {:.2} (true {:.2}), RMS {:.2} px; range model RMS {:.3} px",
        fitted.line.line.origin().1,
        line.origin().1,
        fitted.line.rms_px,
        fitted.fit.map_or(0.0, |f| f.rms_px)
    );
    // The walk: a person at a cautious walking pace, the hand bobbing and wobbling with each
    // step, the body stepping up onto the curb, to DEMO_STOP_M before the stairs.
    let motion = presets::cane_walk(&mut scene, DEMO_STAIRS_X_M - DEMO_STOP_M, DEMO_SWEEPS, a.seed)
        .map_err(anyhow::Error::msg)?;
    let sampling = SamplingConfig { rate_hz: 15.0, ..SamplingConfig::default() };
    let (pitch, accel) = presets::mems_imu();
    let noise = NoiseConfig { pitch, accel: Some(accel), seed: a.seed, ..NoiseConfig::EXACT };
    let profile = vcane_sim::simulate(&scene, &motion, &sampling, &noise).map_err(anyhow::Error::msg)?;
    let truth = profile.transitions.clone();
    let sim_profile = profile.clone();
    let n = profile.samples.len();
    println!(
        "  walk: {:.1} s, {n} frames at 15 Hz, {DEMO_SWEEPS} sweeps at {} deg/s, walking at {} m/s ({} Hz steps: \
         {:.1} cm of bob, {} deg of wobble; up the curb with the body), an IMU's pitch and acceleration",
        motion.duration_s(),
        presets::OMEGA_DEG_S,
        presets::WALK_M_S,
        presets::STEP_HZ,
        100.0 * presets::BOB_PEAK_M,
        presets::WOBBLE_DEG,
    );
    let bar = indicatif::ProgressBar::new(n as u64);
    let bar2 = bar.clone();
    let timings = Arc::new(Mutex::new((Vec::new(), Vec::new())));
    let source = SimCamera::new(
        &scene,
        profile,
        &SequenceConfig { rows: band, ..cfg.clone() },
        15.0,
        &calib,
        Box::new(move || bar2.inc(1)),
        timings.clone(),
    );
    let config = Config::default();
    let patterns = config.patterns().map_err(anyhow::Error::msg)?;
    let wav = a.out.join("cues.wav");
    let sinks = vec![
        vcane_pipeline::sink::open(&format!("wav:{}", wav.display()), patterns, config.range_cue())
            .map_err(anyhow::Error::msg)?,
    ];
    let session = a.out.join("session.jsonl");
    let report = vcane_pipeline::run(
        Box::new(source),
        sinks,
        &config,
        &RunOptions {
            record: Some(session.clone()),
            source_name: "demo:walk-curb-stairs".into(),
            keep_events: true,
            ..Default::default()
        },
    );
    bar.finish_and_clear();
    if let Some(e) = &report.error {
        anyhow::bail!("{e}");
    }
    // Against the truth.
    let score = vcane_eval::score::score(&truth, &report.features, 15.0, n);
    println!("\n  true hazards and what the device decided:");
    for h in &score.hazards {
        let t = truth.iter().find(|t| t.index as u64 == h.index);
        println!(
            "    t = {:5.2} s  {:<12}  {}",
            t.map_or(0.0, |t| t.t_s),
            h.class.name(),
            match (h.found, h.delay_samples, h.kind_correct) {
                (true, Some(d), Some(k)) =>
                    format!("found, {d} sample(s) later{}", if k { "" } else { " (kind differs)" }),
                _ => "MISSED".to_string(),
            }
        );
    }
    let found = score.hazards.iter().filter(|h| h.found).count();
    println!(
        "  {found} of {} hazards found; {} false alarms; {} features in all",
        score.hazards.len(),
        score.false_alarms,
        report.features.len()
    );
    // The plot: the ranges the device measured, its features, the truth.
    let session_read = vcane_io::session::read_session(&session).map_err(anyhow::Error::msg)?;
    let samples: Vec<vcane_core::RangeSample> = session_read
        .records
        .iter()
        .filter_map(|r| match r {
            vcane_io::session::Record::Sample { t_s, range_m, pitch_rad, accel_m_s2 } => {
                Some(vcane_core::RangeSample {
                    t_s: *t_s,
                    range_m: *range_m,
                    pitch_rad: *pitch_rad,
                    accel_m_s2: *accel_m_s2,
                })
            }
            _ => None,
        })
        .collect();
    let has_accel = samples.iter().any(|s| s.accel_m_s2.is_some());
    let mut tracker = config.tracker(true, has_accel).map_err(anyhow::Error::msg)?;
    let noise = config.observation_noise().map_err(anyhow::Error::msg)?;
    let mut discovery = Discovery::new(config.tracker.offset_forward_m, noise);
    let filtered: Vec<Option<f64>> = samples
        .iter()
        .map(|s| {
            let step = tracker.push(s);
            discovery.push(s);
            step.filtered_m
        })
        .collect();
    let hazards = discovery.finish();
    vcane_io::atomic::write_atomic_with(&a.out.join("features.jsonl"), |w| {
        vcane_io::features::write_events(w, &report.features, &hazards)
    })?;
    let seen = vcane_sim::hazards::seen_hazards(&scene, &sim_profile);
    print_hazards(&seen, &hazards, &sim_profile, presets::OFFSET_M);
    hazard_cues::render_wav(
        &a.out.join("hazard-cues.wav"),
        &samples,
        &report.features,
        &hazards,
        (patterns, config.range_cue()),
        false,
    )?;
    let truth_t: Vec<f64> = truth
        .iter()
        .filter(|t| {
            t.hazard
                && matches!(
                    t.kind,
                    TransitionKind::JumpNearer | TransitionKind::JumpFarther | TransitionKind::Crease
                )
        })
        .map(|t| t.t_s)
        .collect();
    let chart = vcane_eval::figures::detection_chart(
        "Demo: walking up to a curb and a staircase (camera frames -> ranges -> features)",
        &samples,
        &filtered,
        &report.features,
        &truth_t,
    );
    vcane_eval::plot::render_svg(&chart, &a.out.join("profile.svg")).map_err(anyhow::Error::msg)?;
    // Stage timings.
    let (mut render, mut ranging) = timings.lock().map(|g| g.clone()).unwrap_or_default();
    println!("\n  stage timings (per frame / sample):");
    println!(
        "    simulator, rendering a frame      median {:7.3} ms  p99 {:7.3} ms",
        ms(&mut render, 0.5),
        ms(&mut render, 0.99)
    );
    println!(
        "    ranging (spot, exposure, Eq 1)     median {:7.3} ms  p99 {:7.3} ms",
        ms(&mut ranging, 0.5),
        ms(&mut ranging, 0.99)
    );
    for l in &report.latency {
        if l.n > 0 {
            println!("    {:<34} median {:7.3} ms  p99 {:7.3} ms", l.stage, 1e3 * l.median_s, 1e3 * l.p99_s);
        }
    }
    println!("  {} samples, {} dropped", report.samples, report.dropped);
    println!(
        "\n  wrote {}: cues.wav, hazard-cues.wav, profile.svg, session.jsonl (replay: vcane replay {}), features.jsonl, calib.json",
        a.out.display(),
        session.display()
    );
    println!("  done in {:.1} s", t_start.elapsed().as_secs_f64());
    Ok(())
}
