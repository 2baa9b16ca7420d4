//! Range profiles: sample a motion in a scene, apply sensor noise, and work out the ground truth
//! (every sample at which the beam moves onto another surface, and how).

use crate::error::SimError;
use serde::Serialize;
use vcane_core::RangeSample;

use crate::motion::{Motion, Pose};
use crate::noise::{Noise, NoiseConfig};
use crate::raycast::{Hit, cast};
use crate::scene::Scene;

/// How the profile is sampled and what counts as a return.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SamplingConfig {
    /// Sample rate, hertz (10 ..= 1000).
    pub rate_hz: f64,
    /// No return beyond this range, metres.
    pub max_range_m: f64,
    /// No return when the beam meets the surface further than this from its normal, radians.
    pub max_incidence_rad: f64,
}

impl Default for SamplingConfig {
    fn default() -> Self {
        SamplingConfig { rate_hz: 15.0, max_range_m: 8.0, max_incidence_rad: 85f64.to_radians() }
    }
}

impl SamplingConfig {
    /// Check the ranges of every field.
    pub fn validate(&self) -> Result<(), SimError> {
        self.check().map_err(|m| SimError::invalid("sampling", m))
    }

    fn check(&self) -> Result<(), String> {
        if !(10.0..=1000.0).contains(&self.rate_hz) {
            return Err(format!("sample rate {} Hz is outside 10..=1000 Hz", self.rate_hz));
        }
        if !(self.max_range_m > 0.2 && self.max_range_m <= 100.0) {
            return Err(format!("maximum range {} m is outside 0.2..=100 m", self.max_range_m));
        }
        if !(self.max_incidence_rad > 0.0 && self.max_incidence_rad < std::f64::consts::FRAC_PI_2) {
            return Err("maximum incidence must be between 0 and 90 deg".into());
        }
        Ok(())
    }
}

/// The kind of a true transition.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum TransitionKind {
    /// Range jumps to a nearer surface (e.g. a drop-off's edge seen on a downward pivot).
    JumpNearer,
    /// Range jumps to a farther surface (the edge of a drop-off or step down).
    JumpFarther,
    /// Range is continuous, slope changes (the foot or top of a riser, a wall's foot, a ramp).
    Crease,
    /// The return is lost (beyond range, grazing, or nothing there).
    Lost,
    /// A return appears again.
    Regained,
}

/// One true transition between consecutive samples `index - 1` and `index`.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Transition {
    /// First sample on the new surface.
    pub index: usize,
    /// Its time, seconds.
    pub t_s: f64,
    /// What happens to the range.
    pub kind: TransitionKind,
    /// Segment hit before, if there was a return.
    pub from_segment: Option<usize>,
    /// Segment hit after, if there is a return.
    pub to_segment: Option<usize>,
    /// Range just before the edge, metres.
    pub range_before_m: Option<f64>,
    /// Range just after the edge, metres.
    pub range_after_m: Option<f64>,
    /// For creases, the change of surface direction, radians (0 for jumps).
    pub crease_angle_rad: f64,
    /// Whether this is a hazard a detector must report: every jump, and creases of 15 deg or
    /// more (the gentle creases of a ramp are not).
    pub hazard: bool,
    /// Surfaces crossed between the two samples without being sampled.
    pub skipped: usize,
}

/// One simulated sample with its truth.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct SimSample {
    /// Sample index.
    pub index: usize,
    /// Time, seconds.
    pub t_s: f64,
    /// True pitch, radians.
    pub true_pitch_rad: f64,
    /// True sensor position `[x, y]`, metres.
    pub origin: [f64; 2],
    /// True range, `None` when there is no return.
    pub true_range_m: Option<f64>,
    /// Segment the beam meets (even when it is too far or too grazing for a return).
    pub segment: Option<usize>,
    /// Incidence angle at the hit, radians.
    pub incidence_rad: Option<f64>,
    /// What the sensor reports.
    #[serde(skip)]
    pub measured: RangeSample,
}

/// A simulated range profile with its ground truth.
#[derive(Clone, Debug, PartialEq)]
pub struct Profile {
    /// Samples in time order.
    pub samples: Vec<SimSample>,
    /// True transitions in index order.
    pub transitions: Vec<Transition>,
}

impl Profile {
    /// The measured samples, as every downstream tool reads them.
    pub fn measured(&self) -> Vec<RangeSample> {
        self.samples.iter().map(|s| s.measured).collect()
    }
}

/// Relative range gap below which the two sides of an edge count as continuous (a crease).
const CONTINUITY_REL: f64 = 1e-4;
/// Creases sharper than this are hazards.
pub const HAZARD_CREASE_RAD: f64 = 15.0 * std::f64::consts::PI / 180.0;
/// Creases gentler than this are not transitions at all (collinear surfaces).
const MIN_CREASE_RAD: f64 = 0.5 * std::f64::consts::PI / 180.0;

/// What the beam sees at one pose: the hit and whether it is a return.
fn look(scene: &Scene, pose: Pose, cfg: &SamplingConfig) -> (Option<Hit>, Option<f64>) {
    let hit = cast(scene, pose.origin, pose.pitch_rad);
    let ret = hit
        .filter(|h| h.range_m <= cfg.max_range_m && h.incidence_rad <= cfg.max_incidence_rad)
        .map(|h| h.range_m);
    (hit, ret)
}

/// The visible state: which segment returns the beam (None for no return).
fn state(scene: &Scene, motion: &Motion, cfg: &SamplingConfig, t: f64) -> (Option<usize>, Option<f64>) {
    let (hit, ret) = look(scene, motion.pose(t), cfg);
    (ret.and(hit.map(|h| h.segment)), ret)
}

/// A switch of visible state at an instant between two sample times, located by bisection.
struct Switch {
    before: (Option<usize>, Option<f64>),
    after: (Option<usize>, Option<f64>),
}

fn find_switches(scene: &Scene, motion: &Motion, cfg: &SamplingConfig, t0: f64, t1: f64) -> Vec<Switch> {
    const PARTS: usize = 8;
    let mut out = Vec::new();
    let mut prev_t = t0;
    let mut prev = state(scene, motion, cfg, t0);
    for k in 1..=PARTS {
        let t = t0 + (t1 - t0) * k as f64 / PARTS as f64;
        let cur = state(scene, motion, cfg, t);
        if cur.0 != prev.0 {
            let (mut lo, mut hi) = (prev_t, t);
            let (mut slo, mut shi) = (prev, cur);
            for _ in 0..60 {
                let mid = 0.5 * (lo + hi);
                let s = state(scene, motion, cfg, mid);
                if s.0 == slo.0 {
                    lo = mid;
                    slo = s;
                } else {
                    hi = mid;
                    shi = s;
                }
            }
            out.push(Switch { before: slo, after: shi });
        }
        prev_t = t;
        prev = cur;
    }
    out
}

fn crease_angle(scene: &Scene, a: usize, b: usize) -> f64 {
    let mut d = scene.segments[b].direction_rad() - scene.segments[a].direction_rad();
    while d > std::f64::consts::PI {
        d -= std::f64::consts::TAU;
    }
    while d < -std::f64::consts::PI {
        d += std::f64::consts::TAU;
    }
    d.abs()
}

/// Classify what happened between two samples from the switches found there.
fn classify(
    scene: &Scene,
    index: usize,
    t_s: f64,
    from: Option<usize>,
    to: Option<usize>,
    switches: &[Switch],
) -> Option<Transition> {
    let first = switches.first()?;
    let last = switches.last()?;
    let (kind, angle) = match (from, to) {
        (None, None) => return None,
        (Some(_), None) => (TransitionKind::Lost, 0.0),
        (None, Some(_)) => (TransitionKind::Regained, 0.0),
        (Some(_), Some(_)) => {
            // The largest discontinuity decides; with none, it is a crease.
            let mut jump: Option<f64> = None;
            let mut angle: f64 = 0.0;
            for s in switches {
                match (s.before, s.after) {
                    ((Some(a), Some(ra)), (Some(b), Some(rb))) => {
                        let gap = rb - ra;
                        if gap.abs() > CONTINUITY_REL * ra.max(rb) {
                            if jump.is_none_or(|j| gap.abs() > j.abs()) {
                                jump = Some(gap);
                            }
                        } else {
                            angle = angle.max(crease_angle(scene, a, b));
                        }
                    }
                    _ => {
                        // A no-return gap inside the interval: compare the returns around it.
                    }
                }
            }
            if jump.is_none() && switches.len() > 1 {
                let (ra, rb) = (first.before.1, last.after.1);
                if let (Some(ra), Some(rb)) = (ra, rb)
                    && (rb - ra).abs() > CONTINUITY_REL * ra.max(rb)
                {
                    jump = Some(rb - ra);
                }
            }
            match jump {
                Some(g) if g < 0.0 => (TransitionKind::JumpNearer, 0.0),
                Some(_) => (TransitionKind::JumpFarther, 0.0),
                None if angle < MIN_CREASE_RAD => return None,
                None => (TransitionKind::Crease, angle),
            }
        }
    };
    let hazard = match kind {
        TransitionKind::JumpNearer | TransitionKind::JumpFarther => true,
        TransitionKind::Crease => angle >= HAZARD_CREASE_RAD,
        _ => false,
    };
    Some(Transition {
        index,
        t_s,
        kind,
        from_segment: from,
        to_segment: to,
        range_before_m: first.before.1,
        range_after_m: last.after.1,
        crease_angle_rad: angle,
        hazard,
        skipped: switches.len().saturating_sub(1),
    })
}

/// Simulate a profile: sample `motion` in `scene` at `cfg.rate_hz`, add `noise`.
///
/// Fails with a message when the configuration is out of bounds or the sensor would be inside
/// the ground at any sample.
pub fn simulate(
    scene: &Scene,
    motion: &Motion,
    cfg: &SamplingConfig,
    noise: &NoiseConfig,
) -> Result<Profile, SimError> {
    cfg.validate()?;
    noise.validate()?;
    let n = (motion.duration_s() * cfg.rate_hz).floor() as usize + 1;
    let mut rng = Noise::new(*noise, cfg.max_range_m);
    let mut samples = Vec::with_capacity(n);
    let mut transitions = Vec::new();
    let mut prev: Option<(f64, Option<usize>)> = None;
    for index in 0..n {
        let t_s = index as f64 / cfg.rate_hz;
        let pose = motion.pose(t_s);
        scene.check_free_space(pose.origin).map_err(|source| SimError::Geometry { t_s, source })?;
        let (hit, ret) = look(scene, pose, cfg);
        let seg = ret.and(hit.map(|h| h.segment));
        if let Some((pt, pseg)) = prev
            && pseg != seg
        {
            let sw = find_switches(scene, motion, cfg, pt, t_s);
            if let Some(tr) = classify(scene, index, t_s, pseg, seg, &sw) {
                transitions.push(tr);
            }
        }
        prev = Some((t_s, seg));
        let range_m = rng.range(ret);
        // The IMU's readings paired with this sample were taken `lag_s` earlier; its
        // acceleration is their mean since the last sample.
        let t_imu = t_s - noise.pitch.lag_s;
        let pitch = rng.pitch(t_s, motion.pose(t_imu).pitch_rad);
        let accel_m_s2 = if noise.accel.is_some() {
            rng.accel(motion.mean_accel_m_s2(t_imu, 1.0 / cfg.rate_hz))
        } else {
            None
        };
        samples.push(SimSample {
            index,
            t_s,
            true_pitch_rad: pose.pitch_rad,
            origin: pose.origin,
            true_range_m: ret,
            segment: hit.map(|h| h.segment),
            incidence_rad: hit.map(|h| h.incidence_rad),
            measured: RangeSample { t_s, range_m, pitch_rad: Some(pitch), accel_m_s2 },
        });
    }
    Ok(Profile { samples, transitions })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::library;
    use crate::motion::{MotionConfig, Trajectory};
    use vcane_core::plane::{predict_eq8, predict_eq9};

    fn run(scene: &str, cfg: MotionConfig, rate: f64) -> (Scene, Profile) {
        let scene = library::builtin(scene).unwrap();
        let m = Motion::new(cfg).unwrap();
        let s = SamplingConfig { rate_hz: rate, ..Default::default() };
        let p = simulate(&scene, &m, &s, &NoiseConfig::EXACT).unwrap();
        (scene, p)
    }

    #[test]
    fn wall_seen_from_the_pivot_is_l_over_cos() {
        let cfg = MotionConfig::ideal(1.0, -20f64.to_radians(), 20f64.to_radians(), 0.2);
        let (scene, p) = run("wall", cfg, 50.0);
        let l = scene.segments.iter().find(|s| s.kind.name() == "wall").unwrap().from[0];
        for s in &p.samples {
            let th = s.true_pitch_rad;
            let r = s.true_range_m.unwrap();
            assert!((r - l / th.cos()).abs() < 1e-12 * r, "t = {}", s.t_s);
        }
    }

    /// Residual of Eq (8) and Eq (9) on the floor of the wall scene.
    fn plane_residuals(offset_forward_m: f64) -> (f64, f64) {
        // 45 deg/s at 15 Hz: 3 deg a sample.
        let omega = 45f64.to_radians();
        let mut cfg = MotionConfig::ideal(1.0, -60f64.to_radians(), -35f64.to_radians(), omega);
        cfg.hand.offset_forward_m = offset_forward_m;
        let (_, p) = run("wall", cfg, 15.0);
        let gamma = omega / 15.0;
        let d: Vec<f64> = p.samples.iter().map(|s| s.true_range_m.unwrap()).collect();
        let (mut e8, mut e9) = (0.0f64, 0.0f64);
        for w in d.windows(4) {
            e8 = e8.max((predict_eq8(w[1], w[2], gamma).unwrap() - w[3]).abs());
            e9 = e9.max((predict_eq9(w[0], w[1], w[2]).unwrap() - w[3]).abs());
        }
        (e8, e9)
    }

    #[test]
    fn eq8_and_eq9_hold_about_the_optical_centre_and_fail_with_a_wrist_offset() {
        let (e8, e9) = plane_residuals(0.0);
        assert!(e8 < 1e-12 && e9 < 1e-12, "{e8} {e9}");
        let (e8, e9) = plane_residuals(0.12);
        // With the sensor 12 cm ahead of the wrist the identities are off by about a millimetre
        // at 3 deg a sample: a third of the camera's noise at 1 m.
        assert!(e8 > 3e-4 && e9 > 1e-4, "{e8} {e9}");
    }

    #[test]
    fn truth_lands_on_the_right_indices() {
        // Every built-in scene: each transition's index is the first sample on the new surface.
        for name in library::names() {
            let scene = library::builtin(name).unwrap();
            let m =
                Motion::new(MotionConfig::for_scene(&scene, 10f64.to_radians(), Trajectory::UpDown)).unwrap();
            let p = simulate(&scene, &m, &SamplingConfig::default(), &NoiseConfig::EXACT).unwrap();
            assert!(!p.transitions.is_empty() || name == "wall-near", "{name} has no transitions");
            for t in &p.transitions {
                let before = &p.samples[t.index - 1];
                let after = &p.samples[t.index];
                let seg = |s: &SimSample| s.true_range_m.and(s.segment);
                assert_eq!(seg(before), t.from_segment, "{name} {t:?}");
                assert_eq!(seg(after), t.to_segment, "{name} {t:?}");
                if let (Some(ra), Some(rb)) = (before.true_range_m, after.true_range_m) {
                    match t.kind {
                        TransitionKind::JumpFarther => assert!(rb > ra, "{name} {t:?}"),
                        TransitionKind::JumpNearer => assert!(rb < ra, "{name} {t:?}"),
                        _ => {}
                    }
                }
            }
            // Between transitions the visible surface does not change.
            let mut last = p.samples[0].true_range_m.and(p.samples[0].segment);
            for s in &p.samples[1..] {
                let cur = s.true_range_m.and(s.segment);
                if cur != last {
                    let listed = p.transitions.iter().any(|t| t.index == s.index);
                    let collinear = matches!((last, cur), (Some(a), Some(b))
                        if crease_angle(&scene, a, b) < MIN_CREASE_RAD);
                    assert!(listed || collinear, "{name}: unlisted change at {}", s.index);
                }
                last = cur;
            }
        }
    }

    #[test]
    fn curb_and_dropoff_have_the_expected_kinds() {
        let kinds = |name: &str, traj: Trajectory| {
            let scene = library::builtin(name).unwrap();
            let m = Motion::new(MotionConfig::for_scene(&scene, 7f64.to_radians(), traj)).unwrap();
            let p = simulate(&scene, &m, &SamplingConfig::default(), &NoiseConfig::EXACT).unwrap();
            p.transitions.iter().filter(|t| t.hazard).map(|t| t.kind).collect::<Vec<_>>()
        };
        use TransitionKind::*;
        assert_eq!(kinds("curb-up", Trajectory::Up), vec![Crease, Crease]);
        assert_eq!(kinds("curb-down", Trajectory::Up), vec![JumpFarther]);
        assert_eq!(kinds("curb-down", Trajectory::UpDown), vec![JumpFarther, JumpNearer]);
        assert_eq!(kinds("wall", Trajectory::Up), vec![Crease]);
        assert!(kinds("ramp", Trajectory::Up).is_empty(), "ramp creases are gentle");
    }

    #[test]
    fn sensor_inside_the_floor_is_rejected() {
        let scene = library::builtin("curb-up").unwrap();
        let m = Motion::new(MotionConfig::ideal(-0.5, -1.0, -0.2, 0.2)).unwrap();
        let e =
            simulate(&scene, &m, &SamplingConfig::default(), &NoiseConfig::EXACT).unwrap_err().to_string();
        assert!(e.contains("inside the ground"), "{e}");
    }
}
