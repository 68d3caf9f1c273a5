//! Conventions every subcommand shares: exit codes, error format, help.

use crate::common::CliTest;
use predicates::prelude::*;

#[test]
fn top_level_help_lists_subcommands_and_exit_codes() {
    let t = CliTest::new();
    t.cmd()
        .arg("--help")
        .assert()
        .success()
        .stdout(predicate::str::contains("combine-reliability"))
        .stdout(predicate::str::contains("Exit status"));
}

#[test]
fn unknown_flag_is_a_usage_error_with_status_2() {
    let t = CliTest::new();
    t.cmd()
        .args(["combine-reliability", "--no-such-flag"])
        .assert()
        .code(2)
        .stderr(predicate::str::contains("--no-such-flag"));
}

#[test]
fn errors_print_cause_chain() {
    let t = CliTest::new();
    t.write(
        "stages.toml",
        "[[stages]]\nrole = \"detector\"\nsensitivity = = 1\n",
    );
    t.cmd()
        .args(["combine-reliability", "--input", "stages.toml"])
        .assert()
        .code(2)
        .stderr(predicate::str::starts_with(
            "error: invalid stages file stages.toml",
        ))
        .stderr(predicate::str::contains("  caused by: "));
}

/// The subset prepared by sisfall-prep into `t`'s `prep`.
fn subset_prep(t: &CliTest) -> std::path::PathBuf {
    let o = t
        .cmd()
        .args(["sisfall-prep", "--quiet", "--split", "windows", "--input"])
        .arg(crate::common::shared("data/sisfall/subset"))
        .args(["--out", "prep"])
        .output()
        .unwrap();
    crate::common::assert_success(&o);
    t.path("prep")
}

/// What is in `t`'s folder, hidden entries included, sorted.
fn entries(t: &CliTest) -> Vec<String> {
    let mut names: Vec<String> = std::fs::read_dir(t.path(""))
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    names.sort();
    names
}

#[test]
fn ctrl_c_and_sigterm_remove_the_staging_folder_and_exit_130_or_143() {
    use std::time::{Duration, Instant};
    let t = CliTest::new();
    let prep = subset_prep(&t);
    for (signal, status) in [(libc::SIGINT, 130), (libc::SIGTERM, 143)] {
        let mut child = std::process::Command::new(assert_cmd::cargo::cargo_bin("falltool"))
            .current_dir(t.path(""))
            .args(["fl-sim", "--quiet", "--rounds", "200", "--data"])
            .arg(&prep)
            .args(["--out", "sim"])
            .spawn()
            .unwrap();
        // Interrupt it mid-run: once its staging folder exists.
        let deadline = Instant::now() + Duration::from_secs(60);
        while !entries(&t).iter().any(|e| e.starts_with(".sim.falltool-")) {
            assert!(
                Instant::now() < deadline,
                "no staging folder: {:?}",
                entries(&t)
            );
            assert!(
                child.try_wait().unwrap().is_none(),
                "fl-sim ended before it was interrupted"
            );
            std::thread::sleep(Duration::from_millis(20));
        }
        std::thread::sleep(Duration::from_millis(300));
        // SAFETY: kill(2) of the child this test started.
        unsafe { libc::kill(child.id() as i32, signal) };
        let exit = child.wait().unwrap();
        assert_eq!(exit.code(), Some(status), "signal {signal}");
        assert_eq!(entries(&t), ["prep"], "signal {signal} left litter");
    }
}

#[test]
fn force_never_replaces_a_folder_falltool_did_not_write_nor_one_holding_an_input() {
    let t = CliTest::new();
    let prep = subset_prep(&t);
    // Someone's folder: --force does not touch it.
    std::fs::create_dir(t.path("thesis")).unwrap();
    std::fs::write(t.path("thesis/thesis.tex"), "years of work").unwrap();
    let o = t
        .cmd()
        .args(["fl-train-local", "--init", "--force", "--data"])
        .arg(&prep)
        .args(["--out", "thesis"])
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(
        err.contains("thesis exists and is not a falltool output"),
        "{err}"
    );
    assert_eq!(
        std::fs::read_to_string(t.path("thesis/thesis.tex")).unwrap(),
        "years of work"
    );
    // --out equal to the input folder (falltool's own output): replacing it would delete the
    // input, so the run is refused and the input stays.
    let before = std::fs::read(prep.join("windows.parquet")).unwrap();
    let o = t
        .cmd()
        .args(["fl-train-local", "--init", "--force", "--data"])
        .arg(&prep)
        .arg("--out")
        .arg(&prep)
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(err.contains("holds the input"), "{err}");
    assert!(err.contains("windows.parquet"), "{err}");
    assert_eq!(std::fs::read(prep.join("windows.parquet")).unwrap(), before);
    assert_eq!(entries(&t), ["prep", "thesis"]);
}

#[test]
fn a_closed_stdout_ends_quietly_and_a_full_stderr_does_not_panic() {
    use std::process::{Command, Stdio};
    let bin = assert_cmd::cargo::cargo_bin("falltool");
    // The reader goes away before the summary is written (`| head -c 0`).
    let mut child = Command::new(&bin)
        .args(["combine-reliability", "--paper", "--json"])
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    drop(child.stdout.take());
    let out = child.wait_with_output().unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(0), "{err}");
    assert!(err.is_empty(), "{err}");
    // An error with nowhere to print it still exits 2 (a panic would be 101).
    let full = std::fs::OpenOptions::new()
        .write(true)
        .open("/dev/full")
        .unwrap();
    let t = CliTest::new();
    let status = Command::new(&bin)
        .current_dir(t.path(""))
        .args(["sisfall-prep", "--input", "no-such-folder", "--out", "p"])
        .stderr(Stdio::from(full))
        .status()
        .unwrap();
    assert_eq!(status.code(), Some(2));
}

/// Flags whose values have no meaning for what they set: each case exits 2 with an error that
/// names the flag, before anything is written.
#[test]
fn meaningless_flag_values_exit_2_naming_the_flag_and_write_nothing() {
    use crate::common::{repo, shared};
    let t = CliTest::new();
    let prep = subset_prep(&t);
    let prep = prep.to_str().unwrap();
    let calib = repo().join("sample-data/calib2021/calibration_df.csv");
    let calib = calib.to_str().unwrap();
    let fp = [
        "--fingerprint",
        calib,
        "--x-col",
        "x",
        "--y-col",
        "y",
        "--rssi-cols",
        "rssi_*",
    ];
    let localizer = |extra: &[&'static str]| -> Vec<String> {
        let mut v: Vec<String> = ["train-localizer", "--out", "o"].map(String::from).to_vec();
        v.extend(fp.iter().map(|s| s.to_string()));
        v.extend(extra.iter().map(|s| s.to_string()));
        v
    };
    let with = |base: &[&str], extra: &[&str]| -> Vec<String> {
        base.iter().chain(extra).map(|s| s.to_string()).collect()
    };
    let fl_sim = ["fl-sim", "--data", prep, "--out", "o"];
    let fl_local = ["fl-train-local", "--data", prep, "--init", "--out", "o"];
    let combine = ["combine-reliability", "--paper", "--out", "o"];
    let scenarios = repo().join("sample-data/pipeline/scenarios");
    let detector = repo().join("sample-data/pipeline/detector");
    let pipeline = [
        "pipeline-run",
        "--scenario",
        scenarios.to_str().unwrap(),
        "--detector",
        detector.to_str().unwrap(),
        "--localizer",
        "L",
        "--vision-model",
        "v.onnx",
        "--out",
        "o",
    ];
    let subset = shared("data/sisfall/subset");
    let sisfall = [
        "sisfall-prep",
        "--input",
        subset.to_str().unwrap(),
        "--out",
        "o",
    ];
    let cases: Vec<(Vec<String>, &str)> = vec![
        (
            with(&fl_sim, &["--learning-rate", "nan"]),
            "--learning-rate NaN",
        ),
        (
            with(&fl_sim, &["--learning-rate=-0.1"]),
            "--learning-rate -0.1",
        ),
        (
            with(&fl_sim, &["--classifier-learning-rate", "0"]),
            "--classifier-learning-rate 0",
        ),
        (
            with(&fl_sim, &["--rounds", "0"]),
            "--rounds must be at least 1",
        ),
        (
            with(&fl_sim, &["--epochs", "0"]),
            "--epochs must be at least 1",
        ),
        (
            with(&fl_sim, &["--local-epochs", "0"]),
            "--local-epochs must be at least 1",
        ),
        (
            with(&fl_sim, &["--client-fraction", "0"]),
            "--client-fraction 0",
        ),
        (with(&fl_sim, &["--dropout-rate", "1"]), "--dropout-rate 1"),
        (with(&fl_sim, &["--threshold", "1.5"]), "--threshold 1.5"),
        (
            with(&fl_local, &["--local-epochs", "0"]),
            "--local-epochs must be at least 1",
        ),
        (
            with(&fl_local, &["--learning-rate", "inf"]),
            "--learning-rate inf",
        ),
        (
            with(&fl_local, &["--batch-size", "0"]),
            "--batch-size must be at least 1",
        ),
        (localizer(&["--group-gap", "0"]), "--group-gap 0"),
        (localizer(&["--group-gap=-5"]), "--group-gap -5"),
        (
            localizer(&["--group-gap", "60 parsecs"]),
            "unknown unit 'parsecs'",
        ),
        // A nanosecond column read as seconds: a session per row (16 s and 1.2 GB before).
        (
            localizer(&["--time-col", "ts", "--group-gap", "60s"]),
            "is --time-unit s the time column's unit?",
        ),
        (
            localizer(&["--threads", "0"]),
            "'--threads <N>': must be at least 1",
        ),
        (localizer(&["--test-fraction", "1"]), "--test-fraction 1"),
        (
            localizer(&["--models", "mlp", "--mlp-batch", "0"]),
            "--mlp-batch must be",
        ),
        (
            localizer(&["--models", "mlp", "--mlp-epochs", "0"]),
            "--mlp-epochs must be",
        ),
        (
            localizer(&["--models", "mlp", "--mlp-hidden", "64,0"]),
            "--mlp-hidden \"64,0\"",
        ),
        (
            localizer(&["--models", "mlp", "--mlp-learning-rate", "0"]),
            "--mlp-learning-rate 0",
        ),
        (
            localizer(&["--min-samples-leaf", "0"]),
            "--min-samples-leaf must be",
        ),
        (localizer(&["--max-depth", "0"]), "--max-depth must be"),
        (
            localizer(&["--rf-max-features", "0"]),
            "--rf-max-features must be",
        ),
        (
            localizer(&["--gb-learning-rate", "nan"]),
            "--gb-learning-rate NaN",
        ),
        (
            localizer(&["--gb-max-depth", "0"]),
            "--gb-max-depth must be",
        ),
        (localizer(&["--gb-subsample", "1.5"]), "--gb-subsample 1.5"),
        (
            localizer(&["--gp-fit-subset", "0"]),
            "--gp-fit-subset must be",
        ),
        (
            localizer(&["--gp-max-train", "0"]),
            "--gp-max-train must be",
        ),
        (localizer(&["--rf-trees", "0"]), "--rf-trees and --gb-trees"),
        (
            with(&combine, &["--draws", "0"]),
            "--draws must be at least 1",
        ),
        (
            with(&combine, &["--max-false-alarms-per-day", "nan"]),
            "--max-false-alarms-per-day NaN",
        ),
        (
            with(&combine, &["--max-false-alarms-per-day=-1"]),
            "--max-false-alarms-per-day -1",
        ),
        (with(&combine, &["--min-recall", "1.5"]), "--min-recall"),
        (with(&sisfall, &["--rate", "0"]), "--rate 0"),
        (with(&sisfall, &["--window", "0"]), "--window and --step"),
        (
            with(&sisfall, &["--labeled-fraction", "1.5"]),
            "--labeled-fraction 1.5",
        ),
        (with(&sisfall, &["--ewm-alpha", "1.5"]), "--ewm-alpha"),
        (
            [
                "yolo-convert",
                "--input",
                "E",
                "--imgsz",
                "70000x70000",
                "--out",
                "o",
            ]
            .map(String::from)
            .to_vec(),
            "at most 8192 pixels a side",
        ),
        (
            [
                "eval-vision",
                "--data",
                "D/data.yaml",
                "--model",
                "m.onnx",
                "--runs",
                "0",
                "--out",
                "o",
            ]
            .map(String::from)
            .to_vec(),
            "--runs must be at least 1",
        ),
        (
            [
                "eval-vision",
                "--data",
                "D/data.yaml",
                "--model",
                "m.onnx",
                "--imgsz",
                "100000",
                "--out",
                "o",
            ]
            .map(String::from)
            .to_vec(),
            "--imgsz 100000 must be between 32 and 8192",
        ),
        (
            with(&pipeline, &["--confirm-frames", "0"]),
            "--confirm-frames must be at least 1",
        ),
        (
            with(&pipeline, &["--rssi-window-s", "0"]),
            "--rssi-window-s 0 must be positive",
        ),
        (
            with(&pipeline, &["--conf", "1.5"]),
            "--conf 1.5 must be a probability",
        ),
        (
            with(&pipeline, &["--min-recall", "2"]),
            "--min-recall 2 must be a fraction",
        ),
        // Ran for hours: 5·10¹⁰ colour-bar ticks.
        (
            {
                let mut v = localizer(&[]);
                v[0] = "heatmap".into();
                v.extend([
                    "--map".into(),
                    repo()
                        .join("sample-data/calib2021-map/map.yaml")
                        .display()
                        .to_string(),
                ]);
                v.extend(["--range".into(), "-1e12:1".into()]);
                v
            },
            "--range -1e12:1: an RSSI range lies within",
        ),
        // Windows of 1000 rows every row: 9·10⁹ values (37 GB).
        (
            with(
                &sisfall,
                &["--rate", "200", "--window", "1000", "--step", "1"],
            ),
            "use a larger --step",
        ),
        (
            with(
                &sisfall,
                &["--smooth", "savgol", "--savgol-window", "100001"],
            ),
            "--savgol-window 100001 is above 1001",
        ),
        // 1e9 Hz ran for hours, allocating without bound.
        (
            with(&sisfall, &["--rate", "1e9"]),
            "--rate 1000000000: above 2000 Hz",
        ),
        (
            localizer(&["--missing-value", "nan"]),
            "'--missing-value <DBM>': not a finite dBm value",
        ),
        (
            localizer(&["--missing-rssi", "NaN"]),
            "'--missing-rssi <DBM>': not a finite dBm value",
        ),
        (
            [
                "bag-to-fingerprint",
                "--bag",
                "B",
                "--rssi-topic",
                "/ble_scan",
                "--fill",
                "NaN",
                "--out",
                "o",
            ]
            .map(String::from)
            .to_vec(),
            "'--fill <DBM>': not a finite dBm value",
        ),
        // Each ran to exit 0 with an empty prep folder.
        (
            with(&sisfall, &["--window", "1000000"]),
            "--window 1000000 is longer than every trial",
        ),
        (
            with(&sisfall, &["--rate", "1e-9"]),
            "lower --window or raise --rate",
        ),
        // Was reported as a bad SisFall file, suggesting --skip-bad.
        (
            with(&sisfall, &["--resample", "linear-int16", "--rate", "30"]),
            "--rate 30 with --resample linear-int16",
        ),
    ];
    let mut failures = Vec::new();
    for (args, expected) in &cases {
        let o = t.cmd().args(args).output().unwrap();
        let err = String::from_utf8_lossy(&o.stderr);
        let wrote = t.path("o").exists();
        if o.status.code() != Some(2) || !err.contains(expected) || wrote {
            failures.push(format!(
                "{args:?}: exit {:?}, wrote {wrote}, expected {expected:?} in: {err}",
                o.status.code()
            ));
        }
        let _ = std::fs::remove_dir_all(t.path("o"));
    }
    assert!(failures.is_empty(), "{}", failures.join("\n"));
}

/// A manifest without what differs by design between runs: its start and finish times, the
/// command line, the output path and the thread count.
fn comparable_manifest(bytes: &[u8]) -> Vec<u8> {
    let mut m: serde_json::Value = serde_json::from_slice(bytes).unwrap();
    let m = m.as_object_mut().unwrap();
    for key in ["started_at", "finished_at", "command_line"] {
        m.remove(key);
    }
    if let Some(p) = m.get_mut("parameters").and_then(|p| p.as_object_mut()) {
        p.remove("threads");
        p.remove("out");
    }
    serde_json::to_vec(m).unwrap()
}

/// Every file of the run in `dir`, by relative path, but the documented timing outputs
/// (timing.json, comparison.csv, the latency and inference-time plots, events' latency_ms); manifest.json without
/// what differs by design between runs (its start and finish times, the command line, the
/// output path and the thread count). Measured durations anywhere else fail the comparison.
fn run_files(dir: &std::path::Path) -> std::collections::BTreeMap<String, Vec<u8>> {
    let mut files = std::collections::BTreeMap::new();
    let mut stack = vec![dir.to_path_buf()];
    while let Some(d) = stack.pop() {
        for entry in std::fs::read_dir(&d).unwrap().flatten() {
            let path = entry.path();
            if path.is_dir() {
                stack.push(path);
                continue;
            }
            let name = path.strip_prefix(dir).unwrap().display().to_string();
            let file_name = path.file_name().unwrap().to_string_lossy().into_owned();
            // The documented timing outputs hold measured times.
            if file_name == "timing.json"
                || file_name == "comparison.csv"
                || ((file_name.contains("latency") || file_name.contains("inference_time"))
                    && file_name.ends_with(".png"))
            {
                continue;
            }
            let mut bytes = std::fs::read(&path).unwrap();
            if file_name.ends_with(".jsonl") {
                let lines: Vec<String> = String::from_utf8(bytes)
                    .unwrap()
                    .lines()
                    .map(|l| {
                        let mut v: serde_json::Value = serde_json::from_str(l).unwrap();
                        if let Some(o) = v.as_object_mut() {
                            o.remove("latency_ms");
                        }
                        v.to_string()
                    })
                    .collect();
                bytes = lines.join("\n").into_bytes();
            }
            if name.ends_with("manifest.json") {
                bytes = comparable_manifest(&bytes);
            }
            files.insert(name, bytes);
        }
    }
    files
}

#[test]
fn the_same_seed_gives_the_same_bytes_across_runs_and_thread_counts() {
    use crate::common::repo;
    let t = CliTest::new();
    let prep = subset_prep(&t);
    let calib = repo().join("sample-data/calib2021/calibration_df.csv");
    let runs: [(&str, Vec<String>); 2] = [
        (
            "fl-sim",
            ["fl-sim", "--quick", "--data", prep.to_str().unwrap()]
                .map(String::from)
                .to_vec(),
        ),
        (
            "train-localizer",
            [
                "train-localizer",
                "--fingerprint",
                calib.to_str().unwrap(),
                "--x-col",
                "x",
                "--y-col",
                "y",
                "--rssi-cols",
                "rssi_*",
                "--models",
                "random-forest,decision-tree,gradient-boosting,mlp",
                "--mlp-epochs",
                "20",
            ]
            .map(String::from)
            .to_vec(),
        ),
    ];
    for (name, args) in runs {
        let mut outputs = Vec::new();
        for (i, threads) in ["1", "2", "2"].into_iter().enumerate() {
            let out = format!("{name}-{i}");
            let o = t
                .cmd()
                .arg("-q")
                .args(&args)
                .args(["--threads", threads, "--out", &out])
                .output()
                .unwrap();
            crate::common::assert_success(&o);
            outputs.push(run_files(&t.path(&out)));
        }
        assert!(outputs[0].len() > 2, "{name}: {:?}", outputs[0].keys());
        for (i, other) in outputs.iter().enumerate().skip(1) {
            assert_eq!(
                outputs[0].keys().collect::<Vec<_>>(),
                other.keys().collect::<Vec<_>>(),
                "{name}"
            );
            for (file, bytes) in &outputs[0] {
                assert!(bytes == &other[file], "{name}: {file} differs in run {i}");
            }
        }
    }
}

/// Values that are legal but almost surely a slip run to the end (exit 0) with a warning that
/// names the flag.
#[test]
fn legal_but_surprising_values_warn_naming_the_flag() {
    use crate::common::{repo, shared};
    let t = CliTest::new();
    for rel in ["SA01/F01_SA01_R01.txt", "SA01/D01_SA01_R01.txt"] {
        let p = t.path(&format!("S/{rel}"));
        std::fs::create_dir_all(p.parent().unwrap()).unwrap();
        std::fs::copy(shared("data/sisfall/subset").join(rel), p).unwrap();
    }
    let sample = repo().join("sample-data");
    let cases: Vec<(Vec<String>, &str)> = vec![
        (
            [
                "sisfall-prep",
                "--split",
                "windows",
                "--input",
                "S",
                "--labeled-fraction",
                "0",
            ]
            .map(String::from)
            .to_vec(),
            "split labeled is empty (see --labeled-fraction)",
        ),
        (
            [
                "sisfall-prep",
                "--split",
                "windows",
                "--input",
                "S",
                "--test-fraction",
                "0",
            ]
            .map(String::from)
            .to_vec(),
            "split d_test is empty (see --test-fraction)",
        ),
        (
            vec![
                "heatmap".into(),
                "--fingerprint".into(),
                sample
                    .join("calib2021/calibration_df.csv")
                    .display()
                    .to_string(),
                "--x-col".into(),
                "x".into(),
                "--y-col".into(),
                "y".into(),
                "--rssi-cols".into(),
                "rssi_*".into(),
                "--map".into(),
                sample.join("calib2021-map/map.yaml").display().to_string(),
                "--block".into(),
                "100000".into(),
            ],
            "--block 100000 px is larger than the map",
        ),
    ];
    for (k, (args, expected)) in cases.iter().enumerate() {
        let out = format!("o{k}");
        let o = t.cmd().args(args).args(["--out", &out]).output().unwrap();
        let stderr = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(0), "{args:?}: {stderr}");
        assert!(
            stderr.contains("warning:") && stderr.contains(expected),
            "{args:?}: no warning {expected:?} in {stderr}"
        );
        assert!(t.path(&out).join("manifest.json").is_file());
    }
}

/// The subcommands the test above leaves out: two runs with the same seed (and, where the
/// command takes --threads, 1 and 2 threads) give the same bytes, the documented timing
/// outputs and the manifests' times aside.
#[test]
fn every_other_subcommand_gives_the_same_bytes_twice() {
    use crate::common::{onnxruntime_library, repo, shared};
    let t = CliTest::new();
    let sample = |rel: &str| repo().join("sample-data").join(rel).display().to_string();
    let fixture = |rel: &str| {
        repo()
            .join("cli-tests/fixtures/eval-vision")
            .join(rel)
            .display()
            .to_string()
    };
    // A tiny YOLO dataset and E-FPDS tree (as the subcommands' own tests draw them).
    let img = image::RgbImage::from_fn(64, 48, |x, y| {
        image::Rgb([(x * 3) as u8, (y * 5) as u8, 90])
    });
    for rel in [
        "D/images/test/a.png",
        "E/split1/a.png",
        "E/split2/b.png",
        "E/split3/c.png",
    ] {
        std::fs::create_dir_all(t.path(rel).parent().unwrap()).unwrap();
        img.save(t.path(rel)).unwrap();
    }
    t.write(
        "D/labels/test/a.txt",
        "0 0.3125 0.3333 0.25 0.3333\n1 0.6875 0.5 0.3125 0.25\n",
    );
    t.write(
        "D/data.yaml",
        "path: .\ntest: images/test\nnames:\n  0: fallen\n  1: not_fallen\n",
    );
    t.write("E/split1/a.txt", "1 10 30 8 40\n-1 2 20 4 30\n");
    t.write("E/split2/b.txt", "1 1 60 1 40\n");
    t.write("E/split3/c.txt", "");
    t.write(
        "stages.toml",
        "[[stages]]\nrole = \"detector\"\ntp = 980\nfn = 20\ntn = 9900\nfp = 100\n\n\
         [[stages]]\nrole = \"navigation\"\nsuccesses = 19\ntrials = 20\n\n\
         [[stages]]\nrole = \"confirmer\"\naccuracy = 0.96\n[load]\nrate_hz = 20\nstep = 10\n",
    );
    let subset = shared("data/sisfall/subset").display().to_string();
    let bag = |rel: &str| -> Vec<String> {
        [
            "bag-to-fingerprint",
            "--rssi-topic",
            "/ble_scan",
            "--rssi-id-field",
            "readings[].anchor_id",
            "--rssi-value-field",
            "readings[].rssi",
            "--bag",
        ]
        .iter()
        .map(|s| s.to_string())
        .chain([sample(rel)])
        .collect()
    };
    let strings = |v: &[&str]| v.iter().map(|s| s.to_string()).collect::<Vec<_>>();
    let mut runs: Vec<(&str, Vec<String>, bool, &str)> = vec![
        (
            "sisfall-prep",
            strings(&["sisfall-prep", "--split", "windows", "--input", &subset]),
            false,
            "prep",
        ),
        (
            "bag-to-fingerprint mcap",
            bag("ble-bag/calib4_mcap"),
            false,
            "fp.csv",
        ),
        (
            "bag-to-fingerprint db3",
            bag("ble-bag/calib4_sqlite3"),
            false,
            "fp.csv",
        ),
        (
            "heatmap",
            strings(&[
                "heatmap",
                "--fingerprint",
                &sample("calib2021/calibration_df.csv"),
                "--x-col",
                "x",
                "--y-col",
                "y",
                "--rssi-cols",
                "rssi_*",
                "--map",
                &sample("calib2021-map/map.yaml"),
            ]),
            false,
            "heat",
        ),
        (
            "yolo-convert",
            strings(&[
                "yolo-convert",
                "--input",
                "E",
                "--train",
                "1",
                "--val",
                "2",
                "--test",
                "3",
                "--imgsz",
                "32",
            ]),
            false,
            "yolo",
        ),
        (
            "combine-reliability",
            strings(&[
                "combine-reliability",
                "--input",
                "stages.toml",
                "--draws",
                "2000",
            ]),
            false,
            "rel",
        ),
    ];
    if cfg!(feature = "tract") {
        runs.push((
            "eval-vision",
            strings(&[
                "eval-vision",
                "--data",
                "D/data.yaml",
                "--split",
                "test",
                "--backend",
                "tract",
                "--model",
                &fixture("v8.onnx"),
                "--model",
                &fixture("v5.onnx"),
            ]),
            true,
            "eval",
        ));
    }
    let localizer = t.path("L");
    let o = t
        .cmd()
        .args([
            "train-localizer",
            "-q",
            "--fingerprint",
            &sample("calib2021/calibration_df.csv"),
        ])
        .args([
            "--x-col",
            "x",
            "--y-col",
            "y",
            "--rssi-cols",
            "rssi_*",
            "--models",
            "decision-tree",
        ])
        .arg("--out")
        .arg(&localizer)
        .output()
        .unwrap();
    crate::common::assert_success(&o);
    let model = crate::common::fall_model_path();
    let ort = onnxruntime_library();
    if model.is_file() && ort.is_some() {
        runs.push((
            "pipeline-run",
            strings(&[
                "pipeline-run",
                "--scenario",
                &sample("pipeline/scenarios"),
                "--shared",
                &shared("").display().to_string(),
                "--detector",
                &sample("pipeline/detector"),
                "--localizer",
                &localizer.display().to_string(),
                "--vision-model",
                &model.display().to_string(),
                "--backend",
                "ort",
            ]),
            false,
            "pipe",
        ));
    } else {
        crate::common::require(
            None::<()>,
            "the fall model and ONNX Runtime for pipeline-run",
        );
    }
    for (name, args, threads, out) in &runs {
        let mut outputs = Vec::new();
        let thread_counts: &[Option<&str>] = if *threads {
            &[Some("1"), Some("2")]
        } else {
            &[None, None]
        };
        for n in thread_counts {
            let mut cmd = t.cmd();
            cmd.arg("-q").args(args);
            if let Some(lib) = &ort {
                cmd.env("ORT_DYLIB_PATH", lib);
            }
            if let Some(n) = n {
                cmd.args(["--threads", n]);
            }
            // The second run replaces the first's output (read into memory by then).
            let o = cmd.args(["--out", out, "--force"]).output().unwrap();
            crate::common::assert_success(&o);
            let path = t.path(out);
            let files = if path.is_dir() {
                run_files(&path)
            } else {
                let mut m = std::collections::BTreeMap::new();
                for e in std::fs::read_dir(t.dir.path()).unwrap().flatten() {
                    let n = e.file_name().to_string_lossy().into_owned();
                    if n.starts_with(out.trim_end_matches(".csv")) && e.path().is_file() {
                        let mut bytes = std::fs::read(e.path()).unwrap();
                        if n.ends_with("manifest.json") {
                            bytes = comparable_manifest(&bytes);
                        }
                        m.insert(n, bytes);
                    }
                }
                m
            };
            outputs.push(files);
        }
        assert!(!outputs[0].is_empty(), "{name}: no output");
        assert_eq!(
            outputs[0].keys().collect::<Vec<_>>(),
            outputs[1].keys().collect::<Vec<_>>(),
            "{name}"
        );
        for (file, bytes) in &outputs[0] {
            assert!(
                bytes == &outputs[1][file],
                "{name}: {file} differs between the runs"
            );
        }
    }
}
