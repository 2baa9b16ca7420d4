//! `vcane range`: frames to a range profile.

use std::io::Write;
use std::path::PathBuf;

use anyhow::{Context, Result, bail};
use clap::{Args, ValueEnum};
use vcane_core::exposure::Exposure;
use vcane_core::image::GrayView;
use vcane_core::ranging::{RangeWindow, Ranger, difference};
use vcane_core::spot::SpotConfig;
use vcane_io::calib::Calibration;
use vcane_io::frames::{Channel, Frame, FrameError, RawFrames, list_frames, read_frame, read_sequence};
use vcane_io::profile_csv::{RANGE_HEADER, RangeRow, write_range_row};

#[derive(Clone, Copy, Debug, ValueEnum)]
pub enum ChannelArg {
    /// Grey frames as they are; colour frames as luma.
    Luma,
    /// Red minus the mean of green and blue (a red laser seen by a webcam without a filter).
    LaserRed,
}

impl From<ChannelArg> for Channel {
    fn from(c: ChannelArg) -> Self {
        match c {
            ChannelArg::Luma => Channel::Luma,
            ChannelArg::LaserRed => Channel::LaserRed,
        }
    }
}

/// Turn camera frames into a range profile: the laser return near the calibrated epipolar line
/// (matched filters, Eq 5; sub-pixel, Eq 7), its range by the calibrated Eq (1).
///
/// Output: the range-profile CSV with `t_s`, `range_m` (empty for no return), `spot_px` and
/// `score`. Times come from the folder's `sequence.json` when there is one, else from
/// `--rate-hz`.
#[derive(Args)]
pub struct RangeArgs {
    /// Folder of frames (PGM, PNG, JPEG; names in time order).
    #[arg(long, value_name = "DIR", conflicts_with = "raw")]
    frames: Option<PathBuf>,
    /// Read raw 8-bit frames of WIDTHxHEIGHT from standard input (e.g. `ffmpeg -f rawvideo
    /// -pix_fmt gray -`).
    #[arg(long, value_name = "WxH")]
    raw: Option<String>,
    /// Calibration from `vcane calibrate`.
    #[arg(long, value_name = "FILE.json")]
    calib: PathBuf,
    /// Output CSV.
    #[arg(long, value_name = "FILE.csv")]
    out: PathBuf,
    /// Frame rate when there is no sidecar, hertz.
    #[arg(long, default_value_t = 15.0, value_name = "HZ")]
    rate_hz: f64,
    /// How colour frames become one channel.
    #[arg(long, value_enum, default_value_t = ChannelArg::Luma)]
    channel: ChannelArg,
    /// The laser blinks with the frame clock: frames come in (on, off) pairs and the return is
    /// found in their difference (one range per pair).
    #[arg(long)]
    modulated: bool,
    /// Nearest and farthest plausible range, metres: returns elsewhere are not searched for.
    #[arg(long, default_value = "0.25,10", value_name = "MIN,MAX")]
    window_m: String,
    /// Count bad frames, write them as no-return rows and go on, instead of stopping.
    #[arg(long)]
    keep_going: bool,
}

pub fn run(a: RangeArgs) -> Result<()> {
    let cal = Calibration::read(&a.calib).map_err(anyhow::Error::msg)?;
    let win = crate::args::parse_list(&a.window_m).map_err(|e| anyhow::anyhow!("--window-m: {e}"))?;
    let [min_m, max_m] = win[..] else { bail!("--window-m needs MIN,MAX") };
    if !(min_m > 0.0 && max_m > min_m) {
        bail!("--window-m: need 0 < MIN < MAX");
    }
    if !(a.rate_hz > 0.0) {
        bail!("--rate-hz must be positive");
    }
    let mut ranger = Ranger::new(
        SpotConfig::default(),
        cal.line(),
        cal.model(),
        RangeWindow { min_m, max_m },
        Exposure { integration_s: 5e-3, gain: 1.0 },
    );
    // The frame source: files (with optional sidecar times) or a raw stream.
    type Source = Box<dyn Iterator<Item = (String, Result<Frame, FrameError>)>>;
    let (source, times, total): (Source, Option<Vec<f64>>, Option<usize>) = match (&a.frames, &a.raw) {
        (Some(dir), None) => {
            let files = list_frames(dir)?;
            let seq = read_sequence(dir)?;
            let times = seq.map(|s| s.frames.iter().map(|f| f.t_s).collect::<Vec<_>>());
            let n = files.len();
            let ch: Channel = a.channel.into();
            let it = files.into_iter().map(move |p| (p.display().to_string(), read_frame(&p, ch)));
            (Box::new(it), times, Some(n))
        }
        (None, Some(wh)) => {
            let (w, h) = wh
                .split_once('x')
                .and_then(|(w, h)| Some((w.parse::<usize>().ok()?, h.parse::<usize>().ok()?)))
                .filter(|&(w, h)| w > 0 && h > 0)
                .with_context(|| format!("--raw {wh}: expected WIDTHxHEIGHT, e.g. 1024x768"))?;
            let it = RawFrames::new(std::io::stdin().lock(), w, h)
                .enumerate()
                .map(|(i, f)| (format!("stdin frame {i}"), f));
            (Box::new(it), None, None)
        }
        _ => bail!("give --frames DIR or --raw WxH"),
    };
    let bar = match total {
        Some(n) if n > 50 => indicatif::ProgressBar::new(n as u64),
        _ => indicatif::ProgressBar::hidden(),
    };
    let (width, height) = (cal.image.width, cal.image.height);
    let mut rows: Vec<RangeRow> = Vec::new();
    let (mut bad, mut returns) = (0usize, 0usize);
    let mut pending_on: Option<Frame> = None;
    let mut diff = vec![0u8; width * height];
    for (i, (name, frame)) in source.enumerate() {
        bar.inc(1);
        let t_s = times.as_ref().and_then(|t| t.get(i).copied()).unwrap_or(i as f64 / a.rate_hz);
        let frame = frame.and_then(|f| {
            if (f.width, f.height) != (width, height) {
                Err(FrameError {
                    source_name: name.clone(),
                    message: format!(
                        "{}x{} frame, but the calibration is for {width}x{height}",
                        f.width, f.height
                    ),
                })
            } else {
                Ok(f)
            }
        });
        let frame = match frame {
            Ok(f) => f,
            Err(e) if a.keep_going => {
                eprintln!("bad frame (written as no return): {e}");
                bad += 1;
                rows.push(RangeRow { t_s, range_m: None, spot_px: None, score: None });
                pending_on = None;
                continue;
            }
            Err(e) => return Err(e.into()),
        };
        let reading = if a.modulated {
            match pending_on.take() {
                None => {
                    pending_on = Some(frame);
                    continue;
                }
                Some(on) => {
                    let von = GrayView::packed(&on.data, width, height)?;
                    let voff = GrayView::packed(&frame.data, width, height)?;
                    difference(&von, &voff, &mut diff);
                    ranger.process(&GrayView::packed(&diff, width, height)?)
                }
            }
        } else {
            ranger.process(&GrayView::packed(&frame.data, width, height)?)
        };
        returns += reading.range_m.is_some() as usize;
        rows.push(RangeRow {
            t_s,
            range_m: reading.range_m,
            spot_px: reading.detection.map(|d| d.spot_px),
            score: reading.detection.map(|d| d.score),
        });
    }
    bar.finish_and_clear();
    if rows.is_empty() {
        bail!("no frames read");
    }
    vcane_io::atomic::write_atomic_with(&a.out, |w| {
        writeln!(w, "{RANGE_HEADER}")?;
        for r in &rows {
            write_range_row(w, r)?;
        }
        Ok(())
    })
    .with_context(|| format!("cannot write {}", a.out.display()))?;
    eprintln!(
        "{} readings ({} with a return, {} bad frames) written to {}",
        rows.len(),
        returns,
        bad,
        a.out.display()
    );
    Ok(())
}
