//! The paper's fingerprint synchronisation (§ "Fingerprinting Dataset Creation"): align the
//! odometry with the SLAM drift to get corrected poses, pose = (map→odom) ∘ (odom→base_link),
//! then align the corrected poses with the RSSI samples so that each RSSI sample gets a pose.

use super::dtw::{self, DtwError};
use super::{AsofDirection, Residuals, Transform, asof, interpolate};

/// How two streams are aligned.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Method {
    /// DTW on the timestamp sequences (the paper), dtaidistance's Sakoe–Chiba `window`.
    Dtw {
        window: Option<usize>,
        max_cells: u64,
    },
    /// As-of join with a tolerance in seconds.
    Nearest {
        direction: AsofDirection,
        tolerance_s: f64,
    },
    /// tf2 lookup: interpolate both transforms at the RSSI time.
    Interp,
}

pub struct SurveyInput<'a> {
    pub odom_t: &'a [f64],
    pub odom: &'a [Transform],
    /// map→odom samples; `None` when map = odom.
    pub drift: Option<(&'a [f64], &'a [Transform])>,
    pub rssi_t: &'a [f64],
}

#[derive(Debug, Clone, PartialEq)]
pub struct SurveyAlignment {
    /// The map-frame pose for each RSSI sample (`None`: no counterpart within the rules).
    pub pose_of_rssi: Vec<Option<Transform>>,
    /// odom ↔ drift (absent without a drift stream).
    pub drift_residuals: Option<Residuals>,
    /// corrected pose ↔ RSSI.
    pub rssi_residuals: Residuals,
    /// DTW distances (seconds) of the stages, when DTW was used.
    pub dtw_distances: Vec<f64>,
}

fn nearest_index(times: &[f64], t: f64) -> Option<usize> {
    asof(&[t], times, AsofDirection::Nearest, f64::INFINITY)[0]
}

fn match_stage(
    target: &[f64],
    source: &[f64],
    method: Method,
    dtw_distances: &mut Vec<f64>,
) -> Result<Vec<Option<usize>>, DtwError> {
    match method {
        Method::Dtw { window, max_cells } => {
            let r = dtw::warping_path(target, source, window, max_cells)?;
            dtw_distances.push(r.distance);
            Ok(dtw::counterparts(&r, target, source, 0)
                .into_iter()
                .map(Some)
                .collect())
        }
        Method::Nearest {
            direction,
            tolerance_s,
        } => Ok(asof(target, source, direction, tolerance_s)),
        Method::Interp => Ok(target.iter().map(|&t| nearest_index(source, t)).collect()),
    }
}

fn residuals(target: &[f64], source: &[f64], matches: &[Option<usize>]) -> Residuals {
    let offsets: Vec<f64> = matches
        .iter()
        .zip(target)
        .filter_map(|(m, &t)| m.map(|k| t - source[k]))
        .collect();
    Residuals::from_offsets(&offsets, matches.iter().filter(|m| m.is_none()).count())
}

/// Aligns the streams; times are seconds on one clock, each stream sorted.
pub fn align_survey(input: &SurveyInput<'_>, method: Method) -> Result<SurveyAlignment, DtwError> {
    let mut dtw_distances = Vec::new();
    if method == Method::Interp {
        let pose_of_rssi: Vec<Option<Transform>> = input
            .rssi_t
            .iter()
            .map(|&t| {
                let odom = interpolate(input.odom_t, input.odom, t)?;
                match input.drift {
                    Some((dt, d)) => Some(interpolate(dt, d, t)?.compose(&odom)),
                    None => Some(odom),
                }
            })
            .collect();
        let usable = |k: usize| pose_of_rssi[k].is_some();
        let stage = |source: &[f64]| {
            let m: Vec<Option<usize>> = (0..input.rssi_t.len())
                .map(|k| {
                    if usable(k) {
                        nearest_index(source, input.rssi_t[k])
                    } else {
                        None
                    }
                })
                .collect();
            residuals(input.rssi_t, source, &m)
        };
        return Ok(SurveyAlignment {
            drift_residuals: input.drift.map(|(dt, _)| stage(dt)),
            rssi_residuals: stage(input.odom_t),
            pose_of_rssi,
            dtw_distances,
        });
    }
    // Stage 1: each odometry sample gets its drift counterpart, so the corrected poses keep
    // the odometry's rate.
    let (pose_t, poses, drift_residuals): (Vec<f64>, Vec<Transform>, Option<Residuals>) =
        match input.drift {
            Some((dt, d)) => {
                let m = match_stage(input.odom_t, dt, method, &mut dtw_distances)?;
                let res = residuals(input.odom_t, dt, &m);
                let mut t = Vec::new();
                let mut p = Vec::new();
                for (i, mk) in m.iter().enumerate() {
                    if let Some(k) = mk {
                        t.push(input.odom_t[i]);
                        p.push(d[*k].compose(&input.odom[i]));
                    }
                }
                (t, p, Some(res))
            }
            None => (input.odom_t.to_vec(), input.odom.to_vec(), None),
        };
    if pose_t.is_empty() {
        return Ok(SurveyAlignment {
            pose_of_rssi: vec![None; input.rssi_t.len()],
            drift_residuals,
            rssi_residuals: Residuals::from_offsets(&[], input.rssi_t.len()),
            dtw_distances,
        });
    }
    // Stage 2: each RSSI sample gets its corrected-pose counterpart.
    let m = match_stage(input.rssi_t, &pose_t, method, &mut dtw_distances)?;
    let rssi_residuals = residuals(input.rssi_t, &pose_t, &m);
    Ok(SurveyAlignment {
        pose_of_rssi: m.iter().map(|k| k.map(|k| poses[k])).collect(),
        drift_residuals,
        rssi_residuals,
        dtw_distances,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn methods_agree_on_a_simple_survey() {
        // Robot moving along x at 1 m/s, odometry at 10 Hz; the drift shifts y by 1 m.
        let odom_t: Vec<f64> = (0..=100).map(|i| f64::from(i) * 0.1).collect();
        let odom: Vec<Transform> = odom_t
            .iter()
            .map(|&t| Transform::from_xyz_yaw(t, 0.0, 0.0, 0.0))
            .collect();
        let drift_t: Vec<f64> = (0..=10).map(f64::from).collect();
        let drift = vec![Transform::from_xyz_yaw(0.0, 1.0, 0.0, 0.0); drift_t.len()];
        let rssi_t = [0.5, 2.0, 7.3];
        let input = SurveyInput {
            odom_t: &odom_t,
            odom: &odom,
            drift: Some((&drift_t, &drift)),
            rssi_t: &rssi_t,
        };
        for method in [
            Method::Dtw {
                window: None,
                max_cells: u64::MAX,
            },
            Method::Nearest {
                direction: AsofDirection::Nearest,
                tolerance_s: 0.6,
            },
            Method::Interp,
        ] {
            let a = align_survey(&input, method).unwrap();
            for (k, p) in a.pose_of_rssi.iter().enumerate() {
                let p = p.unwrap();
                assert!((p.translation[0] - rssi_t[k]).abs() < 0.051, "{method:?}");
                assert!((p.translation[1] - 1.0).abs() < 1e-12);
            }
            assert_eq!(a.rssi_residuals.matched, 3);
        }
    }
}
