//! A Flower SuperNode's life, as flwr 1.42's `start_client_internal` over the HTTP Fleet API
//! lives it: register the node's key (unless the SuperLink only takes pre-registered nodes), activate,
//! heartbeat from its own thread, pull one message at a time with its object tree, answer it
//! through a [`ClientApp`], push the reply and the objects the SuperLink lacks; deactivate on the
//! way out, and unregister a key made for this start alone (a persistent key stays registered,
//! so that the node can come back with it).

use std::collections::HashMap;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Condvar, Mutex};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use super::fleet::{Fleet, FleetError, code};
use super::objects::{self, ObjectError, RecordDict, Store};
use super::proto;
use super::run_config::{RunConfig, RunConfigError};

/// The most bytes of objects one message may bring (the paper's autoencoder is well under
/// 1 MiB; a home device has a few GiB of memory).
pub const MAX_MESSAGE_BYTES: usize = 256 << 20;

/// flwr's `ErrorCode.CLIENT_APP_RAISED_EXCEPTION`, sent when the app fails on a message.
const CLIENT_APP_RAISED_EXCEPTION: i64 = 2;

#[derive(Debug, thiserror::Error)]
pub enum NodeError {
    #[error(transparent)]
    Fleet(#[from] FleetError),
    #[error(
        "the SuperLink at {address} accepts only SuperNodes registered beforehand (--enable-supernode-auth) and did not activate this node's key {fingerprint} for {waited:.0} s: the key is not registered, or its node is still online (a second fl-client with the same --key). To register it, save this line as node.pub and run `flwr supernode register node.pub`: {openssh}; then start fl-client again with the same --key"
    )]
    NotRegistered {
        address: String,
        fingerprint: String,
        waited: f64,
        openssh: String,
    },
    #[error("message {message}: {source}")]
    Object {
        message: String,
        source: ObjectError,
    },
    #[error("message {message}: object {object} was never available ({tries} tries)")]
    ObjectUnavailable {
        message: String,
        object: String,
        tries: usize,
    },
    #[error(
        "the SuperLink at {address} knows this node's key {fingerprint} but did not activate it for {waited:.0} s: another node with this key is online (a second fl-client with the same --key), or the key was unregistered earlier (flwr keeps a removed node's key, which can then never register again): start with another --key, or without --key for a fresh key per start"
    )]
    KeyNotActivated {
        address: String,
        fingerprint: String,
        waited: f64,
    },
    #[error("run {run}: {source}")]
    RunConfig { run: u64, source: RunConfigError },
    #[error("message {message}: the SuperLink did not store the reply's object {object}")]
    NotStored { message: String, object: String },
    #[error("message {message}: its objects exceed {MAX_MESSAGE_BYTES} bytes")]
    TooLarge { message: String },
    #[error("the SuperLink stopped accepting this node's heartbeat: {0}")]
    Heartbeat(String),
}

impl NodeError {
    /// Errors that end only the message in hand (flwr's SuperNode logs them and serves on): the
    /// SuperLink forbids the request (HTTP 403: the run finished or was stopped while the node
    /// trained, or a run or FAB it will not give this node), an object that never became
    /// available, or one that does not decode.
    pub fn ends_only_the_message(&self) -> bool {
        self.is_forbidden()
            || matches!(
                self,
                NodeError::Object { .. }
                    | NodeError::ObjectUnavailable { .. }
                    | NodeError::NotStored { .. }
                    | NodeError::TooLarge { .. }
            )
    }

    /// The SuperLink no longer knows this node: it refuses the node's signed requests (HTTP
    /// 401, which flwr's SuperLink answers for a node id its key does not own) or its
    /// heartbeat. A skewed clock or a wrong key is refused the same way; joining again tells
    /// them apart, as register-node is then refused too.
    fn is_not_known(&self) -> bool {
        matches!(
            self,
            NodeError::Heartbeat(_) | NodeError::Fleet(FleetError::Refused { .. })
        )
    }

    /// The run finished or was stopped while the node served its message (flwr's code 2007):
    /// the message is dropped, which is no failure of the node's.
    fn run_ended(&self) -> bool {
        self.is_forbidden()
            && matches!(self, NodeError::Fleet(e) if e.code() == Some(code::RUN_STATUS_NOT_ALLOWED))
    }

    /// HTTP 403: the SuperLink takes nothing more for this message, not even an error reply.
    fn is_forbidden(&self) -> bool {
        matches!(self, NodeError::Fleet(FleetError::Api { status: 403, .. }))
    }
}

/// What the node needs of the app that answers its messages.
pub trait ClientApp {
    /// Everything the app reports about one answered message.
    type Report;
    /// Answers `content`, a `message_type` message of the run whose config is `config`; an
    /// error becomes an error reply (the ServerApp sees its text), not the node's end.
    fn handle(
        &mut self,
        run: u64,
        config: &RunConfig,
        message_type: &str,
        content: &RecordDict,
    ) -> Result<(RecordDict, Self::Report), String>;
}

/// When the node leaves.
#[derive(Debug, Clone, Copy, Default)]
pub struct Leave {
    /// After answering this many train messages.
    pub max_train_messages: Option<usize>,
    /// When the run it last answered has finished.
    pub when_run_finished: bool,
}

#[derive(Debug, Clone)]
pub struct NodeSettings {
    /// Seconds between heartbeats the SuperLink is told to expect (flwr: 10–1800, default 30).
    pub heartbeat_interval: f64,
    /// Pause between pulls that find no message.
    pub poll_interval: Duration,
    pub leave: Leave,
    /// The node's key is kept across starts (`--key`): as flwr's SuperNode with a persistent
    /// key, the node never unregisters it. A key made for this start alone is registered and
    /// unregistered again on the way out, as flwr does without one.
    pub persistent_key: bool,
}

/// One answered message.
#[derive(Debug, Clone, serde::Serialize)]
pub struct Answered<R> {
    pub run_id: u64,
    pub group_id: String,
    pub message_type: String,
    /// The app's report, or (`error`) what the node replied instead.
    pub report: Option<R>,
    pub error: Option<String>,
    /// The run ended (finished or stopped) while the node served the message, which was
    /// dropped: not a failure of the node's.
    pub run_ended: bool,
    /// From the pull of the message to its last pushed object.
    pub seconds: f64,
    /// Seconds spent receiving the message's content (its run's config and FAB, the first
    /// time, and its objects), before the app started.
    pub receive_seconds: f64,
    /// Seconds the app itself took.
    pub app_seconds: f64,
    /// The message's objects pulled, and the reply's objects pushed (bytes of content).
    pub bytes_pulled: usize,
    pub bytes_pushed: usize,
}

/// What serving one message gave: the app's report or the error replied instead, and what
/// it cost.
struct Handled<R> {
    report: Option<R>,
    error: Option<String>,
    receive_seconds: f64,
    app_seconds: f64,
    bytes_pulled: usize,
    bytes_pushed: usize,
}

impl<R> Handled<R> {
    fn dropped(why: String) -> Self {
        Self {
            report: None,
            error: Some(format!("dropped: {why}")),
            receive_seconds: 0.0,
            app_seconds: 0.0,
            bytes_pulled: 0,
            bytes_pushed: 0,
        }
    }
}

/// Why the node stopped.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum Stopped {
    MaxRounds,
    RunFinished,
    Interrupted,
}

/// What a node did before it left.
#[derive(Debug, Clone)]
pub struct Served<R> {
    pub answered: Vec<Answered<R>>,
    pub rejoined: Vec<Rejoined>,
    pub stopped: Stopped,
}

/// The node joined again: the SuperLink no longer knew it (restarted without its state, or the
/// node was removed), so it registered and activated its key anew.
#[derive(Debug, Clone, serde::Serialize)]
pub struct Rejoined {
    pub old_node_id: u64,
    pub node_id: u64,
    pub why: String,
}

/// What [`SuperNode::serve`] reports as it goes.
pub enum NodeEvent<'a, R> {
    Answered(&'a Answered<R>),
    Rejoined(&'a Rejoined),
}

/// A message's content as received, and its objects' bytes.
struct Received {
    content: Result<RecordDict, proto::Error>,
    bytes: usize,
}

/// An activated node; deactivates when dropped.
pub struct SuperNode {
    fleet: Arc<Fleet>,
    node_id: u64,
    self_registered: bool,
    settings: NodeSettings,
    heartbeat: Option<Heartbeat>,
    runs: HashMap<u64, RunConfig>,
}

/// Why activation is being retried: the SuperLink has the key's node online (after a crash),
/// or, where it admits only registered nodes, it may not know the key at all.
#[derive(Debug, Clone, Copy)]
pub struct ActivationWait {
    pub patience: Duration,
    pub maybe_unregistered: bool,
}

/// Registers (where the SuperLink lets nodes register themselves) and activates the node's
/// key; returns the node id and whether this call registered the key.
fn join(
    fleet: &Fleet,
    settings: &NodeSettings,
    on_wait: &mut dyn FnMut(ActivationWait),
) -> Result<(u64, bool), NodeError> {
    let public_key = fleet.key().public_pem().to_vec();
    let register = proto::RegisterNodeFleetRequest {
        public_key: public_key.clone(),
    };
    // Whether the node registered its key now; if not, the key was registered before
    // (this key's last start, or an operator's `flwr supernode register` where nodes may
    // not register themselves) and its node may still be online after a crash.
    let (self_registered, registration_disabled) =
        match fleet.call::<proto::RegisterNodeFleetResponse>("register-node", &register) {
            Ok(_) => (true, false),
            Err(e) if e.code() == Some(code::PUBLIC_KEY_ALREADY_IN_USE) => (false, false),
            Err(e) if e.code() == Some(code::SUPERNODE_REGISTRATION_DISABLED) => (false, true),
            Err(e) => return Err(e.into()),
        };
    let activate = proto::ActivateNodeRequest {
        public_key,
        heartbeat_interval: settings.heartbeat_interval,
    };
    // flwr refuses to activate a node that is still online (code 2004): after a crash the
    // old registration stays online until two heartbeat intervals after its last beat. A
    // SuperLink that admits only registered nodes answers an unknown key with the same
    // code (the reason stays in its log), so there the wait may be for nothing.
    let patience = Duration::from_secs_f64(2.0 * settings.heartbeat_interval + 5.0);
    let retry_every = Duration::from_secs_f64((settings.heartbeat_interval / 4.0).clamp(1.0, 5.0));
    let started = Instant::now();
    let mut told = false;
    let node_id = loop {
        match fleet.call::<proto::ActivateNodeResponse>("activate-node", &activate) {
            Ok(r) => break r.node_id,
            Err(e) if e.code() == Some(code::NODE_ACTIVATION_FAILED) && !self_registered => {
                if started.elapsed() >= patience {
                    let (address, fingerprint) =
                        (fleet.address().to_string(), fleet.key().fingerprint());
                    let waited = started.elapsed().as_secs_f64();
                    return Err(if registration_disabled {
                        NodeError::NotRegistered {
                            address,
                            fingerprint,
                            waited,
                            openssh: (fleet.key().public_openssh())
                                .unwrap_or_else(|e| format!("(cannot encode the key: {e})")),
                        }
                    } else {
                        NodeError::KeyNotActivated {
                            address,
                            fingerprint,
                            waited,
                        }
                    });
                }
                if !told {
                    on_wait(ActivationWait {
                        patience,
                        maybe_unregistered: registration_disabled,
                    });
                    told = true;
                }
                std::thread::sleep(retry_every);
            }
            Err(e) => return Err(e.into()),
        }
    };
    Ok((node_id, self_registered))
}

impl SuperNode {
    /// Registers (where the SuperLink lets nodes register themselves) and activates the node,
    /// then starts its heartbeat. A known key whose last node is still online (a restart right
    /// after a crash) is activated once the SuperLink has marked that node offline, two
    /// heartbeat intervals after its last beat; `on_wait` hears when that wait begins.
    pub fn connect(
        fleet: Fleet,
        settings: NodeSettings,
        on_wait: &mut dyn FnMut(ActivationWait),
    ) -> Result<Self, NodeError> {
        let (node_id, self_registered) = join(&fleet, &settings, on_wait)?;
        let fleet = Arc::new(fleet);
        let heartbeat = Heartbeat::start(fleet.clone(), node_id, settings.heartbeat_interval);
        Ok(Self {
            fleet,
            node_id,
            self_registered,
            settings,
            heartbeat: Some(heartbeat),
            runs: HashMap::new(),
        })
    }

    pub fn node_id(&self) -> u64 {
        self.node_id
    }

    /// Protobuf bytes sent and received so far (heartbeats included).
    pub fn traffic(&self) -> (u64, u64) {
        let t = &self.fleet.traffic;
        (
            t.sent.load(Ordering::Relaxed),
            t.received.load(Ordering::Relaxed),
        )
    }

    fn node(&self) -> Option<proto::Node> {
        Some(proto::Node {
            node_id: self.node_id,
        })
    }

    /// Registers and activates the key again (a fresh node id), restarts the heartbeat and
    /// tells `on_event`.
    fn rejoin<R>(
        &mut self,
        why: String,
        on_event: &mut impl FnMut(NodeEvent<'_, R>),
    ) -> Result<Rejoined, NodeError> {
        if let Some(h) = self.heartbeat.take() {
            h.stop();
        }
        let old_node_id = self.node_id;
        let (node_id, self_registered) = join(&self.fleet, &self.settings, &mut |_| {})?;
        self.node_id = node_id;
        self.self_registered = self_registered;
        self.runs.clear();
        self.heartbeat = Some(Heartbeat::start(
            self.fleet.clone(),
            node_id,
            self.settings.heartbeat_interval,
        ));
        let rejoined = Rejoined {
            old_node_id,
            node_id,
            why,
        };
        on_event(NodeEvent::Rejoined(&rejoined));
        Ok(rejoined)
    }

    /// Answers messages until a [`Leave`] condition holds or `stop` is set; `on_event` sees
    /// each answered message, and each rejoin, as it goes. A SuperLink that no longer knows the
    /// node (it restarted without its state: a refused heartbeat or pull) is joined again,
    /// once per refusal; a refusal right after a rejoin ends the node.
    pub fn serve<A: ClientApp>(
        &mut self,
        app: &mut A,
        stop: &AtomicBool,
        mut on_event: impl FnMut(NodeEvent<'_, A::Report>),
    ) -> Result<Served<A::Report>, NodeError> {
        let mut answered = Vec::new();
        let mut rejoined = Vec::new();
        let mut just_rejoined = false;
        let mut trained = 0;
        let mut last_run: Option<u64> = None;
        let mut last_status_check = Instant::now();
        loop {
            if stop.load(Ordering::SeqCst) {
                return Ok(Served {
                    answered,
                    rejoined,
                    stopped: Stopped::Interrupted,
                });
            }
            let refused_beat = self.heartbeat.as_ref().and_then(Heartbeat::refused);
            let pulled = match refused_beat {
                Some(why) => Err(NodeError::Heartbeat(why)),
                None => self
                    .fleet
                    .call::<proto::PullMessagesResponse>(
                        "pull-messages",
                        &proto::PullMessagesRequest {
                            node: self.node(),
                            message_ids: Vec::new(),
                        },
                    )
                    .map_err(NodeError::from),
            };
            let pulled = match pulled {
                Ok(p) => {
                    just_rejoined = false;
                    p
                }
                Err(e) if e.is_not_known() && !just_rejoined => {
                    rejoined.push(self.rejoin(e.to_string(), &mut on_event)?);
                    just_rejoined = true;
                    continue;
                }
                Err(e) => return Err(e),
            };
            let (Some(message), Some(tree)) = (
                pulled.messages_list.into_iter().next(),
                pulled.message_object_trees.into_iter().next(),
            ) else {
                let check_due = last_status_check.elapsed() >= Duration::from_secs(2);
                // Only a node asked to leave with its run asks how the run is doing.
                let watched = last_run.filter(|_| self.settings.leave.when_run_finished);
                if let Some(run) = watched.filter(|_| check_due) {
                    last_status_check = Instant::now();
                    if self.run_finished(run)? {
                        return Ok(Served {
                            answered,
                            rejoined,
                            stopped: Stopped::RunFinished,
                        });
                    }
                }
                sleep_unless(stop, self.settings.poll_interval);
                continue;
            };
            let start = Instant::now();
            let metadata = message.metadata.unwrap_or_default();
            let run = metadata.run_id;
            let mut run_ended = false;
            let handled = match self.answer(app, &metadata, &tree) {
                Ok(Some(a)) => a,
                // The run is no longer running: its message is dropped.
                Ok(None) => continue,
                // flwr's SuperNode drops a message it cannot serve and serves on; so does
                // this node, replying with the error where the run still takes a reply.
                Err(e) if e.ends_only_the_message() => {
                    let why = e.to_string();
                    run_ended = e.run_ended();
                    if !e.is_forbidden() {
                        let reply = proto::Error {
                            code: CLIENT_APP_RAISED_EXCEPTION,
                            reason: why.clone(),
                        };
                        let _ = self.reply(&metadata, Err(reply), 0.0);
                    }
                    Handled::dropped(why)
                }
                // Forgotten mid-message: the message went with the SuperLink's state.
                Err(e) if e.is_not_known() => {
                    rejoined.push(self.rejoin(e.to_string(), &mut on_event)?);
                    just_rejoined = true;
                    continue;
                }
                Err(e) => return Err(e),
            };
            let entry = Answered {
                run_id: run,
                group_id: metadata.group_id.clone(),
                message_type: metadata.message_type.clone(),
                report: handled.report,
                error: handled.error,
                run_ended,
                seconds: start.elapsed().as_secs_f64(),
                receive_seconds: handled.receive_seconds,
                app_seconds: handled.app_seconds,
                bytes_pulled: handled.bytes_pulled,
                bytes_pushed: handled.bytes_pushed,
            };
            on_event(NodeEvent::Answered(&entry));
            answered.push(entry);
            last_run = Some(run);
            last_status_check = Instant::now();
            if metadata.message_type == "train" {
                trained += 1;
                if self
                    .settings
                    .leave
                    .max_train_messages
                    .is_some_and(|max| trained >= max)
                {
                    return Ok(Served {
                        answered,
                        rejoined,
                        stopped: Stopped::MaxRounds,
                    });
                }
            }
        }
    }

    /// Serves one message: its run's config, its objects, the app, the reply. `None` when the
    /// run is no longer running.
    fn answer<A: ClientApp>(
        &mut self,
        app: &mut A,
        metadata: &proto::Metadata,
        tree: &proto::ObjectTree,
    ) -> Result<Option<Handled<A::Report>>, NodeError> {
        let run = metadata.run_id;
        let receive_start = Instant::now();
        // A run whose config cannot be read gets error replies, as an app failure would.
        let config = match self.run_config(run) {
            Ok(Some(config)) => Ok(config),
            Ok(None) => return Ok(None),
            Err(e @ NodeError::RunConfig { .. }) => Err(e.to_string()),
            Err(e) => return Err(e),
        };
        let Some(Received {
            content,
            bytes: bytes_pulled,
        }) = self.receive(metadata, tree)?
        else {
            return Ok(None);
        };
        let receive_seconds = receive_start.elapsed().as_secs_f64();
        let app_start = Instant::now();
        let result = match (content, config) {
            (Ok(content), Ok(config)) => app.handle(run, &config, &metadata.message_type, &content),
            (Err(error), _) => Err(format!("the message carries an error: {}", error.reason)),
            (_, Err(why)) => Err(why),
        };
        let app_seconds = app_start.elapsed().as_secs_f64();
        let (reply, report, error) = match result {
            Ok((content, report)) => (Ok(content), Some(report), None),
            Err(why) => (
                Err(proto::Error {
                    code: CLIENT_APP_RAISED_EXCEPTION,
                    reason: why.clone(),
                }),
                None,
                Some(why),
            ),
        };
        let bytes_pushed =
            self.reply(metadata, reply.as_ref().map_err(Clone::clone), app_seconds)?;
        Ok(Some(Handled {
            report,
            error,
            receive_seconds,
            app_seconds,
            bytes_pulled,
            bytes_pushed,
        }))
    }

    /// The run's fused config, fetched once per run; None when the run is no longer running
    /// (its message is dropped, as flwr's SuperNode drops it).
    fn run_config(&mut self, run: u64) -> Result<Option<RunConfig>, NodeError> {
        if let Some(c) = self.runs.get(&run) {
            return Ok(Some(c.clone()));
        }
        let got = self.fleet.call::<proto::GetRunResponse>(
            "get-run",
            &proto::GetRunRequest {
                node: self.node(),
                run_id: run,
            },
        );
        let info = match got {
            Ok(r) => r.run.unwrap_or_default(),
            Err(e) if e.code() == Some(code::RUN_STATUS_NOT_ALLOWED) => return Ok(None),
            Err(e) => return Err(e.into()),
        };
        let fab: proto::GetFabResponse = self.fleet.call(
            "get-fab",
            &proto::GetFabRequest {
                node: self.node(),
                hash_str: info.fab_hash.clone(),
                run_id: run,
            },
        )?;
        let overrides = info.override_config.into_iter().collect();
        let content = fab.fab.unwrap_or_default().content;
        super::run_config::check_fab_hash(&content, &info.fab_hash)
            .map_err(|source| NodeError::RunConfig { run, source })?;
        let config = RunConfig::fuse(&content, &overrides)
            .map_err(|source| NodeError::RunConfig { run, source })?;
        self.runs.insert(run, config.clone());
        Ok(Some(config))
    }

    fn run_finished(&self, run: u64) -> Result<bool, NodeError> {
        let got = self.fleet.call::<proto::GetRunResponse>(
            "get-run",
            &proto::GetRunRequest {
                node: self.node(),
                run_id: run,
            },
        );
        match got {
            Ok(r) => Ok(r
                .run
                .and_then(|r| r.status)
                .is_some_and(|s| s.status == "finished")),
            // GetRun of a finished run is refused with this code.
            Err(e) if e.code() == Some(code::RUN_STATUS_NOT_ALLOWED) => Ok(true),
            Err(e) => Err(e.into()),
        }
    }

    /// Pulls every object of the message, checks and reads it, confirms receipt.
    fn receive(
        &self,
        metadata: &proto::Metadata,
        tree: &proto::ObjectTree,
    ) -> Result<Option<Received>, NodeError> {
        let run = metadata.run_id;
        let message = metadata.message_id.clone();
        let mut store = Store::new();
        let mut bytes = 0;
        for id in objects::tree_ids(tree) {
            const TRIES: usize = 600;
            let mut tries = 0;
            loop {
                let got: Result<proto::PullObjectResponse, _> = self.fleet.call(
                    "pull-object",
                    &proto::PullObjectRequest {
                        node: self.node(),
                        run_id: run,
                        object_id: id.clone(),
                    },
                );
                let got = match got {
                    Ok(g) => g,
                    Err(e) if e.code() == Some(code::RUN_STATUS_NOT_ALLOWED) => return Ok(None),
                    Err(e) => return Err(e.into()),
                };
                tries += 1;
                if got.object_found && got.object_available {
                    bytes += got.object_content.len();
                    if bytes > MAX_MESSAGE_BYTES {
                        return Err(NodeError::TooLarge { message });
                    }
                    store.insert(id.clone(), got.object_content);
                    break;
                }
                if tries >= TRIES {
                    return Err(NodeError::ObjectUnavailable {
                        message,
                        object: id,
                        tries,
                    });
                }
                std::thread::sleep(Duration::from_millis(100));
            }
        }
        let inflated =
            objects::inflate_message(&store, &message).map_err(|source| NodeError::Object {
                message: message.clone(),
                source,
            })?;
        let confirmed = self.fleet.call::<proto::ConfirmMessageReceivedResponse>(
            "confirm-message-received",
            &proto::ConfirmMessageReceivedRequest {
                node: self.node(),
                run_id: run,
                message_object_id: message,
            },
        );
        match confirmed {
            Ok(_) => Ok(Some(Received {
                content: inflated.content,
                bytes,
            })),
            Err(e) if e.code() == Some(code::RUN_STATUS_NOT_ALLOWED) => Ok(None),
            Err(e) => Err(e.into()),
        }
    }

    /// Pushes the reply to `to` and the objects the SuperLink asks for; returns their bytes.
    fn reply(
        &self,
        to: &proto::Metadata,
        content: Result<&RecordDict, proto::Error>,
        app_seconds: f64,
    ) -> Result<usize, NodeError> {
        let now = chrono::Utc::now().timestamp_micros() as f64 / 1e6;
        let metadata = proto::Metadata {
            run_id: to.run_id,
            message_id: String::new(),
            src_node_id: self.node_id,
            dst_node_id: to.src_node_id,
            reply_to_message_id: to.message_id.clone(),
            group_id: to.group_id.clone(),
            // What the message has left: a reply may not outlive it.
            ttl: to.created_at + to.ttl - now,
            message_type: to.message_type.clone(),
            created_at: now,
            src_task_id: to.dst_task_id,
            dst_task_id: to.src_task_id,
        };
        let error = content.as_ref().err().cloned();
        // The message goes without its content, which follows as objects.
        let content_stub = error.is_none().then(proto::RecordDict::default);
        let message = to.message_id.clone();
        let (metadata, deflated) = objects::deflate_message(metadata, content)
            .map_err(|source| NodeError::Object { message, source })?;
        let pushed: proto::PushMessagesResponse = self.fleet.call(
            "push-messages",
            &proto::PushMessagesRequest {
                node: self.node(),
                messages_list: vec![proto::Message {
                    metadata: Some(metadata),
                    content: content_stub,
                    error,
                }],
                message_object_trees: vec![deflated.tree.clone()],
                clientapp_runtime_list: vec![app_seconds],
            },
        )?;
        let mut bytes = 0;
        for object in &deflated.objects {
            if !pushed.objects_to_push.contains(&object.id) {
                continue;
            }
            bytes += object.content.len();
            let pushed_object = self.fleet.call::<proto::PushObjectResponse>(
                "push-object",
                &proto::PushObjectRequest {
                    node: self.node(),
                    run_id: to.run_id,
                    object_id: object.id.clone(),
                    object_content: object.content.clone(),
                    session_id: pushed.session_id.clone(),
                },
            )?;
            if !pushed_object.stored {
                return Err(NodeError::NotStored {
                    message: to.message_id.clone(),
                    object: object.id.clone(),
                });
            }
        }
        Ok(bytes)
    }
}

impl Drop for SuperNode {
    fn drop(&mut self) {
        if let Some(h) = self.heartbeat.take() {
            h.stop();
        }
        let node_id = self.node_id;
        let _ = (self.fleet).call_once::<proto::DeactivateNodeResponse>(
            "deactivate-node",
            &proto::DeactivateNodeRequest { node_id },
        );
        if self.self_registered && !self.settings.persistent_key {
            let _ = (self.fleet).call_once::<proto::UnregisterNodeFleetResponse>(
                "unregister-node",
                &proto::UnregisterNodeFleetRequest { node_id },
            );
        }
    }
}

fn sleep_unless(stop: &AtomicBool, pause: Duration) {
    let until = Instant::now() + pause;
    while Instant::now() < until && !stop.load(Ordering::SeqCst) {
        std::thread::sleep(Duration::from_millis(50).min(until - Instant::now()));
    }
}

/// When the next beat is due after a good one: (interval − 5 s) · U(0.7, 0.9), as flwr's
/// HeartbeatSender, so that a beat and its retries land well inside the interval the SuperLink
/// was told; `u` is uniform in [0, 1).
pub fn next_beat(interval: f64, u: f64) -> Duration {
    let base = (interval - super::fleet::HEARTBEAT_CALL_TIMEOUT.as_secs_f64()).max(1.0);
    Duration::from_secs_f64(base * (0.7 + 0.2 * u))
}

/// The pause before retry `k` (0, 1, …) of a failed beat: 1, 2, 4 … s, at most 20 s (flwr's
/// exponential backoff with `max_delay=20`).
pub fn beat_retry_pause(k: u32) -> Duration {
    Duration::from_secs(1u64 << k.min(5)).min(Duration::from_secs(20))
}

/// The heartbeat thread, on its own agent (5 s per beat): a beat when due (see [`next_beat`]),
/// a failed one retried after 1, 2, 4 … s until one gets through, so that training never
/// delays a beat and one slow request cannot take the node offline; a refused beat (the
/// SuperLink no longer knows the node) is kept for the main loop.
struct Heartbeat {
    stop: Arc<(Mutex<bool>, Condvar)>,
    refused: Arc<Mutex<Option<String>>>,
    handle: JoinHandle<()>,
}

impl Heartbeat {
    fn start(fleet: Arc<Fleet>, node_id: u64, interval: f64) -> Self {
        use rand::{Rng, SeedableRng};
        let stop = Arc::new((Mutex::new(false), Condvar::new()));
        let refused = Arc::new(Mutex::new(None));
        let (stop2, refused2) = (stop.clone(), refused.clone());
        // The jitter only spreads beats out; seeded by the node, it is the same every start.
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(node_id);
        let handle = std::thread::spawn(move || {
            let (lock, cvar) = &*stop2;
            let mut stopped = lock.lock().unwrap_or_else(|e| e.into_inner());
            let mut wait = next_beat(interval, rng.random::<f64>());
            let mut failures = 0u32;
            loop {
                let (guard, _) =
                    (cvar.wait_timeout(stopped, wait)).unwrap_or_else(|e| e.into_inner());
                stopped = guard;
                if *stopped {
                    return;
                }
                let beat = fleet.heartbeat::<proto::SendNodeHeartbeatResponse>(
                    &proto::SendNodeHeartbeatRequest {
                        node: Some(proto::Node { node_id }),
                        heartbeat_interval: interval,
                    },
                );
                let why = match beat {
                    Ok(r) if r.success => {
                        failures = 0;
                        wait = next_beat(interval, rng.random::<f64>());
                        continue;
                    }
                    Ok(_) => "the SuperLink does not recognise this node".to_string(),
                    Err(e @ FleetError::Refused { .. }) => e.to_string(),
                    Err(_) => {
                        wait = beat_retry_pause(failures);
                        failures = failures.saturating_add(1);
                        continue;
                    }
                };
                *refused2.lock().unwrap_or_else(|e| e.into_inner()) = Some(why);
            }
        });
        Self {
            stop,
            refused,
            handle,
        }
    }

    fn refused(&self) -> Option<String> {
        self.refused
            .lock()
            .unwrap_or_else(|e| e.into_inner())
            .clone()
    }

    fn stop(self) {
        let (lock, cvar) = &*self.stop;
        *lock.lock().unwrap_or_else(|e| e.into_inner()) = true;
        cvar.notify_all();
        let _ = self.handle.join();
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn api(status: u16, code: Option<i64>) -> NodeError {
        NodeError::Fleet(FleetError::Api {
            rpc: "push-messages".into(),
            status,
            code,
            detail: String::new(),
        })
    }

    /// What flwr's SuperNode rides out ends only the message in hand; what means the node
    /// cannot go on (the SuperLink gone, the node's signature refused) ends the node.
    #[test]
    fn heartbeats_follow_flwrs_schedule_and_backoff() {
        // 30 s interval: the next beat 17.5–22.5 s after a good one.
        assert_eq!(next_beat(30.0, 0.0), Duration::from_secs_f64(17.5));
        assert!((next_beat(30.0, 0.999).as_secs_f64() - 22.5).abs() < 0.01);
        // The shortest interval flwr accepts (10 s) still leaves room for a 5 s beat.
        assert_eq!(next_beat(10.0, 0.5), Duration::from_secs_f64(4.0));
        let pauses: Vec<u64> = (0..8).map(|k| beat_retry_pause(k).as_secs()).collect();
        assert_eq!(pauses, [1, 2, 4, 8, 16, 20, 20, 20]);
    }

    #[test]
    fn faults_of_one_message_do_not_end_the_node() {
        // The run finished or was stopped while the node trained (push-messages, push-object).
        assert!(api(403, Some(code::RUN_STATUS_NOT_ALLOWED)).ends_only_the_message());
        // Any other refusal of a run or FAB to this node.
        assert!(api(403, None).ends_only_the_message());
        let unavailable = NodeError::ObjectUnavailable {
            message: "m".into(),
            object: "o".into(),
            tries: 600,
        };
        assert!(unavailable.ends_only_the_message());
        let malformed = NodeError::Object {
            message: "m".into(),
            source: ObjectError::Malformed {
                id: "o".into(),
                why: "not an ArrayRecord".into(),
            },
        };
        assert!(malformed.ends_only_the_message());
        // Forbidden: no error reply is attempted; an object that never came: one is.
        assert!(api(403, None).is_forbidden() && !unavailable.is_forbidden());
        // Only a run that ended (code 2007) makes the drop no failure of the node's.
        assert!(api(403, Some(code::RUN_STATUS_NOT_ALLOWED)).run_ended());
        assert!(!api(403, None).run_ended() && !unavailable.run_ended());
        // A SuperLink that forgot the node (401, a refused beat) is joined again.
        let refused = NodeError::Fleet(FleetError::Refused {
            address: "a".into(),
            rpc: "pull-messages".into(),
            why: "w".into(),
        });
        assert!(refused.is_not_known() && NodeError::Heartbeat("x".into()).is_not_known());
        assert!(!api(403, None).is_not_known() && !unavailable.is_not_known());
        assert!(!api(500, None).ends_only_the_message());
        assert!(!api(412, Some(code::NODE_ACTIVATION_FAILED)).ends_only_the_message());
        let gone = NodeError::Fleet(FleetError::Unreachable {
            address: "a".into(),
            waited: 1.0,
            attempts: 2,
            last: "refused".into(),
        });
        assert!(!gone.ends_only_the_message());
        assert!(!NodeError::Heartbeat("unknown node".into()).ends_only_the_message());
    }
}
