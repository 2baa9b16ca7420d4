//! `vcane calibrate` as a process on devices whose epipolar line is not horizontal: the laser
//! below the camera (a vertical line, frames cut into 21-pixel strips) and a tilted mount,
//! calibrated from three tape-measured distances; then `vcane range` on held-out frames.
//! And the bad shots, each named.

use std::path::Path;

mod common;
use common::{err, out, p, vcane};

/// A small webcam device (28 mm baseline, 3 deg, 3.6 mm lens, 3 um pixels, 480 along the line).
const DEVICE: [&str; 10] = [
    "--pixels",
    "480",
    "--baseline-mm",
    "28",
    "--vergence-deg",
    "3",
    "--focal-mm",
    "3.6",
    "--pixel-pitch-um",
    "3",
];

/// Render a set of walls at `distances` for the device turned by `roll` in `size` frames.
fn walls(dir: &Path, roll: &str, size: &str, distances: &str, each: &str, seed: &str) {
    let mut args = vec![
        "simulate",
        "--scene",
        "wall",
        "--calibration",
        "--out",
        p(dir),
        "--roll-deg",
        roll,
        "--frame-size",
        size,
        "--calibration-distances",
        distances,
        "--frames-each",
        each,
        "--seed",
        seed,
        "--distractors",
        "0.02",
    ];
    args.extend(DEVICE);
    let o = vcane(&args);
    assert!(o.status.success(), "{}", err(&o));
}

/// Range the held-out folder and return the worst relative error against its distances.csv.
fn worst_error(dir: &Path, calib: &Path) -> f64 {
    let csv = dir.join("r.csv");
    let o =
        vcane(&["range", "--frames", p(dir), "--calib", p(calib), "--out", p(&csv), "--window-m", "0.15,10"]);
    assert!(o.status.success(), "{}", err(&o));
    let truth = std::fs::read_to_string(dir.join("distances.csv")).unwrap();
    let got = std::fs::read_to_string(&csv).unwrap();
    let mut worst = 0.0f64;
    let mut n = 0;
    for (t, g) in truth.lines().skip(1).zip(got.lines().skip(1)) {
        let t: f64 = t.split(',').nth(1).unwrap().parse().unwrap();
        let g: f64 =
            g.split(',').nth(1).unwrap().parse().unwrap_or_else(|_| panic!("no return at {t} m: {g}"));
        worst = worst.max((g - t).abs() / t);
        n += 1;
    }
    assert!(n >= 20, "{n} frames");
    worst
}

/// The case: the laser below the camera, 21-pixel-wide strips, three distances (30,
/// 50, 70 cm), only `--pixels 480 --baseline-mm 28` given. Every held-out frame from 20 to
/// 80 cm within 2 % (the issue asks 5 %; measured 0.6 %).
#[test]
fn vertical_line_in_strips_from_three_distances() {
    let dir = tempfile::tempdir().unwrap();
    let (cal, test) = (dir.path().join("cal"), dir.path().join("test"));
    walls(&cal, "90", "21x480", "0.3,0.5,0.7", "4", "1");
    walls(&test, "90", "21x480", "0.2,0.25,0.3,0.4,0.5,0.6,0.7,0.8", "3", "9");
    let calib = dir.path().join("calib.json");
    let o = vcane(&[
        "calibrate",
        "--frames",
        p(&cal),
        "--distances",
        p(&cal.join("distances.csv")),
        "--out",
        p(&calib),
        "--pixels",
        "480",
        "--baseline-mm",
        "28",
        "--working-range-m",
        "0.2,0.8",
    ]);
    assert!(o.status.success(), "{}", err(&o));
    let text = out(&o);
    for want in [
        "steep",
        "range model from 3 distances",
        "fixed by the given baseline",
        "model sigma across",
        "extrapolated",
    ] {
        assert!(text.contains(want), "{want}: {text}");
    }
    let json = std::fs::read_to_string(&calib).unwrap();
    assert!(json.contains("angle_deg") && json.contains("\"pixels\": 480"), "{json}");
    let worst = worst_error(&test, &calib);
    eprintln!("vertical strips: worst held-out error {:.2} %", 100.0 * worst);
    assert!(worst < 0.02, "{worst}");
}

/// A tilted mount (30 deg) in 640x480 frames, nothing of the design given.
#[test]
fn tilted_line_with_nothing_given() {
    let dir = tempfile::tempdir().unwrap();
    let (cal, test) = (dir.path().join("cal"), dir.path().join("test"));
    walls(&cal, "30", "640x480", "0.3,0.5,0.7", "4", "1");
    walls(&test, "30", "640x480", "0.2,0.4,0.6,0.8", "5", "9");
    let calib = dir.path().join("calib.json");
    let o = vcane(&[
        "calibrate",
        "--frames",
        p(&cal),
        "--distances",
        p(&cal.join("distances.csv")),
        "--out",
        p(&calib),
    ]);
    assert!(o.status.success(), "{}", err(&o));
    let text = out(&o);
    assert!(text.contains("principal point") && text.contains("pixel pitch not given"), "{text}");
    let worst = worst_error(&test, &calib);
    eprintln!("tilted: worst held-out error {:.2} %", 100.0 * worst);
    assert!(worst < 0.02, "{worst}");
}

#[test]
fn bad_shots_and_missing_design_are_named() {
    let dir = tempfile::tempdir().unwrap();
    let cal = dir.path().join("cal");
    walls(&cal, "90", "21x480", "0.3,0.5,0.7", "2", "1");
    let calib = dir.path().join("calib.json");
    let run = |csv: &str, extra: &[&str]| {
        let f = dir.path().join("d.csv");
        std::fs::write(&f, csv).unwrap();
        let mut args = vec!["calibrate", "--frames", p(&cal), "--distances", p(&f), "--out", p(&calib)];
        args.extend(extra);
        let o = vcane(&args);
        assert!(!o.status.success(), "{}", out(&o));
        assert!(!calib.exists());
        err(&o)
    };
    // Every shot at one distance.
    let e = run("file,range_m\nframe000000.pgm,0.5\nframe000002.pgm,0.5\nframe000004.pgm,0.5\n", &[]);
    assert!(
        e.contains("every shot is at 0.500 m") && e.contains("frame000002.pgm") && e.contains("d.csv"),
        "{e}"
    );
    // Two distances and half a design.
    let e = run("file,range_m\nframe000000.pgm,0.3\nframe000002.pgm,0.5\n", &["--baseline-mm", "28"]);
    assert!(e.contains("two distances") && e.contains("--vergence-deg") && e.contains("--focal-mm"), "{e}");
    // A focal length without the pixel pitch.
    let e = run(
        "file,range_m\nframe000000.pgm,0.3\nframe000002.pgm,0.5\nframe000004.pgm,0.7\n",
        &["--focal-mm", "3.6"],
    );
    assert!(e.contains("--focal-mm needs --pixel-pitch-um"), "{e}");
    // Mislabelled: the spot turns back.
    let e = run("file,range_m\nframe000000.pgm,0.3\nframe000002.pgm,0.9\nframe000004.pgm,0.7\n", &[]);
    assert!(e.contains("turns back between 0.700 m and 0.900 m"), "{e}");
    // No distances: the design whole, or the missing options named.
    let o = vcane(&[
        "calibrate",
        "--frames",
        p(&cal),
        "--out",
        p(&calib),
        "--pixels",
        "480",
        "--baseline-mm",
        "28",
    ]);
    assert!(!o.status.success());
    assert!(err(&o).contains("--vergence-deg, --focal-mm, --pixel-pitch-um are not given"), "{}", err(&o));
    let mut args = vec!["calibrate", "--frames", p(&cal), "--out", p(&calib)];
    args.extend(DEVICE);
    let o = vcane(&args);
    assert!(o.status.success(), "{}", err(&o));
    assert!(out(&o).contains("the design (B = 28.00 mm"), "{}", out(&o));
}
