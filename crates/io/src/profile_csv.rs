//! The range-profile CSV: one row per range sample.
//!
//! ```text
//! t_s,range_m,pitch_rad
//! 0,1.0642,-1.2217
//! 0.0667,,-1.2101
//! ```
//! - `t_s` (required): time in seconds; must not go backwards.
//! - `range_m` (required): range in metres; **empty means no return** (never a guessed value).
//! - `pitch_rad` (optional): pointing angle in radians, positive up; empty when unknown.
//! - `acc_fwd_m_s2`, `acc_up_m_s2` (optional, both or neither): the linear acceleration
//!   (gravity removed) of the sensor's optical centre in the world frame, along the horizontal
//!   direction the device points in and straight up, as a fusion IMU reports it, averaged over
//!   the time since the previous row (`vcane_core::RangeSample::accel_m_s2`); at most 16 g;
//!   both empty when unknown.
//!
//! Other columns (`spot_px`, `score`, ...) may follow and are ignored by readers that do not need
//! them. Column order is free; the header names them.

use std::fmt;
use std::path::Path;

use vcane_core::RangeSample;

/// A row that could not be read.
#[derive(Debug, Clone, PartialEq)]
pub struct CsvError {
    /// The input's name (path).
    pub source_name: String,
    /// 1-based line number (the header is line 1), when the problem is in a row.
    pub line: Option<u64>,
    /// What is wrong.
    pub message: String,
}

impl fmt::Display for CsvError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self.line {
            Some(l) => write!(f, "{}:{}: {}", self.source_name, l, self.message),
            None => write!(f, "{}: {}", self.source_name, self.message),
        }
    }
}

impl std::error::Error for CsvError {}

/// One row of a profile as read, with its line number.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ProfileRow {
    /// 1-based line in the file.
    pub line: u64,
    /// The sample.
    pub sample: RangeSample,
}

/// What reading a profile gave: the good rows, and (with `keep_going`) the rows skipped.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct ReadProfile {
    /// Rows in file order.
    pub rows: Vec<ProfileRow>,
    /// Whether the file has a `pitch_rad` column.
    pub has_pitch: bool,
    /// Whether the file has the `acc_fwd_m_s2` and `acc_up_m_s2` columns.
    pub has_accel: bool,
    /// Rows skipped with `keep_going`, with the reason.
    pub skipped: Vec<CsvError>,
}

/// Read a range-profile CSV from `path`. Without `keep_going` the first bad row is an error; with
/// it, bad rows are reported in [`ReadProfile::skipped`] and left out.
pub fn read_profile(path: &Path, keep_going: bool) -> Result<ReadProfile, CsvError> {
    let name = path.display().to_string();
    let file = std::fs::File::open(path).map_err(|e| CsvError {
        source_name: name.clone(),
        line: None,
        message: format!("cannot open: {e}"),
    })?;
    read_profile_from(std::io::BufReader::new(file), &name, keep_going)
}

/// [`read_profile`] from any reader; `source_name` names it in errors.
pub fn read_profile_from(
    reader: impl std::io::Read,
    source_name: &str,
    keep_going: bool,
) -> Result<ReadProfile, CsvError> {
    let err =
        |line: Option<u64>, message: String| CsvError { source_name: source_name.to_string(), line, message };
    let mut rdr = csv::ReaderBuilder::new().flexible(false).trim(csv::Trim::All).from_reader(reader);
    let headers = rdr.headers().map_err(|e| err(Some(1), format!("bad header: {e}")))?.clone();
    let col = |n: &str| headers.iter().position(|h| h == n);
    let t_col = col("t_s").ok_or_else(|| {
        err(
            Some(1),
            format!("missing column t_s (header has: {})", headers.iter().collect::<Vec<_>>().join(",")),
        )
    })?;
    let r_col = col("range_m").ok_or_else(|| {
        err(
            Some(1),
            format!("missing column range_m (header has: {})", headers.iter().collect::<Vec<_>>().join(",")),
        )
    })?;
    let p_col = col("pitch_rad");
    let a_cols = match (col("acc_fwd_m_s2"), col("acc_up_m_s2")) {
        (Some(f), Some(u)) => Some((f, u)),
        (None, None) => None,
        (f, _) => {
            let (has, lacks) =
                if f.is_some() { ("acc_fwd_m_s2", "acc_up_m_s2") } else { ("acc_up_m_s2", "acc_fwd_m_s2") };
            return Err(err(
                Some(1),
                format!("column {has} without {lacks}: give both accelerations or neither"),
            ));
        }
    };
    let mut out =
        ReadProfile { has_pitch: p_col.is_some(), has_accel: a_cols.is_some(), ..Default::default() };
    let mut last_t: Option<f64> = None;
    for record in rdr.records() {
        let parsed = (|| {
            let rec = record.map_err(|e| {
                let line = e.position().map(|p| p.line());
                err(line, format!("malformed row: {e}"))
            })?;
            let line = rec.position().map_or(0, |p| p.line());
            let num = |idx: usize, name: &str, empty_ok: bool| -> Result<Option<f64>, CsvError> {
                let text = rec.get(idx).unwrap_or("");
                if text.is_empty() {
                    return if empty_ok {
                        Ok(None)
                    } else {
                        Err(err(Some(line), format!("{name} is empty")))
                    };
                }
                let v: f64 =
                    text.parse().map_err(|_| err(Some(line), format!("{name} {text:?} is not a number")))?;
                if !v.is_finite() {
                    return Err(err(
                        Some(line),
                        format!("{name} is {text}; use an empty field for no return"),
                    ));
                }
                Ok(Some(v))
            };
            let t_s = num(t_col, "t_s", false)?.unwrap_or(0.0);
            let range_m = num(r_col, "range_m", true)?;
            if let Some(r) = range_m
                && r < 0.0
            {
                return Err(err(Some(line), format!("range_m {r} is negative")));
            }
            let pitch_rad = match p_col {
                Some(c) => num(c, "pitch_rad", true)?,
                None => None,
            };
            let accel_m_s2 = match a_cols {
                Some((f, u)) => match (num(f, "acc_fwd_m_s2", true)?, num(u, "acc_up_m_s2", true)?) {
                    (Some(f), Some(u)) => {
                        for (n, v) in [("acc_fwd_m_s2", f), ("acc_up_m_s2", u)] {
                            if v.abs() > MAX_ACCEL_M_S2 {
                                return Err(err(
                                    Some(line),
                                    format!("{n} {v} is beyond 16 g ({MAX_ACCEL_M_S2} m/s^2)"),
                                ));
                            }
                        }
                        Some([f, u])
                    }
                    (None, None) => None,
                    _ => {
                        return Err(err(
                            Some(line),
                            "acc_fwd_m_s2 and acc_up_m_s2 must be both given or both empty".into(),
                        ));
                    }
                },
                None => None,
            };
            if let Some(prev) = last_t
                && t_s < prev
            {
                return Err(err(Some(line), format!("t_s goes backwards ({t_s} after {prev})")));
            }
            Ok(ProfileRow { line, sample: RangeSample { t_s, range_m, pitch_rad, accel_m_s2 } })
        })();
        match parsed {
            Ok(row) => {
                last_t = Some(row.sample.t_s);
                out.rows.push(row);
            }
            Err(e) if keep_going => out.skipped.push(e),
            Err(e) => return Err(e),
        }
    }
    Ok(out)
}

/// Largest acceleration a row may carry, m/s^2 (16 g, a MEMS accelerometer's widest range).
pub const MAX_ACCEL_M_S2: f64 = 16.0 * 9.80665;

/// Write samples as a range-profile CSV (atomically). `pitch` chooses whether the `pitch_rad`
/// column is written.
pub fn write_profile(path: &Path, samples: &[RangeSample], pitch: bool) -> std::io::Result<()> {
    crate::atomic::write_atomic_with(path, |w| write_profile_to(w, samples, pitch))
}

/// Write samples as a range-profile CSV to any writer.
pub fn write_profile_to(
    w: &mut impl std::io::Write,
    samples: &[RangeSample],
    pitch: bool,
) -> std::io::Result<()> {
    let accel = pitch && samples.iter().any(|s| s.accel_m_s2.is_some());
    let header = match (pitch, accel) {
        (true, true) => "t_s,range_m,pitch_rad,acc_fwd_m_s2,acc_up_m_s2",
        (true, false) => "t_s,range_m,pitch_rad",
        _ => "t_s,range_m",
    };
    writeln!(w, "{header}")?;
    for s in samples {
        write!(w, "{}", s.t_s)?;
        match s.range_m {
            Some(r) => write!(w, ",{r}")?,
            None => write!(w, ",")?,
        }
        if pitch {
            match s.pitch_rad {
                Some(p) => write!(w, ",{p}")?,
                None => write!(w, ",")?,
            }
        }
        if accel {
            match s.accel_m_s2 {
                Some([f, u]) => write!(w, ",{f},{u}")?,
                None => write!(w, ",,")?,
            }
        }
        writeln!(w)?;
    }
    Ok(())
}

/// One row of the CSV `vcane range` writes: the range-profile columns plus the detection.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RangeRow {
    /// Time, seconds.
    pub t_s: f64,
    /// Range, metres, `None` for no return.
    pub range_m: Option<f64>,
    /// Spot offset along the epipolar line, pixels.
    pub spot_px: Option<f64>,
    /// Detection score.
    pub score: Option<f64>,
}

/// Header of [`write_range_row`]'s rows.
pub const RANGE_HEADER: &str = "t_s,range_m,spot_px,score";

/// Write one `vcane range` row (without the header).
pub fn write_range_row(w: &mut impl std::io::Write, r: &RangeRow) -> std::io::Result<()> {
    let opt = |v: Option<f64>| v.map_or(String::new(), |v| format!("{v}"));
    writeln!(w, "{},{},{},{}", r.t_s, opt(r.range_m), opt(r.spot_px), opt(r.score))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn read(text: &str, keep_going: bool) -> Result<ReadProfile, CsvError> {
        read_profile_from(text.as_bytes(), "p.csv", keep_going)
    }

    #[test]
    fn round_trips_through_a_real_file() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("p.csv");
        let samples = vec![
            RangeSample::new(0.0, 1.234567891).with_pitch(-0.5),
            RangeSample::no_return(1.0 / 15.0).with_pitch(-0.49),
            RangeSample::new(2.0 / 15.0, 3.0).with_accel([0.25, -1.5]),
        ];
        write_profile(&path, &samples, true).unwrap();
        let back = read_profile(&path, false).unwrap();
        assert!(back.has_pitch && back.has_accel);
        let got: Vec<RangeSample> = back.rows.iter().map(|r| r.sample).collect();
        assert_eq!(got, samples);
        assert_eq!(back.rows[2].line, 4);
    }

    #[test]
    fn bad_rows_name_their_line() {
        let cases = [
            ("t_s,range_m\n0,1\n0.1,abc\n", 3, "not a number"),
            ("t_s,range_m\n0,1\n0.1,NaN\n", 3, "NaN"),
            ("t_s,range_m\n0,1\n0.1,-2\n", 3, "negative"),
            ("t_s,range_m\n0,1\n0.2,1\n0.1,1\n", 4, "backwards"),
            ("t_s,range_m\n0,1\n,1\n", 3, "t_s is empty"),
            ("t_s,range_m\n0,1\n0.1,1,7\n", 3, "malformed"),
            ("t_s,range_m,acc_fwd_m_s2,acc_up_m_s2\n0,1,0,0\n0.1,1,200,0\n", 3, "beyond 16 g"),
            ("t_s,range_m,acc_fwd_m_s2,acc_up_m_s2\n0,1,0,0\n0.1,1,,0\n", 3, "both given or both empty"),
            ("t_s,range_m,acc_fwd_m_s2,acc_up_m_s2\n0,1,NaN,0\n", 2, "NaN"),
            ("t_s,range_m,acc_up_m_s2\n0,1,0\n", 1, "without acc_fwd_m_s2"),
        ];
        for (text, line, what) in cases {
            let e = read(text, false).unwrap_err();
            assert_eq!(e.line, Some(line), "{text:?}: {e}");
            assert!(e.to_string().contains(what), "{text:?}: {e}");
            assert!(e.to_string().starts_with(&format!("p.csv:{line}:")), "{e}");
        }
        let e = read("time,range_m\n0,1\n", false).unwrap_err();
        assert!(e.message.contains("missing column t_s"), "{e}");
    }

    #[test]
    fn keep_going_skips_and_reports() {
        let r = read("t_s,range_m,extra\n0,1,x\n0.1,zz,y\n0.2,,z\n", true).unwrap();
        assert_eq!(r.rows.len(), 2);
        assert_eq!(r.rows[1].sample.range_m, None);
        assert_eq!(r.skipped.len(), 1);
        assert_eq!(r.skipped[0].line, Some(3));
    }
}
