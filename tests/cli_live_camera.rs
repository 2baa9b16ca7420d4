//! The live camera path as a process: `ffmpeg ... -f rawvideo -pix_fmt gray - | vcane run
//! --source raw:WxH --calib calib.json`, with ffmpeg's own test sources standing in for a
//! camera (a real one is `ffmpeg -f v4l2 -video_size WxH -i /dev/video0 ...`). Skips with a
//! message when ffmpeg is absent; fails under `CI=true` (`.ci/run` installs it).

use std::io::Write;
use std::process::{Command, Stdio};

fn have_ffmpeg() -> bool {
    let ok = Command::new("ffmpeg").arg("-version").output().is_ok_and(|o| o.status.success());
    if !ok {
        assert!(std::env::var("CI").as_deref() != Ok("true"), "ffmpeg is required under CI=true");
        eprintln!("SKIPPED: ffmpeg is not installed (apt-get install ffmpeg)");
    }
    ok
}

/// `ffmpeg -f lavfi -i SRC [-vf VF] -frames:v N -f rawvideo -pix_fmt gray -` into
/// `vcane run --source raw:WxH`; returns (status ok, session text, stderr).
fn pipe(
    src: &str,
    vf: Option<&str>,
    frames: u32,
    size: &str,
    calib: &std::path::Path,
) -> (bool, String, String) {
    let dir = calib.parent().unwrap();
    let rec = dir.join(format!("s{frames}.jsonl"));
    let mut args = vec!["-hide_banner", "-loglevel", "error", "-f", "lavfi", "-i", src];
    if let Some(vf) = vf {
        args.extend(["-vf", vf]);
    }
    let n = frames.to_string();
    args.extend(["-frames:v", &n, "-f", "rawvideo", "-pix_fmt", "gray", "-"]);
    let mut ff = Command::new("ffmpeg")
        .args(&args)
        .stdout(Stdio::piped())
        .stderr(Stdio::null())
        .spawn()
        .expect("ffmpeg runs");
    let o = Command::new(env!("CARGO_BIN_EXE_vcane"))
        .args([
            "run",
            "--source",
            &format!("raw:{size}"),
            "--calib",
            calib.to_str().unwrap(),
            "--cue",
            "none",
            "--record",
            rec.to_str().unwrap(),
        ])
        .stdin(ff.stdout.take().unwrap())
        .output()
        .expect("vcane runs");
    // ffmpeg ends with the stream (or on a broken pipe when vcane stopped early).
    let _ = ff.wait();
    let text = std::fs::read_to_string(&rec).unwrap_or_default();
    (o.status.success(), text, String::from_utf8_lossy(&o.stderr).into_owned())
}

fn calib(dir: &std::path::Path, w: usize, h: usize, line: &str) -> std::path::PathBuf {
    let p = dir.join(format!("calib{w}x{h}.json"));
    let mut f = std::fs::File::create(&p).unwrap();
    write!(
        f,
        r#"{{"image":{{"width":{w},"height":{h}}},"epipolar_line":{{{line},"inliers":3,"rms_px":0.1}},
        "range_model":{{"baseline_m":0.08,"vergence_rad":0.19373154697137057,"focal_m":0.006,
        "pixel_pitch_m":4.65e-6,"pixels":1024,"divergence_rad":0.002,"offset_px":0.0,"fitted":false,"rms_px":null}}}}"#
    )
    .unwrap();
    p
}

/// ffmpeg's test pattern at two sizes goes through frame by frame (no frame lost, none bad, the
/// run ends at the end of the stream); a bright dot drawn on a vertical epipolar line is ranged
/// where Eq (1) puts it, in every frame.
#[test]
fn ffmpeg_test_sources_through_the_raw_source() {
    if !have_ffmpeg() {
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    for (w, h) in [(320usize, 240usize), (640, 480)] {
        let c = calib(
            dir.path(),
            w,
            h,
            &format!(r#""cx":{},"y_at_cx":{},"slope":0.0"#, (w as f64 - 1.0) / 2.0, h / 2),
        );
        let size = format!("{w}x{h}");
        let (ok, text, e) = pipe(&format!("testsrc=size={size}:rate=15"), None, 30, &size, &c);
        assert!(ok, "{e}");
        assert_eq!(text.matches("\"rec\":\"sample\"").count(), 30, "{e}");
        assert!(e.contains("30 frames, 0 bad") && e.contains("light compensation"), "{e}");
    }
    // The dot: rows 150-152 of a 160x240 frame, on the vertical line through column 80; its
    // spot position is 151 - 119.5 = 31.5 px along the line.
    let c = calib(dir.path(), 160, 240, r#""x0":80.0,"y0":119.5,"angle_deg":90.0"#);
    let (ok, text, e) = pipe(
        "color=c=0x202020:size=160x240:rate=15",
        Some("drawbox=x=79:y=150:w=3:h=3:color=white:t=fill"),
        20,
        "160x240",
        &c,
    );
    assert!(ok, "{e}");
    let want = vcane_core::RangeModel::nominal(vcane_core::Sensor::PROTOTYPE).range_m(31.5).unwrap();
    let ranges: Vec<f64> = text
        .lines()
        .filter(|l| l.contains("\"rec\":\"sample\""))
        .map(|l| {
            let v: serde_json::Value = serde_json::from_str(l).unwrap();
            v["range_m"].as_f64().expect("a return in every frame")
        })
        .collect();
    assert_eq!(ranges.len(), 20);
    for r in ranges {
        assert!((r - want).abs() < 1e-3 * want, "{r} vs {want}");
    }
    // A stream of the wrong size for the calibration: an error naming both.
    let (ok, _, e) = pipe("testsrc=size=320x240:rate=15", None, 5, "320x240", &c);
    assert!(!ok && e.contains("160x240"), "{e}");
}
