//! The feature-event JSON Lines format: one JSON object per detected feature.
//!
//! ```text
//! {"index":118,"decided_index":119,"t_s":7.8667,"decided_t_s":7.9333,"kind":"crease","range_m":1.86,"range_before_m":1.93,"pitch_rad":-0.47}
//! ```
//! - `index`: first sample on the new surface (0-based sample count of the input);
//! - `decided_index`: the sample at which the detector decided (the cue fires here);
//! - `t_s`, `decided_t_s`: their times, seconds;
//! - `kind`: `jump_nearer`, `jump_farther` or `crease`;
//! - `range_m`: range measured at `index`; `range_before_m`: what the old surface predicted there;
//! - `pitch_rad`: pitch at `index` when known, else `null`.

use std::io::Write;

use serde::{Deserialize, Serialize};
use vcane_core::track::{Feature, FeatureKind};

/// The serialised form of a [`Feature`].
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct FeatureRecord {
    /// First sample on the new surface.
    pub index: u64,
    /// Sample at which the detector decided.
    pub decided_index: u64,
    /// Time of `index`, seconds.
    pub t_s: f64,
    /// Time of `decided_index`, seconds.
    pub decided_t_s: f64,
    /// `jump_nearer`, `jump_farther` or `crease`.
    pub kind: String,
    /// Range at `index`, metres.
    pub range_m: f64,
    /// Range the old surface predicted at `index`, metres.
    pub range_before_m: f64,
    /// Pitch at `index`, radians.
    pub pitch_rad: Option<f64>,
}

impl From<&Feature> for FeatureRecord {
    fn from(f: &Feature) -> Self {
        FeatureRecord {
            index: f.index,
            decided_index: f.decided_index,
            t_s: f.t_s,
            decided_t_s: f.decided_t_s,
            kind: f.kind.name().to_string(),
            range_m: f.range_after_m,
            range_before_m: f.range_before_m,
            pitch_rad: f.pitch_rad,
        }
    }
}

impl FeatureRecord {
    /// Back to a core feature (`None` for an unknown kind).
    pub fn to_feature(&self) -> Option<Feature> {
        let kind = match self.kind.as_str() {
            "jump_nearer" => FeatureKind::JumpNearer,
            "jump_farther" => FeatureKind::JumpFarther,
            "crease" => FeatureKind::Crease,
            _ => return None,
        };
        Some(Feature {
            index: self.index,
            decided_index: self.decided_index,
            t_s: self.t_s,
            decided_t_s: self.decided_t_s,
            kind,
            range_before_m: self.range_before_m,
            range_after_m: self.range_m,
            pitch_rad: self.pitch_rad,
        })
    }
}

/// Write one feature as a JSON line.
pub fn write_feature_line(w: &mut impl Write, f: &Feature) -> std::io::Result<()> {
    serde_json::to_writer(&mut *w, &FeatureRecord::from(f)).map_err(std::io::Error::other)?;
    w.write_all(b"\n")
}

/// Write features as JSON Lines.
pub fn write_features(w: &mut impl Write, features: &[Feature]) -> std::io::Result<()> {
    for f in features {
        write_feature_line(w, f)?;
    }
    w.flush()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn round_trip() {
        let f = Feature {
            index: 3,
            decided_index: 4,
            t_s: 0.2,
            decided_t_s: 0.26,
            kind: FeatureKind::JumpFarther,
            range_before_m: 1.5,
            range_after_m: 2.1,
            pitch_rad: None,
        };
        let mut out = Vec::new();
        write_features(&mut out, &[f]).unwrap();
        let text = String::from_utf8(out).unwrap();
        assert!(text.ends_with('\n') && text.contains("\"kind\":\"jump_farther\""));
        let back: FeatureRecord = serde_json::from_str(text.trim()).unwrap();
        assert_eq!(back.to_feature(), Some(f));
    }
}
