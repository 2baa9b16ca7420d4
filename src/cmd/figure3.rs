//! `vcane figure3`: the ranging accuracy report.

use std::path::PathBuf;

use anyhow::{Context, Result};
use clap::Args;
use vcane_eval::accuracy::{AccuracyConfig, run as run_report};
use vcane_eval::plot::{Chart, Series, Style, colors, render_svg};

/// Reproduce the paper's Figure 3 on simulated frames: a misaligned device self-calibrates (the
/// epipolar line by RANSAC and TLS, the range model from frames at known distances), then
/// measures walls from 0.5 to 3.5 m, `--frames` frames each, about a fifth of them holding a
/// highlight or a lamp. Plots the standard deviation of the range error against DeltaD/sqrt(12)
/// and the bias; reports gross errors of the matched filters and of the brightest-pixel
/// reference. Writes `figure3.svg`, `figure3_bias.svg` and `figure3.json`.
#[derive(Args)]
pub struct Figure3Args {
    /// Output folder.
    #[arg(long, value_name = "DIR")]
    out: PathBuf,
    /// Frames per distance (the paper averaged over more than 500).
    #[arg(long, default_value_t = 500)]
    frames: usize,
    /// Seed of the simulated device's misalignment.
    #[arg(long, default_value_t = 7)]
    device_seed: u64,
}

pub fn run(a: Figure3Args) -> Result<()> {
    std::fs::create_dir_all(&a.out).with_context(|| format!("cannot create {}", a.out.display()))?;
    let cfg = AccuracyConfig { frames: a.frames.max(20), device_seed: a.device_seed, ..Default::default() };
    let t = std::time::Instant::now();
    let r = run_report(&cfg).map_err(anyhow::Error::msg)?;
    println!(
        "epipolar line: y = {:.2} + {:.5} (x - cx), true {:.2} + {:.5}; {} of {} frames inliers, RMS {:.2} px",
        r.line.y_at_cx,
        r.line.slope,
        r.line.true_y_at_cx,
        r.line.true_slope,
        r.line.inliers,
        r.line.frames,
        r.line.rms_px
    );
    println!("range model fit: RMS {:.3} px\n", r.range_fit_rms_px);
    println!(
        "| range (m) | std (mm) | DeltaD/sqrt12 (mm) | std / (DeltaD/sqrt12) | bias (mm) | bias (% of range) | gross | missed | gross, brightest pixel |"
    );
    println!("|---|---|---|---|---|---|---|---|---|");
    for d in &r.results {
        println!(
            "| {:.2} | {:.2} | {:.2} | {:.2} | {:+.2} | {:+.3} | {} | {} | {} |",
            d.range_m,
            d.std_m * 1e3,
            d.quantisation_sigma_m * 1e3,
            d.std_m / d.quantisation_sigma_m,
            d.bias_m * 1e3,
            100.0 * d.bias_m / d.range_m,
            d.gross,
            d.missed,
            d.gross_reference
        );
    }
    let frames: usize = r.results.iter().map(|d| d.frames).sum();
    let with_d: usize = r.results.iter().map(|d| d.frames_with_distractor).sum();
    println!(
        "\n{frames} frames ({:.0}% with a distractor): gross errors {:.2}% (on frames with a distractor {:.2}%); brightest pixel on frames with a distractor {:.1}%",
        100.0 * with_d as f64 / frames.max(1) as f64,
        100.0 * r.gross_rate(),
        100.0 * r.gross_rate_with_distractor(),
        100.0 * r.reference_gross_rate_with_distractor()
    );
    let mm = |f: &dyn Fn(&vcane_eval::accuracy::DistanceResult) -> f64| -> Vec<(f64, f64)> {
        r.results.iter().map(|d| (d.range_m, f(d) * 1e3)).collect()
    };
    let chart = Chart {
        title: "Figure 3 (top): standard deviation of the range error".into(),
        x_label: "distance (m)".into(),
        y_label: "mm".into(),
        series: vec![
            Series::new("measured, sub-pixel", mm(&|d| d.std_m), Style::Line, colors::BLUE),
            Series::new("DeltaD/sqrt(12)", mm(&|d| d.quantisation_sigma_m), Style::Line, colors::RED),
        ],
        y_range: None,
    };
    render_svg(&chart, &a.out.join("figure3.svg")).map_err(anyhow::Error::msg)?;
    let chart = Chart {
        title: "Figure 3 (bottom): magnitude of the bias".into(),
        x_label: "distance (m)".into(),
        y_label: "mm".into(),
        series: vec![Series::new(
            "|bias| after calibration",
            mm(&|d| d.bias_m.abs()),
            Style::Line,
            colors::BLUE,
        )],
        y_range: None,
    };
    render_svg(&chart, &a.out.join("figure3_bias.svg")).map_err(anyhow::Error::msg)?;
    vcane_io::write_json_atomic(&a.out.join("figure3.json"), &r)?;
    eprintln!("wrote {} ({:.1} s)", a.out.display(), t.elapsed().as_secs_f64());
    Ok(())
}
