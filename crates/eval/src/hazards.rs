//! The hazard suite: generated scenes of every hazard class (and bare floors), swept by
//! standing and walking hands, run through a tracker and the discoverer, and scored against the
//! scenes' hazards: the class of the first hazard told in a sweep, quiet bare floors, height,
//! distance and latency errors, duplicates and false hazards.
//!
//! Scene parameters are drawn per run from ranges that are wider for the held-out split than
//! for the tuning one; the sweep's pitch range is drawn the same way for every class (nothing in
//! the sweep tells which class made it).

use crate::error::EvalError;
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::Serialize;
use vcane_core::RangeSample;
use vcane_core::discover::{DiscoverConfig, Hazard, HazardClass, HazardFinder};
use vcane_sim::hazards::{SeenHazard, seen_hazards};
use vcane_sim::{Profile, Scene};

use crate::detectors::NOMINAL_OFFSET_M;
use crate::suite::{HandClass, RunSpec, SensorClass, Split, first_seed};

/// What a generated scene holds.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum SceneClass {
    /// A bare level floor: nothing to announce.
    Floor,
    /// One hazard of this class.
    Hazard(#[serde(serialize_with = "class_name")] HazardClass),
}

fn class_name<S: serde::Serializer>(c: &HazardClass, s: S) -> Result<S::Ok, S::Error> {
    s.serialize_str(c.name())
}

impl SceneClass {
    /// Every scene class.
    pub fn all() -> Vec<SceneClass> {
        let mut v = vec![SceneClass::Floor];
        v.extend(HazardClass::ALL.into_iter().filter(|&c| c != HazardClass::Unknown).map(SceneClass::Hazard));
        v
    }

    /// Name for tables.
    pub fn name(self) -> &'static str {
        match self {
            SceneClass::Floor => "floor",
            SceneClass::Hazard(c) => c.name(),
        }
    }
}

fn draw(rng: &mut ChaCha8Rng, (lo, hi): (f64, f64)) -> f64 {
    lo + (hi - lo) * rng.random::<f64>()
}

/// A generated scene of class `class`, its parameters drawn for `split`.
pub fn generate_scene(class: SceneClass, split: Split, seed: u64) -> Result<Scene, EvalError> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed ^ 0x5ce_e5ce);
    let r = |t: (f64, f64), h: (f64, f64)| if split == Split::Tune { t } else { h };
    let edge = draw(&mut rng, r((1.2, 2.2), (1.0, 2.6)));
    let start = draw(&mut rng, r((-70.0, -62.0), (-72.0, -58.0)));
    let end = draw(&mut rng, r((-14.0, -6.0), (-16.0, -4.0)));
    let mut segs: Vec<(&str, f64, f64)> = vec![("floor", edge, 0.0)];
    let far = 14.0;
    let stairs = |rng: &mut ChaCha8Rng, sign: f64, segs: &mut Vec<(&str, f64, f64)>| {
        let steps = rng.random_range(if split == Split::Tune { 2..=5 } else { 2..=6 });
        let rise = draw(rng, r((0.15, 0.18), (0.13, 0.20)));
        let run = draw(rng, r((0.26, 0.32), (0.24, 0.36)));
        let (mut x, mut y) = (edge, 0.0);
        for k in 0..steps {
            y += sign * rise;
            segs.push((if sign > 0.0 { "riser" } else { "dropoff" }, x, y));
            x = if k + 1 == steps { far } else { x + run };
            segs.push(("tread", x, y));
        }
    };
    match class {
        SceneClass::Floor | SceneClass::Hazard(HazardClass::Unknown) => segs[0].1 = far,
        SceneClass::Hazard(HazardClass::StepUp) => {
            let h = draw(&mut rng, r((0.10, 0.20), (0.08, 0.25)));
            segs.extend([("curb", edge, h), ("floor", far, h)]);
        }
        SceneClass::Hazard(HazardClass::StepDown) => {
            let h = draw(&mut rng, r((0.10, 0.25), (0.08, 0.40)));
            segs.extend([("dropoff", edge, -h), ("floor", far, -h)]);
        }
        SceneClass::Hazard(HazardClass::StairsUp) => stairs(&mut rng, 1.0, &mut segs),
        SceneClass::Hazard(HazardClass::StairsDown) => stairs(&mut rng, -1.0, &mut segs),
        SceneClass::Hazard(HazardClass::Wall) => segs.push(("wall", edge, 3.0)),
        SceneClass::Hazard(HazardClass::Obstacle) => {
            let h = draw(&mut rng, r((0.35, 0.5), (0.32, 0.6)));
            let depth = draw(&mut rng, r((0.3, 0.6), (0.25, 0.8)));
            segs.extend([
                ("obstacle", edge, h),
                ("obstacle", edge + depth, h),
                ("obstacle", edge + depth, 0.0),
                ("floor", far, 0.0),
            ]);
        }
        SceneClass::Hazard(c @ (HazardClass::RampUp | HazardClass::RampDown)) => {
            let slope = draw(&mut rng, r((4.0, 8.0), (3.0, 10.0))).to_radians();
            let len = draw(&mut rng, r((1.5, 2.5), (1.2, 3.0)));
            let h = if c == HazardClass::RampUp { 1.0 } else { -1.0 } * len * slope.tan();
            segs.extend([("ramp", edge + len, h), ("floor", far, h)]);
        }
    }
    let mut toml = format!(
        "name = \"{}\"\ndescription = \"generated\"\nstart = [-1.0, 0.0]\n[device]\npitch_start_deg = {start}\npitch_end_deg = {end}\n",
        class.name()
    );
    for (kind, x, y) in segs {
        toml.push_str(&format!("[[segment]]\nkind = \"{kind}\"\nto = [{x}, {y}]\n"));
    }
    Ok(Scene::from_toml(&toml, &format!("generated:{}", class.name()))?)
}

/// What the discoverer is given.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum Input {
    /// Pitch and the optical centre's acceleration (the pitch-accel tracker, the bob removed).
    PitchAccel,
    /// Pitch only (the known-angle tracker).
    Pitch,
    /// Range only.
    RangeOnly,
}

impl Input {
    /// All of them.
    pub const ALL: [Input; 3] = [Input::PitchAccel, Input::Pitch, Input::RangeOnly];

    /// Name for tables.
    pub fn name(self) -> &'static str {
        match self {
            Input::PitchAccel => "pitch+accel",
            Input::Pitch => "pitch",
            Input::RangeOnly => "range-only",
        }
    }
}

/// Run the hazard finder (its known-angle segmentation and the discoverer) over samples, with
/// the inputs this [`Input`] has (the others removed first). Returns every announcement in order.
pub fn discover(samples: &[RangeSample], input: Input, sensor: SensorClass) -> Vec<Hazard> {
    let cfg = DiscoverConfig { offset_forward_m: NOMINAL_OFFSET_M, ..DiscoverConfig::DEFAULT };
    let mut f = HazardFinder::new(cfg, sensor.observation_noise());
    let mut out = Vec::new();
    for s in samples {
        let s = RangeSample {
            pitch_rad: s.pitch_rad.filter(|_| input != Input::RangeOnly),
            accel_m_s2: s.accel_m_s2.filter(|_| input == Input::PitchAccel),
            ..*s
        };
        out.extend(f.push(&s).iter().copied());
    }
    out.extend(f.finish().iter().copied());
    out
}

/// One hazard run.
#[derive(Clone, Debug, Serialize)]
pub struct HazardRun {
    /// The scene's class.
    pub class: SceneClass,
    /// The sweep (its `scene` names the class).
    pub run: RunSpec,
}

/// What one announcement was matched to.
#[derive(Clone, Debug, Serialize)]
pub struct Told {
    /// The hazard's id (a refinement tells the same id again).
    pub id: u32,
    /// Class told.
    #[serde(serialize_with = "class_name")]
    pub class: HazardClass,
    /// Distance told, metres.
    pub distance_m: f64,
    /// Height told, metres.
    pub height_m: Option<f64>,
    /// Decision time, seconds.
    pub decided_t_s: f64,
    /// Decision sample.
    pub decided_index: u64,
    /// Sweeps the hazard had been seen on (1 when first told).
    pub sightings: u32,
    /// Index of the true hazard it matched (in `seen`), if any.
    pub matched: Option<usize>,
    /// True distance from the wrist to that hazard's edge at the decision, metres.
    pub true_distance_m: Option<f64>,
}

/// The score of one hazard run.
#[derive(Clone, Debug, Serialize)]
pub struct HazardScore {
    /// The run.
    pub run: HazardRun,
    /// Inputs the discoverer had.
    pub input: Input,
    /// The hazards the sweep reached.
    pub seen: Vec<SeenHazard>,
    /// Every announcement.
    pub told: Vec<Told>,
}

/// Two edges within this distance are the same hazard, metres.
pub const MATCH_M: f64 = 0.5;

impl HazardScore {
    /// The first hazard the sweep reached.
    pub fn first_truth(&self) -> Option<&SeenHazard> {
        self.seen.first()
    }

    /// The class of the first announcement (`None`: nothing told).
    pub fn first_told(&self) -> Option<HazardClass> {
        self.told.first().map(|t| t.class)
    }

    /// Whether the first announcement is right as first told: the first hazard reached, of its
    /// class (a bare floor is right when quiet).
    pub fn first_right(&self) -> bool {
        match (self.first_truth(), self.told.first()) {
            (None, None) => true,
            (Some(h), Some(t)) => t.class == h.hazard.class && t.matched == Some(0),
            _ => false,
        }
    }

    /// The class the first hazard told ended the sweep with (refinements of the same id
    /// included: a step that is the first of a stair, a wall whose top came into view).
    pub fn first_final(&self) -> Option<HazardClass> {
        let first = self.told.first()?;
        self.told.iter().rev().find(|t| t.id == first.id).map(|t| t.class)
    }

    /// Whether the first hazard told is the first reached and ends the sweep with its class.
    pub fn final_right(&self) -> bool {
        match (self.first_truth(), self.told.first()) {
            (None, None) => true,
            (Some(h), Some(t)) => self.first_final() == Some(h.hazard.class) && t.matched == Some(0),
            _ => false,
        }
    }

    /// Latency of the first hazard: its first announcement's decision after the beam reached
    /// it, seconds.
    pub fn latency_s(&self) -> Option<f64> {
        let h = self.first_truth()?;
        let t = self.told.iter().find(|t| t.matched == Some(0))?;
        Some(t.decided_t_s - h.reach_t_s)
    }
}

/// Match each announcement to the nearest true hazard whose edge lies within [`MATCH_M`] of the
/// edge told (placed in the world from the true wrist at the decision).
pub fn match_told(
    hazards: &[Hazard],
    seen: &[SeenHazard],
    profile: &Profile,
    offset_forward_m: f64,
) -> Vec<Told> {
    let wrist_x = |t_s: f64| {
        let i = profile.samples.partition_point(|s| s.t_s < t_s).min(profile.samples.len() - 1);
        let s = &profile.samples[i];
        s.origin[0] - offset_forward_m * s.true_pitch_rad.cos()
    };
    hazards
        .iter()
        .map(|h| {
            let edge_world = h.distance_m + wrist_x(h.decided_t_s);
            let matched = seen
                .iter()
                .enumerate()
                .filter(|(_, s)| (s.hazard.edge_x_m - edge_world).abs() <= MATCH_M)
                .min_by(|a, b| {
                    (a.1.hazard.edge_x_m - edge_world)
                        .abs()
                        .total_cmp(&(b.1.hazard.edge_x_m - edge_world).abs())
                })
                .map(|(i, _)| i);
            Told {
                id: h.id,
                class: h.class,
                distance_m: h.distance_m,
                height_m: h.height_m,
                decided_t_s: h.decided_t_s,
                decided_index: h.decided_index,
                sightings: h.sightings,
                matched,
                true_distance_m: matched.map(|i| seen[i].hazard.edge_x_m - wrist_x(h.decided_t_s)),
            }
        })
        .collect()
}

/// Simulate a run, discover, and match the announcements to the truth.
pub fn score_run(hr: &HazardRun, inputs: &[Input]) -> Result<Vec<HazardScore>, EvalError> {
    let scene = generate_scene(hr.class, hr.run.split, hr.run.seed)?;
    let (profile, drawn, scene) = hr.run.simulate_in(scene)?;
    let seen = seen_hazards(&scene, &profile);
    let samples = profile.measured();
    let mut out = Vec::new();
    for &input in inputs {
        let told =
            match_told(&discover(&samples, input, hr.run.sensor), &seen, &profile, drawn.offset_forward_m);
        out.push(HazardScore { run: hr.clone(), input, seen: seen.clone(), told });
    }
    Ok(out)
}

/// The hazard suite for one hand: every scene class x trajectories (up, up-down) x angular
/// speeds x sensors x seeds.
pub fn hazard_suite(
    hand: HandClass,
    split: Split,
    omegas_deg_s: &[f64],
    sensors: &[SensorClass],
    seeds: u64,
) -> Vec<HazardRun> {
    let seed = first_seed(hand, split, 10_000);
    scene_runs(hand, split, seed, &["up", "up-down"], omegas_deg_s, sensors, seeds)
}

/// Every generated scene class x these trajectories x angular speeds x sensors x `seeds`, the
/// seeds counting on from `first_seed`.
pub fn scene_runs(
    hand: HandClass,
    split: Split,
    first_seed: u64,
    trajectories: &[&'static str],
    omegas_deg_s: &[f64],
    sensors: &[SensorClass],
    seeds: u64,
) -> Vec<HazardRun> {
    let mut seed = first_seed;
    let mut out = Vec::new();
    for class in SceneClass::all() {
        for &trajectory in trajectories {
            for &omega in omegas_deg_s {
                for &sensor in sensors {
                    for _ in 0..seeds {
                        seed += 1;
                        let run = RunSpec {
                            scene: class.name(),
                            trajectory,
                            omega_deg_s: omega,
                            sensor,
                            hand,
                            split,
                            seed,
                            bob_peak_m: None,
                            wobble_rms_rad: None,
                            cross_for_s: None,
                        };
                        out.push(HazardRun { class, run });
                    }
                }
            }
        }
    }
    out
}

/// Score every run for every input (on all cores).
pub fn evaluate_hazards(runs: &[HazardRun], inputs: &[Input]) -> Result<Vec<HazardScore>, EvalError> {
    crate::suite::parallel_map(runs, |r| score_run(r, inputs))
}

/// Aggregate hazard figures.
#[derive(Clone, Debug, Default, Serialize)]
pub struct HazardSummary {
    /// Sweeps.
    pub sweeps: usize,
    /// Sweeps with a hazard in view.
    pub hazard_sweeps: usize,
    /// Of those, the first hazard told was the first reached, with the right class.
    pub first_right: usize,
    /// Share of hazard sweeps with the first announcement right as first told.
    pub first_right_share: f64,
    /// Of the hazard sweeps, the first hazard told ended the sweep with the right class.
    pub final_right: usize,
    /// Its share.
    pub final_right_share: f64,
    /// Bare-floor sweeps (a sweep of a hazard's scene that never brings it within range counts
    /// in neither).
    pub floor_sweeps: usize,
    /// Of those, quiet.
    pub floor_quiet: usize,
    /// Share of quiet bare-floor sweeps.
    pub floor_quiet_share: f64,
    /// Median |height error| of matched steps and stairs, metres.
    pub median_height_error_m: Option<f64>,
    /// Median |distance error| of matched hazards, metres.
    pub median_distance_error_m: Option<f64>,
    /// Median latency of the first hazard, seconds.
    pub median_latency_s: Option<f64>,
    /// Share of first hazards told within 300 ms of the beam reaching them.
    pub within_300ms_share: f64,
    /// Announcements matching a hazard already told, per sweep.
    pub duplicates_per_sweep: f64,
    /// Announcements matching no hazard, per sweep.
    pub false_per_sweep: f64,
}

pub(crate) fn median(mut v: Vec<f64>) -> Option<f64> {
    crate::suite::median(&mut v)
}

/// `a` of `b` (all of none: a share of nothing is whole).
pub(crate) fn share(a: usize, b: usize) -> f64 {
    if b > 0 { a as f64 / b as f64 } else { 1.0 }
}

/// Summarise scores (filter first).
pub fn summarise_hazards<'a>(scores: impl IntoIterator<Item = &'a HazardScore>) -> HazardSummary {
    let mut s = HazardSummary::default();
    let (mut he, mut de, mut lat) = (Vec::new(), Vec::new(), Vec::new());
    let (mut dups, mut falses, mut within) = (0usize, 0usize, 0usize);
    for r in scores {
        s.sweeps += 1;
        if r.first_truth().is_some() {
            s.hazard_sweeps += 1;
            if r.first_right() {
                s.first_right += 1;
            }
            if r.final_right() {
                s.final_right += 1;
            }
            if let Some(l) = r.latency_s() {
                lat.push(l);
                if l <= 0.3 {
                    within += 1;
                }
            }
        } else if r.run.class == SceneClass::Floor {
            s.floor_sweeps += 1;
            if r.told.is_empty() {
                s.floor_quiet += 1;
            }
        }
        let mut told_before: Vec<Option<u32>> = vec![None; r.seen.len()];
        let mut ids = Vec::new();
        for t in &r.told {
            if ids.contains(&t.id) {
                continue; // a refinement of a hazard already counted
            }
            ids.push(t.id);
            let Some(i) = t.matched else {
                falses += 1;
                continue;
            };
            if told_before[i].is_some() {
                dups += 1;
                continue;
            }
            told_before[i] = Some(t.id);
            let h = &r.seen[i].hazard;
            if let Some(d) = t.true_distance_m {
                de.push((t.distance_m - d).abs());
            }
            let stepped = matches!(
                h.class,
                HazardClass::StepUp | HazardClass::StepDown | HazardClass::StairsUp | HazardClass::StairsDown
            );
            if let (true, Some(a), Some(b)) = (t.class == h.class && stepped, t.height_m, h.height_m) {
                he.push((a - b).abs());
            }
        }
    }
    s.first_right_share = share(s.first_right, s.hazard_sweeps);
    s.final_right_share = share(s.final_right, s.hazard_sweeps);
    s.floor_quiet_share = share(s.floor_quiet, s.floor_sweeps);
    s.median_height_error_m = median(he);
    s.median_distance_error_m = median(de);
    s.within_300ms_share = if lat.is_empty() { 0.0 } else { within as f64 / lat.len() as f64 };
    s.median_latency_s = median(lat);
    s.duplicates_per_sweep = dups as f64 / s.sweeps.max(1) as f64;
    s.false_per_sweep = falses as f64 / s.sweeps.max(1) as f64;
    s
}

/// The confusion matrix: for each sweep's first reached hazard (or a bare floor), the class the
/// first hazard told ended the sweep with (or nothing). Rows: truth; columns: told.
pub fn confusion<'a>(scores: impl IntoIterator<Item = &'a HazardScore>) -> Vec<(String, String, usize)> {
    let mut m: std::collections::BTreeMap<(String, String), usize> = Default::default();
    for r in scores {
        let truth = r.first_truth().map_or("floor", |h| h.hazard.class.name()).to_string();
        let told = r.first_final().map_or("nothing", |c| c.name()).to_string();
        *m.entry((truth, told)).or_default() += 1;
    }
    m.into_iter().map(|((a, b), n)| (a, b, n)).collect()
}

/// The hands of the hazard suite, in table order.
pub const HANDS: [HandClass; 3] = [HandClass::Real, HandClass::WalkTrace, HandClass::WalkGait];

/// The standard hazard suite of `vcane eval`: for each hand, every scene class x (up, up-down)
/// x 20 and 45 deg/s x cameras at 15 and 30 Hz and the 100 Hz lidar x `seeds`.
pub fn standard_runs(hands: &[HandClass], split: Split, seeds: u64) -> Vec<HazardRun> {
    let sensors = [SensorClass::Camera15, SensorClass::Camera30, SensorClass::Lidar100];
    hands.iter().flat_map(|&h| hazard_suite(h, split, &[20.0, 45.0], &sensors, seeds)).collect()
}

/// A share as a table cell ("12.3%").
pub(crate) fn pct(v: f64) -> String {
    format!("{:.1}%", 100.0 * v)
}

/// A length in metres as a table cell in centimetres ("-" for none).
pub(crate) fn cm(v: Option<f64>) -> String {
    v.map_or("-".into(), |v| format!("{:.1}", 100.0 * v))
}

/// The latency of the first hazard told, by the sweep's angular speed (300 ms is 6 deg of a
/// 20 deg/s sweep, 13.5 deg of a 45 deg/s one: a step up's tread or 36 cm of a wall's face
/// takes a slow sweep longer to show).
fn latency_by_speed(scores: &[HazardScore], hands: &[HandClass], inputs: &[Input]) -> String {
    let mut omegas: Vec<f64> = scores.iter().map(|r| r.run.run.omega_deg_s).collect();
    omegas.sort_by(f64::total_cmp);
    omegas.dedup();
    let mut md = String::from(
        "\nThe first hazard's latency by the sweep's angular speed\n\n| hand | input | deg/s | hazards told | median latency (ms) | <= 300 ms |\n|---|---|---|---|---|---|\n",
    );
    for &h in hands {
        for &i in inputs {
            for &w in &omegas {
                let mine: Vec<&HazardScore> = scores
                    .iter()
                    .filter(|r| r.run.run.hand == h && r.input == i && r.run.run.omega_deg_s == w)
                    .collect();
                let s = summarise_hazards(mine.iter().copied());
                let Some(l) = s.median_latency_s else { continue };
                let told = mine.iter().filter(|r| r.latency_s().is_some()).count();
                md += &format!(
                    "| {} | {} | {w:.0} | {told} | {:.0} | {} |\n",
                    h.name(),
                    i.name(),
                    1000.0 * l,
                    pct(s.within_300ms_share)
                );
            }
        }
    }
    md
}

/// The markdown tables: one row per hand and input, the first hazard's latency by angular
/// speed, then the confusion of the first hazard told per input (all hands pooled).
pub fn report(scores: &[HazardScore], hands: &[HandClass], inputs: &[Input]) -> String {
    let mut md = String::from(
        "| hand | input | sweeps | first hazard right (final) | first told right | bare floor quiet | height err (cm) | distance err (cm) | latency (ms) | <= 300 ms | duplicates/sweep | false/sweep |\n|---|---|---|---|---|---|---|---|---|---|---|---|\n",
    );
    for &h in hands {
        for &i in inputs {
            let s = summarise_hazards(scores.iter().filter(|r| r.run.run.hand == h && r.input == i));
            if s.sweeps == 0 {
                continue;
            }
            md += &format!(
                "| {} | {} | {} | {} | {} | {} | {} | {} | {} | {} | {:.2} | {:.2} |\n",
                h.name(),
                i.name(),
                s.sweeps,
                pct(s.final_right_share),
                pct(s.first_right_share),
                pct(s.floor_quiet_share),
                cm(s.median_height_error_m),
                cm(s.median_distance_error_m),
                s.median_latency_s.map_or("-".into(), |l| format!("{:.0}", 1000.0 * l)),
                if s.median_latency_s.is_some() { pct(s.within_300ms_share) } else { "-".into() },
                s.duplicates_per_sweep,
                s.false_per_sweep,
            );
        }
    }
    md += &latency_by_speed(scores, hands, inputs);
    let mut cols: Vec<&str> = vec!["nothing"];
    cols.extend(HazardClass::ALL.iter().map(|c| c.name()));
    for &i in inputs {
        let mine: Vec<&HazardScore> = scores.iter().filter(|r| r.input == i).collect();
        if mine.is_empty() {
            continue;
        }
        let m = confusion(mine.iter().copied());
        md += &format!(
            "\nConfusion, {} (rows: the first hazard reached; columns: the class the first hazard told ended the sweep with)\n\n| truth |",
            i.name()
        );
        for c in &cols {
            md += &format!(" {c} |");
        }
        md += "\n|---|";
        md += &"---|".repeat(cols.len());
        md += "\n";
        let mut rows: Vec<&str> = vec!["floor"];
        // Every class, "unknown" too: a face whose top the sweep never saw, seen no higher
        // than a step (`seen_hazards`).
        rows.extend(HazardClass::ALL.iter().map(|c| c.name()));
        for r in rows {
            md += &format!("| {r} |");
            for c in &cols {
                let n = m.iter().find(|(a, b, _)| a == r && b == c).map_or(0, |x| x.2);
                md += &format!(" {} |", if n > 0 { n.to_string() } else { String::new() });
            }
            md += "\n";
        }
    }
    md
}
