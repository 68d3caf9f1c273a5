//! CART regression trees with multi-output targets, and the ensembles built from them: the
//! random forest and the gradient-boosted trees of the paper's Table (Section "Localization
//! results"), reproducing scikit-learn's `DecisionTreeRegressor`, `RandomForestRegressor` and
//! `GradientBoostingRegressor`. The multi-stage vision classifiers (§"Multi Stage Detection")
//! grow the same trees on 0/1 labels ([`crate::vision::classify`]: random forest, and gradient
//! boosting with Newton leaf values set through [`Tree::leaf_of`]).
//!
//! Why not smartcore's trees: its regression trees take one target, so a smartcore forest needs
//! one forest per axis, while scikit-learn's `RandomForestRegressor` and `DecisionTreeRegressor`
//! grow one tree that predicts x and y together (the split criterion is the sum of both axes'
//! squared errors) — a different model with different errors. The unit tests check this tree
//! against smartcore's `DecisionTreeRegressor` on single-output data, where the two must agree.
//!
//! Splits are exhaustive (every feature, every threshold halfway between consecutive distinct
//! values, as scikit-learn's best splitter). Speed: the features are sorted once per training
//! set ([`SortedFeatures`]) and shared by all trees of a forest or boosting run; a tree works on
//! distinct rows with integer weights (a bootstrap sample is a weight vector, as in
//! scikit-learn), compares value ranks instead of floats, keeps each feature's order sorted by
//! stable partitioning (a node costs O(features × samples), no sorting) and is specialised for
//! its number of outputs. scikit-learn treats feature values closer than 1e-7 as equal; here
//! only equal values are (scaled RSSI features are never that close).

use rand::seq::SliceRandom;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

/// Growth limits of one tree (scikit-learn's names and defaults).
#[derive(Debug, Clone, Copy, Serialize, Deserialize, PartialEq)]
pub struct TreeParams {
    /// Deepest level (root = 0); `None` grows until leaves are pure or too small.
    pub max_depth: Option<usize>,
    /// A node with fewer samples is not split (scikit-learn default 2).
    pub min_samples_split: usize,
    /// Each child of a split keeps at least this many samples (default 1).
    pub min_samples_leaf: usize,
    /// Features tried at each split; `None` = all (scikit-learn's regression default 1.0).
    pub max_features: Option<usize>,
}

impl Default for TreeParams {
    fn default() -> Self {
        Self {
            max_depth: None,
            min_samples_split: 2,
            min_samples_leaf: 1,
            max_features: None,
        }
    }
}

/// A fitted tree in flat arrays. Node 0 is the root; a leaf has `feature == -1`. Serialized
/// with bit-exact floats (a saved tree predicts exactly as the fitted one).
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct Tree {
    pub feature: Vec<i64>,
    #[serde(with = "crate::learn::exact::vec")]
    pub threshold: Vec<f64>,
    pub left: Vec<i64>,
    pub right: Vec<i64>,
    /// `outputs` values per node, node-major.
    #[serde(with = "crate::learn::exact::vec")]
    pub value: Vec<f64>,
    pub outputs: usize,
}

/// Most outputs a tree predicts (the localizer needs 2; the split search is specialised per
/// output count).
pub const MAX_OUTPUTS: usize = 4;

/// Every feature's rows in ascending order, and each row's rank among the feature's distinct
/// values. Computed once per training set and shared by every tree grown on it (the forest's
/// trees, the boosting rounds), so no tree sorts: a tree keeps the shared order, restricted
/// to its sampled rows, sorted by stable partitioning as it splits.
#[derive(Debug, Clone)]
pub struct SortedFeatures {
    n: usize,
    p: usize,
    /// Feature-major, `n` per feature: rows by ascending value (ties by row index).
    order: Vec<u32>,
    /// Feature-major, `n` per feature: the rank of each row's value among the distinct values.
    rank: Vec<u32>,
    /// Per feature, its distinct values ascending (thresholds are midpoints between two).
    values: Vec<Vec<f64>>,
}

impl SortedFeatures {
    /// `x` row-major with `p` features.
    pub fn new(x: &[f64], p: usize) -> Self {
        let n = x.len().checked_div(p).unwrap_or(0);
        let mut order = Vec::with_capacity(n * p);
        let mut rank = vec![0u32; n * p];
        let mut values = Vec::with_capacity(p);
        for f in 0..p {
            let mut ids: Vec<u32> = (0..n as u32).collect();
            ids.sort_by(|&a, &b| x[a as usize * p + f].total_cmp(&x[b as usize * p + f]));
            let mut distinct: Vec<f64> = Vec::new();
            for &r in &ids {
                let v = x[r as usize * p + f];
                // `==`, not bit equality: -0.0 and 0.0 are one value, as for scikit-learn.
                if distinct.last() != Some(&v) {
                    distinct.push(v);
                }
                rank[f * n + r as usize] = (distinct.len() - 1) as u32;
            }
            order.extend(ids);
            values.push(distinct);
        }
        Self {
            n,
            p,
            order,
            rank,
            values,
        }
    }

    pub fn rows(&self) -> usize {
        self.n
    }

    pub fn features(&self) -> usize {
        self.p
    }
}

impl Tree {
    pub fn node_count(&self) -> usize {
        self.feature.len()
    }

    /// The leaf that one row of features falls into (a node index).
    pub fn leaf_of(&self, row: &[f64]) -> usize {
        let mut node = 0usize;
        while self.feature[node] >= 0 {
            let f = self.feature[node] as usize;
            node = if row[f] <= self.threshold[node] {
                self.left[node] as usize
            } else {
                self.right[node] as usize
            };
        }
        node
    }

    /// The leaf values for one row of features (slice of length `outputs`).
    pub fn predict_row(&self, row: &[f64]) -> &[f64] {
        let node = self.leaf_of(row);
        &self.value[node * self.outputs..(node + 1) * self.outputs]
    }

    /// Grows a tree on `rows` (indices into `x`/`y`; a repeated row counts with its
    /// multiplicity as a sample weight, as scikit-learn grows a bootstrap tree).
    /// `x` is row-major with `p` features, `y` row-major with `k` (1 to [`MAX_OUTPUTS`])
    /// outputs.
    pub fn fit(
        x: &[f64],
        p: usize,
        y: &[f64],
        k: usize,
        rows: &[usize],
        params: &TreeParams,
        rng: &mut ChaCha8Rng,
    ) -> Tree {
        let sorted = SortedFeatures::new(x, p);
        let mut weights = vec![0u32; sorted.rows()];
        for &r in rows {
            weights[r] += 1;
        }
        Tree::fit_sorted(&sorted, y, k, &weights, params, rng)
    }

    /// Grows a tree on presorted features with integer sample weights (0 = row not used):
    /// scikit-learn's `DecisionTreeRegressor(criterion="squared_error", splitter="best")`
    /// fitted with `sample_weight = weights`. A node is split at the best threshold over all
    /// (or `max_features` randomly drawn non-constant) features, maximising the weighted
    /// squared-error reduction summed over the outputs; the threshold is halfway between the
    /// two neighbouring values in the node; sample counts for `min_samples_*` are distinct
    /// rows, as in scikit-learn.
    pub fn fit_sorted(
        sorted: &SortedFeatures,
        y: &[f64],
        k: usize,
        weights: &[u32],
        params: &TreeParams,
        rng: &mut ChaCha8Rng,
    ) -> Tree {
        assert!(
            (1..=MAX_OUTPUTS).contains(&k),
            "a tree predicts 1 to {MAX_OUTPUTS} outputs, not {k}"
        );
        match k {
            1 => Builder::<1>::new(sorted, y, weights, params).grow(rng),
            2 => Builder::<2>::new(sorted, y, weights, params).grow(rng),
            3 => Builder::<3>::new(sorted, y, weights, params).grow(rng),
            _ => Builder::<4>::new(sorted, y, weights, params).grow(rng),
        }
    }
}

/// A sample (a row with weight > 0) in a feature's sorted order, with its value's rank.
#[derive(Debug, Clone, Copy, Default)]
struct Entry {
    sample: u32,
    rank: u32,
}

/// Weighted sums over a node's samples.
#[derive(Debug, Clone, Copy)]
struct Stats<const K: usize> {
    sum: [f64; K],
    weight: f64,
    /// Σ w · Σⱼ yⱼ².
    sq: f64,
}

impl<const K: usize> Stats<K> {
    fn zero() -> Self {
        Self {
            sum: [0.0; K],
            weight: 0.0,
            sq: 0.0,
        }
    }

    /// scikit-learn's `MSE.node_impurity`: the weighted variance, averaged over outputs.
    fn impurity(&self) -> f64 {
        let mean_sq: f64 = self.sum.iter().map(|s| (s / self.weight).powi(2)).sum();
        (self.sq / self.weight - mean_sq) / K as f64
    }
}

struct Split {
    feature: usize,
    /// Samples going left.
    pos: usize,
    rank_left: u32,
    rank_right: u32,
    proxy: f64,
}

struct Pending<const K: usize> {
    /// Parent node and whether this is its left child.
    parent: Option<(usize, bool)>,
    start: usize,
    end: usize,
    depth: usize,
    stats: Stats<K>,
}

struct Builder<'a, const K: usize> {
    sorted: &'a SortedFeatures,
    /// Samples (rows with weight > 0).
    m: usize,
    /// Per sample: w · y, w, w · Σ y².
    wy: Vec<[f64; K]>,
    w: Vec<f64>,
    wyy: Vec<f64>,
    /// Feature-major, `m` per feature: samples in ascending order, segmented by node.
    order: Vec<Entry>,
    scratch: Vec<Entry>,
    goes_left: Vec<bool>,
    params: TreeParams,
    tree: Tree,
}

impl<'a, const K: usize> Builder<'a, K> {
    fn new(sorted: &'a SortedFeatures, y: &[f64], weights: &[u32], params: &TreeParams) -> Self {
        let (n, p) = (sorted.n, sorted.p);
        let mut sample_of = vec![u32::MAX; n];
        let (mut wy, mut w, mut wyy) = (Vec::new(), Vec::new(), Vec::new());
        for r in 0..n {
            let c = weights.get(r).copied().unwrap_or(0);
            if c == 0 {
                continue;
            }
            sample_of[r] = w.len() as u32;
            let c = f64::from(c);
            let mut v = [0.0; K];
            let mut sq = 0.0;
            for (j, vj) in v.iter_mut().enumerate() {
                let t = y[r * K + j];
                *vj = c * t;
                sq += c * t * t;
            }
            wy.push(v);
            w.push(c);
            wyy.push(sq);
        }
        let m = w.len();
        let mut order = Vec::with_capacity(m * p);
        for f in 0..p {
            let ranks = &sorted.rank[f * n..(f + 1) * n];
            for &r in &sorted.order[f * n..(f + 1) * n] {
                let s = sample_of[r as usize];
                if s != u32::MAX {
                    order.push(Entry {
                        sample: s,
                        rank: ranks[r as usize],
                    });
                }
            }
        }
        Self {
            sorted,
            m,
            wy,
            w,
            wyy,
            order,
            scratch: vec![Entry::default(); m],
            goes_left: vec![false; m],
            params: *params,
            tree: Tree {
                outputs: K,
                ..Default::default()
            },
        }
    }

    fn segment(&self, f: usize, start: usize, end: usize) -> &[Entry] {
        &self.order[f * self.m + start..f * self.m + end]
    }

    fn stats_of(&self, entries: &[Entry]) -> Stats<K> {
        let mut st = Stats::zero();
        for e in entries {
            let s = e.sample as usize;
            for j in 0..K {
                st.sum[j] += self.wy[s][j];
            }
            st.weight += self.w[s];
            st.sq += self.wyy[s];
        }
        st
    }

    fn push_node(&mut self, stats: &Stats<K>) -> usize {
        self.tree.feature.push(-1);
        self.tree.threshold.push(0.0);
        self.tree.left.push(-1);
        self.tree.right.push(-1);
        self.tree
            .value
            .extend(stats.sum.iter().map(|s| s / stats.weight));
        self.tree.feature.len() - 1
    }

    fn grow(mut self, rng: &mut ChaCha8Rng) -> Tree {
        let (m, p) = (self.m, self.sorted.p);
        let mut root_stats = Stats::zero();
        for s in 0..m {
            for j in 0..K {
                root_stats.sum[j] += self.wy[s][j];
            }
            root_stats.weight += self.w[s];
            root_stats.sq += self.wyy[s];
        }
        if m == 0 {
            // No training rows: a single leaf predicting 0.
            root_stats.weight = 1.0;
        }
        if m == 0 || p == 0 {
            self.push_node(&root_stats);
            return self.tree;
        }
        let min_leaf = self.params.min_samples_leaf.max(1);
        let min_split = self.params.min_samples_split.max(2).max(2 * min_leaf);
        let mtry = self.params.max_features.unwrap_or(p).clamp(1, p);
        let mut features: Vec<usize> = (0..p).collect();
        // Depth-first, left child first, a node numbered when it is taken from the stack:
        // scikit-learn's node numbering (pre-order).
        let mut stack = vec![Pending {
            parent: None,
            start: 0,
            end: m,
            depth: 0,
            stats: root_stats,
        }];
        while let Some(job) = stack.pop() {
            let node = self.push_node(&job.stats);
            match job.parent {
                Some((parent, true)) => self.tree.left[parent] = node as i64,
                Some((parent, false)) => self.tree.right[parent] = node as i64,
                None => {}
            }
            if job.end - job.start < min_split
                || self.params.max_depth.is_some_and(|d| job.depth >= d)
                || job.stats.impurity() <= f64::EPSILON
            {
                continue;
            }
            if mtry < p {
                features.shuffle(rng);
            }
            let Some(split) =
                self.best_split(&features, mtry, job.start, job.end, &job.stats, min_leaf)
            else {
                continue;
            };
            let (left_stats, right_stats) = self.partition(&split, job.start, job.end);
            let values = &self.sorted.values[split.feature];
            let (lo, hi) = (
                values[split.rank_left as usize],
                values[split.rank_right as usize],
            );
            let mut threshold = lo / 2.0 + hi / 2.0;
            // Halfway may round up to `hi`; keep the split between the two values.
            if threshold >= hi || !threshold.is_finite() {
                threshold = lo;
            }
            self.tree.feature[node] = split.feature as i64;
            self.tree.threshold[node] = threshold;
            let mid = job.start + split.pos;
            stack.push(Pending {
                parent: Some((node, false)),
                start: mid,
                end: job.end,
                depth: job.depth + 1,
                stats: right_stats,
            });
            stack.push(Pending {
                parent: Some((node, true)),
                start: job.start,
                end: mid,
                depth: job.depth + 1,
                stats: left_stats,
            });
        }
        self.tree
    }

    /// The split with the largest proxy Σⱼ (Lⱼ² / w_L + Rⱼ² / w_R) (scikit-learn's
    /// `proxy_impurity_improvement`), over the first `mtry` non-constant features of
    /// `features`; the first strictly better one wins ties. `None` if every feature is
    /// constant in the node or no position respects `min_samples_leaf`.
    fn best_split(
        &self,
        features: &[usize],
        mtry: usize,
        start: usize,
        end: usize,
        stats: &Stats<K>,
        min_leaf: usize,
    ) -> Option<Split> {
        let count = end - start;
        let mut best: Option<Split> = None;
        let mut tried = 0;
        for &f in features {
            if tried == mtry {
                break;
            }
            let seg = self.segment(f, start, end);
            if seg[0].rank == seg[count - 1].rank {
                continue;
            }
            tried += 1;
            let mut left = [0.0; K];
            let mut left_w = 0.0;
            let mut best_proxy = best.as_ref().map_or(f64::NEG_INFINITY, |b| b.proxy);
            let mut found: Option<(usize, u32, u32)> = None;
            for i in 0..count - 1 {
                let e = seg[i];
                let s = e.sample as usize;
                let wy = &self.wy[s];
                for j in 0..K {
                    left[j] += wy[j];
                }
                left_w += self.w[s];
                let next = seg[i + 1].rank;
                if next == e.rank {
                    continue;
                }
                let nl = i + 1;
                if nl < min_leaf {
                    continue;
                }
                if count - nl < min_leaf {
                    break;
                }
                let right_w = stats.weight - left_w;
                let (mut pl, mut pr) = (0.0, 0.0);
                for (l, t) in left.iter().zip(&stats.sum) {
                    let r = t - l;
                    pl += l * l;
                    pr += r * r;
                }
                let proxy = pl / left_w + pr / right_w;
                if proxy > best_proxy {
                    best_proxy = proxy;
                    found = Some((nl, e.rank, next));
                }
            }
            if let Some((pos, rank_left, rank_right)) = found {
                best = Some(Split {
                    feature: f,
                    pos,
                    rank_left,
                    rank_right,
                    proxy: best_proxy,
                });
            }
        }
        best
    }

    /// Stable partition of every feature's segment by the chosen split; the children's sums.
    fn partition(&mut self, split: &Split, start: usize, end: usize) -> (Stats<K>, Stats<K>) {
        let m = self.m;
        let f = split.feature;
        let seg = &self.order[f * m + start..f * m + end];
        let (l, r) = seg.split_at(split.pos);
        let stats = (self.stats_of(l), self.stats_of(r));
        for e in l {
            self.goes_left[e.sample as usize] = true;
        }
        for e in r {
            self.goes_left[e.sample as usize] = false;
        }
        for g in 0..self.sorted.p {
            if g == f {
                continue;
            }
            let seg = &mut self.order[g * m + start..g * m + end];
            let scratch = &mut self.scratch[..end - start];
            let (mut li, mut ri) = (0usize, split.pos);
            for &e in seg.iter() {
                if self.goes_left[e.sample as usize] {
                    scratch[li] = e;
                    li += 1;
                } else {
                    scratch[ri] = e;
                    ri += 1;
                }
            }
            debug_assert_eq!(li, split.pos);
            seg.copy_from_slice(scratch);
        }
        stats
    }
}

/// scikit-learn's `RandomForestRegressor`: bagged multi-output CART trees, each grown on a
/// bootstrap sample of the training set's size (as sample weights), predictions averaged.
/// Features are sorted once for all trees; trees grow in parallel, tree `t` with its own
/// generator seeded from (`seed`, `t`), so the result does not depend on the thread count.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Forest {
    pub trees: Vec<Tree>,
    pub outputs: usize,
}

impl Forest {
    #[allow(clippy::too_many_arguments)]
    pub fn fit(
        x: &[f64],
        p: usize,
        y: &[f64],
        k: usize,
        n_trees: usize,
        bootstrap: bool,
        params: &TreeParams,
        seed: u64,
    ) -> Forest {
        let sorted = SortedFeatures::new(x, p);
        let n = sorted.rows();
        let trees = (0..n_trees.max(1))
            .into_par_iter()
            .map(|t| {
                let mut rng = ChaCha8Rng::seed_from_u64(seed);
                rng.set_stream(t as u64 + 1);
                let weights: Vec<u32> = if bootstrap {
                    let mut w = vec![0u32; n];
                    for _ in 0..n {
                        w[rng.random_range(0..n)] += 1;
                    }
                    w
                } else {
                    vec![1; n]
                };
                Tree::fit_sorted(&sorted, y, k, &weights, params, &mut rng)
            })
            .collect();
        Forest { trees, outputs: k }
    }

    pub fn predict_row(&self, row: &[f64]) -> Vec<f64> {
        let mut out = vec![0.0; self.outputs];
        for tree in &self.trees {
            for (o, v) in out.iter_mut().zip(tree.predict_row(row)) {
                *o += v;
            }
        }
        let n = self.trees.len() as f64;
        out.iter_mut().for_each(|o| *o /= n);
        out
    }
}

/// scikit-learn's `GradientBoostingRegressor` with squared-error loss for one output: start
/// from the training mean, then add `learning_rate` × a depth-limited tree fitted to the
/// residuals, `n_estimators` times (optionally on a random `subsample` of rows each round).
/// (scikit-learn's trees use the "friedman_mse" criterion, which for one output ranks splits
/// exactly as the squared-error reduction does.)
#[derive(Debug, Clone, PartialEq)]
pub struct Boosted {
    pub init: f64,
    pub learning_rate: f64,
    pub trees: Vec<Tree>,
}

impl Boosted {
    #[allow(clippy::too_many_arguments)]
    pub fn fit(
        x: &[f64],
        p: usize,
        target: &[f64],
        n_estimators: usize,
        learning_rate: f64,
        subsample: f64,
        params: &TreeParams,
        rng: &mut ChaCha8Rng,
    ) -> Boosted {
        let sorted = SortedFeatures::new(x, p);
        Self::fit_sorted(
            &sorted,
            x,
            target,
            n_estimators,
            learning_rate,
            subsample,
            params,
            rng,
        )
    }

    /// As [`Boosted::fit`] on features already sorted (shared between the two axes).
    #[allow(clippy::too_many_arguments)]
    pub fn fit_sorted(
        sorted: &SortedFeatures,
        x: &[f64],
        target: &[f64],
        n_estimators: usize,
        learning_rate: f64,
        subsample: f64,
        params: &TreeParams,
        rng: &mut ChaCha8Rng,
    ) -> Boosted {
        let p = sorted.features();
        let n = target.len();
        let init = target.iter().sum::<f64>() / n.max(1) as f64;
        let mut current = vec![init; n];
        let mut trees = Vec::with_capacity(n_estimators);
        let take = ((subsample.clamp(0.0, 1.0) * n as f64).round() as usize).clamp(1, n.max(1));
        let mut all: Vec<usize> = (0..n).collect();
        let mut weights = vec![1u32; n];
        let mut residual = vec![0.0; n];
        for _ in 0..n_estimators {
            for ((r, t), c) in residual.iter_mut().zip(target).zip(&current) {
                *r = t - c;
            }
            if take < n {
                all.shuffle(rng);
                weights.iter_mut().for_each(|w| *w = 0);
                for &i in &all[..take] {
                    weights[i] = 1;
                }
            }
            let tree = Tree::fit_sorted(sorted, &residual, 1, &weights, params, rng);
            for (i, c) in current.iter_mut().enumerate() {
                *c += learning_rate * tree.predict_row(&x[i * p..(i + 1) * p])[0];
            }
            trees.push(tree);
        }
        Boosted {
            init,
            learning_rate,
            trees,
        }
    }

    pub fn predict_row(&self, row: &[f64]) -> f64 {
        self.init
            + self
                .trees
                .iter()
                .map(|t| self.learning_rate * t.predict_row(row)[0])
                .sum::<f64>()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use smartcore::linalg::basic::matrix::DenseMatrix;
    use smartcore::tree::decision_tree_regressor::{
        DecisionTreeRegressor, DecisionTreeRegressorParameters,
    };

    fn toy(n: usize, seed: u64) -> (Vec<f64>, Vec<f64>) {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let p = 3;
        let mut x = Vec::with_capacity(n * p);
        let mut y = Vec::with_capacity(n);
        for _ in 0..n {
            let a: f64 = rng.random_range(-1.0..1.0);
            let b: f64 = rng.random_range(-1.0..1.0);
            let c: f64 = rng.random_range(-1.0..1.0);
            x.extend([a, b, c]);
            y.push((3.0 * a).sin() + b * b + 0.1 * c);
        }
        (x, y)
    }

    #[test]
    fn single_output_tree_matches_smartcore() {
        let (x, y) = toy(300, 7);
        let p = 3;
        let rows: Vec<usize> = (0..300).collect();
        let mut rng = ChaCha8Rng::seed_from_u64(0);
        // smartcore counts the root as level 1: its max_depth 6 is scikit-learn's (and our) 5.
        let params = TreeParams {
            max_depth: Some(5),
            ..Default::default()
        };
        let ours = Tree::fit(&x, p, &y, 1, &rows, &params, &mut rng);
        let rows2d: Vec<Vec<f64>> = x.chunks(p).map(<[f64]>::to_vec).collect();
        let xm = DenseMatrix::from_2d_vec(&rows2d).unwrap();
        let theirs = DecisionTreeRegressor::fit(
            &xm,
            &y,
            DecisionTreeRegressorParameters::default().with_max_depth(6),
        )
        .unwrap();
        let (tx, _) = toy(200, 8);
        let trows: Vec<Vec<f64>> = tx.chunks(p).map(<[f64]>::to_vec).collect();
        let tm = DenseMatrix::from_2d_vec(&trows).unwrap();
        let theirs_pred = theirs.predict(&tm).unwrap();
        let mut agree = 0;
        for (row, t) in trows.iter().zip(&theirs_pred) {
            if (ours.predict_row(row)[0] - t).abs() < 1e-9 {
                agree += 1;
            }
        }
        // Thresholds may differ (smartcore's are also midpoints, but ties break differently),
        // so a few test points on the far side of a boundary are allowed.
        assert!(
            agree >= 195,
            "only {agree}/200 predictions agree with smartcore"
        );
    }

    #[derive(serde::Deserialize)]
    struct Reference {
        p: usize,
        x: Vec<f64>,
        y: Vec<f64>,
        test_x: Vec<f64>,
        trees: Vec<ReferenceTree>,
        gradient_boosting: ReferenceBoosting,
    }

    #[derive(serde::Deserialize)]
    struct ReferenceTree {
        name: String,
        max_depth: Option<usize>,
        min_samples_leaf: usize,
        min_samples_split: usize,
        weights: Option<Vec<u32>>,
        node_count: usize,
        predict: Vec<Vec<f64>>,
        predict_train: Vec<Vec<f64>>,
    }

    #[derive(serde::Deserialize)]
    struct ReferenceBoosting {
        n_estimators: usize,
        learning_rate: f64,
        max_depth: usize,
        predict: Vec<f64>,
        predict_train: Vec<f64>,
    }

    fn reference() -> Reference {
        serde_json::from_str(include_str!("testdata/sklearn_tree.json")).unwrap()
    }

    /// scripts/localizer_tree_reference.py: scikit-learn's DecisionTreeRegressor on two
    /// outputs, with depth / leaf / split limits and with bootstrap sample weights.
    #[test]
    fn trees_match_scikit_learn() {
        let r = reference();
        let sorted = SortedFeatures::new(&r.x, r.p);
        let n = sorted.rows();
        for case in &r.trees {
            let params = TreeParams {
                max_depth: case.max_depth,
                min_samples_leaf: case.min_samples_leaf,
                min_samples_split: case.min_samples_split,
                max_features: None,
            };
            let weights = case.weights.clone().unwrap_or_else(|| vec![1; n]);
            let mut rng = ChaCha8Rng::seed_from_u64(0);
            let tree = Tree::fit_sorted(&sorted, &r.y, 2, &weights, &params, &mut rng);
            assert_eq!(tree.node_count(), case.node_count, "{}", case.name);
            // Identical partitions of the training rows (rows left out of a bootstrap sample
            // are like test points).
            for (i, (row, want)) in r.x.chunks(r.p).zip(&case.predict_train).enumerate() {
                if weights[i] == 0 {
                    continue;
                }
                let got = tree.predict_row(row);
                assert!(
                    (got[0] - want[0]).abs() < 1e-9 && (got[1] - want[1]).abs() < 1e-9,
                    "{}, training row {i}: {got:?} vs scikit-learn {want:?}",
                    case.name
                );
            }
            // Between training points, ties between features may resolve differently.
            let agree = r
                .test_x
                .chunks(r.p)
                .zip(&case.predict)
                .filter(|(row, want)| {
                    let got = tree.predict_row(row);
                    (got[0] - want[0]).abs() < 1e-9 && (got[1] - want[1]).abs() < 1e-9
                })
                .count();
            // Ties come from nodes of two or three rows, so limited trees agree (almost)
            // everywhere.
            let need = if case.min_samples_leaf > 1 || case.min_samples_split > 2 {
                45
            } else {
                30
            };
            assert!(agree >= need, "{}: {agree}/50 test points agree", case.name);
        }
        // Repeated rows are weights: the same tree as the explicit weight vector.
        let case = r.trees.iter().find(|c| c.weights.is_some()).unwrap();
        let rows: Vec<usize> = case
            .weights
            .as_ref()
            .unwrap()
            .iter()
            .enumerate()
            .flat_map(|(i, &c)| std::iter::repeat_n(i, c as usize))
            .collect();
        let mut rng = ChaCha8Rng::seed_from_u64(0);
        let tree = Tree::fit(&r.x, r.p, &r.y, 2, &rows, &TreeParams::default(), &mut rng);
        assert_eq!(tree.node_count(), case.node_count);
    }

    #[test]
    fn boosting_matches_scikit_learn() {
        let r = reference();
        let g = &r.gradient_boosting;
        let target: Vec<f64> = r.y.chunks(2).map(|v| v[0]).collect();
        let params = TreeParams {
            max_depth: Some(g.max_depth),
            ..Default::default()
        };
        let mut rng = ChaCha8Rng::seed_from_u64(0);
        let model = Boosted::fit(
            &r.x,
            r.p,
            &target,
            g.n_estimators,
            g.learning_rate,
            1.0,
            &params,
            &mut rng,
        );
        for (row, want) in r.x.chunks(r.p).zip(&g.predict_train) {
            let got = model.predict_row(row);
            assert!((got - want).abs() < 1e-9, "{got} vs scikit-learn {want}");
        }
        let agree = r
            .test_x
            .chunks(r.p)
            .zip(&g.predict)
            .filter(|(row, want)| (model.predict_row(row) - *want).abs() < 1e-9)
            .count();
        assert!(agree >= 30, "{agree}/50 test points agree");
    }

    #[test]
    fn unlimited_tree_interpolates_training_data() {
        let (x, y) = toy(100, 1);
        let rows: Vec<usize> = (0..100).collect();
        let mut rng = ChaCha8Rng::seed_from_u64(0);
        let y2: Vec<f64> = y.iter().flat_map(|v| [*v, -2.0 * v]).collect();
        let tree = Tree::fit(&x, 3, &y2, 2, &rows, &TreeParams::default(), &mut rng);
        for i in 0..100 {
            let pred = tree.predict_row(&x[i * 3..i * 3 + 3]);
            assert!((pred[0] - y[i]).abs() < 1e-12);
            assert!((pred[1] + 2.0 * y[i]).abs() < 1e-12);
        }
    }

    #[test]
    fn constant_features_give_a_single_leaf() {
        let x = vec![1.0; 20];
        let y: Vec<f64> = (0..20).map(f64::from).collect();
        let rows: Vec<usize> = (0..20).collect();
        let mut rng = ChaCha8Rng::seed_from_u64(0);
        let tree = Tree::fit(&x, 1, &y, 1, &rows, &TreeParams::default(), &mut rng);
        assert_eq!(tree.node_count(), 1);
        assert!((tree.predict_row(&[1.0])[0] - 9.5).abs() < 1e-12);
    }

    #[test]
    fn forest_is_deterministic_and_beats_the_mean() {
        let (x, y) = toy(400, 3);
        let a = Forest::fit(&x, 3, &y, 1, 20, true, &TreeParams::default(), 5);
        let b = Forest::fit(&x, 3, &y, 1, 20, true, &TreeParams::default(), 5);
        assert_eq!(a, b);
        let (tx, ty) = toy(200, 4);
        let mean = y.iter().sum::<f64>() / y.len() as f64;
        let mse = |f: &dyn Fn(&[f64]) -> f64| {
            tx.chunks(3)
                .zip(&ty)
                .map(|(r, t)| (f(r) - t).powi(2))
                .sum::<f64>()
                / 200.0
        };
        let forest_mse = mse(&|r| a.predict_row(r)[0]);
        let base = mse(&|_| mean);
        assert!(forest_mse < 0.2 * base, "{forest_mse} vs {base}");
    }

    #[test]
    fn boosting_reduces_training_error_each_round() {
        let (x, y) = toy(300, 9);
        let mut rng = ChaCha8Rng::seed_from_u64(0);
        let params = TreeParams {
            max_depth: Some(3),
            ..Default::default()
        };
        let few = Boosted::fit(&x, 3, &y, 5, 0.1, 1.0, &params, &mut rng);
        let many = Boosted::fit(&x, 3, &y, 100, 0.1, 1.0, &params, &mut rng);
        let err = |m: &Boosted| {
            x.chunks(3)
                .zip(&y)
                .map(|(r, t)| (m.predict_row(r) - t).powi(2))
                .sum::<f64>()
        };
        assert!(err(&many) < 0.3 * err(&few));
        let mean = y.iter().sum::<f64>() / 300.0;
        assert!((few.init - mean).abs() < 1e-12);
    }
}
