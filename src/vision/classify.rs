//! The multi-stage classifiers (paper §"Multi Stage Detection", Tables
//! `tab:classifier_averages`, `tab:top_3_dombination`, Fig. `fig:classifiers_results`):
//! random forest, logistic regression, gradient boosting and SVM on the
//! [`extract_features`](super::features::extract_features) vectors, image label 1 = fallen.
//!
//! - Random forest: 100 CART trees of [`crate::learn::tree`] (bootstrap, ⌊√M⌋ features per
//!   split, squared error on the 0/1 label, which ranks splits as Gini does); the score is the
//!   mean leaf class-1 fraction (scikit-learn's `predict_proba`).
//! - Logistic regression: smartcore, L2 `alpha` 1, on standardised features (mean/std of the
//!   train split); score = σ(x·w + b).
//! - Gradient boosting: scikit-learn's `GradientBoostingClassifier` defaults (smartcore has
//!   none): log-loss, 100 stages, learning rate 0.1, depth-3 CART trees of
//!   [`crate::learn::tree`] on the residuals with Newton leaf values Σr / Σp(1−p).
//! - SVM: smartcore SVC, RBF kernel with γ = 1/M on standardised features (scikit-learn's
//!   `gamma="scale"` for unit variance), C = 1; score = the decision function.
//!
//! [`SceneClassifier`] is one of them fitted once (saved by eval-vision's multi-stage mode,
//! loaded by pipeline-run).
//!
//! Metrics follow scikit-learn: accuracy, per-class and macro/weighted precision, recall, F1
//! (zero division → 0), confusion matrix (rows true, columns predicted), the PR curve and
//! average precision (`average_precision_score`), ROC AUC (`roc_auc_score`, ties count half).

use std::path::{Path, PathBuf};

use rand::SeedableRng;
use rand::seq::SliceRandom;
use serde::{Deserialize, Serialize};
use smartcore::linalg::basic::arrays::Array;
use smartcore::linalg::basic::matrix::DenseMatrix;
use smartcore::linear::logistic_regression::{LogisticRegression, LogisticRegressionParameters};
use smartcore::svm::Kernels;
use smartcore::svm::svc::{SVC, SVCParameters};

use crate::learn::tree::{Forest, SortedFeatures, Tree, TreeParams};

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
    #[error("invalid saved scene classifier: {0}")]
    Saved(String),
    #[error("{}: {error}", path.display())]
    Io {
        path: PathBuf,
        error: std::io::Error,
    },
    #[error("{}: {error}", path.display())]
    Load {
        path: PathBuf,
        error: Box<ClassifyError>,
    },
}

/// The four classifiers, in the paper's order.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, clap::ValueEnum)]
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

/// Per-feature mean and standard deviation of the train split (a constant feature keeps
/// scale 1), as scikit-learn's `StandardScaler`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
struct Standardiser {
    #[serde(with = "crate::learn::exact::vec")]
    mean: Vec<f64>,
    #[serde(with = "crate::learn::exact::vec")]
    std: Vec<f64>,
}

impl Standardiser {
    fn fit(train: &[Vec<f64>]) -> Self {
        let m = train.first().map_or(0, Vec::len);
        let n = train.len().max(1) as f64;
        let mean: Vec<f64> = (0..m)
            .map(|j| train.iter().map(|r| r[j]).sum::<f64>() / n)
            .collect();
        let std = (0..m)
            .map(|j| {
                let v = (train.iter().map(|r| (r[j] - mean[j]).powi(2)).sum::<f64>() / n).sqrt();
                if v > 0.0 { v } else { 1.0 }
            })
            .collect();
        Self { mean, std }
    }

    fn apply(&self, row: &[f64]) -> Vec<f64> {
        row.iter()
            .enumerate()
            .map(|(j, v)| (v - self.mean[j]) / self.std[j])
            .collect()
    }
}

fn matrix(rows: &[Vec<f64>]) -> Result<DenseMatrix<f64>, ClassifyError> {
    DenseMatrix::from_2d_vec(&rows.to_vec())
        .map_err(|e| ClassifyError::Fit("matrix", e.to_string()))
}

/// The score above which a [`SceneClassifier::score`] (and [`fit_score`]) means class 1
/// (fallen).
pub fn decision_threshold(kind: ClassifierKind) -> f64 {
    match kind {
        ClassifierKind::Svm => 0.0,
        _ => 0.5,
    }
}

/// Trees of the random forest (scikit-learn's `n_estimators` default).
const FOREST_TREES: usize = 100;

/// The fitted parameters of one classifier kind.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "model", rename_all = "kebab-case")]
enum Fitted {
    RandomForest {
        forest: Forest,
    },
    LogisticRegression {
        scaler: Standardiser,
        #[serde(with = "crate::learn::exact::vec")]
        coefficients: Vec<f64>,
        #[serde(with = "crate::learn::exact::scalar")]
        intercept: f64,
    },
    GradientBoosting {
        boosting: GradientBoosting,
    },
    Svm {
        scaler: Standardiser,
        #[serde(with = "crate::learn::exact::scalar")]
        gamma: f64,
        #[serde(with = "crate::learn::exact::matrix")]
        support_vectors: Vec<Vec<f64>>,
        /// Dual coefficients (αᵢ yᵢ) of the support vectors.
        #[serde(with = "crate::learn::exact::vec")]
        dual_coefficients: Vec<f64>,
        #[serde(with = "crate::learn::exact::scalar")]
        intercept: f64,
        /// +1 or −1: orients the margin so that larger means fallen.
        #[serde(with = "crate::learn::exact::scalar")]
        orientation: f64,
    },
}

/// Tag of the saved classifier's JSON, checked on load.
pub const SCENE_CLASSIFIER_FORMAT: &str = "falltool-scene-classifier/1";

/// The multi-stage second stage, fitted once on scene features (paper §"Multi Stage
/// Detection"): [`SceneClassifier::score`] is the score of class 1 (fallen), on the scale of
/// [`decision_threshold`]. Saved as JSON with bit-exact floats, so a loaded classifier scores
/// exactly as the fitted one.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SceneClassifier {
    format: String,
    kind: ClassifierKind,
    features: usize,
    #[serde(flatten)]
    fitted: Fitted,
}

impl SceneClassifier {
    /// Fits `kind` on rows `x` (all of one width) with labels `y` (1 = fallen, 0 = not).
    pub fn fit(
        kind: ClassifierKind,
        x: &[Vec<f64>],
        y: &[usize],
        seed: u64,
    ) -> Result<Self, ClassifyError> {
        if x.is_empty() {
            return Err(ClassifyError::Empty);
        }
        if x.len() != y.len() {
            return Err(ClassifyError::Fit(
                kind.as_str(),
                format!("{} feature rows but {} labels", x.len(), y.len()),
            ));
        }
        let features = x[0].len();
        if let Some(i) = x.iter().position(|r| r.len() != features) {
            return Err(ClassifyError::Fit(
                kind.as_str(),
                format!("row {i} has {} features, row 0 has {features}", x[i].len()),
            ));
        }
        if !y.contains(&1) {
            return Err(ClassifyError::OneClass("not-fallen images"));
        }
        if !y.contains(&0) {
            return Err(ClassifyError::OneClass("fallen images"));
        }
        let fitted = match kind {
            ClassifierKind::RandomForest => fit_forest(x, y, seed),
            ClassifierKind::LogisticRegression => fit_logistic(x, y)?,
            ClassifierKind::GradientBoosting => Fitted::GradientBoosting {
                boosting: GradientBoosting::fit(x, y, 100, 0.1, 3),
            },
            ClassifierKind::Svm => fit_svm(x, y, seed)?,
        };
        Ok(Self {
            format: SCENE_CLASSIFIER_FORMAT.to_string(),
            kind,
            features,
            fitted,
        })
    }

    pub fn kind(&self) -> ClassifierKind {
        self.kind
    }

    /// The feature vector length it was fitted on.
    pub fn features(&self) -> usize {
        self.features
    }

    /// Score of class 1 (fallen) for one feature vector: a probability in [0, 1], or the
    /// SVM's oriented margin. Panics if `features` is not [`Self::features`] long.
    pub fn score(&self, features: &[f64]) -> f64 {
        assert_eq!(
            features.len(),
            self.features,
            "the scene classifier was fitted on {} features",
            self.features
        );
        match &self.fitted {
            Fitted::RandomForest { forest } => forest.predict_row(features)[0],
            Fitted::LogisticRegression {
                scaler,
                coefficients,
                intercept,
            } => {
                let r = scaler.apply(features);
                let z: f64 = r
                    .iter()
                    .enumerate()
                    .map(|(j, v)| v * coefficients[j])
                    .sum::<f64>()
                    + intercept;
                1.0 / (1.0 + (-z).exp())
            }
            Fitted::GradientBoosting { boosting } => boosting.probability(features),
            Fitted::Svm {
                scaler,
                gamma,
                support_vectors,
                dual_coefficients,
                intercept,
                orientation,
            } => {
                let r = scaler.apply(features);
                svm_decision(&r, *gamma, support_vectors, dual_coefficients, *intercept)
                    * orientation
            }
        }
    }

    /// Whether the scene is a fallen person: [`Self::score`] above [`decision_threshold`].
    pub fn is_fallen(&self, features: &[f64]) -> bool {
        self.score(features) > decision_threshold(self.kind)
    }

    /// Pretty JSON with a final newline (what [`Self::save`] writes).
    pub fn to_json(&self) -> String {
        let mut s = serde_json::to_string_pretty(self).expect("a classifier serializes");
        s.push('\n');
        s
    }

    /// Parses [`Self::to_json`]'s text, checking the format tag and the arrays' shapes.
    pub fn from_json(text: &str) -> Result<Self, ClassifyError> {
        let c: Self =
            serde_json::from_str(text).map_err(|e| ClassifyError::Saved(e.to_string()))?;
        if c.format != SCENE_CLASSIFIER_FORMAT {
            return Err(ClassifyError::Saved(format!(
                "format is {:?}, expected {SCENE_CLASSIFIER_FORMAT:?}",
                c.format
            )));
        }
        c.check_shapes()?;
        Ok(c)
    }

    pub fn save(&self, path: &Path) -> Result<(), ClassifyError> {
        std::fs::write(path, self.to_json()).map_err(|error| ClassifyError::Io {
            path: path.to_path_buf(),
            error,
        })
    }

    pub fn load(path: &Path) -> Result<Self, ClassifyError> {
        let text = std::fs::read_to_string(path).map_err(|error| ClassifyError::Io {
            path: path.to_path_buf(),
            error,
        })?;
        Self::from_json(&text).map_err(|e| ClassifyError::Load {
            path: path.to_path_buf(),
            error: Box::new(e),
        })
    }

    /// Refuses a (hand-edited or truncated) file whose arrays do not fit `features`, so that
    /// [`Self::score`] cannot index out of bounds.
    fn check_shapes(&self) -> Result<(), ClassifyError> {
        let m = self.features;
        let bad = |what: &str| {
            Err(ClassifyError::Saved(format!(
                "{what} do not fit {m} features"
            )))
        };
        let tree_ok = |t: &Tree| {
            let n = t.feature.len();
            t.outputs == 1
                && n > 0
                && [
                    t.threshold.len(),
                    t.left.len(),
                    t.right.len(),
                    t.value.len(),
                ]
                .iter()
                .all(|&l| l == n)
                && (0..n).all(|i| {
                    let f = t.feature[i];
                    f < 0
                        || ((f as usize) < m
                            && (t.left[i] as usize) < n
                            && (t.right[i] as usize) < n
                            && t.left[i] > i as i64
                            && t.right[i] > i as i64)
                })
        };
        match &self.fitted {
            Fitted::RandomForest { forest } => {
                if forest.trees.is_empty() || !forest.trees.iter().all(tree_ok) {
                    return bad("the forest's trees");
                }
            }
            Fitted::GradientBoosting { boosting } => {
                if !boosting.trees.iter().all(tree_ok) {
                    return bad("the boosting trees");
                }
            }
            Fitted::LogisticRegression {
                scaler,
                coefficients,
                ..
            } => {
                if coefficients.len() != m || scaler.mean.len() != m || scaler.std.len() != m {
                    return bad("the coefficients");
                }
            }
            Fitted::Svm {
                scaler,
                support_vectors,
                dual_coefficients,
                ..
            } => {
                if scaler.mean.len() != m
                    || scaler.std.len() != m
                    || support_vectors.len() != dual_coefficients.len()
                    || support_vectors.iter().any(|v| v.len() != m)
                {
                    return bad("the support vectors");
                }
            }
        }
        Ok(())
    }
}

/// Random forest: `FOREST_TREES` fully grown trees on bootstrap samples with ⌊√M⌋ features
/// per split (scikit-learn's `RandomForestClassifier` defaults). For 0/1 labels the
/// squared-error split criterion of the shared CART ranks splits as Gini does (both are
/// proportional to p(1−p)), and a leaf's mean is its class-1 fraction, so the forest's mean
/// is scikit-learn's `predict_proba`.
fn fit_forest(x: &[Vec<f64>], y: &[usize], seed: u64) -> Fitted {
    let p = x[0].len();
    let flat: Vec<f64> = x.iter().flatten().copied().collect();
    let target: Vec<f64> = y.iter().map(|&v| v as f64).collect();
    let params = TreeParams {
        max_features: Some(((p as f64).sqrt() as usize).max(1)),
        ..TreeParams::default()
    };
    let forest = Forest::fit(&flat, p, &target, 1, FOREST_TREES, true, &params, seed);
    Fitted::RandomForest { forest }
}

/// smartcore's logistic regression, L2 `alpha` 1, on standardised features.
fn fit_logistic(x: &[Vec<f64>], y: &[usize]) -> Result<Fitted, ClassifyError> {
    let name = ClassifierKind::LogisticRegression.as_str();
    let scaler = Standardiser::fit(x);
    let xt: Vec<Vec<f64>> = x.iter().map(|r| scaler.apply(r)).collect();
    let labels: Vec<u32> = y.iter().map(|&v| v as u32).collect();
    let params = LogisticRegressionParameters::default().with_alpha(1.0);
    let lr = LogisticRegression::fit(&matrix(&xt)?, &labels, params)
        .map_err(|e| ClassifyError::Fit(name, e.to_string()))?;
    let coef = lr.coefficients();
    let coefficients = (0..xt[0].len()).map(|j| *coef.get((0, j))).collect();
    let intercept = *lr.intercept().get((0, 0));
    Ok(Fitted::LogisticRegression {
        scaler,
        coefficients,
        intercept,
    })
}

/// smartcore's SVC, RBF γ = 1/M on standardised features, C = 1.
fn fit_svm(x: &[Vec<f64>], y: &[usize], seed: u64) -> Result<Fitted, ClassifyError> {
    let name = ClassifierKind::Svm.as_str();
    let fit_err = |e: smartcore::error::Failed| ClassifyError::Fit(name, e.to_string());
    let scaler = Standardiser::fit(x);
    let xt: Vec<Vec<f64>> = x.iter().map(|r| scaler.apply(r)).collect();
    let m = xt[0].len().max(1);
    // smartcore 0.7's SVC reads rows wrongly (and panics) for matrices with fewer rows than
    // columns.
    if xt.len() < m {
        return Err(ClassifyError::TooFew(xt.len(), m));
    }
    let xtm = matrix(&xt)?;
    let labels: Vec<i32> = y.iter().map(|&v| if v == 1 { 1 } else { -1 }).collect();
    let gamma = 1.0 / m as f64;
    let params = SVCParameters::default()
        .with_c(1.0)
        .with_kernel(Kernels::rbf().with_gamma(gamma))
        .with_seed(Some(seed));
    let svc = SVC::fit(&xtm, &labels, &params).map_err(fit_err)?;
    let d_train = svc.decision_function(&xtm).map_err(fit_err)?;
    // smartcore keeps the kernel out of its serialized model; the support vectors, dual
    // coefficients and intercept are what its decision function reads.
    let state = serde_json::to_value(&svc).map_err(|e| ClassifyError::Fit(name, e.to_string()))?;
    let field = |k: &str| -> Result<serde_json::Value, ClassifyError> {
        state
            .get(k)
            .cloned()
            .ok_or_else(|| ClassifyError::Fit(name, format!("the fitted SVC has no {k}")))
    };
    let parse_err = |e: serde_json::Error| ClassifyError::Fit(name, e.to_string());
    let support_vectors: Vec<Vec<f64>> =
        serde_json::from_value(field("instances")?).map_err(parse_err)?;
    let dual_coefficients: Vec<f64> = serde_json::from_value(field("w")?).map_err(parse_err)?;
    let intercept: f64 = serde_json::from_value(field("b")?).map_err(parse_err)?;
    let mean = |lab: i32| {
        let v: Vec<f64> = d_train
            .iter()
            .zip(&labels)
            .filter(|(_, l)| **l == lab)
            .map(|p| *p.0)
            .collect();
        v.iter().sum::<f64>() / v.len().max(1) as f64
    };
    let orientation = if mean(1) >= mean(-1) { 1.0 } else { -1.0 };
    Ok(Fitted::Svm {
        scaler,
        gamma,
        support_vectors,
        dual_coefficients,
        intercept,
        orientation,
    })
}

/// smartcore's `SVC::decision_function` for one standardised row, in its order of
/// operations (so the margin is bit-identical): b + Σᵢ wᵢ exp(−γ ‖x − xᵢ‖²).
fn svm_decision(row: &[f64], gamma: f64, support: &[Vec<f64>], w: &[f64], b: f64) -> f64 {
    let mut f = b;
    for (sv, wi) in support.iter().zip(w) {
        let sq: f64 = row.iter().zip(sv).map(|(a, c)| (a - c) * (a - c)).sum();
        f += wi * (-gamma * sq).exp();
    }
    f
}

/// Trains `kind` on the train split and scores the test split (score of class 1): a fitted
/// [`SceneClassifier`] applied to every test row.
pub fn fit_score(
    kind: ClassifierKind,
    x_train: &[Vec<f64>],
    y_train: &[usize],
    x_test: &[Vec<f64>],
    seed: u64,
) -> Result<Vec<f64>, ClassifyError> {
    let classifier = SceneClassifier::fit(kind, x_train, y_train, seed)?;
    Ok(x_test.iter().map(|r| classifier.score(r)).collect())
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
    if x_test.is_empty() {
        return Err(ClassifyError::Empty);
    }
    Ok(SceneClassifier::fit(kind, x_train, y_train, seed)?.report(x_test, y_test))
}

impl SceneClassifier {
    /// The test-split report: metrics at [`decision_threshold`], PR and ROC curves, scores.
    pub fn report(&self, x_test: &[Vec<f64>], y_test: &[usize]) -> ClassifierReport {
        let scores: Vec<f64> = x_test.iter().map(|r| self.score(r)).collect();
        let threshold = decision_threshold(self.kind);
        let pred: Vec<usize> = scores.iter().map(|&s| usize::from(s > threshold)).collect();
        let metrics = classification_metrics(y_test, &pred, 2);
        let (pr_recall, pr_precision, average_precision) = pr_curve(y_test, &scores);
        let (roc_fpr, roc_tpr, roc_auc) = roc(y_test, &scores);
        ClassifierReport {
            classifier: self.kind.as_str(),
            metrics,
            average_precision,
            roc_auc,
            pr_recall,
            pr_precision,
            roc_fpr,
            roc_tpr,
            scores,
        }
    }
}

/// Binary gradient boosting with log-loss (scikit-learn's `GradientBoostingClassifier`):
/// start from the log-odds of the class-1 share, then add `learning_rate` × a depth-limited
/// CART (the shared [`Tree`]) fitted to the residuals y − p, whose leaves take the Newton step
/// Σr / Σp(1−p) over their training rows.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct GradientBoosting {
    #[serde(with = "crate::learn::exact::scalar")]
    init: f64,
    #[serde(with = "crate::learn::exact::scalar")]
    learning_rate: f64,
    trees: Vec<Tree>,
}

impl GradientBoosting {
    pub fn fit(
        x: &[Vec<f64>],
        y: &[usize],
        n_estimators: usize,
        learning_rate: f64,
        max_depth: usize,
    ) -> Self {
        let n = y.len();
        let p = x.first().map_or(0, Vec::len);
        let share = (y.iter().filter(|&&v| v == 1).count() as f64 / n.max(1) as f64)
            .clamp(1e-6, 1.0 - 1e-6);
        let init = (share / (1.0 - share)).ln();
        let flat: Vec<f64> = x.iter().flatten().copied().collect();
        let sorted = SortedFeatures::new(&flat, p);
        let weights = vec![1u32; n];
        let params = TreeParams {
            max_depth: Some(max_depth),
            ..TreeParams::default()
        };
        // All features are tried at every split, so the generator is never drawn from.
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(0);
        let mut f = vec![init; n];
        let mut trees = Vec::with_capacity(n_estimators);
        for _ in 0..n_estimators {
            let prob: Vec<f64> = f.iter().map(|v| 1.0 / (1.0 + (-v).exp())).collect();
            let resid: Vec<f64> = y.iter().zip(&prob).map(|(&t, p)| t as f64 - p).collect();
            let mut tree = Tree::fit_sorted(&sorted, &resid, 1, &weights, &params, &mut rng);
            let leaves: Vec<usize> = x.iter().map(|r| tree.leaf_of(r)).collect();
            let mut num = vec![0.0; tree.node_count()];
            let mut den = vec![0.0; tree.node_count()];
            for (i, &leaf) in leaves.iter().enumerate() {
                num[leaf] += resid[i];
                den[leaf] += prob[i] * (1.0 - prob[i]);
            }
            for node in 0..tree.node_count() {
                if tree.feature[node] < 0 {
                    tree.value[node] = if den[node].abs() < 1e-150 {
                        0.0
                    } else {
                        num[node] / den[node]
                    };
                }
            }
            for (fi, &leaf) in f.iter_mut().zip(&leaves) {
                *fi += learning_rate * tree.value[leaf];
            }
            trees.push(tree);
        }
        Self {
            init,
            learning_rate,
            trees,
        }
    }

    /// Probability of class 1 for one row.
    pub fn probability(&self, row: &[f64]) -> f64 {
        let z = self.init
            + self.learning_rate
                * self
                    .trees
                    .iter()
                    .map(|t| t.predict_row(row)[0])
                    .sum::<f64>();
        1.0 / (1.0 + (-z).exp())
    }

    pub fn predict_proba(&self, x: &[Vec<f64>]) -> Vec<f64> {
        x.iter().map(|r| self.probability(r)).collect()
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

    fn easy_problem() -> (Vec<Vec<f64>>, Vec<usize>) {
        let mut x = Vec::new();
        let mut y = Vec::new();
        for (k, i) in shuffled(40, 3).into_iter().enumerate() {
            let label = usize::from(i % 2 == 0);
            x.push(vec![
                label as f64 + (k % 3) as f64 * 0.2,
                (i % 5) as f64,
                0.25,
            ]);
            y.push(label);
        }
        (x, y)
    }

    #[test]
    fn saved_classifiers_score_bit_identically() {
        let (x, y) = easy_problem();
        let dir = tempfile::tempdir().unwrap();
        for kind in ClassifierKind::ALL {
            let c = SceneClassifier::fit(kind, &x, &y, 5).unwrap();
            assert_eq!(c.kind(), kind);
            assert_eq!(c.features(), 3);
            let path = dir.path().join(format!("{}.json", kind.as_str()));
            c.save(&path).unwrap();
            let back = SceneClassifier::load(&path).unwrap();
            assert_eq!(back, c, "{}", kind.as_str());
            for row in &x {
                assert_eq!(back.score(row).to_bits(), c.score(row).to_bits());
            }
            assert!(c.is_fallen(&[1.4, 0.0, 0.25]), "{}", kind.as_str());
            assert!(!c.is_fallen(&[0.0, 0.0, 0.25]), "{}", kind.as_str());
            // fit_score is fit-then-score.
            let s = fit_score(kind, &x, &y, &x[..3], 5).unwrap();
            for (a, row) in s.iter().zip(&x[..3]) {
                assert_eq!(a.to_bits(), c.score(row).to_bits());
            }
        }
    }

    #[test]
    fn forest_scores_are_vote_fractions_and_seeded() {
        let (x, y) = easy_problem();
        let a = SceneClassifier::fit(ClassifierKind::RandomForest, &x, &y, 1).unwrap();
        let b = SceneClassifier::fit(ClassifierKind::RandomForest, &x, &y, 1).unwrap();
        assert_eq!(a, b);
        for row in &x {
            let s = a.score(row);
            assert!((0.0..=1.0).contains(&s));
            // Fully grown trees have pure leaves: the score is a multiple of 1/100.
            assert!((s * 100.0 - (s * 100.0).round()).abs() < 1e-9);
        }
    }

    #[test]
    fn invalid_saved_classifiers_are_refused() {
        let (x, y) = easy_problem();
        let c = SceneClassifier::fit(ClassifierKind::LogisticRegression, &x, &y, 0).unwrap();
        let text = c.to_json();
        assert!(SceneClassifier::from_json(&text).is_ok());
        let wrong_format = text.replace(SCENE_CLASSIFIER_FORMAT, "other/1");
        assert!(matches!(
            SceneClassifier::from_json(&wrong_format),
            Err(ClassifyError::Saved(_))
        ));
        let wrong_width = text.replace("\"features\": 3", "\"features\": 4");
        assert!(SceneClassifier::from_json(&wrong_width).is_err());
        let e = SceneClassifier::load(Path::new("/nonexistent/c.json")).unwrap_err();
        assert!(e.to_string().starts_with("/nonexistent/c.json"));
        assert!(matches!(
            SceneClassifier::fit(ClassifierKind::Svm, &x[..2], &[0, 1], 0),
            Err(ClassifyError::TooFew(2, 3))
        ));
        assert!(matches!(
            SceneClassifier::fit(ClassifierKind::GradientBoosting, &x, &vec![1; 40], 0),
            Err(ClassifyError::OneClass(_))
        ));
    }

    /// The saved SVM's margin is smartcore's `decision_function`, bit for bit.
    #[test]
    fn svm_margin_is_smartcores_decision_function() {
        let (x, y) = easy_problem();
        let c = SceneClassifier::fit(ClassifierKind::Svm, &x, &y, 9).unwrap();
        let scaler = Standardiser::fit(&x);
        let xt: Vec<Vec<f64>> = x.iter().map(|r| scaler.apply(r)).collect();
        let labels: Vec<i32> = y.iter().map(|&v| if v == 1 { 1 } else { -1 }).collect();
        let params = SVCParameters::default()
            .with_c(1.0)
            .with_kernel(Kernels::rbf().with_gamma(1.0 / 3.0))
            .with_seed(Some(9));
        let xm = matrix(&xt).unwrap();
        let svc = SVC::fit(&xm, &labels, &params).unwrap();
        let d = svc.decision_function(&xm).unwrap();
        let Fitted::Svm { orientation, .. } = &c.fitted else {
            unreachable!()
        };
        for (row, want) in x.iter().zip(d) {
            assert_eq!(c.score(row).to_bits(), (want * orientation).to_bits());
        }
    }
}
