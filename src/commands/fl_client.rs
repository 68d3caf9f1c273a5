//! `falltool fl-client`: a native Flower SuperNode. It joins a flwr 1.42 SuperLink's Fleet API
//! itself and answers train/evaluate messages with fl-train-local's numerics, so an edge device
//! needs this binary and no Python.

use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Duration;

use anyhow::{Context as _, Result, bail};
use serde::Serialize;

use super::{FileDoc, Outcome, RunContext};
use crate::fl::PrepFolder;
use crate::fl::flower::FLWR_VERSION;
use crate::fl::flower::app::{FalltoolApp, StepReport};
use crate::fl::flower::auth::NodeKey;
use crate::fl::flower::fleet::{Connection, Fleet, RetryLimit, Security, TrustedRoots};
use crate::fl::flower::objects::RecordDict;
use crate::fl::flower::run_config::RunConfig;
use crate::fl::flower::supernode::{
    Answered, ClientApp, Leave, NodeEvent, NodeSettings, Rejoined, Stopped, SuperNode,
};
use crate::io::RunOutput;

/// main keeps freed memory in the process, for training's speed (`keep_freed_memory`); a node
/// then idles for minutes or hours until its next message, so it hands that memory back after
/// each one.
fn release_freed_memory() {
    #[cfg(all(target_os = "linux", target_env = "gnu"))]
    // SAFETY: malloc_trim only returns the free pages of glibc's heaps to the kernel.
    unsafe {
        libc::malloc_trim(0);
    }
}

/// Set by SIGINT/SIGTERM (installed in main): the node finishes the message in hand, then
/// deactivates and leaves.
pub static INTERRUPTED: AtomicBool = AtomicBool::new(false);

pub const FILES: &[FileDoc] = &[
    FileDoc {
        path: "DATA/windows.parquet, DATA/trials.csv, … (--data)",
        what: "sisfall-prep's output; the node trains on --subject's D_train windows, exactly \
               as fl-train-local and fl-sim train that client. It reads every window's \
               metadata (the client's place among fl-sim's clients) but decodes and keeps only \
               the subject's windows, so the node holds its own user's data alone.",
    },
    FileDoc {
        path: "NODE.pem (--key)",
        what: "The node's P-384 private key: OpenSSH (`ssh-keygen -t ecdsa -b 384 -N \"\"`, the \
               format flwr's --auth-supernode-private-key reads), PKCS#8 or SEC1 PEM; the \
               SuperLink knows the node by its public key. Created (mode 0600) when the file does not exist. The node never \
               unregisters it, so it can come back with it (after a crash, once the SuperLink has \
               marked the old node offline, two heartbeat intervals after its last beat). Without \
               --key the node makes a fresh key for each start and unregisters it on leaving.",
    },
    FileDoc {
        path: "OUT/messages.json (--out)",
        what: "Every answered message: run, round (group id), type, subject, windows, loss or \
               reconstruction MSE, or the error replied; seconds in all, receiving and in the \
               app, and bytes pulled and pushed.",
    },
    FileDoc {
        path: "OUT/manifest.json (--out)",
        what: "Tool version, every parameter, the SuperLink's flwr version, input SHA-256, times.",
    },
];

const AFTER_HELP: &str = "\
The run's settings (local-epochs, batch-size, learning-rate, seed, l2, lstm-units, latent-units, \
autoencoder-windows, round-offset) come from the Flower App's run config (flower/pyproject.toml \
and `flwr run --run-config`), as for the Python SuperNode. The Fleet API spoken is flwr \
1.42's; a SuperLink of another minor release is refused by name.

Examples:
  # the server (flwr 1.42), TLS:
  flower-superlink --ssl-ca-certfile ca.pem --ssl-certfile server.pem --ssl-keyfile server.key \\
      --host 0.0.0.0 --port 9091
  # a node in a home, with its persistent key (created on first start):
  falltool fl-client --superlink server:9091 --root-certificates ca.pem --key sa01.pem \\
      --data prep/ --subject SA01
  # on a trusted network, plain HTTP and a fresh key per start:
  falltool fl-client --superlink server:9091 --insecure --data prep/ --subject SA01 \\
      --exit-when-run-finished";

/// Join a Flower SuperLink as a SuperNode and train the paper's autoencoder on one subject's
/// windows: register and activate the node's key, heartbeat, answer each train message with a
/// local step (fl-train-local's) and each evaluate message with the reconstruction MSE.
#[derive(Debug, Clone, clap::Args, Serialize)]
#[command(after_help = AFTER_HELP)]
pub struct Args {
    /// The SuperLink, HOST:PORT: its one HTTP port (flower-superlink --host/--port), the
    /// address a Python SuperNode's --superlink takes.
    #[arg(long, value_name = "HOST:PORT")]
    pub superlink: String,

    /// Plain HTTP (a trusted network or loopback). Without it the node speaks TLS (cargo
    /// feature flower-tls), trusting --root-certificates or else the system's CA store.
    #[arg(long)]
    pub insecure: bool,

    /// TLS, trusting the CA certificates in this PEM file instead of the system's store.
    #[arg(long, value_name = "PEM", conflicts_with = "insecure")]
    pub root_certificates: Option<PathBuf>,

    /// The node's private key, kept across starts (created when missing); the node comes back
    /// with it and never unregisters it. Needs TLS, as flwr's --auth-supernode-private-key
    /// does. Without --key: a fresh key for this start, registered and unregistered again on
    /// leaving, as flwr's SuperNode does without keys.
    #[arg(long, value_name = "NODE.pem")]
    pub key: Option<PathBuf>,

    /// sisfall-prep output folder.
    #[arg(long, value_name = "DIR")]
    pub data: PathBuf,

    /// The client: a D_train subject with training windows.
    #[arg(long)]
    pub subject: String,

    /// Leave after answering this many train messages.
    #[arg(long, value_name = "N")]
    pub max_rounds: Option<usize>,

    /// Leave when the run last answered has finished.
    #[arg(long)]
    pub exit_when_run_finished: bool,

    /// Time between heartbeats, with its unit (30s, 1min; a bare number is seconds; flwr
    /// accepts 10 s to 1800 s).
    #[arg(long, default_value_t = 30.0, value_name = "DURATION", value_parser = super::parse_seconds)]
    pub heartbeat_interval: f64,

    /// Give up on an unreachable SuperLink after this long, with its unit (60s, 10min; a bare
    /// number is seconds). Without it (and without --max-retries) the node retries forever,
    /// backing off from 0.25 s to 8 s between tries, as flwr's SuperNode does.
    #[arg(long, value_name = "DURATION", value_parser = super::parse_seconds)]
    pub max_wait: Option<f64>,

    /// Give up on an unreachable SuperLink after this many retries of one request.
    #[arg(long, value_name = "N")]
    pub max_retries: Option<u32>,

    /// Threads the node computes with (training and evaluating; at least 1). One keeps the
    /// node's memory to one evaluation batch at a time and leaves the device's other cores to
    /// the rest of the home's work; the updates are the same for any number.
    #[arg(long, default_value_t = 1, value_name = "N")]
    pub threads: usize,

    /// Write messages.json and a manifest here when the node leaves.
    #[arg(long, value_name = "DIR")]
    pub out: Option<PathBuf>,

    /// Replace an existing --out folder.
    #[arg(long, requires = "out")]
    pub force: bool,
}

/// The ClientApp this node runs: falltool's, for the run in hand (each run has its own config;
/// only the latest is kept, as each holds the subject's windows).
struct NativeApp<'a> {
    data: &'a Path,
    subject: &'a str,
    current: Option<(u64, Result<FalltoolApp, String>)>,
}

impl ClientApp for NativeApp<'_> {
    type Report = StepReport;

    fn handle(
        &mut self,
        run: u64,
        config: &RunConfig,
        message_type: &str,
        content: &RecordDict,
    ) -> Result<(RecordDict, StepReport), String> {
        if self.current.as_ref().is_some_and(|(r, _)| *r != run) {
            self.current = None;
        }
        let (data, subject) = (self.data, self.subject);
        let (_, app) = self.current.get_or_insert_with(|| {
            let app = FalltoolApp::new(config, data, subject);
            (run, app.map_err(|e| e.to_string()))
        });
        let app = app.as_ref().map_err(Clone::clone)?;
        app.handle(message_type, content).map_err(|e| e.to_string())
    }
}

#[derive(Debug, Serialize)]
struct Summary<'a> {
    superlink: &'a str,
    superlink_flwr: Option<&'a str>,
    protocol_flwr: &'a str,
    node_id: u64,
    subject: &'a str,
    stopped: Stopped,
    messages: &'a [Answered<StepReport>],
    /// Each time the SuperLink had forgotten the node (a restart without its state).
    rejoined: &'a [Rejoined],
    bytes_sent: u64,
    bytes_received: u64,
}

impl Args {
    fn node_settings(&self) -> Result<NodeSettings> {
        if !(10.0..=1800.0).contains(&self.heartbeat_interval) {
            bail!(
                "--heartbeat-interval {} is outside the 10 to 1800 s flwr accepts",
                self.heartbeat_interval
            );
        }
        if let Some(w) = self.max_wait
            && !(w.is_finite() && w >= 0.0)
        {
            bail!("--max-wait {w} must be a number of seconds ≥ 0");
        }
        if self.max_rounds == Some(0) {
            bail!("--max-rounds counts train messages from 1");
        }
        if self.threads == 0 {
            bail!("--threads must be at least 1");
        }
        Ok(NodeSettings {
            heartbeat_interval: self.heartbeat_interval,
            poll_interval: Duration::from_secs(1),
            leave: Leave {
                max_train_messages: self.max_rounds,
                when_run_finished: self.exit_when_run_finished,
            },
            persistent_key: self.key.is_some(),
        })
    }

    fn connection(&self) -> Result<Connection> {
        if self.insecure && self.key.is_some() {
            // flwr's SuperNode exits the same way: a persistent key authenticates the node, and
            // over plain HTTP anyone on the path could take its identity.
            bail!(
                "--insecure with --key: a node's persistent key needs TLS, as flwr's SuperNode \
                 requires for --auth-supernode-private-key; give --root-certificates (or trust the \
                 system's CA store), or leave out --key for a fresh key per start"
            );
        }
        let security = match (&self.root_certificates, self.insecure) {
            (_, true) => Security::Insecure,
            (Some(path), false) => {
                Security::Tls(TrustedRoots::Pem(std::fs::read(path).with_context(
                    || format!("cannot read --root-certificates {}", path.display()),
                )?))
            }
            (None, false) => Security::Tls(TrustedRoots::System),
        };
        // Only the tests set it: it shows what a node with a skewed clock is told.
        let offset = std::env::var("FALLTOOL_FLOWER_CLOCK_OFFSET_S")
            .ok()
            .and_then(|s| s.parse::<i64>().ok())
            .unwrap_or(0);
        Ok(Connection {
            address: self.superlink.clone(),
            security,
            io_timeout: Duration::from_secs(30),
            retry: RetryLimit {
                max_wait: self.max_wait.map(Duration::from_secs_f64),
                max_retries: self.max_retries,
            },
            clock_offset: chrono::Duration::seconds(offset),
        })
    }
}

/// The node key at `path`, created (0600, atomically) when the file does not exist.
fn node_key(path: &Path, ctx: &RunContext) -> Result<NodeKey> {
    if path.exists() {
        return Ok(NodeKey::read(path)?);
    }
    let key = NodeKey::generate()?;
    let dir = path
        .parent()
        .filter(|p| !p.as_os_str().is_empty())
        .unwrap_or(Path::new("."));
    let mut file = tempfile::Builder::new()
        .prefix(".falltool-key-")
        .tempfile_in(dir)
        .with_context(|| format!("cannot create the node key {}", path.display()))?;
    std::io::Write::write_all(&mut file, key.private_pem()?.as_bytes())?;
    // tempfile creates the file 0600; persist_noclobber never replaces a key created meanwhile.
    file.persist_noclobber(path)
        .with_context(|| format!("cannot create the node key {}", path.display()))?;
    ctx.info(format!(
        "created node key {} ({})",
        path.display(),
        key.fingerprint()
    ));
    Ok(key)
}

pub fn run(args: Args, ctx: &RunContext) -> Result<Outcome> {
    let settings = args.node_settings()?;
    let connection = args.connection()?;
    let mut run = match &args.out {
        Some(out) => {
            let mut run = RunOutput::create(out, args.force, "fl-client", &args, None)?;
            for file in PrepFolder::files(&args.data)? {
                run.manifest().add_input(&file)?;
            }
            Some(run)
        }
        None => {
            PrepFolder::files(&args.data)?;
            None
        }
    };
    let key = match &args.key {
        Some(path) => node_key(path, ctx)?,
        None => NodeKey::generate()?,
    };
    let fleet = Fleet::new(connection, key)?;
    // The SuperLink's flwr release, when it says (recorded as null otherwise).
    let theirs = fleet.check_version()?;
    let release = match &theirs {
        Some(version) => format!("flwr {version}"),
        None => {
            ctx.warn(format!(
                "the SuperLink at {} serves no /openapi.json (a proxy in front of it?): its flwr \
                 release is not checked; another release than {FLWR_VERSION} shows as protocol \
                 errors",
                args.superlink
            ));
            "flwr release unknown".into()
        }
    };
    let mut node = SuperNode::connect(fleet, settings, &mut |wait| {
        let why = if wait.maybe_unregistered {
            "the SuperLink did not activate this key: it is not registered (flwr supernode \
             register), or its node is still online (a restart after a crash?)"
        } else {
            "the SuperLink still has this key's node online (a restart after a crash?)"
        };
        ctx.info(format!(
            "{why}: retrying for up to {:.0} s, until the old node goes offline",
            wait.patience.as_secs_f64()
        ))
    })?;
    ctx.info(format!(
        "fl-client: node {} on the SuperLink at {} ({release}), client {}",
        node.node_id(),
        args.superlink,
        args.subject
    ));
    let mut app = NativeApp {
        data: &args.data,
        subject: &args.subject,
        current: None,
    };
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(args.threads)
        .build()
        .context("cannot start the node's compute threads")?;
    let served = pool.install(|| {
        node.serve(&mut app, &INTERRUPTED, |event| match event {
            NodeEvent::Answered(m) => {
                ctx.info(describe(m));
                release_freed_memory();
            }
            NodeEvent::Rejoined(r) => ctx.warn(format!(
                "the SuperLink no longer knew node {} ({}): joined again as node {}",
                r.old_node_id, r.why, r.node_id
            )),
        })
    })?;
    let (messages, rejoined, stopped) = (served.answered, served.rejoined, served.stopped);
    let node_id = node.node_id();
    let traffic = node.traffic();
    drop(node);
    let summary = Summary {
        superlink: &args.superlink,
        superlink_flwr: theirs.as_deref(),
        protocol_flwr: FLWR_VERSION,
        node_id,
        subject: &args.subject,
        stopped,
        messages: &messages,
        rejoined: &rejoined,
        bytes_sent: traffic.0,
        bytes_received: traffic.1,
    };
    if let Some(mut run) = run.take() {
        run.manifest().detail("superlink_flwr", &theirs);
        run.write_json("messages.json", &messages)?;
        let dir = run.commit()?;
        ctx.info(format!("wrote {}", dir.display()));
    }
    let failed: Vec<&Answered<StepReport>> = (messages.iter())
        .filter(|m| m.error.is_some() && !m.run_ended)
        .collect();
    let table = format!(
        "fl-client: node {node_id} ({}) answered {} messages ({} with an error), {} B sent, {} B received; left: {}\n",
        args.subject,
        messages.len(),
        failed.len(),
        traffic.0,
        traffic.1,
        serde_json::to_value(stopped)?.as_str().unwrap_or_default()
    );
    ctx.print_summary(&summary, &table)?;
    if INTERRUPTED.load(Ordering::SeqCst) {
        ctx.warn("interrupted: the node deactivated and left");
    }
    Ok(match failed.first() {
        None => Outcome::Success,
        Some(first) => Outcome::CheckFailed(format!(
            "{} of {} messages were answered with an error; the first ({} message of run {}): {}",
            failed.len(),
            messages.len(),
            first.message_type,
            first.run_id,
            first.error.as_deref().unwrap_or_default()
        )),
    })
}

fn describe(m: &Answered<StepReport>) -> String {
    let io = format!(
        "{:.2} s, pulled {} B, pushed {} B",
        m.seconds, m.bytes_pulled, m.bytes_pushed
    );
    let (run, kind) = (m.run_id, &m.message_type);
    match (&m.report, &m.error) {
        (Some(r), _) => format!(
            "run {run} round {} {kind}: {} (client {}) {} windows, {} {:.6} ({io})",
            r.round,
            r.subject,
            r.client_index,
            r.num_examples,
            if *kind == "train" {
                "loss"
            } else {
                "reconstruction MSE"
            },
            r.loss
        ),
        (None, why) => {
            let why = why.as_deref().unwrap_or_default();
            if why.starts_with("dropped: ") {
                format!("run {run} {kind}: {why} ({io})")
            } else {
                format!("run {run} {kind}: replied with an error: {why} ({io})")
            }
        }
    }
}
