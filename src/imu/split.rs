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

/// Which windows the min-max scaler is fitted on.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, clap::ValueEnum)]
#[serde(rename_all = "snake_case")]
pub enum ScalerFit {
    /// The windows models train on: L ∪ D_train.
    Training,
    /// The users' data D = D_train ∪ D_test (the authors' code fits on its "train" users,
    /// which are D).
    D,
}

impl ScalerFit {
    pub fn includes(self, split: Split) -> bool {
        match self {
            ScalerFit::Training => split.is_training(),
            ScalerFit::D => split != Split::Labeled,
        }
    }

    /// The split names it covers, as scaler.json lists them.
    pub fn splits(self) -> Vec<&'static str> {
        Split::ALL
            .into_iter()
            .filter(|&s| self.includes(s))
            .map(Split::as_str)
            .collect()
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
    /// The authors' code (`fl_fall/dataset.py`, `task.py`, `classifier.py`): scikit-learn's
    /// `train_test_split(users, test_size=0.4, random_state=42)` over the user numbers (SA01–23
    /// → 1–23, SE01–15 → 24–38), the 40 % part as L; D_test is 15 % of each D user's ADL
    /// windows (`train_test_split(test_size=0.15, random_state=42)`, windows in file order);
    /// --labeled-fraction, --test-fraction and --seed are not used.
    Authors,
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

/// The user number the authors' code gives a SisFall subject (`SA01`–`SA23` → 1–23,
/// `SE01`–`SE15` → 24–38); None for a name that is not `SA`/`SE` + number.
pub fn authors_user_number(subject: &str) -> Option<u32> {
    let (prefix, number) = subject.split_at_checked(2)?;
    let n: u32 = number.parse().ok()?;
    match prefix {
        "SA" => Some(n),
        "SE" => Some(n + 23),
        _ => None,
    }
}

/// The authors' user split: subjects ordered by [`authors_user_number`] (numpy's `unique`),
/// split by [`train_test_split`] with test_size 0.4 and random_state 42; the test part is L
/// (their `classifier.py` swaps the outputs), the rest D (here `DTrain`; its D_test windows
/// are chosen per user by [`authors_d_test`]).
pub fn split_subjects_like_authors<'a>(
    subjects: impl IntoIterator<Item = &'a str>,
) -> BTreeMap<String, Split> {
    let mut ids: Vec<&str> = subjects.into_iter().collect();
    ids.sort_unstable_by_key(|s| (authors_user_number(s).unwrap_or(u32::MAX), *s));
    ids.dedup();
    let (_, labeled) = train_test_split(ids.len(), 0.4, 42);
    let mut out: BTreeMap<String, Split> =
        ids.iter().map(|s| (s.to_string(), Split::DTrain)).collect();
    for i in labeled {
        out.insert(ids[i].to_string(), Split::Labeled);
    }
    out
}

/// Which of one D user's `n` ADL windows (in file order) are D_test in the authors' code:
/// `train_test_split(windows, test_size=0.15, random_state=42)`'s test part. A user with a
/// single window keeps it for training (scikit-learn refuses to split one sample).
pub fn authors_d_test(n: usize) -> Vec<bool> {
    let mut out = vec![false; n];
    if n < 2 {
        return out;
    }
    for i in train_test_split(n, 0.15, 42).1 {
        out[i] = true;
    }
    out
}

/// numpy's legacy `RandomState(seed)`: MT19937 seeded by `init_genrand`, as
/// `np.random.RandomState(int)` and scikit-learn's `check_random_state(int)` make it.
struct LegacyRandomState(rand_mt::Mt);

impl LegacyRandomState {
    fn new(seed: u32) -> Self {
        Self(rand_mt::Mt::new(seed))
    }

    /// numpy's `random_interval(max)`: uniform on `0..=max` by masked rejection.
    fn interval(&mut self, max: u32) -> u32 {
        if max == 0 {
            return 0;
        }
        let mask = u32::MAX >> max.leading_zeros();
        loop {
            let v = self.0.next_u32() & mask;
            if v <= max {
                return v;
            }
        }
    }

    /// `RandomState.permutation(n)`: `arange(n)` shuffled by Fisher–Yates from the end.
    fn permutation(&mut self, n: usize) -> Vec<usize> {
        let mut p: Vec<usize> = (0..n).collect();
        for i in (1..n).rev() {
            let j = self.interval(i as u32) as usize;
            p.swap(i, j);
        }
        p
    }
}

/// scikit-learn's `train_test_split(range(n), test_size, random_state=seed)` as index lists
/// `(train, test)`: n_test = ⌈test_size · n⌉, the test part the first n_test entries of
/// `RandomState(seed).permutation(n)`, the train part the rest, in permutation order.
pub fn train_test_split(n: usize, test_size: f64, seed: u32) -> (Vec<usize>, Vec<usize>) {
    let n_test = ((test_size * n as f64).ceil() as usize).min(n);
    let mut perm = LegacyRandomState::new(seed).permutation(n);
    let train = perm.split_off(n_test);
    (train, perm)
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
    fn numpy_permutation_matches_numpy() {
        // np.random.RandomState(42).permutation(n), numpy 2.4.6.
        let mut rs = LegacyRandomState::new(42);
        assert_eq!(rs.permutation(10), [8, 1, 5, 0, 7, 2, 9, 4, 3, 6]);
        let p38 = LegacyRandomState::new(42).permutation(38);
        assert_eq!(
            p38,
            [
                33, 36, 4, 13, 30, 26, 6, 27, 24, 15, 17, 8, 16, 12, 19, 9, 32, 0, 25, 5, 11, 1,
                37, 21, 2, 29, 35, 3, 34, 23, 31, 10, 22, 18, 20, 7, 14, 28
            ]
        );
        let (train, test) = train_test_split(38, 0.4, 42);
        assert_eq!((train.len(), test.len()), (22, 16));
        assert_eq!(test, p38[..16]);
    }

    #[test]
    fn authors_split_gives_their_sixteen_labelled_users() {
        // scikit-learn 1.9.1: train_test_split(np.unique(users), test_size=0.4,
        // random_state=42) on the numbers 1–38; its test part is the authors' L.
        let ids = sisfall_subjects();
        let m = split_subjects_like_authors(ids.iter().rev().map(String::as_str));
        let labeled: Vec<&str> = m
            .iter()
            .filter(|(_, s)| **s == Split::Labeled)
            .map(|(k, _)| k.as_str())
            .collect();
        assert_eq!(
            labeled,
            [
                "SA05", "SA07", "SA09", "SA10", "SA13", "SA14", "SA16", "SA17", "SA18", "SA20",
                "SE02", "SE04", "SE05", "SE08", "SE11", "SE14"
            ]
        );
        assert_eq!(m.values().filter(|&&s| s == Split::DTrain).count(), 22);
        assert_eq!(authors_user_number("SE15"), Some(38));
        assert_eq!(authors_user_number("XX01"), None);
        // 15 % of a user's ADL windows, rounded up, are D_test.
        let t = authors_d_test(100);
        assert_eq!(t.iter().filter(|&&x| x).count(), 15);
        assert_eq!(authors_d_test(1), [false]);
        assert_eq!(authors_d_test(2), [false, true]);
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
