//! Quick accuracy run: `cargo run --release -p vcane-eval --example acc -- FRAMES`.
fn main() {
    let frames = std::env::args().nth(1).and_then(|s| s.parse().ok()).unwrap_or(200);
    let cfg = vcane_eval::accuracy::AccuracyConfig { frames, ..Default::default() };
    let t = std::time::Instant::now();
    let r = vcane_eval::accuracy::run(&cfg).unwrap();
    eprintln!("{:.1} s", t.elapsed().as_secs_f64());
    println!("line {:?}\nrange fit rms {:.3} px", r.line, r.range_fit_rms_px);
    for d in &r.results {
        println!(
            "{:.2} m: std {:.2} mm (q {:.2}, ratio {:.2}) bias {:+.2} mm ({:+.3}%) gross {} (missed {}) ref {} | distr {} -> {} / {}",
            d.range_m,
            d.std_m * 1e3,
            d.quantisation_sigma_m * 1e3,
            d.std_m / d.quantisation_sigma_m,
            d.bias_m * 1e3,
            100.0 * d.bias_m / d.range_m,
            d.gross,
            d.missed,
            d.gross_reference,
            d.frames_with_distractor,
            d.gross_with_distractor.0,
            d.gross_with_distractor.1
        );
    }
    println!(
        "gross rate {:.3}%  with distractor {:.2}%  reference with distractor {:.1}%",
        100.0 * r.gross_rate(),
        100.0 * r.gross_rate_with_distractor(),
        100.0 * r.reference_gross_rate_with_distractor()
    );
}
