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
//!
//! Hazards ([`vcane_core::discover`]) share the stream: a line with a `hazard` key.
//!
//! ```text
//! {"hazard":"step_up","id":1,"index":40,"decided_index":44,"t_s":2.6667,"decided_t_s":2.9333,"distance_m":1.52,"height_m":0.148,"slope_deg":null,"steps":null,"rise_m":null,"run_m":null,"confidence":0.8,"sightings":1}
//! ```
//! - `hazard`: `step_up`, `step_down`, `stairs_up`, `stairs_down`, `wall`, `obstacle`,
//!   `ramp_up` or `ramp_down`; `id`: the same hazard told again (a refined class, or seen again
//!   on a later sweep: a line a sweep, with its distance then) keeps it;
//! - `index`, `decided_index`, `t_s`, `decided_t_s`: the edge's sample and the deciding one;
//! - `distance_m`: horizontal distance from the wrist to the edge at the decision;
//! - `height_m`: signed height of a step, or what was seen of a wall or an obstacle;
//! - `slope_deg`: a ramp's slope (up positive); `steps`, `rise_m`, `run_m`: a stair's steps,
//!   one rise and the mean tread;
//! - `confidence` 0..1; `sightings`: sweeps it was seen on.
//!
//! Lines are in the order things were decided (a feature before a hazard decided at the same
//! sample); [`parse_line`] tells the two apart.

use std::io::Write;

use serde::{Deserialize, Serialize};
use vcane_core::discover::{Hazard, HazardClass};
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

/// The serialised form of a [`Hazard`].
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct HazardRecord {
    /// Class name (`step_up`, ...).
    pub hazard: String,
    /// Identity across tellings.
    pub id: u32,
    /// First sample on the edge.
    pub index: u64,
    /// Sample at which it was decided.
    pub decided_index: u64,
    /// Time of `index`, seconds.
    pub t_s: f64,
    /// Time of `decided_index`, seconds.
    pub decided_t_s: f64,
    /// Horizontal distance from the wrist to the edge at the decision, metres.
    pub distance_m: f64,
    /// Signed height of a step, a wall or an obstacle, metres.
    pub height_m: Option<f64>,
    /// Slope of a ramp, degrees, up positive.
    pub slope_deg: Option<f64>,
    /// Steps of a stair.
    pub steps: Option<u32>,
    /// One rise of a stair, metres (signed).
    pub rise_m: Option<f64>,
    /// Mean tread of a stair, metres.
    pub run_m: Option<f64>,
    /// Confidence 0..1.
    pub confidence: f64,
    /// Sweeps it was seen on.
    #[serde(default = "one")]
    pub sightings: u32,
}

fn one() -> u32 {
    1
}

fn is_stairs(c: HazardClass) -> bool {
    matches!(c, HazardClass::StairsUp | HazardClass::StairsDown)
}

impl From<&Hazard> for HazardRecord {
    fn from(h: &Hazard) -> Self {
        let stairs = is_stairs(h.class);
        HazardRecord {
            hazard: h.class.name().to_string(),
            id: h.id,
            index: h.index,
            decided_index: h.decided_index,
            t_s: h.t_s,
            decided_t_s: h.decided_t_s,
            distance_m: h.distance_m,
            height_m: h.height_m.filter(|_| !stairs),
            slope_deg: h.slope_rad.map(f64::to_degrees),
            steps: h.steps,
            rise_m: h.height_m.filter(|_| stairs),
            run_m: h.run_m,
            confidence: h.confidence,
            sightings: h.sightings,
        }
    }
}

impl HazardRecord {
    /// The class (`None` for an unknown name).
    pub fn class(&self) -> Option<HazardClass> {
        HazardClass::from_name(&self.hazard)
    }

    /// Back to a core hazard (`None` for an unknown class).
    pub fn to_hazard(&self) -> Option<Hazard> {
        let class = self.class()?;
        Some(Hazard {
            id: self.id,
            class,
            index: self.index,
            decided_index: self.decided_index,
            t_s: self.t_s,
            decided_t_s: self.decided_t_s,
            distance_m: self.distance_m,
            height_m: if is_stairs(class) { self.rise_m } else { self.height_m },
            slope_rad: self.slope_deg.map(f64::to_radians),
            steps: self.steps,
            run_m: self.run_m,
            confidence: self.confidence,
            sightings: self.sightings,
        })
    }
}

/// Write one hazard as a JSON line.
pub fn write_hazard_line(w: &mut impl Write, h: &Hazard) -> std::io::Result<()> {
    serde_json::to_writer(&mut *w, &HazardRecord::from(h)).map_err(std::io::Error::other)?;
    w.write_all(b"\n")
}

/// One line of the stream.
#[derive(Clone, Debug, PartialEq)]
pub enum Line {
    /// A feature.
    Feature(FeatureRecord),
    /// A hazard.
    Hazard(HazardRecord),
}

/// Parse one line of the stream (a `hazard` key makes it a hazard).
pub fn parse_line(text: &str) -> Result<Line, serde_json::Error> {
    let v: serde_json::Value = serde_json::from_str(text)?;
    if v.get("hazard").is_some() {
        serde_json::from_value(v).map(Line::Hazard)
    } else {
        serde_json::from_value(v).map(Line::Feature)
    }
}

/// Write features and hazards as one JSON Lines stream, in the order they were decided (a
/// feature before a hazard decided at the same sample; each list in its own order).
pub fn write_events(w: &mut impl Write, features: &[Feature], hazards: &[Hazard]) -> std::io::Result<()> {
    let (mut i, mut j) = (0, 0);
    while i < features.len() || j < hazards.len() {
        let feature_first = match (features.get(i), hazards.get(j)) {
            (Some(a), Some(b)) => a.decided_index <= b.decided_index,
            (a, _) => a.is_some(),
        };
        if feature_first {
            write_feature_line(w, &features[i])?;
            i += 1;
        } else {
            write_hazard_line(w, &hazards[j])?;
            j += 1;
        }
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

    fn hazard(class: HazardClass) -> Hazard {
        Hazard {
            id: 7,
            class,
            index: 40,
            decided_index: 44,
            t_s: 2.6667,
            decided_t_s: 2.9333,
            distance_m: 1.52,
            height_m: Some(0.17),
            slope_rad: None,
            steps: None,
            run_m: None,
            confidence: 0.8,
            sightings: 2,
        }
    }

    #[test]
    fn hazards_round_trip_beside_features() {
        let step = hazard(HazardClass::StepUp);
        let stairs = Hazard { class: HazardClass::StairsDown, steps: Some(4), run_m: Some(0.3), ..step };
        let ramp = Hazard { class: HazardClass::RampUp, height_m: None, slope_rad: Some(0.1), ..step };
        let f = Feature {
            index: 39,
            decided_index: 44,
            t_s: 2.6,
            decided_t_s: 2.9333,
            kind: FeatureKind::Crease,
            range_before_m: 1.5,
            range_after_m: 1.4,
            pitch_rad: Some(-0.5),
        };
        let mut out = Vec::new();
        write_events(&mut out, &[f], &[step, stairs, ramp]).unwrap();
        let text = String::from_utf8(out).unwrap();
        let lines: Vec<&str> = text.lines().collect();
        assert_eq!(lines.len(), 4);
        assert_eq!(parse_line(lines[0]).unwrap(), Line::Feature(FeatureRecord::from(&f)));
        assert!(lines[1].starts_with("{\"hazard\":\"step_up\",\"id\":7,"), "{}", lines[1]);
        assert!(
            lines[2].contains("\"rise_m\":0.17") && lines[2].contains("\"height_m\":null"),
            "{}",
            lines[2]
        );
        let back: Vec<Hazard> = lines[1..]
            .iter()
            .map(|l| match parse_line(l).unwrap() {
                Line::Hazard(r) => r.to_hazard().unwrap(),
                Line::Feature(_) => panic!("{l}"),
            })
            .collect();
        assert_eq!(back[0], step);
        assert_eq!(back[1], stairs);
        assert!((back[2].slope_rad.unwrap() - 0.1).abs() < 1e-12);
        assert_eq!(Hazard { slope_rad: ramp.slope_rad, ..back[2] }, ramp);
        let bad = lines[1].replace("step_up", "stair");
        match parse_line(&bad).unwrap() {
            Line::Hazard(r) => assert_eq!(r.to_hazard(), None),
            Line::Feature(_) => panic!(),
        }
    }
}
