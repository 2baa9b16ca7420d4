//! `vcane run`, `replay`, `config` and `detect` as processes, on offline sources.

mod common;
use common::{err, out, p, vcane};

#[test]
fn run_records_and_replay_reproduces_even_when_cut_short() {
    let dir = tempfile::tempdir().unwrap();
    let rec = dir.path().join("s.jsonl");
    let wav = dir.path().join("c.wav");
    let feats = dir.path().join("f.jsonl");
    let o = vcane(&[
        "run",
        "--source",
        "sim:curb-down",
        "--cue",
        &format!("wav:{}", p(&wav)),
        "--cue",
        "none",
        "--record",
        p(&rec),
        "--features",
        p(&feats),
    ]);
    assert!(o.status.success(), "{}", err(&o));
    assert!(err(&o).contains("latency") && err(&o).contains("dropped"), "{}", err(&o));
    let f = std::fs::read_to_string(&feats).unwrap();
    assert!(f.contains("jump_farther") && f.contains("jump_nearer"), "{f}");
    // Replay: same features, same cue triggers, the same WAV.
    let wav2 = dir.path().join("r.wav");
    let o = vcane(&["replay", p(&rec), "--cue", &format!("wav:{}", p(&wav2))]);
    assert!(o.status.success() && out(&o).contains("reproduced exactly"), "{}{}", out(&o), err(&o));
    assert_eq!(std::fs::read(&wav).unwrap(), std::fs::read(&wav2).unwrap());
    // Power loss half way through a line: replays up to the last complete record.
    let text = std::fs::read_to_string(&rec).unwrap();
    // (Cut in the text, not in its first two thirds: that may end right after a newline.)
    let cut = &text[..text[..text.len() * 2 / 3].rfind('\n').unwrap() + 12];
    let short = dir.path().join("short.jsonl");
    std::fs::write(&short, cut).unwrap();
    let o = vcane(&["replay", p(&short)]);
    assert!(o.status.success(), "{}", err(&o));
    assert!(
        err(&o).contains("cut short") && out(&o).contains("reproduced exactly"),
        "{}{}",
        out(&o),
        err(&o)
    );
    // A tampered recording does not reproduce.
    let tampered = text.replacen("\"kind\":\"jump_farther\"", "\"kind\":\"crease\"", 1);
    let bad = dir.path().join("bad.jsonl");
    std::fs::write(&bad, tampered).unwrap();
    let o = vcane(&["replay", p(&bad)]);
    assert!(!o.status.success() && out(&o).contains("differs"), "{}", out(&o));
}

#[test]
fn a_simulated_walker_runs_the_tracker_that_follows_a_walking_hand() {
    let dir = tempfile::tempdir().unwrap();
    let rec = dir.path().join("s.jsonl");
    let feats = dir.path().join("f.jsonl");
    let o = vcane(&[
        "run",
        "--source",
        "sim-walk:curb-up",
        "--cue",
        "none",
        "--record",
        p(&rec),
        "--features",
        p(&feats),
    ]);
    assert!(o.status.success(), "{}", err(&o));
    assert!(
        err(&o).contains("tracker: pitch-accel (auto: the samples carry the pitch and the acceleration)"),
        "{}",
        err(&o)
    );
    // The walker is told the curb ahead as a step up (the session records it).
    let f = std::fs::read_to_string(&rec).unwrap();
    assert!(f.contains("\"rec\":\"hazard\",\"hazard\":\"step_up\""), "{f}");
    // The features file has them too, beside the features.
    let f = std::fs::read_to_string(&feats).unwrap();
    assert!(f.contains("\"kind\"") && f.contains("\"hazard\":\"step_up\""), "{f}");
    // Replayed, the same lines come out.
    let again = dir.path().join("g.jsonl");
    let o = vcane(&["replay", p(&rec), "--features", p(&again)]);
    assert!(o.status.success() && out(&o).contains("reproduced exactly"), "{}{}", out(&o), err(&o));
    assert_eq!(std::fs::read_to_string(&again).unwrap(), f);
    // An unknown scene is named.
    let o = vcane(&["run", "--source", "sim-walk:nope", "--cue", "none"]);
    assert!(!o.status.success() && err(&o).contains("no built-in scene"), "{}", err(&o));
}

#[test]
fn csv_source_detect_and_config_errors() {
    let dir = tempfile::tempdir().unwrap();
    let csv = dir.path().join("p.csv");
    let o = vcane(&[
        "profile",
        "--scene",
        "step-down",
        "--trajectory",
        "up-down",
        "--offset-forward-m",
        "0.13",
        "--out",
        p(&csv),
    ]);
    assert!(o.status.success(), "{}", err(&o));
    let feats = dir.path().join("f.jsonl");
    let o = vcane(&[
        "run",
        "--source",
        &format!("csv:{}", p(&csv)),
        "--cue",
        "terminal",
        "--features",
        p(&feats),
    ]);
    assert!(o.status.success(), "{}", err(&o));
    let from_run = std::fs::read_to_string(&feats).unwrap();
    // `vcane detect` on the same file gives the same features as the pipeline (beside them, its
    // hazard lines).
    let o = vcane(&["detect", "--input", p(&csv)]);
    assert!(o.status.success(), "{}", err(&o));
    let features_only =
        |t: &str| t.lines().filter(|l| !l.starts_with("{\"hazard\"")).collect::<Vec<_>>().join("\n");
    assert_eq!(features_only(&out(&o)), features_only(&from_run));
    assert!(from_run.contains("jump_farther"), "{from_run}");
    // Malformed CSV rows name their line; --keep-going skips them.
    let bad = dir.path().join("bad.csv");
    std::fs::write(&bad, "t_s,range_m,pitch_rad\n0,1.0,-0.5\n0.1,oops,-0.4\n0.2,1.1,-0.3\n").unwrap();
    let o = vcane(&["detect", "--input", p(&bad)]);
    assert!(!o.status.success() && err(&o).contains("bad.csv:3"), "{}", err(&o));
    let o = vcane(&["detect", "--input", p(&bad), "--keep-going"]);
    assert!(o.status.success() && err(&o).contains("skipped"), "{}", err(&o));
    let o = vcane(&["detect", "--input", p(&csv), "--model", "range-only", "--turn-jerk", "-1"]);
    assert!(!o.status.success() && err(&o).contains("--turn-jerk"), "{}", err(&o));
    // Configuration: defaults print and parse back; a malformed one names the line.
    let o = vcane(&["config", "--print-defaults"]);
    assert!(o.status.success());
    let cfg = dir.path().join("c.toml");
    std::fs::write(&cfg, out(&o)).unwrap();
    let o = vcane(&["config", "--check", p(&cfg)]);
    assert!(o.status.success(), "{}", err(&o));
    std::fs::write(&cfg, "[tracker]\ngate = 2.0\n").unwrap();
    let o = vcane(&["run", "--source", &format!("csv:{}", p(&csv)), "--cue", "none", "--config", p(&cfg)]);
    assert!(!o.status.success() && err(&o).contains("tracker.gate"), "{}", err(&o));
    std::fs::write(&cfg, "[tracker]\nturn_jerk = -0.5\n").unwrap();
    let o = vcane(&["config", "--check", p(&cfg)]);
    assert!(!o.status.success() && err(&o).contains("tracker.turn_jerk"), "{}", err(&o));
    std::fs::write(&cfg, "[tracker\n").unwrap();
    let o = vcane(&["config", "--check", p(&cfg)]);
    assert!(!o.status.success() && err(&o).contains("c.toml:1"), "{}", err(&o));
    // Unknown sinks and sources.
    let o = vcane(&["run", "--source", "sim:wall", "--cue", "speaker"]);
    assert!(!o.status.success() && err(&o).contains("cue sink"), "{}", err(&o));
    let o = vcane(&["run", "--source", "frames:/nonexistent"]);
    assert!(!o.status.success() && err(&o).contains("--calib"), "{}", err(&o));
}

#[test]
fn a_separate_pitch_stream_feeds_the_known_angle_tracker() {
    let dir = tempfile::tempdir().unwrap();
    let full = dir.path().join("full.csv");
    let o = vcane(&[
        "profile",
        "--scene",
        "curb-down",
        "--trajectory",
        "up-down",
        "--offset-forward-m",
        "0.13",
        "--out",
        p(&full),
    ]);
    assert!(o.status.success(), "{}", err(&o));
    let text = std::fs::read_to_string(&full).unwrap();
    let (mut ranges, mut pitch) = (String::from("t_s,range_m\n"), String::from("t_s,pitch_rad\n"));
    for l in text.lines().skip(1) {
        let c: Vec<&str> = l.split(',').collect();
        ranges += &format!("{},{}\n", c[0], c[1]);
        pitch += &format!("{},{}\n", c[0], c[2]);
    }
    let (r, pi) = (dir.path().join("r.csv"), dir.path().join("p.csv"));
    std::fs::write(&r, ranges).unwrap();
    std::fs::write(&pi, pitch).unwrap();
    let (f1, f2) = (dir.path().join("f1.jsonl"), dir.path().join("f2.jsonl"));
    let o = vcane(&["run", "--source", &format!("csv:{}", p(&full)), "--cue", "none", "--features", p(&f1)]);
    assert!(o.status.success(), "{}", err(&o));
    let o = vcane(&[
        "run",
        "--source",
        &format!("csv:{}", p(&r)),
        "--pitch",
        &format!("csv:{}", p(&pi)),
        "--cue",
        "none",
        "--features",
        p(&f2),
    ]);
    assert!(o.status.success(), "{}", err(&o));
    let (a, b) = (std::fs::read_to_string(&f1).unwrap(), std::fs::read_to_string(&f2).unwrap());
    assert!(!a.is_empty());
    assert_eq!(a, b, "the same features with the pitch from a second stream");
    let o = vcane(&["run", "--source", &format!("csv:{}", p(&r)), "--pitch", "gyro:/dev/x", "--cue", "none"]);
    assert!(!o.status.success() && err(&o).contains("pitch"), "{}", err(&o));
}
