//! Evaluation protocols for the localization Table: a seeded random hold-out split (the
//! paper's) and leave-one-session-out. Consecutive fingerprints of a robot trajectory are
//! nearly identical, so a random split puts a near-copy of most test rows in the training set;
//! holding out whole recording sessions measures how a model does on a new walk.

use std::collections::BTreeMap;
use std::time::Instant;

use rand::SeedableRng;
use rand::seq::SliceRandom;
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use super::model::{Fitted, Hyperparameters, ModelKind};
use super::{FeatureSet, Fingerprint, LocalizeError, Metrics, MinMaxScaler, distance_errors};

#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Protocol {
    Holdout,
    LeaveOneSessionOut,
}

impl Protocol {
    pub fn as_str(self) -> &'static str {
        match self {
            Protocol::Holdout => "holdout",
            Protocol::LeaveOneSessionOut => "leave-one-session-out",
        }
    }
}

/// One train/test split.
#[derive(Debug, Clone)]
pub struct Fold {
    pub name: String,
    pub train: Vec<usize>,
    pub test: Vec<usize>,
}

/// scikit-learn's `train_test_split` sizes: ⌈fraction · n⌉ test rows, chosen by a seeded
/// shuffle; both parts sorted.
pub fn holdout_split(n: usize, test_fraction: f64, seed: u64) -> Result<Fold, LocalizeError> {
    let n_test = (test_fraction * n as f64).ceil() as usize;
    if n_test < 1 || n < n_test + 2 {
        return Err(LocalizeError::TooFewRows {
            what: "a hold-out split (at least 1 test and 2 training rows)",
            need: 3.max(n_test + 2),
            have: n,
        });
    }
    let mut idx: Vec<usize> = (0..n).collect();
    idx.shuffle(&mut ChaCha8Rng::seed_from_u64(seed));
    let mut test = idx[..n_test].to_vec();
    let mut train = idx[n_test..].to_vec();
    test.sort_unstable();
    train.sort_unstable();
    Ok(Fold {
        name: "holdout".into(),
        train,
        test,
    })
}

/// One fold per session (sorted by name), holding that session out.
pub fn leave_one_session_out(groups: &[String]) -> Result<Vec<Fold>, LocalizeError> {
    let mut by: BTreeMap<&str, Vec<usize>> = BTreeMap::new();
    for (i, g) in groups.iter().enumerate() {
        by.entry(g.as_str()).or_default().push(i);
    }
    if by.len() < 2 {
        return Err(LocalizeError::TooFewGroups { have: by.len() });
    }
    let n = groups.len();
    let folds: Vec<Fold> = by
        .iter()
        .map(|(name, test)| Fold {
            name: name.to_string(),
            train: (0..n).filter(|i| groups[*i] != *name).collect(),
            test: test.clone(),
        })
        .collect();
    if let Some(f) = folds.iter().find(|f| f.train.len() < 2) {
        return Err(LocalizeError::TooFewRows {
            what: "training without one session",
            need: 2,
            have: f.train.len(),
        });
    }
    Ok(folds)
}

/// Scaled training features, training targets, scaled test features, test targets.
type PreparedFold = (Vec<f64>, Vec<f64>, Vec<f64>, Vec<f64>);

/// What to evaluate.
#[derive(Debug, Clone)]
pub struct EvalConfig {
    pub models: Vec<ModelKind>,
    pub feature_sets: Vec<FeatureSet>,
    pub protocols: Vec<Protocol>,
    pub missing_rssi: f64,
    pub test_fraction: f64,
    pub seed: u64,
    pub hyper: Hyperparameters,
}

/// One row of `results.csv`: a model × feature set × protocol, errors pooled over the folds'
/// test rows (each row of the fingerprint is predicted once under leave-one-session-out).
#[derive(Debug, Clone, Serialize)]
pub struct ResultRow {
    pub model: ModelKind,
    pub model_name: &'static str,
    pub feature_set: FeatureSet,
    pub protocol: Protocol,
    pub folds: usize,
    pub test_rows: usize,
    #[serde(flatten)]
    pub metrics: Metrics,
    /// Mean distance error per fold (session name → MDE); one entry for the hold-out split.
    pub per_fold_mde: BTreeMap<String, f64>,
}

/// Wall time of fitting and predicting, summed over folds (kept out of results files so
/// that they stay byte-identical between runs; the manifest records them). Fits run
/// concurrently, so these are times under contention, not of a model alone.
#[derive(Debug, Clone, Serialize)]
pub struct Timing {
    pub model: ModelKind,
    pub feature_set: FeatureSet,
    pub protocol: Protocol,
    pub fit_seconds: f64,
    pub predict_seconds: f64,
}

#[derive(Debug, Clone, Default)]
pub struct Evaluation {
    pub rows: Vec<ResultRow>,
    pub timings: Vec<Timing>,
    /// Distance errors of every test prediction, per (protocol, model, feature set).
    pub errors: BTreeMap<(Protocol, ModelKind, FeatureSet), Vec<f64>>,
    /// Fold name → feature names constant on that fold's training part.
    pub constant_features: BTreeMap<String, Vec<String>>,
    pub holdout: Option<Fold>,
    pub sessions: Vec<String>,
}

/// One fit and prediction: a model on one fold of one feature set.
struct Job {
    plan: usize,
    set: usize,
    model: usize,
    fold: usize,
}

/// What a job returns: predictions (row-major x, y) and its fit and predict seconds.
type JobResult = Result<(Vec<f64>, f64, f64), LocalizeError>;

/// Runs every requested model × feature set × protocol × fold. The fits are independent, so
/// they run in parallel on the current rayon pool (largest models first, so that two cores
/// stay busy), each seeded as before; results are gathered in the fixed order protocol,
/// feature set, model, fold, so the output does not depend on the thread count or the
/// schedule. `progress(message, total)` is told after each fit.
pub fn evaluate(
    fp: &Fingerprint,
    cfg: &EvalConfig,
    progress: &(dyn Fn(&str, usize) + Sync),
) -> Result<Evaluation, LocalizeError> {
    use rayon::prelude::*;
    if fp.anchors.is_empty() {
        return Err(LocalizeError::NoAnchors);
    }
    let mut ev = Evaluation::default();
    let mut plans: Vec<(Protocol, Vec<Fold>)> = Vec::new();
    for &protocol in &cfg.protocols {
        match protocol {
            Protocol::Holdout => {
                let fold = holdout_split(fp.len(), cfg.test_fraction, cfg.seed)?;
                ev.holdout = Some(fold.clone());
                plans.push((protocol, vec![fold]));
            }
            Protocol::LeaveOneSessionOut => {
                let groups = fp
                    .groups
                    .as_ref()
                    .ok_or(LocalizeError::TooFewGroups { have: 0 })?;
                let folds = leave_one_session_out(groups)?;
                ev.sessions = folds.iter().map(|f| f.name.clone()).collect();
                plans.push((protocol, folds));
            }
        }
    }
    // Scale each fold once per feature set, shared by all models: prepared[plan][set][fold].
    let mut prepared: Vec<Vec<Vec<PreparedFold>>> = Vec::new();
    for (protocol, folds) in &plans {
        let mut per_set = Vec::new();
        for &set in &cfg.feature_sets {
            let p = set.width(fp.anchors.len());
            let names = set.names(&fp.anchors);
            let mut per_fold = Vec::new();
            for fold in folds {
                let mut xtr = fp.features(&fold.train, set, cfg.missing_rssi);
                let mut xte = fp.features(&fold.test, set, cfg.missing_rssi);
                let scaler = MinMaxScaler::fit_flat(&xtr, p, super::FEATURE_RANGE);
                let constant: Vec<String> = scaler
                    .constant_columns()
                    .into_iter()
                    .map(|j| names[j].clone())
                    .collect();
                if !constant.is_empty() {
                    ev.constant_features.insert(
                        format!("{}/{}/{}", protocol.as_str(), fold.name, set.as_str()),
                        constant,
                    );
                }
                scaler.transform_in_place(&mut xtr);
                scaler.transform_in_place(&mut xte);
                per_fold.push((xtr, fp.targets(&fold.train), xte, fp.targets(&fold.test)));
            }
            per_set.push(per_fold);
        }
        prepared.push(per_set);
    }
    let mut jobs = Vec::new();
    for (plan, (_, folds)) in plans.iter().enumerate() {
        for set in 0..cfg.feature_sets.len() {
            for model in 0..cfg.models.len() {
                for fold in 0..folds.len() {
                    jobs.push(Job {
                        plan,
                        set,
                        model,
                        fold,
                    });
                }
            }
        }
    }
    let total = jobs.len();
    // Schedule the slow families first; `order` only changes when a job runs, not its result.
    let mut order: Vec<usize> = (0..total).collect();
    order.sort_by_key(|&j| {
        let job = &jobs[j];
        let rows = prepared[job.plan][job.set][job.fold].1.len();
        std::cmp::Reverse(cost_rank(cfg.models[job.model]) * rows)
    });
    let done = std::sync::atomic::AtomicUsize::new(0);
    let mut results: Vec<(usize, JobResult)> = order
        .par_iter()
        .with_max_len(1)
        .map(|&j| {
            let job = &jobs[j];
            let kind = cfg.models[job.model];
            let set = cfg.feature_sets[job.set];
            let p = set.width(fp.anchors.len());
            let (xtr, ytr, xte, _) = &prepared[job.plan][job.set][job.fold];
            let t0 = Instant::now();
            let out = Fitted::fit(kind, &cfg.hyper, xtr, p, ytr, cfg.seed).map(|model| {
                let t1 = Instant::now();
                let yp = model.predict(xte, p);
                ((t1 - t0).as_secs_f64(), t1.elapsed().as_secs_f64(), yp)
            });
            let n = done.fetch_add(1, std::sync::atomic::Ordering::Relaxed) + 1;
            progress(
                &format!(
                    "{n}/{total}: {} / {} / {} / {}",
                    plans[job.plan].0.as_str(),
                    set.as_str(),
                    kind.as_str(),
                    plans[job.plan].1[job.fold].name
                ),
                total,
            );
            (j, out.map(|(f, pr, yp)| (yp, f, pr)))
        })
        .collect();
    results.sort_by_key(|(j, _)| *j);
    let mut results = results.into_iter().map(|(_, r)| r);
    for (plan, (protocol, folds)) in plans.iter().enumerate() {
        for (si, &set) in cfg.feature_sets.iter().enumerate() {
            for &kind in &cfg.models {
                let (mut fit_s, mut pred_s) = (0.0, 0.0);
                let mut truth = Vec::new();
                let mut pred = Vec::new();
                let mut per_fold = BTreeMap::new();
                for (fi, fold) in folds.iter().enumerate() {
                    let (yp, f, pr) = results.next().expect("one result per job, in job order")?;
                    fit_s += f;
                    pred_s += pr;
                    let yte = &prepared[plan][si][fi].3;
                    let d = distance_errors(yte, &yp);
                    per_fold.insert(
                        fold.name.clone(),
                        d.iter().sum::<f64>() / d.len().max(1) as f64,
                    );
                    truth.extend_from_slice(yte);
                    pred.extend(yp);
                }
                let metrics = Metrics::compute(&truth, &pred);
                ev.errors
                    .insert((*protocol, kind, set), distance_errors(&truth, &pred));
                ev.rows.push(ResultRow {
                    model: kind,
                    model_name: kind.paper_name(),
                    feature_set: set,
                    protocol: *protocol,
                    folds: folds.len(),
                    test_rows: metrics.n,
                    metrics,
                    per_fold_mde: per_fold,
                });
                ev.timings.push(Timing {
                    model: kind,
                    feature_set: set,
                    protocol: *protocol,
                    fit_seconds: fit_s,
                    predict_seconds: pred_s,
                });
            }
        }
    }
    Ok(ev)
}

/// Relative cost of fitting a family on the same rows, for scheduling only.
fn cost_rank(kind: ModelKind) -> usize {
    match kind {
        ModelKind::GaussianProcess => 6,
        ModelKind::Svr => 5,
        ModelKind::Mlp => 4,
        ModelKind::RandomForest => 3,
        ModelKind::GradientBoosting => 2,
        ModelKind::DecisionTree => 1,
    }
}

impl Evaluation {
    /// The protocol that decides the chosen model: leave-one-session-out when it was run.
    pub fn primary_protocol(&self) -> Option<Protocol> {
        self.rows.iter().map(|r| r.protocol).max()
    }

    /// The lowest mean distance error under the primary protocol (ties: Table order).
    pub fn best(&self) -> Option<&ResultRow> {
        let primary = self.primary_protocol()?;
        self.rows
            .iter()
            .filter(|r| r.protocol == primary && r.metrics.mean_distance_error.is_finite())
            .min_by(|a, b| {
                a.metrics
                    .mean_distance_error
                    .total_cmp(&b.metrics.mean_distance_error)
            })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn holdout_sizes_follow_scikit_learn() {
        let f = holdout_split(10, 0.25, 1).unwrap();
        assert_eq!(f.test.len(), 3);
        assert_eq!(f.train.len(), 7);
        let mut all: Vec<usize> = f.train.iter().chain(&f.test).copied().collect();
        all.sort_unstable();
        assert_eq!(all, (0..10).collect::<Vec<_>>());
        assert_eq!(holdout_split(10, 0.25, 1).unwrap().test, f.test);
        assert!(matches!(
            holdout_split(2, 0.2, 1),
            Err(LocalizeError::TooFewRows { .. })
        ));
    }

    #[test]
    fn sessions_make_one_fold_each() {
        let g: Vec<String> = ["b", "a", "b", "c"].iter().map(|s| s.to_string()).collect();
        let folds = leave_one_session_out(&g).unwrap();
        assert_eq!(
            folds.iter().map(|f| f.name.as_str()).collect::<Vec<_>>(),
            ["a", "b", "c"]
        );
        assert_eq!(folds[1].test, vec![0, 2]);
        assert_eq!(folds[1].train, vec![1, 3]);
        let one: Vec<String> = vec!["s".into(); 5];
        assert!(matches!(
            leave_one_session_out(&one),
            Err(LocalizeError::TooFewGroups { have: 1 })
        ));
    }
}
