//! Walking over a curb: the crossing suite's figures in the README are what the code measures
//! (`vcane eval --suite crossing --seeds 2`, the table between the `crossing-figures` markers,
//! within 0.5 points and 1 cm), and a walker who steps up or down a curb the device told is not told a
//! phantom step made of the body's own climb.

mod common;

use vcane_eval::crossing::{HANDS, INPUTS, crossing_runs, evaluate_crossings, summarise_crossings};
use vcane_eval::suite::{HandClass, Split};

#[test]
fn a_walker_climbing_a_told_curb_is_not_told_the_ground_ahead_moved() {
    // The tuning split's gait-model walkers (no recorded data needed), both inputs: without the
    // climb taken for what it is, 64 % of the 70 crossings whose curb was told were quiet
    // after it; with it, 80 %.
    let runs = crossing_runs(HandClass::WalkGait, Split::Tune, 1);
    let scores = evaluate_crossings(&runs, &INPUTS).unwrap();
    let s = summarise_crossings(scores.iter().filter(|s| s.told_before));
    assert!(s.crossings >= 50, "{} crossings", s.crossings);
    assert!(s.quiet_after_share >= 0.7, "quiet after {:.3} of {}", s.quiet_after_share, s.crossings);
}

#[test]
fn readme_crossing_figures_match_the_held_out_evaluation() {
    let hands = common::hands_with_data(&HANDS);
    let runs: Vec<_> = hands.iter().flat_map(|&h| crossing_runs(h, Split::HeldOut, 2)).collect();
    let scores = evaluate_crossings(&runs, &INPUTS).unwrap();
    let mut checked = 0;
    for cells in common::readme_rows("crossing-figures") {
        let Some(h) = hands.iter().copied().find(|h| Some(&h.name().to_string()) == cells.first()) else {
            continue;
        };
        let Some(i) = INPUTS.into_iter().find(|i| Some(&i.name().to_string()) == cells.get(1)) else {
            continue;
        };
        let up = cells[2] == "up";
        let s = summarise_crossings(
            scores.iter().filter(|r| r.run.run.hand == h && r.input == i && (r.height_m > 0.0) == up),
        );
        let row = format!("{} / {} / {}", h.name(), i.name(), cells[2]);
        common::assert_within(
            &row,
            0.5,
            &[
                ("crossings", s.crossings as f64, common::number(&cells[3])),
                ("told before", 100.0 * s.told_before_share, common::number(&cells[4])),
                ("told >= 1 m ahead", 100.0 * s.warned_share, common::number(&cells[6])),
                ("quiet after", 100.0 * s.quiet_after_share, common::number(&cells[7])),
            ],
        );
        let median = s.median_first_told_m.unwrap_or(f64::NAN);
        common::assert_within(&row, 0.01, &[("first told, m ahead", median, common::number(&cells[5]))]);
        checked += 1;
    }
    assert!(checked >= 4, "only {checked} README rows checked");
}
