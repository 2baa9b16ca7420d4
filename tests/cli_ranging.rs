//! The ranging tools as processes: simulate -> calibrate -> range, and bad frames.

use std::io::Write;
use std::path::Path;
use std::process::{Command, Stdio};

mod common;
use common::{err, p, vcane};

/// A calibration set and a short pivot, calibrated. Returns (calib.json, pivot folder).
fn setup(dir: &Path) -> (std::path::PathBuf, std::path::PathBuf) {
    let cal_dir = dir.join("cal");
    let o = vcane(&["simulate", "--scene", "wall", "--calibration", "--out", p(&cal_dir)]);
    assert!(o.status.success(), "{}", err(&o));
    assert!(cal_dir.join("distances.csv").exists());
    let calib = dir.join("calib.json");
    let o = vcane(&[
        "calibrate",
        "--frames",
        p(&cal_dir),
        "--distances",
        p(&cal_dir.join("distances.csv")),
        "--out",
        p(&calib),
    ]);
    assert!(o.status.success(), "{}", err(&o));
    let text = String::from_utf8_lossy(&o.stdout);
    assert!(text.contains("epipolar line") && text.contains("range model from"), "{text}");
    let piv = dir.join("pivot");
    let o = vcane(&["simulate", "--scene", "curb-down", "--omega-deg-s", "45", "--out", p(&piv)]);
    assert!(o.status.success(), "{}", err(&o));
    (calib, piv)
}

#[test]
fn simulate_calibrate_range_gives_the_true_ranges() {
    let dir = tempfile::tempdir().unwrap();
    let (calib, piv) = setup(dir.path());
    let out = dir.path().join("ranges.csv");
    let o = vcane(&["range", "--frames", p(&piv), "--calib", p(&calib), "--out", p(&out)]);
    assert!(o.status.success(), "{}", err(&o));
    let seq: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(piv.join("sequence.json")).unwrap()).unwrap();
    let text = std::fs::read_to_string(&out).unwrap();
    let mut lines = text.lines();
    assert_eq!(lines.next(), Some("t_s,range_m,spot_px,score"));
    let (mut good, mut n, mut invented) = (0, 0, 0);
    for (row, fr) in lines.zip(seq["frames"].as_array().unwrap()) {
        let cells: Vec<&str> = row.split(',').collect();
        let truth = fr["true_range_m"].as_f64();
        match (cells[1].parse::<f64>().ok(), truth) {
            (Some(m), Some(t)) => {
                n += 1;
                good += ((m - t).abs() < 0.03f64.max(0.02 * t)) as usize;
            }
            (Some(_), None) => invented += 1,
            _ => {}
        }
    }
    assert_eq!(invented, 0);
    assert!(n > 10 && good as f64 >= 0.95 * n as f64, "{good} of {n} within tolerance");
}

#[test]
fn bad_frames_are_named_and_keep_going_survives_them() {
    let dir = tempfile::tempdir().unwrap();
    let (calib, piv) = setup(dir.path());
    // A truncated frame and a frame of the wrong size in the folder.
    std::fs::write(piv.join("frame000003.pgm"), b"P5\n1024 768\n255\n\x01\x02\x03").unwrap();
    std::fs::write(piv.join("frame000005.pgm"), b"P5\n2 2\n255\n\x01\x02\x03\x04").unwrap();
    let out = dir.path().join("r.csv");
    let o = vcane(&["range", "--frames", p(&piv), "--calib", p(&calib), "--out", p(&out)]);
    assert!(!o.status.success());
    assert!(err(&o).contains("frame000003.pgm"), "{}", err(&o));
    assert!(!out.exists(), "no partial output");
    let o = vcane(&["range", "--frames", p(&piv), "--calib", p(&calib), "--out", p(&out), "--keep-going"]);
    assert!(o.status.success(), "{}", err(&o));
    assert!(err(&o).contains("2 bad frames"), "{}", err(&o));
    let rows = std::fs::read_to_string(&out).unwrap();
    let r3: Vec<&str> = rows.lines().nth(4).unwrap().split(',').collect();
    assert_eq!(r3[1], "", "bad frame written as no return");
    // An empty folder.
    let empty = dir.path().join("empty");
    std::fs::create_dir(&empty).unwrap();
    let o = vcane(&["range", "--frames", p(&empty), "--calib", p(&calib), "--out", p(&out)]);
    assert!(!o.status.success() && err(&o).contains("no frames"), "{}", err(&o));
}

#[test]
fn raw_stream_on_stdin_and_a_stream_cut_mid_frame() {
    let dir = tempfile::tempdir().unwrap();
    let (calib, piv) = setup(dir.path());
    // Two whole frames from the pivot, then half a frame.
    let mut bytes = Vec::new();
    for k in 0..2 {
        let img = image::open(piv.join(format!("frame{k:06}.pgm"))).unwrap().to_luma8();
        bytes.extend_from_slice(img.as_raw());
    }
    bytes.extend_from_slice(&vec![0u8; 1024 * 384]);
    let out = dir.path().join("raw.csv");
    let run = |keep: bool| {
        let mut args = vec!["range", "--raw", "1024x768", "--calib", p(&calib), "--out", p(&out)];
        if keep {
            args.push("--keep-going");
        }
        let mut child = Command::new(env!("CARGO_BIN_EXE_vcane"))
            .args(&args)
            .stdin(Stdio::piped())
            .stderr(Stdio::piped())
            .stdout(Stdio::piped())
            .spawn()
            .unwrap();
        child.stdin.take().unwrap().write_all(&bytes).unwrap();
        child.wait_with_output().unwrap()
    };
    let o = run(false);
    assert!(!o.status.success());
    assert!(err(&o).contains("stdin frame 2") && err(&o).contains("mid-frame"), "{}", err(&o));
    let o = run(true);
    assert!(o.status.success(), "{}", err(&o));
    assert_eq!(std::fs::read_to_string(&out).unwrap().lines().count(), 4);
    let o = vcane(&["range", "--raw", "10by10", "--calib", p(&calib), "--out", p(&out)]);
    assert!(!o.status.success() && err(&o).contains("WIDTHxHEIGHT"));
}

#[test]
fn stripe_mode_gives_a_row_and_range_per_column() {
    let dir = tempfile::tempdir().unwrap();
    let (w, h) = (64u32, 48u32);
    let mut on = image::GrayImage::new(w, h);
    let off = image::GrayImage::from_pixel(w, h, image::Luma([30]));
    for x in 0..w {
        for y in 0..h {
            let row = 20.0 + 0.05 * x as f64;
            let v = if (20..30).contains(&x) {
                30.0
            } else {
                30.0 + 150.0 * (-0.5 * (y as f64 - row).powi(2)).exp()
            };
            on.put_pixel(x, y, image::Luma([v as u8]));
        }
    }
    let (pon, poff) = (dir.path().join("on.png"), dir.path().join("off.png"));
    on.save(&pon).unwrap();
    off.save(&poff).unwrap();
    let out = dir.path().join("s.csv");
    let o = vcane(&[
        "stripe",
        "--on",
        p(&pon),
        "--off",
        p(&poff),
        "--channel",
        "luma",
        "--baseline-mm",
        "22.5",
        "--rad-per-px",
        "0.0033",
        "--row-at-infinity",
        "40",
        "--out",
        p(&out),
    ]);
    assert!(o.status.success(), "{}", err(&o));
    let text = std::fs::read_to_string(&out).unwrap();
    let rows: Vec<Vec<&str>> = text.lines().skip(1).map(|l| l.split(',').collect()).collect();
    assert_eq!(rows.len(), 64);
    for (x, r) in rows.iter().enumerate() {
        if (20..30).contains(&x) {
            assert_eq!(r[1], "", "absorbed column {x} reports no return");
        } else {
            let row: f64 = r[1].parse().unwrap();
            assert!((row - (20.0 + 0.05 * x as f64)).abs() < 0.3, "{x}: {row}");
            assert!(r[2].parse::<f64>().unwrap() > 0.0);
        }
    }
}

#[test]
fn a_raw_frame_pipe_that_stalls_is_a_fault_then_recovers_and_keeps_the_gap() {
    let dir = tempfile::tempdir().unwrap();
    let (calib, piv) = setup(dir.path());
    let frame =
        |k: usize| image::open(piv.join(format!("frame{:06}.pgm", k % 8))).unwrap().to_luma8().into_raw();
    let rec = dir.path().join("s.jsonl");
    let run = |wait: bool| {
        let mut args = vec!["run", "--source", "raw:1024x768", "--calib", p(&calib), "--rate-hz", "30"];
        args.extend(["--cue", "none", "--record", p(&rec)]);
        if wait {
            args.push("--wait-for-sensor");
        }
        let mut child = Command::new(env!("CARGO_BIN_EXE_vcane"))
            .args(&args)
            .stdin(Stdio::piped())
            .stderr(Stdio::piped())
            .stdout(Stdio::piped())
            .spawn()
            .unwrap();
        let mut stdin = child.stdin.take().unwrap();
        for k in 0..20 {
            if k == 10 {
                std::thread::sleep(std::time::Duration::from_millis(900)); // the camera stalls
            }
            if stdin.write_all(&frame(k)).is_err() {
                break; // without --wait-for-sensor the run has ended at the stall
            }
            std::thread::sleep(std::time::Duration::from_millis(33));
        }
        drop(stdin);
        child.wait_with_output().unwrap()
    };
    // Waiting for the camera: the stall is a fault, the frames after it a recovery, and their
    // times keep the gap (no stall hidden in the frame clock).
    let o = run(true);
    assert!(o.status.success(), "{}", err(&o));
    assert!(err(&o).contains("sensor fault: no data from raw:1024x768"), "{}", err(&o));
    let text = std::fs::read_to_string(&rec).unwrap();
    let recs: Vec<serde_json::Value> = text.lines().map(|l| serde_json::from_str(l).unwrap()).collect();
    let at = |what: &str| {
        recs.iter().position(|r| r["rec"] == what).unwrap_or_else(|| panic!("no {what}: {text}"))
    };
    assert!(at("fault") < at("recovered"), "{text}");
    let times: Vec<f64> =
        recs.iter().filter(|r| r["rec"] == "sample").map(|r| r["t_s"].as_f64().unwrap()).collect();
    assert_eq!(times.len(), 20, "every frame processed");
    let gap = times[10] - times[9];
    assert!(gap > 0.6 && gap < 1.2, "the stall's gap in the frame clock: {gap} s");
    // Not waiting: the stall ends the run with the fault, a non-zero exit.
    let o = run(false);
    assert!(!o.status.success());
    assert!(err(&o).contains("sensor fault"), "{}", err(&o));
}

#[test]
fn the_session_records_the_exposure_light_compensation_asks_for_and_still_replays() {
    let dir = tempfile::tempdir().unwrap();
    let (calib, piv) = setup(dir.path());
    let rec = dir.path().join("s.jsonl");
    let src = format!("frames:{}", p(&piv));
    let o = vcane(&["run", "--source", &src, "--calib", p(&calib), "--cue", "none", "--record", p(&rec)]);
    assert!(o.status.success(), "{}", err(&o));
    let text = std::fs::read_to_string(&rec).unwrap();
    let exposures: Vec<serde_json::Value> = text
        .lines()
        .map(|l| serde_json::from_str::<serde_json::Value>(l).unwrap())
        .filter(|r| r["rec"] == "exposure")
        .collect();
    assert!(!exposures.is_empty(), "an exposure record: {text}");
    for e in &exposures {
        let (t, g) = (e["integration_s"].as_f64().unwrap(), e["gain"].as_f64().unwrap());
        assert!(t > 0.0 && t < 1.0 && g >= 1.0, "{e}");
        assert_eq!(e["applied"], false, "frames from a folder cannot take it: a request");
    }
    let o = vcane(&["replay", p(&rec)]);
    assert!(
        o.status.success() && String::from_utf8_lossy(&o.stdout).contains("reproduced exactly"),
        "{}",
        err(&o)
    );
}
