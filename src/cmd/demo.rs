//! `vcane demo`: the README's main command. For now: a simulated upward pivot in front of the
//! built-in curb scene, written out as a profile CSV, ground truth and a plot.

use std::path::PathBuf;

use anyhow::{Context, Result};
use clap::{Args, Parser};

use crate::args::SimArgs;

/// Run the demonstration on built-in simulated data: a hand-held device pivoted upward in front
/// of a curb (sensor 12 cm ahead of the wrist, slight tremor, camera noise of a quarter pixel at
/// 15 Hz). Writes `profile.csv`, `truth.json` and `profile.svg` into the output folder and prints
/// a summary.
#[derive(Args)]
pub struct DemoArgs {
    /// Output folder (created if needed).
    #[arg(long, default_value = "vcane-demo", value_name = "DIR")]
    out: PathBuf,
    /// Seed of the simulated run.
    #[arg(long, default_value_t = 1)]
    seed: u64,
}

#[derive(Parser)]
struct Wrap {
    #[command(flatten)]
    sim: SimArgs,
}

pub fn run(a: DemoArgs) -> Result<()> {
    std::fs::create_dir_all(&a.out).with_context(|| format!("cannot create {}", a.out.display()))?;
    let seed = a.seed.to_string();
    let sim = Wrap::try_parse_from([
        "demo",
        "--scene",
        "curb-up",
        "--omega-deg-s",
        "20",
        "--offset-forward-m",
        "0.12",
        "--tremor-deg",
        "0.2",
        "--speed-variation",
        "0.1",
        "--noise",
        "camera:0.25",
        "--seed",
        &seed,
    ])?
    .sim;
    let setup = sim.setup()?;
    let profile = vcane_sim::simulate(&setup.scene, &setup.motion, &setup.sampling, &setup.noise)
        .map_err(anyhow::Error::msg)?;
    let (csv, truth, plot) = (a.out.join("profile.csv"), a.out.join("truth.json"), a.out.join("profile.svg"));
    super::profile::write_outputs(
        &profile,
        &setup.scene.name,
        setup.sampling.rate_hz,
        &csv,
        true,
        Some(&truth),
        Some(&plot),
    )?;
    let returns = profile.samples.iter().filter(|s| s.measured.range_m.is_some()).count();
    println!("vcane demo: {} ({})", setup.scene.name, setup.scene.description);
    println!(
        "  upward pivot {:.0} -> {:.0} deg at {:.0} deg/s, {} Hz: {} samples over {:.2} s, {} with a return",
        setup.motion.config().pitch_start_rad.to_degrees(),
        setup.motion.config().pitch_end_rad.to_degrees(),
        setup.motion.config().omega_rad_s.to_degrees(),
        setup.sampling.rate_hz,
        profile.samples.len(),
        setup.motion.duration_s(),
        returns
    );
    println!("  true transitions:");
    for t in &profile.transitions {
        println!(
            "    sample {:>3}  t = {:6.3} s  {:<12} {} -> {} m{}",
            t.index,
            t.t_s,
            format!("{:?}", t.kind),
            t.range_before_m.map_or("-".into(), |r| format!("{r:.3}")),
            t.range_after_m.map_or("-".into(), |r| format!("{r:.3}")),
            if t.hazard { "" } else { "  (not a hazard)" }
        );
    }
    println!("  wrote {}, {}, {}", csv.display(), truth.display(), plot.display());
    Ok(())
}
