//! `vcane eval`: the detection suite against the simulator's truth.

use std::path::PathBuf;

use anyhow::{Context, Result, bail};
use clap::Args;
use serde::Serialize;
use vcane_core::track::tuned;
use vcane_eval::detectors::{DetectorSpec, ModelChoice, standard_detectors};
use vcane_eval::plot::{Chart, Series, Style, render_svg};
use vcane_eval::suite::{HandClass, RunResult, SensorClass, Split, Summary, evaluate, suite, summarise};

use crate::args::parse_list;

/// Run the feature-detection suite: built-in scenes x trajectories (up, up-down) x angular
/// speeds x sensors (camera at 15, 30 and 50 Hz, lidar at 100 Hz) x seeds, for a standing real
/// hand (sensor 8-18 cm ahead of the wrist, tremor, +-20% speed, gyro drift, 0.4% spurious
/// returns, 1% dropouts), the paper's lab conditions, and a walking person (the hand's motion
/// from the real hand-imu traces, or from the parametric gait; cameras at 15 and 30 Hz and the
/// lidar, 20 and 45 deg/s); every detector, with one setting for every hand, is scored against
/// the truth. The held-out split (the default, and the README's figures) uses other seeds, other
/// traces and wider ranges of conditions than the tuning split.
///
/// Prints the tables; writes `results.json` (every run), `summary.md` and
/// `recall_vs_speed.svg` into `--out`.
#[derive(Args)]
pub struct EvalArgs {
    /// Seeds per combination.
    #[arg(long, default_value_t = 2)]
    seeds: u64,
    /// Angular speeds of the real-hand suite, deg/s.
    #[arg(long, default_value = "7,20,45", value_name = "DEG_S,...")]
    omegas_deg_s: String,
    /// Output folder.
    #[arg(long, default_value = "vcane-eval", value_name = "DIR")]
    out: PathBuf,
    /// Only these detectors (comma-separated names; see the table).
    #[arg(long, value_name = "NAMES")]
    detectors: Option<String>,
    /// The range-only detector's turn jerk (how freely the hand's speed may change; see
    /// `vcane detect --help`) [default: the tuned 0.1].
    #[arg(long, value_name = "J")]
    turn_jerk: Option<f64>,
    /// Which split: `held-out` (reported) or `tune`.
    #[arg(long, default_value = "held-out", value_name = "SPLIT")]
    split: String,
    /// Only these hands (comma-separated: real, paper, walk-trace, walk-gait).
    #[arg(long, value_name = "HANDS")]
    hands: Option<String>,
    /// Which suites: `features` (edges against the true transitions), `hazards` (environment
    /// discovery: generated scenes of every hazard class and bare floors, scored on the class
    /// of the first hazard told, height, distance and latency), `approach` (the same scenes
    /// swept up and down six times on the way to them: one id per hazard, told again on each
    /// sweep, distances as it nears, ghosts), `crossing` (walking on over a curb: told before
    /// the feet reach it, phantoms of the body's climb after), or `all`.
    #[arg(long, default_value = "all", value_name = "SUITE")]
    suite: String,
    /// Also the robustness curves: recall and false features per sweep of the walking gait
    /// model with its vertical bob set to 0, 1, 2, 3 and 4 cm peak, and with its pitch wobble
    /// set to 0, 1, 2, 3 and 4 deg RMS.
    #[arg(long)]
    bob_curve: bool,
}

#[derive(Serialize)]
struct Doc<'a> {
    summary: Vec<(String, String, Summary)>,
    runs: &'a [RunResult],
}

pub fn run(a: EvalArgs) -> Result<()> {
    let omegas = parse_list(&a.omegas_deg_s).map_err(|e| anyhow::anyhow!("--omegas-deg-s: {e}"))?;
    if omegas.is_empty() || a.seeds == 0 {
        bail!("need at least one angular speed and one seed");
    }
    let mut dets = standard_detectors();
    if let Some(list) = &a.detectors {
        let want: Vec<&str> = list.split(',').map(str::trim).collect();
        dets.retain(|d| want.contains(&d.name));
        if dets.is_empty() {
            bail!("--detectors {list}: none known (known: {})", names().join(", "));
        }
    }
    if let Some(j) = a.turn_jerk {
        if !(0.0..=tuned::TURN_JERK_MAX).contains(&j) {
            bail!("--turn-jerk {j} must be between 0 and {}", tuned::TURN_JERK_MAX);
        }
        for d in &mut dets {
            if let DetectorSpec::Tracker { model: ModelChoice::RangeOnly, turn_jerk, .. } = &mut d.spec {
                *turn_jerk = j;
            }
        }
    }
    let split = match a.split.as_str() {
        "held-out" => Split::HeldOut,
        "tune" => Split::Tune,
        other => bail!("--split {other:?}: use held-out or tune"),
    };
    let mut hands = HandClass::ALL.to_vec();
    if let Some(list) = &a.hands {
        let want: Vec<&str> = list.split(',').map(str::trim).collect();
        for w in &want {
            if !["real", "paper", "walk-trace", "walk-gait"].contains(w) {
                bail!("--hands {list}: unknown hand {w:?} (use real, paper, walk-trace, walk-gait)");
            }
        }
        hands.retain(|h| {
            want.contains(&match h {
                HandClass::Real => "real",
                HandClass::Paper => "paper",
                HandClass::WalkTrace => "walk-trace",
                HandClass::WalkGait => "walk-gait",
            })
        });
    }
    if hands.contains(&HandClass::WalkTrace)
        && vcane_eval::suite::traces().map_err(anyhow::Error::msg)?.is_none()
    {
        if std::env::var("CI").as_deref() == Ok("true") {
            bail!("the hand-imu traces (../shared/data/hand-imu) are absent under CI=true");
        }
        eprintln!(
            "warning: the hand-imu traces (../shared/data/hand-imu) are absent: no walking-trace sweeps"
        );
        hands.retain(|h| *h != HandClass::WalkTrace);
    }
    let (features, hazards, approach, crossing) = match a.suite.as_str() {
        "all" => (true, true, true, true),
        "features" => (true, false, false, false),
        "hazards" => (false, true, false, false),
        "approach" => (false, false, true, false),
        "crossing" => (false, false, false, true),
        other => bail!("--suite {other:?}: use features, hazards, approach, crossing or all"),
    };
    std::fs::create_dir_all(&a.out).with_context(|| format!("cannot create {}", a.out.display()))?;
    if hazards {
        run_hazards(&hands, split, a.seeds, &a.out)?;
    }
    if approach {
        run_approach(&hands, split, a.seeds, &a.out)?;
    }
    if crossing {
        run_crossing(&hands, split, a.seeds, &a.out)?;
    }
    if !features {
        return Ok(());
    }
    let names: Vec<&str> = dets.iter().map(|d| d.name).collect();
    let walking_sensors = [SensorClass::Camera15, SensorClass::Camera30, SensorClass::Lidar100];
    let walking_omegas: Vec<f64> = omegas.iter().copied().filter(|w| (20.0..=45.0).contains(w)).collect();
    let mut runs = Vec::new();
    for &h in &hands {
        runs.extend(match h {
            HandClass::Real => suite(h, split, &omegas, &SensorClass::ALL, a.seeds),
            HandClass::Paper => suite(h, split, &[7.0], &[SensorClass::Camera15], a.seeds * 3),
            HandClass::WalkTrace | HandClass::WalkGait => {
                suite(h, split, &walking_omegas, &walking_sensors, a.seeds)
            }
        });
    }
    eprintln!("vcane eval: {} sweeps x {} detectors", runs.len(), dets.len());
    let t = std::time::Instant::now();
    let results = evaluate(&runs, &dets).map_err(anyhow::Error::msg)?;
    eprintln!("  done in {:.1} s", t.elapsed().as_secs_f64());
    let mut md = String::from("## Feature detection on the simulated suite\n\n");
    if a.bob_curve {
        md += "### Robustness: walking gait model, vertical bob or pitch wobble fixed\n\n| detector | bob (cm peak) | wobble (deg RMS) | sweeps | recall | false/sweep |\n|---|---|---|---|---|---|\n";
        let curve: Vec<(Option<f64>, Option<f64>)> = [0.0, 1.0, 2.0, 3.0, 4.0]
            .iter()
            .map(|&b| (Some(b), None))
            .chain([0.0, 1.0, 2.0, 3.0, 4.0].iter().map(|&w| (None, Some(w))))
            .collect();
        for d in &dets {
            for &(bob_cm, wobble_deg) in &curve {
                let mut rs = suite(HandClass::WalkGait, split, &walking_omegas, &walking_sensors, a.seeds);
                for r in &mut rs {
                    r.bob_peak_m = bob_cm.map(|b| b / 100.0);
                    r.wobble_rms_rad = wobble_deg.map(f64::to_radians);
                }
                let res = evaluate(&rs, std::slice::from_ref(d)).map_err(anyhow::Error::msg)?;
                let s = summarise(&res);
                let show = |v: Option<f64>| v.map_or("drawn".to_string(), |v| format!("{v:.0}"));
                md += &format!(
                    "| {} | {} | {} | {} | {:.1}% | {:.3} |\n",
                    d.name,
                    show(bob_cm),
                    show(wobble_deg),
                    s.runs,
                    100.0 * s.recall,
                    s.false_alarms_per_sweep
                );
            }
        }
        md += "\n";
    }
    md += &vcane_eval::report::standard(&results, &names);
    md += "\n### By hazard class\n\n";
    md += &vcane_eval::report::by_class(&results, &names);
    md += "\n### By the edge's range (the nearer side)\n\n";
    md += &vcane_eval::report::by_range(&results, &names);
    println!("{md}");
    let mut summary = Vec::new();
    for d in &names {
        for &h in &hands {
            let s = summarise(results.iter().filter(|r| r.detector == *d && r.run.hand == h));
            summary.push((d.to_string(), h.name().to_string(), s));
        }
    }
    vcane_io::write_json_atomic(&a.out.join("results.json"), &Doc { summary, runs: &results })?;
    vcane_io::write_atomic(&a.out.join("summary.md"), md.as_bytes())?;
    // Recall against angular speed, real hand.
    let palette = [
        (0, 0, 0),
        (150, 150, 150),
        (230, 130, 0),
        (120, 60, 160),
        (20, 150, 60),
        (31, 90, 200),
        (210, 30, 30),
    ];
    let series = names
        .iter()
        .enumerate()
        .map(|(i, d)| {
            let pts = omegas
                .iter()
                .map(|&w| {
                    let s = summarise(results.iter().filter(|r| {
                        r.detector == *d && r.run.hand == HandClass::Real && r.run.omega_deg_s == w
                    }));
                    (w, 100.0 * s.recall)
                })
                .collect();
            Series::new(*d, pts, Style::Line, palette[i % palette.len()])
        })
        .collect();
    let chart = Chart {
        title: "Recall against angular speed (real hand)".into(),
        x_label: "angular speed (deg/s)".into(),
        y_label: "recall (%)".into(),
        series,
        y_range: Some((0.0, 100.0)),
    };
    render_svg(&chart, &a.out.join("recall_vs_speed.svg")).map_err(anyhow::Error::msg)?;
    eprintln!("  wrote {}", a.out.display());
    Ok(())
}

/// The approach suite: its table to standard output and `approach.md`, every run to
/// `approach.json`.
fn run_approach(hands: &[HandClass], split: Split, seeds: u64, out: &std::path::Path) -> Result<()> {
    use vcane_eval::approach::{HANDS, INPUTS, approach_runs, evaluate_approaches, report};
    let hands: Vec<HandClass> = HANDS.iter().copied().filter(|h| hands.contains(h)).collect();
    let runs: Vec<_> = hands.iter().flat_map(|&h| approach_runs(h, split, seeds)).collect();
    eprintln!(
        "vcane eval: {} approaches ({}) x {} inputs",
        runs.len(),
        vcane_eval::approach::CYCLES,
        INPUTS.len()
    );
    let t = std::time::Instant::now();
    let scores = evaluate_approaches(&runs, &INPUTS).map_err(anyhow::Error::msg)?;
    eprintln!("  done in {:.1} s", t.elapsed().as_secs_f64());
    let md =
        format!("## Environment discovery across sweeps: approaches\n\n{}", report(&scores, &hands, &INPUTS));
    publish(out, "approach", &md, &scores)
}

/// The crossing suite: its table to standard output and `crossing.md`, every run to
/// `crossing.json`.
fn run_crossing(hands: &[HandClass], split: Split, seeds: u64, out: &std::path::Path) -> Result<()> {
    use vcane_eval::crossing::{HANDS, INPUTS, crossing_runs, evaluate_crossings, report};
    let hands: Vec<HandClass> = HANDS.iter().copied().filter(|h| hands.contains(h)).collect();
    let runs: Vec<_> = hands.iter().flat_map(|&h| crossing_runs(h, split, seeds)).collect();
    eprintln!("vcane eval: {} curb crossings x {} inputs", runs.len(), INPUTS.len());
    let t = std::time::Instant::now();
    let scores = evaluate_crossings(&runs, &INPUTS).map_err(anyhow::Error::msg)?;
    eprintln!("  done in {:.1} s", t.elapsed().as_secs_f64());
    let md = format!(
        "## Environment discovery while walking over a curb: crossings\n\n{}",
        report(&scores, &hands, &INPUTS)
    );
    publish(out, "crossing", &md, &scores)
}

/// A suite's tables to standard output and `{stem}.md`, every run to `{stem}.json`.
fn publish(out: &std::path::Path, stem: &str, md: &str, runs: &impl serde::Serialize) -> Result<()> {
    println!("{md}");
    vcane_io::write_atomic(&out.join(format!("{stem}.md")), md.as_bytes())?;
    vcane_io::write_json_atomic(&out.join(format!("{stem}.json")), runs)?;
    Ok(())
}

/// The hazard suite: tables to standard output and `hazards.md`, every run to `hazards.json`.
fn run_hazards(hands: &[HandClass], split: Split, seeds: u64, out: &std::path::Path) -> Result<()> {
    use vcane_eval::hazards::{HANDS, Input, evaluate_hazards, report, standard_runs};
    let hands: Vec<HandClass> = HANDS.iter().copied().filter(|h| hands.contains(h)).collect();
    let runs = standard_runs(&hands, split, seeds);
    eprintln!("vcane eval: {} hazard sweeps x {} inputs", runs.len(), Input::ALL.len());
    let t = std::time::Instant::now();
    let scores = evaluate_hazards(&runs, &Input::ALL).map_err(anyhow::Error::msg)?;
    eprintln!("  done in {:.1} s", t.elapsed().as_secs_f64());
    let md = format!(
        "## Environment discovery: hazards on generated scenes\n\n{}",
        report(&scores, &hands, &Input::ALL)
    );
    publish(out, "hazards", &md, &scores)
}

fn names() -> Vec<&'static str> {
    standard_detectors().iter().map(|d| d.name).collect()
}
