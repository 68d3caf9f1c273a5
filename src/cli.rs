//! The command line, defined once: `--help`, the man pages and the shell completions all come
//! from these definitions.

use clap::{Parser, Subcommand};

use crate::commands;

const ABOUT: &str = "Reproduce, check and extend a multi-stage fall-detection framework";

const LONG_ABOUT: &str = "\
falltool reproduces, checks and extends the multi-stage fall-detection framework of Rahimi \
Azghadi et al.: a wearable IMU feeds a semi-supervised federated fall detector; a detected fall \
triggers BLE RSSI localization; a robot navigates there; a YOLO-based vision stage confirms or \
rejects the fall before anyone is alerted.

Each subcommand is one step of the paper's offline or online phase. Subcommands talk through \
files only, so shell scripts and Makefiles can chain them; every run that writes outputs writes \
a manifest.json (parameters, input checksums, seed, times) next to them.

Exit status: 0 success; 1 a check requested on the command line failed; 2 an error (bad input, \
unreadable file, invalid flag).";

#[derive(Debug, Parser)]
#[command(name = "falltool", version, propagate_version = true, about = ABOUT, long_about = LONG_ABOUT)]
pub struct Cli {
    /// Print a machine-readable JSON summary on stdout instead of a table.
    #[arg(long, global = true)]
    pub json: bool,

    /// No progress bars or informational messages on stderr (warnings and errors remain).
    #[arg(long, short, global = true)]
    pub quiet: bool,

    #[command(subcommand)]
    pub command: Command,
}

// Each variant holds one subcommand's flags; the enum is built once per run, so size is moot.
#[allow(clippy::large_enum_variant)]
#[derive(Debug, Subcommand)]
pub enum Command {
    SisfallPrep(commands::sisfall_prep::Args),
    FlSim(commands::fl_sim::Args),
    FlTrainLocal(commands::fl_train_local::Args),
    FlClient(commands::fl_client::Args),
    BagToFingerprint(commands::bag_to_fingerprint::Args),
    Heatmap(commands::heatmap::Args),
    TrainLocalizer(commands::train_localizer::Args),
    YoloConvert(commands::yolo_convert::Args),
    EvalVision(commands::eval_vision::Args),
    PipelineRun(commands::pipeline_run::Args),
    CombineReliability(commands::combine_reliability::Args),
}

impl Cli {
    pub fn context(&self) -> commands::RunContext {
        commands::RunContext {
            json: self.json,
            quiet: self.quiet,
        }
    }
}

/// Runs the parsed command line.
pub fn dispatch(cli: Cli) -> anyhow::Result<commands::Outcome> {
    let ctx = cli.context();
    match cli.command {
        Command::SisfallPrep(args) => commands::sisfall_prep::run(args, &ctx),
        Command::FlSim(args) => commands::fl_sim::run(args, &ctx),
        Command::FlTrainLocal(args) => commands::fl_train_local::run(args, &ctx),
        Command::FlClient(args) => commands::fl_client::run(args, &ctx),
        Command::BagToFingerprint(args) => commands::bag_to_fingerprint::run(args, &ctx),
        Command::Heatmap(args) => commands::heatmap::run(args, &ctx),
        Command::TrainLocalizer(args) => commands::train_localizer::run(args, &ctx),
        Command::YoloConvert(args) => commands::yolo_convert::run(args, &ctx),
        Command::EvalVision(args) => commands::eval_vision::run(args, &ctx),
        Command::PipelineRun(args) => commands::pipeline_run::run(args, &ctx),
        Command::CombineReliability(args) => commands::combine_reliability::run(args, &ctx),
    }
}
