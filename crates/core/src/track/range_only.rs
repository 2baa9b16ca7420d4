//! A range-only model that tolerates a real hand: the angle, the angular speed and the tremor
//! are hidden states, and a small bank of filters covers the angle while it is still ambiguous.
//!
//! About the pivot, a plane at distance `rho` gives `D = rho / cos(psi + tremor)`, with `psi` the
//! hand's angle between the beam and the plane's normal (this is the identity behind Eq 8 and 9).
//! The state is `[rho, psi, omega, alpha, tremor, tremor rate]`: `psi` advances by `omega * dt`
//! between samples (`omega * dt` is the unknown angular step `gamma` of Eq 8), `omega` wanders
//! slowly (speed varies within a sweep) and turns with the angular acceleration `alpha`. The
//! hand's motion is modelled in time, from the samples' timestamps, so the same settings hold at
//! 15 Hz and at 100 Hz (and across uneven frame times). The 8-12 Hz physiological tremor is a
//! resonator driven by noise, with a stationary RMS of `tremor_rad`: at 15 Hz it is nearly a white
//! angle noise, seen through the local slope `dD/dpsi` (large on a floor seen at a shallow angle,
//! small on a wall seen head-on); at 100 Hz one wobble spans ten samples and the filter follows
//! it. The paper's Eq (9) model is the special case of a constant `omega` and no tremor.
//!
//! A few readings fix `rho` and `psi` only roughly when the range hardly changes (a wall seen
//! head-on at a slow pivot; two readings of a fast sensor a few milliseconds apart): `psi`'s sign
//! may not even be known. So a new track fits a line through its first readings until the slope
//! pins the angle (or a short time has passed), then starts a bank of [`BANK`] EKFs (iterated,
//! for the strong curvature in `psi`) spread over the plausible angles, weighted by how well each
//! predicts; the prediction handed to the gate is the bank's mixture (mean and variance), so an
//! ambiguous young track does not raise false alarms.
//!
//! The angular speed is the hand's, not the surface's: tracks that fix it well teach a long-run
//! speed, and a new track starts from that one when the last track ended where the speed was
//! poorly observed (a wall seen head-on, a turnaround, where it collapses towards zero). Once the
//! hand is known, a bank whose hypotheses drift apart by more than `LOST` (8 %) of the range stops
//! predicting, so the tracker starts again instead of accepting anything inside a huge gate.
//!
//! The hand's angle and tremor are carried too: built surroundings are mostly horizontal and
//! vertical, so a new track also tries the surfaces parallel and perpendicular to the last one
//! (psi unchanged or moved by 90 deg from the angle the last track ended at), which pins the
//! angle of a short surface (a riser, a tread, a curb) from its first readings instead of leaving
//! it to a few noisy ones. The rest of the bank keeps the generic spread for ramps and obstacles.

use nalgebra::{Matrix2, SMatrix, SVector, Vector2, Vector3};

use super::{PlaneModel, Prediction};

/// The model's arithmetic: single precision, which a Cortex-M4F's FPU does in hardware (its
/// double precision is a software routine per operation: five and a half times the instructions). Times
/// stay `f64` (a session's clock would lose its milliseconds in `f32` after a few hours), and so
/// does the line fit that starts a track (sums of squared times). Every build runs the same
/// single-precision operations, so the firmware's results are the host's.
type R = f32;
use core::f32::consts as fc;

/// The functions of [`R`].
mod fm {
    use super::R;
    pub fn sincos(x: R) -> (R, R) {
        libm::sincosf(x)
    }
    pub fn exp(x: R) -> R {
        libm::expf(x)
    }
    pub fn sqrt(x: R) -> R {
        libm::sqrtf(x)
    }
    pub fn fabs(x: R) -> R {
        libm::fabsf(x)
    }
    pub fn atan(x: R) -> R {
        libm::atanf(x)
    }
    pub fn cos(x: R) -> R {
        libm::cosf(x)
    }
    pub fn sin(x: R) -> R {
        libm::sinf(x)
    }
}

/// The state `[rho, psi, omega, alpha, tremor, tremor rate]`.
type Vs = SVector<R, 6>;
/// Its covariance.
type Ms = SMatrix<R, 6, 6>;

/// Centre of the physiological tremor band, hertz (8-12 Hz).
const TREMOR_HZ: R = 10.0;
/// Damping ratio of the tremor resonator: a band of about `2 * 0.1 * 10 = 2` Hz around the
/// centre, so a tremor at 8 or 12 Hz is followed as a slowly drifting phase (measured on `vcane
/// eval`: 0.2 loses 8 points of recall at 100 Hz, 0.07 gains 2 for a quarter more false
/// alarms).
const TREMOR_DAMPING: R = 0.1;

/// The tremor as a resonator driven by white noise, with a stationary RMS angle `sigma_rad`:
/// the transition over `dt_s` and its process noise (exact for the stationary process:
/// `Q = P - F P F^T`, `P = diag(sigma^2, (2 pi f sigma)^2)`).
fn tremor_step(dt_s: R, sigma_rad: R) -> (Matrix2<R>, Matrix2<R>) {
    let w0 = 2.0 * fc::PI * TREMOR_HZ;
    let a = TREMOR_DAMPING * w0;
    let wd = w0 * fm::sqrt(1.0 - TREMOR_DAMPING * TREMOR_DAMPING);
    let e = fm::exp(-a * dt_s);
    let (sn, cs) = fm::sincos(wd * dt_s);
    let f = Matrix2::new(e * (cs + a / wd * sn), e * sn / wd, -e * w0 * w0 / wd * sn, e * (cs - a / wd * sn));
    let p = tremor_stationary(sigma_rad);
    let q = p - f * p * f.transpose();
    (f, 0.5 * (q + q.transpose()))
}

/// The tremor's stationary covariance.
fn tremor_stationary(sigma_rad: R) -> Matrix2<R> {
    let w0 = 2.0 * fc::PI * TREMOR_HZ;
    Matrix2::new(sigma_rad * sigma_rad, 0.0, 0.0, (w0 * sigma_rad) * (w0 * sigma_rad))
}

/// The transition over one step, `I` but for `[1,2] = dt`, `[1,3] = dt^2/2`, `[2,3] = dt` and
/// the tremor's 2x2 block `[4..6, 4..6]`, with products that skip its structural zeros (the
/// dense 6x6 products were most of the model's cost, on a Cortex-M4F and on a PC).
#[derive(Clone, Copy, Debug)]
struct Transition {
    dt: R,
    half_dt2: R,
    ft: Matrix2<R>,
}

impl Transition {
    /// `F x`.
    fn apply(&self, x: &Vs) -> Vs {
        let (dt, h, ft) = (self.dt, self.half_dt2, &self.ft);
        Vs::new(
            x[0],
            x[1] + dt * x[2] + h * x[3],
            x[2] + dt * x[3],
            x[3],
            ft[(0, 0)] * x[4] + ft[(0, 1)] * x[5],
            ft[(1, 0)] * x[4] + ft[(1, 1)] * x[5],
        )
    }

    /// `F P F^T` of a symmetric `P`: the upper triangle, mirrored (so exactly symmetric).
    fn propagate(&self, p: &Ms) -> Ms {
        let (dt, h, ft) = (self.dt, self.half_dt2, &self.ft);
        // Row `i` of `F` applied to column `j` of `P` (`(F P)[i, j]`).
        let fp = |i: usize, j: usize| match i {
            1 => p[(1, j)] + dt * p[(2, j)] + h * p[(3, j)],
            2 => p[(2, j)] + dt * p[(3, j)],
            4 => ft[(0, 0)] * p[(4, j)] + ft[(0, 1)] * p[(5, j)],
            5 => ft[(1, 0)] * p[(4, j)] + ft[(1, 1)] * p[(5, j)],
            _ => p[(i, j)],
        };
        let mut a = Ms::zeros();
        for j in 0..6 {
            for i in 0..6 {
                a[(i, j)] = fp(i, j);
            }
        }
        // `(F P) F^T`: row `j` of `F` applied to row `i` of `F P`.
        let mut r = Ms::zeros();
        for j in 0..6 {
            for i in 0..=j {
                let v = match j {
                    1 => a[(i, 1)] + dt * a[(i, 2)] + h * a[(i, 3)],
                    2 => a[(i, 2)] + dt * a[(i, 3)],
                    4 => ft[(0, 0)] * a[(i, 4)] + ft[(0, 1)] * a[(i, 5)],
                    5 => ft[(1, 0)] * a[(i, 4)] + ft[(1, 1)] * a[(i, 5)],
                    _ => a[(i, j)],
                };
                r[(i, j)] = v;
                r[(j, i)] = v;
            }
        }
        r
    }
}

/// The gradient of the predicted range, `[1/c, s, 0, 0, s, 0]` with `s = rho sin / cos^2`
/// ([`RangeOnly::observe`]): the tremor adds to the angle, so its slope is the angle's.
#[derive(Clone, Copy, Debug, PartialEq)]
struct Grad {
    inv_cos: R,
    slope: R,
}

impl Grad {
    /// `g . v`.
    fn dot(&self, v: &Vs) -> R {
        self.inv_cos * v[0] + self.slope * (v[1] + v[4])
    }

    /// `P g`, from `P`'s column 0 and the sum of its columns 1 and 4 (see [`Columns`]).
    fn times(&self, c: &Columns) -> Vs {
        c.first * self.inv_cos + c.angle * self.slope
    }
}

/// The columns of a covariance that its products with a [`Grad`] need.
struct Columns {
    first: Vs,
    angle: Vs,
}

impl Columns {
    fn of(p: &Ms) -> Self {
        Columns { first: p.column(0).into_owned(), angle: p.column(1) + p.column(4) }
    }
}

/// Number of hypotheses in the bank.
pub const BANK: usize = 7;

/// Relative uncertainty of the speed below which a track teaches the long-run speed.
const SPEED_PINNED: R = 0.1;
/// Time constant of the long-run speed, seconds (a weight of 0.05 a sample at 15 Hz).
const SPEED_TAU_S: R = 1.3;
/// Relative uncertainty of the long-run speed when a track starts from it (the hand's speed
/// varies by about 20 % within a sweep).
const SPEED_SPREAD: R = 0.25;

/// Spread of the prediction, relative to range, beyond which the track is lost (measured on
/// `vcane eval`: 5 % restarts too often, 13 % keeps lost tracks).
const LOST: R = 0.08;

/// Share of the bank's weight given to the hypotheses that the new surface is parallel or
/// perpendicular to the last one, when the hand's angle is known.
const MANHATTAN_SHARE: R = 0.7;
/// Time over which the last track's angle is carried to a new one, seconds (6 samples at 15 Hz).
const HAND_MEMORY_S: R = 0.4;

/// Time over which the last track's tremor is carried to a new one, seconds.
const TREMOR_MEMORY_S: R = 1.0;

/// The hand at the last tracked sample (from the bank's leading hypothesis), carried into the
/// next track: the beam's angle to the surface's normal, the speed, and the tremor (angle and
/// rate).
#[derive(Clone, Copy, Debug, PartialEq)]
struct HandAngle {
    t_s: f64,
    psi: R,
    psi_var: R,
    omega: R,
    tremor_x: Vector2<R>,
    tremor_p: Matrix2<R>,
}

/// Angle over which a hand slows into a turnaround, radians (the scale of
/// [`RangeOnly::turn_jerk`]).
const TURN_RAD: R = 0.26;

/// How well the readings that start a track must fix `tan(psi)` (one sigma) before it starts,
/// unless INIT_MAX_S has passed.
const INIT_TAN: R = 0.5;
/// Longest time a track waits for its first readings to fix the angle, seconds.
const INIT_MAX_S: R = 0.15;

/// Nearest plane a hypothesis may put to the pivot, metres: nothing the cane sees passes
/// within a forearm of the wrist.
const RHO_MIN_M: R = 0.25;

/// Weight below which a hypothesis is dropped.
const PRUNE: R = 1e-6;

/// One hypothesis of the bank.
#[derive(Clone, Copy, Debug, PartialEq)]
struct Hyp {
    x: Vs,
    p: Ms,
    w: R,
    prior: Option<Prior>,
}

/// The prior of the last prediction.
#[derive(Clone, Copy, Debug, PartialEq)]
struct Prior {
    x: Vs,
    p: Ms,
    grad: Grad,
    h: R,
    s: R,
}

const DEAD: Hyp = Hyp {
    x: Vs::from_array_storage(nalgebra::ArrayStorage([[0.0; 6]])),
    p: Ms::from_array_storage(nalgebra::ArrayStorage([[0.0; 6]; 6])),
    w: 0.0,
    prior: None,
};

/// A bank of EKFs on `[rho, psi, omega, alpha, tremor, tremor rate]`.
///
/// The angular speed and the tremor are properties of the hand, not of the surface: they are
/// carried from one track to the next, so a new track starts from a few samples.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RangeOnly {
    bank: [Hyp; BANK],
    fit: InitFit,
    ready: bool,
    /// Angular speed of the current track, radians per second, and its variance.
    omega: R,
    omega_var: R,
    /// The hand's long-run angular speed, radians per second, learned from tracks that fix it.
    speed: R,
    speed_known: bool,
    /// Time of the sample being processed, of the bank's state, and the typical sample period
    /// (for a repeated timestamp), seconds.
    now_s: f64,
    state_s: f64,
    period_s: f64,
    /// The hand at the last sample tracked.
    hand: Option<HandAngle>,
    /// Sensor ahead of the pivot along the beam, metres.
    offset_forward_m: R,
    /// RMS angle of the hand's 8-12 Hz tremor, radians.
    tremor_rad: R,
    /// Relative change of the angular speed over one second, as a random walk (speed variation).
    rate_noise: R,
    /// How freely the hand's angular acceleration changes (see [`RangeOnly::new`]).
    turn_jerk: R,
}

/// Readings that start a track: a least-squares line of range against time (fixed size).
#[derive(Clone, Copy, Debug, PartialEq)]
struct InitFit {
    t0_s: f64,
    n: u32,
    s_t: f64,
    s_d: f64,
    s_tt: f64,
    s_td: f64,
    s_r: f64,
    t_n: f64,
}

/// The fitted line at the first and the newest reading of an [`InitFit`].
struct Line {
    t_n: f64,
    d_0: f64,
    d_n: f64,
    var_0: f64,
    var_n: f64,
    var_slope: f64,
}

impl InitFit {
    const EMPTY: InitFit =
        InitFit { t0_s: 0.0, n: 0, s_t: 0.0, s_d: 0.0, s_tt: 0.0, s_td: 0.0, s_r: 0.0, t_n: 0.0 };

    fn add(&mut self, t: f64, d: f64, r: f64) {
        self.n += 1;
        self.s_t += t;
        self.s_d += d;
        self.s_tt += t * t;
        self.s_td += t * d;
        self.s_r += r;
        self.t_n = t;
    }

    /// The line through the readings (at least two, spread in time).
    fn line(&self) -> Option<Line> {
        if self.n < 2 {
            return None;
        }
        let n = self.n as f64;
        let (tm, dm) = (self.s_t / n, self.s_d / n);
        let stt = self.s_tt - n * tm * tm;
        if !(stt > 1e-12) {
            return None;
        }
        let b = (self.s_td - n * tm * dm) / stt;
        let r = self.s_r / n;
        let at = |t: f64| (dm + b * (t - tm), r * (1.0 / n + (t - tm) * (t - tm) / stt));
        let ((d_0, var_0), (d_n, var_n)) = (at(0.0), at(self.t_n));
        Some(Line { t_n: self.t_n, d_0, d_n, var_0, var_n, var_slope: r / stt })
    }
}

/// `[rho, psi, step]` for the second of two pivot-frame ranges one angular step `omega` apart:
/// `D2 / D1 = cos(psi - omega) / cos(psi) = cos(omega) + tan(psi) sin(omega)`.
fn solve2(d1: R, d2: R, omega: R) -> Option<Vector3<R>> {
    let w = omega.abs().max(1e-5);
    let psi = fm::atan((d2 / d1 - fm::cos(w)) / fm::sin(w));
    let rho = d2 * fm::cos(psi);
    (rho > 0.0 && rho.is_finite()).then_some(Vector3::new(rho, psi, w))
}

impl RangeOnly {
    /// A fresh model; `omega0_rad_s` is the first guess of the angular speed, radians per second
    /// (taken with a 100 % uncertainty, then learned); `rate_noise` the relative change of the
    /// speed over a second.
    ///
    /// `turn_jerk` lets the angular speed change smoothly, as a hand does when it slows into a
    /// turnaround and speeds up out of it: 1 allows a hand that goes from its full speed to a
    /// standstill over about 15 deg (a lab pivot's smooth turnarounds), 0 keeps the step steady
    /// but for `rate_noise`. A larger value follows turnarounds and absorbs more of the gentle
    /// creases too (measured on `vcane eval`).
    pub fn new(
        offset_forward_m: f64,
        tremor_rad: f64,
        rate_noise: f64,
        omega0_rad_s: f64,
        turn_jerk: f64,
    ) -> Self {
        let (offset_forward_m, tremor_rad, rate_noise, turn_jerk) =
            (offset_forward_m as R, tremor_rad as R, rate_noise as R, turn_jerk as R);
        let omega0_rad_s = omega0_rad_s as R;
        RangeOnly {
            bank: [DEAD; BANK],
            fit: InitFit::EMPTY,
            ready: false,
            omega: omega0_rad_s,
            omega_var: omega0_rad_s * omega0_rad_s,
            speed: omega0_rad_s,
            speed_known: false,
            now_s: 0.0,
            state_s: 0.0,
            period_s: 0.0,
            hand: None,
            offset_forward_m,
            tremor_rad,
            rate_noise,
            turn_jerk,
        }
    }

    /// The angular speed of the current track: estimate and variance, radians per second.
    pub fn speed_estimate(&self) -> (f64, f64) {
        (f64::from(self.omega), f64::from(self.omega_var))
    }

    /// The hand's long-run angular speed, radians per second, once a track has fixed it.
    pub fn long_run_speed(&self) -> Option<f64> {
        self.speed_known.then_some(f64::from(self.speed))
    }

    /// Time from `from_s` to the sample being processed, seconds: a repeated (or backwards)
    /// timestamp counts as one typical period.
    fn elapsed(&self, from_s: f64) -> R {
        let dt = self.now_s - from_s;
        (if dt > 0.0 { dt } else { self.period_s.max(1e-6) }) as R
    }

    /// Predicted range and its gradient for a state.
    fn observe(&self, x: &Vs) -> Option<(R, Grad)> {
        let (rho, psi) = (x[0], x[1] + x[4]);
        let (s, c) = fm::sincos(psi);
        if c < 0.03 || !(rho >= RHO_MIN_M) {
            // Grazing, or a plane through the hand. At a slow pivot the speed and the angle of
            // a surface seen near grazing trade against each other (the curvature is about
            // `2 D (omega tan psi)^2` either way): a bank left free slides to a slow hand and a
            // plane a few centimetres from the pivot, whose tremor-swollen gate absorbs every
            // edge (`vcane eval`: 87 % -> 91 % of the real hand's transitions found).
            return None;
        }
        let ic = 1.0 / c;
        let h = rho * ic - self.offset_forward_m;
        let slope = rho * s * ic * ic;
        (h > 0.0).then_some((h, Grad { inv_cos: ic, slope }))
    }

    /// The hand's speed the jerk noise is relative to, radians per second.
    fn speed_scale(&self) -> R {
        if self.speed_known { self.speed } else { fm::fabs(self.omega) }
    }

    /// The hand's tremor now: carried from the last track, or the stationary prior.
    fn tremor_now(&self) -> (Vector2<R>, Matrix2<R>) {
        let since = |h: &HandAngle| (self.now_s - h.t_s) as R;
        match self.hand {
            Some(h) if since(&h) < TREMOR_MEMORY_S => {
                let (f, q) = tremor_step(since(&h).max(0.0), self.tremor_rad);
                (f * h.tremor_x, f * h.tremor_p * f.transpose() + q)
            }
            _ => (Vector2::zeros(), tremor_stationary(self.tremor_rad)),
        }
    }

    /// A hypothesis from the newest pivot-frame range `d2` (variance `r_m2`), the beam's actual
    /// angle to the plane's normal `psi` (variance `var_psi`, tremor included), the speed
    /// `omega` and the tremor now (`tremor`, from [`RangeOnly::tremor_now`]), with weight `w`.
    #[allow(clippy::too_many_arguments)]
    fn start(
        &self,
        d2: R,
        r_m2: R,
        psi: R,
        var_psi: R,
        omega: R,
        tremor: (Vector2<R>, Matrix2<R>),
        w: R,
    ) -> Hyp {
        let (sp, cp) = fm::sincos(psi);
        let (tx, tp) = tremor;
        // From (d2, psi, omega, alpha, tremor, tremor rate): rho = d2 cos(psi), and the
        // hand's own angle is the beam's without the tremor.
        let mut j = Ms::identity();
        j[(0, 0)] = cp;
        j[(0, 1)] = -d2 * sp;
        j[(1, 4)] = -1.0;
        let speed = self.speed_scale();
        let a = self.turn_jerk * speed * speed / TURN_RAD;
        let mut sig = Ms::zeros();
        sig[(0, 0)] = r_m2;
        sig[(1, 1)] = var_psi;
        sig[(2, 2)] = self.omega_var;
        sig[(3, 3)] = a * a;
        sig.fixed_view_mut::<2, 2>(4, 4).copy_from(&tp);
        let x = Vs::from_column_slice(&[d2 * cp, psi - tx[0], omega, 0.0, tx[0], tx[1]]);
        Hyp { x, p: j * sig * j.transpose(), w, prior: None }
    }
}

impl PlaneModel for RangeOnly {
    fn reset(&mut self) {
        // A new track starts from the hand's long-run speed: the last track may have ended where
        // its step was poorly observed (a wall seen head-on, a turnaround).
        if self.speed_known && self.omega_var > (SPEED_PINNED * self.omega) * (SPEED_PINNED * self.omega) {
            self.omega = self.speed;
            self.omega_var = (SPEED_SPREAD * self.speed) * (SPEED_SPREAD * self.speed);
        }
        self.fit = InitFit::EMPTY;
        self.ready = false;
        self.bank = [DEAD; BANK];
    }

    fn ready(&self) -> bool {
        self.ready
    }

    fn init(&mut self, _pitch_rad: Option<f64>, z_m: f64, r_m2: f64) {
        if self.fit.n == 0 {
            self.fit.t0_s = self.now_s;
        }
        self.fit.add(self.now_s - self.fit.t0_s, z_m + f64::from(self.offset_forward_m), r_m2);
        let Some(line) = self.fit.line() else { return };
        let span = line.t_n as R;
        let (d1, d2, r1, r_m2, var_slope) =
            (line.d_0 as R, line.d_n as R, line.var_0 as R, line.var_n as R, line.var_slope as R);
        // Two readings a few milliseconds apart (a fast sensor, a slow hand) say nothing of the
        // surface's angle: collect readings until the fitted slope pins `tan(psi)` to about
        // INIT_TAN, or for at most INIT_MAX_S.
        let d_omega = d2 * fm::fabs(self.omega).max(1e-6);
        if var_slope > (INIT_TAN * d_omega) * (INIT_TAN * d_omega) && span < INIT_MAX_S {
            return;
        }
        let dt = span.max(1e-6);
        let step = self.omega * dt;
        let Some(x0) = solve2(d1, d2, step) else {
            self.fit = InitFit::EMPTY;
            return;
        };
        self.state_s = self.now_s;
        // How well the fitted slope fixes psi (numerical Jacobian), plus tremor.
        let sb = fm::sqrt(var_slope) * dt;
        let sw = fm::sqrt(self.omega_var) * dt;
        let mut var_psi = 2.0 * self.tremor_rad * self.tremor_rad;
        for (a, b, w) in [(d1, d2 + sb, step), (d1, d2, step + sw)] {
            if let Some(xk) = solve2(a, b, w) {
                var_psi += (xk[1] - x0[1]) * (xk[1] - x0[1]);
            }
        }
        let sd = fm::sqrt(var_psi).min(1.2);
        let limit = (80.0 as R).to_radians();
        let tremor = self.tremor_now();
        // Built surroundings are mostly horizontal and vertical: with the hand's angle carried
        // from the last track, the new surface is likely parallel or perpendicular to the old
        // one, which fixes psi from the readings at once.
        let mut n_m = 0;
        let mut m_share = 0.0;
        if let Some(h) = self.hand {
            let since = (self.now_s - h.t_s) as R;
            if self.speed_known && fm::fabs(since) <= HAND_MEMORY_S {
                let psi_a = h.psi + since * h.omega + tremor.0[0];
                let var =
                    h.psi_var + since * since * self.omega_var + 2.0 * self.tremor_rad * self.tremor_rad;
                for delta in [0.0, fc::FRAC_PI_2, -fc::FRAC_PI_2] {
                    let psi = psi_a + delta;
                    if fm::fabs(psi) >= limit {
                        continue;
                    }
                    // How well the first reading agrees.
                    let pred1 = |d2: R, psi: R, w: R| d2 * fm::cos(psi) / fm::cos(psi - w);
                    let w = h.omega * dt;
                    let p1 = pred1(d2, psi, w);
                    let e = 1e-6;
                    let dd2 = (pred1(d2 + e, psi, w) - p1) / e;
                    let dpsi = (pred1(d2, psi + e, w) - p1) / e;
                    let dw = (pred1(d2, psi, w + e) - p1) / e;
                    let s = r1 + dd2 * dd2 * r_m2 + dpsi * dpsi * var + dw * dw * self.omega_var * dt * dt;
                    let nu = d1 - p1;
                    let lik = fm::exp(-0.5 * nu * nu / s);
                    self.bank[n_m] = self.start(d2, r_m2, psi, var, h.omega, tremor, lik);
                    n_m += 1;
                }
                if n_m > 0 {
                    m_share = MANHATTAN_SHARE;
                }
            }
        }
        // The rest of the bank spreads over +-2.4 sigma of psi (within +-80 deg), each with a
        // share of it.
        let spacing = 0.8 * sd;
        let n_g = BANK - n_m;
        let mut g_total = 0.0;
        for k in 0..n_g {
            let off = (k as R - (n_g as R - 1.0) / 2.0) * spacing;
            let psi = (x0[1] + off).clamp(-limit, limit);
            let w = fm::exp(-0.5 * (off / sd) * (off / sd));
            g_total += w;
            self.bank[n_m + k] = self.start(d2, r_m2, psi, spacing * spacing, x0[2] / dt, tremor, w);
        }
        for h in &mut self.bank[n_m..] {
            h.w *= (1.0 - m_share) / g_total;
        }
        for h in &mut self.bank[..n_m] {
            h.w *= m_share / n_m as R;
        }
        let total: R = self.bank.iter().map(|h| h.w).sum();
        for h in &mut self.bank {
            h.w /= total;
        }
        self.ready = true;
        self.fit = InitFit::EMPTY;
    }

    fn predict(&mut self, _pitch_rad: Option<f64>) -> Option<Prediction> {
        let dt = self.elapsed(self.state_s);
        let (ft, qt) = tremor_step(dt, self.tremor_rad);
        let f = Transition { dt, half_dt2: 0.5 * dt * dt, ft };
        // The acceleration is a random walk: slowing from a speed `w` to a standstill over a time
        // `T = TURN_RAD / w` takes a deceleration of `w / T`, which a random walk of intensity
        // `w / T^1.5` (per square-root second) reaches within about `T`.
        let w = self.speed_scale();
        let u = w / TURN_RAD;
        let jerk = self.turn_jerk * w * u * fm::sqrt(u);
        let jerk2 = jerk * jerk * dt;
        let (mut mean, mut second, mut wsum) = (0.0, 0.0, 0.0);
        for k in 0..BANK {
            let (weight, x, p) = (self.bank[k].w, &self.bank[k].x, &self.bank[k].p);
            if weight <= 0.0 {
                continue;
            }
            let (xp, mut pp) = (f.apply(x), f.propagate(p));
            let q = self.rate_noise * xp[2];
            pp[(2, 2)] += q * q * dt;
            pp[(3, 3)] += jerk2;
            pp[(4, 4)] += qt[(0, 0)];
            pp[(4, 5)] += qt[(0, 1)];
            pp[(5, 4)] += qt[(0, 1)];
            pp[(5, 5)] += qt[(1, 1)];
            match self.observe(&xp) {
                Some((h, g)) => {
                    let s = g.dot(&g.times(&Columns::of(&pp)));
                    self.bank[k].prior = Some(Prior { x: xp, p: pp, grad: g, h, s });
                    mean += weight * h;
                    second += weight * (s + h * h);
                    wsum += weight;
                }
                None => self.bank[k] = DEAD,
            }
        }
        if wsum <= 0.0 {
            return None;
        }
        let m = mean / wsum;
        let var = (second / wsum - m * m).max(0.0);
        // A bank whose hypotheses have drifted this far apart no longer knows the surface: a
        // gate that wide would accept anything. Start again (silently; it is not an edge). A
        // first track, before the hand's step is known, may be that wide while it learns it.
        if self.speed_known && var > (LOST * m) * (LOST * m) {
            return None;
        }
        Some(Prediction { range_m: f64::from(m), variance_m2: f64::from(var), slope_m_rad: 0.0 })
    }

    fn correct(&mut self, z_in: f64, r_m2: f64) -> f64 {
        let (z_m, r_m2) = (z_in as R, r_m2 as R);
        // Likelihood of the reading under each hypothesis as `exp(expo) / sqrt(var)`, scaled by
        // the largest exponent: a reading far from every one of them (yet inside the mixture's
        // gate) must not underflow every weight to zero.
        let mut expo = [R::NEG_INFINITY; BANK];
        let mut var = [1.0; BANK];
        let mut filtered = [z_m; BANK];
        for k in 0..BANK {
            let Some(Prior { x: xp, p: pp, grad, h, s }) = self.bank[k].prior.take() else { continue };
            let nu = z_m - h;
            var[k] = s + r_m2;
            expo[k] = -0.5 * nu * nu / var[k];
            // Iterated EKF: re-linearise at the updated state.
            let cols = Columns::of(&pp);
            let (mut x, mut g, mut hx) = (xp, grad, h);
            let (mut ph, mut denom) = (Vs::zeros(), 1.0);
            for _ in 0..3 {
                ph = g.times(&cols);
                denom = g.dot(&ph) + r_m2;
                let next = xp + ph * ((z_m - hx - g.dot(&(xp - x))) / denom);
                let step = fm::fabs(next[1] - x[1]) + fm::fabs(next[0] - x[0]) / next[0];
                match self.observe(&next) {
                    Some((h2, g2)) => {
                        x = next;
                        hx = h2;
                        g = g2;
                    }
                    None => break,
                }
                if step < 1e-6 {
                    break; // converged: another pass would not move the state
                }
            }
            filtered[k] = hx;
            // `P - K (P g)^T` with `K = P g / denom`: symmetric, so the upper triangle, mirrored.
            let hyp = &mut self.bank[k];
            hyp.x = x;
            for j in 0..6 {
                let c = ph[j] / denom;
                for i in 0..=j {
                    let v = pp[(i, j)] - ph[i] * c;
                    hyp.p[(i, j)] = v;
                    hyp.p[(j, i)] = v;
                }
            }
        }
        let best = expo.iter().fold(R::NEG_INFINITY, |a, &b| a.max(b));
        let mut total = 0.0;
        for k in 0..BANK {
            let hyp = &mut self.bank[k];
            hyp.w =
                if expo[k].is_finite() { hyp.w * fm::exp(expo[k] - best) / fm::sqrt(var[k]) } else { 0.0 };
            total += hyp.w;
        }
        if !(total > 0.0) {
            // No hypothesis was predicting (or the reading was not finite).
            return z_in;
        }
        let (mut est, mut omega, mut omega_var) = (0.0, 0.0, 0.0);
        for (hyp, h) in self.bank.iter_mut().zip(filtered) {
            let w = hyp.w / total;
            if w < PRUNE {
                *hyp = DEAD;
                continue;
            }
            hyp.w = w;
            est += w * h;
            omega += w * hyp.x[2].abs();
            omega_var += w * hyp.p[(2, 2)];
        }
        let lead_k = (0..BANK).fold(0, |a, k| if self.bank[k].w > self.bank[a].w { k } else { a });
        let lead = &self.bank[lead_k];
        self.hand = Some(HandAngle {
            t_s: self.now_s,
            psi: lead.x[1],
            psi_var: lead.p[(1, 1)],
            omega: lead.x[2],
            tremor_x: lead.x.fixed_rows::<2>(4).into_owned(),
            tremor_p: lead.p.fixed_view::<2, 2>(4, 4).into_owned(),
        });
        let dt = self.elapsed(self.state_s);
        self.state_s = self.now_s;
        self.omega = omega;
        self.omega_var = omega_var + (self.rate_noise * omega) * (self.rate_noise * omega) * dt;
        // Learn the long-run speed only where this track pins the step down.
        if omega_var < (SPEED_PINNED * omega) * (SPEED_PINNED * omega) {
            let gain = (dt / SPEED_TAU_S).min(1.0);
            self.speed = if self.speed_known { self.speed + gain * (omega - self.speed) } else { omega };
            self.speed_known = true;
        }
        f64::from(est)
    }

    fn at_sample(&mut self, _index: u64, t_s: f64, _accel_m_s2: Option<[f64; 2]>) {
        let dt = t_s - self.now_s;
        if dt > 0.0 && dt.is_finite() {
            // The typical period, for a repeated timestamp.
            self.period_s = if self.period_s > 0.0 { self.period_s + 0.1 * (dt - self.period_s) } else { dt };
        }
        if t_s.is_finite() {
            self.now_s = t_s;
        }
    }

    fn coast(&mut self) {
        let mut any = false;
        for hyp in &mut self.bank {
            if let Some(pr) = hyp.prior.take() {
                hyp.x = pr.x;
                hyp.p = pr.p;
                any = true;
            }
        }
        if any {
            self.state_s = self.now_s;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The structured products are the dense ones (to rounding) on random symmetric
    /// covariances, transitions and states.
    #[test]
    fn the_structured_products_are_the_dense_ones() {
        let mut seed = 0x9E37_79B9_7F4A_7C15u64;
        let mut value = || {
            seed ^= seed << 13;
            seed ^= seed >> 7;
            seed ^= seed << 17;
            let u = (seed >> 11) as f64 / (1u64 << 53) as f64 - 0.5;
            (u * libm::exp(10.0 * u)) as R
        };
        // Single precision: rounding of a few operations on terms up to the largest.
        let close = |a: &[R], b: &[R]| {
            let scale = b.iter().fold(1e-30 as R, |m, v| m.max(v.abs()));
            a.iter().zip(b).all(|(x, y)| (x - y).abs() <= 1e-5 * scale)
        };
        for round in 0..10_000 {
            let ft = Matrix2::from_fn(|_, _| value());
            let dt = value().abs() + 1e-3;
            let mut dense = Ms::identity();
            dense[(1, 2)] = dt;
            dense[(1, 3)] = 0.5 * dt * dt;
            dense[(2, 3)] = dt;
            dense.fixed_view_mut::<2, 2>(4, 4).copy_from(&ft);
            let f = Transition { dt, half_dt2: dense[(1, 3)], ft };
            let a = Ms::from_fn(|_, _| value());
            let p = a * a.transpose();
            let x = Vs::from_fn(|_, _| value());
            let g = Grad { inv_cos: value(), slope: value() };
            let gd = Vs::new(g.inv_cos, g.slope, 0.0, 0.0, g.slope, 0.0);
            let fpf = f.propagate(&p);
            assert_eq!(fpf, fpf.transpose(), "round {round}");
            assert!(close(f.apply(&x).as_slice(), (dense * x).as_slice()), "round {round}");
            assert!(close(fpf.as_slice(), (dense * p * dense.transpose()).as_slice()), "round {round}");
            assert!(close(g.times(&Columns::of(&p)).as_slice(), (p * gd).as_slice()), "round {round}");
            assert!(
                close(&[g.dot(&x)], &[gd.dot(&x)])
                    || (g.dot(&x) - gd.dot(&x)).abs() < 1e-5 * x.amax() * gd.amax()
            );
        }
    }

    #[test]
    fn two_ranges_and_the_step_give_the_plane() {
        let (rho, psi0, w): (R, R, R) = (1.0, 0.9, 0.02);
        let x = solve2(rho / psi0.cos(), rho / (psi0 + w).cos(), w).unwrap();
        assert!((x[0] - rho).abs() < 1e-4, "{x:?}");
        assert!((x[1] - (psi0 + w)).abs() < 1e-4);
    }

    /// A steady pivot over a plane, with and without a wrong first guess of the step and with
    /// the angle ambiguous (a wall seen nearly head-on).
    fn converges(psi0: f64, guess: f64) {
        let (rho, w) = (2.0f64, 0.006f64);
        let mut m = RangeOnly::new(0.0, 0.0, 0.01, guess * w, 0.0);
        let r = 1e-6; // 1 mm
        let d = |i: usize| rho / (psi0 + w * i as f64).cos();
        // One sample a second: the speeds are radians per sample.
        for i in 0..2 {
            m.at_sample(i as u64, i as f64, None);
            m.init(None, d(i), r);
        }
        for i in 2..80 {
            m.at_sample(i as u64, i as f64, None);
            let p = m.predict(None).unwrap();
            if i > 40 {
                assert!((p.range_m - d(i)).abs() < 1e-3 * d(i), "{i}: {} vs {}", p.range_m, d(i));
            }
            // The mixture never claims more confidence than the error it makes.
            let nis = (p.range_m - d(i)).powi(2) / (p.variance_m2 + r);
            assert!(nis < 16.0, "{i}: nis {nis}");
            m.correct(d(i), r);
        }
    }

    #[test]
    fn a_new_track_starts_from_the_long_run_step_when_the_last_one_lost_it() {
        let (w, r) = (0.008f64, 1e-6);
        let mut m = RangeOnly::new(0.0, 0.0, 0.02, 0.01, 0.0);
        // A floor seen at a steep angle fixes the step well.
        let d = |i: usize| 1.0 / (1.0 + w * i as f64).cos();
        for i in 0..2 {
            m.at_sample(i as u64, i as f64, None);
            m.init(None, d(i), r);
        }
        for i in 2..60 {
            m.at_sample(i as u64, i as f64, None);
            m.predict(None).unwrap();
            m.correct(d(i), r);
        }
        let learned = m.long_run_speed().expect("the floor fixes the speed");
        assert!((learned - w).abs() < 0.2 * w, "{learned} vs {w}");
        // A wall seen head-on by a hand that has (nearly) stopped: a flat profile, the step
        // unobservable; the next track must not inherit what this one made of it.
        m.reset();
        for i in 60..62 {
            m.at_sample(i, i as f64, None);
            m.init(None, 2.0, r);
        }
        for i in 62..100 {
            m.at_sample(i, i as f64, None);
            m.predict(None).unwrap();
            m.correct(2.0, r);
        }
        m.reset();
        let (start, var) = m.speed_estimate();
        assert!((start - learned).abs() < 0.05 * learned, "{start} vs {learned}");
        assert!(var.sqrt() > 0.1 * learned, "the start keeps an honest spread: {var}");
    }

    #[test]
    fn a_bank_spread_wider_than_lost_stops_predicting_once_the_hand_is_known() {
        // A steep floor and a step known only to 100 %: the hypotheses disagree by ~10 % of range.
        let (psi0, w, r) = (1.2f64, 0.05f64, 1e-6);
        let start = |known: bool| {
            let mut m = RangeOnly::new(0.0, 0.0, 0.02, w, 0.0);
            m.speed_known = known;
            m.at_sample(0, 0.0, None);
            m.init(None, 1.0 / psi0.cos(), r);
            m.at_sample(1, 1.0, None);
            m.init(None, 1.0 / (psi0 + 0.3 * w).cos(), r);
            m.at_sample(2, 2.0, None);
            m.predict(None)
        };
        // Before any track has taught the hand's speed, a wide first track must be allowed to
        // learn it...
        let p = start(false).expect("an untaught bank predicts");
        assert!(p.variance_m2.sqrt() > f64::from(LOST) * p.range_m, "{p:?}");
        // ...afterwards a bank that wide has lost the surface and says so.
        assert_eq!(start(true), None);
    }

    /// A floor 1 m below the pivot, then (at sample `edge`) a wall 1.5 m ahead, pitch rising
    /// `w` a sample from -75 deg.
    fn floor_then_wall(i: usize, w: f64) -> f64 {
        let pitch = -75f64.to_radians() + w * i as f64;
        let floor = 1.0 / libm::sin(-pitch);
        let wall = 1.5 / libm::cos(pitch);
        floor.min(wall)
    }

    #[test]
    fn a_track_after_an_edge_starts_from_the_hand_angle() {
        // Readings declared 1 cm noisy: two of them hardly fix a surface's angle on their own.
        let (w, r) = (0.02f64, 1e-4);
        let edge = (0..200).find(|&i| floor_then_wall(i, w) > floor_then_wall(i + 1, w)).unwrap() + 1;
        let first_spread = |carry: bool| {
            // At 15 Hz.
            let mut m = RangeOnly::new(0.0, 0.0, 0.0775, w * 15.0, 0.0);
            for i in 0..edge {
                m.at_sample(i as u64, i as f64 / 15.0, None);
                if !m.ready() {
                    m.init(None, floor_then_wall(i, w), r);
                } else {
                    m.predict(None).unwrap();
                    m.correct(floor_then_wall(i, w), r);
                }
            }
            assert!(m.speed_known, "the floor teaches the step");
            m.reset();
            if !carry {
                m.hand = None;
            }
            let mut i = edge;
            while !m.ready() {
                m.at_sample(i as u64, i as f64 / 15.0, None);
                m.init(None, floor_then_wall(i, w), r);
                i += 1;
            }
            let mut sd = [0.0; 3];
            for (k, i) in (i..i + 3).enumerate() {
                m.at_sample(i as u64, i as f64 / 15.0, None);
                let p = m.predict(None).unwrap();
                assert!((p.range_m - floor_then_wall(i, w)).abs() < 3.0 * (p.variance_m2 + r).sqrt());
                sd[k] = p.variance_m2.sqrt();
                m.correct(floor_then_wall(i, w), r);
            }
            sd[2]
        };
        let (with, without) = (first_spread(true), first_spread(false));
        // The wall is perpendicular to the floor: the carried angle pins it down sooner.
        assert!(with < 0.7 * without, "{with} vs {without}");
    }

    #[test]
    fn the_tremor_resonator_is_stationary_and_correlated_only_at_fast_rates() {
        let sigma: R = (0.3 as R).to_radians();
        let p = tremor_stationary(sigma);
        for dt in [0.01, 1.0 / 30.0, 1.0 / 15.0] {
            let (f, q) = tremor_step(dt, sigma);
            let back = f * p * f.transpose() + q;
            assert!((back - p).norm() < 1e-5 * p.norm(), "{dt}");
            assert!(q[(0, 0)] >= 0.0 && q.determinant() >= -1e-30, "{dt}: {q}");
        }
        // 10 ms apart, a 10 Hz tremor is still much the same angle; 67 ms apart it is not.
        assert!(tremor_step(0.01, sigma).0[(0, 0)] > 0.7);
        assert!(tremor_step(1.0 / 15.0, sigma).0[(0, 0)].abs() < 0.5);
    }

    /// Readings of a floor 1 m below the pivot pivoted at 7 deg/s from 50 deg below the
    /// horizon, sampled at `rate_hz`, with a fixed +-15 mm pattern of errors.
    fn slow_floor(i: usize, rate_hz: f64) -> (f64, f64) {
        let t = i as f64 / rate_hz;
        let pitch = -50f64.to_radians() + 7f64.to_radians() * t;
        let err = [0.015, -0.01, 0.0, 0.012, -0.015, 0.004, -0.006][i % 7];
        (t, 1.0 / libm::sin(-pitch) + err)
    }

    #[test]
    fn at_a_fast_rate_a_track_waits_for_readings_that_fix_the_angle_then_learns_the_speed() {
        let r = 0.018f64 * 0.018;
        let mut m = RangeOnly::new(0.0, 0.0, 0.07, 0.3, 0.0);
        let mut started = None;
        for i in 0..400 {
            let (t, d) = slow_floor(i, 100.0);
            m.at_sample(i as u64, t, None);
            if !m.ready() {
                m.init(None, d, r);
                started = Some(i);
            } else {
                m.predict(None).expect("the floor stays in view");
                m.correct(d, r);
            }
        }
        // Two readings 10 ms apart (0.07 deg) cannot tell the floor's angle through 18 mm of
        // noise: the track starts from more of them, within INIT_MAX_S.
        let started = started.unwrap();
        assert!((2..=16).contains(&started), "{started}");
        let learned = m.long_run_speed().expect("the floor fixes the speed").to_degrees();
        assert!((learned - 7.0).abs() < 0.3 * 7.0, "{learned} deg/s");
    }

    #[test]
    fn converges_on_a_floor_and_on_a_wall_seen_head_on() {
        converges(1.0, 1.0);
        converges(1.0, 1.5);
        converges(-0.2, 1.0);
        converges(-0.05, 1.3);
    }
}
