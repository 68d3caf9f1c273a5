//! Training: local epochs on an edge client, FedAvg on the server, the centralised baseline,
//! and the frozen-encoder classifier (the paper's FL and CL scenarios, Section "Experiments").

use candle_core::{DType, Device, Tensor};
use candle_nn::{AdamW, Optimizer, ParamsAdamW};
use rand::SeedableRng;
use rand::seq::SliceRandom;
use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;
use serde::Serialize;

use super::FlError;
use super::data::WindowSet;
use super::nn::{Architecture, Autoencoder, Classifier, Params, init_autoencoder, init_classifier};

/// Windows per forward pass when only evaluating (no gradient).
const EVAL_CHUNK: usize = 1024;

/// Optimiser settings shared by both scenarios.
#[derive(Debug, Clone, Serialize)]
pub struct TrainConfig {
    pub batch_size: usize,
    pub learning_rate: f64,
    pub classifier_batch_size: usize,
    pub classifier_learning_rate: f64,
    pub classifier_epochs: usize,
    pub seed: u64,
    /// Threads each batch's rows are split over when one model trains alone (cl mode); fl
    /// clients train on one thread each, and evaluation runs chunks of windows in parallel.
    pub threads: usize,
    /// How the classifier's loss weighs the two classes.
    pub class_weight: ClassWeight,
    /// Stop the classifier after this many epochs without a lower validation loss (only with
    /// a validation set).
    pub patience: Option<usize>,
}

/// Weights of the classes in the classifier's cross-entropy.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, clap::ValueEnum)]
#[serde(rename_all = "lowercase")]
pub enum ClassWeight {
    /// Every window weighs 1 (the paper).
    None,
    /// scikit-learn's "balanced": class c weighs n / (2 · n_c); the loss is the mean of the
    /// weighted per-window losses, as Keras applies `class_weight`.
    Balanced,
}

impl ClassWeight {
    /// `[ADL, fall]` weights for these labels.
    pub fn weights(self, labels: &[u8]) -> [f32; 2] {
        let falls = labels.iter().filter(|&&l| l == 1).count();
        let counts = [labels.len() - falls, falls];
        match self {
            ClassWeight::None => [1.0, 1.0],
            ClassWeight::Balanced => counts.map(|c| match c {
                0 => 1.0,
                c => labels.len() as f32 / (2.0 * c as f32),
            }),
        }
    }
}

/// The federated protocol.
#[derive(Debug, Clone, Serialize)]
pub struct FlConfig {
    pub rounds: usize,
    pub local_epochs: usize,
    /// Fraction of the clients selected each round (at least one).
    pub client_fraction: f64,
    /// Probability that a selected client fails during a round (its update is lost).
    pub dropout_rate: f64,
    /// FedProx's μ: each client adds μ/2 · ‖w − w_global‖² to its loss (0: plain FedAvg).
    pub proximal_mu: f64,
}

/// One edge client: a D_train subject and its ADL windows.
#[derive(Debug, Clone)]
pub struct Client {
    pub subject: String,
    pub windows: Vec<usize>,
}

/// One FL round or CL epoch (a row of rounds.csv).
#[derive(Debug, Clone, Serialize)]
pub struct RoundRecord {
    pub round: usize,
    pub clients_selected: usize,
    pub clients_trained: usize,
    pub clients_dropped: Vec<String>,
    /// Mean training loss (reconstruction MSE + L2) of the trained clients, weighted by windows.
    pub mean_client_loss: f64,
    /// Reconstruction MSE of the global model on the ADL windows of D_test.
    pub global_val_loss: f64,
    /// Bytes one client uploads per round (f32 weights); 0 in CL.
    pub upload_bytes_per_client: usize,
}

/// One classifier epoch.
#[derive(Debug, Clone, Serialize)]
pub struct EpochRecord {
    pub epoch: usize,
    pub loss: f64,
    pub accuracy: f64,
    /// Mean cross-entropy on the validation subjects, when some are held out of L.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub validation_loss: Option<f64>,
}

/// A trained classifier: its weights after the last epoch and, with a validation set, after
/// the epoch of lowest validation loss.
#[derive(Debug, Clone)]
pub struct ClassifierFit {
    pub last: Params,
    pub best: Option<(usize, Params)>,
    pub epochs: Vec<EpochRecord>,
}

impl ClassifierFit {
    /// The weights to keep: the best epoch's when there is a validation set (Keras'
    /// `EarlyStopping(restore_best_weights=True)`), else the last.
    pub fn chosen(&self) -> &Params {
        self.best.as_ref().map_or(&self.last, |(_, p)| p)
    }
}

/// Mean cross-entropy of latents `[N, D]` (no dropout).
fn mean_cross_entropy(
    model: &Classifier,
    latents: &[f32],
    labels: &[u8],
) -> candle_core::Result<f64> {
    let dev = Device::Cpu;
    let d = latents.len() / labels.len().max(1);
    let mut total = 0.0;
    for start in (0..labels.len()).step_by(4096) {
        let end = (start + 4096).min(labels.len());
        let x = Tensor::from_slice(&latents[start * d..end * d], (end - start, d), &dev)?;
        let ys: Vec<u32> = labels[start..end].iter().map(|&l| u32::from(l)).collect();
        let y = Tensor::from_vec(ys, end - start, &dev)?;
        let loss = candle_nn::loss::cross_entropy(&model.forward(&x, None)?, &y)?;
        total += f64::from(loss.to_scalar::<f32>()?) * (end - start) as f64;
    }
    Ok(total / labels.len().max(1) as f64)
}

fn adam(vars: Vec<candle_core::Var>, lr: f64) -> candle_core::Result<AdamW> {
    // Keras' Adam: β1 0.9, β2 0.999, ε 1e-7; no weight decay (the L2 is in the loss).
    AdamW::new(
        vars,
        ParamsAdamW {
            lr,
            beta1: 0.9,
            beta2: 0.999,
            eps: 1e-7,
            weight_decay: 0.0,
        },
    )
}

/// A seed for one (purpose, round, client) so that work can run in any order or in parallel
/// and still draw the same numbers.
pub fn sub_seed(seed: u64, parts: &[u64]) -> u64 {
    let mut x = seed ^ 0x9E37_79B9_7F4A_7C15;
    for &p in parts {
        x = (x ^ p).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        x ^= x >> 31;
    }
    x
}

/// An autoencoder with its own Adam state (one edge client, or the central trainer).
pub struct AutoencoderTrainer {
    model: Autoencoder,
    opt: AdamW,
    dev: Device,
    /// FedProx: μ and the weights the round started from.
    proximal: Option<(f64, Vec<Tensor>)>,
}

impl AutoencoderTrainer {
    pub fn new(
        arch: &Architecture,
        params: &Params,
        lr: f64,
        threads: usize,
    ) -> candle_core::Result<Self> {
        let dev = Device::Cpu;
        let model = Autoencoder::new(arch, params, &dev)?.with_threads(threads);
        let opt = adam(model.vars(), lr)?;
        Ok(Self {
            model,
            opt,
            dev,
            proximal: None,
        })
    }

    /// Adds FedProx's proximal term μ/2 · ‖w − w₀‖² to the loss, w₀ the current weights
    /// (the round's global model); μ = 0 leaves the loss as it is.
    pub fn with_proximal_term(mut self, mu: f64) -> candle_core::Result<Self> {
        if mu != 0.0 {
            // `copy` is itself differentiated through: detached, w₀ is a constant.
            let vars = self.model.vars();
            let anchor = vars
                .iter()
                .map(|v| v.as_tensor().copy().map(|t| t.detach()));
            self.proximal = Some((mu, anchor.collect::<candle_core::Result<_>>()?));
        }
        Ok(self)
    }

    /// The loss terms beside the reconstruction error: L2, and FedProx's if set.
    fn penalty(&self) -> candle_core::Result<Tensor> {
        let l2 = self.model.l2_penalty()?;
        let Some((mu, anchor)) = &self.proximal else {
            return Ok(l2);
        };
        let mut sq = Tensor::zeros((), DType::F32, &self.dev)?;
        for (var, w0) in self.model.vars().iter().zip(anchor) {
            sq = (sq + (var.as_tensor() - w0)?.sqr()?.sum_all()?)?;
        }
        l2 + (sq * (mu / 2.0))?
    }

    /// One epoch over `windows` (shuffled), minibatches of `batch`; returns the mean loss.
    pub fn epoch(
        &mut self,
        set: &WindowSet,
        windows: &[usize],
        batch: usize,
        rng: &mut ChaCha8Rng,
    ) -> candle_core::Result<f64> {
        let mut order = windows.to_vec();
        order.shuffle(rng);
        let (mut total, mut n) = (0.0, 0usize);
        for chunk in order.chunks(batch.max(1)) {
            let x = Tensor::from_vec(
                set.time_major(chunk),
                (set.window, chunk.len(), set.channels),
                &self.dev,
            )?;
            let recon = self.model.forward(&x, Some(rng))?;
            let mse = (recon - &x)?.sqr()?.mean_all()?;
            let loss = (mse + self.penalty()?)?;
            self.opt.backward_step(&loss)?;
            total += f64::from(loss.to_scalar::<f32>()?) * chunk.len() as f64;
            n += chunk.len();
        }
        Ok(if n == 0 { 0.0 } else { total / n as f64 })
    }

    pub fn params(&self) -> candle_core::Result<Params> {
        self.model.params()
    }
}

/// `per_batch` on the autoencoder built from `params` and each batch of up to
/// [`EVAL_CHUNK`] windows (time-major, no dropout), the batches run in parallel on the current
/// pool; results in window order.
fn map_eval_batches<R: Send>(
    arch: &Architecture,
    params: &Params,
    set: &WindowSet,
    windows: &[usize],
    per_batch: impl Fn(&Autoencoder, &Tensor) -> candle_core::Result<R> + Sync,
) -> candle_core::Result<Vec<R>> {
    let dev = Device::Cpu;
    let model = Autoencoder::new(arch, params, &dev)?;
    windows
        .par_chunks(EVAL_CHUNK)
        .map(|chunk| {
            let x = Tensor::from_vec(
                set.time_major(chunk),
                (set.window, chunk.len(), set.channels),
                &dev,
            )?;
            per_batch(&model, &x)
        })
        .collect()
}

/// Mean reconstruction MSE of `params` on `windows` (no dropout), the batch sums added in
/// order.
pub fn reconstruction_mse(
    arch: &Architecture,
    params: &Params,
    set: &WindowSet,
    windows: &[usize],
) -> candle_core::Result<f64> {
    let sums = map_eval_batches(arch, params, set, windows, |model, x| {
        let recon = model.forward(x, None)?.detach();
        (recon - x)?.sqr()?.sum_all()?.to_scalar::<f32>()
    })?;
    let total: f64 = sums.into_iter().map(f64::from).sum();
    let n = windows.len() * set.window * set.channels;
    Ok(if n == 0 { f64::NAN } else { total / n as f64 })
}

/// FedAvg (McMahan et al.): θ = Σ r_i θ_i / Σ r_i with r_i the client's number of training
/// windows, summed in client order in f64 so the result does not depend on scheduling.
pub fn fedavg(updates: &[(Params, usize)]) -> Result<Params, FlError> {
    let total: usize = updates.iter().map(|(_, r)| r).sum();
    let Some((first, _)) = updates.first() else {
        return Err(FlError::NoClients);
    };
    if total == 0 {
        return Err(FlError::NoClients);
    }
    let mut out = first.clone();
    for (k, slot) in out.values.iter_mut().enumerate() {
        let mut acc = vec![0f64; slot.len()];
        for (p, r) in updates {
            if p.shapes[k] != first.shapes[k] {
                return Err(FlError::Shape(p.names[k].clone()));
            }
            let w = *r as f64 / total as f64;
            for (a, v) in acc.iter_mut().zip(&p.values[k]) {
                *a += w * f64::from(*v);
            }
        }
        *slot = acc.into_iter().map(|a| a as f32).collect();
    }
    Ok(out)
}

/// Which clients take part in `round`: a seeded sample of ⌈fraction · K⌉ (at least one),
/// then each fails with probability `dropout_rate`. Returns (selected, survivors), as indices.
pub fn select_clients(
    k: usize,
    cfg: &FlConfig,
    seed: u64,
    round: usize,
) -> (Vec<usize>, Vec<usize>) {
    use rand::Rng;
    let mut rng = ChaCha8Rng::seed_from_u64(sub_seed(seed, &[1, round as u64]));
    let m = ((cfg.client_fraction * k as f64).ceil() as usize).clamp(1.min(k), k);
    let mut all: Vec<usize> = (0..k).collect();
    all.shuffle(&mut rng);
    let mut selected = all[..m].to_vec();
    selected.sort_unstable();
    let survivors = selected
        .iter()
        .copied()
        .filter(|_| rng.random::<f64>() >= cfg.dropout_rate)
        .collect();
    (selected, survivors)
}

/// The FL scenario: `rounds` rounds of local training and FedAvg, from a seeded
/// initialisation. Clients of a round train in parallel on `pool` (each single-threaded).
#[allow(clippy::too_many_arguments)]
pub fn run_fl(
    arch: &Architecture,
    train: &TrainConfig,
    fl: &FlConfig,
    set: &WindowSet,
    clients: &[Client],
    validation: &[usize],
    pool: &rayon::ThreadPool,
    mut on_round: impl FnMut(&RoundRecord),
) -> Result<(Params, Vec<RoundRecord>), FlError> {
    if clients.is_empty() {
        return Err(FlError::NoClients);
    }
    let mut global = initial_autoencoder(arch, train.seed);
    let upload = global.count() * 4;
    let mut records = Vec::new();
    for round in 1..=fl.rounds {
        let (selected, survivors) = select_clients(clients.len(), fl, train.seed, round);
        let results: Vec<candle_core::Result<(Params, usize, f64)>> = pool.install(|| {
            survivors
                .par_iter()
                .map(|&c| {
                    let update = ClientRound {
                        client: c,
                        round,
                        local_epochs: fl.local_epochs,
                        proximal_mu: fl.proximal_mu,
                    };
                    client_update(arch, train, set, &clients[c].windows, &global, update)
                })
                .collect()
        });
        let mut updates = Vec::new();
        let (mut loss_sum, mut n) = (0.0, 0usize);
        for r in results {
            let (p, count, loss) = r?;
            loss_sum += loss * count as f64;
            n += count;
            updates.push((p, count));
        }
        if !updates.is_empty() {
            global = fedavg(&updates)?;
        }
        let record = RoundRecord {
            round,
            clients_selected: selected.len(),
            clients_trained: survivors.len(),
            clients_dropped: selected
                .iter()
                .filter(|c| !survivors.contains(c))
                .map(|&c| clients[c].subject.clone())
                .collect(),
            mean_client_loss: if n == 0 {
                f64::NAN
            } else {
                loss_sum / n as f64
            },
            global_val_loss: reconstruction_mse(arch, &global, set, validation)?,
            upload_bytes_per_client: upload,
        };
        on_round(&record);
        records.push(record);
    }
    Ok((global, records))
}

/// The global autoencoder before round 1 (and CL's before epoch 1) for a run's seed.
pub fn initial_autoencoder(arch: &Architecture, seed: u64) -> Params {
    init_autoencoder(arch, &mut ChaCha8Rng::seed_from_u64(sub_seed(seed, &[0])))
}

/// Which client trains in which round, and for how long.
#[derive(Debug, Clone, Copy)]
pub struct ClientRound {
    /// The client's index among the run's clients (its seed depends on it).
    pub client: usize,
    pub round: usize,
    pub local_epochs: usize,
    /// FedProx's μ (0: FedAvg's plain local loss).
    pub proximal_mu: f64,
}

/// One client's local step of an FL round: `local_epochs` epochs on its `windows` from the
/// `global` weights, with a fresh Adam and the (seed, round, client) generator, on one thread.
/// Returns the updated weights, the window count and the last epoch's mean loss. fl-sim's
/// rounds and `fl-train-local` both call it, so a client trained alone gives the same bits.
pub fn client_update(
    arch: &Architecture,
    train: &TrainConfig,
    set: &WindowSet,
    windows: &[usize],
    global: &Params,
    at: ClientRound,
) -> candle_core::Result<(Params, usize, f64)> {
    let parts = [2, at.round as u64, at.client as u64];
    let mut rng = ChaCha8Rng::seed_from_u64(sub_seed(train.seed, &parts));
    let mut t = AutoencoderTrainer::new(arch, global, train.learning_rate, 1)?
        .with_proximal_term(at.proximal_mu)?;
    let mut loss = 0.0;
    for _ in 0..at.local_epochs {
        loss = t.epoch(set, windows, train.batch_size, &mut rng)?;
    }
    Ok((t.params()?, windows.len(), loss))
}

/// The CL baseline: the same autoencoder trained centrally on all D_train windows.
pub fn run_cl(
    arch: &Architecture,
    train: &TrainConfig,
    epochs: usize,
    set: &WindowSet,
    windows: &[usize],
    validation: &[usize],
    mut on_epoch: impl FnMut(&RoundRecord),
) -> Result<(Params, Vec<RoundRecord>), FlError> {
    if windows.is_empty() {
        return Err(FlError::NoClients);
    }
    let init = initial_autoencoder(arch, train.seed);
    let mut t = AutoencoderTrainer::new(arch, &init, train.learning_rate, train.threads)?;
    let mut rng = ChaCha8Rng::seed_from_u64(sub_seed(train.seed, &[3]));
    let mut records = Vec::new();
    for epoch in 1..=epochs {
        let loss = t.epoch(set, windows, train.batch_size, &mut rng)?;
        let params = t.params()?;
        let record = RoundRecord {
            round: epoch,
            clients_selected: 1,
            clients_trained: 1,
            clients_dropped: vec![],
            mean_client_loss: loss,
            global_val_loss: reconstruction_mse(arch, &params, set, validation)?,
            upload_bytes_per_client: 0,
        };
        on_epoch(&record);
        records.push(record);
    }
    Ok((t.params()?, records))
}

/// The frozen encoder's output for `windows`, flattened per window to `T · latent` values
/// (time-major, as Keras' `Flatten` of a `[T, latent]` sequence). Computed once: the encoder
/// does not change while the classifier trains.
pub fn latents(
    arch: &Architecture,
    params: &Params,
    set: &WindowSet,
    windows: &[usize],
) -> candle_core::Result<Vec<f32>> {
    let parts = map_eval_batches(arch, params, set, windows, |model, x| {
        let z = model
            .encode(x, None)?
            .detach()
            .transpose(0, 1)?
            .contiguous()?;
        z.flatten_all()?.to_vec1::<f32>()
    })?;
    Ok(parts.concat())
}

/// Trains the classifier on latents `[N, D]` with labels, cross-entropy on logits weighted by
/// `train.class_weight`; with `validation` (latents and labels of held-out subjects) it
/// records the validation loss each epoch, keeps the best epoch's weights, and stops after
/// `train.patience` epochs without improvement.
pub fn train_classifier(
    arch: &Architecture,
    train: &TrainConfig,
    latents: &[f32],
    labels: &[u8],
    validation: Option<(&[f32], &[u8])>,
    mut on_epoch: impl FnMut(&EpochRecord),
) -> Result<ClassifierFit, FlError> {
    if labels.is_empty() {
        return Err(FlError::EmptyLabeledSet);
    }
    let dev = Device::Cpu;
    let d = latents.len() / labels.len();
    let init = init_classifier(
        arch,
        &mut ChaCha8Rng::seed_from_u64(sub_seed(train.seed, &[4])),
    );
    let model = Classifier::new(arch, &init, &dev)?;
    let mut opt = adam(model.vars(), train.classifier_learning_rate)?;
    let mut rng = ChaCha8Rng::seed_from_u64(sub_seed(train.seed, &[5]));
    let class_weights = train.class_weight.weights(labels);
    let weighted = train.class_weight != ClassWeight::None;
    let mut order: Vec<usize> = (0..labels.len()).collect();
    let mut records = Vec::new();
    let mut best: Option<(usize, f64, Params)> = None;
    for epoch in 1..=train.classifier_epochs {
        order.shuffle(&mut rng);
        let (mut total, mut correct) = (0.0, 0usize);
        for chunk in order.chunks(train.classifier_batch_size.max(1)) {
            let mut xs = Vec::with_capacity(chunk.len() * d);
            let mut ys = Vec::with_capacity(chunk.len());
            for &i in chunk {
                xs.extend_from_slice(&latents[i * d..(i + 1) * d]);
                ys.push(u32::from(labels[i]));
            }
            let x = Tensor::from_vec(xs, (chunk.len(), d), &dev)?;
            let logits = model.forward(&x, Some(&mut rng))?;
            let loss = if weighted {
                let w: Vec<f32> = ys.iter().map(|&y| class_weights[y as usize]).collect();
                let w = Tensor::from_vec(w, chunk.len(), &dev)?;
                let y = Tensor::from_vec(ys.clone(), (chunk.len(), 1), &dev)?;
                let nll = candle_nn::ops::log_softmax(&logits, 1)?
                    .gather(&y, 1)?
                    .squeeze(1)?
                    .neg()?;
                (nll * w)?.mean_all()?
            } else {
                let y = Tensor::from_vec(ys.clone(), chunk.len(), &dev)?;
                candle_nn::loss::cross_entropy(&logits, &y)?
            };
            opt.backward_step(&loss)?;
            total += f64::from(loss.to_scalar::<f32>()?) * chunk.len() as f64;
            let y = Tensor::from_vec(ys, chunk.len(), &dev)?;
            correct += logits
                .argmax(1)?
                .eq(&y)?
                .to_dtype(DType::F32)?
                .sum_all()?
                .to_scalar::<f32>()? as usize;
        }
        let validation_loss = match validation {
            Some((x, y)) if !y.is_empty() => Some(mean_cross_entropy(&model, x, y)?),
            _ => None,
        };
        let r = EpochRecord {
            epoch,
            loss: total / labels.len() as f64,
            accuracy: correct as f64 / labels.len() as f64,
            validation_loss,
        };
        on_epoch(&r);
        records.push(r);
        if let Some(v) = validation_loss {
            if best.as_ref().is_none_or(|(_, b, _)| v < *b) {
                best = Some((epoch, v, model.params()?));
            }
            let best_epoch = best.as_ref().map_or(epoch, |(e, _, _)| *e);
            if train.patience.is_some_and(|p| epoch - best_epoch >= p) {
                break;
            }
        }
    }
    Ok(ClassifierFit {
        last: model.params()?,
        best: best.map(|(e, _, p)| (e, p)),
        epochs: records,
    })
}

/// Runs the classifier over latents `[N, D]` in chunks, `per_chunk` turning each chunk's
/// logits into values.
fn map_logits<T>(
    arch: &Architecture,
    params: &Params,
    latents: &[f32],
    n: usize,
    per_chunk: impl Fn(Tensor) -> candle_core::Result<Vec<T>>,
) -> candle_core::Result<Vec<T>> {
    let dev = Device::Cpu;
    if n == 0 {
        return Ok(vec![]);
    }
    let d = latents.len() / n;
    let model = Classifier::new(arch, params, &dev)?;
    let mut out = Vec::with_capacity(n);
    for start in (0..n).step_by(4096) {
        let end = (start + 4096).min(n);
        let x = Tensor::from_slice(&latents[start * d..end * d], (end - start, d), &dev)?;
        out.extend(per_chunk(model.forward(&x, None)?)?);
    }
    Ok(out)
}

/// Softmax probability of a fall for latents `[N, D]`.
pub fn fall_probabilities(
    arch: &Architecture,
    params: &Params,
    latents: &[f32],
    n: usize,
) -> candle_core::Result<Vec<f32>> {
    map_logits(arch, params, latents, n, |logits| {
        let p = candle_nn::ops::softmax_last_dim(&logits)?;
        p.narrow(1, 1, 1)?.flatten_all()?.to_vec1::<f32>()
    })
}

/// Predicted classes (argmax of the logits) of latents `[N, D]`.
pub fn predict(
    arch: &Architecture,
    params: &Params,
    latents: &[f32],
    n: usize,
) -> candle_core::Result<Vec<u8>> {
    map_logits(arch, params, latents, n, |logits| {
        let p = logits.argmax(1)?.to_vec1::<u32>()?;
        Ok(p.into_iter().map(|v| v as u8).collect())
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn toy(values: &[&[f32]]) -> Params {
        Params {
            names: (0..values.len()).map(|k| format!("p{k}")).collect(),
            shapes: values.iter().map(|v| vec![v.len()]).collect(),
            values: values.iter().map(|v| v.to_vec()).collect(),
        }
    }

    #[test]
    fn fedavg_is_the_window_weighted_mean() {
        let a = toy(&[&[1.0, 2.0], &[10.0]]);
        let b = toy(&[&[3.0, -2.0], &[0.0]]);
        let c = toy(&[&[0.0, 0.0], &[4.0]]);
        // r = 1, 3, 4: θ = (1·a + 3·b + 4·c) / 8.
        let avg = fedavg(&[(a, 1), (b, 3), (c, 4)]).unwrap();
        assert_eq!(avg.values[0], vec![(1.0 + 9.0) / 8.0, (2.0 - 6.0) / 8.0]);
        assert_eq!(avg.values[1], vec![(10.0 + 16.0) / 8.0]);
        assert!(matches!(fedavg(&[]), Err(FlError::NoClients)));
    }

    #[test]
    fn client_selection_is_seeded_and_honours_the_fraction() {
        let cfg = FlConfig {
            rounds: 1,
            local_epochs: 1,
            client_fraction: 0.5,
            dropout_rate: 0.5,
            proximal_mu: 0.0,
        };
        let (s1, v1) = select_clients(10, &cfg, 3, 1);
        let (s2, v2) = select_clients(10, &cfg, 3, 1);
        assert_eq!((s1.clone(), v1.clone()), (s2, v2));
        assert_eq!(s1.len(), 5);
        assert!(v1.iter().all(|c| s1.contains(c)));
        let all = FlConfig {
            client_fraction: 1.0,
            dropout_rate: 0.0,
            ..cfg
        };
        assert_eq!(
            select_clients(4, &all, 3, 2),
            (vec![0, 1, 2, 3], vec![0, 1, 2, 3])
        );
    }

    /// A small autoencoder, 32 smooth windows and its initial weights.
    fn toy_problem() -> (Architecture, WindowSet, Vec<usize>, Params) {
        let arch = Architecture {
            window: 8,
            channels: 6,
            encoder_units: vec![8, 4],
            decoder_units: vec![8],
            dropout: 0.0,
            l2: 0.0,
            classifier_units: vec![4],
            classifier_dropout: 0.0,
            classes: 2,
        };
        let n = 32;
        let values: Vec<f32> = (0..n * 8 * 6)
            .map(|k| 0.5 + 0.3 * ((k % 48) as f32 * 0.3).sin())
            .collect();
        let meta = (0..n)
            .map(|i| super::super::WindowMeta {
                subject: "SA01".into(),
                age_group: "young".into(),
                activity: "D01".into(),
                trial: "R01".into(),
                start_row: i as u32,
                label: 0,
                split: super::super::Split::DTrain,
            })
            .collect();
        let set = WindowSet {
            window: 8,
            channels: 6,
            meta,
            values,
        };
        let idx: Vec<usize> = (0..n).collect();
        let init = init_autoencoder(&arch, &mut ChaCha8Rng::seed_from_u64(1));
        (arch, set, idx, init)
    }

    #[test]
    fn local_training_lowers_the_loss() {
        let (arch, set, idx, init) = toy_problem();
        let before = reconstruction_mse(&arch, &init, &set, &idx).unwrap();
        let mut t = AutoencoderTrainer::new(&arch, &init, 1e-2, 1).unwrap();
        let mut rng = ChaCha8Rng::seed_from_u64(2);
        for _ in 0..30 {
            t.epoch(&set, &idx, 8, &mut rng).unwrap();
        }
        let after = reconstruction_mse(&arch, &t.params().unwrap(), &set, &idx).unwrap();
        assert!(after < 0.5 * before, "{before} -> {after}");
    }

    /// Squared distance from `init` after five local epochs with FedProx's μ.
    fn drift(mu: f64) -> (f64, Params) {
        let (arch, set, idx, init) = toy_problem();
        let mut t = AutoencoderTrainer::new(&arch, &init, 1e-2, 1)
            .unwrap()
            .with_proximal_term(mu)
            .unwrap();
        let mut rng = ChaCha8Rng::seed_from_u64(2);
        for _ in 0..5 {
            t.epoch(&set, &idx, 8, &mut rng).unwrap();
        }
        let p = t.params().unwrap();
        let d = (p.values.iter().flatten())
            .zip(init.values.iter().flatten())
            .map(|(a, b)| f64::from(a - b).powi(2))
            .sum();
        (d, p)
    }

    #[test]
    fn the_proximal_term_holds_a_client_near_the_global_weights() {
        let (free, plain) = drift(0.0);
        let (held, _) = drift(1000.0);
        assert!(held < 0.25 * free, "μ = 1000 drifted {held}, μ = 0 {free}");
        // μ = 0 adds nothing: the same bits as a trainer without the term.
        let (arch, set, idx, init) = toy_problem();
        let mut t = AutoencoderTrainer::new(&arch, &init, 1e-2, 1).unwrap();
        let mut rng = ChaCha8Rng::seed_from_u64(2);
        for _ in 0..5 {
            t.epoch(&set, &idx, 8, &mut rng).unwrap();
        }
        assert_eq!(t.params().unwrap().values, plain.values);
    }
}
