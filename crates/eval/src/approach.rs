//! The approach suite: a hand sweeping up and down several times over a generated scene (one
//! hazard of each class, or a bare floor), walking towards it or standing, so that the hazard
//! is seen sweep after sweep, nearer each time as the walk goes on. Scored on what the user
//! hears across the sweeps: whether the hazard is told as one hazard (one id), on how many of
//! the sweeps that reached it it was told (first or again), the class its id ends with, the
//! distance told at every telling against the true one then, and the hazards told that match
//! nothing, with how many of them were seen on one sweep only (a ghost).

use serde::Serialize;
use vcane_core::discover::HazardClass;
use vcane_sim::Profile;
use vcane_sim::hazards::{SeenHazard, seen_hazards};

use crate::error::EvalError;
use crate::hazards::{
    HazardRun, Input, SceneClass, Told, cm, discover, generate_scene, match_told, median, pct, scene_runs,
    share,
};
use crate::suite::{HandClass, SensorClass, Split, first_seed};

/// Full up-and-down cycles of an approach (six sweeps one way or the other).
pub const CYCLES: &str = "sweeps:3";

/// The hands of the approach suite, in table order.
pub const HANDS: [HandClass; 3] = [HandClass::Real, HandClass::WalkTrace, HandClass::WalkGait];

/// The inputs scored (range only tells nothing: see the hazard suite).
pub const INPUTS: [Input; 2] = [Input::PitchAccel, Input::Pitch];

/// The score of one approach and input.
#[derive(Clone, Debug, Serialize)]
pub struct ApproachScore {
    /// The run.
    pub run: HazardRun,
    /// Inputs the discoverer had.
    pub input: Input,
    /// The first hazard the whole run reached, classed as the run could tell it.
    pub hazard: Option<SeenHazard>,
    /// Sweeps (legs) on which the beam reached it.
    pub legs_reaching: usize,
    /// Of those, the ones on which it was told (first or again).
    pub legs_told: usize,
    /// Every announcement, matched against the run's hazards.
    pub told: Vec<Told>,
}

impl ApproachScore {
    /// Distinct ids told for the hazard.
    pub fn ids(&self) -> Vec<u32> {
        let mut ids: Vec<u32> = self.told.iter().filter(|t| t.matched == Some(0)).map(|t| t.id).collect();
        ids.sort_unstable();
        ids.dedup();
        ids
    }

    /// The class the hazard's first id ended the run with.
    pub fn final_class(&self) -> Option<HazardClass> {
        let first = self.told.iter().find(|t| t.matched == Some(0))?;
        self.told.iter().rev().find(|t| t.id == first.id).map(|t| t.class)
    }

    /// Ids told that match no hazard of the run, each with the most sweeps it was seen on.
    pub fn others(&self) -> Vec<(u32, u32)> {
        let mut out: Vec<(u32, u32)> = Vec::new();
        for t in self.told.iter().filter(|t| t.matched.is_none()) {
            // An id matched once anywhere is the hazard's, not a ghost.
            if self.told.iter().any(|u| u.id == t.id && u.matched.is_some()) {
                continue;
            }
            match out.iter_mut().find(|(id, _)| *id == t.id) {
                Some(o) => o.1 = o.1.max(t.sightings),
                None => out.push((t.id, t.sightings)),
            }
        }
        out
    }
}

/// The approach suite for one hand: every scene class x 20 and 45 deg/s x cameras at 15 and
/// 30 Hz and the 100 Hz lidar x `seeds`, each run [`CYCLES`] of up-and-down sweeps (a walker
/// arrives at the scene's standing spot as the last sweep ends, so the hazard comes into the
/// cane's 4 m on the way).
pub fn approach_runs(hand: HandClass, split: Split, seeds: u64) -> Vec<HazardRun> {
    let sensors = [SensorClass::Camera15, SensorClass::Camera30, SensorClass::Lidar100];
    scene_runs(hand, split, first_seed(hand, split, 20_000), &[CYCLES], &[20.0, 45.0], &sensors, seeds)
}

/// The samples of one leg as a profile of their own (for the hazards that leg reached).
fn leg(profile: &Profile, from: usize, to: usize) -> Profile {
    Profile { samples: profile.samples[from..to].to_vec(), transitions: Vec::new() }
}

/// Simulate an approach, discover, and score it for each input.
pub fn score_approach(hr: &HazardRun, inputs: &[Input]) -> Result<Vec<ApproachScore>, EvalError> {
    let scene = generate_scene(hr.class, hr.run.split, hr.run.seed)?;
    let (profile, drawn, scene) = hr.run.simulate_in(scene)?;
    let seen = seen_hazards(&scene, &profile);
    let hazard = seen.first().cloned();
    let mut bounds = drawn.leg_starts.clone();
    bounds.push(profile.samples.len());
    // Legs that reached the run's first hazard.
    let reaching: Vec<usize> = (0..bounds.len() - 1)
        .filter(|&k| {
            hazard.as_ref().is_some_and(|h| {
                seen_hazards(&scene, &leg(&profile, bounds[k], bounds[k + 1]))
                    .iter()
                    .any(|s| (s.hazard.edge_x_m - h.hazard.edge_x_m).abs() < 1e-9)
            })
        })
        .collect();
    let leg_of = |index: u64| bounds.partition_point(|&b| b as u64 <= index).saturating_sub(1);
    let samples = profile.measured();
    let mut out = Vec::new();
    for &input in inputs {
        let told =
            match_told(&discover(&samples, input, hr.run.sensor), &seen, &profile, drawn.offset_forward_m);
        let legs_told = reaching
            .iter()
            .filter(|&&k| told.iter().any(|t| t.matched == Some(0) && leg_of(t.decided_index) == k))
            .count();
        out.push(ApproachScore {
            run: hr.clone(),
            input,
            hazard: hazard.clone(),
            legs_reaching: reaching.len(),
            legs_told,
            told,
        });
    }
    Ok(out)
}

/// Score every approach for every input (on all cores).
pub fn evaluate_approaches(runs: &[HazardRun], inputs: &[Input]) -> Result<Vec<ApproachScore>, EvalError> {
    crate::suite::parallel_map(runs, |r| score_approach(r, inputs))
}

/// One hand and input's approaches, summed up.
#[derive(Clone, Debug, Default, Serialize)]
pub struct ApproachSummary {
    /// Approaches scored.
    pub approaches: usize,
    /// Of them, those whose run reached a hazard.
    pub hazard_approaches: usize,
    /// Share of those whose hazard was told at all.
    pub told_share: f64,
    /// Share of the told hazards told under one id only (the others were told as new again).
    pub one_id_share: f64,
    /// Share of the sweeps that reached a hazard on which it was told (first or again).
    pub legs_told_share: f64,
    /// Share of the hazard approaches whose hazard's first id ends with the right class.
    pub final_right_share: f64,
    /// Median distance error over every telling of a hazard, metres.
    pub median_distance_error_m: Option<f64>,
    /// Share of the bare-floor approaches that told nothing.
    pub floor_quiet_share: f64,
    /// Hazards told matching nothing, per approach (all scenes).
    pub others_per_approach: f64,
    /// Share of those seen on one sweep only.
    pub others_once_share: f64,
}

/// Sum up approaches.
pub fn summarise_approaches<'a>(scores: impl IntoIterator<Item = &'a ApproachScore>) -> ApproachSummary {
    let mut s = ApproachSummary::default();
    let (mut told, mut one_id, mut final_right, mut legs, mut legs_told) =
        (0usize, 0usize, 0usize, 0usize, 0usize);
    let (mut floors, mut quiet, mut others, mut once) = (0usize, 0usize, 0usize, 0usize);
    let mut errors = Vec::new();
    for r in scores {
        s.approaches += 1;
        let o = r.others();
        others += o.len();
        once += o.iter().filter(|(_, n)| *n <= 1).count();
        match &r.hazard {
            Some(h) => {
                s.hazard_approaches += 1;
                legs += r.legs_reaching;
                legs_told += r.legs_told;
                let ids = r.ids();
                if !ids.is_empty() {
                    told += 1;
                    if ids.len() == 1 {
                        one_id += 1;
                    }
                }
                if r.final_class() == Some(h.hazard.class) {
                    final_right += 1;
                }
                errors.extend(
                    r.told
                        .iter()
                        .filter(|t| t.matched == Some(0))
                        .filter_map(|t| t.true_distance_m.map(|d| (t.distance_m - d).abs())),
                );
            }
            None if r.run.class == SceneClass::Floor => {
                floors += 1;
                if r.told.is_empty() {
                    quiet += 1;
                }
            }
            None => {}
        }
    }
    s.told_share = share(told, s.hazard_approaches);
    s.one_id_share = share(one_id, told);
    s.legs_told_share = share(legs_told, legs);
    s.final_right_share = share(final_right, s.hazard_approaches);
    s.median_distance_error_m = median(errors);
    s.floor_quiet_share = share(quiet, floors);
    s.others_per_approach = others as f64 / s.approaches.max(1) as f64;
    s.others_once_share = share(once, others);
    s
}

/// The markdown table: one row per hand and input.
pub fn report(scores: &[ApproachScore], hands: &[HandClass], inputs: &[Input]) -> String {
    let mut md = String::from(
        "| hand | input | approaches | hazard told | told as one hazard | sweeps told / sweeps reaching it | final class right | distance err (cm) | bare floor quiet | others/approach | of them seen once |\n|---|---|---|---|---|---|---|---|---|---|---|\n",
    );
    for &h in hands {
        for &i in inputs {
            let s = summarise_approaches(scores.iter().filter(|r| r.run.run.hand == h && r.input == i));
            if s.approaches == 0 {
                continue;
            }
            md += &format!(
                "| {} | {} | {} | {} | {} | {} | {} | {} | {} | {:.2} | {} |\n",
                h.name(),
                i.name(),
                s.approaches,
                pct(s.told_share),
                pct(s.one_id_share),
                pct(s.legs_told_share),
                pct(s.final_right_share),
                cm(s.median_distance_error_m),
                pct(s.floor_quiet_share),
                s.others_per_approach,
                pct(s.others_once_share),
            );
        }
    }
    md
}
