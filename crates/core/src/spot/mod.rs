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

/// The epipolar line in pixel coordinates: `y = y_at_cx + slope (x - cx)`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct EpipolarLine {
    /// Column of the principal point.
    pub cx: f64,
    /// Row of the line at `cx`.
    pub y_at_cx: f64,
    /// Rows per column.
    pub slope: f64,
}

impl EpipolarLine {
    /// A horizontal line through row `y` for an image `width` wide (principal point centred).
    pub fn horizontal(width: usize, y: f64) -> Self {
        EpipolarLine { cx: (width as f64 - 1.0) / 2.0, y_at_cx: y, slope: 0.0 }
    }

    /// Row of the line at column `x`.
    #[inline]
    pub fn y_at(&self, x: f64) -> f64 {
        self.y_at_cx + self.slope * (x - self.cx)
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
    /// Sub-pixel column of the spot.
    pub x_px: f64,
    /// Row of the spot.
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
            s1: [0; MAX_WIDTH + 1],
            s2: [0; MAX_WIDTH + 1],
            recent: [0.0; RECENT],
            recent_n: 0,
            columns: (f64::NEG_INFINITY, f64::INFINITY),
        }
    }

    /// Only look for the return between these columns: where the range model puts the
    /// plausible ranges (e.g. 0.25 m to 10 m). A distractor outside cannot win.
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

    /// Pass 1: column maxima of the band and the exposure counts.
    fn band(&mut self, img: &GrayView, line: &EpipolarLine, band_rows: usize) -> BandStats {
        let w = img.width().min(MAX_WIDTH);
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

    /// Detect the laser return in `img` near `line`.
    pub fn detect(&mut self, img: &GrayView, line: &EpipolarLine) -> FrameResult {
        let mut stats = self.band(img, line, self.cfg.band_rows);
        let detection = self.find(img, line, self.cfg.row_sigma_px);
        if let Some(d) = detection {
            self.recent[self.recent_n % RECENT] = d.x_px;
            self.recent_n += 1;
            // Expose for the spot itself: count N1 and N2 around it, so that a lamp elsewhere on
            // the band does not dim the spot (the whole band when there is no spot).
            stats = spot_stats(img, line, d.x_px, self.cfg.band_rows);
        }
        FrameResult { detection, stats }
    }

    /// Image-wide search, for self-calibration: the best spot anywhere in the frame, with no
    /// line to favour (the row prior and the temporal prior are off).
    pub fn detect_anywhere(&mut self, img: &GrayView) -> Option<Detection> {
        let h = img.height();
        let line = EpipolarLine::horizontal(img.width(), (h as f64 - 1.0) / 2.0);
        let half = h.div_ceil(2);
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
        let w = img.width().min(MAX_WIDTH);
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

    /// Offset from the line's row of the band pixel that holds column `x`'s maximum.
    fn row_of(&self, img: &GrayView, line: &EpipolarLine, x: usize) -> i64 {
        let yc = libm::round(line.y_at(x as f64)) as i64;
        let br = self.band_rows as i64;
        let h = img.height() as i64;
        let target = self.prof[x];
        // Nearest to the line first, so that ties favour the line.
        for d in 0..=br {
            for k in [d, -d] {
                let y = yc + k;
                if (0..h).contains(&y) && img.get(x, y as usize) == target {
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
        let w = img.width().min(MAX_WIDTH);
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
        // Row on the line.
        let y_line = line.y_at(x as f64);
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
        let w = img.width().min(MAX_WIDTH);
        let y_line = line.y_at(x as f64);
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
        let h = img.height() as i64;
        // Background under the spot: from rows 4-6 away on both sides, per column, smoothed to a
        // straight line across the window (a lamp's glow nearby slopes; a flat estimate would
        // pull the centroid up the slope).
        let (lo_c, hi_c) = (a.saturating_sub(2), (b + 2).min(w - 1));
        let (mut n, mut sx, mut sy, mut sxx, mut sxy) = (0.0, 0.0, 0.0, 0.0, 0.0);
        for xx in lo_c..=hi_c {
            let (mut cs, mut cn) = (0.0, 0.0);
            for dy in [-6i64, -5, -4, 4, 5, 6] {
                let y = yc + dy;
                if y >= 0 && y < h {
                    cs += img.get(xx, y as usize) as f64;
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
                let y = yc + dy;
                if y >= 0 && y < h {
                    v += img.get(xx, y as usize) as f64 - bg;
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
        Some(Detection {
            x_px: xc,
            y_px: yc as f64,
            spot_px: (xc - line.cx) * libm::sqrt(1.0 + line.slope * line.slope),
            score,
            filter,
            scale,
            contrast,
        })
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

/// N1, N2 and the maximum in a window of 33 columns around the spot, over the band's rows.
fn spot_stats(img: &GrayView, line: &EpipolarLine, x: f64, band_rows: usize) -> BandStats {
    let w = img.width();
    let h = img.height() as i64;
    let (x0, x1) = ((x as usize).saturating_sub(16), (x as usize + 16).min(w - 1));
    let yc = libm::round(line.y_at(x)) as i64;
    let mut st = BandStats::default();
    for y in (yc - band_rows as i64).max(0)..=(yc + band_rows as i64).min(h - 1) {
        for &v in &img.row(y as usize)[x0..=x1] {
            st.n1 += (v >= 252) as u32;
            st.n2 += (248..=251).contains(&v) as u32;
            st.max = st.max.max(v);
            st.pixels += 1;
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
    let w = img.width();
    let h = img.height() as i64;
    let (mut best, mut bx, mut by) = (0u8, 0usize, 0i64);
    let mut sum = 0u64;
    let mut n = 0u64;
    for x in 0..w {
        let yc = libm::round(line.y_at(x as f64)) as i64;
        for k in -(band_rows as i64)..=(band_rows as i64) {
            let y = yc + k;
            if y < 0 || y >= h {
                continue;
            }
            let v = img.get(x, y as usize);
            sum += v as u64;
            n += 1;
            if v > best {
                best = v;
                bx = x;
                by = y;
            }
        }
    }
    let mean = sum as f64 / n.max(1) as f64;
    if (best as f64 - mean) < min_contrast {
        return None;
    }
    let (mut sw, mut swx) = (0.0, 0.0);
    for y in (by - 2).max(0)..=(by + 2).min(h - 1) {
        for x in bx.saturating_sub(4)..=(bx + 4).min(w - 1) {
            let v = img.get(x, y as usize) as f64 - mean;
            if v > 0.0 {
                sw += v;
                swx += v * x as f64;
            }
        }
    }
    let xc = if sw > 0.0 { swx / sw } else { bx as f64 };
    Some(Detection {
        x_px: xc,
        y_px: by as f64,
        spot_px: (xc - line.cx) * libm::sqrt(1.0 + line.slope * line.slope),
        score: 1.0,
        filter: 1.0,
        scale: 0,
        contrast: best as f64 - mean,
    })
}

#[cfg(test)]
mod tests;
