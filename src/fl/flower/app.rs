//! falltool's ClientApp, natively: what `flower/falltool_flower/client_app.py` does with a
//! message, without Python. A `train` message's `arrays` are the global weights and its
//! `config` the round (`server-round`, plus the run config's `round-offset`) and FedProx's
//! `proximal-mu` (and a stock strategy's `lr` and `local-epochs`); the reply carries the updated `arrays`, `metrics` (`num-examples`,
//! `train-loss`) and `client` (`subject`, `client-index`). An `evaluate` message replies with
//! `metrics` (`num-examples`, `reconstruction-mse`) and `client`.

use std::path::Path;

use super::objects::{ArrayData, NUMPY_STYPE, Record, RecordDict, Value};
use super::run_config::{RunConfig, RunConfigError};
use crate::fl::client::{ClientError, LocalClient, LocalSettings};
use crate::fl::model;
use crate::fl::sim::{AutoencoderWindows, Network};
use crate::fl::{FlError, Params};

#[derive(Debug, thiserror::Error)]
pub enum AppError {
    #[error(transparent)]
    Config(#[from] RunConfigError),
    #[error("run config: {0}")]
    Settings(String),
    #[error(transparent)]
    Client(#[from] ClientError),
    #[error("the message has no {0:?} record")]
    MissingRecord(&'static str),
    #[error("config record key {key}: {why}")]
    ConfigKey { key: &'static str, why: String },
    #[error("array {name}: {why}")]
    Array { name: String, why: String },
    #[error(transparent)]
    Fl(#[from] FlError),
    #[error("this ClientApp answers train and evaluate messages, not {0:?}")]
    MessageType(String),
}

/// The client-side keys of falltool's Flower App with their defaults (the paper's, as in
/// `flower/pyproject.toml` and fl-train-local's flags): what a node uses when the run's
/// ServerApp is not falltool's and its run config lacks them.
pub fn client_defaults() -> Vec<(&'static str, Value)> {
    vec![
        ("local-epochs", Value::Sint(1)),
        ("batch-size", Value::Sint(256)),
        ("learning-rate", Value::Double(1e-4)),
        ("seed", Value::Sint(42)),
        ("l2", Value::Double(0.0)),
        ("lstm-units", Value::Sint(64)),
        ("latent-units", Value::Sint(32)),
        ("autoencoder-windows", Value::Str("adl".into())),
        ("round-offset", Value::Sint(0)),
    ]
}

/// A message's `config` record keys that Flower's own strategies send (`train_config` of a
/// stock FedAvg), which win over the run config for that message: `lr` and `local-epochs`
/// (`proximal-mu`, FedProx's, is read where the step is taken).
pub fn message_settings(
    run: &LocalSettings,
    config: &[(String, Value)],
) -> Result<LocalSettings, AppError> {
    let mut settings = run.clone();
    for (key, value) in config {
        match key.as_str() {
            "lr" => {
                settings.learning_rate = value.as_f64().ok_or_else(|| AppError::ConfigKey {
                    key: "lr",
                    why: format!("{value:?} is not a number"),
                })?
            }
            "local-epochs" => {
                settings.local_epochs = value
                    .as_i64()
                    .and_then(|v| usize::try_from(v).ok())
                    .ok_or_else(|| AppError::ConfigKey {
                        key: "local-epochs",
                        why: format!("{value:?} is not an integer ≥ 0"),
                    })?
            }
            _ => {}
        }
    }
    settings.validate().map_err(AppError::Settings)?;
    Ok(settings)
}

/// The run config's client-side keys, as the Flower App's pyproject.toml names them (the
/// defaults of [`client_defaults`] for those it lacks).
pub fn settings(config: &RunConfig) -> Result<LocalSettings, AppError> {
    let config = &config.with_defaults(&client_defaults());
    let windows = match config.str("autoencoder-windows")? {
        "adl" => AutoencoderWindows::Adl,
        "all" => AutoencoderWindows::All,
        other => {
            return Err(AppError::Settings(format!(
                "autoencoder-windows {other:?} is neither adl nor all"
            )));
        }
    };
    let settings = LocalSettings {
        network: Network {
            lstm_units: config.usize("lstm-units")?,
            latent_units: config.usize("latent-units")?,
            l2: config.f64("l2")?,
            ..Network::falltool()
        },
        autoencoder_windows: windows,
        local_epochs: config.usize("local-epochs")?,
        batch_size: config.usize("batch-size")?,
        learning_rate: config.f64("learning-rate")?,
        seed: config.u64("seed")?,
    };
    settings.validate().map_err(AppError::Settings)?;
    Ok(settings)
}

/// What one handled message did, for the node's log and summary.
#[derive(Debug, Clone, serde::Serialize)]
pub struct StepReport {
    pub round: usize,
    pub subject: String,
    pub client_index: usize,
    pub num_examples: usize,
    /// `train-loss` or `reconstruction-mse`.
    pub loss: f64,
}

/// One run's client: the settings its config gives and the subject's windows.
#[derive(Debug)]
pub struct FalltoolApp {
    settings: LocalSettings,
    round_offset: usize,
    client: LocalClient,
}

impl FalltoolApp {
    pub fn new(config: &RunConfig, data: &Path, subject: &str) -> Result<Self, AppError> {
        let settings = settings(config)?;
        let round_offset = config
            .with_defaults(&client_defaults())
            .usize("round-offset")?;
        let client = LocalClient::open(data, subject, &settings)?;
        Ok(Self {
            settings,
            round_offset,
            client,
        })
    }

    pub fn handle(
        &self,
        message_type: &str,
        content: &RecordDict,
    ) -> Result<(RecordDict, StepReport), AppError> {
        let config = content.values("config").unwrap_or(&[]);
        let server_round = config_int(config, "server-round")?;
        let round = server_round + self.round_offset;
        let arrays = (content.arrays("arrays")).ok_or(AppError::MissingRecord("arrays"))?;
        let names: Vec<&str> = arrays.iter().map(|(n, _)| n.as_str()).collect();
        let global = self.global_weights(arrays)?;
        let client = &self.client;
        let who = Record::Configs(vec![
            ("subject".into(), Value::Str(client.subject().to_string())),
            ("client-index".into(), Value::Sint(client.index() as i64)),
        ]);
        let mut report = StepReport {
            round,
            subject: client.subject().to_string(),
            client_index: client.index(),
            num_examples: 0,
            loss: f64::NAN,
        };
        match message_type {
            "train" => {
                let mu = match config.iter().find(|(k, _)| k == "proximal-mu") {
                    Some((_, v)) => v.as_f64().ok_or_else(|| AppError::ConfigKey {
                        key: "proximal-mu",
                        why: format!("{v:?} is not a number"),
                    })?,
                    None => 0.0,
                };
                let settings = message_settings(&self.settings, config)?;
                let update = client.train(&settings, &global, round, mu)?;
                report.num_examples = update.num_examples;
                report.loss = update.train_loss;
                let arrays = reply_arrays(&update.weights, &names)?;
                let metrics = Record::Metrics(vec![
                    (
                        "num-examples".into(),
                        Value::Sint(update.num_examples as i64),
                    ),
                    ("train-loss".into(), Value::Double(update.train_loss)),
                ]);
                let reply = vec![
                    ("arrays".into(), arrays),
                    ("metrics".into(), metrics),
                    ("client".into(), who),
                ];
                Ok((RecordDict(reply), report))
            }
            "evaluate" => {
                let mse = client.evaluate(&global)?;
                report.num_examples = client.num_windows();
                report.loss = mse;
                let metrics = Record::Metrics(vec![
                    (
                        "num-examples".into(),
                        Value::Sint(client.num_windows() as i64),
                    ),
                    ("reconstruction-mse".into(), Value::Double(mse)),
                ]);
                let reply = vec![("metrics".into(), metrics), ("client".into(), who)];
                Ok((RecordDict(reply), report))
            }
            other => Err(AppError::MessageType(other.to_string())),
        }
    }

    /// The message's arrays as the client's architecture, every name and shape checked.
    fn global_weights(&self, arrays: &[(String, ArrayData)]) -> Result<Params, AppError> {
        for (name, a) in arrays {
            if a.stype != NUMPY_STYPE {
                return Err(AppError::Array {
                    name: name.clone(),
                    why: format!("stype {:?}, expected {NUMPY_STYPE:?}", a.stype),
                });
            }
        }
        let npy: Vec<(&str, &[u8])> = (arrays.iter())
            .map(|(n, a)| (n.as_str(), a.data.as_slice()))
            .collect();
        let arch = self.client.architecture();
        Ok(model::autoencoder_from_npy_bytes(
            arch,
            &npy,
            "the message's arrays",
        )?)
    }
}

fn config_int(config: &[(String, Value)], key: &'static str) -> Result<usize, AppError> {
    let (_, v) = (config.iter().find(|(k, _)| k == key)).ok_or(AppError::ConfigKey {
        key,
        why: "missing from the message's config record".into(),
    })?;
    (v.as_i64())
        .and_then(|i| usize::try_from(i).ok())
        .ok_or_else(|| AppError::ConfigKey {
            key,
            why: format!("{v:?} is not an integer ≥ 0"),
        })
}

/// The updated weights as `np.save` arrays, in the order the message named them.
fn reply_arrays(weights: &Params, names: &[&str]) -> Result<Record, AppError> {
    let mut out = Vec::new();
    for name in names {
        let i = (weights.names.iter().position(|n| n == name)).ok_or_else(|| AppError::Array {
            name: name.to_string(),
            why: "not a tensor of the autoencoder".into(),
        })?;
        let (shape, values) = (&weights.shapes[i], &weights.values[i]);
        let npy = model::npy_f32_bytes(shape, values);
        out.push((name.to_string(), ArrayData::numpy_f32(shape, npy)));
    }
    Ok(Record::Arrays(out))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The defaults are the Flower App's own (no drift between the two).
    #[test]
    fn client_defaults_are_the_flower_apps() {
        let path = concat!(env!("CARGO_MANIFEST_DIR"), "/flower/pyproject.toml");
        let doc: toml::Table = std::fs::read_to_string(path).unwrap().parse().unwrap();
        let config = &doc["tool"]["flwr"]["app"]["config"];
        for (key, value) in client_defaults() {
            let theirs = &config[key];
            let same = match (&value, theirs) {
                (Value::Sint(a), toml::Value::Integer(b)) => a == b,
                (Value::Double(a), toml::Value::Float(b)) => a == b,
                (Value::Str(a), toml::Value::String(b)) => a == b,
                _ => false,
            };
            assert!(
                same,
                "{key}: {value:?} here, {theirs:?} in flower/pyproject.toml"
            );
        }
    }

    /// A stock ServerApp's run config has none of falltool's keys; its train config `lr` and
    /// `local-epochs` set that message's step.
    #[test]
    fn a_stock_serverapps_run_and_message_config_give_the_settings() {
        let run = settings(&RunConfig::default()).unwrap();
        assert_eq!(
            (
                run.local_epochs,
                run.batch_size,
                run.learning_rate,
                run.seed
            ),
            (1, 256, 1e-4, 42)
        );
        assert_eq!(run.network.lstm_units, 64);
        let config = vec![
            ("lr".to_string(), Value::Double(0.01)),
            ("local-epochs".to_string(), Value::Sint(3)),
            ("server-round".to_string(), Value::Sint(1)),
        ];
        let step = message_settings(&run, &config).unwrap();
        assert_eq!((step.learning_rate, step.local_epochs), (0.01, 3));
        let bad = vec![("lr".to_string(), Value::Str("fast".into()))];
        let err = message_settings(&run, &bad).unwrap_err().to_string();
        assert!(err.contains("config record key lr"), "{err}");
    }
}
