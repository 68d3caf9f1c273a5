//! Snapshot tests that read like documentation: every subcommand's `--help`, a summary table and
//! a `--json` summary per subcommand on small real inputs, and the main error messages.
//!
//! Snapshots live in `cli-tests/snapshots/`; temporary folders, the reference data folder,
//! durations and measured times are replaced by placeholders so they stay stable. Review a
//! change with `cargo insta review`, or rewrite them with `INSTA_UPDATE=always cargo test`.

use std::path::Path;

use crate::common::{CliTest, repo, shared};

const SUBCOMMANDS: [&str; 11] = [
    "sisfall-prep",
    "fl-sim",
    "fl-train-local",
    "fl-client",
    "bag-to-fingerprint",
    "heatmap",
    "train-localizer",
    "yolo-convert",
    "eval-vision",
    "pipeline-run",
    "combine-reliability",
];

/// The test's own filters plus the reference data and repository paths, and every measured
/// time (a `*_seconds` or `latency_ms` field, a throughput).
fn settings(t: &CliTest) -> insta::Settings {
    let mut s = t.insta_settings();
    let canon = |p: &Path| p.canonicalize().unwrap_or_else(|_| p.to_path_buf());
    for (path, name) in [
        (canon(&shared("")), "[SHARED]"),
        (shared(""), "[SHARED]"),
        (canon(&repo()), "[REPO]"),
    ] {
        let text = path.display().to_string();
        s.add_filter(&escape(text.trim_end_matches('/')), name);
    }
    s.add_filter(
        r#""(\w*(seconds|latency_ms|per_second|throughput)\w*)": -?[0-9.eE+-]+"#,
        r#""$1": "[MEASURED]""#,
    );
    s.add_filter(
        r#""(started_at|finished_at)": "[^"]*""#,
        r#""$1": "[TIME]""#,
    );
    s.set_snapshot_path("snapshots");
    s.set_prepend_module_to_snapshot(false);
    s
}

fn escape(text: &str) -> String {
    text.chars()
        .flat_map(|c| {
            let special = "\\.+*?()|[]{}^$#&-~".contains(c);
            special
                .then_some('\\')
                .into_iter()
                .chain(std::iter::once(c))
        })
        .collect()
}

fn stdout(output: &std::process::Output) -> String {
    String::from_utf8_lossy(&output.stdout).into_owned()
}

fn stderr(output: &std::process::Output) -> String {
    String::from_utf8_lossy(&output.stderr).into_owned()
}

#[test]
fn help_of_every_subcommand() {
    let t = CliTest::new();
    let s = settings(&t);
    let top = t.cmd().arg("--help").output().unwrap();
    assert!(top.status.success());
    s.bind(|| insta::assert_snapshot!("help", stdout(&top)));
    for sub in SUBCOMMANDS {
        let out = t.cmd().args([sub, "--help"]).output().unwrap();
        assert!(out.status.success(), "{sub} --help failed");
        s.bind(|| insta::assert_snapshot!(format!("help_{sub}"), stdout(&out)));
    }
}

/// The first lines of an error: `error: …` and its causes, exit status 2, nothing written.
fn error_of(t: &CliTest, args: &[&str]) -> String {
    let out = t.cmd().args(args).output().unwrap();
    assert_eq!(
        out.status.code(),
        Some(2),
        "{args:?} should fail with status 2:\n{}",
        stderr(&out)
    );
    assert!(!t.path("out").exists(), "{args:?} left an output behind");
    format!("$ falltool {}\n{}", args.join(" "), stderr(&out))
}

#[test]
fn main_error_messages() {
    let t = CliTest::new();
    t.write("empty.csv", "");
    t.write("fp.csv", "x,y,rssi_1\n0,0,-50\n1,n/a,-60\n");
    t.write("not-onnx.onnx", "this is not a model");
    let subset = shared("data/sisfall/subset").display().to_string();
    let map = repo()
        .join("sample-data/calib2021-map/map.yaml")
        .display()
        .to_string();
    let detector = repo()
        .join("sample-data/pipeline/detector")
        .display()
        .to_string();
    let cases: Vec<Vec<&str>> = vec![
        vec!["sisfall-prep", "--input", "no-such-dir", "--out", "out"],
        vec![
            "sisfall-prep",
            "--input",
            &subset,
            "--out",
            "out",
            "--window",
            "0",
        ],
        vec!["fl-sim", "--data", "no-such-prep", "--out", "out"],
        vec!["bag-to-fingerprint", "--bag", "no-such-bag", "--out", "out"],
        vec![
            "heatmap",
            "--fingerprint",
            "empty.csv",
            "--map",
            &map,
            "--out",
            "out",
        ],
        vec!["train-localizer", "--fingerprint", "fp.csv", "--out", "out"],
        vec!["yolo-convert", "--input", "no-such-dataset", "--out", "out"],
        vec![
            "eval-vision",
            "--model",
            "not-onnx.onnx",
            "--data",
            "no-such/data.yaml",
            "--out",
            "out",
        ],
        vec![
            "pipeline-run",
            "--scenario",
            "no-such-scenarios",
            "--detector",
            &detector,
            "--localizer",
            "no-such-localizer",
            "--vision-model",
            "not-onnx.onnx",
            "--out",
            "out",
        ],
        vec!["combine-reliability", "--stage", "detector:sensitivity=1.5"],
    ];
    let text: Vec<String> = cases.iter().map(|args| error_of(&t, args)).collect();
    settings(&t).bind(|| insta::assert_snapshot!("errors", text.join("\n")));
}

#[test]
fn sisfall_prep_table_and_json() {
    let t = CliTest::new();
    let subset = shared("data/sisfall/subset");
    let table = t
        .cmd()
        .args(["-q", "sisfall-prep", "--input"])
        .arg(&subset)
        .args(["--out", "prep"])
        .output()
        .unwrap();
    assert!(table.status.success(), "{}", stderr(&table));
    let json = t
        .cmd()
        .args(["-q", "--json", "sisfall-prep", "--input"])
        .arg(&subset)
        .args(["--out", "prep2"])
        .output()
        .unwrap();
    assert!(json.status.success(), "{}", stderr(&json));
    let s = settings(&t);
    s.bind(|| insta::assert_snapshot!("sisfall_prep_table", stdout(&table)));
    s.bind(|| insta::assert_snapshot!("sisfall_prep_json", stdout(&json)));
}

#[test]
fn train_localizer_and_heatmap_tables_and_json() {
    let t = CliTest::new();
    let table = repo().join("sample-data/calib2021/calibration_df.csv");
    let common = ["--x-col", "x", "--y-col", "y", "--rssi-cols", "rssi_*"];
    let tl = |json: bool, out: &str| {
        let mut cmd = t.cmd();
        cmd.arg("-q");
        if json {
            cmd.arg("--json");
        }
        cmd.args(["train-localizer", "--fingerprint"])
            .arg(&table)
            .args(common)
            .args(["--models", "decision-tree", "--out", out])
            .output()
            .unwrap()
    };
    let tl_table = tl(false, "loc");
    let tl_json = tl(true, "loc2");
    assert!(tl_table.status.success(), "{}", stderr(&tl_table));
    let hm = t
        .cmd()
        .args(["-q", "heatmap", "--fingerprint"])
        .arg(&table)
        .args(common)
        .arg("--map")
        .arg(repo().join("sample-data/calib2021-map/map.yaml"))
        .args(["--out", "hm"])
        .output()
        .unwrap();
    assert!(hm.status.success(), "{}", stderr(&hm));
    let s = settings(&t);
    s.bind(|| insta::assert_snapshot!("train_localizer_table", stdout(&tl_table)));
    s.bind(|| insta::assert_snapshot!("train_localizer_json", stdout(&tl_json)));
    s.bind(|| insta::assert_snapshot!("heatmap_table", stdout(&hm)));
}

#[test]
fn bag_to_fingerprint_table_and_json() {
    let t = CliTest::new();
    let bag = repo().join("sample-data/ble-bag/calib4_mcap");
    let run = |json: bool, out: &str| {
        let mut cmd = t.cmd();
        cmd.arg("-q");
        if json {
            cmd.arg("--json");
        }
        cmd.args(["bag-to-fingerprint", "--bag"])
            .arg(&bag)
            .args(["--out", out, "--rssi-topic", "/ble_scan"])
            .args(["--rssi-id-field", "readings[].anchor_id"])
            .args(["--rssi-value-field", "readings[].rssi"])
            .output()
            .unwrap()
    };
    let table = run(false, "fp.csv");
    let json = run(true, "fp2.csv");
    assert!(table.status.success(), "{}", stderr(&table));
    let s = settings(&t);
    s.bind(|| insta::assert_snapshot!("bag_to_fingerprint_table", stdout(&table)));
    s.bind(|| insta::assert_snapshot!("bag_to_fingerprint_json", stdout(&json)));
}

#[test]
fn combine_reliability_json() {
    let t = CliTest::new();
    let out = t
        .cmd()
        .args(["--json", "combine-reliability", "--paper"])
        .output()
        .unwrap();
    assert!(out.status.success());
    settings(&t).bind(|| insta::assert_snapshot!("combine_reliability_json", stdout(&out)));
}

#[test]
fn fl_sim_quick_json() {
    let t = CliTest::new();
    let prep = t
        .cmd()
        .args(["-q", "sisfall-prep", "--input"])
        .arg(shared("data/sisfall/subset"))
        .args(["--out", "prep"])
        .output()
        .unwrap();
    assert!(prep.status.success(), "{}", stderr(&prep));
    let fl = t
        .cmd()
        .args([
            "-q", "--json", "fl-sim", "--data", "prep", "--out", "fl", "--quick",
        ])
        .output()
        .unwrap();
    assert!(fl.status.success(), "{}", stderr(&fl));
    // Training losses sum float32 products in the order gemm picks for the CPU (AVX-512 or
    // AVX2): their last digits differ between machines, the counts and metrics do not.
    let mut s = settings(&t);
    s.add_filter(
        r#""(mean_client_loss|loss)": -?[0-9][0-9.eE+-]*"#,
        r#""$1": [LOSS]"#,
    );
    s.bind(|| insta::assert_snapshot!("fl_sim_quick_json", stdout(&fl)));
}
