//! The firmware (`firmware/`, a Cortex-M4F build) in QEMU's MPS2-AN386 against the host: a
//! simulated lidar session is encoded as the TF-Luna's UART bytes with their arrival times, the
//! firmware plays it back through semihosting, and it must announce exactly the features
//! (index and kind) the host's tuned tracker finds in the same session. A second session garbles
//! and then silences the UART: the firmware must play the fault pattern, never a stale range,
//! and recover.
//!
//! With a BNO08x (UART-RVC frames on the second channel), the firmware joins the pitch to each
//! lidar sample and tracks with the known-angle model; the host's answer is the pipeline's own
//! processing stage (`vcane_pipeline::process_offline`, which switches trackers at the IMU's
//! faults as `vcane run` does) fed the samples as the firmware's join (`firmware/src/imu.rs`,
//! included here and checked against `vcane_pipeline::imu`) pairs them. A session whose IMU
//! stalls and later garbles must give the IMU fault, range-only tracking without any pitch
//! meanwhile, and the recovery.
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
#[path = "../firmware/src/imu.rs"]
mod imu;
#[allow(dead_code)]
#[path = "../firmware/src/session.rs"]
mod session;
#[allow(dead_code)]
#[path = "../firmware/src/settings.rs"]
mod settings;

use session::{CHANNEL_IMU, CHANNEL_LIDAR, Record};
use vcane_core::wire::bno08x;
use vcane_io::session::Record as SessionRecord;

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

/// Write a session file (`imu`: the device has an IMU).
fn write_session(path: &Path, imu: bool, records: &[Record]) {
    let mut bytes = session::header(imu).to_vec();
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
    simulate_with(scene, trajectory, seed, PitchNoise::default())
}

/// As [`simulate`], with the pitch read as `pitch` says.
fn simulate_with(scene: &str, trajectory: &str, seed: u64, pitch: PitchNoise) -> Vec<RangeSample> {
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
        pitch,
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
    write_session(&path, false, &records);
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
    assert_eq!((field(&out, "imu ", "fitted"), field(&out, "imu ", "with_pitch")), (0, 0));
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
    write_session(&path, false, &records);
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
    let read_all = |b: &[u8]| -> Result<(bool, Vec<Record>), session::SessionError> {
        let mut r = session::Reader::new(b);
        let mut v = Vec::new();
        while let Some(x) = r.next_record()? {
            v.push(x);
        }
        Ok((r.imu_fitted(), v))
    };
    for imu in [false, true] {
        write_session(&p, imu, &records);
        let bytes = std::fs::read(&p).unwrap();
        assert_eq!(read_all(&bytes).unwrap(), (imu, records.clone()));
        assert_eq!(read_all(&bytes[..bytes.len() - 1]), Err(session::SessionError::Truncated));
        let mut bad = bytes.clone();
        bad[9 + 4] = 7; // unknown channel
        assert_eq!(read_all(&bad), Err(session::SessionError::BadRecord));
        // The first version (no flags byte) is a device without IMU.
        let mut v1 = session::MAGIC_V1.to_vec();
        v1.extend_from_slice(&bytes[9..]);
        assert_eq!(read_all(&v1).unwrap(), (false, records.clone()));
    }
    assert_eq!(read_all(b"VCSESS02"), Err(session::SessionError::BadMagic), "no flags byte");
    assert_eq!(read_all(b"VCSESS02\x02"), Err(session::SessionError::BadMagic), "unknown flag");
    assert_eq!(read_all(b"VCSESS03\x00"), Err(session::SessionError::BadMagic));
    assert_eq!(read_all(b"VC"), Err(session::SessionError::BadMagic));
    assert_eq!(read_all(b"VCSESS02\x01").unwrap(), (true, vec![]));
    assert_eq!(session::seconds(1_500_000), 1.5);
}

#[test]
fn qemu_firmware_runs_the_pipelines_tracker_for_a_lidar_without_imu() {
    // `vcane run --source tfluna:PORT` with `noise = "const:0.01,0.005"` and every other
    // tracker setting at its default.
    let mut c = vcane_pipeline::Config::default();
    c.tracker.noise = "const:0.01,0.005".into();
    let host = c.tracker(false, false).unwrap();
    let fw = tuned::tracker(&settings::range_only());
    assert_eq!(host.config(), fw.config());
    assert_eq!(host.model(), fw.model());
}

/// Time of the IMU's frames after the lidar's (the two UARTs are not in step), microseconds.
const IMU_LAG_US: u64 = 4_000;

/// A BNO08x UART-RVC frame for a pitch, the device still (gravity along the IMU's up).
fn imu_frame(index: u8, pitch_rad: f64) -> [u8; bno08x::FRAME_LEN] {
    let p = pitch_rad.to_degrees();
    let (s, c) = pitch_rad.sin_cos();
    let g = |x: f64| (1000.0 * x).round() as i16;
    bno08x::encode(index, [1234, (100.0 * p).round() as i16, -50], [g(s), 0, g(c)])
}

/// The lidar's frames of simulated pivots (as [`lidar_session`]) with the IMU's frames of their
/// pitch, [`IMU_LAG_US`] after each lidar frame (the pitch interpolated to that time), except
/// where `imu_at(sample)` says otherwise: `Some(true)` a good frame, `Some(false)` a frame
/// with a bad checksum, `None` none.
fn imu_session(parts: &[Vec<RangeSample>], imu_at: impl Fn(usize) -> Option<bool>) -> Vec<Record> {
    let mut out = Vec::new();
    let mut t_us = 10_000u64;
    let mut k = 0usize;
    let mut index = 0u8;
    for part in parts {
        for (i, s) in part.iter().enumerate() {
            out.push(Record::new(t_us, CHANNEL_LIDAR, &frame(s.range_m)));
            let p0 = s.pitch_rad.unwrap();
            let p1 = part.get(i + 1).and_then(|n| n.pitch_rad).unwrap_or(p0);
            let pitch = p0 + (p1 - p0) * IMU_LAG_US as f64 / 10_000.0;
            if let Some(good) = imu_at(k) {
                let mut f = imu_frame(index, pitch);
                if !good {
                    f[18] = f[18].wrapping_add(1);
                }
                out.push(Record::new(t_us + IMU_LAG_US, CHANNEL_IMU, &f));
            }
            index = index.wrapping_add(1);
            k += 1;
            t_us += 10_000;
        }
    }
    out
}

/// What the firmware's join makes of a session, as the pipeline's session records: the samples
/// with their pitch, the IMU's faults and recoveries (fed in the firmware's order: every record
/// in turn, the waiting samples let go before each record, after each IMU frame and each lidar
/// reading, and all of them at the end).
fn joined(records: &[Record], fitted: bool) -> Vec<SessionRecord> {
    let mut join = imu::ImuJoin::new(fitted, settings::IMU_MOUNT);
    let mut lidar = BenewakeParser::new(LidarModel::TfLuna);
    let mut out = Vec::new();
    let emit = |j: imu::Joined, out: &mut Vec<SessionRecord>| {
        let imu = Some("imu".to_string());
        match j.event {
            Some(imu::ImuEvent::Fault { t_s, trouble }) => {
                out.push(SessionRecord::Fault { t_s, message: trouble.name().into(), sensor: imu })
            }
            Some(imu::ImuEvent::Recovered { t_s }) => out.push(SessionRecord::Recovered { t_s, sensor: imu }),
            None => {}
        }
        let s = j.sample;
        out.push(SessionRecord::Sample {
            t_s: s.t_s,
            range_m: s.range_m,
            pitch_rad: s.pitch_rad,
            accel_m_s2: s.accel_m_s2,
        });
    };
    for r in records {
        let t = session::seconds(r.t_us);
        while let Some(j) = join.release(t) {
            emit(j, &mut out);
        }
        for &b in r.bytes() {
            if r.channel == CHANNEL_IMU {
                if join.push_byte(b, t) == Some(imu::Frame::Good) {
                    while let Some(j) = join.release(t) {
                        emit(j, &mut out);
                    }
                }
            } else if let Some(reading) = lidar.push(b) {
                if let Some(j) = join.push_sample(t, reading.range_m) {
                    emit(j, &mut out);
                }
                while let Some(j) = join.release(t) {
                    emit(j, &mut out);
                }
            }
        }
    }
    while let Some(j) = join.flush() {
        emit(j, &mut out);
    }
    out
}

/// The pipeline's configuration for `vcane run --source tfluna:PORT --imu bno08x-rvc:PORT`
/// with the TF-Luna's measured noise.
fn pipeline_config() -> vcane_pipeline::Config {
    let mut c = vcane_pipeline::Config::default();
    c.tracker.noise = "const:0.01,0.005".into();
    c
}

/// The host's features for a session with an IMU: the joined samples through the pipeline's
/// processing stage; `(index over all samples, kind)`.
fn host_features_with_imu(joined: &[SessionRecord]) -> Vec<(u64, String)> {
    // The firmware runs the known-angle tracker (the pitch-and-acceleration bank costs about
    // nine times as much), so the host is asked for it, not for `auto`'s choice with an IMU.
    let (features, _, _) = vcane_pipeline::process_offline(&pipeline_config(), true, false, joined).unwrap();
    let times: Vec<f64> = joined
        .iter()
        .filter_map(|r| match r {
            SessionRecord::Sample { t_s, .. } => Some(*t_s),
            _ => None,
        })
        .collect();
    features
        .iter()
        .map(|f| {
            let i = times.iter().position(|&t| t == f.t_s).expect("a feature's sample");
            (i as u64, f.kind.name().to_string())
        })
        .collect()
}

fn pitched(joined: &[SessionRecord]) -> u64 {
    joined.iter().filter(|r| matches!(r, SessionRecord::Sample { pitch_rad: Some(_), .. })).count() as u64
}

/// `(kind, t_s)` of the IMU's faults and recoveries among the joined records.
fn imu_events(joined: &[SessionRecord]) -> Vec<(&'static str, f64)> {
    joined
        .iter()
        .filter_map(|r| match r {
            SessionRecord::Fault { t_s, .. } => Some(("fault", *t_s)),
            SessionRecord::Recovered { t_s, .. } => Some(("recovered", *t_s)),
            _ => None,
        })
        .collect()
}

/// `(kind, t_s)` of the firmware's `imu_fault` / `imu_recovered` lines.
fn firmware_imu_events(out: &str) -> Vec<(&'static str, f64)> {
    out.lines()
        .filter_map(|l| {
            let kind = if l.starts_with("imu_fault ") {
                "fault"
            } else if l.starts_with("imu_recovered ") {
                "recovered"
            } else {
                return None;
            };
            let t = l.split_whitespace().find_map(|w| w.strip_prefix("t_s=")).unwrap();
            Some((kind, t.parse().unwrap()))
        })
        .collect()
}

fn pitch_noise() -> PitchNoise {
    PitchNoise { sigma_rad: 0.0005, ..PitchNoise::default() }
}

#[test]
fn qemu_firmware_with_the_imu_announces_the_pipelines_features() {
    let parts = [
        simulate_with("curb-up", "sweeps:2", 3, pitch_noise()),
        simulate_with("stairs-up", "up-down", 5, pitch_noise()),
    ];
    let records = imu_session(&parts, |_| Some(true));
    let path = sessions_dir().join("curb-stairs-imu.vfs");
    write_session(&path, true, &records);
    let joined = joined(&records, true);
    let n = parts.iter().map(Vec::len).sum::<usize>() as u64;
    assert_eq!(imu_events(&joined), [], "a steady IMU is never in a fault");
    // Every sample has the IMU's pitch but the first (it comes before the IMU's first frame and,
    // as in the pipeline, waits only for an IMU that is already talking).
    let no_pitch: Vec<usize> = joined
        .iter()
        .filter(|r| matches!(r, SessionRecord::Sample { .. }))
        .enumerate()
        .filter(|(_, r)| matches!(r, SessionRecord::Sample { pitch_rad: None, .. }))
        .map(|(i, _)| i)
        .collect();
    assert_eq!(no_pitch, [0], "samples without the IMU's pitch");
    let host = host_features_with_imu(&joined);
    assert!(host.len() >= 8, "the session should hold features: {host:?}");
    // The known-angle tracker sees these edges: not the range-only one's answer.
    let range_only = host_features(&records);
    assert_ne!(host, range_only, "the pitch made no difference");
    if !have_qemu() {
        return;
    }
    let out = run_qemu(&path);
    for l in out.lines().filter(|l| !l.starts_with("feature ")) {
        eprintln!("firmware: {l}");
    }
    assert_eq!(firmware_features(&out), host, "the firmware's features differ from the pipeline's");
    assert_eq!(field(&out, "summary", "samples"), n);
    assert_eq!(field(&out, "summary", "faults"), 0);
    assert_eq!(field(&out, "imu ", "fitted"), 1);
    assert_eq!(field(&out, "imu ", "frames"), n);
    assert_eq!(field(&out, "imu ", "faults"), 0);
    assert_eq!(field(&out, "imu ", "with_pitch"), n - 1);
    assert_eq!(field(&out, "imu ", "checksum_errors"), 0);
    assert_eq!(field(&out, "imu ", "lost"), 0);
    let per = field(&out, "summary", "cycles_per_sample");
    let per_frame = field(&out, "imu ", "cycles_per_frame");
    assert!(per > 0 && per_frame > 0, "no cycles counted");
    eprintln!(
        "with the IMU: instructions per sample {per} (max {}), per IMU frame {per_frame} (max {}); headroom at 64 MHz / 100 Hz: {:.1}x (mean, sample and frame)",
        field(&out, "summary", "max_cycles_per_sample"),
        field(&out, "imu ", "max_cycles_per_frame"),
        640_000.0 / (per + per_frame) as f64
    );
}

#[test]
fn qemu_firmware_falls_back_to_range_only_when_the_imu_stalls_or_garbles() {
    // curb-up sweeps: the IMU goes silent for 0.4 s from sample 300, sends frames with bad
    // checksums for 0.3 s from sample 900, and is fine otherwise.
    let parts = [simulate_with("curb-up", "sweeps:2", 3, pitch_noise())];
    let n = parts[0].len();
    assert!(n > 1300, "{n} samples");
    let imu_at = |k: usize| match k {
        300..340 => None,
        900..930 => Some(false),
        _ => Some(true),
    };
    let records = imu_session(&parts, imu_at);
    let path = sessions_dir().join("imu-faults.vfs");
    write_session(&path, true, &records);
    let joined = joined(&records, true);
    let events = imu_events(&joined);
    // The stall: declared at the first sample more than STALL_S after the last frame (that of
    // sample 299, 4 ms after it), never with a pitch meanwhile; back RECOVER_FRAMES frames after
    // they resume; the same for the garbage, declared at the second rejected frame.
    let t = |k: usize| 0.01 + 0.01 * k as f64;
    assert_eq!(events.len(), 4, "{events:?}");
    assert_eq!(events[0].0, "fault");
    assert!((events[0].1 - t(299) - 0.004 - imu::STALL_S).abs() <= 0.0101, "{events:?}");
    assert_eq!(events[1].0, "recovered");
    assert!((events[1].1 - t(340 + imu::RECOVER_FRAMES - 1)).abs() <= 0.0101, "{events:?}");
    assert_eq!(events[2].0, "fault");
    // Sample 900 waits WAIT_S for a good frame and meanwhile two rejected ones arrive.
    assert!(events[2].1 >= t(900) - 1e-9 && events[2].1 <= t(902) + 1e-9, "{events:?}");
    assert_eq!(events[3].0, "recovered");
    let mut in_fault = false;
    for r in &joined {
        match r {
            SessionRecord::Fault { .. } => in_fault = true,
            SessionRecord::Recovered { .. } => in_fault = false,
            SessionRecord::Sample { pitch_rad, .. } => {
                assert!(!(in_fault && pitch_rad.is_some()), "a stale pitch")
            }
            _ => {}
        }
    }
    let host = host_features_with_imu(&joined);
    if !have_qemu() {
        return;
    }
    let out = run_qemu(&path);
    eprintln!("{}", out.lines().filter(|l| !l.starts_with("feature ")).collect::<Vec<_>>().join("\n"));
    assert_eq!(firmware_imu_events(&out), events);
    assert_eq!(firmware_features(&out), host, "the firmware's features differ from the pipeline's");
    assert_eq!(field(&out, "summary", "samples"), n as u64);
    assert_eq!(field(&out, "imu ", "faults"), 2);
    assert_eq!(field(&out, "imu ", "recoveries"), 2);
    assert_eq!(field(&out, "imu ", "checksum_errors"), 30);
    assert_eq!(field(&out, "imu ", "pitch_in_imu_fault"), 0, "a stale pitch during an IMU fault");
    assert_eq!(field(&out, "imu ", "with_pitch"), pitched(&joined));
    assert!(field(&out, "imu ", "with_pitch") < n as u64 - 60);
    // Each IMU fault played the fault pattern; the lidar itself never faulted.
    assert!(field(&out, "patterns", "fault") >= 2);
    assert_eq!(field(&out, "summary", "faults"), 0);
}

#[test]
fn qemu_firmware_with_an_imu_that_never_speaks_tracks_range_only() {
    // A device built with the IMU whose UART stays silent: a fault half a second after boot,
    // then exactly the range-only tracker (a new track from there).
    let parts = [simulate("stairs-up", "up-down", 5)];
    let records = lidar_session(&parts);
    let joined = joined(&records, true);
    let events = imu_events(&joined);
    assert_eq!(events.len(), 1);
    assert!(events[0].1 > imu::FIRST_FRAME_S && events[0].1 <= imu::FIRST_FRAME_S + 0.0101, "{events:?}");
    assert_eq!(pitched(&joined), 0);
    let path = sessions_dir().join("imu-silent.vfs");
    write_session(&path, true, &records);
    let host = host_features_with_imu(&joined);
    assert!(!host.is_empty());
    if !have_qemu() {
        return;
    }
    let out = run_qemu(&path);
    assert_eq!(firmware_imu_events(&out), events);
    assert_eq!(firmware_features(&out), host);
    assert!(out.contains("imu_fault t_s=0.51") && out.contains("trouble=never_started"), "{out}");
}

#[test]
fn qemu_firmware_joins_the_imu_as_the_pipeline_does() {
    use vcane_pipeline::imu as p;
    assert_eq!(
        (imu::STALL_S, imu::FIRST_FRAME_S, imu::GARBLED_WINDOW_S, imu::HOLD_S, imu::WAIT_S),
        (p::STALL_S, p::FIRST_FRAME_S, p::GARBLED_WINDOW_S, p::HOLD_S, p::WAIT_S)
    );
    assert_eq!((imu::GARBLED_FRAMES, imu::RECOVER_FRAMES), (p::GARBLED_FRAMES, p::RECOVER_FRAMES));
    assert_eq!((imu::RvcClock::GAIN, imu::RvcClock::RESET_S), (p::RvcClock::GAIN, p::RvcClock::RESET_S));
    assert_eq!(settings::IMU_MOUNT, p::parse_mount("").unwrap(), "the pipeline's default --imu-mount");
    // The clocks agree to the bit on jittery, bursty, gappy arrivals with lost frames.
    let (mut a, mut b) = (imu::RvcClock::new(bno08x::RATE_HZ), p::RvcClock::new(bno08x::RATE_HZ));
    let mut lcg = 7u64;
    let (mut t, mut index) = (0.0f64, 0u8);
    for _ in 0..5000 {
        lcg = lcg.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
        let r = (lcg >> 33) as u32;
        t += match r % 50 {
            0 => 0.0,
            1 => 0.4,
            _ => 0.01 + (r % 7) as f64 * 0.001,
        };
        index = index.wrapping_add(1 + r.is_multiple_of(23) as u8);
        assert_eq!(a.stamp(index, t).to_bits(), b.stamp(index, t).to_bits());
    }
    // With the IMU, `vcane run` (model auto) runs the known-angle tracker.
    let host = pipeline_config().tracker(true, false).unwrap();
    let fw = tuned::tracker(&settings::with_imu());
    assert_eq!(host.config(), fw.config());
    assert_eq!(host.model(), fw.model());
    // A device without IMU: samples pass at once, without pitch, never a fault.
    let mut j = imu::ImuJoin::new(false, settings::IMU_MOUNT);
    assert!(j.push_sample(1.0, Some(2.0)).is_none());
    let r = j.release(1.0).unwrap();
    assert_eq!((r.event, r.sample.pitch_rad), (None, None));
    assert_eq!(j.release(100.0), None);
}
