//! `falltool fl-sim`: the paper's semi-supervised federated fall detector on sisfall-prep output.

use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};

use anyhow::{Context, Result, bail};
use serde::Serialize;

use super::{FileDoc, Outcome, RunContext};
use crate::fl::metrics::{self, EventMetrics, WindowEvent, WindowMetrics};
use crate::fl::model::{self, MODEL_FORMAT, MinMaxScaler, ModelConfig};
use crate::fl::train::{self, Client, FlConfig, RoundRecord, TrainConfig};
use crate::fl::{Architecture, Split, WindowMeta, WindowSet};
use crate::io::{Manifest, OutputDir, progress_bar};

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
        path: "OUT/manifest.json (--out)",
        what: "Tool version, every parameter, input sizes and SHA-256, seed, times, counts.",
    },
];

const AFTER_HELP: &str = "\
Examples:
  falltool fl-sim --data prep/ --out fl-run/                 # the paper's FL protocol, 50 rounds
  falltool fl-sim --data prep/ --out cl-run/ --mode cl       # the CL baseline, 50 epochs
  falltool fl-sim --data prep/ --out smoke/ --quick          # seconds-long smoke run
  falltool fl-sim --data prep/ --out fl-half/ --client-fraction 0.5 --dropout-rate 0.1";

#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Mode {
    /// One simulated edge client per D_train subject, FedAvg each round.
    Fl,
    /// The same autoencoder trained centrally on all of D_train.
    Cl,
}

/// Train the paper's semi-supervised fall detector (LSTM autoencoder, federated or central,
/// then a classifier on the frozen encoder) and evaluate it on the users' data D.
///
/// The autoencoder (LSTM 64 → dropout → LSTM 32, the latent layer → dropout → LSTM 64 →
/// dropout → dense 6 per time step; MSE + L2 0.01 on the LSTM kernels; Adam 1e-4; batch 256)
/// trains without labels on the ADL windows of D_train. In fl mode every D_train subject is an
/// edge client that trains --local-epochs from the global weights each round, and the server
/// averages the clients' weights by their window counts (FedAvg). The classifier (flattened
/// 40 × 32 latents → dense 512 ReLU → dropout → dense 128 ReLU → dropout → dense 2) is trained
/// on the labelled set L with the encoder frozen, and evaluated on D = D_train ∪ D_test.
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

    /// Autoencoder minibatch size.
    #[arg(long, default_value_t = 256)]
    pub batch_size: usize,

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
    /// mode each batch's rows are split over the threads. Results do not depend on it.
    #[arg(long, default_value_t = 2)]
    pub threads: usize,

    /// Smoke configuration: 2 rounds / epochs and 2 classifier epochs.
    #[arg(long)]
    pub quick: bool,

    /// Replace an existing --out folder.
    #[arg(long)]
    pub force: bool,
}

/// The paper's Table of SF2D results (percent).
#[derive(Debug, Clone, Serialize)]
struct PaperFigures {
    accuracy: f64,
    precision: f64,
    recall: f64,
    f1: f64,
}

fn paper_figures(mode: Mode) -> PaperFigures {
    match mode {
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

#[derive(Debug, Clone, Serialize)]
struct Evaluation {
    window: WindowMetrics,
    events: EventMetrics,
    by_age_group: BTreeMap<String, (WindowMetrics, EventMetrics)>,
}

#[derive(Debug, Clone, Serialize)]
struct MetricsDoc {
    mode: Mode,
    seed: u64,
    windows: BTreeMap<String, usize>,
    clients: Vec<ClientInfo>,
    excluded_clients: Vec<String>,
    paper_percent: PaperFigures,
    /// The paper's evaluation set D = D_train ∪ D_test (users whose labels were never used).
    d: Evaluation,
    d_test: Evaluation,
    labeled_set_fit: WindowMetrics,
    rounds: Vec<RoundRecord>,
    classifier_epochs: Vec<train::EpochRecord>,
}

#[derive(Debug, Clone, Serialize)]
struct ClientInfo {
    subject: String,
    windows: usize,
}

/// What sisfall-prep wrote besides the windows.
struct PrepFolder {
    set: WindowSet,
    descriptions: usize,
    scaling: MinMaxScaler,
    scaler: serde_json::Value,
    preprocessing: serde_json::Value,
    durations: Durations,
    d_train_subjects: BTreeSet<String>,
}

fn read_json(path: &Path) -> Result<serde_json::Value> {
    let text =
        std::fs::read_to_string(path).with_context(|| format!("cannot read {}", path.display()))?;
    serde_json::from_str(&text).with_context(|| format!("{} is not valid JSON", path.display()))
}

fn read_scaler(path: &Path) -> Result<(MinMaxScaler, serde_json::Value)> {
    let v = read_json(path)?;
    let nums = |key: &str| -> Result<Vec<f64>> {
        v.get(key)
            .and_then(|x| x.as_array())
            .with_context(|| {
                format!(
                    "{}: missing field {key:?} (an array of numbers)",
                    path.display()
                )
            })?
            .iter()
            .map(|x| {
                x.as_f64().with_context(|| {
                    format!("{}: field {key:?} holds a non-number", path.display())
                })
            })
            .collect()
    };
    let (data_min, data_max, range) =
        (nums("data_min")?, nums("data_max")?, nums("feature_range")?);
    if data_min.len() != 6 || data_max.len() != 6 || range.len() != 2 {
        bail!(
            "{}: data_min and data_max need 6 values and feature_range 2",
            path.display()
        );
    }
    Ok((
        MinMaxScaler::from_range(data_min, data_max, (range[0], range[1])),
        v,
    ))
}

/// The window length the prep manifest declares, if it names one.
fn declared_window(preprocessing: &serde_json::Value) -> Option<usize> {
    let params = preprocessing.get("parameters").unwrap_or(preprocessing);
    ["window", "window_size", "window_rows"]
        .iter()
        .find_map(|k| params.get(*k).and_then(|v| v.as_u64()))
        .map(|w| w as usize)
}

fn read_windows(path: &Path, declared: Option<usize>) -> Result<(WindowSet, usize)> {
    use polars::prelude::*;
    let file =
        std::fs::File::open(path).with_context(|| format!("cannot open {}", path.display()))?;
    let df = ParquetReader::new(file)
        .finish()
        .map_err(|e| anyhow::anyhow!("{} is not a readable Parquet file: {e}", path.display()))?;
    let col = |name: &str| {
        df.column(name)
            .map_err(|_| anyhow::anyhow!("{}: missing column {name:?}", path.display()))
    };
    let strings = |name: &str| -> Result<Vec<String>> {
        let c = col(name)?;
        let s = c.str().map_err(|_| {
            anyhow::anyhow!(
                "{}: column {name:?} is {}, expected strings",
                path.display(),
                c.dtype()
            )
        })?;
        s.iter()
            .enumerate()
            .map(|(i, v)| {
                v.map(str::to_string).with_context(|| {
                    format!("{}: column {name:?} is null in row {i}", path.display())
                })
            })
            .collect()
    };
    let ints = |name: &str| -> Result<Vec<i64>> {
        let c = col(name)?;
        let cast = c.cast(&DataType::Int64).map_err(|_| {
            anyhow::anyhow!(
                "{}: column {name:?} is {}, expected integers",
                path.display(),
                c.dtype()
            )
        })?;
        let ca = cast
            .i64()
            .map_err(|e| anyhow::anyhow!("{}: column {name:?}: {e}", path.display()))?;
        ca.iter()
            .enumerate()
            .map(|(i, v)| {
                v.with_context(|| format!("{}: column {name:?} is null in row {i}", path.display()))
            })
            .collect()
    };
    let subject = strings("subject")?;
    let age_group = strings("age_group")?;
    let activity = strings("activity")?;
    let description = strings("description")?;
    let trial = strings("trial")?;
    let split = strings("split")?;
    let start_row = ints("start_row")?;
    let label = ints("label")?;
    let wcol = col("window")?;
    let arr = wcol.array().map_err(|_| {
        anyhow::anyhow!(
            "{}: column \"window\" is {}, expected FixedSizeList<f32>",
            path.display(),
            wcol.dtype()
        )
    })?;
    let width = arr.width();
    if width == 0 || !width.is_multiple_of(6) {
        bail!(
            "{}: column \"window\" has {width} values per row, not a multiple of 6 channels",
            path.display()
        );
    }
    let window = width / 6;
    if let Some(d) = declared
        && d != window
    {
        bail!(
            "{}: column \"window\" holds windows of {window} rows, but the prep manifest declares {d}",
            path.display()
        );
    }
    if arr.null_count() > 0 {
        bail!("{}: column \"window\" has null rows", path.display());
    }
    let inner = arr.get_inner().cast(&DataType::Float32).map_err(|_| {
        anyhow::anyhow!("{}: column \"window\" does not hold floats", path.display())
    })?;
    let values: Vec<f32> = inner
        .f32()
        .map_err(|e| anyhow::anyhow!("{}: column \"window\": {e}", path.display()))?
        .iter()
        .enumerate()
        .map(|(k, v)| {
            v.filter(|x| x.is_finite()).with_context(|| {
                format!(
                    "{}: column \"window\" row {}: null or non-finite value",
                    path.display(),
                    k / width
                )
            })
        })
        .collect::<Result<_>>()?;
    let mut meta = Vec::with_capacity(subject.len());
    for i in 0..subject.len() {
        let sp = Split::parse(&split[i]).with_context(|| {
            format!(
                "{}: row {i}: split {:?} is not labeled, d_train or d_test",
                path.display(),
                split[i]
            )
        })?;
        let lb = match label[i] {
            0 => 0u8,
            1 => 1u8,
            v => bail!(
                "{}: row {i}: label {v} is not 0 (ADL) or 1 (fall)",
                path.display()
            ),
        };
        let sr = u32::try_from(start_row[i]).with_context(|| {
            format!(
                "{}: row {i}: start_row {} out of range",
                path.display(),
                start_row[i]
            )
        })?;
        meta.push(WindowMeta {
            subject: subject[i].clone(),
            age_group: age_group[i].clone(),
            activity: activity[i].clone(),
            trial: trial[i].clone(),
            start_row: sr,
            label: lb,
            split: sp,
        });
    }
    let described = description.iter().filter(|d| !d.is_empty()).count();
    Ok((
        WindowSet {
            window,
            channels: 6,
            meta,
            values,
        },
        described,
    ))
}

/// Recording length in seconds per (subject, activity, trial).
type Durations = BTreeMap<(String, String, String), f64>;

fn read_trials(path: &Path) -> Result<(Durations, BTreeSet<String>)> {
    let mut reader =
        csv::Reader::from_path(path).with_context(|| format!("cannot read {}", path.display()))?;
    let headers = reader
        .headers()
        .with_context(|| format!("{}: no header", path.display()))?
        .clone();
    let idx = |name: &str| {
        headers
            .iter()
            .position(|h| h == name)
            .with_context(|| format!("{}: missing column {name:?}", path.display()))
    };
    let (s, a, t, sp, d) = (
        idx("subject")?,
        idx("activity")?,
        idx("trial")?,
        idx("split")?,
        idx("duration_s")?,
    );
    let mut durations = BTreeMap::new();
    let mut d_train = BTreeSet::new();
    for (line, rec) in reader.records().enumerate() {
        let rec = rec.with_context(|| format!("{}: line {}", path.display(), line + 2))?;
        let field = |k: usize| rec.get(k).unwrap_or("");
        let dur: f64 = field(d).parse().with_context(|| {
            format!(
                "{}: line {}: duration_s {:?} is not a number",
                path.display(),
                line + 2,
                field(d)
            )
        })?;
        durations.insert(
            (
                field(s).to_string(),
                field(a).to_string(),
                field(t).to_string(),
            ),
            dur,
        );
        if field(sp) == "d_train" {
            d_train.insert(field(s).to_string());
        }
    }
    Ok((durations, d_train))
}

fn read_prep(dir: &Path, manifest: &mut Manifest) -> Result<PrepFolder> {
    let (windows_p, scaler_p, manifest_p, trials_p) = (
        dir.join("windows.parquet"),
        dir.join("scaler.json"),
        dir.join("manifest.json"),
        dir.join("trials.csv"),
    );
    for p in [&windows_p, &scaler_p, &manifest_p, &trials_p] {
        if !p.is_file() {
            bail!(
                "{} is missing (is {} a sisfall-prep output folder?)",
                p.display(),
                dir.display()
            );
        }
        manifest.add_input(p)?;
    }
    let prep_manifest = read_json(&manifest_p)?;
    // The effective chain (imu::Preprocessing) that sisfall-prep recorded, which pipeline-run
    // applies to a live stream; older manifests only have the flags.
    let preprocessing = prep_manifest
        .pointer("/details/preprocessing")
        .or_else(|| prep_manifest.get("parameters"))
        .cloned()
        .unwrap_or(prep_manifest.clone());
    let (scaling, scaler) = read_scaler(&scaler_p)?;
    let (set, descriptions) = read_windows(&windows_p, declared_window(&prep_manifest))?;
    let (durations, d_train_subjects) = read_trials(&trials_p)?;
    Ok(PrepFolder {
        set,
        descriptions,
        scaling,
        scaler,
        preprocessing,
        durations,
        d_train_subjects,
    })
}

fn evaluate(set: &WindowSet, idx: &[usize], predicted: &[u8], durations: &Durations) -> Evaluation {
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
    }
}

fn rounds_csv(records: &[RoundRecord]) -> String {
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

/// Training frees and re-allocates the same multi-megabyte tensors every batch (candle allocates
/// each op's result afresh). glibc serves such sizes with mmap and trims the heap top on free, so
/// every reuse page-faults the memory in again; keeping freed memory in the process avoids that.
fn keep_freed_memory() {
    #[cfg(all(target_os = "linux", target_env = "gnu"))]
    // SAFETY: mallopt only changes allocator parameters; called before any worker thread starts.
    unsafe {
        libc::mallopt(libc::M_MMAP_THRESHOLD, 32 << 20);
        libc::mallopt(libc::M_TRIM_THRESHOLD, 1 << 30);
    }
}

pub fn run(mut args: Args, ctx: &RunContext) -> Result<Outcome> {
    if args.quick {
        args.rounds = args.rounds.min(2);
        args.epochs = args.epochs.min(2);
        args.classifier_epochs = args.classifier_epochs.min(2);
    }
    if !(0.0..=1.0).contains(&args.client_fraction) || args.client_fraction == 0.0 {
        bail!(
            "--client-fraction {} must be in (0, 1]",
            args.client_fraction
        );
    }
    if !(0.0..1.0).contains(&args.dropout_rate) {
        bail!("--dropout-rate {} must be in [0, 1)", args.dropout_rate);
    }
    if args.batch_size == 0 || args.classifier_batch_size == 0 || args.threads == 0 {
        bail!("--batch-size, --classifier-batch-size and --threads must be positive");
    }
    let threads = args.threads;
    // candle's own matmuls (the dense layers) read RAYON_NUM_THREADS on every call; at these
    // sizes a second thread costs them more than it gains (measured), so they run on one, and
    // the threads go to the LSTM layers' batch rows (cl) or to the clients of a round (fl).
    // SAFETY: single-threaded at this point (no pool or worker has been started yet).
    unsafe { std::env::set_var("RAYON_NUM_THREADS", "1") };
    keep_freed_memory();
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .context("cannot start the worker threads")?;

    let output = OutputDir::create(&args.out, args.force)?;
    let mut manifest = Manifest::start("fl-sim", &args, Some(args.seed));
    let prep = read_prep(&args.data, &mut manifest)?;
    let set = &prep.set;
    let arch = Architecture::paper(set.window, set.channels);

    // Clients: every D_train subject; one with no ADL windows cannot train and is excluded.
    let mut subjects: BTreeSet<String> = prep.d_train_subjects.clone();
    subjects.extend(
        set.meta
            .iter()
            .filter(|m| m.split == Split::DTrain)
            .map(|m| m.subject.clone()),
    );
    let mut clients = Vec::new();
    let mut excluded = Vec::new();
    for s in &subjects {
        let w = set.select(|m| m.split == Split::DTrain && m.label == 0 && &m.subject == s);
        if w.is_empty() {
            ctx.warn(format!(
                "client {s} has no ADL training windows in D_train and is excluded"
            ));
            excluded.push(s.clone());
        } else {
            clients.push(Client {
                subject: s.clone(),
                windows: w,
            });
        }
    }
    if clients.is_empty() {
        bail!(
            "{}: no D_train subject has ADL windows to train the autoencoder on ({} excluded)",
            args.data.join("windows.parquet").display(),
            excluded.len()
        );
    }
    let validation = set.select(|m| m.split == Split::DTest && m.label == 0);
    let labeled = set.select(|m| m.split == Split::Labeled);
    let d_all = set.select(|m| m.split != Split::Labeled);
    let d_test = set.select(|m| m.split == Split::DTest);
    if labeled.is_empty() {
        bail!(
            "{}: the labelled set L (split \"labeled\") has no windows",
            args.data.join("windows.parquet").display()
        );
    }
    let mut counts = BTreeMap::new();
    for s in [Split::Labeled, Split::DTrain, Split::DTest] {
        for (lb, name) in [(0u8, "adl"), (1u8, "fall")] {
            counts.insert(
                format!("{}_{name}", s.as_str()),
                set.meta
                    .iter()
                    .filter(|m| m.split == s && m.label == lb)
                    .count(),
            );
        }
    }
    ctx.info(format!(
        "fl-sim {}: {} clients, {} D_train ADL windows, {} L windows, {} D windows",
        match args.mode {
            Mode::Fl => "fl",
            Mode::Cl => "cl",
        },
        clients.len(),
        clients.iter().map(|c| c.windows.len()).sum::<usize>(),
        labeled.len(),
        d_all.len()
    ));

    let tc = TrainConfig {
        batch_size: args.batch_size,
        learning_rate: args.learning_rate,
        classifier_batch_size: args.classifier_batch_size,
        classifier_learning_rate: args.classifier_learning_rate,
        classifier_epochs: args.classifier_epochs,
        seed: args.seed,
        threads: match args.mode {
            Mode::Fl => 1,
            Mode::Cl => threads,
        },
    };
    let started = std::time::Instant::now();
    // Wall time of each round / epoch (training plus the D_test validation pass): manifest only.
    let mut round_seconds: Vec<f64> = Vec::new();
    let mut lap = std::time::Instant::now();
    let mut tick = || {
        round_seconds.push(lap.elapsed().as_secs_f64());
        lap = std::time::Instant::now();
    };
    let (ae, rounds) = match args.mode {
        Mode::Fl => {
            let fl = FlConfig {
                rounds: args.rounds,
                local_epochs: args.local_epochs,
                client_fraction: args.client_fraction,
                dropout_rate: args.dropout_rate,
            };
            let bar = progress_bar(args.rounds as u64, "rounds", ctx.quiet);
            let r = train::run_fl(&arch, &tc, &fl, set, &clients, &validation, &pool, |r| {
                tick();
                bar.inc(1);
                bar.suspend(|| {
                    ctx.info(format!(
                        "round {:>3}: {} clients, loss {:.6}, D_test reconstruction {:.6} ({:.1} s)",
                        r.round, r.clients_trained, r.mean_client_loss, r.global_val_loss, started.elapsed().as_secs_f64()
                    ))
                });
            })?;
            bar.finish_and_clear();
            r
        }
        Mode::Cl => {
            let windows: Vec<usize> = clients
                .iter()
                .flat_map(|c| c.windows.iter().copied())
                .collect();
            let bar = progress_bar(args.epochs as u64, "epochs", ctx.quiet);
            let r = pool.install(|| {
                train::run_cl(&arch, &tc, args.epochs, set, &windows, &validation, |r| {
                    tick();
                    bar.inc(1);
                    bar.suspend(|| {
                        ctx.info(format!(
                            "epoch {:>3}: loss {:.6}, D_test reconstruction {:.6} ({:.1} s)",
                            r.round,
                            r.mean_client_loss,
                            r.global_val_loss,
                            started.elapsed().as_secs_f64()
                        ))
                    });
                })
            })?;
            bar.finish_and_clear();
            r
        }
    };
    let autoencoder_seconds = started.elapsed().as_secs_f64();

    let started_clf = std::time::Instant::now();
    let (l_latents, d_latents) = pool.install(|| -> Result<_> {
        Ok((
            train::latents(&arch, &ae, set, &labeled)?,
            train::latents(&arch, &ae, set, &d_all)?,
        ))
    })?;
    let l_labels: Vec<u8> = labeled.iter().map(|&i| set.meta[i].label).collect();
    let bar = progress_bar(args.classifier_epochs as u64, "classifier", ctx.quiet);
    let (clf, clf_epochs) = pool.install(|| {
        train::train_classifier(&arch, &tc, &l_latents, &l_labels, |e| {
            bar.inc(1);
            bar.suspend(|| {
                ctx.info(format!(
                    "classifier epoch {:>3}: loss {:.6}, accuracy {:.4}",
                    e.epoch, e.loss, e.accuracy
                ))
            });
        })
    })?;
    bar.finish_and_clear();
    let l_pred = train::predict(&arch, &clf, &l_latents, labeled.len())?;
    let d_pred = train::predict(&arch, &clf, &d_latents, d_all.len())?;
    let classifier_seconds = started_clf.elapsed().as_secs_f64();

    let d_eval = evaluate(set, &d_all, &d_pred, &prep.durations);
    let pos: BTreeMap<usize, usize> = d_all.iter().enumerate().map(|(k, &i)| (i, k)).collect();
    let d_test_pred: Vec<u8> = d_test.iter().map(|i| d_pred[pos[i]]).collect();
    let d_test_eval = evaluate(set, &d_test, &d_test_pred, &prep.durations);

    let doc = MetricsDoc {
        mode: args.mode,
        seed: args.seed,
        windows: counts.clone(),
        clients: clients
            .iter()
            .map(|c| ClientInfo {
                subject: c.subject.clone(),
                windows: c.windows.len(),
            })
            .collect(),
        excluded_clients: excluded.clone(),
        paper_percent: paper_figures(args.mode),
        d: d_eval,
        d_test: d_test_eval,
        labeled_set_fit: metrics::window_metrics(&l_labels, &l_pred),
        rounds,
        classifier_epochs: clf_epochs,
    };

    let config = ModelConfig {
        format: MODEL_FORMAT.to_string(),
        architecture: arch.clone(),
        layout: model::LAYOUT.to_string(),
        mode: match args.mode {
            Mode::Fl => "fl",
            Mode::Cl => "cl",
        }
        .to_string(),
        seed: args.seed,
        classes: vec!["adl".into(), "fall".into()],
        channels: model::channel_names(),
        scaling: prep.scaling.clone(),
        preprocessing: prep.preprocessing.clone(),
        scaler: prep.scaler.clone(),
    };
    output.write_json("metrics.json", &doc)?;
    output.write("rounds.csv", rounds_csv(&doc.rounds).as_bytes())?;
    output.write_json("model/config.json", &config)?;
    output.write(
        "model/autoencoder.safetensors",
        &model::to_safetensors(&ae)?,
    )?;
    output.write(
        "model/classifier.safetensors",
        &model::to_safetensors(&clf)?,
    )?;
    for f in [
        "metrics.json",
        "rounds.csv",
        "model/config.json",
        "model/autoencoder.safetensors",
        "model/classifier.safetensors",
    ] {
        manifest.add_output(f);
    }
    manifest.detail("windows", &counts);
    manifest.detail("clients", clients.len());
    manifest.detail("excluded_clients", &excluded);
    manifest.detail("windows_with_description", prep.descriptions);
    manifest.detail("autoencoder_seconds", autoencoder_seconds);
    manifest.detail("round_seconds", &round_seconds);
    manifest.detail("classifier_seconds", classifier_seconds);
    manifest.detail("threads", threads);
    manifest.finish();
    output.write_json("manifest.json", &manifest)?;
    let dir = output.commit()?;
    ctx.info(format!("wrote {}", dir.display()));

    let w = &doc.d.window;
    let p = &doc.paper_percent;
    let mut table = String::new();
    table.push_str(&format!(
        "fl-sim ({}), evaluated on D ({} windows):\n",
        config.mode, w.windows
    ));
    table.push_str(&format!(
        "  {:<10} {:>12} {:>11} {:>9}\n",
        "metric", "fall-class %", "weighted %", "paper %"
    ));
    for (name, ours, weighted, paper) in [
        ("accuracy", w.accuracy, w.accuracy, p.accuracy),
        ("precision", w.precision, w.weighted.precision, p.precision),
        ("recall", w.recall, w.weighted.recall, p.recall),
        ("f1", w.f1, w.weighted.f1, p.f1),
    ] {
        table.push_str(&format!(
            "  {name:<10} {:>12.2} {:>11.2} {paper:>9.2}\n",
            ours * 100.0,
            weighted * 100.0
        ));
    }
    table.push_str(&format!(
        "  confusion [[tn, fp], [fn, tp]] = {:?}\n  fall trials detected {}/{}; {:.2} false alarms per hour of ADL\n",
        w.confusion, doc.d.events.fall_trials_detected, doc.d.events.fall_trials, doc.d.events.false_alarms_per_hour
    ));
    ctx.print_summary(&doc, &table)?;
    Ok(Outcome::Success)
}
