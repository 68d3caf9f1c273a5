//! From preprocessed trials to the windows models train on (Sections "Dataset" and
//! "Experiments"): the split into L, D_train and D_test, the min-max scaler fitted on the
//! training splits, the scaled windows with their provenance, and the counts and leakage
//! measure sisfall-prep reports.

use std::collections::{BTreeMap, BTreeSet};

use rayon::prelude::*;
use serde::Serialize;

use super::prep::{CHANNELS, Preprocessing, SISFALL_RATE_HZ};
use super::source::Trial;
use super::split::{
    ScalerFit, Split, SplitMode, authors_d_test, split_subjects, split_subjects_like_authors,
    split_windows,
};
use crate::formats::windows::WindowColumns;
use crate::scaling::MinMaxScaler;

/// How the windows are split (Section "Experiments": 30 % of the subjects form L, 15 % of
/// the rest D_test).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SplitSettings {
    pub mode: SplitMode,
    pub labeled_fraction: f64,
    pub test_fraction: f64,
    pub seed: u64,
    pub scaler_fit: ScalerFit,
}

#[derive(Debug, Default, Clone, Copy, PartialEq, Eq, Serialize)]
pub struct LabelCounts {
    pub fall: u64,
    pub adl: u64,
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

#[derive(Debug, Clone, Serialize)]
pub struct SubjectCounts {
    pub age_group: &'static str,
    /// The subject's split (subject split only).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub split: Option<&'static str>,
    pub trials: u64,
    pub windows: LabelCounts,
}

/// How much a window-level split leaks: test windows that share a trial, or samples, with a
/// training window.
#[derive(Debug, Default, Clone, PartialEq, Eq, Serialize)]
pub struct Leakage {
    pub d_test_windows: u64,
    /// D_test windows whose trial also has windows in L or D_train.
    pub d_test_windows_sharing_a_trial_with_training: u64,
    /// D_test windows that share at least one sample with a window in L or D_train.
    pub d_test_windows_overlapping_training_windows: u64,
    /// Subjects with windows both in D_test and in L ∪ D_train.
    pub subjects_on_both_sides: u64,
}

/// One row of trials.csv.
#[derive(Debug, Clone, Serialize)]
pub struct TrialRow {
    pub subject: String,
    pub age_group: &'static str,
    pub activity: &'static str,
    pub trial: String,
    pub split: &'static str,
    pub raw_rows: usize,
    pub resampled_rows: usize,
    pub duration_s: f64,
    pub n_windows: usize,
    pub kept_windows: usize,
    /// Fall trials: seconds from the trial's start to its impact, taken as the peak of the
    /// acceleration magnitude in the resampled, smoothed series (SisFall annotates no impact).
    pub impact_s: Option<f64>,
}

/// The labelled, split, scaled windows of a set of trials and what is known about them.
#[derive(Debug)]
pub struct Dataset<'a> {
    /// Each subject's split (subject split only).
    pub subject_split: BTreeMap<String, Split>,
    /// The metadata of every kept window, trials in order, windows by index.
    pub columns: WindowColumns<'a>,
    /// `window × CHANNELS` values per window, time-major, scaled unless asked not to.
    pub values: Vec<f32>,
    /// Fitted on the windows of the splits `fitted_on` names.
    pub scaler: MinMaxScaler,
    pub fitted_on: Vec<&'static str>,
    pub counts: BTreeMap<&'static str, LabelCounts>,
    pub per_subject: BTreeMap<String, SubjectCounts>,
    pub leakage: Leakage,
    pub trial_rows: Vec<TrialRow>,
    /// Trials shorter than one window.
    pub short_trials: Vec<String>,
    /// The subjects of each split (subject split only).
    pub subjects_by_split: BTreeMap<&'static str, Vec<String>>,
}

impl Dataset<'_> {
    pub fn windows(&self) -> usize {
        self.columns.len()
    }
}

/// Each kept window's split, trials in order, windows by index.
fn window_splits(
    trials: &[Trial],
    subject_split: &BTreeMap<String, Split>,
    s: &SplitSettings,
) -> Vec<Split> {
    match s.mode {
        SplitMode::Subjects => trials
            .iter()
            .flat_map(|t| {
                std::iter::repeat_n(subject_split[&t.name.subject], t.processed.kept.len())
            })
            .collect(),
        SplitMode::Windows => {
            let n = trials.iter().map(|t| t.processed.kept.len()).sum();
            split_windows(n, s.labeled_fraction, s.test_fraction, s.seed)
        }
        SplitMode::Authors => {
            let mut out = Vec::new();
            let mut adl_by_subject: BTreeMap<&str, Vec<usize>> = BTreeMap::new();
            for t in trials {
                let split = subject_split[&t.name.subject];
                if split == Split::DTrain && t.name.activity.label() == 0 {
                    let first = out.len();
                    adl_by_subject
                        .entry(t.name.subject.as_str())
                        .or_default()
                        .extend(first..first + t.processed.kept.len());
                }
                out.extend(std::iter::repeat_n(split, t.processed.kept.len()));
            }
            for windows in adl_by_subject.values() {
                for (&i, test) in windows.iter().zip(authors_d_test(windows.len())) {
                    if test {
                        out[i] = Split::DTest;
                    }
                }
            }
            out
        }
    }
}

/// The scaler to [−1, 1] per channel over the windows of the splits `fit` names, fitted per
/// trial in parallel.
fn fit_scaler(
    trials: &[Trial],
    offsets: &[usize],
    splits: &[Split],
    p: &Preprocessing,
    fit: ScalerFit,
) -> MinMaxScaler {
    let range = (-1.0, 1.0);
    let mut scaler = trials
        .par_iter()
        .zip(offsets)
        .map(|(t, &off)| {
            let mut s = MinMaxScaler::new(CHANNELS, range);
            for (j, &w) in t.processed.kept.iter().enumerate() {
                if fit.includes(splits[off + j]) {
                    for row in t.processed.window(w, p) {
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
    scaler
}

/// The windows `picks` names (a trial and its window indices each) as f32, time-major ×
/// channel, scaled by `scaler` when given. One allocation; each trial fills its own slice in
/// parallel.
fn window_values(
    picks: &[(&Trial, &[usize])],
    p: &Preprocessing,
    scaler: Option<&MinMaxScaler>,
) -> Vec<f32> {
    let width = p.window * CHANNELS;
    let windows: usize = picks.iter().map(|(_, w)| w.len()).sum();
    let mut values = vec![0f32; windows * width];
    let mut slices: Vec<&mut [f32]> = Vec::with_capacity(picks.len());
    let mut rest = values.as_mut_slice();
    for (_, w) in picks {
        let (head, tail) = std::mem::take(&mut rest).split_at_mut(w.len() * width);
        slices.push(head);
        rest = tail;
    }
    picks
        .par_iter()
        .zip(slices.into_par_iter())
        .for_each(|((t, picked), out)| {
            let rows = picked.iter().flat_map(|&w| t.processed.window(w, p));
            for (o, (c, &x)) in out
                .iter_mut()
                .zip(rows.flat_map(|row| row.iter().enumerate()))
            {
                let y = match scaler {
                    Some(s) => s.transform_value(c, x),
                    None => x,
                };
                *o = y as f32;
            }
        });
    values
}

/// Appends one window's metadata row.
fn push_window<'a>(
    c: &mut WindowColumns<'a>,
    t: &'a Trial,
    start_row: u32,
    label: u8,
    split: Split,
) {
    c.subject.push(t.name.subject.as_str());
    c.age_group.push(t.name.age_group.as_str());
    c.activity.push(t.name.activity.code);
    c.description.push(t.name.activity.description);
    c.trial.push(t.name.trial.as_str());
    c.start_row.push(start_row);
    c.label.push(label);
    c.split.push(split);
}

/// The row of the largest acceleration magnitude (channels 0–2), the first if tied.
fn impact_row(series: &[[f64; CHANNELS]]) -> usize {
    let magnitude = |r: &[f64; CHANNELS]| r[0] * r[0] + r[1] * r[1] + r[2] * r[2];
    let mut best = 0;
    for (i, r) in series.iter().enumerate() {
        if magnitude(r) > magnitude(&series[best]) {
            best = i;
        }
    }
    best
}

/// Every window of every fall trial, kept by the fall-window rule or not, scaled as the kept
/// windows are and labelled 1, each with its trial's split: what a deployed detector sees of
/// a fall, for streaming (event-level) evaluation. ADL trials keep all their windows in the
/// dataset already. None for a window-level split (a trial has no one split there).
pub fn fall_trial_windows<'a>(
    trials: &'a [Trial],
    p: &Preprocessing,
    d: &Dataset<'_>,
    split: &SplitSettings,
    scale: bool,
) -> Option<(WindowColumns<'a>, Vec<f32>)> {
    if split.mode == SplitMode::Windows {
        return None;
    }
    let all: Vec<Vec<usize>> = trials
        .iter()
        .map(|t| match t.name.activity.label() {
            1 => (0..t.processed.n_windows).collect(),
            _ => Vec::new(),
        })
        .collect();
    let picks: Vec<(&Trial, &[usize])> = trials
        .iter()
        .zip(&all)
        .map(|(t, w)| (t, w.as_slice()))
        .collect();
    let values = window_values(&picks, p, scale.then_some(&d.scaler));
    let mut columns = WindowColumns::with_capacity(values.len() / (p.window * CHANNELS));
    for (t, windows) in &picks {
        for &w in windows.iter() {
            let split = d.subject_split[&t.name.subject];
            push_window(&mut columns, t, (w * p.step) as u32, 1, split);
        }
    }
    Some((columns, values))
}

/// Counts a trial's D_test windows that leak: a training window exists in the trial, and
/// more so if the two share samples (|start difference| < window).
fn count_leaks(kept: &[usize], splits: &[Split], p: &Preprocessing, leakage: &mut Leakage) {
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
}

/// Splits, fits the scaler, scales (when `scale`) and describes the kept windows of `trials`
/// (in the order given) preprocessed by `p`.
pub fn build<'a>(
    trials: &'a [Trial],
    p: &Preprocessing,
    split: &SplitSettings,
    scale: bool,
) -> Dataset<'a> {
    let subjects = trials.iter().map(|t| t.name.subject.as_str());
    let subject_split = match split.mode {
        SplitMode::Authors => split_subjects_like_authors(subjects),
        _ => split_subjects(
            subjects,
            split.labeled_fraction,
            split.test_fraction,
            split.seed,
        ),
    };
    let splits = window_splits(trials, &subject_split, split);
    let offsets: Vec<usize> = trials
        .iter()
        .scan(0usize, |acc, t| {
            let o = *acc;
            *acc += t.processed.kept.len();
            Some(o)
        })
        .collect();
    let scaler = fit_scaler(trials, &offsets, &splits, p, split.scaler_fit);
    let kept: Vec<(&Trial, &[usize])> = trials
        .iter()
        .map(|t| (t, t.processed.kept.as_slice()))
        .collect();
    let values = window_values(&kept, p, scale.then_some(&scaler));
    let by_subject = split.mode != SplitMode::Windows;

    let mut columns = WindowColumns::with_capacity(splits.len());
    let mut counts: BTreeMap<&'static str, LabelCounts> = Split::ALL
        .iter()
        .map(|s| (s.as_str(), LabelCounts::default()))
        .collect();
    let mut per_subject: BTreeMap<String, SubjectCounts> = BTreeMap::new();
    let mut leakage = Leakage::default();
    let (mut test_subjects, mut train_subjects) = (BTreeSet::new(), BTreeSet::new());
    let mut trial_rows = Vec::with_capacity(trials.len());
    let mut short_trials = Vec::new();
    for (t, &off) in trials.iter().zip(&offsets) {
        let label = t.name.activity.label();
        let kept = &t.processed.kept;
        let trial_splits = &splits[off..off + kept.len()];
        let subject_split_name = by_subject.then(|| subject_split[&t.name.subject].as_str());
        let entry = per_subject
            .entry(t.name.subject.clone())
            .or_insert_with(|| SubjectCounts {
                age_group: t.name.age_group.as_str(),
                split: subject_split_name,
                trials: 0,
                windows: LabelCounts::default(),
            });
        entry.trials += 1;
        entry.windows.add(label, kept.len() as u64);
        for (&w, &s) in kept.iter().zip(trial_splits) {
            push_window(&mut columns, t, (w * p.step) as u32, label, s);
            if let Some(c) = counts.get_mut(s.as_str()) {
                c.add(label, 1);
            }
            if s.is_training() {
                train_subjects.insert(t.name.subject.as_str());
            } else {
                test_subjects.insert(t.name.subject.as_str());
            }
        }
        count_leaks(kept, trial_splits, p, &mut leakage);
        if t.processed.n_windows == 0 {
            short_trials.push(t.file());
        }
        trial_rows.push(TrialRow {
            subject: t.name.subject.clone(),
            age_group: t.name.age_group.as_str(),
            activity: t.name.activity.code,
            trial: t.name.trial.clone(),
            split: subject_split_name.unwrap_or("mixed"),
            raw_rows: t.raw_rows,
            resampled_rows: t.processed.series.len(),
            duration_s: t.raw_rows as f64 / SISFALL_RATE_HZ,
            n_windows: t.processed.n_windows,
            kept_windows: kept.len(),
            impact_s: (label == 1).then(|| impact_row(&t.processed.series) as f64 / p.rate_hz),
        });
    }
    leakage.subjects_on_both_sides = test_subjects.intersection(&train_subjects).count() as u64;

    let subjects_by_split = match split.mode {
        SplitMode::Subjects => Split::ALL
            .iter()
            .map(|s| {
                let subjects = subject_split.iter().filter(|(_, v)| *v == s);
                (s.as_str(), subjects.map(|(k, _)| k.clone()).collect())
            })
            .collect(),
        // D_test is a share of every D user's windows: list who has windows where.
        SplitMode::Authors => Split::ALL
            .iter()
            .map(|&s| {
                let subjects: BTreeSet<&str> = (0..columns.len())
                    .filter(|&i| columns.split[i] == s)
                    .map(|i| columns.subject[i])
                    .collect();
                (s.as_str(), subjects.into_iter().map(String::from).collect())
            })
            .collect(),
        SplitMode::Windows => BTreeMap::new(),
    };
    Dataset {
        subject_split,
        columns,
        values,
        scaler,
        fitted_on: split.scaler_fit.splits(),
        counts,
        per_subject,
        leakage,
        trial_rows,
        short_trials,
        subjects_by_split,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::imu::catalog::parse_trial_name;
    use crate::imu::prep::{FallWindows, ProcessedTrial};

    fn preprocessing() -> Preprocessing {
        Preprocessing {
            window: 4,
            step: 2,
            fall_windows: FallWindows::All,
            ..Preprocessing::paper()
        }
    }

    /// A trial of `rows` rows whose value in every channel is `base + row`.
    fn trial(file: &str, rows: usize, base: f64) -> Trial {
        let p = preprocessing();
        let n_windows = crate::imu::window_count(rows, p.window, p.step);
        Trial {
            name: parse_trial_name(file).unwrap(),
            name_subject: None,
            raw_rows: rows * 10,
            processed: ProcessedTrial {
                series: (0..rows).map(|r| [base + r as f64; CHANNELS]).collect(),
                n_windows,
                kept: (0..n_windows).collect(),
            },
        }
    }

    fn trials() -> Vec<Trial> {
        vec![
            trial("F01_SA01_R01.txt", 8, 0.0),
            trial("D01_SA02_R01.txt", 8, 100.0),
            trial("D01_SA03_R01.txt", 3, 0.0),
            trial("D02_SE01_R01.txt", 6, -50.0),
        ]
    }

    #[test]
    fn subject_split_keeps_each_subject_on_one_side_and_scales_by_training_windows() {
        let trials = trials();
        let p = preprocessing();
        let split = SplitSettings {
            mode: SplitMode::Subjects,
            labeled_fraction: 0.3,
            test_fraction: 0.5,
            seed: 42,
            scaler_fit: ScalerFit::Training,
        };
        let d = build(&trials, &p, &split, true);
        // 3 + 3 + 0 + 2 windows; SA03 is shorter than one window.
        assert_eq!(d.windows(), 8);
        assert_eq!(d.values.len(), 8 * 4 * CHANNELS);
        assert_eq!(d.short_trials, ["SA03/D01_SA03_R01.txt"]);
        assert_eq!(d.columns.start_row[..3], [0, 2, 4]);
        assert_eq!(d.columns.label[..4], [1, 1, 1, 0]);
        for (subject, split) in d.columns.subject.iter().zip(&d.columns.split) {
            assert_eq!(d.subject_split[*subject], *split);
        }
        let tests = d
            .columns
            .split
            .iter()
            .filter(|s| **s == Split::DTest)
            .count();
        let no_leak = Leakage {
            d_test_windows: tests as u64,
            ..Leakage::default()
        };
        assert_eq!(d.leakage, no_leak);
        let total: u64 = d.counts.values().map(|c| c.fall + c.adl).sum();
        assert_eq!(total, 8);
        // Scaled values stay in [-1, 1] on training windows; the extremes are reached.
        let training: Vec<f32> = d
            .columns
            .split
            .iter()
            .enumerate()
            .filter(|(_, s)| s.is_training())
            .flat_map(|(i, _)| d.values[i * 24..(i + 1) * 24].to_vec())
            .collect();
        assert!(training.iter().all(|v| (-1.0..=1.0).contains(v)));
        assert!(training.contains(&-1.0) && training.contains(&1.0));
        assert_eq!(d.trial_rows[2].split, d.subject_split["SA03"].as_str());
        assert_eq!(d.trial_rows[0].duration_s, 80.0 / SISFALL_RATE_HZ);
    }

    #[test]
    fn window_split_is_measured_as_leaky() {
        let trials = trials();
        let p = preprocessing();
        let split = SplitSettings {
            mode: SplitMode::Windows,
            labeled_fraction: 0.25,
            test_fraction: 0.5,
            seed: 3,
            scaler_fit: ScalerFit::Training,
        };
        let d = build(&trials, &p, &split, false);
        assert!(d.subjects_by_split.is_empty());
        assert!(d.per_subject.values().all(|s| s.split.is_none()));
        assert!(d.trial_rows.iter().all(|r| r.split == "mixed"));
        let tests = d
            .columns
            .split
            .iter()
            .filter(|s| **s == Split::DTest)
            .count();
        assert_eq!(d.leakage.d_test_windows, tests as u64);
        assert!(d.leakage.d_test_windows_overlapping_training_windows > 0);
        // Unscaled: the first window of the first trial is its raw rows.
        assert_eq!(d.values[..CHANNELS], [0.0; CHANNELS]);
        assert_eq!(d.values[CHANNELS * 3], 3.0);
    }
}
