//! The paper's "MLP" row: scikit-learn's `MLPRegressor` (ReLU hidden layers, identity output
//! predicting x and y together, squared loss ½·mean + ½·α·|W|²/batch, Adam, mini-batches of
//! min(200, n), stop when the epoch loss has not improved by `tol` for `patience` epochs),
//! trained with candle. Weights start Glorot-uniform from a seeded ChaCha generator and batches
//! are shuffled by it, so the same seed gives the same network.
//!
//! Speed: training runs in f32 (scikit-learn uses f64; the mean distance error on the
//! calibration data moves by < 0.1 %, and each step's many small tensors cost half as much),
//! the training set is uploaded once and batches are gathered with `index_select`, the L2
//! penalty enters as its gradient instead of through the autograd graph, and the Adam update
//! (scikit-learn's form) runs on host copies of the few hundred parameters instead of as
//! dozens of tiny tensor operations per step. The stopping rule is
//! scikit-learn's default (training loss, `tol`, `patience`, `max_epochs` 200), not a
//! validation split, so that the MLP stays comparable with `MLPRegressor()`.

use candle_core::{Device, Tensor, Var};
use rand::seq::SliceRandom;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

/// Training precision.
type Real = f32;

/// Hyper-parameters (scikit-learn's names and defaults).
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
pub struct MlpParams {
    pub hidden: Vec<usize>,
    /// L2 penalty.
    pub alpha: f64,
    pub learning_rate: f64,
    pub max_epochs: usize,
    pub batch_size: usize,
    pub tol: f64,
    pub patience: usize,
}

impl Default for MlpParams {
    fn default() -> Self {
        Self {
            hidden: vec![100],
            alpha: 1e-4,
            learning_rate: 1e-3,
            max_epochs: 200,
            batch_size: 200,
            tol: 1e-4,
            patience: 10,
        }
    }
}

/// A trained network: per layer a row-major weight matrix (inputs × outputs) and biases.
#[derive(Debug, Clone, PartialEq)]
pub struct Mlp {
    pub sizes: Vec<usize>,
    pub weights: Vec<Vec<f64>>,
    pub biases: Vec<Vec<f64>>,
    pub epochs: usize,
    pub final_loss: f64,
}

#[derive(Debug, thiserror::Error)]
#[error("MLP training failed: {0}")]
pub struct MlpError(#[from] candle_core::Error);

impl Mlp {
    pub fn fit(
        x: &[f64],
        p: usize,
        y: &[f64],
        k: usize,
        params: &MlpParams,
        seed: u64,
    ) -> Result<Self, MlpError> {
        let n = y.len() / k;
        let dev = Device::Cpu;
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let mut sizes = vec![p];
        sizes.extend(params.hidden.iter().copied().filter(|&h| h > 0));
        sizes.push(k);
        let mut vars = Vec::new();
        for w in sizes.windows(2) {
            let (fan_in, fan_out) = (w[0], w[1]);
            let bound = (6.0 / (fan_in + fan_out) as f64).sqrt();
            let wv: Vec<f64> = (0..fan_in * fan_out)
                .map(|_| rng.random_range(-bound..bound))
                .collect();
            let bv: Vec<f64> = (0..fan_out)
                .map(|_| rng.random_range(-bound..bound))
                .collect();
            let wv: Vec<Real> = wv.into_iter().map(|v| v as Real).collect();
            let bv: Vec<Real> = bv.into_iter().map(|v| v as Real).collect();
            vars.push(Var::from_tensor(&Tensor::from_vec(
                wv,
                (fan_in, fan_out),
                &dev,
            )?)?);
            vars.push(Var::from_tensor(&Tensor::from_vec(bv, fan_out, &dev)?)?);
        }
        // Host copies of the parameters and Adam's moments: the update is a few hundred
        // numbers, cheaper in a plain loop than as ~15 tensor operations per parameter.
        let mut theta: Vec<Vec<Real>> = vars
            .iter()
            .map(|v| v.as_tensor().flatten_all()?.to_vec1::<Real>())
            .collect::<candle_core::Result<_>>()?;
        let mut adam = Adam::new(&theta, params.learning_rate);
        let batch = params.batch_size.clamp(1, n.max(1));
        // The whole training set lives in two tensors; a batch is gathered by one
        // index_select instead of being copied row by row into fresh tensors.
        let to_real = |v: &[f64]| v.iter().map(|&a| a as Real).collect::<Vec<Real>>();
        let x_all = Tensor::from_vec(to_real(&x[..n * p]), (n, p), &dev)?;
        let y_all = Tensor::from_vec(to_real(&y[..n * k]), (n, k), &dev)?;
        let mut order: Vec<u32> = (0..n as u32).collect();
        let mut best = f64::INFINITY;
        let mut stale = 0usize;
        let mut epochs = 0;
        let mut last = f64::NAN;
        for _ in 0..params.max_epochs {
            epochs += 1;
            order.shuffle(&mut rng);
            let mut epoch_loss = 0.0;
            for chunk in order.chunks(batch) {
                let idx = Tensor::from_slice(chunk, chunk.len(), &dev)?;
                let bx = x_all.index_select(&idx, 0)?;
                let by = y_all.index_select(&idx, 0)?;
                let out = forward(&vars, &bx)?;
                let data_loss = (out - by)?.sqr()?.mean_all()?.affine(0.5, 0.0)?;
                let grads = data_loss.backward()?;
                // The L2 term ½·α·|W|²/batch enters through its gradient α·W/batch (as
                // scikit-learn adds it), not through the graph; its value joins the loss
                // that decides convergence.
                let scale = params.alpha / chunk.len() as f64;
                let mut penalty = 0.0;
                let mut g: Vec<Vec<Real>> = Vec::with_capacity(vars.len());
                for (l, v) in vars.iter().enumerate() {
                    let mut gl = match grads.get(v.as_tensor()) {
                        Some(t) => t.flatten_all()?.to_vec1::<Real>()?,
                        None => vec![0.0; theta[l].len()],
                    };
                    if l % 2 == 0 {
                        for (gi, wi) in gl.iter_mut().zip(&theta[l]) {
                            penalty += f64::from(*wi) * f64::from(*wi);
                            *gi += (scale as Real) * wi;
                        }
                    }
                    g.push(gl);
                }
                adam.step(&mut theta, &g);
                for (v, t) in vars.iter().zip(&theta) {
                    v.set(&Tensor::from_slice(t, v.as_tensor().shape(), &dev)?)?;
                }
                let loss = f64::from(data_loss.to_scalar::<Real>()?) + 0.5 * scale * penalty;
                epoch_loss += loss * chunk.len() as f64;
            }
            last = epoch_loss / n as f64;
            if !last.is_finite() {
                break;
            }
            if last > best - params.tol {
                stale += 1;
            } else {
                stale = 0;
            }
            best = best.min(last);
            if stale > params.patience {
                break;
            }
        }
        let mut weights = Vec::new();
        let mut biases = Vec::new();
        for pair in vars.chunks(2) {
            let w = pair[0].as_tensor().flatten_all()?.to_vec1::<Real>()?;
            let b = pair[1].as_tensor().to_vec1::<Real>()?;
            weights.push(w.into_iter().map(f64::from).collect());
            biases.push(b.into_iter().map(f64::from).collect());
        }
        Ok(Self {
            sizes,
            weights,
            biases,
            epochs,
            final_loss: last,
        })
    }

    /// Forward pass on one row in plain Rust (no tensors needed at prediction time).
    pub fn predict_row(&self, row: &[f64]) -> Vec<f64> {
        let mut a = row.to_vec();
        let layers = self.weights.len();
        for (l, (w, b)) in self.weights.iter().zip(&self.biases).enumerate() {
            let (fan_in, fan_out) = (self.sizes[l], self.sizes[l + 1]);
            let mut z = b.clone();
            for (i, ai) in a.iter().enumerate().take(fan_in) {
                let wr = &w[i * fan_out..(i + 1) * fan_out];
                for (zj, wij) in z.iter_mut().zip(wr) {
                    *zj += ai * wij;
                }
            }
            if l + 1 < layers {
                z.iter_mut().for_each(|v| *v = v.max(0.0));
            }
            a = z;
        }
        a
    }
}

/// scikit-learn's `AdamOptimizer` (β₁ 0.9, β₂ 0.999, ε 1e-8): the bias correction goes into
/// the step size, ε is added to the uncorrected √v.
struct Adam {
    lr: f64,
    t: i32,
    m: Vec<Vec<Real>>,
    v: Vec<Vec<Real>>,
}

impl Adam {
    const BETA1: f64 = 0.9;
    const BETA2: f64 = 0.999;
    const EPS: f64 = 1e-8;

    fn new(theta: &[Vec<Real>], lr: f64) -> Self {
        let zeros: Vec<Vec<Real>> = theta.iter().map(|t| vec![0.0; t.len()]).collect();
        Self {
            lr,
            t: 0,
            m: zeros.clone(),
            v: zeros,
        }
    }

    fn step(&mut self, theta: &mut [Vec<Real>], grads: &[Vec<Real>]) {
        self.t += 1;
        let lr_t =
            self.lr * (1.0 - Self::BETA2.powi(self.t)).sqrt() / (1.0 - Self::BETA1.powi(self.t));
        let (b1, b2, eps, lr_t) = (
            Self::BETA1 as Real,
            Self::BETA2 as Real,
            Self::EPS as Real,
            lr_t as Real,
        );
        for (((th, g), m), v) in theta
            .iter_mut()
            .zip(grads)
            .zip(&mut self.m)
            .zip(&mut self.v)
        {
            for (((thi, gi), mi), vi) in th.iter_mut().zip(g).zip(m.iter_mut()).zip(v.iter_mut()) {
                *mi = b1 * *mi + (1.0 - b1) * gi;
                *vi = b2 * *vi + (1.0 - b2) * gi * gi;
                *thi -= lr_t * *mi / (vi.sqrt() + eps);
            }
        }
    }
}

fn forward(vars: &[Var], x: &Tensor) -> candle_core::Result<Tensor> {
    let mut a = x.clone();
    let layers = vars.len() / 2;
    for l in 0..layers {
        a = a
            .matmul(vars[2 * l].as_tensor())?
            .broadcast_add(vars[2 * l + 1].as_tensor())?;
        if l + 1 < layers {
            a = a.relu()?;
        }
    }
    Ok(a)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn learns_a_smooth_two_output_map_deterministically() {
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        let n = 400;
        let x: Vec<f64> = (0..n * 2).map(|_| rng.random_range(-1.0..1.0)).collect();
        let y: Vec<f64> = x
            .chunks(2)
            .flat_map(|r| [2.0 * r[0] + r[1], r[0] * r[1] + 3.0])
            .collect();
        let params = MlpParams {
            hidden: vec![32],
            max_epochs: 200,
            batch_size: 20,
            ..Default::default()
        };
        let a = Mlp::fit(&x, 2, &y, 2, &params, 11).unwrap();
        let b = Mlp::fit(&x, 2, &y, 2, &params, 11).unwrap();
        assert_eq!(a, b);
        let mse: f64 = x
            .chunks(2)
            .zip(y.chunks(2))
            .map(|(r, t)| {
                let p = a.predict_row(r);
                (p[0] - t[0]).powi(2) + (p[1] - t[1]).powi(2)
            })
            .sum::<f64>()
            / n as f64;
        assert!(mse < 0.05, "training MSE {mse}");
    }
}
