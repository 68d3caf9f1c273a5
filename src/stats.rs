//! Descriptive statistics shared by several domains.

/// `count / over`, NaN when there is nothing to divide by (a rate that is undefined, not 0).
pub fn rate(count: f64, over: f64) -> f64 {
    if over > 0.0 { count / over } else { f64::NAN }
}

/// Percentile `q` in [0, 100] of sorted data with linear interpolation between closest ranks
/// (numpy's default `method="linear"`).
pub fn percentile(sorted: &[f64], q: f64) -> f64 {
    match sorted.len() {
        0 => f64::NAN,
        1 => sorted[0],
        n => {
            let rank = q / 100.0 * (n - 1) as f64;
            let lo = rank.floor() as usize;
            let hi = rank.ceil() as usize;
            let frac = rank - lo as f64;
            sorted[lo] + (sorted[hi] - sorted[lo]) * frac
        }
    }
}
