//! The paper's "SVM" row: ε-SVR with an RBF kernel, one per axis (as scikit-learn's `SVR`
//! inside `MultiOutputRegressor`).
//!
//! The dual is solved here with libsvm's algorithm (the solver behind scikit-learn's `SVR`):
//! SMO on the 2n variables (α, α*) with second-order working-set selection (Fan, Chen & Lin
//! 2005), stopping when the maximal KKT violation is below `tol`, and b from the free support
//! vectors. smartcore 0.7's `SVR` solves the same problem (the unit tests check that both reach
//! the same function) but took ~6 s per axis on 3300 fingerprints against libsvm's ~1 s: it
//! evaluates every kernel value through allocating vector operations and scans its support
//! vectors through generic number conversions at every step. Here the RBF Gram matrix is
//! computed once per training set, in parallel, stored in f32 as libsvm's kernel cache stores
//! it, and shared by the x and y machines; no shrinking (it changes speed, not the optimum).

use rayon::prelude::*;
use serde::{Deserialize, Serialize};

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
    #[error("SVR needs C > 0 and epsilon >= 0 (got C = {c}, epsilon = {epsilon})")]
    BadParameters { c: f64, epsilon: f64 },
    #[error("no training rows")]
    Empty,
}

/// The RBF Gram matrix K[i][j] = exp(−γ |xᵢ − xⱼ|²) of a training set, row-major, in f32.
#[derive(Debug, Clone)]
pub struct RbfGram {
    n: usize,
    gamma: f64,
    k: Vec<f32>,
}

impl RbfGram {
    pub fn new(x: &[f64], p: usize, gamma: f64) -> Self {
        let n = x.len().checked_div(p).unwrap_or(0);
        let mut k = vec![0f32; n * n];
        k.par_chunks_mut(n.max(1)).enumerate().for_each(|(i, row)| {
            let a = &x[i * p..(i + 1) * p];
            for (j, v) in row.iter_mut().enumerate() {
                let b = &x[j * p..(j + 1) * p];
                let d2: f64 = a.iter().zip(b).map(|(u, w)| (u - w) * (u - w)).sum();
                *v = (-gamma * d2).exp() as f32;
            }
        });
        Self { n, gamma, k }
    }

    fn row(&self, i: usize) -> &[f32] {
        &self.k[i * self.n..(i + 1) * self.n]
    }
}

/// libsvm's `TAU`: the curvature used when a pair's is not positive.
const TAU: f64 = 1e-12;

/// Solves the ε-SVR dual for targets `z` on `gram`; returns (αᵢ − αᵢ*, b) with
/// f(x) = Σ (αᵢ − αᵢ*) K(xᵢ, x) + b. Variables t < n are the αᵢ (sign +1), t ≥ n the αᵢ*
/// (sign −1), as in libsvm's `solve_epsilon_svr`.
fn solve_epsilon_svr(gram: &RbfGram, z: &[f64], params: &SvrParams) -> (Vec<f64>, f64) {
    let n = gram.n;
    let c = params.c;
    let mut alpha = vec![0.0f64; 2 * n];
    // Gradient of ½ αᵀQα + pᵀα at α = 0: p = ε ∓ z.
    let mut g: Vec<f64> = (0..2 * n)
        .map(|t| {
            if t < n {
                params.epsilon - z[t]
            } else {
                params.epsilon + z[t - n]
            }
        })
        .collect();
    let sign = |t: usize| if t < n { 1.0 } else { -1.0 };
    let diag: Vec<f64> = (0..n).map(|i| f64::from(gram.row(i)[i])).collect();
    let max_iter = (100 * n).max(10_000_000);
    let mut u = vec![0.0f64; n];
    for _ in 0..max_iter {
        // Working set (libsvm's `select_working_set`): i maximises −yₜ∇ₜ over I_up ...
        let (mut gmax, mut imax) = (f64::NEG_INFINITY, usize::MAX);
        for t in 0..n {
            if alpha[t] < c && -g[t] >= gmax {
                gmax = -g[t];
                imax = t;
            }
        }
        for t in n..2 * n {
            if alpha[t] > 0.0 && g[t] >= gmax {
                gmax = g[t];
                imax = t;
            }
        }
        if imax == usize::MAX {
            break;
        }
        // ... and j the largest second-order decrease of the objective over I_low
        // (the curvature Kᵢᵢ + Kⱼⱼ − 2Kᵢⱼ is the same for every sign combination).
        let ki = gram.row(imax % n);
        let kii = diag[imax % n];
        let (mut gmax2, mut jmin, mut obj_min) = (f64::NEG_INFINITY, usize::MAX, f64::INFINITY);
        for j in 0..n {
            if alpha[j] > 0.0 {
                let gj = g[j];
                if gj >= gmax2 {
                    gmax2 = gj;
                }
                let diff = gmax + gj;
                if diff > 0.0 {
                    let quad = kii + diag[j] - 2.0 * f64::from(ki[j]);
                    let obj = -(diff * diff) / if quad > 0.0 { quad } else { TAU };
                    if obj <= obj_min {
                        jmin = j;
                        obj_min = obj;
                    }
                }
            }
        }
        for j in 0..n {
            let t = j + n;
            if alpha[t] < c {
                let gt = g[t];
                if -gt >= gmax2 {
                    gmax2 = -gt;
                }
                let diff = gmax - gt;
                if diff > 0.0 {
                    let quad = kii + diag[j] - 2.0 * f64::from(ki[j]);
                    let obj = -(diff * diff) / if quad > 0.0 { quad } else { TAU };
                    if obj <= obj_min {
                        jmin = t;
                        obj_min = obj;
                    }
                }
            }
        }
        if gmax + gmax2 < params.tol || jmin == usize::MAX {
            break;
        }
        let (i, j) = (imax, jmin);
        let (yi, yj) = (sign(i), sign(j));
        let kj = gram.row(j % n);
        let quad = kii + diag[j % n] - 2.0 * f64::from(ki[j % n]);
        let quad = if quad > 0.0 { quad } else { TAU };
        let (old_i, old_j) = (alpha[i], alpha[j]);
        // libsvm's two-variable update, clipped to [0, C] (the same C for every variable).
        if yi != yj {
            let delta = (-g[i] - g[j]) / quad;
            let diff = alpha[i] - alpha[j];
            alpha[i] += delta;
            alpha[j] += delta;
            if diff > 0.0 {
                if alpha[j] < 0.0 {
                    alpha[j] = 0.0;
                    alpha[i] = diff;
                }
            } else if alpha[i] < 0.0 {
                alpha[i] = 0.0;
                alpha[j] = -diff;
            }
            if diff > 0.0 {
                if alpha[i] > c {
                    alpha[i] = c;
                    alpha[j] = c - diff;
                }
            } else if alpha[j] > c {
                alpha[j] = c;
                alpha[i] = c + diff;
            }
        } else {
            let delta = (g[i] - g[j]) / quad;
            let sum = alpha[i] + alpha[j];
            alpha[i] -= delta;
            alpha[j] += delta;
            if sum > c {
                if alpha[i] > c {
                    alpha[i] = c;
                    alpha[j] = sum - c;
                }
            } else if alpha[j] < 0.0 {
                alpha[j] = 0.0;
                alpha[i] = sum;
            }
            if sum > c {
                if alpha[j] > c {
                    alpha[j] = c;
                    alpha[i] = sum - c;
                }
            } else if alpha[i] < 0.0 {
                alpha[i] = 0.0;
                alpha[j] = sum;
            }
        }
        // ∇ += Q[:, i] Δαᵢ + Q[:, j] Δαⱼ with Q[t][s] = yₜ yₛ K(t mod n, s mod n).
        let (di, dj) = (yi * (alpha[i] - old_i), yj * (alpha[j] - old_j));
        for ((uk, a), b) in u.iter_mut().zip(ki).zip(kj) {
            *uk = di * f64::from(*a) + dj * f64::from(*b);
        }
        let (g_plus, g_minus) = g.split_at_mut(n);
        for ((gp, gm), uk) in g_plus.iter_mut().zip(g_minus.iter_mut()).zip(&u) {
            *gp += uk;
            *gm -= uk;
        }
    }
    // b = −ρ, ρ the mean of yₜ∇ₜ over the free variables, else the middle of its bounds
    // (libsvm's `calculate_rho`).
    let (mut ub, mut lb, mut sum_free, mut free) = (f64::INFINITY, f64::NEG_INFINITY, 0.0, 0usize);
    for t in 0..2 * n {
        let y = sign(t);
        let yg = y * g[t];
        if alpha[t] >= c {
            if y < 0.0 {
                ub = ub.min(yg);
            } else {
                lb = lb.max(yg);
            }
        } else if alpha[t] <= 0.0 {
            if y > 0.0 {
                ub = ub.min(yg);
            } else {
                lb = lb.max(yg);
            }
        } else {
            free += 1;
            sum_free += yg;
        }
    }
    let rho = if free > 0 {
        sum_free / free as f64
    } else {
        (ub + lb) / 2.0
    };
    let coef = (0..n).map(|t| alpha[t] - alpha[t + n]).collect();
    (coef, -rho)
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
        Self::fit_gram(&RbfGram::new(x, p, gamma), x, p, target, params)
    }

    /// Fits on the Gram matrix of `x` (computed once, shared by the two axes).
    pub fn fit_gram(
        gram: &RbfGram,
        x: &[f64],
        p: usize,
        target: &[f64],
        params: &SvrParams,
    ) -> Result<Self, SvrError> {
        if params.c.is_nan() || params.c <= 0.0 || params.epsilon.is_nan() || params.epsilon < 0.0 {
            return Err(SvrError::BadParameters {
                c: params.c,
                epsilon: params.epsilon,
            });
        }
        if gram.n == 0 {
            return Err(SvrError::Empty);
        }
        let (coef, bias) = solve_epsilon_svr(gram, target, params);
        let mut support = Vec::new();
        let mut weights = Vec::new();
        for (i, &w) in coef.iter().enumerate() {
            if w != 0.0 {
                support.extend_from_slice(&x[i * p..(i + 1) * p]);
                weights.push(w);
            }
        }
        Ok(Self {
            gamma: gram.gamma,
            p,
            support,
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
    use smartcore::linalg::basic::matrix::DenseMatrix;
    use smartcore::svm::Kernels;
    use smartcore::svm::svr::{SVR, SVRParameters};

    #[derive(serde::Deserialize)]
    struct Reference {
        p: usize,
        x: Vec<f64>,
        y: Vec<f64>,
        test_x: Vec<f64>,
        gamma: f64,
        n_support: usize,
        intercept: f64,
        predict: Vec<f64>,
    }

    /// scripts/localizer_svr_reference.py: scikit-learn's (libsvm's) SVR on 300 points. Both
    /// stop within tol = 1e-3 of the optimum, so the functions agree to about that.
    #[test]
    fn matches_scikit_learn() {
        let r: Reference = serde_json::from_str(include_str!("testdata/sklearn_svr.json")).unwrap();
        let ours = SvrAxis::fit(&r.x, r.p, &r.y, &SvrParams::default()).unwrap();
        assert!((ours.gamma - r.gamma).abs() < 1e-12 * r.gamma);
        assert!(
            ours.weights.len().abs_diff(r.n_support) <= 3,
            "{} support vectors vs scikit-learn's {}",
            ours.weights.len(),
            r.n_support
        );
        assert!((ours.bias - r.intercept).abs() < 5e-3, "b {}", ours.bias);
        for (row, want) in r.test_x.chunks(r.p).zip(&r.predict) {
            let got = ours.predict_row(row);
            assert!((got - want).abs() < 5e-3, "{got} vs scikit-learn {want}");
        }
    }

    #[test]
    fn reaches_smartcores_solution() {
        let x: Vec<f64> = (0..80)
            .map(|i| ((i * 7) % 23) as f64 / 11.5 - 1.0)
            .collect();
        let p = 2;
        let target: Vec<f64> = x.chunks(p).map(|r| 3.0 * r[0] - r[1] * r[1]).collect();
        let ours = SvrAxis::fit(&x, p, &target, &SvrParams::default()).unwrap();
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
            assert!((ours.predict_row(row) - t).abs() < 5e-3);
        }
        assert!((ours.gamma - scale_gamma(&x, p)).abs() < 1e-15);
        assert!(matches!(
            SvrAxis::fit(
                &x,
                p,
                &target,
                &SvrParams {
                    c: 0.0,
                    ..SvrParams::default()
                }
            ),
            Err(SvrError::BadParameters { .. })
        ));
    }
}
