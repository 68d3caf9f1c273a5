//! Small statistical helpers with documented reference semantics.

use serde::Serialize;

/// Two-sided 95 % normal quantile, Φ⁻¹(0.975).
pub const Z_95: f64 = 1.959_963_984_540_054;

/// A two-sided interval around a point estimate.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Interval {
    pub low: f64,
    pub high: f64,
}

/// Wilson score interval for `successes` out of `trials` (the same as
/// `statsmodels.stats.proportion.proportion_confint(method="wilson")` and
/// `scipy.stats.binomtest(...).proportion_ci(method="wilson")`).
pub fn wilson_interval(successes: u64, trials: u64, z: f64) -> Option<Interval> {
    if trials == 0 || successes > trials {
        return None;
    }
    let n = trials as f64;
    let p = successes as f64 / n;
    let z2 = z * z;
    let denom = 1.0 + z2 / n;
    let centre = (p + z2 / (2.0 * n)) / denom;
    let half = z * (p * (1.0 - p) / n + z2 / (4.0 * n * n)).sqrt() / denom;
    Some(Interval {
        low: (centre - half).max(0.0),
        high: (centre + half).min(1.0),
    })
}

pub use crate::stats::percentile;

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn percentile_matches_numpy_linear() {
        let v = [1.0, 2.0, 3.0, 4.0];
        assert_eq!(percentile(&v, 50.0), 2.5);
        assert!((percentile(&v, 2.5) - 1.075).abs() < 1e-12);
        assert!((percentile(&v, 97.5) - 3.925).abs() < 1e-12);
    }

    #[test]
    fn wilson_degenerate_inputs() {
        assert!(wilson_interval(1, 0, Z_95).is_none());
        assert!(wilson_interval(3, 2, Z_95).is_none());
        let all = wilson_interval(10, 10, Z_95).unwrap();
        assert!((all.high - 1.0).abs() < 1e-12);
        assert!(all.low > 0.6 && all.low < 0.75);
    }
}
