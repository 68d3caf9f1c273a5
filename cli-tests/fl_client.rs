//! `falltool fl-client`, the native Flower SuperNode, against flwr 1.42.0's real SuperLink:
//! a federation of native clients and a mixed one (a Python SuperNode beside a native node)
//! under stock FedAvg, checked against fl-sim's FedAvg of recomputed updates; and what a node
//! is told when its clock is skewed, the SuperLink is gone or runs another Flower release.

use std::io::{Read as _, Write as _};
use std::net::TcpListener;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

use falltool::fl::flower::FLWR_VERSION;
use serde_json::Value;

use crate::common::{CliTest, read_json, repo};
use crate::flower::{assert_fedavg_rounds, explain, flwr_venv, loopback, prep};

/// The checks both federations share: two rounds, both clients in each, Flower's global
/// weights fl-sim's FedAvg of the clients' recomputed updates; `native` the subjects whose
/// node was fl-client, each having answered every message of its run.
fn assert_federation(t: &CliTest, prep: &Path, native: &[&str]) {
    let history = assert_fedavg_rounds(t, prep, 2);
    for subject in ["SA01", "SE06"] {
        let record = t.path(&format!("fed/native/{subject}"));
        let log = std::fs::read_to_string(t.path(&format!("fed/logs/supernode-{subject}.log")));
        let log = log.unwrap();
        if !native.contains(&subject) {
            assert!(!record.exists(), "{subject} was not to be native");
            continue;
        }
        assert!(log.contains(&format!("(flwr {FLWR_VERSION})")), "{log}");
        let messages = read_json(&record.join("messages.json"));
        let messages = messages.as_array().unwrap();
        // The round is the config record's server-round (Flower's strategies leave the group
        // id empty).
        let kinds: Vec<(u64, &str)> = (messages.iter())
            .map(|m| {
                (
                    m["report"]["round"].as_u64().unwrap(),
                    m["message_type"].as_str().unwrap(),
                )
            })
            .collect();
        let expected = [(1, "train"), (1, "evaluate"), (2, "train"), (2, "evaluate")];
        assert_eq!(kinds, expected, "{subject}");
        for m in messages {
            assert_eq!(m["error"], Value::Null, "{m}");
            assert_eq!(m["report"]["subject"], subject);
            assert!(m["bytes_pulled"].as_u64().unwrap() > 0, "{m}");
            // Receiving and the app are parts of the message's time, and the app trained.
            let part = |key: &str| m[key].as_f64().unwrap();
            assert!(
                part("receive_seconds") > 0.0 && part("app_seconds") > 0.0,
                "{m}"
            );
            assert!(
                part("receive_seconds") + part("app_seconds") <= part("seconds"),
                "{m}"
            );
        }
        // A train reply carries the whole autoencoder back; an evaluate reply only metrics.
        assert!(
            messages[0]["bytes_pushed"].as_u64().unwrap() > 100_000,
            "{}",
            messages[0]
        );
        assert!(
            messages[1]["bytes_pushed"].as_u64().unwrap() < 2_000,
            "{}",
            messages[1]
        );
        let trained = &history[0]["train"]["clients"];
        let mine = (trained.as_array().unwrap().iter()).find(|c| c["subject"] == subject);
        assert_eq!(
            mine.unwrap()["num-examples"],
            messages[0]["report"]["num_examples"]
        );
        let manifest = read_json(&record.join("manifest.json"));
        assert_eq!(
            manifest["details"]["superlink_flwr"], FLWR_VERSION,
            "{manifest}"
        );
    }
}

/// Two rounds on the subset with the `native` subjects' nodes as fl-client, then the checks.
fn federate(native: &str, native_subjects: &[&str]) {
    let Some(venv) = flwr_venv() else { return };
    let t = CliTest::new();
    let prep = prep(&t);
    let out = loopback(&t, &venv, &prep, "fed", 2)
        .args(["--native", native, "--no-classifier"])
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        explain(&out, &t.path("fed/logs"))
    );
    assert_federation(&t, &prep, native_subjects);
}

#[test]
fn a_federation_of_native_fl_clients_computes_fl_sims_fedavg() {
    federate("all", &["SA01", "SE06"]);
}

#[test]
fn a_python_supernode_and_a_native_fl_client_train_in_one_federation() {
    federate("SE06", &["SE06"]);
}

/// `fl-client` on `prep`'s SA01 against `address` over plain HTTP (a fresh key), with an
/// `extra` environment.
fn fl_client(t: &CliTest, prep: &Path, address: &str, env: &[(&str, &str)]) -> assert_cmd::Command {
    let mut cmd = t.cmd();
    cmd.args(["fl-client", "--superlink", address, "--insecure"])
        .arg("--data")
        .arg(prep)
        .args(["--subject", "SA01", "--max-wait", "3"]);
    for (k, v) in env {
        cmd.env(k, v);
    }
    cmd
}

fn stderr(o: &std::process::Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

/// A bare SuperLink on a free loopback port, stopped by its PID (and Flower's children, found
/// by the port they were given) when dropped.
struct Superlink {
    child: Child,
    port: u16,
    venv: std::path::PathBuf,
    home: std::path::PathBuf,
}

impl Superlink {
    fn start(t: &CliTest, venv: &Path) -> Self {
        Self::start_with(t, venv, &["--insecure".into()])
    }

    /// Over TLS, with a CA made for the test (`t`'s ca.crt), and `extra` flags.
    fn start_tls(t: &CliTest, venv: &Path, extra: &[&str]) -> Self {
        certificates(t);
        let mut args: Vec<std::ffi::OsString> = [
            ("--ssl-ca-certfile", "ca.crt"),
            ("--ssl-certfile", "server.crt"),
            ("--ssl-keyfile", "server.key"),
        ]
        .iter()
        .flat_map(|(flag, file)| [flag.into(), t.path(file).into()])
        .collect();
        args.extend(extra.iter().map(Into::into));
        Self::start_with(t, venv, &args)
    }

    /// With `security`: `--insecure`, or the TLS files.
    fn start_with(t: &CliTest, venv: &Path, security: &[std::ffi::OsString]) -> Self {
        let port = TcpListener::bind("127.0.0.1:0")
            .unwrap()
            .local_addr()
            .unwrap()
            .port();
        std::fs::create_dir_all(t.path("flwr-home")).unwrap();
        let child = Self::spawn(t, venv, security, port);
        // The flwr CLI's connection to this SuperLink's Control API (same port).
        let security = match security.iter().position(|a| a == "--ssl-ca-certfile") {
            Some(i) => format!("root-certificates = {:?}", security[i + 1]),
            None => "insecure = true".to_string(),
        };
        let config = format!(
            "[superlink]\ndefault = \"test\"\n[superlink.test]\naddress = \"127.0.0.1:{port}\"\n{security}\n"
        );
        std::fs::write(t.path("flwr-home/config.toml"), config).unwrap();
        Self {
            child,
            port,
            venv: venv.to_path_buf(),
            home: t.path("flwr-home"),
        }
    }

    /// flower-superlink on `port` with `args`, once it listens (its log appended to
    /// superlink.log).
    fn spawn(t: &CliTest, venv: &Path, args: &[std::ffi::OsString], port: u16) -> Child {
        let log = (std::fs::OpenOptions::new().create(true).append(true))
            .open(t.path("superlink.log"))
            .unwrap();
        let child = Command::new("timeout")
            .arg("300")
            .arg(venv.join("bin/flower-superlink"))
            .args(args)
            .args(["--host", "127.0.0.1", "--port", &port.to_string()])
            .arg("--disable-runtime-dependency-installation")
            .env("FLWR_HOME", t.path("flwr-home"))
            .env("FLWR_TELEMETRY_ENABLED", "0")
            .env(
                "PATH",
                format!("{}:/usr/bin:/bin", venv.join("bin").display()),
            )
            .stdout(Stdio::from(log.try_clone().unwrap()))
            .stderr(Stdio::from(log))
            .spawn()
            .unwrap();
        let deadline = Instant::now() + Duration::from_secs(60);
        while std::net::TcpStream::connect(("127.0.0.1", port)).is_err() {
            assert!(
                Instant::now() < deadline,
                "the SuperLink did not open port {port}"
            );
            std::thread::sleep(Duration::from_millis(200));
        }
        child
    }

    /// Stops this SuperLink and starts another on the same port with `args` (what a
    /// SuperLink's restart looks like to its nodes).
    fn restart(&mut self, t: &CliTest, args: &[std::ffi::OsString]) {
        self.stop();
        self.child = Self::spawn(t, &self.venv, args, self.port);
    }

    /// SIGTERM to the SuperLink and Flower's children (found by the port they were given),
    /// SIGKILL to what is left after 10 s.
    fn stop(&mut self) {
        let needle = format!("127.0.0.1:{}", self.port);
        let mut pids = vec![self.child.id() as i32];
        for entry in std::fs::read_dir("/proc").into_iter().flatten().flatten() {
            let Ok(pid) = entry.file_name().to_string_lossy().parse::<i32>() else {
                continue;
            };
            let cmdline = std::fs::read(entry.path().join("cmdline")).unwrap_or_default();
            let cmdline = String::from_utf8_lossy(&cmdline).replace('\0', " ");
            if cmdline.contains(&needle) && cmdline.contains("flower") {
                pids.push(pid);
            }
        }
        for &pid in &pids {
            // SAFETY: plain kill(2) of processes this test started.
            unsafe { libc::kill(pid, libc::SIGTERM) };
        }
        let deadline = Instant::now() + Duration::from_secs(10);
        while self.child.try_wait().unwrap().is_none() && Instant::now() < deadline {
            std::thread::sleep(Duration::from_millis(100));
        }
        for &pid in &pids {
            unsafe { libc::kill(pid, libc::SIGKILL) };
        }
        let _ = self.child.wait();
    }

    /// `flwr supernode list`: each node's id and status, as the SuperLink sees it.
    fn nodes(&self) -> Vec<(u64, String)> {
        let o = Command::new(self.venv.join("bin/flwr"))
            .args(["supernode", "list", "test", "--format", "json"])
            .env("FLWR_HOME", &self.home)
            .output()
            .unwrap();
        let listing: Value = serde_json::from_slice(&o.stdout).unwrap_or_else(|e| {
            panic!(
                "flwr supernode list: {e}: {}{}",
                String::from_utf8_lossy(&o.stdout),
                stderr(&o)
            )
        });
        (listing["nodes"].as_array().unwrap().iter())
            .map(|n| {
                let id = n["node-id"].as_str().unwrap().parse().unwrap();
                (id, n["status"].as_str().unwrap().to_string())
            })
            .collect()
    }

    fn address(&self) -> String {
        format!("127.0.0.1:{}", self.port)
    }

    /// A Flower program of the venv (`flwr`, `flower-supernode`) set up for this SuperLink:
    /// its FLWR_HOME (the `test` federation) and the venv first on PATH; a server under
    /// `timeout` (`limit_s`).
    fn flower(&self, program: &str, limit_s: Option<u32>) -> Command {
        let bin = self.venv.join("bin").join(program);
        let mut cmd = match limit_s {
            Some(s) => {
                let mut c = Command::new("timeout");
                c.arg(s.to_string()).arg(bin);
                c
            }
            None => Command::new(bin),
        };
        cmd.env("FLWR_HOME", &self.home).env(
            "PATH",
            format!("{}:/usr/bin:/bin", self.venv.join("bin").display()),
        );
        cmd
    }
}

impl Drop for Superlink {
    fn drop(&mut self) {
        self.stop();
    }
}

#[test]
fn a_skewed_clock_is_named_when_the_superlink_refuses_the_signature() {
    let Some(venv) = flwr_venv() else { return };
    let t = CliTest::new();
    let prep = prep(&t);
    let superlink = Superlink::start(&t, &venv);
    for (offset, word) in [("120", "ahead"), ("-400", "behind")] {
        let env = [("FALLTOOL_FLOWER_CLOCK_OFFSET_S", offset)];
        let o = fl_client(&t, &prep, &superlink.address(), &env)
            .output()
            .unwrap();
        let err = stderr(&o);
        assert_eq!(o.status.code(), Some(2), "{err}");
        assert!(
            err.contains("refused this node's signed request (register-node, HTTP 401)"),
            "{err}"
        );
        let said = (err.split("clock is ").nth(1))
            .and_then(|rest| rest.split(" s ").next())
            .and_then(|n| n.parse::<f64>().ok());
        let expected = offset.trim_start_matches('-').parse::<f64>().unwrap();
        assert!(said.is_some_and(|s| (s - expected).abs() <= 2.0), "{err}");
        assert!(err.contains(&format!(" s {word} ")), "{err}");
    }
}

/// One HTTP request's head (up to the blank line), as text.
fn read_http_request(stream: &mut std::net::TcpStream) -> String {
    let mut request = Vec::new();
    let mut buf = [0u8; 4096];
    while !request.windows(4).any(|w| w == b"\r\n\r\n") {
        let n = stream.read(&mut buf).unwrap();
        assert!(n > 0);
        request.extend_from_slice(&buf[..n]);
    }
    String::from_utf8_lossy(&request).into_owned()
}

/// An address on 127.0.0.1 where nothing listens (a port the OS just gave out and took back).
fn closed_port_address() -> String {
    let port = TcpListener::bind("127.0.0.1:0")
        .unwrap()
        .local_addr()
        .unwrap()
        .port();
    format!("127.0.0.1:{port}")
}

#[test]
fn a_superlink_that_is_not_there_is_retried_then_reported() {
    let t = CliTest::new();
    let prep = prep(&t);
    let address = closed_port_address();
    let start = Instant::now();
    let o = fl_client(&t, &prep, &address, &[]).output().unwrap();
    let err = stderr(&o);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(
        err.contains(&format!("the SuperLink at {address} did not answer for")),
        "{err}"
    );
    // Retried (backoff 0.25 s, 0.5 s, 1 s, …) for about --max-wait 3 s, not forever.
    let took = start.elapsed().as_secs_f64();
    assert!((1.5..30.0).contains(&took), "{took} s");
}

/// Without --max-wait or --max-retries the node retries forever, as flwr's SuperNode does;
/// --max-retries bounds it by count.
#[test]
fn an_unreachable_superlink_is_retried_forever_unless_bounded() {
    let t = CliTest::new();
    let prep = prep(&t);
    let address = closed_port_address();
    let base = |extra: &[&str]| {
        let mut cmd = std::process::Command::new(assert_cmd::cargo::cargo_bin("falltool"));
        cmd.env_clear()
            .current_dir(t.path(""))
            .stdin(std::process::Stdio::null())
            .args(["fl-client", "--superlink", &address, "--insecure"])
            .arg("--data")
            .arg(&prep)
            .args(["--subject", "SA01"])
            .args(extra);
        cmd
    };
    let o = base(&["--max-retries", "2"]).output().unwrap();
    let err = stderr(&o);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(err.contains("(3 attempts; last:"), "{err}");

    // Unbounded: still trying after 5 s (the 60 s give-up of before would have ended it at
    // the earliest at 60 s, so this shows the retrying, not the limit's absence; the unit
    // test of RetryLimit covers that).
    let mut child = base(&[])
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    std::thread::sleep(std::time::Duration::from_secs(5));
    let still_running = child.try_wait().unwrap().is_none();
    child.kill().unwrap();
    let out = child.wait_with_output().unwrap();
    assert!(still_running, "{}", String::from_utf8_lossy(&out.stderr));
}

#[test]
fn a_superlink_of_another_flower_release_is_refused_by_name() {
    let t = CliTest::new();
    let prep = prep(&t);
    let listener = TcpListener::bind("127.0.0.1:0").unwrap();
    let address = listener.local_addr().unwrap().to_string();
    // What a flwr 1.43 SuperLink's FastAPI serves at /openapi.json, in short.
    let server = std::thread::spawn(move || {
        let (mut stream, _) = listener.accept().unwrap();
        let request = read_http_request(&mut stream);
        let body = r#"{"openapi":"3.1.0","info":{"title":"SuperLink API","version":"1.43.0"}}"#;
        let response = format!(
            "HTTP/1.1 200 OK\r\ncontent-type: application/json\r\ncontent-length: {}\r\nconnection: close\r\n\r\n{body}",
            body.len()
        );
        stream.write_all(response.as_bytes()).unwrap();
        request
    });
    let o = fl_client(&t, &prep, &address, &[]).output().unwrap();
    let err = stderr(&o);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(
        err.contains(&format!("the SuperLink at {address} runs flwr 1.43.0")),
        "{err}"
    );
    assert!(
        err.contains(&format!("speaks the Fleet API of flwr {FLWR_VERSION}")),
        "{err}"
    );
    let request = server.join().unwrap();
    assert!(
        request.starts_with("GET /openapi.json HTTP/1.1"),
        "{request}"
    );
}

/// A proxy that passes only `/v1/fleet/*` answers `/openapi.json` with 404: the node warns
/// and goes on to its first Fleet request. That request is answered with a redirect to
/// another listener, which the node must not follow (a signed request is not replayed to
/// another host).
#[test]
fn a_superlink_without_openapi_is_used_and_redirects_are_not_followed() {
    let t = CliTest::new();
    let prep = prep(&t);
    let listener = TcpListener::bind("127.0.0.1:0").unwrap();
    let address = listener.local_addr().unwrap().to_string();
    let elsewhere = TcpListener::bind("127.0.0.1:0").unwrap();
    let elsewhere_port = elsewhere.local_addr().unwrap().port();
    elsewhere.set_nonblocking(true).unwrap();
    let server = std::thread::spawn(move || {
        let mut requests = Vec::new();
        for answer in [
            "HTTP/1.1 404 Not Found\r\ncontent-length: 0\r\nconnection: close\r\n\r\n".to_string(),
            format!(
                "HTTP/1.1 307 Temporary Redirect\r\nlocation: http://127.0.0.1:{elsewhere_port}/v1/fleet/x\r\n\
                 content-length: 0\r\nconnection: close\r\n\r\n"
            ),
        ] {
            let (mut stream, _) = listener.accept().unwrap();
            requests.push(read_http_request(&mut stream));
            stream.write_all(answer.as_bytes()).unwrap();
        }
        requests
    });
    let o = fl_client(&t, &prep, &address, &[]).output().unwrap();
    let err = stderr(&o);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(err.contains("serves no /openapi.json"), "{err}");
    let requests = server.join().unwrap();
    assert!(
        requests[0].starts_with("GET /openapi.json "),
        "{requests:?}"
    );
    assert!(requests[1].starts_with("POST /v1/fleet/"), "{requests:?}");
    assert!(
        elsewhere.accept().is_err(),
        "the node followed the redirect: {err}"
    );
}

#[test]
fn the_flower_release_ci_installs_is_the_one_the_protocol_module_was_generated_from() {
    let setup = std::fs::read_to_string(repo().join(".ci/setup")).unwrap();
    assert!(
        setup.contains(&format!("flwr=={FLWR_VERSION}")),
        ".ci/setup pins another flwr"
    );
    assert!(setup.contains(&format!("Flower version: {FLWR_VERSION}")));
    let app = std::fs::read_to_string(repo().join("flower/pyproject.toml")).unwrap();
    assert!(
        app.contains(&format!("\"flwr=={FLWR_VERSION}\"")),
        "flower/pyproject.toml"
    );
    let generated = std::fs::read_to_string(repo().join("src/fl/flower/proto.rs")).unwrap();
    let header = generated.lines().next().unwrap();
    assert!(
        header.ends_with(&format!("flwr {FLWR_VERSION}")),
        "{header}"
    );
    let golden = read_json(&repo().join("cli-tests/fixtures/flower_objects.json"));
    assert_eq!(golden["flwr"], FLWR_VERSION);
    let Some(venv) = flwr_venv() else { return };
    let o = Command::new(venv.join("bin/flwr"))
        .arg("--version")
        .output()
        .unwrap();
    let installed = String::from_utf8_lossy(&o.stdout);
    assert_eq!(installed.trim(), format!("Flower version: {FLWR_VERSION}"));
}

#[test]
fn weights_of_another_architecture_are_an_error_reply_naming_the_tensor() {
    let Some(venv) = flwr_venv() else { return };
    let t = CliTest::new();
    let prep = prep(&t);
    // Round 0 for 16-unit LSTMs, while the run config keeps the app's 64.
    let o = t
        .cmd()
        .args([
            "fl-train-local",
            "--quiet",
            "--init",
            "--npy",
            "--lstm-units",
            "16",
            "--data",
        ])
        .arg(&prep)
        .args(["--out", "small"])
        .output()
        .unwrap();
    crate::common::assert_success(&o);
    let out = loopback(&t, &venv, &prep, "fed", 1)
        .args(["--native", "all", "--no-classifier", "--initial-arrays"])
        .arg(t.path("small/arrays"))
        .output()
        .unwrap();
    let why = explain(&out, &t.path("fed/logs"));
    assert_eq!(out.status.code(), Some(2), "{why}");
    let expected = "tensor lstm0.w_ih has shape [64, 6], expected [256, 6]";
    for subject in ["SA01", "SE06"] {
        let log = std::fs::read_to_string(t.path(&format!("fed/logs/supernode-{subject}.log")));
        let log = log.unwrap();
        assert!(
            log.contains("train: replied with an error: model: the message's arrays: "),
            "{log}"
        );
        assert!(log.contains(expected), "{log}");
    }
    // The ServerApp stopped, naming the nodes' reasons.
    let run_log = std::fs::read_to_string(t.path("fed/logs/flwr-run.log")).unwrap();
    assert!(run_log.contains(expected), "{run_log}");
}

/// A CA and a certificate for 127.0.0.1 it signed (openssl), in `t`'s folder.
fn certificates(t: &CliTest) {
    let run = |args: &[&str]| {
        let o = Command::new("openssl")
            .args(args)
            .current_dir(t.path(""))
            .stdin(Stdio::null())
            .output()
            .unwrap();
        assert!(o.status.success(), "openssl {args:?}: {}", stderr(&o));
    };
    let ec = [
        "-newkey",
        "ec",
        "-pkeyopt",
        "ec_paramgen_curve:prime256v1",
        "-nodes",
    ];
    let days = ["-days", "2"];
    run(&[
        &["req", "-x509"][..],
        &ec,
        &[
            "-keyout",
            "ca.key",
            "-out",
            "ca.crt",
            "-subj",
            "/CN=falltool test CA",
        ],
        &days,
    ]
    .concat());
    run(&[
        &["req"][..],
        &ec,
        &[
            "-keyout",
            "server.key",
            "-out",
            "server.csr",
            "-subj",
            "/CN=127.0.0.1",
        ],
    ]
    .concat());
    std::fs::write(
        t.path("server.ext"),
        "subjectAltName=IP:127.0.0.1\nbasicConstraints=CA:FALSE\nextendedKeyUsage=serverAuth\n",
    )
    .unwrap();
    run(&[
        &[
            "x509",
            "-req",
            "-in",
            "server.csr",
            "-CA",
            "ca.crt",
            "-CAkey",
            "ca.key",
        ][..],
        &[
            "-CAcreateserial",
            "-out",
            "server.crt",
            "-extfile",
            "server.ext",
        ],
        &days,
    ]
    .concat());
}

/// Over TLS, with SuperNode authentication on (nodes an operator registered with `flwr
/// supernode register` only): a node with an OpenSSH key, the format flwr's SuperNode reads,
/// joins, stays online by its heartbeat and leaves cleanly on SIGTERM; a key nobody registered
/// is told how to register; the system's CA store (SSL_CERT_FILE) stands in for
/// --root-certificates; plain HTTP and an unknown CA are refused.
#[test]
fn over_tls_a_registered_node_stays_online_by_its_heartbeat_and_leaves_cleanly_on_sigterm() {
    if !cfg!(feature = "flower-tls") {
        return;
    }
    let Some(venv) = flwr_venv() else { return };
    let t = CliTest::new();
    let prep = prep(&t);
    let superlink = Superlink::start_tls(&t, &venv, &["--enable-supernode-auth"]);
    let o = Command::new("ssh-keygen")
        .args(["-q", "-t", "ecdsa", "-b", "384", "-N", "", "-f"])
        .arg(t.path("node.key"))
        .output()
        .unwrap();
    assert!(o.status.success(), "ssh-keygen: {}", stderr(&o));
    let o = superlink
        .flower("flwr", Some(60))
        .args(["supernode", "register"])
        .arg(t.path("node.key.pub"))
        .args(["test", "--format", "json"])
        .output()
        .unwrap();
    let registered: Value = serde_json::from_slice(&o.stdout)
        .unwrap_or_else(|e| panic!("flwr supernode register: {e}: {}", stderr(&o)));
    let registered = (registered["node-id"].as_u64())
        .or_else(|| registered["node-id"].as_str()?.parse().ok())
        .unwrap_or_else(|| panic!("flwr supernode register: {registered}"));

    let ca = t.path("ca.crt").display().to_string();
    let extra = [
        "--json",
        "--root-certificates",
        &ca,
        "--heartbeat-interval",
        "10",
    ];
    let (node, reader) = active_node(&prep, &t.path("node.key"), &superlink.address(), &extra);
    // Without a beat the SuperLink marks a node offline two intervals (20 s) after the last.
    std::thread::sleep(Duration::from_secs(25));
    let online_after_25_s = superlink.nodes();
    let (err, summary) = leave(node, reader);
    assert!(err.contains(&format!("(flwr {FLWR_VERSION})")), "{err}");
    assert!(
        err.contains("interrupted: the node deactivated and left"),
        "{err}"
    );
    assert_eq!(summary["stopped"], "interrupted");
    assert_eq!(summary["node_id"].as_u64(), Some(registered));
    assert_eq!(online_after_25_s, [(registered, "online".to_string())]);
    // Leaving deactivated the node; its key stays registered, so that it can come back.
    assert_eq!(superlink.nodes(), [(registered, "offline".to_string())]);

    let node_cmd = |extra: &[&str]| {
        let mut cmd = t.cmd();
        cmd.args(["fl-client", "--superlink", &superlink.address()])
            .arg("--data")
            .arg(&prep)
            .args(["--subject", "SA01", "--max-wait", "3"])
            .args(extra)
            .env_remove("SSL_CERT_FILE")
            .env_remove("SSL_CERT_DIR");
        cmd
    };
    // A fresh key nobody registered: told to register it, with the line flwr's CLI takes.
    // (It cannot be told from a node still online, so it is retried for two intervals first.)
    let o = node_cmd(&["--root-certificates", &ca, "--heartbeat-interval", "10"])
        .output()
        .unwrap();
    let err = stderr(&o);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(
        err.contains("accepts only SuperNodes registered beforehand")
            && err.contains("flwr supernode register node.pub`: ecdsa-sha2-nistp384 AAAA"),
        "{err}"
    );
    // The system's store, here SSL_CERT_FILE, trusts the CA: the registered node joins.
    let (node, reader) = active_node_env(
        &prep,
        Some(&t.path("node.key")),
        &superlink.address(),
        &["--json"],
        &[("SSL_CERT_FILE", &ca)],
    );
    let (_, summary) = leave(node, reader);
    assert_eq!(summary["node_id"].as_u64(), Some(registered));
    // The machine's own store does not know the test's CA: its certificate is refused.
    let o = node_cmd(&["--key", "node.key"]).output().unwrap();
    let err = stderr(&o);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(err.contains("certificate"), "{err}");
    // Every request goes over TLS: a plain-HTTP node is not answered by this SuperLink.
    let o = fl_client(&t, &prep, &superlink.address(), &[])
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    // flwr refuses a persistent key over plain HTTP, and so does fl-client, before connecting.
    let o = node_cmd(&["--insecure", "--key", "node.key"])
        .output()
        .unwrap();
    let err = stderr(&o);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(err.contains("--insecure with --key"), "{err}");
}

/// Spawns fl-client on `prep`'s SA01 against `address` and waits until it says it is active;
/// returns the child and a thread collecting the rest of its stderr.
fn active_node(
    prep: &Path,
    key: &Path,
    address: &str,
    extra: &[&str],
) -> (Child, std::thread::JoinHandle<String>) {
    active_node_with(prep, Some(key), address, extra)
}

/// [`active_node`], with or without a persistent key.
fn active_node_with(
    prep: &Path,
    key: Option<&Path>,
    address: &str,
    extra: &[&str],
) -> (Child, std::thread::JoinHandle<String>) {
    active_node_env(prep, key, address, extra, &[])
}

/// [`active_node_with`], with `env` added to the node's environment.
fn active_node_env(
    prep: &Path,
    key: Option<&Path>,
    address: &str,
    extra: &[&str],
    env: &[(&str, &str)],
) -> (Child, std::thread::JoinHandle<String>) {
    let mut cmd = Command::new(crate::flower::falltool_bin());
    cmd.envs(env.iter().copied());
    // A node retries a vanished SuperLink forever: it must end with the test that started it,
    // even when that test fails (the test's thread is the parent that dies).
    // SAFETY: prctl(2) between fork and exec, async-signal-safe, touches no memory.
    unsafe {
        std::os::unix::process::CommandExt::pre_exec(&mut cmd, || {
            libc::prctl(libc::PR_SET_PDEATHSIG, libc::SIGKILL);
            Ok(())
        });
    }
    cmd.args(["fl-client", "--superlink", address]);
    if let Some(key) = key {
        cmd.arg("--key").arg(key);
    }
    let mut node = cmd
        .arg("--data")
        .arg(prep)
        .args(["--subject", "SA01"])
        .args(extra)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let mut err = node.stderr.take().unwrap();
    let (tx, rx) = std::sync::mpsc::channel();
    let reader = std::thread::spawn(move || {
        let mut text = String::new();
        let mut buf = [0u8; 256];
        while let Ok(n) = err.read(&mut buf) {
            if n == 0 {
                break;
            }
            text.push_str(&String::from_utf8_lossy(&buf[..n]));
            if text.contains("fl-client: node ") {
                let _ = tx.send(());
            }
        }
        text
    });
    if rx.recv_timeout(Duration::from_secs(60)).is_err() {
        let _ = node.kill();
        panic!("the node never activated: {}", reader.join().unwrap());
    }
    (node, reader)
}

#[test]
fn a_superlink_that_vanishes_under_a_waiting_node_is_retried_then_reported() {
    let Some(venv) = flwr_venv() else { return };
    let t = CliTest::new();
    let prep = prep(&t);
    let superlink = Superlink::start(&t, &venv);
    let address = superlink.address();
    let extra = ["--insecure", "--max-wait", "4"];
    let (mut node, reader) = active_node_with(&prep, None, &address, &extra);
    let gone = Instant::now();
    drop(superlink);
    let deadline = Instant::now() + Duration::from_secs(60);
    let status = loop {
        if let Some(status) = node.try_wait().unwrap() {
            break status;
        }
        assert!(
            Instant::now() < deadline,
            "the node outlived its SuperLink by 60 s"
        );
        std::thread::sleep(Duration::from_millis(100));
    };
    let took = gone.elapsed().as_secs_f64();
    let err = reader.join().unwrap();
    assert_eq!(status.code(), Some(2), "{err}");
    assert!(
        err.contains(&format!("the SuperLink at {address} did not answer for")),
        "{err}"
    );
    assert!((2.0..30.0).contains(&took), "{took} s: {err}");
}

/// SIGTERMs the node and waits for it; returns its stderr and summary.
fn leave(node: Child, reader: std::thread::JoinHandle<String>) -> (String, Value) {
    // SAFETY: kill(2) of the node this test started.
    unsafe { libc::kill(node.id() as i32, libc::SIGTERM) };
    let out = node.wait_with_output().unwrap();
    let err = reader.join().unwrap();
    assert_eq!(out.status.code(), Some(0), "{err}");
    (err, serde_json::from_slice(&out.stdout).unwrap())
}

#[test]
fn a_node_comes_back_with_its_key_after_leaving_and_after_a_crash() {
    if !cfg!(feature = "flower-tls") {
        return;
    }
    let Some(venv) = flwr_venv() else { return };
    let t = CliTest::new();
    let prep = prep(&t);
    // A persistent key needs TLS (as flwr's SuperNode requires).
    let superlink = Superlink::start_tls(&t, &venv, &[]);
    let address = superlink.address();
    let key = t.path("node.pem");
    let ca = t.path("ca.crt").display().to_string();
    let extra = [
        "--root-certificates",
        &ca,
        "--json",
        "--heartbeat-interval",
        "10",
    ];
    // Start, leave, start again with the same key: the same node, online again.
    let (node, reader) = active_node(&prep, &key, &address, &extra);
    let (_, first) = leave(node, reader);
    let id = first["node_id"].as_u64().unwrap();
    // The key fl-client created is a PKCS#8 P-384 key only its owner may read.
    let pem = std::fs::read_to_string(&key).unwrap();
    assert!(pem.starts_with("-----BEGIN PRIVATE KEY-----"), "{pem}");
    use std::os::unix::fs::PermissionsExt as _;
    let mode = std::fs::metadata(&key).unwrap().permissions().mode();
    assert_eq!(mode & 0o077, 0, "{mode:o}");
    assert_eq!(superlink.nodes(), [(id, "offline".to_string())]);
    let (node, reader) = active_node(&prep, &key, &address, &extra);
    assert_eq!(superlink.nodes(), [(id, "online".to_string())]);
    // A crash leaves the node online; a restart waits until the SuperLink marks it offline
    // (two heartbeat intervals after its last beat), then activates it.
    let mut node = node;
    node.kill().unwrap();
    node.wait().unwrap();
    drop(reader);
    let crashed = Instant::now();
    let (node, reader) = active_node(&prep, &key, &address, &extra);
    let waited = crashed.elapsed().as_secs_f64();
    assert_eq!(superlink.nodes(), [(id, "online".to_string())]);
    let (err, _) = leave(node, reader);
    assert!(err.contains("still has this key's node online"), "{err}");
    assert!((5.0..40.0).contains(&waited), "{waited} s");
    // Without --key: a fresh key per start, unregistered on leaving, as flwr does.
    let (node, reader) = active_node_with(&prep, None, &address, &extra);
    let (_, fresh) = leave(node, reader);
    let fresh_id = fresh["node_id"].as_u64().unwrap();
    assert_ne!(fresh_id, id);
    let nodes = superlink.nodes();
    assert!(
        nodes.contains(&(fresh_id, "unregistered".to_string())),
        "{nodes:?}"
    );
    assert!(nodes.contains(&(id, "offline".to_string())), "{nodes:?}");
}

/// Waits up to `limit` for `superlink` to list `node` with `status`; returns the listing.
fn wait_for_status(
    superlink: &Superlink,
    node: u64,
    status: &str,
    limit: Duration,
) -> Vec<(u64, String)> {
    let deadline = Instant::now() + limit;
    loop {
        let nodes = superlink.nodes();
        if nodes.contains(&(node, status.to_string())) || Instant::now() > deadline {
            return nodes;
        }
        std::thread::sleep(Duration::from_secs(1));
    }
}

/// A SuperLink restarted with its `--database` keeps the node: the node's retries carry it
/// over the gap and its next beat puts it online again, with no restart of its own. Restarted
/// in memory, the SuperLink has forgotten the node (its requests are refused): the node joins
/// again under a new id.
#[test]
fn a_node_rides_out_superlink_restarts_with_and_without_their_state() {
    let Some(venv) = flwr_venv() else { return };
    let t = CliTest::new();
    let prep = prep(&t);
    let with_state: Vec<std::ffi::OsString> = vec![
        "--insecure".into(),
        "--database".into(),
        t.path("state.db").into(),
    ];
    let mut superlink = Superlink::start_with(&t, &venv, &with_state);
    let address = superlink.address();
    let extra = ["--insecure", "--json", "--heartbeat-interval", "10"];
    let (mut node, reader) = active_node_with(&prep, None, &address, &extra);
    let first = superlink.nodes();
    assert_eq!(first.len(), 1, "{first:?}");
    let id = first[0].0;

    // Down for two intervals, so that the node's registration has expired by the time the
    // SuperLink is back (its requests fail meanwhile, and are retried; the SuperLink lists it
    // offline until its next beat, which a loaded machine may send before the first listing).
    superlink.stop();
    std::thread::sleep(Duration::from_secs(20));
    superlink.restart(&t, &with_state);
    let nodes = wait_for_status(&superlink, id, "online", Duration::from_secs(40));
    assert_eq!(nodes, [(id, "online".to_string())]);
    assert!(node.try_wait().unwrap().is_none(), "the node left");

    superlink.restart(&t, &["--insecure".into()]);
    let deadline = Instant::now() + Duration::from_secs(60);
    let again = loop {
        let nodes = superlink.nodes();
        if let Some((again, _)) = nodes.iter().find(|(_, s)| s == "online") {
            break *again;
        }
        assert!(Instant::now() < deadline, "never joined again: {nodes:?}");
        assert!(node.try_wait().unwrap().is_none(), "the node left");
        std::thread::sleep(Duration::from_secs(1));
    };
    let (err, summary) = leave(node, reader);
    assert!(
        err.contains(&format!("the SuperLink no longer knew node {id}"))
            && err.contains(&format!("joined again as node {again}")),
        "{err}"
    );
    assert_eq!(summary["node_id"].as_u64(), Some(again));
    let rejoined = summary["rejoined"].as_array().unwrap();
    assert_eq!(rejoined.len(), 1, "{summary}");
    assert_eq!(rejoined[0]["old_node_id"].as_u64(), Some(id));
}

/// The stock Flower App (`cli-tests/fixtures/stock_fedavg_app`, with falltool's ClientApp for
/// Python nodes) in `t`'s stock-app/, and its initial arrays (fl-train-local --init) in init/.
fn stock_app(t: &CliTest, prep: &Path) -> PathBuf {
    let app = t.path("stock-app");
    std::fs::create_dir_all(app.join("falltool_flower")).unwrap();
    let fixture = repo().join("cli-tests/fixtures/stock_fedavg_app");
    for f in ["pyproject.toml", "stock_server.py"] {
        std::fs::copy(fixture.join(f), app.join(f)).unwrap();
    }
    for f in ["__init__.py", "client_app.py", "falltool.py"] {
        std::fs::copy(
            repo().join("flower/falltool_flower").join(f),
            app.join("falltool_flower").join(f),
        )
        .unwrap();
    }
    let o = t
        .cmd()
        .args(["fl-train-local", "--quiet", "--init", "--npy", "--data"])
        .arg(prep)
        .args(["--out", "init"])
        .output()
        .unwrap();
    crate::common::assert_success(&o);
    app
}

/// `flwr run` of the stock app writing to `out`, with `extra` run config; the run's id.
fn submit_stock_run(
    superlink: &Superlink,
    t: &CliTest,
    app: &Path,
    out: &Path,
    extra: &str,
) -> u64 {
    let run_config = format!(
        "init=\"{}\" out=\"{}\" {extra}",
        t.path("init/arrays").display(),
        out.display()
    );
    submit_run(superlink, app, &run_config)
}

/// `flwr run` of `app` with `run_config`; the run's id.
fn submit_run(superlink: &Superlink, app: &Path, run_config: &str) -> u64 {
    let submitted = superlink
        .flower("flwr", Some(120))
        .arg("run")
        .arg(app)
        .args(["test", "--format", "json", "--run-config", run_config])
        .output()
        .unwrap();
    assert!(
        submitted.status.success(),
        "flwr run: {}",
        stderr(&submitted)
    );
    let said: Value = serde_json::from_slice(&submitted.stdout).unwrap();
    (said["run-id"].as_u64())
        .or_else(|| said["run-id"].as_str()?.parse().ok())
        .unwrap_or_else(|| panic!("flwr run said {said}"))
}

/// Waits (up to 240 s) for the stock app's aggregated round in `out`.
fn wait_for_round(out: &Path, log: &Path) {
    let deadline = Instant::now() + Duration::from_secs(240);
    while !out.join("rounds/001").is_dir() {
        assert!(
            Instant::now() < deadline,
            "no round after 240 s; {}: {}",
            log.display(),
            std::fs::read_to_string(log).unwrap_or_default()
        );
        std::thread::sleep(Duration::from_millis(500));
    }
}

/// User plus system CPU seconds of process `pid` (/proc/PID/stat).
fn cpu_seconds(pid: u32) -> f64 {
    let stat = std::fs::read_to_string(format!("/proc/{pid}/stat")).unwrap();
    // The fields after the command name, which is in parentheses and may hold spaces.
    let fields: Vec<&str> = stat
        .rsplit_once(')')
        .unwrap()
        .1
        .split_whitespace()
        .collect();
    let ticks: f64 = fields[11].parse::<f64>().unwrap() + fields[12].parse::<f64>().unwrap();
    // SAFETY: sysconf(3) has no preconditions.
    ticks / unsafe { libc::sysconf(libc::_SC_CLK_TCK) } as f64
}

/// Resident memory of process `pid` in KiB (/proc/PID/status VmRSS).
fn rss_kib(pid: u32) -> u64 {
    let status = std::fs::read_to_string(format!("/proc/{pid}/status")).unwrap();
    let line = status.lines().find(|l| l.starts_with("VmRSS:")).unwrap();
    line.split_whitespace().nth(1).unwrap().parse().unwrap()
}

/// One node, one process, run after run (`--exit-when-run-finished` off): five runs of a
/// stock FedAvg ServerApp that waits for this node alone, all answered, with the node's
/// memory flat across them; before the second, a run stopped (`flwr stop`) while the node
/// trains costs only that message: it is dropped (the SuperLink refuses its reply), logged,
/// not counted as a failure, and the node serves the next run.
#[test]
fn one_node_serves_run_after_run_with_flat_memory_and_rides_out_a_stopped_run() {
    let Some(venv) = flwr_venv() else { return };
    let t = CliTest::new();
    let prep = prep(&t);
    let app = stock_app(&t, &prep);
    let superlink = Superlink::start(&t, &venv);
    let (node, reader) =
        active_node_with(&prep, None, &superlink.address(), &["--insecure", "--json"]);
    let pid = node.id();
    let log = t.path("superlink.log");
    let mut rss = Vec::new();
    let mut stopped_run = 0;
    for i in 1..=5 {
        if i == 2 {
            let out = t.path("stopped-out");
            stopped_run = submit_stock_run(
                &superlink,
                &t,
                &app,
                &out,
                "min-nodes=1 send-local-epochs=4",
            );
            // Training shows as the node's CPU time climbing (idle polling uses next to none).
            let deadline = Instant::now() + Duration::from_secs(120);
            loop {
                let before = cpu_seconds(pid);
                std::thread::sleep(Duration::from_secs(1));
                if cpu_seconds(pid) - before > 0.5 {
                    break;
                }
                assert!(Instant::now() < deadline, "the node never trained");
            }
            let o = superlink
                .flower("flwr", Some(60))
                .args(["stop", &stopped_run.to_string(), "test"])
                .output()
                .unwrap();
            assert!(o.status.success(), "flwr stop: {}", stderr(&o));
        }
        let out = t.path(&format!("run-{i}"));
        submit_stock_run(&superlink, &t, &app, &out, "min-nodes=1");
        wait_for_round(&out, &log);
        rss.push(rss_kib(pid));
    }
    let (err, summary) = leave(node, reader);
    let messages = summary["messages"].as_array().unwrap();
    assert_eq!(messages.len(), 6, "{err}");
    let dropped: Vec<&Value> = (messages.iter())
        .filter(|m| m["run_ended"] == true)
        .collect();
    assert_eq!(dropped.len(), 1, "{err}");
    assert_eq!(dropped[0]["run_id"].as_u64(), Some(stopped_run));
    assert!(
        (dropped[0]["error"].as_str()).is_some_and(|e| e.starts_with("dropped: ")),
        "{err}"
    );
    assert!(
        err.contains(&format!("run {stopped_run} train: dropped: ")),
        "{err}"
    );
    let answered = (messages.iter())
        .filter(|m| m["report"].is_object())
        .count();
    assert_eq!(answered, 5, "{err}");
    // Flat: the last run's resident memory within 10 % (and 8 MiB) of the second's.
    eprintln!("node RSS after each run (KiB): {rss:?}");
    assert!(
        rss[4] <= rss[1] + rss[1] / 10 + 8192,
        "memory grew run after run (KiB): {rss:?}"
    );
}

/// The memory caps, under a running node: a message whose Array names one 1 KiB chunk
/// 100,000 times (100 MB for a 16-byte array) is refused before it is assembled, and a FAB
/// whose pyproject.toml inflates past the 1 MiB a node reads is not read; each run gets an
/// error reply saying why, and the node, still running, then trains a stock FedAvg run.
#[test]
fn a_crafted_object_tree_and_a_fab_bomb_are_refused_with_the_node_still_running() {
    let Some(venv) = flwr_venv() else { return };
    let t = CliTest::new();
    let prep = prep(&t);
    let stock = stock_app(&t, &prep);
    let fixture = repo().join("cli-tests/fixtures/hostile_app");
    let hostile = |name: &str, padding: usize| {
        let app = t.path(name);
        std::fs::create_dir_all(&app).unwrap();
        for f in ["pyproject.toml", "hostile_server.py"] {
            std::fs::copy(fixture.join(f), app.join(f)).unwrap();
        }
        if padding > 0 {
            // A run-config value (flwr rewrites pyproject.toml into the FAB without comments).
            let mut pyproject = std::fs::OpenOptions::new()
                .append(true)
                .open(app.join("pyproject.toml"))
                .unwrap();
            writeln!(pyproject, "padding = \"{}\"", "x".repeat(padding)).unwrap();
        }
        app
    };
    let chunks_app = hostile("hostile-chunks", 0);
    // 3 MiB of pyproject.toml, deflated in the FAB to a few KiB.
    let bomb_app = hostile("hostile-bomb", 3 << 20);
    let superlink = Superlink::start(&t, &venv);
    let (node, reader) =
        active_node_with(&prep, None, &superlink.address(), &["--insecure", "--json"]);
    let reply = |app: &Path, name: &str, attack: &str| -> Value {
        let out = t.path(name);
        let config = format!("out=\"{}\" attack=\"{attack}\"", out.display());
        submit_run(&superlink, app, &config);
        let deadline = Instant::now() + Duration::from_secs(240);
        while !out.join("reply.json").is_file() {
            assert!(Instant::now() < deadline, "no reply to the {name} run");
            std::thread::sleep(Duration::from_millis(500));
        }
        read_json(&out.join("reply.json"))
    };
    let chunks = reply(&chunks_app, "chunks-out", "chunks");
    let why = chunks[0]["error"]
        .as_str()
        .unwrap_or_else(|| panic!("{chunks}"));
    // (The cap allows the .npy header's room beside the 16 bytes of data.)
    assert!(
        why.contains("its chunks hold more than the")
            && why.contains("bytes a float32 array of shape [4] can take"),
        "{why}"
    );
    let bomb = reply(&bomb_app, "bomb-out", "plain");
    let why = bomb[0]["error"]
        .as_str()
        .unwrap_or_else(|| panic!("{bomb}"));
    assert!(
        why.contains("pyproject.toml is larger than 1048576 bytes"),
        "{why}"
    );
    let out = t.path("stock-out");
    submit_stock_run(&superlink, &t, &stock, &out, "min-nodes=1");
    wait_for_round(&out, &t.path("superlink.log"));
    // SAFETY: kill(2) of the node this test started.
    unsafe { libc::kill(node.id() as i32, libc::SIGTERM) };
    let done = node.wait_with_output().unwrap();
    let err = reader.join().unwrap();
    // The two refused messages count as failed answers: exit 1, the node's own check.
    assert_eq!(done.status.code(), Some(1), "{err}");
    let summary: Value = serde_json::from_slice(&done.stdout).unwrap();
    let messages = summary["messages"].as_array().unwrap();
    assert_eq!(messages.len(), 3, "{err}");
    assert!(messages[2]["report"].is_object(), "{err}");
}

/// A stock FedAvg ServerApp (`cli-tests/fixtures/stock_fedavg_app`: Flower's own strategy,
/// none of falltool's run-config keys, `lr` in its train config) drives a native fl-client
/// (SA01) and a Python SuperNode with falltool's ClientApp (SE06): both train with the
/// paper's settings and the stock `lr`, and the global weights are FedAvg of the updates
/// fl-train-local computes for them.
#[test]
fn a_stock_fedavg_serverapp_drives_native_and_python_nodes() {
    let Some(venv) = flwr_venv() else { return };
    let t = CliTest::new();
    let prep = prep(&t);
    let app = stock_app(&t, &prep);
    let superlink = Superlink::start(&t, &venv);
    let address = superlink.address();
    let (native, reader) = active_node_with(
        &prep,
        None,
        &address,
        &["--insecure", "--exit-when-run-finished", "--json"],
    );
    let python_port = TcpListener::bind("127.0.0.1:0")
        .unwrap()
        .local_addr()
        .unwrap()
        .port();
    let log = std::fs::File::create(t.path("supernode-SE06.log")).unwrap();
    let node_config = format!(
        "data=\"{}\" subject=\"SE06\" falltool=\"{}\"",
        prep.display(),
        crate::flower::falltool_bin().display()
    );
    let mut python = superlink.flower("flower-supernode", Some(300));
    let mut python = python
        .args(["--insecure", "--superlink", &address, "--host", "127.0.0.1"])
        .args([
            "--port",
            &python_port.to_string(),
            "--node-config",
            &node_config,
        ])
        .stdout(Stdio::from(log.try_clone().unwrap()))
        .stderr(Stdio::from(log))
        .spawn()
        .unwrap();
    let out = t.path("stock-out");
    submit_stock_run(&superlink, &t, &app, &out, "");
    wait_for_round(&out, &t.path("supernode-SE06.log"));
    // The native node leaves with the finished run and answered cleanly.
    let summary = native.wait_with_output().unwrap();
    let err = reader.join().unwrap();
    assert_eq!(summary.status.code(), Some(0), "{err}");
    let _ = python.kill();
    let _ = python.wait();
    let (arch, updates) =
        crate::flower::recomputed_updates(&t, &prep, &out, 1, &["--learning-rate", "0.0005"]);
    let global =
        falltool::fl::model::autoencoder_from_npy_dir(&arch, &out.join("rounds/001")).unwrap();
    crate::flower::assert_flower_fedavg(&global, &updates);
}
