//! End-to-end tests of `falltool train-localizer` on the real calib2021 fingerprints (subsets,
//! few trees) and on small hand-made CSVs for the error paths.

use crate::common::{CliTest, assert_success, read_json, shared, stdout_json};

/// Every `step`-th row of the real calibration table (all 4 sessions stay represented).
fn calib_subset(t: &CliTest, step: usize) -> std::path::PathBuf {
    let src = shared("data/rssi/calib2021/calibration/calibration_df.csv");
    let text = std::fs::read_to_string(&src).unwrap();
    let mut lines = text.lines();
    let mut out = String::new();
    out.push_str(lines.next().unwrap());
    out.push('\n');
    for (i, l) in lines.enumerate() {
        if i % step == 0 {
            out.push_str(l);
            out.push('\n');
        }
    }
    t.write("calib.csv", &out)
}

const CALIB_FLAGS: &[&str] = &[
    "--x-col",
    "x",
    "--y-col",
    "y",
    "--rssi-cols",
    "rssi_*",
    "--time-col",
    "ts",
    "--time-unit",
    "ns",
    "--group-gap",
    "60",
];

const FAST: &[&str] = &[
    "--rf-trees",
    "10",
    "--gb-trees",
    "20",
    "--mlp-epochs",
    "30",
    "--gp-fit-subset",
    "150",
    "--gp-max-train",
    "400",
];

#[test]
fn trains_all_six_models_on_real_calibration_data() {
    let t = CliTest::new();
    let csv = calib_subset(&t, 8);
    let out = t
        .cmd()
        .args(["--json", "train-localizer", "--fingerprint"])
        .arg(&csv)
        .args(CALIB_FLAGS)
        .args(FAST)
        .args(["--out", "loc", "--threads", "2"])
        .output()
        .unwrap();
    assert_success(&out);
    let summary = stdout_json(&out);
    assert_eq!(summary["anchors"].as_array().unwrap().len(), 6);
    assert_eq!(
        summary["sessions"].as_array().unwrap().len(),
        4,
        "four recording sessions from time gaps"
    );
    let rows = summary["results"].as_array().unwrap();
    // 6 models x 2 feature sets x 2 protocols.
    assert_eq!(rows.len(), 24);
    for r in rows {
        let mde = r["mean_distance_error"].as_f64().unwrap();
        let med = r["median_distance_error"].as_f64().unwrap();
        let p90 = r["p90_distance_error"].as_f64().unwrap();
        assert!(mde > 0.05 && mde < 6.0, "{r}");
        assert!(med <= p90, "{r}");
        // MSE (mean over axes) >= MAE^2 (Jensen).
        let (mae, mse) = (r["mae"].as_f64().unwrap(), r["mse"].as_f64().unwrap());
        assert!(mse + 1e-12 >= mae * mae, "{r}");
    }
    // The flat is about 8 x 7 m: every model must beat predicting the middle of the room.
    let rf_holdout = rows
        .iter()
        .find(|r| {
            r["model"] == "random-forest"
                && r["protocol"] == "holdout"
                && r["feature_set"] == "with-new-features"
        })
        .unwrap();
    assert!(rf_holdout["mean_distance_error"].as_f64().unwrap() < 2.0);
    let loso = rows
        .iter()
        .find(|r| r["protocol"] == "leave-one-session-out")
        .unwrap();
    assert_eq!(loso["folds"], 4);
    assert_eq!(
        loso["test_rows"].as_u64().unwrap() as usize,
        summary["rows"].as_u64().unwrap() as usize
    );

    let results_csv = std::fs::read_to_string(t.path("loc/results.csv")).unwrap();
    assert_eq!(results_csv.lines().count(), 25);
    for png in [
        "loc/error_cdf_holdout.png",
        "loc/error_cdf_leave-one-session-out.png",
    ] {
        let bytes = std::fs::read(t.path(png)).unwrap();
        assert_eq!(&bytes[1..4], b"PNG");
    }
    let model = read_json(&t.path("loc/model/localizer.json"));
    assert_eq!(model["anchors"].as_array().unwrap().len(), 6);
    assert_eq!(model["missing_rssi"], -100.0);
    assert_eq!(model["model"], summary["chosen"]["model"]);
    let manifest = read_json(&t.path("loc/manifest.json"));
    let timing = read_json(&t.path("loc/timing.json"));
    assert_eq!(timing["fits"].as_array().unwrap().len(), 24);
    assert_eq!(
        manifest["inputs"][0]["bytes"].as_u64().unwrap(),
        std::fs::metadata(&csv).unwrap().len()
    );
}

#[test]
fn saved_model_predicts_and_runs_are_reproducible() {
    let t = CliTest::new();
    let csv = calib_subset(&t, 10);
    for dir in ["a", "b"] {
        let ok = t
            .cmd()
            .args(["-q", "train-localizer", "--fingerprint"])
            .arg(&csv)
            .args(CALIB_FLAGS)
            .args([
                "--models",
                "rf,dt,gb",
                "--rf-trees",
                "8",
                "--gb-trees",
                "10",
                "--select",
                "random-forest:new",
                "--out",
                dir,
            ])
            .output()
            .unwrap();
        assert_success(&ok);
    }
    for f in [
        "results.csv",
        "results.json",
        "split.csv",
        "model/localizer.json",
        "model/model.safetensors",
    ] {
        assert_eq!(
            std::fs::read(t.path(&format!("a/{f}"))).unwrap(),
            std::fs::read(t.path(&format!("b/{f}"))).unwrap(),
            "{f} differs between two runs with the same seed"
        );
    }
    let model = read_json(&t.path("a/model/localizer.json"));
    assert_eq!(model["model"], "random-forest");
    assert_eq!(model["feature_set"], "with-new-features");

    // Predict on the training rows themselves: a forest refitted on all rows is close there.
    let out = t
        .cmd()
        .args([
            "--json",
            "train-localizer",
            "--model",
            "a/model",
            "--predict",
        ])
        .arg(&csv)
        .args(["--x-col", "x", "--y-col", "y", "--out", "pred.csv"])
        .output()
        .unwrap();
    assert_success(&out);
    let s = stdout_json(&out);
    let mde = s["mean_distance_error"].as_f64().unwrap();
    assert!(mde < 0.6, "in-sample MDE {mde}");
    let pred = std::fs::read_to_string(t.path("pred.csv")).unwrap();
    assert!(pred.starts_with("row,x_pred,y_pred,x,y,error\n"));
    assert_eq!(pred.lines().count() as u64, s["rows"].as_u64().unwrap() + 1);
    assert!(t.path("pred.csv.manifest.json").exists());

    // A scan with only two anchors and an unknown one still localizes (others not heard).
    t.write("scan.csv", "rssi_1,rssi_4,beacon_x\n-55,-60,-40\n");
    let out = t
        .cmd()
        .args([
            "--json",
            "train-localizer",
            "--model",
            "a/model",
            "--predict",
            "scan.csv",
        ])
        .output()
        .unwrap();
    assert_success(&out);
    let s = stdout_json(&out);
    let p = &s["predictions"][0];
    assert!(p["x_pred"].as_f64().unwrap().is_finite() && p["y_pred"].as_f64().unwrap().is_finite());
    assert!(String::from_utf8_lossy(&out.stderr).contains("treated as not heard"));
}

/// All six models' fits run in parallel: one thread or two, the outputs are byte-identical.
#[test]
fn parallel_evaluation_is_deterministic() {
    let t = CliTest::new();
    let csv = calib_subset(&t, 12);
    for (dir, threads) in [("one", "1"), ("two", "2")] {
        let out = t
            .cmd()
            .args(["-q", "train-localizer", "--fingerprint"])
            .arg(&csv)
            .args(CALIB_FLAGS)
            .args(FAST)
            .args(["--threads", threads, "--out", dir])
            .output()
            .unwrap();
        assert_success(&out);
    }
    for f in [
        "results.csv",
        "results.json",
        "split.csv",
        "model/localizer.json",
        "model/model.safetensors",
    ] {
        assert_eq!(
            std::fs::read(t.path(&format!("one/{f}"))).unwrap(),
            std::fs::read(t.path(&format!("two/{f}"))).unwrap(),
            "{f} differs between --threads 1 and --threads 2"
        );
    }
    let timing = read_json(&t.path("two/timing.json"));
    assert_eq!(timing["threads"], 2);
    assert!(timing["evaluation_seconds"].as_f64().unwrap() > 0.0);
    let results = std::fs::read_to_string(t.path("two/results.csv")).unwrap();
    assert_eq!(
        results.lines().count(),
        25,
        "6 models x 2 feature sets x 2 protocols"
    );
}

fn small_csv() -> String {
    let mut s = String::from("Timestamp,X_Pos,Y_Pos,a1,a2,a3,session\n");
    // Each grid position twice (two sessions walk the same 8 x 5 grid).
    for i in 0..80 {
        let x = (i % 8) as f64;
        let y = ((i / 8) % 5) as f64;
        let g = if i < 40 { "s1" } else { "s2" };
        s.push_str(&format!(
            "{i},{x},{y},{},{},,{g}\n",
            -40.0 - 5.0 * x,
            -40.0 - 5.0 * y
        ));
    }
    s
}

#[test]
fn bag_to_fingerprint_layout_and_constant_column() {
    let t = CliTest::new();
    t.write("fp.csv", &small_csv());
    let out = t
        .cmd()
        .args([
            "--json",
            "train-localizer",
            "--fingerprint",
            "fp.csv",
            "--group-col",
            "session",
            "--models",
            "dt,rf",
            "--rf-trees",
            "5",
            "--out",
            "o",
        ])
        .output()
        .unwrap();
    assert_success(&out);
    let s = stdout_json(&out);
    // Timestamp and the session column are not anchors; a3 is never heard.
    assert_eq!(s["anchors"], serde_json::json!(["a1", "a2", "a3"]));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("never heard") && err.contains("a3"), "{err}");
    assert!(err.contains("scaled to -1"), "{err}");
    let tree = s["results"]
        .as_array()
        .unwrap()
        .iter()
        .find(|r| {
            r["model"] == "decision-tree" && r["protocol"] == "holdout" && r["feature_set"] == "raw"
        })
        .unwrap()
        .clone();
    // RSSI is an exact function of the grid position and every position was visited twice:
    // a held-out point whose twin is in the training part is recovered exactly.
    assert!(
        tree["median_distance_error"].as_f64().unwrap() < 1e-9,
        "{tree}"
    );
    let loso = s["results"]
        .as_array()
        .unwrap()
        .iter()
        .find(|r| {
            r["model"] == "decision-tree"
                && r["protocol"] == "leave-one-session-out"
                && r["feature_set"] == "raw"
        })
        .unwrap()
        .clone();
    assert!(
        loso["mean_distance_error"].as_f64().unwrap() < 1e-9,
        "{loso}"
    );
}

#[test]
fn bad_inputs_are_clear_errors() {
    let t = CliTest::new();
    t.write("nonum.csv", "X_Pos,Y_Pos,a1\n1,2,-50\n3,4,strong\n");
    let out = t
        .cmd()
        .args([
            "train-localizer",
            "--fingerprint",
            "nonum.csv",
            "--out",
            "o",
        ])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("line 3") && err.contains("\"a1\"") && err.contains("strong"),
        "{err}"
    );
    assert!(!t.path("o").exists());

    t.write("norssi.csv", "X_Pos,Y_Pos\n1,2\n");
    let out = t
        .cmd()
        .args([
            "train-localizer",
            "--fingerprint",
            "norssi.csv",
            "--out",
            "o",
        ])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("no RSSI columns"));

    t.write("few.csv", "X_Pos,Y_Pos,a1\n1,2,-50\n3,4,-60\n");
    let out = t
        .cmd()
        .args(["train-localizer", "--fingerprint", "few.csv", "--out", "o"])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    assert!(
        String::from_utf8_lossy(&out.stderr).contains("needs at least"),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );

    let mut one_session = small_csv();
    one_session = one_session.replace(",s2\n", ",s1\n");
    t.write("one.csv", &one_session);
    let out = t
        .cmd()
        .args([
            "train-localizer",
            "--fingerprint",
            "one.csv",
            "--group-col",
            "session",
            "--models",
            "dt",
            "--out",
            "o",
        ])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("at least 2 sessions"));

    let out = t
        .cmd()
        .args([
            "train-localizer",
            "--fingerprint",
            "one.csv",
            "--rssi-cols",
            "rssi_*",
            "--out",
            "o",
        ])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("matches no column"));

    let out = t
        .cmd()
        .args([
            "train-localizer",
            "--model",
            "nowhere",
            "--predict",
            "one.csv",
        ])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("localizer.json"));
}

/// `train-localizer predict --input` and the older `--predict` spelling give the same bytes;
/// `--missing-value` (shared with heatmap) turns a filled value back into "not heard".
#[test]
fn predict_subcommand_matches_the_old_spelling() {
    let t = CliTest::new();
    t.write("fp.csv", &small_csv());
    t.cmd()
        .args(["-q", "train-localizer", "--fingerprint", "fp.csv"])
        .args(["--group-col", "session", "--models", "dt", "--out", "o"])
        .assert()
        .success();
    t.cmd()
        .args(["-q", "train-localizer", "predict", "--model", "o/model"])
        .args(["--input", "fp.csv", "--out", "new.csv"])
        .assert()
        .success();
    t.cmd()
        .args([
            "-q",
            "train-localizer",
            "--model",
            "o/model",
            "--predict",
            "fp.csv",
        ])
        .args(["--out", "old.csv"])
        .assert()
        .success();
    let new = std::fs::read(t.path("new.csv")).unwrap();
    assert_eq!(new, std::fs::read(t.path("old.csv")).unwrap());
    assert!(new.starts_with(b"row,x_pred,y_pred,x,y,error\n"));
    let manifest = read_json(&t.path("new.csv.manifest.json"));
    assert_eq!(manifest["subcommand"], "train-localizer predict");
    // Subcommand flags do not mix with the training flags.
    t.cmd()
        .args(["train-localizer", "--fingerprint", "fp.csv", "predict"])
        .args(["--model", "o/model", "--input", "fp.csv"])
        .assert()
        .code(2);

    t.write("filled.csv", &small_csv().replace(",,s", ",-100,s"));
    let out = t
        .cmd()
        .args(["--json", "train-localizer", "--fingerprint", "filled.csv"])
        .args(["--group-col", "session", "--missing-value", "-100"])
        .args(["--models", "dt", "--out", "f"])
        .output()
        .unwrap();
    assert_success(&out);
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("never heard") && err.contains("a3"), "{err}");
}
