//! `falltool sisfall-prep`: raw SisFall → labelled, split, min-max scaled windows.

use std::collections::BTreeMap;
use std::path::PathBuf;

use anyhow::{Context, Result, bail};
use serde::Serialize;

use super::{FileDoc, Outcome, RunContext};
use crate::formats::windows;
use crate::imu::dataset::{self, LabelCounts, Leakage, SplitSettings};
use crate::imu::source::{self, Trial};
use crate::imu::split::ScalerFit;
use crate::imu::{
    self, ACTIVITIES, Accel, CHANNEL_NAMES, CHANNELS, Ewm, FallWindows, Preprocessing, Resampling,
    SISFALL_RATE_HZ, Smoother, SplitMode, folder,
};
use crate::io::{Manifest, RunOutput, progress_bar};

pub const FILES: &[FileDoc] = &[
    FileDoc {
        path: "ROOT/S{A,E}nn/<Dxx|Fxx>_<subject>_R<nn>.txt (--input ROOT)",
        what: "The SisFall dataset: one folder per subject (SA01-SA23 young, SE01-SE15 \
               elderly), one file per trial, 200 Hz, 9 integers per line ending in ';' \
               (ADXL345 x y z, ITG3200 x y z, MMA8451Q x y z). The folder names the subject \
               (SA15/ holds files named D17_SE15_R0n.txt; they are SA15's and listed in the \
               manifest). Files not ending in .txt and files beside the subject folders \
               (Readme.txt) are ignored.",
    },
    FileDoc {
        path: "OUT/windows.parquet (--out OUT)",
        what: "One row per kept window: subject (str), age_group (young|elderly), activity \
               (F01..D19), description (the activity, from the paper's table), trial (R01..), \
               start_row (u32, row of the resampled trial), label (u8: 1 fall, 0 ADL), split \
               (labeled | d_train | d_test), window (fixed-size list of window x 6 f32, \
               time-major: acc x y z [g], gyro x y z [deg/s], min-max scaled unless \
               --no-scale). LZ4-compressed (Parquet LZ4_RAW), row groups of 16384 windows.",
    },
    FileDoc {
        path: "OUT/fall_trials.parquet",
        what: "Every window of every fall trial (the fall-window rule keeps only some in \
               windows.parquet), same schema and scaling, label 1, the trial's split: with the \
               ADL windows of windows.parquet, the whole stream a deployed detector sees, for \
               fl-sim's streaming evaluation. Not written for --split windows.",
    },
    FileDoc {
        path: "OUT/scaler.json",
        what: "The MinMaxScaler: per-channel data_min, data_max, scale, min, feature_range \
               [-1, 1], the splits it was fitted on (labeled and d_train), whether it was \
               applied to windows.parquet.",
    },
    FileDoc {
        path: "OUT/trials.csv",
        what: "One row per trial: subject, age_group, activity, trial, split, raw_rows, \
               resampled_rows, duration_s, n_windows, kept_windows, impact_s (fall trials: \
               seconds to the peak acceleration magnitude of the resampled, smoothed series; \
               empty for ADLs).",
    },
    FileDoc {
        path: "OUT/manifest.json",
        what: "Every parameter and the resulting preprocessing chain, window counts per split \
               x label and per subject, trials shorter than one window, the leakage measure, \
               skipped files with their errors, the activity table, and each input file's \
               size and SHA-256.",
    },
];

const AFTER_HELP: &str = "\
Examples:
  falltool sisfall-prep --input /data/SisFall --out prep --preset paper
  falltool sisfall-prep --input /data/SisFall --out prep-poly --resample poly --smooth ewm,savgol
  falltool sisfall-prep --input /data/SisFall --out leaky --split windows --json";

#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, clap::ValueEnum)]
#[serde(rename_all = "lowercase")]
pub enum Preset {
    /// The authors' published settings (see --preset).
    Paper,
    /// The paper's settings with the authors' code's split and scaler (see --preset).
    Authors,
    /// The authors' data as their code produced it, int16 overflow included (see --preset).
    #[serde(rename = "authors-exact")]
    AuthorsExact,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, clap::ValueEnum)]
#[serde(rename_all = "lowercase")]
pub enum SmoothStep {
    /// pandas ewm(...).mean() with --ewm-span or --ewm-alpha and --ewm-adjust.
    Ewm,
    /// scipy savgol_filter with --savgol-window and --savgol-order, mode 'interp'.
    Savgol,
    /// No smoothing.
    None,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, clap::ValueEnum)]
#[serde(rename_all = "lowercase")]
pub enum FallWindowRule {
    /// Keep every window of fall trials.
    All,
    /// The authors' rule: keep the windows around the impact (see --momentum-threshold).
    Momentum,
    /// The rule as the authors' Flower App applies it: both tests, without momentum's
    /// fall-back to the gyroscope test (a fall may keep no window).
    MomentumBoth,
}

/// Turn the raw SisFall dataset into labelled, split, normalised windows for fl-sim.
///
/// Each trial is converted to physical units (g = raw·2·range/2^bits; ADXL345 13 bit ±16 g or
/// MMA8451Q 14 bit ±8 g, and the ITG3200 gyroscope 16 bit ±2000 °/s), resampled from 200 Hz
/// to --rate, smoothed by the --smooth steps in order, and cut into windows of --window rows
/// every --step rows (⌊(N − window)/step⌋ + 1 per trial; a trial shorter than one window gives
/// none and is counted). Falls are labelled 1, ADLs 0. With --fall-windows momentum (the
/// authors' rule) only the windows around the impact of a fall are kept. Subjects are split
/// into the paper's labelled cloud set L (--labeled-fraction) and D, D by subject into D_train
/// and D_test (--test-fraction), seeded. A MinMaxScaler to [−1, 1] per channel is fitted on the
/// windows models train on (L ∪ D_train) and applied to all windows. Files are read and
/// processed in parallel (RAYON_NUM_THREADS sets the thread count).
///
/// Defaults are the paper's settings; --preset paper pins them (and refuses processing flags).
#[derive(Debug, Clone, clap::Args, Serialize)]
#[command(after_help = AFTER_HELP)]
pub struct Args {
    /// The SisFall root folder (holding SA01 … SE15).
    #[arg(long, value_name = "DIR")]
    pub input: PathBuf,

    /// Output folder (windows.parquet, scaler.json, trials.csv, manifest.json).
    #[arg(long, value_name = "DIR")]
    pub out: PathBuf,

    /// Replace an existing --out folder.
    #[arg(long)]
    pub force: bool,

    /// paper: the authors' published settings — ADXL345 + gyro, 20 Hz by linear interpolation
    /// on a 50 ms grid (40 rows × 50 ms = the paper's 2 s windows; the paper's text says 50 Hz,
    /// their code does 20 Hz), EWM span 5 adjust=false, no Savitzky–Golay, window 40 step 10,
    /// momentum fall windows, subject split. authors: the same processing with the authors'
    /// code's split (--split authors) and scaler (--scaler-fit d), the protocol their table
    /// came from. authors-exact: authors, with the data their code actually produced —
    /// millisecond stamps stored as int16, which wrap after 32.767 s (--resample linear-int16:
    /// a 100 s trial becomes 65.5 s of interleaved pieces, 128 windows instead of 197), and
    /// their Flower App's fall rule (--fall-windows momentum-both); a replica of their bug for
    /// comparison, never a recommendation. Cannot be combined with the processing flags.
    #[arg(long, value_enum, conflicts_with_all = [
        "accel", "rate", "resample", "smooth", "ewm_span", "ewm_alpha", "ewm_adjust",
        "savgol_window", "savgol_order", "window", "step", "fall_windows", "momentum_threshold",
        "split", "scaler_fit",
    ])]
    pub preset: Option<Preset>,

    /// Accelerometer for the 3 acceleration channels (always with the ITG3200 gyroscope).
    #[arg(long, value_enum, default_value = "adxl345")]
    pub accel: Accel,

    /// Output rate in Hz (SisFall is 200 Hz).
    #[arg(long, default_value_t = 20.0, value_name = "HZ")]
    pub rate: f64,

    /// Resampling method: linear (interpolate on the k/rate grid, the authors' code; for
    /// integer ratios that is every k-th sample, which aliases), poly (anti-aliased, exactly
    /// scipy.signal.resample_poly: Kaiser β = 5 FIR, half-length 10·max(up, down)) or
    /// linear-int16 (linear on the authors' int16 millisecond stamps, which wrap after
    /// 32.767 s, as pandas 2.0.3 ran their code; whole milliseconds per sample only).
    #[arg(long, value_enum, default_value = "linear")]
    pub resample: Resampling,

    /// Smoothing steps, applied in the order given (comma-separated): ewm, savgol, or none.
    #[arg(long, value_enum, value_delimiter = ',', default_value = "ewm")]
    pub smooth: Vec<SmoothStep>,

    /// EWM span s (α = 2/(s + 1)), pandas semantics.
    #[arg(
        long,
        default_value_t = 5.0,
        value_name = "S",
        conflicts_with = "ewm_alpha"
    )]
    pub ewm_span: f64,

    /// EWM smoothing factor α in (0, 1] (instead of --ewm-span).
    #[arg(long, value_name = "A")]
    pub ewm_alpha: Option<f64>,

    /// pandas' adjust: true divides by the decaying weight sum, false is the recursive
    /// y_t = (1 − α)·y_(t−1) + α·x_t.
    #[arg(long, default_value_t = false, action = clap::ArgAction::Set, value_name = "BOOL")]
    pub ewm_adjust: bool,

    /// Savitzky–Golay window length (odd), as scipy.signal.savgol_filter.
    #[arg(long, default_value_t = 5, value_name = "N")]
    pub savgol_window: usize,

    /// Savitzky–Golay polynomial order (< window).
    #[arg(long, default_value_t = 2, value_name = "P")]
    pub savgol_order: usize,

    /// Window length in rows of the resampled series.
    #[arg(long, default_value_t = 40, value_name = "ROWS")]
    pub window: usize,

    /// Rows between consecutive window starts.
    #[arg(long, default_value_t = 10, value_name = "ROWS")]
    pub step: usize,

    /// Which windows of fall trials to keep: all, or momentum (the authors' rule: a window is
    /// kept when its gyroscope momentum — Σ_t |value| averaged over gyro x y z — and its
    /// accelerometer momentum both exceed min + threshold·(max − min) over the trial's
    /// windows; if none passes both, those passing the gyroscope test are kept), or
    /// momentum-both (the same without that fall-back, as the authors' Flower App keeps them).
    #[arg(long, value_enum, default_value = "momentum")]
    pub fall_windows: FallWindowRule,

    /// Threshold of the momentum rule, as a fraction of the trial's momentum range.
    #[arg(long, default_value_t = 0.7, value_name = "F")]
    pub momentum_threshold: f64,

    /// How to split: subjects (the paper's subject-independent protocol), windows (random
    /// window-level split; leaky, for measuring the leak) or authors (the authors' code: their
    /// 16 labelled users by scikit-learn's train_test_split, D_test 15 % of each D user's ADL
    /// windows).
    #[arg(long, value_enum, default_value = "subjects")]
    pub split: SplitMode,

    /// Which windows the min-max scaler is fitted on: training (L ∪ D_train) or d (the users'
    /// data D, as the authors' code does).
    #[arg(long, value_enum, default_value = "training")]
    pub scaler_fit: ScalerFit,

    /// Fraction of subjects (or windows) forming the cloud's labelled set L.
    #[arg(long, default_value_t = 0.3, value_name = "F")]
    pub labeled_fraction: f64,

    /// Fraction of D (subjects or windows outside L) forming D_test; the rest is D_train.
    #[arg(long, default_value_t = 0.15, value_name = "F")]
    pub test_fraction: f64,

    /// Seed of the split (ChaCha8).
    #[arg(long, default_value_t = 42)]
    pub seed: u64,

    /// Write unscaled windows (physical units) to windows.parquet; scaler.json is still
    /// written, marked as not applied.
    #[arg(long)]
    pub no_scale: bool,

    /// Skip malformed files (bad line, unknown activity or subject, empty file) instead of
    /// stopping; they are counted and listed in the manifest.
    #[arg(long)]
    pub skip_bad: bool,
}

/// The highest `--rate`: 10 × the SisFall sensors' 200 Hz.
const MAX_RATE_HZ: f64 = 10.0 * SISFALL_RATE_HZ;

/// The widest `--savgol-window` (25 s at 200 Hz; its hat matrix is 8 MB).
const MAX_SAVGOL_WINDOW: usize = 1001;

/// The most window values (`f32`) a run may hold: 8 GiB. Overlapping windows multiply the
/// series (`--step 1` with a long `--window` holds each sample `--window` times).
const MAX_WINDOW_VALUES: u128 = 1 << 31;

impl Args {
    /// The preprocessing chain the flags (or the preset) ask for.
    pub fn preprocessing(&self) -> Result<Preprocessing> {
        match self.preset {
            Some(Preset::Paper | Preset::Authors) => return Ok(Preprocessing::paper()),
            Some(Preset::AuthorsExact) => return Ok(Preprocessing::authors_exact()),
            None => {}
        }
        if !(self.rate > 0.0 && self.rate.is_finite()) {
            bail!("--rate {}: must be a positive number of Hz", self.rate);
        }
        // Far above the sensor's own rate, resampling invents samples and the output grows
        // without bound (1e9 Hz would take hours and terabytes).
        if self.rate > MAX_RATE_HZ {
            bail!(
                "--rate {}: above {MAX_RATE_HZ} Hz (10 × SisFall's {SISFALL_RATE_HZ} Hz) \
                 resampling only invents samples",
                self.rate
            );
        }
        if self.window == 0 || self.step == 0 {
            bail!("--window and --step must be at least 1");
        }
        if !(0.0..=1.0).contains(&self.momentum_threshold) {
            bail!(
                "--momentum-threshold {} is not in [0, 1]",
                self.momentum_threshold
            );
        }
        let mut smoothing = Vec::new();
        for s in &self.smooth {
            match s {
                SmoothStep::None => {}
                SmoothStep::Ewm => smoothing.push(Smoother::Ewm(match self.ewm_alpha {
                    Some(a) => Ewm::from_alpha(a, self.ewm_adjust).context("--ewm-alpha")?,
                    None => {
                        if self.ewm_span.is_nan() || self.ewm_span < 1.0 {
                            bail!("--ewm-span {} must be at least 1", self.ewm_span);
                        }
                        Ewm::from_span(self.ewm_span, self.ewm_adjust).context("--ewm-span")?
                    }
                })),
                SmoothStep::Savgol => {
                    // The filter's hat matrix is window² numbers.
                    if self.savgol_window > MAX_SAVGOL_WINDOW {
                        bail!(
                            "--savgol-window {} is above {MAX_SAVGOL_WINDOW} samples",
                            self.savgol_window
                        );
                    }
                    if self.savgol_window.is_multiple_of(2)
                        || self.savgol_order >= self.savgol_window
                    {
                        bail!(
                            "--savgol-window {} must be odd and larger than --savgol-order {}",
                            self.savgol_window,
                            self.savgol_order
                        );
                    }
                    smoothing.push(Smoother::Savgol {
                        window: self.savgol_window,
                        order: self.savgol_order,
                    });
                }
            }
        }
        match self.resample {
            Resampling::Poly => {
                imu::signal::poly_ratio(SISFALL_RATE_HZ, self.rate).context("--rate")?;
            }
            Resampling::LinearInt16 => {
                imu::signal::Int16StampResampler::periods_ms(SISFALL_RATE_HZ, self.rate)
                    .with_context(|| {
                        format!("--rate {} with --resample linear-int16", self.rate)
                    })?;
            }
            Resampling::Linear => {}
        }
        Ok(Preprocessing {
            accel: self.accel,
            source_rate_hz: SISFALL_RATE_HZ,
            rate_hz: self.rate,
            resampling: self.resample,
            smoothing,
            window: self.window,
            step: self.step,
            fall_windows: match self.fall_windows {
                FallWindowRule::All => FallWindows::All,
                FallWindowRule::Momentum => FallWindows::Momentum {
                    threshold: self.momentum_threshold,
                },
                FallWindowRule::MomentumBoth => FallWindows::MomentumBoth {
                    threshold: self.momentum_threshold,
                },
            },
        })
    }

    /// The split the flags (or the preset) ask for.
    pub fn split_settings(&self) -> Result<SplitSettings> {
        for (flag, v) in [
            ("--labeled-fraction", self.labeled_fraction),
            ("--test-fraction", self.test_fraction),
        ] {
            if !(0.0..=1.0).contains(&v) {
                bail!("{flag} {v} is not a fraction in [0, 1]");
            }
        }
        let (mode, scaler_fit) = match self.preset {
            Some(Preset::Paper) => (SplitMode::Subjects, ScalerFit::Training),
            Some(Preset::Authors | Preset::AuthorsExact) => (SplitMode::Authors, ScalerFit::D),
            None => (self.split, self.scaler_fit),
        };
        Ok(SplitSettings {
            mode,
            labeled_fraction: self.labeled_fraction,
            test_fraction: self.test_fraction,
            seed: self.seed,
            scaler_fit,
        })
    }
}

/// A file whose name names another subject than its folder.
#[derive(Debug, Clone, Serialize)]
struct NameMismatch {
    file: String,
    subject_in_name: String,
    subject_used: String,
}

/// A file that could not be used, and why.
#[derive(Debug, Clone, Serialize)]
struct BadFile {
    file: String,
    error: String,
}

#[derive(Debug, Serialize)]
struct Summary<'a> {
    input: String,
    out: String,
    trials: usize,
    skipped_files: usize,
    short_trials: usize,
    windows: u64,
    counts: &'a BTreeMap<&'static str, LabelCounts>,
    subjects: &'a BTreeMap<&'static str, Vec<String>>,
    scaler_fitted_on: Vec<&'static str>,
    leakage: &'a Leakage,
}

/// The trials of the input root that could be used, and what was wrong with the others.
struct Loaded {
    trials: Vec<Trial>,
    ignored: Vec<String>,
    skipped: Vec<BadFile>,
    mismatches: Vec<NameMismatch>,
}

/// Finds, hashes (into the manifest) and preprocesses every trial file; a bad file stops the
/// run unless --skip-bad.
fn load(
    args: &Args,
    p: &Preprocessing,
    ctx: &RunContext,
    manifest: &mut Manifest,
) -> Result<Loaded> {
    let (files, ignored) = source::find_trials(&args.input)?;
    if files.is_empty() {
        bail!(
            "no SisFall trial files (SA01/…, SE01/… *.txt) under {}",
            args.input.display()
        );
    }
    ctx.info(format!(
        "sisfall-prep: {} trial files under {}",
        files.len(),
        args.input.display()
    ));
    let bar = progress_bar(files.len() as u64, "trials", ctx.quiet);
    let results = source::load_trials(&files, p, || bar.inc(1));
    bar.finish_and_clear();

    let mut trials = Vec::with_capacity(results.len());
    let mut skipped = Vec::new();
    for ((input, result), f) in results.into_iter().zip(&files) {
        manifest.inputs.extend(input);
        match result.map_err(anyhow::Error::new) {
            Ok(t) => trials.push(t),
            Err(e) if args.skip_bad => {
                let error = e
                    .chain()
                    .skip(1)
                    .map(ToString::to_string)
                    .collect::<Vec<_>>()
                    .join(": ");
                ctx.warn(format!("skipping {}: {error}", f.rel));
                skipped.push(BadFile {
                    file: f.rel.clone(),
                    error,
                });
            }
            Err(e) => return Err(e.context("use --skip-bad to skip malformed files")),
        }
    }
    if trials.is_empty() {
        bail!("no usable trials under {}", args.input.display());
    }
    let mismatches: Vec<NameMismatch> = trials
        .iter()
        .filter_map(|t| {
            t.name_subject.as_ref().map(|s| NameMismatch {
                file: t.file(),
                subject_in_name: s.clone(),
                subject_used: t.name.subject.clone(),
            })
        })
        .collect();
    if !mismatches.is_empty() {
        ctx.warn(format!(
            "{} files name another subject than their folder (e.g. {}); the folder's subject is used",
            mismatches.len(),
            mismatches[0].file
        ));
    }
    Ok(Loaded {
        trials,
        ignored,
        skipped,
        mismatches,
    })
}

/// Why a prep holds no window at all, naming the flag to change: an empty prep folder is of
/// no use to any later step.
fn no_windows_reason(trials: &[Trial], p: &Preprocessing) -> String {
    let longest = trials
        .iter()
        .map(|t| t.processed.series.len())
        .max()
        .unwrap_or(0);
    if longest < p.window {
        format!(
            "no windows at all: --window {} is longer than every trial (the longest has {longest} \
             samples at --rate {} Hz); lower --window or raise --rate",
            p.window, p.rate_hz
        )
    } else {
        format!(
            "no windows at all: every window of the {} trials was dropped (see --fall-windows and \
             --momentum-threshold)",
            trials.len()
        )
    }
}

pub fn run(args: Args, ctx: &RunContext) -> Result<Outcome> {
    let p = args.preprocessing()?;
    let split = args.split_settings()?;
    let scale = !args.no_scale;
    let mut run = RunOutput::create(
        &args.out,
        args.force,
        "sisfall-prep",
        &args,
        Some(args.seed),
    )?;
    let loaded = load(&args, &p, ctx, run.manifest())?;
    let trials = &loaded.trials;
    let values: u128 = trials
        .iter()
        .map(|t| t.processed.kept.len() as u128)
        .sum::<u128>()
        * (p.window * imu::CHANNELS) as u128;
    if values > MAX_WINDOW_VALUES {
        bail!(
            "--window {} --step {}: the windows would hold {values} values ({} GiB); use a \
             larger --step",
            p.window,
            p.step,
            (values * 4) >> 30
        );
    }
    let d = dataset::build(trials, &p, &split, scale);
    if d.windows() == 0 {
        bail!("{}", no_windows_reason(trials, &p));
    }
    if d.scaler.n_samples_seen == 0 {
        ctx.warn("no training windows: the scaler is the identity on [-1, 1]");
    }
    // Legal values that leave a split empty are almost always a slip: say which flag did it.
    if d.windows() > 0 {
        for (split, flag) in [
            ("labeled", "--labeled-fraction"),
            ("d_train", "--test-fraction / --labeled-fraction"),
            ("d_test", "--test-fraction"),
        ] {
            let n = d.counts.get(split).map_or(0, |c| c.fall + c.adl);
            if n == 0 {
                ctx.warn(format!(
                    "split {split} is empty (see {flag}): fl-sim cannot train or test on it"
                ));
            }
        }
    }
    let n_kept = d.windows();
    let fitted_on = d.fitted_on.clone();
    if let Some((columns, values)) = dataset::fall_trial_windows(trials, &p, &d, &split, scale) {
        let path = run.path_for("fall_trials.parquet");
        windows::write(&path, columns, p.window * CHANNELS, values)?;
    }
    let path = run.path_for("windows.parquet");
    windows::write(&path, d.columns, p.window * CHANNELS, d.values)?;
    let scaler_doc = folder::scaler_json(&d.scaler, &fitted_on, split.mode, scale);
    run.write_json("scaler.json", &scaler_doc)?;
    let trials_csv = folder::trials_csv(&d.trial_rows).context("cannot write trials.csv")?;
    run.write("trials.csv", &trials_csv)?;

    run.detail("preset", args.preset);
    run.detail("preprocessing", &p);
    run.detail("channels", CHANNEL_NAMES);
    run.detail(
        "window_layout",
        "time-major: window[t * 6 + c], c = acc x y z [g], gyro x y z [deg/s]",
    );
    run.detail("split", split.mode);
    if split.mode == SplitMode::Authors {
        run.detail(
            "split_note",
            "the authors' split: L = the 40 % part of scikit-learn's train_test_split of the user \
             numbers (random_state 42); D_test = 15 % of each D user's ADL windows, so D_test \
             shares trials with D_train as in the authors' code (see leakage)",
        );
    }
    if split.mode == SplitMode::Windows {
        run.detail(
            "split_warning",
            "window-level split: overlapping windows of one trial are on both sides (leaky); see leakage",
        );
    }
    run.detail("scaled", scale);
    run.detail("scaler_fitted_on", &fitted_on);
    run.detail("trials", trials.len());
    run.detail("windows", n_kept);
    run.detail("counts", &d.counts);
    run.detail("subjects_by_split", &d.subjects_by_split);
    run.detail("per_subject", &d.per_subject);
    run.detail("short_trials", &d.short_trials);
    run.detail("skipped_files", &loaded.skipped);
    run.detail("ignored_files", &loaded.ignored);
    run.detail("subject_name_mismatches", &loaded.mismatches);
    run.detail("leakage", &d.leakage);
    run.detail("activities", ACTIVITIES);
    let dir = run.commit()?;
    ctx.info(format!("wrote {}", dir.display()));

    let summary = Summary {
        input: args.input.display().to_string(),
        out: dir.display().to_string(),
        trials: trials.len(),
        skipped_files: loaded.skipped.len(),
        short_trials: d.short_trials.len(),
        windows: n_kept as u64,
        counts: &d.counts,
        subjects: &d.subjects_by_split,
        scaler_fitted_on: fitted_on,
        leakage: &d.leakage,
    };
    ctx.print_summary(&summary, &render_table(&summary, &p))?;
    Ok(Outcome::Success)
}

fn render_table(s: &Summary<'_>, p: &Preprocessing) -> String {
    use std::fmt::Write;
    let mut t = String::new();
    let _ = writeln!(
        t,
        "sisfall-prep: {} trials ({} skipped, {} shorter than one window) -> {} windows of {} rows at {} Hz",
        s.trials, s.skipped_files, s.short_trials, s.windows, p.window, p.rate_hz
    );
    let _ = writeln!(
        t,
        "  {:<8} {:>10} {:>10} {:>10}  subjects",
        "split", "fall", "adl", "total"
    );
    for (name, c) in s.counts {
        let subjects = s.subjects.get(name).map_or(String::new(), |v| v.join(" "));
        let _ = writeln!(
            t,
            "  {:<8} {:>10} {:>10} {:>10}  {}",
            name,
            c.fall,
            c.adl,
            c.fall + c.adl,
            subjects
        );
    }
    let _ = writeln!(t, "  scaler fitted on: {}", s.scaler_fitted_on.join(" + "));
    if s.leakage.d_test_windows_sharing_a_trial_with_training > 0 {
        let _ = writeln!(
            t,
            "  LEAKY split: {} of {} d_test windows share a trial with training windows ({} overlap one)",
            s.leakage.d_test_windows_sharing_a_trial_with_training,
            s.leakage.d_test_windows,
            s.leakage.d_test_windows_overlapping_training_windows
        );
    }
    let _ = writeln!(t, "  output: {}", s.out);
    t
}
