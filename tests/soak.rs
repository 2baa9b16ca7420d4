//! The soak test: `vcane run` with a simulated TF-Luna and BNO08x (UART-RVC) at 100 Hz on two
//! pseudo-terminals and two vibration boards on two more, in real time, through a cycle of 30 s
//! that has everything a day out has: frames in bursts of five, garbage on the lidar's line, the
//! lidar stalling, the IMU stalling and sending bad checksums, one board unplugged and plugged
//! in again. It checks that every good frame is processed (none lost, none dropped), that every
//! fault reaches the other board as the fault pattern within 200 ms of its onset and is followed
//! by its recovery, that the process's memory stays flat, that SIGINT ends it within 500 ms with
//! its outputs complete, and that the recording replays exactly.
//!
//! It runs in real time (the serial sources time frames by their arrival: they cannot be fed
//! faster): `VCANE_SOAK_S` seconds, 60 by default; the README's figures are from
//! `VCANE_SOAK_S=3600 cargo test --release --test soak -- --nocapture`.

mod common;

use std::io::Write;
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use common::{Board, T25, pair, pitch_at, point, range_at, rvc_frame};
use serialport::SerialPort;

/// The cycle of events, seconds.
const CYCLE_S: u64 = 30;
/// Ticks (10 ms) into the cycle: bursts of five frames in [BURST_FROM, BURST_TO).
const BURST_FROM: u64 = 200;
const BURST_TO: u64 = 400;
/// 64 bytes of garbage on the lidar's line.
const GARBAGE_AT: u64 = 600;
/// The lidar says nothing for 400 ms.
const LIDAR_STALL: (u64, u64) = (900, 940);
/// The IMU says nothing for 600 ms.
const IMU_STALL: (u64, u64) = (1400, 1460);
/// The IMU's frames have bad checksums for 300 ms.
const IMU_GARBLED: (u64, u64) = (1900, 1930);
/// Board A unplugged, and plugged in again.
const UNPLUG_AT: u64 = 2300;
const REPLUG_AT: u64 = 2600;

/// The resident memory of process `pid`, bytes.
fn rss_bytes(pid: u32) -> u64 {
    let s = std::fs::read_to_string(format!("/proc/{pid}/status")).unwrap_or_default();
    s.lines()
        .find_map(|l| l.strip_prefix("VmRSS:"))
        .and_then(|v| v.trim().trim_end_matches("kB").trim().parse::<u64>().ok())
        .map_or(0, |kb| kb * 1024)
}

/// A fault the test caused: what, and when it began.
struct Onset {
    what: &'static str,
    at: Instant,
}

#[test]
fn soak_an_hour_of_tfluna_and_imu_with_garbage_stalls_bursts_and_a_replugged_board() {
    let seconds: u64 = std::env::var("VCANE_SOAK_S").ok().and_then(|s| s.parse().ok()).unwrap_or(60);
    let dir = tempfile::tempdir().unwrap();
    let (mut lidar, lidar_slave) = pair();
    let (mut imu, imu_slave) = pair();
    let (a_master, a_slave) = pair();
    let (b_master, b_slave) = pair();
    let link = dir.path().join("board-a");
    point(&link, &a_slave.name().unwrap());
    let (rec, feats) = (dir.path().join("s.jsonl"), dir.path().join("f.jsonl"));
    let mut child = Command::new(env!("CARGO_BIN_EXE_vcane"))
        .args(["run", "--source", &format!("tfluna:{}", lidar_slave.name().unwrap())])
        .args(["--imu", &format!("bno08x-rvc:{}", imu_slave.name().unwrap())])
        .args(["--cue", &format!("serial:{}", link.display())])
        .args(["--cue", &format!("serial:{}", b_slave.name().unwrap())])
        .args(["--record", rec.to_str().unwrap(), "--features", feats.to_str().unwrap()])
        .args(["--wait-for-sensor", "--fault-timeout-ms", "100"])
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let stderr = common::collect_lines(child.stderr.take().unwrap());
    let (mut board_a, board_b) = (Some(Board::listen(a_master)), Board::listen(b_master));
    let mut replugged = Vec::new();
    std::thread::sleep(Duration::from_millis(300)); // the ports opened

    let start = Instant::now();
    let ticks = seconds * 100;
    let (mut sent, mut index, mut seed) = (0u64, 0u8, 0x2545_f491_u32);
    let mut pending: Vec<u8> = Vec::new();
    let (mut last_lidar, mut last_imu) = (start, start);
    let mut onsets: Vec<Onset> = Vec::new();
    let mut rss = Vec::new();
    // Gaps of more than 80 ms between the feeder's writes that the test did not mean (the
    // feeder itself held up on a loaded machine): a fault there is the pipeline right.
    let (mut lidar_gaps, mut imu_gaps) = (0u64, 0u64);
    let gap = Duration::from_millis(80);
    for k in 0..ticks {
        let o = k % (CYCLE_S * 100);
        let t = k as f64 * 0.01;
        let pitch = pitch_at(t);
        // The lidar.
        if o == GARBAGE_AT {
            let junk: Vec<u8> = (0..64)
                .map(|_| {
                    seed = seed.wrapping_mul(1_664_525).wrapping_add(1_013_904_223);
                    (seed >> 24) as u8
                })
                .collect();
            pending.extend_from_slice(&junk);
        }
        if o == LIDAR_STALL.0 {
            onsets.push(Onset { what: "lidar stall", at: last_lidar + Duration::from_millis(10) });
        }
        if !(LIDAR_STALL.0..LIDAR_STALL.1).contains(&o) {
            let d = (range_at(pitch) * 100.0).round() as u16;
            pending.extend_from_slice(&vcane_core::wire::encode(d, 800, T25));
            sent += 1;
        }
        if !(BURST_FROM..BURST_TO).contains(&o) || o % 5 == 4 {
            lidar.write_all(&pending).unwrap();
            lidar.flush().unwrap();
            pending.clear();
            let now = Instant::now();
            if now - last_lidar > gap && k > 0 && o != LIDAR_STALL.1 {
                lidar_gaps += 1;
            }
            last_lidar = now;
        }
        // The IMU.
        if o == IMU_STALL.0 {
            onsets.push(Onset { what: "IMU stall", at: last_imu + Duration::from_millis(10) });
        }
        if o == IMU_GARBLED.0 {
            onsets.push(Onset { what: "IMU garbled", at: Instant::now() });
        }
        if !(IMU_STALL.0..IMU_STALL.1).contains(&o) {
            let mut f = rvc_frame(index, pitch);
            if (IMU_GARBLED.0..IMU_GARBLED.1).contains(&o) {
                f[18] = f[18].wrapping_add(1 + (k % 7) as u8); // a bad checksum
            }
            imu.write_all(&f).unwrap();
            imu.flush().unwrap();
            let now = Instant::now();
            if now - last_imu > gap && k > 0 && o != IMU_STALL.1 {
                imu_gaps += 1;
            }
            last_imu = now;
        }
        index = index.wrapping_add(1);
        // Board A's cable.
        if o == UNPLUG_AT
            && let Some(b) = board_a.take()
        {
            point(&link, &dir.path().join("nothing").display().to_string());
            b.close.store(true, std::sync::atomic::Ordering::Relaxed);
            onsets.push(Onset { what: "board unplugged", at: Instant::now() });
        }
        if o == REPLUG_AT {
            let (m, s) = pair();
            point(&link, &s.name().unwrap());
            board_a = Some(Board::listen(m));
            replugged.push(s); // kept open until the end
        }
        if k == ticks / 4 || k + 1 == ticks || k % 6000 == 0 {
            rss.push((k, rss_bytes(child.id())));
        }
        let next = start + Duration::from_millis(10 * (k + 1));
        if let Some(wait) = next.checked_duration_since(Instant::now()) {
            std::thread::sleep(wait);
        }
    }
    lidar.write_all(&pending).unwrap();
    let fed_s = start.elapsed().as_secs_f64();
    std::thread::sleep(Duration::from_millis(300));
    let stop = Instant::now();
    let pid = child.id().to_string();
    Command::new("kill").args(["-INT", &pid]).status().unwrap();
    let status = child.wait().unwrap();
    let shutdown = stop.elapsed();
    let mut stdout = String::new();
    std::io::Read::read_to_string(child.stdout.as_mut().unwrap(), &mut stdout).unwrap();
    std::thread::sleep(Duration::from_millis(100));
    let err: String = stderr.lock().unwrap().iter().map(|(_, l)| format!("{l}\n")).collect();
    let replugs = replugged.len() as u64;
    drop((lidar_slave, imu_slave, a_slave, b_slave, replugged));
    let mut fails: Vec<String> = Vec::new();
    let mut check = |ok: bool, what: String| {
        if !ok {
            fails.push(what);
        }
    };
    check(status.success(), format!("exit {status:?}"));

    // Every good frame processed: as many samples recorded as frames sent, none dropped.
    let text = std::fs::read_to_string(&rec).unwrap();
    let recs: Vec<serde_json::Value> = text.lines().map(|l| serde_json::from_str(l).unwrap()).collect();
    let samples = recs.iter().filter(|r| r["rec"] == "sample").count() as u64;
    let dropped: u64 = err
        .lines()
        .find_map(|l| l.split(" samples processed, ").nth(1)?.split(' ').next()?.parse().ok())
        .unwrap_or(u64::MAX);
    check(samples == sent, format!("{sent} frames sent, {samples} samples processed"));
    check(dropped == 0, format!("{dropped} samples dropped"));
    check(recs.last().is_some_and(|r| r["rec"] == "end"), "the session's end record".into());
    check(feats.exists(), "the features file".into());

    // Every fault the test caused is on the other board as the fault pattern within 200 ms.
    let lines_b = board_b.lines.lock().unwrap().clone();
    let fault_cues: Vec<Instant> =
        lines_b.iter().filter(|(_, l)| l == "P fault").map(|(at, _)| *at).collect();
    let mut worst = Duration::ZERO;
    for on in &onsets {
        let cue = fault_cues.iter().find(|&&at| at >= on.at).copied();
        let late = cue.map(|at| at - on.at).unwrap_or(Duration::MAX);
        check(
            late <= Duration::from_millis(200),
            format!("{} at {:?}: cued {late:?} after", on.what, on.at - start),
        );
        worst = worst.max(late);
    }
    // And only those: one lidar fault per stall (and the last, at the end of the feed), two IMU
    // faults and one board fault per cycle, each with its recovery.
    let faults = |sensor: &dyn Fn(&serde_json::Value) -> bool, rec: &str| {
        recs.iter().filter(|r| r["rec"] == rec && sensor(&r["sensor"])).count() as u64
    };
    let lidar_f = faults(&|s| s.is_null(), "fault");
    let imu_f = faults(&|s| s == "imu", "fault");
    let sink_f = faults(&|s| s.as_str().is_some_and(|s| s.starts_with("sink:")), "fault");
    let stalls = onsets.iter().filter(|o| o.what == "lidar stall").count() as u64;
    let imu_onsets = onsets.iter().filter(|o| o.what.starts_with("IMU")).count() as u64;
    let unplugs = onsets.iter().filter(|o| o.what == "board unplugged").count() as u64;
    check(
        (stalls + 1..=stalls + 1 + lidar_gaps).contains(&lidar_f),
        format!("{lidar_f} lidar faults for {stalls} stalls, the end and {lidar_gaps} gaps of the feeder"),
    );
    check(
        (imu_onsets..=imu_onsets + imu_gaps).contains(&imu_f),
        format!("{imu_f} IMU faults for {imu_onsets} caused and {imu_gaps} gaps of the feeder"),
    );
    check(sink_f == unplugs, format!("{sink_f} board faults for {unplugs} unplugs"));
    let lidar_r = faults(&|s| s.is_null(), "recovered");
    let imu_r = faults(&|s| s == "imu", "recovered");
    let sink_r = faults(&|s| s.as_str().is_some_and(|s| s.starts_with("sink:")), "recovered");
    check(lidar_r + 1 == lidar_f, format!("{lidar_r} lidar recoveries for {lidar_f} faults"));
    check(imu_r == imu_f, format!("{imu_r} IMU recoveries for {imu_f} faults"));
    check(sink_r == replugs, format!("{sink_r} board recoveries for {replugs} replugs"));

    // Memory flat: from a quarter of the run to its end.
    let quarter = rss.iter().find(|(k, _)| *k == ticks / 4).map_or(0, |r| r.1);
    let last = rss.last().map_or(0, |r| r.1);
    let growth = last as i64 - quarter as i64;
    check(quarter > 0 && growth < 1 << 20, format!("resident memory {rss:?}"));

    // SIGINT: all done within 500 ms, and the recording replays exactly.
    check(shutdown < Duration::from_millis(500), format!("shutdown took {shutdown:?}"));
    let o =
        Command::new(env!("CARGO_BIN_EXE_vcane")).args(["replay", rec.to_str().unwrap()]).output().unwrap();
    let out = String::from_utf8_lossy(&o.stdout);
    let replayed = o.status.success() && out.contains("reproduced exactly");
    check(replayed, format!("replay: {out}{}", String::from_utf8_lossy(&o.stderr)));
    println!(
        "soak: {fed_s:.0} s fed, {sent} frames sent, {samples} processed, {dropped} dropped; {} faults caused \
         ({stalls} lidar stalls, {imu_onsets} IMU, {unplugs} unplugs), worst fault cue {:.0} ms after its onset; \
         faults recorded: lidar {lidar_f}, IMU {imu_f}, boards {sink_f} (feeder's own gaps over 80 ms: lidar {lidar_gaps}, IMU {imu_gaps}); \
         resident memory {:.1} MB at a quarter, {:+.1} kB at the end; SIGINT to exit {:.0} ms; replayed exactly: {replayed}\n\
         resident memory (tick, bytes): {rss:?}",
        onsets.len(),
        worst.as_secs_f64() * 1e3,
        quarter as f64 / 1e6,
        growth as f64 / 1e3,
        shutdown.as_secs_f64() * 1e3
    );
    assert!(fails.is_empty(), "{}\n\nvcane's stderr:\n{err}", fails.join("\n"));
}
