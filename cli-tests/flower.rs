//! The Flower App (`flower/`) on a real Flower federation: `flower/loopback.sh` starts a
//! SuperLink and one SuperNode per client on 127.0.0.1, Flower's stock FedAvg runs the rounds,
//! and each client's step is `falltool fl-train-local`. The SisFall subset is prepared with a
//! window-level split so that both of its subjects are D_train clients.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};
use std::time::{Duration, Instant};

use falltool::fl::model::autoencoder_from_npy_dir;
use falltool::fl::train::fedavg;
use falltool::fl::{Architecture, Params};
use serde_json::Value;

use crate::common::{
    CliTest, assert_success, fall_model, onnxruntime_library, read_json, repo, require, shared,
};

/// The venv `.ci/setup` installs flwr 1.42.0 into (`FALLTOOL_FLWR_VENV` overrides it).
pub(crate) fn flwr_venv() -> Option<PathBuf> {
    let venv = std::env::var_os("FALLTOOL_FLWR_VENV")
        .filter(|v| !v.is_empty())
        .map_or_else(|| PathBuf::from("/var/tmp/venv-flwr"), PathBuf::from);
    let found = Some(venv.clone()).filter(|v| v.join("bin/flower-superlink").is_file());
    require(
        found,
        &format!("Flower 1.42.0 in {} (run .ci/setup)", venv.display()),
    )
}

pub(crate) fn falltool_bin() -> PathBuf {
    assert_cmd::cargo::cargo_bin("falltool")
}

/// The subset, window-level split: SA01 and SE06 are both FL clients.
pub(crate) fn prep(t: &CliTest) -> PathBuf {
    let o = t
        .cmd()
        .args(["sisfall-prep", "--quiet", "--split", "windows", "--input"])
        .arg(shared("data/sisfall/subset"))
        .args(["--out", "prep"])
        .output()
        .unwrap();
    assert_success(&o);
    t.path("prep")
}

/// `flower/loopback.sh` for `rounds` rounds into `out`, in a clean environment.
pub(crate) fn loopback(t: &CliTest, venv: &Path, prep: &Path, out: &str, rounds: usize) -> Command {
    let mut cmd = Command::new(repo().join("flower/loopback.sh"));
    cmd.env_clear()
        .env("PATH", "/usr/local/bin:/usr/bin:/bin")
        .env("HOME", t.path(""))
        .env("TMPDIR", t.path(""))
        .current_dir(t.path(""))
        .arg("--prep")
        .arg(prep)
        .args([
            "--out",
            out,
            "--rounds",
            &rounds.to_string(),
            "--timeout",
            "900",
        ])
        .arg("--falltool")
        .arg(falltool_bin())
        .arg("--flwr-venv")
        .arg(venv);
    cmd
}

/// What a script's failure should show: its stderr and the federation's logs.
pub(crate) fn explain(out: &Output, logs: &Path) -> String {
    let mut text = String::from_utf8_lossy(&out.stderr).into_owned();
    for entry in std::fs::read_dir(logs).into_iter().flatten().flatten() {
        let log = std::fs::read_to_string(entry.path()).unwrap_or_default();
        let tail: Vec<&str> = log.lines().rev().take(40).collect();
        text += &format!("\n== {}\n", entry.path().display());
        text += &tail.into_iter().rev().collect::<Vec<_>>().join("\n");
    }
    text
}

/// One client's step with fl-train-local, from `global` (a folder of .npy), into `out`.
fn client_step(t: &CliTest, prep: &Path, subject: &str, global: &Path, round: usize, out: &str) {
    client_step_with(t, prep, subject, global, round, out, &[]);
}

fn client_step_with(
    t: &CliTest,
    prep: &Path,
    subject: &str,
    global: &Path,
    round: usize,
    out: &str,
    extra: &[&str],
) {
    let o = t
        .cmd()
        .args(["fl-train-local", "--quiet", "--npy", "--data"])
        .arg(prep)
        .args(["--subject", subject, "--round", &round.to_string()])
        .arg("--global")
        .arg(global)
        .args(["--out", out])
        .args(extra)
        .output()
        .unwrap();
    assert_success(&o);
}

/// The clients' updates of `round` from Flower's previous global weights, recomputed.
pub(crate) fn recomputed_updates(
    t: &CliTest,
    prep: &Path,
    flower: &Path,
    round: usize,
    extra: &[&str],
) -> (Architecture, Vec<(Params, usize)>) {
    let previous = flower.join(format!("rounds/{:03}", round - 1));
    let mut updates = Vec::new();
    let mut arch = None;
    for subject in ["SA01", "SE06"] {
        let dir = format!("u{round}-{subject}{}", extra.concat());
        client_step_with(t, prep, subject, &previous, round, &dir, extra);
        let update = read_json(&t.path(&dir).join("update.json"));
        let a = arch.get_or_insert_with(|| architecture(&update));
        let weights = autoencoder_from_npy_dir(a, &t.path(&dir).join("arrays")).unwrap();
        updates.push((weights, update["num_examples"].as_u64().unwrap() as usize));
    }
    (arch.unwrap(), updates)
}

fn architecture(update: &Value) -> Architecture {
    serde_json::from_value(update["architecture"].clone()).unwrap()
}

/// Flower's global weights against fl-sim's FedAvg (`fedavg`, f64 sums) of the same client
/// updates, per element within 2·ε_f32·Σ wᵢ|xᵢ|; and bit for bit against Flower's own float32
/// arithmetic, Σ xᵢ·f32(nᵢ/N) added in reply order (some order of the clients).
pub(crate) fn assert_flower_fedavg(global: &Params, updates: &[(Params, usize)]) {
    let total: usize = updates.iter().map(|(_, n)| n).sum();
    let weights: Vec<f64> = updates
        .iter()
        .map(|&(_, n)| n as f64 / total as f64)
        .collect();
    let ours = fedavg(updates).unwrap();
    let orders: [Vec<usize>; 2] = [vec![0, 1], vec![1, 0]];
    let mut emulated_exactly = [true, true];
    for (k, name) in global.names.iter().enumerate() {
        for (j, &g) in global.values[k].iter().enumerate() {
            let scale: f64 = (updates.iter().zip(&weights))
                .map(|((p, _), w)| w * f64::from(p.values[k][j]).abs())
                .sum();
            let bound = 2.0 * f64::from(f32::EPSILON) * scale;
            let diff = (f64::from(g) - f64::from(ours.values[k][j])).abs();
            assert!(
                diff <= bound,
                "{name}[{j}]: Flower {g}, fl-sim's FedAvg {}, |Δ| {diff} > {bound}",
                ours.values[k][j]
            );
            for (order, exact) in orders.iter().zip(&mut emulated_exactly) {
                let mut acc = 0f32;
                for (i, &c) in order.iter().enumerate() {
                    let term = updates[c].0.values[k][j] * weights[c] as f32;
                    acc = if i == 0 { term } else { acc + term };
                }
                *exact &= acc.to_bits() == g.to_bits();
            }
        }
    }
    assert!(
        emulated_exactly.contains(&true),
        "Flower's global weights are not Σ xᵢ·f32(nᵢ/N) in either reply order"
    );
}

/// A 2-client federation's `rounds` rounds in `t`'s `fed/flower`: both clients answered each
/// round, and the global weights after each are fl-sim's FedAvg of the clients' updates
/// recomputed with fl-train-local from the weights Flower sent (see [`assert_flower_fedavg`]).
/// Returns history.json.
pub(crate) fn assert_fedavg_rounds(t: &CliTest, prep: &Path, rounds: usize) -> Value {
    let flower = t.path("fed/flower");
    let history = read_json(&flower.join("history.json"));
    let entries = history.as_array().unwrap();
    assert_eq!(entries.len(), rounds);
    for round in 1..=rounds {
        let entry = &entries[round - 1];
        assert_eq!(entry["round"], round);
        let clients = entry["train"]["clients"].as_array().unwrap();
        let subjects: Vec<&str> = (clients.iter())
            .map(|c| c["subject"].as_str().unwrap())
            .collect();
        assert_eq!(subjects, ["SA01", "SE06"], "round {round}");
        assert_eq!(entry["train"]["failed"], Value::Array(vec![]));
        let mse = entry["evaluate_metrics"]["reconstruction-mse"]
            .as_f64()
            .unwrap();
        assert!(mse.is_finite() && mse > 0.0, "round {round}: {mse}");
        // The same clients, the same seed and round, from the global weights Flower sent.
        let (arch, updates) = recomputed_updates(t, prep, &flower, round, &[]);
        for (client, (_, n)) in clients.iter().zip(&updates) {
            assert_eq!(client["num-examples"], *n);
        }
        let global = autoencoder_from_npy_dir(&arch, &flower.join(format!("rounds/{round:03}")));
        assert_flower_fedavg(&global.unwrap(), &updates);
    }
    history
}

#[test]
fn a_flower_federation_of_falltool_clients_computes_fl_sims_fedavg_and_yields_a_detector() {
    let Some(venv) = flwr_venv() else { return };
    let t = CliTest::new();
    let prep = prep(&t);
    let out = loopback(&t, &venv, &prep, "fed", 2).output().unwrap();
    assert!(
        out.status.success(),
        "{}",
        explain(&out, &t.path("fed/logs"))
    );

    let flower = t.path("fed/flower");
    let run = read_json(&flower.join("run.json"));
    assert_eq!(run["flwr_version"], "1.42.0");
    assert_eq!(run["strategy"], "FedAvg");
    assert_eq!(run["nodes_connected"].as_array().unwrap().len(), 2);
    // Round 0 is the initial weights, byte for byte.
    for entry in std::fs::read_dir(t.path("fed/init/arrays")).unwrap() {
        let path = entry.unwrap().path();
        let saved = flower.join("rounds/000").join(path.file_name().unwrap());
        let (a, b) = (std::fs::read(&path).unwrap(), std::fs::read(saved).unwrap());
        let (a, b) = (npy_values(&a), npy_values(&b));
        assert_eq!(a, b, "{}", path.display());
    }

    assert_fedavg_rounds(&t, &prep, 2);
    let last = std::fs::read(flower.join("global/dense.w.npy")).unwrap();
    assert_eq!(
        last,
        std::fs::read(flower.join("rounds/002/dense.w.npy")).unwrap()
    );

    // The classifier step: fl-sim on the federated autoencoder, a model pipeline-run loads.
    let detector = t.path("fed/detector");
    let config = read_json(&detector.join("model/config.json"));
    assert_eq!(config["mode"], "fl");
    let manifest = read_json(&detector.join("manifest.json"));
    let inputs = manifest["inputs"].to_string();
    assert!(inputs.contains("fed/flower/global/dense.w.npy"), "{inputs}");
    let Some(vision) = fall_model() else { return };
    let localizer = t.path("L");
    let o = t
        .cmd()
        .arg("train-localizer")
        .arg("--fingerprint")
        .arg(repo().join("sample-data/calib2021/calibration_df.csv"))
        .args(["--x-col", "x", "--y-col", "y", "--rssi-cols", "rssi_*"])
        .args(["--models", "random-forest", "--out", "L", "-q"])
        .output()
        .unwrap();
    assert_success(&o);
    let mut cmd = t.cmd();
    if let Some(lib) = onnxruntime_library() {
        cmd.env("ORT_DYLIB_PATH", lib);
    }
    let o = cmd
        .arg("pipeline-run")
        .arg("--scenario")
        .arg(repo().join("sample-data/pipeline/scenarios"))
        .arg("--shared")
        .arg(shared(""))
        .arg("--detector")
        .arg(detector.join("model"))
        .arg("--localizer")
        .arg(&localizer)
        .arg("--vision-model")
        .arg(vision)
        .args(["--out", "P", "-q", "--json"])
        .output()
        .unwrap();
    assert_success(&o);
    let report: Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(report["summary"]["scenarios"], 4);
}

fn npy_values(bytes: &[u8]) -> Vec<u32> {
    let npy = npyz::NpyFile::new(bytes).unwrap();
    npy.into_vec::<f32>()
        .unwrap()
        .into_iter()
        .map(f32::to_bits)
        .collect()
}

/// The pid of a running `falltool fl-train-local` on `prep` training `subject` in `round` (not
/// evaluating), found in /proc. Matching `prep`, this test's own folder, leaves alone the
/// fl-train-local processes of tests running beside it.
fn training_process(prep: &Path, subject: &str, round: usize) -> Option<i32> {
    let want = [
        "fl-train-local".to_string(),
        format!("--data\0{}\0", prep.display()),
        format!("--subject\0{subject}\0"),
        format!("--round\0{round}\0"),
    ];
    for entry in std::fs::read_dir("/proc").ok()?.flatten() {
        let Ok(pid) = entry.file_name().to_string_lossy().parse::<i32>() else {
            continue;
        };
        let Ok(cmdline) = std::fs::read(entry.path().join("cmdline")) else {
            continue;
        };
        let cmdline = String::from_utf8_lossy(&cmdline);
        if want.iter().all(|w| cmdline.contains(w.as_str())) && !cmdline.contains("--evaluate") {
            return Some(pid);
        }
    }
    None
}

#[test]
fn a_client_killed_mid_round_fails_that_round_and_flower_averages_the_others() {
    let Some(venv) = flwr_venv() else { return };
    let t = CliTest::new();
    let prep = prep(&t);
    let mut cmd = loopback(&t, &venv, &prep, "fed", 2);
    let mut script = cmd
        .arg("--no-classifier")
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    let deadline = Instant::now() + Duration::from_secs(300);
    let victim = loop {
        if let Some(pid) = training_process(&prep, "SE06", 1) {
            break pid;
        }
        if Instant::now() > deadline || script.try_wait().unwrap().is_some() {
            let _ = script.kill();
            panic!("SE06 never started training round 1");
        }
        std::thread::sleep(Duration::from_millis(10));
    };
    let killed = Command::new("kill")
        .args(["-KILL", &victim.to_string()])
        .status();
    assert!(killed.unwrap().success());
    let out = script.wait_with_output().unwrap();
    assert!(
        out.status.success(),
        "{}",
        explain(&out, &t.path("fed/logs"))
    );

    let flower = t.path("fed/flower");
    let history = read_json(&flower.join("history.json"));
    let first = &history[0]["train"];
    let failed = first["failed"].as_array().unwrap();
    assert_eq!(failed.len(), 1, "{first}");
    let reason = failed[0]["reason"].as_str().unwrap();
    assert!(reason.contains("killed by signal 9"), "{reason}");
    let survivors: Vec<&Value> = first["clients"].as_array().unwrap().iter().collect();
    assert_eq!(survivors.len(), 1);
    assert_eq!(survivors[0]["subject"], "SA01");
    // Round 2: the SuperNode is still there, so both train again.
    assert_eq!(history[1]["train"]["clients"].as_array().unwrap().len(), 2);
    assert_eq!(history[1]["train"]["failed"], Value::Array(vec![]));

    // FedAvg of one update is that update: round 1's global weights are SA01's, bit for bit.
    client_step(&t, &prep, "SA01", &flower.join("rounds/000"), 1, "sa01");
    for entry in std::fs::read_dir(t.path("sa01/arrays")).unwrap() {
        let path = entry.unwrap().path();
        let global = flower.join("rounds/001").join(path.file_name().unwrap());
        assert_eq!(
            npy_values(&std::fs::read(&path).unwrap()),
            npy_values(&std::fs::read(global).unwrap()),
            "{}",
            path.display()
        );
    }
}

#[test]
fn fedprox_sends_its_mu_to_falltools_proximal_term() {
    let Some(venv) = flwr_venv() else { return };
    let t = CliTest::new();
    let prep = prep(&t);
    let mut cmd = loopback(&t, &venv, &prep, "fed", 1);
    let config = "proximal-mu=0.5 local-epochs=2";
    let out = cmd
        .args([
            "--strategy",
            "fedprox",
            "--run-config",
            config,
            "--no-classifier",
        ])
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        explain(&out, &t.path("fed/logs"))
    );
    let flower = t.path("fed/flower");
    assert_eq!(read_json(&flower.join("run.json"))["strategy"], "FedProx");
    let extra = ["--proximal-mu", "0.5", "--local-epochs", "2"];
    let (arch, updates) = recomputed_updates(&t, &prep, &flower, 1, &extra);
    let global = autoencoder_from_npy_dir(&arch, &flower.join("rounds/001")).unwrap();
    assert_flower_fedavg(&global, &updates);
    // Without the term the clients would have sent other weights.
    let (_, plain) = recomputed_updates(&t, &prep, &flower, 1, &["--local-epochs", "2"]);
    assert_ne!(plain[0].0.values, updates[0].0.values);
}
