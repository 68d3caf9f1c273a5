//! Classification metrics with scikit-learn's semantics (`confusion_matrix`,
//! `precision_recall_fscore_support` with `zero_division=0`, macro and weighted averages,
//! `accuracy_score`), shared by fl-sim's window metrics and eval-vision's multi-stage
//! classifiers; tested against `../shared/fixtures/classification_metrics.json`.

use serde::Serialize;

/// `confusion[true][pred]`, as `sklearn.metrics.confusion_matrix`.
pub fn confusion<L: Copy + Into<usize>>(
    y_true: &[L],
    y_pred: &[L],
    classes: usize,
) -> Vec<Vec<u64>> {
    let mut m = vec![vec![0u64; classes]; classes];
    for (&t, &p) in y_true.iter().zip(y_pred) {
        let (t, p): (usize, usize) = (t.into(), p.into());
        if t < classes && p < classes {
            m[t][p] += 1;
        }
    }
    m
}

/// Precision, recall and F1 of one class; 0 where undefined (sklearn's `zero_division=0`).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Prf {
    pub precision: f64,
    pub recall: f64,
    pub f1: f64,
    pub support: u64,
}

fn ratio(a: u64, b: u64) -> f64 {
    if b == 0 { 0.0 } else { a as f64 / b as f64 }
}

pub fn per_class(m: &[Vec<u64>]) -> Vec<Prf> {
    (0..m.len())
        .map(|c| {
            let tp = m[c][c];
            let predicted: u64 = m.iter().map(|row| row[c]).sum();
            let actual: u64 = m[c].iter().sum();
            let precision = ratio(tp, predicted);
            let recall = ratio(tp, actual);
            let f1 = if precision + recall == 0.0 {
                0.0
            } else {
                2.0 * precision * recall / (precision + recall)
            };
            Prf {
                precision,
                recall,
                f1,
                support: actual,
            }
        })
        .collect()
}

/// Unweighted mean over classes (`average="macro"`).
pub fn macro_average(m: &[Vec<u64>]) -> Prf {
    let pc = per_class(m);
    let k = pc.len().max(1) as f64;
    Prf {
        precision: pc.iter().map(|p| p.precision).sum::<f64>() / k,
        recall: pc.iter().map(|p| p.recall).sum::<f64>() / k,
        f1: pc.iter().map(|p| p.f1).sum::<f64>() / k,
        support: pc.iter().map(|p| p.support).sum(),
    }
}

/// Support-weighted mean over classes (`average="weighted"`).
pub fn weighted_average(m: &[Vec<u64>]) -> Prf {
    let pc = per_class(m);
    let n: u64 = pc.iter().map(|p| p.support).sum();
    let w = |f: fn(&Prf) -> f64| {
        pc.iter().map(|p| f(p) * p.support as f64).sum::<f64>() / n.max(1) as f64
    };
    Prf {
        precision: w(|p| p.precision),
        recall: w(|p| p.recall),
        f1: w(|p| p.f1),
        support: n,
    }
}

pub fn accuracy(m: &[Vec<u64>]) -> f64 {
    let n: u64 = m.iter().flatten().sum();
    ratio((0..m.len()).map(|c| m[c][c]).sum(), n)
}
