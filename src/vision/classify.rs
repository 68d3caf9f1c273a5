//! The multi-stage classifiers (paper §"Multi Stage Detection", Tables
//! `tab:classifier_averages`, `tab:top_3_dombination`, Fig. `fig:classifiers_results`):
//! random forest, logistic regression, gradient boosting and SVM on the
//! [`extract_features`](super::features::extract_features) vectors, image label 1 = fallen.
//!
//! - Random forest: 100 smartcore trees (bootstrap, √M features per split, Gini), each trained
//!   as a one-tree smartcore forest with its own seed so that the vote fraction is available as
//!   the score (scikit-learn's `predict_proba` of a forest of fully grown trees).
//! - Logistic regression: smartcore, L2 `alpha` 1, on standardised features (mean/std of the
//!   train split); score = σ(x·w + b).
//! - Gradient boosting: scikit-learn's `GradientBoostingClassifier` defaults re-implemented
//!   (smartcore has none): log-loss, 100 stages, learning rate 0.1, depth-3 least-squares
//!   regression trees on the residuals with Newton leaf values Σr / Σp(1−p).
//! - SVM: smartcore SVC, RBF kernel with γ = 1/M on standardised features (scikit-learn's
//!   `gamma="scale"` for unit variance), C = 1; score = the decision function.
//!
//! Metrics follow scikit-learn: accuracy, per-class and macro/weighted precision, recall, F1
//! (zero division → 0), confusion matrix (rows true, columns predicted), the PR curve and
//! average precision (`average_precision_score`), ROC AUC (`roc_auc_score`, ties count half).

use rand::SeedableRng;
use rand::seq::SliceRandom;
use serde::Serialize;
use smartcore::ensemble::random_forest_classifier::{
    RandomForestClassifier, RandomForestClassifierParameters,
};
use smartcore::linalg::basic::arrays::Array;
use smartcore::linalg::basic::matrix::DenseMatrix;
use smartcore::linear::logistic_regression::{LogisticRegression, LogisticRegressionParameters};
use smartcore::svm::Kernels;
use smartcore::svm::svc::{SVC, SVCParameters};

#[derive(Debug, thiserror::Error)]
pub enum ClassifyError {
    #[error("{0}: {1}")]
    Fit(&'static str, String),
    #[error("training needs both classes (fallen and not fallen); the train split has only {0}")]
    OneClass(&'static str),
    #[error("no samples")]
    Empty,
    #[error("SVM needs at least as many training samples as features ({1}); got {0}")]
    TooFew(usize, usize),
}

/// The four classifiers, in the paper's order.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, clap::ValueEnum)]
#[serde(rename_all = "kebab-case")]
pub enum ClassifierKind {
    RandomForest,
    LogisticRegression,
    GradientBoosting,
    Svm,
}

impl ClassifierKind {
    pub const ALL: [ClassifierKind; 4] = [
        ClassifierKind::RandomForest,
        ClassifierKind::LogisticRegression,
        ClassifierKind::GradientBoosting,
        ClassifierKind::Svm,
    ];

    pub fn as_str(self) -> &'static str {
        match self {
            ClassifierKind::RandomForest => "RandomForest",
            ClassifierKind::LogisticRegression => "LogisticRegression",
            ClassifierKind::GradientBoosting => "GradientBoosting",
            ClassifierKind::Svm => "SVM",
        }
    }
}

/// scikit-learn's classification metrics for labels `0..n_classes`.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ClassMetrics {
    pub accuracy: f64,
    pub precision: Vec<f64>,
    pub recall: Vec<f64>,
    pub f1: Vec<f64>,
    pub support: Vec<usize>,
    pub macro_precision: f64,
    pub macro_recall: f64,
    pub macro_f1: f64,
    pub weighted_precision: f64,
    pub weighted_recall: f64,
    pub weighted_f1: f64,
    /// Rows true, columns predicted.
    pub confusion: Vec<Vec<usize>>,
}

/// Accuracy, precision/recall/F1 per class, macro and weighted means, confusion matrix.
pub fn classification_metrics(
    y_true: &[usize],
    y_pred: &[usize],
    n_classes: usize,
) -> ClassMetrics {
    use crate::classification as cls;
    let cm = cls::confusion(y_true, y_pred, n_classes);
    let per_class = cls::per_class(&cm);
    let (macro_avg, weighted) = (cls::macro_average(&cm), cls::weighted_average(&cm));
    ClassMetrics {
        accuracy: cls::accuracy(&cm),
        precision: per_class.iter().map(|p| p.precision).collect(),
        recall: per_class.iter().map(|p| p.recall).collect(),
        f1: per_class.iter().map(|p| p.f1).collect(),
        support: per_class.iter().map(|p| p.support as usize).collect(),
        macro_precision: macro_avg.precision,
        macro_recall: macro_avg.recall,
        macro_f1: macro_avg.f1,
        weighted_precision: weighted.precision,
        weighted_recall: weighted.recall,
        weighted_f1: weighted.f1,
        confusion: cm
            .iter()
            .map(|row| row.iter().map(|&v| v as usize).collect())
            .collect(),
    }
}

/// scikit-learn's `precision_recall_curve` points (recall ascending) and
/// `average_precision_score` for binary labels and scores.
pub fn pr_curve(y: &[usize], score: &[f64]) -> (Vec<f64>, Vec<f64>, f64) {
    let mut order: Vec<usize> = (0..y.len()).collect();
    order.sort_by(|&a, &b| score[b].total_cmp(&score[a]));
    let pos = y.iter().filter(|&&v| v == 1).count() as f64;
    let (mut tp, mut fp) = (0.0, 0.0);
    let mut rec = Vec::new();
    let mut prec = Vec::new();
    let mut i = 0;
    while i < order.len() {
        let s = score[order[i]];
        while i < order.len() && score[order[i]] == s {
            if y[order[i]] == 1 {
                tp += 1.0;
            } else {
                fp += 1.0;
            }
            i += 1;
        }
        rec.push(if pos > 0.0 { tp / pos } else { 0.0 });
        prec.push(tp / (tp + fp));
    }
    let mut ap = 0.0;
    let mut last = 0.0;
    for (r, p) in rec.iter().zip(&prec) {
        ap += (r - last) * p;
        last = *r;
    }
    let mut r = vec![0.0];
    r.extend(rec);
    let mut p = vec![1.0];
    p.extend(prec);
    (r, p, ap)
}

/// ROC curve (FPR, TPR) and `roc_auc_score` (ties count half).
pub fn roc(y: &[usize], score: &[f64]) -> (Vec<f64>, Vec<f64>, f64) {
    let pos: Vec<f64> = y
        .iter()
        .zip(score)
        .filter(|(l, _)| **l == 1)
        .map(|p| *p.1)
        .collect();
    let neg: Vec<f64> = y
        .iter()
        .zip(score)
        .filter(|(l, _)| **l != 1)
        .map(|p| *p.1)
        .collect();
    let mut auc = 0.0;
    for p in &pos {
        for n in &neg {
            auc += if p > n {
                1.0
            } else if p == n {
                0.5
            } else {
                0.0
            };
        }
    }
    let denom = (pos.len() * neg.len()) as f64;
    let auc = if denom > 0.0 { auc / denom } else { 0.0 };
    let mut order: Vec<usize> = (0..y.len()).collect();
    order.sort_by(|&a, &b| score[b].total_cmp(&score[a]));
    let (mut fpr, mut tpr) = (vec![0.0], vec![0.0]);
    let (mut tp, mut fp) = (0.0, 0.0);
    let mut i = 0;
    while i < order.len() {
        let s = score[order[i]];
        while i < order.len() && score[order[i]] == s {
            if y[order[i]] == 1 {
                tp += 1.0;
            } else {
                fp += 1.0;
            }
            i += 1;
        }
        fpr.push(if neg.is_empty() {
            0.0
        } else {
            fp / neg.len() as f64
        });
        tpr.push(if pos.is_empty() {
            0.0
        } else {
            tp / pos.len() as f64
        });
    }
    (fpr, tpr, auc)
}

/// A trained classifier's test-split report.
#[derive(Debug, Clone, Serialize)]
pub struct ClassifierReport {
    pub classifier: &'static str,
    pub metrics: ClassMetrics,
    pub average_precision: f64,
    pub roc_auc: f64,
    pub pr_recall: Vec<f64>,
    pub pr_precision: Vec<f64>,
    pub roc_fpr: Vec<f64>,
    pub roc_tpr: Vec<f64>,
    /// Score of class 1 (fallen) per test sample.
    pub scores: Vec<f64>,
}

fn standardise(train: &[Vec<f64>], other: &[Vec<f64>]) -> (Vec<Vec<f64>>, Vec<Vec<f64>>) {
    let m = train.first().map_or(0, Vec::len);
    let n = train.len().max(1) as f64;
    let mean: Vec<f64> = (0..m)
        .map(|j| train.iter().map(|r| r[j]).sum::<f64>() / n)
        .collect();
    let std: Vec<f64> = (0..m)
        .map(|j| {
            let v = (train.iter().map(|r| (r[j] - mean[j]).powi(2)).sum::<f64>() / n).sqrt();
            if v > 0.0 { v } else { 1.0 }
        })
        .collect();
    let f = |rows: &[Vec<f64>]| -> Vec<Vec<f64>> {
        rows.iter()
            .map(|r| {
                r.iter()
                    .enumerate()
                    .map(|(j, v)| (v - mean[j]) / std[j])
                    .collect()
            })
            .collect()
    };
    (f(train), f(other))
}

fn matrix(rows: &[Vec<f64>]) -> Result<DenseMatrix<f64>, ClassifyError> {
    DenseMatrix::from_2d_vec(&rows.to_vec())
        .map_err(|e| ClassifyError::Fit("matrix", e.to_string()))
}

/// The score above which [`fit_score`]'s output means class 1 (fallen).
pub fn decision_threshold(kind: ClassifierKind) -> f64 {
    match kind {
        ClassifierKind::Svm => 0.0,
        _ => 0.5,
    }
}

/// Trains `kind` on the train split and scores the test split (score of class 1).
pub fn fit_score(
    kind: ClassifierKind,
    x_train: &[Vec<f64>],
    y_train: &[usize],
    x_test: &[Vec<f64>],
    seed: u64,
) -> Result<Vec<f64>, ClassifyError> {
    let name = kind.as_str();
    let fit_err = |e: smartcore::error::Failed| ClassifyError::Fit(name, e.to_string());
    match kind {
        ClassifierKind::RandomForest => {
            let xt = matrix(x_train)?;
            let xs = matrix(x_test)?;
            let y: Vec<u32> = y_train.iter().map(|&v| v as u32).collect();
            let n_trees = 100;
            let mut votes = vec![0.0; x_test.len()];
            for t in 0..n_trees {
                let params = RandomForestClassifierParameters::default()
                    .with_n_trees(1)
                    .with_seed(seed.wrapping_add(t));
                let forest = RandomForestClassifier::fit(&xt, &y, params).map_err(fit_err)?;
                let p: Vec<u32> = forest.predict(&xs).map_err(fit_err)?;
                for (v, c) in votes.iter_mut().zip(p) {
                    *v += f64::from(c);
                }
            }
            Ok(votes.into_iter().map(|v| v / n_trees as f64).collect())
        }
        ClassifierKind::LogisticRegression => {
            let (xt, xs) = standardise(x_train, x_test);
            let y: Vec<u32> = y_train.iter().map(|&v| v as u32).collect();
            let params = LogisticRegressionParameters::default().with_alpha(1.0);
            let lr = LogisticRegression::fit(&matrix(&xt)?, &y, params).map_err(fit_err)?;
            let coef = lr.coefficients();
            let b = *lr.intercept().get((0, 0));
            Ok(xs
                .iter()
                .map(|r| {
                    let z: f64 = r
                        .iter()
                        .enumerate()
                        .map(|(j, v)| v * coef.get((0, j)))
                        .sum::<f64>()
                        + b;
                    1.0 / (1.0 + (-z).exp())
                })
                .collect())
        }
        ClassifierKind::GradientBoosting => {
            Ok(GradientBoosting::fit(x_train, y_train, 100, 0.1, 3).predict_proba(x_test))
        }
        ClassifierKind::Svm => {
            let (xt, mut xs) = standardise(x_train, x_test);
            let m = xt.first().map_or(1, Vec::len).max(1);
            if xt.len() < m {
                return Err(ClassifyError::TooFew(xt.len(), m));
            }
            // smartcore 0.7's SVC reads rows wrongly (and panics) for matrices with fewer rows
            // than columns: pad the scored rows with copies of the first, dropped below.
            let n_test = xs.len();
            while xs.len() < m {
                xs.push(xs[0].clone());
            }
            let xtm = matrix(&xt)?;
            let xsm = matrix(&xs)?;
            let y: Vec<i32> = y_train
                .iter()
                .map(|&v| if v == 1 { 1 } else { -1 })
                .collect();
            let params = SVCParameters::default()
                .with_c(1.0)
                .with_kernel(Kernels::rbf().with_gamma(1.0 / m as f64))
                .with_seed(Some(seed));
            let svc = SVC::fit(&xtm, &y, &params).map_err(fit_err)?;
            let d_train = svc.decision_function(&xtm).map_err(fit_err)?;
            let d_test = svc.decision_function(&xsm).map_err(fit_err)?;
            // Orient the margin so that larger means fallen.
            let mean = |lab: i32| {
                let v: Vec<f64> = d_train
                    .iter()
                    .zip(&y)
                    .filter(|(_, l)| **l == lab)
                    .map(|p| *p.0)
                    .collect();
                v.iter().sum::<f64>() / v.len().max(1) as f64
            };
            let sign = if mean(1) >= mean(-1) { 1.0 } else { -1.0 };
            Ok(d_test.into_iter().take(n_test).map(|d| d * sign).collect())
        }
    }
}

/// Trains on the train split, reports on the test split.
pub fn train_and_test(
    kind: ClassifierKind,
    x_train: &[Vec<f64>],
    y_train: &[usize],
    x_test: &[Vec<f64>],
    y_test: &[usize],
    seed: u64,
) -> Result<ClassifierReport, ClassifyError> {
    if x_train.is_empty() || x_test.is_empty() {
        return Err(ClassifyError::Empty);
    }
    if !y_train.contains(&1) {
        return Err(ClassifyError::OneClass("not-fallen images"));
    }
    if !y_train.contains(&0) {
        return Err(ClassifyError::OneClass("fallen images"));
    }
    let scores = fit_score(kind, x_train, y_train, x_test, seed)?;
    let threshold = decision_threshold(kind);
    let pred: Vec<usize> = scores.iter().map(|&s| usize::from(s > threshold)).collect();
    let metrics = classification_metrics(y_test, &pred, 2);
    let (pr_recall, pr_precision, average_precision) = pr_curve(y_test, &scores);
    let (roc_fpr, roc_tpr, roc_auc) = roc(y_test, &scores);
    Ok(ClassifierReport {
        classifier: kind.as_str(),
        metrics,
        average_precision,
        roc_auc,
        pr_recall,
        pr_precision,
        roc_fpr,
        roc_tpr,
        scores,
    })
}

/// A least-squares regression tree node.
#[derive(Debug, Clone)]
enum Node {
    Leaf(f64),
    Split {
        feature: usize,
        threshold: f64,
        left: Box<Node>,
        right: Box<Node>,
    },
}

impl Node {
    fn predict(&self, x: &[f64]) -> f64 {
        match self {
            Node::Leaf(v) => *v,
            Node::Split {
                feature,
                threshold,
                left,
                right,
            } => {
                if x[*feature] <= *threshold {
                    left.predict(x)
                } else {
                    right.predict(x)
                }
            }
        }
    }
}

/// Binary gradient boosting with log-loss (scikit-learn's `GradientBoostingClassifier`).
#[derive(Debug, Clone)]
pub struct GradientBoosting {
    init: f64,
    learning_rate: f64,
    trees: Vec<Node>,
}

impl GradientBoosting {
    pub fn fit(
        x: &[Vec<f64>],
        y: &[usize],
        n_estimators: usize,
        learning_rate: f64,
        max_depth: usize,
    ) -> Self {
        let n = y.len().max(1) as f64;
        let p = (y.iter().filter(|&&v| v == 1).count() as f64 / n).clamp(1e-6, 1.0 - 1e-6);
        let init = (p / (1.0 - p)).ln();
        let mut f = vec![init; y.len()];
        let mut trees = Vec::new();
        let idx: Vec<usize> = (0..y.len()).collect();
        for _ in 0..n_estimators {
            let prob: Vec<f64> = f.iter().map(|v| 1.0 / (1.0 + (-v).exp())).collect();
            let resid: Vec<f64> = y.iter().zip(&prob).map(|(&t, p)| t as f64 - p).collect();
            let tree = build_tree(x, &resid, &prob, &idx, max_depth);
            for (i, fi) in f.iter_mut().enumerate() {
                *fi += learning_rate * tree.predict(&x[i]);
            }
            trees.push(tree);
        }
        Self {
            init,
            learning_rate,
            trees,
        }
    }

    pub fn predict_proba(&self, x: &[Vec<f64>]) -> Vec<f64> {
        x.iter()
            .map(|r| {
                let z = self.init
                    + self.learning_rate * self.trees.iter().map(|t| t.predict(r)).sum::<f64>();
                1.0 / (1.0 + (-z).exp())
            })
            .collect()
    }
}

/// Least-squares split search on residuals; leaves take the Newton step Σr / Σp(1−p).
#[allow(clippy::needless_range_loop)] // j indexes the feature column of every row
fn build_tree(x: &[Vec<f64>], r: &[f64], p: &[f64], idx: &[usize], depth: usize) -> Node {
    let leaf = || {
        let num: f64 = idx.iter().map(|&i| r[i]).sum();
        let den: f64 = idx.iter().map(|&i| p[i] * (1.0 - p[i])).sum();
        Node::Leaf(if den.abs() < 1e-150 { 0.0 } else { num / den })
    };
    if depth == 0 || idx.len() < 2 {
        return leaf();
    }
    let m = x.first().map_or(0, Vec::len);
    let total: f64 = idx.iter().map(|&i| r[i]).sum();
    let n = idx.len() as f64;
    let mut best: Option<(f64, usize, f64)> = None;
    for j in 0..m {
        let mut order = idx.to_vec();
        order.sort_by(|&a, &b| x[a][j].total_cmp(&x[b][j]));
        let mut left_sum = 0.0;
        for k in 0..order.len() - 1 {
            left_sum += r[order[k]];
            let (a, b) = (x[order[k]][j], x[order[k + 1]][j]);
            if a == b {
                continue;
            }
            let nl = (k + 1) as f64;
            let nr = n - nl;
            let gain = left_sum * left_sum / nl + (total - left_sum).powi(2) / nr;
            if best.is_none_or(|(g, _, _)| gain > g + 1e-12) {
                best = Some((gain, j, (a + b) / 2.0));
            }
        }
    }
    let Some((gain, feature, threshold)) = best else {
        return leaf();
    };
    if gain <= total * total / n + 1e-12 {
        return leaf();
    }
    let (l, rr): (Vec<usize>, Vec<usize>) = idx.iter().partition(|&&i| x[i][feature] <= threshold);
    Node::Split {
        feature,
        threshold,
        left: Box::new(build_tree(x, r, p, &l, depth - 1)),
        right: Box::new(build_tree(x, r, p, &rr, depth - 1)),
    }
}

/// A seeded shuffle of `0..n` (used by callers that subsample).
pub fn shuffled(n: usize, seed: u64) -> Vec<usize> {
    let mut v: Vec<usize> = (0..n).collect();
    v.shuffle(&mut rand_chacha::ChaCha8Rng::seed_from_u64(seed));
    v
}

#[cfg(test)]
mod tests {
    use super::*;

    /// `../shared/fixtures/classification_metrics.json` (scikit-learn 1.9).
    #[test]
    fn metrics_equal_scikit_learn() {
        let path = concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/../shared/fixtures/classification_metrics.json"
        );
        let f: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap();
        let v = |k: &str| -> Vec<usize> {
            f[k].as_array()
                .unwrap()
                .iter()
                .map(|x| x.as_u64().unwrap() as usize)
                .collect()
        };
        let m = classification_metrics(&v("y_true"), &v("y_pred"), 3);
        let close = |a: f64, b: &serde_json::Value| {
            assert!((a - b.as_f64().unwrap()).abs() < 1e-12, "{a} {b}")
        };
        close(m.accuracy, &f["accuracy"]);
        close(m.macro_precision, &f["macro"]["precision"]);
        close(m.macro_recall, &f["macro"]["recall"]);
        close(m.macro_f1, &f["macro"]["f1"]);
        if let Some(w) = f.get("weighted") {
            close(m.weighted_precision, &w["precision"]);
            close(m.weighted_f1, &w["f1"]);
        }
        let cm: Vec<Vec<usize>> = serde_json::from_value(f["confusion"].clone()).unwrap();
        assert_eq!(m.confusion, cm);
    }

    #[test]
    fn curves_and_auc_by_hand() {
        let y = [1, 0, 1, 0];
        let s = [0.9, 0.8, 0.7, 0.1];
        let (_, _, ap) = pr_curve(&y, &s);
        // Thresholds 0.9 (P 1, R .5), 0.8 (P .5), 0.7 (P 2/3, R 1): AP = .5·1 + .5·2/3.
        assert!((ap - (0.5 + 1.0 / 3.0)).abs() < 1e-12);
        let (_, _, auc) = roc(&y, &s);
        assert!((auc - 0.75).abs() < 1e-12);
    }

    #[test]
    fn classifiers_separate_an_easy_problem() {
        // Feature 0 decides the label; feature 1 is noise.
        let mut x = Vec::new();
        let mut y = Vec::new();
        for (k, i) in shuffled(80, 7).into_iter().enumerate() {
            let label = usize::from(i % 2 == 0);
            x.push(vec![
                label as f64 * 2.0 + (k % 5) as f64 * 0.1,
                (i % 7) as f64,
            ]);
            y.push(label);
        }
        let (xt, yt) = (&x[..60], &y[..60]);
        let (xs, ys) = (&x[60..], &y[60..]);
        for kind in ClassifierKind::ALL {
            let r = train_and_test(kind, xt, yt, xs, ys, 1).unwrap();
            assert_eq!(r.metrics.accuracy, 1.0, "{}", kind.as_str());
            assert!(r.roc_auc > 0.99, "{}", kind.as_str());
        }
        assert!(matches!(
            train_and_test(ClassifierKind::Svm, xt, &[0; 60], xs, ys, 1),
            Err(ClassifyError::OneClass(_))
        ));
    }
}
