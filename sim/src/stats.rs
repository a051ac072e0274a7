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

/// Least-squares line `y = a + b x` through `points`: `(a, b)`; NaN for fewer than two distinct
/// `x` (the slope is then undefined).
pub fn linear_fit(points: &[(f64, f64)]) -> (f64, f64) {
    let n = points.len() as f64;
    let (mx, my) = (points.iter().map(|p| p.0).sum::<f64>() / n, points.iter().map(|p| p.1).sum::<f64>() / n);
    let sxx: f64 = points.iter().map(|p| (p.0 - mx) * (p.0 - mx)).sum();
    let sxy: f64 = points.iter().map(|p| (p.0 - mx) * (p.1 - my)).sum();
    if !(sxx > 0.0) {
        return (f64::NAN, f64::NAN);
    }
    let b = sxy / sxx;
    (my - b * mx, b)
}

/// `x`, or `0.0` if `x` is NaN: for counts and times of an empty sample written to JSON.
pub fn or_zero(x: f64) -> f64 {
    if x.is_nan() {
        0.0
    } else {
        x
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn linear_fit_recovers_a_line_and_refuses_a_vertical_one() {
        let pts: Vec<(f64, f64)> = (0..6).map(|i| (i as f64, 3.0 + 0.5 * i as f64 + if i % 2 == 0 { 0.1 } else { -0.1 })).collect();
        let (a, b) = linear_fit(&pts);
        // sum (x - 2.5) e = -0.3 over sxx = 17.5; the noise has mean zero, so a = 4.25 - 2.5 b
        let slope = 0.5 - 0.3 / 17.5;
        assert!((b - slope).abs() < 1e-12, "slope {b}");
        assert!((a - (4.25 - 2.5 * slope)).abs() < 1e-12, "intercept {a}");
        let (a, b) = linear_fit(&[(1.0, 2.0), (1.0, 3.0)]);
        assert!(a.is_nan() && b.is_nan());
        assert!(linear_fit(&[]).1.is_nan());
    }
}
