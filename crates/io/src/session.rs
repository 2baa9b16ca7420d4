//! Session recordings: everything a run consumed and produced, in one JSON Lines file that
//! `vcane replay` reproduces exactly and other tools can read.
//!
//! The first line is the header, then one record per line, in time order:
//!
//! ```text
//! {"vcane_session":1,"source":"tfluna:/dev/ttyUSB0","config":{...},"noise_model":"max:0.06,0.02: ..."}
//! {"rec":"sample","t_s":0.0,"range_m":1.23,"pitch_rad":-0.9}
//! {"rec":"fault","t_s":2.5,"message":"no data from /dev/ttyUSB0 for 200 ms"}
//! {"rec":"recovered","t_s":3.1}
//! {"rec":"fault","t_s":4.2,"message":"IMU /dev/ttyUSB1: no valid frame for 104 ms","sensor":"imu"}
//! {"rec":"recovered","t_s":5.0,"sensor":"imu"}
//! {"rec":"fault","t_s":6.1,"message":"cue sink serial:/dev/ttyACM0: ...: Broken pipe","sensor":"sink:serial:/dev/ttyACM0"}
//! {"rec":"recovered","t_s":6.7,"sensor":"sink:serial:/dev/ttyACM0"}
//! {"rec":"feature","index":42,"decided_index":43,"t_s":2.8,...}
//! {"rec":"cue","t_s":2.8667,"event":"jump_farther"}
//! {"rec":"end","t_s":9.9,"samples":150}
//! ```
//!
//! A `fault` or `recovered` with `"sensor":"imu"` is the pointing angle lost or back (the range
//! source went on; the run switched between the known-angle and the range-only tracker there).
//! With `"sensor":"sink:NAME"` it is a cue sink (NAME as given to `--cue`) that failed or came
//! back: tracking went on, the other sinks played the fault cue (the `cue` record after it), and
//! the failed one was tried again every 500 ms. [`Part::of`] tells the three apart.
//! `sample`, `fault` and `recovered` are the inputs (a camera source records its ranges, not its
//! frames); `feature` and `cue` are the outputs (`cue` records each pattern trigger; the cue track
//! between them follows from the ranges). Each record is flushed as it is written, so a recording
//! cut short by a power loss still replays up to its last complete line.

use std::io::Write;
use std::path::Path;

use serde::{Deserialize, Serialize};

use crate::features::{FeatureRecord, HazardRecord};

/// Format version.
pub const VERSION: u32 = 1;

/// The header line.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Header {
    /// Format version.
    pub vcane_session: u32,
    /// The source, as given on the command line.
    pub source: String,
    /// The processing configuration (tracker and cues), as JSON.
    pub config: serde_json::Value,
    /// Which noise model the tracker used and why (the source's default, or given), when the
    /// run said.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub noise_model: Option<String>,
}

/// One record.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(tag = "rec", rename_all = "snake_case")]
pub enum Record {
    /// A range sample.
    Sample {
        /// Time, seconds.
        t_s: f64,
        /// Range, metres, or null for no return.
        range_m: Option<f64>,
        /// Pitch, radians, when known.
        #[serde(default, skip_serializing_if = "Option::is_none")]
        pitch_rad: Option<f64>,
        /// The optical centre's acceleration `[forward, up]`, m/s^2, when an IMU gives it.
        #[serde(default, skip_serializing_if = "Option::is_none")]
        accel_m_s2: Option<[f64; 2]>,
    },
    /// The sensor stopped delivering.
    Fault {
        /// Time on the sample clock, seconds.
        t_s: f64,
        /// What happened.
        message: String,
        /// Absent for the range source; `"imu"` when the pointing angle was lost (the run went
        /// on without it, with the range-only tracker); `"sink:NAME"` when a cue sink failed.
        #[serde(default, skip_serializing_if = "Option::is_none")]
        sensor: Option<String>,
    },
    /// The sensor delivers again.
    Recovered {
        /// Time, seconds.
        t_s: f64,
        /// As in `fault`: `"imu"` when the pointing angle is back, `"sink:NAME"` a cue sink.
        #[serde(default, skip_serializing_if = "Option::is_none")]
        sensor: Option<String>,
    },
    /// A detected feature.
    Feature(FeatureRecord),
    /// A hazard told (or told again with a refined class, same id).
    Hazard(HazardRecord),
    /// A cue pattern was triggered.
    Cue {
        /// Time, seconds.
        t_s: f64,
        /// `jump_nearer`, `jump_farther`, `crease`, `no_return` or `fault`.
        event: String,
    },
    /// The camera's exposure from this time on, as light compensation (paper 2.2.3) set it: for
    /// a simulated camera the exposure its frames are taken with; for frames from a folder or a
    /// pipe the request to give the camera's own controls (the frames cannot take it back).
    Exposure {
        /// Time, seconds.
        t_s: f64,
        /// Integration time, seconds.
        integration_s: f64,
        /// Gain.
        gain: f64,
        /// Whether the frames were taken with it (`false`: a request the device cannot apply).
        applied: bool,
    },
    /// The run ended normally.
    End {
        /// Time, seconds.
        t_s: f64,
        /// Samples consumed.
        samples: u64,
    },
}

/// Which part of the device a `fault` or `recovered` record is about (its `sensor` field).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Part<'a> {
    /// The range source (no `sensor`).
    Range,
    /// The pointing angle (`"imu"`, or any other sensor name that is not a sink).
    Imu,
    /// A cue sink (`"sink:NAME"`): the name as given to `--cue`.
    Sink(&'a str),
}

impl<'a> Part<'a> {
    /// The part a record's `sensor` field names.
    pub fn of(sensor: Option<&'a str>) -> Part<'a> {
        match sensor {
            None => Part::Range,
            Some(s) => s.strip_prefix("sink:").map_or(Part::Imu, Part::Sink),
        }
    }
}

/// Why a session cannot be written or read.
#[derive(Debug, thiserror::Error)]
pub enum SessionError {
    /// The file cannot be created or opened.
    #[error("cannot {what} {path}: {source}")]
    Open {
        /// "create" or "open".
        what: &'static str,
        /// The file.
        path: String,
        /// Why.
        source: std::io::Error,
    },
    /// A record cannot be written (disk full, file gone).
    #[error("cannot write {path}: {source}")]
    Write {
        /// The file.
        path: String,
        /// Why.
        source: std::io::Error,
    },
    /// The file is empty.
    #[error("{source_name}: empty file")]
    Empty {
        /// The file.
        source_name: String,
    },
    /// A line is not a valid header or record (not UTF-8, not JSON, not a record).
    #[error("{source_name}:{line}: {message}")]
    Line {
        /// The file.
        source_name: String,
        /// Its line, from 1.
        line: usize,
        /// What is wrong.
        message: String,
    },
    /// A session written by another format version.
    #[error("{source_name}: session format {found} (this vcane reads {VERSION})")]
    Version {
        /// The file.
        source_name: String,
        /// The version it has.
        found: u32,
    },
}

/// Writes a session, flushing every record.
pub struct SessionWriter {
    w: std::io::BufWriter<std::fs::File>,
    path: std::path::PathBuf,
}

impl SessionWriter {
    /// Create the file and write the header.
    pub fn create(path: &Path, header: &Header) -> Result<SessionWriter, SessionError> {
        let f = std::fs::File::create(path).map_err(|source| SessionError::Open {
            what: "create",
            path: path.display().to_string(),
            source,
        })?;
        let mut s = SessionWriter { w: std::io::BufWriter::new(f), path: path.to_path_buf() };
        s.line(header)?;
        Ok(s)
    }

    fn line<T: Serialize>(&mut self, v: &T) -> Result<(), SessionError> {
        let e =
            |source: std::io::Error| SessionError::Write { path: self.path.display().to_string(), source };
        serde_json::to_writer(&mut self.w, v).map_err(|x| e(std::io::Error::other(x)))?;
        self.w.write_all(b"\n").map_err(e)?;
        self.w.flush().map_err(e)
    }

    /// Append a record.
    pub fn write(&mut self, r: &Record) -> Result<(), SessionError> {
        self.line(r)
    }
}

/// A read session.
#[derive(Clone, Debug, PartialEq)]
pub struct Session {
    /// The header.
    pub header: Header,
    /// Complete records.
    pub records: Vec<Record>,
    /// Whether the file ended with an incomplete line (cut short).
    pub truncated: bool,
}

/// Read a session; a final incomplete or unreadable line is dropped and reported as
/// `truncated`, an unreadable line before it is an error naming it.
pub fn read_session(path: &Path) -> Result<Session, SessionError> {
    let bytes = std::fs::read(path).map_err(|source| SessionError::Open {
        what: "open",
        path: path.display().to_string(),
        source,
    })?;
    parse_session(&bytes, &path.display().to_string())
}

/// [`read_session`] from the bytes of a session file; `source_name` names it in errors.
pub fn parse_session(bytes: &[u8], source_name: &str) -> Result<Session, SessionError> {
    let at =
        |line: usize, message: String| SessionError::Line { source_name: source_name.into(), line, message };
    let mut lines: Vec<&str> = Vec::new();
    let mut rest = bytes;
    while !rest.is_empty() {
        let (line, next) = match rest.iter().position(|&b| b == b'\n') {
            Some(i) => (&rest[..i], &rest[i + 1..]),
            None => (rest, &rest[rest.len()..]),
        };
        let line = line.strip_suffix(b"\r").unwrap_or(line);
        let line = std::str::from_utf8(line).map_err(|e| at(lines.len() + 1, format!("cannot read: {e}")))?;
        lines.push(line);
        rest = next;
    }
    let ends_clean = bytes.last() == Some(&b'\n');
    let first = lines.first().ok_or_else(|| SessionError::Empty { source_name: source_name.into() })?;
    let header: Header =
        serde_json::from_str(first).map_err(|e| at(1, format!("not a vcane session header: {e}")))?;
    if header.vcane_session != VERSION {
        return Err(SessionError::Version { source_name: source_name.into(), found: header.vcane_session });
    }
    let mut records = Vec::new();
    let mut truncated = false;
    let n = lines.len();
    for (i, l) in lines.iter().enumerate().skip(1) {
        match serde_json::from_str::<Record>(l) {
            Ok(r) if i + 1 < n || ends_clean => records.push(r),
            Ok(_) => truncated = true, // a last line without its newline may be partial
            Err(_) if i + 1 == n => truncated = true,
            Err(e) => return Err(at(i + 1, e.to_string())),
        }
    }
    Ok(Session { header, records, truncated })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn parts_of_the_device() {
        assert_eq!(Part::of(None), Part::Range);
        assert_eq!(Part::of(Some("imu")), Part::Imu);
        assert_eq!(Part::of(Some("sink:serial:/dev/ttyACM0")), Part::Sink("serial:/dev/ttyACM0"));
    }

    #[test]
    fn round_trip_and_a_recording_cut_short() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("s.jsonl");
        let h = Header {
            vcane_session: 1,
            source: "sim:wall".into(),
            config: serde_json::json!({"gate": 0.99}),
            noise_model: None,
        };
        let mut w = SessionWriter::create(&p, &h).unwrap();
        w.write(&Record::Sample { t_s: 0.0, range_m: Some(1.0), pitch_rad: None, accel_m_s2: None }).unwrap();
        w.write(&Record::Sample {
            t_s: 0.1,
            range_m: None,
            pitch_rad: Some(-0.5),
            accel_m_s2: Some([0.5, -1.0]),
        })
        .unwrap();
        w.write(&Record::Cue { t_s: 0.1, event: "no_return".into() }).unwrap();
        drop(w);
        let s = read_session(&p).unwrap();
        assert_eq!(s.records.len(), 3);
        assert!(!s.truncated);
        // Power loss in the middle of a line.
        let mut bytes = std::fs::read(&p).unwrap();
        bytes.extend_from_slice(b"{\"rec\":\"sample\",\"t_s\":0.2,\"ran");
        std::fs::write(&p, &bytes).unwrap();
        let s = read_session(&p).unwrap();
        assert_eq!(s.records.len(), 3);
        assert!(s.truncated);
        std::fs::write(&p, "not json\n").unwrap();
        assert!(read_session(&p).unwrap_err().to_string().contains("s.jsonl:1"));
    }

    #[test]
    fn parse_from_bytes_crlf_and_bad_utf8() {
        let h = "{\"vcane_session\":1,\"source\":\"x\",\"config\":{}}";
        let text = format!("{h}\r\n{{\"rec\":\"end\",\"t_s\":1.0,\"samples\":0}}\r\n");
        let s = parse_session(text.as_bytes(), "m.jsonl").unwrap();
        assert_eq!(s.records, vec![Record::End { t_s: 1.0, samples: 0 }]);
        assert!(!s.truncated);
        let mut bad = format!("{h}\n").into_bytes();
        bad.extend_from_slice(b"\xff\xfe\n{}\n");
        assert!(
            parse_session(&bad, "m.jsonl").unwrap_err().to_string().starts_with("m.jsonl:2: cannot read")
        );
        assert!(parse_session(b"", "m.jsonl").unwrap_err().to_string().contains("empty file"));
    }
}
