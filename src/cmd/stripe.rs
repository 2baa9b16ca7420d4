//! `vcane stripe`: line-laser (striper) mode, a range per image column.

use std::io::Write;
use std::path::PathBuf;

use anyhow::{Context, Result, bail};
use clap::Args;
use vcane_core::image::GrayView;
use vcane_core::ranging::difference;
use vcane_core::spot::stripe::{StripeConfig, StripeModel, find_in_column_with};
use vcane_io::frames::{Channel, read_frame};

use crate::cmd::range::ChannelArg;

/// Line-laser mode (the paper's future work): each image column is its own epipolar line, so
/// one frame gives a range per column. With a laser-off frame (`--off`), the line is found in
/// the on/off difference, and differences sitting on strong edges of the off frame (motion
/// between the shots) are rejected. Columns where the line is absorbed report no return.
///
/// Writes `column,row,range_m` (row and range empty for no return). The range model
/// `D = B / tan(a (row_inf - row))` needs `--baseline-mm`, `--rad-per-px` and
/// `--row-at-infinity`; without them only rows are written.
#[derive(Args)]
pub struct StripeArgs {
    /// Frame with the laser on.
    #[arg(long, value_name = "FILE")]
    on: PathBuf,
    /// Frame with the laser off (same view).
    #[arg(long, value_name = "FILE")]
    off: Option<PathBuf>,
    /// Output CSV.
    #[arg(long, value_name = "FILE.csv")]
    out: PathBuf,
    /// How colour frames become one channel.
    #[arg(long, value_enum, default_value_t = ChannelArg::LaserRed)]
    channel: ChannelArg,
    /// Laser-to-camera distance, millimetres.
    #[arg(long, value_name = "MM")]
    baseline_mm: Option<f64>,
    /// Angle per pixel row, radians.
    #[arg(long, value_name = "RAD")]
    rad_per_px: Option<f64>,
    /// Row of the line for a surface at infinity.
    #[arg(long, value_name = "ROW")]
    row_at_infinity: Option<f64>,
}

pub fn run(a: StripeArgs) -> Result<()> {
    let on = read_frame(&a.on, a.channel.into())?;
    let (w, h) = (on.width, on.height);
    let model = match (a.baseline_mm, a.rad_per_px, a.row_at_infinity) {
        (Some(b), Some(r), Some(i)) if b > 0.0 && r > 0.0 => {
            Some(StripeModel { baseline_m: b / 1000.0, rad_per_px: r, row_at_infinity: i })
        }
        (None, None, None) => None,
        _ => bail!("the range model needs all of --baseline-mm, --rad-per-px (> 0) and --row-at-infinity"),
    };
    let cfg = StripeConfig::default();
    let mut diff = vec![0u8; w * h];
    let (image, off_luma) = match &a.off {
        Some(p) => {
            let off = read_frame(p, a.channel.into())?;
            if (off.width, off.height) != (w, h) {
                bail!("{}: {}x{}, but {} is {w}x{h}", p.display(), off.width, off.height, a.on.display());
            }
            difference(&GrayView::packed(&on.data, w, h)?, &GrayView::packed(&off.data, w, h)?, &mut diff);
            (&diff[..], Some(read_frame(p, Channel::Luma)?))
        }
        None => (&on.data[..], None),
    };
    let view = GrayView::packed(image, w, h)?;
    let offv = off_luma.as_ref().map(|f| GrayView::packed(&f.data, w, h)).transpose()?;
    let mut found = 0;
    vcane_io::atomic::write_atomic_with(&a.out, |o| {
        writeln!(o, "column,row,range_m")?;
        for x in 0..w {
            match find_in_column_with(&view, offv.as_ref(), x, &cfg) {
                Some(p) => {
                    found += 1;
                    let r = model.and_then(|m| m.range_m(p.row)).map_or(String::new(), |r| format!("{r}"));
                    writeln!(o, "{x},{},{r}", p.row)?;
                }
                None => writeln!(o, "{x},,")?,
            }
        }
        Ok(())
    })
    .with_context(|| format!("cannot write {}", a.out.display()))?;
    eprintln!("line found in {found} of {w} columns; wrote {}", a.out.display());
    Ok(())
}
