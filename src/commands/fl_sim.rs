//! `falltool fl-sim`: the paper's semi-supervised federated fall detector on sisfall-prep output.

use std::path::PathBuf;

use anyhow::{Context, Result, bail};
use indicatif::ProgressBar;
use serde::Serialize;

use super::debounce_args::DebounceArgs;
use super::{FileDoc, Outcome, RunContext};
use crate::fl::metrics::Prf;
use crate::fl::model;
use crate::fl::model::SavedModel;
use crate::fl::sim::{
    self, AutoencoderWindows, Event, MetricsDoc, Mode, Network, Plan, SimConfig, Start,
};
use crate::fl::stream;
use crate::fl::train::{ClassWeight, FlConfig, TrainConfig};
use crate::fl::{PrepFolder, WindowSet};
use crate::io::{RunOutput, progress_bar};

pub const FILES: &[FileDoc] = &[
    FileDoc {
        path: "DATA/windows.parquet (--data)",
        what: "sisfall-prep's windows: subject, age_group, activity, description, trial, \
               start_row, label (1 fall, 0 ADL), split (labeled | d_train | d_test), window \
               (FixedSizeList<f32> of window × 6 values, time-major, min-max scaled).",
    },
    FileDoc {
        path: "DATA/scaler.json, DATA/manifest.json, DATA/trials.csv (--data)",
        what: "The scaler (data_min, data_max, feature_range) and preprocessing parameters, \
               copied into model/config.json; trials.csv gives each trial's duration_s for \
               false alarms per hour.",
    },
    FileDoc {
        path: "OUT/metrics.json (--out)",
        what: "Window-level accuracy, precision, recall, F1 and confusion matrix on D and on \
               D_test, event-level sensitivity per fall trial and false alarms per hour of ADL, \
               the same by age group, the paper's figures, and per-round / per-epoch history.",
    },
    FileDoc {
        path: "OUT/rounds.csv (--out)",
        what: "round, clients_selected, clients_trained, mean_client_loss, global_val_loss \
               (reconstruction MSE on D_test ADL windows), upload_bytes_per_client.",
    },
    FileDoc {
        path: "OUT/model/config.json, OUT/model/autoencoder.safetensors, \
               OUT/model/classifier.safetensors (--out)",
        what: "The detector for pipeline-run: architecture, weight layout, scaler and \
               sisfall-prep's preprocessing chain (manifest details.preprocessing); autoencoder \
               and classifier weights.",
    },
    FileDoc {
        path: "OUT/timing.json (--out)",
        what: "Measured wall times: autoencoder_seconds, round_seconds (one per round or \
               epoch), classifier_seconds. The only output that differs between two runs with \
               the same seed.",
    },
    FileDoc {
        path: "OUT/manifest.json (--out)",
        what: "Tool version, every parameter, input sizes and SHA-256, seed, times, counts.",
    },
];

const AFTER_HELP: &str = "\
Examples:
  falltool fl-sim --data prep/ --out fl-run/                 # the paper's FL protocol, 50 rounds
  falltool fl-sim --data prep/ --out cl-run/ --mode cl       # the CL baseline, 50 epochs
  falltool fl-sim --data prep/ --out smoke/ --quick          # seconds-long smoke run
  falltool fl-sim --data authors-prep/ --out theirs/ --preset authors   # the authors' protocol
  falltool fl-sim --data prep/ --out fl-half/ --client-fraction 0.5 --dropout-rate 0.1";

/// Rows and channels of a window.
type WindowShape = (usize, usize);

/// What a run takes from earlier training (--autoencoder, --evaluate-model).
enum Reuse {
    Nothing,
    /// A saved model folder, what it gives and the window shape it was trained on.
    Saved(PathBuf, Box<Start>, WindowShape),
    /// Bare autoencoder weights of the flags' architecture: a folder of NAME.npy (a Flower
    /// run's global weights) or a safetensors file.
    Weights(PathBuf),
}

impl Reuse {
    /// Where the run starts on `set`'s windows, the reused files recorded in `run`'s manifest.
    fn start(self, cfg: &SimConfig, set: &WindowSet, run: &mut RunOutput) -> Result<Start> {
        match self {
            Reuse::Nothing => Ok(Start::Fresh),
            Reuse::Saved(dir, start, (window, channels)) => {
                if (window, channels) != (set.window, set.channels) {
                    bail!(
                        "{} was trained on windows of {window}×{channels} values; --data has \
                         {}×{}",
                        dir.display(),
                        set.window,
                        set.channels
                    );
                }
                Ok(*start)
            }
            Reuse::Weights(path) => {
                let arch = cfg.network.architecture(set.window, set.channels);
                let weights = model::autoencoder_from_path(&arch, &path).with_context(|| {
                    format!(
                        "--autoencoder {} does not fit the architecture of --lstm-units {} \
                         --latent-units {}",
                        path.display(),
                        cfg.network.lstm_units,
                        cfg.network.latent_units
                    )
                })?;
                for file in model::autoencoder_files(&path, &weights) {
                    run.manifest().add_input(&file)?;
                }
                Ok(Start::Autoencoder(weights))
            }
        }
    }
}

/// A set of network and training settings.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Preset {
    /// The authors' protocol, commit by commit (see --preset).
    Authors,
}

/// Train the paper's semi-supervised fall detector (LSTM autoencoder, federated or central,
/// then a classifier on the frozen encoder) and evaluate it on the users' data D.
///
/// The autoencoder (LSTM 64 → dropout → LSTM 32, the latent layer → dropout → LSTM 64 →
/// dropout → dense 6 per time step; MSE, plus --l2 on the LSTM kernels; Adam 1e-4; batch 256)
/// trains without labels on the ADL windows of D_train. In fl mode every D_train subject is an
/// edge client that trains --local-epochs from the global weights each round, and the server
/// averages the clients' weights by their window counts (FedAvg). The classifier (flattened
/// 40 × 32 latents → dense 512 ReLU → dropout → dense 128 ReLU → dropout → dense 2) is trained
/// on the labelled set L with the encoder frozen, and evaluated on D = D_train ∪ D_test: window
/// metrics with fall as the positive class, with ADL positive (the paper's convention), macro
/// and weighted; and a streaming evaluation that runs every window of each D trial through
/// pipeline-run's debouncer (--k, --n, --threshold, --refractory-s). --preset authors trains
/// the authors' protocol: their HEAD autoencoder with their paper-era classifier.
#[derive(Debug, Clone, clap::Args, Serialize)]
#[command(after_help = AFTER_HELP)]
pub struct Args {
    /// sisfall-prep output folder (windows.parquet, scaler.json, trials.csv, manifest.json).
    #[arg(long, value_name = "DIR")]
    pub data: PathBuf,

    /// Output folder.
    #[arg(long, value_name = "DIR")]
    pub out: PathBuf,

    /// fl: federated autoencoder (FedAvg); cl: centralised baseline.
    #[arg(long, value_enum, default_value_t = Mode::Fl)]
    pub mode: Mode,

    /// authors: the authors' protocol as their code trains it — no L2 (their GradientTape
    /// loops minimise the MSE alone, so the declared l2(0.01) never reaches the gradient), the
    /// Flower App's autoencoder at HEAD (LSTM 64-32-64, batch 256, Adam 1e-4, on ADL windows;
    /// the paper-era commit had LSTM 128, batch 128: --lstm-units 128 --batch-size 128) and
    /// the paper-era classifier 256-64; it differs from the defaults in the classifier only.
    /// Use it on `sisfall-prep --preset authors` or `authors-exact` output. Flags given
    /// explicitly override it.
    #[arg(long, value_enum)]
    pub preset: Option<Preset>,

    /// L2 coefficient on the LSTM input kernels, added to the loss [default: 0]. The authors'
    /// kernels declare l2(0.01) but their training never applies it; 0.01 was falltool's
    /// default before, and costs accuracy (BENCHMARKS.md).
    #[arg(long, value_name = "COEF")]
    pub l2: Option<f64>,

    /// Units of the outer LSTM layers (encoder and decoder) [default: 64].
    #[arg(long, value_name = "N")]
    pub lstm_units: Option<usize>,

    /// Units of the latent LSTM layer [default: 32].
    #[arg(long, value_name = "N")]
    pub latent_units: Option<usize>,

    /// Hidden dense layers of the classifier, comma-separated [default: 512,128; authors:
    /// 256,64].
    #[arg(long, value_name = "N,N", value_delimiter = ',')]
    pub classifier_units: Option<Vec<usize>>,

    /// Which D_train windows train the autoencoder: adl, or all (falls included)
    /// [default: adl].
    #[arg(long, value_enum)]
    pub autoencoder_windows: Option<AutoencoderWindows>,

    /// FL rounds.
    #[arg(long, default_value_t = 50)]
    pub rounds: usize,

    /// CL epochs.
    #[arg(long, default_value_t = 50)]
    pub epochs: usize,

    /// Local epochs each selected client trains per round.
    #[arg(long, default_value_t = 1)]
    pub local_epochs: usize,

    /// Fraction of the clients selected each round (seeded; at least one).
    #[arg(long, default_value_t = 1.0)]
    pub client_fraction: f64,

    /// Probability that a selected client fails a round and sends no update (seeded).
    #[arg(long, default_value_t = 0.0)]
    pub dropout_rate: f64,

    /// FedProx: each client adds μ/2 · ‖w − w_global‖² to its local loss (0: FedAvg, the
    /// paper).
    #[arg(long, default_value_t = 0.0, value_name = "MU")]
    pub proximal_mu: f64,

    /// Autoencoder minibatch size [default: 256].
    #[arg(long)]
    pub batch_size: Option<usize>,

    /// Autoencoder Adam learning rate.
    #[arg(long, default_value_t = 1e-4)]
    pub learning_rate: f64,

    /// Classifier epochs on L.
    #[arg(long, default_value_t = 50)]
    pub classifier_epochs: usize,

    /// Classifier minibatch size.
    #[arg(long, default_value_t = 128)]
    pub classifier_batch_size: usize,

    /// Classifier Adam learning rate.
    #[arg(long, default_value_t = 1e-4)]
    pub classifier_learning_rate: f64,

    /// Seed for initialisation, shuffling, dropout masks and client selection.
    #[arg(long, default_value_t = 42)]
    pub seed: u64,

    /// CPU threads: in fl mode clients of a round train in parallel, one thread each; in cl
    /// mode each batch's rows are split over the threads. Results do not depend on it; more
    /// than the machine's CPUs are capped with a warning.
    #[arg(long, default_value_t = 2)]
    pub threads: usize,

    /// Hold this many subjects of L out of the classifier's training and validate on them each
    /// epoch; the epoch of lowest validation loss is kept (D's metrics for the last epoch are
    /// reported beside). 0: none (the paper).
    #[arg(long, default_value_t = 0, value_name = "N")]
    pub validation_subjects: usize,

    /// With --validation-subjects: stop after this many epochs without improvement.
    #[arg(long, value_name = "EPOCHS", requires = "validation_subjects")]
    pub patience: Option<usize>,

    /// Class weights of the classifier's loss: none (the paper) or balanced (n / (2 n_c)).
    #[arg(long, value_enum, default_value_t = ClassWeight::None)]
    pub class_weight: ClassWeight,

    /// Standardise the latents (per feature, fitted on the classifier's training latents)
    /// before the classifier; saved in model/config.json and applied by pipeline-run.
    #[arg(long)]
    pub standardize_latents: bool,

    /// Take this autoencoder instead of training one; train the classifier on it. PATH is an
    /// earlier run's model folder (or fl-sim output folder), whose architecture (LSTM sizes,
    /// L2) and mode are the folder's; or bare weights of the architecture the flags describe:
    /// a folder of NAME.npy files (a Flower run's global weights) or a safetensors file.
    #[arg(long, value_name = "PATH", conflicts_with = "evaluate_model")]
    pub autoencoder: Option<PathBuf>,

    /// Train nothing: evaluate an earlier run's whole model (autoencoder and classifier) on
    /// --data, streaming evaluation included.
    #[arg(long, value_name = "DIR", conflicts_with_all = ["lstm_units", "latent_units", "l2", "classifier_units"])]
    pub evaluate_model: Option<PathBuf>,

    /// The streaming evaluation's debouncer (pipeline-run's flags and defaults).
    #[command(flatten)]
    #[serde(flatten)]
    pub debounce: DebounceArgs,

    /// Smoke configuration: 2 rounds / epochs and 2 classifier epochs.
    #[arg(long)]
    pub quick: bool,

    /// Replace an existing --out folder.
    #[arg(long)]
    pub force: bool,
}

impl Args {
    /// The run --quick asks for (what the manifest records), checked.
    fn resolved(mut self) -> Result<Self> {
        if self.quick {
            self.rounds = self.rounds.min(2);
            self.epochs = self.epochs.min(2);
            self.classifier_epochs = self.classifier_epochs.min(2);
        }
        if !(0.0..=1.0).contains(&self.client_fraction) || self.client_fraction == 0.0 {
            bail!(
                "--client-fraction {} must be in (0, 1]",
                self.client_fraction
            );
        }
        if !(self.proximal_mu.is_finite() && self.proximal_mu >= 0.0) {
            bail!(
                "--proximal-mu {} must be a finite number ≥ 0",
                self.proximal_mu
            );
        }
        for (flag, rate) in [
            ("--learning-rate", self.learning_rate),
            ("--classifier-learning-rate", self.classifier_learning_rate),
        ] {
            if !(rate.is_finite() && rate > 0.0) {
                bail!("{flag} {rate} must be a finite number > 0");
            }
        }
        for (flag, n) in [
            ("--rounds", self.rounds),
            ("--epochs", self.epochs),
            ("--local-epochs", self.local_epochs),
        ] {
            if n == 0 {
                bail!("{flag} must be at least 1");
            }
        }
        if !(0.0..1.0).contains(&self.dropout_rate) {
            bail!("--dropout-rate {} must be in [0, 1)", self.dropout_rate);
        }
        let defaults = match self.preset {
            Some(Preset::Authors) => Network::authors(),
            None => Network::falltool(),
        };
        self.l2.get_or_insert(defaults.l2);
        self.lstm_units.get_or_insert(defaults.lstm_units);
        self.latent_units.get_or_insert(defaults.latent_units);
        self.classifier_units
            .get_or_insert(defaults.classifier_units);
        self.batch_size.get_or_insert(256);
        self.autoencoder_windows
            .get_or_insert(AutoencoderWindows::Adl);
        let l2 = self.l2.unwrap_or_default();
        if !(l2.is_finite() && l2 >= 0.0) {
            bail!("--l2 {l2} must be a finite number ≥ 0");
        }
        let units = [self.lstm_units, self.latent_units, self.batch_size];
        if units.contains(&Some(0)) || self.classifier_batch_size == 0 || self.threads == 0 {
            bail!(
                "--lstm-units, --latent-units, --batch-size, --classifier-batch-size and --threads \
                 must be positive"
            );
        }
        if self
            .classifier_units
            .as_ref()
            .is_some_and(|u| u.contains(&0))
        {
            bail!("--classifier-units must all be positive");
        }
        Ok(self)
    }

    /// What --autoencoder or --evaluate-model reuse; a saved model's mode and networks
    /// replace the flags'.
    fn reusing(mut self) -> Result<(Self, Reuse)> {
        let Some(path) = self.evaluate_model.clone().or(self.autoencoder.clone()) else {
            return Ok((self, Reuse::Nothing));
        };
        if self.evaluate_model.is_none() && SavedModel::folder(&path).is_none() {
            return Ok((self, Reuse::Weights(path)));
        }
        if self.lstm_units.is_some() || self.latent_units.is_some() || self.l2.is_some() {
            bail!(
                "{} is a model folder: its architecture is the folder's (--lstm-units, \
                 --latent-units and --l2 describe bare autoencoder weights only)",
                path.display()
            );
        }
        let saved = SavedModel::load(&path)?;
        let arch = &saved.config.architecture;
        let shape = (arch.window, arch.channels);
        self.mode = match saved.config.mode.as_str() {
            "cl" => Mode::Cl,
            _ => Mode::Fl,
        };
        self.lstm_units = arch.encoder_units.first().copied();
        self.latent_units = Some(arch.latent_units());
        self.l2 = Some(arch.l2);
        if self.evaluate_model.is_some() {
            self.classifier_units = Some(arch.classifier_units.clone());
            let start = Start::Model {
                autoencoder: saved.autoencoder,
                classifier: saved.classifier,
                standardizer: saved.config.latent_standardization,
            };
            return Ok((self, Reuse::Saved(path, Box::new(start), shape)));
        }
        let start = Box::new(Start::Autoencoder(saved.autoencoder));
        Ok((self, Reuse::Saved(path, start, shape)))
    }

    /// The networks the resolved flags ask for.
    fn network(&self) -> Network {
        let d = Network::falltool();
        Network {
            lstm_units: self.lstm_units.unwrap_or(d.lstm_units),
            latent_units: self.latent_units.unwrap_or(d.latent_units),
            l2: self.l2.unwrap_or(d.l2),
            classifier_units: self.classifier_units.clone().unwrap_or(d.classifier_units),
        }
    }

    /// The run's configuration; it starts fresh until [`Reuse::start`] says otherwise.
    fn sim_config(&self) -> Result<SimConfig> {
        let debounce = self.debounce.config()?;
        Ok(SimConfig {
            mode: self.mode,
            network: self.network(),
            start: Start::Fresh,
            validation_subjects: self.validation_subjects,
            standardize_latents: self.standardize_latents,
            debounce,
            rounds: self.rounds,
            epochs: self.epochs,
            fl: FlConfig {
                rounds: self.rounds,
                local_epochs: self.local_epochs,
                client_fraction: self.client_fraction,
                dropout_rate: self.dropout_rate,
                proximal_mu: self.proximal_mu,
            },
            train: TrainConfig {
                batch_size: self.batch_size.unwrap_or(256),
                learning_rate: self.learning_rate,
                classifier_batch_size: self.classifier_batch_size,
                classifier_learning_rate: self.classifier_learning_rate,
                classifier_epochs: self.classifier_epochs,
                seed: self.seed,
                threads: self.threads,
                class_weight: self.class_weight,
                patience: self.patience,
            },
            threads: self.threads,
        })
    }
}

/// Shows a run's progress: one bar per phase, and a line per round / epoch.
fn progress(ctx: &RunContext, mode: Mode) -> impl FnMut(Event<'_>) + Send + '_ {
    let mut bar: Option<ProgressBar> = None;
    move |event| match event {
        Event::AutoencoderStarted { steps } => {
            let unit = if mode == Mode::Fl { "rounds" } else { "epochs" };
            bar = Some(progress_bar(steps as u64, unit, ctx.quiet));
        }
        Event::ClassifierStarted { epochs } => {
            bar = Some(progress_bar(epochs as u64, "classifier", ctx.quiet));
        }
        Event::AutoencoderDone | Event::ClassifierDone => {
            if let Some(b) = bar.take() {
                b.finish_and_clear();
            }
        }
        Event::Step {
            record: r,
            elapsed_s,
        } => {
            let line = match mode {
                Mode::Fl => format!(
                    "round {:>3}: {} clients, loss {:.6}, D_test reconstruction {:.6} ({:.1} s)",
                    r.round, r.clients_trained, r.mean_client_loss, r.global_val_loss, elapsed_s
                ),
                Mode::Cl => format!(
                    "epoch {:>3}: loss {:.6}, D_test reconstruction {:.6} ({:.1} s)",
                    r.round, r.mean_client_loss, r.global_val_loss, elapsed_s
                ),
            };
            if let Some(b) = &bar {
                b.inc(1);
                b.suspend(|| ctx.info(line));
            }
        }
        Event::ClassifierEpoch(e) => {
            if let Some(b) = &bar {
                b.inc(1);
                b.suspend(|| {
                    ctx.info(format!(
                        "classifier epoch {:>3}: loss {:.6}, accuracy {:.4}",
                        e.epoch, e.loss, e.accuracy
                    ))
                });
            }
        }
    }
}

/// Refuses data fl-sim cannot train on, and warns about what it will work around.
fn check_data(args: &Args, prep: &PrepFolder, plan: &Plan, ctx: &RunContext) -> Result<()> {
    let set = &prep.set;
    if args.preset == Some(Preset::Authors) && prep.split.as_deref() != Some("authors") {
        ctx.warn(format!(
            "--preset authors on data split {:?}: the authors' protocol also needs their split \
             (sisfall-prep --preset authors)",
            prep.split.as_deref().unwrap_or("unknown")
        ));
    }
    for s in &plan.excluded {
        ctx.warn(format!(
            "client {s} has no ADL training windows in D_train and is excluded"
        ));
    }
    let windows_path = args.data.join("windows.parquet");
    if plan.clients.is_empty() {
        bail!(
            "{}: no D_train subject has ADL windows to train the autoencoder on ({} excluded)",
            windows_path.display(),
            plan.excluded.len()
        );
    }
    if plan.labeled.is_empty() {
        bail!(
            "{}: the labelled set L (split \"labeled\") has no windows",
            windows_path.display()
        );
    }
    if args.patience == Some(0) {
        bail!("--patience must be at least 1 epoch");
    }
    let l_subjects: std::collections::BTreeSet<&str> = plan
        .labeled
        .iter()
        .map(|&i| set.meta[i].subject.as_str())
        .collect();
    if args.validation_subjects >= l_subjects.len().max(1) && args.validation_subjects > 0 {
        bail!(
            "--validation-subjects {} leaves no subject of L's {} to train the classifier",
            args.validation_subjects,
            l_subjects.len()
        );
    }
    if let Some(a) = &prep.fall_trials
        && (a.window, a.channels) != (set.window, set.channels)
    {
        bail!(
            "{}: windows of {}×{} values, windows.parquet has {}×{}",
            args.data.join("fall_trials.parquet").display(),
            a.window,
            a.channels,
            set.window,
            set.channels
        );
    }
    if prep.fall_trials.is_none() {
        ctx.warn(format!(
            "{} has no fall_trials.parquet (sisfall-prep before streaming evaluation): no \
             streaming evaluation",
            args.data.display()
        ));
    }
    Ok(())
}

pub fn run(mut args: Args, ctx: &RunContext) -> Result<Outcome> {
    args.threads = ctx.worker_threads("--threads", args.threads);
    let (args, reuse) = args.reusing()?;
    let args = args.resolved()?;
    let mut cfg = args.sim_config()?;
    let mut run = RunOutput::create(&args.out, args.force, "fl-sim", &args, Some(args.seed))?;
    for file in PrepFolder::files(&args.data)? {
        run.manifest().add_input(&file)?;
    }
    let fall_trials = args.data.join("fall_trials.parquet");
    if fall_trials.is_file() {
        run.manifest().add_input(&fall_trials)?;
    }
    for reused in [&args.autoencoder, &args.evaluate_model]
        .into_iter()
        .flatten()
    {
        run.detail("reused_model", reused.display().to_string());
    }
    let prep = PrepFolder::read(&args.data)?;
    let set = &prep.set;
    let training = args.autoencoder_windows.unwrap_or(AutoencoderWindows::Adl);
    let plan = Plan::new(set, &prep.d_train_subjects, training);
    check_data(&args, &prep, &plan, ctx)?;
    cfg.start = reuse.start(&cfg, set, &mut run)?;
    ctx.info(format!(
        "fl-sim {}: {} clients, {} D_train ADL windows, {} L windows, {} D windows",
        args.mode.as_str(),
        plan.clients.len(),
        plan.training_windows(),
        plan.labeled.len(),
        plan.d_all.len()
    ));
    let result = sim::simulate(&prep, &plan, &cfg, progress(ctx, args.mode))?;

    let doc = &result.metrics;
    let config = sim::model_config(set, &prep, &cfg, &result, args.seed);
    run.write_json("metrics.json", doc)?;
    run.write("rounds.csv", sim::rounds_csv(&doc.rounds).as_bytes())?;
    if let Some(streaming) = &doc.d.streaming {
        let events = stream::events_csv(&streaming.trials).context("cannot write events.csv")?;
        run.write("events.csv", &events)?;
    }
    run.write_json("model/config.json", &config)?;
    let autoencoder = model::to_safetensors(&result.autoencoder)?;
    run.write("model/autoencoder.safetensors", &autoencoder)?;
    let classifier = model::to_safetensors(&result.classifier)?;
    run.write("model/classifier.safetensors", &classifier)?;
    run.detail("windows", &plan.counts);
    run.detail("clients", plan.clients.len());
    run.detail("excluded_clients", &plan.excluded);
    run.detail("windows_with_description", prep.descriptions);
    run.write_json(
        "timing.json",
        &serde_json::json!({
            "autoencoder_seconds": result.autoencoder_seconds,
            "round_seconds": result.round_seconds,
            "classifier_seconds": result.classifier_seconds,
            "threads": args.threads,
        }),
    )?;
    let dir = run.commit()?;
    ctx.info(format!("wrote {}", dir.display()));
    ctx.print_summary(doc, &summary_table(doc, &config.mode))?;
    Ok(Outcome::Success)
}

fn summary_table(doc: &MetricsDoc, mode: &str) -> String {
    use std::fmt::Write;
    let w = &doc.d.window;
    let p = &doc.paper_percent;
    let mut t = String::new();
    let _ = writeln!(
        t,
        "fl-sim ({mode}), evaluated on D ({} windows); the paper's precision/recall/F1 are \
         ADL-positive binary:",
        w.windows
    );
    let _ = writeln!(
        t,
        "  {:<10} {:>7} {:>7} {:>7} {:>8} {:>8}",
        "metric %", "fall+", "ADL+", "macro", "weighted", "paper"
    );
    let _ = writeln!(
        t,
        "  {:<10} {:>7.2} {:>7} {:>7} {:>8} {:>8.2}",
        "accuracy",
        w.accuracy * 100.0,
        "",
        "",
        "",
        p.accuracy
    );
    for (name, pick, paper) in [
        (
            "precision",
            (|x: &Prf| x.precision) as fn(&Prf) -> f64,
            p.precision,
        ),
        ("recall", |x: &Prf| x.recall, p.recall),
        ("f1", |x: &Prf| x.f1, p.f1),
    ] {
        let _ = writeln!(
            t,
            "  {name:<10} {:>7.2} {:>7.2} {:>7.2} {:>8.2} {paper:>8.2}",
            pick(&w.fall_positive) * 100.0,
            pick(&w.adl_positive) * 100.0,
            pick(&w.macro_avg) * 100.0,
            pick(&w.weighted) * 100.0,
        );
    }
    let _ = writeln!(
        t,
        "  confusion [[tn, fp], [fn, tp]] = {:?}\n  kept windows: fall trials with a positive window {}/{}; {:.2} false alarms per hour of ADL",
        w.confusion,
        doc.d.events.fall_trials_detected,
        doc.d.events.fall_trials,
        doc.d.events.false_alarms_per_hour
    );
    if let Some(st) = &doc.d.streaming {
        let (o, d) = (&st.overall, &st.settings.debounce);
        let _ = writeln!(
            t,
            "  streaming (every window, {} of {} ≥ {}, {} s refractory): falls detected {}/{} \
             ({:.2} %), median {:.2} s after impact; {:.2} false alarms per hour of ADL",
            d.k,
            d.n,
            d.threshold,
            d.refractory_s,
            o.fall_trials_detected,
            o.fall_trials,
            o.sensitivity * 100.0,
            o.latency_s.median,
            o.false_alarms_per_hour
        );
    }
    if let Some(sel) = &doc.classifier_selection {
        let _ = writeln!(
            t,
            "  classifier: best epoch {} of {} on {} validation subjects; last epoch would give \
             accuracy {:.2} %",
            sel.best_epoch,
            sel.trained_epochs,
            sel.validation_subjects.len(),
            sel.d_last_epoch.accuracy * 100.0
        );
    }
    t
}
