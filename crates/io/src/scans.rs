//! Readers for recorded 2-D laser scans: range against bearing, the setting of Eq (8) (a sensor
//! rotating about its own centre). Each scan becomes a range profile with `pitch_rad` = bearing,
//! so every tracker reads it like any other profile.
//!
//! - CARMEN text logs (optionally gzip-compressed): `FLASER n r_1 ... r_n x y theta odom_x odom_y
//!   odom_theta timestamp host logger_ts`. The `n` beams are taken to span -90 deg .. +89 deg at
//!   1 deg (for n = 180; in general a 180 deg field at 180/n deg steps starting at -90 deg).
//!   Readings at or above `max_range_m` (49.9 m: SICK lasers report 50 or 81.83 m for nothing) are
//!   no returns.
//! - JSON: `{"ranges": [...], "bearings": [...]}` in metres and radians; 0 (or below
//!   `min_range_m`) means no return.

use std::io::{BufRead, BufReader, Read};
use std::path::Path;

use vcane_core::RangeSample;

/// A scan as a range profile (time = beam index / 1000 s, `pitch_rad` = bearing).
pub type Scan = Vec<RangeSample>;

/// Why a scan file cannot be read: the file, the line where it is known, and what is wrong.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("{path}{}: {message}", line.map(|l| format!(":{l}")).unwrap_or_default())]
pub struct ScanError {
    /// The file.
    pub path: String,
    /// Its line, from 1, where known.
    pub line: Option<usize>,
    /// What is wrong.
    pub message: String,
}

fn err(path: &Path, line: Option<usize>, msg: impl std::fmt::Display) -> ScanError {
    ScanError { path: path.display().to_string(), line, message: msg.to_string() }
}

fn open(path: &Path) -> Result<Box<dyn Read>, ScanError> {
    let f = std::fs::File::open(path).map_err(|e| err(path, None, format!("cannot open: {e}")))?;
    if path.extension().is_some_and(|e| e == "gz") {
        Ok(Box::new(flate2::read::GzDecoder::new(f)))
    } else {
        Ok(Box::new(f))
    }
}

/// Read every `FLASER` scan of a CARMEN log.
pub fn read_carmen(path: &Path, max_range_m: f64) -> Result<Vec<Scan>, ScanError> {
    let mut out = Vec::new();
    for (i, line) in BufReader::new(open(path)?).lines().enumerate() {
        let line = line.map_err(|e| err(path, Some(i + 1), format!("cannot read: {e}")))?;
        let mut f = line.split_ascii_whitespace();
        if f.next() != Some("FLASER") {
            continue;
        }
        let n: usize = f
            .next()
            .and_then(|t| t.parse().ok())
            .filter(|&n| n > 1 && n <= 10_000)
            .ok_or_else(|| err(path, Some(i + 1), "FLASER without a beam count"))?;
        let step = std::f64::consts::PI / n as f64;
        let mut scan = Vec::with_capacity(n);
        for k in 0..n {
            let t = f
                .next()
                .ok_or_else(|| err(path, Some(i + 1), format!("FLASER has fewer than {n} ranges")))?;
            let r: f64 =
                t.parse().map_err(|_| err(path, Some(i + 1), format!("range {t:?} is not a number")))?;
            let bearing = -std::f64::consts::FRAC_PI_2 + k as f64 * step;
            let range_m = (r.is_finite() && r > 0.0 && r < max_range_m).then_some(r);
            scan.push(RangeSample { range_m, ..RangeSample::no_return(k as f64 * 1e-3) }.with_pitch(bearing));
        }
        out.push(scan);
    }
    Ok(out)
}

/// Read a `{"ranges": [...], "bearings": [...]}` scan.
pub fn read_json_scan(path: &Path, min_range_m: f64) -> Result<Scan, ScanError> {
    #[derive(serde::Deserialize)]
    struct Doc {
        ranges: Vec<f64>,
        bearings: Vec<f64>,
    }
    let mut text = String::new();
    open(path)?.read_to_string(&mut text).map_err(|e| err(path, None, format!("cannot read: {e}")))?;
    let d: Doc = serde_json::from_str(&text).map_err(|e| err(path, Some(e.line()), e))?;
    if d.ranges.len() != d.bearings.len() {
        return Err(err(path, None, format!("{} ranges but {} bearings", d.ranges.len(), d.bearings.len())));
    }
    Ok(d.ranges
        .iter()
        .zip(&d.bearings)
        .enumerate()
        .map(|(k, (&r, &b))| {
            let range_m = (r.is_finite() && r >= min_range_m).then_some(r);
            RangeSample { range_m, ..RangeSample::no_return(k as f64 * 1e-3) }.with_pitch(b)
        })
        .collect())
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::io::Write;

    #[test]
    fn reads_carmen_lines_plain_and_gzipped() {
        let dir = tempfile::tempdir().unwrap();
        let text = "# comment\nODOM 1 2 3\nFLASER 4 1.0 2.0 81.83 3.0 0 0 0 0 0 0 1.0 host 1.0\n";
        let plain = dir.path().join("a.log");
        std::fs::write(&plain, text).unwrap();
        let gz = dir.path().join("a.log.gz");
        let mut e =
            flate2::write::GzEncoder::new(std::fs::File::create(&gz).unwrap(), flate2::Compression::fast());
        e.write_all(text.as_bytes()).unwrap();
        e.finish().unwrap();
        for p in [&plain, &gz] {
            let scans = read_carmen(p, 49.9).unwrap();
            assert_eq!(scans.len(), 1);
            assert_eq!(scans[0][2].range_m, None);
            assert_eq!(scans[0][3].range_m, Some(3.0));
            assert!((scans[0][0].pitch_rad.unwrap() + std::f64::consts::FRAC_PI_2).abs() < 1e-12);
        }
        std::fs::write(&plain, "FLASER 4 1.0 x\n").unwrap();
        assert!(read_carmen(&plain, 49.9).unwrap_err().to_string().contains("a.log:1:"));
    }
}
