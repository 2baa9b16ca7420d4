//! Quick tuning loop: `cargo run --release -p vcane-eval --example tune -- SEEDS`.
use vcane_eval::detectors::{DecisionRuleChoice as R, DetectorSpec, ModelChoice as M};
use vcane_eval::suite::{HandClass, NamedDetector, SensorClass, evaluate, suite};

fn main() {
    let seeds: u64 = std::env::args().nth(1).and_then(|s| s.parse().ok()).unwrap_or(2);
    let dets = [
        NamedDetector { name: "second-diff", spec: |_| DetectorSpec::SecondDifference { k: 4.0 } },
        NamedDetector {
            name: "paper",
            spec: |_| DetectorSpec::Tracker {
                model: M::GammaFree,
                rule: R::FirstFailure,
                gate: 0.99,
                process_noise: 0.0,
                offset_forward_m: 0.0,
            },
        },
        NamedDetector {
            name: "gf-confirm",
            spec: |h| DetectorSpec::Tracker {
                model: M::GammaFree,
                rule: R::Confirm,
                gate: 0.999,
                process_noise: 0.3,
                offset_forward_m: h.nominal_offset_m(),
            },
        },
        NamedDetector {
            name: "range-only",
            spec: |h| DetectorSpec::Tracker {
                model: M::RangeOnly,
                rule: R::Confirm,
                gate: 0.999,
                process_noise: match h {
                    HandClass::Real => 0.3f64.to_radians(),
                    HandClass::Paper => 0.02f64.to_radians(),
                },
                offset_forward_m: h.nominal_offset_m(),
            },
        },
        NamedDetector {
            name: "ka-first",
            spec: |h| DetectorSpec::Tracker {
                model: M::KnownAngle,
                rule: R::FirstFailure,
                gate: 0.99,
                process_noise: 0.0,
                offset_forward_m: h.nominal_offset_m(),
            },
        },
        NamedDetector {
            name: "ka-confirm",
            spec: |h| DetectorSpec::Tracker {
                model: M::KnownAngle,
                rule: R::Confirm,
                gate: 0.999,
                process_noise: 0.002,
                offset_forward_m: h.nominal_offset_m(),
            },
        },
    ];
    let names: Vec<&str> = dets.iter().map(|d| d.name).collect();
    let mut runs = suite(HandClass::Real, &[7.0, 20.0, 45.0], &SensorClass::ALL, seeds);
    runs.extend(suite(HandClass::Paper, &[7.0], &[SensorClass::Camera15], seeds * 3));
    let t = std::time::Instant::now();
    let res = evaluate(&runs, &dets).unwrap();
    eprintln!("{} runs in {:.1} s", runs.len(), t.elapsed().as_secs_f64());
    println!("{}", vcane_eval::report::standard(&res, &names));
    println!("{}", vcane_eval::report::by_class(&res, &names));
}
