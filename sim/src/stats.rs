//! The one statistics module of the simulation, evaluation and benchmark: order statistics of
//! timing and metric samples. Conventions: the median of an even count is the mean of the two
//! middle values; percentiles are nearest-rank (the smallest sample with at least q of the
//! samples at or below it); every function returns NaN for an empty slice, and callers that
//! write JSON decide what an empty sample means there.

/// The samples sorted ascending (NaNs last, by `total_cmp`).
fn sorted(v: &[f64]) -> Vec<f64> {
    let mut s = v.to_vec();
    s.sort_by(f64::total_cmp);
    s
}

fn median_of_sorted(s: &[f64]) -> f64 {
    let n = s.len();
    match n {
        0 => f64::NAN,
        _ if n % 2 == 1 => s[n / 2],
        _ => 0.5 * (s[n / 2 - 1] + s[n / 2]),
    }
}

fn percentile_of_sorted(s: &[f64], q: f64) -> f64 {
    if s.is_empty() {
        return f64::NAN;
    }
    let n = s.len();
    let rank = ((q * n as f64).ceil() as usize).clamp(1, n);
    s[rank - 1]
}

/// Median (NaN for an empty slice).
pub fn median(v: &[f64]) -> f64 {
    median_of_sorted(&sorted(v))
}

/// Nearest-rank percentile, `q` in [0, 1] (NaN for an empty slice).
pub fn percentile(v: &[f64], q: f64) -> f64 {
    percentile_of_sorted(&sorted(v), q)
}

/// Median, p90 (nearest rank) and max of `v` (NaN for an empty slice).
pub fn percentiles(v: &[f64]) -> (f64, f64, f64) {
    let s = sorted(v);
    (median_of_sorted(&s), percentile_of_sorted(&s, 0.9), s.last().copied().unwrap_or(f64::NAN))
}

/// Arithmetic mean (NaN for an empty slice).
pub fn mean(v: &[f64]) -> f64 {
    if v.is_empty() {
        f64::NAN
    } else {
        v.iter().sum::<f64>() / v.len() as f64
    }
}

/// `x`, or `0.0` if `x` is NaN: for counts and times of an empty sample written to JSON.
pub fn or_zero(x: f64) -> f64 {
    if x.is_nan() {
        0.0
    } else {
        x
    }
}
