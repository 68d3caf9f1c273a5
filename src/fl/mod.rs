//! Semi-supervised federated fall detection (the paper's SF2D experiment): an LSTM
//! autoencoder trained without labels on the users' ADL windows, federated (FedAvg) or
//! centrally, then a classifier on its frozen encoder trained on the cloud's labelled set L.

pub mod cell;
pub mod client;
pub mod data;
pub mod flower;
pub mod metrics;
pub mod model;
pub mod nn;
pub mod sim;
mod simd;
pub mod stream;
pub mod train;

pub use data::{PrepFolder, Split, WindowMeta, WindowSet};
pub use model::{FallDetector, MinMaxScaler, ModelConfig, Prediction};
pub use nn::{Architecture, Params};

#[derive(Debug, thiserror::Error)]
pub enum FlError {
    #[error("no client has training windows (every D_train subject has zero ADL windows)")]
    NoClients,
    #[error("the labelled set L has no windows")]
    EmptyLabeledSet,
    #[error("parameter {0} has a different shape in one client's update")]
    Shape(String),
    #[error("expected a multiple of {expected} values (window × channels), got {got}")]
    WindowSize { expected: usize, got: usize },
    #[error("model: {0}")]
    Model(String),
    #[error(transparent)]
    Candle(#[from] candle_core::Error),
    #[error("cannot start the worker threads")]
    Threads(#[from] rayon::ThreadPoolBuildError),
}
