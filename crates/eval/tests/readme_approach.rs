//! The README's across-sweeps figures are what the code measures: this test runs the same
//! held-out approach suite as `vcane eval --suite approach --seeds 2` and checks every row of the
//! README's table (between the `approach-figures` markers) within 0.5 points (the run is seeded,
//! so it matches exactly on any machine up to rounding).

mod common;

use vcane_eval::approach::{HANDS, INPUTS, approach_runs, evaluate_approaches, summarise_approaches};
use vcane_eval::suite::Split;

#[test]
fn readme_approach_figures_match_the_held_out_evaluation() {
    let hands = common::hands_with_data(&HANDS);
    let runs: Vec<_> = hands.iter().flat_map(|&h| approach_runs(h, Split::HeldOut, 2)).collect();
    let scores = evaluate_approaches(&runs, &INPUTS).unwrap();
    let mut checked = 0;
    for cells in common::readme_rows("approach-figures") {
        let Some(h) = hands.iter().copied().find(|h| Some(&h.name().to_string()) == cells.first()) else {
            continue;
        };
        let Some(i) = INPUTS.into_iter().find(|i| Some(&i.name().to_string()) == cells.get(1)) else {
            continue;
        };
        let s = summarise_approaches(scores.iter().filter(|r| r.run.run.hand == h && r.input == i));
        let row = format!("{} / {}", h.name(), i.name());
        common::assert_within(
            &row,
            0.5,
            &[
                ("hazard told", 100.0 * s.told_share, common::number(&cells[3])),
                ("told as one hazard", 100.0 * s.one_id_share, common::number(&cells[4])),
                ("sweeps told / sweeps reaching it", 100.0 * s.legs_told_share, common::number(&cells[5])),
                ("final class right", 100.0 * s.final_right_share, common::number(&cells[6])),
                ("bare floor quiet", 100.0 * s.floor_quiet_share, common::number(&cells[8])),
            ],
        );
        checked += 1;
    }
    assert!(checked >= 4, "only {checked} README rows checked");
}
