//! Hazards through the `vcane` binary: a simulated scene's profile into `vcane detect`, its
//! hazard lines, the plot beside the range chart, the cue WAV and the spoken phrases; `vcane run`
//! telling, showing and recording them.

use std::path::Path;
use std::process::Command;

mod common;
use common::{err, out, p, vcane};

/// A simulated profile (with pitch unless `no_pitch`) of a built-in scene.
fn profile(dir: &Path, scene: &str, no_pitch: bool) -> std::path::PathBuf {
    let csv = dir.join(format!("{scene}-{no_pitch}.csv"));
    let mut args = vec!["profile", "--scene", scene, "--offset-forward-m", "0.13", "--tremor-deg", "0.2"];
    if no_pitch {
        args.push("--no-pitch");
    }
    args.extend(["--out", p(&csv)]);
    let o = vcane(&args);
    assert!(o.status.success(), "{}", err(&o));
    csv
}

/// The hazard lines of a detect run.
fn hazards(stdout: &str) -> Vec<serde_json::Value> {
    stdout
        .lines()
        .map(|l| serde_json::from_str::<serde_json::Value>(l).unwrap())
        .filter(|v| v.get("hazard").is_some())
        .collect()
}

#[test]
fn detect_tells_the_step_of_a_scene_beside_its_features() {
    let dir = tempfile::tempdir().unwrap();
    for (scene, class) in [("step-up", "step_up"), ("curb-down", "step_down")] {
        let csv = profile(dir.path(), scene, false);
        let plot = dir.path().join(format!("{scene}.svg"));
        let o = vcane(&["detect", "--input", p(&csv), "--plot", p(&plot)]);
        assert!(o.status.success(), "{}", err(&o));
        let text = out(&o);
        assert!(text.lines().any(|l| l.contains("\"kind\"")), "features too: {text}");
        let h = hazards(&text);
        assert!(!h.is_empty(), "{scene}: no hazard line in {text}");
        let first = &h[0];
        assert_eq!(first["hazard"], class, "{first}");
        for key in [
            "id",
            "index",
            "decided_index",
            "t_s",
            "decided_t_s",
            "distance_m",
            "height_m",
            "slope_deg",
            "steps",
            "rise_m",
            "run_m",
            "confidence",
        ] {
            assert!(first.get(key).is_some(), "{key} in {first}");
        }
        let height = first["height_m"].as_f64().unwrap();
        assert!((height.abs() - 0.165).abs() < 0.06 && (height > 0.0) == (class == "step_up"), "{first}");
        let d = first["distance_m"].as_f64().unwrap();
        assert!(d > 1.0 && d < 2.2, "{first}");
        // The plot: the range chart and the reconstructed profile, the hazard labelled.
        let svg = std::fs::read_to_string(&plot).unwrap();
        assert!(svg.contains("Reconstructed profile") && svg.contains(class), "{scene}");
        assert!(err(&o).contains("hazards told"), "{}", err(&o));
    }
}

#[test]
fn without_pitch_detect_says_hazards_need_it() {
    let dir = tempfile::tempdir().unwrap();
    let csv = profile(dir.path(), "step-up", true);
    let o = vcane(&["detect", "--input", p(&csv)]);
    assert!(o.status.success(), "{}", err(&o));
    assert!(hazards(&out(&o)).is_empty());
    let e = err(&o);
    assert_eq!(e.lines().filter(|l| l.contains("hazards need pitch_rad")).count(), 1, "{e}");
}

#[test]
fn the_cue_wav_plays_the_hazard_and_bad_hazard_patterns_name_the_key() {
    let dir = tempfile::tempdir().unwrap();
    let csv = profile(dir.path(), "curb-down", false);
    let wav = dir.path().join("c.wav");
    let o = vcane(&["detect", "--input", p(&csv), "--wav", p(&wav)]);
    assert!(o.status.success(), "{}", err(&o));
    assert!(err(&o).contains("1 hazard cues"), "{}", err(&o));
    assert!(std::fs::metadata(&wav).unwrap().len() > 10_000);
    let cfg = dir.path().join("c.toml");
    std::fs::write(&cfg, "[cue.hazards]\nstep_dwn = [[0.2, 1.0, 440.0]]\n").unwrap();
    let o = vcane(&["detect", "--input", p(&csv), "--wav", p(&wav), "--config", p(&cfg)]);
    assert!(
        !o.status.success() && err(&o).contains("cue.hazards.step_dwn: unknown hazard class"),
        "{}",
        err(&o)
    );
    std::fs::write(&cfg, "[cue.hazards]\nwall = [[0.09, 1.0, 440.0], [0.06, 0.0, 0.0], [0.2, 1.0, 440.0]]\n")
        .unwrap();
    let o = vcane(&["config", "--check", p(&cfg)]);
    assert!(
        !o.status.success()
            && err(&o)
                .contains("cue.hazards.wall and cue.hazards.step_up: wall and step_up have the same rhythm"),
        "{}",
        err(&o)
    );
}

#[test]
fn speak_without_espeak_ng_is_an_error_before_any_output() {
    let dir = tempfile::tempdir().unwrap();
    let csv = profile(dir.path(), "curb-down", false);
    let wav = dir.path().join("s.wav");
    let empty = tempfile::tempdir().unwrap();
    let o = Command::new(env!("CARGO_BIN_EXE_vcane"))
        .args(["detect", "--input", p(&csv), "--wav", p(&wav), "--speak"])
        .env("PATH", empty.path())
        .output()
        .unwrap();
    assert!(!o.status.success());
    assert!(err(&o).contains("--speak") && err(&o).contains("espeak-ng is not installed"), "{}", err(&o));
    assert!(out(&o).is_empty() && !wav.exists());
}

#[test]
fn speak_mixes_the_phrase_into_the_wav() {
    if !vcane_io_speech_available() {
        assert!(
            std::env::var("CI").as_deref() != Ok("true"),
            "CI=true: espeak-ng must be installed (see .ci/run)"
        );
        eprintln!(
            "SKIPPED speak_mixes_the_phrase_into_the_wav: espeak-ng is not installed (apt-get install espeak-ng)"
        );
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let csv = profile(dir.path(), "curb-down", false);
    let (plain, spoken) = (dir.path().join("p.wav"), dir.path().join("s.wav"));
    let o = vcane(&["detect", "--input", p(&csv), "--wav", p(&plain)]);
    assert!(o.status.success(), "{}", err(&o));
    let o = vcane(&["detect", "--input", p(&csv), "--wav", p(&spoken), "--speak"]);
    assert!(o.status.success(), "{}", err(&o));
    assert!(err(&o).contains("1 phrases spoken"), "{}", err(&o));
    // The phrase is there: the files differ after the hazard, and the spoken one is longer or
    // as long.
    let (a, b) = (std::fs::read(&plain).unwrap(), std::fs::read(&spoken).unwrap());
    assert!(b.len() >= a.len() && a[44..] != b[44..a.len().min(b.len())]);
}

fn vcane_io_speech_available() -> bool {
    Command::new("espeak-ng").arg("--version").output().is_ok_and(|o| o.status.success())
}

#[test]
fn run_tells_records_and_shows_hazards_and_replay_reproduces_them() {
    let dir = tempfile::tempdir().unwrap();
    let rec = dir.path().join("s.jsonl");
    let o = Command::new(env!("CARGO_BIN_EXE_vcane"))
        .args(["run", "--source", "sim:curb-up", "--cue", "terminal", "--record", rec.to_str().unwrap()])
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&o.stderr);
    assert!(o.status.success(), "{stderr}");
    assert!(stderr.contains("HAZARD step up"), "{stderr}");
    assert!(stderr.contains("hazards told"), "{stderr}");
    let text = std::fs::read_to_string(&rec).unwrap();
    let hazards: Vec<serde_json::Value> = text
        .lines()
        .filter_map(|l| serde_json::from_str::<serde_json::Value>(l).ok())
        .filter(|v| v["rec"] == "hazard")
        .collect();
    assert!(!hazards.is_empty(), "no hazard record in the session");
    assert_eq!(hazards[0]["hazard"], "step_up");
    let d = hazards[0]["distance_m"].as_f64().unwrap();
    assert!((1.5..2.1).contains(&d), "distance {d}");
    assert!(text.contains("\"event\":\"step_up\""), "the hazard's cue is recorded");
    let o =
        Command::new(env!("CARGO_BIN_EXE_vcane")).args(["replay", rec.to_str().unwrap()]).output().unwrap();
    let stdout = String::from_utf8_lossy(&o.stdout);
    assert!(o.status.success() && stdout.contains("reproduced exactly"), "{stdout}");
}

#[test]
fn a_bad_later_output_path_leaves_no_earlier_output_behind() {
    let dir = tempfile::tempdir().unwrap();
    let csv = profile(dir.path(), "curb-up", false);
    let out_path = dir.path().join("f.jsonl");
    let o = vcane(&[
        "detect",
        "--input",
        p(&csv),
        "--out",
        p(&out_path),
        "--plot",
        p(&dir.path().join("missing/p.svg")),
    ]);
    assert!(!o.status.success());
    assert!(err(&o).contains("missing") && err(&o).contains("does not exist"), "{}", err(&o));
    assert!(!out_path.exists(), "the features file was written before the bad plot path failed");
}
