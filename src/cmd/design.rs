//! `vcane design`: evaluate a triangulation sensor design against requirements, or search for
//! designs that meet them.

use std::path::PathBuf;

use anyhow::{Result, bail};
use clap::Args;
use serde::Serialize;
use vcane_core::Sensor;
use vcane_core::geometry::max_vergence_eq4;

use crate::args::{SensorArgs, parse_list};

/// Evaluate a point-laser / camera triangulation design (paper section 2.1), or search for one.
///
/// With baseline, vergence and focal length all known (given, or none of the sensor options
/// given: the paper's prototype), prints the range, spot offset, range step (Eq 3) and sigma
/// (Eq 12) at the `--at` distances and checks each requirement with its margin. When some of
/// the three are left out (or with `--search`), lists feasible (B, beta, f) choices, smallest
/// device (baseline) first: for each focal length (the given one, or stock lenses from 2.1 to
/// 35 mm) the vergence (0.1 deg grid up to Eq 4) that needs the smallest baseline.
#[derive(Args)]
pub struct DesignArgs {
    #[command(flatten)]
    sensor: SensorArgs,
    /// Nearest range the sensor must measure, metres.
    #[arg(long, default_value_t = 0.5, value_name = "M")]
    dmin_m: f64,
    /// Farthest range of interest, metres.
    #[arg(long, default_value_t = 3.0, value_name = "M")]
    dmax_m: f64,
    /// Largest range step DeltaD (Eq 3, before sub-pixel interpolation) allowed at Dmax, mm.
    #[arg(long, default_value_t = 100.0, value_name = "MM")]
    max_step_mm: f64,
    /// Largest device size: an upper bound on the baseline, millimetres.
    #[arg(long, value_name = "MM")]
    max_size_mm: Option<f64>,
    /// Distances for the table, metres, comma-separated.
    #[arg(long, default_value = "0.5,1,2,3,4", value_name = "M,M,...")]
    at: String,
    /// Print one JSON object instead of text.
    #[arg(long)]
    json: bool,
    /// Plot range step and sigma against distance as SVG.
    #[arg(long, value_name = "FILE.svg")]
    plot: Option<PathBuf>,
    /// Search even when baseline, vergence and focal length are all given.
    #[arg(long)]
    search: bool,
    /// How many designs the search lists.
    #[arg(long, default_value_t = 10, value_name = "N")]
    top: usize,
}

#[derive(Serialize)]
struct Row {
    range_m: f64,
    offset_px: f64,
    delta_range_m: f64,
    sigma_m: f64,
    on_sensor: bool,
}

#[derive(Serialize)]
struct Requirement {
    name: String,
    value: f64,
    limit: f64,
    unit: &'static str,
    margin: f64,
    ok: bool,
}

#[derive(Serialize)]
struct SensorJson {
    baseline_m: f64,
    vergence_rad: f64,
    focal_m: f64,
    pixel_pitch_m: f64,
    pixels: u32,
    width_m: f64,
    divergence_rad: f64,
}

impl From<&Sensor> for SensorJson {
    fn from(s: &Sensor) -> Self {
        SensorJson {
            baseline_m: s.baseline_m,
            vergence_rad: s.vergence_rad,
            focal_m: s.focal_m,
            pixel_pitch_m: s.pixel_pitch_m,
            pixels: s.pixels,
            width_m: s.width_m(),
            divergence_rad: s.divergence_rad,
        }
    }
}

#[derive(Serialize)]
struct Evaluation {
    sensor: SensorJson,
    table: Vec<Row>,
    max_baseline_m: f64,
    max_vergence_rad: f64,
    nearest_range_m: f64,
    offset_at_infinity_px: f64,
    spot_width_px: f64,
    requirements: Vec<Requirement>,
    meets_requirements: bool,
}

struct Reqs {
    dmin_m: f64,
    dmax_m: f64,
    max_step_m: f64,
    max_size_m: Option<f64>,
}

fn evaluate(s: &Sensor, r: &Reqs, at: &[f64]) -> Evaluation {
    let table = at
        .iter()
        .map(|&d| {
            let off = s.offset_from_range(d);
            Row {
                range_m: d,
                offset_px: off / s.pixel_pitch_m,
                delta_range_m: s.range_step_m(d),
                sigma_m: s.quantisation_sigma_m(d),
                on_sensor: off.abs() <= s.width_m() / 2.0,
            }
        })
        .collect();
    let step = s.range_step_m(r.dmax_m);
    let bmax = s.max_baseline_m(r.dmin_m);
    let vmax = s.max_vergence_rad();
    let near = s.nearest_range_m();
    let mut reqs = vec![
        Requirement {
            name: format!("nearest measurable range <= Dmin {:.3} m", r.dmin_m),
            value: near,
            limit: r.dmin_m,
            unit: "m",
            margin: r.dmin_m - near,
            ok: near <= r.dmin_m,
        },
        Requirement {
            name: format!("range step at Dmax {:.3} m (Eq 3)", r.dmax_m),
            value: step,
            limit: r.max_step_m,
            unit: "m",
            margin: r.max_step_m - step,
            ok: step <= r.max_step_m,
        },
        Requirement {
            name: "baseline <= Eq (2) bound for Dmin".into(),
            value: s.baseline_m,
            limit: bmax,
            unit: "m",
            margin: bmax - s.baseline_m,
            ok: s.baseline_m <= bmax,
        },
        Requirement {
            name: "vergence <= Eq (4) bound".into(),
            value: s.vergence_rad,
            limit: vmax,
            unit: "rad",
            margin: vmax - s.vergence_rad,
            ok: s.vergence_rad <= vmax && s.vergence_rad >= 0.0,
        },
    ];
    if let Some(size) = r.max_size_m {
        reqs.push(Requirement {
            name: "baseline <= largest size".into(),
            value: s.baseline_m,
            limit: size,
            unit: "m",
            margin: size - s.baseline_m,
            ok: s.baseline_m <= size,
        });
    }
    Evaluation {
        sensor: s.into(),
        table,
        max_baseline_m: bmax,
        max_vergence_rad: vmax,
        nearest_range_m: near,
        offset_at_infinity_px: s.offset_at_infinity_m() / s.pixel_pitch_m,
        spot_width_px: s.spot_width_m(r.dmax_m, 0.0) / s.pixel_pitch_m,
        meets_requirements: reqs.iter().all(|q| q.ok),
        requirements: reqs,
    }
}

#[derive(Serialize, Clone)]
struct Candidate {
    baseline_m: f64,
    vergence_rad: f64,
    focal_m: f64,
    delta_range_at_dmax_m: f64,
    nearest_range_m: f64,
    max_baseline_m: f64,
}

/// Smallest baseline whose range step at Dmax meets the requirement, within `(0, bmax]`.
/// The step shrinks as the baseline grows, so bisection finds it.
fn smallest_baseline(s: Sensor, r: &Reqs, bmax: f64) -> Option<f64> {
    let step = |b: f64| Sensor { baseline_m: b, ..s }.range_step_m(r.dmax_m);
    if !(bmax > 0.0) || step(bmax) > r.max_step_m {
        return None;
    }
    let (mut lo, mut hi) = (1e-5, bmax);
    if step(lo) <= r.max_step_m {
        return Some(lo);
    }
    for _ in 0..80 {
        let mid = 0.5 * (lo + hi);
        if step(mid) <= r.max_step_m { hi = mid } else { lo = mid }
    }
    Some(hi)
}

fn search(base: Sensor, a: &SensorArgs, r: &Reqs) -> Vec<Candidate> {
    const STOCK_FOCAL_MM: [f64; 10] = [2.1, 2.8, 3.6, 4.0, 6.0, 8.0, 12.0, 16.0, 25.0, 35.0];
    let focals: Vec<f64> = match a.focal_mm {
        Some(f) => vec![f * 1e-3],
        None => STOCK_FOCAL_MM.iter().map(|f| f * 1e-3).collect(),
    };
    let mut out = Vec::new();
    for f in focals {
        let vmax = max_vergence_eq4(f, base.width_m());
        let vergences: Vec<f64> = match a.vergence_deg {
            Some(v) => vec![v.to_radians()],
            None => (0..).map(|i| (i as f64 * 0.1).to_radians()).take_while(|&v| v <= vmax).collect(),
        };
        // For each focal length keep the vergence that allows the smallest baseline.
        let mut best: Option<Candidate> = None;
        for v in vergences {
            let s = Sensor { focal_m: f, vergence_rad: v, ..base };
            if s.validate().is_err() {
                continue;
            }
            let bmax = s.max_baseline_m(r.dmin_m).min(r.max_size_m.unwrap_or(f64::INFINITY));
            let b = match a.baseline_mm {
                Some(b) => {
                    let b = b * 1e-3;
                    let ok =
                        b <= bmax && Sensor { baseline_m: b, ..s }.range_step_m(r.dmax_m) <= r.max_step_m;
                    if ok { Some(b) } else { None }
                }
                None => smallest_baseline(s, r, bmax),
            };
            if let Some(b) = b {
                let s = Sensor { baseline_m: b, ..s };
                if best.as_ref().is_some_and(|c| c.baseline_m <= b) {
                    continue;
                }
                best = Some(Candidate {
                    baseline_m: b,
                    vergence_rad: v,
                    focal_m: f,
                    delta_range_at_dmax_m: s.range_step_m(r.dmax_m),
                    nearest_range_m: s.nearest_range_m(),
                    max_baseline_m: s.max_baseline_m(r.dmin_m),
                });
            }
        }
        out.extend(best);
    }
    out.sort_by(|x, y| x.baseline_m.total_cmp(&y.baseline_m).then(x.focal_m.total_cmp(&y.focal_m)));
    out
}

pub fn run(a: DesignArgs) -> Result<()> {
    let at = parse_list(&a.at).map_err(|e| anyhow::anyhow!("--at: {e}"))?;
    if at.is_empty() || at.iter().any(|&d| !(d > 0.0 && d.is_finite())) {
        bail!("--at: distances must be positive numbers, e.g. --at 0.5,1,2,3");
    }
    if !(a.dmin_m > 0.0 && a.dmax_m > a.dmin_m) {
        bail!("need 0 < --dmin-m < --dmax-m (got {} and {})", a.dmin_m, a.dmax_m);
    }
    if !(a.max_step_mm > 0.0) {
        bail!("--max-step-mm must be positive");
    }
    let reqs = Reqs {
        dmin_m: a.dmin_m,
        dmax_m: a.dmax_m,
        max_step_m: a.max_step_mm * 1e-3,
        max_size_m: a.max_size_mm.map(|v| v * 1e-3),
    };
    let sensor = a.sensor.sensor();
    let s = &a.sensor;
    let complete = s.baseline_mm.is_some() && s.vergence_deg.is_some() && s.focal_mm.is_some();
    // No sensor option at all: the paper's prototype. Only the camera given: search B, beta, f.
    let none_given = s.baseline_mm.is_none()
        && s.vergence_deg.is_none()
        && s.focal_mm.is_none()
        && s.pixel_pitch_um.is_none()
        && s.pixels.is_none();
    if a.search || !(complete || none_given) {
        let base = Sensor { baseline_m: 0.01, vergence_rad: 0.0, ..sensor };
        for (name, v) in [("pixel pitch", base.pixel_pitch_m), ("pixel count", base.pixels as f64)] {
            if !(v > 0.0 && v.is_finite()) {
                bail!("{name} must be positive");
            }
        }
        let found = search(base, s, &reqs);
        return print_search(&found, &a, &reqs);
    }
    sensor.validate().map_err(|e| anyhow::anyhow!("impossible design: {e}"))?;
    let ev = evaluate(&sensor, &reqs, &at);
    if let Some(p) = &a.plot {
        let chart = vcane_eval::figures::design_chart(
            &sensor,
            a.dmin_m.min(at[0]),
            a.dmax_m.max(*at.last().unwrap()) * 1.2,
        );
        vcane_eval::plot::render_svg(&chart, p).map_err(anyhow::Error::msg)?;
    }
    if a.json {
        println!("{}", serde_json::to_string_pretty(&ev)?);
        return Ok(());
    }
    let sj = &ev.sensor;
    println!(
        "Sensor: B = {:.1} mm, beta = {:.2} deg, f = {:.2} mm, {} px x {:.2} um (h = {:.3} mm), laser divergence {:.1} mrad",
        sj.baseline_m * 1e3,
        sj.vergence_rad.to_degrees(),
        sj.focal_m * 1e3,
        sj.pixels,
        sj.pixel_pitch_m * 1e6,
        sj.width_m * 1e3,
        sj.divergence_rad * 1e3
    );
    println!("\n  range (m)  offset (px)  range step DeltaD (mm)  sigma DeltaD/sqrt12 (mm)");
    for r in &ev.table {
        println!(
            "  {:>9.3}  {:>11.1}  {:>22.2}  {:>24.2}{}",
            r.range_m,
            r.offset_px,
            r.delta_range_m * 1e3,
            r.sigma_m * 1e3,
            if r.on_sensor { "" } else { "  (off the sensor)" }
        );
    }
    println!(
        "\n  Eq (2) largest baseline for Dmin {:.3} m: {:.1} mm;  Eq (4) largest vergence: {:.2} deg",
        a.dmin_m,
        ev.max_baseline_m * 1e3,
        ev.max_vergence_rad.to_degrees()
    );
    println!(
        "  nearest measurable range {:.3} m; return at infinity at {:.1} px; spot width (Eq 6) {:.2} px",
        ev.nearest_range_m, ev.offset_at_infinity_px, ev.spot_width_px
    );
    println!("\nRequirements:");
    for q in &ev.requirements {
        let (scale, unit) = match q.unit {
            "rad" => (180.0 / std::f64::consts::PI, "deg"),
            "m" if q.limit < 0.5 => (1e3, "mm"),
            _ => (1.0, "m"),
        };
        println!(
            "  {:<4} {:<44} {:>9.3} {unit} (limit {:.3}, margin {:+.3})",
            if q.ok { "ok" } else { "FAIL" },
            q.name,
            q.value * scale,
            q.limit * scale,
            q.margin * scale
        );
    }
    println!("\nMeets requirements: {}", if ev.meets_requirements { "yes" } else { "no" });
    Ok(())
}

fn print_search(found: &[Candidate], a: &DesignArgs, r: &Reqs) -> Result<()> {
    if a.json {
        #[derive(Serialize)]
        struct Out<'a> {
            feasible: usize,
            designs: &'a [Candidate],
        }
        let n = found.len().min(a.top);
        println!("{}", serde_json::to_string_pretty(&Out { feasible: found.len(), designs: &found[..n] })?);
        return Ok(());
    }
    println!(
        "Designs with Dmin {:.3} m and DeltaD <= {:.1} mm at Dmax {:.3} m{}: {} feasible lenses, smallest first",
        r.dmin_m,
        r.max_step_m * 1e3,
        r.dmax_m,
        r.max_size_m.map_or(String::new(), |s| format!(", baseline <= {:.1} mm", s * 1e3)),
        found.len()
    );
    if found.is_empty() {
        println!("  none: relax DeltaD, reduce Dmax, or use more pixels or a longer lens");
        return Ok(());
    }
    println!(
        "  baseline (mm)  vergence (deg)  focal (mm)  DeltaD at Dmax (mm)  nearest (m)  Eq(2) bound (mm)"
    );
    for c in found.iter().take(a.top) {
        println!(
            "  {:>13.1}  {:>14.1}  {:>10.1}  {:>19.1}  {:>11.3}  {:>16.1}",
            c.baseline_m * 1e3,
            c.vergence_rad.to_degrees(),
            c.focal_m * 1e3,
            c.delta_range_at_dmax_m * 1e3,
            c.nearest_range_m,
            c.max_baseline_m * 1e3
        );
    }
    Ok(())
}
