//! sisfall-prep's files beside windows.parquet (which is [`crate::formats::windows`]):
//! scaler.json and trials.csv, written by sisfall-prep and read back by fl-sim, reader and
//! writer together.

use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};

use super::dataset::TrialRow;
use super::prep::CHANNEL_NAMES;
use super::split::SplitMode;
use crate::scaling::MinMaxScaler;

/// What is wrong with scaler.json, trials.csv or the prep manifest.
#[derive(Debug, thiserror::Error)]
pub enum FolderError {
    #[error("cannot read {}", path.display())]
    Read {
        path: PathBuf,
        source: std::io::Error,
    },
    #[error("{} is not valid JSON", path.display())]
    Json {
        path: PathBuf,
        source: serde_json::Error,
    },
    #[error("{}: missing field {field:?} (an array of numbers)", path.display())]
    MissingField { path: PathBuf, field: &'static str },
    #[error("{}: field {field:?} holds a non-number", path.display())]
    NotANumber { path: PathBuf, field: &'static str },
    #[error("{}: data_min and data_max need 6 values and feature_range 2", path.display())]
    ScalerShape { path: PathBuf },
    #[error("cannot read {}", path.display())]
    Csv { path: PathBuf, source: csv::Error },
    #[error("{}: no header", path.display())]
    NoHeader { path: PathBuf, source: csv::Error },
    #[error("{}: missing column {column:?}", path.display())]
    MissingColumn { path: PathBuf, column: &'static str },
    #[error("{}: line {line}", path.display())]
    Record {
        path: PathBuf,
        line: usize,
        source: csv::Error,
    },
    #[error("{}: line {line}: {column} {value:?} is not a number", path.display())]
    Number {
        path: PathBuf,
        line: usize,
        column: &'static str,
        value: String,
        source: std::num::ParseFloatError,
    },
}

/// scaler.json: the fitted scaler, the splits it was fitted on, and whether windows.parquet
/// holds scaled windows.
pub fn scaler_json(
    scaler: &MinMaxScaler,
    fitted_on: &[&str],
    split: SplitMode,
    applied: bool,
) -> serde_json::Value {
    serde_json::json!({
        "kind": "MinMaxScaler (scikit-learn semantics: x' = x * scale + min)",
        "channels": CHANNEL_NAMES,
        "feature_range": [scaler.feature_range.0, scaler.feature_range.1],
        "data_min": scaler.data_min,
        "data_max": scaler.data_max,
        "scale": scaler.scale,
        "min": scaler.min,
        "n_samples_seen": scaler.n_samples_seen,
        "fitted_on": fitted_on,
        "split": split,
        "applied": applied,
    })
}

/// A JSON file of the folder.
pub fn read_json(path: &Path) -> Result<serde_json::Value, FolderError> {
    let text = std::fs::read_to_string(path).map_err(|source| FolderError::Read {
        path: path.to_path_buf(),
        source,
    })?;
    serde_json::from_str(&text).map_err(|source| FolderError::Json {
        path: path.to_path_buf(),
        source,
    })
}

/// scaler.json read back: the scaler, and the whole document (copied into fl-sim's model).
pub fn read_scaler(path: &Path) -> Result<(MinMaxScaler, serde_json::Value), FolderError> {
    let v = read_json(path)?;
    let p = || path.to_path_buf();
    let nums = |field: &'static str| -> Result<Vec<f64>, FolderError> {
        v.get(field)
            .and_then(|x| x.as_array())
            .ok_or(FolderError::MissingField { path: p(), field })?
            .iter()
            .map(|x| {
                x.as_f64()
                    .ok_or(FolderError::NotANumber { path: p(), field })
            })
            .collect()
    };
    let (data_min, data_max, range) =
        (nums("data_min")?, nums("data_max")?, nums("feature_range")?);
    if data_min.len() != 6 || data_max.len() != 6 || range.len() != 2 {
        return Err(FolderError::ScalerShape { path: p() });
    }
    Ok((
        MinMaxScaler::from_range(data_min, data_max, (range[0], range[1])),
        v,
    ))
}

/// trials.csv, one [`TrialRow`] per trial.
pub fn trials_csv(rows: &[TrialRow]) -> Result<Vec<u8>, csv::Error> {
    crate::formats::csv_serialized(rows)
}

/// Recording length in seconds per (subject, activity, trial).
pub type Durations = BTreeMap<(String, String, String), f64>;

/// trials.csv read back.
#[derive(Debug, Clone, Default)]
pub struct Trials {
    pub durations: Durations,
    /// Seconds from each fall trial's start to its impact (trials.csv's impact_s; older
    /// folders have none).
    pub impacts: Durations,
    /// The subjects of D_train.
    pub d_train_subjects: BTreeSet<String>,
}

/// trials.csv read back: each trial's duration and impact, and the subjects of D_train.
pub fn read_trials(path: &Path) -> Result<Trials, FolderError> {
    let p = || path.to_path_buf();
    let mut reader =
        csv::Reader::from_path(path).map_err(|source| FolderError::Csv { path: p(), source })?;
    let headers = reader
        .headers()
        .map_err(|source| FolderError::NoHeader { path: p(), source })?
        .clone();
    let idx = |column: &'static str| {
        headers
            .iter()
            .position(|h| h == column)
            .ok_or(FolderError::MissingColumn { path: p(), column })
    };
    let (s, a, t, sp, d) = (
        idx("subject")?,
        idx("activity")?,
        idx("trial")?,
        idx("split")?,
        idx("duration_s")?,
    );
    let impact = headers.iter().position(|h| h == "impact_s");
    let mut out = Trials::default();
    for (k, rec) in reader.records().enumerate() {
        let line = k + 2;
        let rec = rec.map_err(|source| FolderError::Record {
            path: p(),
            line,
            source,
        })?;
        let field = |k: usize| rec.get(k).unwrap_or("");
        let number = |k: usize, column: &'static str| {
            field(k)
                .parse::<f64>()
                .map_err(|source| FolderError::Number {
                    path: p(),
                    line,
                    column,
                    value: field(k).to_string(),
                    source,
                })
        };
        let key = (
            field(s).to_string(),
            field(a).to_string(),
            field(t).to_string(),
        );
        if let Some(k) = impact.filter(|&k| !field(k).is_empty()) {
            out.impacts.insert(key.clone(), number(k, "impact_s")?);
        }
        out.durations.insert(key, number(d, "duration_s")?);
        if field(sp) == "d_train" {
            out.d_train_subjects.insert(field(s).to_string());
        }
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn scaler_round_trips() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("scaler.json");
        let mut scaler = MinMaxScaler::new(6, (-1.0, 1.0));
        scaler.observe(&[0.0, 1.0, 2.0, 3.0, 4.0, 5.0]);
        scaler.observe(&[1.0, 3.0, 5.0, 7.0, 9.0, 11.0]);
        scaler.finish();
        let doc = scaler_json(&scaler, &["labeled", "d_train"], SplitMode::Subjects, true);
        assert_eq!(doc["split"], "subjects");
        std::fs::write(&path, doc.to_string()).unwrap();
        let (back, raw) = read_scaler(&path).unwrap();
        assert_eq!(raw, doc);
        assert_eq!(back.data_max, scaler.data_max);
        assert!((back.transform_value(5, 11.0) - 1.0).abs() < 1e-12);

        std::fs::write(
            &path,
            r#"{"data_min":[0],"data_max":[1],"feature_range":[0,1]}"#,
        )
        .unwrap();
        let err = read_scaler(&path).unwrap_err().to_string();
        assert!(err.ends_with("need 6 values and feature_range 2"), "{err}");
        std::fs::write(&path, r#"{"data_min":"x"}"#).unwrap();
        let err = read_scaler(&path).unwrap_err().to_string();
        assert!(
            err.ends_with(r#"missing field "data_min" (an array of numbers)"#),
            "{err}"
        );
    }

    #[test]
    fn trials_round_trip_and_bad_durations_name_the_line() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("trials.csv");
        let row = |subject: &str, split| TrialRow {
            subject: subject.into(),
            age_group: "young",
            activity: "D01",
            trial: "R01".into(),
            split,
            raw_rows: 2000,
            resampled_rows: 200,
            duration_s: 10.0,
            n_windows: 17,
            kept_windows: 17,
            impact_s: None,
        };
        let mut fall = row("SA02", "labeled");
        fall.activity = "F01";
        fall.impact_s = Some(6.25);
        let bytes = trials_csv(&[row("SA01", "d_train"), row("SA02", "labeled"), fall]).unwrap();
        let text = String::from_utf8(bytes).unwrap();
        assert!(text.starts_with("subject,age_group,activity,trial,split,raw_rows,"));
        assert!(text.contains("\nSA01,young,D01,R01,d_train,2000,200,10.0,17,17,\n"));
        std::fs::write(&path, &text).unwrap();
        let trials = read_trials(&path).unwrap();
        assert_eq!(
            trials.durations[&("SA02".into(), "D01".into(), "R01".into())],
            10.0
        );
        assert_eq!(trials.impacts.len(), 1);
        assert_eq!(
            trials.impacts[&("SA02".into(), "F01".into(), "R01".into())],
            6.25
        );
        let d_train = trials.d_train_subjects;
        assert_eq!(d_train.into_iter().collect::<Vec<_>>(), ["SA01"]);

        std::fs::write(&path, text.replace("10.0,17,17,\nSA02", "ten,17,17,\nSA02")).unwrap();
        let err = read_trials(&path).unwrap_err().to_string();
        assert!(
            err.ends_with("line 2: duration_s \"ten\" is not a number"),
            "{err}"
        );
    }
}
