//! Plumbing shared by every subcommand: run manifests, atomic outputs, progress bars and
//! summaries. Written once so that every subcommand behaves the same way for scripts.

pub mod atomic;
pub mod contain;
pub mod manifest;
pub mod progress;
pub mod run;

pub use atomic::{FileSet, OutputDir, write_file_atomic, write_json_atomic};
pub use manifest::{InputFile, Manifest};
pub use progress::progress_bar;
pub use run::RunOutput;
