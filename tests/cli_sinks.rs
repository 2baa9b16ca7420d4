//! `vcane run` with cue sinks that fail: a vibration board whose port goes away mid-run (a real
//! pseudo-terminal, reached through a symlink that the test points at a new pseudo-terminal to
//! bring the board back), and a WAV in a folder that does not exist.

use std::io::Write;
use std::process::{Command, Stdio};
use std::sync::Mutex;
use std::sync::atomic::Ordering;
use std::time::{Duration, Instant};

mod common;

use common::{Board, T25, collect_lines, first_line, pair, point};
use serialport::SerialPort;
use vcane_core::wire::encode;

/// One test at a time: a vcane started while another test's pair is being made would inherit it.
static SERIAL: Mutex<()> = Mutex::new(());

#[test]
fn a_vibration_board_that_goes_away_is_told_at_once_and_reopened() {
    let _one = SERIAL.lock().unwrap_or_else(|e| e.into_inner());
    let dir = tempfile::tempdir().unwrap();
    let (mut lidar, lidar_slave) = pair();
    let (board_master, board_slave) = pair();
    let (other_master, other_slave) = pair();
    let link = dir.path().join("board");
    point(&link, &board_slave.name().unwrap());
    let rec = dir.path().join("s.jsonl");
    let mut child = Command::new(env!("CARGO_BIN_EXE_vcane"))
        .args(["run", "--source", &format!("tfluna:{}", lidar_slave.name().unwrap())])
        .args(["--cue", &format!("serial:{}", link.display())])
        .args(["--cue", &format!("serial:{}", other_slave.name().unwrap())])
        .args(["--record", rec.to_str().unwrap(), "--wait-for-sensor", "--duration-s", "3.0"])
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let lines = collect_lines(child.stderr.take().unwrap());
    let (board, other) = (Board::listen(board_master), Board::listen(other_master));
    std::thread::sleep(Duration::from_millis(150));
    let start = Instant::now();
    let (mut closed_at, mut reopened_at, mut new_board) = (None, None, None);
    for i in 0..340u64 {
        let d = if (i / 50) % 2 == 0 { 150 } else { 90 }; // a wall, nearer, farther, ...
        lidar.write_all(&encode(d, 800, T25)).unwrap();
        lidar.flush().unwrap();
        if i == 100 {
            // The board's cable pulled: its pty is closed, its path leads nowhere.
            point(&link, &dir.path().join("nothing").display().to_string());
            board.close.store(true, Ordering::Relaxed);
            closed_at = Some(Instant::now());
        }
        if i == 200 {
            // Plugged in again (a new pty behind the same path).
            let (m, s) = pair();
            point(&link, &s.name().unwrap());
            new_board = Some((Board::listen(m), s));
            reopened_at = Some(Instant::now());
        }
        std::thread::sleep(Duration::from_millis(10 * (i + 1)).saturating_sub(start.elapsed()));
    }
    let status = child.wait().unwrap();
    std::thread::sleep(Duration::from_millis(100)); // the last stderr lines
    let lines = lines.lock().unwrap().clone();
    let all: String = lines.iter().map(|(_, l)| format!("{l}\n")).collect();
    assert!(status.success(), "a board that came back: the run ends well\n{all}");
    let name = format!("cue sink serial:{}", link.display());
    let (failed_at, failed) = first_line(&lines, &format!("{name} failed")).expect(&all);
    let told_after = failed_at - closed_at.unwrap();
    eprintln!("sink fault told {told_after:?} after the board's pty closed: {failed}");
    assert!(told_after < Duration::from_millis(400), "{told_after:?}\n{all}");
    assert!(failed.contains("cannot write to the vibration board"), "{failed}");
    let (back_at, _) = first_line(&lines, &format!("{name} is back")).expect(&all);
    let back_after = back_at - reopened_at.unwrap();
    eprintln!("sink back {back_after:?} after the new pty appeared");
    assert!(back_after < Duration::from_millis(1000), "{back_after:?}\n{all}");
    // The new board was greeted and fed; the other board played the fault cue.
    let (new_board, _keep) = new_board.unwrap();
    assert!(
        new_board.text().contains("VCANE 1") && new_board.text().contains("\nH "),
        "{}",
        new_board.text()
    );
    assert!(other.text().contains("P fault"), "the other board played the fault cue");
    drop(other_slave);
    // The session says so, and replays.
    let text = std::fs::read_to_string(&rec).unwrap();
    let sensor = format!("\"sensor\":\"sink:serial:{}\"", link.display());
    let fault = text.lines().position(|l| l.contains("\"rec\":\"fault\"") && l.contains(&sensor));
    let back = text.lines().position(|l| l.contains("\"rec\":\"recovered\"") && l.contains(&sensor));
    let (fault, back) = (fault.expect(&text), back.expect(&text));
    assert!(fault < back);
    assert!(
        text.lines().nth(fault + 1).unwrap().contains("\"event\":\"fault\""),
        "the fault cue is recorded"
    );
    let before = text.lines().take(fault).filter(|l| l.contains("\"rec\":\"sample\"")).count();
    assert!((80..=150).contains(&before), "the fault comes at the time it happened: after {before} samples");
    let o =
        Command::new(env!("CARGO_BIN_EXE_vcane")).args(["replay", rec.to_str().unwrap()]).output().unwrap();
    let out = String::from_utf8_lossy(&o.stdout);
    assert!(
        o.status.success() && out.contains("reproduced exactly"),
        "{out}{}",
        String::from_utf8_lossy(&o.stderr)
    );
}

#[test]
fn a_vibration_board_that_never_comes_back_fails_the_run_at_the_end() {
    let _one = SERIAL.lock().unwrap_or_else(|e| e.into_inner());
    let (mut lidar, lidar_slave) = pair();
    let (board_master, board_slave) = pair();
    let board_path = board_slave.name().unwrap();
    let mut child = Command::new(env!("CARGO_BIN_EXE_vcane"))
        .args(["run", "--source", &format!("tfluna:{}", lidar_slave.name().unwrap())])
        .args(["--cue", &format!("serial:{board_path}"), "--wait-for-sensor", "--duration-s", "1.0"])
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let lines = collect_lines(child.stderr.take().unwrap());
    let board = Board::listen(board_master);
    std::thread::sleep(Duration::from_millis(150));
    for i in 0..120 {
        lidar.write_all(&encode(150, 800, T25)).unwrap();
        if i == 30 {
            board.close.store(true, Ordering::Relaxed);
        }
        std::thread::sleep(Duration::from_millis(10));
    }
    drop(board_slave);
    let status = child.wait().unwrap();
    std::thread::sleep(Duration::from_millis(100));
    let all: String = lines.lock().unwrap().iter().map(|(_, l)| format!("{l}\n")).collect();
    assert!(!status.success(), "{all}");
    assert!(all.contains(&format!("cue sink serial:{board_path} failed")), "{all}");
    assert!(all.contains("did not come back"), "{all}");
}

#[test]
fn a_wav_in_a_missing_folder_fails_before_the_run() {
    let _one = SERIAL.lock().unwrap_or_else(|e| e.into_inner());
    let dir = tempfile::tempdir().unwrap();
    let wav = dir.path().join("no-such-folder").join("cues.wav");
    let started = Instant::now();
    let o = Command::new(env!("CARGO_BIN_EXE_vcane"))
        .args(["run", "--source", "sim:curb-down", "--cue", &format!("wav:{}", wav.display())])
        .args(["--cue", "none"])
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(!o.status.success(), "{err}");
    assert!(err.contains(&wav.display().to_string()) && err.contains("does not exist"), "{err}");
    assert!(!err.contains("samples processed") && !err.contains("noise model"), "nothing ran: {err}");
    assert!(started.elapsed() < Duration::from_secs(5));
    assert!(!wav.with_extension("wav.partial").exists());
}
