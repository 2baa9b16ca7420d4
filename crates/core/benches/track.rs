//! Per-sample cost of the trackers: `cargo bench -p vcane-core --bench track`.
//! Target (tracking issue): at least 20 million samples per second on one core.

use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use std::hint::black_box;
use vcane_core::RangeSample;
use vcane_core::track::tuned;
use vcane_core::track::{
    AnyModel, Cusum, DecisionRule, GammaFree, KnownAngle, ObservationNoise, RangeOnly, Tracker, TrackerConfig,
};

/// A floor then a wall, swept at 1 deg a sample, with a little deterministic noise.
fn profile(n: usize) -> Vec<RangeSample> {
    (0..n)
        .map(|i| {
            let th = (-60.0 + (i % 80) as f64 * 0.75).to_radians();
            let floor = -1.0 / th.sin();
            let wall = 2.0 / th.cos();
            let r = if th < 0.0 { floor.min(wall) } else { wall };
            let noise = 0.003 * (((i * 7919) % 101) as f64 / 50.0 - 1.0);
            RangeSample::new(i as f64 / 100.0, r + noise).with_pitch(th)
        })
        .collect()
}

fn cfg(rule: DecisionRule) -> TrackerConfig {
    TrackerConfig {
        noise: ObservationNoise::Constant { sigma_m: 0.01, relative: 0.005 },
        gate_probability: 0.99,
        confirm_gate_probability: 0.999,
        rule,
        max_gap_samples: 2,
        cusum: Cusum::DEFAULT,
        max_feature_range_m: f64::INFINITY,
        // As a device runs them: returns to the old surface and the learned lag (both act only
        // on pitched samples).
        return_window_s: tuned::RETURN_WINDOW_S,
        learn_lag: true,
    }
}

fn bench(c: &mut Criterion) {
    let samples = profile(10_000);
    let no_pitch: Vec<RangeSample> = samples.iter().map(|s| RangeSample { pitch_rad: None, ..*s }).collect();
    // A walking hand's bob in the acceleration (2 cm at 1.9 Hz), for the pitch+accel model.
    let with_accel: Vec<RangeSample> = samples
        .iter()
        .map(|s| {
            let w = std::f64::consts::TAU * 1.9;
            s.with_accel([0.0, -0.02 * w * w * (w * s.t_s).sin()])
        })
        .collect();
    let tuned_model = |model| {
        *tuned::tracker(&tuned::Settings {
            model,
            rule: DecisionRule::Confirm,
            gate_probability: 0.985,
            process_noise: tuned::PLANE_NOISE,
            turn_jerk: 0.0,
            offset_forward_m: 0.13,
            noise: ObservationNoise::Constant { sigma_m: 0.01, relative: 0.005 },
            pitch_sigma_rad: tuned::PITCH_SIGMA_RAD,
        })
        .model()
    };
    let mut g = c.benchmark_group("tracker per sample");
    g.throughput(Throughput::Elements(samples.len() as u64));
    let cases: [(&str, AnyModel, DecisionRule, &[RangeSample]); 6] = [
        (
            "paper (gamma-free, first failure)",
            AnyModel::GammaFree(GammaFree::new(0.0, 0.0)),
            DecisionRule::FirstFailure,
            &no_pitch,
        ),
        (
            "gamma-free+confirm",
            AnyModel::GammaFree(GammaFree::new(0.0, 0.3)),
            DecisionRule::Confirm,
            &no_pitch,
        ),
        (
            "range-only+confirm",
            AnyModel::RangeOnly(RangeOnly::new(
                0.0,
                0.005,
                tuned::RANGE_ONLY_RATE_NOISE,
                tuned::RANGE_ONLY_FIRST_SPEED_RAD_S,
                tuned::RANGE_ONLY_TURN_JERK,
            )),
            DecisionRule::Confirm,
            &no_pitch,
        ),
        (
            "known-angle+confirm",
            AnyModel::KnownAngle(KnownAngle::new(0.0, 0.0, 0.002, 0.0)),
            DecisionRule::Confirm,
            &samples,
        ),
        (
            "pitch-gait+confirm (moving pivot)",
            tuned_model(tuned::ModelKind::PitchGait),
            DecisionRule::Confirm,
            &samples,
        ),
        (
            "pitch-accel+confirm (moving pivot)",
            tuned_model(tuned::ModelKind::PitchAccel),
            DecisionRule::Confirm,
            &with_accel,
        ),
    ];
    for (name, model, rule, input) in cases {
        g.bench_function(name, |b| {
            b.iter(|| {
                let mut t = Tracker::new(model, cfg(rule));
                let mut n = 0u32;
                for s in input {
                    n += t.push(black_box(s)).feature.is_some() as u32;
                }
                n
            })
        });
    }
    // Where the known-angle tracker's time goes: the same filter and gate without the learned
    // lag, the kept old surface and the drift test.
    let bare = TrackerConfig {
        learn_lag: false,
        return_window_s: 0.0,
        cusum: Cusum::OFF,
        ..cfg(DecisionRule::Confirm)
    };
    g.bench_function("known-angle, filter and gate only", |b| {
        b.iter(|| {
            let mut t = Tracker::new(KnownAngle::new(0.0, 0.0, 0.002, 0.0), bare);
            let mut n = 0u32;
            for s in &samples {
                n += t.push(black_box(s)).feature.is_some() as u32;
            }
            n
        })
    });
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
