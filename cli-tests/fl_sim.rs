//! `falltool fl-sim` end to end on small synthetic sisfall-prep folders (the contract format,
//! written here so the tests do not depend on SisFall).

use std::path::{Path, PathBuf};

use polars::prelude::*;

use crate::common::{CliTest, read_json};

const WINDOW: usize = 40;

/// One synthetic subject: (name, age group, split).
type Subject = (&'static str, &'static str, &'static str);

const SUBJECTS: &[Subject] = &[
    ("SA01", "young", "labeled"),
    ("SE01", "elderly", "labeled"),
    ("SA02", "young", "d_train"),
    ("SA03", "young", "d_train"),
    ("SE02", "elderly", "d_train"),
    ("SA04", "young", "d_test"),
    ("SE03", "elderly", "d_test"),
];

/// A smooth ADL-like window (slow sinusoids) or a fall-like one (a sharp peak), in [0, 1].
fn synthetic_window(fall: bool, k: usize) -> Vec<f32> {
    let mut w = Vec::with_capacity(WINDOW * 6);
    for t in 0..WINDOW {
        for c in 0..6 {
            let phase = (k * 7 + c * 3) as f32 * 0.1;
            let base = 0.5 + 0.1 * ((t as f32) * 0.2 + phase).sin();
            let v = if fall {
                let d = (t as f32 - 20.0) / 3.0;
                base + 0.4 * (-d * d).exp() * if c % 2 == 0 { 1.0 } else { -1.0 }
            } else {
                base
            };
            w.push(v.clamp(0.0, 1.0));
        }
    }
    w
}

struct Folder {
    subjects: Vec<Subject>,
    /// ADL and fall trials per subject; windows per trial.
    adl_trials: usize,
    fall_trials: usize,
    windows_per_trial: usize,
    window: usize,
    drop_column: Option<&'static str>,
    /// Subjects listed in trials.csv but with no windows.
    empty_subjects: Vec<Subject>,
    /// Subjects whose ADL windows are left out (fall windows only).
    no_adl: Vec<&'static str>,
}

impl Default for Folder {
    fn default() -> Self {
        Self {
            subjects: SUBJECTS.to_vec(),
            adl_trials: 3,
            fall_trials: 2,
            windows_per_trial: 8,
            window: WINDOW,
            drop_column: None,
            empty_subjects: vec![],
            no_adl: vec![],
        }
    }
}

impl Folder {
    fn write(&self, dir: &Path) -> PathBuf {
        std::fs::create_dir_all(dir).unwrap();
        let (mut subject, mut age, mut activity, mut desc, mut trial) =
            (vec![], vec![], vec![], vec![], vec![]);
        let (mut start_row, mut label, mut split, mut windows) = (vec![], vec![], vec![], vec![]);
        let mut trials_csv = String::from(
            "subject,age_group,activity,trial,split,raw_rows,resampled_rows,duration_s,n_windows,kept_windows\n",
        );
        let mut k = 0;
        for &(s, a, sp) in self.subjects.iter().chain(&self.empty_subjects) {
            let empty = self.empty_subjects.iter().any(|e| e.0 == s);
            for (fall, n) in [(false, self.adl_trials), (true, self.fall_trials)] {
                for t in 0..n {
                    let act = if fall {
                        format!("F{:02}", t + 1)
                    } else {
                        format!("D{:02}", t + 1)
                    };
                    let rows = self.windows_per_trial * 10 + 30;
                    let skip = empty || (!fall && self.no_adl.contains(&s));
                    let kept = if skip { 0 } else { self.windows_per_trial };
                    trials_csv.push_str(&format!(
                        "{s},{a},{act},R01,{sp},{},{rows},{},{},{kept}\n",
                        rows * 10,
                        rows as f64 / 20.0,
                        self.windows_per_trial
                    ));
                    for w in 0..kept {
                        subject.push(s.to_string());
                        age.push(a.to_string());
                        activity.push(act.clone());
                        desc.push(if fall {
                            "fall".to_string()
                        } else {
                            "walking".to_string()
                        });
                        trial.push("R01".to_string());
                        start_row.push((w * 10) as u32);
                        label.push(u8::from(fall));
                        split.push(sp.to_string());
                        let mut v = synthetic_window(fall, k);
                        v.truncate(self.window * 6);
                        v.resize(self.window * 6, 0.5);
                        windows.push(Series::new("".into(), v));
                        k += 1;
                    }
                }
            }
        }
        let n = subject.len();
        let list = Series::new("window".into(), windows);
        let array = list
            .cast(&DataType::Array(
                Box::new(DataType::Float32),
                self.window * 6,
            ))
            .unwrap();
        let mut cols: Vec<Column> = vec![
            Column::new("subject".into(), subject),
            Column::new("age_group".into(), age),
            Column::new("activity".into(), activity),
            Column::new("description".into(), desc),
            Column::new("trial".into(), trial),
            Column::new("start_row".into(), start_row),
            Column::new("label".into(), label),
            Column::new("split".into(), split),
            array.into(),
        ];
        if let Some(d) = self.drop_column {
            cols.retain(|c| c.name().as_str() != d);
        }
        let mut df = DataFrame::new(n, cols).unwrap();
        let f = std::fs::File::create(dir.join("windows.parquet")).unwrap();
        ParquetWriter::new(f).finish(&mut df).unwrap();
        std::fs::write(dir.join("trials.csv"), trials_csv).unwrap();
        std::fs::write(
            dir.join("scaler.json"),
            r#"{"data_min":[-2,-2,-2,-500,-500,-500],"data_max":[2,2,2,500,500,500],"feature_range":[0,1],"fitted_on":["labeled","d_train","d_test"]}"#,
        )
        .unwrap();
        std::fs::write(
            dir.join("manifest.json"),
            r#"{"subcommand":"sisfall-prep","parameters":{"rate_hz":20,"resampling":"linear","ewm_span":5,"window":40,"step":10,"accel":"ADXL345"}}"#,
        )
        .unwrap();
        dir.to_path_buf()
    }
}

fn run_ok(t: &CliTest, data: &Path, out: &str, extra: &[&str]) -> std::process::Output {
    let mut cmd = t.cmd();
    cmd.args(["fl-sim", "--quiet", "--data"])
        .arg(data)
        .args(["--out", out])
        .args(extra);
    let o = cmd.output().unwrap();
    assert!(
        o.status.success(),
        "fl-sim failed: {}",
        String::from_utf8_lossy(&o.stderr)
    );
    o
}

#[test]
fn quick_run_writes_a_model_that_reproduces_its_metrics() {
    let t = CliTest::new();
    let data = Folder::default().write(&t.path("prep"));
    run_ok(
        &t,
        &data,
        "run",
        &["--quick", "--classifier-learning-rate", "1e-3"],
    );
    let m = read_json(&t.path("run/metrics.json"));
    assert_eq!(m["mode"], "fl");
    assert_eq!(m["rounds"].as_array().unwrap().len(), 2);
    assert_eq!(m["clients"].as_array().unwrap().len(), 3);
    assert_eq!(m["paper_percent"]["f1"], 99.58);
    // D = D_train ∪ D_test: 5 subjects × 5 trials × 8 windows.
    assert_eq!(m["d"]["window"]["windows"], 200);
    assert_eq!(m["d_test"]["window"]["windows"], 80);
    let groups: Vec<&str> = m["d"]["by_age_group"]
        .as_object()
        .unwrap()
        .keys()
        .map(|k| k.as_str())
        .collect();
    assert_eq!(groups, ["elderly", "young"]);
    assert_eq!(m["d"]["events"]["fall_trials"], 10);
    // ADL hours: 15 trials of 110 rows at 20 Hz.
    crate::common::approx(
        m["d"]["events"]["adl_hours"].as_f64().unwrap(),
        15.0 * 5.5 / 3600.0,
        1e-9,
    );
    let csv = std::fs::read_to_string(t.path("run/rounds.csv")).unwrap();
    assert!(csv.starts_with("round,clients_selected,clients_trained,mean_client_loss,global_val_loss,upload_bytes_per_client\n"));
    assert_eq!(csv.lines().count(), 3);

    let cfg = read_json(&t.path("run/model/config.json"));
    assert_eq!(cfg["preprocessing"]["window"], 40);
    assert_eq!(cfg["scaling"]["data_max"][3], 500.0);
    assert_eq!(
        cfg["architecture"]["encoder_units"],
        serde_json::json!([64, 32])
    );
    let manifest = read_json(&t.path("run/manifest.json"));
    assert_eq!(manifest["inputs"].as_array().unwrap().len(), 4);

    // The loader pipeline-run uses classifies D exactly as fl-sim's evaluation did.
    let det = falltool::fl::FallDetector::load(&t.path("run/model")).unwrap();
    let mut d_windows = Vec::new();
    let mut truth = Vec::new();
    let f = Folder::default();
    let mut k = 0;
    for &(_, _, sp) in &f.subjects {
        for (fall, n) in [(false, f.adl_trials), (true, f.fall_trials)] {
            for _ in 0..n * f.windows_per_trial {
                if sp != "labeled" {
                    d_windows.extend(synthetic_window(fall, k));
                    truth.push(u8::from(fall));
                }
                k += 1;
            }
        }
    }
    let pred = det.classify_scaled(&d_windows).unwrap();
    assert_eq!(pred.len(), 200);
    let mut conf = [[0u64; 2]; 2];
    for (p, t) in pred.iter().zip(&truth) {
        assert!((0.0..=1.0).contains(&p.fall_probability));
        conf[*t as usize][usize::from(p.is_fall)] += 1;
    }
    let expected: Vec<Vec<u64>> =
        serde_json::from_value(m["d"]["window"]["confusion"].clone()).unwrap();
    assert_eq!(
        conf.iter().map(|r| r.to_vec()).collect::<Vec<_>>(),
        expected
    );
}

#[test]
fn training_lowers_the_reconstruction_loss() {
    let t = CliTest::new();
    let data = Folder::default().write(&t.path("prep"));
    for mode in ["fl", "cl"] {
        let out = format!("{mode}-run");
        run_ok(
            &t,
            &data,
            &out,
            &[
                "--mode",
                mode,
                "--rounds",
                "4",
                "--epochs",
                "4",
                "--learning-rate",
                "3e-3",
                "--classifier-epochs",
                "1",
            ],
        );
        let m = read_json(&t.path(&format!("{out}/metrics.json")));
        let r = m["rounds"].as_array().unwrap();
        assert_eq!(r.len(), 4);
        let first = r[0]["global_val_loss"].as_f64().unwrap();
        let last = r[3]["global_val_loss"].as_f64().unwrap();
        assert!(last < first, "{mode}: validation loss {first} -> {last}");
        let l0 = r[0]["mean_client_loss"].as_f64().unwrap();
        let l3 = r[3]["mean_client_loss"].as_f64().unwrap();
        assert!(l3 < l0, "{mode}: training loss {l0} -> {l3}");
    }
}

#[test]
fn same_seed_gives_identical_outputs_and_another_seed_does_not() {
    let t = CliTest::new();
    let data = Folder::default().write(&t.path("prep"));
    let args = [
        "--quick",
        "--client-fraction",
        "0.7",
        "--dropout-rate",
        "0.2",
    ];
    run_ok(&t, &data, "a", &args);
    run_ok(&t, &data, "b", &[&args[..], &["--threads", "1"]].concat());
    run_ok(&t, &data, "c", &[&args[..], &["--seed", "7"]].concat());
    for f in [
        "metrics.json",
        "rounds.csv",
        "model/autoencoder.safetensors",
        "model/classifier.safetensors",
    ] {
        let a = std::fs::read(t.path(&format!("a/{f}"))).unwrap();
        let b = std::fs::read(t.path(&format!("b/{f}"))).unwrap();
        assert!(a == b, "{f} differs between two runs with one seed");
    }
    let a = std::fs::read(t.path("a/model/autoencoder.safetensors")).unwrap();
    let c = std::fs::read(t.path("c/model/autoencoder.safetensors")).unwrap();
    assert_ne!(a, c);
}

#[test]
fn clients_without_windows_are_excluded_and_none_left_is_an_error() {
    let t = CliTest::new();
    let data = Folder {
        empty_subjects: vec![("SA09", "young", "d_train")],
        no_adl: vec!["SE02"],
        ..Default::default()
    }
    .write(&t.path("prep"));
    let o = run_ok(&t, &data, "run", &["--quick"]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains("warning: client SA09"), "{err}");
    assert!(err.contains("warning: client SE02"), "{err}");
    let m = read_json(&t.path("run/metrics.json"));
    assert_eq!(m["excluded_clients"], serde_json::json!(["SA09", "SE02"]));
    assert_eq!(m["clients"].as_array().unwrap().len(), 2);
    assert!(m["rounds"][0]["clients_trained"] == 2);

    let none = Folder {
        no_adl: vec!["SA02", "SA03", "SE02"],
        ..Default::default()
    }
    .write(&t.path("prep-none"));
    let o = t
        .cmd()
        .args(["fl-sim", "--quick", "--data"])
        .arg(&none)
        .args(["--out", "none"])
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(2));
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains("no D_train subject has ADL windows"), "{err}");
    assert!(!t.path("none").exists());
}

#[test]
fn bad_input_exits_2_naming_the_file_and_column() {
    let t = CliTest::new();
    let missing = Folder {
        drop_column: Some("label"),
        ..Default::default()
    }
    .write(&t.path("p1"));
    let o = t
        .cmd()
        .args(["fl-sim", "--quick", "--data"])
        .arg(&missing)
        .args(["--out", "o1"])
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(2));
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        err.contains("windows.parquet") && err.contains("missing column \"label\""),
        "{err}"
    );

    let short = Folder {
        window: 39,
        ..Default::default()
    }
    .write(&t.path("p2"));
    let o = t
        .cmd()
        .args(["fl-sim", "--quick", "--data"])
        .arg(&short)
        .args(["--out", "o2"])
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(2));
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        err.contains("windows.parquet") && err.contains("column \"window\"") && err.contains("39"),
        "{err}"
    );

    std::fs::remove_file(t.path("p1/scaler.json")).unwrap();
    let o = t
        .cmd()
        .args(["fl-sim", "--quick", "--data"])
        .arg(t.path("p1"))
        .args(["--out", "o3"])
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("scaler.json is missing"));
    assert!(!t.path("o1").exists() && !t.path("o2").exists() && !t.path("o3").exists());
}

/// In cl mode the LSTM layers split each batch's rows over --threads: no output may change.
#[test]
fn cl_mode_outputs_do_not_depend_on_threads() {
    let t = CliTest::new();
    let data = Folder {
        windows_per_trial: 16,
        ..Default::default()
    }
    .write(&t.path("prep"));
    let args = ["--quick", "--mode", "cl", "--batch-size", "64"];
    run_ok(&t, &data, "one", &[&args[..], &["--threads", "1"]].concat());
    run_ok(
        &t,
        &data,
        "three",
        // At most the machine's CPUs (2 in CI): more are capped (see the next test).
        &[&args[..], &["--threads", "2"]].concat(),
    );
    for f in [
        "metrics.json",
        "rounds.csv",
        "model/autoencoder.safetensors",
        "model/classifier.safetensors",
    ] {
        let one = std::fs::read(t.path(&format!("one/{f}"))).unwrap();
        let three = std::fs::read(t.path(&format!("three/{f}"))).unwrap();
        assert!(one == three, "{f} differs between --threads 1 and 2");
    }
}

#[test]
fn a_thread_count_beyond_the_machine_is_capped_with_a_warning() {
    let t = CliTest::new();
    let data = Folder::default().write(&t.path("prep"));
    let o = run_ok(&t, &data, "many", &["--quick", "--threads", "100000"]);
    let cpus = std::thread::available_parallelism().unwrap().get();
    let err = String::from_utf8_lossy(&o.stderr);
    let expected = format!("--threads 100000 is more than the {cpus} CPUs");
    assert!(err.contains(&expected), "{err}");
    let manifest = read_json(&t.path("many/manifest.json"));
    assert_eq!(manifest["parameters"]["threads"], cpus);
    assert_eq!(read_json(&t.path("many/timing.json"))["threads"], cpus);
}
