//! The crossing suite: a walker who walks on over a curb, up or down, sweeping as before; the
//! body (and the wrist with it) goes up or down with the ground as the feet cross the edge
//! (`vcane_sim::ground`). Scored on what the user hears: whether the curb was told before the
//! feet reached it, and what was told after: there is nothing more in these scenes, so every
//! hazard first told once the feet are on the curb is a phantom (the floor seen to drop or rise
//! by the body's own climb).

use serde::Serialize;
use vcane_core::discover::HazardClass;
use vcane_sim::hazards::seen_hazards;

use crate::error::EvalError;
use crate::hazards::{
    HazardRun, Input, SceneClass, Told, discover, generate_scene, match_told, median, pct, scene_runs, share,
};
use crate::suite::{HandClass, SensorClass, Split, first_seed};

/// The walking hands of the crossing suite, in table order.
pub const HANDS: [HandClass; 2] = [HandClass::WalkTrace, HandClass::WalkGait];

/// The inputs scored (range only tells nothing: see the hazard suite).
pub const INPUTS: [Input; 2] = [Input::PitchAccel, Input::Pitch];

/// The walk goes on this long after the feet reach the curb, seconds.
pub const AFTER_S: f64 = 3.0;

/// Up-and-down cycles of a crossing (as the approach suite's).
pub const CYCLES: &str = crate::approach::CYCLES;

/// Telling counts as after the crossing from this long before the feet reach the edge,
/// seconds: the body starts up onto a step half a stride before.
const LEAD_S: f64 = 0.3;

/// The score of one crossing and input.
#[derive(Clone, Debug, Serialize)]
pub struct CrossingScore {
    /// The run.
    pub run: HazardRun,
    /// Inputs the discoverer had.
    pub input: Input,
    /// The curb's height, metres (negative down).
    pub height_m: f64,
    /// When the feet reached its edge, seconds.
    pub cross_t_s: f64,
    /// Whether it was told (first or again) before then.
    pub told_before: bool,
    /// How far ahead of the wrist its edge truly was when it was first told (before the
    /// crossing), metres: the user's warning.
    pub first_told_m: Option<f64>,
    /// Every announcement, matched against the run's hazards.
    pub told: Vec<Told>,
}

impl CrossingScore {
    /// Hazards first told after the crossing began (ids).
    pub fn phantoms_after(&self) -> usize {
        // (The announcements are in time order: an id not told before is first told after.)
        let start = self.cross_t_s - LEAD_S;
        let (before, after): (Vec<&Told>, Vec<&Told>) = self.told.iter().partition(|t| t.decided_t_s < start);
        let mut ids: Vec<u32> =
            after.iter().map(|t| t.id).filter(|id| !before.iter().any(|b| b.id == *id)).collect();
        ids.sort_unstable();
        ids.dedup();
        ids.len()
    }
}

/// Runs per seed asked for (a crossing is cheap, and two curbs make few runs).
pub const RUNS_PER_SEED: u64 = 3;

/// The crossing runs of one hand: curbs up and down x 20 and 45 deg/s x cameras at 15 and
/// 30 Hz and the 100 Hz lidar x [`RUNS_PER_SEED`] x `seeds`, each [`CYCLES`] of sweeps; a step
/// down deeper than a person steps (`vcane_sim::ground::MAX_STEP_M`) is left out when scored.
pub fn crossing_runs(hand: HandClass, split: Split, seeds: u64) -> Vec<HazardRun> {
    let sensors = [SensorClass::Camera15, SensorClass::Camera30, SensorClass::Lidar100];
    let curbs = [SceneClass::Hazard(HazardClass::StepUp), SceneClass::Hazard(HazardClass::StepDown)];
    let seeds = RUNS_PER_SEED * seeds;
    scene_runs(hand, split, first_seed(hand, split, 30_000), &[CYCLES], &[20.0, 45.0], &sensors, seeds)
        .into_iter()
        .filter(|r| curbs.contains(&r.class))
        .map(|mut r| {
            r.run.cross_for_s = Some(AFTER_S);
            r
        })
        .collect()
}

/// Simulate a crossing, discover, and score it for each input; `None` for a step down too deep
/// to walk off.
pub fn score_crossing(hr: &HazardRun, inputs: &[Input]) -> Result<Option<Vec<CrossingScore>>, EvalError> {
    let scene = generate_scene(hr.class, hr.run.split, hr.run.seed)?;
    let height_m = vcane_sim::hazards::scene_hazards(&scene).first().and_then(|h| h.height_m).unwrap_or(0.0);
    if height_m.abs() > vcane_sim::ground::MAX_STEP_M {
        return Ok(None);
    }
    let (profile, drawn, scene) = hr.run.simulate_in(scene)?;
    let cross_t_s = drawn.cross_t_s.unwrap_or(f64::INFINITY);
    let seen = seen_hazards(&scene, &profile);
    let samples = profile.measured();
    let out = inputs
        .iter()
        .map(|&input| {
            let told = match_told(
                &discover(&samples, input, hr.run.sensor),
                &seen,
                &profile,
                drawn.offset_forward_m,
            );
            let first = told.iter().find(|t| t.matched == Some(0) && t.decided_t_s < cross_t_s);
            let (told_before, first_told_m) = (first.is_some(), first.and_then(|t| t.true_distance_m));
            CrossingScore { run: hr.clone(), input, height_m, cross_t_s, told_before, first_told_m, told }
        })
        .collect();
    Ok(Some(out))
}

/// Score every crossing for every input (on all cores).
pub fn evaluate_crossings(runs: &[HazardRun], inputs: &[Input]) -> Result<Vec<CrossingScore>, EvalError> {
    crate::suite::parallel_map(runs, |r| score_crossing(r, inputs).map(Option::unwrap_or_default))
}

/// One hand, input and direction's crossings, summed up.
#[derive(Clone, Debug, Default, Serialize)]
pub struct CrossingSummary {
    /// Crossings scored.
    pub crossings: usize,
    /// Share of them whose curb was told before the feet reached it.
    pub told_before_share: f64,
    /// Share told nothing new after the crossing began.
    pub quiet_after_share: f64,
    /// Hazards first told after the crossing began, per crossing.
    pub phantoms_per_crossing: f64,
    /// The median of [`CrossingScore::first_told_m`] over the crossings told before, metres.
    pub median_first_told_m: Option<f64>,
    /// Share of the crossings whose curb was first told at least [`WARNING_M`] ahead.
    pub warned_share: f64,
}

/// A curb told this far ahead of the wrist or more gives a walker a second or so to act,
/// metres.
pub const WARNING_M: f64 = 1.0;

/// Sum up crossings.
pub fn summarise_crossings<'a>(scores: impl IntoIterator<Item = &'a CrossingScore>) -> CrossingSummary {
    let v: Vec<&CrossingScore> = scores.into_iter().collect();
    let phantoms: Vec<usize> = v.iter().map(|s| s.phantoms_after()).collect();
    CrossingSummary {
        crossings: v.len(),
        told_before_share: share(v.iter().filter(|s| s.told_before).count(), v.len()),
        quiet_after_share: share(phantoms.iter().filter(|&&n| n == 0).count(), v.len()),
        phantoms_per_crossing: phantoms.iter().sum::<usize>() as f64 / v.len().max(1) as f64,
        median_first_told_m: median(v.iter().filter_map(|s| s.first_told_m).collect()),
        warned_share: share(
            v.iter().filter(|s| s.first_told_m.is_some_and(|d| d >= WARNING_M)).count(),
            v.len(),
        ),
    }
}

/// The crossing table: per hand, input and direction (up, down).
pub fn report(scores: &[CrossingScore], hands: &[HandClass], inputs: &[Input]) -> String {
    let mut md = String::from(
        "| hand | input | curb | crossings | told before the feet reached it | first told, m ahead (median) | told >= 1 m ahead | quiet after the crossing | phantoms/crossing |\n|---|---|---|---|---|---|---|---|---|\n",
    );
    for &hand in hands {
        for &input in inputs {
            for (dir, up) in [("up", true), ("down", false)] {
                let s = summarise_crossings(
                    scores
                        .iter()
                        .filter(|s| s.run.run.hand == hand && s.input == input && (s.height_m > 0.0) == up),
                );
                if s.crossings == 0 {
                    continue;
                }
                md.push_str(&format!(
                    "| {} | {} | {dir} | {} | {} | {} | {} | {} | {:.2} |\n",
                    hand.name(),
                    input.name(),
                    s.crossings,
                    pct(s.told_before_share),
                    s.median_first_told_m.map_or("-".to_string(), |m| format!("{m:.2}")),
                    pct(s.warned_share),
                    pct(s.quiet_after_share),
                    s.phantoms_per_crossing
                ));
            }
        }
    }
    md
}
