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
