//! `vcane figure1`: the paper's Figure 1.

use std::path::PathBuf;

use anyhow::{Context, Result};
use clap::Args;

/// Reproduce Figure 1: range against pitch for a wall, a 20 cm step and a 20 cm drop-off, for an
/// ideal upward pivot about the sensor's optical centre (axis at 1 m) at 0.6 deg steps.
/// Writes `figure1.svg` and `figure1.csv`.
#[derive(Args)]
pub struct Figure1Args {
    /// Output folder (created if needed).
    #[arg(long, value_name = "DIR")]
    out: PathBuf,
}

pub fn run(a: Figure1Args) -> Result<()> {
    std::fs::create_dir_all(&a.out).with_context(|| format!("cannot create {}", a.out.display()))?;
    let fig = vcane_eval::figures::figure1().map_err(anyhow::Error::msg)?;
    vcane_eval::figures::write_figure1(&fig, &a.out).map_err(anyhow::Error::msg)?;
    println!(
        "Figure 1: {} pitches from {:.1} to {:.1} deg; wrote {} and {}",
        fig.pitch_deg.len(),
        fig.pitch_deg.first().copied().unwrap_or(0.0),
        fig.pitch_deg.last().copied().unwrap_or(0.0),
        a.out.join("figure1.svg").display(),
        a.out.join("figure1.csv").display()
    );
    Ok(())
}
