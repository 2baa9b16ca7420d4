//! `vcane calibrate`: epipolar self-calibration and the range model from shots at known
//! distances.

use std::path::{Path, PathBuf};

use anyhow::{Context, Result, bail};
use clap::Args;
use vcane_core::Sensor;
use vcane_core::image::GrayView;
use vcane_core::spot::calib::Gauge;
use vcane_io::frames::{list_frames, read_frame};
use vcane_pipeline::calibration::Calibrator;

use vcane_pipeline::validate::limits;

use crate::args::{InRange, SensorArgs};
use crate::cmd::range::ChannelArg;

/// Calibrate a triangulation device from frames. The epipolar line, at any angle (the laser
/// beside, above or below the camera, or tilted): image-wide search of every frame along the
/// rows and down the columns, RANSAC and a total-least-squares fit (paper 2.2.1). With a CSV of
/// `file,range_m` rows (frames at tape-measured distances), the range model: the
/// three-parameter form of Eq (1), so three distances are enough (more refine it), with its
/// uncertainty at the shots and across the working range.
///
/// Sensor options not given are derived: the pixels along the line from the frames, the
/// baseline, vergence and focal length from the shots (one given value fixes the last free
/// direction: --focal-mm with --pixel-pitch-um, else --baseline-mm, else --vergence-deg, else the
/// principal point at the frame's centre). Without --distances the design must be given whole,
/// or --prototype for the paper's.
#[derive(Args)]
pub struct CalibrateArgs {
    /// Folder of frames (PGM, PNG, JPEG; grey or colour).
    #[arg(long, value_name = "DIR")]
    frames: PathBuf,
    /// CSV with a header and `file,range_m` rows: frames at known distances (three distances or
    /// more; several frames per distance measure the spot's spread).
    #[arg(long, value_name = "FILE.csv")]
    distances: Option<PathBuf>,
    /// Output calibration file.
    #[arg(long, value_name = "FILE.json")]
    out: PathBuf,
    /// How colour frames become one channel.
    #[arg(long, value_enum, default_value_t = ChannelArg::Luma)]
    channel: ChannelArg,
    /// RANSAC inlier tolerance, pixels.
    #[arg(long, default_value_t = 1.5, value_name = "PX", value_parser = InRange(limits::TOLERANCE_PX))]
    tolerance_px: f64,
    /// Ranges the device will measure, metres: the model's uncertainty is reported across them,
    /// with a warning when the shots do not span them [default: the ranging window, 0.25,10].
    #[arg(long, default_value = "0.25,10", value_name = "MIN,MAX")]
    working_range_m: String,
    /// Take the paper's prototype (B 80 mm, 11.1 deg, f 6 mm, 4.65 um, 1024 px, 2 mrad) for every
    /// sensor option not given.
    #[arg(long)]
    prototype: bool,
    #[command(flatten)]
    sensor: SensorArgs,
}

fn read_distances(path: &Path) -> Result<Vec<(String, f64)>> {
    let mut rdr = csv::Reader::from_path(path).with_context(|| format!("cannot read {}", path.display()))?;
    let mut out = Vec::new();
    for (i, rec) in rdr.records().enumerate() {
        let line = i + 2;
        let rec = rec.with_context(|| format!("{}:{line}: malformed row", path.display()))?;
        let (Some(file), Some(r)) = (rec.get(0), rec.get(1)) else {
            bail!("{}:{line}: need file,range_m", path.display());
        };
        let r: f64 =
            r.trim().parse().ok().filter(|v: &f64| v.is_finite() && *v > 0.0).with_context(|| {
                format!("{}:{line}: range_m {r:?} is not a positive number", path.display())
            })?;
        out.push((file.trim().to_string(), r));
    }
    if out.is_empty() {
        bail!("{}: no rows", path.display());
    }
    Ok(out)
}

pub fn run(a: CalibrateArgs) -> Result<()> {
    let mut given = a.sensor.given();
    if a.prototype {
        given = given.or(Sensor::PROTOTYPE);
    }
    let win =
        crate::args::parse_list(&a.working_range_m).map_err(|e| anyhow::anyhow!("--working-range-m: {e}"))?;
    let [wmin, wmax] = win[..] else { bail!("--working-range-m needs MIN,MAX") };
    if !(wmin > 0.0 && wmax > wmin && wmax.is_finite()) {
        bail!("--working-range-m {}: need 0 < MIN < MAX", a.working_range_m);
    }
    let files = list_frames(&a.frames)?;
    let known = match &a.distances {
        Some(p) => read_distances(p)?,
        None => Vec::new(),
    };
    for (f, _) in &known {
        if !a.frames.join(f).exists() {
            bail!(
                "{}: frame {f} is not in {}",
                a.distances.as_ref().map_or(String::new(), |p| p.display().to_string()),
                a.frames.display()
            );
        }
    }
    let mut cal = Calibrator::new();
    for f in &files {
        let fr = read_frame(f, a.channel.into())?;
        let view = GrayView::packed(&fr.data, fr.width, fr.height)?;
        let name = f.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
        let r = known.iter().find(|(k, _)| *k == name).map(|(_, r)| *r);
        cal.add_named(&view, r, &name).with_context(|| format!("{}", f.display()))?;
    }
    let fitted = cal.finish(given, a.tolerance_px, (wmin, wmax)).with_context(|| {
        format!(
            "{}{}",
            a.frames.display(),
            a.distances.as_ref().map_or(String::new(), |p| format!(" with {}", p.display()))
        )
    })?;
    let l = fitted.line.line;
    let (x0, y0) = l.origin();
    println!(
        "epipolar line: through ({x0:.2}, {y0:.2}) at {:.3} deg ({}; slope {:.5}), found searching {}; \
         {} inliers ({} frames); RMS {:.3} px, max {:.3} px",
        l.angle_rad().to_degrees(),
        if l.is_steep() { "steep: walked row by row" } else { "shallow: walked column by column" },
        l.slope(),
        if fitted.column_search { "down the columns" } else { "along the rows" },
        fitted.line.inliers,
        fitted.frames,
        fitted.line.rms_px,
        fitted.line.max_px
    );
    let m = fitted.model();
    let s = m.sensor;
    match &fitted.fit {
        Some(rf) => {
            println!(
                "range model from {} distances ({} parameters of Eq 1's Moebius form): B = {:.2} mm, \
                 beta = {:.3} deg, f = {:.3} mm ({:.1} px), offset {:.2} px, {} px along the line; \
                 fixed by {}; RMS {:.3} px, largest range residual {:.3}%",
                rf.shots,
                rf.params,
                s.baseline_m * 1e3,
                s.vergence_rad.to_degrees(),
                s.focal_m * 1e3,
                s.focal_m / s.pixel_pitch_m,
                m.offset_px,
                s.pixels,
                match fitted.gauge {
                    Some(Gauge::Focal) => "the given focal length",
                    Some(Gauge::Baseline) => "the given baseline",
                    Some(Gauge::Vergence) => "the given vergence",
                    _ => "the principal point at the frame's centre",
                },
                rf.rms_px,
                100.0 * rf.max_rel_range
            );
            println!("shots (range m, frames found/total, spot px +- se, model range m, model sigma mm):");
            for sh in &fitted.shots {
                println!(
                    "  {:.3}  {}/{}  {:.2} +- {:.2}  {:.4}  {:.2}",
                    sh.range_m,
                    sh.found,
                    sh.frames,
                    sh.spot_px,
                    sh.sigma_px,
                    sh.model_range_m,
                    sh.sigma_m * 1e3
                );
            }
            let across: Vec<String> = fitted
                .sigma_across
                .iter()
                .map(|(r, sg)| format!("{r:.2} m: {:.1} mm ({:.2}%)", sg * 1e3, 100.0 * sg / r))
                .collect();
            println!("model sigma across {wmin}-{wmax} m: {}", across.join(", "));
        }
        None => println!(
            "range model: the design (B = {:.2} mm, beta = {:.3} deg, f = {:.3} mm, {:.2} um, {} px \
             along the line); give --distances to fit it",
            s.baseline_m * 1e3,
            s.vergence_rad.to_degrees(),
            s.focal_m * 1e3,
            s.pixel_pitch_m * 1e6,
            s.pixels
        ),
    }
    for n in &fitted.notes {
        println!("note: {n}");
    }
    vcane_io::write_json_atomic(&a.out, &fitted.calibration)
        .with_context(|| format!("cannot write {}", a.out.display()))?;
    println!("wrote {}", a.out.display());
    Ok(())
}
