//! The multi-stage vision's second stage (paper §"Multi Stage Detection"): a classifier on a
//! frame's scene features, fitted once on eval-vision's training features and then asked for
//! every frame the robot takes.
//!
//! [`crate::vision::classify::fit_score`] fits and scores in one call; calling it per frame
//! re-trained the classifier on every frame (100 trees each time for the random forest). This
//! adapter fits the same models with the same seeds once and keeps them, so the scores are the
//! ones `fit_score` gives (the tests check equality). It mirrors the `SceneClassifier` API
//! planned for `vision::classify` (`fit`, `score`, `is_fallen`): once that lands,
//! [`SecondStage`] becomes a re-export of it.

use smartcore::ensemble::random_forest_classifier::{
    RandomForestClassifier, RandomForestClassifierParameters,
};
use smartcore::linalg::basic::arrays::Array;
use smartcore::linalg::basic::matrix::DenseMatrix;
use smartcore::linear::logistic_regression::{LogisticRegression, LogisticRegressionParameters};
use smartcore::svm::svc::{SVC, SVCParameters};
use smartcore::svm::{Kernel, Kernels};

use crate::vision::classify::{
    ClassifierKind, ClassifyError, GradientBoosting, decision_threshold,
};

/// Trees of the random forest (as `fit_score`).
const FOREST_TREES: u64 = 100;

type Forest = RandomForestClassifier<f64, u32, DenseMatrix<f64>, Vec<u32>>;

/// A fitted second-stage classifier.
#[derive(Debug)]
pub struct SecondStage {
    kind: ClassifierKind,
    model: Fitted,
}

#[derive(Debug)]
enum Fitted {
    /// One-tree forests with seeds `seed + t`: the vote fraction is the score.
    RandomForest(Vec<Forest>),
    Logistic {
        scale: Standardiser,
        coefficients: Vec<f64>,
        intercept: f64,
    },
    Boosting(GradientBoosting),
    /// The SVC's support vectors and weights: smartcore's `SVC` borrows its parameters and
    /// the scored matrix for its whole lifetime, so it cannot be kept.
    Svm {
        scale: Standardiser,
        kernel: Kernels,
        vectors: Vec<Vec<f64>>,
        weights: Vec<f64>,
        bias: f64,
        /// +1 or −1, so that a larger margin means fallen.
        sign: f64,
    },
}

/// Per-feature mean and standard deviation of the training rows (a constant feature keeps a
/// deviation of 1), as `vision::classify` standardises.
#[derive(Debug, Clone)]
struct Standardiser {
    mean: Vec<f64>,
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

impl SecondStage {
    /// Fits `kind` on the training rows (label 1 = fallen) with `seed`.
    pub fn fit(
        kind: ClassifierKind,
        x: &[Vec<f64>],
        y: &[usize],
        seed: u64,
    ) -> Result<Self, ClassifyError> {
        if x.is_empty() {
            return Err(ClassifyError::Empty);
        }
        let name = kind.as_str();
        let fit_err = |e: smartcore::error::Failed| ClassifyError::Fit(name, e.to_string());
        let labels: Vec<u32> = y.iter().map(|&v| v as u32).collect();
        let model = match kind {
            ClassifierKind::RandomForest => {
                let xt = matrix(x)?;
                let forests = (0..FOREST_TREES)
                    .map(|t| {
                        let params = RandomForestClassifierParameters::default()
                            .with_n_trees(1)
                            .with_seed(seed.wrapping_add(t));
                        Forest::fit(&xt, &labels, params).map_err(fit_err)
                    })
                    .collect::<Result<_, _>>()?;
                Fitted::RandomForest(forests)
            }
            ClassifierKind::LogisticRegression => {
                let scale = Standardiser::fit(x);
                let xt: Vec<Vec<f64>> = x.iter().map(|r| scale.apply(r)).collect();
                let params = LogisticRegressionParameters::default().with_alpha(1.0);
                let lr =
                    LogisticRegression::fit(&matrix(&xt)?, &labels, params).map_err(fit_err)?;
                let m = xt[0].len();
                Fitted::Logistic {
                    coefficients: (0..m).map(|j| *lr.coefficients().get((0, j))).collect(),
                    intercept: *lr.intercept().get((0, 0)),
                    scale,
                }
            }
            ClassifierKind::GradientBoosting => {
                Fitted::Boosting(GradientBoosting::fit(x, y, 100, 0.1, 3))
            }
            ClassifierKind::Svm => fit_svm(x, y, seed, fit_err)?,
        };
        Ok(Self { kind, model })
    }

    pub fn kind(&self) -> ClassifierKind {
        self.kind
    }

    /// The score of class 1 (fallen) for one feature row, as `fit_score` gives it.
    pub fn score(&self, features: &[f64]) -> Result<f64, ClassifyError> {
        let name = self.kind.as_str();
        let fit_err = |e: smartcore::error::Failed| ClassifyError::Fit(name, e.to_string());
        match &self.model {
            Fitted::RandomForest(forests) => {
                let row = matrix(&[features.to_vec()])?;
                let mut votes = 0.0;
                for forest in forests {
                    votes += f64::from(forest.predict(&row).map_err(fit_err)?[0]);
                }
                Ok(votes / forests.len() as f64)
            }
            Fitted::Logistic {
                scale,
                coefficients,
                intercept,
            } => {
                let z: f64 = scale
                    .apply(features)
                    .iter()
                    .enumerate()
                    .map(|(j, v)| v * coefficients[j])
                    .sum::<f64>()
                    + intercept;
                Ok(1.0 / (1.0 + (-z).exp()))
            }
            Fitted::Boosting(model) => Ok(model.predict_proba(&[features.to_vec()])[0]),
            Fitted::Svm {
                scale,
                kernel,
                vectors,
                weights,
                bias,
                sign,
            } => {
                // smartcore's SVC decision function, term by term in its order.
                let row = scale.apply(features);
                let mut f = *bias;
                for (v, w) in vectors.iter().zip(weights) {
                    f += w * kernel.apply(&row, v).map_err(fit_err)?;
                }
                Ok(f * sign)
            }
        }
    }

    /// Whether the frame shows a fallen person (the score above the classifier's threshold).
    pub fn is_fallen(&self, features: &[f64]) -> Result<bool, ClassifyError> {
        Ok(self.score(features)? > decision_threshold(self.kind))
    }
}

/// The SVC fields kept after fitting (smartcore serialises them; nothing else exposes them).
#[derive(serde::Deserialize)]
struct SvcState {
    instances: Vec<Vec<f64>>,
    w: Vec<f64>,
    b: f64,
}

fn fit_svm(
    x: &[Vec<f64>],
    y: &[usize],
    seed: u64,
    fit_err: impl Fn(smartcore::error::Failed) -> ClassifyError,
) -> Result<Fitted, ClassifyError> {
    let scale = Standardiser::fit(x);
    let xt: Vec<Vec<f64>> = x.iter().map(|r| scale.apply(r)).collect();
    let m = xt[0].len().max(1);
    if xt.len() < m {
        return Err(ClassifyError::TooFew(xt.len(), m));
    }
    let xtm = matrix(&xt)?;
    let labels: Vec<i32> = y.iter().map(|&v| if v == 1 { 1 } else { -1 }).collect();
    let kernel = || Kernels::rbf().with_gamma(1.0 / m as f64);
    let params = SVCParameters::default()
        .with_c(1.0)
        .with_kernel(kernel())
        .with_seed(Some(seed));
    let svc = SVC::fit(&xtm, &labels, &params).map_err(&fit_err)?;
    let d_train = svc.decision_function(&xtm).map_err(&fit_err)?;
    let mean = |lab: i32| {
        let v: Vec<f64> = d_train
            .iter()
            .zip(&labels)
            .filter(|(_, l)| **l == lab)
            .map(|p| *p.0)
            .collect();
        v.iter().sum::<f64>() / v.len().max(1) as f64
    };
    let sign = if mean(1) >= mean(-1) { 1.0 } else { -1.0 };
    let state: SvcState = serde_json::to_value(&svc)
        .and_then(serde_json::from_value)
        .map_err(|e| ClassifyError::Fit("SVM", format!("cannot read the fitted SVC: {e}")))?;
    Ok(Fitted::Svm {
        scale,
        kernel: kernel(),
        vectors: state.instances,
        weights: state.w,
        bias: state.b,
        sign,
    })
}

/// A problem in a training features file (eval-vision's `features_*.csv`).
#[derive(Debug, thiserror::Error)]
pub enum FeaturesError {
    #[error("line {line}: {why}")]
    Line { line: usize, why: String },
    #[error("the classifier needs both fallen (1) and not fallen (0) rows")]
    OneClass,
}

/// Parses eval-vision's `features_*.csv` (`image,label_fallen,<13 features>`) into training
/// rows and labels; both labels must occur.
// TODO(formats::features): read through the shared features format once it lands.
pub fn parse_training_features(text: &str) -> Result<(Vec<Vec<f64>>, Vec<usize>), FeaturesError> {
    use crate::vision::features::FEATURE_NAMES;
    let at = |line: usize, why: String| FeaturesError::Line { line, why };
    let mut lines = text.lines().enumerate();
    let want = format!("image,label_fallen,{}", FEATURE_NAMES.join(","));
    match lines.next() {
        Some((_, h)) if h.trim_end() == want => {}
        _ => return Err(at(1, format!("header must be `{want}`"))),
    }
    let (mut x, mut y) = (Vec::new(), Vec::new());
    for (i, l) in lines.filter(|(_, l)| !l.trim().is_empty()) {
        let cells: Vec<&str> = l.trim_end().split(',').collect();
        if cells.len() != FEATURE_NAMES.len() + 2 {
            let why = format!(
                "{} columns, expected {}",
                cells.len(),
                FEATURE_NAMES.len() + 2
            );
            return Err(at(i + 1, why));
        }
        let label = match cells[1] {
            "0" => 0,
            "1" => 1,
            other => return Err(at(i + 1, format!("label_fallen `{other}` is not 0 or 1"))),
        };
        let mut row = Vec::with_capacity(FEATURE_NAMES.len());
        for (name, cell) in FEATURE_NAMES.iter().zip(&cells[2..]) {
            let Some(v) = cell.parse::<f64>().ok().filter(|v| v.is_finite()) else {
                return Err(at(i + 1, format!("{name} `{cell}` is not a finite number")));
            };
            row.push(v);
        }
        x.push(row);
        y.push(label);
    }
    if !(y.contains(&0) && y.contains(&1)) {
        return Err(FeaturesError::OneClass);
    }
    Ok((x, y))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::vision::classify::fit_score;

    /// Two noisy clusters of 13-feature rows (fallen rows have larger odd features).
    fn data() -> (Vec<Vec<f64>>, Vec<usize>) {
        let mut state = 7u64;
        let mut noise = move || {
            state = state
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            (state >> 11) as f64 / (1u64 << 53) as f64
        };
        let (mut x, mut y) = (Vec::new(), Vec::new());
        for i in 0..40 {
            let label = i % 2;
            let row = (0..13)
                .map(|j| noise() + if j % 2 == 1 { label as f64 * 0.8 } else { 0.0 })
                .collect();
            x.push(row);
            y.push(label);
        }
        (x, y)
    }

    #[test]
    fn fitting_once_scores_as_refitting_per_frame() {
        let (x, y) = data();
        let (train_x, train_y) = (&x[..30], &y[..30]);
        for kind in ClassifierKind::ALL {
            let stage = SecondStage::fit(kind, train_x, train_y, 42).unwrap();
            for row in &x[30..] {
                let per_frame =
                    fit_score(kind, train_x, train_y, std::slice::from_ref(row), 42).unwrap()[0];
                assert_eq!(stage.score(row).unwrap(), per_frame, "{kind:?}");
                assert_eq!(
                    stage.is_fallen(row).unwrap(),
                    per_frame > decision_threshold(kind)
                );
            }
        }
    }

    #[test]
    fn training_features_name_the_line_and_need_both_labels() {
        use crate::vision::features::FEATURE_NAMES;
        let header = format!("image,label_fallen,{}", FEATURE_NAMES.join(","));
        let zeros = vec!["0.5"; FEATURE_NAMES.len()].join(",");
        let text = format!("{header}\na.png,1,{zeros}\n\nb.png,0,{zeros}\n");
        let (x, y) = parse_training_features(&text).unwrap();
        assert_eq!(
            (x.len(), x[0].len(), y),
            (2, FEATURE_NAMES.len(), vec![1, 0])
        );
        let bad = format!("{header}\na.png,2,{zeros}\n");
        let e = parse_training_features(&bad).unwrap_err().to_string();
        assert!(e.starts_with("line 2: label_fallen `2`"), "{e}");
        let one = format!("{header}\na.png,1,{zeros}\n");
        assert!(matches!(
            parse_training_features(&one),
            Err(FeaturesError::OneClass)
        ));
        assert!(
            parse_training_features("x\n")
                .unwrap_err()
                .to_string()
                .starts_with("line 1")
        );
    }

    #[test]
    fn the_svm_needs_as_many_rows_as_features() {
        let (x, y) = data();
        let e = SecondStage::fit(ClassifierKind::Svm, &x[..4], &y[..4], 1).unwrap_err();
        assert!(matches!(e, ClassifyError::TooFew(4, 13)), "{e}");
        assert!(matches!(
            SecondStage::fit(ClassifierKind::RandomForest, &[], &[], 1),
            Err(ClassifyError::Empty)
        ));
    }
}
