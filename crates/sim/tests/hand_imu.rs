//! The walking hand from the real hand-imu traces (`../shared/data/hand-imu/`): the processed
//! motion matches what the data's README measured (medians over the twelve traces, 0.5-6 Hz:
//! pitch wobble 2.5 deg RMS, vertical 2.4 cm RMS, forward 1.1 cm RMS).

use std::path::PathBuf;

use vcane_sim::GaitTrace;

fn data_dir() -> Option<PathBuf> {
    let dir = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../../shared/data/hand-imu");
    if dir.is_dir() {
        return Some(dir);
    }
    assert!(std::env::var("CI").as_deref() != Ok("true"), "CI=true but {} is absent", dir.display());
    eprintln!("SKIPPED: {} is absent", dir.display());
    None
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    let n = v.len();
    if n % 2 == 1 { v[n / 2] } else { 0.5 * (v[n / 2 - 1] + v[n / 2]) }
}

#[test]
fn real_traces_move_the_hand_as_measured() {
    let Some(dir) = data_dir() else { return };
    let traces = GaitTrace::load_folder(&dir).unwrap();
    assert_eq!(traces.len(), 12);
    let (mut up, mut fwd, mut pitch) = (Vec::new(), Vec::new(), Vec::new());
    for t in &traces {
        let r = t.rms();
        eprintln!(
            "{}: {:.0} s, up {:.2} cm, forward {:.2} cm, pitch {:.2} deg RMS",
            t.name,
            t.duration_s(),
            r.up_m * 100.0,
            r.forward_m * 100.0,
            r.pitch_rad.to_degrees()
        );
        up.push(r.up_m);
        fwd.push(r.forward_m);
        pitch.push(r.pitch_rad);
    }
    let (up, fwd, pitch) = (median(up), median(fwd), median(pitch).to_degrees());
    eprintln!("medians: up {:.2} cm, forward {:.2} cm, pitch {:.2} deg", up * 100.0, fwd * 100.0, pitch);
    assert!((up - 0.024).abs() < 0.006, "{up}");
    // Forward along the device's heading; the data README's 1.1 cm is "about the mean walk".
    assert!((0.005..0.015).contains(&fwd), "{fwd}");
    assert!((pitch - 2.5).abs() < 0.6, "{pitch}");
}
