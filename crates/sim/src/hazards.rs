//! The hazards a scene holds (its ground truth for environment discovery), and which of them a
//! simulated sweep brings into view.
//!
//! Classes follow the discoverer's definitions ([`vcane_core::discover`]), read off the
//! polyline's geometry rather than its surface labels: a vertical rise or fall between two
//! levels is a step (a rise taller than [`MAX_STEP_M`] is an obstacle when the sweep sees its
//! top, a wall otherwise); two or more steps of the same sign with treads of at most
//! [`MAX_STAIR_RUN_M`] are stairs; a sloped surface is a ramp.

use serde::Serialize;
use vcane_core::discover::{DiscoverConfig, HazardClass};

use crate::profile::Profile;
use crate::scene::Scene;

/// A rise taller than this is no step (shared with the discoverer's definition).
pub const MAX_STEP_M: f64 = DiscoverConfig::DEFAULT.max_step_m;
/// The longest tread of a stair, metres.
pub const MAX_STAIR_RUN_M: f64 = DiscoverConfig::DEFAULT.max_stair_run_m;
/// A hazard is in view once the beam reaches it within this of the sensor (the cane's working
/// range), metres.
pub const MAX_DISTANCE_M: f64 = DiscoverConfig::DEFAULT.max_distance_m;
/// A segment sloped less than this is level, radians.
const LEVEL_RAD: f64 = 1.0 * std::f64::consts::PI / 180.0;
/// A segment sloped more than this is vertical (a face), radians.
const FACE_RAD: f64 = 60.0 * std::f64::consts::PI / 180.0;

/// A hazard of a scene.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct TrueHazard {
    /// What it is (an obstacle becomes a wall in [`seen_hazards`] when its top stays unseen).
    #[serde(serialize_with = "class_name")]
    pub class: HazardClass,
    /// Horizontal position of its edge in the scene, metres.
    pub edge_x_m: f64,
    /// Signed height (steps: one rise; obstacles, walls: the face's height), metres.
    pub height_m: Option<f64>,
    /// Slope of a ramp, radians, up positive.
    pub slope_rad: Option<f64>,
    /// Steps of a stair.
    pub steps: Option<u32>,
    /// Mean tread of a stair, metres.
    pub run_m: Option<f64>,
    /// First segment of the hazard (its face, or the ramp).
    pub first_segment: usize,
    /// The segment after the hazard (a stair's landing, the floor after a ramp).
    pub end_segment: usize,
    /// For a face: the segment of its top (an obstacle's top), when there is one.
    pub top_segment: Option<usize>,
}

fn class_name<S: serde::Serializer>(c: &HazardClass, s: S) -> Result<S::Ok, S::Error> {
    s.serialize_str(c.name())
}

#[derive(Clone, Copy, PartialEq)]
enum Shape {
    Level,
    Slope(f64),
    Face(f64),
}

fn shape(scene: &Scene, i: usize) -> Shape {
    let s = &scene.segments[i];
    let a = s.direction_rad();
    if a.abs() < LEVEL_RAD {
        Shape::Level
    } else if a.abs() > FACE_RAD {
        Shape::Face(s.to[1] - s.from[1])
    } else {
        Shape::Slope(a)
    }
}

/// One step: a run of faces of one sign between levels.
struct Rise {
    /// The segment after the faces.
    next: usize,
    x_m: f64,
    height_m: f64,
}

/// Consecutive faces of one sign from segment `i`.
fn rise_at(scene: &Scene, i: usize) -> Option<Rise> {
    let Shape::Face(h0) = shape(scene, i) else { return None };
    let mut h = 0.0;
    let mut j = i;
    while j < scene.segments.len() {
        match shape(scene, j) {
            Shape::Face(dh) if dh * h0 > 0.0 => h += dh,
            _ => break,
        }
        j += 1;
    }
    Some(Rise { next: j, x_m: scene.segments[i].from[0], height_m: h })
}

/// The scene's hazards in order along the ground.
pub fn scene_hazards(scene: &Scene) -> Vec<TrueHazard> {
    let mut out = Vec::new();
    let n = scene.segments.len();
    let mut i = 0;
    while i < n {
        match shape(scene, i) {
            Shape::Level => i += 1,
            Shape::Slope(a) => {
                let mut j = i + 1;
                while j < n && matches!(shape(scene, j), Shape::Slope(b) if b * a > 0.0) {
                    j += 1;
                }
                let s = &scene.segments[i];
                out.push(TrueHazard {
                    class: if a > 0.0 { HazardClass::RampUp } else { HazardClass::RampDown },
                    edge_x_m: s.from[0],
                    height_m: Some(scene.segments[j - 1].to[1] - s.from[1]),
                    slope_rad: Some(a),
                    steps: None,
                    run_m: None,
                    first_segment: i,
                    end_segment: j,
                    top_segment: None,
                });
                i = j;
            }
            Shape::Face(_) => {
                let Some(r) = rise_at(scene, i) else { break };
                let top = (r.next < n).then_some(r.next);
                if r.height_m > MAX_STEP_M {
                    out.push(TrueHazard {
                        class: if top.is_some() { HazardClass::Obstacle } else { HazardClass::Wall },
                        edge_x_m: r.x_m,
                        height_m: Some(r.height_m),
                        slope_rad: None,
                        steps: None,
                        run_m: None,
                        first_segment: i,
                        end_segment: r.next,
                        top_segment: top,
                    });
                    // The obstacle's far side (its top, then a fall) is part of it.
                    i = r.next;
                    let level_top = i + 1 < n && shape(scene, i) == Shape::Level;
                    let back = if level_top { rise_at(scene, i + 1) } else { None };
                    if let Some(back) = back.filter(|b| b.height_m < 0.0) {
                        i = back.next;
                    }
                    continue;
                }
                // Stairs: more steps of a similar rise after short level treads.
                let (mut steps, mut run_sum, mut j) = (1u32, 0.0, r.next);
                while j + 1 < n && shape(scene, j) == Shape::Level {
                    let tread = &scene.segments[j];
                    let run = tread.to[0] - tread.from[0];
                    match rise_at(scene, j + 1) {
                        Some(next)
                            if run <= MAX_STAIR_RUN_M
                                && next.height_m * r.height_m > 0.0
                                && (next.height_m - r.height_m).abs() <= 0.35 * r.height_m.abs() =>
                        {
                            steps += 1;
                            run_sum += run;
                            j = next.next;
                        }
                        _ => break,
                    }
                }
                let up = r.height_m > 0.0;
                let class = match (steps > 1, up) {
                    (false, true) => HazardClass::StepUp,
                    (false, false) => HazardClass::StepDown,
                    (true, true) => HazardClass::StairsUp,
                    (true, false) => HazardClass::StairsDown,
                };
                out.push(TrueHazard {
                    class,
                    edge_x_m: r.x_m,
                    height_m: Some(r.height_m),
                    slope_rad: None,
                    steps: (steps > 1).then_some(steps),
                    run_m: (steps > 1).then(|| run_sum / (steps - 1) as f64),
                    first_segment: i,
                    end_segment: j,
                    top_segment: top,
                });
                i = j;
            }
        }
    }
    out
}

/// A hazard the sweep brought into view.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct SeenHazard {
    /// The hazard, its class as the sweep could know it (an obstacle whose top stayed out of
    /// view is a wall).
    pub hazard: TrueHazard,
    /// First sample whose beam reached the hazard (its edge or beyond).
    pub reach_index: usize,
    /// Its time, seconds.
    pub reach_t_s: f64,
}

/// The hazards a simulated sweep of `scene` reached, in the order it reached them, classed as
/// the sweep could tell them: an obstacle whose top stayed out of view is a wall, a stair of
/// which the beam met one level only (looking down it, the edges hide the treads) is one deep
/// step. A hazard is reached by the first return on its first segment or beyond while its edge
/// is within [`MAX_DISTANCE_M`] of the sensor; the sweep must also have seen the ground before
/// it (else nothing tells where it starts).
pub fn seen_hazards(scene: &Scene, profile: &Profile) -> Vec<SeenHazard> {
    let hit = |s: &crate::profile::SimSample| s.true_range_m.and(s.segment);
    let mut out: Vec<SeenHazard> = Vec::new();
    for h in scene_hazards(scene) {
        let before = profile.samples.iter().any(|s| hit(s).is_some_and(|g| g < h.first_segment));
        let near = |s: &crate::profile::SimSample| h.edge_x_m - s.origin[0] <= MAX_DISTANCE_M;
        let Some(first) =
            profile.samples.iter().find(|s| hit(s).is_some_and(|g| g >= h.first_segment) && near(s))
        else {
            continue;
        };
        if !before {
            continue;
        }
        let mut hazard = h.clone();
        if matches!(h.class, HazardClass::StairsUp | HazardClass::StairsDown) {
            // Looking down a stair the edges hide the treads: a stair of which the beam met one
            // level only looks like one deep step, and is one for what the sweep can tell.
            let levels = (h.first_segment..=h.end_segment.min(scene.segments.len() - 1))
                .filter(|&g| shape(scene, g) == Shape::Level)
                .filter(|&g| profile.samples.iter().any(|s| hit(s) == Some(g)))
                .count();
            if levels < 2 {
                let up = h.class == HazardClass::StairsUp;
                hazard.class = if up { HazardClass::StepUp } else { HazardClass::StepDown };
                hazard.height_m = Some(
                    scene.segments[h.end_segment.min(scene.segments.len() - 1)].from[1]
                        - scene.segments[h.first_segment].from[1],
                );
                hazard.steps = None;
                hazard.run_m = None;
            }
        }
        let top = h.top_segment.unwrap_or(usize::MAX);
        let top_seen = profile.samples.iter().any(|s| hit(s).is_some_and(|g| g >= top));
        if h.class == HazardClass::Obstacle && !top_seen {
            hazard.class = HazardClass::Wall;
        }
        if matches!(hazard.class, HazardClass::StepUp | HazardClass::Wall) && !top_seen {
            // A face whose top stayed out of view, seen no higher than a step's rise: a step
            // or a wall, which the sweep cannot tell apart.
            let faces = h.first_segment..top.min(h.end_segment);
            let foot_m = scene.segments[h.first_segment].from[1];
            let seen_m = profile
                .samples
                .iter()
                .filter(|s| hit(s).is_some_and(|g| faces.contains(&g)))
                .filter_map(|s| s.true_range_m.map(|r| s.origin[1] + r * s.true_pitch_rad.sin() - foot_m))
                .fold(0.0, f64::max);
            if seen_m <= MAX_STEP_M {
                hazard.class = HazardClass::Unknown;
            }
        }
        out.push(SeenHazard { hazard, reach_index: first.index, reach_t_s: first.t_s });
    }
    out.sort_by_key(|s| s.reach_index);
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::SimSample;
    use crate::library;

    fn classes(name: &str) -> Vec<(&'static str, f64)> {
        scene_hazards(&library::builtin(name).unwrap()).iter().map(|h| (h.class.name(), h.edge_x_m)).collect()
    }

    #[test]
    fn builtin_scenes_know_their_hazards() {
        assert_eq!(classes("wall"), [("wall", 2.0)]);
        assert_eq!(classes("step-up"), [("step_up", 1.5)]);
        assert_eq!(classes("curb-down"), [("step_down", 1.8)]);
        assert_eq!(classes("stairs-up"), [("stairs_up", 1.5)]);
        assert_eq!(classes("stairs-down"), [("stairs_down", 1.5)]);
        assert_eq!(classes("ramp"), [("ramp_up", 1.2)]);
        assert_eq!(classes("obstacle"), [("obstacle", 1.8)]);
        assert_eq!(classes("walk-curb-stairs"), [("step_up", 4.0), ("stairs_up", 8.0)]);
        let s = &scene_hazards(&library::builtin("stairs-up").unwrap())[0];
        assert_eq!(s.steps, Some(5));
        assert!((s.run_m.unwrap() - 0.28).abs() < 1e-9);
        assert!((s.height_m.unwrap() - 0.17).abs() < 1e-9);
    }

    /// A profile of returns from a sensor 1 m above the floor at x = 0 on the given
    /// (segment, x, z) points.
    fn looks(points: &[(usize, f64, f64)]) -> Profile {
        let samples = points
            .iter()
            .enumerate()
            .map(|(i, &(segment, x, z))| {
                let (dx, dz) = (x, z - 1.0);
                let range = dx.hypot(dz);
                SimSample {
                    index: i,
                    t_s: i as f64 * 0.05,
                    true_pitch_rad: dz.atan2(dx),
                    origin: [0.0, 1.0],
                    true_range_m: Some(range),
                    segment: Some(segment),
                    incidence_rad: Some(0.5),
                    measured: vcane_core::RangeSample::new(i as f64 * 0.05, range),
                }
            })
            .collect();
        Profile { samples, transitions: Vec::new() }
    }

    fn seen_classes(name: &str, points: &[(usize, f64, f64)]) -> Vec<&'static str> {
        let scene = library::builtin(name).unwrap();
        seen_hazards(&scene, &looks(points)).iter().map(|h| h.hazard.class.name()).collect()
    }

    #[test]
    fn a_face_seen_no_higher_than_a_step_without_its_top_is_unknown() {
        let floor = [(0, 1.0, 0.0), (0, 1.5, 0.0)];
        // The wall 2 m ahead, seen 20 cm up: a step or a wall.
        let low = [&floor[..], &[(1, 2.0, 0.05), (1, 2.0, 0.2)]].concat();
        assert_eq!(seen_classes("wall", &low), ["unknown"]);
        // Seen 50 cm up: taller than any step.
        let high = [&low[..], &[(1, 2.0, 0.5)]].concat();
        assert_eq!(seen_classes("wall", &high), ["wall"]);
        // The 18 cm step's riser alone, then its tread.
        let riser = [(0, 1.0, 0.0), (1, 1.5, 0.1)];
        assert_eq!(seen_classes("step-up", &riser), ["unknown"]);
        let tread = [&riser[..], &[(2, 1.8, 0.18)]].concat();
        assert_eq!(seen_classes("step-up", &tread), ["step_up"]);
    }
}
