//! `falltool train-localizer`: train and compare the paper's six localizers on a BLE RSSI
//! fingerprint and save the best for pipeline-run; `train-localizer predict` applies a saved one.

use std::path::{Path, PathBuf};

use anyhow::{Context, Result, bail};
use serde::Serialize;

use super::{FileDoc, Outcome, RunContext};
use crate::formats::fingerprint::{
    self, Anchors, ColumnDefaults, FingerprintColumns, FingerprintError, Positions, ReadSpec,
};
use crate::io::{FileSet, InputFile, Manifest, RunOutput};
use crate::localize::eval::EvalConfig;
use crate::localize::gp::GpParams;
use crate::localize::mlp::MlpParams;
use crate::localize::svr::SvrParams;
use crate::localize::training::{self, Selection};
use crate::localize::tree::TreeParams;
use crate::localize::{DEFAULT_MISSING_RSSI, Hyperparameters, Localizer, Protocol};

pub const FILES: &[FileDoc] = &[
    FileDoc {
        path: "FINGERPRINT.csv (--fingerprint)",
        what: "One row per fingerprint: position columns (--x-col, --y-col; default X_Pos/Y_Pos as \
               bag-to-fingerprint writes, else x/y) and one RSSI column per anchor in dBm (--rssi-cols; \
               default every other column except the time and group columns and an unnamed index \
               column). An empty cell, NaN, -nan, NA, n/a, null or none (any case) is a missing reading, and \
               so is --missing-value. Optional session column \
               (--group-col) or time column (--time-col) for --group-gap.",
    },
    FileDoc {
        path: "OUT/results.csv, OUT/results.json (--out)",
        what: "One row per model x feature set x protocol: MAE and MSE (mean over x and y), mean, \
               median and 90th-percentile Euclidean distance error (metres), test rows, folds; the \
               JSON also has per-fold MDE, the chosen model and the protocol that chose it.",
    },
    FileDoc {
        path: "OUT/error_cdf_holdout.png, OUT/error_cdf_leave-one-session-out.png (--out)",
        what: "Empirical CDF of the distance error of every model, one panel per feature set.",
    },
    FileDoc {
        path: "OUT/split.csv (--out)",
        what: "row (0-based data row), session, holdout (train | test): the exact split, for the \
               scikit-learn parity script.",
    },
    FileDoc {
        path: "OUT/model/localizer.json, OUT/model/model.safetensors (--out)",
        what: "The chosen model refitted on all rows: format, model family, feature set, anchor id \
               -> column map, missing-RSSI value, min-max scaler, hyper-parameters (JSON), and its \
               fitted arrays (safetensors). Loaded by train-localizer predict and by pipeline-run.",
    },
    FileDoc {
        path: "OUT/timing.json (--out)",
        what: "Measured wall times: fit and predict seconds per model x feature set x protocol \
               (measured while fits run in parallel), evaluation_seconds, refit_seconds, \
               threads. The only output that differs between two runs with the same seed.",
    },
    FileDoc {
        path: "OUT/manifest.json (--out)",
        what: "Tool version, every parameter, input size and SHA-256, seed, times, constant \
               features per fold.",
    },
    FileDoc {
        path: "RSSI.csv and PRED.csv (train-localizer predict --input, --out)",
        what: "predict reads RSSI columns named by the model's anchor ids (missing columns \
               count as not heard) and writes row,x_pred,y_pred (plus x,y and error if the \
               position columns are present) and PRED.csv.manifest.json. The older spelling \
               train-localizer --model DIR --predict RSSI.csv --out PRED.csv still works.",
    },
];

const AFTER_HELP: &str = "\
Examples:
  falltool train-localizer --fingerprint fp.csv --out loc/
  falltool train-localizer --fingerprint calibration_df.csv --x-col x --y-col y \\
      --rssi-cols 'rssi_*' --time-col ts --time-unit ns --group-gap 60s --out loc/
  falltool train-localizer predict --model loc/model --input scan.csv --out pred.csv

Preprocessing (the paper's): missing RSSI -> --missing-rssi (-100 dBm); anchors -> columns in \
the order of --rssi-cols (saved in the model); \"with new features\" appends the mean and \
population standard deviation of the RSSI values heard and the count of anchors heard; a \
min-max scaler to [-1, 1] is fitted on each training part (a column constant there maps to -1, \
as scikit-learn's MinMaxScaler; a warning names it).

Models (scikit-learn defaults): svr (RBF, C 1, epsilon 0.1, gamma 'scale', tol 1e-3, one per \
axis, libsvm's SMO), random-forest (100 trees, all features per split, bootstrap; one tree \
predicts x and y like scikit-learn's), decision-tree (unlimited depth), mlp (100 ReLU units, \
Adam 1e-3, alpha 1e-4, batch 200, at most 200 epochs, stop after 10 epochs without a 1e-4 \
training-loss gain; candle, f32), gradient-boosting (100 depth-3 trees, rate 0.1, one per \
axis), gaussian-process (C*RBF+White, targets normalised, hyper-parameters by maximum \
likelihood on --gp-fit-subset points).

Speed: every model x feature set x fold is an independent fit; they run in parallel on \
--threads worker threads (default: all cores), slowest first, and the results are gathered in \
a fixed order, so the outputs are byte-identical for any thread count. The fit and predict \
seconds in timing.json are measured while fits share the cores; evaluation_seconds is the \
wall time of all of them.

Protocols: holdout (seeded random split, --test-fraction) and, with --group-col or --group-gap, \
leave-one-session-out. The chosen model has the lowest mean distance error under \
leave-one-session-out when it ran, else under holdout (or --select), refitted on all rows.";

/// Train and compare BLE RSSI localizers (the paper's Table of six models, with and without new
/// features) and save the best for pipeline-run; `predict` applies a saved model.
#[derive(Debug, Clone, clap::Args, Serialize)]
#[command(
    after_help = AFTER_HELP,
    args_conflicts_with_subcommands = true,
    subcommand_negates_reqs = true
)]
pub struct Args {
    #[command(subcommand)]
    #[serde(skip)]
    pub action: Option<Action>,

    /// Fingerprint CSV to train on (bag-to-fingerprint's format or any CSV with a column map).
    #[arg(
        long,
        value_name = "CSV",
        required_unless_present = "predict",
        conflicts_with = "predict"
    )]
    pub fingerprint: Option<PathBuf>,

    /// Output folder.
    #[arg(long, value_name = "PATH")]
    pub out: Option<PathBuf>,

    /// Replace an existing output.
    #[arg(long)]
    pub force: bool,

    /// Deprecated spelling of `predict --input CSV` (with --model; --out is then a file).
    #[arg(long, value_name = "CSV", requires = "model", hide = true)]
    pub predict: Option<PathBuf>,

    /// Deprecated spelling of `predict --model DIR`.
    #[arg(long, value_name = "DIR", hide = true)]
    pub model: Option<PathBuf>,

    #[command(flatten)]
    #[serde(flatten, serialize_with = "FingerprintColumns::serialize_compact")]
    pub columns: FingerprintColumns,

    /// Session column for leave-one-session-out.
    #[arg(long, value_name = "NAME", conflicts_with = "group_gap")]
    pub group_col: Option<String>,

    /// Derive sessions from the time column: a new session starts after a gap longer than
    /// this DURATION, with its unit (60s, 500ms, 2min; a bare number is seconds). The time
    /// column is read in --time-unit.
    #[arg(long, value_name = "DURATION", value_parser = super::parse_seconds, allow_hyphen_values = true)]
    pub group_gap: Option<f64>,

    /// Time column for --group-gap (default Timestamp, else ts); excluded from the RSSI columns.
    #[arg(long, value_name = "NAME")]
    pub time_col: Option<String>,

    /// Unit of the time column.
    #[arg(long, value_name = "UNIT", default_value = "s", value_parser = ["s", "ms", "us", "ns"])]
    pub time_unit: String,

    /// RSSI [dBm] substituted for a missing reading.
    #[arg(
        long,
        value_name = "DBM",
        default_value_t = DEFAULT_MISSING_RSSI,
        allow_hyphen_values = true,
        value_parser = fingerprint::parse_dbm
    )]
    pub missing_rssi: f64,

    /// Models to compare (comma-separated): svr, random-forest, decision-tree, mlp,
    /// gradient-boosting, gaussian-process, or all.
    #[arg(long, value_name = "LIST", default_value = "all")]
    pub models: String,

    /// Feature sets: raw, with-new-features (or new), or both.
    #[arg(long, value_name = "LIST", default_value = "raw,with-new-features")]
    pub features: String,

    /// Fraction of rows in the hold-out test part.
    #[arg(long, value_name = "F", default_value_t = 0.2)]
    pub test_fraction: f64,

    /// Seed for the split, the forest, boosting subsamples, the MLP and the GP subsets.
    #[arg(long, default_value_t = 42)]
    pub seed: u64,

    /// Save this model instead of the best: MODEL or MODEL:FEATURES (e.g. random-forest:new).
    #[arg(long, value_name = "MODEL[:FEATURES]")]
    pub select: Option<String>,

    /// Worker threads for the parallel fits, at least 1 (default: all cores, also the most it
    /// takes); results do not depend on it.
    #[arg(long, value_name = "N", value_parser = super::parse_threads)]
    pub threads: Option<usize>,

    /// SVR regularisation C.
    #[arg(long, default_value_t = 1.0, help_heading = "Hyper-parameters")]
    pub svr_c: f64,
    /// SVR epsilon-tube width [m].
    #[arg(long, default_value_t = 0.1, help_heading = "Hyper-parameters")]
    pub svr_epsilon: f64,
    /// SVR RBF gamma (default: 'scale' = 1 / (features x input variance)).
    #[arg(long, help_heading = "Hyper-parameters")]
    pub svr_gamma: Option<f64>,
    /// Random-forest trees.
    #[arg(long, default_value_t = 100, help_heading = "Hyper-parameters")]
    pub rf_trees: usize,
    /// Random-forest features tried per split (default: all, scikit-learn's regression default).
    #[arg(long, help_heading = "Hyper-parameters")]
    pub rf_max_features: Option<usize>,
    /// Random-forest and decision-tree maximum depth (default: unlimited).
    #[arg(long, help_heading = "Hyper-parameters")]
    pub max_depth: Option<usize>,
    /// Minimum samples per leaf (forest, tree, boosting).
    #[arg(long, default_value_t = 1, help_heading = "Hyper-parameters")]
    pub min_samples_leaf: usize,
    /// MLP hidden layer sizes, comma-separated.
    #[arg(long, default_value = "100", help_heading = "Hyper-parameters")]
    pub mlp_hidden: String,
    /// MLP L2 penalty alpha.
    #[arg(long, default_value_t = 1e-4, help_heading = "Hyper-parameters")]
    pub mlp_alpha: f64,
    /// MLP Adam learning rate.
    #[arg(long, default_value_t = 1e-3, help_heading = "Hyper-parameters")]
    pub mlp_learning_rate: f64,
    /// MLP maximum epochs.
    #[arg(long, default_value_t = 200, help_heading = "Hyper-parameters")]
    pub mlp_epochs: usize,
    /// MLP mini-batch size.
    #[arg(long, default_value_t = 200, help_heading = "Hyper-parameters")]
    pub mlp_batch: usize,
    /// Gradient-boosting rounds per axis.
    #[arg(long, default_value_t = 100, help_heading = "Hyper-parameters")]
    pub gb_trees: usize,
    /// Gradient-boosting learning rate.
    #[arg(long, default_value_t = 0.1, help_heading = "Hyper-parameters")]
    pub gb_learning_rate: f64,
    /// Gradient-boosting tree depth.
    #[arg(long, default_value_t = 3, help_heading = "Hyper-parameters")]
    pub gb_max_depth: usize,
    /// Gradient-boosting row subsample per round.
    #[arg(long, default_value_t = 1.0, help_heading = "Hyper-parameters")]
    pub gb_subsample: f64,
    /// GP: training points the likelihood is maximised on.
    #[arg(long, default_value_t = 800, help_heading = "Hyper-parameters")]
    pub gp_fit_subset: usize,
    /// GP: most training points of the final solve (a seeded subset beyond that).
    #[arg(long, default_value_t = 4000, help_heading = "Hyper-parameters")]
    pub gp_max_train: usize,
}

/// `train-localizer`'s nested subcommands (plain `train-localizer ...` trains).
#[derive(Debug, Clone, clap::Subcommand)]
pub enum Action {
    /// Localize RSSI rows with a saved model (OUT/model of a training run).
    Predict(PredictArgs),
}

#[derive(Debug, Clone, clap::Args, Serialize)]
pub struct PredictArgs {
    /// Saved model folder (OUT/model of a training run).
    #[arg(long, value_name = "DIR")]
    pub model: PathBuf,

    /// RSSI rows to localize (columns named by the model's anchor ids).
    #[arg(long, value_name = "CSV")]
    pub input: PathBuf,

    /// Predictions CSV (with PRED.csv.manifest.json beside it); default: print them.
    #[arg(long, value_name = "PRED.csv")]
    pub out: Option<PathBuf>,

    /// Replace an existing output.
    #[arg(long)]
    pub force: bool,

    #[command(flatten)]
    #[serde(flatten)]
    pub columns: FingerprintColumns,
}

/// The hyper-parameter flags as the models take them.
fn hyperparameters(args: &Args) -> Result<Hyperparameters> {
    let hidden = args
        .mlp_hidden
        .split(',')
        .map(|s| s.trim().parse::<usize>())
        .collect::<Result<Vec<_>, _>>()
        .with_context(|| {
            format!(
                "--mlp-hidden {:?}: expected comma-separated layer sizes",
                args.mlp_hidden
            )
        })?;
    if hidden.contains(&0) {
        bail!(
            "--mlp-hidden {:?}: every layer needs at least 1 unit",
            args.mlp_hidden
        );
    }
    let counts = [
        ("--min-samples-leaf", args.min_samples_leaf),
        ("--mlp-epochs", args.mlp_epochs),
        ("--mlp-batch", args.mlp_batch),
        ("--gb-max-depth", args.gb_max_depth),
        ("--gp-fit-subset", args.gp_fit_subset),
        ("--gp-max-train", args.gp_max_train),
        ("--max-depth", args.max_depth.unwrap_or(1)),
        ("--rf-max-features", args.rf_max_features.unwrap_or(1)),
    ];
    if let Some((flag, _)) = counts.iter().find(|(_, v)| *v == 0) {
        bail!("{flag} must be at least 1 (leave --max-depth and --rf-max-features out for none)");
    }
    for (flag, rate) in [
        ("--mlp-learning-rate", args.mlp_learning_rate),
        ("--gb-learning-rate", args.gb_learning_rate),
    ] {
        if !(rate.is_finite() && rate > 0.0) {
            bail!("{flag} {rate} must be a finite number > 0");
        }
    }
    if args.gb_subsample <= 0.0 || args.gb_subsample > 1.0 {
        bail!("--gb-subsample {} must be in (0, 1]", args.gb_subsample);
    }
    if args.rf_trees == 0 || args.gb_trees == 0 {
        bail!("--rf-trees and --gb-trees must be at least 1");
    }
    let tree = TreeParams {
        max_depth: args.max_depth,
        min_samples_leaf: args.min_samples_leaf,
        ..TreeParams::default()
    };
    Ok(Hyperparameters {
        svr: SvrParams {
            c: args.svr_c,
            epsilon: args.svr_epsilon,
            gamma: args.svr_gamma,
            ..SvrParams::default()
        },
        rf_trees: args.rf_trees,
        rf: TreeParams {
            max_features: args.rf_max_features,
            ..tree
        },
        decision_tree: tree,
        mlp: MlpParams {
            hidden,
            alpha: args.mlp_alpha,
            learning_rate: args.mlp_learning_rate,
            max_epochs: args.mlp_epochs,
            batch_size: args.mlp_batch,
            ..MlpParams::default()
        },
        gb_trees: args.gb_trees,
        gb_learning_rate: args.gb_learning_rate,
        gb_subsample: args.gb_subsample,
        gb: TreeParams {
            max_depth: Some(args.gb_max_depth),
            min_samples_leaf: args.min_samples_leaf,
            ..TreeParams::default()
        },
        gp: GpParams {
            fit_subset: args.gp_fit_subset,
            max_train: args.gp_max_train,
            ..GpParams::default()
        },
    })
}

/// A validated training request.
struct TrainSettings<'a> {
    fingerprint: &'a Path,
    out: &'a Path,
    eval: EvalConfig,
    selection: Option<Selection>,
    time_scale: f64,
}

fn train_settings(args: &Args) -> Result<TrainSettings<'_>> {
    let Some(fingerprint) = args.fingerprint.as_deref() else {
        bail!("--fingerprint is required to train");
    };
    let Some(out) = args.out.as_deref() else {
        bail!("--out DIR is required to train");
    };
    if !(args.test_fraction > 0.0 && args.test_fraction < 1.0) {
        bail!("--test-fraction {} must be in (0, 1)", args.test_fraction);
    }
    // A gap of 0 s or less makes every row its own session (and the grouped split a crawl).
    if let Some(gap) = args.group_gap
        && !(gap.is_finite() && gap > 0.0)
    {
        bail!("--group-gap {gap}s must be a duration > 0");
    }
    Ok(TrainSettings {
        fingerprint,
        out,
        eval: EvalConfig {
            models: training::parse_models(&args.models)?,
            feature_sets: training::parse_feature_sets(&args.features)?,
            protocols: vec![Protocol::Holdout],
            missing_rssi: args.missing_rssi,
            test_fraction: args.test_fraction,
            seed: args.seed,
            hyper: hyperparameters(args)?,
        },
        selection: args.select.as_deref().map(Selection::parse).transpose()?,
        time_scale: training::seconds_per_unit(&args.time_unit),
    })
}

/// A reader error with the column it is about (position or anchor) named up front.
fn table_error(path: &Path, e: FingerprintError) -> anyhow::Error {
    let what = match e.column() {
        Some(c) => format!(
            "cannot read the fingerprint {} (column {c:?})",
            path.display()
        ),
        None => format!("cannot read the fingerprint {}", path.display()),
    };
    anyhow::Error::new(e).context(what)
}

/// Leave-one-session-out fits every model once per session: a gap or column that makes
/// thousands of sessions (a time column in another unit than --time-unit, a per-row id as
/// --group-col) would run for minutes and gigabytes to evaluate nothing meaningful.
fn check_session_count(args: &Args, path: &Path, fp: &crate::localize::Fingerprint) -> Result<()> {
    let Some(groups) = &fp.groups else {
        return Ok(());
    };
    let n = groups
        .iter()
        .collect::<std::collections::BTreeSet<_>>()
        .len();
    if n <= training::MAX_SESSIONS {
        return Ok(());
    }
    match (&args.group_col, args.group_gap) {
        (Some(col), _) => bail!(
            "{}: --group-col {col} has {n} distinct sessions among {} rows, more than the {} \
             leave-one-session-out takes; name a column of recording sessions",
            path.display(),
            fp.len(),
            training::MAX_SESSIONS
        ),
        _ => bail!(
            "{}: --group-gap {}s splits the {} rows into {n} sessions, more than the {} \
             leave-one-session-out takes; is --time-unit {} the time column's unit?",
            path.display(),
            args.group_gap.unwrap_or_default(),
            fp.len(),
            training::MAX_SESSIONS,
            args.time_unit
        ),
    }
}

fn read_input(
    path: &Path,
    spec: &ReadSpec<'_>,
) -> Result<(fingerprint::FingerprintTable, InputFile)> {
    let bytes = std::fs::read(path).with_context(|| format!("cannot read {}", path.display()))?;
    let table = fingerprint::read(path, &bytes, spec).map_err(|e| table_error(path, e))?;
    Ok((table, InputFile::from_bytes(path, &bytes)))
}

pub fn run(args: Args, ctx: &RunContext) -> Result<Outcome> {
    let threads = args.threads.map(|t| ctx.worker_threads("--threads", t));
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads.unwrap_or(0))
        .build()
        .context("cannot start worker threads")?;
    pool.install(|| match (&args.action, &args.predict, &args.model) {
        (Some(Action::Predict(p)), _, _) => run_predict(
            &PredictRequest::from(p),
            Manifest::start("train-localizer predict", p, None),
            ctx,
        ),
        (None, Some(input), Some(model)) => {
            let request = PredictRequest {
                model,
                input,
                out: args.out.as_deref(),
                force: args.force,
                columns: &args.columns,
            };
            let manifest = Manifest::start("train-localizer", &args, Some(args.seed));
            run_predict(&request, manifest, ctx)
        }
        (None, Some(_), None) => bail!("--predict needs --model DIR"),
        (None, None, _) => run_train(&args, ctx),
    })
}

/// Says what was read, and warns about anchors no row heard; returns those anchors.
fn describe_fingerprint(
    ctx: &RunContext,
    path: &Path,
    fp: &crate::localize::Fingerprint,
    missing_rssi: f64,
) -> Vec<String> {
    let sessions = fp.groups.as_ref().map_or(String::new(), |g| {
        let distinct: std::collections::BTreeSet<&String> = g.iter().collect();
        format!(", {} sessions", distinct.len())
    });
    ctx.info(format!(
        "{}: {} rows, {} anchors ({}){sessions}",
        path.display(),
        fp.len(),
        fp.anchors.len(),
        fp.anchors.join(", "),
    ));
    let never = fp.never_heard();
    if !never.is_empty() {
        ctx.warn(format!(
            "{}: anchors never heard (constant {} dBm after filling): {}",
            path.display(),
            missing_rssi,
            never.join(", ")
        ));
    }
    never
}

fn run_train(args: &Args, ctx: &RunContext) -> Result<Outcome> {
    let mut settings = train_settings(args)?;
    let path = settings.fingerprint;
    let mut run = RunOutput::create(
        settings.out,
        args.force,
        "train-localizer",
        args,
        Some(args.seed),
    )?;
    let spec = ReadSpec {
        group_col: args.group_col.as_deref(),
        time_col: args.time_col.as_deref(),
        read_times: args.group_gap.is_some(),
        ..ReadSpec::new(&args.columns, ColumnDefaults::ANY_TABLE)
    };
    let (table, input) = read_input(path, &spec)?;
    run.manifest().inputs.push(input);
    let fp = training::fingerprint_from_table(table, args.group_gap, settings.time_scale);
    check_session_count(args, path, &fp)?;
    if fp.groups.is_some() {
        settings.eval.protocols.push(Protocol::LeaveOneSessionOut);
    }
    let never = describe_fingerprint(ctx, path, &fp, args.missing_rssi);
    let bar = crate::io::progress_bar(0, "training", ctx.quiet);
    let trained = training::train(
        &fp,
        &settings.eval,
        settings.selection.as_ref(),
        &|msg, total| {
            bar.set_length(total as u64);
            bar.set_message(msg.to_string());
            bar.inc(1);
        },
        &|chosen| {
            bar.finish_and_clear();
            ctx.info(format!(
                "refitting {} ({}) on all {} rows",
                chosen.model.as_str(),
                chosen.feature_set.as_str(),
                fp.len()
            ));
        },
    )
    .with_context(|| format!("cannot evaluate localizers on {}", path.display()))?;
    bar.finish_and_clear();
    let ev = &trained.evaluation;
    for (fold, cols) in &ev.constant_features {
        ctx.warn(format!(
            "{fold}: constant on the training part, scaled to -1 (as scikit-learn's MinMaxScaler): {}",
            cols.join(", ")
        ));
    }
    let summary = training::TrainingSummary::new(path.display().to_string(), &fp, &trained);
    run.write("results.csv", &training::results_csv(&ev.rows))?;
    run.write_json("results.json", &summary)?;
    run.write("split.csv", &training::split_csv(&fp, ev))?;
    trained.localizer.write_to(&run.dir().subdir("model")?)?;
    run.manifest().add_output("model/localizer.json");
    run.manifest().add_output("model/model.safetensors");
    for (name, png) in training::error_cdf_figures(ev, &settings.eval)? {
        run.write(&name, &png)?;
    }
    run.detail("rows", fp.len());
    run.detail("anchors", &fp.anchors);
    run.detail("sessions", &ev.sessions);
    run.detail("chosen", &trained.chosen);
    run.write_json(
        "timing.json",
        &serde_json::json!({
            "evaluation_seconds": trained.evaluation_seconds,
            "refit_seconds": trained.refit_seconds,
            "threads": rayon::current_num_threads(),
            "fits": &ev.timings,
        }),
    )?;
    run.detail("constant_features", &ev.constant_features);
    run.detail("never_heard_anchors", &never);
    let dir = run.commit()?;
    ctx.info(format!("wrote {}", dir.display()));
    ctx.print_summary(&summary, &training::render_table(&ev.rows, &trained.chosen))?;
    Ok(Outcome::Success)
}

/// Either spelling of predict, resolved.
struct PredictRequest<'a> {
    model: &'a Path,
    input: &'a Path,
    out: Option<&'a Path>,
    force: bool,
    columns: &'a FingerprintColumns,
}

impl<'a> From<&'a PredictArgs> for PredictRequest<'a> {
    fn from(p: &'a PredictArgs) -> Self {
        Self {
            model: &p.model,
            input: &p.input,
            out: p.out.as_deref(),
            force: p.force,
            columns: &p.columns,
        }
    }
}

fn run_predict(
    req: &PredictRequest<'_>,
    mut manifest: Manifest,
    ctx: &RunContext,
) -> Result<Outcome> {
    // Refused before any work: the table and its manifest are one output.
    if let Some(o) = req.out {
        let check = FileSet::new(req.force);
        check.check(o)?;
        check.check(&PathBuf::from(format!("{}.manifest.json", o.display())))?;
    }
    let localizer = Localizer::load(req.model)?;
    manifest.add_input(&req.model.join("localizer.json"))?;
    manifest.add_input(&req.model.join("model.safetensors"))?;
    let spec = ReadSpec {
        positions: Positions::Optional,
        anchors: Anchors::Named(&localizer.meta.anchors),
        ..ReadSpec::new(req.columns, ColumnDefaults::ANY_TABLE)
    };
    let (table, input) = read_input(req.input, &spec)?;
    manifest.inputs.push(input);
    if !table.absent_anchors.is_empty() {
        ctx.warn(format!(
            "{}: anchors without a column, treated as not heard: {}",
            req.input.display(),
            table.absent_anchors.join(", ")
        ));
    }
    let preds = training::predict(&localizer, &table)?;
    let mde = training::mean_error(&preds);
    let csv = training::predictions_csv(&preds, table.has_positions);
    if let Some(o) = req.out {
        let mut files = FileSet::new(req.force);
        files.add(o, &csv)?;
        manifest.add_output(o.display().to_string());
        manifest.detail("rows", preds.len());
        manifest.detail("model", localizer.meta.model);
        manifest.detail("feature_set", localizer.meta.feature_set);
        manifest.detail("mean_distance_error", mde);
        manifest.finish();
        let manifest_path = PathBuf::from(format!("{}.manifest.json", o.display()));
        files.add_json(&manifest_path, &manifest)?;
        files.commit()?;
        ctx.info(format!("wrote {}", o.display()));
    }
    let summary = training::PredictionReport::new(&localizer, &preds);
    let text = summary.render(req.out.is_none().then_some(csv.as_slice()));
    ctx.print_summary(&summary, &text)?;
    Ok(Outcome::Success)
}
