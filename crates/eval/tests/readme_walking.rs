//! The README's walking figures are what the code measures: this test runs the same held-out
//! evaluation as `vcane eval --seeds 2 --hands walk-trace,walk-gait` and checks every row of the
//! README's table (between the `walking-figures` markers) within its stated tolerance (0.5
//! points of recall, of all edges and of the edges nearer than 3.5 m, 0.02 false features per
//! sweep; the run is seeded, so it matches exactly on any machine up to rounding).

mod common;

use vcane_eval::detectors::standard_detectors;
use vcane_eval::suite::{HandClass, SensorClass, Split, evaluate, suite, summarise};

#[test]
fn readme_walking_figures_match_the_held_out_evaluation() {
    let hands = common::hands_with_data(&[HandClass::WalkGait, HandClass::WalkTrace]);
    let sensors = [SensorClass::Camera15, SensorClass::Camera30, SensorClass::Lidar100];
    let runs: Vec<_> =
        hands.iter().flat_map(|&h| suite(h, Split::HeldOut, &[20.0, 45.0], &sensors, 2)).collect();
    let dets = standard_detectors();
    let results = evaluate(&runs, &dets).unwrap();
    let mut checked = 0;
    for cells in common::readme_rows("walking-figures") {
        let (Some(det), Some(hand)) = (cells.first().map(String::as_str), cells.get(1).map(String::as_str))
        else {
            continue;
        };
        let Some(h) = hands.iter().copied().find(|h| h.name() == hand) else { continue };
        if !dets.iter().any(|d| d.name == det) {
            continue;
        }
        let s = summarise(results.iter().filter(|r| r.detector == det && r.run.hand == h));
        let row = format!("{det} / {hand}");
        common::assert_within(
            &row,
            0.5,
            &[
                ("recall (%)", 100.0 * s.recall, common::number(&cells[2])),
                (
                    "recall of the edges nearer than 3.5 m (%)",
                    100.0 * s.recall_near,
                    common::number(&cells[6]),
                ),
            ],
        );
        common::assert_within(
            &row,
            0.02,
            &[("false features a sweep", s.false_alarms_per_sweep, common::number(&cells[3]))],
        );
        checked += 1;
    }
    assert!(checked >= 4, "only {checked} README rows checked");
}
