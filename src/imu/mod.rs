//! The IMU side of the paper's offline phase (Section "Dataset" and "Semi-Supervised
//! Federated Fall Detection"): SisFall trials → physical units → resampled, smoothed series →
//! overlapping windows → labels, fall-window selection, subject splits and min-max scaling.
//!
//! Everything here takes and returns plain Rust values, except [`source`] (the dataset's
//! folders) and [`folder`] (sisfall-prep's scaler.json and trials.csv); `commands::sisfall_prep`
//! decides which files.

pub mod catalog;
pub mod dataset;
pub mod folder;
pub mod parse;
pub mod prep;
pub mod signal;
pub mod source;
pub mod split;

pub use crate::scaling::MinMaxScaler;
pub use catalog::{ACTIVITIES, Activity, AgeGroup, TrialName, parse_trial_name};
pub use parse::{COLUMNS, LineErrorKind, ParseError, parse_sisfall, parse_sisfall_rows};
pub use prep::{
    Accel, CHANNEL_NAMES, CHANNELS, FallWindows, Preprocessing, ProcessedTrial, Resampling,
    SISFALL_RATE_HZ, Smoother, momentum_kept_windows, process_physical, process_trial, to_physical,
    window_count,
};
pub use signal::{Ewm, LinearGridReads, SignalError};
pub use split::{Split, SplitMode, split_subjects, split_windows};
