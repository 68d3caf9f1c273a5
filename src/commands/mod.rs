//! One module per subcommand: each reads its inputs, calls the library and writes its outputs.
//! Nothing below `commands` does science; nothing above it knows about files or flags.

pub mod bag_to_fingerprint;
pub mod combine_reliability;
mod debounce_args;
mod drift_args;
pub mod eval_vision;
pub mod fl_client;
pub mod fl_sim;
pub mod fl_train_local;
pub mod heatmap;
pub mod pipeline_run;
mod rssi_args;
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

/// A duration flag's value in seconds: a number with its unit (`60s`, `500ms`, `250us`,
/// `100ns`, `2min`, `1h`), or a bare number, which is seconds. Spelling the unit out is what
/// guards against a time column in another unit (a gap of "60" against nanosecond stamps).
pub(crate) fn parse_seconds(text: &str) -> Result<f64, String> {
    let text = text.trim();
    let split = text
        .find(|c: char| c.is_alphabetic() && c != 'e' && c != 'E')
        .filter(|&i| {
            !text[i..].eq_ignore_ascii_case("inf") && !text[i..].eq_ignore_ascii_case("nan")
        })
        .unwrap_or(text.len());
    let (number, unit) = text.split_at(split);
    // Sub-second units divide, so that `250ms` is exactly the double nearest 0.25 s.
    let (per, divisor) = match unit.trim() {
        "" | "s" => (1.0, 1.0),
        "ms" => (1.0, 1e3),
        "us" | "µs" => (1.0, 1e6),
        "ns" => (1.0, 1e9),
        "min" => (60.0, 1.0),
        "h" => (3600.0, 1.0),
        other => {
            return Err(format!(
                "unknown unit '{other}' (use s, ms, us, ns, min or h, e.g. 60s)"
            ));
        }
    };
    let value: f64 = number
        .trim()
        .parse()
        .map_err(|_| format!("'{number}' is not a number of {}", unit_name(unit)))?;
    if !value.is_finite() {
        return Err("not a finite duration".into());
    }
    Ok(value * per / divisor)
}

fn unit_name(unit: &str) -> &str {
    if unit.trim().is_empty() {
        "seconds"
    } else {
        unit.trim()
    }
}

/// A worker-thread count of at least 1 (0 would silently mean "all CPUs" to rayon).
pub(crate) fn parse_threads(text: &str) -> Result<usize, String> {
    match text.trim().parse::<usize>() {
        Ok(0) => Err("must be at least 1 (leave the flag out for every CPU)".into()),
        Ok(n) => Ok(n),
        Err(e) => Err(e.to_string()),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn durations_take_a_unit_and_bare_numbers_are_seconds() {
        assert_eq!(parse_seconds("60"), Ok(60.0));
        assert_eq!(parse_seconds("60s"), Ok(60.0));
        assert_eq!(parse_seconds("1.5min"), Ok(90.0));
        assert_eq!(parse_seconds("250ms"), Ok(0.25));
        assert_eq!(parse_seconds("1e3ns"), Ok(1e-6));
        assert_eq!(parse_seconds("2h"), Ok(7200.0));
        assert_eq!(parse_seconds("250µs"), Ok(250e-6));
        assert_eq!(parse_seconds("-5s"), Ok(-5.0));
        assert!(
            parse_seconds("60 parsecs")
                .unwrap_err()
                .contains("unknown unit")
        );
        assert!(parse_seconds("inf").is_err());
        assert!(parse_seconds("NaN").is_err());
        assert!(parse_seconds("s").is_err());
        assert_eq!(parse_threads("2"), Ok(2));
        assert!(parse_threads("0").unwrap_err().contains("at least 1"));
    }
}
