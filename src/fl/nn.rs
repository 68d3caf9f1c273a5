//! The networks of the paper's semi-supervised detector (Section "Semi-supervised federated
//! fall detection"): an LSTM autoencoder whose middle layer is the latent code, and a dense
//! classifier on top of the frozen encoder. Weights live in [`Params`] (plain vectors, so
//! FedAvg and saving need no framework); a model is rebuilt from them as candle `Var`s.
//!
//! Tensors are time-major: a batch of windows is `[T, B, C]`, so one time step is a contiguous
//! `[B, C]` slice. Each LSTM layer is one fused operation on its packed weights
//! `[W_ih | W_hh | b]`; gate order inside the 4H columns is i, f, o, g (see [`super::cell`]).

use candle_core::{DType, Device, Tensor, Var};
use rand::Rng;
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use super::cell::lstm_layer;

pub type CResult<T> = candle_core::Result<T>;

/// The most weights a model may have: 2²⁸ f32 (1 GiB), far above the paper's ~0.7 M.
pub const MAX_PARAMETERS: usize = 1 << 28;

/// Sizes of the autoencoder and classifier ([`Architecture::paper`]: the authors' Keras model
/// as declared, `l2(0.01)` included; fl-sim's default drops the L2, see `fl::sim::Network`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Architecture {
    /// Time steps per window.
    pub window: usize,
    /// Channels per time step (acc x y z, gyro x y z).
    pub channels: usize,
    /// LSTM units of the encoder; the last is the latent layer.
    pub encoder_units: Vec<usize>,
    /// LSTM units of the decoder, before the per-time-step dense layer.
    pub decoder_units: Vec<usize>,
    /// Dropout after every LSTM layer while training.
    pub dropout: f32,
    /// L2 penalty coefficient on the LSTM input kernels (Keras `kernel_regularizer=l2(..)`).
    pub l2: f64,
    /// Hidden dense layers of the classifier.
    pub classifier_units: Vec<usize>,
    /// Dropout after each hidden classifier layer while training.
    pub classifier_dropout: f32,
    /// Output classes of the classifier (0 ADL, 1 fall).
    pub classes: usize,
}

impl Architecture {
    pub fn paper(window: usize, channels: usize) -> Self {
        Self {
            window,
            channels,
            encoder_units: vec![64, 32],
            decoder_units: vec![64],
            dropout: 0.3,
            l2: 0.01,
            classifier_units: vec![512, 128],
            classifier_dropout: 0.3,
            classes: 2,
        }
    }

    pub fn latent_units(&self) -> usize {
        *self.encoder_units.last().unwrap_or(&0)
    }

    /// Checks what a config file or a run config can get wrong before any weight is
    /// allocated: every size at least 1, dropout a probability below 1, and at most
    /// [`MAX_PARAMETERS`] weights in all (a typo of a few digits must not ask for terabytes).
    pub fn validate(&self) -> Result<(), String> {
        if self.window == 0 || self.channels == 0 {
            return Err(format!(
                "window {} and channels {} must be at least 1",
                self.window, self.channels
            ));
        }
        if self.encoder_units.is_empty() {
            return Err("encoder_units is empty: the encoder needs a latent layer".into());
        }
        let sizes = [
            &self.encoder_units,
            &self.decoder_units,
            &self.classifier_units,
        ];
        if sizes.iter().any(|units| units.contains(&0)) || self.classes < 2 {
            return Err("every layer needs at least 1 unit, and the classifier 2 classes".into());
        }
        for (name, p) in [
            ("dropout", self.dropout),
            ("classifier_dropout", self.classifier_dropout),
        ] {
            if !(0.0..1.0).contains(&p) {
                return Err(format!("{name} {p} is not a probability below 1"));
            }
        }
        if !(self.l2.is_finite() && self.l2 >= 0.0) {
            return Err(format!("l2 {} must be a finite number ≥ 0", self.l2));
        }
        match self.parameter_count() {
            Some(n) if n <= MAX_PARAMETERS => Ok(()),
            n => Err(format!(
                "{} weights, more than the {MAX_PARAMETERS} falltool allocates",
                n.map_or("an overflowing number of".to_string(), |n| n.to_string())
            )),
        }
    }

    /// Weights of the autoencoder and the classifier together; None on overflow.
    pub fn parameter_count(&self) -> Option<usize> {
        let mut n = 0usize;
        for (input, h) in self.lstm_layers() {
            // w_ih [4H, I], w_hh [4H, H], b [4H]
            let gates = h.checked_mul(4)?;
            n = n.checked_add(gates.checked_mul(input.checked_add(h)?.checked_add(1)?)?)?;
        }
        let last = *self.decoder_units.last().unwrap_or(&self.latent_units());
        n = n.checked_add(last.checked_add(1)?.checked_mul(self.channels)?)?;
        let mut input = self.window.checked_mul(self.latent_units())?;
        for &u in self
            .classifier_units
            .iter()
            .chain(std::iter::once(&self.classes))
        {
            n = n.checked_add(input.checked_add(1)?.checked_mul(u)?)?;
            input = u;
        }
        Some(n)
    }

    /// Units of the LSTM layers in order, with the input width of each.
    fn lstm_layers(&self) -> Vec<(usize, usize)> {
        let mut input = self.channels;
        let mut out = Vec::new();
        for &u in self.encoder_units.iter().chain(&self.decoder_units) {
            out.push((input, u));
            input = u;
        }
        out
    }
}

/// Named weight tensors in a fixed order (the order FedAvg and the safetensors files use).
#[derive(Debug, Clone, PartialEq)]
pub struct Params {
    pub names: Vec<String>,
    pub shapes: Vec<Vec<usize>>,
    pub values: Vec<Vec<f32>>,
}

impl Params {
    pub fn count(&self) -> usize {
        self.values.iter().map(Vec::len).sum()
    }

    pub(crate) fn push(&mut self, name: String, shape: Vec<usize>, values: Vec<f32>) {
        self.names.push(name);
        self.shapes.push(shape);
        self.values.push(values);
    }

    pub(crate) fn empty() -> Self {
        Self {
            names: vec![],
            shapes: vec![],
            values: vec![],
        }
    }

    pub fn to_tensors(&self, dev: &Device) -> CResult<Vec<(String, Tensor)>> {
        self.names
            .iter()
            .zip(&self.shapes)
            .zip(&self.values)
            .map(|((n, s), v)| Ok((n.clone(), Tensor::from_vec(v.clone(), s.as_slice(), dev)?)))
            .collect()
    }

    /// Rebuilds parameters from named tensors, in the order of `template`.
    pub fn from_named(
        template: &Params,
        get: impl Fn(&str) -> Option<Tensor>,
    ) -> Result<Self, String> {
        let mut out = Self::empty();
        for (name, shape) in template.names.iter().zip(&template.shapes) {
            let t = get(name).ok_or_else(|| format!("tensor {name} is missing"))?;
            if t.dims() != shape.as_slice() {
                return Err(format!(
                    "tensor {name} has shape {:?}, expected {shape:?}",
                    t.dims()
                ));
            }
            let v = t
                .to_dtype(DType::F32)
                .and_then(|t| t.flatten_all())
                .and_then(|t| t.to_vec1::<f32>())
                .map_err(|e| format!("tensor {name}: {e}"))?;
            out.push(name.clone(), shape.clone(), v);
        }
        Ok(out)
    }
}

/// Keras `glorot_uniform`: U(−l, l) with l = √(6 / (fan_in + fan_out)).
fn glorot(rng: &mut ChaCha8Rng, fan_in: usize, fan_out: usize, n: usize) -> Vec<f32> {
    let limit = (6.0 / (fan_in + fan_out) as f64).sqrt() as f32;
    (0..n).map(|_| rng.random_range(-limit..limit)).collect()
}

/// Keras `orthogonal` for the recurrent kernel: the H rows (each of 4H values) orthonormal,
/// by Gram–Schmidt on Gaussian rows.
fn orthogonal_rows(rng: &mut ChaCha8Rng, rows: usize, cols: usize) -> Vec<f32> {
    use rand_distr::{Distribution, StandardNormal};
    let mut m: Vec<Vec<f64>> = (0..rows)
        .map(|_| (0..cols).map(|_| StandardNormal.sample(rng)).collect())
        .collect();
    for i in 0..rows {
        let (done, rest) = m.split_at_mut(i);
        let row = &mut rest[0];
        for prev in done.iter() {
            let d: f64 = row.iter().zip(prev).map(|(a, b)| a * b).sum();
            row.iter_mut().zip(prev).for_each(|(a, b)| *a -= d * b);
        }
        let n = row.iter().map(|x| x * x).sum::<f64>().sqrt().max(1e-12);
        row.iter_mut().for_each(|x| *x /= n);
    }
    m.into_iter().flatten().map(|x| x as f32).collect()
}

/// Initial autoencoder weights, as Keras initialises them (Glorot kernels, orthogonal
/// recurrent kernels, zero bias with the forget gate's bias at 1).
pub fn init_autoencoder(arch: &Architecture, rng: &mut ChaCha8Rng) -> Params {
    let mut p = Params::empty();
    for (l, (input, h)) in arch.lstm_layers().into_iter().enumerate() {
        // Stored [4H, I]; Keras' kernel is [I, 4H], same fans.
        p.push(
            format!("lstm{l}.w_ih"),
            vec![4 * h, input],
            glorot(rng, input, 4 * h, 4 * h * input),
        );
        // Keras' recurrent kernel is [H, 4H] with orthonormal rows; ours is its transpose.
        let rec = orthogonal_rows(rng, h, 4 * h);
        let mut w_hh = vec![0f32; 4 * h * h];
        for r in 0..h {
            for c in 0..4 * h {
                w_hh[c * h + r] = rec[r * 4 * h + c];
            }
        }
        p.push(format!("lstm{l}.w_hh"), vec![4 * h, h], w_hh);
        let mut b = vec![0f32; 4 * h];
        b[h..2 * h].iter_mut().for_each(|x| *x = 1.0);
        p.push(format!("lstm{l}.b"), vec![4 * h], b);
    }
    let last = *arch.decoder_units.last().unwrap_or(&arch.latent_units());
    p.push(
        "dense.w".into(),
        vec![last, arch.channels],
        glorot(rng, last, arch.channels, last * arch.channels),
    );
    p.push(
        "dense.b".into(),
        vec![arch.channels],
        vec![0.0; arch.channels],
    );
    p
}

/// Initial classifier weights (Glorot kernels, zero biases).
pub fn init_classifier(arch: &Architecture, rng: &mut ChaCha8Rng) -> Params {
    let mut p = Params::empty();
    let mut input = arch.window * arch.latent_units();
    for (l, &u) in arch
        .classifier_units
        .iter()
        .chain(std::iter::once(&arch.classes))
        .enumerate()
    {
        p.push(
            format!("dense{l}.w"),
            vec![input, u],
            glorot(rng, input, u, input * u),
        );
        p.push(format!("dense{l}.b"), vec![u], vec![0.0; u]);
        input = u;
    }
    p
}

/// Inverted-dropout factors (0 with probability `p`, else 1/(1−p)) drawn from the run's
/// seeded generator (candle's own dropout draws from an unseeded one, which would break
/// same-seed reproducibility).
fn dropout_mask(n: usize, p: f32, rng: &mut ChaCha8Rng) -> Vec<f32> {
    let keep = 1.0 / (1.0 - p);
    // The draws of `rng.random::<f32>()` element by element (the top 24 bits of each u32 the
    // generator yields, in order), taken in one fill: drawn one at a time, the masks cost 6 %
    // of CL training.
    let mut words = vec![0u32; n];
    rng.fill(&mut words[..]);
    let scale = 1.0 / (1u32 << 24) as f32;
    words
        .into_iter()
        .map(|w| {
            if (w >> 8) as f32 * scale < p {
                0.0
            } else {
                keep
            }
        })
        .collect()
}

fn dropout(x: &Tensor, p: f32, rng: &mut ChaCha8Rng) -> CResult<Tensor> {
    if p <= 0.0 {
        return Ok(x.clone());
    }
    x * Tensor::from_vec(dropout_mask(x.elem_count(), p, rng), x.shape(), x.device())?
}

/// One LSTM layer's weights packed as `[W_ih | W_hh | b]`, `[4H, I+H+1]` (one variable, so the
/// layer is one node of the graph).
struct LstmVars {
    w: Var,
    input: usize,
    hidden: usize,
}

impl LstmVars {
    fn pack(w_ih: &[f32], w_hh: &[f32], b: &[f32], input: usize, hidden: usize) -> Vec<f32> {
        let k = input + hidden + 1;
        let mut w = Vec::with_capacity(4 * hidden * k);
        for r in 0..4 * hidden {
            w.extend_from_slice(&w_ih[r * input..(r + 1) * input]);
            w.extend_from_slice(&w_hh[r * hidden..(r + 1) * hidden]);
            w.push(b[r]);
        }
        w
    }

    /// `(W_ih, W_hh, b)` back out of the packed values.
    fn unpack(&self) -> CResult<[Vec<f32>; 3]> {
        let (i, h) = (self.input, self.hidden);
        let w = self.w.as_tensor().flatten_all()?.to_vec1::<f32>()?;
        let mut out = [Vec::new(), Vec::new(), Vec::new()];
        for row in w.chunks_exact(i + h + 1) {
            out[0].extend_from_slice(&row[..i]);
            out[1].extend_from_slice(&row[i..i + h]);
            out[2].push(row[i + h]);
        }
        Ok(out)
    }

    /// Full-sequence LSTM over time-major `x [T, B, I]` → `[T, B, H]`, with dropout on the
    /// output when `rng` is given, the batch rows split over `threads`.
    fn forward(
        &self,
        x: &Tensor,
        dropout: Option<(f32, &mut ChaCha8Rng)>,
        threads: usize,
    ) -> CResult<Tensor> {
        // Dropout is given exactly when training, so only then may a backward pass follow.
        let training = dropout.is_some();
        let mask = match dropout {
            Some((p, rng)) if p > 0.0 => {
                let (t, b, _) = x.dims3()?;
                Some(dropout_mask(t * b * self.hidden, p, rng))
            }
            _ => None,
        };
        lstm_layer(x, self.w.as_tensor(), mask, threads, training)
    }

    /// `Σ W_ih²`.
    fn input_kernel_sq_sum(&self) -> CResult<Tensor> {
        self.w
            .as_tensor()
            .narrow(1, 0, self.input)?
            .sqr()?
            .sum_all()
    }
}

/// The LSTM autoencoder, rebuilt from [`Params`] as trainable variables.
pub struct Autoencoder {
    arch: Architecture,
    layers: Vec<LstmVars>,
    dense_w: Var,
    dense_b: Var,
    template: Params,
    threads: usize,
}

impl Autoencoder {
    pub fn new(arch: &Architecture, params: &Params, dev: &Device) -> CResult<Self> {
        let mut values = params.values.iter();
        let mut layers = Vec::new();
        for (input, hidden) in arch.lstm_layers() {
            let (Some(w_ih), Some(w_hh), Some(b)) = (values.next(), values.next(), values.next())
            else {
                candle_core::bail!("autoencoder parameters are incomplete");
            };
            if w_ih.len() != 4 * hidden * input
                || w_hh.len() != 4 * hidden * hidden
                || b.len() != 4 * hidden
            {
                candle_core::bail!("autoencoder parameters do not match the architecture");
            }
            let w = LstmVars::pack(w_ih, w_hh, b, input, hidden);
            layers.push(LstmVars {
                w: Var::from_vec(w, (4 * hidden, input + hidden + 1), dev)?,
                input,
                hidden,
            });
        }
        let n = params.values.len();
        if n != 3 * layers.len() + 2 {
            candle_core::bail!("autoencoder parameters are incomplete");
        }
        let dense =
            |k: usize| Var::from_vec(params.values[k].clone(), params.shapes[k].as_slice(), dev);
        Ok(Self {
            arch: arch.clone(),
            layers,
            dense_w: dense(n - 2)?,
            dense_b: dense(n - 1)?,
            template: params.clone(),
            threads: 1,
        })
    }

    /// Splits each batch's rows over `threads` threads of the current rayon pool (1 by
    /// default); the result does not depend on it.
    pub fn with_threads(mut self, threads: usize) -> Self {
        self.threads = threads.max(1);
        self
    }

    /// The trainable variables: one packed tensor per LSTM layer, then the dense layer.
    pub fn vars(&self) -> Vec<Var> {
        let mut v: Vec<Var> = self.layers.iter().map(|l| l.w.clone()).collect();
        v.extend([self.dense_w.clone(), self.dense_b.clone()]);
        v
    }

    pub fn params(&self) -> CResult<Params> {
        let mut p = self.template.clone();
        let mut slots = p.values.iter_mut();
        for l in &self.layers {
            for part in l.unpack()? {
                if let Some(slot) = slots.next() {
                    *slot = part;
                }
            }
        }
        for var in [&self.dense_w, &self.dense_b] {
            if let Some(slot) = slots.next() {
                *slot = var.as_tensor().flatten_all()?.to_vec1::<f32>()?;
            }
        }
        Ok(p)
    }

    /// The encoder up to the latent layer: `[T, B, C]` → `[T, B, latent]`; dropout only when
    /// `rng` is given (training).
    pub fn encode(&self, x: &Tensor, mut rng: Option<&mut ChaCha8Rng>) -> CResult<Tensor> {
        let mut h = x.clone();
        for l in &self.layers[..self.arch.encoder_units.len()] {
            h = l.forward(
                &h,
                rng.as_deref_mut().map(|r| (self.arch.dropout, r)),
                self.threads,
            )?;
        }
        Ok(h)
    }

    /// Reconstruction `[T, B, C]` of `x [T, B, C]`.
    pub fn forward(&self, x: &Tensor, mut rng: Option<&mut ChaCha8Rng>) -> CResult<Tensor> {
        let mut h = self.encode(x, rng.as_deref_mut())?;
        for l in &self.layers[self.arch.encoder_units.len()..] {
            h = l.forward(
                &h,
                rng.as_deref_mut().map(|r| (self.arch.dropout, r)),
                self.threads,
            )?;
        }
        let (t, b, u) = h.dims3()?;
        h.reshape((t * b, u))?
            .matmul(self.dense_w.as_tensor())?
            .broadcast_add(self.dense_b.as_tensor())?
            .reshape((t, b, self.arch.channels))
    }

    /// `l2 · Σ‖W_ih‖²` over the LSTM input kernels.
    pub fn l2_penalty(&self) -> CResult<Tensor> {
        let mut total = Tensor::zeros((), DType::F32, self.dense_b.device())?;
        for l in &self.layers {
            total = (total + l.input_kernel_sq_sum()?)?;
        }
        total * self.arch.l2
    }
}

/// The dense classifier on the flattened latent sequence (`T · latent` inputs).
pub struct Classifier {
    arch: Architecture,
    vars: Vec<Var>,
    template: Params,
}

impl Classifier {
    pub fn new(arch: &Architecture, params: &Params, dev: &Device) -> CResult<Self> {
        let vars = params
            .to_tensors(dev)?
            .into_iter()
            .map(|(_, t)| Var::from_tensor(&t))
            .collect::<CResult<Vec<_>>>()?;
        if vars.len() != 2 * (arch.classifier_units.len() + 1) {
            candle_core::bail!("classifier parameters are incomplete");
        }
        Ok(Self {
            arch: arch.clone(),
            vars,
            template: params.clone(),
        })
    }

    pub fn vars(&self) -> Vec<Var> {
        self.vars.clone()
    }

    pub fn params(&self) -> CResult<Params> {
        let mut p = self.template.clone();
        for (slot, var) in p.values.iter_mut().zip(&self.vars) {
            *slot = var.as_tensor().flatten_all()?.to_vec1::<f32>()?;
        }
        Ok(p)
    }

    /// Logits `[B, classes]` of latents `[B, T · latent]`.
    pub fn forward(&self, z: &Tensor, mut rng: Option<&mut ChaCha8Rng>) -> CResult<Tensor> {
        let layers = self.vars.len() / 2;
        let mut h = z.clone();
        for l in 0..layers {
            h = h
                .matmul(self.vars[2 * l].as_tensor())?
                .broadcast_add(self.vars[2 * l + 1].as_tensor())?;
            if l + 1 < layers {
                h = h.relu()?;
                if let Some(r) = rng.as_deref_mut() {
                    h = dropout(&h, self.arch.classifier_dropout, r)?;
                }
            }
        }
        Ok(h)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_mask_drawn_in_one_fill_is_the_mask_drawn_one_by_one() {
        let (p, keep) = (0.3f32, 1.0 / 0.7f32);
        for n in [0, 1, 7, 64, 1001] {
            let mut bulk = ChaCha8Rng::seed_from_u64(n as u64);
            let mut single = bulk.clone();
            let one_by_one: Vec<f32> = (0..n)
                .map(|_| {
                    if single.random::<f32>() < p {
                        0.0
                    } else {
                        keep
                    }
                })
                .collect();
            assert_eq!(dropout_mask(n, p, &mut bulk), one_by_one);
            assert_eq!(bulk.random::<u64>(), single.random::<u64>(), "n = {n}");
        }
    }

    #[test]
    fn parameter_count_is_what_the_initialisers_allocate_and_is_bounded() {
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        for arch in [Architecture::paper(40, 6), Architecture::paper(7, 3)] {
            let allocated = init_autoencoder(&arch, &mut rng).count()
                + init_classifier(&arch, &mut rng).count();
            assert_eq!(arch.parameter_count(), Some(allocated));
            arch.validate().unwrap();
        }
        let mut huge = Architecture::paper(40, 6);
        huge.classifier_units = vec![1 << 20, 1 << 20];
        assert!(huge.validate().unwrap_err().contains("weights, more than"));
        huge.classifier_units = vec![usize::MAX / 2];
        assert!(huge.validate().unwrap_err().contains("overflowing"));
        let mut empty = Architecture::paper(40, 6);
        empty.encoder_units.clear();
        assert!(empty.validate().unwrap_err().contains("latent"));
        let mut dropout = Architecture::paper(40, 6);
        dropout.dropout = 1.0;
        assert!(dropout.validate().unwrap_err().contains("dropout 1"));
    }
    use rand::SeedableRng;

    #[test]
    fn packed_layers_give_back_the_parameters_they_were_built_from() {
        let arch = Architecture::paper(40, 6);
        let init = init_autoencoder(&arch, &mut ChaCha8Rng::seed_from_u64(7));
        let model = Autoencoder::new(&arch, &init, &Device::Cpu).unwrap();
        assert_eq!(model.params().unwrap(), init);
        assert_eq!(model.vars().len(), 3 + 2);
        let mut short = init.clone();
        short.values[1].pop();
        assert!(Autoencoder::new(&arch, &short, &Device::Cpu).is_err());
    }
}
