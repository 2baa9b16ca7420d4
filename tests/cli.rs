//! The `vcane` binary tested as a process: real arguments, real files, real exit codes.

use std::path::Path;
use std::process::Output;

mod common;
use common::vcane;

fn stdout(o: &Output) -> String {
    String::from_utf8_lossy(&o.stdout).into_owned()
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

#[test]
fn design_json_for_the_prototype_meets_the_papers_requirements() {
    let o = vcane(&["design", "--at", "0.5,1,2,3", "--json"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(v["meets_requirements"], true);
    let table = v["table"].as_array().unwrap();
    assert_eq!(table.len(), 4);
    let at3 = &table[3];
    assert_eq!(at3["range_m"], 3.0);
    assert!((at3["delta_range_m"].as_f64().unwrap() - 0.08336).abs() < 5e-6);
    assert!((at3["offset_px"].as_f64().unwrap() + 218.0).abs() < 0.05);
    assert!((at3["sigma_m"].as_f64().unwrap() - 0.02406).abs() < 5e-6);
    assert!((v["max_baseline_m"].as_f64().unwrap() - 0.3189).abs() < 5e-5);
    assert!((v["max_vergence_rad"].as_f64().unwrap().to_degrees() - 21.64).abs() < 0.01);
    assert!((v["nearest_range_m"].as_f64().unwrap() - 0.128).abs() < 5e-4);
}

#[test]
fn design_text_reports_margins_and_rejects_impossible_designs() {
    let o = vcane(&["design"]);
    assert!(o.status.success());
    let text = stdout(&o);
    assert!(text.contains("Meets requirements: yes"), "{text}");
    assert!(text.contains("83.36"), "{text}");

    let o = vcane(&["design", "--max-step-mm", "50"]);
    assert!(o.status.success());
    assert!(stdout(&o).contains("Meets requirements: no"));

    let o = vcane(&["design", "--baseline-mm", "80", "--vergence-deg", "30", "--focal-mm", "6"]);
    assert!(!o.status.success());
    assert!(stderr(&o).contains("Eq (4)"), "{}", stderr(&o));

    let o = vcane(&["design", "--at", "1,x"]);
    assert!(!o.status.success());
    assert!(stderr(&o).contains("--at"), "{}", stderr(&o));
}

#[test]
fn design_search_finds_the_prototype_lens_and_smaller_devices_first() {
    let o = vcane(&["design", "--search", "--json", "--top", "50"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    let designs = v["designs"].as_array().unwrap();
    assert!(!designs.is_empty());
    let b: Vec<f64> = designs.iter().map(|d| d["baseline_m"].as_f64().unwrap()).collect();
    assert!(b.windows(2).all(|w| w[0] <= w[1]), "sorted smallest first: {b:?}");
    for d in designs {
        assert!(d["delta_range_at_dmax_m"].as_f64().unwrap() <= 0.1 + 1e-9);
    }
    // With the prototype's lens and vergence fixed, the smallest baseline is below its 80 mm.
    let o = vcane(&["design", "--vergence-deg", "11.1", "--focal-mm", "6", "--json"]);
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    let b = v["designs"][0]["baseline_m"].as_f64().unwrap();
    assert!(b > 0.05 && b < 0.08, "{b}");
}

#[test]
fn design_plot_is_an_svg() {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("d.svg");
    let o = vcane(&["design", "--plot", p.to_str().unwrap()]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(std::fs::read_to_string(&p).unwrap().starts_with("<svg"));
}

#[test]
fn scenes_lists_the_library() {
    let o = vcane(&["scenes"]);
    assert!(o.status.success());
    let text = stdout(&o);
    for n in [
        "wall",
        "step-up",
        "step-down",
        "curb-up",
        "curb-down",
        "stairs-up",
        "stairs-down",
        "ramp",
        "obstacle",
        "fig1-wall",
        "fig1-step",
        "fig1-dropoff",
    ] {
        assert!(text.lines().any(|l| l.starts_with(n)), "{n} missing");
    }
    let o = vcane(&["scenes", "--show", "curb-up"]);
    assert!(stdout(&o).contains("[[segment]]"));
}

fn read_csv(p: &Path) -> Vec<Vec<String>> {
    std::fs::read_to_string(p).unwrap().lines().map(|l| l.split(',').map(str::to_string).collect()).collect()
}

#[test]
fn profile_writes_csv_truth_and_plot_reproducibly() {
    let dir = tempfile::tempdir().unwrap();
    let run = |name: &str| {
        let csv = dir.path().join(format!("{name}.csv"));
        let truth = dir.path().join(format!("{name}.json"));
        let plot = dir.path().join(format!("{name}.svg"));
        let o = vcane(&[
            "profile",
            "--scene",
            "curb-down",
            "--rate-hz",
            "30",
            "--omega-deg-s",
            "20",
            "--trajectory",
            "up-down",
            "--offset-forward-m",
            "0.12",
            "--tremor-deg",
            "0.3",
            "--outliers",
            "0.01",
            "--dropouts",
            "0.01",
            "--seed",
            "7",
            "--out",
            csv.to_str().unwrap(),
            "--truth",
            truth.to_str().unwrap(),
            "--plot",
            plot.to_str().unwrap(),
        ]);
        assert!(o.status.success(), "{}", stderr(&o));
        (csv, truth, plot)
    };
    let (csv, truth, plot) = run("a");
    let rows = read_csv(&csv);
    assert_eq!(rows[0], ["t_s", "range_m", "pitch_rad"]);
    assert!(rows.len() > 100);
    let t: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&truth).unwrap()).unwrap();
    let kinds: Vec<&str> = t["transitions"]
        .as_array()
        .unwrap()
        .iter()
        .filter(|x| x["hazard"] == true)
        .map(|x| x["kind"].as_str().unwrap())
        .collect();
    assert!(kinds.contains(&"jump_farther") && kinds.contains(&"jump_nearer"), "{kinds:?}");
    assert_eq!(t["samples"].as_array().unwrap().len(), rows.len() - 1);
    assert!(std::fs::read_to_string(plot).unwrap().starts_with("<svg"));
    // Same seed, same profile.
    let (csv2, _, _) = run("b");
    assert_eq!(std::fs::read(&csv).unwrap(), std::fs::read(&csv2).unwrap());
}

#[test]
fn profile_simulates_a_walker_with_an_imu_whose_columns_the_detector_reads() {
    let dir = tempfile::tempdir().unwrap();
    let csv = dir.path().join("walk.csv");
    let truth = dir.path().join("walk.json");
    let walk = |extra: &[&str], out: &Path| {
        let mut args = vec![
            "profile",
            "--scene",
            "walk-curb-stairs",
            "--trajectory",
            "sweeps:3",
            "--omega-deg-s",
            "30",
            "--offset-forward-m",
            "0.12",
            "--walk-m-s",
            "0.7",
            "--gyro-bias-deg-s",
            "0.1",
            "--accel-noise-m-s2",
            "0.05",
            "--out",
        ];
        args.push(out.to_str().unwrap());
        args.extend_from_slice(extra);
        vcane(&args)
    };
    let o = walk(
        &[
            "--gait",
            "model:1.9,2.5,2",
            "--follow-ground",
            "--imu",
            "bmi088",
            "--truth",
            truth.to_str().unwrap(),
        ],
        &csv,
    );
    assert!(o.status.success(), "{}", stderr(&o));
    let rows = read_csv(&csv);
    assert_eq!(rows[0], ["t_s", "range_m", "pitch_rad", "acc_fwd_m_s2", "acc_up_m_s2"]);
    // The walk crosses the curb at 4 m: the wrist ends 15 cm higher than it started, bobbing
    // 2.5 cm on the way.
    let t: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&truth).unwrap()).unwrap();
    let s = t["samples"].as_array().unwrap();
    let height = |x: &serde_json::Value| {
        x["origin"][1].as_f64().unwrap() - 0.12 * x["true_pitch_rad"].as_f64().unwrap().sin()
    };
    let rise = height(&s[s.len() - 1]) - height(&s[0]);
    assert!((rise - 0.15).abs() < 0.05, "the wrist rose {rise} m");
    let o = vcane(&["detect", "--input", csv.to_str().unwrap(), "--model", "auto"]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(stdout(&o).contains("\"hazard\":\"step_up\""), "{}", stdout(&o));

    // Bad walks are refused, naming the option.
    for (extra, says) in [
        (&["--gait", "model:1.9,2.5"][..], "--gait model:1.9,2.5: expected model:STEP_HZ,BOB_CM,WOBBLE_DEG"),
        (&["--gait", "model:9,2.5,2"][..], "step frequency 9 is outside"),
        (&["--gait", "hop"][..], "--gait hop: use none"),
        (&["--imu", "mpu6050"][..], "--imu mpu6050: unknown part"),
        (&["--walk-m-s", "NaN"][..], "--walk-m-s"),
        (&["--gyro-scale-error", "0.5"][..], "--gyro-scale-error"),
        (&["--accel-bias-m-s2", "0.1"][..], "--accel-bias-m-s2 0.1: expected FWD,UP"),
    ] {
        let out = dir.path().join("bad.csv");
        let o = walk(extra, &out);
        assert!(!o.status.success() && stderr(&o).contains(says), "{extra:?}: {}", stderr(&o));
        assert!(!out.exists(), "{extra:?}: nothing written on error");
    }
    // A walker who would walk into a wall is refused.
    let o = vcane(&[
        "profile",
        "--scene",
        "wall",
        "--trajectory",
        "sweeps:3",
        "--walk-m-s",
        "1.0",
        "--follow-ground",
        "--out",
        dir.path().join("w.csv").to_str().unwrap(),
    ]);
    assert!(!o.status.success() && stderr(&o).contains("--follow-ground"), "{}", stderr(&o));
    // A real hand-imu trace drives the hand.
    if let Some(d) = vcane_eval::suite::shared_data_for_test("hand-imu") {
        let trace = std::fs::read_dir(&d)
            .unwrap()
            .map(|e| e.unwrap().path())
            .find(|p| p.extension().is_some_and(|x| x == "csv") && !p.to_string_lossy().contains("waypoints"))
            .unwrap();
        let spec = format!("trace:{},5", trace.display());
        let out = dir.path().join("trace.csv");
        let o = walk(&["--gait", &spec], &out);
        assert!(o.status.success(), "{}", stderr(&o));
        let o = walk(&["--gait", &format!("trace:{},99999", trace.display())], &out);
        assert!(!o.status.success() && stderr(&o).contains("outside the trace"), "{}", stderr(&o));
    }
}

#[test]
fn profile_rejects_bad_scenes_and_impossible_geometry() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("p.csv");
    let bad = dir.path().join("bad.toml");
    std::fs::write(
        &bad,
        "name = \"b\"\nstart = [0.0, 0.0]\n\n[[segment]]\nkind = \"floor\"\nto = [\"x\", 0.0]\n",
    )
    .unwrap();
    let o = vcane(&["profile", "--scene", bad.to_str().unwrap(), "--out", out.to_str().unwrap()]);
    assert!(!o.status.success());
    let e = stderr(&o);
    assert!(e.contains("bad.toml:6"), "{e}");

    let o = vcane(&[
        "profile",
        "--scene",
        "curb-up",
        "--wrist-height-m",
        "0.05",
        "--pitch-start-deg",
        "-80",
        "--offset-forward-m",
        "0.1",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(!o.status.success());
    assert!(stderr(&o).contains("inside the ground"), "{}", stderr(&o));

    let o = vcane(&["profile", "--scene", "nope", "--out", out.to_str().unwrap()]);
    assert!(!o.status.success());
    assert!(stderr(&o).contains("no built-in scene"), "{}", stderr(&o));

    let o = vcane(&["profile", "--scene", "wall", "--rate-hz", "5000", "--out", out.to_str().unwrap()]);
    assert!(!o.status.success());
    assert!(stderr(&o).contains("10..=1000"), "{}", stderr(&o));
    assert!(!out.exists(), "nothing written on error");
}

#[test]
fn figure1_and_demo_write_their_outputs() {
    let dir = tempfile::tempdir().unwrap();
    let o = vcane(&["figure1", "--out", dir.path().to_str().unwrap()]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(dir.path().join("figure1.svg").exists());
    let rows = read_csv(&dir.path().join("figure1.csv"));
    assert_eq!(rows[0][0], "pitch_deg");

    let demo = dir.path().join("demo");
    let o = vcane(&["demo", "--out", demo.to_str().unwrap()]);
    assert!(o.status.success(), "{}", stderr(&o));
    for f in ["cues.wav", "profile.svg", "session.jsonl", "features.jsonl", "calib.json"] {
        assert!(demo.join(f).exists(), "{f}");
    }
    let text = stdout(&o);
    assert!(text.contains("hazards found") && text.contains("stage timings"), "{text}");
    // The demo's walker finds most of the walk's edges with few false alarms (a 15 Hz camera
    // and a bobbing hand: the curb's far edges at 3.4 m are missed) ...
    let line = text.lines().find(|l| l.contains("hazards found")).unwrap();
    let nums: Vec<usize> = line.split(|c: char| !c.is_ascii_digit()).filter_map(|t| t.parse().ok()).collect();
    let (found, total, false_alarms) = (nums[0], nums[1], nums[2]);
    assert!(found * 10 >= total * 7 && false_alarms <= 2, "{line}");
    // ... and is told the curb as a step up and the stairs as stairs, nothing else.
    let told = |what: &str| text.lines().find(|l| l.trim_start().starts_with(what)).unwrap_or_default();
    assert!(told("step up 15 cm").contains(": told step_up"), "{text}");
    assert!(told("stairs up 5 x 17 cm").contains(": told stairs_up"), "{text}");
    assert!(text.contains("2 of 2 hazards told") && text.contains(" 0 matching none"), "{text}");
    // Its recording replays exactly.
    let o = vcane(&["replay", demo.join("session.jsonl").to_str().unwrap()]);
    assert!(o.status.success() && stdout(&o).contains("reproduced exactly"), "{}", stdout(&o));
}

#[test]
fn every_subcommand_has_help() {
    for sub in [
        "demo",
        "design",
        "scenes",
        "profile",
        "figure1",
        "detect",
        "eval",
        "simulate",
        "calibrate",
        "range",
        "figure3",
        "run",
        "replay",
        "config",
    ] {
        let o = vcane(&[sub, "--help"]);
        assert!(o.status.success(), "{sub}");
        assert!(stdout(&o).contains("Usage"), "{sub}");
    }
}
