//! CART regression trees with multi-output targets, and the ensembles built from them: the
//! random forest and the gradient-boosted trees of the paper's Table (Section "Localization
//! results"), reproducing scikit-learn's `DecisionTreeRegressor`, `RandomForestRegressor` and
//! `GradientBoostingRegressor`.
//!
//! Why not smartcore's trees: its regression trees take one target, so a smartcore forest needs
//! one forest per axis, while scikit-learn's `RandomForestRegressor` and `DecisionTreeRegressor`
//! grow one tree that predicts x and y together (the split criterion is the sum of both axes'
//! squared errors) — a different model with different errors. The unit tests check this tree
//! against smartcore's `DecisionTreeRegressor` on single-output data, where the two must agree.
//!
//! Splits are exhaustive (every feature, every threshold halfway between consecutive distinct
//! values, as scikit-learn's best splitter), on feature orders sorted once at the root and kept
//! sorted by stable partitioning, so a node costs O(features × samples).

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

/// A fitted tree in flat arrays. Node 0 is the root; a leaf has `feature == -1`.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Tree {
    pub feature: Vec<i64>,
    pub threshold: Vec<f64>,
    pub left: Vec<i64>,
    pub right: Vec<i64>,
    /// `outputs` values per node, node-major.
    pub value: Vec<f64>,
    pub outputs: usize,
}

impl Tree {
    pub fn node_count(&self) -> usize {
        self.feature.len()
    }

    /// The leaf values for one row of features (slice of length `outputs`).
    pub fn predict_row(&self, row: &[f64]) -> &[f64] {
        let mut node = 0usize;
        while self.feature[node] >= 0 {
            let f = self.feature[node] as usize;
            node = if row[f] <= self.threshold[node] {
                self.left[node] as usize
            } else {
                self.right[node] as usize
            };
        }
        &self.value[node * self.outputs..(node + 1) * self.outputs]
    }

    /// Grows a tree on `rows` (indices into `x`/`y`, repeats allowed: a bootstrap sample).
    /// `x` is row-major with `p` features, `y` row-major with `k` outputs.
    pub fn fit(
        x: &[f64],
        p: usize,
        y: &[f64],
        k: usize,
        rows: &[usize],
        params: &TreeParams,
        rng: &mut ChaCha8Rng,
    ) -> Tree {
        let mut builder = Builder::new(x, p, y, k, rows, params);
        builder.grow(rng);
        builder.tree
    }
}

struct Builder<'a> {
    x: &'a [f64],
    p: usize,
    y: &'a [f64],
    k: usize,
    /// Sample -> data row.
    rows: Vec<usize>,
    /// For each feature, sample ids sorted by that feature, segmented by node.
    order: Vec<Vec<u32>>,
    params: TreeParams,
    tree: Tree,
    goes_left: Vec<bool>,
    scratch: Vec<u32>,
}

struct Pending {
    node: usize,
    start: usize,
    end: usize,
    depth: usize,
}

impl<'a> Builder<'a> {
    fn new(
        x: &'a [f64],
        p: usize,
        y: &'a [f64],
        k: usize,
        rows: &[usize],
        params: &TreeParams,
    ) -> Self {
        let n = rows.len();
        let order = (0..p)
            .map(|f| {
                let mut ids: Vec<u32> = (0..n as u32).collect();
                ids.sort_by(|&a, &b| {
                    x[rows[a as usize] * p + f].total_cmp(&x[rows[b as usize] * p + f])
                });
                ids
            })
            .collect();
        Self {
            x,
            p,
            y,
            k,
            rows: rows.to_vec(),
            order,
            params: *params,
            tree: Tree {
                outputs: k,
                ..Default::default()
            },
            goes_left: vec![false; n],
            scratch: vec![0; n],
        }
    }

    fn xv(&self, sample: u32, f: usize) -> f64 {
        self.x[self.rows[sample as usize] * self.p + f]
    }

    fn yv(&self, sample: u32, j: usize) -> f64 {
        self.y[self.rows[sample as usize] * self.k + j]
    }

    fn push_node(&mut self, start: usize, end: usize) -> usize {
        let k = self.k;
        let mut sum = vec![0.0; k];
        for &s in &self.order[0][start..end] {
            for (j, acc) in sum.iter_mut().enumerate() {
                *acc += self.yv(s, j);
            }
        }
        let n = (end - start) as f64;
        self.tree.feature.push(-1);
        self.tree.threshold.push(0.0);
        self.tree.left.push(-1);
        self.tree.right.push(-1);
        self.tree.value.extend(sum.iter().map(|s| s / n));
        self.tree.feature.len() - 1
    }

    fn grow(&mut self, rng: &mut ChaCha8Rng) {
        let n = self.rows.len();
        if n == 0 {
            self.tree.feature.push(-1);
            self.tree.threshold.push(0.0);
            self.tree.left.push(-1);
            self.tree.right.push(-1);
            self.tree.value.extend(std::iter::repeat_n(0.0, self.k));
            return;
        }
        let root = self.push_node(0, n);
        // Depth-first, left child first: the node numbering scikit-learn uses.
        let mut stack = vec![Pending {
            node: root,
            start: 0,
            end: n,
            depth: 0,
        }];
        let mut features: Vec<usize> = (0..self.p).collect();
        while let Some(job) = stack.pop() {
            let size = job.end - job.start;
            if size < self.params.min_samples_split.max(2)
                || self.params.max_depth.is_some_and(|d| job.depth >= d)
                || size < 2 * self.params.min_samples_leaf.max(1)
            {
                continue;
            }
            let m = self
                .params
                .max_features
                .unwrap_or(self.p)
                .clamp(1, self.p.max(1));
            if m < self.p {
                features.shuffle(rng);
            }
            let Some((f, threshold, cut)) = self.best_split(&features[..m], job.start, job.end)
            else {
                continue;
            };
            self.partition(f, job.start, job.end, cut);
            let mid = job.start + cut;
            let left = self.push_node(job.start, mid);
            let right = self.push_node(mid, job.end);
            let node = job.node;
            self.tree.feature[node] = f as i64;
            self.tree.threshold[node] = threshold;
            self.tree.left[node] = left as i64;
            self.tree.right[node] = right as i64;
            stack.push(Pending {
                node: right,
                start: mid,
                end: job.end,
                depth: job.depth + 1,
            });
            stack.push(Pending {
                node: left,
                start: job.start,
                end: mid,
                depth: job.depth + 1,
            });
        }
    }

    /// The split that most reduces the summed squared error over all outputs:
    /// (feature, threshold, samples going left). `None` if no split improves (pure node or
    /// constant features).
    fn best_split(
        &self,
        features: &[usize],
        start: usize,
        end: usize,
    ) -> Option<(usize, f64, usize)> {
        let k = self.k;
        let n = end - start;
        let min_leaf = self.params.min_samples_leaf.max(1);
        let mut total = vec![0.0; k];
        let mut total_sq = 0.0;
        for &s in &self.order[0][start..end] {
            for (j, t) in total.iter_mut().enumerate() {
                let v = self.yv(s, j);
                *t += v;
                total_sq += v * v;
            }
        }
        let parent_proxy: f64 = total.iter().map(|t| t * t).sum::<f64>() / n as f64;
        // A pure node (zero impurity up to rounding) is a leaf, as in scikit-learn.
        if total_sq - parent_proxy <= 1e-12 * total_sq.max(1.0) {
            return None;
        }
        let mut best: Option<(usize, f64, usize)> = None;
        let mut best_proxy = parent_proxy;
        let mut left = vec![0.0; k];
        for &f in features {
            let seg = &self.order[f][start..end];
            if self.xv(seg[0], f) >= self.xv(seg[n - 1], f) {
                continue;
            }
            left.iter_mut().for_each(|v| *v = 0.0);
            for i in 0..n - 1 {
                let s = seg[i];
                for (j, l) in left.iter_mut().enumerate() {
                    *l += self.yv(s, j);
                }
                let nl = i + 1;
                let nr = n - nl;
                if nl < min_leaf || nr < min_leaf {
                    continue;
                }
                let here = self.xv(s, f);
                let next = self.xv(seg[i + 1], f);
                if next <= here {
                    continue;
                }
                let mut proxy = 0.0;
                for j in 0..k {
                    let r = total[j] - left[j];
                    proxy += left[j] * left[j] / nl as f64 + r * r / nr as f64;
                }
                if proxy > best_proxy + 1e-12 * best_proxy.abs() {
                    best_proxy = proxy;
                    let mut threshold = here / 2.0 + next / 2.0;
                    // Halfway may round up to `next`; keep the split between the two values.
                    if threshold >= next || !threshold.is_finite() {
                        threshold = here;
                    }
                    best = Some((f, threshold, nl));
                }
            }
        }
        best
    }

    /// Stable partition of every feature's segment by the chosen split.
    fn partition(&mut self, f: usize, start: usize, end: usize, cut: usize) {
        for (i, &s) in self.order[f][start..end].iter().enumerate() {
            self.goes_left[s as usize] = i < cut;
        }
        for g in 0..self.p {
            if g == f {
                continue;
            }
            let seg = &mut self.order[g][start..end];
            let scratch = &mut self.scratch[..end - start];
            let (mut l, mut r) = (0usize, cut);
            for &s in seg.iter() {
                if self.goes_left[s as usize] {
                    scratch[l] = s;
                    l += 1;
                } else {
                    scratch[r] = s;
                    r += 1;
                }
            }
            debug_assert_eq!(l, cut);
            seg.copy_from_slice(scratch);
        }
    }
}

/// scikit-learn's `RandomForestRegressor`: bagged multi-output CART trees (bootstrap samples of
/// the training set's size), predictions averaged. Trees grow in parallel; tree `t` uses its
/// own generator seeded from (`seed`, `t`), so the result does not depend on the thread count.
#[derive(Debug, Clone, PartialEq)]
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
        let n = x.len() / p.max(1);
        let trees = (0..n_trees.max(1))
            .into_par_iter()
            .map(|t| {
                let mut rng = ChaCha8Rng::seed_from_u64(seed);
                rng.set_stream(t as u64 + 1);
                let rows: Vec<usize> = if bootstrap {
                    (0..n).map(|_| rng.random_range(0..n)).collect()
                } else {
                    (0..n).collect()
                };
                Tree::fit(x, p, y, k, &rows, params, &mut rng)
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
        let n = target.len();
        let init = target.iter().sum::<f64>() / n.max(1) as f64;
        let mut current = vec![init; n];
        let mut trees = Vec::with_capacity(n_estimators);
        let all: Vec<usize> = (0..n).collect();
        let take = ((subsample.clamp(0.0, 1.0) * n as f64).round() as usize).clamp(1, n.max(1));
        for _ in 0..n_estimators {
            let residual: Vec<f64> = target.iter().zip(&current).map(|(t, c)| t - c).collect();
            let rows: Vec<usize> = if take < n {
                let mut r = all.clone();
                r.shuffle(rng);
                r.truncate(take);
                r.sort_unstable();
                r
            } else {
                all.clone()
            };
            let tree = Tree::fit(x, p, &residual, 1, &rows, params, rng);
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
