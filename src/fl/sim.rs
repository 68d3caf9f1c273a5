//! One run of the paper's SF2D experiment (Section "Experiments"): the clients and sets of
//! the sisfall-prep split, the autoencoder trained federated (FL) or centrally (CL), the
//! classifier on its frozen encoder trained on L, and the evaluation on D = D_train ∪ D_test.

use std::collections::{BTreeMap, BTreeSet};
use std::time::Instant;

use serde::Serialize;

use super::FlError;
use super::data::{PrepFolder, Split, WindowMeta, WindowSet, select_rows};
use super::metrics::{self, EventMetrics, WindowEvent, WindowMetrics};
use super::model::{self, MODEL_FORMAT, ModelConfig};
use super::nn::{Architecture, Params};
use super::stream::{self, StreamEvaluation, StreamSettings, TrialStream};
use super::train::{self, Client, EpochRecord, FlConfig, RoundRecord, TrainConfig};
use crate::imu::folder::Durations;
use crate::pipeline::DebounceConfig;
use crate::scaling::StandardScaler;

#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Mode {
    /// One simulated edge client per D_train subject, FedAvg each round.
    Fl,
    /// The same autoencoder trained centrally on all of D_train.
    Cl,
}

impl Mode {
    pub fn as_str(self) -> &'static str {
        match self {
            Mode::Fl => "fl",
            Mode::Cl => "cl",
        }
    }

    /// The paper's Table of SF2D results (percent).
    pub fn paper_figures(self) -> PaperFigures {
        match self {
            Mode::Fl => PaperFigures {
                accuracy: 99.19,
                precision: 99.69,
                recall: 99.47,
                f1: 99.58,
            },
            Mode::Cl => PaperFigures {
                accuracy: 99.33,
                precision: 99.67,
                recall: 99.63,
                f1: 99.65,
            },
        }
    }
}

/// The sizes and penalty of the networks (the rest of [`Architecture`] is fixed by the data
/// and the paper).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Network {
    /// Units of the outer LSTM layers (encoder's first, decoder's).
    pub lstm_units: usize,
    /// Units of the latent LSTM layer.
    pub latent_units: usize,
    /// L2 coefficient on the LSTM input kernels, added to the reconstruction loss.
    pub l2: f64,
    /// Hidden dense layers of the classifier.
    pub classifier_units: Vec<usize>,
}

impl Network {
    /// falltool's default: the authors' Keras model (LSTM 64-32-64, classifier 512-128)
    /// without L2. Their kernels declare `l2(0.01)`, but their training loops minimise the MSE
    /// alone; applying it (the default before issue 14) cost 0.5 points of accuracy in FL and
    /// collapsed CL (BENCHMARKS.md).
    pub fn falltool() -> Self {
        let a = Architecture::paper(0, 0);
        Self {
            lstm_units: a.encoder_units[0],
            latent_units: a.latent_units(),
            l2: 0.0,
            classifier_units: a.classifier_units,
        }
    }

    /// What the authors' code effectively trains: the Flower App's LSTM 64-32-64 without L2
    /// and the paper-era classifier 256-64.
    pub fn authors() -> Self {
        Self {
            classifier_units: vec![256, 64],
            ..Self::falltool()
        }
    }

    pub fn architecture(&self, window: usize, channels: usize) -> Architecture {
        Architecture {
            encoder_units: vec![self.lstm_units, self.latent_units],
            decoder_units: vec![self.lstm_units],
            l2: self.l2,
            classifier_units: self.classifier_units.clone(),
            ..Architecture::paper(window, channels)
        }
    }
}

/// Which D_train windows train the autoencoder.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum AutoencoderWindows {
    /// The ADL windows (the paper; the authors' Flower App and paper-era CL).
    Adl,
    /// Every window, falls included (the authors' CL at HEAD).
    All,
}

/// What a run trains, and what it takes from an earlier run's model folder instead.
#[derive(Debug, Clone)]
pub enum Start {
    /// Train the autoencoder and the classifier.
    Fresh,
    /// Keep this autoencoder; train the classifier.
    Autoencoder(Params),
    /// Keep both (and the latent standardisation they were trained with): only evaluate.
    Model {
        autoencoder: Params,
        classifier: Params,
        standardizer: Option<StandardScaler>,
    },
}

/// Everything one run needs besides the data.
#[derive(Debug, Clone)]
pub struct SimConfig {
    pub mode: Mode,
    pub network: Network,
    pub start: Start,
    /// The debouncer of the streaming evaluation (pipeline-run's).
    pub debounce: DebounceConfig,
    /// Subjects of L held out of the classifier's training to validate it each epoch
    /// (seeded); the best epoch's weights are kept.
    pub validation_subjects: usize,
    /// Standardise the latents (mean 0, variance 1 per feature, fitted on the classifier's
    /// training latents) before the classifier; saved with the model.
    pub standardize_latents: bool,
    /// FL rounds.
    pub rounds: usize,
    /// CL epochs.
    pub epochs: usize,
    pub fl: FlConfig,
    /// `threads` in here is ignored: see [`SimConfig::threads`].
    pub train: TrainConfig,
    /// Worker threads: fl clients of a round train in parallel, one thread each; in cl each
    /// batch's rows are split over them. Results do not depend on it.
    pub threads: usize,
}

#[derive(Debug, Clone, Serialize)]
pub struct PaperFigures {
    pub accuracy: f64,
    pub precision: f64,
    pub recall: f64,
    pub f1: f64,
}

#[derive(Debug, Clone, Serialize)]
pub struct Evaluation {
    pub window: WindowMetrics,
    pub events: EventMetrics,
    pub by_age_group: BTreeMap<String, (WindowMetrics, EventMetrics)>,
    /// Every window of every trial through the debouncer; None when the prep folder has no
    /// fall_trials.parquet (written before it existed) or for D_test, whose trials are
    /// partly D_train's under some splits.
    pub streaming: Option<StreamEvaluation>,
}

#[derive(Debug, Clone, Serialize)]
pub struct ClientInfo {
    pub subject: String,
    pub windows: usize,
}

/// metrics.json.
#[derive(Debug, Clone, Serialize)]
pub struct MetricsDoc {
    pub mode: Mode,
    pub seed: u64,
    pub windows: BTreeMap<String, usize>,
    pub clients: Vec<ClientInfo>,
    pub excluded_clients: Vec<String>,
    pub network: Network,
    pub paper_percent: PaperFigures,
    /// Which of the window metrics the paper's precision, recall and F1 are
    /// (`adl_positive`: binary, ADL the positive class).
    pub paper_convention: &'static str,
    /// The paper's evaluation set D = D_train ∪ D_test (users whose labels were never used).
    pub d: Evaluation,
    pub d_test: Evaluation,
    pub labeled_set_fit: WindowMetrics,
    pub rounds: Vec<RoundRecord>,
    pub classifier_epochs: Vec<EpochRecord>,
    /// With validation subjects: which epoch was kept, and D's window metrics had the last
    /// epoch been kept instead (`d` is the kept, best epoch's).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub classifier_selection: Option<ClassifierSelection>,
}

#[derive(Debug, Clone, Serialize)]
pub struct ClassifierSelection {
    pub validation_subjects: Vec<String>,
    pub best_epoch: usize,
    pub trained_epochs: usize,
    pub d_last_epoch: WindowMetrics,
}

/// `n` subjects of L (sorted, shuffled with the run's seed) held out to validate the
/// classifier.
pub fn validation_subjects(
    set: &WindowSet,
    labeled: &[usize],
    n: usize,
    seed: u64,
) -> BTreeSet<String> {
    use rand::SeedableRng;
    use rand::seq::SliceRandom;
    let subjects: BTreeSet<&str> = labeled
        .iter()
        .map(|&i| set.meta[i].subject.as_str())
        .collect();
    let mut subjects: Vec<&str> = subjects.into_iter().collect();
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(train::sub_seed(seed, &[6]));
    subjects.shuffle(&mut rng);
    subjects.into_iter().take(n).map(String::from).collect()
}

/// L's latents and labels split into the classifier's training part and the held-out
/// subjects' part.
fn partition_latents(
    set: &WindowSet,
    labeled: &[usize],
    latents: &[f32],
    width: usize,
    held_out: &BTreeSet<String>,
) -> (Vec<f32>, Vec<u8>, Vec<f32>, Vec<u8>) {
    let (mut fit_x, mut fit_y, mut val_x, mut val_y) =
        (Vec::new(), Vec::new(), Vec::new(), Vec::new());
    for (k, &i) in labeled.iter().enumerate() {
        let m = &set.meta[i];
        let x = &latents[k * width..(k + 1) * width];
        if held_out.contains(&m.subject) {
            val_x.extend_from_slice(x);
            val_y.push(m.label);
        } else {
            fit_x.extend_from_slice(x);
            fit_y.push(m.label);
        }
    }
    (fit_x, fit_y, val_x, val_y)
}

/// Who trains on what: the clients (D_train subjects with ADL windows) and the window sets.
#[derive(Debug, Clone)]
pub struct Plan {
    pub clients: Vec<Client>,
    /// D_train subjects without ADL windows: they cannot train.
    pub excluded: Vec<String>,
    /// D_test's ADL windows: the reconstruction loss reported each round.
    pub validation: Vec<usize>,
    /// L: trains the classifier.
    pub labeled: Vec<usize>,
    /// D = D_train ∪ D_test: evaluated.
    pub d_all: Vec<usize>,
    pub d_test: Vec<usize>,
    /// Windows per `<split>_<adl|fall>`.
    pub counts: BTreeMap<String, usize>,
}

impl Plan {
    /// `d_train_subjects` adds subjects that have no window at all (from trials.csv).
    pub fn new(
        set: &WindowSet,
        d_train_subjects: &BTreeSet<String>,
        training: AutoencoderWindows,
    ) -> Self {
        Self::from_meta(&set.meta, d_train_subjects, training)
    }

    /// [`Plan::new`] from the windows' metadata alone (row numbers index `meta`).
    pub fn from_meta(
        meta: &[WindowMeta],
        d_train_subjects: &BTreeSet<String>,
        training: AutoencoderWindows,
    ) -> Self {
        let select = |keep: &dyn Fn(&WindowMeta) -> bool| select_rows(meta, keep);
        let trains = |m: &WindowMeta| match training {
            AutoencoderWindows::Adl => m.label == 0,
            AutoencoderWindows::All => true,
        };
        let mut subjects = d_train_subjects.clone();
        subjects.extend(
            meta.iter()
                .filter(|m| m.split == Split::DTrain)
                .map(|m| m.subject.clone()),
        );
        let (mut clients, mut excluded) = (Vec::new(), Vec::new());
        for s in subjects {
            let w = select(&|m| m.split == Split::DTrain && trains(m) && m.subject == s);
            if w.is_empty() {
                excluded.push(s);
            } else {
                clients.push(Client {
                    subject: s,
                    windows: w,
                });
            }
        }
        let mut counts = BTreeMap::new();
        for s in Split::ALL {
            for (lb, name) in [(0u8, "adl"), (1u8, "fall")] {
                let n = (meta.iter())
                    .filter(|m| m.split == s && m.label == lb)
                    .count();
                counts.insert(format!("{}_{name}", s.as_str()), n);
            }
        }
        Self {
            clients,
            excluded,
            validation: select(&|m| m.split == Split::DTest && m.label == 0),
            labeled: select(&|m| m.split == Split::Labeled),
            d_all: select(&|m| m.split != Split::Labeled),
            d_test: select(&|m| m.split == Split::DTest),
            counts,
        }
    }

    pub fn training_windows(&self) -> usize {
        self.clients.iter().map(|c| c.windows.len()).sum()
    }
}

/// Progress of a run, for a caller that shows it.
#[derive(Debug)]
pub enum Event<'a> {
    /// Autoencoder training starts: `steps` FL rounds or CL epochs.
    AutoencoderStarted {
        steps: usize,
    },
    /// One FL round or CL epoch is done, `elapsed_s` after training started.
    Step {
        record: &'a RoundRecord,
        elapsed_s: f64,
    },
    AutoencoderDone,
    ClassifierStarted {
        epochs: usize,
    },
    ClassifierEpoch(&'a EpochRecord),
    ClassifierDone,
}

/// A finished run.
#[derive(Debug)]
pub struct SimResult {
    pub autoencoder: Params,
    pub classifier: Params,
    /// Applied to the latents before the classifier (saved in config.json).
    pub latent_standardization: Option<StandardScaler>,
    pub metrics: MetricsDoc,
    pub autoencoder_seconds: f64,
    /// Wall time of each round / epoch (training plus the D_test validation pass).
    pub round_seconds: Vec<f64>,
    pub classifier_seconds: f64,
}

/// Window- and event-level metrics of `predicted` (one per window of `idx`) overall and per
/// age group; false alarms per hour use each trial's duration.
pub fn evaluate(
    set: &WindowSet,
    idx: &[usize],
    predicted: &[u8],
    durations: &Durations,
) -> Evaluation {
    let one = |keep: &dyn Fn(&WindowMeta) -> bool| {
        let (mut t, mut p, mut ev) = (Vec::new(), Vec::new(), Vec::new());
        for (k, &i) in idx.iter().enumerate() {
            let m = &set.meta[i];
            if keep(m) {
                t.push(m.label);
                p.push(predicted[k]);
                ev.push(WindowEvent {
                    trial: (m.subject.as_str(), m.activity.as_str(), m.trial.as_str()),
                    start_row: m.start_row,
                    label: m.label,
                    predicted: predicted[k],
                });
            }
        }
        let events = metrics::event_metrics(&ev, set.window as u32, |(s, a, t)| {
            durations
                .get(&(s.to_string(), a.to_string(), t.to_string()))
                .copied()
                .unwrap_or(0.0)
        });
        (metrics::window_metrics(&t, &p), events)
    };
    let (window, events) = one(&|_| true);
    let groups: BTreeSet<&str> = idx
        .iter()
        .map(|&i| set.meta[i].age_group.as_str())
        .collect();
    let by_age_group = groups
        .into_iter()
        .map(|g| (g.to_string(), one(&|m: &WindowMeta| m.age_group == g)))
        .collect();
    Evaluation {
        window,
        events,
        by_age_group,
        streaming: None,
    }
}

/// Each D trial (split not L) as a stream of every one of its windows: ADL trials from the
/// training windows (all kept), fall trials from `fall_trials`; `prob` gives the fall
/// probability of window `i` of `set` or, with `true`, of `fall_trials`.
fn d_streams<'a>(
    set: &'a WindowSet,
    fall_trials: &'a WindowSet,
    prep: &PrepFolder,
    prob: impl Fn(bool, usize) -> f32,
) -> Vec<TrialStream<'a>> {
    type Key<'k> = (&'k str, &'k str, &'k str);
    let mut streams: BTreeMap<Key<'a>, TrialStream<'a>> = BTreeMap::new();
    let sources = [(false, set), (true, fall_trials)];
    for (is_fall_file, windows) in sources {
        for (i, m) in windows.meta.iter().enumerate() {
            if m.split == Split::Labeled || (m.label == 1) != is_fall_file {
                continue;
            }
            let key = (m.subject.as_str(), m.activity.as_str(), m.trial.as_str());
            streams
                .entry(key)
                .or_insert_with(|| {
                    let owned = (m.subject.clone(), m.activity.clone(), m.trial.clone());
                    TrialStream {
                        subject: &m.subject,
                        age_group: &m.age_group,
                        activity: &m.activity,
                        trial: &m.trial,
                        impact_s: is_fall_file
                            .then(|| prep.impacts.get(&owned).copied().unwrap_or(f64::NAN)),
                        duration_s: prep.durations.get(&owned).copied().unwrap_or(0.0),
                        windows: Vec::new(),
                    }
                })
                .windows
                .push((m.start_row, prob(is_fall_file, i)));
        }
    }
    streams.into_values().collect()
}

/// A trained detector as fl-sim holds it: weights, and the latent standardisation if any.
struct Detector<'a> {
    arch: &'a Architecture,
    autoencoder: &'a Params,
    classifier: &'a Params,
    standardizer: Option<&'a StandardScaler>,
}

impl Detector<'_> {
    /// Fall probabilities of the windows `idx` of `set`.
    fn fall_probabilities(
        &self,
        set: &WindowSet,
        idx: &[usize],
        pool: &rayon::ThreadPool,
    ) -> Result<Vec<f32>, FlError> {
        let mut z = pool.install(|| train::latents(self.arch, self.autoencoder, set, idx))?;
        if let Some(s) = self.standardizer {
            z = s.transform_f32(&z);
        }
        Ok(train::fall_probabilities(
            self.arch,
            self.classifier,
            &z,
            idx.len(),
        )?)
    }
}

/// The streaming evaluation of D ([`stream`]): D's windows with their probabilities `d_prob`
/// (in `plan.d_all` order) and every window of D's fall trials; None when the prep folder has
/// no fall_trials.parquet or no rate.
fn stream_d(
    prep: &PrepFolder,
    plan: &Plan,
    detector: &Detector<'_>,
    d_prob: &[f32],
    debounce: DebounceConfig,
    pool: &rayon::ThreadPool,
) -> Result<Option<StreamEvaluation>, FlError> {
    let (Some(falls), Some(rate_hz)) = (&prep.fall_trials, rate_hz(prep)) else {
        return Ok(None);
    };
    let fall_idx = falls.select(|m| m.split != Split::Labeled);
    let fall_prob = detector.fall_probabilities(falls, &fall_idx, pool)?;
    let d_prob = by_window(&plan.d_all, d_prob, prep.set.len(), f32::NAN);
    let fall_prob = by_window(&fall_idx, &fall_prob, falls.len(), f32::NAN);
    let streams = d_streams(&prep.set, falls, prep, |in_falls, i| match in_falls {
        true => fall_prob[i],
        false => d_prob[i],
    });
    let settings = StreamSettings {
        debounce,
        rate_hz,
        window: prep.set.window,
    };
    Ok(Some(stream::evaluate(&streams, &settings)))
}

/// `values[k]` (one per window `idx[k]`) placed at index `idx[k]` of a vector of `len`, the
/// rest `fill`: a window's value by its index in the set.
fn by_window<T: Copy>(idx: &[usize], values: &[T], len: usize, fill: T) -> Vec<T> {
    let mut out = vec![fill; len];
    for (&i, &v) in idx.iter().zip(values) {
        out[i] = v;
    }
    out
}

/// The rate of the windows' series (sisfall-prep's preprocessing chain, `rate_hz`).
fn rate_hz(prep: &PrepFolder) -> Option<f64> {
    prep.preprocessing.get("rate_hz").and_then(|v| v.as_f64())
}

/// Trains the autoencoder as `cfg.mode` says, on a pool of `cfg.threads` threads.
fn train_autoencoder(
    arch: &Architecture,
    set: &WindowSet,
    plan: &Plan,
    cfg: &SimConfig,
    pool: &rayon::ThreadPool,
    on_event: &mut (impl FnMut(Event<'_>) + Send),
) -> Result<(Params, Vec<RoundRecord>, Vec<f64>), FlError> {
    let started = Instant::now();
    let mut round_seconds = Vec::new();
    let mut lap = Instant::now();
    let step = |record: &RoundRecord| {
        round_seconds.push(lap.elapsed().as_secs_f64());
        lap = Instant::now();
        let elapsed_s = started.elapsed().as_secs_f64();
        on_event(Event::Step { record, elapsed_s });
    };
    let mut tc = cfg.train.clone();
    let (ae, rounds) = match cfg.mode {
        Mode::Fl => {
            tc.threads = 1;
            let clients = &plan.clients;
            train::run_fl(
                arch,
                &tc,
                &cfg.fl,
                set,
                clients,
                &plan.validation,
                pool,
                step,
            )?
        }
        Mode::Cl => {
            tc.threads = cfg.threads;
            let windows: Vec<usize> = plan
                .clients
                .iter()
                .flat_map(|c| c.windows.iter().copied())
                .collect();
            pool.install(|| {
                train::run_cl(arch, &tc, cfg.epochs, set, &windows, &plan.validation, step)
            })?
        }
    };
    Ok((ae, rounds, round_seconds))
}

/// The whole experiment on `set` (see the module doc); `on_event` hears of its progress.
pub fn simulate(
    prep: &PrepFolder,
    plan: &Plan,
    cfg: &SimConfig,
    mut on_event: impl FnMut(Event<'_>) + Send,
) -> Result<SimResult, FlError> {
    let set = &prep.set;
    let durations = &prep.durations;
    let arch = cfg.network.architecture(set.window, set.channels);
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(cfg.threads)
        .build()?;
    let started = Instant::now();
    let (ae, rounds, round_seconds) = match &cfg.start {
        Start::Fresh => {
            on_event(Event::AutoencoderStarted {
                steps: match cfg.mode {
                    Mode::Fl => cfg.rounds,
                    Mode::Cl => cfg.epochs,
                },
            });
            let trained = train_autoencoder(&arch, set, plan, cfg, &pool, &mut on_event)?;
            on_event(Event::AutoencoderDone);
            trained
        }
        Start::Autoencoder(ae)
        | Start::Model {
            autoencoder: ae, ..
        } => (ae.clone(), Vec::new(), Vec::new()),
    };
    let autoencoder_seconds = started.elapsed().as_secs_f64();

    let started_clf = Instant::now();
    let (l_latents, d_latents) = pool.install(|| -> Result<_, FlError> {
        Ok((
            train::latents(&arch, &ae, set, &plan.labeled)?,
            train::latents(&arch, &ae, set, &plan.d_all)?,
        ))
    })?;
    let l_labels: Vec<u8> = plan.labeled.iter().map(|&i| set.meta[i].label).collect();
    let held_out = validation_subjects(set, &plan.labeled, cfg.validation_subjects, cfg.train.seed);
    let latent_width = arch.window * arch.latent_units();
    let (fit_latents, fit_labels, val_latents, val_labels) =
        partition_latents(set, &plan.labeled, &l_latents, latent_width, &held_out);
    let standardizer = match (&cfg.start, cfg.standardize_latents) {
        (Start::Model { standardizer, .. }, _) => standardizer.clone(),
        (_, false) => None,
        _ => Some(StandardScaler::fit_f32(&fit_latents, latent_width)),
    };
    let standardize = |x: Vec<f32>| match &standardizer {
        Some(s) => s.transform_f32(&x),
        None => x,
    };
    let (fit_latents, val_latents) = (standardize(fit_latents), standardize(val_latents));
    let (l_latents, d_latents) = (standardize(l_latents), standardize(d_latents));
    let (clf, clf_epochs, last_epoch) = match &cfg.start {
        Start::Model { classifier, .. } => (classifier.clone(), Vec::new(), None),
        _ => {
            on_event(Event::ClassifierStarted {
                epochs: cfg.train.classifier_epochs,
            });
            let mut tc = cfg.train.clone();
            tc.threads = match cfg.mode {
                Mode::Fl => 1,
                Mode::Cl => cfg.threads,
            };
            let validation =
                (!val_labels.is_empty()).then_some((&val_latents[..], &val_labels[..]));
            let fit = pool.install(|| {
                train::train_classifier(&arch, &tc, &fit_latents, &fit_labels, validation, |e| {
                    on_event(Event::ClassifierEpoch(e))
                })
            })?;
            on_event(Event::ClassifierDone);
            let last = fit.best.as_ref().map(|(best_epoch, _)| {
                let trained = fit.epochs.len();
                (*best_epoch, trained, fit.last.clone())
            });
            (fit.chosen().clone(), fit.epochs, last)
        }
    };
    let l_pred = train::predict(&arch, &clf, &l_latents, plan.labeled.len())?;
    let d_prob = train::fall_probabilities(&arch, &clf, &d_latents, plan.d_all.len())?;
    let d_pred = train::predict(&arch, &clf, &d_latents, plan.d_all.len())?;
    let detector = Detector {
        arch: &arch,
        autoencoder: &ae,
        classifier: &clf,
        standardizer: standardizer.as_ref(),
    };
    let streaming = stream_d(prep, plan, &detector, &d_prob, cfg.debounce, &pool)?;
    let classifier_seconds = started_clf.elapsed().as_secs_f64();

    let mut d = evaluate(set, &plan.d_all, &d_pred, durations);
    d.streaming = streaming;
    let classifier_selection = match last_epoch {
        Some((best_epoch, trained_epochs, last)) => {
            let last_pred = train::predict(&arch, &last, &d_latents, plan.d_all.len())?;
            let d_labels: Vec<u8> = plan.d_all.iter().map(|&i| set.meta[i].label).collect();
            Some(ClassifierSelection {
                validation_subjects: held_out.iter().cloned().collect(),
                best_epoch,
                trained_epochs,
                d_last_epoch: metrics::window_metrics(&d_labels, &last_pred),
            })
        }
        None => None,
    };
    let pred_of = by_window(&plan.d_all, &d_pred, set.len(), 0);
    let d_test_pred: Vec<u8> = plan.d_test.iter().map(|&i| pred_of[i]).collect();
    let d_test = evaluate(set, &plan.d_test, &d_test_pred, durations);
    let metrics = MetricsDoc {
        mode: cfg.mode,
        seed: cfg.train.seed,
        windows: plan.counts.clone(),
        clients: plan
            .clients
            .iter()
            .map(|c| ClientInfo {
                subject: c.subject.clone(),
                windows: c.windows.len(),
            })
            .collect(),
        excluded_clients: plan.excluded.clone(),
        network: cfg.network.clone(),
        paper_percent: cfg.mode.paper_figures(),
        paper_convention: metrics::PAPER_CONVENTION,
        d,
        d_test,
        labeled_set_fit: metrics::window_metrics(&l_labels, &l_pred),
        rounds,
        classifier_epochs: clf_epochs,
        classifier_selection,
    };
    Ok(SimResult {
        autoencoder: ae,
        classifier: clf,
        latent_standardization: standardizer,
        metrics,
        autoencoder_seconds,
        round_seconds,
        classifier_seconds,
    })
}

/// model/config.json for a detector trained by `simulate` on `prep`.
pub fn model_config(
    set: &WindowSet,
    prep: &PrepFolder,
    cfg: &SimConfig,
    result: &SimResult,
    seed: u64,
) -> ModelConfig {
    let mode = cfg.mode;
    ModelConfig {
        format: MODEL_FORMAT.to_string(),
        architecture: cfg.network.architecture(set.window, set.channels),
        layout: model::LAYOUT.to_string(),
        mode: mode.as_str().to_string(),
        seed,
        classes: vec!["adl".into(), "fall".into()],
        channels: model::channel_names(),
        scaling: prep.scaling.clone(),
        preprocessing: prep.preprocessing.clone(),
        scaler: prep.scaler.clone(),
        latent_standardization: result.latent_standardization.clone(),
    }
}

/// rounds.csv.
pub fn rounds_csv(records: &[RoundRecord]) -> String {
    let mut s = String::from(
        "round,clients_selected,clients_trained,mean_client_loss,global_val_loss,upload_bytes_per_client\n",
    );
    for r in records {
        s.push_str(&format!(
            "{},{},{},{:.8},{:.8},{}\n",
            r.round,
            r.clients_selected,
            r.clients_trained,
            r.mean_client_loss,
            r.global_val_loss,
            r.upload_bytes_per_client
        ));
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    fn meta(subject: &str, split: Split, label: u8, age: &str, start_row: u32) -> WindowMeta {
        WindowMeta {
            subject: subject.into(),
            age_group: age.into(),
            activity: if label == 1 { "F01" } else { "D01" }.into(),
            trial: "R01".into(),
            start_row,
            label,
            split,
        }
    }

    fn set() -> WindowSet {
        let meta = vec![
            meta("SA01", Split::Labeled, 1, "young", 0),
            meta("SA01", Split::Labeled, 0, "young", 0),
            meta("SA02", Split::DTrain, 0, "young", 0),
            meta("SA02", Split::DTrain, 1, "young", 0),
            meta("SE01", Split::DTrain, 1, "elderly", 0),
            meta("SE02", Split::DTest, 0, "elderly", 0),
            meta("SE02", Split::DTest, 1, "elderly", 0),
        ];
        WindowSet {
            window: 2,
            channels: 1,
            values: vec![0.0; meta.len() * 2],
            meta,
        }
    }

    #[test]
    fn plan_excludes_clients_without_adl_windows() {
        let set = set();
        let extra: BTreeSet<String> = ["SA09".to_string()].into();
        let plan = Plan::new(&set, &extra, AutoencoderWindows::Adl);
        assert_eq!(plan.clients.len(), 1);
        assert_eq!(plan.clients[0].subject, "SA02");
        assert_eq!(plan.clients[0].windows, [2]);
        assert_eq!(plan.excluded, ["SA09", "SE01"]);
        assert_eq!(plan.training_windows(), 1);
        assert_eq!(plan.validation, [5]);
        assert_eq!(plan.labeled, [0, 1]);
        assert_eq!(plan.d_all, [2, 3, 4, 5, 6]);
        assert_eq!(plan.d_test, [5, 6]);
        assert_eq!(plan.counts["d_train_fall"], 2);
        assert_eq!(plan.counts["labeled_adl"], 1);
        assert_eq!(plan.counts.len(), 6);
        // Falls train too when asked: SE01 (fall windows only) becomes a client.
        let all = Plan::new(&set, &extra, AutoencoderWindows::All);
        assert_eq!(all.clients.len(), 2);
        assert_eq!(all.clients[0].windows, [2, 3]);
        assert_eq!(all.excluded, ["SA09"]);
    }

    #[test]
    fn networks_build_the_architectures_they_name() {
        let ours = Network::falltool().architecture(40, 6);
        assert_eq!(ours.l2, 0.0);
        assert_eq!(
            ours,
            Architecture {
                l2: 0.0,
                ..Architecture::paper(40, 6)
            }
        );
        let theirs = Network::authors().architecture(40, 6);
        assert_eq!(theirs.l2, 0.0);
        assert_eq!(theirs.classifier_units, [256, 64]);
        assert_eq!(theirs.encoder_units, [64, 32]);
        let wide = Network {
            lstm_units: 128,
            ..Network::authors()
        };
        assert_eq!(wide.architecture(40, 6).decoder_units, [128]);
    }

    #[test]
    fn evaluation_splits_by_age_group() {
        let set = set();
        let idx = [2, 3, 4, 5, 6];
        let durations = Durations::new();
        let e = evaluate(&set, &idx, &[0, 1, 0, 1, 1], &durations);
        assert_eq!(e.window.windows, 5);
        assert_eq!(e.window.confusion, [[1, 1], [1, 2]]);
        assert_eq!(e.by_age_group["young"].0.windows, 2);
        assert_eq!(e.by_age_group["elderly"].0.confusion, [[0, 1], [1, 1]]);
    }

    #[test]
    fn rounds_csv_has_fixed_decimals() {
        let r = RoundRecord {
            round: 1,
            clients_selected: 3,
            clients_trained: 2,
            clients_dropped: vec!["SA01".into()],
            mean_client_loss: 0.5,
            global_val_loss: 1.0 / 3.0,
            upload_bytes_per_client: 400,
        };
        let csv = rounds_csv(&[r]);
        assert_eq!(csv.lines().nth(1), Some("1,3,2,0.50000000,0.33333333,400"));
    }
}
