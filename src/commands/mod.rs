//! One module per subcommand: each reads its inputs, calls the library and writes its outputs.
//! Nothing below `commands` does science; nothing above it knows about files or flags.

pub mod bag_to_fingerprint;
pub mod combine_reliability;
mod debounce_args;
pub mod eval_vision;
pub mod fl_client;
pub mod fl_sim;
pub mod fl_train_local;
pub mod heatmap;
pub mod pipeline_run;
pub mod sisfall_prep;
pub mod train_localizer;
pub mod yolo_convert;

use std::io::Write;

/// Flags every subcommand shares (declared once, as global flags, in [`crate::cli`]).
#[derive(Debug, Clone, Copy, Default)]
pub struct RunContext {
    /// Print a machine-readable JSON summary on stdout instead of the table.
    pub json: bool,
    /// No progress bars and no informational messages on stderr.
    pub quiet: bool,
}

impl RunContext {
    /// An informational line on stderr, unless `--quiet`.
    pub fn info(&self, message: impl std::fmt::Display) {
        if !self.quiet {
            // A stderr that cannot be written (full, closed) is no reason to fail the run.
            let _ = writeln!(std::io::stderr().lock(), "{message}");
        }
    }

    /// A warning on stderr (shown even with `--quiet`: it says something went wrong).
    pub fn warn(&self, message: impl std::fmt::Display) {
        let _ = writeln!(std::io::stderr().lock(), "warning: {message}");
    }

    /// `requested` worker threads (a `flag`'s value), at most as many as the machine runs at
    /// once: more only adds OS threads (results never depend on the count), so the excess is
    /// dropped with a warning.
    pub fn worker_threads(&self, flag: &str, requested: usize) -> usize {
        let cpus = std::thread::available_parallelism().map_or(1, |n| n.get());
        if requested <= cpus {
            return requested;
        }
        self.warn(format!(
            "{flag} {requested} is more than the {cpus} CPUs this process may use; using {cpus}"
        ));
        cpus
    }

    /// Writes the run's summary on stdout: `json` with `--json`, otherwise `table`.
    pub fn print_summary<T: serde::Serialize>(&self, json: &T, table: &str) -> anyhow::Result<()> {
        let mut out = std::io::stdout().lock();
        if self.json {
            serde_json::to_writer_pretty(&mut out, json)?;
            writeln!(out)?;
        } else {
            out.write_all(table.as_bytes())?;
        }
        out.flush()?;
        Ok(())
    }
}

/// How a run that did not hit an error ended.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Outcome {
    /// Everything requested was done and every requested check passed (exit 0).
    Success,
    /// The run finished but a check the user asked for failed (exit 1); the text says which.
    CheckFailed(String),
}

/// One entry of a man page's FILES section.
#[derive(Debug, Clone, Copy)]
pub struct FileDoc {
    pub path: &'static str,
    pub what: &'static str,
}

/// The FILES section of each subcommand's man page: exactly what it reads and writes.
pub fn files_doc(subcommand: &str) -> &'static [FileDoc] {
    match subcommand {
        "bag-to-fingerprint" => bag_to_fingerprint::FILES,
        "combine-reliability" => combine_reliability::FILES,
        "fl-sim" => fl_sim::FILES,
        "fl-train-local" => fl_train_local::FILES,
        "fl-client" => fl_client::FILES,
        "eval-vision" => eval_vision::FILES,
        "yolo-convert" => yolo_convert::FILES,
        "heatmap" => heatmap::FILES,
        "train-localizer" => train_localizer::FILES,
        "sisfall-prep" => sisfall_prep::FILES,
        "pipeline-run" => pipeline_run::FILES,
        _ => &[],
    }
}
