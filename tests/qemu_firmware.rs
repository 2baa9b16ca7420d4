//! The firmware (`firmware/`, a Cortex-M4F build) in QEMU's MPS2-AN386 against the host: a
//! simulated lidar session is encoded as the TF-Luna's UART bytes with their arrival times, the
//! firmware plays it back through semihosting, and it must announce exactly the features
//! (index and kind) the host's tuned tracker finds in the same session. A second session garbles
//! and then silences the UART: the firmware must play the fault pattern, never a stale range,
//! and recover.
//!
//! Needs `qemu-system-arm` and the `thumbv7em-none-eabihf` target: without QEMU the QEMU tests
//! skip with a message, except under `CI=true`, where they fail.

use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::sync::OnceLock;
use std::time::{Duration, Instant};

use vcane_core::RangeSample;
use vcane_core::track::tuned;
use vcane_core::wire::{self, BenewakeParser, LidarModel};
use vcane_sim::{
    Hand, Motion, MotionConfig, NoiseConfig, PitchNoise, RangeNoise, SamplingConfig, Trajectory,
};

#[allow(dead_code)]
#[path = "../firmware/src/session.rs"]
mod session;
#[allow(dead_code)]
#[path = "../firmware/src/settings.rs"]
mod settings;

use session::{CHANNEL_LIDAR, Record};

const QEMU: &str = "qemu-system-arm";
/// TF-Luna chip temperature field for 25 C.
const T25: u16 = (25 + 256) * 8;

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

fn firmware_dir() -> PathBuf {
    root().join("firmware")
}

/// Whether QEMU is here; without it, skip (or fail under CI).
fn have_qemu() -> bool {
    let ok = Command::new(QEMU).arg("--version").stdout(Stdio::null()).stderr(Stdio::null()).status();
    if ok.is_ok_and(|s| s.success()) {
        return true;
    }
    if std::env::var("CI").is_ok_and(|v| v == "true") {
        panic!("{QEMU} is missing and CI=true: install it (apt-get install -y qemu-system-arm)");
    }
    eprintln!(
        "SKIPPED: {QEMU} not found (apt-get install -y qemu-system-arm); the QEMU firmware test did not run"
    );
    false
}

/// Build the firmware once per test process; the ELF's path.
fn firmware_elf() -> &'static Path {
    static ELF: OnceLock<Result<PathBuf, String>> = OnceLock::new();
    let r = ELF.get_or_init(|| {
        let dir = firmware_dir();
        let target = dir.join("target");
        let cargo = std::env::var("CARGO").unwrap_or_else(|_| "cargo".into());
        let out = Command::new(cargo)
            .args(["build", "--release", "--quiet"])
            .current_dir(&dir)
            .env("CARGO_TARGET_DIR", &target)
            .env_remove("RUSTFLAGS")
            .env_remove("CARGO_ENCODED_RUSTFLAGS")
            .env_remove("CARGO_BUILD_TARGET")
            .output()
            .map_err(|e| format!("cannot run cargo: {e}"))?;
        if !out.status.success() {
            return Err(format!("firmware build failed:\n{}", String::from_utf8_lossy(&out.stderr)));
        }
        Ok(target.join("thumbv7em-none-eabihf/release/vcane-firmware"))
    });
    match r {
        Ok(p) => p,
        Err(e) => panic!("{e}"),
    }
}

/// Write a session file.
fn write_session(path: &Path, records: &[Record]) {
    let mut bytes = session::MAGIC.to_vec();
    let mut buf = [0u8; session::HEADER_LEN + session::MAX_PAYLOAD];
    for r in records {
        let n = r.encode(&mut buf);
        bytes.extend_from_slice(&buf[..n]);
    }
    std::fs::create_dir_all(path.parent().unwrap()).unwrap();
    std::fs::write(path, bytes).unwrap();
}

/// A TF-Luna frame for a reading (no return: a strength below the model's 100).
fn frame(range_m: Option<f64>) -> [u8; wire::FRAME_LEN] {
    match range_m {
        Some(r) => wire::encode((r * 100.0).round().clamp(1.0, 1200.0) as u16, 800, T25),
        None => wire::encode(0, 20, T25),
    }
}

/// A simulated lidar pivot: 100 Hz, 1 cm + 0.5 % noise, a real hand (12 cm ahead of the wrist,
/// 0.3 deg tremor, +-20 % speed), dropouts and spurious returns.
fn simulate(scene: &str, trajectory: &str, seed: u64) -> Vec<RangeSample> {
    let scene = vcane_sim::library::load(scene).unwrap();
    let d = scene.device;
    let motion = Motion::new(MotionConfig {
        hand: Hand {
            wrist_x_m: d.wrist_x_m,
            wrist_height_m: d.wrist_height_m,
            offset_forward_m: 0.12,
            offset_up_m: 0.0,
            walk_speed_m_s: 0.0,
        },
        trajectory: Trajectory::parse(trajectory).unwrap(),
        pitch_start_rad: d.pitch_start_deg.to_radians(),
        pitch_end_rad: d.pitch_end_deg.to_radians(),
        omega_rad_s: 20f64.to_radians(),
        speed_variation: 0.2,
        speed_variation_period_s: 1.5,
        tremor_rms_rad: 0.3f64.to_radians(),
        tremor_band_hz: (8.0, 12.0),
        gait: vcane_sim::Gait::None,
        seed,
    })
    .unwrap();
    let sampling = SamplingConfig { rate_hz: 100.0, max_range_m: 8.0, ..Default::default() };
    let noise = NoiseConfig {
        range: RangeNoise::Lidar { sigma_m: 0.01, relative: 0.005 },
        outlier_rate: 0.004,
        dropout_rate: 0.01,
        pitch: PitchNoise::default(),
        accel: None,
        seed,
    };
    vcane_sim::simulate(&scene, &motion, &sampling, &noise).unwrap().measured()
}

/// The lidar's frames of several simulated pivots one after the other, 10 ms apart, as session
/// records (one frame a record, at its arrival time).
fn lidar_session(parts: &[Vec<RangeSample>]) -> Vec<Record> {
    let mut out = Vec::new();
    let mut t_us = 10_000u64;
    for part in parts {
        for s in part {
            out.push(Record::new(t_us, CHANNEL_LIDAR, &frame(s.range_m)));
            t_us += 10_000;
        }
    }
    out
}

/// What the host's tracker makes of a session: `(index, kind)` of every feature, fed exactly
/// what the firmware is fed (the frames through the core's parser, times from the records).
fn host_features(records: &[Record]) -> Vec<(u64, String)> {
    let mut tracker = tuned::tracker(&settings::range_only());
    let mut parser = BenewakeParser::new(LidarModel::TfLuna);
    let mut out = Vec::new();
    for r in records.iter().filter(|r| r.channel == CHANNEL_LIDAR) {
        for &b in r.bytes() {
            if let Some(reading) = parser.push(b) {
                let s = RangeSample {
                    t_s: session::seconds(r.t_us),
                    range_m: reading.range_m,
                    pitch_rad: None,
                    accel_m_s2: None,
                };
                if let Some(f) = tracker.push(&s).feature {
                    out.push((f.index, f.kind.name().to_string()));
                }
            }
        }
    }
    out
}

/// Run the firmware on a session; its stdout.
fn run_qemu(session: &Path) -> String {
    let elf = firmware_elf();
    let t0 = Instant::now();
    let mut child = Command::new(QEMU)
        .args(["-M", "mps2-an386", "-cpu", "cortex-m4", "-nographic", "-monitor", "none", "-serial", "none"])
        .args(["-semihosting-config", "enable=on,target=native", "-icount", "shift=0", "-kernel"])
        .arg(elf)
        .arg("-append")
        .arg(session)
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("qemu starts");
    // A bounded run: a firmware that hangs is killed after two minutes.
    let status = loop {
        if let Some(s) = child.try_wait().unwrap() {
            break s;
        }
        if t0.elapsed() > Duration::from_secs(120) {
            let _ = child.kill();
            panic!("the firmware did not exit within 120 s");
        }
        std::thread::sleep(Duration::from_millis(20));
    };
    let out = child.wait_with_output().unwrap();
    let stdout = String::from_utf8_lossy(&out.stdout).into_owned();
    assert!(status.success(), "firmware exit {status}: {stdout}\n{}", String::from_utf8_lossy(&out.stderr));
    eprintln!("qemu ran {:.1} s", t0.elapsed().as_secs_f64());
    stdout
}

/// The value of `key=` on the line starting with `prefix`.
fn field(out: &str, prefix: &str, key: &str) -> u64 {
    let line =
        out.lines().find(|l| l.starts_with(prefix)).unwrap_or_else(|| panic!("no {prefix} line: {out}"));
    let v = line
        .split_whitespace()
        .find_map(|w| w.strip_prefix(&format!("{key}=")))
        .unwrap_or_else(|| panic!("no {key} in {line}"));
    v.split('/').next().unwrap().parse().unwrap()
}

fn firmware_features(out: &str) -> Vec<(u64, String)> {
    out.lines()
        .filter(|l| l.starts_with("feature "))
        .map(|l| {
            let get = |k: &str| l.split_whitespace().find_map(|w| w.strip_prefix(k)).unwrap().to_string();
            (get("index=").parse().unwrap(), get("kind="))
        })
        .collect()
}

fn sessions_dir() -> PathBuf {
    firmware_dir().join("target/sessions")
}

#[test]
fn qemu_firmware_announces_the_host_trackers_features() {
    // The session is written even without QEMU, for `cargo run --release` in firmware/.
    let records = lidar_session(&[simulate("curb-up", "sweeps:2", 3), simulate("stairs-up", "up-down", 5)]);
    let path = sessions_dir().join("curb-stairs.vfs");
    write_session(&path, &records);
    let host = host_features(&records);
    assert!(host.len() >= 8, "the session should hold features: {host:?}");
    if !have_qemu() {
        return;
    }
    let out = run_qemu(&path);
    for l in out.lines().filter(|l| !l.starts_with("feature ")) {
        eprintln!("firmware: {l}");
    }
    let fw = firmware_features(&out);
    assert_eq!(fw, host, "the firmware's features differ from the host tracker's");
    assert_eq!(field(&out, "summary", "samples"), records.len() as u64);
    assert_eq!(field(&out, "summary", "features"), host.len() as u64);
    assert_eq!(field(&out, "summary", "faults"), 0);
    assert_eq!(field(&out, "parser", "checksum_errors"), 0);
    // The cues reached the motor: every feature's pattern started, the duty went up.
    assert!(field(&out, "motor", "max_duty") > 0);
    assert!(field(&out, "patterns", "jump_nearer") + field(&out, "patterns", "crease") > 0);
    // Headroom: a 64 MHz Cortex-M4F against a 100 Hz lidar has 640,000 cycles a sample.
    let per = field(&out, "summary", "cycles_per_sample");
    assert!(per > 0, "no cycles counted");
    eprintln!(
        "headroom at 64 MHz / 100 Hz: {:.1}x (mean), instructions per sample {per}",
        640_000.0 / per as f64
    );
}

#[test]
fn qemu_firmware_faults_on_a_silent_or_garbled_uart_and_recovers() {
    // 1 s of frames, 0.4 s of garbage (no header byte), 0.6 s of frames, 0.4 s of silence,
    // 0.5 s of frames.
    let ranges: Vec<RangeSample> =
        (0..400).map(|k| RangeSample::new(k as f64 * 0.01, 1.5 + 0.001 * k as f64)).collect();
    let mut records = Vec::new();
    let mut lcg = 12345u32;
    let mut k = 0usize;
    let mut t_us = 10_000u64;
    let mut frames = |n: usize, t_us: &mut u64, records: &mut Vec<Record>| {
        for _ in 0..n {
            records.push(Record::new(*t_us, CHANNEL_LIDAR, &frame(ranges[k].range_m)));
            k += 1;
            *t_us += 10_000;
        }
    };
    frames(100, &mut t_us, &mut records);
    let last_good_1 = t_us - 10_000;
    for _ in 0..40 {
        let mut g = [0u8; 9];
        for b in &mut g {
            lcg = lcg.wrapping_mul(1_103_515_245).wrapping_add(12345);
            *b = ((lcg >> 16) as u8) & 0x3f; // never 0x59, the header byte
        }
        records.push(Record::new(t_us, CHANNEL_LIDAR, &g));
        t_us += 10_000;
    }
    let recover_1 = t_us;
    frames(60, &mut t_us, &mut records);
    let last_good_2 = t_us - 10_000;
    t_us += 400_000;
    let recover_2 = t_us;
    frames(50, &mut t_us, &mut records);
    let path = sessions_dir().join("faults.vfs");
    write_session(&path, &records);
    if !have_qemu() {
        return;
    }
    let out = run_qemu(&path);
    eprintln!("{out}");
    let times = |prefix: &str| -> Vec<u64> {
        out.lines()
            .filter(|l| l.starts_with(prefix))
            .map(|l| l.split_whitespace().find_map(|w| w.strip_prefix("t_us=")).unwrap().parse().unwrap())
            .collect()
    };
    let faults = times("fault ");
    assert_eq!(faults.len(), 2, "{out}");
    for (f, last) in faults.iter().zip([last_good_1, last_good_2]) {
        let late = f - last;
        assert!(late > 200_000 && late <= 201_000, "fault declared {late} us after the last frame");
    }
    assert_eq!(times("recovered "), [recover_1, recover_2]);
    assert_eq!(field(&out, "summary", "faults"), 2);
    assert_eq!(field(&out, "summary", "samples"), 210);
    assert!(field(&out, "motor", "fault_ticks") > 300);
    assert_eq!(field(&out, "motor", "fault_ticks_not_fault_pattern"), 0, "a stale range cue during a fault");
    assert!(field(&out, "patterns", "fault") >= 2);
}

#[test]
fn qemu_firmware_session_format_round_trips_and_rejects_bad_files() {
    let records = vec![
        Record::new(10, CHANNEL_LIDAR, &frame(Some(1.0))),
        Record::new(10, session::CHANNEL_IMU, &[1, 2, 3]),
        Record::new(20_000, CHANNEL_LIDAR, &[0x59; 255]),
    ];
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("s.vfs");
    write_session(&p, &records);
    let bytes = std::fs::read(&p).unwrap();
    let read_all = |b: &[u8]| -> Result<Vec<Record>, session::SessionError> {
        let mut r = session::Reader::new(b);
        let mut v = Vec::new();
        while let Some(x) = r.next_record()? {
            v.push(x);
        }
        Ok(v)
    };
    assert_eq!(read_all(&bytes).unwrap(), records);
    assert_eq!(read_all(&bytes[..bytes.len() - 1]), Err(session::SessionError::Truncated));
    assert_eq!(read_all(b"VCSESS02"), Err(session::SessionError::BadMagic));
    assert_eq!(read_all(b"VC"), Err(session::SessionError::BadMagic));
    let mut bad = bytes.clone();
    bad[8 + 4] = 7; // unknown channel
    assert_eq!(read_all(&bad), Err(session::SessionError::BadRecord));
    assert_eq!(session::seconds(1_500_000), 1.5);
}

#[test]
fn qemu_firmware_runs_the_pipelines_tracker_for_a_lidar_without_imu() {
    // `vcane run --source tfluna:PORT` with `noise = "const:0.01,0.005"` and every other
    // tracker setting at its default.
    let mut c = vcane_pipeline::Config::default();
    c.tracker.noise = "const:0.01,0.005".into();
    let host = c.tracker(false).unwrap();
    let fw = tuned::tracker(&settings::range_only());
    assert_eq!(host.config(), fw.config());
    assert_eq!(host.model(), fw.model());
}
