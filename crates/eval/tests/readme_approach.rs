//! The README's across-sweeps figures are what the code measures: this test runs the same
//! held-out approach suite as `vcane eval --suite approach --seeds 2` and checks every row of the
//! README's table (between the `approach-figures` markers) within 0.5 points (the run is seeded,
//! so it matches exactly on any machine up to rounding).

use vcane_eval::approach::{HANDS, INPUTS, approach_runs, evaluate_approaches, summarise_approaches};
use vcane_eval::suite::{HandClass, Split, traces};

#[test]
fn readme_approach_figures_match_the_held_out_evaluation() {
    let readme = std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/../../README.md")).unwrap();
    let begin =
        readme.find("<!-- approach-figures:begin -->").expect("README lacks the approach-figures table");
    let end = readme.find("<!-- approach-figures:end -->").unwrap();
    let mut hands: Vec<HandClass> = HANDS.to_vec();
    if traces().unwrap().is_none() {
        assert!(std::env::var("CI").as_deref() != Ok("true"), "CI=true but the hand-imu traces are absent");
        eprintln!("SKIPPED: the walking-trace rows (../shared/data/hand-imu is absent)");
        hands.retain(|h| *h != HandClass::WalkTrace);
    }
    let runs: Vec<_> = hands.iter().flat_map(|&h| approach_runs(h, Split::HeldOut, 2)).collect();
    let scores = evaluate_approaches(&runs, &INPUTS).unwrap();
    let mut checked = 0;
    for line in readme[begin..end].lines().filter(|l| l.starts_with("| ") && !l.contains("---")) {
        let cells: Vec<&str> = line.trim_matches('|').split('|').map(str::trim).collect();
        let Some(h) = hands.iter().copied().find(|h| Some(&h.name()) == cells.first()) else { continue };
        let Some(i) = INPUTS.into_iter().find(|i| Some(&i.name()) == cells.get(1)) else { continue };
        let pct = |c: usize| -> f64 { cells[c].trim_end_matches('%').parse().unwrap() };
        let s = summarise_approaches(scores.iter().filter(|r| r.run.run.hand == h && r.input == i));
        for (what, ours, theirs) in [
            ("hazard told", 100.0 * s.told_share, pct(3)),
            ("told as one hazard", 100.0 * s.one_id_share, pct(4)),
            ("sweeps told / sweeps reaching it", 100.0 * s.legs_told_share, pct(5)),
            ("final class right", 100.0 * s.final_right_share, pct(6)),
            ("bare floor quiet", 100.0 * s.floor_quiet_share, pct(8)),
        ] {
            assert!(
                (ours - theirs).abs() <= 0.5,
                "{} / {}: {what} {ours:.1} % vs README {theirs}",
                h.name(),
                i.name()
            );
        }
        checked += 1;
    }
    assert!(checked >= 4, "only {checked} README rows checked");
}
