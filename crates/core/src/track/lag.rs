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
//!
//! Until it is learned (a walking hand never teaches it) the lag is taken from a prior, and what
//! remains unknown of it widens each prediction by the same regressor
//! ([`LagEstimate::variance_m2`]): a turnaround or a wobble's swing with a late pitch is not a
//! new surface.

/// The lag before it is learned, seconds: the reading paired with a range sample is the
/// latest, so it is older than the sample, never newer, by up to an IMU's 10 ms between
/// reports at 100 Hz plus its fusion's delay (`vcane eval --split tune`: from 0 s, 0.25 false
/// features a sweep on the walking traces with pitch and acceleration, 0.08 from here, for
/// 2 points of recall).
const PRIOR_LAG_S: f64 = 0.005;
/// Its prior standard deviation, seconds: a lag anywhere in 0-10 ms.
const PRIOR_SIGMA_S: f64 = 0.003;
/// Largest lag (either way) the estimate may take, seconds.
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
    /// The pitch rates of the current track's accepted samples: sum, count and mean (kept, not
    /// divided out for each prediction).
    track_rate: (f64, u32, f64),
}

impl Default for LagEstimate {
    fn default() -> Self {
        LagEstimate {
            lag_s: PRIOR_LAG_S,
            var_s2: PRIOR_SIGMA_S * PRIOR_SIGMA_S,
            last: None,
            learned_t_s: None,
            track_rate: (0.0, 0, 0.0),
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
        self.track_rate = (0.0, 0, 0.0);
    }

    /// The variance the lag's remaining uncertainty adds to a prediction with this slope
    /// against the pitch at this pitch rate, m^2: the angle error `(rate - the track's mean
    /// rate) * (lag - estimate)` through the slope. While the lag is unknown (a walking hand
    /// does not teach it) a fast turn of the wrist is not taken for a change of surface.
    pub fn variance_m2(&self, slope_m_rad: f64, rate_rad_s: f64) -> f64 {
        let phi = self.regressor(slope_m_rad, rate_rad_s);
        if phi.is_finite() { phi * phi * self.var_s2 } else { 0.0 }
    }

    /// `slope * (rate - the track's mean rate)`: how the lag's error shows in the range.
    fn regressor(&self, slope_m_rad: f64, rate_rad_s: f64) -> f64 {
        match self.track_rate {
            (_, 0, _) => 0.0,
            (_, _, mean) => slope_m_rad * (rate_rad_s - mean),
        }
    }

    /// An accepted sample at this pitch rate: the track's mean rate takes it in, and, if
    /// `teach`, the lag learns from its innovation `nu_m` (variance `s_m2`, without
    /// [`LagEstimate::variance_m2`]) and the prediction's slope against the pitch.
    pub fn accept(&mut self, t_s: f64, rate_rad_s: f64, teach: Option<(f64, f64, f64)>) {
        let phi = teach.map(|(_, _, slope)| self.regressor(slope, rate_rad_s));
        let (sum, n, _) = self.track_rate;
        self.track_rate = (sum + rate_rad_s, n + 1, (sum + rate_rad_s) / f64::from(n + 1));
        let (Some((nu_m, s_m2, _)), Some(phi)) = (teach, phi) else { return };
        if let Some(t0) = self.learned_t_s {
            let dt = (t_s - t0).max(0.0);
            self.var_s2 = (self.var_s2 + DRIFT_S_RT_S * DRIFT_S_RT_S * dt).min(PRIOR_SIGMA_S * PRIOR_SIGMA_S);
        }
        self.learned_t_s = Some(t_s);
        // A track's plane absorbs the angle error at the rates it was fitted at (a steady
        // sweep's lag looks like a tilted plane): only the rate's change from those shows.
        if n == 0 {
            return;
        }
        let denom = phi * phi * self.var_s2 + s_m2;
        if !(denom > 0.0 && nu_m.is_finite() && phi.is_finite()) {
            return;
        }
        let gain = self.var_s2 * phi / denom;
        self.lag_s = (self.lag_s + gain * nu_m).clamp(-MAX_LAG_S, MAX_LAG_S);
        self.var_s2 *= 1.0 - gain * phi;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_lags_doubt_widens_a_prediction_as_the_rate_leaves_the_tracks_mean() {
        let mut lag = LagEstimate::default();
        assert_eq!(lag.variance_m2(1.4, 0.8), 0.0, "a new track's plane absorbs any lag");
        for _ in 0..10 {
            lag.accept(0.0, 0.5, None);
        }
        assert!(lag.variance_m2(1.4, 0.5).abs() < 1e-15, "at the track's mean rate nothing shows");
        // A turnaround: the rate from +0.5 to -0.5 rad/s, 1 rad/s off the mean, at 1.4 m/rad.
        let v = lag.variance_m2(1.4, -0.5);
        let expected = (1.4 * 1.0 * PRIOR_SIGMA_S) * (1.4 * 1.0 * PRIOR_SIGMA_S);
        assert!((v - expected).abs() < 1e-12 * expected.max(1e-12), "{v} against {expected}");
        assert_eq!(lag.lag_s, PRIOR_LAG_S, "samples that do not teach leave the lag alone");
        // Taught by innovations of a 10 ms lag, the doubt shrinks.
        for i in 0..200 {
            let rate = if i % 2 == 0 { 0.9 } else { 0.1 };
            let phi = lag.regressor(1.4, rate);
            lag.accept(0.01 * i as f64, rate, Some((phi * (0.01 - lag.lag_s), 1e-6, 1.4)));
        }
        assert!((lag.lag_s - 0.01).abs() < 0.001, "learned {}", lag.lag_s);
        assert!(lag.variance_m2(1.4, -0.5) < 0.1 * v);
    }
}
