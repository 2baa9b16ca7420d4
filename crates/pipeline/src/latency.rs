//! Latency of a live stage in constant memory: a histogram with logarithmic bins, so that a run
//! of any length keeps the same few kilobytes (a list of every sample's latency grew by 8 bytes
//! a sample per stage) and still reports its median and 99th percentile within 1 %.

/// Smallest latency told apart from 0, seconds.
const MIN_S: f64 = 1e-7;
/// Ratio of a bin's upper to its lower edge: quantiles are told within half of it (1 %).
const RATIO: f64 = 1.02;
/// Bins from [`MIN_S`] to about 110 s.
const BINS: usize = 1050;

/// A latency histogram.
#[derive(Clone, Debug)]
pub struct Histogram {
    counts: Vec<u64>,
    n: u64,
    max_s: f64,
}

impl Default for Histogram {
    fn default() -> Self {
        Histogram { counts: vec![0; BINS], n: 0, max_s: 0.0 }
    }
}

impl Histogram {
    /// Count one latency (negative and NaN count as 0; beyond the last bin, in the last bin).
    pub fn add(&mut self, latency_s: f64) {
        let i = if latency_s > MIN_S { ((latency_s / MIN_S).ln() / RATIO.ln()) as usize + 1 } else { 0 };
        self.counts[i.min(BINS - 1)] += 1;
        self.n += 1;
        if latency_s > self.max_s {
            self.max_s = latency_s;
        }
    }

    /// Latencies counted.
    pub fn len(&self) -> u64 {
        self.n
    }

    /// Whether none was counted.
    pub fn is_empty(&self) -> bool {
        self.n == 0
    }

    /// The `q` quantile (0..=1), seconds: the middle of its bin (0 when empty), never above the
    /// largest latency counted.
    pub fn quantile_s(&self, q: f64) -> f64 {
        if self.n == 0 {
            return 0.0;
        }
        let rank = ((self.n - 1) as f64 * q.clamp(0.0, 1.0)).round() as u64;
        let mut seen = 0;
        for (i, &c) in self.counts.iter().enumerate() {
            seen += c;
            if seen > rank {
                if i == 0 {
                    return 0.0;
                }
                let lower = MIN_S * RATIO.powi(i as i32 - 1);
                return (lower * RATIO.sqrt()).min(self.max_s);
            }
        }
        self.max_s
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn quantiles_are_within_a_percent_of_the_exact_ones() {
        let mut h = Histogram::default();
        let mut v: Vec<f64> =
            (1..=10_000).map(|i| 1e-5 * (1.0 + (i as f64 * 0.37).sin().abs() * i as f64 / 100.0)).collect();
        for &x in &v {
            h.add(x);
        }
        v.sort_by(f64::total_cmp);
        for q in [0.5, 0.99] {
            let exact = v[((v.len() - 1) as f64 * q).round() as usize];
            let got = h.quantile_s(q);
            assert!((got / exact - 1.0).abs() < 0.011, "q {q}: {got} against {exact}");
        }
        assert_eq!(h.len(), 10_000);
    }

    #[test]
    fn empty_zero_and_huge_latencies_are_counted_without_a_panic() {
        let mut h = Histogram::default();
        assert_eq!(h.quantile_s(0.5), 0.0);
        for x in [0.0, -1.0, f64::NAN, 1e9] {
            h.add(x);
        }
        assert_eq!(h.len(), 4);
        assert_eq!(h.quantile_s(0.0), 0.0);
        assert!(h.quantile_s(1.0) > 10.0);
    }
}
