//! The moving-pivot model: the pointing angle is known for every sample (a gyro or a fusion IMU)
//! and the device moves while its owner walks, so a surface is a fixed line in the world, not a
//! fixed line in the pivot's frame.
//!
//! A surface in the sweep's vertical plane is `n . p = rho`, with unit normal
//! `n = (cos psi, sin psi)` pointing from the device towards the surface and `rho` the distance
//! of the tracked point from it. Pitch is world-referenced, so a walking device changes only
//! `rho`: `d rho / dt = w = -n . v`, with `v` the tracked point's velocity. The beam
//! `u = (cos theta, sin theta)` from a sensor `a` ahead of the tracked point along the beam
//! measures `h = rho / cos(theta - psi) - a` (the known-angle model's `h(theta)` in polar form).
//!
//! Two kinds of motion knowledge (one model, [`Motion`]):
//! - [`Motion::Accel`]: the samples carry the optical centre's world-frame linear acceleration
//!   (`RangeSample::accel_m_s2`), so the tracked point is the optical centre itself (`a = 0`):
//!   `dw/dt = -n . acc + beta`, where `beta` (a state) absorbs the accelerometer's bias along the
//!   normal. The floor fixes the height, the accelerometer how it moves between samples.
//! - [`Motion::Gait`]: pitch only. The tracked point is the wrist; its motion along the normal is
//!   a random acceleration of the gait's size (smooth and band-limited: a bob is followed, a jump
//!   is not), and the fourth state is the sensor's forward offset `a` from the wrist, learned
//!   online and carried from one track to the next.
//!
//! The state is `[psi, rho, w, c]` (`c` = `beta` or `a`); everything is fixed-size.

use nalgebra::{Matrix4, Vector4};

use super::{PlaneModel, Prediction};
use crate::gait::GaitDetector;

/// What the model knows about the device's motion.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Motion {
    /// Pitch and the optical centre's acceleration.
    Accel,
    /// Pitch only; the wrist's motion follows the gait's dynamics.
    Gait,
}

/// Tuning of the moving-pivot model.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct MovingConfig {
    /// Which motion knowledge the model uses.
    pub motion: Motion,
    /// Spectral density of the unmodelled acceleration along the normal, m^2/s^3: the gait
    /// itself for [`Motion::Gait`], the accelerometer's errors (noise, misalignment in time) for
    /// [`Motion::Accel`] (also used for a sample that lacks its acceleration).
    pub accel_density_m2_s3: f64,
    /// The same for a sample without acceleration in [`Motion::Accel`].
    pub gait_density_m2_s3: f64,
    /// [`Motion::Accel`]: more unmodelled acceleration when the acceleration along the normal
    /// changes much between two samples, `gain * (a1 - a0)^2 * dt` m^2/s^3 (a gait's jolts
    /// between the frames of a camera are not linear in time).
    pub accel_change_gain: f64,
    /// Random walk of the surface's direction per square root of radian swept (0 = a perfect
    /// plane).
    pub plane_noise: f64,
    /// Noise of the pitch readings, radians.
    pub pitch_sigma_rad: f64,
    /// Forward walking speed while no wall has shown it, m/s: its mean (a person standing or
    /// walking at up to 1.5 m/s, never backwards) and standard deviation.
    pub forward_speed_prior_m_s: (f64, f64),
    /// Standard deviation of a new surface's direction about the nearest axis (a floor or a wall),
    /// radians: the built world is mostly level and plumb. 0 disables the prior.
    pub axis_prior_sigma_rad: f64,
    /// Standard deviation of the vertical speed between tracks, m/s: the bob's, for
    /// [`Motion::Gait`]; what integrating the accelerometer leaves, for [`Motion::Accel`].
    pub vertical_speed_sigma_m_s: f64,
    /// The same before anything is known of the speed (the first samples of a run), m/s: the
    /// bob's; it falls to `vertical_speed_sigma_m_s` as the accelerometer's integral forgets its
    /// unknown start.
    pub first_vertical_speed_sigma_m_s: f64,
    /// Prior of the sensor's forward offset from the wrist ([`Motion::Gait`]), metres, and its
    /// standard deviation.
    pub offset_prior_m: (f64, f64),
    /// Standard deviation of the accelerometer's bias along a new normal ([`Motion::Accel`]),
    /// m/s^2.
    pub bias_sigma_m_s2: f64,
}

/// The last prediction, kept for its correction.
#[derive(Clone, Copy, Debug, PartialEq)]
struct Pending {
    x: Vector4<f64>,
    p: Matrix4<f64>,
    grad: Vector4<f64>,
    h: f64,
    theta: f64,
    /// The prediction's variance.
    var: f64,
}

/// EKF on `[psi, rho, w, c]` (see the module doc).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct MovingPivot {
    cfg: MovingConfig,
    x: Vector4<f64>,
    p: Matrix4<f64>,
    ready: bool,
    /// First initialisation sample: pitch, range, variance, time.
    first: Option<(f64, f64, f64, f64)>,
    /// Time of the committed state, seconds.
    t_s: f64,
    /// Pitch of the last committed sample.
    last_theta: f64,
    /// The sample announced by `at_sample`: its time and acceleration.
    next: (f64, Option<[f64; 2]>),
    /// The acceleration at the committed state's time.
    last_accel: Option<[f64; 2]>,
    pending: Option<Pending>,
    /// The carried fourth state (offset or bias) and its variance.
    carried: (f64, f64),
    /// The tracked point's world velocity between tracks.
    vel: Velocity,
    /// The start check of a new track (see [`StartCheck`]).
    check: Option<StartCheck>,
    /// Factor on the unmodelled acceleration's density, set by a bank from its innovations.
    density_gain: f64,
}

/// The start check's two more floors move this many sigmas of the vertical speed faster and
/// slower than the velocity observer says.
const SPEED_SPREAD_SIGMAS: f64 = 1.5;
/// ...when the vertical speed is known no better than this, m/s: a walking hand's (0.1 with the
/// accelerometer, 0.35 without, more in the first second of a run), not a still one's (0.05;
/// its check keeps the floor and the wall, and the bank keeps its speed).
const SPREAD_MIN_SIGMA_M_S: f64 = 0.08;
/// Readings of a new track over which its start is checked.
const CHECK_SAMPLES: usize = 6;
/// A start-check hypothesis this much less likely than the track is dropped, nats.
const HOPELESS_NATS: f64 = 20.0;

/// A hypothesis of the start check: a state, its covariance and the log-likelihood of the
/// readings since the start under it.
type Hypothesis = (Vector4<f64>, Matrix4<f64>, f64);

/// The check of a new track's start: two readings close together fix a surface's direction
/// poorly (a reading 3 sigma off turns a floor into a 30-degree slope), and on a steady sweep a
/// wrong direction and a wrong vertical speed explain the readings that follow equally well, so
/// a wrong start stays wrong. Beside the track, hypotheses started from the start's second
/// reading alone follow the track's first readings: a floor and a wall (within the axis prior,
/// at the velocity observer's speed), and two more floors at [`SPEED_SPREAD_SIGMAS`] of the
/// vertical speed faster and slower (a walk's bob reaches 1 m/s at moments, beyond what the
/// observer allows before it knows the speed); whenever one has predicted them better
/// (log-likelihood) than the track, the track takes its state.
#[derive(Clone, Copy, Debug, PartialEq)]
struct StartCheck {
    hypotheses: [Option<Hypothesis>; 4],
    /// Readings followed so far.
    n: usize,
    /// Log-likelihood of those readings under the track.
    ll: f64,
}

/// The tracked point's world velocity `[forward, up]` as known between tracks.
///
/// Forward: the walking speed's prior, or what the last wall showed, forgotten over a few
/// seconds. Vertical, two estimates: the accelerometer's integral leaked towards zero (the
/// ground is level on average; its error is bounded but it starts from an unknown speed), and,
/// after a track on a floor ends, that track's speed carried on by the accelerometer (exact at
/// first, its error growing with the bias and noise integrated since). The more certain one is
/// used.
#[derive(Clone, Copy, Debug, PartialEq)]
struct Velocity {
    v: [f64; 2],
    sigma: [f64; 2],
    t_s: Option<f64>,
    /// How much of the unknown speed at the first sample the leaked integral still holds.
    unknown: f64,
    /// The last time step and its two decays (the vertical leak, the forward memory): samples
    /// mostly come at one rate, so the exponentials are computed once.
    decay: (f64, f64, f64),
    /// The leaked integral of the vertical acceleration, m/s.
    leaked_m_s: f64,
    /// A floor track's vertical speed carried on: speed (m/s), its variance at the hand-over
    /// (m^2/s^2) and the time since, seconds.
    anchored: Option<(f64, f64, f64)>,
}

/// Longest time between two samples over which the acceleration is integrated, seconds (the
/// slowest camera's frame period with room for a dropped frame); after a longer gap the speed
/// is unknown again.
const MAX_INTEGRATION_GAP_S: f64 = 0.25;
/// Time constant of the vertical velocity's leak towards zero, seconds (well below the gait's
/// 1.6-2.2 Hz, so a bob is integrated almost unchanged).
const VERTICAL_LEAK_S: f64 = 1.0;
/// Time constant over which a forward speed learned from a wall is forgotten, seconds.
const FORWARD_MEMORY_S: f64 = 3.0;
/// Smallest uncertainty of a forward speed learned from a wall, m/s (the walking speed varies).
const LEARNED_SPEED_SIGMA_M_S: f64 = 0.1;
/// Smallest uncertainty of a vertical speed handed over by a floor track, m/s.
const LEARNED_VERTICAL_SIGMA_M_S: f64 = 0.01;

impl Velocity {
    fn new(cfg: &MovingConfig) -> Self {
        Velocity {
            v: [cfg.forward_speed_prior_m_s.0, 0.0],
            sigma: [cfg.forward_speed_prior_m_s.1, cfg.vertical_speed_sigma_m_s],
            t_s: None,
            unknown: 1.0,
            decay: (0.0, 1.0, 1.0),
            leaked_m_s: 0.0,
            anchored: None,
        }
    }

    fn advance(&mut self, t_s: f64, accel: Option<[f64; 2]>, cfg: &MovingConfig) {
        // Samples fed again after a restart are older than the last one: nothing to integrate.
        if self.t_s.is_some_and(|t| t_s <= t) {
            return;
        }
        let gap = self.t_s.map_or(0.0, |t| t_s - t);
        self.t_s = Some(t_s);
        // Only the vertical part is integrated: the forward part of the accelerometer carries the
        // surge (a centimetre) and its bias, which would wander without bound; the walking speed
        // itself only a wall shows.
        // The sample's acceleration is the mean since the last one: the speed's change exactly.
        let up = match (cfg.motion, accel) {
            (Motion::Accel, Some(a)) => a[1],
            _ => 0.0,
        };
        if gap > MAX_INTEGRATION_GAP_S {
            // No acceleration for a while (a stalled sensor): the vertical speed is unknown
            // again, and a learned forward one has faded as over any other time.
            self.leaked_m_s = 0.0;
            self.unknown = 1.0;
            self.anchored = None;
            let (mean, sigma) = cfg.forward_speed_prior_m_s;
            let k = libm::exp(-gap / FORWARD_MEMORY_S);
            self.v[0] = mean + (self.v[0] - mean) * k;
            self.sigma[0] = sigma - (sigma - self.sigma[0]) * k;
        }
        let dt = if gap > MAX_INTEGRATION_GAP_S { 0.0 } else { gap };
        if dt != self.decay.0 {
            self.decay = (dt, libm::exp(-dt / VERTICAL_LEAK_S), libm::exp(-dt / FORWARD_MEMORY_S));
        }
        let (_, leak, forget) = self.decay;
        self.leaked_m_s = (self.leaked_m_s + up * dt) * leak;
        self.unknown *= leak;
        // The leaked integral starts from an unknown speed, which leaks away with the integral's
        // own leak: until then the speed is as uncertain as the bob's.
        let steady = cfg.vertical_speed_sigma_m_s;
        let unknown = cfg.first_vertical_speed_sigma_m_s.max(steady) * self.unknown;
        let leaked_var = steady * steady + unknown * unknown;
        // Without an accelerometer the unmodelled acceleration is the gait's; with one, what its
        // bias and noise leave.
        let (density, bias) = match (cfg.motion, accel) {
            (Motion::Accel, Some(_)) => (cfg.accel_density_m2_s3, cfg.bias_sigma_m_s2),
            (Motion::Accel, None) => (cfg.gait_density_m2_s3, cfg.bias_sigma_m_s2),
            (Motion::Gait, _) => (cfg.accel_density_m2_s3, 0.0),
        };
        self.anchored = self.anchored.and_then(|(v, var0, age)| {
            let age = age + dt;
            let var = var0 + density * age + (bias * age) * (bias * age);
            (var < leaked_var).then_some((v + up * dt, var0, age))
        });
        (self.v[1], self.sigma[1]) = match self.anchored {
            Some((v, var0, age)) => (v, libm::sqrt(var0 + density * age + (bias * age) * (bias * age))),
            None => (self.leaked_m_s, libm::sqrt(leaked_var)),
        };
        // A learned forward speed is forgotten: it fades and its uncertainty grows back.
        let k = forget;
        let (mean, sigma) = cfg.forward_speed_prior_m_s;
        self.v[0] = mean + (self.v[0] - mean) * k;
        self.sigma[0] = sigma - (sigma - self.sigma[0]) * k;
    }

    /// Speed along `n` with its standard deviation: `w = -n . v`.
    fn along(&self, n: (f64, f64)) -> (f64, f64) {
        let w = -(n.0 * self.v[0] + n.1 * self.v[1]);
        let var = n.0 * n.0 * self.sigma[0] * self.sigma[0] + n.1 * n.1 * self.sigma[1] * self.sigma[1];
        (w, libm::sqrt(var))
    }

    /// What a finished track said: speed `w` along normal `n` (mostly horizontal or vertical)
    /// at the last sample's time. `sigma_w` is the track's own uncertainty of `w`: a short track
    /// that never learned the speed must not hand on a confident guess (each wrong guess would
    /// end the next track early and teach the one after it the same mistake).
    fn learn(&mut self, n: (f64, f64), w: f64, sigma_w: f64) {
        if libm::fabs(n.0) > 0.8 {
            let sigma = (sigma_w / libm::fabs(n.0)).max(LEARNED_SPEED_SIGMA_M_S);
            if sigma < self.sigma[0] {
                self.v[0] = -w / n.0;
                self.sigma[0] = sigma;
            }
        } else if libm::fabs(n.1) > 0.8 {
            let sigma = (sigma_w / libm::fabs(n.1)).max(LEARNED_VERTICAL_SIGMA_M_S);
            if sigma < self.sigma[1] {
                self.v[1] = -w / n.1;
                self.sigma[1] = sigma;
                self.anchored = Some((self.v[1], sigma * sigma, 0.0));
            }
        }
    }
}

/// Cosine of the beam's angle to the normal below which the surface counts as missed (87 deg).
const MIN_COS: f64 = 0.05;
/// A track starts once the two readings' points are this many noise sigmas apart...
const START_CHORD_SIGMAS: f64 = 1.5;
/// ...or after this long, seconds.
const MAX_START_WAIT_S: f64 = 0.15;
/// Longest time step propagated at once, seconds (a longer gap restarts the track anyway).
const MAX_DT_S: f64 = 0.5;

impl MovingPivot {
    /// A fresh model.
    pub fn new(cfg: MovingConfig) -> Self {
        let carried = match cfg.motion {
            Motion::Gait => (cfg.offset_prior_m.0, cfg.offset_prior_m.1 * cfg.offset_prior_m.1),
            Motion::Accel => (0.0, cfg.bias_sigma_m_s2 * cfg.bias_sigma_m_s2),
        };
        MovingPivot {
            cfg,
            x: Vector4::zeros(),
            p: Matrix4::zeros(),
            ready: false,
            first: None,
            t_s: 0.0,
            last_theta: 0.0,
            next: (0.0, None),
            last_accel: None,
            pending: None,
            carried,
            vel: Velocity::new(&cfg),
            check: None,
            density_gain: 1.0,
        }
    }

    /// The state `[psi, rho, w, c]` (for diagnostics).
    pub fn state(&self) -> [f64; 4] {
        [self.x[0], self.x[1], self.x[2], self.x[3]]
    }

    /// The estimated forward offset of the sensor from the wrist ([`Motion::Gait`]), metres.
    pub fn offset_forward_m(&self) -> f64 {
        if self.ready { self.x[3] } else { self.carried.0 }
    }

    /// The offset `a` the observation subtracts.
    fn offset(&self, x: &Vector4<f64>) -> f64 {
        match self.cfg.motion {
            Motion::Gait => x[3],
            Motion::Accel => 0.0,
        }
    }

    /// The committed state propagated to the announced sample's time.
    fn propagate(&self, theta: f64) -> (Vector4<f64>, Matrix4<f64>) {
        self.propagate_state(self.x, self.p, theta)
    }

    /// A state `x`, `p` at the committed time propagated to the announced sample's time.
    fn propagate_state(
        &self,
        mut x: Vector4<f64>,
        mut p: Matrix4<f64>,
        theta: f64,
    ) -> (Vector4<f64>, Matrix4<f64>) {
        let (t, accel) = self.next;
        let dt = (t - self.t_s).clamp(0.0, MAX_DT_S);
        // The transition is the identity but for rows 1 and 2: `rho` gains `f[1] psi + dt w +
        // f[2] c`, `w` gains `f[3] psi + f[4] c` (kept sparse: this runs for every sample).
        let mut f = [0.0f64; 5];
        let density = match (self.cfg.motion, accel) {
            (Motion::Accel, Some(a1)) => {
                // Input: minus the acceleration along the normal, plus the bias state: the
                // sample's mean since the last one (its speed change exact; its displacement as
                // for a constant acceleration).
                let a0 = self.last_accel.unwrap_or(a1);
                let (s, c) = libm::sincos(x[0]);
                let along = |a: [f64; 2]| (-(c * a[0] + s * a[1]), s * a[0] - c * a[1]);
                let ((u0, _), (u1, d1)) = (along(a0), along(a1));
                let (beta, dt2) = (x[3], dt * dt);
                x[1] += x[2] * dt + 0.5 * dt2 * u1 + 0.5 * dt2 * beta;
                x[2] += dt * (u1 + beta);
                f = [0.0, 0.5 * dt2 * d1, 0.5 * dt2, dt * d1, dt];
                // Acceleration that changes much between two samples changes within them in ways
                // a constant one misses.
                let du = u1 - u0;
                self.cfg.accel_density_m2_s3 + self.cfg.accel_change_gain * du * du * dt
            }
            (Motion::Accel, None) => {
                x[1] += x[2] * dt;
                self.cfg.gait_density_m2_s3
            }
            (Motion::Gait, _) => {
                x[1] += x[2] * dt;
                self.cfg.accel_density_m2_s3
            }
        };
        p = sandwich(&p, dt, &f);
        // White acceleration along the normal (continuous-time, integrated over dt).
        let q = density * self.density_gain;
        p[(1, 1)] += q * dt * dt * dt / 3.0;
        p[(1, 2)] += q * dt * dt / 2.0;
        p[(2, 1)] += q * dt * dt / 2.0;
        p[(2, 2)] += q * dt;
        p[(0, 0)] += self.cfg.plane_noise * self.cfg.plane_noise * (theta - self.last_theta).abs();
        (x, p)
    }

    /// Predicted range, its gradient in the state, and its derivative in pitch.
    fn observe(&self, x: &Vector4<f64>, theta: f64) -> Option<(f64, Vector4<f64>, f64)> {
        let d = theta - x[0];
        let (s, c) = libm::sincos(d);
        if c < MIN_COS || !(x[1] > 0.0) {
            return None;
        }
        let sec = 1.0 / c;
        let h = x[1] * sec - self.offset(x);
        if !(h > 0.0) {
            return None;
        }
        let dh_dtheta = x[1] * s * sec * sec;
        let dc = if self.cfg.motion == Motion::Gait { -1.0 } else { 0.0 };
        Some((h, Vector4::new(-dh_dtheta, sec, 0.0, dc), dh_dtheta))
    }

    /// A start-check hypothesis: a surface along `axis` (within the axis prior) through the
    /// reading `(theta, z, r)` alone, moving at `speed` (mean, sigma) along its normal.
    fn hypothesis(
        &self,
        axis: f64,
        speed: (f64, f64),
        reading: (f64, f64, f64),
        carried_var: f64,
    ) -> Option<Hypothesis> {
        let (theta, z_m, r_m2) = reading;
        let sigma = self.cfg.axis_prior_sigma_rad;
        let (sn, cs) = libm::sincos(theta - axis);
        if cs < MIN_COS || !(sigma > 0.0) {
            return None;
        }
        let reach = z_m + self.offset(&self.x);
        let mut p = Matrix4::zeros();
        p[(0, 0)] = sigma * sigma;
        p[(0, 1)] = sigma * sigma * reach * sn;
        p[(1, 0)] = p[(0, 1)];
        p[(1, 1)] = cs * cs * r_m2 + (reach * sn) * (reach * sn) * sigma * sigma;
        p[(2, 2)] = speed.1 * speed.1;
        p[(3, 3)] = carried_var;
        if self.cfg.motion == Motion::Gait {
            // The offset moves the reading's point along its beam.
            p[(1, 3)] = cs * carried_var;
            p[(3, 1)] = p[(1, 3)];
            p[(1, 1)] += cs * cs * carried_var;
        }
        Some((Vector4::new(axis, reach * cs, speed.0, self.x[3]), p, 0.0))
    }

    /// Follow the start check's hypotheses to the announced sample, with its reading `(z, r)`
    /// at pitch `theta` or without one (see [`StartCheck`]); `ll` is the reading's
    /// log-likelihood under the track. Returns the state the track should take, if a
    /// hypothesis has now predicted the readings better. Called before the committed time
    /// advances.
    fn check_start(&mut self, theta: f64, reading: Option<(f64, f64)>, ll: f64) -> Option<Hypothesis> {
        let mut c = self.check?;
        let mut best: Option<Hypothesis> = None;
        let track_ll = c.ll + ll;
        for h in c.hypotheses.iter_mut() {
            *h = h.and_then(|(x, p, hll)| {
                let (x, p) = self.propagate_state(x, p, theta);
                let Some((z, r)) = reading else { return Some((x, p, hll)) };
                let (hz, grad, dtheta) = self.observe(&x, theta)?;
                let s = (grad.transpose() * p * grad)[0]
                    + dtheta * dtheta * self.cfg.pitch_sigma_rad * self.cfg.pitch_sigma_rad
                    + r;
                let ph = p * grad;
                let k = ph / s;
                let pu = p - k * ph.transpose();
                Some((x + k * (z - hz), 0.5 * (pu + pu.transpose()), hll + log_likelihood(z - hz, s)))
            });
            if let Some(cand) = *h
                && reading.is_some()
                && cand.2 > best.map_or(track_ll, |b| b.2)
            {
                best = Some(cand);
            }
        }
        if reading.is_some() {
            c.n += 1;
            c.ll = best.map_or(track_ll, |b| b.2);
            // A hypothesis this far behind does not catch up in a few readings.
            for h in c.hypotheses.iter_mut() {
                if h.is_some_and(|(_, _, hll)| hll < c.ll - HOPELESS_NATS) {
                    *h = None;
                }
            }
        }
        self.check = (c.n < CHECK_SAMPLES).then_some(c);
        best
    }

    /// Correct the last prediction with its reading; returns the reading's pitch (`None`
    /// without a prediction).
    fn update(&mut self, z_m: f64, r_m2: f64) -> Option<f64> {
        let Pending { x, p, grad, h, theta, var } = self.pending.take()?;
        let adopt = if self.check.is_some() {
            self.check_start(theta, Some((z_m, r_m2)), log_likelihood(z_m - h, var + r_m2))
        } else {
            None
        };
        let ph = p * grad;
        let s = grad.dot(&ph) + r_m2;
        let k = ph / s;
        self.x = x + k * (z_m - h);
        let p = p - k * ph.transpose();
        self.p = 0.5 * (p + p.transpose());
        if let Some((x, p, _)) = adopt {
            (self.x, self.p) = (x, p);
        }
        self.t_s = self.next.0;
        self.last_accel = self.next.1;
        self.last_theta = theta;
        Some(theta)
    }

    /// The filtered range at pitch `theta`.
    fn filtered(&self, theta: f64) -> Option<f64> {
        self.observe(&self.x, theta).map(|o| o.0)
    }

    /// Pull a new surface's direction towards the nearest axis (floor, wall, ceiling) when it is
    /// within three prior sigmas of it: one Kalman update with a pseudo-measurement of `psi`.
    fn axis_prior(&mut self, gate_sigmas: f64) {
        let quarter = core::f64::consts::FRAC_PI_2;
        self.impose_axis(libm::round(self.x[0] / quarter) * quarter, gate_sigmas);
    }

    /// Pull the direction towards `axis` when it is within `gate_sigmas` prior sigmas of it.
    fn impose_axis(&mut self, axis: f64, gate_sigmas: f64) {
        let sigma = self.cfg.axis_prior_sigma_rad;
        if !(sigma > 0.0) {
            return;
        }
        let d = libm::atan2(libm::sin(self.x[0] - axis), libm::cos(self.x[0] - axis));
        if libm::fabs(d) > gate_sigmas * sigma {
            return;
        }
        let ph = self.p.column(0).into_owned();
        let s = ph[0] + sigma * sigma;
        let k = ph / s;
        self.x -= k * d;
        let p = self.p - k * ph.transpose();
        self.p = 0.5 * (p + p.transpose());
    }

    /// Start a track from two samples: the line through their points, with the motion between
    /// them counted as extra noise on the first.
    fn start(&mut self, first: (f64, f64, f64, f64), theta: f64, z_m: f64, r_m2: f64) -> bool {
        let (t1, z1, r1, time1) = first;
        if libm::fabs(theta - t1) < 1e-6 {
            return false;
        }
        let a = self.carried.0 * if self.cfg.motion == Motion::Gait { 1.0 } else { 0.0 };
        let dt = (self.next.0 - time1).clamp(0.0, MAX_DT_S);
        // The first point, seen from where the tracked point is at the second sample.
        let shift = (-self.vel.v[0] * dt, -self.vel.v[1] * dt);
        let solve = |z1: f64, z2: f64| -> Option<(f64, f64)> {
            let p1 = ((z1 + a) * libm::cos(t1) + shift.0, (z1 + a) * libm::sin(t1) + shift.1);
            let p2 = ((z2 + a) * libm::cos(theta), (z2 + a) * libm::sin(theta));
            let (dx, dy) = (p2.0 - p1.0, p2.1 - p1.1);
            let len = libm::sqrt(dx * dx + dy * dy);
            if len < 1e-9 {
                return None;
            }
            let (mut nx, mut ny) = (-dy / len, dx / len);
            if nx * libm::cos(theta) + ny * libm::sin(theta) < 0.0 {
                (nx, ny) = (-nx, -ny);
            }
            let rho = nx * p2.0 + ny * p2.1;
            (rho > 0.0).then(|| (libm::atan2(ny, nx), rho))
        };
        let Some((psi, rho)) = solve(z1, z_m) else { return false };
        // Finite-difference Jacobian of (psi, rho) in (z1, z2).
        let e = 1e-6;
        let (Some(a1), Some(a2)) = (solve(z1 + e, z_m), solve(z1, z_m + e)) else { return false };
        let wrap = |d: f64| libm::atan2(libm::sin(d), libm::cos(d));
        let j1 = (wrap(a1.0 - psi) / e, (a1.1 - rho) / e);
        let j2 = (wrap(a2.0 - psi) / e, (a2.1 - rho) / e);
        let (w0, sw) = self.vel.along((libm::cos(psi), libm::sin(psi)));
        let r1 = r1 + 4.0 * (sw * dt) * (sw * dt);
        let mut p = Matrix4::zeros();
        p[(0, 0)] = j1.0 * j1.0 * r1 + j2.0 * j2.0 * r_m2;
        p[(0, 1)] = j1.0 * j1.1 * r1 + j2.0 * j2.1 * r_m2;
        p[(1, 0)] = p[(0, 1)];
        p[(1, 1)] = j1.1 * j1.1 * r1 + j2.1 * j2.1 * r_m2;
        p[(2, 2)] = sw * sw;
        p[(3, 3)] = self.carried.1;
        // The offset's uncertainty moves the points along their beams: correlate it with rho.
        if self.cfg.motion == Motion::Gait {
            let drho = libm::cos(theta - psi); // both points move by da along their beams
            p[(1, 3)] = drho * self.carried.1;
            p[(3, 1)] = p[(1, 3)];
            p[(1, 1)] += drho * drho * self.carried.1;
        }
        if !p.iter().all(|v| v.is_finite()) {
            return false;
        }
        self.x = Vector4::new(psi, rho, w0, self.carried.0);
        self.p = p;
        self.t_s = self.next.0;
        self.last_accel = self.next.1;
        self.last_theta = theta;
        let carried_var = self.p[(3, 3)];
        let down = self.vel.along((0.0, -1.0));
        let spread = SPEED_SPREAD_SIGMAS * down.1;
        let speeds = [down, self.vel.along((1.0, 0.0)), (down.0 + spread, down.1), (down.0 - spread, down.1)];
        // The faster and slower floors only where the vertical speed is poorly known.
        let uncertain = down.1 > SPREAD_MIN_SIGMA_M_S;
        let hyp = |i: usize, axis: f64| self.hypothesis(axis, speeds[i], (theta, z_m, r_m2), carried_var);
        self.check = Some(StartCheck {
            hypotheses: [
                hyp(0, -core::f64::consts::FRAC_PI_2),
                hyp(1, 0.0),
                hyp(2, -core::f64::consts::FRAC_PI_2).filter(|_| uncertain),
                hyp(3, -core::f64::consts::FRAC_PI_2).filter(|_| uncertain),
            ],
            n: 0,
            ll: 0.0,
        });
        self.axis_prior(3.0);
        self.ready = true;
        true
    }
}

impl PlaneModel for MovingPivot {
    fn reset(&mut self) {
        if self.ready {
            // The track's speed, carried on to the last sample's time.
            let (x, p) = self.propagate(self.last_theta);
            let n = (libm::cos(x[0]), libm::sin(x[0]));
            self.vel.learn(n, x[2], libm::sqrt(p[(2, 2)].max(0.0)));
            // Carry the offset (a property of the hand, not of the surface); a bias along the
            // old normal says little about the next one.
            self.carried = match self.cfg.motion {
                Motion::Gait => {
                    let floor = 0.02 * 0.02; // never fully certain: grips change
                    (self.x[3].clamp(0.0, 0.4), self.p[(3, 3)].max(floor))
                }
                Motion::Accel => (0.0, self.cfg.bias_sigma_m_s2 * self.cfg.bias_sigma_m_s2),
            };
        }
        self.first = None;
        self.ready = false;
        self.pending = None;
        self.check = None;
    }

    fn ready(&self) -> bool {
        self.ready
    }

    fn init(&mut self, pitch_rad: Option<f64>, z_m: f64, r_m2: f64) {
        let Some(theta) = pitch_rad else { return };
        let here = (theta, z_m, r_m2, self.next.0);
        // Two readings a few milliseconds apart fix nothing (at 100 Hz their points lie closer
        // than the noise): wait until the beam has swept a chord several noise sigmas long, or
        // for at most `MAX_START_WAIT_S`.
        if let Some((t1, z1, r1, time1)) = self.first {
            let chord = 0.5 * (z1 + z_m) * libm::fabs(theta - t1);
            let waited = self.next.0 - time1;
            if chord < START_CHORD_SIGMAS * libm::sqrt(r1 + r_m2) && (0.0..MAX_START_WAIT_S).contains(&waited)
            {
                return;
            }
        }
        let started = self.first.is_some_and(|first| self.start(first, theta, z_m, r_m2));
        self.first = if started { None } else { Some(here) };
    }

    fn predict(&mut self, pitch_rad: Option<f64>) -> Option<Prediction> {
        let theta = pitch_rad?;
        let (x, p) = self.propagate(theta);
        let (h, grad, dtheta) = self.observe(&x, theta)?;
        let var = (grad.transpose() * p * grad)[0]
            + dtheta * dtheta * self.cfg.pitch_sigma_rad * self.cfg.pitch_sigma_rad;
        self.pending = Some(Pending { x, p, grad, h, theta, var });
        Some(Prediction { range_m: h, variance_m2: var, slope_m_rad: dtheta })
    }

    fn correct(&mut self, z_m: f64, r_m2: f64) -> f64 {
        match self.update(z_m, r_m2) {
            Some(theta) => self.filtered(theta).unwrap_or(z_m),
            None => z_m,
        }
    }

    fn coast(&mut self) {
        // The time advanced without a reading: keep the propagated state.
        if let Some(pd) = self.pending.take() {
            self.check_start(pd.theta, None, 0.0);
            self.x = pd.x;
            self.p = pd.p;
            self.t_s = self.next.0;
            self.last_accel = self.next.1;
        }
    }

    fn at_sample(&mut self, _index: u64, t_s: f64, accel_m_s2: Option<[f64; 2]>) {
        self.vel.advance(t_s, accel_m_s2, &self.cfg);
        self.next = (t_s, accel_m_s2);
    }

    fn idle(&mut self, t_s: f64, accel_m_s2: Option<[f64; 2]>) {
        self.vel.advance(t_s, accel_m_s2, &self.cfg);
    }
}

/// The bank's Markov switch between walking and standing: the mean time between switches,
/// seconds (a person stops or starts walking every few seconds at most; per sample, the
/// probability of staying is `exp(-dt / SWITCH_TIME_S)`, whatever the sensor's rate).
/// `vcane eval --split tune`: against 0.98 a sample, standing with pitch only 83.3 to 88.5 %
/// recall, with acceleration 94.5 to 95.1 %, walking within 0.6 points and 0.03 false features
/// a sweep; 2 s lost the standing gain, 10 s added walking false features.
const SWITCH_TIME_S: f64 = 5.0;

/// Pitch only, the walking model's unmodelled acceleration follows its innovations: their
/// normalised square averaged over this time, seconds, ...
const NIS_AVERAGE_S: f64 = 1.0;
/// ... scales the gait's density, down to this factor ...
const MIN_DENSITY_GAIN: f64 = 0.5;
/// ... and up to this one: a bob larger than the density's (4 cm against the 2-3 cm it was set
/// for) widens the prediction instead of firing features, a smaller one tightens it.
/// `vcane eval --split tune`: from 1 to 4, walking false features 0.30 and 0.42 a sweep to 0.28
/// and 0.32 on the traces and the gait model at half a point of recall, standing unchanged; from
/// 0.5, 1.3 and 1.1 points of that recall back at 0.29 and 0.32, standing 1 point lost and the
/// paper's conditions 0.9 gained (0.3 the same, a little more false). An average over 0.5 s did
/// worse on the gait model, a factor of 8 the same. With the accelerometer, whose density
/// stands for its errors, it cost half a point standing and gained nothing walking.
const MAX_DENSITY_GAIN: f64 = 4.0;

/// The walking model predicts unless the still one is at least this much more probable than
/// it, with pitch only (`vcane eval --split tune`: the tighter still model, chosen at even odds,
/// fires on every bob it has not yet been outvoted on; chosen at 0.8 it keeps 86 % recall on a
/// still hand and adds little to a walker's false alarms; at 0.35, 4 points more recall
/// standing, 0.13 and 0.23 more false features a sweep on the walking traces and gait model).
const WALK_DECIDES_GAIT: f64 = 0.2;

/// The same with the accelerometer, whose still model a bob does not fool as easily
/// (`vcane eval --split tune`: from 0.2, recall standing 91.5 to 93.4 %, in the paper's
/// conditions 90.3 to 93.1 %, walking within 0.3 points and 0.01 false features a sweep; 0.5
/// doubled the walking traces' false features).
const WALK_DECIDES_ACCEL: f64 = 0.4;

/// Most evidence one sample gives for either model, nats (its log-likelihood ratio is clipped
/// to this): a crease's one or two outlying samples, which the looser walking model explains
/// better, no longer hand it the decision on a still hand, while a walk's bob, sustained over
/// many samples, still does. `vcane eval --split tune`, pitch only: standing 87.6 to 91.9 %
/// recall, the paper's conditions 90.3 to 93.5 %, walking 83.2 / 85.1 to 84.6 / 84.5 % at 0.29 /
/// 0.32 to 0.28 / 0.24 false features a sweep; with acceleration within half a point (1 and 0.25
/// gained less standing, 2 nothing).
const MAX_EVIDENCE_NATS: f64 = 0.5;

/// The probability that the hand walks, at least, once a gait shows in its motion.
const WALKING_SEEN: f64 = 0.99;

/// For a hand that may walk or stand: two moving-pivot models of one kind (pitch only, or pitch
/// and acceleration), one for a still hand and one for the gait, and the probability that the hand walks (an interacting-models
/// filter reduced to its decision: the walking model predicts unless the still one is clearly
/// more probable (`WALK_DECIDES_GAIT`, `WALK_DECIDES_ACCEL`), both are corrected, and
/// the probability is carried from one track to the next, as walking is).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct GaitBank {
    still: MovingPivot,
    walk: MovingPivot,
    p_walk: f64,
    pending: Option<(Option<Prediction>, Option<Prediction>)>,
    /// Whether the hand walks, from its motion at the step frequency.
    gait: GaitDetector,
    /// The announced sample's time and acceleration, and the last time fed to `gait`.
    next: (f64, Option<[f64; 2]>),
    gait_t_s: Option<f64>,
    /// The gains for the time since the last sample.
    step: StepGains,
    /// The walking model's normalised innovation squared, averaged over about a second (pitch
    /// only: see [`MAX_DENSITY_GAIN`]).
    walk_nis: f64,
}

/// What the time since the last sample makes of the bank's two time constants.
#[derive(Clone, Copy, Debug, PartialEq)]
struct StepGains {
    /// That time, seconds.
    dt_s: f64,
    /// The probability of staying walking (or still) over it ([`SWITCH_TIME_S`]).
    stay: f64,
    /// The gain of the innovations' average over it ([`NIS_AVERAGE_S`]).
    nis_gain: f64,
}

impl GaitBank {
    /// A bank of `still` and `walk` (models of the same [`Motion`] with different gait sizes).
    pub fn new(still: MovingConfig, walk: MovingConfig) -> Self {
        GaitBank {
            still: MovingPivot::new(still),
            walk: MovingPivot::new(walk),
            p_walk: 0.5,
            pending: None,
            gait: GaitDetector::quick(),
            next: (0.0, None),
            gait_t_s: None,
            step: StepGains { dt_s: 0.0, stay: 1.0, nis_gain: 0.0 },
            walk_nis: 1.0,
        }
    }

    /// The still model predicts when `p_walk` is at most this.
    fn walk_decides(&self) -> f64 {
        if self.walk.cfg.motion == Motion::Accel { WALK_DECIDES_ACCEL } else { WALK_DECIDES_GAIT }
    }

    /// Feed the gait detector the announced sample (once: samples fed again after a restart
    /// are older).
    fn watch_gait(&mut self, pitch_rad: Option<f64>) {
        let (t, accel) = self.next;
        if let Some(theta) = pitch_rad
            && self.gait_t_s.is_none_or(|last| t > last)
        {
            self.gait.update(t, theta, accel);
            self.gait_t_s = Some(t);
        }
    }

    /// The probability that the hand walks.
    pub fn p_walk(&self) -> f64 {
        self.p_walk
    }

    /// Whether the gait detector sees a walk in the hand's motion.
    pub fn gait_seen(&self) -> bool {
        self.gait.walking()
    }

    fn prior(&self) -> f64 {
        let stay = self.step.stay;
        self.p_walk * stay + (1.0 - self.p_walk) * (1.0 - stay)
    }
}

/// `F p F^T` for the moving-pivot transition `F` (see [`MovingPivot::propagate_state`]):
/// identity rows 0 and 3; row 1 `[f1, 1, dt, f2]`, row 2 `[f3, 0, 1, f4]`.
fn sandwich(p: &Matrix4<f64>, dt: f64, f: &[f64; 5]) -> Matrix4<f64> {
    let mut fp = *p;
    for j in 0..4 {
        fp[(1, j)] = p[(1, j)] + f[1] * p[(0, j)] + dt * p[(2, j)] + f[2] * p[(3, j)];
        fp[(2, j)] = p[(2, j)] + f[3] * p[(0, j)] + f[4] * p[(3, j)];
    }
    let mut out = fp;
    for i in 0..4 {
        out[(i, 1)] = fp[(i, 1)] + f[1] * fp[(i, 0)] + dt * fp[(i, 2)] + f[2] * fp[(i, 3)];
        out[(i, 2)] = fp[(i, 2)] + f[3] * fp[(i, 0)] + f[4] * fp[(i, 3)];
    }
    out
}

/// Log-likelihood of an innovation `e` of variance `s` (without the constant).
fn log_likelihood(e: f64, s: f64) -> f64 {
    -0.5 * (e * e / s + libm::log(s))
}

impl PlaneModel for GaitBank {
    fn reset(&mut self) {
        self.still.reset();
        self.walk.reset();
        self.pending = None;
    }

    fn ready(&self) -> bool {
        self.still.ready() && self.walk.ready()
    }

    fn init(&mut self, pitch_rad: Option<f64>, z_m: f64, r_m2: f64) {
        self.watch_gait(pitch_rad);
        self.still.init(pitch_rad, z_m, r_m2);
        self.walk.init(pitch_rad, z_m, r_m2);
    }

    fn predict(&mut self, pitch_rad: Option<f64>) -> Option<Prediction> {
        self.watch_gait(pitch_rad);
        let (a, b) = (self.still.predict(pitch_rad), self.walk.predict(pitch_rad));
        self.pending = Some((a, b));
        match (a, b) {
            (Some(a), Some(b)) => Some(if self.prior() > self.walk_decides() { b } else { a }),
            (a, b) => a.or(b),
        }
    }

    fn correct(&mut self, z_m: f64, r_m2: f64) -> f64 {
        let prior = self.prior();
        let Some((a, b)) = self.pending.take() else { return z_m };
        if let Some(b) = b.filter(|_| self.walk.cfg.motion == Motion::Gait) {
            let e = z_m - b.range_m;
            self.walk_nis += self.step.nis_gain * (e * e / (b.variance_m2 + r_m2) - self.walk_nis);
            self.walk.density_gain = self.walk_nis.clamp(MIN_DENSITY_GAIN, MAX_DENSITY_GAIN);
        }
        if let (Some(a), Some(b)) = (a, b) {
            // Bayes' rule in odds: p = 1 / (1 + (1 - prior) / prior * l_still / l_walk).
            let (ss, sw) = (a.variance_m2 + r_m2, b.variance_m2 + r_m2);
            let (es, ew) = (z_m - a.range_m, z_m - b.range_m);
            // ln(l_still / l_walk), one logarithm for the two.
            let log_ratio = (-0.5 * (es * es / ss - ew * ew / sw + libm::log(ss / sw)))
                .clamp(-MAX_EVIDENCE_NATS, MAX_EVIDENCE_NATS);
            // (`min` also turns a NaN ratio into odds for the still hand.)
            let odds_still = (1.0 - prior) / prior * libm::exp(log_ratio.min(700.0));
            // Keep both hypotheses alive: a probability never quite reaches 0 or 1.
            self.p_walk = (1.0 / (1.0 + odds_still)).clamp(0.01, 0.99);
        }
        // A gait in the hand's motion settles it: the still model would take every bob for an
        // edge.
        if self.gait.walking() {
            self.p_walk = self.p_walk.max(WALKING_SEEN);
        }
        let ts = if a.is_some() { self.still.update(z_m, r_m2) } else { None };
        let tw = if b.is_some() { self.walk.update(z_m, r_m2) } else { None };
        // Only the deciding model's filtered range is wanted.
        let filtered = match (ts, tw) {
            (Some(_), Some(t)) if self.p_walk > self.walk_decides() => self.walk.filtered(t),
            (Some(t), _) => self.still.filtered(t),
            (None, Some(t)) => self.walk.filtered(t),
            (None, None) => None,
        };
        filtered.unwrap_or(z_m)
    }

    fn coast(&mut self) {
        self.p_walk = self.prior();
        self.pending = None;
        self.still.coast();
        self.walk.coast();
    }

    fn at_sample(&mut self, index: u64, t_s: f64, accel_m_s2: Option<[f64; 2]>) {
        let dt = (t_s - self.next.0).clamp(0.0, 1.0);
        if dt != self.step.dt_s {
            // Samples mostly come at one rate: two exponentials per change of it.
            self.step = StepGains {
                dt_s: dt,
                stay: libm::exp(-dt / SWITCH_TIME_S),
                nis_gain: 1.0 - libm::exp(-dt / NIS_AVERAGE_S),
            };
        }
        self.next = (t_s, accel_m_s2);
        self.still.at_sample(index, t_s, accel_m_s2);
        self.walk.at_sample(index, t_s, accel_m_s2);
    }

    fn idle(&mut self, t_s: f64, accel_m_s2: Option<[f64; 2]>) {
        self.still.idle(t_s, accel_m_s2);
        self.walk.idle(t_s, accel_m_s2);
    }

    fn teaches_lag(&self) -> bool {
        !self.gait.walking() && self.p_walk < 0.5
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn cfg(motion: Motion) -> MovingConfig {
        MovingConfig {
            motion,
            accel_density_m2_s3: 0.01,
            gait_density_m2_s3: 1.0,
            accel_change_gain: 0.0,
            plane_noise: 0.0,
            pitch_sigma_rad: 0.0,
            forward_speed_prior_m_s: (0.0, 0.5),
            axis_prior_sigma_rad: 0.0,
            vertical_speed_sigma_m_s: 0.1,
            first_vertical_speed_sigma_m_s: 0.1,
            offset_prior_m: (0.1, 0.05),
            bias_sigma_m_s2: 0.05,
        }
    }

    /// Range from a sensor `a` ahead of a wrist at height `h` (above the floor) to the floor.
    fn floor_range(h: f64, a: f64, theta: f64) -> f64 {
        -h / theta.sin() - a
    }

    #[test]
    fn follows_a_bobbing_floor_with_the_acceleration() {
        let mut m = MovingPivot::new(cfg(Motion::Accel));
        let w = std::f64::consts::TAU * 1.9;
        let (amp, rate) = (0.03, 30.0);
        let mut worst: f64 = 0.0;
        for i in 0..40 {
            let t = i as f64 / rate;
            let theta = -1.2 + 0.6 * t;
            // Starting at the top of the bob: still, as the velocity observer assumes.
            let h = 1.0 + amp * (w * t).cos();
            // The mean acceleration over the frame before (the speed's change over it).
            let acc = [0.0, -amp * w * ((w * t).sin() - (w * (t - 1.0 / rate)).sin()) * rate];
            let z = floor_range(h, 0.0, theta);
            m.at_sample(i, t, Some(acc));
            if !m.ready() {
                m.init(Some(theta), z, 1e-6);
                continue;
            }
            let Some(p) = m.predict(Some(theta)) else { panic!("{i} {:?}", m.x) };
            if i > 10 {
                worst = worst.max((p.range_m - z).abs());
            }
            m.correct(z, 1e-6);
        }
        // Within 2.5 mm of a 30 mm bob (the start's speed is the observer's, whose leak
        // takes a little of the bob's).
        assert!(worst < 2.5e-3, "{worst}");
    }

    #[test]
    fn learns_the_wrist_offset_from_pitch_alone() {
        let mut c = cfg(Motion::Gait);
        c.accel_density_m2_s3 = 1e-6;
        let mut m = MovingPivot::new(c);
        let a = 0.15;
        for i in 0..60 {
            let t = i as f64 / 30.0;
            let theta = -1.3 + 0.5 * t;
            let z = floor_range(1.0, a, theta);
            m.at_sample(i, t, None);
            if !m.ready() {
                m.init(Some(theta), z, 1e-8);
                continue;
            }
            m.predict(Some(theta)).unwrap();
            m.correct(z, 1e-8);
        }
        // From the 0.10 m prior most of the way to the truth (a still wrist's slow drift along
        // the normal is confounded with the offset over one short sweep).
        let learned = m.offset_forward_m();
        assert!((learned - a).abs() < 0.025, "{learned}");
        // The offset is carried into the next track.
        m.reset();
        assert!((m.offset_forward_m() - learned).abs() < 1e-12);
    }

    #[test]
    fn a_new_surface_is_pulled_towards_level_or_plumb_but_a_ramp_is_left_alone() {
        let mut c = cfg(Motion::Gait);
        c.axis_prior_sigma_rad = 0.15;
        let mut m = MovingPivot::new(c);
        m.p = Matrix4::identity() * 0.04;
        m.x = Vector4::new(-std::f64::consts::FRAC_PI_2 + 0.1, 1.0, 0.0, 0.1);
        m.axis_prior(3.0);
        let pulled = m.x[0] + std::f64::consts::FRAC_PI_2;
        assert!(pulled > 0.0 && pulled < 0.1 * 0.7, "{pulled}");
        // Farther than three sigmas from any axis: untouched.
        m.x[0] = -std::f64::consts::FRAC_PI_4;
        m.axis_prior(3.0);
        assert_eq!(m.x[0], -std::f64::consts::FRAC_PI_4);
    }

    #[test]
    fn the_vertical_speed_is_integrated_through_samples_without_a_return() {
        use crate::sample::RangeSample;
        use crate::track::{Cusum, DecisionRule, ObservationNoise, Tracker, TrackerConfig};
        let mut t = Tracker::new(
            MovingPivot::new(cfg(Motion::Accel)),
            TrackerConfig {
                noise: ObservationNoise::Constant { sigma_m: 0.01, relative: 0.0 },
                gate_probability: 0.985,
                confirm_gate_probability: 0.999,
                rule: DecisionRule::Confirm,
                max_gap_samples: 2,
                cusum: Cusum::DEFAULT,
                max_feature_range_m: f64::INFINITY,
                return_window_s: 0.0,
                learn_lag: false,
            },
        );
        // A 3 cm bob at 1.9 Hz, sampled at 100 Hz; the beam on a floor for 0.3 s, then above the
        // horizon (no return) for a second, the accelerometer running throughout.
        let w = std::f64::consts::TAU * 1.9;
        let amp = 0.03;
        for i in 0..130u32 {
            let t_s = f64::from(i) / 100.0;
            let acc = [0.0, -amp * w * w * (w * t_s).cos()];
            let theta = -1.0;
            let range = (i < 30).then(|| (1.0 + amp * (w * t_s).cos()) / libm::sin(-theta));
            t.push(&RangeSample { t_s, range_m: range, pitch_rad: Some(theta), accel_m_s2: Some(acc) });
        }
        // The leaked integral of -amp w^2 cos(w t) from a standing start: the bob's speed,
        // -amp w sin(w t), less what the one-second leak took.
        let (truth, est) = (-amp * w * libm::sin(w * 1.29), t.model().vel.v[1]);
        assert!((est - truth).abs() < 0.1, "estimated {est} m/s, true {truth} m/s");
    }

    /// The bank's belief after sweeping a floor under a wrist bobbing `amp_m` at 1.9 Hz.
    fn p_walk_after(amp_m: f64) -> f64 {
        let walk =
            MovingConfig { accel_density_m2_s3: 0.4, vertical_speed_sigma_m_s: 0.35, ..cfg(Motion::Gait) };
        let still = MovingConfig { accel_density_m2_s3: 0.005, vertical_speed_sigma_m_s: 0.05, ..walk };
        let mut b = GaitBank::new(still, walk);
        let w = std::f64::consts::TAU * 1.9;
        for i in 0..60 {
            let t = i as f64 / 30.0;
            let theta = -1.3 + 0.4 * t;
            let z = floor_range(1.0 + amp_m * (w * t).cos(), 0.1, theta);
            b.at_sample(i, t, None);
            if !b.ready() {
                b.init(Some(theta), z, 1e-6);
            } else if b.predict(Some(theta)).is_some() {
                b.correct(z, 1e-6);
            }
        }
        b.p_walk()
    }

    #[test]
    fn the_bank_tells_a_walking_hand_from_a_still_one() {
        assert!(p_walk_after(0.0) < 0.2, "{}", p_walk_after(0.0));
        assert!(p_walk_after(0.03) > 0.8, "{}", p_walk_after(0.03));
    }

    /// Track a floor under a wrist at 1 m swept at 0.4 rad/s, its second reading `kick_m` off,
    /// with the start check or not; the worst direction error over the track, degrees.
    fn floor_direction_error_deg(kick_m: f64, check: bool) -> f64 {
        let mut c = cfg(Motion::Accel);
        c.axis_prior_sigma_rad = 0.15;
        let mut m = MovingPivot::new(c);
        let mut worst: f64 = 0.0;
        for i in 0..30 {
            let t = i as f64 / 30.0;
            let theta = -1.2 + 0.4 * t;
            let z = floor_range(1.0, 0.0, theta) + if i == 0 { kick_m } else { 0.0 };
            m.at_sample(i, t, Some([0.0, 0.0]));
            if !m.ready() {
                m.init(Some(theta), z, 1e-4);
                if !check {
                    m.check = None;
                }
                continue;
            }
            if m.predict(Some(theta)).is_none() {
                return f64::INFINITY;
            }
            m.correct(z, 1e-4);
            if i > 8 {
                worst = worst.max((m.x[0] + std::f64::consts::FRAC_PI_2).abs().to_degrees());
            }
        }
        worst
    }

    /// Track a floor under a device rising at `v_m_s` (the velocity observer, at the first
    /// samples of a run, says 0 +- 0.35 m/s), with the start check's two extra floors or not;
    /// the largest normalised innovation over the track.
    fn max_nis_rising(v_m_s: f64, extra: bool) -> f64 {
        let mut c = cfg(Motion::Accel);
        c.axis_prior_sigma_rad = 0.15;
        c.first_vertical_speed_sigma_m_s = 0.35;
        let mut m = MovingPivot::new(c);
        let mut worst: f64 = 0.0;
        for i in 0..45 {
            let t = i as f64 / 30.0;
            let theta = -1.2 + 0.5 * t;
            let z = floor_range(1.0 + v_m_s * t, 0.0, theta);
            m.at_sample(i, t, Some([0.0, 0.0]));
            if !m.ready() {
                m.init(Some(theta), z, 1e-4);
                if let (false, Some(check)) = (extra, m.check.as_mut()) {
                    check.hypotheses[2] = None;
                    check.hypotheses[3] = None;
                }
                continue;
            }
            let p = m.predict(Some(theta)).unwrap();
            worst = worst.max((z - p.range_m).powi(2) / (p.variance_m2 + 1e-4));
            m.correct(z, 1e-4);
        }
        worst
    }

    #[test]
    fn a_start_at_an_unexpected_vertical_speed_is_checked_against_faster_floors() {
        // 1 m/s, as a walk's bob reaches at moments (3 sigma): without the extra floors the
        // track's first readings fit a tilted floor, which the following ones fail.
        let without = max_nis_rising(1.0, false);
        let with = max_nis_rising(1.0, true);
        assert!(without > 9.0, "the unchecked start should fail a reading: {without}");
        assert!(with < 2.0, "{with}");
        // At the expected speed nothing changes.
        assert!(max_nis_rising(0.0, true) < 2.0);
    }

    #[test]
    fn a_start_thrown_off_by_one_reading_is_checked_against_a_floor() {
        // A first reading 4 sigma off tilts the two-reading start; the check restarts the track
        // as a floor, which the readings that follow fit better.
        let unchecked = floor_direction_error_deg(0.04, false);
        let checked = floor_direction_error_deg(0.04, true);
        assert!(unchecked > 3.0, "the unchecked start should be tilted: {unchecked}");
        assert!(checked < 1.0, "{checked}");
        // A clean start is left as it is.
        assert!(floor_direction_error_deg(0.0, true) < 1.0);
    }

    #[test]
    fn readings_fed_again_after_a_restart_are_not_integrated_twice() {
        let mut v = Velocity::new(&cfg(Motion::Accel));
        v.advance(0.0, Some([0.0, 1.0]), &cfg(Motion::Accel));
        v.advance(0.1, Some([0.0, 1.0]), &cfg(Motion::Accel));
        let once = v.v[1];
        // A restart feeds the candidate (older) and then the newest sample again.
        v.advance(0.05, Some([0.0, 1.0]), &cfg(Motion::Accel));
        v.advance(0.1, Some([0.0, 1.0]), &cfg(Motion::Accel));
        assert_eq!(v.v[1], once);
        assert!(once > 0.09 && once < 0.1, "{once}");
    }

    #[test]
    fn a_floor_track_hands_its_vertical_speed_on() {
        let c = cfg(Motion::Accel);
        let mut v = Velocity::new(&c);
        v.advance(0.0, Some([0.0, 0.0]), &c);
        v.learn((0.0, -1.0), 0.3, 0.01);
        assert!((v.v[1] - 0.3).abs() < 1e-12 && v.sigma[1] < 0.011);
        // Carried on by the accelerometer (2 m/s^2 on average over 0.1 s), its uncertainty
        // growing with the bias integrated.
        v.advance(0.1, Some([0.0, 2.0]), &c);
        assert!((v.v[1] - 0.5).abs() < 1e-9, "{}", v.v[1]);
        assert!(v.sigma[1] > 0.01 && v.sigma[1] < c.vertical_speed_sigma_m_s);
    }

    #[test]
    fn a_jolt_between_two_samples_widens_the_prediction_only_with_the_gain() {
        let variance_after_jolt = |gain: f64| {
            let mut m = MovingPivot::new(MovingConfig { accel_change_gain: gain, ..cfg(Motion::Accel) });
            for i in 0..10 {
                let t = i as f64 / 30.0;
                let theta = -1.2 + 0.4 * t;
                // Still, then a 5 m/s^2 jolt up at the last sample.
                let a = if i == 9 { 5.0 } else { 0.0 };
                m.at_sample(i, t, Some([0.0, a]));
                let z = floor_range(1.0, 0.0, theta);
                if !m.ready() {
                    m.init(Some(theta), z, 1e-6);
                    continue;
                }
                let p = m.predict(Some(theta)).unwrap();
                if i == 9 {
                    return p.variance_m2;
                }
                m.correct(z, 1e-6);
            }
            unreachable!()
        };
        let (plain, gained) = (variance_after_jolt(0.0), variance_after_jolt(0.05));
        // 0.05 * 25 * dt over one 33 ms step adds about 0.05 * 25 * dt^4 / 3 of range variance.
        assert!(gained > plain * 1.2, "{plain} {gained}");
    }

    #[test]
    fn the_sparse_transition_matches_the_full_product() {
        let mut p = Matrix4::from_fn(|i, j| 0.1 * (i + 2 * j) as f64 + if i == j { 1.0 } else { 0.0 });
        p = p * p.transpose();
        let (dt, f) = (0.033, [0.0, 0.01, 0.0005, 0.02, 0.033]);
        let mut full = Matrix4::identity();
        (full[(1, 0)], full[(1, 2)], full[(1, 3)], full[(2, 0)], full[(2, 3)]) = (f[1], dt, f[2], f[3], f[4]);
        let want = full * p * full.transpose();
        assert!((sandwich(&p, dt, &f) - want).abs().max() < 1e-12);
    }

    #[test]
    fn gradient_matches_finite_differences() {
        let m = MovingPivot::new(cfg(Motion::Gait));
        let x = Vector4::new(-1.4, 0.9, 0.1, 0.12);
        let th = -0.7;
        let (h0, g, dth) = m.observe(&x, th).unwrap();
        for i in 0..4 {
            let mut xp = x;
            xp[i] += 1e-7;
            let d = (m.observe(&xp, th).unwrap().0 - h0) / 1e-7;
            assert!((d - g[i]).abs() < 1e-4 * (1.0 + d.abs()), "{i}: {d} vs {}", g[i]);
        }
        let d = (m.observe(&x, th + 1e-7).unwrap().0 - h0) / 1e-7;
        assert!((d - dth).abs() < 1e-4 * (1.0 + d.abs()));
    }
}
