//! The six model families of the paper's localization Table, their hyper-parameters, and the
//! saved model ([`Localizer`]) that pipeline-run loads.
//!
//! A saved model is a folder with `localizer.json` (format, model family, feature set, anchor →
//! column map, missing-RSSI value, fitted scaler, hyper-parameters, small scalars) and
//! `model.safetensors` (the fitted arrays: trees, support vectors, network weights, GP weights).

use std::collections::{BTreeMap, HashMap};
use std::path::Path;

use candle_core::{Device, Tensor};
use serde::{Deserialize, Serialize};

use super::gp::{GaussianProcess, GpParams, Kernel};
use super::mlp::{Mlp, MlpParams};
use super::svr::{RbfGram, SvrAxis, SvrParams};
use super::tree::{Boosted, Forest, Tree, TreeParams};
use super::{FeatureSet, LocalizeError, MinMaxScaler, feature_row};

/// The paper's six model families.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum ModelKind {
    Svr,
    RandomForest,
    DecisionTree,
    Mlp,
    GradientBoosting,
    GaussianProcess,
}

impl ModelKind {
    /// In the paper's Table order.
    pub const ALL: [ModelKind; 6] = [
        ModelKind::Svr,
        ModelKind::RandomForest,
        ModelKind::DecisionTree,
        ModelKind::Mlp,
        ModelKind::GradientBoosting,
        ModelKind::GaussianProcess,
    ];

    pub fn as_str(self) -> &'static str {
        match self {
            ModelKind::Svr => "svr",
            ModelKind::RandomForest => "random-forest",
            ModelKind::DecisionTree => "decision-tree",
            ModelKind::Mlp => "mlp",
            ModelKind::GradientBoosting => "gradient-boosting",
            ModelKind::GaussianProcess => "gaussian-process",
        }
    }

    /// The row name in the paper's Table.
    pub fn paper_name(self) -> &'static str {
        match self {
            ModelKind::Svr => "SVM",
            ModelKind::RandomForest => "Random Forest",
            ModelKind::DecisionTree => "Decision Tree",
            ModelKind::Mlp => "MLP",
            ModelKind::GradientBoosting => "Gradient Boosting",
            ModelKind::GaussianProcess => "Gaussian Process",
        }
    }

    pub fn parse(text: &str) -> Option<Self> {
        let t = text.trim().to_ascii_lowercase();
        let t = match t.as_str() {
            "svm" => "svr",
            "rf" => "random-forest",
            "dt" | "tree" => "decision-tree",
            "gb" | "gbr" => "gradient-boosting",
            "gp" => "gaussian-process",
            other => other,
        };
        Self::ALL.into_iter().find(|k| k.as_str() == t)
    }
}

/// Every model's hyper-parameters; defaults are scikit-learn's (see each field).
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
pub struct Hyperparameters {
    pub svr: SvrParams,
    /// Trees in the random forest (scikit-learn 100).
    pub rf_trees: usize,
    /// Random-forest tree limits; `max_features` None = all features (scikit-learn's 1.0).
    pub rf: TreeParams,
    pub decision_tree: TreeParams,
    pub mlp: MlpParams,
    /// Boosting rounds per axis (scikit-learn 100).
    pub gb_trees: usize,
    /// Shrinkage (scikit-learn 0.1).
    pub gb_learning_rate: f64,
    /// Row fraction per round (scikit-learn 1.0).
    pub gb_subsample: f64,
    /// Boosting tree limits (scikit-learn max_depth 3).
    pub gb: TreeParams,
    pub gp: GpParams,
}

impl Default for Hyperparameters {
    fn default() -> Self {
        Self {
            svr: SvrParams::default(),
            rf_trees: 100,
            rf: TreeParams::default(),
            decision_tree: TreeParams::default(),
            mlp: MlpParams::default(),
            gb_trees: 100,
            gb_learning_rate: 0.1,
            gb_subsample: 1.0,
            gb: TreeParams {
                max_depth: Some(3),
                ..TreeParams::default()
            },
            gp: GpParams::default(),
        }
    }
}

/// A fitted model (on scaled features, predicting (x, y) in metres).
#[derive(Debug, Clone, PartialEq)]
pub enum Fitted {
    Svr([SvrAxis; 2]),
    RandomForest(Forest),
    DecisionTree(Tree),
    Mlp(Mlp),
    GradientBoosting([Boosted; 2]),
    GaussianProcess(GaussianProcess),
}

fn model_err(kind: ModelKind, e: impl std::fmt::Display) -> LocalizeError {
    LocalizeError::Model {
        model: kind.as_str(),
        message: e.to_string(),
    }
}

impl Fitted {
    /// Fits `kind` on row-major scaled features `x` (n × p) and targets `y` (n × 2).
    pub fn fit(
        kind: ModelKind,
        hyper: &Hyperparameters,
        x: &[f64],
        p: usize,
        y: &[f64],
        seed: u64,
    ) -> Result<Self, LocalizeError> {
        let n = y.len() / 2;
        if n == 0 {
            return Err(model_err(kind, "no training rows"));
        }
        let axis = |a: usize| -> Vec<f64> { (0..n).map(|i| y[i * 2 + a]).collect() };
        Ok(match kind {
            ModelKind::Svr => {
                let (ax, ay) = (axis(0), axis(1));
                let gamma = hyper
                    .svr
                    .gamma
                    .unwrap_or_else(|| super::svr::scale_gamma(x, p));
                let gram = RbfGram::new(x, p, gamma);
                let (fx, fy) = rayon::join(
                    || SvrAxis::fit_gram(&gram, x, p, &ax, &hyper.svr),
                    || SvrAxis::fit_gram(&gram, x, p, &ay, &hyper.svr),
                );
                Fitted::Svr([
                    fx.map_err(|e| model_err(kind, e))?,
                    fy.map_err(|e| model_err(kind, e))?,
                ])
            }
            ModelKind::RandomForest => Fitted::RandomForest(Forest::fit(
                x,
                p,
                y,
                2,
                hyper.rf_trees,
                true,
                &hyper.rf,
                seed,
            )),
            ModelKind::DecisionTree => {
                let rows: Vec<usize> = (0..n).collect();
                let mut rng = <rand_chacha::ChaCha8Rng as rand::SeedableRng>::seed_from_u64(seed);
                Fitted::DecisionTree(Tree::fit(x, p, y, 2, &rows, &hyper.decision_tree, &mut rng))
            }
            ModelKind::Mlp => {
                Fitted::Mlp(Mlp::fit(x, p, y, 2, &hyper.mlp, seed).map_err(|e| model_err(kind, e))?)
            }
            ModelKind::GradientBoosting => {
                let (ax, ay) = (axis(0), axis(1));
                let boost = |t: &[f64], stream: u64| {
                    let mut rng =
                        <rand_chacha::ChaCha8Rng as rand::SeedableRng>::seed_from_u64(seed);
                    rng.set_stream(stream);
                    Boosted::fit(
                        x,
                        p,
                        t,
                        hyper.gb_trees,
                        hyper.gb_learning_rate,
                        hyper.gb_subsample,
                        &hyper.gb,
                        &mut rng,
                    )
                };
                let (bx, by) = rayon::join(|| boost(&ax, 1), || boost(&ay, 2));
                Fitted::GradientBoosting([bx, by])
            }
            ModelKind::GaussianProcess => Fitted::GaussianProcess(
                GaussianProcess::fit(x, p, y, 2, &hyper.gp, seed)
                    .map_err(|e| model_err(kind, e))?,
            ),
        })
    }

    pub fn kind(&self) -> ModelKind {
        match self {
            Fitted::Svr(_) => ModelKind::Svr,
            Fitted::RandomForest(_) => ModelKind::RandomForest,
            Fitted::DecisionTree(_) => ModelKind::DecisionTree,
            Fitted::Mlp(_) => ModelKind::Mlp,
            Fitted::GradientBoosting(_) => ModelKind::GradientBoosting,
            Fitted::GaussianProcess(_) => ModelKind::GaussianProcess,
        }
    }

    /// (x, y) for one row of scaled features.
    pub fn predict_row(&self, row: &[f64]) -> [f64; 2] {
        match self {
            Fitted::Svr([a, b]) => [a.predict_row(row), b.predict_row(row)],
            Fitted::RandomForest(f) => {
                let v = f.predict_row(row);
                [v[0], v[1]]
            }
            Fitted::DecisionTree(t) => {
                let v = t.predict_row(row);
                [v[0], v[1]]
            }
            Fitted::Mlp(m) => {
                let v = m.predict_row(row);
                [v[0], v[1]]
            }
            Fitted::GradientBoosting([a, b]) => [a.predict_row(row), b.predict_row(row)],
            Fitted::GaussianProcess(g) => {
                let v = g.predict_row(row);
                [v[0], v[1]]
            }
        }
    }

    /// Row-major (x, y) predictions for row-major features, rows in parallel.
    pub fn predict(&self, x: &[f64], p: usize) -> Vec<f64> {
        use rayon::prelude::*;
        x.par_chunks(p)
            .flat_map_iter(|r| self.predict_row(r))
            .collect()
    }

    /// Small numbers kept in `localizer.json`.
    fn scalars(&self) -> serde_json::Value {
        match self {
            Fitted::Svr([a, b]) => serde_json::json!({
                "gamma": a.gamma, "bias": [a.bias, b.bias], "support_vectors": [a.weights.len(), b.weights.len()],
            }),
            Fitted::RandomForest(f) => serde_json::json!({ "trees": f.trees.len() }),
            Fitted::DecisionTree(t) => serde_json::json!({ "nodes": t.node_count() }),
            Fitted::Mlp(m) => {
                serde_json::json!({ "sizes": m.sizes, "epochs": m.epochs, "final_loss": m.final_loss })
            }
            Fitted::GradientBoosting([a, b]) => serde_json::json!({
                "init": [a.init, b.init], "learning_rate": a.learning_rate, "trees": [a.trees.len(), b.trees.len()],
            }),
            Fitted::GaussianProcess(g) => serde_json::json!({
                "kernel": g.kernel, "y_mean": g.y_mean, "y_std": g.y_std,
                "log_marginal_likelihood": g.log_marginal_likelihood, "train_points": g.alpha.len() / 2,
            }),
        }
    }

    fn arrays(&self) -> Arrays {
        let mut a = Arrays::default();
        match self {
            Fitted::Svr(axes) => {
                for (name, ax) in ["x", "y"].iter().zip(axes) {
                    a.f64(
                        &format!("{name}.support"),
                        ax.support.clone(),
                        vec![ax.weights.len(), ax.p],
                    );
                    a.f64(
                        &format!("{name}.weights"),
                        ax.weights.clone(),
                        vec![ax.weights.len()],
                    );
                }
            }
            Fitted::RandomForest(f) => a.trees("forest", &f.trees),
            Fitted::DecisionTree(t) => a.trees("tree", std::slice::from_ref(t)),
            Fitted::Mlp(m) => {
                for (l, (w, b)) in m.weights.iter().zip(&m.biases).enumerate() {
                    a.f64(
                        &format!("layer{l}.weight"),
                        w.clone(),
                        vec![m.sizes[l], m.sizes[l + 1]],
                    );
                    a.f64(&format!("layer{l}.bias"), b.clone(), vec![m.sizes[l + 1]]);
                }
            }
            Fitted::GradientBoosting(axes) => {
                for (name, ax) in ["x", "y"].iter().zip(axes) {
                    a.trees(name, &ax.trees);
                }
            }
            Fitted::GaussianProcess(g) => {
                let n = g.alpha.len() / 2;
                a.f64("x_train", g.x_train.clone(), vec![n, g.p]);
                a.f64("alpha", g.alpha.clone(), vec![n, 2]);
            }
        }
        a
    }

    fn from_parts(
        kind: ModelKind,
        scalars: &serde_json::Value,
        arrays: &Arrays,
        p: usize,
    ) -> Result<Self, LocalizeError> {
        let s = |key: &str| -> Result<serde_json::Value, LocalizeError> {
            scalars.get(key).cloned().ok_or_else(|| {
                LocalizeError::SavedModel(format!("localizer.json lacks model.{key}"))
            })
        };
        let de = |key: &str| -> Result<Vec<f64>, LocalizeError> {
            serde_json::from_value(s(key)?)
                .map_err(|e| LocalizeError::SavedModel(format!("model.{key}: {e}")))
        };
        Ok(match kind {
            ModelKind::Svr => {
                let gamma: f64 = serde_json::from_value(s("gamma")?)
                    .map_err(|e| LocalizeError::SavedModel(format!("model.gamma: {e}")))?;
                let bias = de("bias")?;
                let axis = |name: &str, b: f64| -> Result<SvrAxis, LocalizeError> {
                    Ok(SvrAxis {
                        gamma,
                        p,
                        support: arrays.get_f64(&format!("{name}.support"))?,
                        weights: arrays.get_f64(&format!("{name}.weights"))?,
                        bias: b,
                    })
                };
                Fitted::Svr([
                    axis("x", bias[0])?,
                    axis("y", *bias.get(1).unwrap_or(&0.0))?,
                ])
            }
            ModelKind::RandomForest => Fitted::RandomForest(Forest {
                trees: arrays.get_trees("forest", 2)?,
                outputs: 2,
            }),
            ModelKind::DecisionTree => Fitted::DecisionTree(
                arrays
                    .get_trees("tree", 2)?
                    .into_iter()
                    .next()
                    .ok_or_else(|| LocalizeError::SavedModel("no tree".into()))?,
            ),
            ModelKind::Mlp => {
                let sizes: Vec<usize> = serde_json::from_value(s("sizes")?)
                    .map_err(|e| LocalizeError::SavedModel(format!("model.sizes: {e}")))?;
                let layers = sizes.len().saturating_sub(1);
                let mut weights = Vec::new();
                let mut biases = Vec::new();
                for l in 0..layers {
                    weights.push(arrays.get_f64(&format!("layer{l}.weight"))?);
                    biases.push(arrays.get_f64(&format!("layer{l}.bias"))?);
                }
                Fitted::Mlp(Mlp {
                    sizes,
                    weights,
                    biases,
                    epochs: 0,
                    final_loss: f64::NAN,
                })
            }
            ModelKind::GradientBoosting => {
                let init = de("init")?;
                let lr: f64 = serde_json::from_value(s("learning_rate")?)
                    .map_err(|e| LocalizeError::SavedModel(format!("model.learning_rate: {e}")))?;
                let axis = |name: &str, i: f64| -> Result<Boosted, LocalizeError> {
                    Ok(Boosted {
                        init: i,
                        learning_rate: lr,
                        trees: arrays.get_trees(name, 1)?,
                    })
                };
                Fitted::GradientBoosting([
                    axis("x", init[0])?,
                    axis("y", *init.get(1).unwrap_or(&0.0))?,
                ])
            }
            ModelKind::GaussianProcess => {
                let kernel: Kernel = serde_json::from_value(s("kernel")?)
                    .map_err(|e| LocalizeError::SavedModel(format!("model.kernel: {e}")))?;
                Fitted::GaussianProcess(GaussianProcess {
                    kernel,
                    p,
                    outputs: 2,
                    x_train: arrays.get_f64("x_train")?,
                    alpha: arrays.get_f64("alpha")?,
                    y_mean: de("y_mean")?,
                    y_std: de("y_std")?,
                    log_marginal_likelihood: f64::NAN,
                })
            }
        })
    }
}

/// Named arrays for `model.safetensors`.
#[derive(Debug, Default)]
struct Arrays {
    f64s: BTreeMap<String, (Vec<f64>, Vec<usize>)>,
    i64s: BTreeMap<String, Vec<i64>>,
}

impl Arrays {
    fn f64(&mut self, name: &str, v: Vec<f64>, shape: Vec<usize>) {
        self.f64s.insert(name.to_string(), (v, shape));
    }

    /// Trees concatenated: `<name>.offsets` holds each tree's first node; child indices are
    /// local to their tree.
    fn trees(&mut self, name: &str, trees: &[Tree]) {
        let mut offsets = vec![0i64];
        let (mut feature, mut left, mut right) = (Vec::new(), Vec::new(), Vec::new());
        let (mut threshold, mut value) = (Vec::new(), Vec::new());
        for t in trees {
            feature.extend(&t.feature);
            left.extend(&t.left);
            right.extend(&t.right);
            threshold.extend(&t.threshold);
            value.extend(&t.value);
            offsets.push(feature.len() as i64);
        }
        let nodes = feature.len();
        let k = trees.first().map_or(1, |t| t.outputs);
        self.i64s.insert(format!("{name}.offsets"), offsets);
        self.i64s.insert(format!("{name}.feature"), feature);
        self.i64s.insert(format!("{name}.left"), left);
        self.i64s.insert(format!("{name}.right"), right);
        self.f64(&format!("{name}.threshold"), threshold, vec![nodes]);
        self.f64(&format!("{name}.value"), value, vec![nodes, k]);
    }

    fn get_f64(&self, name: &str) -> Result<Vec<f64>, LocalizeError> {
        self.f64s
            .get(name)
            .map(|(v, _)| v.clone())
            .ok_or_else(|| LocalizeError::SavedModel(format!("model.safetensors lacks {name}")))
    }

    fn get_i64(&self, name: &str) -> Result<&Vec<i64>, LocalizeError> {
        self.i64s
            .get(name)
            .ok_or_else(|| LocalizeError::SavedModel(format!("model.safetensors lacks {name}")))
    }

    fn get_trees(&self, name: &str, outputs: usize) -> Result<Vec<Tree>, LocalizeError> {
        let offsets = self.get_i64(&format!("{name}.offsets"))?;
        let feature = self.get_i64(&format!("{name}.feature"))?;
        let left = self.get_i64(&format!("{name}.left"))?;
        let right = self.get_i64(&format!("{name}.right"))?;
        let threshold = self.get_f64(&format!("{name}.threshold"))?;
        let value = self.get_f64(&format!("{name}.value"))?;
        let nodes = feature.len();
        if left.len() != nodes
            || right.len() != nodes
            || threshold.len() != nodes
            || value.len() != nodes * outputs
        {
            return Err(LocalizeError::SavedModel(format!(
                "{name}: array lengths disagree"
            )));
        }
        let mut trees = Vec::new();
        for w in offsets.windows(2) {
            let (a, b) = (w[0] as usize, w[1] as usize);
            if a >= b || b > nodes {
                return Err(LocalizeError::SavedModel(format!(
                    "{name}: bad tree offsets"
                )));
            }
            let len = (b - a) as i64;
            let children_ok =
                feature[a..b]
                    .iter()
                    .zip(&left[a..b])
                    .zip(&right[a..b])
                    .all(|((&f, &l), &r)| {
                        f < 0 || ((0..len).contains(&l) && (0..len).contains(&r) && l > 0 && r > 0)
                    });
            if !children_ok {
                return Err(LocalizeError::SavedModel(format!(
                    "{name}: child index out of range"
                )));
            }
            trees.push(Tree {
                feature: feature[a..b].to_vec(),
                threshold: threshold[a..b].to_vec(),
                left: left[a..b].to_vec(),
                right: right[a..b].to_vec(),
                value: value[a * outputs..b * outputs].to_vec(),
                outputs,
            });
        }
        Ok(trees)
    }

    fn to_tensors(&self) -> Result<HashMap<String, Tensor>, LocalizeError> {
        let dev = Device::Cpu;
        let mut out = HashMap::new();
        let err = |e: candle_core::Error| LocalizeError::SavedModel(e.to_string());
        for (k, (v, shape)) in &self.f64s {
            out.insert(
                k.clone(),
                Tensor::from_vec(v.clone(), shape.as_slice(), &dev).map_err(err)?,
            );
        }
        for (k, v) in &self.i64s {
            out.insert(
                k.clone(),
                Tensor::from_vec(v.clone(), v.len(), &dev).map_err(err)?,
            );
        }
        Ok(out)
    }

    fn from_tensors(tensors: HashMap<String, Tensor>) -> Result<Self, LocalizeError> {
        let err = |e: candle_core::Error| LocalizeError::SavedModel(e.to_string());
        let mut a = Arrays::default();
        for (k, t) in tensors {
            let shape = t.dims().to_vec();
            let flat = t.flatten_all().map_err(err)?;
            match flat.dtype() {
                candle_core::DType::F64 => {
                    a.f64s
                        .insert(k, (flat.to_vec1::<f64>().map_err(err)?, shape));
                }
                candle_core::DType::I64 => {
                    a.i64s.insert(k, flat.to_vec1::<i64>().map_err(err)?);
                }
                other => {
                    return Err(LocalizeError::SavedModel(format!(
                        "{k}: unexpected dtype {other:?}"
                    )));
                }
            }
        }
        Ok(a)
    }
}

/// The format tag of `localizer.json`.
pub const FORMAT: &str = "falltool-localizer/1";

/// `localizer.json`: everything needed to turn RSSI by anchor id into model input.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct ModelMeta {
    pub format: String,
    pub model: ModelKind,
    pub feature_set: FeatureSet,
    /// Anchor ids in input-column order.
    pub anchors: Vec<String>,
    /// The same mapping as an object: anchor id → column index.
    pub anchor_columns: BTreeMap<String, usize>,
    pub feature_names: Vec<String>,
    pub missing_rssi: f64,
    pub scaler: MinMaxScaler,
    pub hyperparameters: Hyperparameters,
    pub seed: u64,
    pub training_rows: usize,
    /// Model-specific scalars; arrays are in `model.safetensors`.
    pub model_scalars: serde_json::Value,
}

/// A trained localizer: scaler, anchor map and model together.
#[derive(Debug, Clone)]
pub struct Localizer {
    pub meta: ModelMeta,
    pub fitted: Fitted,
}

impl Localizer {
    /// Fits the scaler on all of `rows` and the model on their scaled features.
    #[allow(clippy::too_many_arguments)]
    pub fn train(
        fp: &super::Fingerprint,
        rows: &[usize],
        kind: ModelKind,
        set: FeatureSet,
        missing_rssi: f64,
        hyper: &Hyperparameters,
        seed: u64,
    ) -> Result<Self, LocalizeError> {
        if fp.anchors.is_empty() {
            return Err(LocalizeError::NoAnchors);
        }
        let p = set.width(fp.anchors.len());
        let mut x = fp.features(rows, set, missing_rssi);
        let scaler = MinMaxScaler::fit_flat(&x, p, super::FEATURE_RANGE);
        scaler.transform_in_place(&mut x);
        let y = fp.targets(rows);
        let fitted = Fitted::fit(kind, hyper, &x, p, &y, seed)?;
        let meta = ModelMeta {
            format: FORMAT.to_string(),
            model: kind,
            feature_set: set,
            anchors: fp.anchors.clone(),
            anchor_columns: fp
                .anchors
                .iter()
                .enumerate()
                .map(|(i, a)| (a.clone(), i))
                .collect(),
            feature_names: set.names(&fp.anchors),
            missing_rssi,
            scaler,
            hyperparameters: hyper.clone(),
            seed,
            training_rows: rows.len(),
            model_scalars: fitted.scalars(),
        };
        Ok(Self { meta, fitted })
    }

    /// Predicts from RSSI values in the model's anchor order (NaN = not heard).
    pub fn predict_ordered(&self, rssi: &[f64]) -> Result<(f64, f64), LocalizeError> {
        if rssi.len() != self.meta.anchors.len() {
            return Err(LocalizeError::WrongWidth {
                expected: self.meta.anchors.len(),
                got: rssi.len(),
            });
        }
        let mut f = feature_row(rssi, self.meta.feature_set, self.meta.missing_rssi);
        self.meta.scaler.transform_in_place(&mut f);
        let [x, y] = self.fitted.predict_row(&f);
        Ok((x, y))
    }

    /// Predicts from RSSI by anchor id. Anchors the model does not know are ignored (a live
    /// scan may hear foreign beacons); anchors absent from `rssi` count as not heard.
    pub fn predict(&self, rssi: &BTreeMap<String, f64>) -> (f64, f64) {
        let mut ordered = vec![f64::NAN; self.meta.anchors.len()];
        for (id, v) in rssi {
            if let Some(&c) = self.meta.anchor_columns.get(id) {
                ordered[c] = *v;
            }
        }
        self.predict_ordered(&ordered)
            .unwrap_or((f64::NAN, f64::NAN))
    }

    /// Writes `localizer.json` and `model.safetensors` into `dir` (an existing folder; the
    /// command stages it).
    pub fn write_to(&self, dir: &Path) -> anyhow::Result<()> {
        use anyhow::Context;
        let mut json =
            serde_json::to_vec_pretty(&self.meta).context("cannot serialize localizer.json")?;
        json.push(b'\n');
        std::fs::write(dir.join("localizer.json"), json)
            .with_context(|| format!("cannot write {}", dir.join("localizer.json").display()))?;
        let tensors = self.fitted.arrays().to_tensors()?;
        let path = dir.join("model.safetensors");
        candle_core::safetensors::save(&tensors, &path)
            .with_context(|| format!("cannot write {}", path.display()))?;
        Ok(())
    }

    /// Loads a model folder written by `train-localizer` (`DIR/model/`).
    pub fn load(dir: &Path) -> anyhow::Result<Self> {
        use anyhow::Context;
        let meta_path = dir.join("localizer.json");
        let text = std::fs::read_to_string(&meta_path).with_context(|| {
            format!(
                "cannot read {} (is {} a train-localizer model folder?)",
                meta_path.display(),
                dir.display()
            )
        })?;
        let st_path = dir.join("model.safetensors");
        let bytes = std::fs::read(&st_path)
            .with_context(|| format!("cannot read {}", st_path.display()))?;
        Self::from_parts(&text, &bytes)
            .with_context(|| format!("invalid model in {}", dir.display()))
    }

    /// Builds a localizer from the two files' contents.
    pub fn from_parts(localizer_json: &str, safetensors: &[u8]) -> Result<Self, LocalizeError> {
        let meta: ModelMeta = serde_json::from_str(localizer_json)
            .map_err(|e| LocalizeError::SavedModel(format!("localizer.json: {e}")))?;
        if meta.format != FORMAT {
            return Err(LocalizeError::SavedModel(format!(
                "unknown format {:?} (expected {FORMAT})",
                meta.format
            )));
        }
        let p = meta.feature_set.width(meta.anchors.len());
        if meta.scaler.data_min.len() != p || meta.scaler.data_max.len() != p {
            return Err(LocalizeError::SavedModel(
                "scaler width does not match the feature set".into(),
            ));
        }
        let tensors = candle_core::safetensors::load_buffer(safetensors, &Device::Cpu)
            .map_err(|e| LocalizeError::SavedModel(format!("model.safetensors: {e}")))?;
        let arrays = Arrays::from_tensors(tensors)?;
        let fitted = Fitted::from_parts(meta.model, &meta.model_scalars, &arrays, p)?;
        Ok(Self { meta, fitted })
    }
}
