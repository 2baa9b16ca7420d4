//! Whether the user walks, from the hand's motion at the step frequency: shared by the
//! trackers (which model a walking hand differently from a still one) and the discoverer
//! (which places points in the frame of the walk).

/// Whether the user walks, from the hand's motion at the step frequency, and the forward
/// speed assumed while they do. The forward speed is not observable from the points (a level
/// floor looks the same from anywhere) nor from an accelerometer (its integral drifts), so a
/// walking user is taken to walk at [`WALK_SPEED_M_S`]: that removes most of the smear the walk
/// puts on every vertical face and the distance it adds to every edge told late.
///
/// The [`GaitDetector::quick`] one (the trackers') sees a walk in either of: the RMS over
/// about a second of the pitch rate band-passed to about 0.5-3 Hz (the gait's pitch wobble;
/// the sweep's own rate is slower, tremor faster), or, with an accelerometer, of the vertical
/// acceleration low-passed to 3 Hz. The default one (the discoverer's, which moves every point
/// by the walk it assumes) band-passes both about the step frequency (the gait's bob; tremor's
/// acceleration is faster, also where a slow frame rate aliases it), and with an accelerometer
/// reads the acceleration only: a hand sweeping up and down without a pause turns round every
/// second or two, and each turnaround's step in the pitch rate fills a pitch-rate band too
/// (`vcane eval --suite approach`: a still hand sweeping at 45 deg/s was taken to walk, so that
/// every point moved by the walk assumed and a step took a new id on every sweep; with the
/// acceleration only, 45 to 81 % of the hazards were told as one). Without one, the narrow
/// band on the pitch rate is what a turnaround fills less (`WALK_PITCH_BAND_RMS_RAD_S`).
#[derive(Clone, Copy, Debug, PartialEq, Default)]
pub struct GaitDetector {
    last: Option<(f64, f64)>,
    rate_fast: [f64; 2],
    rate_slow: f64,
    accel_low: [f64; 2],
    /// The gait band-pass's state on the vertical acceleration: last two inputs and outputs.
    accel_band: [f64; 4],
    /// The same on the pitch rate (the default detector's).
    rate_band: [f64; 4],
    /// The band-pass's coefficients for the last time step (`b0 = -b2`, `a1`, `a2`).
    band_gains: (f64, [f64; 3]),
    energy_rate: f64,
    energy_accel: f64,
    /// How much of the energies' averages the samples so far fill (1 - exp(-elapsed / 1 s)):
    /// dividing by it keeps a young average from reading low.
    filled: f64,
    /// Whether a young average is read as it is (see [`GaitDetector::quick`]).
    quick: bool,
    /// The last time step and the filters' gains for it (samples mostly come at one rate).
    gains: (f64, [f64; 3]),
    walking: bool,
    levels: [f64; 2],
}

/// Which signal a band-pass filters.
#[derive(Clone, Copy)]
enum Band {
    Accel,
    Rate,
}

/// The forward speed of a walking user, m/s (the middle of 0.5-1.5 m/s).
pub const WALK_SPEED_M_S: f64 = 1.0;
/// Walking above this RMS vertical acceleration, m/s^2 ...
const WALK_ACCEL_RMS_M_S2: f64 = 1.4;
/// ... or above this RMS band-passed pitch rate, rad/s (pitch only; the quick detector's
/// 0.5-3 Hz band) ...
const WALK_PITCH_RATE_RMS_RAD_S: f64 = 0.32;
/// ... or, for the default detector, this RMS of the pitch rate band-passed about the step
/// frequency as the acceleration is ([`GAIT_BAND_HZ`], [`GAIT_BAND_Q`]), rad/s: a sweep's
/// turnaround, a step in the rate, puts less into this band than into the wide one, where a
/// still hand sweeping without a pause read as a walk (`vcane eval --suite approach --split
/// tune`, pitch only: a still hand's hazard told under one id in 46 to 84 % of the approaches,
/// the walking traces' and gait model's ending with the right class 55.9 / 55.6 to 54.4 / 57.1 %;
/// `SEEDS=6 hazdiag tune`, one sweep: walking 52.8 / 68.7 to 55.2 / 69.2 %, standing the same; at
/// 0.32 the still hand gained 3 points more and the traces lost 4 more, at 0.2 the still hand
/// 15 points less).
const WALK_PITCH_BAND_RMS_RAD_S: f64 = 0.25;
/// Centre of the band the vertical acceleration is measured in, Hz (a step frequency of
/// 1.6-2.2 Hz) ...
const GAIT_BAND_HZ: f64 = 1.9;
/// ... and its quality factor (half power at about 1.35 and 2.65 Hz). A still hand's tremor
/// moves the sensor a few centimetres ahead of the wrist by metres a second squared, and a
/// 15 Hz camera's frames alias it to a few hertz: below 3 Hz (two low-pass stages, as before)
/// it read 1.1 m/s^2 RMS, in this band 0.7, against a walk's 1.6-2.8 and 2.0-3.6 (medians of
/// the tuning runs' 90th percentiles, `LV=1 GAIT=1 cargo run --release -p vcane-eval --example
/// hazdiag`). A still hand taken for a walk has every point moved by the walk assumed
/// (`SEEDS=6 hazdiag tune`: standing with acceleration 93.1 to 94.6 % right, the walking
/// traces 66.3 to 67.1 %, the gait model 79.3 to 79.5 %; a quality factor of 1 or 2 gained
/// less, 0.7 lost standing; the threshold at 1.1 or 1.8 instead of 1.4 gained nothing).
const GAIT_BAND_Q: f64 = 1.5;
/// Time constant of the two low-pass stages before the pitch rate's measure, seconds (a 3 Hz
/// corner).
const GAIT_LOW_PASS_S: f64 = 0.05;
/// Time over which both energies are averaged, seconds (about two steps).
const ENERGY_S: f64 = 1.0;
/// Hysteresis of both: stop walking below this share of the threshold.
const WALK_HYSTERESIS: f64 = 0.6;

impl GaitDetector {
    /// A detector that decides from its first samples (a young average is scaled up to what
    /// it averages so far), so that a walk shows within half a second: for the trackers, whose
    /// still model takes every bob for an edge. The default waits for its averages to fill
    /// (about a second), so that a still hand's first noisy second is not taken for a walk:
    /// for the discoverer, which moves every point by the walk it assumes.
    pub fn quick() -> Self {
        GaitDetector { quick: true, ..Default::default() }
    }

    /// Feed a sample's time, pitch and acceleration; returns the forward speed assumed, m/s.
    pub fn update(&mut self, t_s: f64, pitch_rad: f64, accel_m_s2: Option<[f64; 2]>) -> f64 {
        let Some((t0, p0)) = self.last.replace((t_s, pitch_rad)) else { return 0.0 };
        let dt = t_s - t0;
        if !(dt > 0.0 && dt < 0.5) {
            return self.speed();
        }
        if dt != self.gains.0 {
            let k = |tau: f64| 1.0 - libm::exp(-dt / tau);
            self.gains = (dt, [k(GAIT_LOW_PASS_S), k(0.3), k(ENERGY_S)]);
        }
        let [k_low, k_slow, k_energy] = self.gains.1;
        let rate = (pitch_rad - p0) / dt;
        let lp = |x: &mut [f64; 2], v: f64| {
            x[0] += k_low * (v - x[0]);
            x[1] += k_low * (x[0] - x[1]);
            x[1]
        };
        let band = if self.quick {
            // Two low-pass stages keep tremor (6-12 Hz) out; the slow one removes the sweep's
            // rate.
            let fast = lp(&mut self.rate_fast, rate);
            self.rate_slow += k_slow * (fast - self.rate_slow);
            fast - self.rate_slow
        } else {
            self.band(dt, rate, Band::Rate)
        };
        self.energy_rate += k_energy * (band * band - self.energy_rate);
        self.filled += k_energy * (1.0 - self.filled);
        let fill = if self.quick { self.filled } else { 1.0 };
        let rate_threshold = if self.quick { WALK_PITCH_RATE_RMS_RAD_S } else { WALK_PITCH_BAND_RMS_RAD_S };
        self.levels[0] = libm::sqrt(self.energy_rate / fill);
        let mut level = self.levels[0] / rate_threshold;
        if let Some([_, up]) = accel_m_s2 {
            // The quick detector keeps the low-pass, which settles sooner than the band-pass
            // rings up (`vcane eval --split tune`: with the band-pass the trackers' walking
            // false features rose by up to 0.02 a sweep).
            let a = if self.quick { lp(&mut self.accel_low, up) } else { self.band(dt, up, Band::Accel) };
            self.energy_accel += k_energy * (a * a - self.energy_accel);
            self.levels[1] = libm::sqrt(self.energy_accel / fill);
            level = if self.quick {
                level.max(self.levels[1] / WALK_ACCEL_RMS_M_S2)
            } else {
                self.levels[1] / WALK_ACCEL_RMS_M_S2
            };
        }
        self.walking = if self.walking { level > WALK_HYSTERESIS } else { level > 1.0 };
        self.speed()
    }

    /// The vertical acceleration band-passed about the step frequency ([`GAIT_BAND_HZ`],
    /// [`GAIT_BAND_Q`]; a biquad band-pass of unit gain at its centre).
    fn band(&mut self, dt: f64, x: f64, which: Band) -> f64 {
        if dt != self.band_gains.0 {
            let w0 = core::f64::consts::TAU * GAIT_BAND_HZ * dt;
            let (sw, cw) = (libm::sin(w0), libm::cos(w0));
            let alpha = sw / (2.0 * GAIT_BAND_Q);
            let a0 = 1.0 + alpha;
            self.band_gains = (dt, [alpha / a0, -2.0 * cw / a0, (1.0 - alpha) / a0]);
        }
        let [b0, a1, a2] = self.band_gains.1;
        let state = match which {
            Band::Accel => &mut self.accel_band,
            Band::Rate => &mut self.rate_band,
        };
        let [x1, x2, y1, y2] = *state;
        let y = b0 * (x - x2) - a1 * y1 - a2 * y2;
        *state = [x, x1, y, y1];
        y
    }

    /// The two gait measures: the band-passed pitch rate's RMS (rad/s) and the filtered
    /// vertical acceleration's RMS (m/s^2; band-passed, or low-passed for the quick detector).
    pub fn levels(&self) -> [f64; 2] {
        self.levels
    }

    /// Whether the user walks.
    pub fn walking(&self) -> bool {
        self.walking
    }

    fn speed(&self) -> f64 {
        if self.walking { WALK_SPEED_M_S } else { 0.0 }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Seconds until a hand bobbing `bob_m` (peak) at 1.9 Hz with `wobble_rad` of pitch wobble
    /// is taken to walk, fed at `rate_hz` with the accelerometer or without; `None` if never
    /// within 3 s.
    fn seen_after(bob_m: f64, wobble_rad: f64, rate_hz: f64, accel: bool) -> Option<f64> {
        seen_by(GaitDetector::quick(), bob_m, wobble_rad, rate_hz, accel)
    }

    /// [`seen_after`] for a given detector.
    fn seen_by(mut g: GaitDetector, bob_m: f64, wobble_rad: f64, rate_hz: f64, accel: bool) -> Option<f64> {
        let w = core::f64::consts::TAU * 1.9;
        (0..(3.0 * rate_hz) as usize).find_map(|i| {
            let t = i as f64 / rate_hz;
            let pitch = -1.0 + 0.35 * t + wobble_rad * libm::sin(w * t + 0.4);
            let a = accel.then(|| [0.0, -bob_m * w * w * libm::cos(w * t)]);
            g.update(t, pitch, a);
            g.walking().then_some(t)
        })
    }

    #[test]
    fn a_gait_is_seen_within_about_a_step_and_a_still_hand_is_not() {
        // A young average is not read low: 2 cm of bob shows within half a second.
        let t = seen_after(0.02, 0.0, 30.0, true).expect("bob");
        assert!(t < 0.5, "{t}");
        // 2.4 deg RMS of pitch wobble (the traces' median), from the pitch alone.
        let t = seen_after(0.0, 0.06, 30.0, false).expect("wobble");
        assert!(t < 0.7, "{t}");
        // A steady sweep with no gait is never taken for one.
        assert_eq!(seen_after(0.0, 0.0, 30.0, true), None);
        assert_eq!(seen_after(0.0, 0.0, 100.0, false), None);
        // The discoverer's detector, band-passed, waits for its averages (about a second).
        let t = seen_by(GaitDetector::default(), 0.02, 0.0, 15.0, true).expect("bob, band-passed");
        assert!((0.5..1.5).contains(&t), "{t}");
        assert_eq!(seen_by(GaitDetector::default(), 0.0, 0.0, 15.0, true), None);
    }

    #[test]
    fn a_still_hand_sweeping_up_and_down_without_a_pause_is_no_walk_to_the_discoverer() {
        // 50 deg at 45 deg/s, the rate reversed over 0.3 s at each end, for 10 s at 30 Hz,
        // with and without the accelerometer.
        let (span, rate, turn_s) = (50f64.to_radians(), 45f64.to_radians(), 0.3);
        let leg_s = span / rate;
        let pitches: std::vec::Vec<f64> = (0..300)
            .scan(-1.2, |p, i| {
                let t = i as f64 / 30.0;
                // Time from the nearest turnaround, and which way the leg runs.
                let u = t % (2.0 * leg_s);
                let (from_turn, dir) = if u < leg_s {
                    (u.min(leg_s - u), 1.0)
                } else {
                    ((u - leg_s).min(2.0 * leg_s - u), -1.0)
                };
                *p += rate * dir * (from_turn / (turn_s / 2.0)).min(1.0) / 30.0;
                Some(*p)
            })
            .collect();
        let pitch = |t: f64| pitches[((t * 30.0).round() as usize).min(299)];
        for accel in [false, true] {
            let mut g = GaitDetector::default();
            for i in 0..300 {
                let t = i as f64 / 30.0;
                g.update(t, pitch(t), accel.then_some([0.0, 0.0]));
                assert!(!g.walking(), "taken for a walk at {t:.2} s (accelerometer: {accel})");
            }
        }
        // The gait's wobble on top of the same sweep still is one.
        let mut g = GaitDetector::default();
        let w = core::f64::consts::TAU * 1.9;
        let walked = (0..300).any(|i| {
            let t = i as f64 / 30.0;
            g.update(t, pitch(t) + 0.06 * libm::sin(w * t), None);
            g.walking()
        });
        assert!(walked);
    }
}
