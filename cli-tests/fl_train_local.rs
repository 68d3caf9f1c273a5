//! `falltool fl-train-local`: one client's local step, bit for bit fl-sim's, on the real
//! two-subject SisFall subset (one L subject, one D_train client).

use std::path::Path;

use crate::common::{CliTest, assert_success, prep_subset, read_json};

fn prep(t: &CliTest) -> std::path::PathBuf {
    prep_subset(t, "paper", "prep")
}

/// One local round of `client` from `global`, into `out` (plus `extra` flags).
fn round(
    t: &CliTest,
    prep: &Path,
    client: &str,
    global: &str,
    round: &str,
    out: &str,
    extra: &[&str],
) {
    let mut args = vec![
        "--subject",
        client,
        "--global",
        global,
        "--round",
        round,
        "--out",
        out,
    ];
    args.extend_from_slice(extra);
    assert_success(&local(t, prep, &args));
}

fn local(t: &CliTest, prep: &Path, args: &[&str]) -> std::process::Output {
    t.cmd()
        .args(["fl-train-local", "--quiet", "--data"])
        .arg(prep)
        .args(args)
        .output()
        .unwrap()
}

#[test]
fn two_local_rounds_give_fl_sims_global_weights_bit_for_bit() {
    let t = CliTest::new();
    let prep = prep(&t);
    let o = t
        .cmd()
        .args(["fl-sim", "--quiet", "--data"])
        .arg(&prep)
        .args(["--out", "sim", "--rounds", "2", "--classifier-epochs", "0"])
        .output()
        .unwrap();
    assert_success(&o);
    let client = read_json(&t.path("sim/metrics.json"))["clients"][0]["subject"]
        .as_str()
        .unwrap()
        .to_string();

    assert_success(&local(&t, &prep, &["--init", "--out", "r0"]));
    round(
        &t,
        &prep,
        &client,
        "r0/autoencoder.safetensors",
        "1",
        "r1",
        &[],
    );
    round(
        &t,
        &prep,
        &client,
        "r1/autoencoder.safetensors",
        "2",
        "r2",
        &[],
    );
    // One client: FedAvg of its update is the update itself, exactly.
    assert_eq!(
        std::fs::read(t.path("r2/autoencoder.safetensors")).unwrap(),
        std::fs::read(t.path("sim/model/autoencoder.safetensors")).unwrap(),
        "two fl-train-local rounds differ from fl-sim's two rounds"
    );
    let u = read_json(&t.path("r2/update.json"));
    assert_eq!(u["subject"], client.as_str());
    assert_eq!(u["round"], 2);
    let m = read_json(&t.path("sim/metrics.json"));
    assert_eq!(u["num_examples"], m["clients"][0]["windows"]);
    let sim_loss = m["rounds"][1]["mean_client_loss"].as_f64().unwrap();
    assert_eq!(u["train_loss"].as_f64().unwrap(), sim_loss);
    // The same round from the .npy arrays a Flower ClientApp would write gives the same bits.
    assert_success(&local(&t, &prep, &["--init", "--npy", "--out", "r0npy"]));
    let arrays = t.path("r0npy/arrays");
    assert_eq!(std::fs::read_dir(&arrays).unwrap().count(), 11);
    round(
        &t,
        &prep,
        &client,
        arrays.to_str().unwrap(),
        "1",
        "r1npy",
        &["--npy"],
    );
    assert_eq!(
        std::fs::read(t.path("r1npy/autoencoder.safetensors")).unwrap(),
        std::fs::read(t.path("r1/autoencoder.safetensors")).unwrap()
    );
    // A .npy header for a [256, 6] little-endian float32 array (numpy 2.4.6 loads these files).
    let npy = std::fs::read(t.path("r1npy/arrays/lstm0.w_ih.npy")).unwrap();
    let header = String::from_utf8_lossy(&npy[..128]);
    assert!(npy.starts_with(b"\x93NUMPY"), "{header}");
    assert!(
        header.contains("'descr': '<f4'") && header.contains("'shape': (256, 6"),
        "{header}"
    );
    assert_eq!(npy.len(), 128 + 256 * 6 * 4);
    // Round 1 from the same weights with another round number draws other batches.
    round(
        &t,
        &prep,
        &client,
        "r1/autoencoder.safetensors",
        "3",
        "r3",
        &[],
    );
    assert_ne!(
        std::fs::read(t.path("r3/autoencoder.safetensors")).unwrap(),
        std::fs::read(t.path("r2/autoencoder.safetensors")).unwrap()
    );
}

/// Runs fl-train-local with `args`, expecting exit 2, a message containing `needle` and no
/// output folder `out`.
fn fails(t: &CliTest, prep: &Path, args: &[&str], out: &str, needle: &str) {
    let mut all = args.to_vec();
    all.extend(["--out", out]);
    let o = local(t, prep, &all);
    assert_eq!(o.status.code(), Some(2), "{args:?}");
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains(needle), "{args:?}: {err}");
    assert!(!t.path(out).exists());
}

#[test]
fn a_wrong_subject_or_architecture_is_a_clear_error() {
    let t = CliTest::new();
    let prep = prep(&t);
    assert_success(&local(&t, &prep, &["--init", "--out", "r0"]));
    let safetensors = ["--global", "r0/autoencoder.safetensors"];
    let args = [&["--subject", "SA99"][..], &safetensors].concat();
    fails(&t, &prep, &args, "x", "SA99 is not a client of");
    fails(&t, &prep, &args, "x", "clients: SE06");
    // SE06 is the subset's one D_train client (SA01 is L).
    let args = [
        &["--subject", "SE06", "--lstm-units", "32"][..],
        &safetensors,
    ]
    .concat();
    let needle = "tensor lstm0.w_ih has shape [256, 6], expected [128, 6]";
    fails(&t, &prep, &args, "y", needle);
    // A .npy folder with a tensor missing names it.
    assert_success(&local(&t, &prep, &["--init", "--npy", "--out", "r0npy"]));
    std::fs::remove_file(t.path("r0npy/arrays/dense.b.npy")).unwrap();
    let arrays = t.path("r0npy/arrays");
    let args = ["--subject", "SE06", "--global", arrays.to_str().unwrap()];
    fails(&t, &prep, &args, "z", "dense.b.npy: tensor dense.b");
    // Evaluating takes no training flags that would be ignored.
    let args = [
        &["--subject", "SE06", "--evaluate", "--proximal-mu", "0.1"][..],
        &safetensors,
    ];
    fails(&t, &prep, &args.concat(), "e", "cannot be used with");
}

#[test]
fn evaluate_measures_the_global_weights_on_the_clients_windows() {
    use falltool::fl::sim::{AutoencoderWindows, Plan};
    use falltool::fl::{PrepFolder, model, train};

    let t = CliTest::new();
    let prep = prep(&t);
    assert_success(&local(&t, &prep, &["--init", "--out", "r0"]));
    let trained = ["--local-epochs", "3"];
    round(
        &t,
        &prep,
        "SE06",
        "r0/autoencoder.safetensors",
        "1",
        "r1",
        &trained,
    );
    for (weights, out) in [("r0", "e0"), ("r1", "e1")] {
        let global = format!("{weights}/autoencoder.safetensors");
        let args = [
            "--subject",
            "SE06",
            "--global",
            &global,
            "--evaluate",
            "--out",
            out,
        ];
        assert_success(&local(&t, &prep, &args));
    }
    let (e0, e1) = (
        read_json(&t.path("e0/evaluation.json")),
        read_json(&t.path("e1/evaluation.json")),
    );
    let update = read_json(&t.path("r1/update.json"));
    assert_eq!(e0["num_examples"], update["num_examples"]);
    assert_eq!(e0["subject"], "SE06");
    let (before, after) = (
        e0["reconstruction_mse"].as_f64().unwrap(),
        e1["reconstruction_mse"].as_f64().unwrap(),
    );
    assert!(
        after < before,
        "three local epochs did not lower the MSE: {before} -> {after}"
    );
    assert!(!t.path("e0/autoencoder.safetensors").exists());

    // The client's ADL windows of D_train, without dropout: the library's measure exactly.
    let data = PrepFolder::read(&prep).unwrap();
    let plan = Plan::new(&data.set, &data.d_train_subjects, AutoencoderWindows::Adl);
    let arch: falltool::fl::Architecture =
        serde_json::from_value(e0["architecture"].clone()).unwrap();
    let weights = model::autoencoder_from_path(&arch, &t.path("r0/autoencoder.safetensors"));
    let windows = &plan
        .clients
        .iter()
        .find(|c| c.subject == "SE06")
        .unwrap()
        .windows;
    let mse = train::reconstruction_mse(&arch, &weights.unwrap(), &data.set, windows).unwrap();
    assert_eq!(mse, before);
}
