//! Tables of evaluation results for the terminal and the README.

use std::collections::BTreeMap;
use std::fmt::Write;

use crate::suite::{NEAR_EDGE_M, RunResult, Summary, summarise};

fn row(label: &str, s: &Summary) -> String {
    format!(
        "| {label} | {} | {} | {:.1}% | {:.1}% | {:.3} | {:.3} | {:.3} | {} | {} | {:.0}% |\n",
        s.runs,
        s.hazards,
        100.0 * s.recall,
        100.0 * s.recall_near,
        s.false_alarms_per_sweep,
        s.duplicates_per_sweep,
        s.neutral_per_sweep,
        s.median_delay_jump_samples.map_or("-".into(), |d| format!("{d:.1}")),
        s.median_delay_crease_ms.map_or("-".into(), |d| format!("{d:.0}")),
        100.0 * s.kind_accuracy
    )
}

const HEADER: &str = "| group | sweeps | hazards | recall | recall < 3.5 m | false/sweep | duplicates/sweep | neutral/sweep | median delay, jumps (samples) | median delay, creases (ms) | kind right |\n|---|---|---|---|---|---|---|---|---|---|---|\n";

/// A Markdown table grouped by `key`, which gives a sort key and the row's label.
pub fn table_by<K: Ord>(results: &[RunResult], key: impl Fn(&RunResult) -> (K, String)) -> String {
    let mut groups: BTreeMap<K, (String, Vec<&RunResult>)> = BTreeMap::new();
    for r in results {
        let (k, label) = key(r);
        groups.entry(k).or_insert_with(|| (label, Vec::new())).1.push(r);
    }
    let mut out = String::from(HEADER);
    for (label, rs) in groups.values() {
        out += &row(label, &summarise(rs.iter().copied()));
    }
    out
}

/// The standard report: per detector and hand; then per detector, hand and angular speed; then
/// per detector, hand and sensor; per detector, hand and trajectory; per detector, hand and
/// scene.
pub fn standard(results: &[RunResult], detector_order: &[&str]) -> String {
    let pos = |d: &str| detector_order.iter().position(|x| *x == d).unwrap_or(usize::MAX);
    let mut out = String::new();
    let _ = writeln!(out, "### By detector and hand\n");
    out += &table_by(results, |r| {
        ((pos(r.detector), r.run.hand), format!("{} / {}", r.detector, r.run.hand.name()))
    });
    let _ = writeln!(out, "\n### By angular speed\n");
    out += &table_by(results, |r| {
        (
            (pos(r.detector), r.run.hand, (r.run.omega_deg_s * 10.0) as i64),
            format!("{} / {} / {} deg/s", r.detector, r.run.hand.name(), r.run.omega_deg_s),
        )
    });
    let _ = writeln!(out, "\n### By sensor and rate\n");
    out += &table_by(results, |r| {
        (
            (pos(r.detector), r.run.hand, r.run.sensor),
            format!("{} / {} / {}", r.detector, r.run.hand.name(), r.run.sensor.name()),
        )
    });
    let _ = writeln!(out, "\n### By trajectory\n");
    out += &table_by(results, |r| {
        (
            (pos(r.detector), r.run.hand, r.run.trajectory),
            format!("{} / {} / {}", r.detector, r.run.hand.name(), r.run.trajectory),
        )
    });
    let _ = writeln!(out, "\n### By scene\n");
    out += &table_by(results, |r| {
        (
            (pos(r.detector), r.run.hand, r.run.scene),
            format!("{} / {} / {}", r.detector, r.run.hand.name(), r.run.scene),
        )
    });
    let traced: Vec<RunResult> = results.iter().filter(|r| r.trace.is_some()).cloned().collect();
    if !traced.is_empty() {
        let _ = writeln!(out, "\n### By real trace (its vertical and pitch RMS after the band-pass)\n");
        out += &table_by(&traced, |r| {
            let name = r.trace.clone().unwrap_or_default();
            ((pos(r.detector), name.clone()), format!("{} / {}", r.detector, trace_label(&name)))
        });
    }
    out
}

/// A trace's name with the size of its motion.
fn trace_label(name: &str) -> String {
    let found = crate::suite::traces().ok().flatten().and_then(|all| all.iter().find(|t| t.name == name));
    match found {
        Some(t) => {
            let rms = t.rms();
            format!("{name} ({:.1} cm, {:.1} deg)", 100.0 * rms.up_m, rms.pitch_rad.to_degrees())
        }
        None => name.to_string(),
    }
}

/// Per hazard class for each detector and hand (recall and kind accuracy per class).
pub fn by_class(results: &[RunResult], detector_order: &[&str]) -> String {
    let pos = |d: &str| detector_order.iter().position(|x| *x == d).unwrap_or(usize::MAX);
    let mut groups: BTreeMap<(usize, String, String), (usize, usize, usize)> = BTreeMap::new();
    for r in results {
        for h in &r.score.hazards {
            let e = groups
                .entry((
                    pos(r.detector),
                    r.detector.to_string(),
                    format!("{} / {}", r.run.hand.name(), h.class.name()),
                ))
                .or_default();
            e.0 += 1;
            e.1 += h.found as usize;
            e.2 += (h.kind_correct == Some(true)) as usize;
        }
    }
    let mut out =
        String::from("| detector | hand / class | hazards | recall | kind right |\n|---|---|---|---|---|\n");
    for ((_, d, k), (n, f, ok)) in groups {
        let _ = writeln!(
            out,
            "| {d} | {k} | {n} | {:.1}% | {:.0}% |",
            100.0 * f as f64 / n.max(1) as f64,
            100.0 * ok as f64 / f.max(1) as f64
        );
    }
    out
}

/// The bins of [`by_range`], metres: up to the ranging's far limit ([`NEAR_EDGE_M`], the
/// camera's figure-3 range), and beyond.
const RANGE_BINS_M: [(f64, &str); 4] =
    [(1.5, "< 1.5 m"), (2.5, "1.5-2.5 m"), (NEAR_EDGE_M, "2.5-3.5 m"), (f64::INFINITY, ">= 3.5 m")];

/// Recall for each detector and hand by the true range to the edge (the nearer side).
pub fn by_range(results: &[RunResult], detector_order: &[&str]) -> String {
    let pos = |d: &str| detector_order.iter().position(|x| *x == d).unwrap_or(usize::MAX);
    let mut groups: BTreeMap<(usize, String, crate::suite::HandClass, usize), (usize, usize)> =
        BTreeMap::new();
    for r in results {
        for h in &r.score.hazards {
            let bin = h.range_m.map_or(RANGE_BINS_M.len(), |d| {
                RANGE_BINS_M.iter().position(|b| d < b.0).unwrap_or(RANGE_BINS_M.len() - 1)
            });
            let e = groups.entry((pos(r.detector), r.detector.to_string(), r.run.hand, bin)).or_default();
            e.0 += 1;
            e.1 += h.found as usize;
        }
    }
    let mut out =
        String::from("| detector | hand | edge range | hazards | recall |\n|---|---|---|---|---|\n");
    for ((_, d, hand, bin), (n, f)) in groups {
        let label = RANGE_BINS_M.get(bin).map_or("unknown", |b| b.1);
        let _ = writeln!(
            out,
            "| {d} | {} | {label} | {n} | {:.1}% |",
            hand.name(),
            100.0 * f as f64 / n.max(1) as f64
        );
    }
    out
}
