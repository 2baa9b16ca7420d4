//! What the README-figure tests share: the rows of a README table between its markers, and
//! the hands whose data is here.

use vcane_eval::suite::{HandClass, traces};

/// The cells of each row of the README's table between `<!-- {marker}:begin -->` and
/// `<!-- {marker}:end -->` (the separator row left out).
pub fn readme_rows(marker: &str) -> Vec<Vec<String>> {
    let readme = std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/../../README.md")).unwrap();
    let begin = readme
        .find(&format!("<!-- {marker}:begin -->"))
        .unwrap_or_else(|| panic!("README lacks the {marker} table"));
    let end = readme.find(&format!("<!-- {marker}:end -->")).unwrap();
    readme[begin..end]
        .lines()
        .filter(|l| l.starts_with("| ") && !l.contains("---"))
        .map(|l| l.trim_matches('|').split('|').map(|c| c.trim().to_string()).collect())
        .collect()
}

/// `hands` less the walking traces when `../shared/data/hand-imu` is absent (said so; under
/// `CI=true` that is a failure).
pub fn hands_with_data(hands: &[HandClass]) -> Vec<HandClass> {
    let mut hands = hands.to_vec();
    if traces().unwrap().is_none() {
        assert!(std::env::var("CI").as_deref() != Ok("true"), "CI=true but the hand-imu traces are absent");
        eprintln!("SKIPPED: the walking-trace rows (../shared/data/hand-imu is absent)");
        hands.retain(|h| *h != HandClass::WalkTrace);
    }
    hands
}

/// A README cell as a number (a percentage without its sign).
pub fn number(cell: &str) -> f64 {
    cell.trim_end_matches('%')
        .trim()
        .parse()
        .unwrap_or_else(|_| panic!("README cell {cell:?} is not a number"))
}

/// Each `(what, measured, README)` of a row within `tol` of each other.
pub fn assert_within(row: &str, tol: f64, figures: &[(&str, f64, f64)]) {
    for (what, ours, theirs) in figures {
        assert!((ours - theirs).abs() <= tol, "{row}: {what} {ours:.3} vs README {theirs}");
    }
}
