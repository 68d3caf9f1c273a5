//! `falltool fl-train-local`: one edge client's local step of a federated round, for a
//! federation run by another engine (Flower) with falltool's numerics on the clients.

use std::path::PathBuf;

use anyhow::{Result, anyhow, bail};
use serde::Serialize;

use super::{FileDoc, Outcome, RunContext};
use crate::fl::PrepFolder;
use crate::fl::client::{LocalClient, LocalSettings};
use crate::fl::model;
use crate::fl::sim::{AutoencoderWindows, Network};
use crate::io::RunOutput;

pub const FILES: &[FileDoc] = &[
    FileDoc {
        path: "DATA/windows.parquet, DATA/trials.csv, … (--data)",
        what: "sisfall-prep's output; the client trains on --subject's D_train windows, and the \
               client's index among fl-sim's clients (its seed) comes from the same folder.",
    },
    FileDoc {
        path: "GLOBAL (--global)",
        what: "The global autoencoder's weights: a safetensors file (fl-sim's tensor names: \
               lstm{l}.w_ih, lstm{l}.w_hh, lstm{l}.b, dense.w, dense.b), or a folder of \
               NAME.npy files (np.save, little-endian f32, C order), one per tensor.",
    },
    FileDoc {
        path: "OUT/autoencoder.safetensors (--out)",
        what: "The client's updated weights (with --init: round 0's global weights).",
    },
    FileDoc {
        path: "OUT/arrays/NAME.npy (--npy)",
        what: "The same weights as .npy files, one per tensor, for a Flower ClientApp.",
    },
    FileDoc {
        path: "OUT/update.json",
        what: "subject, client_index, round, num_examples (the windows trained on, FedAvg's \
               weight), train_loss (the last local epoch's mean loss) and the architecture.",
    },
    FileDoc {
        path: "OUT/evaluation.json (--evaluate)",
        what: "subject, client_index, round, num_examples and reconstruction_mse: the mean \
               squared reconstruction error of the --global weights on the client's windows \
               (no dropout), what a Flower evaluate message asks for.",
    },
    FileDoc {
        path: "OUT/manifest.json",
        what: "Tool version, every parameter, input sizes and SHA-256, seed, times.",
    },
];

const AFTER_HELP: &str = "\
Examples:
  falltool fl-train-local --data prep/ --init --out round0/
  falltool fl-train-local --data prep/ --subject SA02 --global round0/autoencoder.safetensors \\
      --round 1 --out sa02-r1/
  falltool fl-train-local --data prep/ --subject SA02 --global sa02-r1/autoencoder.safetensors \\
      --evaluate --out sa02-eval/";

/// Train one FL client for one round, exactly as fl-sim trains it: --local-epochs epochs on
/// --subject's D_train ADL windows from the --global weights, a fresh Adam, and the random
/// stream fl-sim gives that client in that round (seeded by --seed, --round and the client's
/// index among fl-sim's clients). FedAvg of such updates, weighted by num_examples, is fl-sim's
/// round. --init writes the global weights fl-sim starts from instead; --evaluate only
/// measures the --global weights' reconstruction error on the client's windows.
#[derive(Debug, Clone, clap::Args, Serialize)]
#[command(after_help = AFTER_HELP)]
pub struct Args {
    /// sisfall-prep output folder.
    #[arg(long, value_name = "DIR")]
    pub data: PathBuf,

    /// The client: a D_train subject with training windows.
    #[arg(long, required_unless_present = "init")]
    pub subject: Option<String>,

    /// The global weights this round starts from: a safetensors file, or a folder of
    /// NAME.npy files (one per tensor).
    #[arg(long, value_name = "PATH", required_unless_present = "init")]
    pub global: Option<PathBuf>,

    /// The FL round (1-based), as fl-sim counts them.
    #[arg(long, default_value_t = 1)]
    pub round: usize,

    /// Write the initial global weights (fl-sim's, for --seed) instead of training.
    #[arg(long, conflicts_with_all = ["subject", "global", "evaluate"])]
    pub init: bool,

    /// Train nothing: write the --global weights' reconstruction MSE on the client's windows.
    #[arg(long, conflicts_with_all = ["npy", "proximal_mu"])]
    pub evaluate: bool,

    /// Output folder.
    #[arg(long, value_name = "DIR")]
    pub out: PathBuf,

    /// Local epochs.
    #[arg(long, default_value_t = 1)]
    pub local_epochs: usize,

    /// Minibatch size.
    #[arg(long, default_value_t = 256)]
    pub batch_size: usize,

    /// Adam learning rate.
    #[arg(long, default_value_t = 1e-4)]
    pub learning_rate: f64,

    /// The run's seed (fl-sim's --seed).
    #[arg(long, default_value_t = 42)]
    pub seed: u64,

    /// L2 coefficient on the LSTM input kernels.
    #[arg(long, default_value_t = 0.0, value_name = "COEF")]
    pub l2: f64,

    /// Units of the outer LSTM layers.
    #[arg(long, default_value_t = 64, value_name = "N")]
    pub lstm_units: usize,

    /// Units of the latent LSTM layer.
    #[arg(long, default_value_t = 32, value_name = "N")]
    pub latent_units: usize,

    /// FedProx's μ: add μ/2 · ‖w − w_global‖² to the local loss (0: FedAvg).
    #[arg(long, default_value_t = 0.0, value_name = "MU")]
    pub proximal_mu: f64,

    /// Which D_train windows train: adl or all.
    #[arg(long, value_enum, default_value_t = AutoencoderWindows::Adl)]
    pub autoencoder_windows: AutoencoderWindows,

    /// Also write the weights as OUT/arrays/NAME.npy, one per tensor.
    #[arg(long)]
    pub npy: bool,

    /// Replace an existing --out folder.
    #[arg(long)]
    pub force: bool,
}

/// evaluation.json.
#[derive(Debug, Serialize)]
struct Evaluation<'a> {
    subject: &'a str,
    client_index: usize,
    round: usize,
    num_examples: usize,
    reconstruction_mse: f64,
    architecture: &'a crate::fl::Architecture,
}

/// update.json.
#[derive(Debug, Serialize)]
struct Update<'a> {
    subject: &'a str,
    client_index: usize,
    round: usize,
    num_examples: usize,
    train_loss: f64,
    seed: u64,
    architecture: &'a crate::fl::Architecture,
}

impl Args {
    fn settings(&self) -> Result<LocalSettings> {
        let settings = LocalSettings {
            network: Network {
                lstm_units: self.lstm_units,
                latent_units: self.latent_units,
                l2: self.l2,
                ..Network::falltool()
            },
            autoencoder_windows: self.autoencoder_windows,
            local_epochs: self.local_epochs,
            batch_size: self.batch_size,
            learning_rate: self.learning_rate,
            seed: self.seed,
        };
        settings.validate().map_err(|why| anyhow!("--{why}"))?;
        if !(self.proximal_mu.is_finite() && self.proximal_mu >= 0.0) {
            bail!(
                "--proximal-mu {} must be a finite number ≥ 0",
                self.proximal_mu
            );
        }
        if !self.init && self.round == 0 {
            bail!("--round counts from 1");
        }
        Ok(settings)
    }
}

pub fn run(args: Args, ctx: &RunContext) -> Result<Outcome> {
    let settings = args.settings()?;
    let mut run = RunOutput::create(
        &args.out,
        args.force,
        "fl-train-local",
        &args,
        Some(args.seed),
    )?;
    for file in PrepFolder::files(&args.data)? {
        run.manifest().add_input(&file)?;
    }
    let (Some(subject), Some(global)) = (&args.subject, &args.global) else {
        let weights = LocalClient::initial_weights(&args.data, &settings)?;
        let summary = format!(
            "fl-train-local: initial global weights for seed {}\n",
            args.seed
        );
        return finish(run, &args, &weights, &summary, ctx);
    };
    let client = LocalClient::open(&args.data, subject, &settings)?;
    let arch = client.architecture();
    let global_weights = model::autoencoder_from_path(arch, global)?;
    for file in model::autoencoder_files(global, &global_weights) {
        run.manifest().add_input(&file)?;
    }
    let index = client.index();
    if args.evaluate {
        let mse = client.evaluate(&global_weights)?;
        let n = client.num_windows();
        run.write_json(
            "evaluation.json",
            &Evaluation {
                subject,
                client_index: index,
                round: args.round,
                num_examples: n,
                reconstruction_mse: mse,
                architecture: arch,
            },
        )?;
        let summary = format!(
            "fl-train-local: {subject} (client {index}): reconstruction MSE {mse:.6} on {n} windows\n"
        );
        return report(run, &summary, ctx);
    }
    let update = client.train(&settings, &global_weights, args.round, args.proximal_mu)?;
    let (n, loss) = (update.num_examples, update.train_loss);
    run.write_json(
        "update.json",
        &Update {
            subject,
            client_index: index,
            round: args.round,
            num_examples: n,
            train_loss: loss,
            seed: args.seed,
            architecture: arch,
        },
    )?;
    let summary = format!(
        "fl-train-local: {subject} (client {index}), round {}: {n} windows, loss {loss:.6}\n",
        args.round
    );
    finish(run, &args, &update.weights, &summary, ctx)
}

/// Writes `weights` (and their .npy copies with --npy), then [`report`]s.
fn finish(
    mut run: RunOutput,
    args: &Args,
    weights: &crate::fl::Params,
    summary: &str,
    ctx: &RunContext,
) -> Result<Outcome> {
    run.write("autoencoder.safetensors", &model::to_safetensors(weights)?)?;
    if args.npy {
        for (name, bytes) in model::to_npy(weights) {
            run.write(&format!("arrays/{name}"), &bytes)?;
        }
    }
    report(run, summary, ctx)
}

/// Commits the run and prints `summary`.
fn report(run: RunOutput, summary: &str, ctx: &RunContext) -> Result<Outcome> {
    let dir = run.commit()?;
    ctx.info(format!("wrote {}", dir.display()));
    ctx.print_summary(
        &serde_json::json!({"out": dir, "summary": summary.trim()}),
        summary,
    )?;
    Ok(Outcome::Success)
}
