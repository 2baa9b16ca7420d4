//! Nonsense settings are refused, never silently accepted: NaN, infinite and out-of-range values
//! from the command line, a TOML configuration and `config --check`, each with a non-zero exit
//! and an error naming the option and the allowed range (issue 12).

use std::path::Path;

mod common;
use common::vcane;

/// A small range profile for `detect` and `run --source csv:`.
fn profile(dir: &Path) -> String {
    let csv = dir.join("p.csv");
    let o = vcane(&["profile", "--scene", "step-down", "--no-pitch", "--out", csv.to_str().unwrap()]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    csv.to_str().unwrap().to_string()
}

/// A TOML configuration with `text` in it.
fn config(dir: &Path, text: &str) -> String {
    let p = dir.join("c.toml");
    std::fs::write(&p, text).unwrap();
    p.to_str().unwrap().to_string()
}

/// Runs `args`, expects a failure whose stderr names every one of `names`.
fn refused(args: &[&str], names: &[&str]) {
    let o = vcane(args);
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(!o.status.success(), "{args:?} was accepted: {err}");
    for n in names {
        assert!(err.contains(n), "{args:?}: the error does not say {n:?}: {err}");
    }
    assert!(err.contains("allowed:"), "{args:?}: the error gives no allowed range: {err}");
    assert!(!err.contains("panicked"), "{err}");
}

#[test]
fn config_check_refuses_a_nan_offset() {
    let dir = tempfile::tempdir().unwrap();
    let c = config(dir.path(), "[tracker]\noffset_forward_m = nan\n");
    refused(&["config", "--check", &c], &["tracker.offset_forward_m", "[-1, 1] m"]);
    // The same code checks a configuration given to `run`.
    let csv = profile(dir.path());
    refused(
        &["run", "--source", &format!("csv:{csv}"), "--cue", "none", "--config", &c],
        &["tracker.offset_forward_m"],
    );
}

#[test]
fn detect_refuses_a_nan_offset() {
    let dir = tempfile::tempdir().unwrap();
    let csv = profile(dir.path());
    refused(&["detect", "--input", &csv, "--offset-forward-m", "NaN"], &["--offset-forward-m", "[-1, 1] m"]);
}

#[test]
fn detect_refuses_a_nan_tremor() {
    let dir = tempfile::tempdir().unwrap();
    let csv = profile(dir.path());
    refused(&["detect", "--input", &csv, "--tremor-deg", "NaN"], &["--tremor-deg", "[0, 10] deg"]);
}

#[test]
fn detect_refuses_a_nan_process_noise() {
    let dir = tempfile::tempdir().unwrap();
    let csv = profile(dir.path());
    refused(&["detect", "--input", &csv, "--process-noise", "NaN"], &["--process-noise"]);
    refused(&["detect", "--input", &csv, "--process-noise", "inf"], &["--process-noise"]);
}

#[test]
fn run_refuses_a_zero_or_nan_rate() {
    let dir = tempfile::tempdir().unwrap();
    let csv = profile(dir.path());
    let src = format!("csv:{csv}");
    for bad in ["0", "NaN", "-15"] {
        let arg = format!("--rate-hz={bad}");
        refused(&["run", "--source", &src, "--cue", "none", &arg], &["--rate-hz", "Hz"]);
    }
}

#[test]
fn design_refuses_a_negative_baseline() {
    refused(&["design", "--baseline-mm=-80"], &["--baseline-mm", "mm"]);
}

#[test]
fn config_refuses_cue_intensities_outside_0_1() {
    let dir = tempfile::tempdir().unwrap();
    let c = config(dir.path(), "[cue.range]\nintensity = [5, -3]\n");
    refused(&["config", "--check", &c], &["cue.range.intensity", "[0, 1]"]);
    let c = config(dir.path(), "[cue.range]\nintensity = [0.5, -3]\n");
    refused(&["config", "--check", &c], &["cue.range.intensity[1]"]);
}

#[test]
fn config_refuses_absurd_cue_tones() {
    let dir = tempfile::tempdir().unwrap();
    let c = config(dir.path(), "[cue.range]\ntone_hz = [1e9, -200]\n");
    refused(&["config", "--check", &c], &["cue.range.tone_hz", "Hz"]);
    let c = config(dir.path(), "[cue.range]\ntone_hz = [1000, -200]\n");
    refused(&["config", "--check", &c], &["cue.range.tone_hz[1]"]);
}

#[test]
fn calibrate_refuses_a_zero_tolerance() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("calib.json");
    refused(
        &[
            "calibrate",
            "--frames",
            dir.path().to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
            "--tolerance-px",
            "0",
        ],
        &["--tolerance-px", "px"],
    );
}

#[test]
fn a_replayed_session_header_is_checked_too() {
    let dir = tempfile::tempdir().unwrap();
    let csv = profile(dir.path());
    let rec = dir.path().join("s.jsonl");
    let o = vcane(&[
        "run",
        "--source",
        &format!("csv:{csv}"),
        "--cue",
        "none",
        "--record",
        rec.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let text = std::fs::read_to_string(&rec).unwrap();
    let bad = text.replacen("\"tremor_deg\":0.3", "\"tremor_deg\":-1.0", 1);
    assert_ne!(bad, text, "the header holds tracker.tremor_deg");
    let p = dir.path().join("bad.jsonl");
    std::fs::write(&p, bad).unwrap();
    refused(&["replay", p.to_str().unwrap()], &["tracker.tremor_deg"]);
}
