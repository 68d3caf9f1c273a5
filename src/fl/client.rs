//! One edge client of a federation run by another engine (Flower): a D_train subject's
//! windows in a sisfall-prep folder, trained and evaluated exactly as fl-sim trains that client.
//! `fl-train-local` (one step per process, for the Flower App) and `fl-client` (a native
//! SuperNode, many steps per process) both go through [`LocalClient`].

use std::path::Path;

use super::sim::{AutoencoderWindows, Network, Plan};
use super::train::{self, ClassWeight, ClientRound, TrainConfig};
use super::{Architecture, FlError, Params, PrepFolder, data::PrepError};

/// The training settings every round of one client uses (the federation's run config).
#[derive(Debug, Clone, PartialEq)]
pub struct LocalSettings {
    pub network: Network,
    pub autoencoder_windows: AutoencoderWindows,
    pub local_epochs: usize,
    pub batch_size: usize,
    pub learning_rate: f64,
    /// The run's seed (fl-sim's `--seed`).
    pub seed: u64,
}

impl LocalSettings {
    /// The autoencoder's training config (the classifier is trained elsewhere).
    pub fn train_config(&self) -> TrainConfig {
        TrainConfig {
            batch_size: self.batch_size,
            learning_rate: self.learning_rate,
            classifier_batch_size: 1,
            classifier_learning_rate: 0.0,
            classifier_epochs: 0,
            seed: self.seed,
            threads: 1,
            class_weight: ClassWeight::None,
            patience: None,
        }
    }

    /// Checks what a command line or a run config could get wrong.
    pub fn validate(&self) -> Result<(), String> {
        let n = &self.network;
        for (key, value) in [
            ("batch-size", self.batch_size),
            ("lstm-units", n.lstm_units),
            ("latent-units", n.latent_units),
        ] {
            if value == 0 {
                return Err(format!("{key} must be at least 1"));
            }
        }
        if !(n.l2.is_finite() && n.l2 >= 0.0) {
            return Err(format!("l2 {} must be a finite number ≥ 0", n.l2));
        }
        if self.local_epochs == 0 {
            return Err("local-epochs must be at least 1".into());
        }
        if !(self.learning_rate.is_finite() && self.learning_rate > 0.0) {
            return Err(format!(
                "learning-rate {} must be a finite number > 0",
                self.learning_rate
            ));
        }
        Ok(())
    }
}

/// Why a client cannot be set up.
#[derive(Debug, thiserror::Error)]
pub enum ClientError {
    #[error(transparent)]
    Prep(#[from] PrepError),
    #[error(
        "{subject} is not a client of {folder} (clients: {clients}; without training windows: {excluded})"
    )]
    NotAClient {
        subject: String,
        folder: String,
        clients: String,
        excluded: String,
    },
}

/// A client's update: what FedAvg weighs and averages.
#[derive(Debug, Clone)]
pub struct LocalUpdate {
    pub weights: Params,
    /// The windows trained on (FedAvg's weight).
    pub num_examples: usize,
    /// The last local epoch's mean loss.
    pub train_loss: f64,
}

/// One subject's training windows, ready for any number of rounds.
#[derive(Debug)]
pub struct LocalClient {
    prep: PrepFolder,
    architecture: Architecture,
    subject: String,
    /// The subject's index among fl-sim's clients of the same folder (its random streams).
    index: usize,
    windows: Vec<usize>,
}

impl LocalClient {
    /// The weights fl-sim starts from for `settings.seed`, for the architecture `data`'s windows
    /// and `settings.network` give.
    pub fn initial_weights(data: &Path, settings: &LocalSettings) -> Result<Params, PrepError> {
        // The window's shape is all it needs: no window's values are decoded.
        let prep = PrepFolder::read_selected(data, |_, _| Vec::new())?;
        let arch = settings
            .network
            .architecture(prep.set.window, prep.set.channels);
        Ok(train::initial_autoencoder(&arch, settings.seed))
    }

    /// `subject`'s D_train windows in the sisfall-prep folder `data`: the client's index comes
    /// from every window's metadata (fl-sim's plan), but only the subject's windows are read
    /// and kept, so that an edge node holds its own user's data alone.
    pub fn open(data: &Path, subject: &str, settings: &LocalSettings) -> Result<Self, ClientError> {
        let mut plan = None;
        let prep = PrepFolder::read_selected(data, |meta, d_train_subjects| {
            let p = Plan::from_meta(meta, d_train_subjects, settings.autoencoder_windows);
            let rows = (p.clients.iter().find(|c| c.subject == subject))
                .map(|c| c.windows.clone())
                .unwrap_or_default();
            plan = Some(p);
            rows
        })?;
        let plan = plan.expect("read_selected asks which windows to read");
        let Some(index) = plan.clients.iter().position(|c| c.subject == subject) else {
            let clients: Vec<&str> = plan.clients.iter().map(|c| c.subject.as_str()).collect();
            return Err(ClientError::NotAClient {
                subject: subject.to_string(),
                folder: data.display().to_string(),
                clients: clients.join(" "),
                excluded: plan.excluded.join(" "),
            });
        };
        let set = &prep.set;
        let architecture = settings.network.architecture(set.window, set.channels);
        // The set holds the subject's windows alone, in the plan's order.
        let windows = (0..set.len()).collect();
        Ok(Self {
            prep,
            architecture,
            subject: subject.to_string(),
            index,
            windows,
        })
    }

    pub fn subject(&self) -> &str {
        &self.subject
    }

    pub fn index(&self) -> usize {
        self.index
    }

    pub fn num_windows(&self) -> usize {
        self.windows.len()
    }

    pub fn architecture(&self) -> &Architecture {
        &self.architecture
    }

    /// One round's local step from `global`, with fl-sim's (seed, round, client) stream.
    pub fn train(
        &self,
        settings: &LocalSettings,
        global: &Params,
        round: usize,
        proximal_mu: f64,
    ) -> Result<LocalUpdate, FlError> {
        let at = ClientRound {
            client: self.index,
            round,
            local_epochs: settings.local_epochs,
            proximal_mu,
        };
        let (weights, num_examples, train_loss) = train::client_update(
            &self.architecture,
            &settings.train_config(),
            &self.prep.set,
            &self.windows,
            global,
            at,
        )?;
        Ok(LocalUpdate {
            weights,
            num_examples,
            train_loss,
        })
    }

    /// The mean squared reconstruction error of `global` on the client's windows (no dropout).
    pub fn evaluate(&self, global: &Params) -> Result<f64, FlError> {
        let set = &self.prep.set;
        Ok(train::reconstruction_mse(
            &self.architecture,
            global,
            set,
            &self.windows,
        )?)
    }
}
