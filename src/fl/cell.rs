//! The LSTM recurrence as one fused candle operation (what cuDNN's LSTM kernels do).
//!
//! An LSTM layer is `z_t = x_t W_ihᵀ + b + h_{t-1} W_hhᵀ` followed by the gate update. The
//! input projections of all time steps are one matmul done by candle outside this op
//! (`xp = X W_ihᵀ + b`, `[T, B, 4H]`). Written step by step with candle's own ops, the
//! recurrence is ~15 graph nodes per step, and candle's backward of each per-step slice of
//! `xp` materialises a zero-padded `[T, B, 4H]` gradient, so the backward pass grows with T²
//! and allocates hundreds of megabytes per batch. Measured here that made training ~9× slower
//! than Keras. This op runs the recurrence over all steps in one node and supplies its local
//! derivative (back-propagation through time of the gate equations), so candle's autodiff
//! still composes the gradient of the whole network — input projections, dropout, dense
//! layer, loss and L2 penalty — and only the inside of this one node is fused.
//!
//! Gate layout of the 4H columns: input i, forget f, output o, cell candidate g.

use std::sync::Mutex;

use candle_core::{CpuStorage, CustomOp2, Device, Layout, Shape, Tensor};

fn sigmoid(v: f32) -> f32 {
    1.0 / (1.0 + (-v).exp())
}

fn f32_slice<'a>(
    storage: &'a CpuStorage,
    layout: &Layout,
    what: &str,
) -> candle_core::Result<&'a [f32]> {
    let CpuStorage::F32(data) = storage else {
        candle_core::bail!("lstm: {what} must be f32");
    };
    match layout.contiguous_offsets() {
        Some((start, end)) => Ok(&data[start..end]),
        None => candle_core::bail!("lstm: {what} must be contiguous"),
    }
}

/// What the forward pass keeps for the backward pass.
struct Saved {
    /// Cell states c_t, `[T, B, H]`.
    c: Vec<f32>,
    /// Activated gates (i, f, o, g), `[T, B, 4H]`.
    gates: Vec<f32>,
}

/// `(xp [T, B, 4H], w_hh [4H, H]) → h [T, B, H]` from zero initial state.
pub struct LstmRecurrence {
    saved: Mutex<Option<Saved>>,
}

/// `a [m, k] · bᵀ` with `b [n, k]` (or `a · b` when `transpose_b` is false, `b [k, n]`) on
/// candle's matmul (its gemm and thread setting), outside any autodiff graph.
fn matmul(
    a: &[f32],
    m: usize,
    k: usize,
    b: &Tensor,
    transpose_b: bool,
) -> candle_core::Result<Vec<f32>> {
    let a = Tensor::from_slice(a, (m, k), &Device::Cpu)?;
    let b = if transpose_b { b.t()? } else { b.clone() };
    a.matmul(&b)?.flatten_all()?.to_vec1::<f32>()
}

impl CustomOp2 for LstmRecurrence {
    fn name(&self) -> &'static str {
        "lstm-recurrence"
    }

    fn cpu_fwd(
        &self,
        s1: &CpuStorage,
        l1: &Layout,
        s2: &CpuStorage,
        l2: &Layout,
    ) -> candle_core::Result<(CpuStorage, Shape)> {
        let (t, b, h4) = l1.shape().dims3()?;
        let (h4w, h) = l2.shape().dims2()?;
        if h4 != h4w || h4 != 4 * h {
            candle_core::bail!(
                "lstm: projections {:?} do not match recurrent kernel {:?}",
                l1.shape(),
                l2.shape()
            );
        }
        let xp = f32_slice(s1, l1, "input projections")?;
        let w_hh = Tensor::from_slice(
            f32_slice(s2, l2, "recurrent kernel")?,
            (h4, h),
            &Device::Cpu,
        )?;
        let mut hs = vec![0f32; t * b * h];
        let mut cs = vec![0f32; t * b * h];
        let mut gates = vec![0f32; t * b * h4];
        for step in 0..t {
            let rec = if step == 0 {
                None
            } else {
                Some(matmul(
                    &hs[(step - 1) * b * h..step * b * h],
                    b,
                    h,
                    &w_hh,
                    true,
                )?)
            };
            for r in 0..b {
                let base = (step * b + r) * h4;
                let z = &xp[base..base + h4];
                let g = &mut gates[base..base + h4];
                for (k, gk) in g.iter_mut().enumerate() {
                    let v = z[k] + rec.as_ref().map_or(0.0, |rv| rv[r * h4 + k]);
                    *gk = if k < 3 * h { sigmoid(v) } else { v.tanh() };
                }
                let o = (step * b + r) * h;
                for j in 0..h {
                    let c_prev = if step == 0 { 0.0 } else { cs[o - b * h + j] };
                    let c = g[h + j] * c_prev + g[j] * g[3 * h + j];
                    cs[o + j] = c;
                    hs[o + j] = g[2 * h + j] * c.tanh();
                }
            }
        }
        if let Ok(mut s) = self.saved.lock() {
            *s = Some(Saved { c: cs, gates });
        }
        Ok((CpuStorage::F32(hs), Shape::from((t, b, h))))
    }

    fn bwd(
        &self,
        xp: &Tensor,
        w_hh: &Tensor,
        res: &Tensor,
        grad_res: &Tensor,
    ) -> candle_core::Result<(Option<Tensor>, Option<Tensor>)> {
        let (t, b, h4) = xp.dims3()?;
        let h = h4 / 4;
        let saved = self
            .saved
            .lock()
            .ok()
            .and_then(|mut s| s.take())
            .ok_or_else(|| {
                candle_core::Error::Msg("lstm: backward without a forward pass".into())
            })?;
        let hs = res.flatten_all()?.to_vec1::<f32>()?;
        let dhs = grad_res.flatten_all()?.to_vec1::<f32>()?;
        let w_hh = w_hh.contiguous()?;
        let mut dz = vec![0f32; t * b * h4];
        let mut dh_next = vec![0f32; b * h];
        let mut dc_next = vec![0f32; b * h];
        for step in (0..t).rev() {
            for r in 0..b {
                let o = (step * b + r) * h;
                let gb = (step * b + r) * h4;
                let g = &saved.gates[gb..gb + h4];
                let dzr = &mut dz[gb..gb + h4];
                for j in 0..h {
                    let k = r * h + j;
                    let (i, f, og, gg) = (g[j], g[h + j], g[2 * h + j], g[3 * h + j]);
                    let tc = saved.c[o + j].tanh();
                    let c_prev = if step == 0 {
                        0.0
                    } else {
                        saved.c[o - b * h + j]
                    };
                    let dh = dhs[o + j] + dh_next[k];
                    let dc = dc_next[k] + dh * og * (1.0 - tc * tc);
                    dzr[j] = dc * gg * i * (1.0 - i);
                    dzr[h + j] = dc * c_prev * f * (1.0 - f);
                    dzr[2 * h + j] = dh * tc * og * (1.0 - og);
                    dzr[3 * h + j] = dc * i * (1.0 - gg * gg);
                    dc_next[k] = dc * f;
                }
            }
            if step > 0 {
                // rec_t = h_{t-1} W_hhᵀ, so dL/dh_{t-1} += dz_t W_hh.
                dh_next = matmul(&dz[step * b * h4..(step + 1) * b * h4], b, h4, &w_hh, false)?;
            }
        }
        // dW_hh = Σ_t dz_tᵀ h_{t-1}, as one matmul over steps 1..T.
        let dev = xp.device();
        let dw = if t > 1 {
            let dz_tail = Tensor::from_slice(&dz[b * h4..], ((t - 1) * b, h4), dev)?;
            let h_head = Tensor::from_slice(&hs[..(t - 1) * b * h], ((t - 1) * b, h), dev)?;
            dz_tail.t()?.matmul(&h_head)?
        } else {
            Tensor::zeros((h4, h), candle_core::DType::F32, dev)?
        };
        Ok((Some(Tensor::from_vec(dz, (t, b, h4), dev)?), Some(dw)))
    }
}

/// The hidden states `[T, B, H]` of an LSTM layer given its input projections
/// `xp = X W_ihᵀ + b` (`[T, B, 4H]`) and recurrent kernel `w_hh` (`[4H, H]`).
pub fn lstm_recurrence(xp: &Tensor, w_hh: &Tensor) -> candle_core::Result<Tensor> {
    xp.contiguous()?.apply_op2(
        &w_hh.contiguous()?,
        LstmRecurrence {
            saved: Mutex::new(None),
        },
    )
}

#[cfg(test)]
mod tests {
    use super::*;
    use candle_core::Var;

    /// The same layer written step by step with candle's own ops and their autodiff.
    fn reference(xp: &Tensor, w_hh: &Tensor) -> candle_core::Result<Tensor> {
        let (t, b, h4) = xp.dims3()?;
        let h = h4 / 4;
        let mut hcur = Tensor::zeros((b, h), candle_core::DType::F32, xp.device())?;
        let mut c = hcur.clone();
        let mut out = Vec::new();
        for step in 0..t {
            let z = (xp.get(step)? + hcur.matmul(&w_hh.t()?)?)?;
            let i = candle_nn::ops::sigmoid(&z.narrow(1, 0, h)?)?;
            let f = candle_nn::ops::sigmoid(&z.narrow(1, h, h)?)?;
            let o = candle_nn::ops::sigmoid(&z.narrow(1, 2 * h, h)?)?;
            let g = z.narrow(1, 3 * h, h)?.tanh()?;
            c = ((f * &c)? + (i * g)?)?;
            hcur = (o * c.tanh()?)?;
            out.push(hcur.clone());
        }
        Tensor::stack(&out, 0)
    }

    #[test]
    fn fused_recurrence_matches_candle_autodiff() {
        let dev = Device::Cpu;
        let (t, b, h) = (5, 3, 4);
        let xv: Vec<f32> = (0..t * b * 4 * h)
            .map(|k| ((k * 37 % 23) as f32 - 11.0) / 8.0)
            .collect();
        let wv: Vec<f32> = (0..4 * h * h)
            .map(|k| ((k * 13 % 17) as f32 - 8.0) / 10.0)
            .collect();
        let weights = Tensor::from_vec(
            (0..t * b * h)
                .map(|k| (k % 7) as f32 / 3.0 - 1.0)
                .collect::<Vec<_>>(),
            (t, b, h),
            &dev,
        )
        .unwrap();
        let mut results = Vec::new();
        for fused in [true, false] {
            let xp = Var::from_vec(xv.clone(), (t, b, 4 * h), &dev).unwrap();
            let w = Var::from_vec(wv.clone(), (4 * h, h), &dev).unwrap();
            let hs = if fused {
                lstm_recurrence(xp.as_tensor(), w.as_tensor()).unwrap()
            } else {
                reference(xp.as_tensor(), w.as_tensor()).unwrap()
            };
            let loss = (&hs * &weights).unwrap().sqr().unwrap().sum_all().unwrap();
            let g = loss.backward().unwrap();
            let flat = |t: &Tensor| t.flatten_all().unwrap().to_vec1::<f32>().unwrap();
            results.push((
                flat(&hs),
                flat(g.get(xp.as_tensor()).unwrap()),
                flat(g.get(w.as_tensor()).unwrap()),
            ));
        }
        let close = |a: &[f32], b: &[f32]| {
            assert_eq!(a.len(), b.len());
            for (x, y) in a.iter().zip(b) {
                assert!((x - y).abs() < 1e-5, "{x} vs {y}");
            }
        };
        close(&results[0].0, &results[1].0);
        close(&results[0].1, &results[1].1);
        close(&results[0].2, &results[1].2);
    }
}
