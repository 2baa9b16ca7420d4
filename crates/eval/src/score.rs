//! Scoring detections against the simulator's ground truth.
//!
//! Rules (the tracking issue's): a true hazard transition counts as found when a feature is
//! decided no earlier than one sample before it and no later than 150 ms after it (300 ms for
//! creases; at least 2 and 4 samples); hazard transitions closer than 100 ms (at least 3 samples)
//! count as one; non-hazard transitions (gentle creases, lost and regained returns) are neutral:
//! detecting them (until the next transition, at most a second later) is neither required nor a
//! false alarm. Every other feature is a false alarm.

use serde::Serialize;
use vcane_core::track::{Feature, FeatureKind};
use vcane_sim::{Transition, TransitionKind};

/// Matching windows, derived from the sample rate.
#[derive(Clone, Copy, Debug)]
pub struct Windows {
    /// Samples after a jump within which a decision counts.
    pub jump: u64,
    /// Samples after a crease within which a decision counts.
    pub crease: u64,
    /// Transitions closer than this many samples merge.
    pub merge: u64,
}

impl Windows {
    /// The standard windows at `rate_hz`.
    pub fn at(rate_hz: f64) -> Windows {
        Windows {
            jump: ((0.150 * rate_hz).floor() as u64).max(2),
            crease: ((0.300 * rate_hz).floor() as u64).max(4),
            merge: ((0.100 * rate_hz).ceil() as u64).max(3),
        }
    }
}

/// The broad class of a transition or feature, for per-kind tables.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Class {
    /// Jump nearer.
    JumpNearer,
    /// Jump farther.
    JumpFarther,
    /// Crease.
    Crease,
}

impl Class {
    fn of(kind: TransitionKind) -> Option<Class> {
        match kind {
            TransitionKind::JumpNearer => Some(Class::JumpNearer),
            TransitionKind::JumpFarther => Some(Class::JumpFarther),
            TransitionKind::Crease => Some(Class::Crease),
            _ => None,
        }
    }

    /// Name for tables.
    pub fn name(self) -> &'static str {
        match self {
            Class::JumpNearer => "jump_nearer",
            Class::JumpFarther => "jump_farther",
            Class::Crease => "crease",
        }
    }
}

/// One hazard (a group of merged true transitions) and how it was detected.
#[derive(Clone, Debug, Serialize)]
pub struct HazardResult {
    /// Index of the first transition of the group.
    pub index: u64,
    /// Class of the group (a jump if any member is one).
    pub class: Class,
    /// Whether a feature matched.
    pub found: bool,
    /// Delay of the first matching decision after the matched transition, samples.
    pub delay_samples: Option<i64>,
    /// Whether the matching feature's kind agrees with the class.
    pub kind_correct: Option<bool>,
    /// True range to the group's first transition (the nearer side), metres, when known.
    pub range_m: Option<f64>,
}

/// The score of one run.
#[derive(Clone, Debug, Default, Serialize)]
pub struct RunScore {
    /// Every hazard group.
    pub hazards: Vec<HazardResult>,
    /// Features matching no transition.
    pub false_alarms: u32,
    /// The sample index at which each false feature was decided.
    pub false_alarm_indices: Vec<u64>,
    /// Features matching a neutral transition.
    pub neutral: u32,
    /// Extra features on an already matched hazard.
    pub duplicates: u32,
    /// For each of them: the sample it was decided at and the hazard's first transition.
    pub duplicate_indices: Vec<(u64, u64)>,
}

struct Window {
    lo: u64,
    hi: u64,
    at: u64,
}

/// Score `features` against `truth` for a run of `samples` samples at `rate_hz`. Hazards too
/// close to the end of the run to be decided within their window are left out (a real device
/// keeps sampling; a simulated sweep stops).
pub fn score(truth: &[Transition], features: &[Feature], rate_hz: f64, samples: usize) -> RunScore {
    let w = Windows::at(rate_hz);
    let end = samples as u64;
    // Group hazards.
    let mut groups: Vec<(Class, Vec<Window>, Option<f64>)> = Vec::new();
    let mut last_idx: Option<u64> = None;
    for t in truth.iter().filter(|t| t.hazard) {
        let Some(class) = Class::of(t.kind) else { continue };
        let idx = t.index as u64;
        let span = if class == Class::Crease { w.crease } else { w.jump };
        let win = Window { lo: idx.saturating_sub(1), hi: idx + span, at: idx };
        if win.hi >= end {
            // Not decidable before the run ends: neutral.
            continue;
        }
        match (groups.last_mut(), last_idx) {
            (Some(g), Some(prev)) if idx - prev < w.merge => {
                if class != Class::Crease {
                    g.0 = class;
                }
                g.1.push(win);
            }
            _ => {
                let range_m = match (t.range_before_m, t.range_after_m) {
                    (Some(a), Some(b)) => Some(a.min(b)),
                    (a, b) => a.or(b),
                };
                groups.push((class, vec![win], range_m))
            }
        }
        last_idx = Some(idx);
    }
    // A neutral transition's surface change stays explainable until the next transition (at
    // most one second): a late detection of a ramp's gentle crease is not a false alarm.
    let second = rate_hz.ceil() as u64;
    let neutral: Vec<Window> = truth
        .iter()
        .enumerate()
        .filter(|(_, t)| !t.hazard || t.index as u64 + w.jump.max(w.crease) >= end)
        .map(|(i, t)| {
            let idx = t.index as u64;
            let next = truth.get(i + 1).map_or(end, |n| n.index as u64);
            let hi = (next + w.jump).min(idx + second).max(idx + w.crease);
            Window { lo: idx.saturating_sub(1), hi, at: idx }
        })
        .collect();
    let mut out = RunScore::default();
    let mut matched: Vec<Option<(i64, bool)>> = vec![None; groups.len()];
    for f in features {
        let d = f.decided_index;
        // Among the groups whose window holds the decision, prefer one not matched yet, and
        // among those the latest transition at or before the decision.
        let mut hit: Option<(usize, Class, u64)> = None;
        for (gi, (class, wins, _)) in groups.iter().enumerate() {
            for x in wins.iter().filter(|x| x.lo <= d && d <= x.hi) {
                let better = match hit {
                    None => true,
                    Some((hg, _, hat)) => {
                        let (free, hfree) = (matched[gi].is_none(), matched[hg].is_none());
                        (free && !hfree) || (free == hfree && x.at <= d && (hat > d || x.at > hat))
                    }
                };
                if better {
                    hit = Some((gi, *class, x.at));
                }
            }
        }
        match hit {
            Some((gi, class, at)) => {
                if matched[gi].is_some() {
                    out.duplicates += 1;
                    out.duplicate_indices.push((d, groups[gi].1[0].at));
                } else {
                    let ok = matches!(
                        (class, f.kind),
                        (Class::Crease, FeatureKind::Crease)
                            | (Class::JumpNearer, FeatureKind::JumpNearer)
                            | (Class::JumpFarther, FeatureKind::JumpFarther)
                    );
                    matched[gi] = Some((d as i64 - at as i64, ok));
                }
            }
            None => {
                if neutral.iter().any(|x| x.lo <= d && d <= x.hi) {
                    out.neutral += 1;
                } else {
                    out.false_alarms += 1;
                    out.false_alarm_indices.push(d);
                }
            }
        }
    }
    out.hazards = groups
        .iter()
        .zip(&matched)
        .map(|((class, wins, range_m), m)| HazardResult {
            index: wins[0].at,
            class: *class,
            found: m.is_some(),
            delay_samples: m.map(|x| x.0),
            kind_correct: m.map(|x| x.1),
            range_m: *range_m,
        })
        .collect();
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    fn tr(index: usize, kind: TransitionKind, hazard: bool) -> Transition {
        Transition {
            index,
            t_s: index as f64 / 15.0,
            kind,
            from_segment: Some(0),
            to_segment: Some(1),
            range_before_m: Some(1.0),
            range_after_m: Some(1.0),
            crease_angle_rad: 0.0,
            hazard,
            skipped: 0,
        }
    }

    fn feat(index: u64, decided: u64, kind: FeatureKind) -> Feature {
        Feature {
            index,
            decided_index: decided,
            t_s: 0.0,
            decided_t_s: 0.0,
            kind,
            range_before_m: 1.0,
            range_after_m: 1.2,
            pitch_rad: None,
        }
    }

    #[test]
    fn windows_merge_and_false_alarms() {
        use TransitionKind::*;
        let truth = [
            tr(10, Crease, true),
            tr(11, Crease, true), // merges with 10
            tr(30, JumpFarther, true),
            tr(50, Crease, false), // gentle: neutral
        ];
        let w = Windows::at(15.0);
        assert_eq!((w.jump, w.crease, w.merge), (2, 4, 3));
        let f = [
            feat(11, 12, FeatureKind::Crease),
            feat(12, 13, FeatureKind::Crease),      // duplicate in the group
            feat(30, 33, FeatureKind::JumpFarther), // too late (> 2 samples)
            feat(50, 51, FeatureKind::Crease),      // neutral
            feat(70, 71, FeatureKind::JumpNearer),  // false alarm
        ];
        let s = score(&truth, &f, 15.0, 100);
        assert_eq!(s.hazards.len(), 2);
        assert!(s.hazards[0].found);
        assert_eq!(s.hazards[0].delay_samples, Some(1), "delay from the matched member");
        assert!(!s.hazards[1].found);
        assert_eq!((s.duplicates, s.neutral, s.false_alarms), (1, 1, 2));
    }

    #[test]
    fn one_sample_early_counts() {
        let truth = [tr(20, TransitionKind::JumpNearer, true)];
        let s = score(&truth, &[feat(19, 19, FeatureKind::JumpNearer)], 15.0, 100);
        assert!(s.hazards[0].found && s.hazards[0].kind_correct == Some(true));
        let s = score(&truth, &[feat(18, 18, FeatureKind::JumpNearer)], 15.0, 100);
        assert!(!s.hazards[0].found);
        assert_eq!(s.false_alarms, 1);
    }
}
