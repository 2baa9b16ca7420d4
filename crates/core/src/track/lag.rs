//! The IMU's lag behind the range sensor, learned online.
//!
//! The pitch paired with a range sample is often a few milliseconds old (an IMU and a range
//! sensor on their own clocks, a fusion filter's delay): the reading is the pitch at `t - lag`,
//! so while the hand turns fast the beam's true angle is `theta + rate * lag`, and at a grazing
//! angle a tenth of a degree is centimetres of range. The lag is a property of the device, so it
//! is learned across tracks from the accepted samples' innovations: `nu ~ slope * rate *
//! (lag - estimate)` (`slope` the predicted range's change with the pitch; `rate` less the
//! mean rate the track's plane was fitted at, whose error the plane absorbed), a scalar
//! Kalman filter. A sample's pitch is then advanced by `rate * estimate` before the model sees it.

/// Prior standard deviation of the lag, seconds (a datasheet's or a driver's few milliseconds).
const PRIOR_SIGMA_S: f64 = 0.01;
/// Largest lag the estimate may take, seconds.
const MAX_LAG_S: f64 = 0.02;
/// How fast the lag may drift, seconds per square-root second (it hardly does).
const DRIFT_S_RT_S: f64 = 0.0002;
/// Longest time between two pitch readings that still gives their rate, seconds.
const MAX_RATE_GAP_S: f64 = 0.2;

/// The lag estimate and the last pitch reading.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LagEstimate {
    /// Estimated lag of the pitch behind the range, seconds.
    pub lag_s: f64,
    var_s2: f64,
    last: Option<(f64, f64)>,
    learned_t_s: Option<f64>,
    /// The pitch rates of the current track's accepted samples: sum and count.
    track_rate: (f64, u32),
}

impl Default for LagEstimate {
    fn default() -> Self {
        LagEstimate {
            lag_s: 0.0,
            var_s2: PRIOR_SIGMA_S * PRIOR_SIGMA_S,
            last: None,
            learned_t_s: None,
            track_rate: (0.0, 0),
        }
    }
}

impl LagEstimate {
    /// The pitch rate at this reading (backward difference from the last one), rad/s, and
    /// the pitch advanced by it over the estimated lag.
    pub fn advance(&mut self, t_s: f64, pitch_rad: Option<f64>) -> (Option<f64>, Option<f64>) {
        let Some(theta) = pitch_rad.filter(|p| p.is_finite()) else { return (None, pitch_rad) };
        let rate = self.last.and_then(|(t0, p0)| {
            let dt = t_s - t0;
            (dt > 0.0 && dt <= MAX_RATE_GAP_S).then(|| (theta - p0) / dt)
        });
        if !self.last.is_some_and(|(t0, _)| t_s <= t0) {
            self.last = Some((t_s, theta));
        }
        (rate, Some(theta + rate.unwrap_or(0.0) * self.lag_s))
    }

    /// A new track starts: its plane has absorbed none of the lag yet.
    pub fn new_track(&mut self) {
        self.track_rate = (0.0, 0);
    }

    /// Learn from an accepted sample: innovation `nu_m` (variance `s_m2`), the prediction's
    /// slope against the pitch and the pitch rate.
    pub fn learn(&mut self, t_s: f64, nu_m: f64, s_m2: f64, slope_m_rad: f64, rate_rad_s: f64) {
        if let Some(t0) = self.learned_t_s {
            let dt = (t_s - t0).max(0.0);
            self.var_s2 = (self.var_s2 + DRIFT_S_RT_S * DRIFT_S_RT_S * dt).min(PRIOR_SIGMA_S * PRIOR_SIGMA_S);
        }
        self.learned_t_s = Some(t_s);
        // A track's plane absorbs the angle error at the rates it was fitted at (a steady
        // sweep's lag looks like a tilted plane): only the rate's change from those shows.
        let (sum, n) = self.track_rate;
        self.track_rate = (sum + rate_rad_s, n + 1);
        if n == 0 {
            return;
        }
        let phi = slope_m_rad * (rate_rad_s - sum / f64::from(n));
        let denom = phi * phi * self.var_s2 + s_m2;
        if !(denom > 0.0 && nu_m.is_finite() && phi.is_finite()) {
            return;
        }
        let gain = self.var_s2 * phi / denom;
        self.lag_s = (self.lag_s + gain * nu_m).clamp(-MAX_LAG_S, MAX_LAG_S);
        self.var_s2 *= 1.0 - gain * phi;
    }
}
