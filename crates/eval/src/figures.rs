//! The paper's figures and the standard charts of vcane.

use crate::error::EvalError;
use std::path::Path;

use vcane_core::Sensor;
use vcane_sim::{
    Motion, MotionConfig, NoiseConfig, Profile, SamplingConfig, Scene, TransitionKind, library, simulate,
};

use crate::plot::{Chart, Series, Style, colors, render_svg};

/// A chart of range against time.
fn range_chart(title: &str, series: Vec<Series>) -> Chart {
    Chart {
        title: title.to_string(),
        x_label: "time (s)".into(),
        y_label: "range (m)".into(),
        series,
        y_range: None,
    }
}

/// Chart of a simulated profile against time: measured ranges, true range, true transitions.
pub fn profile_chart(title: &str, profile: &Profile) -> Chart {
    let measured = profile.samples.iter().map(|s| (s.t_s, s.measured.range_m.unwrap_or(f64::NAN))).collect();
    let truth = profile.samples.iter().map(|s| (s.t_s, s.true_range_m.unwrap_or(f64::NAN))).collect();
    let mut series = vec![
        Series::new("true range", truth, Style::ThinLine, colors::GREY),
        Series::new("measured range", measured, Style::Dots, colors::BLACK),
    ];
    for (name, color, pick) in [
        ("true jump", colors::RED, &[TransitionKind::JumpNearer, TransitionKind::JumpFarther][..]),
        ("true crease", colors::GREEN, &[TransitionKind::Crease][..]),
    ] {
        let marks: Vec<(f64, f64)> = profile
            .transitions
            .iter()
            .filter(|t| t.hazard && pick.contains(&t.kind))
            .map(|t| (t.t_s, 0.0))
            .collect();
        if !marks.is_empty() {
            series.push(Series::new(name, marks, Style::VerticalMarks, color));
        }
    }
    range_chart(title, series)
}

/// Chart of a design: range step (Eq 3) and quantisation sigma (Eq 12) against distance.
pub fn design_chart(sensor: &Sensor, from_m: f64, to_m: f64) -> Chart {
    let n = 200;
    let pts = |f: &dyn Fn(f64) -> f64| -> Vec<(f64, f64)> {
        (0..=n)
            .map(|i| {
                let d = from_m + (to_m - from_m) * i as f64 / n as f64;
                (d, f(d) * 1e3)
            })
            .collect()
    };
    Chart {
        title: format!(
            "Range resolution: B = {:.1} mm, beta = {:.2} deg, f = {:.2} mm",
            sensor.baseline_m * 1e3,
            sensor.vergence_rad.to_degrees(),
            sensor.focal_m * 1e3
        ),
        x_label: "distance D (m)".into(),
        y_label: "mm".into(),
        series: vec![
            Series::new(
                "range step DeltaD, Eq (3)",
                pts(&|d| sensor.range_step_m(d)),
                Style::Line,
                colors::BLUE,
            ),
            Series::new(
                "sigma = DeltaD/sqrt(12), Eq (12)",
                pts(&|d| sensor.quantisation_sigma_m(d)),
                Style::Line,
                colors::RED,
            ),
        ],
        y_range: None,
    }
}

/// The three curves of the paper's Figure 1.
#[derive(Clone, Debug, PartialEq)]
pub struct Figure1 {
    /// Pitch of each sample, degrees.
    pub pitch_deg: Vec<f64>,
    /// Range for (wall, step, drop-off), `NaN` where there is no return.
    pub ranges_m: [Vec<f64>; 3],
}

/// Compute Figure 1: an ideal upward pivot about the sensor's optical centre, at 0.6 deg a
/// sample, in front of the `fig1-wall`, `fig1-step` and `fig1-dropoff` scenes (rotation axis at
/// 1 m, step 20 cm).
pub fn figure1() -> Result<Figure1, EvalError> {
    let mut ranges: [Vec<f64>; 3] = Default::default();
    let mut pitch_deg = Vec::new();
    for (k, name) in ["fig1-wall", "fig1-step", "fig1-dropoff"].iter().enumerate() {
        let scene: Scene = library::builtin(name)?;
        // 6 deg/s sampled at 10 Hz: 0.6 deg a sample.
        let motion =
            Motion::new(MotionConfig::for_scene(&scene, 6f64.to_radians(), vcane_sim::Trajectory::Up))?;
        let sampling = SamplingConfig { rate_hz: 10.0, max_range_m: 20.0, ..Default::default() };
        let p = simulate(&scene, &motion, &sampling, &NoiseConfig::EXACT)?;
        if k == 0 {
            pitch_deg = p.samples.iter().map(|s| s.true_pitch_rad.to_degrees()).collect();
        }
        ranges[k] = p.samples.iter().map(|s| s.true_range_m.unwrap_or(f64::NAN)).collect();
    }
    Ok(Figure1 { pitch_deg, ranges_m: ranges })
}

/// Write Figure 1 as `figure1.svg` and `figure1.csv` into `dir`.
pub fn write_figure1(fig: &Figure1, dir: &Path) -> Result<(), EvalError> {
    let pts = |k: usize| -> Vec<(f64, f64)> {
        fig.pitch_deg.iter().copied().zip(fig.ranges_m[k].iter().copied()).collect()
    };
    let chart = Chart {
        title: "Figure 1: range against pitch, upward pivot (axis at 1 m, 20 cm step)".into(),
        x_label: "pitch (deg)".into(),
        y_label: "range (m)".into(),
        series: vec![
            Series::new("wall (x)", pts(0), Style::Crosses, colors::BLUE),
            Series::new("step (+)", pts(1), Style::Plus, colors::GREEN),
            Series::new("drop-off (o)", pts(2), Style::Circles, colors::RED),
        ],
        y_range: Some((0.0, 6.0)),
    };
    render_svg(&chart, &dir.join("figure1.svg"))?;
    let mut csv = String::from("pitch_deg,wall_range_m,step_range_m,dropoff_range_m\n");
    let cell = |v: f64| if v.is_finite() { format!("{v}") } else { String::new() };
    for (i, p) in fig.pitch_deg.iter().enumerate() {
        csv += &format!(
            "{p},{},{},{}\n",
            cell(fig.ranges_m[0][i]),
            cell(fig.ranges_m[1][i]),
            cell(fig.ranges_m[2][i])
        );
    }
    let path = dir.join("figure1.csv");
    vcane_io::write_atomic(&path, csv.as_bytes())
        .map_err(|e| EvalError::Write { path: path.display().to_string(), message: e.to_string() })
}

/// Chart in the style of the paper's Figures 5-7: raw measurements (black dots), filtered range
/// (blue circles), detected features (red diamonds), and, when given, the true transitions.
pub fn detection_chart(
    title: &str,
    samples: &[vcane_core::RangeSample],
    filtered_m: &[Option<f64>],
    features: &[vcane_core::track::Feature],
    truth_t_s: &[f64],
) -> Chart {
    let raw = samples.iter().map(|s| (s.t_s, s.range_m.unwrap_or(f64::NAN))).collect();
    let filt = samples.iter().zip(filtered_m).filter_map(|(s, f)| f.map(|f| (s.t_s, f))).collect();
    let feats = features.iter().map(|f| (f.t_s, f.range_after_m)).collect();
    let mut series = vec![
        Series::new("measured range", raw, Style::Dots, colors::BLACK),
        Series::new("filtered range", filt, Style::Circles, colors::BLUE),
        Series::new("detected features", feats, Style::Diamonds, colors::RED),
    ];
    if !truth_t_s.is_empty() {
        series.push(Series::new(
            "true hazards",
            truth_t_s.iter().map(|&t| (t, 0.0)).collect(),
            Style::VerticalMarks,
            colors::GREEN,
        ));
    }
    range_chart(title, series)
}

/// A short label of a hazard: class and size ("step_up 15 cm", "stairs_down 4 x 17 cm",
/// "ramp_up 5 deg").
pub fn hazard_label(h: &vcane_core::discover::Hazard) -> String {
    let cm = |m: f64| format!("{:.0} cm", 100.0 * m);
    match (h.steps, h.height_m, h.slope_rad) {
        (Some(n), Some(rise), _) => format!("{} {n} x {}", h.class.name(), cm(rise.abs())),
        (Some(n), None, _) => format!("{} {n} steps", h.class.name()),
        (None, _, Some(a)) => format!("{} {:.0} deg", h.class.name(), a.to_degrees().abs()),
        (None, Some(z), None) => format!("{} {}", h.class.name(), cm(z.abs())),
        (None, None, None) => h.class.name().to_string(),
    }
}

/// Every return as a point in the sweep's vertical plane relative to the wrist (`x` forward,
/// `z` up, metres), as the discoverer places it: `(r + a) (cos theta, sin theta)`, plus the
/// device's vertical displacement from the accelerometer when `use_accel` and the sample has
/// it. `None` for samples without a return or a pitch.
pub fn plane_points(
    samples: &[vcane_core::RangeSample],
    offset_forward_m: f64,
    use_accel: bool,
) -> Vec<Option<(f64, f64)>> {
    let tau = vcane_core::discover::DiscoverConfig::DEFAULT.bob_time_constant_s;
    let mut bob = vcane_core::bob::Bob::default();
    let mut lever_up_m = 0.0;
    samples
        .iter()
        .map(|s| {
            if let Some(p) = s.pitch_rad.filter(|p| p.is_finite()) {
                lever_up_m = offset_forward_m * p.sin();
            }
            let dz = match (use_accel, s.accel_m_s2) {
                (true, Some([_, up])) => bob.update(s.t_s, up, lever_up_m, tau),
                _ => 0.0,
            };
            let (r, p) = (s.range_m?, s.pitch_rad?);
            let r = r + offset_forward_m;
            Some((r * p.cos(), r * p.sin() + dz))
        })
        .collect()
}

/// The reconstructed profile: the points of [`plane_points`], the hazards labelled at their
/// edge (each id once, with the class it ended with).
pub fn plane_chart(
    title: &str,
    points: &[Option<(f64, f64)>],
    hazards: &[vcane_core::discover::Hazard],
) -> Chart {
    let pts: Vec<(f64, f64)> = points.iter().flatten().copied().collect();
    let mut series = vec![Series::new("returns (wrist frame)", pts, Style::Dots, colors::BLACK)];
    let mut ids: Vec<u32> = Vec::new();
    for h in hazards.iter().rev() {
        if ids.contains(&h.id) {
            continue;
        }
        ids.push(h.id);
        // At the edge's sample, or the first return after it.
        let at = points.iter().skip(h.index as usize).flatten().next().copied();
        let at = at.unwrap_or((h.distance_m, 0.0));
        series.push(Series::new(hazard_label(h), vec![at], Style::Label, colors::RED));
    }
    Chart {
        title: title.to_string(),
        x_label: "forward of the wrist (m)".into(),
        y_label: "up from the wrist (m)".into(),
        series,
        y_range: None,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn figure1_has_the_papers_shape() {
        let f = figure1().unwrap();
        // 0.6 deg a sample.
        let step = f.pitch_deg[1] - f.pitch_deg[0];
        assert!((step - 0.6).abs() < 1e-9, "{step}");
        let n = f.pitch_deg.len();
        // Floor: all three agree at the start (1 m / sin(pitch)).
        let r0 = 1.0 / (-f.pitch_deg[0]).to_radians().sin();
        for k in 0..3 {
            assert!((f.ranges_m[k][0] - r0).abs() < 1e-9);
        }
        // The drop-off is a discontinuity (jump farther); the step a cusp (continuous).
        // (Below -20 deg pitch, where the floor's own range growth is small.)
        let max_jump = |v: &Vec<f64>| {
            (1..n)
                .filter(|&i| f.pitch_deg[i] < -20.0 && v[i].is_finite() && v[i - 1].is_finite())
                .map(|i| v[i] - v[i - 1])
                .fold(0.0, f64::max)
        };
        assert!(max_jump(&f.ranges_m[2]) > 0.3, "drop-off jump {}", max_jump(&f.ranges_m[2]));
        assert!(max_jump(&f.ranges_m[1]) < 0.15, "step is continuous");
        // The wall's range stays bounded (about 2 m / cos(pitch)).
        assert!(f.ranges_m[0][n - 1] < 2.1);
    }
}
