//! Light compensation (paper section 2.2.2): keep the band near the epipolar line bright but not
//! saturated by changing integration time and gain for the next frame.
//!
//! `N1` counts band pixels in 252..=255 and `N2` those in 248..=251; the paper's ideal is
//! `N1 = 0` and `N2 > 0` (the whole dynamic range used, nothing clipped). A laser spot twinkles
//! (speckle makes its peak vary by a few tens of percent from frame to frame), so aiming at
//! 248..=251 every frame would clip it every other frame and hunt. The heuristic therefore keeps
//! a dead band: saturated pixels (`N1 > 0`) cut the exposure (more of them, a deeper cut); a
//! brightest pixel below [`HOLD_FROM`] raises it in proportion towards [`AIM`] (the response is
//! linear); in between (with `N2 > 0` as the top of it) nothing changes. Steps are bounded per
//! frame so that a distractor passing through cannot throw it far. Integration time moves first;
//! gain only when time is at its limit (gain amplifies the noise).

use crate::spot::BandStats;

/// The camera's two controls.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Exposure {
    /// Integration time, seconds.
    pub integration_s: f64,
    /// Analogue gain, x1 and up.
    pub gain: f64,
}

/// Limits and behaviour of the controller.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ExposureLimits {
    /// Shortest integration time, seconds.
    pub min_integration_s: f64,
    /// Longest integration time (at most the frame period), seconds.
    pub max_integration_s: f64,
    /// Highest gain.
    pub max_gain: f64,
    /// Largest change per frame, as a factor.
    pub max_step: f64,
}

impl Default for ExposureLimits {
    fn default() -> Self {
        ExposureLimits {
            min_integration_s: 10e-6,
            max_integration_s: 1.0 / 15.0,
            max_gain: 16.0,
            max_step: 4.0,
        }
    }
}

/// Total exposure (time x gain) of a setting.
fn total(e: Exposure) -> f64 {
    e.integration_s * e.gain
}

/// Split a total exposure into time and gain within the limits (time first).
fn split(t: f64, lim: &ExposureLimits) -> Exposure {
    let t = t.clamp(lim.min_integration_s, lim.max_integration_s * lim.max_gain);
    if t <= lim.max_integration_s {
        Exposure { integration_s: t, gain: 1.0 }
    } else {
        Exposure { integration_s: lim.max_integration_s, gain: t / lim.max_integration_s }
    }
}

/// Brightest pixel from which the exposure is held.
pub const HOLD_FROM: f64 = 140.0;
/// Where a raise aims the brightest pixel.
pub const AIM: f64 = 200.0;

/// The exposure for the next frame from this frame's band statistics.
pub fn next_exposure(current: Exposure, stats: &BandStats, lim: &ExposureLimits) -> Exposure {
    let t = total(current);
    let factor = if stats.n1 > 0 {
        // Saturated: cut, harder the more pixels clip (a spot saturating its core clips a few).
        let clipped = stats.n1 as f64 / stats.pixels.max(1) as f64;
        if clipped > 0.01 {
            1.0 / lim.max_step
        } else if stats.n1 > 8 {
            0.5
        } else {
            0.8
        }
    } else if stats.n2 > 0 || stats.max as f64 >= HOLD_FROM {
        1.0 // on target: in the dead band
    } else {
        // Below the dead band: scale the brightest pixel up towards AIM (the response is linear).
        let m = (stats.max as f64).max(1.0);
        (AIM / m).min(lim.max_step)
    };
    split(t * factor.clamp(1.0 / lim.max_step, lim.max_step), lim)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn stats(n1: u32, n2: u32, max: u8) -> BandStats {
        BandStats { n1, n2, max, pixels: 21_504 }
    }

    #[test]
    fn cuts_when_saturated_raises_when_dark_holds_on_target() {
        let lim = ExposureLimits::default();
        let e = Exposure { integration_s: 1e-3, gain: 1.0 };
        assert!(total(next_exposure(e, &stats(5000, 0, 255), &lim)) < 0.3e-3);
        assert!(total(next_exposure(e, &stats(3, 0, 255), &lim)) < 1e-3);
        assert_eq!(next_exposure(e, &stats(0, 4, 250), &lim), e);
        assert_eq!(next_exposure(e, &stats(0, 0, 200), &lim), e, "dead band");
        let up = next_exposure(e, &stats(0, 0, 100), &lim);
        assert!((total(up) - 2.0e-3).abs() < 1e-9);
        // Beyond the longest time, gain takes over.
        let long = Exposure { integration_s: lim.max_integration_s, gain: 1.0 };
        let g = next_exposure(long, &stats(0, 0, 60), &lim);
        assert_eq!(g.integration_s, lim.max_integration_s);
        assert!(g.gain > 1.0 && g.gain <= lim.max_step);
    }
}
