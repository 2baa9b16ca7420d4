//! Line-laser (striper) mode, the paper's future work: a laser sheet instead of a point, so each
//! image column is its own epipolar line and one frame gives a range per column.
//!
//! In each column the line is found as a compact bright run along the column (the same box
//! matched filter as the point spot, Eq 5, at one scale), located to sub-pixel precision by the
//! intensity centroid (Eq 7); columns where nothing stands out report no return (a dark surface
//! that absorbs the line, or nothing in range).

use crate::image::GrayView;

/// Settings of the stripe finder.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct StripeConfig {
    /// Inner half-width of the box filter, pixels.
    pub tg: usize,
    /// Outer half-width, pixels.
    pub t: usize,
    /// Smallest peak above the column's median for a return, grey levels.
    pub min_contrast: f64,
    /// Smallest matched-filter response, Eq (5).
    pub min_filter: f64,
    /// Rows searched, `[first, last)`.
    pub rows: (usize, usize),
    /// With a laser-off frame: reject a run where the off frame's vertical gradient (grey
    /// levels per pixel) exceeds this share of the run's contrast.
    pub edge_ratio: f64,
}

impl Default for StripeConfig {
    fn default() -> Self {
        StripeConfig {
            tg: 1,
            t: 5,
            min_contrast: 10.0,
            min_filter: 0.6,
            rows: (0, usize::MAX),
            edge_ratio: 0.5,
        }
    }
}

/// The line's sub-pixel row in one column, with its contrast.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct StripePoint {
    /// Sub-pixel row.
    pub row: f64,
    /// Peak above the column's median, grey levels.
    pub contrast: f64,
}

/// Find the line in column `x` of `img`.
pub fn find_in_column(img: &GrayView, x: usize, cfg: &StripeConfig) -> Option<StripePoint> {
    find_in_column_with(img, None, x, cfg)
}

/// Find the line in column `x` of an on/off difference `img`, given the laser-off frame `off`:
/// a difference that sits on a strong edge of the off frame is an artefact of motion between
/// the two exposures (the edge moved), not the laser, and is rejected.
pub fn find_in_column_with(
    img: &GrayView,
    off: Option<&GrayView>,
    x: usize,
    cfg: &StripeConfig,
) -> Option<StripePoint> {
    let h = img.height();
    let (r0, r1) = (cfg.rows.0.min(h), cfg.rows.1.min(h));
    if r1 <= r0 + 2 * cfg.t + 1 {
        return None;
    }
    // Median of the column, via a histogram.
    let mut hist = [0u32; 256];
    for y in r0..r1 {
        hist[img.get(x, y) as usize] += 1;
    }
    let (mut acc, mut median) = (0u32, 0usize);
    for (v, &c) in hist.iter().enumerate() {
        acc += c;
        if 2 * acc >= (r1 - r0) as u32 {
            median = v;
            break;
        }
    }
    // Brightest compact run: the box filter on the background-removed column.
    let val = |y: usize| (img.get(x, y) as f64 - median as f64).max(0.0);
    let (mut best, mut by, mut bf) = (0.0, 0usize, 0.0);
    for y in (r0 + cfg.t)..(r1 - cfg.t) {
        let v = val(y);
        if v < cfg.min_contrast || v < val(y - 1) || v < val(y + 1) {
            continue;
        }
        let inner: f64 = (y - cfg.tg..=y + cfg.tg).map(val).sum();
        let energy: f64 = (y - cfg.t..=y + cfg.t).map(|k| val(k) * val(k)).sum();
        let f = inner / libm::sqrt((2 * cfg.tg + 1) as f64 * energy);
        let edge = off.map_or(0.0, |o| {
            let (a, b) = (o.get(x, y.saturating_sub(2)) as f64, o.get(x, (y + 2).min(h - 1)) as f64);
            (b - a).abs() / 4.0
        });
        // Among compact runs off the edges, the brightest.
        if f >= cfg.min_filter && v > best && edge < cfg.edge_ratio * v {
            best = v;
            by = y;
            bf = f;
        }
    }
    if bf == 0.0 {
        return None;
    }
    // Eq (7) over the run above a tenth of the peak.
    let tenth = best / 10.0;
    let (mut a, mut b) = (by, by);
    while a > r0 && by - a < cfg.t && val(a - 1) > tenth {
        a -= 1;
    }
    while b + 1 < r1 && b - by < cfg.t && val(b + 1) > tenth {
        b += 1;
    }
    let (mut sw, mut swy) = (0.0, 0.0);
    for y in a..=b {
        sw += val(y);
        swy += val(y) * y as f64;
    }
    Some(StripePoint { row: swy / sw, contrast: best })
}

/// Range from a stripe row: the laser sheet sits `baseline_m` from the camera, and a row `r`
/// sees it at the angle `rad_per_px (row_at_infinity - r)`, so `D = B / tan(angle)`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct StripeModel {
    /// Laser-to-camera distance, metres.
    pub baseline_m: f64,
    /// Angle per pixel row, radians.
    pub rad_per_px: f64,
    /// Row where the line would sit for a surface at infinity.
    pub row_at_infinity: f64,
}

impl StripeModel {
    /// Range for a line at `row`, or `None` beyond infinity.
    pub fn range_m(&self, row: f64) -> Option<f64> {
        let a = self.rad_per_px * (self.row_at_infinity - row);
        (a > 0.0).then(|| self.baseline_m / libm::tan(a))
    }

    /// Fit from `(row, range_m)` pairs: `B / D = tan(a (r0 - row))`, linear in `row` for small
    /// angles, so least squares on `atan(B/D)` against the row.
    pub fn fit(points: &[(f64, f64)], baseline_m: f64) -> Option<StripeModel> {
        if points.len() < 2 {
            return None;
        }
        let n = points.len() as f64;
        let (mut sx, mut sy, mut sxx, mut sxy) = (0.0, 0.0, 0.0, 0.0);
        for &(row, d) in points {
            let y = libm::atan(baseline_m / d);
            sx += row;
            sy += y;
            sxx += row * row;
            sxy += row * y;
        }
        let den = n * sxx - sx * sx;
        if den.abs() < 1e-12 {
            return None;
        }
        // y = c0 + c1 row, with y = a (r0 - row): a = -c1, r0 = c0 / a.
        let c1 = (n * sxy - sx * sy) / den;
        let c0 = (sy - c1 * sx) / n;
        let a = -c1;
        (a > 0.0).then(|| StripeModel { baseline_m, rad_per_px: a, row_at_infinity: c0 / a })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::vec;

    #[test]
    fn finds_the_line_per_column_and_nothing_where_absorbed() {
        let (w, h) = (40usize, 60usize);
        let mut img = vec![20u8; w * h];
        for x in 0..w {
            if (15..20).contains(&x) {
                continue; // absorbed
            }
            let r = 30.0 + 0.1 * x as f64;
            for y in 0..h {
                let v = 20.0 + 150.0 * (-0.5 * ((y as f64 - r) / 1.0).powi(2)).exp();
                img[y * w + x] = v as u8;
            }
        }
        let view = GrayView::packed(&img, w, h).unwrap();
        let cfg = StripeConfig::default();
        for x in 0..w {
            let p = find_in_column(&view, x, &cfg);
            if (15..20).contains(&x) {
                assert!(p.is_none(), "{x}");
            } else {
                let p = p.unwrap();
                assert!((p.row - (30.0 + 0.1 * x as f64)).abs() < 0.15, "{x}: {p:?}");
            }
        }
    }

    #[test]
    fn model_fit_recovers_the_geometry() {
        let truth = StripeModel { baseline_m: 0.0225, rad_per_px: 0.0033, row_at_infinity: 119.0 };
        let pts: std::vec::Vec<(f64, f64)> =
            [80.0, 95.0, 105.0, 112.0].iter().map(|&r| (r, truth.range_m(r).unwrap())).collect();
        let m = StripeModel::fit(&pts, 0.0225).unwrap();
        assert!((m.rad_per_px - 0.0033).abs() < 1e-9 && (m.row_at_infinity - 119.0).abs() < 1e-6);
    }
}
