//! `vcane calibrate`: epipolar self-calibration and range-model refinement.

use std::path::{Path, PathBuf};

use anyhow::{Context, Result, bail};
use clap::Args;
use vcane_core::RangeModel;
use vcane_core::image::GrayView;
use vcane_core::spot::calib::{fit_epipolar_line, fit_range_model};
use vcane_core::spot::{SpotConfig, SpotDetector};
use vcane_io::calib::{Calibration, ImageSize, LineJson};
use vcane_io::frames::{list_frames, read_frame};

use crate::args::SensorArgs;
use crate::cmd::range::ChannelArg;

/// Calibrate a triangulation device from frames: the epipolar line by image-wide search on
/// frames at different distances, RANSAC and a total-least-squares fit (paper 2.2.1); with a CSV
/// of `file,range_m` rows (frames at hand-measured distances), also the range model (Eq 1's
/// baseline, vergence, focal length and principal-point offset, by least squares).
#[derive(Args)]
pub struct CalibrateArgs {
    /// Folder of frames (PGM, PNG, JPEG; grey or colour).
    #[arg(long, value_name = "DIR")]
    frames: PathBuf,
    /// CSV with a header and `file,range_m` rows: frames at known distances.
    #[arg(long, value_name = "FILE.csv")]
    distances: Option<PathBuf>,
    /// Output calibration file.
    #[arg(long, value_name = "FILE.json")]
    out: PathBuf,
    /// How colour frames become one channel.
    #[arg(long, value_enum, default_value_t = ChannelArg::Luma)]
    channel: ChannelArg,
    /// RANSAC inlier tolerance, pixels.
    #[arg(long, default_value_t = 1.5, value_name = "PX")]
    tolerance_px: f64,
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
    let sensor = a.sensor.sensor();
    sensor.validate().map_err(|e| anyhow::anyhow!("impossible sensor: {e}"))?;
    let files = list_frames(&a.frames)?;
    let mut det = SpotDetector::new(SpotConfig::default());
    let mut pts = Vec::new();
    let mut size: Option<(usize, usize)> = None;
    for f in &files {
        let fr = read_frame(f, a.channel.into())?;
        match size {
            None => size = Some((fr.width, fr.height)),
            Some(s) if s != (fr.width, fr.height) => {
                bail!(
                    "{}: {}x{} differs from the first frame's {}x{}",
                    f.display(),
                    fr.width,
                    fr.height,
                    s.0,
                    s.1
                )
            }
            _ => {}
        }
        let view = GrayView::packed(&fr.data, fr.width, fr.height)?;
        if let Some(d) = det.detect_anywhere(&view) {
            pts.push((d.x_px, d.y_px));
        }
    }
    let (w, h) = size.unwrap_or((0, 0));
    let cx = (w as f64 - 1.0) / 2.0;
    let fit = fit_epipolar_line(&pts, a.tolerance_px, cx).map_err(|e| {
        anyhow::anyhow!("epipolar line from {} detections in {} frames: {e}", pts.len(), files.len())
    })?;
    println!(
        "epipolar line: y = {:.2} + {:.5} (x - {cx:.1}); {} of {} detections are inliers ({} frames); RMS {:.3} px, max {:.3} px",
        fit.line.y_at_cx,
        fit.line.slope,
        fit.inliers,
        pts.len(),
        files.len(),
        fit.rms_px,
        fit.max_px
    );
    let mut model = RangeModel::nominal(sensor);
    let mut fitted = None;
    if let Some(dpath) = &a.distances {
        let rows = read_distances(dpath)?;
        let mut known = Vec::new();
        for (file, r) in &rows {
            let p = a.frames.join(file);
            let fr = read_frame(&p, a.channel.into())?;
            let view = GrayView::packed(&fr.data, fr.width, fr.height)?;
            det.reset();
            match det.detect(&view, &fit.line).detection {
                Some(d) => known.push((d.spot_px, *r)),
                None => eprintln!("warning: {}: no return found; left out", p.display()),
            }
        }
        let rf = fit_range_model(&known, sensor).map_err(|e| anyhow::anyhow!("range model: {e}"))?;
        println!(
            "range model from {} frames: B = {:.2} mm, beta = {:.3} deg, f = {:.3} mm, offset {:.2} px; RMS {:.3} px, {:.3}% of range",
            rf.points,
            rf.model.sensor.baseline_m * 1e3,
            rf.model.sensor.vergence_rad.to_degrees(),
            rf.model.sensor.focal_m * 1e3,
            rf.model.offset_px,
            rf.rms_px,
            100.0 * rf.rms_rel_range
        );
        model = rf.model;
        fitted = Some(rf.rms_px);
    } else {
        println!("range model: the nominal design (give --distances to refine it)");
    }
    let cal = Calibration::new(
        ImageSize { width: w, height: h },
        LineJson {
            cx,
            y_at_cx: fit.line.y_at_cx,
            slope: fit.line.slope,
            inliers: fit.inliers,
            rms_px: fit.rms_px,
        },
        model,
        fitted.is_some(),
        fitted,
    );
    vcane_io::write_json_atomic(&a.out, &cal).with_context(|| format!("cannot write {}", a.out.display()))?;
    println!("wrote {}", a.out.display());
    Ok(())
}
