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
}

/// The tracked point's world velocity `[forward, up]` as known between tracks: integrated from
/// the accelerometer when there is one (the vertical part leaks to zero: the ground is level on
/// average), set from the last track's speed along its normal when a track ends.
#[derive(Clone, Copy, Debug, PartialEq)]
struct Velocity {
    v: [f64; 2],
    sigma: [f64; 2],
    t_s: Option<f64>,
}

/// Time constant of the vertical velocity's leak towards zero, seconds (well below the gait's
/// 1.6-2.2 Hz, so a bob is integrated almost unchanged).
const VERTICAL_LEAK_S: f64 = 1.0;
/// Time constant over which a forward speed learned from a wall is forgotten, seconds.
const FORWARD_MEMORY_S: f64 = 3.0;
/// Smallest uncertainty of a forward speed learned from a wall, m/s (the walking speed varies).
const LEARNED_SPEED_SIGMA_M_S: f64 = 0.1;

impl Velocity {
    fn advance(&mut self, t_s: f64, accel: Option<[f64; 2]>, cfg: &MovingConfig) {
        let dt = self.t_s.map_or(0.0, |t| (t_s - t).clamp(0.0, MAX_DT_S));
        self.t_s = Some(t_s);
        // Only the vertical part is integrated: the forward part of the accelerometer carries the
        // surge (a centimetre) and its bias, which would wander without bound; the walking speed
        // itself only a wall shows.
        if let (Motion::Accel, Some(a)) = (cfg.motion, accel) {
            self.v[1] += a[1] * dt;
        }
        self.v[1] *= libm::exp(-dt / VERTICAL_LEAK_S);
        // A learned forward speed is forgotten: it fades and its uncertainty grows back.
        let k = libm::exp(-dt / FORWARD_MEMORY_S);
        let (mean, sigma) = cfg.forward_speed_prior_m_s;
        self.v[0] = mean + (self.v[0] - mean) * k;
        self.sigma[0] = sigma - (sigma - self.sigma[0]) * k;
        self.sigma[1] = cfg.vertical_speed_sigma_m_s;
    }

    /// Speed along `n` with its standard deviation: `w = -n . v`.
    fn along(&self, n: (f64, f64)) -> (f64, f64) {
        let w = -(n.0 * self.v[0] + n.1 * self.v[1]);
        let var = n.0 * n.0 * self.sigma[0] * self.sigma[0] + n.1 * n.1 * self.sigma[1] * self.sigma[1];
        (w, libm::sqrt(var))
    }

    /// What a finished track said: speed `w` along normal `n` (mostly horizontal or vertical).
    /// `sigma_w` is the track's own uncertainty of `w`: a short track that never learned the
    /// speed must not hand on a confident guess (each wrong guess would end the next track early
    /// and teach the one after it the same mistake).
    fn learn(&mut self, n: (f64, f64), w: f64, sigma_w: f64) {
        if libm::fabs(n.0) > 0.8 {
            let sigma = (sigma_w / libm::fabs(n.0)).max(LEARNED_SPEED_SIGMA_M_S);
            if sigma < self.sigma[0] {
                self.v[0] = -w / n.0;
                self.sigma[0] = sigma;
            }
        } else if libm::fabs(n.1) > 0.8 {
            self.v[1] = -w / n.1;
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
            vel: Velocity {
                v: [cfg.forward_speed_prior_m_s.0, 0.0],
                sigma: [cfg.forward_speed_prior_m_s.1, cfg.vertical_speed_sigma_m_s],
                t_s: None,
            },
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
        let (t, accel) = self.next;
        let dt = (t - self.t_s).clamp(0.0, MAX_DT_S);
        let (mut x, mut p) = (self.x, self.p);
        let (s, c) = (libm::sin(x[0]), libm::cos(x[0]));
        let mut f = Matrix4::identity();
        f[(1, 2)] = dt;
        let density = match (self.cfg.motion, accel) {
            (Motion::Accel, Some(a1)) => {
                // Input: minus the acceleration along the normal, plus the bias state, taken as
                // linear between the two samples (exact for a linear change).
                let a0 = self.last_accel.unwrap_or(a1);
                let along = |a: [f64; 2]| (-(c * a[0] + s * a[1]), s * a[0] - c * a[1]);
                let ((u0, d0), (u1, d1)) = (along(a0), along(a1));
                let (beta, dt2) = (x[3], dt * dt);
                x[1] += x[2] * dt + dt2 * (u0 / 3.0 + u1 / 6.0) + 0.5 * dt2 * beta;
                x[2] += dt * (0.5 * (u0 + u1) + beta);
                f[(1, 0)] = dt2 * (d0 / 3.0 + d1 / 6.0);
                f[(2, 0)] = dt * 0.5 * (d0 + d1);
                f[(1, 3)] = 0.5 * dt * dt;
                f[(2, 3)] = dt;
                self.cfg.accel_density_m2_s3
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
        p = f * p * f.transpose();
        // White acceleration along the normal (continuous-time, integrated over dt).
        let q = density;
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
        let (s, c) = (libm::sin(d), libm::cos(d));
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

    /// Pull a new surface's direction towards the nearest axis (floor, wall, ceiling) when it is
    /// within three prior sigmas of it: one Kalman update with a pseudo-measurement of `psi`.
    fn axis_prior(&mut self) {
        let sigma = self.cfg.axis_prior_sigma_rad;
        if !(sigma > 0.0) {
            return;
        }
        let quarter = core::f64::consts::FRAC_PI_2;
        let axis = libm::round(self.x[0] / quarter) * quarter;
        let d = self.x[0] - axis;
        if libm::fabs(d) > 3.0 * sigma {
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
        self.axis_prior();
        self.t_s = self.next.0;
        self.last_accel = self.next.1;
        self.last_theta = theta;
        self.ready = true;
        true
    }
}

impl PlaneModel for MovingPivot {
    fn reset(&mut self) {
        if self.ready {
            let n = (libm::cos(self.x[0]), libm::sin(self.x[0]));
            self.vel.learn(n, self.x[2], libm::sqrt(self.p[(2, 2)].max(0.0)));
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
        self.pending = Some(Pending { x, p, grad, h, theta });
        Some(Prediction { range_m: h, variance_m2: var })
    }

    fn correct(&mut self, z_m: f64, r_m2: f64) -> f64 {
        let Some(Pending { x, p, grad, h, theta }) = self.pending.take() else { return z_m };
        let ph = p * grad;
        let s = grad.dot(&ph) + r_m2;
        let k = ph / s;
        self.x = x + k * (z_m - h);
        let p = p - k * ph.transpose();
        self.p = 0.5 * (p + p.transpose());
        self.t_s = self.next.0;
        self.last_accel = self.next.1;
        self.last_theta = theta;
        self.observe(&self.x, theta).map_or(z_m, |o| o.0)
    }

    fn coast(&mut self) {
        // The time advanced without a reading: keep the propagated state.
        if let Some(pd) = self.pending.take() {
            self.x = pd.x;
            self.p = pd.p;
            self.t_s = self.next.0;
            self.last_accel = self.next.1;
        }
    }

    fn at_sample(&mut self, _index: u64, t_s: f64, accel_m_s2: Option<[f64; 2]>) {
        if self.vel.t_s != Some(t_s) {
            self.vel.advance(t_s, accel_m_s2, &self.cfg);
        }
        self.next = (t_s, accel_m_s2);
    }
}

/// Probability that a hand that was walking (or still) at one sample is so at the next: the
/// bank's Markov switch, per sample.
const STAY: f64 = 0.98;

/// The walking model predicts unless the still one is at least this much more probable than
/// it (`vcane eval --split tune`: the tighter still model, chosen at even odds, fires on every
/// bob it has not yet been outvoted on; chosen at 0.8 it keeps 86 % recall on a still hand and
/// adds little to a walker's false alarms).
const WALK_DECIDES: f64 = 0.2;

/// For a hand that may walk or stand: two moving-pivot models of one kind (pitch only, or pitch
/// and acceleration), one for a still hand and one for the gait, and the probability that the hand walks (an interacting-models
/// filter reduced to its decision: the walking model predicts unless the still one is clearly
/// more probable ([`WALK_DECIDES`]), both are corrected, and
/// the probability is carried from one track to the next, as walking is).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct GaitBank {
    still: MovingPivot,
    walk: MovingPivot,
    p_walk: f64,
    pending: Option<(Option<Prediction>, Option<Prediction>)>,
}

impl GaitBank {
    /// A bank of `still` and `walk` (models of the same [`Motion`] with different gait sizes).
    pub fn new(still: MovingConfig, walk: MovingConfig) -> Self {
        GaitBank { still: MovingPivot::new(still), walk: MovingPivot::new(walk), p_walk: 0.5, pending: None }
    }

    /// The probability that the hand walks.
    pub fn p_walk(&self) -> f64 {
        self.p_walk
    }

    fn prior(&self) -> f64 {
        self.p_walk * STAY + (1.0 - self.p_walk) * (1.0 - STAY)
    }
}

/// Gaussian likelihood of `z` for a prediction plus observation variance `r`.
fn likelihood(p: &Prediction, z: f64, r: f64) -> f64 {
    let s = p.variance_m2 + r;
    let e = z - p.range_m;
    libm::exp(-0.5 * e * e / s) / libm::sqrt(s)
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
        self.still.init(pitch_rad, z_m, r_m2);
        self.walk.init(pitch_rad, z_m, r_m2);
    }

    fn predict(&mut self, pitch_rad: Option<f64>) -> Option<Prediction> {
        let (a, b) = (self.still.predict(pitch_rad), self.walk.predict(pitch_rad));
        self.pending = Some((a, b));
        match (a, b) {
            (Some(a), Some(b)) => Some(if self.prior() > WALK_DECIDES { b } else { a }),
            (a, b) => a.or(b),
        }
    }

    fn correct(&mut self, z_m: f64, r_m2: f64) -> f64 {
        let prior = self.prior();
        let Some((a, b)) = self.pending.take() else { return z_m };
        if let (Some(a), Some(b)) = (a, b) {
            let (ls, lw) = (likelihood(&a, z_m, r_m2), likelihood(&b, z_m, r_m2));
            let num = prior * lw;
            let den = num + (1.0 - prior) * ls;
            // Keep both hypotheses alive: a probability never quite reaches 0 or 1.
            self.p_walk = if den > 0.0 { (num / den).clamp(0.01, 0.99) } else { prior };
        }
        let fs = if a.is_some() { Some(self.still.correct(z_m, r_m2)) } else { None };
        let fw = if b.is_some() { Some(self.walk.correct(z_m, r_m2)) } else { None };
        match (fs, fw) {
            (Some(s), Some(w)) => {
                if self.p_walk > WALK_DECIDES {
                    w
                } else {
                    s
                }
            }
            (s, w) => s.or(w).unwrap_or(z_m),
        }
    }

    fn coast(&mut self) {
        self.p_walk = self.prior();
        self.pending = None;
        self.still.coast();
        self.walk.coast();
    }

    fn at_sample(&mut self, index: u64, t_s: f64, accel_m_s2: Option<[f64; 2]>) {
        self.still.at_sample(index, t_s, accel_m_s2);
        self.walk.at_sample(index, t_s, accel_m_s2);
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
            plane_noise: 0.0,
            pitch_sigma_rad: 0.0,
            forward_speed_prior_m_s: (0.0, 0.5),
            axis_prior_sigma_rad: 0.0,
            vertical_speed_sigma_m_s: 0.1,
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
            let acc = [0.0, -amp * w * w * (w * t).cos()];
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
        assert!(worst < 2e-3, "{worst}");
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
        m.axis_prior();
        let pulled = m.x[0] + std::f64::consts::FRAC_PI_2;
        assert!(pulled > 0.0 && pulled < 0.1 * 0.7, "{pulled}");
        // Farther than three sigmas from any axis: untouched.
        m.x[0] = -std::f64::consts::FRAC_PI_4;
        m.axis_prior();
        assert_eq!(m.x[0], -std::f64::consts::FRAC_PI_4);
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
