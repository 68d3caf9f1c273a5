//! `falltool train-localizer`: train and compare the paper's six localizers on a BLE RSSI
//! fingerprint, save the best for pipeline-run, or (`--predict`) apply a saved one.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use anyhow::{Context, Result, bail};
use serde::Serialize;

use super::{FileDoc, Outcome, RunContext};
use crate::io::{Manifest, OutputDir, write_file_atomic, write_json_atomic};
use crate::localize::cdf::{Curve, Panel, error_cdf_png};
use crate::localize::eval::{EvalConfig, evaluate};
use crate::localize::gp::GpParams;
use crate::localize::mlp::MlpParams;
use crate::localize::svr::SvrParams;
use crate::localize::tree::TreeParams;
use crate::localize::{
    DEFAULT_MISSING_RSSI, FeatureSet, Fingerprint, Hyperparameters, Localizer, Metrics, ModelKind,
    Protocol,
};

pub const FILES: &[FileDoc] = &[
    FileDoc {
        path: "FINGERPRINT.csv (--fingerprint)",
        what: "One row per fingerprint: position columns (--x-col, --y-col; default X_Pos/Y_Pos as \
               bag-to-fingerprint writes, else x/y) and one RSSI column per anchor in dBm (--rssi-cols; \
               default every other column except the time and group columns and an unnamed index \
               column). An empty cell, NaN or NA is a missing reading. Optional session column \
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
               fitted arrays (safetensors). Loaded by --predict and by pipeline-run.",
    },
    FileDoc {
        path: "OUT/manifest.json (--out)",
        what: "Tool version, every parameter, input size and SHA-256, seed, times, fit and predict \
               seconds per model x feature set x protocol (measured while fits run in parallel), \
               evaluation_seconds and refit_seconds (wall), threads, constant features per fold.",
    },
    FileDoc {
        path: "RSSI.csv (--predict) and PRED.csv (--out in --predict mode)",
        what: "Predict mode reads RSSI columns named by the model's anchor ids (missing columns \
               count as not heard) and writes row,x_pred,y_pred (plus x,y and error if the \
               position columns are present) and PRED.csv.manifest.json.",
    },
];

const AFTER_HELP: &str = "\
Examples:
  falltool train-localizer --fingerprint fp.csv --out loc/
  falltool train-localizer --fingerprint calibration_df.csv --x-col x --y-col y \\
      --rssi-cols 'rssi_*' --time-col ts --time-unit ns --group-gap 60 --out loc/
  falltool train-localizer --model loc/model --predict scan.csv --out pred.csv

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
seconds in manifest.json are measured while fits share the cores; evaluation_seconds is the \
wall time of all of them.

Protocols: holdout (seeded random split, --test-fraction) and, with --group-col or --group-gap, \
leave-one-session-out. The chosen model has the lowest mean distance error under \
leave-one-session-out when it ran, else under holdout (or --select), refitted on all rows.";

/// Train and compare BLE RSSI localizers (the paper's Table of six models, with and without new
/// features), save the best for pipeline-run, or apply a saved model with --predict.
#[derive(Debug, Clone, clap::Args, Serialize)]
#[command(after_help = AFTER_HELP)]
pub struct Args {
    /// Fingerprint CSV to train on (bag-to-fingerprint's format or any CSV with a column map).
    #[arg(
        long,
        value_name = "CSV",
        required_unless_present = "predict",
        conflicts_with = "predict"
    )]
    pub fingerprint: Option<PathBuf>,

    /// Output folder (training) or predictions CSV (with --predict; optional there).
    #[arg(long, value_name = "PATH")]
    pub out: Option<PathBuf>,

    /// Replace an existing output.
    #[arg(long)]
    pub force: bool,

    /// Predict mode: RSSI rows to localize with the model in --model.
    #[arg(long, value_name = "CSV", requires = "model")]
    pub predict: Option<PathBuf>,

    /// Saved model folder (OUT/model of a training run), for --predict.
    #[arg(long, value_name = "DIR")]
    pub model: Option<PathBuf>,

    /// Position column x [m] (default X_Pos, else x).
    #[arg(long, value_name = "NAME")]
    pub x_col: Option<String>,

    /// Position column y [m] (default Y_Pos, else y).
    #[arg(long, value_name = "NAME")]
    pub y_col: Option<String>,

    /// RSSI columns: comma-separated names or globs (* and ?), in the order that becomes the
    /// anchor -> column map.
    #[arg(long, value_name = "LIST")]
    pub rssi_cols: Option<String>,

    /// Session column for leave-one-session-out.
    #[arg(long, value_name = "NAME", conflicts_with = "group_gap")]
    pub group_col: Option<String>,

    /// Derive sessions from the time column: a new session starts after a gap longer than this
    /// many seconds.
    #[arg(long, value_name = "SECONDS")]
    pub group_gap: Option<f64>,

    /// Time column for --group-gap (default Timestamp, else ts); excluded from the RSSI columns.
    #[arg(long, value_name = "NAME")]
    pub time_col: Option<String>,

    /// Unit of the time column.
    #[arg(long, value_name = "UNIT", default_value = "s", value_parser = ["s", "ms", "us", "ns"])]
    pub time_unit: String,

    /// RSSI [dBm] substituted for a missing reading.
    #[arg(long, value_name = "DBM", default_value_t = DEFAULT_MISSING_RSSI, allow_hyphen_values = true)]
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

    /// Worker threads for the parallel fits (default: all cores); results do not depend on it.
    #[arg(long, value_name = "N")]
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
    if args.gb_subsample <= 0.0 || args.gb_subsample > 1.0 {
        bail!("--gb-subsample {} must be in (0, 1]", args.gb_subsample);
    }
    if args.rf_trees == 0 || args.gb_trees == 0 {
        bail!("--rf-trees and --gb-trees must be at least 1");
    }
    let tree = TreeParams {
        max_depth: args.max_depth,
        min_samples_leaf: args.min_samples_leaf.max(1),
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
            min_samples_leaf: args.min_samples_leaf.max(1),
            ..TreeParams::default()
        },
        gp: GpParams {
            fit_subset: args.gp_fit_subset,
            max_train: args.gp_max_train,
            ..GpParams::default()
        },
    })
}

fn parse_models(text: &str) -> Result<Vec<ModelKind>> {
    if text.trim() == "all" {
        return Ok(ModelKind::ALL.to_vec());
    }
    let mut out = Vec::new();
    for t in text.split(',').filter(|t| !t.trim().is_empty()) {
        let k = ModelKind::parse(t).with_context(|| {
            format!(
                "--models: unknown model {t:?} (expected {})",
                ModelKind::ALL.map(ModelKind::as_str).join(", ")
            )
        })?;
        if !out.contains(&k) {
            out.push(k);
        }
    }
    if out.is_empty() {
        bail!("--models: no model given");
    }
    Ok(out)
}

fn parse_features(text: &str) -> Result<Vec<FeatureSet>> {
    if text.trim() == "both" {
        return Ok(FeatureSet::ALL.to_vec());
    }
    let mut out = Vec::new();
    for t in text.split(',').filter(|t| !t.trim().is_empty()) {
        let f = FeatureSet::parse(t).with_context(|| {
            format!("--features: unknown feature set {t:?} (expected raw, with-new-features)")
        })?;
        if !out.contains(&f) {
            out.push(f);
        }
    }
    if out.is_empty() {
        bail!("--features: no feature set given");
    }
    Ok(out)
}

/// `*` and `?` wildcard match.
fn wildcard(pattern: &str, text: &str) -> bool {
    let (p, t): (Vec<char>, Vec<char>) = (pattern.chars().collect(), text.chars().collect());
    let (mut pi, mut ti, mut star, mut mark) = (0, 0, None, 0);
    while ti < t.len() {
        if pi < p.len() && (p[pi] == '?' || p[pi] == t[ti]) {
            pi += 1;
            ti += 1;
        } else if pi < p.len() && p[pi] == '*' {
            star = Some(pi);
            mark = ti;
            pi += 1;
        } else if let Some(s) = star {
            pi = s + 1;
            mark += 1;
            ti = mark;
        } else {
            return false;
        }
    }
    p[pi..].iter().all(|&c| c == '*')
}

fn is_missing(cell: &str) -> bool {
    matches!(
        cell.to_ascii_lowercase().as_str(),
        "" | "nan" | "na" | "null" | "none"
    )
}

fn parse_number(cell: &str, line: usize, column: &str, path: &Path) -> Result<f64> {
    cell.parse::<f64>().map_err(|_| {
        anyhow::anyhow!(
            "{}: line {line}, column {column:?}: {cell:?} is not a number",
            path.display()
        )
    })
}

struct Table {
    header: Vec<String>,
    records: Vec<(usize, csv::StringRecord)>,
}

fn read_table(path: &Path, bytes: &[u8]) -> Result<Table> {
    let mut reader = csv::ReaderBuilder::new()
        .flexible(false)
        .trim(csv::Trim::All)
        .from_reader(bytes);
    let header: Vec<String> = reader
        .headers()
        .with_context(|| format!("{}: cannot read the CSV header", path.display()))?
        .iter()
        .map(str::to_string)
        .collect();
    let mut records = Vec::new();
    for (i, rec) in reader.records().enumerate() {
        let rec =
            rec.with_context(|| format!("{}: malformed CSV record {}", path.display(), i + 1))?;
        let line = rec.position().map_or(i + 2, |p| p.line() as usize);
        records.push((line, rec));
    }
    Ok(Table { header, records })
}

fn find_col(
    header: &[String],
    given: Option<&str>,
    defaults: &[&str],
    what: &str,
    path: &Path,
) -> Result<usize> {
    if let Some(name) = given {
        return header.iter().position(|h| h == name).with_context(|| {
            format!(
                "{}: no column {name:?} for {what} (columns: {})",
                path.display(),
                header.join(", ")
            )
        });
    }
    defaults
        .iter()
        .find_map(|d| header.iter().position(|h| h == d))
        .with_context(|| {
            format!(
                "{}: no {what} column (looked for {}; name it with --{})",
                path.display(),
                defaults.join(", "),
                if what == "x" { "x-col" } else { "y-col" }
            )
        })
}

fn select_rssi_cols(
    header: &[String],
    spec: Option<&str>,
    excluded: &[usize],
    path: &Path,
) -> Result<Vec<usize>> {
    let mut cols = Vec::new();
    match spec {
        Some(spec) => {
            for pat in spec.split(',').map(str::trim).filter(|p| !p.is_empty()) {
                let matched: Vec<usize> = (0..header.len())
                    .filter(|i| !excluded.contains(i) && wildcard(pat, &header[*i]))
                    .collect();
                if matched.is_empty() {
                    bail!(
                        "{}: --rssi-cols {pat:?} matches no column (columns: {})",
                        path.display(),
                        header.join(", ")
                    );
                }
                for m in matched {
                    if !cols.contains(&m) {
                        cols.push(m);
                    }
                }
            }
        }
        None => {
            cols = (0..header.len())
                .filter(|i| !excluded.contains(i) && !header[*i].is_empty())
                .collect();
        }
    }
    if cols.is_empty() {
        bail!(
            "{}: no RSSI columns (columns: {}); name them with --rssi-cols",
            path.display(),
            header.join(", ")
        );
    }
    Ok(cols)
}

fn time_scale(unit: &str) -> f64 {
    match unit {
        "ms" => 1e-3,
        "us" => 1e-6,
        "ns" => 1e-9,
        _ => 1.0,
    }
}

fn load_fingerprint(args: &Args, path: &Path, bytes: &[u8]) -> Result<Fingerprint> {
    let table = read_table(path, bytes)?;
    let h = &table.header;
    let xc = find_col(h, args.x_col.as_deref(), &["X_Pos", "x"], "x", path)?;
    let yc = find_col(h, args.y_col.as_deref(), &["Y_Pos", "y"], "y", path)?;
    let mut excluded = vec![xc, yc];
    let gc = match &args.group_col {
        Some(name) => Some(find_col(h, Some(name), &[], "the session", path)?),
        None => None,
    };
    excluded.extend(gc);
    let tc = match &args.time_col {
        Some(name) => Some(find_col(h, Some(name), &[], "time", path)?),
        None => ["Timestamp", "ts"]
            .iter()
            .find_map(|d| h.iter().position(|c| c == d)),
    };
    if args.group_gap.is_some() && tc.is_none() {
        bail!(
            "{}: --group-gap needs a time column (--time-col)",
            path.display()
        );
    }
    excluded.extend(tc);
    let rc = select_rssi_cols(h, args.rssi_cols.as_deref(), &excluded, path)?;
    let mut fp = Fingerprint {
        anchors: rc.iter().map(|&c| h[c].clone()).collect(),
        ..Default::default()
    };
    let mut groups = Vec::new();
    let mut times = Vec::new();
    for (line, rec) in &table.records {
        let cell = |c: usize| rec.get(c).unwrap_or("");
        for (c, target) in [(xc, &mut fp.x), (yc, &mut fp.y)] {
            let v = cell(c);
            if is_missing(v) {
                bail!(
                    "{}: line {line}, column {:?}: the position is missing",
                    path.display(),
                    h[c]
                );
            }
            target.push(parse_number(v, *line, &h[c], path)?);
        }
        for &c in &rc {
            let v = cell(c);
            fp.rssi.push(if is_missing(v) {
                f64::NAN
            } else {
                parse_number(v, *line, &h[c], path)?
            });
        }
        if let Some(g) = gc {
            groups.push(cell(g).to_string());
        }
        if args.group_gap.is_some()
            && let Some(t) = tc
        {
            times.push(parse_number(cell(t), *line, &h[t], path)? * time_scale(&args.time_unit));
        }
    }
    if gc.is_some() {
        fp.groups = Some(groups);
    } else if let Some(gap) = args.group_gap {
        let mut session = 1usize;
        let mut out = Vec::with_capacity(times.len());
        for (i, t) in times.iter().enumerate() {
            if i > 0 && (t - times[i - 1]).abs() > gap {
                session += 1;
            }
            out.push(format!("session{session:02}"));
        }
        fp.groups = Some(out);
    }
    Ok(fp)
}

#[derive(Serialize)]
struct Summary<'a> {
    fingerprint: String,
    rows: usize,
    anchors: &'a [String],
    sessions: Vec<String>,
    primary_protocol: Option<Protocol>,
    chosen: Option<Chosen>,
    results: &'a [crate::localize::ResultRow],
}

#[derive(Serialize, Clone)]
struct Chosen {
    model: ModelKind,
    feature_set: FeatureSet,
    reason: String,
}

pub fn run(args: Args, ctx: &RunContext) -> Result<Outcome> {
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(args.threads.unwrap_or(0))
        .build()
        .context("cannot start worker threads")?;
    pool.install(|| {
        if args.predict.is_some() {
            run_predict(&args, ctx)
        } else {
            run_train(&args, ctx)
        }
    })
}

fn run_train(args: &Args, ctx: &RunContext) -> Result<Outcome> {
    let Some(path) = args.fingerprint.as_deref() else {
        bail!("--fingerprint is required to train");
    };
    let Some(out_dir) = args.out.as_deref() else {
        bail!("--out DIR is required to train");
    };
    if !(args.test_fraction > 0.0 && args.test_fraction < 1.0) {
        bail!("--test-fraction {} must be in (0, 1)", args.test_fraction);
    }
    let out = OutputDir::create(out_dir, args.force)?;
    let mut manifest = Manifest::start("train-localizer", args, Some(args.seed));
    let bytes = std::fs::read(path).with_context(|| format!("cannot read {}", path.display()))?;
    manifest
        .inputs
        .push(crate::io::InputFile::from_bytes(path, &bytes));
    let fp = load_fingerprint(args, path, &bytes)?;
    let hyper = hyperparameters(args)?;
    let models = parse_models(&args.models)?;
    let feature_sets = parse_features(&args.features)?;
    let mut protocols = vec![Protocol::Holdout];
    if fp.groups.is_some() {
        protocols.push(Protocol::LeaveOneSessionOut);
    }
    ctx.info(format!(
        "{}: {} rows, {} anchors ({}){}",
        path.display(),
        fp.len(),
        fp.anchors.len(),
        fp.anchors.join(", "),
        fp.groups.as_ref().map_or(String::new(), |g| {
            let mut s: Vec<&String> = g.iter().collect();
            s.sort();
            s.dedup();
            format!(", {} sessions", s.len())
        })
    ));
    let never = fp.never_heard();
    if !never.is_empty() {
        ctx.warn(format!(
            "{}: anchors never heard (constant {} dBm after filling): {}",
            path.display(),
            args.missing_rssi,
            never.join(", ")
        ));
    }
    let cfg = EvalConfig {
        models,
        feature_sets,
        protocols,
        missing_rssi: args.missing_rssi,
        test_fraction: args.test_fraction,
        seed: args.seed,
        hyper: hyper.clone(),
    };
    let bar = crate::io::progress_bar(0, "training", ctx.quiet);
    let started = std::time::Instant::now();
    let ev = evaluate(&fp, &cfg, &|msg, total| {
        bar.set_length(total as u64);
        bar.set_message(msg.to_string());
        bar.inc(1);
    })
    .with_context(|| format!("cannot evaluate localizers on {}", path.display()))?;
    let evaluation_seconds = started.elapsed().as_secs_f64();
    bar.finish_and_clear();
    for (fold, cols) in &ev.constant_features {
        ctx.warn(format!(
            "{fold}: constant on the training part, scaled to -1 (as scikit-learn's MinMaxScaler): {}",
            cols.join(", ")
        ));
    }

    let chosen = match &args.select {
        Some(spec) => {
            let (m, f) = spec.split_once(':').unwrap_or((spec.as_str(), ""));
            let model =
                ModelKind::parse(m).with_context(|| format!("--select: unknown model {m:?}"))?;
            let feature_set = if f.is_empty() {
                ev.rows
                    .iter()
                    .filter(|r| r.model == model && Some(r.protocol) == ev.primary_protocol())
                    .min_by(|a, b| {
                        a.metrics
                            .mean_distance_error
                            .total_cmp(&b.metrics.mean_distance_error)
                    })
                    .map_or(FeatureSet::WithNewFeatures, |r| r.feature_set)
            } else {
                FeatureSet::parse(f)
                    .with_context(|| format!("--select: unknown feature set {f:?}"))?
            };
            Chosen {
                model,
                feature_set,
                reason: format!("--select {spec}"),
            }
        }
        None => {
            let best = ev.best().context("no model produced a finite error")?;
            Chosen {
                model: best.model,
                feature_set: best.feature_set,
                reason: format!(
                    "lowest mean distance error under {} ({:.4} m)",
                    best.protocol.as_str(),
                    best.metrics.mean_distance_error
                ),
            }
        }
    };
    ctx.info(format!(
        "refitting {} ({}) on all {} rows",
        chosen.model.as_str(),
        chosen.feature_set.as_str(),
        fp.len()
    ));
    let all: Vec<usize> = (0..fp.len()).collect();
    let refit_started = std::time::Instant::now();
    let localizer = Localizer::train(
        &fp,
        &all,
        chosen.model,
        chosen.feature_set,
        args.missing_rssi,
        &hyper,
        args.seed,
    )?;
    let refit_seconds = refit_started.elapsed().as_secs_f64();
    let model_dir = out.subdir("model")?;
    localizer.write_to(&model_dir)?;

    out.write("results.csv", results_csv(&ev.rows).as_bytes())?;
    let sessions = ev.sessions.clone();
    let summary = Summary {
        fingerprint: path.display().to_string(),
        rows: fp.len(),
        anchors: &fp.anchors,
        sessions: sessions.clone(),
        primary_protocol: ev.primary_protocol(),
        chosen: Some(chosen.clone()),
        results: &ev.rows,
    };
    out.write_json("results.json", &summary)?;
    out.write("split.csv", split_csv(&fp, &ev).as_bytes())?;
    let mut outputs = vec![
        "results.csv",
        "results.json",
        "split.csv",
        "model/localizer.json",
        "model/model.safetensors",
    ]
    .into_iter()
    .map(String::from)
    .collect::<Vec<_>>();
    for &protocol in &cfg.protocols {
        let panels: Vec<Panel> = cfg
            .feature_sets
            .iter()
            .map(|&set| Panel {
                title: match set {
                    FeatureSet::Raw => "without new features".to_string(),
                    FeatureSet::WithNewFeatures => "with new features".to_string(),
                },
                curves: cfg
                    .models
                    .iter()
                    .filter_map(|&m| {
                        ev.errors.get(&(protocol, m, set)).map(|e| Curve {
                            label: format!(
                                "{} (MDE {:.2} m)",
                                m.paper_name(),
                                e.iter().sum::<f64>() / e.len().max(1) as f64
                            ),
                            errors: e.clone(),
                        })
                    })
                    .collect(),
            })
            .collect();
        let name = format!("error_cdf_{}.png", protocol.as_str());
        let png = error_cdf_png(
            &format!("Localization error CDF, {}", protocol.as_str()),
            &panels,
        )?;
        out.write(&name, &png)?;
        outputs.push(name);
    }
    for o in outputs {
        manifest.add_output(o);
    }
    manifest.detail("rows", fp.len());
    manifest.detail("anchors", &fp.anchors);
    manifest.detail("sessions", &sessions);
    manifest.detail("chosen", &chosen);
    manifest.detail("evaluation_seconds", evaluation_seconds);
    manifest.detail("refit_seconds", refit_seconds);
    manifest.detail("threads", rayon::current_num_threads());
    manifest.detail("timings", &ev.timings);
    manifest.detail("constant_features", &ev.constant_features);
    manifest.detail("never_heard_anchors", &never);
    manifest.finish();
    out.write_json("manifest.json", &manifest)?;
    let dir = out.commit()?;
    ctx.info(format!("wrote {}", dir.display()));
    ctx.print_summary(&summary, &render_table(&ev.rows, &chosen))?;
    Ok(Outcome::Success)
}

fn results_csv(rows: &[crate::localize::ResultRow]) -> String {
    let mut s = String::from(
        "model,model_name,feature_set,protocol,folds,test_rows,mae,mse,mean_distance_error,median_distance_error,p90_distance_error\n",
    );
    for r in rows {
        let m = &r.metrics;
        let _ = writeln!(
            s,
            "{},{},{},{},{},{},{:.6},{:.6},{:.6},{:.6},{:.6}",
            r.model.as_str(),
            r.model_name,
            r.feature_set.as_str(),
            r.protocol.as_str(),
            r.folds,
            r.test_rows,
            m.mae,
            m.mse,
            m.mean_distance_error,
            m.median_distance_error,
            m.p90_distance_error
        );
    }
    s
}

fn split_csv(fp: &Fingerprint, ev: &crate::localize::Evaluation) -> String {
    let mut s = String::from("row,session,holdout\n");
    let test: std::collections::BTreeSet<usize> = ev
        .holdout
        .as_ref()
        .map(|f| f.test.iter().copied().collect())
        .unwrap_or_default();
    for i in 0..fp.len() {
        let g = fp.groups.as_ref().map_or("", |g| g[i].as_str());
        let _ = writeln!(
            s,
            "{i},{g},{}",
            if test.contains(&i) { "test" } else { "train" }
        );
    }
    s
}

/// The paper's Table layout: per protocol, one row per model, MAE/MSE/MDE without and with new
/// features, plus median and P90 distance errors.
fn render_table(rows: &[crate::localize::ResultRow], chosen: &Chosen) -> String {
    let mut s = String::new();
    let mut protocols: Vec<Protocol> = rows.iter().map(|r| r.protocol).collect();
    protocols.dedup();
    for protocol in protocols {
        let _ = writeln!(s, "{}:", protocol.as_str());
        let _ = writeln!(
            s,
            "  {:<18} {:<18} {:>8} {:>8} {:>8} {:>8} {:>8}",
            "model", "features", "MAE", "MSE", "MDE", "median", "P90"
        );
        for r in rows.iter().filter(|r| r.protocol == protocol) {
            let m: &Metrics = &r.metrics;
            let _ = writeln!(
                s,
                "  {:<18} {:<18} {:>8.4} {:>8.4} {:>8.4} {:>8.4} {:>8.4}",
                r.model_name,
                r.feature_set.as_str(),
                m.mae,
                m.mse,
                m.mean_distance_error,
                m.median_distance_error,
                m.p90_distance_error
            );
        }
    }
    let _ = writeln!(
        s,
        "chosen: {} ({}) — {}",
        chosen.model.as_str(),
        chosen.feature_set.as_str(),
        chosen.reason
    );
    s
}

#[derive(Serialize)]
struct Prediction {
    row: usize,
    x_pred: f64,
    y_pred: f64,
    #[serde(skip_serializing_if = "Option::is_none")]
    x: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    y: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    error: Option<f64>,
}

fn run_predict(args: &Args, ctx: &RunContext) -> Result<Outcome> {
    let (Some(path), Some(model_dir)) = (args.predict.as_deref(), args.model.as_deref()) else {
        bail!("--predict needs --model DIR");
    };
    if let Some(o) = &args.out
        && o.exists()
        && !args.force
    {
        bail!(
            "output {} already exists (use --force to overwrite it)",
            o.display()
        );
    }
    let mut manifest = Manifest::start("train-localizer", args, Some(args.seed));
    let localizer = Localizer::load(model_dir)?;
    manifest.add_input(&model_dir.join("localizer.json"))?;
    manifest.add_input(&model_dir.join("model.safetensors"))?;
    let bytes = std::fs::read(path).with_context(|| format!("cannot read {}", path.display()))?;
    manifest
        .inputs
        .push(crate::io::InputFile::from_bytes(path, &bytes));
    let table = read_table(path, &bytes)?;
    let h = &table.header;
    let cols: Vec<Option<usize>> = localizer
        .meta
        .anchors
        .iter()
        .map(|a| h.iter().position(|c| c == a))
        .collect();
    if cols.iter().all(Option::is_none) {
        bail!(
            "{}: no RSSI columns: none of the model's anchors ({}) is a column (columns: {})",
            path.display(),
            localizer.meta.anchors.join(", "),
            h.join(", ")
        );
    }
    let absent: Vec<&str> = localizer
        .meta
        .anchors
        .iter()
        .zip(&cols)
        .filter(|(_, c)| c.is_none())
        .map(|(a, _)| a.as_str())
        .collect();
    if !absent.is_empty() {
        ctx.warn(format!(
            "{}: anchors without a column, treated as not heard: {}",
            path.display(),
            absent.join(", ")
        ));
    }
    let xc = find_col(h, args.x_col.as_deref(), &["X_Pos", "x"], "x", path).ok();
    let yc = find_col(h, args.y_col.as_deref(), &["Y_Pos", "y"], "y", path).ok();
    let truth_cols = xc.zip(yc);
    let mut preds = Vec::with_capacity(table.records.len());
    for (i, (line, rec)) in table.records.iter().enumerate() {
        let mut rssi = Vec::with_capacity(cols.len());
        for (c, a) in cols.iter().zip(&localizer.meta.anchors) {
            let v = c.map_or("", |c| rec.get(c).unwrap_or(""));
            rssi.push(if is_missing(v) {
                f64::NAN
            } else {
                parse_number(v, *line, a, path)?
            });
        }
        let (xp, yp) = localizer.predict_ordered(&rssi)?;
        let truth = match truth_cols {
            Some((xc, yc)) => {
                let (xv, yv) = (rec.get(xc).unwrap_or(""), rec.get(yc).unwrap_or(""));
                if is_missing(xv) || is_missing(yv) {
                    None
                } else {
                    Some((
                        parse_number(xv, *line, &h[xc], path)?,
                        parse_number(yv, *line, &h[yc], path)?,
                    ))
                }
            }
            None => None,
        };
        preds.push(Prediction {
            row: i,
            x_pred: xp,
            y_pred: yp,
            x: truth.map(|t| t.0),
            y: truth.map(|t| t.1),
            error: truth.map(|(x, y)| ((x - xp).powi(2) + (y - yp).powi(2)).sqrt()),
        });
    }
    let errors: Vec<f64> = preds.iter().filter_map(|p| p.error).collect();
    let mde = (!errors.is_empty()).then(|| errors.iter().sum::<f64>() / errors.len() as f64);
    let mut csv_text = String::from(if truth_cols.is_some() {
        "row,x_pred,y_pred,x,y,error\n"
    } else {
        "row,x_pred,y_pred\n"
    });
    for p in &preds {
        match (p.x, p.y, p.error) {
            (Some(x), Some(y), Some(e)) => {
                let _ = writeln!(
                    csv_text,
                    "{},{:.6},{:.6},{x},{y},{e:.6}",
                    p.row, p.x_pred, p.y_pred
                );
            }
            _ if truth_cols.is_some() => {
                let _ = writeln!(csv_text, "{},{:.6},{:.6},,,", p.row, p.x_pred, p.y_pred);
            }
            _ => {
                let _ = writeln!(csv_text, "{},{:.6},{:.6}", p.row, p.x_pred, p.y_pred);
            }
        }
    }
    if let Some(o) = &args.out {
        write_file_atomic(o, csv_text.as_bytes(), args.force)?;
        manifest.add_output(o.display().to_string());
        manifest.detail("rows", preds.len());
        manifest.detail("model", localizer.meta.model);
        manifest.detail("feature_set", localizer.meta.feature_set);
        manifest.detail("mean_distance_error", mde);
        manifest.finish();
        let mpath = PathBuf::from(format!("{}.manifest.json", o.display()));
        write_json_atomic(&mpath, &manifest, true)?;
        ctx.info(format!("wrote {}", o.display()));
    }
    #[derive(Serialize)]
    struct PredictSummary<'a> {
        model: ModelKind,
        feature_set: FeatureSet,
        rows: usize,
        mean_distance_error: Option<f64>,
        predictions: &'a [Prediction],
    }
    let summary = PredictSummary {
        model: localizer.meta.model,
        feature_set: localizer.meta.feature_set,
        rows: preds.len(),
        mean_distance_error: mde,
        predictions: &preds,
    };
    let mut table_text = format!(
        "{} ({}): {} rows localized",
        localizer.meta.model.as_str(),
        localizer.meta.feature_set.as_str(),
        preds.len()
    );
    if let Some(m) = mde {
        let _ = write!(table_text, ", mean distance error {m:.4} m");
    }
    table_text.push('\n');
    if args.out.is_none() {
        table_text.push_str(&csv_text);
    }
    ctx.print_summary(&summary, &table_text)?;
    Ok(Outcome::Success)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn wildcards() {
        assert!(wildcard("rssi_*", "rssi_12"));
        assert!(wildcard("a?c", "abc"));
        assert!(!wildcard("rssi_*", "x"));
        assert!(wildcard("*", ""));
        assert!(!wildcard("a*b", "acbd"));
    }
}
