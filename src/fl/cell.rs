//! An LSTM layer as one fused candle operation (what cuDNN's LSTM kernels do).
//!
//! An LSTM layer is `z_t = [x_t | h_{t−1} | 1] Wᵀ` with `W = [W_ih | W_hh | b]` (`[4H, I+H+1]`),
//! then the gate update, then (while training) inverted dropout on `h_t`. Written with
//! candle's own ops that is ~15 graph nodes per step; candle's backward of each per-step slice
//! materialises a zero-padded `[T, B, 4H]` gradient, and every node's gradient is accumulated
//! into a freshly zeroed tensor, so the backward pass grew with T² and was ~9× slower than
//! Keras. This op is the whole layer in one node and supplies its own derivative
//! (back-propagation through time of the gate equations); candle's autodiff still composes the
//! network around it (dense layer, loss, L2 penalty, Adam).
//!
//! Inside, each time step is one matrix product on candle's own gemm, and the element-wise
//! cell is vectorised ([`super::simd`]). The batch rows never interact, so they are split
//! over threads, each running all T steps of its rows: the result does not depend on the
//! split. Each thread is handed its own `&mut` rows of every buffer ([`chunk_rows`]), so the
//! split is safe by construction; the one `unsafe` left is the gemm call, behind bounds
//! checks. The weight gradient is one `dzᵀ · [x | h | 1]` product over all steps. gemm picks
//! its micro-kernel at run time (AVX-512 where the CPU has it, else AVX2 + FMA), and the two
//! block the sums differently: the bits are those of the build and the CPU's instruction set.
//!
//! Gate layout of the 4H columns: input i, forget f, output o, cell candidate g.

use std::sync::Mutex;

use candle_core::{CpuStorage, CustomOp2, Layout, Shape, Storage, Tensor};
use gemm::Parallelism;
use rayon::prelude::*;

use super::simd;

/// Fewest batch rows worth a thread of their own.
const MIN_ROWS_PER_THREAD: usize = 16;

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

/// Runs `f` on the contiguous f32 values of a CPU tensor, without copying them.
fn with_values<R>(t: &Tensor, what: &str, f: impl FnOnce(&[f32]) -> R) -> candle_core::Result<R> {
    let t = t.contiguous()?;
    let (storage, layout) = t.storage_and_layout();
    let Storage::Cpu(cpu) = &*storage else {
        candle_core::bail!("lstm: {what} must be on the CPU");
    };
    Ok(f(f32_slice(cpu, layout, what)?))
}

/// Sizes of one layer: time steps, batch rows, input width, hidden units.
#[derive(Debug, Clone, Copy)]
struct Dims {
    t: usize,
    b: usize,
    i: usize,
    h: usize,
}

impl Dims {
    fn of(x: &Shape, w: &Shape) -> candle_core::Result<Self> {
        let (t, b, i) = x.dims3()?;
        let (h4, cols) = w.dims2()?;
        let h = h4 / 4;
        if h4 != 4 * h || h == 0 || cols != i + h + 1 {
            candle_core::bail!("lstm: input {x:?} does not match packed weights {w:?}");
        }
        Ok(Self { t, b, i, h })
    }

    /// Columns of a step's product input `[x_t | h_{t−1} | 1]`.
    fn k(&self) -> usize {
        self.i + self.h + 1
    }
}

/// What the forward pass keeps for the backward pass, each `[T, B, ·]`.
struct Saved {
    /// The product inputs `[x_t | h_{t−1} | 1]`, `I + H + 1` per row.
    inputs: Vec<f32>,
    /// Activated gates (i, f, o, g), `4H` per row.
    gates: Vec<f32>,
    /// Cell states c_t and tanh(c_t), `H` per row.
    c: Vec<f32>,
    tanh_c: Vec<f32>,
}

/// `(x [T, B, I], W [4H, I+H+1]) → h [T, B, H]` from zero initial state, with dropout.
pub struct LstmLayer {
    threads: usize,
    /// Inverted-dropout factors on h (`[T, B, H]`: 0 or 1/(1−p)), when training.
    dropout_mask: Option<Vec<f32>>,
    /// Whether a backward pass may follow. Without one (evaluation), the per-step buffers are
    /// reused from step to step instead of kept for all T steps, which is most of the layer's
    /// memory: `I + 6H + 1` floats per row and step against the output's `H`.
    keep_for_backward: bool,
    saved: Mutex<Option<Saved>>,
}

/// A matrix inside a slice: element (r, c) at `values[r · row_stride + c · col_stride]`.
#[derive(Clone, Copy)]
struct Mat<'a> {
    values: &'a [f32],
    row_stride: usize,
    col_stride: usize,
}

impl<'a> Mat<'a> {
    fn rows(values: &'a [f32], row_stride: usize) -> Self {
        Self {
            values,
            row_stride,
            col_stride: 1,
        }
    }

    /// Whether every element of a `rows × cols` matrix lies inside the slice.
    fn covers(&self, rows: usize, cols: usize) -> bool {
        extent_fits(
            self.values.len(),
            rows,
            cols,
            self.row_stride,
            self.col_stride,
        )
    }
}

fn extent_fits(len: usize, rows: usize, cols: usize, row_stride: usize, col_stride: usize) -> bool {
    rows == 0 || cols == 0 || (rows - 1) * row_stride + (cols - 1) * col_stride < len
}

/// `dst [m × n] = lhs [m × k] · rhs [k × n]` on candle's own gemm, with `dst` row-major at
/// stride `dst_row_stride`. Panics if a matrix does not fit its slice.
fn matmul(
    (m, n, k): (usize, usize, usize),
    dst: &mut [f32],
    dst_row_stride: usize,
    lhs: Mat<'_>,
    rhs: Mat<'_>,
    threads: usize,
) {
    assert!(
        lhs.covers(m, k) && rhs.covers(k, n) && extent_fits(dst.len(), m, n, dst_row_stride, 1),
        "lstm: a {m}×{k} · {k}×{n} product does not fit its buffers"
    );
    let parallelism = if threads > 1 {
        Parallelism::Rayon(threads)
    } else {
        Parallelism::None
    };
    let s = |v: usize| v as isize;
    // SAFETY: the assertion above keeps every element gemm reads (lhs, rhs) or writes (dst)
    // inside its slice, and `dst` is borrowed mutably, so it overlaps neither input.
    unsafe {
        gemm::gemm(
            m,
            n,
            k,
            dst.as_mut_ptr(),
            1,
            s(dst_row_stride),
            false,
            lhs.values.as_ptr(),
            s(lhs.col_stride),
            s(lhs.row_stride),
            rhs.values.as_ptr(),
            s(rhs.col_stride),
            s(rhs.row_stride),
            0.0,
            1.0,
            false,
            false,
            false,
            parallelism,
        );
    }
}

/// Contiguous batch-row ranges, one per thread.
fn row_chunks(batch: usize, threads: usize) -> Vec<(usize, usize)> {
    let n = threads.min(batch / MIN_ROWS_PER_THREAD).max(1);
    (0..n)
        .map(|k| (k * batch / n, (k + 1) * batch / n))
        .collect()
}

/// Splits a `[T, B, width]` buffer by the batch-row ranges `chunks` (contiguous, from row 0
/// to B): for each chunk, its rows of every step, so that each thread owns its rows outright.
fn chunk_rows<'a>(
    buffer: &'a mut [f32],
    (t, b): (usize, usize),
    width: usize,
    chunks: &[(usize, usize)],
) -> Vec<Vec<&'a mut [f32]>> {
    let mut per_chunk: Vec<Vec<&'a mut [f32]>> =
        chunks.iter().map(|_| Vec::with_capacity(t)).collect();
    let mut rest = buffer;
    for _ in 0..t {
        for (rows, &(r0, r1)) in per_chunk.iter_mut().zip(chunks) {
            let (head, tail) = std::mem::take(&mut rest).split_at_mut((r1 - r0) * width);
            rows.push(head);
            rest = tail;
        }
        debug_assert_eq!(chunks.last().map_or(0, |c| c.1), b);
    }
    per_chunk
}

/// Slot `now` for writing and slot `prev` (another one) for reading, of one chunk's per-step
/// slices.
fn current_and_previous<'s>(
    slots: &'s mut [&mut [f32]],
    now: usize,
    prev: usize,
) -> (&'s mut [f32], &'s [f32]) {
    if prev < now {
        let (before, from_now) = slots.split_at_mut(now);
        (&mut *from_now[0], &*before[prev])
    } else {
        let (up_to_now, after) = slots.split_at_mut(now + 1);
        (&mut *up_to_now[now], &*after[prev - now - 1])
    }
}

/// Runs `run` on every chunk's work, in parallel when there is more than one.
fn for_each_chunk<W: Send>(work: Vec<W>, run: impl Fn(W) + Sync + Send) {
    if work.len() == 1 {
        work.into_iter().for_each(run);
    } else {
        work.into_par_iter().for_each(run);
    }
}

/// One chunk's rows of the forward pass's buffers, each one `[m, ·]` slice per step it holds.
struct ForwardRows<'a> {
    rows: (usize, usize),
    out: Vec<&'a mut [f32]>,
    inputs: Vec<&'a mut [f32]>,
    gates: Vec<&'a mut [f32]>,
    c: Vec<&'a mut [f32]>,
    tanh_c: Vec<&'a mut [f32]>,
}

impl LstmLayer {
    fn forward(&self, x: &[f32], w: &[f32], d: Dims) -> Vec<f32> {
        let Dims { t, b, i, h } = d;
        let (h4, k) = (4 * h, d.k());
        // Wᵀ as [I+H+1, 4H] row-major, so gemm reads it with unit column stride.
        let mut w_t = vec![0f32; k * h4];
        for (row, wr) in w.chunks_exact(k).enumerate() {
            for (col, &v) in wr.iter().enumerate() {
                w_t[col * h4 + row] = v;
            }
        }
        // Steps held per buffer: all T for the backward pass, else one (two for the cell
        // state, whose previous step the next one reads); step s uses slot s mod slots.
        let (slots, c_slots) = match self.keep_for_backward {
            true => (t, t),
            false => (1.min(t), 2.min(t)),
        };
        let mut out = vec![0f32; t * b * h];
        let mut inputs = vec![0f32; slots * b * k];
        let mut gates = vec![0f32; slots * b * h4];
        let mut c = vec![0f32; c_slots * b * h];
        let mut tanh_c = vec![0f32; slots * b * h];
        let chunks = row_chunks(b, self.threads);
        let work: Vec<ForwardRows<'_>> = chunks
            .iter()
            .zip(chunk_rows(&mut out, (t, b), h, &chunks))
            .zip(chunk_rows(&mut inputs, (slots, b), k, &chunks))
            .zip(chunk_rows(&mut gates, (slots, b), h4, &chunks))
            .zip(chunk_rows(&mut c, (c_slots, b), h, &chunks))
            .zip(chunk_rows(&mut tanh_c, (slots, b), h, &chunks))
            .map(
                |(((((&rows, out), inputs), gates), c), tanh_c)| ForwardRows {
                    rows,
                    out,
                    inputs,
                    gates,
                    c,
                    tanh_c,
                },
            )
            .collect();
        for_each_chunk(work, |mut v| {
            let m = v.rows.1 - v.rows.0;
            let zeros = vec![0f32; m * h];
            let mut h_prev = vec![0f32; m * h];
            for step in 0..t {
                let (slot, c_slot) = (step % slots, step % c_slots);
                let a = &mut *v.inputs[slot];
                let x_rows = &x[(step * b + v.rows.0) * i..][..m * i];
                for ((ar, xr), hr) in a
                    .chunks_exact_mut(k)
                    .zip(x_rows.chunks_exact(i))
                    .zip(h_prev.chunks_exact(h))
                {
                    ar[..i].copy_from_slice(xr);
                    ar[i..i + h].copy_from_slice(hr);
                    ar[i + h] = 1.0;
                }
                let g = &mut *v.gates[slot];
                matmul((m, h4, k), g, h4, Mat::rows(a, k), Mat::rows(&w_t, h4), 1);
                let (c_now, c_prev) = match step {
                    0 => (&mut *v.c[c_slot], &zeros[..]),
                    _ => current_and_previous(&mut v.c, c_slot, (step - 1) % c_slots),
                };
                simd::cell_forward(g, c_prev, c_now, &mut *v.tanh_c[slot], &mut h_prev, h);
                let o = &mut *v.out[step];
                match &self.dropout_mask {
                    Some(mask) => {
                        let mk = &mask[(step * b + v.rows.0) * h..][..m * h];
                        for ((o, &hv), &f) in o.iter_mut().zip(&h_prev).zip(mk) {
                            *o = hv * f;
                        }
                    }
                    None => o.copy_from_slice(&h_prev),
                }
            }
        });
        if self.keep_for_backward
            && let Ok(mut s) = self.saved.lock()
        {
            *s = Some(Saved {
                inputs,
                gates,
                c,
                tanh_c,
            });
        }
        out
    }

    /// dL/dW `[4H, I+H+1]` and, when wanted, dL/dx `[T, B, I]`, from dL/d(output).
    fn backward(
        &self,
        saved: &Saved,
        grad: &[f32],
        w: &[f32],
        d: Dims,
        want_dx: bool,
    ) -> (Vec<f32>, Option<Vec<f32>>) {
        let Dims { t, b, i, h } = d;
        let (h4, k) = (4 * h, d.k());
        let mut dz = vec![0f32; t * b * h4];
        // W_hh inside W: rows of 4H, columns I..I+H.
        let w_hh = Mat::rows(&w[i..], k);
        let chunks = row_chunks(b, self.threads);
        let work: Vec<_> = chunks
            .iter()
            .copied()
            .zip(chunk_rows(&mut dz, (t, b), h4, &chunks))
            .collect();
        for_each_chunk(work, |(rows, mut dz_rows)| {
            let m = rows.1 - rows.0;
            let zeros = vec![0f32; m * h];
            let mut dh_out = vec![0f32; m * h];
            let mut dh_next = vec![0f32; m * h];
            let mut dc_next = vec![0f32; m * h];
            let at = |step: usize, width: usize| (step * b + rows.0) * width;
            for step in (0..t).rev() {
                let (o4, o1) = (at(step, h4), at(step, h));
                let g = &grad[o1..o1 + m * h];
                match &self.dropout_mask {
                    Some(mask) => {
                        for ((d, &g), &f) in dh_out.iter_mut().zip(g).zip(&mask[o1..o1 + m * h]) {
                            *d = g * f;
                        }
                    }
                    None => dh_out.copy_from_slice(g),
                }
                let c_prev = if step == 0 {
                    &zeros[..]
                } else {
                    &saved.c[at(step - 1, h)..][..m * h]
                };
                let dz_step = &mut *dz_rows[step];
                simd::cell_backward(
                    &saved.gates[o4..o4 + m * h4],
                    c_prev,
                    &saved.tanh_c[o1..o1 + m * h],
                    &dh_out,
                    &dh_next,
                    &mut dc_next,
                    dz_step,
                    h,
                );
                if step > 0 {
                    // z_t = … + h_{t−1} W_hhᵀ, so dL/dh_{t−1} = dz_t W_hh.
                    matmul((m, h, h4), &mut dh_next, h, Mat::rows(dz_step, h4), w_hh, 1);
                }
            }
        });
        let rows = t * b;
        let mut dw = vec![0f32; h4 * k];
        // dW = dzᵀ · [x | h_prev | 1] over all steps.
        let dz_t = Mat {
            values: &dz,
            row_stride: 1,
            col_stride: h4,
        };
        let inputs = Mat::rows(&saved.inputs, k);
        matmul((h4, k, rows), &mut dw, k, dz_t, inputs, self.threads);
        let dx = want_dx.then(|| {
            let mut dx = vec![0f32; rows * i];
            // dL/dx = dz · W_ih.
            matmul(
                (rows, i, h4),
                &mut dx,
                i,
                Mat::rows(&dz, h4),
                Mat::rows(w, k),
                self.threads,
            );
            dx
        });
        (dw, dx)
    }
}

impl CustomOp2 for LstmLayer {
    fn name(&self) -> &'static str {
        "lstm-layer"
    }

    fn cpu_fwd(
        &self,
        s1: &CpuStorage,
        l1: &Layout,
        s2: &CpuStorage,
        l2: &Layout,
    ) -> candle_core::Result<(CpuStorage, Shape)> {
        let d = Dims::of(l1.shape(), l2.shape())?;
        if let Some(mask) = &self.dropout_mask
            && mask.len() != d.t * d.b * d.h
        {
            candle_core::bail!("lstm: dropout mask of {} values for {d:?}", mask.len());
        }
        let x = f32_slice(s1, l1, "input")?;
        let w = f32_slice(s2, l2, "weights")?;
        let out = self.forward(x, w, d);
        Ok((CpuStorage::F32(out), Shape::from((d.t, d.b, d.h))))
    }

    fn bwd(
        &self,
        x: &Tensor,
        w: &Tensor,
        _res: &Tensor,
        grad_res: &Tensor,
    ) -> candle_core::Result<(Option<Tensor>, Option<Tensor>)> {
        let d = Dims::of(x.shape(), w.shape())?;
        let saved = self
            .saved
            .lock()
            .ok()
            .and_then(|mut s| s.take())
            .ok_or_else(|| {
                candle_core::Error::Msg("lstm: backward without a forward pass".into())
            })?;
        let want_dx = x.track_op();
        let (dw, dx) = with_values(grad_res, "gradient", |g| {
            with_values(w, "weights", |wv| self.backward(&saved, g, wv, d, want_dx))
        })??;
        let dev = x.device();
        Ok((
            dx.map(|v| Tensor::from_vec(v, (d.t, d.b, d.i), dev))
                .transpose()?,
            Some(Tensor::from_vec(dw, w.shape(), dev)?),
        ))
    }
}

/// The hidden states `[T, B, H]` of an LSTM layer on time-major `x [T, B, I]` with packed
/// weights `w = [W_ih | W_hh | b]` (`[4H, I+H+1]`), times `dropout_mask` (`[T, B, H]`) when
/// given; the batch rows are split over `threads` threads of the current rayon pool. Without
/// `keep_for_backward` the layer keeps nothing for a backward pass (which then fails), and
/// needs far less memory; the output is the same to the bit.
pub fn lstm_layer(
    x: &Tensor,
    w: &Tensor,
    dropout_mask: Option<Vec<f32>>,
    threads: usize,
    keep_for_backward: bool,
) -> candle_core::Result<Tensor> {
    x.contiguous()?.apply_op2(
        &w.contiguous()?,
        LstmLayer {
            threads: threads.max(1),
            dropout_mask,
            keep_for_backward,
            saved: Mutex::new(None),
        },
    )
}

#[cfg(test)]
mod tests {
    use super::*;
    use candle_core::{Device, Var};

    /// The same layer written step by step with candle's own ops and their autodiff.
    fn reference(x: &Tensor, w: &Tensor, mask: Option<&Tensor>) -> candle_core::Result<Tensor> {
        let (t, b, i) = x.dims3()?;
        let h = w.dims2()?.0 / 4;
        let w_ih = w.narrow(1, 0, i)?;
        let w_hh = w.narrow(1, i, h)?;
        let bias = w.narrow(1, i + h, 1)?.squeeze(1)?;
        let mut hcur = Tensor::zeros((b, h), candle_core::DType::F32, x.device())?;
        let mut c = hcur.clone();
        let mut out = Vec::new();
        for step in 0..t {
            let z = (x.get(step)?.matmul(&w_ih.t()?)?.broadcast_add(&bias)?
                + hcur.matmul(&w_hh.t()?)?)?;
            let ig = candle_nn::ops::sigmoid(&z.narrow(1, 0, h)?)?;
            let f = candle_nn::ops::sigmoid(&z.narrow(1, h, h)?)?;
            let o = candle_nn::ops::sigmoid(&z.narrow(1, 2 * h, h)?)?;
            let g = z.narrow(1, 3 * h, h)?.tanh()?;
            c = ((f * &c)? + (ig * g)?)?;
            hcur = (o * c.tanh()?)?;
            out.push(hcur.clone());
        }
        let hs = Tensor::stack(&out, 0)?;
        match mask {
            Some(m) => hs * m,
            None => Ok(hs),
        }
    }

    fn values(n: usize, a: usize, m: usize, scale: f32) -> Vec<f32> {
        (0..n)
            .map(|k| ((k * a % m) as f32 - m as f32 / 2.0) / scale)
            .collect()
    }

    type Run = (Vec<f32>, Vec<f32>, Vec<f32>);

    /// The input `x [T, B, I]` and packed weights `[4H, I+H+1]` the tests run the layer on.
    fn layer_inputs((t, b, i, h): (usize, usize, usize, usize)) -> (Tensor, Tensor) {
        let dev = Device::Cpu;
        let x = Tensor::from_vec(values(t * b * i, 37, 23, 8.0), (t, b, i), &dev).unwrap();
        let w = values(4 * h * (i + h + 1), 13, 17, 10.0);
        let w = Tensor::from_vec(w, (4 * h, i + h + 1), &dev).unwrap();
        (x, w)
    }

    fn run(
        (t, b, i, h): (usize, usize, usize, usize),
        mask: Option<Vec<f32>>,
        how: Option<usize>,
    ) -> Run {
        let dev = Device::Cpu;
        let (x, w) = layer_inputs((t, b, i, h));
        let (x, w) = (Var::from_tensor(&x).unwrap(), Var::from_tensor(&w).unwrap());
        let weights = Tensor::from_vec(values(t * b * h, 1, 7, 3.0), (t, b, h), &dev).unwrap();
        let hs = match how {
            Some(threads) => lstm_layer(x.as_tensor(), w.as_tensor(), mask, threads, true),
            None => {
                let m = mask.map(|m| Tensor::from_vec(m, (t, b, h), &dev).unwrap());
                reference(x.as_tensor(), w.as_tensor(), m.as_ref())
            }
        }
        .unwrap();
        let loss = (&hs * &weights).unwrap().sqr().unwrap().sum_all().unwrap();
        let g = loss.backward().unwrap();
        let flat = |t: &Tensor| t.flatten_all().unwrap().to_vec1::<f32>().unwrap();
        (
            flat(&hs),
            flat(g.get(x.as_tensor()).unwrap()),
            flat(g.get(w.as_tensor()).unwrap()),
        )
    }

    #[test]
    fn fused_layer_matches_candle_autodiff() {
        let dims = (5, 3, 2, 4);
        let mask: Vec<f32> = (0..5 * 3 * 4)
            .map(|k| if k % 3 == 0 { 0.0 } else { 1.5 })
            .collect();
        for mask in [None, Some(mask)] {
            let fused = run(dims, mask.clone(), Some(1));
            let want = run(dims, mask, None);
            for (a, b) in [
                (&fused.0, &want.0),
                (&fused.1, &want.1),
                (&fused.2, &want.2),
            ] {
                assert_eq!(a.len(), b.len());
                for (x, y) in a.iter().zip(b) {
                    assert!((x - y).abs() < 2e-5 * y.abs().max(1.0), "{x} vs {y}");
                }
            }
        }
    }

    #[test]
    fn splitting_the_batch_over_threads_changes_no_bit() {
        assert_eq!(row_chunks(48, 2), vec![(0, 24), (24, 48)]);
        assert_eq!(row_chunks(48, 8), vec![(0, 16), (16, 32), (32, 48)]);
        let dims = (6, 48, 3, 8);
        let one = run(dims, None, Some(1));
        assert_eq!(one, run(dims, None, Some(2)));
        assert_eq!(one, run(dims, None, Some(3)));
    }

    #[test]
    fn without_a_backward_pass_the_output_is_the_same_to_the_bit() {
        let (t, b, h) = (7, 40, 5);
        let (x, w) = layer_inputs((t, b, 3, h));
        let mask: Vec<f32> = (0..t * b * h).map(|k| (k % 4) as f32 * 0.5).collect();
        let flat = |t: Tensor| t.flatten_all().unwrap().to_vec1::<f32>().unwrap();
        for (mask, threads) in [(None, 1), (None, 2), (Some(mask), 2)] {
            let kept = lstm_layer(&x, &w, mask.clone(), threads, true).unwrap();
            let streamed = lstm_layer(&x, &w, mask, threads, false).unwrap();
            assert_eq!(flat(kept), flat(streamed));
        }
        let x = Var::from_tensor(&x).unwrap();
        let out = lstm_layer(x.as_tensor(), &w, None, 1, false).unwrap();
        let err = out.sum_all().unwrap().backward().unwrap_err().to_string();
        assert!(err.contains("backward without a forward pass"), "{err}");
    }
}
