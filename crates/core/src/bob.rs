//! The wrist's vertical displacement, which a point placed from a fixed pivot would miss: from
//! the accelerometer ([`Bob`]), or, without one, as the floor shows it ([`FloorBob`]). Used by
//! the discoverer ([`crate::discover`]) to place each return and to steady its segmentation.

/// The wrist's vertical displacement from the optical centre's world-frame vertical
/// acceleration: a leaky double integrator (a second-order high-pass at `1 / (2 pi tau)`), so
/// that a walking hand's bob (1.6-2.2 Hz) passes almost unchanged and the accelerometer's bias
/// gives only a constant offset, which cancels in every height difference.
///
/// Two things matter at a camera's 15 Hz (`cargo run --release -p vcane-eval --example
/// posediag`, the tuning split's walking traces: a height difference over 0.3 s is 1.2 cm rms
/// off, 3.8 cm without the accelerometer; 1.5 cm with point readings taken as linear between
/// samples, 4.7 cm with the rectangle rule on them and the lever counted twice):
/// - each reading is the acceleration's mean since the last one
///   ([`crate::RangeSample::accel_m_s2`]), so the speed's change is exact (a point reading at
///   15 Hz aliases the hand's jolts: on the real traces it is 0.8-4.1 m/s^2 RMS off the mean, `cargo run --release -p
///   vcane-eval --example accdiag`);
/// - the optical centre also rises and falls as the device pitches about the wrist
///   (`a sin(theta)`, about 8 cm over a sweep), which the point's `(r + a) sin(theta)` already
///   counts: the same high-pass of that lever's height is taken off.
#[derive(Clone, Copy, Debug, PartialEq, Default)]
pub struct Bob {
    v_m_s: f64,
    z_m: f64,
    /// The lever's height, high-passed once and twice.
    lever_hp_m: [f64; 2],
    /// The last reading: time and lever height.
    last: Option<(f64, f64)>,
}

impl Bob {
    /// Integrate one reading: the optical centre's vertical acceleration, its mean since the
    /// last reading ([`crate::RangeSample::accel_m_s2`]: the velocity's change is exact), and
    /// its height above the wrist from the pitch (`a sin(theta)`). Returns the wrist's
    /// displacement, metres (up positive).
    pub fn update(&mut self, t_s: f64, accel_up_m_s2: f64, lever_up_m: f64, tau_s: f64) -> f64 {
        if let Some((t0, l0)) = self.last {
            let dt = (t_s - t0).clamp(0.0, 0.2);
            let k = libm::exp(-dt / tau_s);
            let z = self.z_m + self.v_m_s * dt + accel_up_m_s2 * dt * dt / 2.0;
            self.v_m_s = (self.v_m_s + accel_up_m_s2 * dt) * k;
            self.z_m = z * k;
            // The same high-pass, as two first-order ones: s^2 / (s + 1/tau)^2.
            let [h1, h2] = self.lever_hp_m;
            let h1_new = k * (h1 + lever_up_m - l0);
            self.lever_hp_m = [h1_new, k * (h2 + h1_new - h1)];
        }
        self.last = Some((t_s, lever_up_m));
        self.z_m - self.lever_hp_m[1]
    }
}

/// Observations of the bob a [`FloorBob`] keeps.
const FLOOR_BOB_POINTS: usize = 24;
/// Step frequencies a [`FloorBob`] tries, Hz: from this ...
const FLOOR_BOB_F0_HZ: f64 = 1.5;
/// ... in these steps ...
const FLOOR_BOB_DF_HZ: f64 = 0.1;
/// ... this many.
const FLOOR_BOB_FREQUENCIES: usize = 9;

/// The wrist's bob without an accelerometer, from the floor: while the beam is on the level
/// reference, each return's height off the reference's level is the bob (a walking hand's
/// 2-4 cm at the step frequency, which a fixed-pivot view puts into every point). A sinusoid
/// at the step frequency (the best of 1.5-2.3 Hz) fitted to the last second or so of them
/// carries the bob on past the floor's end, where a step's height is read, for as long as the
/// fit is young. It is fitted only when it explains most of the heights' spread, so a still
/// hand's floor gives none. (`cargo run --release -p vcane-eval --example fitdiag`, fed the
/// true wrist height of the tuning split's walking traces: 1.6-2.2 cm off 0.15-0.3 s ahead,
/// against 3.7-4.4 cm of bob in that time; 0.6-1.1 cm against 2.7-3.1 on the gait model.)
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FloorBob {
    obs: [(f64, f64); FLOOR_BOB_POINTS],
    /// The reference they were seen on (its first index).
    base: u64,
    n: usize,
    next: usize,
    /// The fit: reference time, angular frequency, cosine and sine amplitudes (metres).
    fit: Option<(f64, f64, f64, f64)>,
}

impl Default for FloorBob {
    fn default() -> Self {
        FloorBob { obs: [(0.0, 0.0); FLOOR_BOB_POINTS], base: 0, n: 0, next: 0, fit: None }
    }
}

/// Observations a fit needs, ...
const FLOOR_BOB_MIN_POINTS: usize = 8;
/// ... the seconds of floor they must span, ...
const FLOOR_BOB_SPAN_S: f64 = 0.6;
/// ... and how long past the newest one the fit is used, seconds.
const FLOOR_BOB_REACH_S: f64 = 0.6;
/// The least time between two observations, seconds (a fast sensor's returns thinned).
const FLOOR_BOB_SPACING_S: f64 = 0.05;
/// The largest bob amplitude believed, metres (beyond, the reference is no floor) ...
const FLOOR_BOB_MAX_M: f64 = 0.06;
/// ... the smallest (below, a still hand's noise) ...
const FLOOR_BOB_MIN_M: f64 = 0.01;
/// ... and the most of the heights' variance the sinusoid may leave unexplained.
const FLOOR_BOB_UNEXPLAINED: f64 = 0.5;

impl FloorBob {
    /// A return on the reference at `t_s`, `off_m` above its level (with the bob as fitted so
    /// far taken off); refits.
    pub fn observe(&mut self, t_s: f64, off_m: f64) {
        let newest = self.obs[(self.next + FLOOR_BOB_POINTS - 1) % FLOOR_BOB_POINTS].0;
        if self.n > 0 && t_s - newest < FLOOR_BOB_SPACING_S {
            // A fast sensor's returns, thinned so that the points cover a second or so.
            return;
        }
        let raw = off_m + self.offset_m(t_s);
        self.obs[self.next] = (t_s, raw);
        self.next = (self.next + 1) % FLOOR_BOB_POINTS;
        self.n = (self.n + 1).min(FLOOR_BOB_POINTS);
        self.fit = self.refit(t_s);
    }

    /// The bob at `t_s` as a return's height sees it (the wrist's displacement is its negative),
    /// metres: 0 without a young fit.
    pub fn offset_m(&self, t_s: f64) -> f64 {
        match self.fit {
            Some((t0, w, a, b)) if t_s - t0 <= FLOOR_BOB_REACH_S => {
                let u = w * (t_s - t0);
                a * libm::cos(u) + b * libm::sin(u)
            }
            _ => 0.0,
        }
    }

    /// Forget the observations (the floor ended, or the hand stopped walking).
    pub fn reset(&mut self) {
        *self = FloorBob::default();
    }

    /// Observations from now on are of the reference `id` (its first sample's index): another
    /// one's are forgotten (its heights are off by a step), the fit is kept until replaced.
    pub fn on_reference(&mut self, id: u64) {
        if self.base != id {
            *self = FloorBob { base: id, fit: self.fit, ..FloorBob::default() };
        }
    }

    fn refit(&self, t_now: f64) -> Option<(f64, f64, f64, f64)> {
        let pts = &self.obs[..self.n];
        let oldest = pts.iter().map(|p| p.0).fold(f64::INFINITY, f64::min);
        if self.n < FLOOR_BOB_MIN_POINTS || t_now - oldest < FLOOR_BOB_SPAN_S {
            return None;
        }
        let mut best: Option<(f64, f64, f64, f64)> = None;
        for i in 0..FLOOR_BOB_FREQUENCIES {
            let w = 2.0 * core::f64::consts::PI * (FLOOR_BOB_F0_HZ + FLOOR_BOB_DF_HZ * i as f64);
            let Some((c, residual)) = fit_sinusoid(pts, t_now, w) else { continue };
            if best.is_none_or(|b| residual < b.0) {
                best = Some((residual, w, c[1], c[2]));
            }
        }
        let (residual, w, a, b) = best?;
        // A bob, not noise: centimetres, and most of what the floor's heights vary by.
        let n = pts.len() as f64;
        let mean = pts.iter().map(|p| p.1).sum::<f64>() / n;
        let spread = pts.iter().map(|p| (p.1 - mean) * (p.1 - mean)).sum::<f64>();
        let amplitude = libm::sqrt(a * a + b * b);
        let clear = residual <= FLOOR_BOB_UNEXPLAINED * spread;
        ((FLOOR_BOB_MIN_M..=FLOOR_BOB_MAX_M).contains(&amplitude) && clear).then_some((t_now, w, a, b))
    }
}

/// Least squares of `c0 + c1 cos(w (t - t0)) + c2 sin(w (t - t0))` to the points: the
/// coefficients and the sum of squared residuals.
fn fit_sinusoid(pts: &[(f64, f64)], t0: f64, w: f64) -> Option<([f64; 3], f64)> {
    let mut a = [[0.0f64; 3]; 3];
    let mut b = [0.0f64; 3];
    let basis = |t: f64| {
        let u = w * (t - t0);
        [1.0, libm::cos(u), libm::sin(u)]
    };
    for &(t, v) in pts {
        let x = basis(t);
        for r in 0..3 {
            for q in 0..3 {
                a[r][q] += x[r] * x[q];
            }
            b[r] += x[r] * v;
        }
    }
    let c = solve3(a, b)?;
    let residual = pts
        .iter()
        .map(|&(t, v)| {
            let x = basis(t);
            let e = v - (c[0] * x[0] + c[1] * x[1] + c[2] * x[2]);
            e * e
        })
        .sum();
    Some((c, residual))
}

/// `a x = b` for a 3 x 3 system (Cramer's rule), `None` when it is singular.
fn solve3(a: [[f64; 3]; 3], b: [f64; 3]) -> Option<[f64; 3]> {
    let det = |m: [[f64; 3]; 3]| {
        m[0][0] * (m[1][1] * m[2][2] - m[1][2] * m[2][1]) - m[0][1] * (m[1][0] * m[2][2] - m[1][2] * m[2][0])
            + m[0][2] * (m[1][0] * m[2][1] - m[1][1] * m[2][0])
    };
    let d = det(a);
    if libm::fabs(d) < 1e-12 {
        return None;
    }
    let mut x = [0.0; 3];
    for (k, xk) in x.iter_mut().enumerate() {
        let mut m = a;
        for r in 0..3 {
            m[r][k] = b[r];
        }
        *xk = det(m) / d;
    }
    Some(x)
}

#[cfg(test)]
mod tests {
    use super::*;

    const OFFSET_M: f64 = 0.13;

    #[test]
    fn bob_follows_a_walking_wrist_at_a_cameras_rate() {
        // The wrist bobs 3 cm at 1.9 Hz while the device sweeps +-20 deg at 0.5 Hz; the
        // accelerometer at the optical centre, 13 cm ahead, sees both. Sampled at 15 Hz.
        let w_bob = 2.0 * core::f64::consts::PI * 1.9;
        let w_sweep = 2.0 * core::f64::consts::PI * 0.5;
        let pitch = |t: f64| -0.5 + 0.35 * libm::sin(w_sweep * t);
        let wrist = |t: f64| 0.03 * libm::sin(w_bob * t);
        let accel = |t: f64| {
            // The mean over the frame before `t` of d2/dt2 of wrist + a sin(theta(t)): the
            // speed's change over it, by central differences of the exact motion.
            let (h, frame) = (1e-4, 1.0 / 15.0);
            let y = |t: f64| wrist(t) + OFFSET_M * libm::sin(pitch(t));
            let v = |t: f64| (y(t + h) - y(t - h)) / (2.0 * h);
            (v(t) - v(t - frame)) / frame
        };
        let mut bob = Bob::default();
        let (mut err, mut n) = (std::vec::Vec::new(), 0);
        for k in 0..150 {
            let t = k as f64 / 15.0;
            let dz = bob.update(t, accel(t), OFFSET_M * libm::sin(pitch(t)), 0.6);
            if t > 4.0 {
                err.push(dz - wrist(t));
                n += 1;
            }
        }
        let mean = err.iter().sum::<f64>() / n as f64;
        let rms = libm::sqrt(err.iter().map(|e| (e - mean) * (e - mean)).sum::<f64>() / n as f64);
        // (The high-pass leads a 1.9 Hz bob by 16 deg: about 6 mm of it.)
        assert!(rms < 0.008, "rms error {rms} m against a bob of 2.1 cm rms");
    }

    #[test]
    fn the_floor_shows_the_bob_and_carries_it_past_the_floors_end() {
        let bob = |t: f64| 0.03 * libm::sin(2.0 * core::f64::consts::PI * 1.9 * t + 0.4);
        let mut f = FloorBob::default();
        for k in 0..30 {
            let t = k as f64 / 15.0;
            f.observe(t, bob(t) - f.offset_m(t));
        }
        // 0.1-0.4 s past the last return on the floor.
        for dt in [0.1, 0.2, 0.3, 0.4] {
            let t = 29.0 / 15.0 + dt;
            assert!((f.offset_m(t) - bob(t)).abs() < 0.005, "{dt}: {} against {}", f.offset_m(t), bob(t));
        }
        assert_eq!(f.offset_m(29.0 / 15.0 + 0.7), 0.0, "an old fit is not used");
        // A still hand: a floor's heights scatter by the sensor's noise, and nothing is fitted.
        let mut f = FloorBob::default();
        for k in 0..30 {
            let u = libm::sin(k as f64 * 12.9898) * 43758.5453;
            f.observe(k as f64 / 15.0, 0.008 * (2.0 * (u - libm::floor(u)) - 1.0));
        }
        assert_eq!(f.offset_m(2.0), 0.0);
    }
}
