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
    /// Distances of the calibration set, metres (with --calibration).
    #[arg(long, value_name = "LIST", default_value = "0.5,0.75,1,1.25,1.5,1.75,2,2.25,2.5,2.75,3,3.25,3.5")]
    calibration_distances: String,
    /// Frames at each calibration distance (with --calibration).
    #[arg(long, default_value_t = 3, value_name = "N", value_parser = clap::value_parser!(u32).range(1..=100))]
    frames_each: u32,
    /// Turn the laser about the camera's axis, degrees: 0 puts it beside the camera (the
    /// return moves along the rows: a horizontal epipolar line), 90 below it (the return moves
    /// down the columns: a vertical line), anything else tilts the line.
    #[arg(long, default_value_t = 0.0, value_name = "DEG", allow_hyphen_values = true)]
    roll_deg: f64,
    /// Camera frame size [default: the sensor's pixels wide, 768 rows].
    #[arg(long, value_name = "WxH")]
    frame_size: Option<String>,
}

pub fn run(a: SimulateArgs) -> Result<()> {
    if !(a.ambient >= 0.0 && a.ambient.is_finite() && (0.0..=1.0).contains(&a.distractors)) {
        bail!("--ambient must be >= 0 and --distractors within 0..=1");
    }
    let setup = a.sim.setup()?;
    let sensor = a.sim.sensor.checked("the simulated device")?;
    let profile = vcane_sim::simulate(&setup.scene, &setup.motion, &setup.sampling, &setup.noise)
        .map_err(anyhow::Error::msg)?;
    std::fs::create_dir_all(&a.out).with_context(|| format!("cannot create {}", a.out.display()))?;
    if !(a.roll_deg.is_finite() && a.roll_deg.abs() <= 360.0) {
        bail!("--roll-deg {}: need a finite angle within +-360", a.roll_deg);
    }
    let mut device = Device::misaligned(sensor, a.device_seed);
    device.roll_rad += a.roll_deg.to_radians();
    if let Some(wh) = &a.frame_size {
        let (w, h) = wh
            .split_once('x')
            .and_then(|(w, h)| Some((w.parse::<usize>().ok()?, h.parse::<usize>().ok()?)))
            .filter(|&(w, h)| (1..=8192).contains(&w) && (1..=8192).contains(&h))
            .with_context(|| {
                format!("--frame-size {wh}: expected WIDTHxHEIGHT, each 1 to 8192, e.g. 640x480")
            })?;
        device.camera.width = w;
        device.camera.height = h;
    }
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
        let distances = crate::args::parse_list(&a.calibration_distances)
            .map_err(|e| anyhow::anyhow!("--calibration-distances: {e}"))?;
        if distances.is_empty() || distances.iter().any(|d| !(d.is_finite() && *d > 0.05 && *d < 100.0)) {
            bail!("--calibration-distances {}: need distances from 0.05 to 100 m", a.calibration_distances);
        }
        let mut csv = String::from("file,range_m\n");
        let mut n = 0;
        vcane_sim::sequence::render_walls(&cfg, &distances, a.frames_each as usize, |f| {
            let file = format!("frame{:06}.pgm", f.index);
            write_pgm(&a.out.join(&file), &Frame { width: w, height: h, data: f.image.to_vec() })
                .with_context(|| format!("cannot write {}", a.out.join(&file).display()))?;
            csv += &format!("{file},{}\n", f.true_range_m.unwrap_or(0.0));
            n += 1;
            Ok::<(), anyhow::Error>(())
        })?;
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
            .with_context(|| format!("cannot write {}", a.out.join(&file).display()))?;
        frames.push(FrameInfo {
            file,
            t_s: f.t_s,
            integration_s: f.exposure.integration_s,
            gain: f.exposure.gain,
            true_spot_px: f.truth.spot.map(|(x, y)| [x, y]),
            true_range_m: f.true_range_m,
        });
        bar.inc(1);
        Ok::<(), anyhow::Error>(())
    })?;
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
