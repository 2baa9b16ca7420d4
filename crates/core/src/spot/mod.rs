//! Finding the laser return in a camera frame (paper section 2.2.3).
//!
//! Per frame, in a few passes over a band of `+-band_rows` image rows around the epipolar line:
//!
//! 1. **Band**: for each column, the brightest pixel of the band and its row; the band's
//!    exposure counts `N1` (252..=255) and `N2` (248..=251) for light compensation.
//! 2. **Candidates**: the 10 % brightest columns, found with a 256-bin histogram (linear time).
//! 3. **Matched filters**, Eq (5) with box kernels: `F(x) = sum_{|y|<=Tg} l(x+y) /
//!    sqrt((2Tg+1) sum_{|y|<=T} l(x+y)^2)` at `(Tg, T)` = (2, 5), (4, 8), (6, 11), from running
//!    sums of `l` and `l^2`.
//! 4. **Winner**: the paper takes the largest `F`. Alone that is fooled by distractors (specular
//!    highlights, lamps) that are as compact as the spot and brighter; so each candidate's `F` is
//!    weighed by what else is known: the spot lies on the calibrated line (its row), has the size
//!    Eq (6) predicts (the best-matching scale and its width), is not saturated (light
//!    compensation keeps it below 252), stands out of the background, and moves little from one
//!    frame to the next.
//! 5. **Sub-pixel** position, Eq (7): the intensity centroid (background removed) over the
//!    segment where the spot's profile exceeds a tenth of its peak, summed over the spot's rows.
//!
//! Nothing passes: an explicit "no return" (`None`), never a guessed position.
//! The detector owns fixed buffers sized for [`MAX_WIDTH`] columns: no allocation per frame.

pub mod calib;
pub mod stripe;

use crate::image::GrayView;

/// Widest image the detector handles.
pub const MAX_WIDTH: usize = 4096;

/// The epipolar line in pixel coordinates, at any angle.
///
/// Held in a form that works for every direction: a point on the line (`origin`, where spot
/// positions are measured from) and the direction in which spot positions grow, `angle_rad`
/// from the +x axis (columns) towards +y (rows, down). A line within 45 deg of the rows is
/// *shallow*: the detector walks it column by column and the band spans rows; a *steep* line
/// (the laser above or below the camera) is walked row by row and its band spans columns.
/// The old slope form `y = y_at_cx + slope (x - cx)` is [`EpipolarLine::from_slope`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct EpipolarLine {
    origin: (f64, f64),
    angle_rad: f64,
    /// Whether the line is walked along rows (`|sin| > |cos|`).
    steep: bool,
    /// Across-axis pixels per along-axis pixel (the slope for a shallow line, dx/dy for a steep
    /// one), kept exactly as given so that the slope form round-trips.
    k: f64,
    /// +1 when spot positions grow with the along-axis coordinate, -1 otherwise.
    sense: f64,
}

impl EpipolarLine {
    /// A horizontal line through row `y` for an image `width` wide (principal point centred).
    pub fn horizontal(width: usize, y: f64) -> Self {
        EpipolarLine::from_slope((width as f64 - 1.0) / 2.0, y, 0.0)
    }

    /// The slope form: `y = y_at_cx + slope (x - cx)`, spot positions growing with `x` and
    /// measured from `(cx, y_at_cx)`.
    pub fn from_slope(cx: f64, y_at_cx: f64, slope: f64) -> Self {
        if !(slope.abs() <= 1.0) {
            // Steeper than 45 deg (or not finite): the general form.
            return EpipolarLine::new((cx, y_at_cx), libm::atan(slope));
        }
        EpipolarLine {
            origin: (cx, y_at_cx),
            angle_rad: libm::atan(slope),
            steep: false,
            k: slope,
            sense: 1.0,
        }
    }

    /// The line through `origin` whose spot positions grow in the direction `angle_rad` (from +x
    /// towards +y).
    pub fn new(origin: (f64, f64), angle_rad: f64) -> Self {
        let (s, c) = (libm::sin(angle_rad), libm::cos(angle_rad));
        let steep = s.abs() > c.abs();
        let (k, sense) = if steep { (c / s, s.signum()) } else { (s / c, c.signum()) };
        EpipolarLine { origin, angle_rad, steep, k, sense }
    }

    /// The line through `a` and `b`, spot positions growing from `a` to `b`, with its origin the
    /// line's foot at `centre`'s column (shallow line) or row (steep line).
    pub fn through(a: (f64, f64), b: (f64, f64), centre: (f64, f64)) -> Self {
        let (dx, dy) = (b.0 - a.0, b.1 - a.1);
        if dx.abs() >= dy.abs() {
            let slope = dy / dx;
            let line = EpipolarLine::from_slope(centre.0, a.1 + slope * (centre.0 - a.0), slope);
            if dx < 0.0 { line.reversed() } else { line }
        } else {
            let k = dx / dy;
            EpipolarLine::new((a.0 + k * (centre.1 - a.1), centre.1), libm::atan2(dy, dx))
        }
    }

    /// The same line with spot positions growing the other way.
    pub fn reversed(&self) -> Self {
        let a = self.angle_rad + core::f64::consts::PI;
        let angle_rad = if a > core::f64::consts::PI { a - 2.0 * core::f64::consts::PI } else { a };
        EpipolarLine { angle_rad, sense: -self.sense, ..*self }
    }

    /// The same line with its origin moved `shift_px` along it.
    pub fn shifted(&self, shift_px: f64) -> Self {
        let (x, y) = self.point_at(shift_px);
        EpipolarLine { origin: (x, y), ..*self }
    }

    /// Where spot positions are measured from, `(column, row)`.
    pub fn origin(&self) -> (f64, f64) {
        self.origin
    }

    /// Direction in which spot positions grow, radians from +x towards +y (down).
    pub fn angle_rad(&self) -> f64 {
        self.angle_rad
    }

    /// Whether the line is walked row by row (more vertical than horizontal).
    pub fn is_steep(&self) -> bool {
        self.steep
    }

    /// Rows per column (infinite for a vertical line).
    pub fn slope(&self) -> f64 {
        if self.steep { 1.0 / self.k } else { self.k }
    }

    /// Row of the line at column `x` (meaningful for a shallow line).
    #[inline]
    pub fn y_at(&self, x: f64) -> f64 {
        self.origin.1 + self.slope() * (x - self.origin.0)
    }

    /// Along-axis coordinate of the origin: its column (shallow) or row (steep).
    #[inline]
    pub fn along_origin(&self) -> f64 {
        if self.steep { self.origin.1 } else { self.origin.0 }
    }

    /// Across-axis coordinate of the line at along-axis coordinate `u`: the row at column `u`
    /// (shallow) or the column at row `u` (steep).
    #[inline]
    pub fn across_at(&self, u: f64) -> f64 {
        if self.steep {
            self.origin.0 + self.k * (u - self.origin.1)
        } else {
            self.origin.1 + self.k * (u - self.origin.0)
        }
    }

    /// Spot position (pixels along the line from the origin) of the point of the line at
    /// along-axis coordinate `u`.
    #[inline]
    pub fn spot_px_at(&self, u: f64) -> f64 {
        (u - self.along_origin()) * libm::sqrt(1.0 + self.k * self.k) * self.sense
    }

    /// Along-axis coordinate of spot position `spot_px` (inverse of [`EpipolarLine::spot_px_at`]).
    #[inline]
    pub fn along_at(&self, spot_px: f64) -> f64 {
        self.along_origin() + spot_px / (libm::sqrt(1.0 + self.k * self.k) * self.sense)
    }

    /// The point `(column, row)` at spot position `spot_px`.
    pub fn point_at(&self, spot_px: f64) -> (f64, f64) {
        let u = self.along_at(spot_px);
        let v = self.across_at(u);
        if self.steep { (v, u) } else { (u, v) }
    }

    /// Perpendicular distance of `(x, y)` from the line, pixels.
    pub fn distance_px(&self, p: (f64, f64)) -> f64 {
        let (s, c) = (libm::sin(self.angle_rad), libm::cos(self.angle_rad));
        ((p.0 - self.origin.0) * s - (p.1 - self.origin.1) * c).abs()
    }

    /// Pixels along the line inside a `width` x `height` frame (its chord).
    pub fn chord_px(&self, width: usize, height: usize) -> f64 {
        let (n_along, n_across) = if self.steep { (height, width) } else { (width, height) };
        // The along-axis span whose across coordinate stays in the frame.
        let (mut lo, mut hi) = (0.0f64, n_along as f64 - 1.0);
        if self.k != 0.0 {
            let a = self.along_origin() + (-0.5 - self.across_at(self.along_origin())) / self.k;
            let b =
                self.along_origin() + (n_across as f64 - 0.5 - self.across_at(self.along_origin())) / self.k;
            lo = lo.max(a.min(b));
            hi = hi.min(a.max(b));
        }
        ((hi - lo).max(0.0) + 1.0) * libm::sqrt(1.0 + self.k * self.k)
    }

    /// Whether every field is finite.
    pub fn is_finite(&self) -> bool {
        self.origin.0.is_finite() && self.origin.1.is_finite() && self.angle_rad.is_finite()
    }
}

/// Detector settings.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SpotConfig {
    /// Rows searched on each side of the line (the paper's 10).
    pub band_rows: usize,
    /// Matched-filter scales `(Tg, T)`, pixels.
    pub scales: [(usize, usize); 3],
    /// Share of columns kept as candidates (the paper's 10 %).
    pub candidate_fraction: f64,
    /// Smallest peak above the local background for a return, grey levels.
    pub min_contrast: f64,
    /// Spread of the spot's row about the line (calibration error), pixels.
    pub row_sigma_px: f64,
    /// Expected spot width (full width at half maximum, Eq 6 plus optics blur), pixels.
    pub expected_fwhm_px: f64,
    /// Spread of the spot's position between frames used by the temporal prior, pixels
    /// (0 disables the prior).
    pub track_sigma_px: f64,
    /// Smallest combined score for a return: below it the best candidate looks nothing like the
    /// spot (a lamp's glow), and the frame is reported as "no return".
    pub min_score: f64,
}

impl Default for SpotConfig {
    fn default() -> Self {
        SpotConfig {
            band_rows: 10,
            scales: [(2, 5), (4, 8), (6, 11)],
            candidate_fraction: 0.10,
            min_contrast: 12.0,
            row_sigma_px: 1.5,
            expected_fwhm_px: 3.0,
            track_sigma_px: 40.0,
            min_score: 0.25,
        }
    }
}

/// Exposure statistics of the band (for light compensation).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct BandStats {
    /// Pixels in 252..=255.
    pub n1: u32,
    /// Pixels in 248..=251.
    pub n2: u32,
    /// Brightest pixel.
    pub max: u8,
    /// Pixels in the band.
    pub pixels: u32,
}

/// A laser return.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Detection {
    /// Column of the spot (sub-pixel for a shallow line, the winning column for a steep one).
    pub x_px: f64,
    /// Row of the spot (the winning row for a shallow line, sub-pixel for a steep one).
    pub y_px: f64,
    /// Offset along the line from the principal point, pixels (the `d` of Eq 1, in pixels).
    pub spot_px: f64,
    /// Combined score, 0..=1.
    pub score: f64,
    /// Matched-filter response of the winner, Eq (5).
    pub filter: f64,
    /// Index of the winning scale.
    pub scale: usize,
    /// Peak above the background, grey levels.
    pub contrast: f64,
}

/// Per-frame outcome.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FrameResult {
    /// The return, or `None` for "no return".
    pub detection: Option<Detection>,
    /// Band exposure counts.
    pub stats: BandStats,
}

/// The laser-return detector, with its buffers.
#[derive(Clone)]
pub struct SpotDetector {
    cfg: SpotConfig,
    prof: [u8; MAX_WIDTH],
    band_rows: usize,
    /// Pixels along the line's axis in the last band (columns, or rows for a steep line).
    len: usize,
    /// Whether the last band was walked along rows.
    steep: bool,
    s1: [u32; MAX_WIDTH + 1],
    s2: [u32; MAX_WIDTH + 1],
    /// Recent spot columns (a ring), for the temporal prior.
    recent: [f64; RECENT],
    recent_n: usize,
    /// Columns where a return can land (from the range model's plausible ranges).
    columns: (f64, f64),
}

const RECENT: usize = 5;

impl core::fmt::Debug for SpotDetector {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.debug_struct("SpotDetector").field("cfg", &self.cfg).field("columns", &self.columns).finish()
    }
}

impl SpotDetector {
    /// A detector.
    pub fn new(cfg: SpotConfig) -> Self {
        SpotDetector {
            cfg,
            prof: [0; MAX_WIDTH],
            band_rows: 0,
            len: 0,
            steep: false,
            s1: [0; MAX_WIDTH + 1],
            s2: [0; MAX_WIDTH + 1],
            recent: [0.0; RECENT],
            recent_n: 0,
            columns: (f64::NEG_INFINITY, f64::INFINITY),
        }
    }

    /// Only look for the return between these columns (rows, for a steep line: the along-axis
    /// coordinates of [`EpipolarLine::along_at`]): where the range model puts the plausible
    /// ranges (e.g. 0.25 m to 10 m). A distractor outside cannot win.
    pub fn set_search_columns(&mut self, lo: f64, hi: f64) {
        self.columns = (lo.min(hi), lo.max(hi));
    }

    /// The temporal prior's centre: the median of the recent spot columns.
    fn track_centre(&self) -> Option<f64> {
        let n = self.recent_n.min(RECENT);
        if n == 0 {
            return None;
        }
        let mut v = [0.0; RECENT];
        v[..n].copy_from_slice(&self.recent[..n]);
        v[..n].sort_unstable_by(f64::total_cmp);
        Some(v[n / 2])
    }

    /// The settings.
    pub fn config(&self) -> &SpotConfig {
        &self.cfg
    }

    /// Forget the previous frames (after a gap, or a new sequence).
    pub fn reset(&mut self) {
        self.recent_n = 0;
    }

    /// Pass 1: maxima across the band at each pixel along the line (per column, or per row
    /// for a steep line) and the exposure counts.
    fn band(&mut self, img: &GrayView, line: &EpipolarLine, band_rows: usize) -> BandStats {
        self.steep = line.is_steep();
        if self.steep {
            return self.band_steep(img, line, band_rows);
        }
        let w = img.width().min(MAX_WIDTH);
        self.len = w;
        let h = img.height() as i64;
        let br = band_rows as i64;
        let mut st = BandStats::default();
        self.prof[..w].fill(0);
        self.band_rows = band_rows;
        // Walk the line in runs of columns sharing the same centre row.
        let mut x0 = 0;
        while x0 < w {
            let yc = libm::round(line.y_at(x0 as f64)) as i64;
            let mut x1 = x0 + 1;
            while x1 < w && libm::round(line.y_at(x1 as f64)) as i64 == yc {
                x1 += 1;
            }
            for k in -br..=br {
                let y = yc + k;
                if y < 0 || y >= h {
                    continue;
                }
                let r = &img.row(y as usize)[x0..x1];
                let p = &mut self.prof[x0..x1];
                let (mut n1, mut n2) = (0u32, 0u32);
                // Kept simple so that it vectorises: the row of each maximum is looked up later,
                // for the few columns that become candidates.
                for (&v, pm) in r.iter().zip(p.iter_mut()) {
                    n1 += (v >= 252) as u32;
                    n2 += (v.wrapping_sub(248) < 4) as u32;
                    *pm = (*pm).max(v);
                }
                st.n1 += n1;
                st.n2 += n2;
                st.pixels += r.len() as u32;
            }
            x0 = x1;
        }
        st.max = self.prof[..w].iter().copied().max().unwrap_or(0);
        st
    }

    /// Pass 1 for a steep line: the band at each row is a run of that row's pixels.
    fn band_steep(&mut self, img: &GrayView, line: &EpipolarLine, band_rows: usize) -> BandStats {
        let h = img.height().min(MAX_WIDTH);
        let w = img.width() as i64;
        let br = band_rows as i64;
        let mut st = BandStats::default();
        self.len = h;
        self.band_rows = band_rows;
        for y in 0..h {
            let xc = libm::round(line.across_at(y as f64)) as i64;
            let (a, b) = ((xc - br).max(0), (xc + br).min(w - 1));
            let mut m = 0u8;
            if a <= b {
                for &v in &img.row(y)[a as usize..=b as usize] {
                    st.n1 += (v >= 252) as u32;
                    st.n2 += (v.wrapping_sub(248) < 4) as u32;
                    m = m.max(v);
                }
                st.pixels += (b - a + 1) as u32;
            }
            self.prof[y] = m;
        }
        st.max = self.prof[..h].iter().copied().max().unwrap_or(0);
        st
    }

    /// The pixel at along-axis coordinate `u` and across-axis coordinate `v` of the last band's
    /// orientation, `None` off the frame.
    #[inline]
    fn pix(&self, img: &GrayView, u: i64, v: i64) -> Option<u8> {
        let (x, y) = if self.steep { (v, u) } else { (u, v) };
        ((0..img.width() as i64).contains(&x) && (0..img.height() as i64).contains(&y))
            .then(|| img.get(x as usize, y as usize))
    }

    /// Detect the laser return in `img` near `line`.
    pub fn detect(&mut self, img: &GrayView, line: &EpipolarLine) -> FrameResult {
        let mut stats = self.band(img, line, self.cfg.band_rows);
        let detection = self.find(img, line, self.cfg.row_sigma_px);
        if let Some(d) = detection {
            let u = if self.steep { d.y_px } else { d.x_px };
            self.recent[self.recent_n % RECENT] = u;
            self.recent_n += 1;
            // Expose for the spot itself: count N1 and N2 around it, so that a lamp elsewhere on
            // the band does not dim the spot (the whole band when there is no spot).
            stats = spot_stats(img, line, u, self.cfg.band_rows);
        }
        FrameResult { detection, stats }
    }

    /// Image-wide search, for self-calibration: the best spot anywhere in the frame, with no
    /// line to favour (the row prior and the temporal prior are off). Searches along the rows
    /// (the spot's column is located to sub-pixel precision, for a line that runs across the
    /// image); [`SpotDetector::detect_anywhere_along`] searches either way.
    pub fn detect_anywhere(&mut self, img: &GrayView) -> Option<Detection> {
        self.detect_anywhere_along(img, false)
    }

    /// Image-wide search along the rows (`steep == false`: every column's maximum, the spot's
    /// column to sub-pixel precision) or down the columns (`steep == true`: every row's maximum,
    /// the spot's row to sub-pixel precision, for a line that runs up and down the image).
    pub fn detect_anywhere_along(&mut self, img: &GrayView, steep: bool) -> Option<Detection> {
        let (w, h) = (img.width(), img.height());
        let (line, half) = if steep {
            (
                EpipolarLine::new(
                    ((w as f64 - 1.0) / 2.0, (h as f64 - 1.0) / 2.0),
                    core::f64::consts::FRAC_PI_2,
                ),
                w.div_ceil(2),
            )
        } else {
            (EpipolarLine::horizontal(w, (h as f64 - 1.0) / 2.0), h.div_ceil(2))
        };
        let (saved_n, saved_cols) = (self.recent_n, self.columns);
        self.recent_n = 0;
        self.columns = (f64::NEG_INFINITY, f64::INFINITY);
        self.band(img, &line, half);
        let d = self.find(img, &line, f64::INFINITY);
        self.recent_n = saved_n;
        self.columns = saved_cols;
        d
    }

    fn find(&mut self, img: &GrayView, line: &EpipolarLine, row_sigma: f64) -> Option<Detection> {
        let w = self.len;
        let cfg = self.cfg;
        // Running sums of l and l^2.
        self.s1[0] = 0;
        self.s2[0] = 0;
        let mut hist = [0u32; 256];
        for x in 0..w {
            let v = self.prof[x] as u32;
            self.s1[x + 1] = self.s1[x] + v;
            self.s2[x + 1] = self.s2[x] + v * v;
            hist[v as usize] += 1;
        }
        // Candidate threshold: the 10 % brightest columns.
        let want = ((w as f64 * cfg.candidate_fraction) as u32).max(1);
        let (mut acc, mut thr) = (0u32, 255usize);
        while thr > 0 {
            acc += hist[thr];
            if acc >= want {
                break;
            }
            thr -= 1;
        }
        // Background: the median column maximum.
        let (mut acc, mut median) = (0u32, 0usize);
        for (v, &c) in hist.iter().enumerate() {
            acc += c;
            if acc * 2 >= w as u32 {
                median = v;
                break;
            }
        }
        let mut best: Option<Scored> = None;
        let big_t = cfg.scales.iter().map(|s| s.1).max().unwrap_or(11);
        let first = big_t.max(libm::ceil(self.columns.0.max(0.0)) as usize);
        let last =
            w.saturating_sub(big_t).min(libm::floor(self.columns.1.min(w as f64)).max(0.0) as usize + 1);
        for x in first..last {
            let v = self.prof[x] as usize;
            if v < thr || v < self.prof[x - 1] as usize || v < self.prof[x + 1] as usize {
                continue; // not a candidate, or not a local maximum
            }
            // Matched filters at each scale; keep the best.
            let (mut f_best, mut scale) = (0.0f64, 0usize);
            for (i, &(tg, t)) in cfg.scales.iter().enumerate() {
                let inner = (self.s1[x + tg + 1] - self.s1[x - tg]) as f64;
                let energy = (self.s2[x + t + 1] - self.s2[x - t]) as f64;
                if energy <= 0.0 {
                    continue;
                }
                let f = inner / libm::sqrt((2 * tg + 1) as f64 * energy);
                if f > f_best {
                    f_best = f;
                    scale = i;
                }
            }
            let Some(c) = self.weigh(img, line, x, (f_best, scale), median as f64, row_sigma) else {
                continue;
            };
            if best.is_none_or(|b| c.score > b.score) {
                best = Some(c);
            }
        }
        // Only the winner is located to sub-pixel precision.
        best.and_then(|c| self.locate(img, line, &c))
    }

    /// Offset across the line of the band pixel that holds along-axis position `x`'s maximum
    /// (rows for a shallow line, columns for a steep one).
    fn row_of(&self, img: &GrayView, line: &EpipolarLine, x: usize) -> i64 {
        let yc = libm::round(line.across_at(x as f64)) as i64;
        let br = self.band_rows as i64;
        let target = self.prof[x];
        // Nearest to the line first, so that ties favour the line.
        for d in 0..=br {
            for k in [d, -d] {
                if self.pix(img, x as i64, yc + k) == Some(target) {
                    return k;
                }
            }
        }
        0
    }

    /// Weigh a candidate by what else is known.
    fn weigh(
        &self,
        img: &GrayView,
        line: &EpipolarLine,
        x: usize,
        (filter, scale): (f64, usize),
        background: f64,
        row_sigma: f64,
    ) -> Option<Scored> {
        let cfg = &self.cfg;
        let w = self.len;
        let peak = self.prof[x] as f64;
        // Local background: the lower of the two flanks just outside the largest window.
        let t = cfg.scales[2].1;
        let lo = x.saturating_sub(t + 4);
        let hi = (x + t + 4).min(w - 1);
        let flank = |a: usize, b: usize| -> f64 {
            let n = (b - a + 1) as f64;
            (self.s1[b + 1] - self.s1[a]) as f64 / n
        };
        let left = flank(lo, x.saturating_sub(t).max(lo));
        let right = flank((x + t).min(hi), hi);
        let local_bg = left.min(right).max(background.min(peak));
        let contrast = peak - local_bg;
        if contrast < cfg.min_contrast {
            return None;
        }
        // Width: full width at half maximum of the profile.
        let half = local_bg + contrast / 2.0;
        let mut a = x;
        while a > 0 && self.prof[a - 1] as f64 > half && x - a < 40 {
            a -= 1;
        }
        let mut b = x;
        while b + 1 < w && self.prof[b + 1] as f64 > half && b - x < 40 {
            b += 1;
        }
        let fwhm = (b - a + 1) as f64;
        // Row (column, for a steep line) on the line.
        let y_line = line.across_at(x as f64);
        let k = self.row_of(img, line, x) as f64;
        let dy = libm::round(y_line) + k - y_line;
        // The weights: each in 0..=1.
        let w_row = libm::exp(-0.5 * (dy / row_sigma) * (dy / row_sigma));
        let wr = fwhm / cfg.expected_fwhm_px;
        let w_width = if wr > 1.0 { libm::exp(-0.5 * ((wr - 1.0) / 0.8) * ((wr - 1.0) / 0.8)) } else { 1.0 };
        let w_scale = [1.0, 0.85, 0.6][scale.min(2)];
        let w_sat = if peak >= 252.0 { 0.6 } else { 1.0 };
        let w_contrast = 1.0 - libm::exp(-contrast / 25.0);
        let w_track = match self.track_centre() {
            Some(lx) if cfg.track_sigma_px > 0.0 => {
                let e = (x as f64 - lx) / cfg.track_sigma_px;
                0.5 + 0.5 * libm::exp(-0.5 * e * e)
            }
            _ => 1.0,
        };
        let score = filter * w_row * w_width * w_scale * w_sat * w_contrast * w_track;
        (score >= cfg.min_score).then_some(Scored { x, score, filter, scale, contrast, local_bg })
    }

    /// Sub-pixel position of a weighed candidate.
    fn locate(&self, img: &GrayView, line: &EpipolarLine, c: &Scored) -> Option<Detection> {
        let Scored { x, score, filter, scale, contrast, local_bg } = *c;
        let cfg = &self.cfg;
        let w = self.len;
        let y_line = line.across_at(x as f64);
        // Sub-pixel centroid, Eq (7): over the segment above a tenth of the peak (within the
        // winning window), summed over the spot's rows, background removed.
        let tt = cfg.scales[scale].1;
        let tenth = local_bg + contrast / 10.0;
        let mut a = x;
        while a > 0 && x - a < tt && self.prof[a - 1] as f64 > tenth {
            a -= 1;
        }
        let mut b = x;
        while b + 1 < w && b - x < tt && self.prof[b + 1] as f64 > tenth {
            b += 1;
        }
        let yc = libm::round(y_line) as i64 + self.row_of(img, line, x);
        // Background under the spot: from rows 4-6 away on both sides, per column, smoothed to a
        // straight line across the window (a lamp's glow nearby slopes; a flat estimate would
        // pull the centroid up the slope).
        let (lo_c, hi_c) = (a.saturating_sub(2), (b + 2).min(w - 1));
        let (mut n, mut sx, mut sy, mut sxx, mut sxy) = (0.0, 0.0, 0.0, 0.0, 0.0);
        for xx in lo_c..=hi_c {
            let (mut cs, mut cn) = (0.0, 0.0);
            for dy in [-6i64, -5, -4, 4, 5, 6] {
                if let Some(v) = self.pix(img, xx as i64, yc + dy) {
                    cs += v as f64;
                    cn += 1.0;
                }
            }
            if cn > 0.0 {
                let (x, v) = (xx as f64 - x as f64, cs / cn);
                n += 1.0;
                sx += x;
                sy += v;
                sxx += x * x;
                sxy += x * v;
            }
        }
        let (bg0, bg1) = if n >= 2.0 && (n * sxx - sx * sx).abs() > 1e-9 {
            let slope = (n * sxy - sx * sy) / (n * sxx - sx * sx);
            ((sy - slope * sx) / n, slope)
        } else {
            (local_bg, 0.0)
        };
        // Column sums over the spot's rows, background removed.
        let col = |xx: usize| -> f64 {
            let bg = bg0 + bg1 * (xx as f64 - x as f64);
            let mut v = 0.0;
            for dy in -2i64..=2 {
                if let Some(p) = self.pix(img, xx as i64, yc + dy) {
                    v += p as f64 - bg;
                }
            }
            v
        };
        // Eq (7) on a window of the segment's half-width, re-centred on the centroid (with
        // fractional edge pixels) so that the window does not pull the estimate to the
        // brightest pixel.
        let half_w = 0.5 * (b - a + 1) as f64;
        let mut xc = 0.5 * (a + b) as f64;
        let (mut sw, mut swx) = (0.0, 0.0);
        for _ in 0..3 {
            let (lo, hi) = (xc - half_w, xc + half_w);
            let (first, last) =
                (libm::floor(lo + 0.5).max(0.0) as usize, (libm::floor(hi + 0.5) as usize).min(w - 1));
            sw = 0.0;
            swx = 0.0;
            for xx in first..=last {
                let (p0, p1) = (xx as f64 - 0.5, xx as f64 + 0.5);
                let cover = (p1.min(hi) - p0.max(lo)).clamp(0.0, 1.0);
                let v = col(xx).max(0.0) * cover;
                sw += v;
                swx += v * xx as f64;
            }
            if sw <= 0.0 {
                return None;
            }
            xc = swx / sw;
        }
        let xc = swx / sw;
        let (x_px, y_px) = if self.steep { (yc as f64, xc) } else { (xc, yc as f64) };
        Some(Detection { x_px, y_px, spot_px: line.spot_px_at(xc), score, filter, scale, contrast })
    }
}

/// A candidate with its weights applied.
#[derive(Clone, Copy, Debug)]
struct Scored {
    x: usize,
    score: f64,
    filter: f64,
    scale: usize,
    contrast: f64,
    local_bg: f64,
}

/// N1, N2 and the maximum in a window of 33 pixels along the line around the spot (at
/// along-axis coordinate `u`), over the band.
fn spot_stats(img: &GrayView, line: &EpipolarLine, u: f64, band_rows: usize) -> BandStats {
    let (w, h) = (img.width(), img.height());
    let mut st = BandStats::default();
    let mut count = |v: u8| {
        st.n1 += (v >= 252) as u32;
        st.n2 += (248..=251).contains(&v) as u32;
        st.max = st.max.max(v);
        st.pixels += 1;
    };
    let vc = libm::round(line.across_at(u)) as i64;
    let br = band_rows as i64;
    if line.is_steep() {
        let (y0, y1) = ((u as usize).saturating_sub(16), (u as usize + 16).min(h - 1));
        let (x0, x1) = ((vc - br).max(0), (vc + br).min(w as i64 - 1));
        if x0 <= x1 {
            for y in y0..=y1 {
                img.row(y)[x0 as usize..=x1 as usize].iter().for_each(|&v| count(v));
            }
        }
    } else {
        let (x0, x1) = ((u as usize).saturating_sub(16), (u as usize + 16).min(w - 1));
        for y in (vc - br).max(0)..=(vc + br).min(h as i64 - 1) {
            img.row(y as usize)[x0..=x1].iter().for_each(|&v| count(v));
        }
    }
    st
}

/// The straightforward reference: the brightest pixel of the band, then the intensity centroid
/// of its neighbourhood. What the matched filters are measured against.
pub fn brightest_pixel(
    img: &GrayView,
    line: &EpipolarLine,
    band_rows: usize,
    min_contrast: f64,
) -> Option<Detection> {
    let steep = line.is_steep();
    let (w, h) = (img.width() as i64, img.height() as i64);
    let (n_along, n_across) = if steep { (h, w) } else { (w, h) };
    let at = |u: i64, v: i64| -> Option<u8> {
        let (x, y) = if steep { (v, u) } else { (u, v) };
        ((0..w).contains(&x) && (0..h).contains(&y)).then(|| img.get(x as usize, y as usize))
    };
    let (mut best, mut bu, mut bv) = (0u8, 0i64, 0i64);
    let mut sum = 0u64;
    let mut n = 0u64;
    for u in 0..n_along {
        let vc = libm::round(line.across_at(u as f64)) as i64;
        for k in -(band_rows as i64)..=(band_rows as i64) {
            let Some(v) = at(u, vc + k) else { continue };
            sum += v as u64;
            n += 1;
            if v > best {
                best = v;
                bu = u;
                bv = vc + k;
            }
        }
    }
    let mean = sum as f64 / n.max(1) as f64;
    if (best as f64 - mean) < min_contrast {
        return None;
    }
    let (mut sw, mut swu) = (0.0, 0.0);
    for v in (bv - 2).max(0)..=(bv + 2).min(n_across - 1) {
        for u in (bu - 4).max(0)..=(bu + 4).min(n_along - 1) {
            let p = at(u, v).map_or(0.0, |p| p as f64) - mean;
            if p > 0.0 {
                sw += p;
                swu += p * u as f64;
            }
        }
    }
    let uc = if sw > 0.0 { swu / sw } else { bu as f64 };
    let (x_px, y_px) = if steep { (bv as f64, uc) } else { (uc, bv as f64) };
    Some(Detection {
        x_px,
        y_px,
        spot_px: line.spot_px_at(uc),
        score: 1.0,
        filter: 1.0,
        scale: 0,
        contrast: best as f64 - mean,
    })
}

#[cfg(test)]
mod tests;
