//! Aligning streams sampled at different times: DTW on timestamp sequences (what the paper
//! does), an as-of join with a tolerance (pandas `merge_asof`), and tf2-style interpolation
//! (linear translation, slerp rotation), plus the rigid transforms they combine.

pub mod dtw;
pub mod survey;
pub mod transform;

pub use transform::Transform;

/// How each target sample finds its source sample.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum AsofDirection {
    /// The last source sample at or before the target (pandas' default).
    Backward,
    /// The first source sample at or after the target.
    Forward,
    /// Whichever is closer (ties go backward).
    Nearest,
}

/// pandas `merge_asof(target, source, direction=…, tolerance=…, allow_exact_matches=True)`:
/// for each target time, the index of its source sample, or `None` when none lies within
/// `tolerance`. Both slices must be sorted.
pub fn asof(
    target: &[f64],
    source: &[f64],
    direction: AsofDirection,
    tolerance: f64,
) -> Vec<Option<usize>> {
    target
        .iter()
        .map(|&t| {
            // First source index with time > t.
            let after = source.partition_point(|&s| s <= t);
            let back = after.checked_sub(1);
            // First index with time >= t.
            let fwd_i = source.partition_point(|&s| s < t);
            let fwd = (fwd_i < source.len()).then_some(fwd_i);
            let pick = match direction {
                AsofDirection::Backward => back,
                AsofDirection::Forward => fwd,
                AsofDirection::Nearest => match (back, fwd) {
                    (Some(b), Some(f)) => {
                        if (t - source[b]) <= (source[f] - t) {
                            Some(b)
                        } else {
                            Some(f)
                        }
                    }
                    (b, f) => b.or(f),
                },
            };
            pick.filter(|&k| (source[k] - t).abs() <= tolerance)
        })
        .collect()
}

/// tf2's lookup at `t`: the two samples around `t`, blended (translation linearly, rotation by
/// slerp). `None` outside [first, last] time, as tf2 refuses to extrapolate.
pub fn interpolate(times: &[f64], values: &[Transform], t: f64) -> Option<Transform> {
    let n = times.len();
    if n == 0 || t < times[0] || t > times[n - 1] {
        return None;
    }
    let k = times.partition_point(|&s| s <= t);
    if k == 0 {
        return Some(values[0]);
    }
    let i0 = k - 1;
    if i0 + 1 >= n || times[i0] == t {
        return Some(values[i0]);
    }
    let span = times[i0 + 1] - times[i0];
    let f = if span > 0.0 {
        (t - times[i0]) / span
    } else {
        0.0
    };
    Some(values[i0].interpolate(&values[i0 + 1], f))
}

/// Summary of |target time − matched source time| for one alignment stage.
#[derive(Debug, Clone, Default, PartialEq, serde::Serialize)]
pub struct Residuals {
    pub matched: usize,
    pub unmatched: usize,
    /// Mean of (target − source) in seconds: a constant clock offset shows here.
    pub mean_s: f64,
    pub mean_abs_s: f64,
    pub median_abs_s: f64,
    pub p95_abs_s: f64,
    pub max_abs_s: f64,
}

impl Residuals {
    /// From signed offsets (target − source) of matched samples.
    pub fn from_offsets(offsets: &[f64], unmatched: usize) -> Self {
        if offsets.is_empty() {
            return Self {
                unmatched,
                ..Default::default()
            };
        }
        let n = offsets.len() as f64;
        let mut abs: Vec<f64> = offsets.iter().map(|d| d.abs()).collect();
        abs.sort_by(f64::total_cmp);
        let q = |p: f64| {
            // Linear interpolation between order statistics (numpy's default quantile).
            let pos = p * (abs.len() - 1) as f64;
            let lo = pos.floor() as usize;
            let hi = pos.ceil() as usize;
            abs[lo] + (abs[hi] - abs[lo]) * (pos - lo as f64)
        };
        Self {
            matched: offsets.len(),
            unmatched,
            mean_s: offsets.iter().sum::<f64>() / n,
            mean_abs_s: abs.iter().sum::<f64>() / n,
            median_abs_s: q(0.5),
            p95_abs_s: q(0.95),
            max_abs_s: abs[abs.len() - 1],
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn asof_matches_pandas_semantics() {
        let src = [1.0, 2.0, 3.0, 10.0];
        let tgt = [0.5, 2.0, 2.6, 9.0, 11.0];
        assert_eq!(
            asof(&tgt, &src, AsofDirection::Backward, 10.0),
            [None, Some(1), Some(1), Some(2), Some(3)]
        );
        assert_eq!(
            asof(&tgt, &src, AsofDirection::Forward, 10.0),
            [Some(0), Some(1), Some(2), Some(3), None]
        );
        assert_eq!(
            asof(&tgt, &src, AsofDirection::Nearest, 0.5),
            [Some(0), Some(1), Some(2), None, None]
        );
    }

    #[test]
    fn interpolation_refuses_to_extrapolate() {
        let a = Transform::from_xyz_yaw(0.0, 0.0, 0.0, 0.0);
        let b = Transform::from_xyz_yaw(2.0, 4.0, 0.0, std::f64::consts::FRAC_PI_2);
        let times = [1.0, 3.0];
        let m = interpolate(&times, &[a, b], 2.0).unwrap();
        assert!((m.translation[0] - 1.0).abs() < 1e-12);
        assert!((m.translation[1] - 2.0).abs() < 1e-12);
        assert!((m.yaw() - std::f64::consts::FRAC_PI_4).abs() < 1e-12);
        assert!(interpolate(&times, &[a, b], 0.9).is_none());
        assert!(interpolate(&times, &[a, b], 3.1).is_none());
        assert_eq!(interpolate(&times, &[a, b], 3.0), Some(b));
    }

    #[test]
    fn residual_quantiles() {
        let r = Residuals::from_offsets(&[-1.0, 0.0, 1.0, 2.0], 3);
        assert_eq!(r.matched, 4);
        assert_eq!(r.unmatched, 3);
        assert!((r.mean_s - 0.5).abs() < 1e-12);
        assert!((r.median_abs_s - 1.0).abs() < 1e-12);
        assert_eq!(r.max_abs_s, 2.0);
    }
}
