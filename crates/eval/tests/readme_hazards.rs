//! The README's environment-discovery figures are what the code measures: this test runs the
//! same held-out hazard suite as `vcane eval --suite hazards --seeds 2` and checks every row of
//! the README's table (between the `hazard-figures` markers) within 0.5 points (the run is
//! seeded, so it matches exactly on any machine up to rounding).

mod common;

use vcane_eval::hazards::{HANDS, Input, evaluate_hazards, standard_runs, summarise_hazards};
use vcane_eval::suite::Split;

#[test]
fn readme_hazard_figures_match_the_held_out_evaluation() {
    let hands = common::hands_with_data(&HANDS);
    let scores = evaluate_hazards(&standard_runs(&hands, Split::HeldOut, 2), &Input::ALL).unwrap();
    let mut checked = 0;
    for cells in common::readme_rows("hazard-figures") {
        let Some(h) = hands.iter().copied().find(|h| Some(&h.name().to_string()) == cells.first()) else {
            continue;
        };
        let Some(i) = Input::ALL.into_iter().find(|i| Some(&i.name().to_string()) == cells.get(1)) else {
            continue;
        };
        let s = summarise_hazards(scores.iter().filter(|r| r.run.run.hand == h && r.input == i));
        let row = format!("{} / {}", h.name(), i.name());
        common::assert_within(
            &row,
            0.5,
            &[
                ("first hazard right (final)", 100.0 * s.final_right_share, common::number(&cells[3])),
                ("first told right", 100.0 * s.first_right_share, common::number(&cells[4])),
                ("bare floor quiet", 100.0 * s.floor_quiet_share, common::number(&cells[5])),
            ],
        );
        checked += 1;
    }
    assert!(checked >= 6, "only {checked} README rows checked");
}
