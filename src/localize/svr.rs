//! The paper's "SVM" row: ε-SVR with an RBF kernel, one per axis, fitted by smartcore (as
//! scikit-learn's `SVR` inside `MultiOutputRegressor`). smartcore's fitted `SVR` borrows its
//! parameters and cannot predict after deserialisation, so the support vectors, weights and
//! bias are copied out of it and prediction is done here (checked against smartcore's own).

use serde::{Deserialize, Serialize};
use smartcore::linalg::basic::matrix::DenseMatrix;
use smartcore::svm::Kernels;
use smartcore::svm::svr::{SVR, SVRParameters};

/// Hyper-parameters (scikit-learn's names and defaults).
#[derive(Debug, Clone, Copy, Serialize, Deserialize, PartialEq)]
pub struct SvrParams {
    pub c: f64,
    pub epsilon: f64,
    /// RBF γ; `None` = scikit-learn's "scale", 1 / (features × variance of all inputs).
    pub gamma: Option<f64>,
    pub tol: f64,
}

impl Default for SvrParams {
    fn default() -> Self {
        Self {
            c: 1.0,
            epsilon: 0.1,
            gamma: None,
            tol: 1e-3,
        }
    }
}

/// One axis's fitted SVR: f(x) = b + Σ wᵢ · exp(−γ |x − svᵢ|²).
#[derive(Debug, Clone, PartialEq)]
pub struct SvrAxis {
    pub gamma: f64,
    pub p: usize,
    /// Row-major support vectors.
    pub support: Vec<f64>,
    pub weights: Vec<f64>,
    pub bias: f64,
}

#[derive(Debug, thiserror::Error)]
pub enum SvrError {
    #[error("smartcore SVR: {0}")]
    Smartcore(String),
    #[error("cannot read smartcore's fitted SVR: {0}")]
    Layout(String),
}

/// scikit-learn's `gamma="scale"`.
pub fn scale_gamma(x: &[f64], p: usize) -> f64 {
    let n = x.len() as f64;
    let mean = x.iter().sum::<f64>() / n;
    let var = x.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / n;
    if var > 0.0 {
        1.0 / (p as f64 * var)
    } else {
        1.0
    }
}

impl SvrAxis {
    pub fn fit(x: &[f64], p: usize, target: &[f64], params: &SvrParams) -> Result<Self, SvrError> {
        let gamma = params.gamma.unwrap_or_else(|| scale_gamma(x, p));
        let rows: Vec<Vec<f64>> = x.chunks(p).map(<[f64]>::to_vec).collect();
        let xm = DenseMatrix::from_2d_vec(&rows).map_err(|e| SvrError::Smartcore(e.to_string()))?;
        let y = target.to_vec();
        let sp = SVRParameters::default()
            .with_c(params.c)
            .with_eps(params.epsilon)
            .with_tol(params.tol)
            .with_kernel(Kernels::rbf().with_gamma(gamma));
        let model = SVR::fit(&xm, &y, &sp).map_err(|e| SvrError::Smartcore(e.to_string()))?;
        let value = serde_json::to_value(&model).map_err(|e| SvrError::Layout(e.to_string()))?;
        let instances: Vec<Vec<f64>> = serde_json::from_value(value["instances"].clone())
            .map_err(|e| SvrError::Layout(format!("instances: {e}")))?;
        let weights: Vec<f64> = serde_json::from_value(value["w"].clone())
            .map_err(|e| SvrError::Layout(format!("w: {e}")))?;
        let bias: f64 = serde_json::from_value(value["b"].clone())
            .map_err(|e| SvrError::Layout(format!("b: {e}")))?;
        if instances.len() != weights.len() || instances.iter().any(|r| r.len() != p) {
            return Err(SvrError::Layout(
                "support vectors and weights disagree".into(),
            ));
        }
        Ok(Self {
            gamma,
            p,
            support: instances.into_iter().flatten().collect(),
            weights,
            bias,
        })
    }

    pub fn predict_row(&self, row: &[f64]) -> f64 {
        let mut f = self.bias;
        for (sv, w) in self.support.chunks(self.p).zip(&self.weights) {
            let d2: f64 = row.iter().zip(sv).map(|(a, b)| (a - b) * (a - b)).sum();
            f += w * (-self.gamma * d2).exp();
        }
        f
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn own_prediction_matches_smartcore() {
        let x: Vec<f64> = (0..80)
            .map(|i| ((i * 7) % 23) as f64 / 11.5 - 1.0)
            .collect();
        let p = 2;
        let target: Vec<f64> = x.chunks(p).map(|r| 3.0 * r[0] - r[1] * r[1]).collect();
        let params = SvrParams::default();
        let ours = SvrAxis::fit(&x, p, &target, &params).unwrap();
        let rows: Vec<Vec<f64>> = x.chunks(p).map(<[f64]>::to_vec).collect();
        let xm = DenseMatrix::from_2d_vec(&rows).unwrap();
        let sp = SVRParameters::default()
            .with_c(1.0)
            .with_eps(0.1)
            .with_tol(1e-3)
            .with_kernel(Kernels::rbf().with_gamma(ours.gamma));
        let theirs = SVR::fit(&xm, &target, &sp).unwrap();
        let tp = theirs.predict(&xm).unwrap();
        for (row, t) in rows.iter().zip(&tp) {
            assert!((ours.predict_row(row) - t).abs() < 1e-9);
        }
        assert!((ours.gamma - scale_gamma(&x, p)).abs() < 1e-15);
    }
}
