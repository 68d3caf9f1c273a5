//! The paper's data split (Section "Experiments"): 30 % of the subjects form the cloud's
//! labelled benchmark set L; the other 70 % form D, split by subject 85/15 into D_train and
//! D_test. A window-level split is provided too, because it leaks (overlapping windows of one
//! trial land on both sides) and the leak should be measurable.

use std::collections::BTreeMap;

use rand::SeedableRng;
use rand::seq::SliceRandom;
use rand_chacha::ChaCha8Rng;
use serde::Serialize;

/// Which part of the data a subject or window belongs to: the cloud's labelled set L, and the
/// users' data D split into D_train (trains the autoencoder) and D_test (validation during
/// training). sisfall-prep assigns it; fl-sim reads it back from windows.parquet.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Split {
    /// L: the cloud's labelled benchmark set (trains the classifier).
    Labeled,
    /// D_train: the users' unlabelled data that trains the (federated) autoencoder.
    DTrain,
    /// D_test: held-out users.
    DTest,
}

impl Split {
    pub const ALL: [Split; 3] = [Split::Labeled, Split::DTrain, Split::DTest];

    /// The name windows.parquet and trials.csv use, read back ([`Split::as_str`]'s inverse).
    pub fn parse(text: &str) -> Option<Self> {
        Self::ALL.into_iter().find(|s| s.as_str() == text)
    }

    pub fn as_str(self) -> &'static str {
        match self {
            Split::Labeled => "labeled",
            Split::DTrain => "d_train",
            Split::DTest => "d_test",
        }
    }

    /// The parts a model trains on (L for the classifier, D_train for the autoencoder); the
    /// scaler is fitted on these.
    pub fn is_training(self) -> bool {
        matches!(self, Split::Labeled | Split::DTrain)
    }
}

/// What is assigned at random: whole subjects (the paper's protocol) or single windows.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, clap::ValueEnum)]
#[serde(rename_all = "lowercase")]
pub enum SplitMode {
    /// Subject-independent: each subject's windows all land in one of L, D_train, D_test.
    Subjects,
    /// Each window assigned at random (LEAKY: overlapping windows of one trial land on both
    /// sides; the manifest measures the leak).
    Windows,
}

/// Sizes (L, D_test) for `n` items: L = round(labeled_fraction · n), D_test =
/// round(test_fraction · |D|), keeping L and D_train non-empty whenever n allows.
fn sizes(n: usize, labeled_fraction: f64, test_fraction: f64) -> (usize, usize) {
    let mut n_l = ((labeled_fraction * n as f64).round() as usize).min(n);
    if n >= 2 {
        n_l = n_l.clamp(usize::from(labeled_fraction > 0.0), n - 1);
    }
    let n_d = n - n_l;
    let mut n_test = ((test_fraction * n_d as f64).round() as usize).min(n_d);
    if n_d >= 1 && n_test == n_d && test_fraction < 1.0 {
        n_test = n_d - 1;
    }
    (n_l, n_test)
}

/// Seeded split of items (subjects or windows) given in a fixed order: shuffle with
/// ChaCha8(seed), then the first items go to L, the next to D_test, the rest to D_train.
fn assign(n: usize, labeled_fraction: f64, test_fraction: f64, seed: u64) -> Vec<Split> {
    let mut order: Vec<usize> = (0..n).collect();
    order.shuffle(&mut ChaCha8Rng::seed_from_u64(seed));
    let (n_l, n_test) = sizes(n, labeled_fraction, test_fraction);
    let mut out = vec![Split::DTrain; n];
    for (rank, &i) in order.iter().enumerate() {
        out[i] = if rank < n_l {
            Split::Labeled
        } else if rank < n_l + n_test {
            Split::DTest
        } else {
            Split::DTrain
        };
    }
    out
}

/// The subject-independent split: subjects sorted by id, then [`assign`]ed.
pub fn split_subjects<'a>(
    subjects: impl IntoIterator<Item = &'a str>,
    labeled_fraction: f64,
    test_fraction: f64,
    seed: u64,
) -> BTreeMap<String, Split> {
    let mut ids: Vec<&str> = subjects.into_iter().collect();
    ids.sort_unstable();
    ids.dedup();
    let parts = assign(ids.len(), labeled_fraction, test_fraction, seed);
    ids.into_iter().map(str::to_string).zip(parts).collect()
}

/// The leaky window-level split: each of `n` windows (in output order) is assigned at random.
pub fn split_windows(n: usize, labeled_fraction: f64, test_fraction: f64, seed: u64) -> Vec<Split> {
    assign(n, labeled_fraction, test_fraction, seed)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sisfall_subjects() -> Vec<String> {
        (1..=23)
            .map(|i| format!("SA{i:02}"))
            .chain((1..=15).map(|i| format!("SE{i:02}")))
            .collect()
    }

    #[test]
    fn subject_split_has_the_paper_proportions_and_is_seeded() {
        let ids = sisfall_subjects();
        let a = split_subjects(ids.iter().map(String::as_str), 0.3, 0.15, 42);
        let count = |m: &BTreeMap<String, Split>, s| m.values().filter(|&&v| v == s).count();
        assert_eq!(count(&a, Split::Labeled), 11); // round(0.3 · 38)
        assert_eq!(count(&a, Split::DTest), 4); // round(0.15 · 27)
        assert_eq!(count(&a, Split::DTrain), 23);
        let b = split_subjects(ids.iter().rev().map(String::as_str), 0.3, 0.15, 42);
        assert_eq!(a, b, "input order must not matter");
        let c = split_subjects(ids.iter().map(String::as_str), 0.3, 0.15, 7);
        assert_ne!(a, c, "another seed gives another split");
    }

    #[test]
    fn names_round_trip() {
        for s in Split::ALL {
            assert_eq!(Split::parse(s.as_str()), Some(s));
            assert_eq!(serde_json::to_value(s).unwrap(), s.as_str());
        }
        assert_eq!(Split::parse("train"), None);
    }

    #[test]
    fn small_sets_keep_labeled_and_d_train_non_empty() {
        let m = split_subjects(["SA01", "SE06"], 0.3, 0.15, 42);
        assert_eq!(m.values().filter(|&&v| v == Split::Labeled).count(), 1);
        assert_eq!(m.values().filter(|&&v| v == Split::DTrain).count(), 1);
        let w = split_windows(100, 0.3, 0.15, 1);
        assert_eq!(w.iter().filter(|&&v| v == Split::Labeled).count(), 30);
        assert_eq!(w.iter().filter(|&&v| v == Split::DTest).count(), 11); // round(10.5)
    }
}
