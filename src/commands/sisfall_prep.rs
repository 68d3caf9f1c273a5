//! `falltool sisfall-prep`: raw SisFall → labelled, split, min-max scaled windows.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use anyhow::{Context, Result, bail};
use polars::io::parquet::write::{ParquetCompression, StatisticsOptions, get_encodings};
use polars::prelude::{
    ArrayChunked, Column, CompatLevel, DataFrame, DataType, Float32Chunked, IntoColumn, IntoSeries,
    ParquetWriter, SchemaExt,
};
use polars_parquet::parquet::CowBuffer;
use polars_parquet::parquet::page::{DataPage, DataPageHeader, DataPageHeaderV1};
use polars_parquet::parquet::schema::Repetition;
use polars_parquet::parquet::schema::types::PrimitiveType as ParquetPrimitiveType;
use polars_parquet::parquet::statistics::PrimitiveStatistics;
use polars_parquet::read::ParquetError;
use polars_parquet::write::{
    CompressedPage, Compressor, Descriptor, Encoding, Page, ParquetPhysicalType, ParquetType,
    Version, WriteOptions, array_to_columns,
};
use rayon::prelude::*;
use serde::Serialize;

use super::{FileDoc, Outcome, RunContext};
use crate::imu::{
    self, ACTIVITIES, Accel, CHANNEL_NAMES, CHANNELS, Ewm, FallWindows, MinMaxScaler,
    Preprocessing, ProcessedTrial, Resampling, SISFALL_RATE_HZ, Smoother, Split, TrialName,
};
use crate::io::{InputFile, Manifest, OutputDir, progress_bar};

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
        path: "OUT/scaler.json",
        what: "The MinMaxScaler: per-channel data_min, data_max, scale, min, feature_range \
               [-1, 1], the splits it was fitted on (labeled and d_train), whether it was \
               applied to windows.parquet.",
    },
    FileDoc {
        path: "OUT/trials.csv",
        what: "One row per trial: subject, age_group, activity, trial, split, raw_rows, \
               resampled_rows, duration_s, n_windows, kept_windows.",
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
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, clap::ValueEnum)]
#[serde(rename_all = "lowercase")]
pub enum SplitMode {
    /// Subject-independent: each subject's windows all land in one of L, D_train, D_test.
    Subjects,
    /// Each window assigned at random (LEAKY: overlapping windows of one trial land on both
    /// sides; the manifest measures the leak).
    Windows,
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
    /// momentum fall windows, subject split. Cannot be combined with the processing flags.
    #[arg(long, value_enum, conflicts_with_all = [
        "accel", "rate", "resample", "smooth", "ewm_span", "ewm_alpha", "ewm_adjust",
        "savgol_window", "savgol_order", "window", "step", "fall_windows", "momentum_threshold",
        "split",
    ])]
    pub preset: Option<Preset>,

    /// Accelerometer for the 3 acceleration channels (always with the ITG3200 gyroscope).
    #[arg(long, value_enum, default_value = "adxl345")]
    pub accel: Accel,

    /// Output rate in Hz (SisFall is 200 Hz).
    #[arg(long, default_value_t = 20.0, value_name = "HZ")]
    pub rate: f64,

    /// Resampling method: linear (interpolate on the k/rate grid, the authors' code; for
    /// integer ratios that is every k-th sample, which aliases) or poly (anti-aliased, exactly
    /// scipy.signal.resample_poly: Kaiser β = 5 FIR, half-length 10·max(up, down)).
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
    /// windows; if none passes both, those passing the gyroscope test are kept).
    #[arg(long, value_enum, default_value = "momentum")]
    pub fall_windows: FallWindowRule,

    /// Threshold of the momentum rule, as a fraction of the trial's momentum range.
    #[arg(long, default_value_t = 0.7, value_name = "F")]
    pub momentum_threshold: f64,

    /// How to split: subjects (the paper's subject-independent protocol) or windows (random
    /// window-level split; leaky, for measuring the leak).
    #[arg(long, value_enum, default_value = "subjects")]
    pub split: SplitMode,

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

impl Args {
    /// The preprocessing chain the flags (or the preset) ask for.
    pub fn preprocessing(&self) -> Result<Preprocessing> {
        if self.preset == Some(Preset::Paper) {
            return Ok(Preprocessing::paper());
        }
        if !(self.rate > 0.0 && self.rate.is_finite()) {
            bail!("--rate {}: must be a positive number of Hz", self.rate);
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
        if self.resample == Resampling::Poly {
            imu::signal::poly_ratio(SISFALL_RATE_HZ, self.rate).context("--rate")?;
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
            },
        })
    }

    fn split_mode(&self) -> SplitMode {
        if self.preset == Some(Preset::Paper) {
            SplitMode::Subjects
        } else {
            self.split
        }
    }
}

/// A trial file found under the input root.
struct TrialFile {
    path: PathBuf,
    /// Path relative to the root, for messages and the manifest ("SA01/F01_SA01_R01.txt").
    rel: String,
    folder_subject: String,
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

struct Trial {
    name: TrialName,
    /// The subject in the file name, when it differs from the folder's.
    name_subject: Option<String>,
    raw_rows: usize,
    processed: ProcessedTrial,
}

/// Lists the trial files: every non-hidden folder of the root is a subject folder.
fn find_trials(root: &Path) -> Result<(Vec<TrialFile>, Vec<String>)> {
    let mut entries: Vec<_> = std::fs::read_dir(root)
        .with_context(|| format!("cannot read the SisFall folder {}", root.display()))?
        .collect::<std::io::Result<_>>()
        .with_context(|| format!("cannot list {}", root.display()))?;
    entries.sort_by_key(|e| e.file_name());
    let mut files = Vec::new();
    let mut ignored = Vec::new();
    for e in entries {
        let name = e.file_name().to_string_lossy().into_owned();
        if name.starts_with('.') || !e.path().is_dir() {
            continue;
        }
        let mut inner: Vec<_> = std::fs::read_dir(e.path())
            .with_context(|| format!("cannot read {}", e.path().display()))?
            .collect::<std::io::Result<_>>()
            .with_context(|| format!("cannot list {}", e.path().display()))?;
        inner.sort_by_key(|f| f.file_name());
        for f in inner {
            let fname = f.file_name().to_string_lossy().into_owned();
            let rel = format!("{name}/{fname}");
            if fname.starts_with('.') {
                continue;
            }
            if !fname.ends_with(".txt") || !f.path().is_file() {
                ignored.push(rel);
                continue;
            }
            files.push(TrialFile {
                path: f.path(),
                rel,
                folder_subject: name.clone(),
            });
        }
    }
    Ok((files, ignored))
}

/// Per-thread buffers reused from file to file (no allocation, and no fresh pages to fault
/// in, per file).
#[derive(Default)]
struct Buffers {
    bytes: Vec<u8>,
    raw: Vec<[i32; imu::COLUMNS]>,
}

fn read_into(path: &Path, bytes: &mut Vec<u8>) -> std::io::Result<()> {
    use std::io::Read;
    bytes.clear();
    std::fs::File::open(path)?.read_to_end(bytes)?;
    Ok(())
}

/// Reads, checks, hashes and preprocesses one trial file (hashing and parsing while its bytes
/// are in cache).
fn load_trial(
    f: &TrialFile,
    p: &Preprocessing,
    buffers: &mut Buffers,
) -> (Option<InputFile>, Result<Trial>) {
    let Buffers { bytes, raw } = buffers;
    match read_into(&f.path, bytes) {
        Ok(()) => {}
        Err(e) => {
            return (
                None,
                Err(anyhow::Error::new(e).context(format!("cannot read {}", f.path.display()))),
            );
        }
    };
    let input = InputFile::from_bytes(&f.path, bytes);
    let result = (|| {
        let file_name = f.path.file_name().unwrap_or_default().to_string_lossy();
        let mut name = imu::parse_trial_name(&file_name)?;
        let folder_age = imu::catalog::subject_age_group(&f.folder_subject)
            .ok_or_else(|| imu::catalog::NameError::UnknownSubject(f.folder_subject.clone()))?;
        // The real dataset has SA15/D17_SE15_R0*.txt: SA15's car trials (SA15 has no others,
        // and SE15/ has its own, different, D17 files), so the folder names the subject.
        let name_subject = (name.subject != f.folder_subject).then(|| {
            let s = std::mem::replace(&mut name.subject, f.folder_subject.clone());
            name.age_group = folder_age;
            s
        });
        p.parse(bytes, raw)?;
        let processed = imu::process_trial(raw, name.activity.is_fall(), p)?;
        Ok::<_, anyhow::Error>(Trial {
            name,
            name_subject,
            raw_rows: raw.len(),
            processed,
        })
    })()
    .with_context(|| format!("bad SisFall file {}", f.path.display()));
    (Some(input), result)
}

#[derive(Debug, Default, Clone, Copy, Serialize)]
struct LabelCounts {
    fall: u64,
    adl: u64,
}

impl LabelCounts {
    fn add(&mut self, label: u8, n: u64) {
        if label == 1 {
            self.fall += n;
        } else {
            self.adl += n;
        }
    }
}

#[derive(Debug, Serialize)]
struct SubjectCounts {
    age_group: &'static str,
    /// The subject's split (subject split only).
    #[serde(skip_serializing_if = "Option::is_none")]
    split: Option<&'static str>,
    trials: u64,
    windows: LabelCounts,
}

/// How much a window-level split leaks: test windows that share a trial, or samples, with a
/// training window.
#[derive(Debug, Default, Serialize)]
struct Leakage {
    d_test_windows: u64,
    /// D_test windows whose trial also has windows in L or D_train.
    d_test_windows_sharing_a_trial_with_training: u64,
    /// D_test windows that share at least one sample with a window in L or D_train.
    d_test_windows_overlapping_training_windows: u64,
    /// Subjects with windows both in D_test and in L ∪ D_train.
    subjects_on_both_sides: u64,
}

#[derive(Debug, Serialize)]
struct Summary {
    input: String,
    out: String,
    trials: usize,
    skipped_files: usize,
    short_trials: usize,
    windows: u64,
    counts: BTreeMap<&'static str, LabelCounts>,
    subjects: BTreeMap<&'static str, Vec<String>>,
    scaler_fitted_on: Vec<&'static str>,
    leakage: Leakage,
}

pub fn run(args: Args, ctx: &RunContext) -> Result<Outcome> {
    let p = args.preprocessing()?;
    for (flag, v) in [
        ("--labeled-fraction", args.labeled_fraction),
        ("--test-fraction", args.test_fraction),
    ] {
        if !(0.0..=1.0).contains(&v) {
            bail!("{flag} {v} is not a fraction in [0, 1]");
        }
    }
    let split_mode = args.split_mode();
    let output = OutputDir::create(&args.out, args.force)?;
    let mut manifest = Manifest::start("sisfall-prep", &args, Some(args.seed));

    let (files, ignored) = find_trials(&args.input)?;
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

    // Read, hash, parse and preprocess every file in parallel; order is kept by collect.
    let bar = progress_bar(files.len() as u64, "trials", ctx.quiet);
    let results: Vec<(Option<InputFile>, Result<Trial>)> = files
        .par_iter()
        .map_init(Buffers::default, |buffers, f| {
            let r = load_trial(f, &p, buffers);
            bar.inc(1);
            r
        })
        .collect();
    bar.finish_and_clear();

    let mut trials: Vec<Trial> = Vec::with_capacity(results.len());
    let mut skipped: Vec<BadFile> = Vec::new();
    for ((input, result), f) in results.into_iter().zip(&files) {
        if let Some(i) = input {
            manifest.inputs.push(i);
        }
        match result {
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
                file: format!(
                    "{}/{}_{}_{}.txt",
                    t.name.subject, t.name.activity.code, s, t.name.trial
                ),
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

    // Splits.
    let subject_split = imu::split_subjects(
        trials.iter().map(|t| t.name.subject.as_str()),
        args.labeled_fraction,
        args.test_fraction,
        args.seed,
    );
    // Window order: trials in file order, windows by index.
    let n_kept: usize = trials.iter().map(|t| t.processed.kept.len()).sum();
    let window_splits: Vec<Split> = match split_mode {
        SplitMode::Subjects => trials
            .iter()
            .flat_map(|t| {
                let s = subject_split[&t.name.subject];
                std::iter::repeat_n(s, t.processed.kept.len())
            })
            .collect(),
        SplitMode::Windows => {
            imu::split_windows(n_kept, args.labeled_fraction, args.test_fraction, args.seed)
        }
    };

    // Fit the scaler on the windows models train on (L ∪ D_train), in parallel per trial.
    let offsets: Vec<usize> = trials
        .iter()
        .scan(0usize, |acc, t| {
            let o = *acc;
            *acc += t.processed.kept.len();
            Some(o)
        })
        .collect();
    let range = (-1.0, 1.0);
    let mut scaler = trials
        .par_iter()
        .zip(&offsets)
        .map(|(t, &off)| {
            let mut s = MinMaxScaler::new(CHANNELS, range);
            for (j, &w) in t.processed.kept.iter().enumerate() {
                if window_splits[off + j].is_training() {
                    for row in t.processed.window(w, &p) {
                        s.observe(row);
                    }
                }
            }
            s
        })
        .reduce(
            || MinMaxScaler::new(CHANNELS, range),
            |mut a, b| {
                a.merge(&b);
                a
            },
        );
    scaler.finish();
    if scaler.n_samples_seen == 0 {
        ctx.warn("no training windows: the scaler is the identity on [-1, 1]");
    }

    // Windows, scaled to f32, time-major × channel.
    let width = p.window * CHANNELS;
    let scale = !args.no_scale;
    // One allocation for all windows; each trial fills its own slice in parallel.
    let mut values = vec![0f32; n_kept * width];
    {
        let mut slices: Vec<&mut [f32]> = Vec::with_capacity(trials.len());
        let mut rest = values.as_mut_slice();
        for t in &trials {
            let (head, tail) =
                std::mem::take(&mut rest).split_at_mut(t.processed.kept.len() * width);
            slices.push(head);
            rest = tail;
        }
        trials
            .par_iter()
            .zip(slices.into_par_iter())
            .for_each(|(t, out)| {
                let mut k = 0;
                for &w in &t.processed.kept {
                    for row in t.processed.window(w, &p) {
                        for (c, &x) in row.iter().enumerate() {
                            let y = if scale {
                                scaler.transform_value(c, x)
                            } else {
                                x
                            };
                            out[k] = y as f32;
                            k += 1;
                        }
                    }
                }
            });
    }

    // Per-window metadata columns.
    let mut col_subject = Vec::with_capacity(n_kept);
    let mut col_age = Vec::with_capacity(n_kept);
    let mut col_activity = Vec::with_capacity(n_kept);
    let mut col_description = Vec::with_capacity(n_kept);
    let mut col_trial = Vec::with_capacity(n_kept);
    let mut col_start = Vec::with_capacity(n_kept);
    let mut col_label = Vec::with_capacity(n_kept);
    let mut col_split = Vec::with_capacity(n_kept);
    let mut counts: BTreeMap<&'static str, LabelCounts> = Split::ALL
        .iter()
        .map(|s| (s.as_str(), LabelCounts::default()))
        .collect();
    let mut per_subject: BTreeMap<String, SubjectCounts> = BTreeMap::new();
    let mut leakage = Leakage::default();
    let mut test_subjects = std::collections::BTreeSet::new();
    let mut train_subjects = std::collections::BTreeSet::new();
    let mut trial_rows: Vec<TrialRow> = Vec::with_capacity(trials.len());
    let mut short_trials: Vec<String> = Vec::new();
    for (t, &off) in trials.iter().zip(&offsets) {
        let label = t.name.activity.label();
        let kept = &t.processed.kept;
        let splits = &window_splits[off..off + kept.len()];
        let entry = per_subject
            .entry(t.name.subject.clone())
            .or_insert_with(|| SubjectCounts {
                age_group: t.name.age_group.as_str(),
                split: (split_mode == SplitMode::Subjects)
                    .then(|| subject_split[&t.name.subject].as_str()),
                trials: 0,
                windows: LabelCounts::default(),
            });
        entry.trials += 1;
        entry.windows.add(label, kept.len() as u64);
        for (&w, &s) in kept.iter().zip(splits) {
            col_subject.push(t.name.subject.as_str());
            col_age.push(t.name.age_group.as_str());
            col_activity.push(t.name.activity.code);
            col_description.push(t.name.activity.description);
            col_trial.push(t.name.trial.as_str());
            col_start.push((w * p.step) as u32);
            col_label.push(label);
            col_split.push(s.as_str());
            if let Some(c) = counts.get_mut(s.as_str()) {
                c.add(label, 1);
            }
            if s.is_training() {
                train_subjects.insert(t.name.subject.as_str());
            } else {
                test_subjects.insert(t.name.subject.as_str());
            }
        }
        // Leakage: within a trial, a test window leaks if a training window exists in the trial,
        // and more so if the two share samples (|start difference| < window).
        let train_starts: Vec<usize> = kept
            .iter()
            .zip(splits)
            .filter(|(_, s)| s.is_training())
            .map(|(&w, _)| w * p.step)
            .collect();
        for (&w, s) in kept.iter().zip(splits) {
            if *s != Split::DTest {
                continue;
            }
            leakage.d_test_windows += 1;
            if !train_starts.is_empty() {
                leakage.d_test_windows_sharing_a_trial_with_training += 1;
            }
            let start = w * p.step;
            if train_starts.iter().any(|&ts| ts.abs_diff(start) < p.window) {
                leakage.d_test_windows_overlapping_training_windows += 1;
            }
        }
        let rel = format!(
            "{}/{}_{}_{}.txt",
            t.name.subject,
            t.name.activity.code,
            t.name_subject.as_deref().unwrap_or(&t.name.subject),
            t.name.trial
        );
        if t.processed.n_windows == 0 {
            short_trials.push(rel);
        }
        trial_rows.push(TrialRow {
            subject: t.name.subject.clone(),
            age_group: t.name.age_group.as_str(),
            activity: t.name.activity.code,
            trial: t.name.trial.clone(),
            split: match split_mode {
                SplitMode::Subjects => subject_split[&t.name.subject].as_str(),
                SplitMode::Windows => "mixed",
            },
            raw_rows: t.raw_rows,
            resampled_rows: t.processed.series.len(),
            duration_s: t.raw_rows as f64 / SISFALL_RATE_HZ,
            n_windows: t.processed.n_windows,
            kept_windows: kept.len(),
        });
    }
    leakage.subjects_on_both_sides = test_subjects.intersection(&train_subjects).count() as u64;

    // windows.parquet
    let window_col = {
        let flat = Float32Chunked::from_vec("window".into(), values);
        let chunks = flat.rechunk().chunks().clone();
        ArrayChunked::from_aligned_values(
            "window".into(),
            &DataType::Float32,
            width,
            chunks,
            n_kept,
        )
        .into_series()
    };
    let df = DataFrame::new(
        n_kept,
        vec![
            Column::new("subject".into(), col_subject),
            Column::new("age_group".into(), col_age),
            Column::new("activity".into(), col_activity),
            Column::new("description".into(), col_description),
            Column::new("trial".into(), col_trial),
            Column::new("start_row".into(), col_start),
            Column::new("label".into(), col_label),
            Column::new("split".into(), col_split),
            window_col.into_column(),
        ],
    )
    .context("cannot assemble the windows table")?;
    {
        let path = output.path("windows.parquet");
        let file = std::fs::File::create(&path)
            .with_context(|| format!("cannot create {}", path.display()))?;
        write_parquet(&df, std::io::BufWriter::new(file))
            .with_context(|| format!("cannot write {}", path.display()))?;
    }
    manifest.add_output("windows.parquet");

    // scaler.json
    let fitted_on: Vec<&'static str> = Split::ALL
        .iter()
        .filter(|s| s.is_training())
        .map(|s| s.as_str())
        .collect();
    let scaler_doc = serde_json::json!({
        "kind": "MinMaxScaler (scikit-learn semantics: x' = x * scale + min)",
        "channels": CHANNEL_NAMES,
        "feature_range": [scaler.feature_range.0, scaler.feature_range.1],
        "data_min": scaler.data_min,
        "data_max": scaler.data_max,
        "scale": scaler.scale,
        "min": scaler.min,
        "n_samples_seen": scaler.n_samples_seen,
        "fitted_on": fitted_on,
        "split": split_mode,
        "applied": scale,
    });
    output.write_json("scaler.json", &scaler_doc)?;
    manifest.add_output("scaler.json");

    // trials.csv
    {
        let mut w = csv::Writer::from_writer(Vec::new());
        for r in &trial_rows {
            w.serialize(r).context("cannot write trials.csv")?;
        }
        let bytes = w.into_inner().context("cannot write trials.csv")?;
        output.write("trials.csv", &bytes)?;
    }
    manifest.add_output("trials.csv");

    let subjects_by_split: BTreeMap<&'static str, Vec<String>> = match split_mode {
        SplitMode::Subjects => Split::ALL
            .iter()
            .map(|s| {
                (
                    s.as_str(),
                    subject_split
                        .iter()
                        .filter(|(_, v)| *v == s)
                        .map(|(k, _)| k.clone())
                        .collect(),
                )
            })
            .collect(),
        SplitMode::Windows => BTreeMap::new(),
    };
    manifest.detail("preset", args.preset);
    manifest.detail("preprocessing", &p);
    manifest.detail("channels", CHANNEL_NAMES);
    manifest.detail(
        "window_layout",
        "time-major: window[t * 6 + c], c = acc x y z [g], gyro x y z [deg/s]",
    );
    manifest.detail("split", split_mode);
    if split_mode == SplitMode::Windows {
        manifest.detail(
            "split_warning",
            "window-level split: overlapping windows of one trial are on both sides (leaky); see leakage",
        );
    }
    manifest.detail("scaled", scale);
    manifest.detail("scaler_fitted_on", &fitted_on);
    manifest.detail("trials", trials.len());
    manifest.detail("windows", n_kept);
    manifest.detail("counts", &counts);
    manifest.detail("subjects_by_split", &subjects_by_split);
    manifest.detail("per_subject", &per_subject);
    manifest.detail("short_trials", &short_trials);
    manifest.detail("skipped_files", &skipped);
    manifest.detail("ignored_files", &ignored);
    manifest.detail("subject_name_mismatches", &mismatches);
    manifest.detail("leakage", &leakage);
    manifest.detail("activities", ACTIVITIES);
    manifest.finish();
    output.write_json("manifest.json", &manifest)?;
    let dir = output.commit()?;
    ctx.info(format!("wrote {}", dir.display()));

    let summary = Summary {
        input: args.input.display().to_string(),
        out: dir.display().to_string(),
        trials: trials.len(),
        skipped_files: skipped.len(),
        short_trials: short_trials.len(),
        windows: n_kept as u64,
        counts,
        subjects: subjects_by_split,
        scaler_fitted_on: fitted_on,
        leakage,
    };
    ctx.print_summary(&summary, &render_table(&summary, &p))?;
    Ok(Outcome::Success)
}

/// Rows per row group of windows.parquet: 16 Ki windows of 40 × 6 f32 are 15 MiB, so the full
/// dataset has 7 row groups, encoded and compressed in parallel.
const ROW_GROUP_ROWS: usize = 16 * 1024;

/// windows.parquet's compression: LZ4 (the Parquet `LZ4_RAW` codec, read by pyarrow, pandas,
/// polars, DuckDB and Spark). The overlapping windows repeat each sample 4 times 720 bytes
/// apart, which LZ4 finds as well as zstd does, several times faster.
const PARQUET_COMPRESSION: ParquetCompression = ParquetCompression::Lz4Raw;

/// Writes `df` as Parquet with polars' encoder, one row group of [`ROW_GROUP_ROWS`] per rayon
/// task (polars' own `ParquetWriter::finish` encodes and compresses the pages of a file on one
/// thread); the row groups are then written in order. The pages of the `window` column are
/// built by [`fixed_size_list_pages`]; the schema is polars', so readers see the same
/// FixedSizeList column.
fn write_parquet(df: &DataFrame, sink: impl std::io::Write) -> Result<()> {
    let compression = PARQUET_COMPRESSION;
    let statistics = StatisticsOptions::default();
    let mut writer = ParquetWriter::new(sink)
        .with_compression(compression)
        .with_statistics(statistics)
        .batched(df.schema())?;
    let options = WriteOptions {
        statistics,
        version: Version::V1,
        compression: compression.into(),
        data_page_size: None,
    };
    let encodings = get_encodings(&df.schema().to_arrow(CompatLevel::newest()));
    let fields = writer.parquet_schema().fields().to_vec();
    let windows = window_column(df, &fields);
    let groups: Vec<(usize, usize)> = (0..df.height())
        .step_by(ROW_GROUP_ROWS)
        .map(|start| (start, ROW_GROUP_ROWS.min(df.height() - start)))
        .collect();
    let encoded = groups
        .par_iter()
        .map(
            |&(start, len)| -> Result<(usize, Vec<Vec<CompressedPage>>)> {
                let chunk = df.slice(start as i64, len);
                let mut columns = Vec::with_capacity(fields.len());
                for batch in chunk.iter_chunks(CompatLevel::newest(), false) {
                    for (i, ((array, parquet_type), encoding)) in batch
                        .columns()
                        .iter()
                        .zip(&fields)
                        .zip(encodings.iter())
                        .enumerate()
                    {
                        let pages: Vec<Result<Page, ParquetError>> = match &windows {
                            Some(w) if w.index == i => w.pages(start, len)?,
                            _ => array_to_columns(array, parquet_type.clone(), options, encoding)?
                                .into_iter()
                                .flatten()
                                .map(|page| {
                                    page.map_err(|e| {
                                        ParquetError::FeatureNotSupported(e.to_string())
                                    })
                                })
                                .collect(),
                        };
                        columns.push(
                            Compressor::new_from_vec(
                                pages.into_iter(),
                                options.compression,
                                Vec::new(),
                            )
                            .collect::<Result<Vec<_>, _>>()?,
                        );
                    }
                }
                Ok((len, columns))
            },
        )
        .collect::<Result<Vec<_>>>()?;
    for (rows, columns) in &encoded {
        writer.write_row_group(*rows as u64, columns)?;
    }
    writer.finish()?;
    Ok(())
}

/// The `window` column when it is a FixedSizeList of f32 in one chunk under the Parquet schema
/// polars gives it (a list group over one float leaf: one repetition level).
struct WindowColumn {
    index: usize,
    width: usize,
    /// The list's values (all windows, row-major), sharing the DataFrame's buffer.
    values: polars::prelude::Series,
    leaf: ParquetPrimitiveType,
    max_def_level: i16,
}

fn window_column(df: &DataFrame, fields: &[ParquetType]) -> Option<WindowColumn> {
    let index = df.get_column_index("window")?;
    let column = df.column("window").ok()?;
    let width = match column.dtype() {
        DataType::Array(inner, width) if **inner == DataType::Float32 => *width,
        _ => return None,
    };
    let values = column.array().ok()?.get_inner();
    values.f32().ok()?.cont_slice().ok()?;
    if column.null_count() != 0 || values.null_count() != 0 {
        return None;
    }
    // Levels along the path from the column to its leaf.
    let (mut def, mut rep, mut node) = (0i16, 0i16, fields.get(index)?);
    let leaf = loop {
        match node.get_field_info().repetition {
            Repetition::Optional => def += 1,
            Repetition::Repeated => (def, rep) = (def + 1, rep + 1),
            Repetition::Required => {}
        }
        match node {
            ParquetType::PrimitiveType(leaf) => break leaf.clone(),
            ParquetType::GroupType { fields, .. } if fields.len() == 1 => node = &fields[0],
            ParquetType::GroupType { .. } => return None,
        }
    };
    (rep == 1 && leaf.physical_type == ParquetPhysicalType::Float).then_some(WindowColumn {
        index,
        width,
        values,
        leaf,
        max_def_level: def,
    })
}

impl WindowColumn {
    /// The data pages of rows `start..start + rows`.
    fn pages(&self, start: usize, rows: usize) -> Result<Vec<Result<Page, ParquetError>>> {
        let values = self.values.f32()?.cont_slice()?;
        let values = &values[start * self.width..(start + rows) * self.width];
        Ok(fixed_size_list_pages(
            values,
            self.width,
            &self.leaf,
            self.max_def_level,
        ))
    }
}

/// Parquet v1 data pages (about 1 MiB of values each) of a column of fixed-size lists of `width`
/// f32 without nulls: repetition levels 0 then `width − 1` times 1 per row and definition levels
/// all at the maximum, both as RLE runs, then the PLAIN values, with min/max/null-count page
/// statistics. The same column polars' encoder writes, without deriving the levels value by
/// value (Dremel), three times over.
fn fixed_size_list_pages(
    values: &[f32],
    width: usize,
    leaf: &ParquetPrimitiveType,
    max_def_level: i16,
) -> Vec<Result<Page, ParquetError>> {
    /// One RLE run of the hybrid encoding: ULEB128(count << 1), then the value in one byte
    /// (levels here fit in one byte's bit width).
    fn run(buf: &mut Vec<u8>, count: usize, value: u8) {
        let mut header = (count as u64) << 1;
        loop {
            let byte = (header & 0x7f) as u8;
            header >>= 7;
            if header == 0 {
                buf.push(byte);
                break;
            }
            buf.push(byte | 0x80);
        }
        buf.push(value);
    }
    /// Levels of a v1 page: a little-endian u32 byte length, then the runs.
    fn levels(buf: &mut Vec<u8>, runs: impl FnOnce(&mut Vec<u8>)) {
        let at = buf.len();
        buf.extend_from_slice(&[0; 4]);
        runs(buf);
        let len = (buf.len() - at - 4) as u32;
        buf[at..at + 4].copy_from_slice(&len.to_le_bytes());
    }
    let width = width.max(1);
    let rows_per_page = ((1 << 20) / (width * 4)).max(1);
    values
        .chunks(rows_per_page * width)
        .map(|page_values| {
            let rows = page_values.len() / width;
            let mut buf = Vec::with_capacity(page_values.len() * 4 + rows * 8 + 32);
            levels(&mut buf, |buf| {
                for _ in 0..rows {
                    run(buf, 1, 0);
                    if width > 1 {
                        run(buf, width - 1, 1);
                    }
                }
            });
            levels(&mut buf, |buf| {
                run(buf, page_values.len(), max_def_level as u8)
            });
            for v in page_values {
                buf.extend_from_slice(&v.to_le_bytes());
            }
            // The page statistics polars writes: min, max and null count of the values.
            let (min, max) = page_values
                .iter()
                .fold((f32::INFINITY, f32::NEG_INFINITY), |(lo, hi), &v| {
                    (lo.min(v), hi.max(v))
                });
            let statistics = PrimitiveStatistics::<f32> {
                primitive_type: leaf.clone(),
                null_count: Some(0),
                distinct_count: None,
                min_value: Some(min),
                max_value: Some(max),
            };
            let header = DataPageHeader::V1(DataPageHeaderV1 {
                num_values: page_values.len() as i32,
                encoding: Encoding::Plain.into(),
                definition_level_encoding: Encoding::Rle.into(),
                repetition_level_encoding: Encoding::Rle.into(),
                statistics: Some(statistics.serialize()),
            });
            let descriptor = Descriptor {
                primitive_type: leaf.clone(),
                max_def_level,
                max_rep_level: 1,
            };
            Ok(Page::Data(DataPage::new(
                header,
                CowBuffer::Owned(buf),
                descriptor,
                rows,
            )))
        })
        .collect()
}

#[derive(Debug, Serialize)]
struct TrialRow {
    subject: String,
    age_group: &'static str,
    activity: &'static str,
    trial: String,
    split: &'static str,
    raw_rows: usize,
    resampled_rows: usize,
    duration_s: f64,
    n_windows: usize,
    kept_windows: usize,
}

fn render_table(s: &Summary, p: &Preprocessing) -> String {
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
    for (name, c) in &s.counts {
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

#[cfg(test)]
mod tests {
    use super::*;
    use polars::prelude::{NamedFrom, ParquetReader, SerReader, Series};

    fn windows_frame(rows: usize, width: usize) -> DataFrame {
        let values: Vec<f32> = (0..rows * width)
            .map(|i| ((i * 7919) % 1000) as f32 / 500.0 - 1.0)
            .collect();
        let flat = Float32Chunked::from_vec("window".into(), values);
        let window = ArrayChunked::from_aligned_values(
            "window".into(),
            &DataType::Float32,
            width,
            flat.chunks().clone(),
            rows,
        )
        .into_series();
        let subject: Vec<String> = (0..rows).map(|i| format!("SA{:02}", i % 23 + 1)).collect();
        let start: Vec<u32> = (0..rows as u32).map(|i| i * 10).collect();
        DataFrame::new(
            rows,
            vec![
                Series::new("subject".into(), subject).into_column(),
                Series::new("start_row".into(), start).into_column(),
                window.into_column(),
            ],
        )
        .unwrap()
    }

    /// Several row groups, a partial last one, and windows of one value or of many pages:
    /// polars reads back exactly the frame written.
    #[test]
    fn parallel_parquet_round_trips_through_polars() {
        for (rows, width) in [
            (2 * ROW_GROUP_ROWS + 123, 12),
            (5000, 1),
            (700, 2400),
            (1, 240),
        ] {
            let df = windows_frame(rows, width);
            let mut bytes = Vec::new();
            write_parquet(&df, &mut bytes).unwrap();
            let back = ParquetReader::new(std::io::Cursor::new(bytes))
                .finish()
                .unwrap();
            assert_eq!(back.height(), rows);
            assert!(back.equals(&df), "{rows} rows of {width}");
            assert_eq!(
                back.column("window").unwrap().dtype(),
                df.column("window").unwrap().dtype()
            );
        }
    }

    /// A window column with nulls is left to polars' own encoder.
    #[test]
    fn window_column_with_nulls_takes_polars_encoder() {
        let df = windows_frame(10, 4);
        let mut masked = df
            .column("window")
            .unwrap()
            .as_materialized_series()
            .clone();
        let mask: polars::prelude::BooleanChunked = (0..10).map(|i| Some(i % 3 != 0)).collect();
        masked = masked
            .zip_with(
                &mask,
                &Series::full_null("window".into(), 10, masked.dtype()),
            )
            .unwrap();
        let df = DataFrame::new(10, vec![masked.into_column()]).unwrap();
        let fields = ParquetWriter::new(Vec::new())
            .batched(df.schema())
            .unwrap()
            .parquet_schema()
            .fields()
            .to_vec();
        assert!(window_column(&df, &fields).is_none());
        let mut bytes = Vec::new();
        write_parquet(&df, &mut bytes).unwrap();
        let back = ParquetReader::new(std::io::Cursor::new(bytes))
            .finish()
            .unwrap();
        assert!(back.equals_missing(&df));
    }
}
