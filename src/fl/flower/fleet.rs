//! The SuperLink's Fleet API as flwr 1.42 serves it: protobuf over HTTP, `POST
//! /v1/fleet/<rpc>` with `content-type: application/protobuf` on the SuperLink's one port, each
//! request signed by the node ([`super::auth`]) and carrying the runtime-version headers.
//! Transport failures and 502/503/504 are retried with exponential backoff (0.25 s doubling,
//! capped at 8 s), as flwr's SuperNode retries, forever unless [`RetryLimit`] bounds it.
//! Time limits are httpx's, which flwr's SuperNode uses: each socket read and write, and the
//! connect, may take [`Connection::io_timeout`] (30 s), however long the whole transfer takes,
//! so a large object over a slow uplink goes through while a stalled one is retried; a
//! heartbeat has its own 5 s for the whole request.

use std::sync::atomic::{AtomicU64, Ordering};
use std::time::{Duration, Instant};

use super::auth::{self, NodeKey};
use super::proto::FLWR_VERSION;

const PROTOBUF: &str = "application/protobuf";

/// flwr's `ApiErrorCode`s the client acts on.
pub mod code {
    pub const PUBLIC_KEY_ALREADY_IN_USE: i64 = 23;
    pub const RUNTIME_VERSION_INCOMPATIBLE: i64 = 1001;
    pub const SUPERNODE_REGISTRATION_DISABLED: i64 = 2001;
    pub const NODE_ACTIVATION_FAILED: i64 = 2004;
    pub const RUN_STATUS_NOT_ALLOWED: i64 = 2007;
}

/// How long one heartbeat may take (flwr's `HEARTBEAT_CALL_TIMEOUT`).
pub const HEARTBEAT_CALL_TIMEOUT: Duration = Duration::from_secs(5);

/// The SuperLink accepts a timestamp from `AHEAD` s ahead of its clock to `BEHIND` s behind.
const AHEAD: f64 = 5.0;
const BEHIND: f64 = 305.0;

#[derive(Debug, thiserror::Error)]
pub enum FleetError {
    #[error(
        "the SuperLink at {address} did not answer for {waited:.0} s ({attempts} attempts; last: {last}); is it running, and is --superlink right?"
    )]
    Unreachable {
        address: String,
        waited: f64,
        attempts: u32,
        last: String,
    },
    #[error(
        "the SuperLink at {address} refused this node's signed request ({rpc}, HTTP 401): {why}"
    )]
    Refused {
        address: String,
        rpc: String,
        why: String,
    },
    #[error("{rpc}: the SuperLink answered HTTP {status}: {detail}")]
    Api {
        rpc: String,
        status: u16,
        code: Option<i64>,
        detail: String,
    },
    #[error("{rpc}: the SuperLink's answer is not a valid {what}: {why}")]
    Decode {
        rpc: String,
        what: &'static str,
        why: String,
    },
    #[error(
        "the SuperLink at {address} runs flwr {theirs}, but this falltool speaks the Fleet API of flwr {ours} (the protocol is internal to Flower and changes between minor releases): run a flwr {ours_minor}.x SuperLink, or rebuild falltool for flwr {theirs} (README, \"Upgrading Flower\")"
    )]
    Version {
        address: String,
        theirs: String,
        ours: &'static str,
        ours_minor: String,
    },
    #[error("TLS: {0}")]
    Tls(String),
}

impl FleetError {
    /// flwr's error code, where the SuperLink sent one.
    pub fn code(&self) -> Option<i64> {
        match self {
            FleetError::Api { code, .. } => *code,
            _ => None,
        }
    }
}

/// How the node talks to the SuperLink: flwr's choices, TLS unless `--insecure`.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Security {
    /// Plain HTTP.
    Insecure,
    /// HTTPS, trusting these CA certificates.
    Tls(TrustedRoots),
}

#[derive(Debug, Clone, PartialEq, Eq)]
pub enum TrustedRoots {
    /// The operating system's store (on Linux the distribution's CA bundle, or the PEM files
    /// that SSL_CERT_FILE / SSL_CERT_DIR name), as flwr uses "system certificates" when no
    /// `--root-certificates` is given.
    System,
    /// The CA certificates of a PEM file (`--root-certificates`).
    Pem(Vec<u8>),
}

/// How to reach the SuperLink.
#[derive(Debug, Clone)]
pub struct Connection {
    /// HOST:PORT of the SuperLink's Fleet API.
    pub address: String,
    pub security: Security,
    /// How long one socket read, write or connect may wait (httpx's default, 30 s).
    pub io_timeout: Duration,
    /// How long and how often an unreachable SuperLink is retried before giving up.
    pub retry: RetryLimit,
    /// Added to this machine's clock when signing (only the tests set it, to show what a
    /// skewed clock gets).
    pub clock_offset: chrono::Duration,
}

/// When retrying an unreachable SuperLink stops: never by default, as flwr's SuperNode (a node
/// in a home rides out the SuperLink's restarts and the home's network outages); after
/// `max_wait` or `max_retries`, whichever comes first, for scripts.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct RetryLimit {
    pub max_wait: Option<Duration>,
    pub max_retries: Option<u32>,
}

impl RetryLimit {
    /// Whether a request that has failed `attempts` times after `waited` may be retried after
    /// sleeping `pause`.
    fn allows(&self, attempts: u32, waited: Duration, pause: Duration) -> bool {
        self.max_retries.is_none_or(|n| attempts <= n)
            && self.max_wait.is_none_or(|w| waited + pause <= w)
    }
}

/// Bytes of protobuf payload sent and received (HTTP framing not counted).
#[derive(Debug, Default)]
pub struct Traffic {
    pub sent: AtomicU64,
    pub received: AtomicU64,
}

/// A signed Fleet API client; cheap to share between the heartbeat thread and the main loop.
pub struct Fleet {
    agent: ureq::Agent,
    base: String,
    connection: Connection,
    key: NodeKey,
    pub traffic: Traffic,
}

/// One attempt's failure: retried or not.
enum Attempt {
    Transient(String),
    Fatal(FleetError),
}

impl Fleet {
    pub fn new(connection: Connection, key: NodeKey) -> Result<Self, FleetError> {
        let io = Some(connection.io_timeout);
        let builder = ureq::Agent::config_builder()
            .http_status_as_error(false)
            // A signed request must not be replayed to another host.
            .max_redirects(0)
            .timeout_connect(io)
            .timeout_per_read(io)
            .timeout_per_write(io);
        let tls = connection.security != Security::Insecure;
        #[cfg(not(feature = "flower-tls"))]
        if tls {
            return Err(FleetError::Tls(
                "this falltool was built without TLS (cargo feature flower-tls); use --insecure \
                 on a trusted network, or rebuild with --features flower-tls"
                    .into(),
            ));
        }
        #[cfg(feature = "flower-tls")]
        let builder = match &connection.security {
            Security::Tls(roots) => builder.tls_config(tls_config(roots)?),
            Security::Insecure => builder,
        };
        let scheme = if tls { "https" } else { "http" };
        let agent = builder.build().new_agent();
        Ok(Self {
            agent,
            base: format!("{scheme}://{}", connection.address),
            connection,
            key,
            traffic: Traffic::default(),
        })
    }

    pub fn address(&self) -> &str {
        &self.connection.address
    }

    pub fn key(&self) -> &NodeKey {
        &self.key
    }

    /// The SuperLink's flwr version (its OpenAPI document's `info.version`), checked against
    /// the version this module's protocol was generated from: major.minor must agree, as flwr's
    /// own runtime-version check requires. `Ok(None)` when the SuperLink is reachable but
    /// serves no readable document (a proxy that passes only `/v1/fleet/*`): the node goes on,
    /// as flwr's SuperNode, which never asks, does.
    pub fn check_version(&self) -> Result<Option<String>, FleetError> {
        let url = format!("{}/openapi.json", self.base);
        let theirs = self.retrying(|| {
            // A status other than 502–504 (404 or 403 from a proxy) is an answer: the body is
            // then no OpenAPI document, and the version unknown.
            let mut response =
                (self.agent.get(&url).call()).map_err(|e| Attempt::Transient(e.to_string()))?;
            let status = response.status().as_u16();
            if matches!(status, 502..=504) {
                return Err(Attempt::Transient(format!("HTTP {status}")));
            }
            let body = (response
                .body_mut()
                .with_config()
                .limit(16 << 20)
                .read_to_vec())
            .map_err(|e| Attempt::Transient(e.to_string()))?;
            Ok((serde_json::from_slice::<serde_json::Value>(&body).ok())
                .and_then(|v| v["info"]["version"].as_str().map(str::to_string)))
        })?;
        if let Some(theirs) = &theirs
            && minor(theirs) != minor(FLWR_VERSION)
        {
            return Err(FleetError::Version {
                address: self.connection.address.clone(),
                theirs: theirs.clone(),
                ours: FLWR_VERSION,
                ours_minor: minor(FLWR_VERSION),
            });
        }
        Ok(theirs)
    }

    /// One Fleet RPC (`rpc` in kebab case), retried while the SuperLink cannot be reached.
    pub fn call<Resp: prost::Message + Default>(
        &self,
        rpc: &str,
        request: &impl prost::Message,
    ) -> Result<Resp, FleetError> {
        let body = request.encode_to_vec();
        self.retrying(|| self.attempt(rpc, &body))
    }

    /// One Fleet RPC, tried once (leaving: the node does not wait for an absent SuperLink).
    pub fn call_once<Resp: prost::Message + Default>(
        &self,
        rpc: &str,
        request: &impl prost::Message,
    ) -> Result<Resp, FleetError> {
        let body = request.encode_to_vec();
        self.once(None, rpc, &body)
    }

    /// One heartbeat, tried once with its own time limit (5 s, flwr's), so a hung beat is
    /// retried in time; the caller retries.
    pub fn heartbeat<Resp: prost::Message + Default>(
        &self,
        request: &impl prost::Message,
    ) -> Result<Resp, FleetError> {
        let body = request.encode_to_vec();
        self.once(Some(HEARTBEAT_CALL_TIMEOUT), "send-node-heartbeat", &body)
    }

    fn once<Resp: prost::Message + Default>(
        &self,
        limit: Option<Duration>,
        rpc: &str,
        body: &[u8],
    ) -> Result<Resp, FleetError> {
        self.attempt_with(limit, rpc, body).map_err(|a| match a {
            Attempt::Fatal(e) => e,
            Attempt::Transient(last) => FleetError::Unreachable {
                address: self.connection.address.clone(),
                waited: 0.0,
                attempts: 1,
                last,
            },
        })
    }

    fn retrying<T>(
        &self,
        mut attempt: impl FnMut() -> Result<T, Attempt>,
    ) -> Result<T, FleetError> {
        let start = Instant::now();
        let mut pause = Duration::from_millis(250);
        let mut attempts = 0u32;
        loop {
            attempts = attempts.saturating_add(1);
            match attempt() {
                Ok(v) => return Ok(v),
                Err(Attempt::Fatal(e)) => return Err(e),
                Err(Attempt::Transient(last)) => {
                    let waited = start.elapsed();
                    if !self.connection.retry.allows(attempts, waited, pause) {
                        return Err(FleetError::Unreachable {
                            address: self.connection.address.clone(),
                            waited: waited.as_secs_f64(),
                            attempts,
                            last,
                        });
                    }
                    std::thread::sleep(pause);
                    pause = (pause * 2).min(Duration::from_secs(8));
                }
            }
        }
    }

    fn attempt<Resp: prost::Message + Default>(
        &self,
        rpc: &str,
        body: &[u8],
    ) -> Result<Resp, Attempt> {
        self.attempt_with(None, rpc, body)
    }

    /// One signed request; `limit` replaces the agent's overall time limit for it.
    fn attempt_with<Resp: prost::Message + Default>(
        &self,
        limit: Option<Duration>,
        rpc: &str,
        body: &[u8],
    ) -> Result<Resp, Attempt> {
        let signed_at = chrono::Utc::now() + self.connection.clock_offset;
        let timestamp = auth::timestamp(signed_at);
        let url = format!("{}/v1/fleet/{rpc}", self.base);
        let mut request = self.agent.post(&url);
        if let Some(limit) = limit {
            request = request.config().timeout_global(Some(limit)).build();
        }
        let mut response = request
            .header("content-type", PROTOBUF)
            .header("accept", PROTOBUF)
            .header("flwr-package-name", "flwr")
            .header("flwr-package-version", FLWR_VERSION)
            .header("flwr-component-name", "SuperNode")
            .header("flwr-public-key", self.key.public_header())
            .header("flwr-timestamp", &timestamp)
            .header("flwr-signature", self.key.sign(timestamp.as_bytes()))
            .send(body)
            .map_err(|e| Attempt::Transient(e.to_string()))?;
        self.traffic
            .sent
            .fetch_add(body.len() as u64, Ordering::Relaxed);
        let status = response.status().as_u16();
        let date = (response.headers().get("date"))
            .and_then(|d| d.to_str().ok())
            .map(str::to_string);
        let payload = (response
            .body_mut()
            .with_config()
            .limit(256 << 20)
            .read_to_vec())
        .map_err(|e| Attempt::Transient(e.to_string()))?;
        self.traffic
            .received
            .fetch_add(payload.len() as u64, Ordering::Relaxed);
        match status {
            200..=299 => Resp::decode(&payload[..]).map_err(|e| {
                Attempt::Fatal(FleetError::Decode {
                    rpc: rpc.to_string(),
                    what: std::any::type_name::<Resp>()
                        .rsplit("::")
                        .next()
                        .unwrap_or("message"),
                    why: e.to_string(),
                })
            }),
            502..=504 => Err(Attempt::Transient(format!("HTTP {status}"))),
            401 => Err(Attempt::Fatal(FleetError::Refused {
                address: self.connection.address.clone(),
                rpc: rpc.to_string(),
                why: refusal(signed_at, date.as_deref(), &self.key),
            })),
            _ => {
                let (code, detail) = flower_error(&payload);
                Err(Attempt::Fatal(FleetError::Api {
                    rpc: rpc.to_string(),
                    status,
                    code,
                    detail,
                }))
            }
        }
    }
}

fn minor(version: &str) -> String {
    version.split('.').take(2).collect::<Vec<_>>().join(".")
}

/// Why a 401 came: the SuperLink says only "Invalid SuperNode authentication", so compare the
/// signed timestamp with the SuperLink's `Date` header to tell a skewed clock from a bad key.
fn refusal(signed_at: chrono::DateTime<chrono::Utc>, date: Option<&str>, key: &NodeKey) -> String {
    let their_clock = date.and_then(|d| chrono::DateTime::parse_from_rfc2822(d).ok());
    if let Some(theirs) = their_clock {
        let ahead = (signed_at - theirs.with_timezone(&chrono::Utc)).as_seconds_f64();
        // The Date header has whole seconds: allow one second of rounding.
        if ahead > AHEAD + 1.0 {
            return format!(
                "this machine's clock is {ahead:.0} s ahead of the SuperLink's, which accepts \
                 signatures from at most {AHEAD:.0} s ahead to {BEHIND:.0} s behind: \
                 synchronise the clock (NTP)"
            );
        }
        if -ahead > BEHIND - 1.0 {
            return format!(
                "this machine's clock is {:.0} s behind the SuperLink's, which accepts \
                 signatures from at most {AHEAD:.0} s ahead to {BEHIND:.0} s behind: \
                 synchronise the clock (NTP)",
                -ahead
            );
        }
    }
    format!(
        "the signature of node key {} was not accepted (the key does not belong to the node \
         id it claims; was the SuperLink restarted, or the key replaced?)",
        key.fingerprint()
    )
}

/// flwr's HTTP error body: `{"code": N, "detail": "...", "extra": "..."}`.
fn flower_error(payload: &[u8]) -> (Option<i64>, String) {
    let Ok(v) = serde_json::from_slice::<serde_json::Value>(payload) else {
        let text = String::from_utf8_lossy(&payload[..payload.len().min(500)]).into_owned();
        return (None, text);
    };
    let code = v["code"].as_i64();
    let mut detail = match &v["detail"] {
        serde_json::Value::String(s) => s.clone(),
        serde_json::Value::Null => String::new(),
        other => other.to_string(),
    };
    if let Some(extra) = v["extra"].as_str() {
        detail = format!("{detail} ({extra})");
    }
    if let Some(code) = code {
        detail = format!("{detail} [flwr error {code}]");
    }
    (code, detail)
}

#[cfg(feature = "flower-tls")]
fn tls_config(roots: &TrustedRoots) -> Result<ureq::tls::TlsConfig, FleetError> {
    use ureq::tls::{Certificate, PemItem, RootCerts, TlsConfig};
    let mut certs = Vec::new();
    match roots {
        TrustedRoots::Pem(pem) => {
            for item in ureq::tls::parse_pem(pem) {
                match item {
                    Ok(PemItem::Certificate(c)) => certs.push(c),
                    Ok(_) => {}
                    Err(e) => return Err(FleetError::Tls(format!("--root-certificates: {e}"))),
                }
            }
            if certs.is_empty() {
                return Err(FleetError::Tls(
                    "--root-certificates: no CERTIFICATE in the PEM file".into(),
                ));
            }
        }
        TrustedRoots::System => {
            let found = rustls_native_certs::load_native_certs();
            certs.extend(
                found
                    .certs
                    .iter()
                    .map(|c| Certificate::from_der(c).to_owned()),
            );
            if certs.is_empty() {
                let why = (found.errors.iter().map(ToString::to_string))
                    .collect::<Vec<_>>()
                    .join("; ");
                return Err(FleetError::Tls(format!(
                    "no CA certificates in the system store ({}); pass the SuperLink's CA with \
                     --root-certificates, or --insecure on a trusted network",
                    if why.is_empty() { "it is empty" } else { &why }
                )));
            }
        }
    }
    // ring, deprecated by rustls for lacking post-quantum key exchange: the alternative
    // (aws-lc-rs) is a CMake build of minutes, and flwr's SuperLink (Python's ssl) offers the
    // classical groups ring has.
    #[allow(deprecated)]
    let provider = std::sync::Arc::new(rustls::crypto::ring::default_provider());
    Ok(TlsConfig::builder()
        .root_certs(RootCerts::new_with_certs(&certs))
        .unversioned_rustls_crypto_provider(provider)
        .build())
}

#[cfg(test)]
mod tests {
    #[test]
    fn retry_limits_stop_at_the_first_bound_and_none_means_forever() {
        let s = Duration::from_secs;
        let forever = RetryLimit::default();
        assert!(forever.allows(u32::MAX, s(86_400 * 365), s(8)));
        let by_count = RetryLimit {
            max_retries: Some(2),
            ..Default::default()
        };
        assert!(by_count.allows(2, s(1000), s(8)));
        assert!(!by_count.allows(3, s(0), s(0)));
        let by_time = RetryLimit {
            max_wait: Some(s(60)),
            ..Default::default()
        };
        assert!(by_time.allows(1000, s(52), s(8)));
        assert!(!by_time.allows(1, s(53), s(8)));
        let both = RetryLimit {
            max_wait: Some(s(60)),
            max_retries: Some(5),
        };
        assert!(!both.allows(6, s(1), s(1)));
        assert!(!both.allows(1, s(59), s(2)));
    }

    use super::*;

    #[test]
    fn a_flower_error_body_is_read_with_its_code() {
        let (code, detail) =
            flower_error(br#"{"code": 2007, "detail": "run finished", "extra": "Object_id: x"}"#);
        assert_eq!(code, Some(2007));
        assert_eq!(detail, "run finished (Object_id: x) [flwr error 2007]");
        assert_eq!(flower_error(b"Bad Gateway"), (None, "Bad Gateway".into()));
    }

    #[test]
    fn a_refusal_names_the_clock_when_it_is_skewed() {
        let key = NodeKey::generate().unwrap();
        let theirs = "Fri, 18 Dec 2026 12:00:00 GMT";
        let at = |s: i64| chrono::DateTime::from_timestamp(1797595200 + s, 0).unwrap();
        assert_eq!(at(0).to_rfc2822(), "Fri, 18 Dec 2026 12:00:00 +0000");
        assert!(refusal(at(60), Some(theirs), &key).contains("60 s ahead"));
        assert!(refusal(at(-400), Some(theirs), &key).contains("400 s behind"));
        assert!(refusal(at(1), Some(theirs), &key).contains(&key.fingerprint()));
        assert!(refusal(at(60), None, &key).contains("was not accepted"));
    }

    /// A loopback server that answers one request with a PullObjectResponse of `size` bytes
    /// of content, written in `pieces` parts `gap` apart.
    fn trickling_server(size: usize, pieces: usize, gap: Duration) -> String {
        use prost::Message as _;
        use std::io::{Read as _, Write as _};
        let listener = std::net::TcpListener::bind("127.0.0.1:0").unwrap();
        let address = listener.local_addr().unwrap().to_string();
        std::thread::spawn(move || {
            let (mut stream, _) = listener.accept().unwrap();
            let mut request = Vec::new();
            let mut buf = [0u8; 4096];
            while !request.windows(4).any(|w| w == b"\r\n\r\n") {
                let n = stream.read(&mut buf).unwrap();
                request.extend_from_slice(&buf[..n]);
            }
            let body = super::super::proto::PullObjectResponse {
                object_found: true,
                object_available: true,
                object_content: vec![7u8; size],
            }
            .encode_to_vec();
            let head = format!(
                "HTTP/1.1 200 OK\r\ncontent-type: application/protobuf\r\ncontent-length: {}\r\n\r\n",
                body.len()
            );
            let _ = stream.write_all(head.as_bytes());
            for piece in body.chunks(body.len().div_ceil(pieces)) {
                std::thread::sleep(gap);
                if stream
                    .write_all(piece)
                    .and_then(|_| stream.flush())
                    .is_err()
                {
                    return;
                }
            }
        });
        address
    }

    fn fleet_at(address: String, io_timeout: Duration) -> Fleet {
        let connection = Connection {
            address,
            security: Security::Insecure,
            io_timeout,
            retry: RetryLimit::default(),
            clock_offset: chrono::Duration::zero(),
        };
        Fleet::new(connection, NodeKey::generate().unwrap()).unwrap()
    }

    /// As httpx's (flwr's) limits: a transfer may take far longer than the per-read limit as
    /// long as bytes keep coming, and a stall longer than it fails the attempt (retried).
    #[test]
    fn a_slow_transfer_goes_through_and_a_stalled_one_times_out() {
        type Pull = super::super::proto::PullObjectResponse;
        let limit = Duration::from_millis(600);
        let slow = fleet_at(
            trickling_server(1 << 20, 8, Duration::from_millis(250)),
            limit,
        );
        let started = Instant::now();
        let pulled = slow.attempt::<Pull>("pull-object", b"").ok().unwrap();
        assert_eq!(pulled.object_content.len(), 1 << 20);
        assert!(started.elapsed() > 3 * limit, "{:?}", started.elapsed());

        let stalled = fleet_at(
            trickling_server(1 << 20, 2, Duration::from_millis(1500)),
            limit,
        );
        match stalled.attempt::<Pull>("pull-object", b"") {
            Err(Attempt::Transient(why)) => assert!(why.contains("imeout"), "{why}"),
            Err(Attempt::Fatal(e)) => panic!("fatal: {e}"),
            Ok(_) => panic!("a 1.5 s stall passed a 0.6 s per-read limit"),
        }
    }

    #[test]
    fn versions_compare_by_major_and_minor() {
        assert_eq!(minor("1.42.0"), "1.42");
        assert_eq!(minor("1.42.3rc1"), "1.42");
        assert_ne!(minor("1.43.0"), minor(FLWR_VERSION));
    }
}
