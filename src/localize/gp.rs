//! Gaussian-process regression for the paper's "Gaussian Process" row, as scikit-learn's
//! `GaussianProcessRegressor(kernel=C·RBF + White, normalize_y=True)`: targets are centred and
//! scaled per axis before fitting (without that a zero-mean GP on metres pulls every prediction
//! away from the training data towards (0, 0) — the likely cause of the paper's 6 m error), one
//! kernel is shared by x and y, and its three hyper-parameters (signal variance, length scale,
//! noise variance) maximise the log marginal likelihood summed over both axes.
//!
//! Neither smartcore nor linfa has a GP; egobox-gp and friedrich do, but both fit one GP per
//! output and optimise on the full kernel matrix at every step, which at a few thousand points
//! costs minutes per fold. Here the likelihood is maximised (Nelder–Mead on log-parameters) on
//! a seeded subset of at most `fit_subset` training points and the final model is solved on at
//! most `max_train` points with a blocked, row-parallel Cholesky factorisation.

use rand::SeedableRng;
use rand::seq::SliceRandom;
use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

/// Hyper-parameters of the GP fit.
#[derive(Debug, Clone, Copy, Serialize, Deserialize, PartialEq)]
pub struct GpParams {
    /// Training points the marginal likelihood is maximised on (seeded subset).
    pub fit_subset: usize,
    /// Training points the final model is solved on (seeded subset when there are more).
    pub max_train: usize,
    /// Likelihood evaluations of the optimiser.
    pub max_evals: usize,
}

impl Default for GpParams {
    fn default() -> Self {
        Self {
            fit_subset: 800,
            max_train: 4000,
            max_evals: 150,
        }
    }
}

/// Kernel k(a, b) = signal · exp(−|a − b|² / (2 · length²)) + noise · [a = b].
#[derive(Debug, Clone, Copy, Serialize, Deserialize, PartialEq)]
pub struct Kernel {
    pub signal: f64,
    pub length: f64,
    pub noise: f64,
}

impl Kernel {
    fn cov(&self, a: &[f64], b: &[f64]) -> f64 {
        let d2: f64 = a.iter().zip(b).map(|(u, v)| (u - v) * (u - v)).sum();
        self.signal * (-0.5 * d2 / (self.length * self.length)).exp()
    }
}

/// A fitted GP: training inputs, weights α = K⁻¹ y (normalised), and the normalisation.
#[derive(Debug, Clone, PartialEq)]
pub struct GaussianProcess {
    pub kernel: Kernel,
    pub p: usize,
    pub outputs: usize,
    /// Row-major training inputs.
    pub x_train: Vec<f64>,
    /// Row-major α, one column per output.
    pub alpha: Vec<f64>,
    pub y_mean: Vec<f64>,
    pub y_std: Vec<f64>,
    pub log_marginal_likelihood: f64,
}

/// Why a GP could not be fitted.
#[derive(Debug, thiserror::Error)]
pub enum GpError {
    #[error("the kernel matrix is not positive definite even with noise {0:e}")]
    NotPositiveDefinite(f64),
    #[error("no training points")]
    Empty,
}

fn subset(n: usize, take: usize, rng: &mut ChaCha8Rng) -> Vec<usize> {
    let mut idx: Vec<usize> = (0..n).collect();
    if take < n {
        idx.shuffle(rng);
        idx.truncate(take);
        idx.sort_unstable();
    }
    idx
}

fn gather(x: &[f64], p: usize, rows: &[usize]) -> Vec<f64> {
    rows.iter()
        .flat_map(|&r| x[r * p..(r + 1) * p].iter().copied())
        .collect()
}

fn kernel_matrix(kernel: &Kernel, x: &[f64], p: usize) -> Vec<f64> {
    let n = x.len() / p;
    let mut k = vec![0.0; n * n];
    k.par_chunks_mut(n).enumerate().for_each(|(i, row)| {
        let a = &x[i * p..(i + 1) * p];
        for (j, v) in row.iter_mut().enumerate().take(i + 1) {
            *v = kernel.cov(a, &x[j * p..(j + 1) * p]);
        }
        row[i] += kernel.noise;
    });
    k
}

fn dot(a: &[f64], b: &[f64]) -> f64 {
    let mut acc = [0.0f64; 4];
    let chunks = a.len() / 4;
    for c in 0..chunks {
        for l in 0..4 {
            acc[l] += a[4 * c + l] * b[4 * c + l];
        }
    }
    let mut s = (acc[0] + acc[1]) + (acc[2] + acc[3]);
    for i in 4 * chunks..a.len() {
        s += a[i] * b[i];
    }
    s
}

/// In-place lower Cholesky factor of the row-major `n × n` matrix (lower triangle read).
/// Blocked right-looking: factor a diagonal block, solve the panel below it, update the
/// trailing lower triangle, each row of the panel and update on its own thread.
pub fn cholesky(a: &mut [f64], n: usize) -> bool {
    const B: usize = 64;
    let mut kb = 0;
    while kb < n {
        let be = (kb + B).min(n);
        // Diagonal block (unblocked Cholesky–Banachiewicz).
        for i in kb..be {
            for j in kb..=i {
                let mut s = a[i * n + j];
                for l in kb..j {
                    s -= a[i * n + l] * a[j * n + l];
                }
                if i == j {
                    if s <= 0.0 || !s.is_finite() {
                        return false;
                    }
                    a[i * n + i] = s.sqrt();
                } else {
                    a[i * n + j] = s / a[j * n + j];
                }
            }
        }
        if be == n {
            break;
        }
        let w = be - kb;
        let diag: Vec<f64> = (kb..be)
            .flat_map(|i| (kb..be).map(move |j| (i, j)))
            .map(|(i, j)| a[i * n + j])
            .collect();
        let (_, below) = a.split_at_mut(be * n);
        // Panel: L[i, kb..be] = A[i, kb..be] · L_kk^{-T}.
        below.par_chunks_mut(n).for_each(|row| {
            for j in 0..w {
                let mut s = row[kb + j];
                for l in 0..j {
                    s -= row[kb + l] * diag[j * w + l];
                }
                row[kb + j] = s / diag[j * w + j];
            }
        });
        let panel: Vec<f64> = below
            .chunks(n)
            .flat_map(|row| row[kb..be].iter().copied())
            .collect();
        // Trailing update: A[i, j] -= L[i, panel] · L[j, panel] for be ≤ j ≤ i.
        below.par_chunks_mut(n).enumerate().for_each(|(r, row)| {
            let li = &panel[r * w..(r + 1) * w];
            for c in 0..=r {
                row[be + c] -= dot(li, &panel[c * w..(c + 1) * w]);
            }
        });
        kb = be;
    }
    true
}

/// Solves L Lᵀ z = b in place for each column of the row-major `n × k` right-hand side.
fn cho_solve(l: &[f64], n: usize, b: &mut [f64], k: usize) {
    for c in 0..k {
        for i in 0..n {
            let mut s = b[i * k + c];
            for j in 0..i {
                s -= l[i * n + j] * b[j * k + c];
            }
            b[i * k + c] = s / l[i * n + i];
        }
        for i in (0..n).rev() {
            let mut s = b[i * k + c];
            for j in i + 1..n {
                s -= l[j * n + i] * b[j * k + c];
            }
            b[i * k + c] = s / l[i * n + i];
        }
    }
}

/// Log marginal likelihood (summed over outputs) and α for normalised targets `y` (n × k).
fn solve(kernel: &Kernel, x: &[f64], p: usize, y: &[f64], k: usize) -> Option<(f64, Vec<f64>)> {
    let n = x.len() / p;
    let mut l = kernel_matrix(kernel, x, p);
    if !cholesky(&mut l, n) {
        return None;
    }
    let mut alpha = y.to_vec();
    cho_solve(&l, n, &mut alpha, k);
    let fit: f64 = y.iter().zip(&alpha).map(|(a, b)| a * b).sum();
    let logdet: f64 = (0..n).map(|i| l[i * n + i].ln()).sum();
    let lml =
        -0.5 * fit - k as f64 * logdet - 0.5 * (k * n) as f64 * (2.0 * std::f64::consts::PI).ln();
    Some((lml, alpha))
}

fn normalise(y: &[f64], k: usize) -> (Vec<f64>, Vec<f64>, Vec<f64>) {
    let n = y.len() / k;
    let mut mean = vec![0.0; k];
    let mut std = vec![0.0; k];
    for c in 0..k {
        let m = (0..n).map(|i| y[i * k + c]).sum::<f64>() / n as f64;
        let v = (0..n).map(|i| (y[i * k + c] - m).powi(2)).sum::<f64>() / n as f64;
        mean[c] = m;
        // A constant target keeps scale 1, as scikit-learn's `_handle_zeros_in_scale`.
        std[c] = if v > 0.0 { v.sqrt() } else { 1.0 };
    }
    let z = (0..n * k)
        .map(|i| (y[i] - mean[i % k]) / std[i % k])
        .collect();
    (z, mean, std)
}

/// Bounds of scikit-learn's default kernel hyper-parameters: [1e-5, 1e5].
const LOG_LOW: f64 = -11.512925464970229;
const LOG_HIGH: f64 = 11.512925464970229;

fn kernel_from(theta: &[f64; 3]) -> Kernel {
    let t = theta.map(|v| v.clamp(LOG_LOW, LOG_HIGH).exp());
    Kernel {
        signal: t[0],
        length: t[1],
        noise: t[2],
    }
}

/// Nelder–Mead minimisation of `f` from `start`, at most `max_evals` evaluations.
fn nelder_mead(
    f: impl Fn(&[f64; 3]) -> f64,
    start: [f64; 3],
    step: f64,
    max_evals: usize,
) -> [f64; 3] {
    let mut simplex: Vec<([f64; 3], f64)> = Vec::with_capacity(4);
    simplex.push((start, f(&start)));
    for d in 0..3 {
        let mut v = start;
        v[d] += step;
        simplex.push((v, f(&v)));
    }
    let mut evals = 4;
    while evals < max_evals {
        simplex.sort_by(|a, b| a.1.total_cmp(&b.1));
        if (simplex[3].1 - simplex[0].1).abs() < 1e-6 * (1.0 + simplex[0].1.abs()) {
            break;
        }
        let mut centroid = [0.0; 3];
        for (v, _) in &simplex[..3] {
            for d in 0..3 {
                centroid[d] += v[d] / 3.0;
            }
        }
        let worst = simplex[3];
        let along = |t: f64| -> [f64; 3] {
            let mut v = [0.0; 3];
            for d in 0..3 {
                v[d] = centroid[d] + t * (worst.0[d] - centroid[d]);
            }
            v
        };
        let r = along(-1.0);
        let fr = f(&r);
        evals += 1;
        if fr < simplex[0].1 {
            let e = along(-2.0);
            let fe = f(&e);
            evals += 1;
            simplex[3] = if fe < fr { (e, fe) } else { (r, fr) };
        } else if fr < simplex[2].1 {
            simplex[3] = (r, fr);
        } else {
            let c = if fr < worst.1 {
                along(-0.5)
            } else {
                along(0.5)
            };
            let fc = f(&c);
            evals += 1;
            if fc < worst.1.min(fr) {
                simplex[3] = (c, fc);
            } else {
                let best = simplex[0].0;
                for s in simplex.iter_mut().skip(1) {
                    for (v, b) in s.0.iter_mut().zip(best) {
                        *v = b + 0.5 * (*v - b);
                    }
                    s.1 = f(&s.0);
                    evals += 1;
                }
            }
        }
    }
    simplex.sort_by(|a, b| a.1.total_cmp(&b.1));
    simplex[0].0
}

impl GaussianProcess {
    /// Fits on row-major `x` (n × p) and `y` (n × k).
    pub fn fit(
        x: &[f64],
        p: usize,
        y: &[f64],
        k: usize,
        params: &GpParams,
        seed: u64,
    ) -> Result<Self, GpError> {
        let n = y.len() / k.max(1);
        if n == 0 || p == 0 {
            return Err(GpError::Empty);
        }
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let fit_rows = subset(n, params.fit_subset.max(2), &mut rng);
        let xs = gather(x, p, &fit_rows);
        let ys = gather(y, k, &fit_rows);
        let (zs, _, _) = normalise(&ys, k);
        let objective = |theta: &[f64; 3]| -> f64 {
            match solve(&kernel_from(theta), &xs, p, &zs, k) {
                Some((lml, _)) => -lml,
                None => f64::INFINITY,
            }
        };
        // scikit-learn's starting point: C = 1, RBF length 1, White noise 1.
        let theta = nelder_mead(objective, [0.0, 0.0, 0.0], 1.0, params.max_evals.max(8));
        let mut kernel = kernel_from(&theta);

        let rows = subset(n, params.max_train.max(2), &mut rng);
        let xt = gather(x, p, &rows);
        let yt = gather(y, k, &rows);
        let (z, y_mean, y_std) = normalise(&yt, k);
        // Jitter the noise up if rounding makes the full matrix indefinite.
        for _ in 0..8 {
            if let Some((lml, alpha)) = solve(&kernel, &xt, p, &z, k) {
                return Ok(Self {
                    kernel,
                    p,
                    outputs: k,
                    x_train: xt,
                    alpha,
                    y_mean,
                    y_std,
                    log_marginal_likelihood: lml,
                });
            }
            kernel.noise = (kernel.noise * 10.0).max(1e-8);
        }
        Err(GpError::NotPositiveDefinite(kernel.noise))
    }

    /// Posterior mean for one row, in the original target units.
    pub fn predict_row(&self, row: &[f64]) -> Vec<f64> {
        let k = self.outputs;
        let mut out = vec![0.0; k];
        for (i, xi) in self.x_train.chunks(self.p).enumerate() {
            let c = self.kernel.cov(row, xi);
            for (j, o) in out.iter_mut().enumerate() {
                *o += c * self.alpha[i * k + j];
            }
        }
        out.iter_mut()
            .enumerate()
            .for_each(|(j, o)| *o = *o * self.y_std[j] + self.y_mean[j]);
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn cholesky_reconstructs_the_matrix() {
        let n = 150;
        let kernel = Kernel {
            signal: 1.0,
            length: 0.7,
            noise: 0.01,
        };
        let x: Vec<f64> = (0..n).map(|i| (i as f64 * 0.37).sin()).collect();
        let k = kernel_matrix(&kernel, &x, 1);
        let mut l = k.clone();
        assert!(cholesky(&mut l, n));
        for i in 0..n {
            for j in 0..=i {
                let s: f64 = (0..=j).map(|t| l[i * n + t] * l[j * n + t]).sum();
                assert!(
                    (s - k[i * n + j]).abs() < 1e-10,
                    "({i},{j}): {s} vs {}",
                    k[i * n + j]
                );
            }
        }
        let mut bad = vec![1.0, 2.0, 2.0, 1.0];
        assert!(!cholesky(&mut bad, 2));
    }

    #[test]
    fn normalised_gp_recovers_a_function_far_from_zero() {
        // Targets around 100 m: a GP without normalisation would shrink towards 0.
        let n = 120;
        let x: Vec<f64> = (0..n)
            .map(|i| -1.0 + 2.0 * i as f64 / (n - 1) as f64)
            .collect();
        let y: Vec<f64> = x
            .iter()
            .flat_map(|v| [100.0 + 3.0 * (2.0 * v).sin(), -50.0 + v])
            .collect();
        let gp = GaussianProcess::fit(&x, 1, &y, 2, &GpParams::default(), 1).unwrap();
        for t in [-0.9, -0.3, 0.25, 0.8] {
            let pred = gp.predict_row(&[t]);
            assert!(
                (pred[0] - (100.0 + 3.0 * (2.0 * t).sin())).abs() < 0.05,
                "{pred:?}"
            );
            assert!((pred[1] - (-50.0 + t)).abs() < 0.05, "{pred:?}");
        }
        assert!(gp.kernel.noise < 0.01);
    }
}
