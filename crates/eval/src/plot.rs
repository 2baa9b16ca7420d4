//! One small charting helper over plotters' SVG backend (no system fonts needed): every figure
//! of vcane is a set of named series on x/y axes. Charts can sit side by side in one file
//! ([`render_svg_panels`]); a series longer than [`MAX_POINTS`] is decimated as it is drawn, so
//! that a million samples still give a small file.

use crate::error::EvalError;
use std::path::Path;

use plotters::prelude::*;

/// How a series is drawn.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Style {
    /// Connected line.
    Line,
    /// Dashed-looking thin line.
    ThinLine,
    /// Small filled dots.
    Dots,
    /// Crosses (the paper's "x").
    Crosses,
    /// Plus signs (the paper's "+").
    Plus,
    /// Open circles (the paper's "o" and "blue circles").
    Circles,
    /// Large diamonds (the paper's "red diamonds": detected features).
    Diamonds,
    /// Vertical marker lines spanning the y range (e.g. true transitions).
    VerticalMarks,
    /// The series' name written at each point, with a small mark (labels the point; not in
    /// the legend).
    Label,
}

/// Most points of a series drawn; longer ones are decimated (every k-th point, the last kept).
pub const MAX_POINTS: usize = 6000;

/// Every k-th point of `points` so that at most `max` remain (the first and last kept).
pub fn decimate(points: &[(f64, f64)], max: usize) -> Vec<(f64, f64)> {
    if points.len() <= max || max < 2 {
        return points.to_vec();
    }
    let k = points.len().div_ceil(max - 1);
    let mut out: Vec<(f64, f64)> = points.iter().step_by(k).copied().collect();
    if let Some(&last) = points.last()
        && out.last() != Some(&last)
    {
        out.push(last);
    }
    out
}

/// A named series of points.
#[derive(Clone, Debug)]
pub struct Series {
    /// Legend name.
    pub name: String,
    /// Points `(x, y)`; non-finite points are skipped (breaks in lines).
    pub points: Vec<(f64, f64)>,
    /// Drawing style.
    pub style: Style,
    /// Colour as RGB.
    pub color: (u8, u8, u8),
}

impl Series {
    /// A series.
    pub fn new(name: impl Into<String>, points: Vec<(f64, f64)>, style: Style, color: (u8, u8, u8)) -> Self {
        Series { name: name.into(), points, style, color }
    }
}

/// Common colours.
pub mod colors {
    /// Black.
    pub const BLACK: (u8, u8, u8) = (0, 0, 0);
    /// Blue.
    pub const BLUE: (u8, u8, u8) = (31, 90, 200);
    /// Red.
    pub const RED: (u8, u8, u8) = (210, 30, 30);
    /// Green.
    pub const GREEN: (u8, u8, u8) = (20, 150, 60);
    /// Grey.
    pub const GREY: (u8, u8, u8) = (150, 150, 150);
    /// Orange.
    pub const ORANGE: (u8, u8, u8) = (230, 130, 0);
}

/// A chart: title, axis labels, series.
#[derive(Clone, Debug)]
pub struct Chart {
    /// Title on top.
    pub title: String,
    /// X axis label (with units).
    pub x_label: String,
    /// Y axis label (with units).
    pub y_label: String,
    /// The series.
    pub series: Vec<Series>,
    /// Fixed y range, or `None` to fit the data.
    pub y_range: Option<(f64, f64)>,
}

fn bounds(series: &[Series], y_fixed: Option<(f64, f64)>) -> ((f64, f64), (f64, f64)) {
    let (mut x0, mut x1, mut y0, mut y1) = (f64::MAX, f64::MIN, f64::MAX, f64::MIN);
    for s in series {
        for &(x, y) in &s.points {
            if !x.is_finite() {
                continue;
            }
            x0 = x0.min(x);
            x1 = x1.max(x);
            if y.is_finite() && !matches!(s.style, Style::VerticalMarks) {
                y0 = y0.min(y);
                y1 = y1.max(y);
            }
        }
    }
    if x0 > x1 {
        (x0, x1) = (0.0, 1.0);
    }
    if y0 > y1 {
        (y0, y1) = (0.0, 1.0);
    }
    if (x1 - x0).abs() < 1e-12 {
        x1 = x0 + 1.0;
    }
    if (y1 - y0).abs() < 1e-12 {
        y1 = y0 + 1.0;
    }
    let pad = 0.05 * (y1 - y0);
    ((x0, x1), y_fixed.unwrap_or((y0 - pad, y1 + pad)))
}

/// Render `chart` to an SVG file at `path` (written atomically).
pub fn render_svg(chart: &Chart, path: &Path) -> Result<(), EvalError> {
    render_svg_panels(std::slice::from_ref(chart), path)
}

/// Render charts side by side (each 900 x 560) into one SVG file at `path`.
pub fn render_svg_panels(charts: &[Chart], path: &Path) -> Result<(), EvalError> {
    let mut svg = String::new();
    {
        let n = charts.len().max(1) as u32;
        let root = SVGBackend::with_string(&mut svg, (900 * n, 560)).into_drawing_area();
        let err = |e: &dyn std::fmt::Display| EvalError::Draw {
            path: path.display().to_string(),
            message: e.to_string(),
        };
        for (chart, area) in charts.iter().zip(root.split_evenly((1, n as usize))) {
            draw(chart, &area).map_err(|e| err(&e))?;
        }
        root.present().map_err(|e| err(&e))?;
    }
    vcane_io::write_atomic(path, svg.as_bytes())
        .map_err(|e| EvalError::Write { path: path.display().to_string(), message: e.to_string() })
}

fn draw<DB: DrawingBackend>(
    chart: &Chart,
    root: &DrawingArea<DB, plotters::coord::Shift>,
) -> Result<(), DrawingAreaErrorKind<DB::ErrorType>> {
    root.fill(&WHITE)?;
    let ((x0, x1), (y0, y1)) = bounds(&chart.series, chart.y_range);
    let mut c = ChartBuilder::on(root)
        .caption(&chart.title, ("sans-serif", 22))
        .margin(12)
        .x_label_area_size(44)
        .y_label_area_size(64)
        .build_cartesian_2d(x0..x1, y0..y1)?;
    c.configure_mesh()
        .x_desc(chart.x_label.as_str())
        .y_desc(chart.y_label.as_str())
        .light_line_style(RGBColor(235, 235, 235))
        .draw()?;
    for s in &chart.series {
        let col = RGBColor(s.color.0, s.color.1, s.color.2);
        let decimated;
        let s = if s.points.len() > MAX_POINTS {
            decimated = Series { points: decimate(&s.points, MAX_POINTS), ..s.clone() };
            &decimated
        } else {
            s
        };
        let inside = |y: f64| y.is_finite() && (chart.y_range.is_none() || (y0..=y1).contains(&y));
        let pts = s.points.iter().copied().filter(move |&(x, y)| x.is_finite() && inside(y));
        let anno = match s.style {
            Style::Line | Style::ThinLine => {
                let width = if s.style == Style::Line { 2 } else { 1 };
                // Break the line at non-finite points.
                let mut runs: Vec<Vec<(f64, f64)>> = vec![Vec::new()];
                for &(x, y) in &s.points {
                    if x.is_finite() && inside(y) {
                        runs.last_mut().unwrap().push((x, y));
                    } else if !runs.last().unwrap().is_empty() {
                        runs.push(Vec::new());
                    }
                }
                let mut last = None;
                for run in runs.into_iter().filter(|r| !r.is_empty()) {
                    last = Some(c.draw_series(LineSeries::new(run, col.stroke_width(width)))?);
                }
                match last {
                    Some(a) => a,
                    None => continue,
                }
            }
            Style::Dots => c.draw_series(pts.map(|p| Circle::new(p, 2, col.filled())))?,
            Style::Circles => c.draw_series(pts.map(|p| Circle::new(p, 4, col.stroke_width(1))))?,
            Style::Crosses => c.draw_series(pts.map(|p| Cross::new(p, 4, col.stroke_width(1))))?,
            Style::Plus => c.draw_series(pts.map(|p| {
                EmptyElement::at(p)
                    + PathElement::new(vec![(-4, 0), (4, 0)], col.stroke_width(1))
                    + PathElement::new(vec![(0, -4), (0, 4)], col.stroke_width(1))
            }))?,
            Style::Diamonds => c.draw_series(pts.map(|p| {
                EmptyElement::at(p) + Polygon::new(vec![(0, -7), (7, 0), (0, 7), (-7, 0)], col.filled())
            }))?,
            Style::VerticalMarks => c.draw_series(
                pts.map(|(x, _)| PathElement::new(vec![(x, y0), (x, y1)], col.mix(0.6).stroke_width(1))),
            )?,
            Style::Label => {
                let font = ("sans-serif", 14).into_font().color(&col);
                c.draw_series(pts.map(|p| {
                    EmptyElement::at(p)
                        + Polygon::new(vec![(0, -6), (6, 0), (0, 6), (-6, 0)], col.filled())
                        + Text::new(s.name.clone(), (8, -18), font.clone())
                }))?;
                continue;
            }
        };
        anno.label(s.name.as_str())
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 18, y)], col.stroke_width(3)));
    }
    c.configure_series_labels()
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK)
        .position(SeriesLabelPosition::UpperLeft)
        .draw()?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn renders_an_svg_with_every_style() {
        let dir = std::env::temp_dir().join(format!("vcane-plot-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let pts: Vec<(f64, f64)> = (0..20).map(|i| (i as f64, (i as f64).sin())).collect();
        let styles = [
            Style::Line,
            Style::ThinLine,
            Style::Dots,
            Style::Crosses,
            Style::Plus,
            Style::Circles,
            Style::Diamonds,
            Style::VerticalMarks,
            Style::Label,
        ];
        let series =
            styles.iter().map(|&s| Series::new(format!("{s:?}"), pts.clone(), s, colors::BLUE)).collect();
        let chart =
            Chart { title: "t".into(), x_label: "x".into(), y_label: "y".into(), series, y_range: None };
        let p = dir.join("t.svg");
        render_svg(&chart, &p).unwrap();
        let text = std::fs::read_to_string(&p).unwrap();
        assert!(text.starts_with("<svg") && text.contains("Diamonds"));
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn panels_sit_side_by_side_and_a_million_points_stay_small() {
        let dir = std::env::temp_dir().join(format!("vcane-panels-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let big: Vec<(f64, f64)> = (0..1_000_000).map(|i| (i as f64, (i as f64 * 1e-3).sin())).collect();
        let n = decimate(&big, MAX_POINTS).len();
        assert!(n <= MAX_POINTS && n > MAX_POINTS * 9 / 10, "{n}");
        assert_eq!(decimate(&big, MAX_POINTS).last(), big.last());
        let chart = |name: &str| Chart {
            title: name.into(),
            x_label: "x".into(),
            y_label: "y".into(),
            series: vec![
                Series::new("dots", big.clone(), Style::Dots, colors::BLACK),
                Series::new("step_up 15 cm", vec![(3.0, 0.5)], Style::Label, colors::RED),
            ],
            y_range: None,
        };
        let p = dir.join("p.svg");
        render_svg_panels(&[chart("left"), chart("right")], &p).unwrap();
        let text = std::fs::read_to_string(&p).unwrap();
        assert!(text.contains("width=\"1800\"") && text.contains("left") && text.contains("right"));
        assert!(text.contains("step_up 15 cm"));
        assert!(text.len() < 4_000_000, "{} bytes", text.len());
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
