//! Hand motion: the device pivots about a horizontal wrist axis, with the sensor's optical
//! centre offset from that axis, following a pitch trajectory with optional speed variation,
//! hand tremor and slow forward walking.
//!
//! Every quantity is a continuous, deterministic function of time (the random parts are drawn
//! once, from the seed, as phases and frequencies), so the ground truth can locate the exact
//! instant the beam crosses an edge by bisection.

use crate::error::SimError;
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::f64::consts::TAU;

use crate::gait::Gait;
use crate::ground::{FEET_BEHIND_WRIST_M, WalkedGround};

/// The shape of the pitch trajectory.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Trajectory {
    /// One constant-rate upward pivot from the start pitch to the end pitch (the paper's case).
    Up,
    /// Up to the end pitch, then back down to the start pitch (the paper's Figure 7).
    UpDown,
    /// Repeated cane-like up-and-down sweeps.
    Sweeps {
        /// Number of full up-and-down cycles.
        count: u32,
    },
}

impl Trajectory {
    /// Parse `up`, `up-down` or `sweeps:N`.
    pub fn parse(text: &str) -> Result<Trajectory, SimError> {
        Self::parse_text(text).map_err(|m| SimError::invalid("trajectory", m))
    }

    fn parse_text(text: &str) -> Result<Trajectory, String> {
        match text {
            "up" => Ok(Trajectory::Up),
            "up-down" | "updown" => Ok(Trajectory::UpDown),
            _ => {
                if let Some(n) = text.strip_prefix("sweeps:").or(text.strip_prefix("sweeps")) {
                    let n = if n.is_empty() { "3" } else { n };
                    let count: u32 =
                        n.parse().map_err(|_| format!("sweep count {n:?} is not a whole number"))?;
                    if count == 0 || count > 1000 {
                        return Err(format!("sweep count {count} must be 1..=1000"));
                    }
                    Ok(Trajectory::Sweeps { count })
                } else {
                    Err(format!("unknown trajectory {text:?}: use up, up-down or sweeps:N"))
                }
            }
        }
    }

    /// Number of one-way legs between the start and end pitch.
    pub fn legs(self) -> u32 {
        match self {
            Trajectory::Up => 1,
            Trajectory::UpDown => 2,
            Trajectory::Sweeps { count } => 2 * count,
        }
    }
}

/// Where the hand is and how the device sits in it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Hand {
    /// Horizontal position of the wrist axis at t = 0, metres.
    pub wrist_x_m: f64,
    /// Height of the wrist axis, metres.
    pub wrist_height_m: f64,
    /// Sensor optical centre ahead of the wrist axis, along the beam, metres.
    pub offset_forward_m: f64,
    /// Sensor optical centre above the beam line through the wrist axis, metres.
    pub offset_up_m: f64,
    /// Forward walking speed, metres per second.
    pub walk_speed_m_s: f64,
}

/// Everything that defines a simulated pivot.
#[derive(Clone, Debug, PartialEq)]
pub struct MotionConfig {
    /// The hand.
    pub hand: Hand,
    /// The trajectory shape.
    pub trajectory: Trajectory,
    /// Lower pitch of the sweep, radians (positive up).
    pub pitch_start_rad: f64,
    /// Upper pitch of the sweep, radians.
    pub pitch_end_rad: f64,
    /// Mean angular speed, radians per second.
    pub omega_rad_s: f64,
    /// Relative variation of angular speed within a sweep (0.2 = +-20%), 0..1.
    pub speed_variation: f64,
    /// Period of that variation, seconds.
    pub speed_variation_period_s: f64,
    /// RMS amplitude of hand tremor in pitch, radians.
    pub tremor_rms_rad: f64,
    /// Tremor frequency band, hertz (each component is drawn from it).
    pub tremor_band_hz: (f64, f64),
    /// The walking gait on top of the sweep (bob, surge, pitch wobble).
    pub gait: Gait,
    /// Seed of the random phases and frequencies.
    pub seed: u64,
}

impl MotionConfig {
    /// A steady upward pivot about the sensor itself: the paper's ideal case.
    pub fn ideal(wrist_height_m: f64, pitch_start_rad: f64, pitch_end_rad: f64, omega_rad_s: f64) -> Self {
        MotionConfig {
            hand: Hand {
                wrist_x_m: 0.0,
                wrist_height_m,
                offset_forward_m: 0.0,
                offset_up_m: 0.0,
                walk_speed_m_s: 0.0,
            },
            trajectory: Trajectory::Up,
            pitch_start_rad,
            pitch_end_rad,
            omega_rad_s,
            speed_variation: 0.0,
            speed_variation_period_s: 1.0,
            tremor_rms_rad: 0.0,
            tremor_band_hz: (8.0, 12.0),
            gait: Gait::None,
            seed: 0,
        }
    }

    /// An ideal pivot (about the sensor itself, steady) over the pitch range a scene suggests.
    pub fn for_scene(scene: &crate::Scene, omega_rad_s: f64, trajectory: Trajectory) -> Self {
        let d = scene.device;
        let mut cfg = MotionConfig::ideal(
            d.wrist_height_m,
            d.pitch_start_deg.to_radians(),
            d.pitch_end_deg.to_radians(),
            omega_rad_s,
        );
        cfg.hand.wrist_x_m = d.wrist_x_m;
        cfg.trajectory = trajectory;
        cfg
    }

    /// Check the ranges of every field.
    pub fn validate(&self) -> Result<(), SimError> {
        self.check().map_err(|m| SimError::invalid("motion", m))
    }

    fn check(&self) -> Result<(), String> {
        let deg_s = self.omega_rad_s.to_degrees();
        if !(2.0 - 1e-9..=120.0 + 1e-9).contains(&deg_s) {
            return Err(format!("angular speed {deg_s:.3} deg/s is outside 2..=120 deg/s"));
        }
        if !(self.pitch_end_rad > self.pitch_start_rad) {
            return Err(format!(
                "end pitch {:.2} deg must be above start pitch {:.2} deg",
                self.pitch_end_rad.to_degrees(),
                self.pitch_start_rad.to_degrees()
            ));
        }
        for (n, v) in [("start pitch", self.pitch_start_rad), ("end pitch", self.pitch_end_rad)] {
            if !(-std::f64::consts::FRAC_PI_2 - 1e-9..=std::f64::consts::FRAC_PI_2 + 1e-9).contains(&v) {
                return Err(format!("{n} {:.2} deg is outside -90..=90 deg", v.to_degrees()));
            }
        }
        if !(0.0..0.9).contains(&self.speed_variation) {
            return Err(format!("speed variation {} must be in 0..0.9", self.speed_variation));
        }
        if !(self.speed_variation_period_s > 0.0) {
            return Err("speed variation period must be positive".into());
        }
        if !(self.tremor_rms_rad >= 0.0 && self.tremor_rms_rad < 0.1) {
            return Err(format!("tremor {} rad must be in 0..0.1", self.tremor_rms_rad));
        }
        let h = self.hand;
        for (n, v) in [
            ("wrist x", h.wrist_x_m),
            ("wrist height", h.wrist_height_m),
            ("forward offset", h.offset_forward_m),
            ("up offset", h.offset_up_m),
            ("walking speed", h.walk_speed_m_s),
        ] {
            if !v.is_finite() {
                return Err(format!("{n} must be finite"));
            }
        }
        Ok(())
    }
}

/// Share of a leg over which the speed ramps to zero at a turnaround.
const EASE: f64 = 0.15;

/// Integral over a leg (progress 0..=1) of its speed profile: speed 1 in the middle, ramping
/// linearly to 0 over the first and/or last `EASE` of the leg.
fn eased_integral(u: f64, ease_in: bool, ease_out: bool) -> f64 {
    let mut v = u;
    if ease_in && u < EASE {
        v = u * u / (2.0 * EASE);
    } else if ease_in {
        v -= EASE / 2.0;
    }
    if ease_out && u > 1.0 - EASE {
        let r = 1.0 - u;
        v -= (EASE - r) * (EASE - r) / (2.0 * EASE);
    }
    v
}

/// How far a leg of unit progress gets with the eased speed profile.
fn eased_len(ease_in: bool, ease_out: bool) -> f64 {
    eased_integral(1.0, ease_in, ease_out)
}

/// Position along a leg, 0..=1, for progress `u` in 0..=1 (see [`eased_integral`]).
fn eased(u: f64, ease_in: bool, ease_out: bool) -> f64 {
    eased_integral(u.clamp(0.0, 1.0), ease_in, ease_out) / eased_len(ease_in, ease_out)
}

/// The pose of the sensor at one instant.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Pose {
    /// Position of the sensor's optical centre `[x, y]`, metres.
    pub origin: [f64; 2],
    /// True pitch of the beam, radians (positive up).
    pub pitch_rad: f64,
}

/// A motion ready to be sampled: the configuration plus its drawn random parts.
#[derive(Clone, Debug)]
pub struct Motion {
    cfg: MotionConfig,
    speed_phase: f64,
    tremor: [(f64, f64, f64); 2], // (amplitude rad, frequency Hz, phase)
    duration_s: f64,
    /// The ground the walker's body follows, and the body's height on it at t = 0; `None`: the
    /// wrist keeps its height whatever it walks over (the scene keeps its hazards ahead).
    ground: Option<(WalkedGround, f64)>,
}

impl Motion {
    /// Draw the random parts and work out the duration.
    pub fn new(cfg: MotionConfig) -> Result<Motion, SimError> {
        cfg.validate()?;
        let mut rng = ChaCha8Rng::seed_from_u64(cfg.seed ^ 0x6d6f_7469_6f6e);
        let speed_phase = if cfg.speed_variation > 0.0 { rng.random::<f64>() * TAU } else { 0.0 };
        // Two components whose RMS adds up to the configured RMS.
        let a = cfg.tremor_rms_rad; // each sinusoid has RMS a/sqrt(2); two of them give a
        let (lo, hi) = cfg.tremor_band_hz;
        let mut tremor = [(0.0, 0.0, 0.0); 2];
        for c in &mut tremor {
            *c = (a, lo + (hi - lo) * rng.random::<f64>(), rng.random::<f64>() * TAU);
        }
        let mut m = Motion { cfg, speed_phase, tremor, duration_s: 0.0, ground: None };
        let total = m.path_length_rad();
        // progress(t) is monotone: bisect for the time at which the whole path is covered.
        let (mut lo, mut hi) = (0.0, 2.0 * total / m.cfg.omega_rad_s + 1.0);
        for _ in 0..200 {
            let mid = 0.5 * (lo + hi);
            if m.progress_rad(mid) < total { lo = mid } else { hi = mid }
        }
        m.duration_s = hi;
        Ok(m)
    }

    /// The same motion, its walker's body going up and down with the ground under the feet
    /// (a curb stepped onto lifts the wrist by its height over a stride). Refused when the walk
    /// reaches a face too high to step onto.
    pub fn on_ground(mut self, ground: WalkedGround) -> Result<Motion, SimError> {
        let (start, end) = (self.feet_x_m(0.0), self.feet_x_m(self.duration_s));
        ground.check_walk(start.min(end), start.max(end))?;
        let h0 = ground.body_height_m(start);
        self.ground = Some((ground, h0));
        Ok(self)
    }

    /// Where the walker's feet are at `t_s`, metres.
    fn feet_x_m(&self, t_s: f64) -> f64 {
        let h = self.cfg.hand;
        h.wrist_x_m + h.walk_speed_m_s * t_s - FEET_BEHIND_WRIST_M
    }

    /// The configuration.
    pub fn config(&self) -> &MotionConfig {
        &self.cfg
    }

    /// How long the whole trajectory takes, seconds.
    pub fn duration_s(&self) -> f64 {
        self.duration_s
    }

    /// Progress (angle at the nominal speed) needed for the whole trajectory: the span of each
    /// leg, longer for legs eased into or out of a turnaround.
    fn path_length_rad(&self) -> f64 {
        let span = self.cfg.pitch_end_rad - self.cfg.pitch_start_rad;
        (0..self.cfg.trajectory.legs())
            .map(|leg| {
                let (a, b) = self.eases(leg);
                span / eased_len(a, b)
            })
            .sum()
    }

    /// Angle travelled since t = 0 without tremor: the integral of
    /// `omega (1 + a sin(2 pi t / T + phase))`.
    fn progress_rad(&self, t_s: f64) -> f64 {
        let c = &self.cfg;
        let w = TAU / c.speed_variation_period_s;
        let var = c.speed_variation / w * ((self.speed_phase).cos() - (w * t_s + self.speed_phase).cos());
        c.omega_rad_s * (t_s + var)
    }

    /// Pitch along the trajectory at time `t_s`, without tremor.
    pub fn nominal_pitch_rad(&self, t_s: f64) -> f64 {
        let c = &self.cfg;
        let span = c.pitch_end_rad - c.pitch_start_rad;
        let mut s = self.progress_rad(t_s.clamp(0.0, self.duration_s)).clamp(0.0, self.path_length_rad());
        let legs = c.trajectory.legs();
        for leg in 0..legs {
            let (ease_in, ease_out) = self.eases(leg);
            let len = span / eased_len(ease_in, ease_out);
            if s <= len || leg + 1 == legs {
                // A hand slows into a reversal and speeds up out of it: the ends of legs that
                // meet a turnaround are eased (the speed in the middle stays omega).
                let along = span * eased(s / len, ease_in, ease_out);
                return if leg % 2 == 0 { c.pitch_start_rad + along } else { c.pitch_end_rad - along };
            }
            s -= len;
        }
        c.pitch_start_rad
    }

    /// Whether leg `leg` starts and ends at a turnaround.
    fn eases(&self, leg: u32) -> (bool, bool) {
        (leg > 0, leg + 1 < self.cfg.trajectory.legs())
    }

    /// The sensor's pose at time `t_s`.
    pub fn pose(&self, t_s: f64) -> Pose {
        let gait = self.cfg.gait.offset(t_s);
        let mut pitch = self.nominal_pitch_rad(t_s) + gait.pitch_rad;
        for (a, f, ph) in self.tremor {
            pitch += a * (TAU * f * t_s + ph).sin();
        }
        let h = self.cfg.hand;
        let (s, c) = pitch.sin_cos();
        let climbed = self.ground.as_ref().map_or(0.0, |(g, h0)| g.body_height_m(self.feet_x_m(t_s)) - h0);
        let wrist =
            [h.wrist_x_m + h.walk_speed_m_s * t_s + gait.forward_m, h.wrist_height_m + gait.up_m + climbed];
        Pose {
            origin: [
                wrist[0] + h.offset_forward_m * c - h.offset_up_m * s,
                wrist[1] + h.offset_forward_m * s + h.offset_up_m * c,
            ],
            pitch_rad: pitch,
        }
    }
}

impl Motion {
    /// Linear acceleration of the optical centre at `t_s`, world frame `[forward, up]`, m/s^2
    /// (what a fusion IMU on the device reports, gravity removed): a central second difference
    /// of the smooth pose, kept within the motion (the pose stops at its ends, and a difference
    /// across an end would read the sweep's start as a jolt).
    pub fn accel_m_s2(&self, t_s: f64) -> [f64; 2] {
        const H: f64 = 2e-3;
        let t_s = t_s.clamp(H, (self.duration_s - H).max(H));
        let (a, b, c) = (self.pose(t_s - H).origin, self.pose(t_s).origin, self.pose(t_s + H).origin);
        [(a[0] - 2.0 * b[0] + c[0]) / (H * H), (a[1] - 2.0 * b[1] + c[1]) / (H * H)]
    }

    /// Mean linear acceleration of the optical centre over the `span_s` before `t_s`, world
    /// frame `[forward, up]`, m/s^2: the velocity's change over it divided by it, what a range
    /// sample carries (`vcane_core::RangeSample::accel_m_s2`: the IMU's readings since the last
    /// sample averaged). Within the motion, as [`Motion::accel_m_s2`].
    pub fn mean_accel_m_s2(&self, t_s: f64, span_s: f64) -> [f64; 2] {
        const H: f64 = 2e-3;
        let t_s = t_s.clamp(H, (self.duration_s - H).max(H));
        let from = (t_s - span_s).max(H);
        if t_s - from < H {
            return self.accel_m_s2(t_s);
        }
        let v = |t: f64| {
            let (a, b) = (self.pose(t - H).origin, self.pose(t + H).origin);
            [(b[0] - a[0]) / (2.0 * H), (b[1] - a[1]) / (2.0 * H)]
        };
        let (v0, v1) = (v(from), v(t_s));
        [(v1[0] - v0[0]) / (t_s - from), (v1[1] - v0[1]) / (t_s - from)]
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn steady_pivot_has_the_expected_duration_and_pitch() {
        let m = Motion::new(MotionConfig::ideal(1.0, -1.0, -0.2, 0.2)).unwrap();
        assert!((m.duration_s() - 4.0).abs() < 1e-9);
        assert!((m.pose(1.0).pitch_rad - (-0.8)).abs() < 1e-12);
        assert_eq!(m.pose(1.0).origin, [0.0, 1.0]);
    }

    #[test]
    fn up_down_returns_and_speed_variation_keeps_the_span() {
        let mut cfg = MotionConfig::ideal(1.0, -1.0, -0.2, 0.2);
        cfg.trajectory = Trajectory::UpDown;
        cfg.speed_variation = 0.2;
        cfg.seed = 3;
        let m = Motion::new(cfg).unwrap();
        let end = m.pose(m.duration_s()).pitch_rad;
        assert!((end - (-1.0)).abs() < 1e-6, "{end}");
        let peak =
            (0..1000).map(|i| m.pose(i as f64 * m.duration_s() / 999.0).pitch_rad).fold(f64::MIN, f64::max);
        assert!((peak - (-0.2)).abs() < 2e-3, "{peak}");
        // Speed varies by about +-20 %.
        let rates: Vec<f64> = (1..400)
            .map(|i| {
                let t = i as f64 * 0.01;
                (m.pose(t + 1e-4).pitch_rad - m.pose(t).pitch_rad).abs() / 1e-4
            })
            .collect();
        let max = rates.iter().cloned().fold(0.0, f64::max);
        assert!(max > 0.2 * 1.15 && max < 0.2 * 1.21, "{max}");
    }

    #[test]
    fn turnarounds_are_smooth() {
        assert_eq!(eased(0.0, true, true), 0.0);
        assert!((eased(1.0, true, true) - 1.0).abs() < 1e-12);
        assert_eq!(eased(0.3, false, false), 0.3);
        // Speed near the turnaround tends to zero, and the curve is monotone.
        let d = |u: f64| (eased(u + 1e-6, true, true) - eased(u, true, true)) / 1e-6;
        assert!(d(0.999) < 0.02 && d(0.001) < 0.02 && d(0.5) > 1.0);
        // In a full up-down motion the middle of each leg still runs at omega.
        let mut cfg = MotionConfig::ideal(1.0, -1.0, -0.2, 0.2);
        cfg.trajectory = Trajectory::UpDown;
        let m = Motion::new(cfg).unwrap();
        let rate = (m.pose(1.0 + 1e-4).pitch_rad - m.pose(1.0).pitch_rad) / 1e-4;
        assert!((rate - 0.2).abs() < 1e-6, "{rate}");
        assert!((m.pose(m.duration_s()).pitch_rad + 1.0).abs() < 1e-6);
        let mut last = 0.0;
        for i in 0..=1000 {
            let v = eased(i as f64 / 1000.0, true, true);
            assert!(v >= last);
            last = v;
        }
    }

    #[test]
    fn wrist_offset_moves_the_sensor() {
        let mut cfg = MotionConfig::ideal(1.0, -1.0, -0.2, 0.2);
        cfg.hand.offset_forward_m = 0.1;
        let m = Motion::new(cfg).unwrap();
        let p = m.pose(0.0);
        assert!((p.origin[0] - 0.1 * (-1.0f64).cos()).abs() < 1e-12);
        assert!((p.origin[1] - (1.0 + 0.1 * (-1.0f64).sin())).abs() < 1e-12);
    }

    /// A steady sweep with a 2 Hz bob of 3 cm peak (nothing else of a gait).
    fn bobbing(walk_speed_m_s: f64) -> MotionConfig {
        let mut cfg = MotionConfig::ideal(1.0, -1.0, -0.2, 0.2);
        cfg.hand.walk_speed_m_s = walk_speed_m_s;
        cfg.gait = Gait::Parametric(crate::gait::GaitParams {
            step_hz: 2.0,
            vertical_peak_m: 0.03,
            harmonic: 0.0,
            surge_peak_m: 0.0,
            pitch_rms_rad: 0.0,
            phases: [0.0; 4],
        });
        cfg
    }

    #[test]
    fn a_walking_wrist_bobs_and_its_acceleration_is_the_bob_s() {
        let m = Motion::new(bobbing(1.0)).unwrap();
        // At t = 1/8 s the bob is at its peak: 3 cm up, accelerating down at A w^2.
        let t = 0.125;
        let p = m.pose(t);
        let flat = Motion::new(MotionConfig::ideal(1.0, -1.0, -0.2, 0.2)).unwrap().pose(t);
        assert!((p.origin[1] - flat.origin[1] - 0.03).abs() < 1e-9);
        assert!((p.origin[0] - flat.origin[0] - 0.125).abs() < 1e-9);
        let w = TAU * 2.0;
        let a = m.accel_m_s2(t);
        let rot = Motion::new(MotionConfig::ideal(1.0, -1.0, -0.2, 0.2)).unwrap().accel_m_s2(t);
        assert!((a[1] - rot[1] + 0.03 * w * w).abs() < 1e-3, "{a:?}");
    }

    #[test]
    fn a_walker_stepping_onto_a_curb_is_lifted_by_it_and_the_accelerometer_feels_it() {
        let scene = crate::Scene::from_toml(
            "name = \"c\"\nstart = [-3.0, 0.0]\n[[segment]]\nkind = \"floor\"\nto = [1.5, 0.0]\n\
             [[segment]]\nkind = \"curb\"\nto = [1.5, 0.15]\n[[segment]]\nkind = \"floor\"\nto = [9.0, 0.15]\n",
            "test",
        )
        .unwrap();
        let mut cfg = MotionConfig::ideal(1.0, -1.0, -0.2, 0.2);
        cfg.hand.walk_speed_m_s = 1.0;
        let flat = Motion::new(cfg.clone()).unwrap();
        let m = Motion::new(cfg).unwrap().on_ground(crate::WalkedGround::of_scene(&scene)).unwrap();
        let end = m.duration_s();
        assert!((m.pose(0.0).origin[1] - flat.pose(0.0).origin[1]).abs() < 1e-12);
        assert!((m.pose(end).origin[1] - flat.pose(end).origin[1] - 0.15).abs() < 1e-9);
        // The feet (35 cm behind the wrist) reach the curb at t = 1.85 s: half-way up there.
        let t = 1.5 + crate::ground::FEET_BEHIND_WRIST_M;
        assert!((m.pose(t).origin[1] - flat.pose(t).origin[1] - 0.075).abs() < 1e-9);
        // The vertical acceleration beyond the flat walk's integrates twice to the rise.
        let dt = 1e-3;
        let (mut v, mut z) = (0.0, 0.0);
        for i in 0..(end / dt) as usize {
            let t = i as f64 * dt;
            v += (m.accel_m_s2(t)[1] - flat.accel_m_s2(t)[1]) * dt;
            z += v * dt;
        }
        assert!((z - 0.15).abs() < 0.01 && v.abs() < 0.01, "z {z} v {v}");
    }

    #[test]
    fn the_acceleration_at_the_ends_of_a_sweep_has_no_jolt() {
        // A sensor 15 cm ahead of the wrist swept at 0.4 rad/s: its acceleration is the
        // centripetal 0.15 * 0.4^2 = 0.024 m/s^2 throughout, also at the first and last sample
        // (a difference across an end would read the start from rest as a 15 m/s^2 jolt).
        let mut cfg = MotionConfig::ideal(1.0, -1.0, -0.2, 0.4);
        cfg.hand.offset_forward_m = 0.15;
        let m = Motion::new(cfg).unwrap();
        for t in [0.0, 0.5, m.duration_s()] {
            let a = m.accel_m_s2(t);
            let norm = (a[0] * a[0] + a[1] * a[1]).sqrt();
            assert!((norm - 0.024).abs() < 1e-3, "{t}: {a:?}");
        }
    }

    #[test]
    fn the_mean_acceleration_over_a_frame_is_the_speed_change_over_it() {
        // A 2 Hz bob of 3 cm: over a 1/15 s frame the mean of -A w^2 cos(w t) is exact, and
        // where the bob's acceleration crosses zero it differs from the reading at the frame's
        // end by nearly 2 m/s^2.
        let m = Motion::new(bobbing(0.0)).unwrap();
        let flat = Motion::new(MotionConfig::ideal(1.0, -1.0, -0.2, 0.2)).unwrap();
        let (w, t, span) = (TAU * 2.0, 0.25, 1.0 / 15.0);
        let bob = |m: &Motion| m.mean_accel_m_s2(t, span)[1];
        let up = bob(&m) - bob(&flat);
        // The gait model's bob is `A cos(w t + phase)` about the wrist: its phase from its peak.
        let peak_t = 0.125;
        let exact = -0.03 * w * ((w * (t - peak_t)).sin() - (w * (t - span - peak_t)).sin()) / span;
        assert!((up - exact).abs() < 2e-3, "{up} against {exact}");
        assert!((m.accel_m_s2(t)[1] - flat.accel_m_s2(t)[1] - up).abs() > 1.5);
        // Too short a span is the reading itself.
        assert_eq!(m.mean_accel_m_s2(t, 0.0), m.accel_m_s2(t));
    }

    #[test]
    fn bad_configs_are_rejected() {
        assert!(Motion::new(MotionConfig::ideal(1.0, -1.0, -0.2, 0.01)).is_err());
        assert!(Motion::new(MotionConfig::ideal(1.0, -0.2, -1.0, 0.2)).is_err());
        assert!(Trajectory::parse("zigzag").is_err());
        assert_eq!(Trajectory::parse("sweeps:4"), Ok(Trajectory::Sweeps { count: 4 }));
    }
}
