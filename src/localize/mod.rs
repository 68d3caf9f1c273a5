//! BLE RSSI fingerprint localization (paper, Sections "Creation of RSSI Maps and Localization
//! Model" and "Localization results", Table of models with and without new features).
//!
//! The pipeline is the paper's: missing RSSI becomes −100 dBm, anchors map to input columns
//! in a fixed order saved with the model, optional "new features" (mean and standard deviation
//! of the available RSSI values, count of available anchors) are appended, and a min-max
//! scaler to [−1, 1] is fitted on the training part only. Six model families map the scaled
//! features to (x, y): RBF SVR per axis, random forest, decision tree, MLP, gradient boosting
//! per axis and a Gaussian process with target normalisation ([`model`]). [`eval`] runs the
//! seeded hold-out split and leave-one-session-out; [`Localizer`] is the saved model that
//! pipeline-run loads: RSSI by anchor id → (x, y).

pub mod cdf;
pub mod eval;
pub mod gp;
pub mod mlp;
pub mod model;
pub mod rssi_map;
pub mod svr;
pub mod training;
pub use crate::learn::tree;

use serde::{Deserialize, Serialize};

pub use eval::{Evaluation, Protocol, ResultRow};
pub use model::{Hyperparameters, Localizer, ModelKind};

/// The paper's substitute for a missing reading: the weakest detectable signal.
pub const DEFAULT_MISSING_RSSI: f64 = -100.0;

/// Errors of the localization domain (commands add file names).
#[derive(Debug, thiserror::Error)]
pub enum LocalizeError {
    #[error("no RSSI columns: at least one anchor is needed")]
    NoAnchors,
    #[error("{what} needs at least {need} rows, the fingerprint has {have}")]
    TooFewRows {
        what: &'static str,
        need: usize,
        have: usize,
    },
    #[error(
        "leave-one-session-out needs at least 2 sessions, the fingerprint has {have}{}",
        if *have == 1 { " (every row is in one session)" } else { "" }
    )]
    TooFewGroups { have: usize },
    #[error("{model}: {message}")]
    Model {
        model: &'static str,
        message: String,
    },
    #[error("saved model: {0}")]
    SavedModel(String),
    #[error("expected {expected} RSSI values (one per anchor), got {got}")]
    WrongWidth { expected: usize, got: usize },
    #[error("{flag}: {message}")]
    Setting { flag: &'static str, message: String },
    #[error("no model produced a finite error")]
    NoFiniteError,
}

/// The input configurations of the paper's Table: raw RSSI, or RSSI plus the new features.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum FeatureSet {
    /// One column per anchor.
    Raw,
    /// Plus mean and standard deviation of the available RSSI values and the count of
    /// available anchors (the paper's "with new features").
    WithNewFeatures,
}

impl FeatureSet {
    pub const ALL: [FeatureSet; 2] = [FeatureSet::Raw, FeatureSet::WithNewFeatures];

    pub fn as_str(self) -> &'static str {
        match self {
            FeatureSet::Raw => "raw",
            FeatureSet::WithNewFeatures => "with-new-features",
        }
    }

    pub fn parse(text: &str) -> Option<Self> {
        match text.trim().to_ascii_lowercase().as_str() {
            "raw" | "without-new-features" => Some(FeatureSet::Raw),
            "new" | "with-new-features" => Some(FeatureSet::WithNewFeatures),
            _ => None,
        }
    }

    /// Feature names, in column order, for anchors `anchors`.
    pub fn names(self, anchors: &[String]) -> Vec<String> {
        let mut names: Vec<String> = anchors.to_vec();
        if self == FeatureSet::WithNewFeatures {
            names.extend(["rssi_mean", "rssi_std", "anchors_available"].map(String::from));
        }
        names
    }

    pub fn width(self, anchors: usize) -> usize {
        match self {
            FeatureSet::Raw => anchors,
            FeatureSet::WithNewFeatures => anchors + 3,
        }
    }
}

/// A fingerprint table in memory: per row the RSSI of every anchor (NaN = not heard), the
/// position, and optionally the recording session.
#[derive(Debug, Clone, Default)]
pub struct Fingerprint {
    /// Anchor ids in column order (the anchor → column mapping).
    pub anchors: Vec<String>,
    /// Row-major RSSI in dBm, `anchors.len()` per row, NaN where missing.
    pub rssi: Vec<f64>,
    pub x: Vec<f64>,
    pub y: Vec<f64>,
    pub groups: Option<Vec<String>>,
}

impl Fingerprint {
    pub fn len(&self) -> usize {
        self.x.len()
    }

    pub fn is_empty(&self) -> bool {
        self.x.is_empty()
    }

    pub fn rssi_row(&self, i: usize) -> &[f64] {
        let a = self.anchors.len();
        &self.rssi[i * a..(i + 1) * a]
    }

    /// Row-major targets (x, y).
    pub fn targets(&self, rows: &[usize]) -> Vec<f64> {
        rows.iter().flat_map(|&r| [self.x[r], self.y[r]]).collect()
    }

    /// Unscaled features of `rows` (row-major).
    pub fn features(&self, rows: &[usize], set: FeatureSet, missing_rssi: f64) -> Vec<f64> {
        rows.iter()
            .flat_map(|&r| feature_row(self.rssi_row(r), set, missing_rssi))
            .collect()
    }

    /// Anchors with no reading in any row (their column is constant after filling).
    pub fn never_heard(&self) -> Vec<String> {
        let a = self.anchors.len();
        (0..a)
            .filter(|&j| (0..self.len()).all(|i| self.rssi[i * a + j].is_nan()))
            .map(|j| self.anchors[j].clone())
            .collect()
    }
}

/// One row's features: filled RSSI per anchor, then (for [`FeatureSet::WithNewFeatures`]) the
/// mean and population standard deviation of the readings that were heard and how many were
/// heard. A row with no reading gets mean = `missing_rssi` and std = 0; one reading, std = 0.
pub fn feature_row(rssi: &[f64], set: FeatureSet, missing_rssi: f64) -> Vec<f64> {
    let mut out: Vec<f64> = rssi
        .iter()
        .map(|&v| if v.is_finite() { v } else { missing_rssi })
        .collect();
    if set == FeatureSet::WithNewFeatures {
        let heard: Vec<f64> = rssi.iter().copied().filter(|v| v.is_finite()).collect();
        let n = heard.len();
        let (mean, std) = if n == 0 {
            (missing_rssi, 0.0)
        } else {
            let m = heard.iter().sum::<f64>() / n as f64;
            let v = heard.iter().map(|h| (h - m).powi(2)).sum::<f64>() / n as f64;
            (m, v.sqrt())
        };
        out.extend([mean, std, n as f64]);
    }
    out
}

/// The paper's min-max scaling to [−1, 1], fitted on each training part.
pub use crate::scaling::MinMaxScaler;

/// The feature range the paper scales RSSI features to.
pub const FEATURE_RANGE: (f64, f64) = (-1.0, 1.0);

/// Errors of one model on one test set (paper, Eqs. MAE, MSE, MDE).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Metrics {
    /// Mean absolute error over both axes (scikit-learn's uniform average), metres.
    pub mae: f64,
    /// Mean squared error over both axes, m².
    pub mse: f64,
    /// Mean Euclidean distance error (the paper's MDE), metres.
    pub mean_distance_error: f64,
    pub median_distance_error: f64,
    /// 90th percentile of the distance error (linear interpolation, as numpy).
    pub p90_distance_error: f64,
    pub n: usize,
}

/// Euclidean error of each prediction.
pub fn distance_errors(truth: &[f64], pred: &[f64]) -> Vec<f64> {
    truth
        .chunks(2)
        .zip(pred.chunks(2))
        .map(|(t, p)| ((t[0] - p[0]).powi(2) + (t[1] - p[1]).powi(2)).sqrt())
        .collect()
}

/// numpy's default (linear) percentile of unsorted values, `q` in [0, 100].
pub fn percentile(values: &[f64], q: f64) -> f64 {
    let mut sorted = values.to_vec();
    sorted.sort_by(f64::total_cmp);
    crate::stats::percentile(&sorted, q)
}

impl Metrics {
    /// `truth` and `pred` are row-major (x, y) pairs.
    pub fn compute(truth: &[f64], pred: &[f64]) -> Self {
        let m = truth.len().max(1) as f64;
        let mae = truth
            .iter()
            .zip(pred)
            .map(|(t, p)| (t - p).abs())
            .sum::<f64>()
            / m;
        let mse = truth
            .iter()
            .zip(pred)
            .map(|(t, p)| (t - p).powi(2))
            .sum::<f64>()
            / m;
        let d = distance_errors(truth, pred);
        let n = d.len();
        Self {
            mae,
            mse,
            mean_distance_error: d.iter().sum::<f64>() / n.max(1) as f64,
            median_distance_error: percentile(&d, 50.0),
            p90_distance_error: percentile(&d, 90.0),
            n,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn new_features_use_only_heard_anchors() {
        let row = [-50.0, f64::NAN, -70.0];
        let f = feature_row(&row, FeatureSet::WithNewFeatures, -100.0);
        assert_eq!(f[..3], [-50.0, -100.0, -70.0]);
        assert_eq!(f[3], -60.0);
        assert!((f[4] - 10.0).abs() < 1e-12);
        assert_eq!(f[5], 2.0);
        let none = feature_row(&[f64::NAN, f64::NAN], FeatureSet::WithNewFeatures, -90.0);
        assert_eq!(none, vec![-90.0, -90.0, -90.0, 0.0, 0.0]);
        assert_eq!(feature_row(&row, FeatureSet::Raw, -100.0).len(), 3);
    }

    #[test]
    fn scaler_matches_scikit_learn() {
        // sklearn.preprocessing.MinMaxScaler((-1, 1)).fit([[0, 5], [10, 5], [5, 5]])
        //   .transform([[2.5, 5], [20, 6]]) == [[-0.5, -1], [3, 1]]
        let s = MinMaxScaler::fit_flat(&[0.0, 5.0, 10.0, 5.0, 5.0, 5.0], 2, FEATURE_RANGE);
        let mut t = vec![2.5, 5.0, 20.0, 6.0];
        s.transform_in_place(&mut t);
        assert_eq!(t, vec![-0.5, -1.0, 3.0, 1.0]);
        assert_eq!(s.constant_columns(), vec![1]);
    }

    #[test]
    fn metrics_match_hand_computation() {
        let truth = [0.0, 0.0, 1.0, 1.0, 2.0, 2.0];
        let pred = [3.0, 4.0, 1.0, 1.0, 2.0, 3.0];
        let m = Metrics::compute(&truth, &pred);
        assert!((m.mae - 8.0 / 6.0).abs() < 1e-12);
        assert!((m.mse - 26.0 / 6.0).abs() < 1e-12);
        assert!((m.mean_distance_error - 2.0).abs() < 1e-12);
        assert_eq!(m.median_distance_error, 1.0);
        // numpy.percentile([5, 0, 1], 90) == 4.2
        assert!((m.p90_distance_error - 4.2).abs() < 1e-12);
    }
}
