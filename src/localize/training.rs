//! One training run of the paper's localization study (Section "Localization results"):
//! evaluate every requested model × feature set × protocol, choose the model to keep
//! (lowest mean distance error under the primary protocol, or the user's choice), refit it on
//! all rows, and lay the results out as the paper's Table, `results.csv`, `split.csv` and the
//! error-CDF figures. Prediction with a saved model is here too. Nothing here knows flags or
//! output paths; the subcommand passes settings in and writes what comes back.

use std::collections::BTreeSet;
use std::fmt::Write as _;
use std::time::Instant;

use serde::Serialize;

use super::cdf::{Curve, Panel, error_cdf_png};
use super::eval::{EvalConfig, Evaluation, Protocol, ResultRow, evaluate};
use super::{FeatureSet, Fingerprint, LocalizeError, Localizer, Metrics, ModelKind};
use crate::formats::fingerprint::{FingerprintTable, Row};

/// Parses `--models`: comma-separated names or aliases, or `all` (the paper's six).
pub fn parse_models(text: &str) -> Result<Vec<ModelKind>, LocalizeError> {
    if text.trim() == "all" {
        return Ok(ModelKind::ALL.to_vec());
    }
    parse_list(text, "--models", "model", |t| {
        ModelKind::parse(t).ok_or_else(|| {
            format!(
                "unknown model {t:?} (expected {})",
                ModelKind::ALL.map(ModelKind::as_str).join(", ")
            )
        })
    })
}

/// Parses `--features`: raw, with-new-features (or new), or both.
pub fn parse_feature_sets(text: &str) -> Result<Vec<FeatureSet>, LocalizeError> {
    if text.trim() == "both" {
        return Ok(FeatureSet::ALL.to_vec());
    }
    parse_list(text, "--features", "feature set", |t| {
        FeatureSet::parse(t)
            .ok_or_else(|| format!("unknown feature set {t:?} (expected raw, with-new-features)"))
    })
}

fn parse_list<T: PartialEq>(
    text: &str,
    flag: &'static str,
    what: &str,
    parse: impl Fn(&str) -> Result<T, String>,
) -> Result<Vec<T>, LocalizeError> {
    let mut out = Vec::new();
    for t in text.split(',').filter(|t| !t.trim().is_empty()) {
        let item = parse(t).map_err(|message| LocalizeError::Setting { flag, message })?;
        if !out.contains(&item) {
            out.push(item);
        }
    }
    if out.is_empty() {
        return Err(LocalizeError::Setting {
            flag,
            message: format!("no {what} given"),
        });
    }
    Ok(out)
}

/// The user's choice of the model to keep: MODEL or MODEL:FEATURES (`--select`).
#[derive(Debug, Clone, PartialEq)]
pub struct Selection {
    pub model: ModelKind,
    /// None: the better feature set of that model under the primary protocol.
    pub feature_set: Option<FeatureSet>,
    pub spec: String,
}

impl Selection {
    pub fn parse(spec: &str) -> Result<Self, LocalizeError> {
        let setting = |message| LocalizeError::Setting {
            flag: "--select",
            message,
        };
        let (m, f) = spec.split_once(':').unwrap_or((spec, ""));
        let model = ModelKind::parse(m).ok_or_else(|| setting(format!("unknown model {m:?}")))?;
        let feature_set = if f.is_empty() {
            None
        } else {
            Some(
                FeatureSet::parse(f)
                    .ok_or_else(|| setting(format!("unknown feature set {f:?}")))?,
            )
        };
        Ok(Self {
            model,
            feature_set,
            spec: spec.to_string(),
        })
    }
}

/// The model that is refitted and saved, and why.
#[derive(Debug, Clone, Serialize)]
pub struct Chosen {
    pub model: ModelKind,
    pub feature_set: FeatureSet,
    pub reason: String,
}

/// Applies `--select`, or takes the lowest mean distance error under the primary protocol.
pub fn choose(ev: &Evaluation, selection: Option<&Selection>) -> Result<Chosen, LocalizeError> {
    match selection {
        Some(sel) => {
            let feature_set = sel.feature_set.unwrap_or_else(|| {
                ev.rows
                    .iter()
                    .filter(|r| r.model == sel.model && Some(r.protocol) == ev.primary_protocol())
                    .min_by(|a, b| {
                        a.metrics
                            .mean_distance_error
                            .total_cmp(&b.metrics.mean_distance_error)
                    })
                    .map_or(FeatureSet::WithNewFeatures, |r| r.feature_set)
            });
            Ok(Chosen {
                model: sel.model,
                feature_set,
                reason: format!("--select {}", sel.spec),
            })
        }
        None => {
            let best = ev.best().ok_or(LocalizeError::NoFiniteError)?;
            Ok(Chosen {
                model: best.model,
                feature_set: best.feature_set,
                reason: format!(
                    "lowest mean distance error under {} ({:.4} m)",
                    best.protocol.as_str(),
                    best.metrics.mean_distance_error
                ),
            })
        }
    }
}

/// Builds the in-memory fingerprint from a table read with [`Positions::Required`]; sessions
/// come from the session column or, with `group_gap` (seconds, times scaled by
/// `time_scale`), from gaps in the time column.
///
/// [`Positions::Required`]: crate::formats::fingerprint::Positions::Required
pub fn fingerprint_from_table(
    table: FingerprintTable,
    group_gap: Option<f64>,
    time_scale: f64,
) -> Fingerprint {
    let mut fp = Fingerprint {
        rssi: Vec::with_capacity(table.rows.len() * table.anchors.len()),
        anchors: table.anchors,
        ..Fingerprint::default()
    };
    let mut groups = Vec::new();
    let mut times = Vec::new();
    for Row {
        position,
        rssi,
        group,
        time,
        ..
    } in table.rows
    {
        let (x, y) = position.unwrap_or((f64::NAN, f64::NAN));
        fp.x.push(x);
        fp.y.push(y);
        fp.rssi.extend(rssi);
        groups.extend(group);
        times.extend(time.map(|t| t * time_scale));
    }
    if !groups.is_empty() {
        fp.groups = Some(groups);
    } else if let Some(gap) = group_gap {
        fp.groups = Some(sessions_from_gaps(&times, gap));
    }
    fp
}

/// The most sessions leave-one-session-out is run on (each is one fit per model and feature
/// set); real surveys have a handful.
pub const MAX_SESSIONS: usize = 100;

/// Session names `session01`, `session02`, …: a new session starts after a gap longer than
/// `gap` between consecutive times.
pub fn sessions_from_gaps(times: &[f64], gap: f64) -> Vec<String> {
    let mut session = 1usize;
    times
        .iter()
        .enumerate()
        .map(|(i, t)| {
            if i > 0 && (t - times[i - 1]).abs() > gap {
                session += 1;
            }
            format!("session{session:02}")
        })
        .collect()
}

/// What one training run produced.
#[derive(Debug)]
pub struct TrainingRun {
    pub evaluation: Evaluation,
    pub chosen: Chosen,
    pub localizer: Localizer,
    pub evaluation_seconds: f64,
    pub refit_seconds: f64,
}

/// Evaluates `cfg` on `fp`, chooses the model to keep and refits it on all rows.
/// `progress(message, total)` is told after each fit; `refitting` before the refit.
pub fn train(
    fp: &Fingerprint,
    cfg: &EvalConfig,
    selection: Option<&Selection>,
    progress: &(dyn Fn(&str, usize) + Sync),
    refitting: &dyn Fn(&Chosen),
) -> Result<TrainingRun, LocalizeError> {
    let started = Instant::now();
    let evaluation = evaluate(fp, cfg, progress)?;
    let evaluation_seconds = started.elapsed().as_secs_f64();
    let chosen = choose(&evaluation, selection)?;
    refitting(&chosen);
    let all: Vec<usize> = (0..fp.len()).collect();
    let refit_started = Instant::now();
    let localizer = Localizer::train(
        fp,
        &all,
        chosen.model,
        chosen.feature_set,
        cfg.missing_rssi,
        &cfg.hyper,
        cfg.seed,
    )?;
    Ok(TrainingRun {
        evaluation,
        chosen,
        localizer,
        evaluation_seconds,
        refit_seconds: refit_started.elapsed().as_secs_f64(),
    })
}

/// Seconds per unit of a time column (`s`, `ms`, `us`, `ns`).
pub fn seconds_per_unit(unit: &str) -> f64 {
    match unit {
        "ms" => 1e-3,
        "us" => 1e-6,
        "ns" => 1e-9,
        _ => 1.0,
    }
}

/// `results.json` and the `--json` summary of a training run.
#[derive(Debug, Serialize)]
pub struct TrainingSummary<'a> {
    pub fingerprint: String,
    pub rows: usize,
    pub anchors: &'a [String],
    pub sessions: &'a [String],
    pub primary_protocol: Option<Protocol>,
    pub chosen: &'a Chosen,
    pub results: &'a [ResultRow],
}

impl<'a> TrainingSummary<'a> {
    pub fn new(fingerprint: String, fp: &'a Fingerprint, run: &'a TrainingRun) -> Self {
        Self {
            fingerprint,
            rows: fp.len(),
            anchors: &fp.anchors,
            sessions: &run.evaluation.sessions,
            primary_protocol: run.evaluation.primary_protocol(),
            chosen: &run.chosen,
            results: &run.evaluation.rows,
        }
    }
}

fn csv_bytes(header: &[&str], rows: impl IntoIterator<Item = Vec<String>>) -> Vec<u8> {
    let header: Vec<String> = header.iter().map(|h| h.to_string()).collect();
    crate::formats::csv_bytes(std::iter::once(header).chain(rows))
}

/// `results.csv`: one row per model × feature set × protocol, errors to 6 decimals.
pub fn results_csv(rows: &[ResultRow]) -> Vec<u8> {
    csv_bytes(
        &[
            "model",
            "model_name",
            "feature_set",
            "protocol",
            "folds",
            "test_rows",
            "mae",
            "mse",
            "mean_distance_error",
            "median_distance_error",
            "p90_distance_error",
        ],
        rows.iter().map(|r| {
            let m = &r.metrics;
            let mut cells = vec![
                r.model.as_str().to_string(),
                r.model_name.to_string(),
                r.feature_set.as_str().to_string(),
                r.protocol.as_str().to_string(),
                r.folds.to_string(),
                r.test_rows.to_string(),
            ];
            cells.extend(
                [
                    m.mae,
                    m.mse,
                    m.mean_distance_error,
                    m.median_distance_error,
                    m.p90_distance_error,
                ]
                .map(|v| format!("{v:.6}")),
            );
            cells
        }),
    )
}

/// `split.csv`: row, session, holdout (train | test), for the scikit-learn parity script.
pub fn split_csv(fp: &Fingerprint, ev: &Evaluation) -> Vec<u8> {
    let test: BTreeSet<usize> = ev
        .holdout
        .as_ref()
        .map(|f| f.test.iter().copied().collect())
        .unwrap_or_default();
    csv_bytes(
        &["row", "session", "holdout"],
        (0..fp.len()).map(|i| {
            let g = fp.groups.as_ref().map_or("", |g| g[i].as_str());
            let part = if test.contains(&i) { "test" } else { "train" };
            vec![i.to_string(), g.to_string(), part.to_string()]
        }),
    )
}

/// The error-CDF figures, one per protocol (`error_cdf_<protocol>.png`), one panel per
/// feature set.
pub fn error_cdf_figures(
    ev: &Evaluation,
    cfg: &EvalConfig,
) -> Result<Vec<(String, Vec<u8>)>, super::cdf::PlotError> {
    cfg.protocols
        .iter()
        .map(|&protocol| {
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
            let png = error_cdf_png(
                &format!("Localization error CDF, {}", protocol.as_str()),
                &panels,
            )?;
            Ok((format!("error_cdf_{}.png", protocol.as_str()), png))
        })
        .collect()
}

/// The paper's Table layout: per protocol, one row per model, MAE/MSE/MDE without and with new
/// features, plus median and P90 distance errors.
pub fn render_table(rows: &[ResultRow], chosen: &Chosen) -> String {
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

/// One localized row; truth and error when the table has positions.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Prediction {
    pub row: usize,
    pub x_pred: f64,
    pub y_pred: f64,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub x: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub y: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub error: Option<f64>,
}

/// Localizes every row of a table read with the model's anchors ([`Anchors::Named`]).
///
/// [`Anchors::Named`]: crate::formats::fingerprint::Anchors::Named
pub fn predict(
    localizer: &Localizer,
    table: &FingerprintTable,
) -> Result<Vec<Prediction>, LocalizeError> {
    table
        .rows
        .iter()
        .enumerate()
        .map(|(i, r)| {
            let (xp, yp) = localizer.predict_ordered(&r.rssi)?;
            Ok(Prediction {
                row: i,
                x_pred: xp,
                y_pred: yp,
                x: r.position.map(|t| t.0),
                y: r.position.map(|t| t.1),
                error: r
                    .position
                    .map(|(x, y)| ((x - xp).powi(2) + (y - yp).powi(2)).sqrt()),
            })
        })
        .collect()
}

/// What `train-localizer predict` prints (the JSON summary, or a line and the CSV).
#[derive(Debug, Serialize)]
pub struct PredictionReport<'a> {
    pub model: ModelKind,
    pub feature_set: FeatureSet,
    pub rows: usize,
    pub mean_distance_error: Option<f64>,
    pub predictions: &'a [Prediction],
}

impl<'a> PredictionReport<'a> {
    pub fn new(localizer: &Localizer, predictions: &'a [Prediction]) -> Self {
        Self {
            model: localizer.meta.model,
            feature_set: localizer.meta.feature_set,
            rows: predictions.len(),
            mean_distance_error: mean_error(predictions),
            predictions,
        }
    }

    /// One line of counts, then `csv` (the predictions, when they were not written to a file).
    pub fn render(&self, csv: Option<&[u8]>) -> String {
        let mut text = format!(
            "{} ({}): {} rows localized",
            self.model.as_str(),
            self.feature_set.as_str(),
            self.rows
        );
        if let Some(m) = self.mean_distance_error {
            let _ = write!(text, ", mean distance error {m:.4} m");
        }
        text.push('\n');
        if let Some(csv) = csv {
            text.push_str(&String::from_utf8_lossy(csv));
        }
        text
    }
}

/// Mean distance error of the rows that have a position.
pub fn mean_error(predictions: &[Prediction]) -> Option<f64> {
    let errors: Vec<f64> = predictions.iter().filter_map(|p| p.error).collect();
    (!errors.is_empty()).then(|| errors.iter().sum::<f64>() / errors.len() as f64)
}

/// `PRED.csv`: row,x_pred,y_pred (6 decimals), plus x,y (as read) and error (6 decimals)
/// when the table had position columns (empty cells for a row without a position).
pub fn predictions_csv(predictions: &[Prediction], with_truth: bool) -> Vec<u8> {
    let header: &[&str] = if with_truth {
        &["row", "x_pred", "y_pred", "x", "y", "error"]
    } else {
        &["row", "x_pred", "y_pred"]
    };
    csv_bytes(
        header,
        predictions.iter().map(|p| {
            let mut cells = vec![
                p.row.to_string(),
                format!("{:.6}", p.x_pred),
                format!("{:.6}", p.y_pred),
            ];
            if with_truth {
                match (p.x, p.y, p.error) {
                    (Some(x), Some(y), Some(e)) => {
                        cells.extend([x.to_string(), y.to_string(), format!("{e:.6}")])
                    }
                    _ => cells.extend([String::new(), String::new(), String::new()]),
                }
            }
            cells
        }),
    )
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::localize::Hyperparameters;

    fn grid_fingerprint() -> Fingerprint {
        let mut fp = Fingerprint {
            anchors: vec!["a1".into(), "a2".into()],
            ..Fingerprint::default()
        };
        let mut groups = Vec::new();
        for i in 0..40 {
            let (x, y) = ((i % 8) as f64, ((i / 8) % 5) as f64);
            fp.x.push(x);
            fp.y.push(y);
            fp.rssi.extend([-40.0 - 5.0 * x, -40.0 - 5.0 * y]);
            groups.push(if i < 20 { "s1" } else { "s2" }.to_string());
        }
        fp.groups = Some(groups);
        fp
    }

    #[test]
    fn model_and_feature_lists() {
        assert_eq!(parse_models("all").unwrap().len(), 6);
        assert_eq!(
            parse_models("rf,dt,rf").unwrap(),
            [ModelKind::RandomForest, ModelKind::DecisionTree]
        );
        assert!(
            parse_models("nope")
                .unwrap_err()
                .to_string()
                .contains("--models")
        );
        assert!(
            parse_models(",")
                .unwrap_err()
                .to_string()
                .contains("no model")
        );
        assert_eq!(parse_feature_sets("both").unwrap(), FeatureSet::ALL);
        assert_eq!(
            parse_feature_sets("new").unwrap(),
            [FeatureSet::WithNewFeatures]
        );
        let sel = Selection::parse("random-forest:new").unwrap();
        assert_eq!(sel.feature_set, Some(FeatureSet::WithNewFeatures));
        assert!(Selection::parse("x").is_err());
    }

    #[test]
    fn gaps_start_sessions() {
        assert_eq!(
            sessions_from_gaps(&[0.0, 1.0, 100.0, 101.0], 60.0),
            ["session01", "session01", "session02", "session02"]
        );
    }

    #[test]
    fn training_chooses_refits_and_reports() {
        let fp = grid_fingerprint();
        let cfg = EvalConfig {
            models: vec![ModelKind::DecisionTree],
            feature_sets: vec![FeatureSet::Raw],
            protocols: vec![Protocol::Holdout, Protocol::LeaveOneSessionOut],
            missing_rssi: -100.0,
            test_fraction: 0.25,
            seed: 1,
            hyper: Hyperparameters::default(),
        };
        let run = train(&fp, &cfg, None, &|_, _| {}, &|_| {}).unwrap();
        assert_eq!(run.chosen.model, ModelKind::DecisionTree);
        assert!(run.chosen.reason.contains("leave-one-session-out"));
        assert_eq!(run.localizer.meta.training_rows, 40);
        let results = String::from_utf8(results_csv(&run.evaluation.rows)).unwrap();
        assert_eq!(results.lines().count(), 3);
        assert!(results.starts_with("model,model_name,"));
        let split = String::from_utf8(split_csv(&fp, &run.evaluation)).unwrap();
        assert_eq!(split.lines().count(), 41);
        assert_eq!(split.matches(",test\n").count(), 10);
        let table = render_table(&run.evaluation.rows, &run.chosen);
        assert!(table.contains("chosen: decision-tree (raw)"));
        let figures = error_cdf_figures(&run.evaluation, &cfg).unwrap();
        assert_eq!(figures[1].0, "error_cdf_leave-one-session-out.png");
    }

    #[test]
    fn predictions_csv_keeps_the_old_layout() {
        let p = [
            Prediction {
                row: 0,
                x_pred: 1.0,
                y_pred: 2.5,
                x: Some(1.0),
                y: Some(2.0),
                error: Some(0.5),
            },
            Prediction {
                row: 1,
                x_pred: 0.0,
                y_pred: 0.0,
                x: None,
                y: None,
                error: None,
            },
        ];
        assert_eq!(
            String::from_utf8(predictions_csv(&p, true)).unwrap(),
            "row,x_pred,y_pred,x,y,error\n0,1.000000,2.500000,1,2,0.500000\n1,0.000000,0.000000,,,\n"
        );
        assert_eq!(
            String::from_utf8(predictions_csv(&p[..1], false)).unwrap(),
            "row,x_pred,y_pred\n0,1.000000,2.500000\n"
        );
        assert_eq!(mean_error(&p), Some(0.5));
    }
}
