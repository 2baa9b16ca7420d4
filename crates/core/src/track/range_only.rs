//! A range-only model that tolerates a real hand: the angle and the angular rate are hidden
//! states, hand tremor is an angle noise seen through the local slope of the profile, and a
//! small bank of filters covers the angle while it is still ambiguous.
//!
//! About the pivot, a plane at distance `rho` gives `D = rho / cos(psi)`, with `psi` the angle
//! between the beam and the plane's normal (this is the identity behind Eq 8 and 9). The state is
//! `[rho, psi, omega]`: `psi` advances by `omega` each sample (the unknown angular step `gamma` of
//! Eq 8), `omega` wanders slowly (speed varies within a sweep). Tremor perturbs each sample's
//! angle by a white noise of `tremor_rad`, which adds `(dD/dpsi * tremor)^2` to the observation
//! variance: large on a floor seen at a shallow angle, small on a wall seen head-on. The paper's
//! Eq (9) model is the special case of a constant `omega` and no tremor.
//!
//! Two readings and the step fix `rho` and `psi` only roughly when the range hardly changes (a
//! wall seen head-on at a slow pivot): `psi`'s sign may not even be known. So a new track starts
//! a bank of [`BANK`] EKFs (iterated, for the strong curvature in `psi`) spread over the
//! plausible angles, weighted by how well each predicts; the prediction handed to the gate is the
//! bank's mixture (mean and variance), so an ambiguous young track does not raise false alarms.
//!
//! The angular step is the hand's, not the surface's: tracks that fix it well teach a long-run
//! step, and a new track starts from that one when the last track ended where the step was
//! poorly observed (a wall seen head-on, a turnaround, where it collapses towards zero). Once the
//! hand is known, a bank whose hypotheses drift apart by more than `LOST` (8 %) of the range stops
//! predicting, so the tracker starts again instead of accepting anything inside a huge gate.
//!
//! The hand's angle is carried too: built surroundings are mostly horizontal and vertical, so a
//! new track also tries the surfaces parallel and perpendicular to the last one (psi unchanged
//! or moved by 90 deg from the angle the last track ended at), which pins the angle of a short
//! surface (a riser, a tread, a curb) from its first readings instead of leaving it to two noisy
//! ones. The rest of the bank keeps the generic spread for ramps and obstacles.

use nalgebra::{Matrix4, Vector3, Vector4};

use super::{PlaneModel, Prediction};

/// Number of hypotheses in the bank.
pub const BANK: usize = 7;

/// Relative uncertainty of the step below which a track teaches the long-run speed.
const SPEED_PINNED: f64 = 0.1;
/// Weight of each such sample in the long-run speed.
const SPEED_GAIN: f64 = 0.05;
/// Relative uncertainty of the long-run speed when a track starts from it (the hand's speed
/// varies by about 20 % within a sweep).
const SPEED_SPREAD: f64 = 0.25;

/// Spread of the prediction, relative to range, beyond which the track is lost (measured on
/// `vcane eval`: 5 % restarts too often, 13 % keeps lost tracks).
const LOST: f64 = 0.08;

/// Share of the bank's weight given to the hypotheses that the new surface is parallel or
/// perpendicular to the last one, when the hand's angle is known.
const MANHATTAN_SHARE: f64 = 0.7;
/// Samples over which the last track's angle is carried to a new one.
const HAND_MEMORY: f64 = 6.0;

/// The beam's angle to the last tracked surface's normal at one sample (from the bank's
/// leading hypothesis), carried into the next track.
#[derive(Clone, Copy, Debug, PartialEq)]
struct HandAngle {
    index: u64,
    psi: f64,
    psi_var: f64,
    omega: f64,
}

/// Angle over which a hand slows into a turnaround, radians (the scale of
/// [`RangeOnly::turn_jerk`]).
const TURN_RAD: f64 = 0.26;

/// Weight below which a hypothesis is dropped.
const PRUNE: f64 = 1e-6;

/// One hypothesis of the bank.
#[derive(Clone, Copy, Debug, PartialEq)]
struct Hyp {
    x: Vector4<f64>,
    p: Matrix4<f64>,
    w: f64,
    prior: Option<Prior>,
}

/// The prior of the last prediction.
#[derive(Clone, Copy, Debug, PartialEq)]
struct Prior {
    x: Vector4<f64>,
    p: Matrix4<f64>,
    grad: Vector4<f64>,
    h: f64,
    s: f64,
}

const DEAD: Hyp = Hyp {
    x: Vector4::new(0.0, 0.0, 0.0, 0.0),
    p: Matrix4::new(0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0),
    w: 0.0,
    prior: None,
};

/// A bank of EKFs on `[rho, psi, omega]`.
///
/// The angular step is a property of the hand, not of the surface: it is carried from one track
/// to the next (its magnitude and variance), so a new track starts from two samples.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RangeOnly {
    bank: [Hyp; BANK],
    first: Option<(f64, f64)>, // (pivot-frame range, variance)
    ready: bool,
    omega: f64,
    omega_var: f64,
    /// The hand's long-run angular step per sample, learned from tracks that fix it well.
    speed: f64,
    speed_known: bool,
    /// Index of the sample being processed, and the hand's angle at the last sample tracked.
    now: u64,
    hand: Option<HandAngle>,
    /// Sensor ahead of the pivot along the beam, metres.
    pub offset_forward_m: f64,
    /// RMS angle noise per sample from hand tremor, radians.
    pub tremor_rad: f64,
    /// Relative change of the angular step per sample (speed variation).
    pub rate_noise: f64,
    /// How freely the hand's angular acceleration changes (see [`RangeOnly::new`]).
    pub turn_jerk: f64,
}

/// `[rho, psi, omega]` for the second of two pivot-frame ranges one step `omega` apart:
/// `D2 / D1 = cos(psi - omega) / cos(psi) = cos(omega) + tan(psi) sin(omega)`.
fn solve2(d1: f64, d2: f64, omega: f64) -> Option<Vector3<f64>> {
    let w = omega.abs().max(1e-5);
    let psi = libm::atan((d2 / d1 - libm::cos(w)) / libm::sin(w));
    let rho = d2 * libm::cos(psi);
    (rho > 0.0 && rho.is_finite()).then_some(Vector3::new(rho, psi, w))
}

impl RangeOnly {
    /// A fresh model; `omega0` is the first guess of the angular step per sample, radians
    /// (taken with a 100 % uncertainty, then learned).
    ///
    /// `turn_jerk` lets the angular step change smoothly, as a hand does when it slows into a
    /// turnaround and speeds up out of it: 1 allows a hand that goes from its full speed to a
    /// standstill over about 15 deg (a lab pivot's smooth turnarounds), 0 keeps the step steady
    /// but for `rate_noise`. A larger value follows turnarounds and absorbs more of the gentle
    /// creases too (measured on `vcane eval`).
    pub fn new(offset_forward_m: f64, tremor_rad: f64, rate_noise: f64, omega0: f64, turn_jerk: f64) -> Self {
        RangeOnly {
            bank: [DEAD; BANK],
            first: None,
            ready: false,
            omega: omega0,
            omega_var: omega0 * omega0,
            speed: omega0,
            speed_known: false,
            now: 0,
            hand: None,
            offset_forward_m,
            tremor_rad,
            rate_noise,
            turn_jerk,
        }
    }

    /// The angular step of the current track: estimate and variance, radians per sample.
    pub fn step_estimate(&self) -> (f64, f64) {
        (self.omega, self.omega_var)
    }

    /// The hand's long-run angular step, radians per sample, once a track has fixed it.
    pub fn long_run_step(&self) -> Option<f64> {
        self.speed_known.then_some(self.speed)
    }

    /// Predicted range and its gradient for a state.
    fn observe(&self, x: &Vector4<f64>) -> Option<(f64, Vector4<f64>)> {
        let (rho, psi) = (x[0], x[1]);
        let (s, c) = libm::sincos(psi);
        if c < 0.03 || !(rho > 0.0) {
            return None; // grazing: the plane is nearly edge-on
        }
        let ic = 1.0 / c;
        let h = rho * ic - self.offset_forward_m;
        let slope = rho * s * ic * ic;
        (h > 0.0).then_some((h, Vector4::new(ic, slope, 0.0, 0.0)))
    }

    /// The hand's step magnitude the jerk noise is relative to, radians per sample.
    fn speed_scale(&self) -> f64 {
        if self.speed_known { self.speed } else { libm::fabs(self.omega) }
    }

    /// A hypothesis from the newest pivot-frame range `d2` (variance `r_m2`), the beam's angle
    /// to the plane's normal `psi` (variance `var_psi`) and the step `omega`, with weight `w`.
    fn start(&self, d2: f64, r_m2: f64, psi: f64, var_psi: f64, omega: f64, w: f64) -> Hyp {
        let (sp, cp) = libm::sincos(psi);
        // rho = d2 cos(psi): Jacobian from (d2, psi, omega, alpha).
        let mut j = Matrix4::identity();
        j[(0, 0)] = cp;
        j[(0, 1)] = -d2 * sp;
        let speed = self.speed_scale();
        let a = self.turn_jerk * speed * speed / TURN_RAD;
        let sig = Matrix4::from_diagonal(&Vector4::new(r_m2, var_psi, self.omega_var, a * a));
        Hyp { x: Vector4::new(d2 * cp, psi, omega, 0.0), p: j * sig * j.transpose(), w, prior: None }
    }

    fn tremor_var(&self, grad: &Vector4<f64>) -> f64 {
        grad[1] * grad[1] * self.tremor_rad * self.tremor_rad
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
        self.first = None;
        self.ready = false;
        self.bank = [DEAD; BANK];
    }

    fn ready(&self) -> bool {
        self.ready
    }

    fn init(&mut self, _pitch_rad: Option<f64>, z_m: f64, r_m2: f64) {
        let d2 = z_m + self.offset_forward_m;
        let Some((d1, r1)) = self.first else {
            self.first = Some((d2, r_m2));
            return;
        };
        let Some(x0) = solve2(d1, d2, self.omega) else {
            self.first = Some((d2, r_m2));
            return;
        };
        // How well the two readings fix psi (numerical Jacobian), plus tremor.
        let (s1, s2) = (libm::sqrt(r1).max(1e-7), libm::sqrt(r_m2).max(1e-7));
        let sw = libm::sqrt(self.omega_var);
        let mut var_psi = 2.0 * self.tremor_rad * self.tremor_rad;
        for (a, b, w) in [(d1 + s1, d2, self.omega), (d1, d2 + s2, self.omega), (d1, d2, self.omega + sw)] {
            if let Some(xk) = solve2(a, b, w) {
                var_psi += (xk[1] - x0[1]) * (xk[1] - x0[1]);
            }
        }
        let sd = libm::sqrt(var_psi).min(1.2);
        let limit = 80f64.to_radians();
        // Built surroundings are mostly horizontal and vertical: with the hand's angle carried
        // from the last track, the new surface is likely parallel or perpendicular to the old
        // one, which fixes psi from the readings at once.
        let mut n_m = 0;
        let mut m_share = 0.0;
        if let Some(h) = self.hand {
            let dt = self.now as f64 - h.index as f64;
            if self.speed_known && libm::fabs(dt) <= HAND_MEMORY {
                let psi_a = h.psi + dt * h.omega;
                let var = h.psi_var + dt * dt * self.omega_var + 2.0 * self.tremor_rad * self.tremor_rad;
                for delta in [0.0, core::f64::consts::FRAC_PI_2, -core::f64::consts::FRAC_PI_2] {
                    let psi = psi_a + delta;
                    if libm::fabs(psi) >= limit {
                        continue;
                    }
                    // How well the first reading agrees.
                    let pred1 = |d2: f64, psi: f64, w: f64| d2 * libm::cos(psi) / libm::cos(psi - w);
                    let p1 = pred1(d2, psi, h.omega);
                    let e = 1e-6;
                    let dd2 = (pred1(d2 + e, psi, h.omega) - p1) / e;
                    let dpsi = (pred1(d2, psi + e, h.omega) - p1) / e;
                    let dw = (pred1(d2, psi, h.omega + e) - p1) / e;
                    let s = r1 + dd2 * dd2 * r_m2 + dpsi * dpsi * var + dw * dw * self.omega_var;
                    let nu = d1 - p1;
                    let lik = libm::exp(-0.5 * nu * nu / s);
                    self.bank[n_m] = self.start(d2, r_m2, psi, var, h.omega, lik);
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
            let off = (k as f64 - (n_g as f64 - 1.0) / 2.0) * spacing;
            let psi = (x0[1] + off).clamp(-limit, limit);
            let w = libm::exp(-0.5 * (off / sd) * (off / sd));
            g_total += w;
            self.bank[n_m + k] = self.start(d2, r_m2, psi, spacing * spacing, x0[2], w);
        }
        for h in &mut self.bank[n_m..] {
            h.w *= (1.0 - m_share) / g_total;
        }
        for h in &mut self.bank[..n_m] {
            h.w *= m_share / n_m as f64;
        }
        let total: f64 = self.bank.iter().map(|h| h.w).sum();
        for h in &mut self.bank {
            h.w /= total;
        }
        self.ready = true;
        self.first = None;
    }

    fn predict(&mut self, _pitch_rad: Option<f64>) -> Option<Prediction> {
        let f = Matrix4::new(
            1.0, 0.0, 0.0, 0.0, //
            0.0, 1.0, 1.0, 0.5, //
            0.0, 0.0, 1.0, 1.0, //
            0.0, 0.0, 0.0, 1.0,
        );
        // The acceleration is a random walk: slowing from a step `w` to a standstill over `n =
        // TURN_RAD / w` samples takes a deceleration of `w / n`, which a noise of `w / n^1.5`
        // per sample reaches within about `n` samples.
        let w = self.speed_scale();
        let jerk = self.turn_jerk * w * libm::pow(w / TURN_RAD, 1.5);
        let (mut mean, mut second, mut wsum) = (0.0, 0.0, 0.0);
        for k in 0..BANK {
            let hyp = self.bank[k];
            if hyp.w <= 0.0 {
                continue;
            }
            let xp = f * hyp.x;
            let mut pp = f * hyp.p * f.transpose();
            let q = self.rate_noise * xp[2];
            pp[(2, 2)] += q * q;
            pp[(3, 3)] += jerk * jerk;
            match self.observe(&xp) {
                Some((h, g)) => {
                    let s = (g.transpose() * pp * g)[0] + self.tremor_var(&g);
                    self.bank[k].prior = Some(Prior { x: xp, p: pp, grad: g, h, s });
                    mean += hyp.w * h;
                    second += hyp.w * (s + h * h);
                    wsum += hyp.w;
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
        Some(Prediction { range_m: m, variance_m2: var })
    }

    fn correct(&mut self, z_m: f64, r_m2: f64) -> f64 {
        // Likelihood of the reading under each hypothesis as `exp(expo) / sqrt(var)`, scaled by
        // the largest exponent: a reading far from every one of them (yet inside the mixture's
        // gate) must not underflow every weight to zero.
        let mut expo = [f64::NEG_INFINITY; BANK];
        let mut var = [1.0; BANK];
        let mut filtered = [z_m; BANK];
        for k in 0..BANK {
            let Some(Prior { x: xp, p: pp, grad, h, s }) = self.bank[k].prior.take() else { continue };
            let nu = z_m - h;
            var[k] = s + r_m2;
            expo[k] = -0.5 * nu * nu / var[k];
            // Iterated EKF: re-linearise at the updated state.
            let (mut x, mut g, mut hx) = (xp, grad, h);
            let mut gain = Vector4::zeros();
            let mut ph = pp * g;
            for _ in 0..3 {
                let r = r_m2 + self.tremor_var(&g);
                ph = pp * g;
                gain = ph / (g.dot(&ph) + r);
                let next = xp + gain * (z_m - hx - g.dot(&(xp - x)));
                let step = libm::fabs(next[1] - x[1]) + libm::fabs(next[0] - x[0]) / next[0];
                match self.observe(&next) {
                    Some((h2, g2)) => {
                        x = next;
                        hx = h2;
                        g = g2;
                    }
                    None => break,
                }
                if step < 1e-9 {
                    break; // converged: another pass would not move the state
                }
            }
            filtered[k] = hx;
            let p = pp - gain * ph.transpose();
            let hyp = &mut self.bank[k];
            hyp.x = x;
            hyp.p = 0.5 * (p + p.transpose());
        }
        let best = expo.iter().fold(f64::NEG_INFINITY, |a, &b| a.max(b));
        let mut total = 0.0;
        for k in 0..BANK {
            let hyp = &mut self.bank[k];
            hyp.w = if expo[k].is_finite() {
                hyp.w * libm::exp(expo[k] - best) / libm::sqrt(var[k])
            } else {
                0.0
            };
            total += hyp.w;
        }
        if !(total > 0.0) {
            // No hypothesis was predicting (or the reading was not finite).
            return z_m;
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
        let lead = self.bank.iter().fold(DEAD, |a, h| if h.w > a.w { *h } else { a });
        self.hand =
            Some(HandAngle { index: self.now, psi: lead.x[1], psi_var: lead.p[(1, 1)], omega: lead.x[2] });
        self.omega = omega;
        self.omega_var = omega_var + (self.rate_noise * omega) * (self.rate_noise * omega);
        // Learn the long-run speed only where this track pins the step down.
        if omega_var < (SPEED_PINNED * omega) * (SPEED_PINNED * omega) {
            self.speed =
                if self.speed_known { self.speed + SPEED_GAIN * (omega - self.speed) } else { omega };
            self.speed_known = true;
        }
        est
    }

    fn at_sample(&mut self, index: u64) {
        self.now = index;
    }

    fn coast(&mut self) {
        for hyp in &mut self.bank {
            if let Some(pr) = hyp.prior.take() {
                hyp.x = pr.x;
                hyp.p = pr.p;
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn two_ranges_and_the_step_give_the_plane() {
        let (rho, psi0, w) = (1.0f64, 0.9f64, 0.02f64);
        let x = solve2(rho / psi0.cos(), rho / (psi0 + w).cos(), w).unwrap();
        assert!((x[0] - rho).abs() < 1e-9, "{x:?}");
        assert!((x[1] - (psi0 + w)).abs() < 1e-9);
    }

    /// A steady pivot over a plane, with and without a wrong first guess of the step and with
    /// the angle ambiguous (a wall seen nearly head-on).
    fn converges(psi0: f64, guess: f64) {
        let (rho, w) = (2.0f64, 0.006f64);
        let mut m = RangeOnly::new(0.0, 0.0, 0.01, guess * w, 0.0);
        let r = 1e-6; // 1 mm
        let d = |i: usize| rho / (psi0 + w * i as f64).cos();
        for i in 0..2 {
            m.init(None, d(i), r);
        }
        for i in 2..80 {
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
            m.init(None, d(i), r);
        }
        for i in 2..60 {
            m.predict(None).unwrap();
            m.correct(d(i), r);
        }
        let learned = m.long_run_step().expect("the floor fixes the step");
        assert!((learned - w).abs() < 0.2 * w, "{learned} vs {w}");
        // A wall seen head-on by a hand that has (nearly) stopped: a flat profile, the step
        // unobservable; the next track must not inherit what this one made of it.
        m.reset();
        for _ in 0..2 {
            m.init(None, 2.0, r);
        }
        for _ in 2..40 {
            m.predict(None).unwrap();
            m.correct(2.0, r);
        }
        m.reset();
        let (start, var) = m.step_estimate();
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
            m.init(None, 1.0 / psi0.cos(), r);
            m.init(None, 1.0 / (psi0 + 0.3 * w).cos(), r);
            m.predict(None)
        };
        // Before any track has taught the hand's speed, a wide first track must be allowed to
        // learn it...
        let p = start(false).expect("an untaught bank predicts");
        assert!(p.variance_m2.sqrt() > LOST * p.range_m, "{p:?}");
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
            let mut m = RangeOnly::new(0.0, 0.0, 0.02, w, 0.0);
            for i in 0..edge {
                m.at_sample(i as u64);
                if i < 2 {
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
            for i in edge..edge + 2 {
                m.at_sample(i as u64);
                m.init(None, floor_then_wall(i, w), r);
            }
            let mut sd = [0.0; 3];
            for (k, i) in (edge + 2..edge + 5).enumerate() {
                m.at_sample(i as u64);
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
    fn converges_on_a_floor_and_on_a_wall_seen_head_on() {
        converges(1.0, 1.0);
        converges(1.0, 1.5);
        converges(-0.2, 1.0);
        converges(-0.05, 1.3);
    }
}
