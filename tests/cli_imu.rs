//! `vcane run` with a TF-Luna and a BNO08x in UART-RVC mode, each on its own pseudo-terminal
//! pair, exactly as it would open /dev/ttyUSB0 and /dev/ttyUSB1: the test sweeps a simulated
//! device over a floor with a curb down, writing the lidar's ranges and the IMU's angles and
//! accelerations at 100 Hz, and checks the features found with the known-angle tracker; then the
//! IMU stops halfway, or sends garbage and bad checksums: the fault must be recorded within
//! 200 ms of the stall on the sample clock, no sample after it may carry a pitch, the run goes on
//! (range only) and exits 0.

use std::io::Write;
use std::process::{Command, Output, Stdio};
use std::sync::Mutex;
use std::time::{Duration, Instant};

mod common;

use common::{T25, pitch_at, range_at, rvc_frame};
use serialport::{SerialPort, TTYPort};

/// The pty tests run one at a time: they are timing tests on a small machine.
static SERIAL: Mutex<()> = Mutex::new(());

/// What the simulated IMU sends at a tick.
#[derive(Clone, Copy, PartialEq)]
enum Imu {
    Good,
    Silent,
    Garbled,
}

struct Run {
    out: Output,
    /// The recording (in `_dir`).
    rec: std::path::PathBuf,
    _dir: tempfile::TempDir,
    records: Vec<serde_json::Value>,
    features: String,
}

/// Run `vcane run` for `seconds` of simulated sweep; `imu(t)` says what the IMU does at `t`.
fn run(seconds: f64, imu: impl Fn(f64) -> Imu) -> Run {
    let (mut lidar, lidar_slave) = TTYPort::pair().expect("a pty pair");
    let (mut imu_port, imu_slave) = TTYPort::pair().expect("a pty pair");
    let dir = tempfile::tempdir().unwrap();
    let rec = dir.path().join("s.jsonl");
    let feats = dir.path().join("f.jsonl");
    let child = Command::new(env!("CARGO_BIN_EXE_vcane"))
        .args([
            "run",
            "--source",
            &format!("tfluna:{}", lidar_slave.name().unwrap()),
            "--imu",
            &format!("bno08x-rvc:{}", imu_slave.name().unwrap()),
            "--cue",
            "none",
            "--record",
            rec.to_str().unwrap(),
            "--features",
            feats.to_str().unwrap(),
            "--duration-s",
            &format!("{}", seconds - 0.3),
        ])
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    std::thread::sleep(Duration::from_millis(150)); // let it open the ports
    let start = Instant::now();
    let mut index = 0u8;
    let mut k = 0u32;
    loop {
        let t = k as f64 * 0.01;
        if t > seconds + 0.5 {
            break;
        }
        let pitch = pitch_at(t);
        match imu(t) {
            Imu::Good => {
                let _ = imu_port.write_all(&rvc_frame(index, pitch));
            }
            Imu::Silent => {}
            Imu::Garbled => {
                let mut f = rvc_frame(index, pitch);
                f[18] = f[18].wrapping_add(1 + (k % 7) as u8); // bad checksum
                let _ = imu_port.write_all(&f);
                let _ = imu_port.write_all(&[0x13, 0xAA, 0x00, 0x42, 0xFF][..(k % 5) as usize]);
            }
        }
        index = index.wrapping_add(1);
        let d = (range_at(pitch) * 100.0).round() as u16;
        let _ = lidar.write_all(&vcane_core::wire::encode(d, 800, T25));
        let _ = lidar.flush();
        let _ = imu_port.flush();
        k += 1;
        let next = start + Duration::from_millis(10 * k as u64);
        if let Some(wait) = next.checked_duration_since(Instant::now()) {
            std::thread::sleep(wait);
        }
    }
    let out = child.wait_with_output().unwrap();
    let text = std::fs::read_to_string(&rec).unwrap_or_default();
    let records = text.lines().skip(1).map(|l| serde_json::from_str(l).expect("a JSON record")).collect();
    let features = std::fs::read_to_string(&feats).unwrap_or_default();
    drop((lidar_slave, imu_slave));
    Run { out, rec, _dir: dir, records, features }
}

fn kind(r: &serde_json::Value) -> &str {
    r["rec"].as_str().unwrap_or("")
}

fn t_of(r: &serde_json::Value) -> f64 {
    r["t_s"].as_f64().unwrap()
}

fn has_pitch(r: &serde_json::Value) -> bool {
    r.get("pitch_rad").is_some_and(|p| !p.is_null())
}

/// The IMU fault records, and the samples in order.
fn imu_faults(r: &Run) -> Vec<&serde_json::Value> {
    r.records.iter().filter(|x| kind(x) == "fault" && x["sensor"] == "imu").collect()
}

/// Checks common to a run where the IMU fails from `fail_t` (test clock) on: the fault comes
/// within 200 ms of the last good IMU frame on the sample clock, and no sample carries a pitch
/// from the fault to the next recovery.
fn check_fault_and_no_pitch_after(r: &Run) -> (f64, Option<usize>) {
    let err = String::from_utf8_lossy(&r.out.stderr);
    assert!(r.out.status.success(), "the run survives an IMU fault: {err}");
    assert!(err.contains("pointing-angle fault") && err.contains("IMU"), "{err}");
    let fault_at = r.records.iter().position(|x| kind(x) == "fault").expect("a fault record");
    assert_eq!(r.records[fault_at]["sensor"], "imu", "an IMU fault, not a range-source fault");
    let t_fault = t_of(&r.records[fault_at]);
    let last_pitched = r.records[..fault_at]
        .iter()
        .filter(|x| kind(x) == "sample" && has_pitch(x))
        .map(t_of)
        .fold(f64::NAN, f64::max);
    assert!(last_pitched.is_finite(), "samples carried a pitch before the fault");
    eprintln!("fault {:.0} ms after the last pitched sample", 1000.0 * (t_fault - last_pitched));
    assert!(
        t_fault - last_pitched < 0.2,
        "fault {:.0} ms after the last frame (sample clock)",
        1000.0 * (t_fault - last_pitched)
    );
    assert!(
        r.records[fault_at + 1..].iter().any(|x| kind(x) == "cue" && x["event"] == "fault"),
        "the fault cue"
    );
    let back = r.records[fault_at..].iter().position(|x| kind(x) == "recovered").map(|i| i + fault_at);
    let end = back.unwrap_or(r.records.len());
    let pitched_in_fault =
        r.records[fault_at..end].iter().filter(|x| kind(x) == "sample" && has_pitch(x)).count();
    assert_eq!(pitched_in_fault, 0, "no sample carries a pitch while the IMU is in fault");
    let samples_in_fault = r.records[fault_at..end].iter().filter(|x| kind(x) == "sample").count();
    assert!(samples_in_fault > 10, "the range source goes on: {samples_in_fault} samples");
    (t_fault, back)
}

/// The replay switches trackers at the same records and reproduces the run.
fn replays_exactly(r: &Run) {
    let out = Command::new(env!("CARGO_BIN_EXE_vcane")).arg("replay").arg(&r.rec).output().unwrap();
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(out.status.success() && text.contains("reproduced exactly"), "{text}");
}

#[test]
fn tfluna_and_bno08x_rvc_find_the_curb_with_the_pitch_and_the_acceleration() {
    let _g = SERIAL.lock().unwrap_or_else(|e| e.into_inner());
    let r = run(3.2, |_| Imu::Good);
    let err = String::from_utf8_lossy(&r.out.stderr);
    assert!(r.out.status.success(), "{err}");
    // The IMU reports the acceleration too: `auto` runs the tracker that follows a walking hand.
    assert!(err.contains("tracker: pitch-accel (auto"), "{err}");
    assert!(imu_faults(&r).is_empty(), "no IMU fault: {err}");
    let samples: Vec<_> = r.records.iter().filter(|x| kind(x) == "sample").collect();
    assert!(samples.len() > 200, "{} samples", samples.len());
    let pitched = samples.iter().filter(|x| has_pitch(x)).count();
    assert!(pitched as f64 > 0.95 * samples.len() as f64, "{pitched} of {} with a pitch", samples.len());
    // The pitch follows the sweep (a sample's pitch is the IMU's at its time, give or take the
    // two clocks' jitter): the range the lidar reported fits the floor at that pitch.
    let fits = samples
        .iter()
        .filter(|x| has_pitch(x) && x["range_m"].is_f64())
        .filter(|x| (range_at(x["pitch_rad"].as_f64().unwrap()) - x["range_m"].as_f64().unwrap()).abs() < 0.1)
        .count();
    assert!(fits as f64 > 0.8 * pitched as f64, "{fits} of {pitched} samples fit");
    assert!(samples.iter().filter(|x| has_pitch(x)).all(|x| x["accel_m_s2"].is_array()));
    assert!(
        r.features.contains("jump_farther") || r.features.contains("jump_nearer"),
        "the curb: {}\n{err}",
        r.features
    );
    assert!(err.contains("IMU bno08x-rvc") && err.contains("checksum errors"), "{err}");
    // The curb, both ways, and nothing else: the features sit at the edge's angle (the beam
    // meets the edge 1 m down and 1.6 m ahead at atan(1 / 1.6) = 32 deg below the horizon).
    // (The hazards told are lines of their own in the same file.)
    let feats: Vec<serde_json::Value> = r
        .features
        .lines()
        .map(|l| serde_json::from_str::<serde_json::Value>(l).unwrap())
        .filter(|f| f.get("kind").is_some())
        .collect();
    for f in &feats {
        let p = f["pitch_rad"].as_f64().unwrap();
        assert!((p - (-1f64).atan2(1.6)).abs() < 3f64.to_radians(), "{f}");
    }
    assert!(r.features.contains("jump_farther") && r.features.contains("jump_nearer"), "{}", r.features);
    assert!(feats.len() <= 3, "{}", r.features);
}

#[test]
fn imu_stopping_halfway_degrades_to_range_only_with_the_fault_cue() {
    let _g = SERIAL.lock().unwrap_or_else(|e| e.into_inner());
    let r = run(2.5, |t| if t < 1.2 { Imu::Good } else { Imu::Silent });
    let (_, back) = check_fault_and_no_pitch_after(&r);
    assert!(back.is_none(), "the IMU never came back");
    assert_eq!(imu_faults(&r).len(), 1);
    replays_exactly(&r);
}

#[test]
fn imu_garbage_and_bad_checksums_fault_then_recover() {
    let _g = SERIAL.lock().unwrap_or_else(|e| e.into_inner());
    let r = run(3.0, |t| if (1.0..1.8).contains(&t) { Imu::Garbled } else { Imu::Good });
    let (t_fault, back) = check_fault_and_no_pitch_after(&r);
    let back = back.expect("a recovered record once good frames return");
    assert_eq!(r.records[back]["sensor"], "imu");
    assert!(t_of(&r.records[back]) > t_fault + 0.5);
    let after = r.records[back..].iter().filter(|x| kind(x) == "sample").collect::<Vec<_>>();
    assert!(after.iter().filter(|x| has_pitch(x)).count() > after.len() / 2, "the pitch is back");
    let err = String::from_utf8_lossy(&r.out.stderr);
    let line = err.lines().find(|l| l.contains("IMU bno08x-rvc")).expect("the IMU's account");
    let summary = &line[line.find("IMU bno08x-rvc").unwrap()..];
    let count = |what: &str| -> u64 {
        let i = summary.find(what).unwrap_or_else(|| panic!("{what} in {summary}"));
        summary[..i].trim_end().rsplit(' ').next().unwrap().parse().unwrap()
    };
    assert!(count("checksum errors") > 20, "{summary}");
    assert!(count("garbage bytes skipped") > 20, "{summary}");
    assert!(count("frames,") > 100, "{summary}");
    replays_exactly(&r);
}

#[test]
fn imu_option_errors_are_clear() {
    let vcane = |args: &[&str]| {
        let out = Command::new(env!("CARGO_BIN_EXE_vcane")).args(args).output().unwrap();
        assert!(!out.status.success(), "{args:?}");
        String::from_utf8_lossy(&out.stderr).to_string()
    };
    let e = vcane(&["run", "--source", "sim:curb-up", "--imu", "bno08x-rvc:/dev/x", "--pitch", "csv:p.csv"]);
    assert!(e.contains("--imu") && e.contains("--pitch"), "{e}");
    let e = vcane(&["run", "--source", "csv:/nonexistent.csv", "--imu-mount", "flip"]);
    assert!(e.contains("--imu"), "{e}");
    let e = vcane(&["run", "--source", "sim:curb-up", "--cue", "none", "--imu", "bno08x-rvc:/dev/x"]);
    assert!(e.contains("live range source"), "{e}");
    let (_m, slave) = TTYPort::pair().unwrap();
    let lidar = format!("tfluna:{}", slave.name().unwrap());
    let e = vcane(&["run", "--source", &lidar, "--cue", "none", "--imu", "mpu6050:/dev/x"]);
    assert!(e.contains("unknown IMU"), "{e}");
    let e = vcane(&["run", "--source", &lidar, "--cue", "none", "--imu", "bno08x-rvc:/dev/does-not-exist"]);
    assert!(e.contains("/dev/does-not-exist") && e.contains("no such serial port"), "{e}");
    let e = vcane(&["run", "--source", &lidar, "--imu", "bno08x-rvc:/dev/x", "--imu-mount", "axis=z"]);
    assert!(e.contains("axis=z"), "{e}");
}
