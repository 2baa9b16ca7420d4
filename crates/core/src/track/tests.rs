//! Tests run with `std` (the default feature).
use super::*;
use crate::geometry::Sensor;
use std::vec::Vec;

fn cfg(rule: DecisionRule) -> TrackerConfig {
    TrackerConfig {
        noise: ObservationNoise::Constant { sigma_m: 0.005, relative: 0.0 },
        gate_probability: 0.999,
        confirm_gate_probability: 0.999,
        rule,
        max_gap_samples: 2,
        cusum: Cusum::OFF,
        max_feature_range_m: f64::INFINITY,
        return_window_s: 0.0,
        learn_lag: false,
    }
}

/// Floor at 1 m below the pivot, then a wall at 2 m: pitch from -60 deg up, 1 deg a sample.
fn floor_then_wall(n: usize) -> ([RangeSample; 64], usize) {
    let mut out = [RangeSample::no_return(0.0); 64];
    let mut edge = 0;
    for (i, o) in out.iter_mut().enumerate().take(n) {
        let th = (-60.0 + i as f64).to_radians();
        let floor = -1.0 / libm::sin(th);
        let wall = 2.0 / libm::cos(th);
        let r = if floor < wall { floor } else { wall };
        if floor >= wall && edge == 0 {
            edge = i;
        }
        *o = RangeSample::new(i as f64 * 0.05, r).with_pitch(th);
    }
    (out, edge)
}

#[test]
fn known_angle_finds_the_wall_foot_as_a_crease() {
    let (samples, edge) = floor_then_wall(50);
    let mut t = Tracker::new(KnownAngle::new(0.0, 0.0, 0.0, 0.0), cfg(DecisionRule::Confirm));
    let feats: Vec<Feature> = samples[..50].iter().filter_map(|s| t.push(s).feature).collect();
    assert_eq!(feats.len(), 1, "{feats:?}");
    let f = feats[0];
    assert_eq!(f.index as usize, edge);
    assert_eq!(f.decided_index as usize, edge + 1);
    assert_eq!(f.kind, FeatureKind::Crease);
}

#[test]
fn a_single_glitch_is_not_a_feature_with_confirmation_but_is_for_the_paper() {
    let (mut samples, _) = floor_then_wall(20);
    samples[10].range_m = Some(3.0);
    let mut t = Tracker::new(KnownAngle::new(0.0, 0.0, 0.0, 0.0), cfg(DecisionRule::Confirm));
    let mut glitches = 0;
    for s in &samples[..20] {
        let st = t.push(s);
        assert!(st.feature.is_none());
        glitches += st.glitch_index.is_some() as u32;
    }
    assert_eq!(glitches, 1);
    let mut t = Tracker::new(KnownAngle::new(0.0, 0.0, 0.0, 0.0), cfg(DecisionRule::FirstFailure));
    let n = samples[..20].iter().filter(|s| t.push(s).feature.is_some()).count();
    assert!(n >= 1);
}

/// A floor 1 m below seen through a noisy sensor (10 cm), dropping by 11 cm at 30 deg down:
/// each sample past the edge lies about 0.22 m (2.2 sigma, 11 % of the range) beyond the floor.
#[test]
fn a_deviation_held_on_the_next_sample_is_an_edge_though_the_wide_gate_takes_it() {
    let cfg = TrackerConfig {
        noise: ObservationNoise::Constant { sigma_m: 0.1, relative: 0.0 },
        gate_probability: 0.9,
        confirm_gate_probability: 0.9999,
        ..cfg(DecisionRule::Confirm)
    };
    let range = |i: usize, drop_m: f64| {
        let th = (-60.0 + i as f64).to_radians();
        let x_edge = 1.0 / libm::tan(30f64.to_radians());
        let depth = if -1.0 / libm::tan(th) < x_edge { 1.0 } else { 1.0 + drop_m };
        RangeSample::new(i as f64 * 0.05, -depth / libm::sin(th)).with_pitch(th)
    };
    let run = |samples: &[RangeSample]| {
        let mut t = Tracker::new(KnownAngle::new(0.0, 0.0, 0.0, 0.0), cfg);
        samples.iter().filter_map(|s| t.push(s).feature).collect::<Vec<_>>()
    };
    let drop: Vec<RangeSample> = (0..40).map(|i| range(i, 0.11)).collect();
    let found = run(&drop);
    assert_eq!(found.len(), 1, "{found:?}");
    assert_eq!(found[0].index, 30);
    assert_eq!(found[0].kind, FeatureKind::JumpFarther);
    // One sample as far off, the next back on the floor: a glitch still.
    let mut glitch: Vec<RangeSample> = (0..40).map(|i| range(i, 0.0)).collect();
    glitch[30] = range(30, 0.11);
    assert!(run(&glitch).is_empty());
}

/// A floor 1 m below swept up past its horizon onto a wall 5 m ahead, the wall's first return
/// the last below the horizon: the floor cannot even predict the next one.
#[test]
fn a_return_beyond_the_floors_horizon_confirms_the_candidate_before_it() {
    let wall_m = 5.0;
    let pitches_deg = [-40.0, -35.0, -30.0, -25.0, -20.0, -16.0, -13.0, -5.0, 2.0, 5.0, 8.0];
    let samples: Vec<RangeSample> = pitches_deg
        .iter()
        .enumerate()
        .map(|(i, &deg)| {
            let th = f64::to_radians(deg);
            let floor = if th < 0.0 { -1.0 / libm::sin(th) } else { f64::INFINITY };
            RangeSample::new(i as f64 * 0.05, floor.min(wall_m / libm::cos(th))).with_pitch(th)
        })
        .collect();
    let mut t = Tracker::new(KnownAngle::new(0.0, 0.0, 0.0, 0.0), cfg(DecisionRule::Confirm));
    let found: Vec<Feature> = samples.iter().filter_map(|s| t.push(s).feature).collect();
    assert_eq!(found.len(), 1, "{found:?}");
    assert_eq!((found[0].index, found[0].decided_index), (7, 8));
    assert_eq!(found[0].kind, FeatureKind::JumpNearer);
    // A track only just started (on two returns) may not see its horizon yet.
    let mut young = Tracker::new(KnownAngle::new(0.0, 0.0, 0.0, 0.0), cfg(DecisionRule::Confirm));
    assert!(samples[5..].iter().all(|s| young.push(s).feature.is_none()));
}

#[test]
fn gamma_free_finds_a_drop_off_as_a_jump_farther() {
    // Constant-rate pivot over a floor 1 m below that drops by 20 cm at x = 1.5 m.
    let mut t = Tracker::new(GammaFree::new(0.0, 0.0), cfg(DecisionRule::Confirm));
    let mut found = None;
    for i in 0..40 {
        let th = (-60.0 + i as f64).to_radians();
        let x_top = -1.0 / libm::tan(th);
        let r = if x_top < 1.5 { -1.0 / libm::sin(th) } else { -1.2 / libm::sin(th) };
        if let Some(f) = t.push(&RangeSample::new(i as f64 * 0.05, r)).feature {
            found = Some(f);
        }
    }
    let f = found.expect("a feature");
    assert_eq!(f.kind, FeatureKind::JumpFarther);
    assert!(f.range_after_m > f.range_before_m + 0.2);
}

#[test]
fn no_return_is_never_filled_in_and_long_gaps_end_the_track() {
    let (mut samples, _) = floor_then_wall(20);
    for s in &mut samples[5..9] {
        s.range_m = None;
    }
    let mut t = Tracker::new(KnownAngle::new(0.0, 0.0, 0.0, 0.0), cfg(DecisionRule::Confirm));
    let steps: [Step; 20] = core::array::from_fn(|i| t.push(&samples[i]));
    for st in &steps[5..9] {
        assert_eq!(st.status, Status::NoReturn);
        assert!(st.filtered_m.is_none() && st.predicted_m.is_none());
    }
    assert_eq!(steps[9].status, Status::Initialising, "a 4-sample gap ends the track");
}

#[test]
fn eq12_noise_runs_with_the_prototype() {
    let mut t = Tracker::new(
        GammaFree::new(0.0, 0.0),
        TrackerConfig { noise: ObservationNoise::eq12(Sensor::PROTOTYPE), ..cfg(DecisionRule::Confirm) },
    );
    let (samples, _) = floor_then_wall(20);
    for s in &samples[..20] {
        t.push(s);
    }
}

/// A wall 2 m ahead seen from 35 deg below its normal up to the turnaround and back, the hand
/// slowing linearly to a standstill over its last 15 deg and speeding up again (the simulator's
/// eased turnaround), at 7 deg/s and 15 Hz; readings exact but for a fixed +-3 mm pattern.
fn wall_turnaround() -> Vec<RangeSample> {
    let w = (7.0f64 / 15.0).to_radians();
    let ease = 15f64.to_radians();
    let n = (2.0 * ease / w) as usize; // samples to slow down from w to 0
    let mut omegas = Vec::new();
    omegas.extend(core::iter::repeat_n(w, 60));
    // Linear ramp from w through 0 to -w over 2n samples.
    omegas.extend((0..2 * n).map(|k| w * (1.0 - (k as f64 + 0.5) / n as f64)));
    omegas.extend(core::iter::repeat_n(-w, 60));
    let mut psi = -35f64.to_radians();
    omegas
        .iter()
        .enumerate()
        .map(|(i, dw)| {
            psi += dw;
            let wobble = [0.003, -0.002, 0.0, 0.002, -0.003][i % 5];
            RangeSample::new(i as f64 / 15.0, 2.0 / libm::cos(psi) + wobble)
        })
        .collect()
}

#[test]
fn range_only_follows_a_smooth_turnaround_only_when_the_speed_may_change() {
    let samples = wall_turnaround();
    let features = |turn_jerk: f64| {
        let mut c = cfg(DecisionRule::Confirm);
        c.cusum = Cusum::DEFAULT;
        let mut t = Tracker::new(RangeOnly::new(0.0, 0.0, 0.0775, 0.15, turn_jerk), c);
        samples.iter().filter_map(|s| t.push(s).feature).count()
    };
    // A steady-speed model takes the slowing hand for a change of surface...
    assert!(features(0.0) > 0, "the rigid model should be fooled here");
    // ...one that lets the speed change smoothly follows it through the reversal.
    assert_eq!(features(1.0), 0);
}

/// Floor at 1 m below the pivot and a wall at 2 m, swept up past the wall's foot by `over`
/// samples of 1 deg, then back down: the beam crosses the edge twice.
fn floor_wall_and_back(over: usize) -> (Vec<RangeSample>, usize) {
    let (up, edge) = floor_then_wall(64);
    let mut out: Vec<RangeSample> = up[..edge + over].to_vec();
    for k in 0..12 {
        let th = up[edge + over - 2 - k].pitch_rad.unwrap();
        let (floor, wall) = (-1.0 / libm::sin(th), 2.0 / libm::cos(th));
        out.push(RangeSample::new(out.len() as f64 * 0.05, floor.min(wall)).with_pitch(th));
    }
    (out, edge)
}

#[test]
fn a_beam_back_on_the_old_surface_goes_on_with_the_old_track() {
    let (samples, edge) = floor_wall_and_back(3);
    // On the way back: the wall down to the edge, then the floor 1 deg below it (inside the
    // tremor's margin: it fails the wall's track), then 2 deg below (back, beyond the margin).
    let back = edge + 2 * 3;
    assert!(samples[back].pitch_rad.unwrap() < (-60.0 + edge as f64 - 1.5).to_radians());
    let cfg = TrackerConfig { return_window_s: 0.3, ..cfg(DecisionRule::Confirm) };
    let mut t = Tracker::new(KnownAngle::new(0.0, 0.0, 0.0, 0.0), cfg);
    let steps: Vec<Step> = samples.iter().map(|s| t.push(s)).collect();
    let feats: Vec<Feature> = steps.iter().filter_map(|s| s.feature).collect();
    assert_eq!(feats.len(), 2, "{feats:?}");
    assert_eq!((feats[0].index as usize, feats[0].kind), (edge, FeatureKind::Crease));
    // The crossing back starts at the sample that failed the wall, decided where the beam is
    // back, and the floor's old track goes on from there.
    assert_eq!((feats[1].index as usize, feats[1].decided_index as usize), (back - 1, back), "{feats:?}");
    assert_eq!(feats[1].kind, FeatureKind::Crease);
    assert_eq!(steps[back].status, Status::Decided);
    assert!(steps[back + 1..].iter().all(|s| s.status == Status::Tracking), "{:?}", &steps[back..]);
}

#[test]
fn a_beam_that_stays_beyond_the_edge_is_not_back() {
    let (samples, edge) = floor_then_wall(50);
    let cfg = TrackerConfig { return_window_s: 10.0, ..cfg(DecisionRule::Confirm) };
    let mut t = Tracker::new(KnownAngle::new(0.0, 0.0, 0.0, 0.0), cfg);
    let feats: Vec<Feature> = samples[..50].iter().filter_map(|s| t.push(s).feature).collect();
    assert_eq!(feats.len(), 1, "{feats:?}");
    assert_eq!(feats[0].index as usize, edge);
}

/// A floor 1 m below the pivot swept up and down at 0.5 Hz (+-15 deg about -40 deg), 100 Hz,
/// the pitch read `lag_s` late.
fn floor_swept_with_a_late_pitch(lag_s: f64, n: usize) -> Vec<RangeSample> {
    let pitch = |t: f64| (-40.0 + 15.0 * libm::sin(core::f64::consts::TAU * 0.5 * t)).to_radians();
    (0..n)
        .map(|i| {
            let t = i as f64 * 0.01;
            let noise = 0.002 * (((i * 7919) % 101) as f64 / 50.0 - 1.0);
            RangeSample::new(t, -1.0 / libm::sin(pitch(t)) + noise).with_pitch(pitch(t - lag_s))
        })
        .collect()
}

#[test]
fn the_pitchs_lag_is_learned_from_the_floor_and_the_late_pitch_stops_looking_like_edges() {
    let samples = floor_swept_with_a_late_pitch(0.008, 2000);
    // Features in the second half, after the first has taught the lag.
    let run = |learn_lag: bool| {
        let cfg = TrackerConfig { learn_lag, ..cfg(DecisionRule::Confirm) };
        let mut t = Tracker::new(KnownAngle::new(0.0, 0.0, 0.0, 0.0), cfg);
        let features: Vec<bool> = samples.iter().map(|s| t.push(s).feature.is_some()).collect();
        (t.lag_s(), features[1000..].iter().filter(|&&f| f).count())
    };
    let (lag, after) = run(true);
    assert!((lag - 0.008).abs() < 0.0015, "learned {lag} s");
    let (none, after_without) = run(false);
    assert_eq!(none, 0.0);
    assert!(after_without > 0, "an 8 ms late pitch on a bare floor gives features");
    assert_eq!(after, 0, "with the lag learned, the floor is quiet");
}

#[test]
fn the_predictions_slope_is_the_ranges_change_with_the_pitch() {
    let (samples, _) = floor_then_wall(20);
    let mut m = KnownAngle::new(0.0, 0.0, 0.0, 0.0);
    for s in &samples[..6] {
        if m.ready() {
            m.predict(s.pitch_rad).unwrap();
            m.correct(s.range_m.unwrap(), 1e-6);
        } else {
            m.init(s.pitch_rad, s.range_m.unwrap(), 1e-6);
        }
    }
    let th = samples[6].pitch_rad.unwrap();
    let e = 1e-6;
    let p = m.predict(Some(th)).unwrap();
    let q = m.predict(Some(th + e)).unwrap();
    let numeric = (q.range_m - p.range_m) / e;
    assert!((p.slope_m_rad - numeric).abs() < 1e-3 * numeric.abs(), "{} against {numeric}", p.slope_m_rad);
}
