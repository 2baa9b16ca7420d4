//! `vcane simulate`: camera frames of a simulated pivot.

use std::path::PathBuf;

use anyhow::{Context, Result, bail};
use clap::Args;
use vcane_io::frames::{Frame, FrameInfo, SIDECAR, Sequence, write_pgm};
use vcane_sim::camera::Device;
use vcane_sim::sequence::{SequenceConfig, render_sequence};

use crate::args::SimArgs;

/// Render the camera frames a triangulation device records while pivoted in front of a scene:
/// a misaligned device (its epipolar line is not where the design puts it), the laser spot
/// (Eq 6 size, speckle, motion blur), ambient light, highlights and lamps, noise, 8-bit
/// saturation, and the device's own light compensation choosing each frame's exposure.
///
/// Writes `frame000000.pgm`, ... (names sort in time order) and `sequence.json` (per frame: time,
/// integration time, gain, true spot position, true range) into `--out`.
#[derive(Args)]
pub struct SimulateArgs {
    #[command(flatten)]
    sim: SimArgs,
    /// Output folder (created if needed).
    #[arg(long, value_name = "DIR")]
    out: PathBuf,
    /// Seed of the device's mechanical misalignment (the same seed is the same device).
    #[arg(long, default_value_t = 7)]
    device_seed: u64,
    /// Ambient light behind the optical filter, electrons per second per pixel.
    #[arg(long, default_value_t = 1.0e5, value_name = "E_S")]
    ambient: f64,
    /// New distractors (highlights, lamps) per frame; each lasts 1-5 frames.
    #[arg(long, default_value_t = 0.07, value_name = "RATE")]
    distractors: f64,
    /// Instead of the pivot, render the device's calibration set: a wall at 13 known distances
    /// from 0.5 to 3.5 m, 3 frames each, and write `distances.csv` (`file,range_m`) for
    /// `vcane calibrate --distances`.
    #[arg(long)]
    calibration: bool,
}

pub fn run(a: SimulateArgs) -> Result<()> {
    if !(a.ambient >= 0.0 && a.ambient.is_finite() && (0.0..=1.0).contains(&a.distractors)) {
        bail!("--ambient must be >= 0 and --distractors within 0..=1");
    }
    let setup = a.sim.setup()?;
    let sensor = a.sim.sensor.sensor();
    sensor.validate().map_err(|e| anyhow::anyhow!("impossible sensor: {e}"))?;
    let profile = vcane_sim::simulate(&setup.scene, &setup.motion, &setup.sampling, &setup.noise)
        .map_err(anyhow::Error::msg)?;
    std::fs::create_dir_all(&a.out).with_context(|| format!("cannot create {}", a.out.display()))?;
    let device = Device::misaligned(sensor, a.device_seed);
    let cfg = SequenceConfig {
        device,
        ambient_e_per_s: a.ambient,
        ambient_gradient: 0.3,
        distractor_rate: a.distractors,
        seed: a.sim.seed,
        rows: None,
    };
    let (w, h) = (device.camera.width, device.camera.height);
    if a.calibration {
        let distances: Vec<f64> = (0..13).map(|i| 0.5 + 0.25 * i as f64).collect();
        let mut csv = String::from("file,range_m\n");
        let mut n = 0;
        vcane_sim::sequence::render_walls(&cfg, &distances, 3, |f| {
            let file = format!("frame{:06}.pgm", f.index);
            write_pgm(&a.out.join(&file), &Frame { width: w, height: h, data: f.image.to_vec() })
                .map_err(|e| format!("cannot write {}: {e}", a.out.join(&file).display()))?;
            csv += &format!("{file},{}\n", f.true_range_m.unwrap_or(0.0));
            n += 1;
            Ok(())
        })
        .map_err(anyhow::Error::msg)?;
        vcane_io::write_atomic(&a.out.join("distances.csv"), csv.as_bytes())?;
        eprintln!(
            "calibration set: {n} frames at {} distances written to {}",
            distances.len(),
            a.out.display()
        );
        return Ok(());
    }
    let mut frames = Vec::new();
    let bar = indicatif::ProgressBar::new(profile.samples.len() as u64);
    render_sequence(&setup.scene, &profile, &cfg, setup.sampling.rate_hz, |f| {
        let file = format!("frame{:06}.pgm", f.index);
        write_pgm(&a.out.join(&file), &Frame { width: w, height: h, data: f.image.to_vec() })
            .map_err(|e| format!("cannot write {}: {e}", a.out.join(&file).display()))?;
        frames.push(FrameInfo {
            file,
            t_s: f.t_s,
            integration_s: f.exposure.integration_s,
            gain: f.exposure.gain,
            true_spot_px: f.truth.spot.map(|(x, y)| [x, y]),
            true_range_m: f.true_range_m,
        });
        bar.inc(1);
        Ok(())
    })
    .map_err(anyhow::Error::msg)?;
    bar.finish_and_clear();
    let seq = Sequence {
        rate_hz: setup.sampling.rate_hz,
        width: w,
        height: h,
        scene: setup.scene.name.clone(),
        frames,
    };
    vcane_io::write_json_atomic(&a.out.join(SIDECAR), &seq)?;
    eprintln!(
        "{}: {} frames of {w}x{h} at {} Hz written to {}",
        setup.scene.name,
        seq.frames.len(),
        setup.sampling.rate_hz,
        a.out.display()
    );
    Ok(())
}
