//! Environment discovery: from the tracker's surfaces and edges to hazards a person can act on
//! (the "environment discovery" of the paper's title).
//!
//! Every return becomes a point in the sweep's vertical plane, relative to the wrist:
//! `x = (r + a) cos(theta)`, `z = (r + a) sin(theta) + dz` with `r` the range, `a` the sensor's
//! offset ahead of the wrist, `theta` the pitch and `dz` the wrist's vertical displacement: the
//! accelerometer's ([`Bob`], a leaky double integrator) or, without one, the bob the floor shows
//! ([`FloorBob`]). The tracker's edges cut the points into surfaces ([`HazardFinder`]'s tracker
//! sees each return from a wrist lowered by `dz`, so that a bob does not cut a floor); each
//! surface keeps the moments of a total-least-squares line fit (fixed size, so nothing is
//! allocated per sample), its extent and its height.
//!
//! A sweep runs outward (the beam rising, reaching farther) or inward. Along it the discoverer
//! keeps the last *level* surface as its reference and compares each new surface with it:
//!
//! - a new level surface higher or lower by at least [`DiscoverConfig::min_step_m`] is a
//!   `step_up` or `step_down` (its edge is where the reference ends, or, hidden behind a step
//!   down, halfway to where the first beam past it crossed the reference's height); two or more
//!   such steps of the same sign with regular rise and short run are `stairs_up` or
//!   `stairs_down`, and so is a drop whose returns on the way down fell at whole rises (treads
//!   glimpsed past the edges above them); a level surface that leaves the reference's height
//!   gradually, with no riser between, is a slope, not a step;
//!   a level surface within that height of the reference continues it (an edge that the tracker
//!   found inside one floor is dropped here);
//! - a steep surface rising more than [`DiscoverConfig::max_step_m`] above the reference is an
//!   `obstacle` when its top is seen (a level top, or a jump back down) and a `wall` when it rises
//!   past [`DiscoverConfig::wall_rise_m`] or the sweep leaves it (ends on it, or the beam turns
//!   back down it to the floor in front); a face of a step's height left so, its top unseen, is
//!   `unknown` (a step or a wall), told again as what it is when a later look shows its top;
//! - a long surface sloped between [`DiscoverConfig::level_slope_rad`] and
//!   [`DiscoverConfig::max_ramp_slope_rad`] is a `ramp_up` or `ramp_down`.
//!
//! A hazard found again on a later sweep (the same way up, edge within
//! [`DiscoverConfig::same_hazard_m`] after the walk, and the walk's speed error since) is the
//! same hazard: its id is kept, its confidence grows, and it is told again once a sweep with
//! its distance now and the sweeps it was seen on (so the cue's urgency follows it as the user
//! nears). One not seen again for `KNOWN_MEMORY_S` or on `KNOWN_MEMORY_SWEEPS` sweeps, or
//! walked past, is forgotten; a step walked onto is climbed (`Climb`): for a few seconds the
//! ground ahead seen to fall (rise) by about its height is the body's climb, not a new step.
//! Each sweep's level reference also measures the pitch's drift (a
//! floor seen with the pitch too high rises by it), and the sweeps after it are levelled by part
//! of it (`TILT_GAIN`). Without pitch, nothing is announced: the points cannot be placed (see
//! the README for what range-only can do).

use crate::bob::{Bob, FloorBob};
pub use crate::gait::{GaitDetector, WALK_SPEED_M_S};
use crate::sample::RangeSample;
use crate::track::{Status, Step};

/// What is ahead.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum HazardClass {
    /// One step or a curb up.
    StepUp,
    /// One step, a curb or a drop-off down (the depth says which).
    StepDown,
    /// Two or more regular steps up.
    StairsUp,
    /// Two or more regular steps down.
    StairsDown,
    /// A vertical surface rising past the sweep.
    Wall,
    /// A vertical surface with its top in view (below head height).
    Obstacle,
    /// A slope up.
    RampUp,
    /// A slope down.
    RampDown,
    /// Something ahead the sweep saw too little of to say what: a rise whose top stayed out of
    /// view while it was no taller than a step. Told instead of a guess.
    Unknown,
}

impl HazardClass {
    /// All classes, in a stable order.
    pub const ALL: [HazardClass; 9] = [
        HazardClass::StepUp,
        HazardClass::StepDown,
        HazardClass::StairsUp,
        HazardClass::StairsDown,
        HazardClass::Wall,
        HazardClass::Obstacle,
        HazardClass::RampUp,
        HazardClass::RampDown,
        HazardClass::Unknown,
    ];

    /// Snake-case name, as in the JSON formats and the cue configuration.
    pub fn name(self) -> &'static str {
        match self {
            HazardClass::StepUp => "step_up",
            HazardClass::StepDown => "step_down",
            HazardClass::StairsUp => "stairs_up",
            HazardClass::StairsDown => "stairs_down",
            HazardClass::Wall => "wall",
            HazardClass::Obstacle => "obstacle",
            HazardClass::RampUp => "ramp_up",
            HazardClass::RampDown => "ramp_down",
            HazardClass::Unknown => "unknown",
        }
    }

    /// The class of a snake-case name.
    pub fn from_name(name: &str) -> Option<HazardClass> {
        HazardClass::ALL.into_iter().find(|c| c.name() == name)
    }

    /// How dangerous the class is, 0..=1 (a drop before a step up; urgency grows with it).
    pub fn danger(self) -> f64 {
        match self {
            HazardClass::StepDown | HazardClass::StairsDown => 1.0,
            HazardClass::Wall | HazardClass::Obstacle => 0.8,
            HazardClass::Unknown => 0.5,
            HazardClass::StepUp | HazardClass::StairsUp => 0.6,
            HazardClass::RampDown => 0.4,
            HazardClass::RampUp => 0.3,
        }
    }

    /// Whether the class goes up (or stands up) from the user's level.
    fn upward(self) -> bool {
        !matches!(self, HazardClass::StepDown | HazardClass::StairsDown | HazardClass::RampDown)
    }
}

/// A hazard announced to the user.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Hazard {
    /// Identity across sweeps (the same hazard seen again keeps it).
    pub id: u32,
    /// What it is.
    pub class: HazardClass,
    /// Index of the first sample on the hazard's edge.
    pub index: u64,
    /// Index of the sample at which it was decided.
    pub decided_index: u64,
    /// Time of the edge sample, seconds.
    pub t_s: f64,
    /// Time of the decision, seconds.
    pub decided_t_s: f64,
    /// Horizontal distance from the wrist to the edge at the decision, metres.
    pub distance_m: f64,
    /// Signed height (steps, stairs: one rise; walls and obstacles: what was seen), metres.
    pub height_m: Option<f64>,
    /// Slope of a ramp, radians (signed, up positive).
    pub slope_rad: Option<f64>,
    /// Steps of a stair (at least 2), else `None`.
    pub steps: Option<u32>,
    /// Mean run of a stair's treads, metres.
    pub run_m: Option<f64>,
    /// Confidence 0..1: how clearly the evidence clears the class's thresholds, growing when
    /// the hazard is seen again.
    pub confidence: f64,
    /// Sweeps this hazard has been seen on (1 on its first; a hazard seen again on a later
    /// sweep is told again with the same id, this count, its distance now and its confidence).
    pub sightings: u32,
}

/// Settings of the discoverer (plain data; [`DiscoverConfig::DEFAULT`] is the tuned one).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct DiscoverConfig {
    /// The sensor's offset ahead of the wrist, metres.
    pub offset_forward_m: f64,
    /// Smallest height change that is a step, metres.
    pub min_step_m: f64,
    /// Largest rise that is a step; a taller face is an obstacle or a wall, metres.
    pub max_step_m: f64,
    /// A face rising this far above the reference without a top in view is a wall, metres.
    pub wall_rise_m: f64,
    /// A surface sloped less than this is level, radians.
    pub level_slope_rad: f64,
    /// A surface sloped more than this is steep (a riser, a face), radians.
    pub max_ramp_slope_rad: f64,
    /// Shortest horizontal extent of a level surface that can be a reference, metres.
    pub min_level_extent_m: f64,
    /// Fewest points of such a surface.
    pub min_level_points: u32,
    /// Shortest horizontal extent of a ramp, metres.
    pub min_ramp_extent_m: f64,
    /// Smallest rise over a ramp's fitted extent, metres.
    pub min_ramp_rise_m: f64,
    /// Longest tread between two steps of a stair, metres.
    pub max_stair_run_m: f64,
    /// Largest relative difference of two rises of one stair.
    pub stair_rise_tolerance: f64,
    /// Two sightings within this distance (after the walk) are one hazard, metres.
    pub same_hazard_m: f64,
    /// Hazards farther than this are not told (yet): the cane's working range, where the floor
    /// is seen at a grazing angle and a few centimetres of bob look like a step, metres.
    pub max_distance_m: f64,
    /// A pitch change against the sweep's direction larger than this reverses it, radians (well
    /// above a walking hand's pitch wobble).
    pub reversal_rad: f64,
    /// Time constant of the vertical displacement's high-pass ([`Bob`]), seconds.
    pub bob_time_constant_s: f64,
    /// Use the accelerometer's vertical displacement when samples carry it.
    pub use_accel: bool,
    /// Place the points in the frame of a walk at [`WALK_SPEED_M_S`] while the user walks
    /// ([`GaitDetector`]).
    pub assume_walk_speed: bool,
}

impl DiscoverConfig {
    /// The tuned settings (one per sensor and model: these are shared by all).
    pub const DEFAULT: DiscoverConfig = DiscoverConfig {
        offset_forward_m: 0.13,
        min_step_m: 0.06,
        max_step_m: 0.30,
        wall_rise_m: 0.36,
        level_slope_rad: 2.5 * core::f64::consts::PI / 180.0,
        max_ramp_slope_rad: 20.0 * core::f64::consts::PI / 180.0,
        min_level_extent_m: 0.08,
        min_level_points: 3,
        min_ramp_extent_m: 0.5,
        // 5 cm rather than 4 (`SEEDS=6 hazdiag tune`: bare floors walking with pitch only quiet
        // in 88.9 / 91.7 to 90.3 / 94.4 %, first hazards right there 50.7 / 65.8 to 52.1 / 67.7
        // %, the rest within 0.6 points; a ramp of 3 deg must then show over a metre).
        min_ramp_rise_m: 0.05,
        max_stair_run_m: 0.6,
        stair_rise_tolerance: 0.35,
        same_hazard_m: 0.4,
        max_distance_m: 4.0,
        reversal_rad: 12.0 * core::f64::consts::PI / 180.0,
        bob_time_constant_s: 0.6,
        use_accel: true,
        assume_walk_speed: true,
    };

    /// Check the settings; the error names the field.
    pub fn validate(&self) -> Result<(), &'static str> {
        let pos = |v: f64| v.is_finite() && v > 0.0;
        let checks: [(bool, &'static str); 16] = [
            (self.offset_forward_m.is_finite() && self.offset_forward_m.abs() <= 1.0, "offset_forward_m"),
            (pos(self.min_step_m), "min_step_m"),
            (pos(self.max_step_m) && self.max_step_m > self.min_step_m, "max_step_m"),
            (pos(self.wall_rise_m) && self.wall_rise_m > self.max_step_m, "wall_rise_m"),
            (pos(self.level_slope_rad), "level_slope_rad"),
            (
                pos(self.max_ramp_slope_rad) && self.max_ramp_slope_rad > self.level_slope_rad,
                "max_ramp_slope_rad",
            ),
            (pos(self.min_level_extent_m), "min_level_extent_m"),
            (self.min_level_points >= 2, "min_level_points"),
            (pos(self.min_ramp_extent_m), "min_ramp_extent_m"),
            (pos(self.min_ramp_rise_m), "min_ramp_rise_m"),
            (pos(self.max_stair_run_m), "max_stair_run_m"),
            (pos(self.stair_rise_tolerance), "stair_rise_tolerance"),
            (pos(self.same_hazard_m), "same_hazard_m"),
            (pos(self.max_distance_m), "max_distance_m"),
            (pos(self.reversal_rad), "reversal_rad"),
            (pos(self.bob_time_constant_s), "bob_time_constant_s"),
        ];
        match checks.iter().find(|(ok, _)| !ok) {
            Some((_, name)) => Err(name),
            None => Ok(()),
        }
    }
}

impl Default for DiscoverConfig {
    fn default() -> Self {
        Self::DEFAULT
    }
}

/// How flat the sweep's first surface must be to be its floor, metres (a walking hand's bob
/// of a few centimetres, well below a step).
const FLOOR_BAND_M: f64 = 0.03;

/// A point of the sweep relative to the wrist.
#[derive(Clone, Copy, Debug, PartialEq)]
struct Point {
    index: u64,
    t_s: f64,
    x_m: f64,
    z_m: f64,
    /// The beam's pitch, radians.
    pitch_rad: f64,
}

impl Point {
    /// Where the beam that met this point crossed the height `z_m` (an edge it passed over),
    /// or `None` when it did not come down through that height.
    fn crossing_x_m(&self, z_m: f64) -> Option<f64> {
        let t = libm::tan(self.pitch_rad);
        (t < -1e-3 && self.z_m < z_m).then(|| self.x_m - (self.z_m - z_m) / t)
    }
}

/// One surface: the points of one tracked segment (fixed-size moments of a line fit).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Surface {
    n: u32,
    first: Point,
    /// The point after the first (the first again while it is alone).
    second: Point,
    last: Point,
    // Moments about the first point.
    sx: f64,
    sz: f64,
    sxx: f64,
    sxz: f64,
    szz: f64,
    x_min: f64,
    x_max: f64,
    z_min: f64,
    z_max: f64,
}

impl Surface {
    fn new(p: Point) -> Self {
        Surface {
            n: 1,
            first: p,
            second: p,
            last: p,
            sx: 0.0,
            sz: 0.0,
            sxx: 0.0,
            sxz: 0.0,
            szz: 0.0,
            x_min: p.x_m,
            x_max: p.x_m,
            z_min: p.z_m,
            z_max: p.z_m,
        }
    }

    fn add(&mut self, p: Point) {
        let (dx, dz) = (p.x_m - self.first.x_m, p.z_m - self.first.z_m);
        if self.n == 1 {
            self.second = p;
        }
        self.n += 1;
        self.sx += dx;
        self.sz += dz;
        self.sxx += dx * dx;
        self.sxz += dx * dz;
        self.szz += dz * dz;
        self.x_min = self.x_min.min(p.x_m);
        self.x_max = self.x_max.max(p.x_m);
        self.z_min = self.z_min.min(p.z_m);
        self.z_max = self.z_max.max(p.z_m);
        self.last = p;
    }

    /// Where the beam left it: its newest point's distance, metres (its farthest or nearest
    /// point may be one seen long before, in a walk's frame off by the walking speed's error
    /// since).
    fn end_x_m(&self) -> f64 {
        self.last.x_m
    }

    /// Merge a later surface's points into this one (an edge that was not one).
    fn absorb(&mut self, o: &Surface) {
        // Shift the other's moments to this surface's origin.
        let (ox, oz) = (o.first.x_m - self.first.x_m, o.first.z_m - self.first.z_m);
        let n = o.n as f64;
        self.sxx += o.sxx + 2.0 * ox * o.sx + n * ox * ox;
        self.sxz += o.sxz + ox * o.sz + oz * o.sx + n * ox * oz;
        self.szz += o.szz + 2.0 * oz * o.sz + n * oz * oz;
        self.sx += o.sx + n * ox;
        self.sz += o.sz + n * oz;
        if self.n == 1 {
            self.second = o.first;
        }
        self.n += o.n;
        self.x_min = self.x_min.min(o.x_min);
        self.x_max = self.x_max.max(o.x_max);
        self.z_min = self.z_min.min(o.z_min);
        self.z_max = self.z_max.max(o.z_max);
        self.last = o.last;
    }

    /// Number of points.
    pub fn points(&self) -> u32 {
        self.n
    }

    /// Mean height relative to the wrist, metres.
    pub fn mean_z_m(&self) -> f64 {
        self.first.z_m + self.sz / self.n as f64
    }

    /// Mean horizontal position relative to the wrist, metres.
    pub fn mean_x_m(&self) -> f64 {
        self.first.x_m + self.sx / self.n as f64
    }

    /// Horizontal extent, metres.
    pub fn extent_x_m(&self) -> f64 {
        self.x_max - self.x_min
    }

    /// Vertical extent, metres.
    pub fn extent_z_m(&self) -> f64 {
        self.z_max - self.z_min
    }

    /// RMS distance of the points from the total-least-squares line, metres (a stair's
    /// sawtooth leaves centimetres, a plane the sensor's noise).
    pub fn residual_m(&self) -> f64 {
        let n = self.n as f64;
        let (mx, mz) = (self.sx / n, self.sz / n);
        let cxx = self.sxx / n - mx * mx;
        let cxz = self.sxz / n - mx * mz;
        let czz = self.szz / n - mz * mz;
        let half = 0.5 * (cxx + czz);
        let d = libm::sqrt((0.25 * (cxx - czz) * (cxx - czz) + cxz * cxz).max(0.0));
        libm::sqrt((half - d).max(0.0))
    }

    /// Direction of the total-least-squares line, radians in (-pi/2, pi/2] (0 is level).
    pub fn slope_rad(&self) -> f64 {
        let n = self.n as f64;
        let (mx, mz) = (self.sx / n, self.sz / n);
        let cxx = self.sxx / n - mx * mx;
        let cxz = self.sxz / n - mx * mz;
        let czz = self.szz / n - mz * mz;
        let a = 0.5 * libm::atan2(2.0 * cxz, cxx - czz);
        if a <= -core::f64::consts::FRAC_PI_2 { a + core::f64::consts::PI } else { a }
    }
}

/// Which way the beam moves along the ground.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Direction {
    Outward,
    Inward,
}

/// A step remembered for stairs: where its edge was and its rise.
#[derive(Clone, Copy, Debug, PartialEq)]
struct StepMark {
    edge_x_m: f64,
    /// When it was told, seconds, and whether on the way out.
    t_s: f64,
    outward: bool,
    rise_m: f64,
    hazard: usize,
    steps: u32,
    run_sum_m: f64,
}

/// The first returns more than a step below the reference on the way out.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
struct Descent {
    /// The reference's first index.
    base: u64,
    /// Each return's depth below the reference and how far out it was, metres.
    depths_m: [(f64, f64); 8],
    n: usize,
}

impl Descent {
    fn record(&mut self, base: &Surface, p: &Point, min_step_m: f64) {
        if self.base != base.first.index {
            *self = Descent { base: base.first.index, ..Descent::default() };
        }
        let depth = base.mean_z_m() - p.z_m;
        if depth >= min_step_m && self.n < self.depths_m.len() {
            self.depths_m[self.n] = (depth, p.x_m);
            self.n += 1;
        }
    }

    /// The number of steps of a drop of `drop_m` below `base` when returns were met between
    /// at whole rises: of the counts whose rise a stair can have, the one that puts the
    /// returns nearest whole rises (each within the tolerance; the fewer steps on a tie).
    /// `None` when there were too few returns or no count fits.
    fn steps(&self, base: &Surface, drop_m: f64, cfg: &DiscoverConfig) -> Option<u32> {
        if self.base != base.first.index {
            return None;
        }
        // Returns past the reference's far end only: one amid the floor is a stray, not a tread.
        let between = &self.depths_m[..self.n];
        let between = || {
            between
                .iter()
                .filter(|&&(d, x)| x > base.end_x_m() && d < drop_m - 0.5 * cfg.min_step_m)
                .map(|&(d, _)| d)
        };
        let n = between().count();
        if n < DESCENT_POINTS {
            return None;
        }
        // One return alone fits some whole number of rises easily: it must fit closely.
        let tolerance = if n == 1 { LONE_DESCENT_TOLERANCE } else { DESCENT_TOLERANCE };
        let misfit = |k: u32| {
            let rise = drop_m / k as f64;
            let off = |d: f64| libm::fabs(d / rise - libm::round(d / rise));
            let worst = between().map(off).fold(0.0, f64::max);
            (STAIR_RISE_M.contains(&rise) && worst <= tolerance).then_some(worst)
        };
        // (`min_by` keeps the first of equal misfits: the fewer steps.)
        (2..=MAX_DESCENT_STEPS)
            .filter_map(|k| misfit(k).map(|m| (k, m)))
            .min_by(|a, b| a.1.total_cmp(&b.1))
            .map(|(k, _)| k)
    }
}

/// A face rising from the reference (a riser, a wall, an obstacle, a run of stairs whose
/// treads fall between samples).
#[derive(Clone, Copy, Debug, PartialEq)]
struct Face {
    /// Highest point so far.
    top: Point,
    /// Where it rises from: the last return before it on the reference's level (or the
    /// reference's end), metres.
    edge_x_m: f64,
    /// The face's closed segments (the current one is added when it is weighed).
    closed: Option<Surface>,
    /// What has been told of it: the hazard's slot and class.
    told: Option<(usize, HazardClass)>,
}

impl Face {
    fn rise_m(&self, base: &Surface) -> f64 {
        self.top.z_m - base.mean_z_m()
    }

    /// Whether a return beyond the face shows its top: farther by [`FACE_TOP_GAP_M`] (on its
    /// top, or past it; on a wall the beam stays on the face), or lower than its top by a step
    /// (the beam came down behind it) but not at the floor's height `floor_z_m`.
    fn topped_by(&self, p: &Point, min_step_m: f64, floor_z_m: f64) -> bool {
        let past = p.x_m > self.top.x_m + FACE_TOP_GAP_M;
        // (Lower, but back at the floor's height short of the face: the beam came back down
        // the face to the floor in front of it, which shows no top.)
        let on_floor = libm::fabs(p.z_m - floor_z_m) < min_step_m;
        past || (p.z_m < self.top.z_m - min_step_m && !on_floor)
    }

    /// The face's fit with the current segment `s`.
    fn fit(&self, s: &Surface) -> Surface {
        match self.closed {
            Some(mut c) if c.first.index != s.first.index => {
                c.absorb(s);
                c
            }
            _ => *s,
        }
    }
}

/// A hazard kept across sweeps.
#[derive(Clone, Copy, Debug, PartialEq)]
struct Known {
    hazard: Hazard,
    /// Sweep in which it was last seen.
    sweep: u32,
    /// Its edge in the walk's frame (see [`GaitDetector`]), when it was last seen and how far
    /// the walk had gone then.
    edge_walk_m: f64,
    seen_t_s: f64,
    walked_at_m: f64,
}

const KNOWN: usize = 8;

/// A step the walk is carrying the user onto (or off): as the body rises with the feet by its
/// height, the ground ahead seems to fall by as much, and falls back as the body comes down a
/// curb (the simulator's walker goes up and down with the ground, `vcane_sim::ground`).
#[derive(Clone, Copy, Debug, PartialEq)]
struct Climb {
    /// The step's height, metres (up positive), and its edge in the walk's frame.
    rise_m: f64,
    edge_walk_m: f64,
    /// The seeming steps of the opposite sign it may still explain, metres.
    left_m: f64,
    /// Until when, seconds.
    until_t_s: f64,
}

/// A known step is about to be climbed once its edge is this near the wrist in the walk's
/// frame, metres (the feet are 0.3-0.4 m behind the wrist; the walk's frame runs ahead of a
/// slow walker) ...
const CLIMB_NEAR_M: f64 = 1.0;
/// ... and the climb shows within this long of that, seconds (a stride, and the walking
/// speed's error over a metre) ...
const CLIMB_WINDOW_S: f64 = 3.0;
/// ... once it has been seen on this many sweeps, or told this sure of it (a faint ghost seen
/// once is no step to climb) ...
const CLIMB_SIGHTINGS: u32 = 2;
const CLIMB_CONFIDENCE: f64 = 0.6;
/// ... as seeming steps adding up to at most this share of its height (the accelerometer's
/// displacement follows part of the climb, and forgets it again).
const CLIMB_SLACK: f64 = 1.5;
/// The climb shows once the walk's frame has the wrist this near the step's edge, metres (not
/// before: until then the step itself is seen again, from either side) ...
const CLIMB_REACHED_M: f64 = 0.3;
/// ... and each seeming step is at least this share of the climb's height.
const CLIMB_LEAST: f64 = 0.35;
/// The shortest tread of a stair, metres.
const MIN_STAIR_RUN_M: f64 = 0.15;
/// How many times longer a ramp must be while the user walks without an accelerometer
/// (`hazdiag tune`: pitch only, the walking traces 38.4 to 40.3 % right and their bare floors
/// quiet in 75 to 83 %, the gait model unchanged; 1.5 and 3 did no better).
const WALK_RAMP_EXTENT_GAIN: f64 = 2.0;
/// Returns between a floor and the bottom of a drop that make it a stair looked down on.
const DESCENT_POINTS: usize = 1;
/// How far from a whole number of rises each of them may be (a share of the rise).
const DESCENT_TOLERANCE: f64 = 0.3;
/// The same for a lone return.
const LONE_DESCENT_TOLERANCE: f64 = 0.15;
/// How much farther than a tall face's top a return beyond it must be to show the top, metres.
const FACE_TOP_GAP_M: f64 = 0.1;
/// The rises a stair looked down on may have, metres (built stairs rise 10-22 cm; a lower
/// "rise" is a step's drop split by a stray return).
const STAIR_RISE_M: core::ops::RangeInclusive<f64> = 0.10..=0.22;
/// The most steps a stair looked down on is counted to.
const MAX_DESCENT_STEPS: u32 = 8;
/// A face's top this much nearer than where the face rises is a stray return, metres (a face
/// stands at its edge; a walk's speed error or tilt moves its returns by up to about 0.3 m).
const STRAY_FACE_M: f64 = 0.4;
/// Points of the sweep kept to find where a face rises from.
const TRAIL: usize = 8;
/// Two returns of a glimpsed tread lie within this height of each other, metres, ...
const TREAD_FLAT_M: f64 = 0.025;
/// ... this far apart, metres, ...
const TREAD_MIN_RUN_M: f64 = 0.03;
/// ... and within this share of a rise of a whole number of rises up.
const TREAD_TOLERANCE: f64 = 0.25;
/// Consecutive points off the reference's level that split a segment.
const SPLIT_POINTS: usize = 4;
/// How far off the level they must be, metres.
const SPLIT_M: f64 = 0.03;
/// A face rising past a step's height over at least this run, metres, ...
const STAIR_ENVELOPE_MIN_RUN_M: f64 = 0.2;
/// ... and less steeply than this, is a stair whose treads fall between samples, radians ...
const STAIR_ENVELOPE_MAX_RAD: f64 = 55.0 * core::f64::consts::PI / 180.0;
/// ... when its points leave a sawtooth of at least this RMS about their line, metres (a wall
/// smeared by the walk into a slope leaves only noise) ...
const STAIR_SAWTOOTH_M: f64 = 0.025;
/// ... or whatever their sawtooth when it rises at most this steeply, radians: a stair's pitch
/// (20-40 deg), which a wall tilted by a walk's speed error (35 deg from plumb at most) does not
/// reach (`hazdiag tune`: with acceleration walking 64.8 / 79.2 to 65.4 / 79.9 % right, pitch only
/// -0.6 / 0 points; 45 deg told more tilted walls as stairs without the accelerometer).
const STAIR_PITCH_MAX_RAD: f64 = 40.0 * core::f64::consts::PI / 180.0;
/// A ramp's line meets the reference's level within this of the reference's end, metres.
const RAMP_JOIN_M: f64 = 0.8;
/// A ramp's points lie within this RMS of their line, metres.
const RAMP_RESIDUAL_M: f64 = 0.025;
/// How far the true walking speed may be from the one assumed ([`WALK_SPEED_M_S`] or standing),
/// m/s: a hazard seen again may have moved this much per second in the walk's frame ...
const WALK_SPEED_ERROR_M_S: f64 = 0.6;
/// ... while the user walks, and this much while the gait detector sees none (a walk it has
/// not yet seen start), m/s.
const STANDING_DRIFT_M_S: f64 = 0.05;
/// A hazard not seen again for this long is forgotten, seconds: a full up-and-down cycle of a
/// slow sweep (60 deg at 10 deg/s), so that a hazard one sweep missed is still the same one
/// on the next (`vcane eval --suite approach`: at 4 s a standing hand's step took a new id
/// on nine approaches in ten). One walked past (its edge behind the wrist) is forgotten at once.
const KNOWN_MEMORY_S: f64 = 12.0;
/// ... and one not seen on this many sweeps since (one way or the other): a walk the gait
/// detector does not see (a smooth glide) leaves the walk's frame behind the wrist, and an old
/// hazard would otherwise take the next one's sightings (`vcane demo`: a stair 11 s after the
/// curb was told as the curb seen again; the approach suite within a sweep of the same at 2-4).
const KNOWN_MEMORY_SWEEPS: u32 = 3;

/// A floor seen with the pitch `e` too high rises by `e` per metre: each sweep's level
/// reference (at least this long and of this many points) measures the pitch's error, and
/// this share of what it shows is taken off the pitch of the sweeps after it. A gyro's residual
/// bias (up to 0.3 deg/s), integrated, tilts the floor by 3-5 deg over a run of six sweeps,
/// 15-25 cm at 3 m: phantom steps and ramps (`vcane eval --suite approach --split tune`: walking,
/// bare floors quiet 58 / 33 / 75 / 58 % to 83 / 75 / 83 / 83 % over six sweeps, traces and gait
/// model with and without the accelerometer, the gait model's hazards ending right 63.5 / 57.1
/// to 71.4 / 61.9 %, standing within a point; a share of 0.3 levelled less, 0.8 and 1.0 the
/// same within the split's noise).
const TILT_GAIN: f64 = 0.6;
/// The shortest reference that measures the pitch's error, metres ...
const TILT_MIN_EXTENT_M: f64 = 1.0;
/// ... and its fewest points.
const TILT_MIN_POINTS: u32 = 6;
/// The largest error of the pitch taken off, radians (a gyro's drift over a few minutes' use).
const MAX_TILT_RAD: f64 = 6.0 * core::f64::consts::PI / 180.0;

/// Hazards announced at one sample (a stair's step can both end one hazard and start another;
/// never more than two).
#[derive(Clone, Copy, Debug, PartialEq, Default)]
pub struct Announcements {
    items: [Option<Hazard>; 2],
}

impl Announcements {
    fn push(&mut self, h: Hazard) {
        if let Some(slot) = self.items.iter_mut().find(|s| s.is_none()) {
            *slot = Some(h);
        }
    }

    /// Give the hazard `id` told here its step count.
    fn set_steps(&mut self, id: u32, steps: u32) {
        for h in self.items.iter_mut().flatten().filter(|h| h.id == id) {
            h.steps = Some(steps);
        }
    }

    /// The hazards, in order.
    pub fn iter(&self) -> impl Iterator<Item = &Hazard> {
        self.items.iter().flatten()
    }

    /// Whether there are none.
    pub fn is_empty(&self) -> bool {
        self.items[0].is_none()
    }
}

/// The discoverer: feed it every sample with the tracker's step for it.
#[derive(Clone, Debug)]
pub struct Discoverer {
    cfg: DiscoverConfig,
    bob: Bob,
    /// The optical centre's height above the wrist at the last pitch, metres.
    lever_up_m: f64,
    /// The last displacement integrated: its sample's time and value.
    dz_at: Option<(f64, f64)>,
    /// The bob seen on the floor, for samples without an accelerometer's.
    floor_bob: FloorBob,
    /// Whether the last sample's displacement was the accelerometer's.
    accel_bob: bool,
    gait: GaitDetector,
    /// Distance walked since the start as assumed (see [`GaitDetector`]), metres; points are
    /// placed in this walk's frame, distances are told from the wrist.
    walked_m: f64,
    last_t_s: Option<f64>,
    /// The tracker's current segment.
    cur: Option<Surface>,
    /// A candidate sample held until the tracker decides on it.
    held: Option<Point>,
    /// The newest points of the current segment, newest last (to split a floor from a ramp
    /// the tracker follows without an edge).
    recent: [Option<Point>; SPLIT_POINTS],
    /// The last points of the sweep, whatever their segment.
    trail: [Option<Point>; TRAIL],
    /// The level reference of this sweep.
    base: Option<Surface>,
    /// A face rising from the reference.
    face: Option<Face>,
    /// The last step of this sweep, for stairs.
    last_step: Option<StepMark>,
    /// Depths below the reference of the first returns more than a step below it on the way
    /// out (a stair looked down on: each tread glimpsed past the edge above it), metres, and the
    /// reference they were measured from (its first index).
    descent: Descent,
    /// The floor's height in front of an obstacle whose top is now the reference, metres.
    before_obstacle_z_m: Option<f64>,
    dir: Option<Direction>,
    extreme_pitch_rad: f64,
    sweep: u32,
    /// The pitch's error as the level references showed it, radians.
    tilt_rad: f64,
    known: [Option<Known>; KNOWN],
    next_id: u32,
    /// The step being climbed, and the last id whose climb was looked for.
    climb: Option<Climb>,
    climbed_id: u32,
}

impl Discoverer {
    /// A discoverer with these settings.
    pub fn new(cfg: DiscoverConfig) -> Self {
        Discoverer {
            cfg,
            bob: Bob::default(),
            lever_up_m: 0.0,
            dz_at: None,
            floor_bob: FloorBob::default(),
            accel_bob: false,
            tilt_rad: 0.0,
            gait: GaitDetector::default(),
            walked_m: 0.0,
            last_t_s: None,
            cur: None,
            held: None,
            recent: [None; SPLIT_POINTS],
            trail: [None; TRAIL],
            base: None,
            face: None,
            last_step: None,
            descent: Descent::default(),
            before_obstacle_z_m: None,
            dir: None,
            extreme_pitch_rad: 0.0,
            sweep: 0,
            known: [None; KNOWN],
            next_id: 1,
            climb: None,
            climbed_id: 0,
        }
    }

    /// The settings.
    pub fn config(&self) -> &DiscoverConfig {
        &self.cfg
    }

    /// How far the walk assumed so far has carried the wrist, metres (diagnostics).
    pub fn walked_m(&self) -> f64 {
        self.walked_m
    }

    /// The level reference of the current sweep (diagnostics, plots).
    pub fn reference(&self) -> Option<&Surface> {
        self.base.as_ref()
    }

    /// Feed one sample and the tracker's step for it; returns the hazards announced here.
    pub fn push(&mut self, s: &RangeSample, step: &Step) -> Announcements {
        let mut out = Announcements::default();
        let dz = self.displacement_m(s);
        let (Some(pitch), Some(range)) = (s.pitch_rad, s.range_m) else {
            return out;
        };
        if !(pitch.is_finite() && range.is_finite()) {
            return out;
        }
        let v = if self.cfg.assume_walk_speed { self.gait.update(s.t_s, pitch, s.accel_m_s2) } else { 0.0 };
        if let Some(t0) = self.last_t_s.replace(s.t_s) {
            self.walked_m += v * (s.t_s - t0).clamp(0.0, 0.5);
        }
        self.watch_climb(s.t_s);
        let before = self.dir;
        if self.sweep_reversed(pitch) {
            // The sweep that ends is judged in its own direction, the next starts in the new one.
            let after = core::mem::replace(&mut self.dir, before);
            self.end_sweep(step, s.t_s, &mut out);
            self.dir = after;
        }
        let r = range + self.cfg.offset_forward_m;
        let p = Point {
            index: step.index,
            t_s: s.t_s,
            x_m: r * libm::cos(pitch - self.tilt_rad) + self.walked_m,
            z_m: r * libm::sin(pitch - self.tilt_rad) + dz,
            pitch_rad: pitch - self.tilt_rad,
        };
        if let Some(base) = self.base.filter(|_| self.outward()) {
            self.descent.record(&base, &p, self.cfg.min_step_m);
        }
        if !self.accel_bob {
            self.watch_floor_bob(&p);
        }
        match step.status {
            Status::NoReturn => {}
            Status::Candidate => self.held = Some(p),
            Status::Initialising | Status::Decided => {
                // A new segment starts: at the held candidate when the tracker confirmed it.
                let start = match (step.feature, self.held.take()) {
                    (Some(f), Some(h)) if f.index == h.index => Some(h),
                    _ => None,
                };
                let new_track = step.status == Status::Decided || self.cur.is_none_or(|c| c.n >= 2);
                if new_track {
                    self.close_segment(step, s.t_s, &mut out);
                    self.recent = [None; SPLIT_POINTS];
                    if let Some(h) = start {
                        self.extend(h);
                    }
                }
                self.extend(p);
            }
            Status::Tracking => {
                self.held = None;
                self.extend(p);
            }
        }
        self.review(step, s.t_s, &mut out);
        out
    }

    /// The wrist's vertical displacement at this sample: the accelerometer's ([`Bob`]), or, without
    /// one, the bob the floor shows ([`FloorBob`]; 0 until it shows one).
    /// Integrated once per sample: [`Discoverer::push`] asks for it unless it was asked for
    /// this sample first.
    pub fn displacement_m(&mut self, s: &RangeSample) -> f64 {
        if let Some((t_s, dz)) = self.dz_at
            && t_s == s.t_s
        {
            return dz;
        }
        if let Some(p) = s.pitch_rad.filter(|p| p.is_finite()) {
            self.lever_up_m = self.cfg.offset_forward_m * libm::sin(p);
        }
        let accel = s.accel_m_s2.filter(|[_, up]| self.cfg.use_accel && up.is_finite());
        self.accel_bob = accel.is_some();
        let dz = match accel {
            Some([_, up]) => self.bob.update(s.t_s, up, self.lever_up_m, self.cfg.bob_time_constant_s),
            None => -self.floor_bob.offset_m(s.t_s),
        };
        self.dz_at = Some((s.t_s, dz));
        dz
    }

    /// A return at the reference's level shows the bob (see [`FloorBob`]).
    fn watch_floor_bob(&mut self, p: &Point) {
        if let Some(base) = self.base {
            self.floor_bob.on_reference(base.first.index);
            let off = p.z_m - base.mean_z_m();
            if libm::fabs(off) < self.cfg.min_step_m {
                self.floor_bob.observe(p.t_s, off);
            }
        }
    }

    /// Add a point to the current segment.
    fn extend(&mut self, p: Point) {
        match self.cur.as_mut() {
            Some(c) => c.add(p),
            None => self.cur = Some(Surface::new(p)),
        }
        self.recent.rotate_left(1);
        self.recent[SPLIT_POINTS - 1] = Some(p);
        self.trail.rotate_left(1);
        self.trail[TRAIL - 1] = Some(p);
    }

    /// The current segment is the reference, and its newest points have all left the
    /// reference's level on the same side: they start a new surface (a ramp, or a step the
    /// tracker followed as a crease it had not yet decided).
    fn split_off(&mut self, base: &Surface) -> Option<Surface> {
        let level = base.mean_z_m();
        let pts = self.recent;
        let first = pts[0]?;
        let side = first.z_m - level;
        let off = |p: &Point| (p.z_m - level) * side.signum() > SPLIT_M;
        if !pts.iter().all(|p| p.is_some_and(|p| off(&p))) {
            return None;
        }
        let mut s = Surface::new(first);
        for p in pts[1..].iter().flatten() {
            s.add(*p);
        }
        Some(s)
    }

    /// The stream ended: close the sweep (a face the sweep ended on is a wall).
    pub fn finish(&mut self, step: &Step, t_s: f64) -> Announcements {
        let mut out = Announcements::default();
        self.end_sweep(step, t_s, &mut out);
        out
    }

    fn sweep_reversed(&mut self, pitch: f64) -> bool {
        let rev = self.cfg.reversal_rad;
        match self.dir {
            None => {
                if (pitch - self.extreme_pitch_rad).abs() > rev && self.cur.is_some() {
                    self.dir = Some(if pitch > self.extreme_pitch_rad {
                        Direction::Outward
                    } else {
                        Direction::Inward
                    });
                    self.extreme_pitch_rad = pitch;
                } else if self.cur.is_none() {
                    self.extreme_pitch_rad = pitch;
                }
                false
            }
            Some(Direction::Outward) => {
                self.extreme_pitch_rad = self.extreme_pitch_rad.max(pitch);
                if pitch < self.extreme_pitch_rad - rev {
                    self.dir = Some(Direction::Inward);
                    self.extreme_pitch_rad = pitch;
                    return true;
                }
                false
            }
            Some(Direction::Inward) => {
                self.extreme_pitch_rad = self.extreme_pitch_rad.min(pitch);
                if pitch > self.extreme_pitch_rad + rev {
                    self.dir = Some(Direction::Outward);
                    self.extreme_pitch_rad = pitch;
                    return true;
                }
                false
            }
        }
    }

    fn outward(&self) -> bool {
        self.dir != Some(Direction::Inward)
    }

    /// End of a sweep: a face still rising is a wall; the next sweep starts afresh.
    fn end_sweep(&mut self, step: &Step, t_s: f64, out: &mut Announcements) {
        // The sweep ended on a return the tracker had no sample left to confirm: at the height
        // of the segment it broke from, it is more of that surface.
        if let (Some(h), Some(c)) = (self.held, self.cur)
            && h.index > c.last.index
            && libm::fabs(h.z_m - c.mean_z_m()) < 0.5 * self.cfg.min_step_m
        {
            self.extend(h);
            self.held = None;
        }
        self.close_segment(step, t_s, out);
        if let Some(b) = self.base.filter(|b| b.extent_x_m() >= TILT_MIN_EXTENT_M && b.n >= TILT_MIN_POINTS) {
            // A level reference looks tilted by the pitch's error (a gyro's bias, integrated):
            // the next sweeps' points are turned back by it.
            self.tilt_rad = (self.tilt_rad + TILT_GAIN * b.slope_rad()).clamp(-MAX_TILT_RAD, MAX_TILT_RAD);
        }
        if let (Some(base), Some(face), Some(held)) = (self.base, self.face, self.held) {
            // The sweep ended on a return that broke away from a tall face past its top.
            let rise = face.rise_m(&base);
            if self.outward()
                && rise > self.cfg.max_step_m
                && face.topped_by(&held, self.cfg.min_step_m, base.mean_z_m())
            {
                self.face_top_seen(base, rise, step, t_s, out);
            }
        }
        if let (Some(base), Some(face)) = (self.base, self.face)
            && face.told.is_none()
            && self.outward()
        {
            self.face_without_top(&base, face.rise_m(&base), step, t_s, out);
        }
        self.base = None;
        self.face = None;
        self.last_step = None;
        self.descent = Descent::default();
        self.before_obstacle_z_m = None;
        self.cur = None;
        self.held = None;
        self.trail = [None; TRAIL];
        self.sweep += 1;
    }

    /// A face the sweep left (it ended, or the beam turned back down it) without seeing its
    /// top: taller than a step, a wall; a step's height, unknown (a step or a wall).
    fn face_without_top(
        &mut self,
        base: &Surface,
        rise: f64,
        step: &Step,
        t_s: f64,
        out: &mut Announcements,
    ) {
        if rise >= self.cfg.min_step_m {
            let class = if rise > self.cfg.max_step_m { HazardClass::Wall } else { HazardClass::Unknown };
            let edge = self.face_edge(base);
            self.announce(class, edge, Some(rise), None, step, t_s, rise, out);
        }
    }

    /// The tracker ended a segment: it becomes a surface of the sweep.
    fn close_segment(&mut self, step: &Step, t_s: f64, out: &mut Announcements) {
        if let Some(c) = self.cur.take() {
            self.consider(c, step, t_s, out, true);
        }
    }

    /// Look at the current segment as it grows.
    fn review(&mut self, step: &Step, t_s: f64, out: &mut Announcements) {
        if let Some(c) = self.cur {
            self.consider(c, step, t_s, out, false);
        }
    }

    /// Whether closed surface `s` lies flat a step or more below the reference, beyond its end,
    /// one return short of a level surface: the far floor of a drop that a grazing beam glimpsed
    /// (or the sweep ran out on), not a guess from a lone return.
    fn short_drop(&self, base: &Surface, s: &Surface) -> bool {
        self.outward()
            && s.n >= 2
            && s.n + 1 >= self.cfg.min_level_points
            && s.first.x_m > base.end_x_m()
            && s.z_max < base.mean_z_m() - self.cfg.min_step_m
            && s.extent_x_m() >= self.cfg.min_level_extent_m
            && libm::fabs(s.slope_rad()) <= self.cfg.level_slope_rad
    }

    fn is_level(&self, s: &Surface) -> bool {
        s.n >= self.cfg.min_level_points
            && s.extent_x_m() >= self.cfg.min_level_extent_m
            && (libm::fabs(s.slope_rad()) <= self.cfg.level_slope_rad || self.first_floor(s))
    }

    /// The sweep's first surface when it has none yet, flat within a bob: the floor at the
    /// user's feet, which a walking hand's bob tilts over the short stretch a segment covers.
    fn first_floor(&self, s: &Surface) -> bool {
        !self.accel_bob && self.base.is_none() && s.extent_z_m() <= FLOOR_BAND_M
    }

    /// Whether every point of `s` lies within half a step of the reference's height.
    fn at_level(&self, base: &Surface, s: &Surface) -> bool {
        let (level, tol) = (base.mean_z_m(), 0.5 * self.cfg.min_step_m);
        s.z_min > level - tol && s.z_max < level + tol
    }

    fn is_steep(&self, s: &Surface) -> bool {
        s.n >= 2 && libm::fabs(s.slope_rad()) > self.cfg.max_ramp_slope_rad
    }

    /// Weigh surface `s` (the current segment, or one just closed) against the reference.
    fn consider(&mut self, s: Surface, step: &Step, t_s: f64, out: &mut Announcements, closed: bool) {
        let Some(base) = self.base else {
            if self.is_level(&s) {
                self.base = Some(s);
            }
            return;
        };
        let mut s = s;
        if base.first.index == s.first.index {
            let Some(piece) = self.split_off(&base) else {
                if self.is_level(&s) {
                    self.base = Some(s);
                }
                return;
            };
            self.cur = Some(piece);
            s = piece;
        }
        let dz = s.mean_z_m() - base.mean_z_m();
        if closed && self.face.is_none() && !self.is_level(&s) && self.at_level(&base, &s) {
            // A piece too short to call level, every point at the reference's height: more of
            // the same floor (a walking hand's bob cuts a grazing floor into such pieces).
            let mut b = base;
            b.absorb(&s);
            self.base = Some(b);
            return;
        }
        if self.is_level(&s) || (closed && self.short_drop(&base, &s)) {
            if libm::fabs(dz) < self.cfg.min_step_m
                && self.face.is_none_or(|f| f.rise_m(&base) < self.cfg.min_step_m)
            {
                // One floor that the tracker cut in two.
                let mut b = base;
                b.absorb(&s);
                self.base = Some(b);
                self.face = None;
                // Later points of this segment extend the merged floor.
                self.cur = if closed { None } else { Some(b) };
                self.recent = [None; SPLIT_POINTS];
                return;
            }
            if libm::fabs(dz) < self.cfg.min_step_m
                && self.face.is_some_and(|f| f.told.is_some() && f.rise_m(&base) > self.cfg.max_step_m)
            {
                // Back on the floor in front of a tall face already told (the beam came down it):
                // more of the floor, no top; the face stays told.
                let mut b = base;
                b.absorb(&s);
                self.base = Some(b);
                return;
            }
            self.level_after_reference(base, s, dz, step, t_s, out);
            return;
        }
        // Not (yet) level: a face, a ramp, or too short to tell.
        if closed
            && self.face.is_some_and(|f| f.told.is_none())
            && s.z_max < base.mean_z_m() + self.cfg.min_step_m
        {
            // Back down on the floor's level after a short rise: that was no face (a bob) ...
            if let Some(mut f) =
                self.face.filter(|f| f.closed.is_some_and(|c| c.n >= 3) && s.x_max <= f.top.x_m)
            {
                // ... unless it is back on the floor in front of a face whose top it never
                // reached, too soon for a level: the beam turned back down the face (a walker's
                // sweep turning round on a curb at the end of its range).
                if let Some(c) = f.closed.filter(|c| c.first.z_m - base.mean_z_m() >= self.cfg.min_step_m) {
                    // Its riser fell between samples: the edge lies between the floor's last
                    // return and the face's first.
                    f.edge_x_m = 0.5 * (f.edge_x_m + c.first.x_m);
                    self.face = Some(f);
                }
                self.face_without_top(&base, f.rise_m(&base), step, t_s, out);
            }
            self.face = None;
        }
        let outward = self.outward();
        let top = if outward { highest(&s) } else { s.first };
        let rising = (outward && top.z_m > base.mean_z_m()) || (!outward && s.first.z_m > base.mean_z_m());
        if rising && (self.is_steep(&s) || s.extent_x_m() < self.cfg.min_level_extent_m) {
            let edge_x_m = self.rise_edge(&base, &s);
            if outward && top.x_m < self.face.map_or(edge_x_m, |f| f.edge_x_m) - STRAY_FACE_M {
                // Its top well short of where the face stands: a stray return, not the face.
                return;
            }
            let mut face = self.face.unwrap_or(Face { top, edge_x_m, closed: None, told: None });
            if top.z_m >= face.top.z_m {
                face.top = top;
            }
            if closed {
                face.closed = Some(face.fit(&s));
            }
            self.face = Some(face);
            if outward {
                self.tall_face(base, face.fit(&s), step, t_s, out);
            }
            return;
        }
        // A face whose top is now in view: the beam jumped back down behind it, or past it.
        if let Some(face) = self.face {
            let rise = face.rise_m(&base);
            if outward
                && rise > self.cfg.max_step_m
                && face.topped_by(&s.first, self.cfg.min_step_m, base.mean_z_m())
            {
                self.face_top_seen(base, rise, step, t_s, out);
                return;
            }
        }
        self.ramp(base, &s, step, t_s, out);
    }

    /// A face taller than a step, its top not yet seen: stairs whose treads fall between
    /// samples (a rising envelope, or more rise after a step just told), else a wall once it
    /// rises past [`DiscoverConfig::wall_rise_m`].
    fn tall_face(&mut self, base: Surface, fit: Surface, step: &Step, t_s: f64, out: &mut Announcements) {
        let Some(mut face) = self.face else { return };
        let rise = face.rise_m(&base);
        if rise <= self.cfg.max_step_m || face.told.is_some_and(|(_, c)| c != HazardClass::Wall) {
            return;
        }
        let slope = libm::fabs(fit.slope_rad());
        let edge = self.face_edge(&base);
        let envelope = fit.n >= 4
            && fit.extent_x_m() >= STAIR_ENVELOPE_MIN_RUN_M
            && (slope < STAIR_PITCH_MAX_RAD
                || slope < STAIR_ENVELOPE_MAX_RAD && fit.residual_m() >= STAIR_SAWTOOTH_M);
        // More rise right after a step told (its tread between samples): a stair, when the face
        // starts within a tread of that step's edge.
        let after_step = self.last_step.filter(|m| {
            m.rise_m > 0.0 && edge >= m.edge_x_m && edge - m.edge_x_m <= self.cfg.max_stair_run_m
        });
        if let Some(m) = after_step {
            let steps = m.steps + libm::round(rise / m.rise_m).max(1.0) as u32;
            let run = (edge - m.edge_x_m).max(0.0) / (steps - m.steps) as f64;
            self.refine(m.hazard, HazardClass::StairsUp, Some(steps), Some(run), step, t_s, out);
            face.told = Some((m.hazard, HazardClass::StairsUp));
        } else if envelope && face.told.is_none() {
            let slot = self.announce(HazardClass::StairsUp, edge, None, None, step, t_s, rise, out);
            face.told = slot.map(|k| (k, HazardClass::StairsUp));
        } else if rise >= self.cfg.wall_rise_m
            && face.told.is_none()
            && (fit.n >= 4 || slope >= STAIR_ENVELOPE_MAX_RAD)
        {
            let slot = self.announce(HazardClass::Wall, edge, Some(rise), None, step, t_s, rise, out);
            face.told = slot.map(|k| (k, HazardClass::Wall));
        }
        self.face = Some(face);
    }

    /// A tall face with a tread glimpsed part way up: two consecutive returns flat within
    /// [`TREAD_FLAT_M`] at a whole number of a stair's rises above the reference, the face's
    /// `rise_m` being a whole number more. Returns the step count.
    fn glimpsed_treads(&self, base: &Surface, rise_m: f64) -> Option<u32> {
        let level = base.mean_z_m();
        let mut prev: Option<Point> = None;
        let mut best: Option<(u32, f64)> = None;
        for p in self.trail.iter().flatten() {
            if let Some(q) = prev.filter(|q| q.index + 1 == p.index) {
                let h = 0.5 * (p.z_m + q.z_m) - level;
                let flat =
                    libm::fabs(p.z_m - q.z_m) < TREAD_FLAT_M && libm::fabs(p.x_m - q.x_m) >= TREAD_MIN_RUN_M;
                let inside = h > self.cfg.min_step_m && h < rise_m - self.cfg.min_step_m;
                if flat && inside {
                    for k in 2..=MAX_DESCENT_STEPS {
                        let r = rise_m / k as f64;
                        let j = libm::round(h / r);
                        let off = libm::fabs(h / r - j);
                        if STAIR_RISE_M.contains(&r) && j >= 1.0 && off <= TREAD_TOLERANCE {
                            if best.is_none_or(|(_, o)| off < o) {
                                best = Some((k, off));
                            }
                            break;
                        }
                    }
                }
            }
            prev = Some(*p);
        }
        best.map(|(k, _)| k)
    }

    /// The top of a face taller than a step came into view: an obstacle (a wall told before
    /// becomes one).
    fn face_top_seen(&mut self, base: Surface, rise: f64, step: &Step, t_s: f64, out: &mut Announcements) {
        let Some(mut face) = self.face else { return };
        match face.told {
            Some((slot, HazardClass::Wall)) => {
                // (A tread glimpsed part way up: a stair's, not an obstacle's top.)
                let (class, steps) = match self.glimpsed_treads(&base, rise) {
                    Some(k) => (HazardClass::StairsUp, Some(k)),
                    None => (HazardClass::Obstacle, None),
                };
                if let (Some(k), Some(kn)) = (steps, self.known[slot].as_mut()) {
                    // A stair's height is its rise.
                    kn.hazard.height_m = Some(rise / k as f64);
                }
                self.refine(slot, class, steps, None, step, t_s, out);
                face.told = Some((slot, class));
            }
            Some(_) => {}
            None => {
                let edge = self.face_edge(&base);
                // (Its top a whole number of rises above a tread glimpsed on the way: the second
                // step of a stair whose first tread fell between samples but two.)
                if let Some(k) = self.glimpsed_treads(&base, rise) {
                    let slot =
                        self.announce_stairs(HazardClass::StairsUp, edge, rise, k, step, t_s, rise, out);
                    face.told = slot.map(|k| (k, HazardClass::StairsUp));
                } else {
                    let slot =
                        self.announce(HazardClass::Obstacle, edge, Some(rise), None, step, t_s, rise, out);
                    face.told = slot.map(|k| (k, HazardClass::Obstacle));
                }
            }
        }
        self.face = Some(face);
    }

    /// Where a face rising from the reference stands: the reference's far end (outward) or near
    /// end (inward).
    fn face_edge(&self, base: &Surface) -> f64 {
        self.face.map_or(base.end_x_m(), |f| f.edge_x_m)
    }

    /// Where a face whose first point is `s.first` rises from: the last return before it, when
    /// that one lies on the reference's level (a piece of floor too tilted by a bob to join the
    /// reference may lie between the two), else the reference's end.
    fn rise_edge(&self, base: &Surface, s: &Surface) -> f64 {
        let level = base.mean_z_m();
        self.trail
            .iter()
            .rev()
            .flatten()
            .find(|p| p.index < s.first.index)
            .filter(|p| libm::fabs(p.z_m - level) < self.cfg.min_step_m)
            .map_or(base.end_x_m(), |p| p.x_m)
    }

    /// A level surface after the reference with height change `dz`: a step (or stairs), or an
    /// obstacle's or a wall's top.
    fn level_after_reference(
        &mut self,
        base: Surface,
        s: Surface,
        dz: f64,
        step: &Step,
        t_s: f64,
        out: &mut Announcements,
    ) {
        // Which side is farther decides whose view this is (the hand's wobble sends the beam
        // back and forth within a sweep).
        let outward = s.mean_x_m() >= base.mean_x_m();
        // (Its first return low on a riser, the next a step up straight above it, is a step.)
        let riser_first = s.n >= 2
            && libm::fabs(s.second.z_m - s.first.z_m)
                > libm::tan(self.cfg.max_ramp_slope_rad) * libm::fabs(s.second.x_m - s.first.x_m)
            && libm::fabs(s.second.z_m - s.first.z_m) >= 0.5 * self.cfg.min_step_m;
        if outward
            && self.face.is_none_or(|f| f.closed.is_none() && f.told.is_none())
            && libm::fabs(dz) < self.cfg.max_step_m
            && (libm::fabs(s.first.z_m - base.mean_z_m()) < self.cfg.min_step_m
                || (s.first.index > base.last.index
                    && libm::fabs(s.first.z_m - base.last.z_m) < 0.5 * self.cfg.min_step_m))
            && !riser_first
        {
            // It leaves the floor's height gradually, no riser (a segment of its own) or hidden
            // edge between: a slope (a ramp, told once long enough), not a step. (It may start
            // above the floor's height where the floor took a ramp's first returns: then it
            // goes on from the floor's last return without a jump.)
            return;
        }
        if let Some(f) = self.face.filter(|f| f.told.is_none() && f.closed.is_some_and(|c| c.n >= 3))
            && libm::fabs(dz) < self.cfg.min_step_m
            && s.x_max <= f.top.x_m
        {
            // Back on the floor in front of a face whose top it never reached: the beam turned
            // back down the face, as if the sweep had ended on it.
            self.face_without_top(&base, f.rise_m(&base), step, t_s, out);
            self.face = None;
            self.base = Some(s);
            return;
        }
        let face = self.face.take();
        let face_rise = face.map(|f| f.rise_m(&base));
        self.base = Some(s);
        if let Some(f) = face.filter(|f| f.told.is_some()) {
            // The level on top of a face already told (an obstacle's top, a stair's landing).
            if face_rise.is_some_and(|r| r > self.cfg.max_step_m) {
                self.face = Some(f);
                self.face_top_seen(base, face_rise.unwrap_or(0.0), step, t_s, out);
                self.face = None;
                self.before_obstacle_z_m = Some(base.mean_z_m());
            }
            self.last_step = None;
            return;
        }
        // Beyond an obstacle's top, the floor behind it at the floor's height in front: no drop
        // the user can step down.
        let behind_obstacle = self.before_obstacle_z_m.take().filter(|_| outward);
        if behind_obstacle.is_some_and(|z| libm::fabs(s.mean_z_m() - z) < self.cfg.min_step_m) {
            self.last_step = None;
            return;
        }
        // The user's view: the height of the far side over the near one.
        let height = if outward { dz } else { -dz };
        let edge = if !outward && height > 0.0 && base.last.x_m > s.x_max {
            // Coming back down off a step up, the edge is hidden too: between the floor's far
            // end and the step's nearest return.
            0.5 * (s.x_max + base.last.x_m)
        } else if !outward {
            s.x_max
        } else if height < 0.0 {
            // Looking over a step down, the edge is hidden: it lies between the reference's last
            // point and where the first beam beyond it crossed the reference's height.
            let end = base.end_x_m();
            let cross = s.first.crossing_x_m(base.mean_z_m()).filter(|&c| c > end);
            cross.map_or(end, |c| 0.5 * (end + c))
        } else {
            base.end_x_m()
        };
        if face_rise.is_some_and(|r| r > self.cfg.max_step_m) || height > self.cfg.max_step_m {
            let rise = face_rise.unwrap_or(height).max(height);
            if outward {
                self.face = face;
                self.face_top_seen(base, rise, step, t_s, out);
                self.face = None;
            } else if height > self.cfg.max_step_m {
                // On the way back, down from a level surface higher than a step to this floor:
                // that surface was the top of an obstacle, its face at this floor's far end.
                let margin = height - self.cfg.max_step_m;
                self.announce(HazardClass::Obstacle, edge, Some(height), None, step, t_s, margin, out);
            }
            self.last_step = None;
            return;
        }
        if libm::fabs(height) < self.cfg.min_step_m {
            return;
        }
        if self.climb_echo(dz, edge, t_s) {
            // The ground ahead is where it was; the user went up (or down) the step: this
            // level is the reference now (a real step there, in the few seconds a climb takes,
            // goes untold).
            self.last_step = None;
            return;
        }
        let class = if height > 0.0 { HazardClass::StepUp } else { HazardClass::StepDown };
        // Stairs: a step of the same sign one short tread before, of a similar rise or (looking
        // down a stair, the beam's first landing is several treads down) a whole multiple of it.
        if let Some(m) = self.last_step {
            let run = libm::fabs(edge - m.edge_x_m);
            let ratio = m.rise_m / height;
            let k = libm::round(ratio);
            let similar = k >= 1.0 && libm::fabs(ratio - k) <= self.cfg.stair_rise_tolerance * k;
            // (Two edges closer than a tread are one edge seen twice as the hand wobbles the beam
            // back over it; on the way out each level stands a rise above the last, so there the
            // walk, which foreshortens every tread seen, may bring them closer.)
            let min_run = if outward { 0.0 } else { MIN_STAIR_RUN_M };
            // In the frame of an assumed walk, the tread between two edges seen apart in time is
            // off by the walking speed's error over that time.
            let walk_slack =
                if self.gait.walking() { WALK_SPEED_ERROR_M_S * (t_s - m.t_s).max(0.0) } else { 0.0 };
            let max_run = self.cfg.max_stair_run_m + walk_slack;
            // Over a step told the other way (back over it, or out again after that), it is
            // that step seen again.
            let back_over = outward != m.outward;
            if similar && !back_over && (min_run..=max_run).contains(&run) && m.rise_m * height > 0.0 {
                let stairs = if height > 0.0 { HazardClass::StairsUp } else { HazardClass::StairsDown };
                let steps = m.steps + k as u32;
                let run_sum = m.run_sum_m + run;
                if let Some(kn) = self.known[m.hazard].as_mut() {
                    kn.hazard.height_m = Some(height);
                }
                self.refine(
                    m.hazard,
                    stairs,
                    Some(steps),
                    Some(run_sum / (steps - 1) as f64),
                    step,
                    t_s,
                    out,
                );
                self.last_step = Some(StepMark {
                    edge_x_m: edge,
                    t_s,
                    outward,
                    rise_m: height,
                    steps,
                    run_sum_m: run_sum,
                    ..m
                });
                return;
            }
        }
        let margin = libm::fabs(height) - self.cfg.min_step_m;
        // Looking down a stair: treads glimpsed on the way down, at whole rises below the floor.
        let treads =
            if outward && height < 0.0 { self.descent.steps(&base, -height, &self.cfg) } else { None };
        if let (Some(k), Some(m)) = (treads, self.last_step) {
            // The step down told one tread before was the stair's first: the treads below it
            // were glimpsed at its rise.
            let run = libm::fabs(edge - m.edge_x_m);
            let rise = height / k as f64;
            let similar = libm::fabs(rise - m.rise_m) <= self.cfg.stair_rise_tolerance * libm::fabs(m.rise_m);
            if m.rise_m < 0.0 && similar && (MIN_STAIR_RUN_M..=self.cfg.max_stair_run_m).contains(&run) {
                let steps = m.steps + k;
                let run_sum = m.run_sum_m + run;
                self.refine(
                    m.hazard,
                    HazardClass::StairsDown,
                    Some(steps),
                    Some(run_sum / m.steps as f64),
                    step,
                    t_s,
                    out,
                );
                self.last_step = None;
                return;
            }
        }
        if let Some(k) = treads {
            self.announce_stairs(HazardClass::StairsDown, edge, height, k, step, t_s, margin, out);
            self.last_step = None;
            return;
        }
        let slot = self.announce(class, edge, Some(height), None, step, t_s, margin, out);
        self.last_step = slot.map(|hazard| StepMark {
            edge_x_m: edge,
            t_s,
            outward,
            rise_m: height,
            hazard,
            steps: 1,
            run_sum_m: 0.0,
        });
    }

    /// While the user walks, a known step whose edge the walk reaches is about to be climbed.
    fn watch_climb(&mut self, t_s: f64) {
        if !self.gait.walking() {
            return;
        }
        for kn in self.known.iter().flatten() {
            let h = &kn.hazard;
            let Some(rise_m) =
                h.height_m.filter(|_| matches!(h.class, HazardClass::StepUp | HazardClass::StepDown))
            else {
                continue;
            };
            let sure = h.sightings >= CLIMB_SIGHTINGS || h.confidence >= CLIMB_CONFIDENCE;
            if !sure || kn.edge_walk_m - self.walked_m > CLIMB_NEAR_M || h.id < self.climbed_id {
                continue;
            }
            match self.climb.as_mut() {
                // Seen again since its climb was looked for: the edge is where it was seen last.
                Some(c) if h.id == self.climbed_id => {
                    if c.edge_walk_m != kn.edge_walk_m {
                        c.edge_walk_m = kn.edge_walk_m;
                        c.until_t_s = t_s + CLIMB_WINDOW_S;
                    }
                }
                _ => {
                    self.climbed_id = h.id;
                    self.climb = Some(Climb {
                        rise_m,
                        edge_walk_m: kn.edge_walk_m,
                        left_m: CLIMB_SLACK * libm::fabs(rise_m),
                        until_t_s: t_s + CLIMB_WINDOW_S,
                    });
                }
            }
        }
    }

    /// Whether a level `dz_m` off the reference, its edge at `edge_x_m`, is the ground ahead
    /// seen from a body that has just climbed a known step (a change of the opposite sign, no
    /// larger than the step, away from the step's own edge): then it is taken off what the
    /// climb may still explain.
    fn climb_echo(&mut self, dz_m: f64, edge_x_m: f64, t_s: f64) -> bool {
        let (tol, walked_m) = (self.cfg.same_hazard_m, self.walked_m);
        match self.climb.as_mut() {
            Some(c)
                if t_s <= c.until_t_s
                    && walked_m >= c.edge_walk_m - CLIMB_REACHED_M
                    && dz_m * c.rise_m < 0.0
                    && libm::fabs(dz_m) <= c.left_m
                    && libm::fabs(dz_m) >= CLIMB_LEAST * libm::fabs(c.rise_m)
                    && libm::fabs(edge_x_m - c.edge_walk_m) > tol =>
            {
                c.left_m -= libm::fabs(dz_m);
                true
            }
            _ => false,
        }
    }

    /// A long sloped surface after the reference is a ramp.
    fn ramp(&mut self, base: Surface, s: &Surface, step: &Step, t_s: f64, out: &mut Announcements) {
        let slope = s.slope_rad();
        let a = libm::fabs(slope);
        // Walking without an accelerometer, the bob tilts a short stretch of floor by degrees.
        let walking = !self.accel_bob && self.gait.walking();
        let min_extent = if walking { WALK_RAMP_EXTENT_GAIN } else { 1.0 } * self.cfg.min_ramp_extent_m;
        if s.n < self.cfg.min_level_points
            || s.extent_x_m() < min_extent
            || a <= self.cfg.level_slope_rad
            || a > self.cfg.max_ramp_slope_rad
            || s.extent_x_m() * libm::tan(a) < self.cfg.min_ramp_rise_m
            || s.residual_m() > RAMP_RESIDUAL_M
            || self.face.is_some_and(|f| f.told.is_some())
        {
            return;
        }
        let outward = s.mean_x_m() >= base.mean_x_m();
        let user_slope = if outward { slope } else { -slope };
        let class = if user_slope > 0.0 { HazardClass::RampUp } else { HazardClass::RampDown };
        // The ramp starts where its line meets the reference's level, next to the reference's
        // end (a slope that meets it far from there is no ramp from this floor).
        let t = libm::tan(slope);
        let meet = s.mean_x_m() + (base.mean_z_m() - s.mean_z_m()) / t;
        // (The floor may have taken the ramp's first returns, a few centimetres up: then the
        // ramp's first return is where the floor was left.)
        let end = if base.last.index >= s.first.index { s.first.x_m } else { base.end_x_m() };
        if libm::fabs(meet - end) > RAMP_JOIN_M {
            return;
        }
        let edge = meet;
        let margin = (a - self.cfg.level_slope_rad) * 2.0;
        let slot = self.announce(class, edge, None, Some(user_slope), step, t_s, margin, out);
        // The level beyond the ramp is no new step: mark the change as told.
        self.face = slot.map(|k| Face { top: s.last, edge_x_m: edge, closed: None, told: Some((k, class)) });
    }

    /// Announce a stair of `steps` steps rising (or falling) `height_m` in all, its step count
    /// set as told too (not only once refined). Returns its slot.
    #[allow(clippy::too_many_arguments)]
    fn announce_stairs(
        &mut self,
        class: HazardClass,
        edge_x_m: f64,
        height_m: f64,
        steps: u32,
        step: &Step,
        t_s: f64,
        margin: f64,
        out: &mut Announcements,
    ) -> Option<usize> {
        let rise = height_m / steps as f64;
        let slot = self.announce(class, edge_x_m, Some(rise), None, step, t_s, margin, out);
        if let Some(kn) = slot.and_then(|k| self.known[k].as_mut()) {
            kn.hazard.steps = Some(steps);
            out.set_steps(kn.hazard.id, steps);
        }
        slot
    }

    /// Announce a hazard (or recognise one seen on an earlier sweep). Returns its slot.
    #[allow(clippy::too_many_arguments)]
    fn announce(
        &mut self,
        class: HazardClass,
        edge_x_m: f64,
        height_m: Option<f64>,
        slope_rad: Option<f64>,
        step: &Step,
        t_s: f64,
        margin: f64,
        out: &mut Announcements,
    ) -> Option<usize> {
        let edge_index = self.edge_sample(step, t_s);
        let confidence = 1.0 - libm::exp(-margin.max(0.0) / 0.05);
        let distance_m = (edge_x_m - self.walked_m).max(0.0);
        if distance_m > self.cfg.max_distance_m {
            return None;
        }
        // Seen before? Its edge stays put in the walk's frame, but for the error of the walking
        // speed assumed since.
        let tol = self.cfg.same_hazard_m;
        let walked_m = self.walked_m;
        let assumed = self.cfg.assume_walk_speed;
        let same = (0..KNOWN).find(|&k| {
            self.known[k].is_some_and(|kn| {
                let since = (t_s - kn.seen_t_s).max(0.0);
                // The time walked since (as the walk's frame assumed it), and the rest standing.
                let walking_s =
                    if assumed { ((walked_m - kn.walked_at_m) / WALK_SPEED_M_S).min(since) } else { since };
                let drift = WALK_SPEED_ERROR_M_S * walking_s + STANDING_DRIFT_M_S * (since - walking_s);
                since <= KNOWN_MEMORY_S
                    && self.sweep - kn.sweep <= KNOWN_MEMORY_SWEEPS
                    && kn.edge_walk_m > walked_m
                    && kn.hazard.class.upward() == class.upward()
                    && libm::fabs(edge_x_m - kn.edge_walk_m) <= tol + drift
            })
        });
        if let Some(k) = same {
            let kn = self.known[k].as_mut()?;
            // What an earlier look could not tell, this one shows.
            let upgraded = kn.hazard.class == HazardClass::Unknown && class != HazardClass::Unknown;
            if upgraded {
                kn.hazard.class = class;
                kn.hazard.height_m = height_m;
                kn.hazard.slope_rad = slope_rad;
            }
            let new_sweep = kn.sweep != self.sweep;
            if new_sweep {
                kn.hazard.sightings += 1;
                kn.hazard.confidence = 1.0 - (1.0 - kn.hazard.confidence) * (1.0 - confidence);
            }
            kn.hazard.distance_m = distance_m;
            kn.edge_walk_m = edge_x_m;
            kn.seen_t_s = t_s;
            kn.walked_at_m = walked_m;
            kn.sweep = self.sweep;
            if upgraded || new_sweep {
                // Told again, same id: seen on this sweep, at this distance now (the cue's
                // urgency follows it), or now known for what it is.
                out.push(Hazard { index: edge_index.0, t_s: edge_index.1, ..retold(kn.hazard, step, t_s) });
            }
            return Some(k);
        }
        let h = Hazard {
            id: self.next_id,
            class,
            index: edge_index.0,
            decided_index: step.index,
            t_s: edge_index.1,
            decided_t_s: t_s,
            distance_m,
            height_m,
            slope_rad,
            steps: None,
            run_m: None,
            confidence,
            sightings: 1,
        };
        self.next_id = self.next_id.wrapping_add(1);
        // Keep it, replacing the oldest.
        let k = (0..KNOWN).find(|&k| self.known[k].is_none()).unwrap_or_else(|| {
            (0..KNOWN).min_by_key(|&k| self.known[k].map_or(0, |kn| kn.hazard.id)).unwrap_or(0)
        });
        self.known[k] = Some(Known {
            hazard: h,
            sweep: self.sweep,
            edge_walk_m: edge_x_m,
            seen_t_s: t_s,
            walked_at_m: walked_m,
        });
        out.push(h);
        Some(k)
    }

    /// The first sample of the current segment (the edge's sample), index and time.
    fn edge_sample(&self, step: &Step, t_s: f64) -> (u64, f64) {
        match self.cur {
            Some(c) => (c.first.index, c.first.t_s),
            None => (step.index, t_s),
        }
    }

    /// A hazard told on this sweep turned out to be of another class (a step the first of a
    /// stair, a wall an obstacle whose top came into view): tell it again, same id.
    #[allow(clippy::too_many_arguments)]
    fn refine(
        &mut self,
        slot: usize,
        class: HazardClass,
        steps: Option<u32>,
        run_m: Option<f64>,
        step: &Step,
        t_s: f64,
        out: &mut Announcements,
    ) {
        if let Some(kn) = self.known[slot].as_mut() {
            let changed = kn.hazard.class != class || (steps.is_some() && kn.hazard.steps != steps);
            let tell = kn.hazard.class != class && kn.sweep == self.sweep;
            kn.hazard.class = class;
            if steps.is_some() {
                kn.hazard.steps = steps;
                kn.hazard.run_m = run_m;
            }
            if tell && changed {
                out.push(retold(kn.hazard, step, t_s));
            }
        }
    }
}

/// A known hazard told again, decided at this step.
fn retold(h: Hazard, step: &Step, t_s: f64) -> Hazard {
    Hazard { decided_index: step.index, decided_t_s: t_s, ..h }
}

/// The highest point of a surface seen so far (its last for a rising face).
fn highest(s: &Surface) -> Point {
    if s.last.z_m >= s.first.z_m { s.last } else { s.first }
}

/// The sample as a wrist that did not bob would have seen the same point: its range and pitch
/// about the wrist `dz_m` lower (the point `(r + a)(cos theta, sin theta)` raised by `dz_m`).
/// A fixed-pivot tracker then sees a floor as a floor while the hand bobs.
fn steady_wrist(s: &RangeSample, dz_m: f64, offset_forward_m: f64) -> RangeSample {
    let (Some(r), Some(p)) = (s.range_m, s.pitch_rad) else { return *s };
    if dz_m == 0.0 || !(r.is_finite() && p.is_finite()) {
        return *s;
    }
    let a = offset_forward_m;
    let (x, z) = ((r + a) * libm::cos(p), (r + a) * libm::sin(p) + dz_m);
    RangeSample { range_m: Some(libm::sqrt(x * x + z * z) - a), pitch_rad: Some(libm::atan2(z, x)), ..*s }
}

/// The discoverer with its own segmentation: a known-angle tracker (pitch for every sample),
/// whatever tracker the device runs for its edge cues. Its edges cut the points into surfaces;
/// its settings are the tuned known-angle ones ([`crate::track::tuned`]). Samples without pitch
/// are skipped (they cannot be placed).
#[derive(Clone, Debug)]
pub struct HazardFinder {
    tracker: crate::track::Tracker<crate::track::AnyModel>,
    discoverer: Discoverer,
    last: Option<(Step, f64)>,
    /// The pitch's lag behind the range (its prior: a walking hand never teaches it).
    lag: crate::track::lag::LagEstimate,
}

impl HazardFinder {
    /// A finder for a sensor with this noise, `cfg.offset_forward_m` ahead of the wrist.
    pub fn new(cfg: DiscoverConfig, noise: crate::track::ObservationNoise) -> Self {
        use crate::track::tuned;
        let model = tuned::ModelKind::KnownAngle;
        let tracker = tuned::tracker(&tuned::Settings {
            model,
            rule: crate::track::DecisionRule::Confirm,
            gate_probability: tuned::default_gate(model, crate::track::DecisionRule::Confirm),
            process_noise: tuned::PLANE_NOISE,
            turn_jerk: tuned::RANGE_ONLY_TURN_JERK,
            offset_forward_m: cfg.offset_forward_m,
            noise,
            pitch_sigma_rad: tuned::PITCH_SIGMA_RAD,
        })
        // Surfaces, not edge cues: a beam back on the last surface starts a new one here, and
        // the pitch is the IMU's (`vcane eval --suite hazards --split tune`: returns cost a point
        // of first hazards right and 4 of quiet floors on the walking traces with pitch, the
        // learned lag 1-3 points of first hazards right standing and on the gait model).
        .for_surfaces();
        HazardFinder { tracker, discoverer: Discoverer::new(cfg), last: None, lag: Default::default() }
    }

    /// Feed one sample; returns the hazards told here.
    pub fn push(&mut self, s: &RangeSample) -> Announcements {
        if s.pitch_rad.is_none() {
            return Announcements::default();
        }
        // The points at the beam's angle at the range's time, the pitch read a few milliseconds
        // before advanced by its lag's prior (`hazdiag tune`: pitch only, the walking traces 41.5
        // to 48.4 % right, the gait model with acceleration 74.2 to 76.1; standing half a point
        // less). The segmentation keeps the pitch as read: advanced there too, it did worse.
        let advanced = &RangeSample { pitch_rad: self.lag.advance(s.t_s, s.pitch_rad).1, ..*s };
        let dz = self.discoverer.displacement_m(s);
        let step = self.tracker.push(&steady_wrist(s, dz, self.discoverer.cfg.offset_forward_m));
        self.last = Some((step, s.t_s));
        self.discoverer.push(advanced, &step)
    }

    /// The wrist's vertical displacement used for the last sample, metres (diagnostics).
    pub fn last_displacement_m(&self) -> f64 {
        self.discoverer.dz_at.map_or(0.0, |d| d.1)
    }

    /// The discoverer (diagnostics).
    pub fn discoverer(&self) -> &Discoverer {
        &self.discoverer
    }

    /// The segmentation's step for the last sample pushed (diagnostics).
    pub fn last_step(&self) -> Option<&Step> {
        self.last.as_ref().map(|(s, _)| s)
    }

    /// The stream ended (see [`Discoverer::finish`]).
    pub fn finish(&mut self) -> Announcements {
        match self.last {
            Some((step, t_s)) => self.discoverer.finish(&step, t_s),
            None => Announcements::default(),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::track::tuned::{self, ModelKind, Settings};
    use crate::track::{DecisionRule, Feature, ObservationNoise};

    const WRIST_M: f64 = 1.0;
    const OFFSET_M: f64 = 0.13;

    /// Range along the beam at `pitch` to a floor (y = 0) with a face at `x_face` of height
    /// `h` (a step up when small, a wall when tall) and a level top beyond it.
    fn range(pitch: f64, x_face: f64, h: f64) -> f64 {
        let (ux, uy) = (libm::cos(pitch), libm::sin(pitch));
        let (sx, sy) = (OFFSET_M * ux, WRIST_M + OFFSET_M * uy);
        if uy < 0.0 {
            let t_top = (h - sy) / uy;
            if sx + t_top * ux >= x_face {
                return t_top;
            }
        }
        let t_face = (x_face - sx) / ux;
        let y_face = sy + t_face * uy;
        if (0.0..=h).contains(&y_face) {
            return t_face;
        }
        -sy / uy
    }

    /// The tuned known-angle tracker for a 5 mm sensor.
    fn tracker() -> crate::track::Tracker<crate::track::AnyModel> {
        tuned::tracker(&Settings {
            model: ModelKind::KnownAngle,
            rule: DecisionRule::Confirm,
            gate_probability: 0.985,
            process_noise: tuned::PLANE_NOISE,
            turn_jerk: tuned::RANGE_ONLY_TURN_JERK,
            offset_forward_m: OFFSET_M,
            noise: ObservationNoise::Constant { sigma_m: 0.005, relative: 0.0 },
            pitch_sigma_rad: tuned::PITCH_SIGMA_RAD,
        })
    }

    /// Sweep from -70 deg to `end_deg` at 30 deg/s, 100 Hz (and back when `back`), and return
    /// every announcement.
    fn sweep(x_face: f64, h: f64, end_deg: f64, back: bool) -> Vec<Hazard> {
        sweep_legs(x_face, h, end_deg, if back { 2 } else { 1 }, 0.01, 0.0)
    }

    /// `legs` sweeps between -70 deg and `end_deg` (out, back, out, ...), 0.3 deg a sample,
    /// `dt_s` apart, over a face `h` high `x_face` ahead, the pitch read `drift_rad_s` too high
    /// for every second since the start (a gyro's bias, integrated).
    fn sweep_legs(
        x_face: f64,
        h: f64,
        end_deg: f64,
        legs: usize,
        dt_s: f64,
        drift_rad_s: f64,
    ) -> Vec<Hazard> {
        let mut t = tracker();
        let mut d = Discoverer::new(DiscoverConfig { offset_forward_m: OFFSET_M, ..DiscoverConfig::DEFAULT });
        let (start, end) = (-70f64.to_radians(), end_deg.to_radians());
        let n = ((end - start).to_degrees() / 0.3) as usize;
        let out_leg: std::vec::Vec<f64> =
            (0..=n).map(|k| start + (end - start) * k as f64 / n as f64).collect();
        let mut pitches = out_leg.clone();
        for leg in 1..legs {
            let next: std::vec::Vec<f64> = if leg % 2 == 1 {
                out_leg.iter().rev().skip(1).copied().collect()
            } else {
                out_leg.iter().skip(1).copied().collect()
            };
            pitches.extend(next);
        }
        let mut out = std::vec::Vec::new();
        let mut last = None;
        for (k, &p) in pitches.iter().enumerate() {
            let t_s = k as f64 * dt_s;
            let s = RangeSample::new(t_s, range(p, x_face, h)).with_pitch(p + drift_rad_s * t_s);
            let step = t.push(&s);
            out.extend(d.push(&s, &step).iter().copied());
            last = Some((step, s.t_s));
        }
        let (step, t_s) = last.unwrap();
        out.extend(d.finish(&step, t_s).iter().copied());
        out
    }

    #[test]
    fn a_step_up_is_told_with_its_height_and_distance_and_again_on_the_way_back() {
        let told = sweep(1.5, 0.15, -10.0, true);
        assert_eq!(told.len(), 2, "{told:?}");
        let h = told[0];
        assert_eq!(h.class, HazardClass::StepUp);
        assert!((h.height_m.unwrap() - 0.15).abs() < 0.02, "{h:?}");
        assert!((h.distance_m - 1.5).abs() < 0.1, "{h:?}");
        assert!(h.decided_t_s - h.t_s < 0.3, "{h:?}");
        assert_eq!(h.sightings, 1);
        // Seen again on the way back: the same hazard, told again with its distance now.
        let again = told[1];
        assert_eq!((again.id, again.class, again.sightings), (h.id, HazardClass::StepUp, 2), "{again:?}");
        assert!((again.distance_m - 1.5).abs() < 0.1 && again.confidence >= h.confidence, "{again:?}");
        assert!(again.t_s > h.decided_t_s, "the edge sample of the second sweep: {again:?}");
    }

    #[test]
    fn a_drifting_pitch_is_levelled_by_the_floor_sweep_after_sweep() {
        // Eight sweeps of 60 deg at 20 deg/s over a 15 cm step 1.5 m ahead, the pitch drifting
        // 0.3 deg/s (7 deg by the end): the floor keeps telling the step's height.
        let told = sweep_legs(1.5, 0.15, -10.0, 8, 0.015, 0.3f64.to_radians());
        let last = told.last().copied().unwrap();
        assert!(told.iter().all(|h| h.class == HazardClass::StepUp), "{told:?}");
        assert!(last.sightings >= 6, "{told:?}");
        assert!((last.height_m.unwrap() - 0.15).abs() < 0.02, "{last:?}");
    }

    #[test]
    fn a_step_swept_slowly_again_and_again_keeps_its_id() {
        // Five sweeps of 60 deg at 10 deg/s: the step is seen about every 6 s.
        let told = sweep_legs(1.5, 0.15, -10.0, 5, 0.03, 0.0);
        assert!(told.len() >= 4, "{told:?}");
        assert!(told.iter().all(|h| h.id == told[0].id && h.class == HazardClass::StepUp), "{told:?}");
        assert!(told.windows(2).all(|w| w[1].sightings == w[0].sightings + 1), "{told:?}");
    }

    #[test]
    fn a_wall_is_a_wall_and_a_bare_floor_is_quiet() {
        let told = sweep(2.0, 3.0, 20.0, false);
        assert_eq!(classes(&told), [HazardClass::Wall], "{told:?}");
        assert!((told[0].distance_m - 2.0).abs() < 0.1);
        assert!(sweep(50.0, 0.0, -10.0, true).is_empty());
    }

    #[test]
    fn a_sweep_ending_on_a_rise_of_a_steps_height_says_unknown() {
        // The beam stops half way up a face 2 m ahead: a step or a wall, it cannot tell.
        let told = sweep(2.0, 3.0, -23.0, false);
        assert_eq!(classes(&told), [HazardClass::Unknown], "{told:?}");
        assert!((told[0].distance_m - 2.0).abs() < 0.1, "{told:?}");
    }

    #[test]
    fn a_step_down_is_told_with_its_depth() {
        // A drop: the floor beyond the edge is 20 cm lower (the wrist seen 20 cm higher).
        let told = sweep_drop(1.6, 0.2);
        assert_eq!(told.len(), 1, "{told:?}");
        assert_eq!(told[0].class, HazardClass::StepDown);
        assert!((told[0].height_m.unwrap() + 0.2).abs() < 0.02, "{:?}", told[0]);
        assert!((told[0].distance_m - 1.6).abs() < 0.1, "{:?}", told[0]);
    }

    #[test]
    fn a_drop_glimpsed_by_two_returns_as_the_sweep_ends_is_a_step_down() {
        // A coarse sweep (2.5 deg a sample) that ends two samples past a 40 cm drop at 1.6 m.
        let ground = [(0.0, 0.0), (1.6, 0.0), (1.6, -0.4), (8.0, -0.4)];
        let told = sweep_ground(&ground, 2.5, 0.0625, -27.5);
        assert_eq!(classes(&told), [HazardClass::StepDown], "{told:?}");
        assert!((told[0].height_m.unwrap() + 0.4).abs() < 0.02, "{:?}", told[0]);
        assert!((told[0].distance_m - 1.6).abs() < 0.25, "{:?}", told[0]);
        // One return past it is no drop yet.
        assert!(sweep_ground(&ground, 2.5, 0.0625, -30.0).is_empty());
    }

    #[test]
    fn a_hidden_edge_lies_between_the_last_floor_and_the_first_beam_past_it() {
        // A camera's coarse sweep (2.5 deg a sample): the floor's last return before a 25 cm
        // drop at 2.2 m falls 10-30 cm short of the edge.
        for x_edge in [2.0, 2.1, 2.2, 2.3] {
            let told = sweep_drop_by(x_edge, 0.25, 2.5, 0.0625);
            assert_eq!(told.len(), 1, "{told:?}");
            assert!((told[0].distance_m - x_edge).abs() < 0.12, "edge {x_edge}: {:?}", told[0]);
        }
    }

    #[test]
    fn a_stair_looked_down_on_is_told_from_the_treads_it_glimpses() {
        // Four 15 cm steps down from 1.6 m, 32 cm treads: from a wrist 1 m up each tread shows
        // past the edge above it for a few centimetres only.
        let mut ground = std::vec![(0.0, 0.0), (1.6, 0.0)];
        for i in 1..=4 {
            let x = 1.6 + 0.32 * (i - 1) as f64;
            ground.push((x, -0.15 * i as f64));
            ground.push((x + 0.32, -0.15 * i as f64));
        }
        ground.push((8.0, -0.6));
        let told = sweep_ground(&ground, 0.3, 0.01, -15.0);
        assert!(!told.is_empty());
        let last = told.iter().rev().find(|h| h.id == told[0].id).unwrap();
        assert_eq!(last.class, HazardClass::StairsDown, "{told:?}");
        // A drop-off as deep, nothing between: one step down.
        let told = sweep_ground(&[(0.0, 0.0), (1.6, 0.0), (1.6, -0.6), (8.0, -0.6)], 0.3, 0.01, -15.0);
        assert_eq!(classes(&told), [HazardClass::StepDown]);
    }

    #[test]
    fn a_stair_looked_down_on_is_counted_from_the_few_treads_a_coarse_sweep_glimpses() {
        // The same stair, swept 1-3 deg a sample from a little farther or nearer: the treads
        // glimpsed (one or a few returns) fix its rise and count, not merely some whole number
        // of rises (20 and 30 cm "rises" fitted too).
        for step_deg in [1.0, 1.5, 2.0, 2.5, 3.0] {
            for shift_m in [0.0, 0.03, 0.06, 0.09] {
                let mut ground = std::vec![(0.0, 0.0), (1.6 + shift_m, 0.0)];
                for i in 1..=4 {
                    let x = 1.6 + shift_m + 0.32 * (i - 1) as f64;
                    ground.push((x, -0.15 * i as f64));
                    ground.push((x + 0.32, -0.15 * i as f64));
                }
                ground.push((8.0, -0.6));
                let told = sweep_ground(&ground, step_deg, 0.0625, -15.0);
                if step_deg == 3.0 && shift_m == 0.09 {
                    // Every tread hidden: one deep step, as the truth would say too.
                    assert_eq!(told[0].class, HazardClass::StepDown, "{told:?}");
                    continue;
                }
                let h = told[0];
                let case = (step_deg, shift_m, told);
                assert_eq!(h.class, HazardClass::StairsDown, "{case:?}");
                assert!((h.height_m.unwrap() + 0.15).abs() < 0.01, "{case:?}");
                assert_eq!(h.steps, Some(4), "{case:?}");
            }
        }
    }

    #[test]
    fn a_tall_face_whose_top_one_last_return_shows_is_an_obstacle() {
        // A 38 cm box at 1.7 m, a camera's coarse sweep (2.5 deg a sample) that ends with one
        // return on its top; the same sweep of a wall stays on the face.
        let final_class = |ground: &[(f64, f64)]| {
            let told = sweep_ground(ground, 2.5, 0.0625, -17.0);
            told.iter().rev().find(|h| h.id == told[0].id).map(|h| h.class)
        };
        let boxed = [(0.0, 0.0), (1.7, 0.0), (1.7, 0.38), (2.0, 0.38), (2.0, 0.0), (8.0, 0.0)];
        assert_eq!(final_class(&boxed), Some(HazardClass::Obstacle));
        let wall = [(0.0, 0.0), (1.7, 0.0), (1.7, 2.5)];
        assert_eq!(final_class(&wall), Some(HazardClass::Wall));
    }

    /// Pitches up from -70 deg to `top_deg` in 1.25 deg steps, then `back` 0.5 deg steps down
    /// (less than a reversal).
    fn up_then_back(top_deg: f64, back: usize) -> std::vec::Vec<f64> {
        let n = ((top_deg + 70.0) / 1.25) as usize;
        let mut pitches: std::vec::Vec<f64> = (0..=n).map(|k| -70.0 + 1.25 * k as f64).collect();
        let top = pitches[n];
        pitches.extend((1..=back).map(|k| top - 0.5 * k as f64));
        pitches
    }

    #[test]
    fn a_wall_the_beam_comes_back_down_to_the_floor_in_front_of_is_still_a_wall() {
        // Up a wall 2.5 m away to half a metre of its face, then back down by less than a
        // reversal to the floor at its foot.
        let ground = [(0.0, 0.0), (2.5, 0.0), (2.5, 3.0)];
        let told = sweep_pitches(&ground, &up_then_back(-12.5, 22), 0.0625, &[]);
        assert_eq!(classes(&told), [HazardClass::Wall], "{told:?}");
    }

    #[test]
    fn a_face_the_sweep_turns_round_on_is_told_as_the_outward_sweep_left_it() {
        // Up 20 cm of a wall 2.5 m away, then a whole sweep back down (30 deg, more than a
        // turn), the first 13 deg of it without a return (the beam meets the floor again only
        // once the turn is known): the face left at the turn is a step or a wall.
        let wall = [(0.0, 0.0), (2.5, 0.0), (2.5, 3.0)];
        let pitches = up_then_back(-17.5, 60);
        let top = pitches.len() - 60;
        let silent: std::vec::Vec<(usize, f64)> = (top..top + 26).map(|k| (k, f64::NAN)).collect();
        let told = sweep_pitches(&wall, &pitches, 0.0625, &silent);
        assert_eq!(classes(&told), [HazardClass::Unknown], "{told:?}");
        assert!((told[0].distance_m - 2.5).abs() < 0.1, "{told:?}");
    }

    #[test]
    fn a_face_the_beam_turns_back_down_short_of_its_top_is_unknown_until_its_top_shows() {
        // Up 20 cm of a wall 2.5 m away (a beam 0.8 m below the wrist there) and back down to
        // the floor in front of it: a step or a wall.
        let wall = [(0.0, 0.0), (2.5, 0.0), (2.5, 3.0)];
        let told = sweep_pitches(&wall, &up_then_back(-17.5, 20), 0.0625, &[]);
        assert_eq!(classes(&told), [HazardClass::Unknown], "{told:?}");
        assert!((told[0].distance_m - 2.5).abs() < 0.1, "{told:?}");
        // The same look at a 20 cm step, then on up over its tread: the step, same hazard.
        let step = [(0.0, 0.0), (2.5, 0.0), (2.5, 0.2), (12.0, 0.2)];
        let mut pitches = up_then_back(-17.5, 20);
        let low = *pitches.last().unwrap();
        pitches.extend((1..=30).map(|k| low + 0.5 * k as f64));
        let told = sweep_pitches(&step, &pitches, 0.0625, &[]);
        assert_eq!(classes(&told), [HazardClass::Unknown, HazardClass::StepUp], "{told:?}");
        assert_eq!(told[0].id, told[1].id, "{told:?}");
    }

    #[test]
    fn a_step_down_the_beam_crosses_out_back_and_out_again_is_one_step() {
        // A 18 cm drop 1.6 m ahead (32 deg down): out past it, back in over it by less than a
        // reversal, and out over it again.
        let ground = [(0.0, 0.0), (1.6, 0.0), (1.6, -0.18), (12.0, -0.18)];
        let mut pitches = up_then_back(-25.0, 20);
        pitches.extend((1..=20).map(|k| -35.0 + 0.5 * k as f64));
        let told = sweep_pitches(&ground, &pitches, 0.0625, &[]);
        assert_eq!(classes(&told), [HazardClass::StepDown], "{told:?}");
    }

    #[test]
    fn a_curb_the_sweep_turns_round_on_at_the_end_of_its_range_is_told() {
        // A 15 cm curb 3.3 m ahead, the sweep turning round 2 deg past where the beam meets it,
        // returns beyond 3.6 m lost (a camera's window): a few returns on the curb's top, then
        // the floor again on the way back, too soon for a level. Told, not taken for a bob.
        let ground = [(0.0, 0.0), (3.3, 0.0), (3.3, 0.15), (12.0, 0.15)];
        let mut pitches: std::vec::Vec<f64> = (0..=28).map(|k| -70.0 + 2.0 * k as f64).collect();
        pitches.extend([-13.0, -12.5, -12.5, -13.0, -14.0, -16.0, -19.0, -23.0, -27.0, -31.0, -35.0]);
        let lost: std::vec::Vec<(usize, f64)> = pitches
            .iter()
            .enumerate()
            .filter(|(_, p)| cast(p.to_radians(), &ground).is_none_or(|r| r > 3.6))
            .map(|(k, _)| (k, f64::NAN))
            .collect();
        let told = sweep_pitches(&ground, &pitches, 1.0 / 15.0, &lost);
        let curb = told.iter().find(|h| (h.distance_m - 3.3).abs() < 0.4);
        assert!(
            curb.is_some_and(|h| matches!(h.class, HazardClass::StepUp | HazardClass::Unknown)),
            "{told:?}"
        );
    }

    #[test]
    fn two_steps_whose_first_tread_two_returns_glimpse_are_a_stair_not_an_obstacle() {
        let ground = [(0.0, 0.0), (1.5, 0.0), (1.5, 0.16), (1.8, 0.16), (1.8, 0.32), (8.0, 0.32)];
        let told = sweep_ground(&ground, 2.0, 0.0625, -12.0);
        assert_eq!(classes(&told), [HazardClass::StairsUp], "{told:?}");
        assert_eq!(told[0].steps, Some(2), "{told:?}");
    }

    #[test]
    fn the_floor_behind_an_obstacle_is_no_step_down() {
        // A 60 cm box 0.8 m deep at 1.5 m, swept finely past its top to the floor behind it.
        let ground = [(0.0, 0.0), (1.5, 0.0), (1.5, 0.6), (2.3, 0.6), (2.3, 0.0), (12.0, 0.0)];
        let told = sweep_ground(&ground, 0.5, 0.0625, -6.0);
        assert_eq!(classes(&told), [HazardClass::Wall, HazardClass::Obstacle], "{told:?}");
        // A real drop past a raised floor is still told.
        let ground = [(0.0, 0.0), (1.5, 0.0), (1.5, 0.15), (2.3, 0.15), (2.3, -0.2), (12.0, -0.2)];
        let told = sweep_ground(&ground, 0.5, 0.0625, -6.0);
        assert!(told.iter().any(|h| h.class == HazardClass::StepDown), "{told:?}");
    }

    #[test]
    fn a_wall_stands_where_the_floor_last_met_it_not_where_a_bump_rose() {
        // A 4 cm rise at 1.2 m (as a bob makes one), the floor again, tilted 4 deg (as a bob
        // tilts it) so that it does not join the floor before, then a wall at 1.75 m.
        let ground =
            [(0.0, 0.0), (1.2, 0.0), (1.25, 0.04), (1.3, 0.04), (1.35, 0.0), (1.75, -0.028), (1.75, 2.5)];
        let told = sweep_ground(&ground, 0.5, 0.0625, -6.0);
        assert_eq!(classes(&told), [HazardClass::Wall], "{told:?}");
        assert!((told[0].distance_m - 1.75).abs() < 0.05, "{told:?}");
    }

    #[test]
    fn steps_stacked_on_the_way_out_are_a_stair_however_short_their_treads_look() {
        // Three 16 cm steps whose treads look 12 cm deep (as a walk foreshortens 30 cm ones).
        let mut ground = std::vec![(0.0, 0.0), (1.5, 0.0)];
        for i in 0..3 {
            let x = 1.5 + 0.12 * i as f64;
            ground.push((x, 0.16 * (i + 1) as f64));
            ground.push((x + 0.12, 0.16 * (i + 1) as f64));
        }
        ground.push((12.0, 0.48));
        let told = sweep_ground(&ground, 0.2, 0.01, -6.0);
        let last = told.iter().rev().find(|h| h.id == told[0].id).unwrap();
        assert_eq!(last.class, HazardClass::StairsUp, "{told:?}");
    }

    #[test]
    fn a_stray_return_well_short_of_the_floor_is_no_face() {
        // A bare floor, swept 2 deg a sample from a wrist 1 m up; at -30 deg one return lies 8 cm
        // short (a bob) and the next, a stray, 1.2 m short: the tracker cuts the floor there.
        let floor = [(0.0, 0.0), (12.0, 0.0)];
        let k = 20; // -70 + 2 * 20 = -30 deg
        let short = |k: usize, by: f64| {
            let p = (-70.0 + 2.0 * k as f64).to_radians();
            (k, cast(p, &floor).unwrap() - by)
        };
        let told = sweep_ground_with(&floor, 2.0, 0.0333, -6.0, &[short(k, 0.08), short(k + 1, 1.2)]);
        assert!(told.is_empty(), "{told:?}");
    }

    #[test]
    fn a_floor_that_rises_gently_is_a_ramp_not_a_step() {
        for (slope_deg, class) in [(6.0, Some(HazardClass::RampUp)), (2.0, None)] {
            let told = gentle_rise(slope_deg);
            assert_eq!(told.first().map(|h| h.class), class, "{slope_deg} deg: {told:?}");
            assert!(told.iter().all(|h| h.class != HazardClass::StepUp), "{slope_deg} deg: {told:?}");
        }
    }

    /// A slope from 1.8 m, 3 m long, swept at 0.2 deg a sample; the segmentation cuts it (a
    /// crease) where it is 4 cm up, as a tracker does when a wobble meets it.
    fn gentle_rise(slope_deg: f64) -> Vec<Hazard> {
        let rise = 3.0 * libm::tan(slope_deg.to_radians());
        let ground = [(0.0, 0.0), (1.8, 0.0), (4.8, rise), (9.0, rise)];
        let mut d = Discoverer::new(DiscoverConfig { offset_forward_m: OFFSET_M, ..DiscoverConfig::DEFAULT });
        let (mut told, mut cut) = (std::vec::Vec::new(), None);
        for k in 0..=280u64 {
            let p = (-70.0 + 0.2 * k as f64).to_radians();
            let mut s = RangeSample::new(k as f64 * 0.01, 0.0).with_pitch(p);
            s.range_m = cast(p, &ground);
            let height = s.range_m.map_or(0.0, |r| WRIST_M + (r + OFFSET_M) * libm::sin(p));
            let status = match cut {
                None if height > 0.04 => {
                    cut = Some(k);
                    Status::Candidate
                }
                Some(c) if c + 1 == k => Status::Decided,
                _ => Status::Tracking,
            };
            let feature = (status == Status::Decided).then(|| Feature {
                index: k - 1,
                decided_index: k,
                t_s: s.t_s - 0.01,
                decided_t_s: s.t_s,
                kind: crate::track::FeatureKind::Crease,
                range_before_m: 0.0,
                range_after_m: 0.0,
                pitch_rad: Some(p),
            });
            let step = Step {
                index: k,
                status,
                predicted_m: None,
                filtered_m: None,
                nis: None,
                feature,
                glitch_index: None,
            };
            told.extend(d.push(&s, &step).iter().copied());
        }
        told
    }

    /// Range along the beam at `pitch` to a ground profile: a polyline of `(x, height)`
    /// corners (heights relative to the floor under the wrist), or `None` past its end.
    fn cast(pitch: f64, ground: &[(f64, f64)]) -> Option<f64> {
        let (ux, uy) = (libm::cos(pitch), libm::sin(pitch));
        let (sx, sy) = (OFFSET_M * ux, WRIST_M + OFFSET_M * uy);
        let mut best: Option<f64> = None;
        for w in ground.windows(2) {
            let ((x0, y0), (x1, y1)) = (w[0], w[1]);
            let (ex, ey) = (x1 - x0, y1 - y0);
            let det = ux * (-ey) - uy * (-ex);
            if libm::fabs(det) < 1e-12 {
                continue;
            }
            let (bx, by) = (x0 - sx, y0 - sy);
            let t = (bx * (-ey) - by * (-ex)) / det;
            let u = (ux * by - uy * bx) / det;
            if t > 0.0 && (0.0..=1.0).contains(&u) && best.is_none_or(|b| t < b) {
                best = Some(t);
            }
        }
        best
    }

    /// The classes told, in order.
    fn classes(told: &[Hazard]) -> Vec<HazardClass> {
        told.iter().map(|h| h.class).collect()
    }

    /// A sweep outward from -70 deg, `step_deg` a sample, over a ground profile.
    fn sweep_ground(ground: &[(f64, f64)], step_deg: f64, dt_s: f64, end_deg: f64) -> Vec<Hazard> {
        sweep_ground_with(ground, step_deg, dt_s, end_deg, &[])
    }

    /// [`sweep_ground`] with the ranges of some samples replaced (`(sample, range)`).
    fn sweep_ground_with(
        ground: &[(f64, f64)],
        step_deg: f64,
        dt_s: f64,
        end_deg: f64,
        replaced: &[(usize, f64)],
    ) -> Vec<Hazard> {
        let n = ((end_deg + 70.0) / step_deg) as usize;
        let pitches: Vec<f64> = (0..=n).map(|k| -70.0 + step_deg * k as f64).collect();
        sweep_pitches(ground, &pitches, dt_s, replaced)
    }

    /// A sweep over a ground profile through these pitches (degrees), `dt_s` apart, the ranges
    /// of some samples replaced; the stream ends after the last.
    fn sweep_pitches(
        ground: &[(f64, f64)],
        pitches_deg: &[f64],
        dt_s: f64,
        replaced: &[(usize, f64)],
    ) -> Vec<Hazard> {
        let mut t = tracker();
        let mut d = Discoverer::new(DiscoverConfig { offset_forward_m: OFFSET_M, ..DiscoverConfig::DEFAULT });
        let mut out = std::vec::Vec::new();
        let mut last = None;
        for (k, p) in pitches_deg.iter().enumerate() {
            let p = p.to_radians();
            let mut s = RangeSample::new(k as f64 * dt_s, 0.0).with_pitch(p);
            s.range_m = replaced.iter().find(|r| r.0 == k).map(|r| r.1).or_else(|| cast(p, ground));
            let step = t.push(&s);
            out.extend(d.push(&s, &step).iter().copied());
            last = Some((step, s.t_s));
        }
        if let Some((step, t_s)) = last {
            out.extend(d.finish(&step, t_s).iter().copied());
        }
        out
    }

    fn sweep_drop(x_edge: f64, depth: f64) -> Vec<Hazard> {
        sweep_drop_by(x_edge, depth, 0.3, 0.01)
    }

    fn sweep_drop_by(x_edge: f64, depth: f64, step_deg: f64, dt_s: f64) -> Vec<Hazard> {
        let mut t = tracker();
        let mut d = Discoverer::new(DiscoverConfig::DEFAULT);
        let mut out = std::vec::Vec::new();
        for k in 0..(60.0 / step_deg) as usize {
            let p = (-70.0 + step_deg * k as f64).to_radians();
            let (ux, uy) = (libm::cos(p), libm::sin(p));
            let (sx, sy) = (OFFSET_M * ux, WRIST_M + OFFSET_M * uy);
            let t_floor = -sy / uy;
            let r = if sx + t_floor * ux <= x_edge { t_floor } else { (-depth - sy) / uy };
            let s = RangeSample::new(k as f64 * dt_s, r).with_pitch(p);
            let step = t.push(&s);
            out.extend(d.push(&s, &step).iter().copied());
        }
        out
    }

    #[test]
    fn settings_are_checked_by_name() {
        assert_eq!(DiscoverConfig::DEFAULT.validate(), Ok(()));
        let bad = DiscoverConfig { min_step_m: f64::NAN, ..DiscoverConfig::DEFAULT };
        assert_eq!(bad.validate(), Err("min_step_m"));
        let bad = DiscoverConfig { wall_rise_m: 0.1, ..DiscoverConfig::DEFAULT };
        assert_eq!(bad.validate(), Err("wall_rise_m"));
    }

    #[test]
    fn class_names_round_trip() {
        for c in HazardClass::ALL {
            assert_eq!(HazardClass::from_name(c.name()), Some(c));
        }
        assert_eq!(HazardClass::from_name("curb"), None);
    }
}
