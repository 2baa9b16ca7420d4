//! How far one reading of the optical centre's vertical acceleration is from its mean over the
//! camera frame that ends at it, on the real hand-imu traces (each trace's bob and wobble, the
//! sensor 13 cm ahead of the wrist, 30 Hz frames over 20 s): why a range sample carries the mean
//! (`vcane_core::RangeSample::accel_m_s2`).
//! `cargo run --release -p vcane-eval --example accdiag`.

use vcane_sim::Gait;

fn main() {
    let Some(traces) = vcane_eval::suite::traces().expect("traces") else {
        eprintln!("accdiag: no hand-imu traces (../shared/data/hand-imu): nothing to measure");
        return;
    };
    const LEVER_M: f64 = 0.13;
    const FRAME_HZ: f64 = 30.0;
    const H: f64 = 0.002;
    for t in traces {
        let g = Gait::Trace { trace: t.clone(), start_s: 0.0 };
        let height = |s: f64| {
            let o = g.offset(s);
            o.up_m + LEVER_M * o.pitch_rad.sin()
        };
        let speed = |s: f64| (height(s + H) - height(s - H)) / (2.0 * H);
        let reading = |s: f64| (height(s - H) - 2.0 * height(s) + height(s + H)) / (H * H);
        let (mut off2, mut bob2, mut n) = (0.0, 0.0, 0.0);
        for k in 1..(20.0 * FRAME_HZ) as usize {
            let s = k as f64 / FRAME_HZ;
            let mean = (speed(s) - speed(s - 1.0 / FRAME_HZ)) * FRAME_HZ;
            let a = reading(s);
            off2 += (a - mean) * (a - mean);
            bob2 += a * a;
            n += 1.0;
        }
        println!(
            "{}: readings {:.2} m/s^2 RMS, {:.2} RMS off the frame's mean",
            t.name,
            (bob2 / n).sqrt(),
            (off2 / n).sqrt()
        );
    }
}
