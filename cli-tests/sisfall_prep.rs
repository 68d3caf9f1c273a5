//! `falltool sisfall-prep` on the two unpacked real SisFall subjects (SA01, SE06) and on small
//! folders made from them, with golden values from the authors' pipeline
//! (`../shared/fixtures/sisfall_paper_preset.json`).

use std::collections::BTreeMap;
use std::path::Path;

use crate::common::{CliTest, read_json, shared, stdout_json};
use polars::prelude::*;
use predicates::prelude::*;

fn subset() -> std::path::PathBuf {
    shared("data/sisfall/subset")
}

fn golden() -> serde_json::Value {
    read_json(&shared("fixtures/sisfall_paper_preset.json"))
}

fn read_windows(dir: &Path) -> DataFrame {
    let f = std::fs::File::open(dir.join("windows.parquet")).expect("windows.parquet");
    ParquetReader::new(f).finish().expect("readable parquet")
}

fn strs(df: &DataFrame, name: &str) -> Vec<String> {
    df.column(name)
        .unwrap()
        .str()
        .unwrap()
        .iter()
        .map(|s| s.unwrap().to_string())
        .collect()
}

fn window_values(df: &DataFrame, row: usize) -> Vec<f32> {
    let arr = df.column("window").unwrap().array().unwrap();
    let s = arr.get_as_series(row).unwrap();
    s.f32().unwrap().into_no_null_iter().collect()
}

/// Row indices of the windows of one trial ("SA01/F01_SA01_R01.txt"), in output order.
fn rows_of_trial(df: &DataFrame, trial_file: &str) -> Vec<usize> {
    let (subject, rest) = trial_file.split_once('/').unwrap();
    let parts: Vec<&str> = rest.trim_end_matches(".txt").split('_').collect();
    let (sub, act, tri) = (strs(df, "subject"), strs(df, "activity"), strs(df, "trial"));
    (0..df.height())
        .filter(|&i| sub[i] == subject && act[i] == parts[0] && tri[i] == parts[2])
        .collect()
}

fn start_rows(df: &DataFrame) -> Vec<u32> {
    df.column("start_row")
        .unwrap()
        .u32()
        .unwrap()
        .into_no_null_iter()
        .collect()
}

/// A SisFall-shaped folder with the given files copied from the real subset, plus extras.
fn small_root(t: &CliTest, copies: &[&str], extra: &[(&str, &str)]) -> std::path::PathBuf {
    let root = t.path("sisfall");
    for rel in copies {
        let bytes = std::fs::read(subset().join(rel)).unwrap();
        let dest = root.join(rel);
        std::fs::create_dir_all(dest.parent().unwrap()).unwrap();
        std::fs::write(dest, bytes).unwrap();
    }
    for (rel, text) in extra {
        t.write(&format!("sisfall/{rel}"), text);
    }
    root
}

#[test]
fn paper_preset_on_two_real_subjects() {
    let t = CliTest::new();
    let out = t
        .cmd()
        .args([
            "sisfall-prep",
            "--preset",
            "paper",
            "--json",
            "--out",
            "prep",
        ])
        .arg("--input")
        .arg(subset())
        .output()
        .unwrap();
    assert_eq!(
        out.status.code(),
        Some(0),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let summary = stdout_json(&out);
    let dir = t.path("prep");
    let manifest = read_json(&dir.join("manifest.json"));
    let d = &manifest["details"];
    // SA01 and SE06 each have 154 trial files; Readme.txt beside them is ignored.
    assert_eq!(summary["trials"], 308);
    assert_eq!(d["trials"], 308);
    assert_eq!(manifest["inputs"].as_array().unwrap().len(), 308);
    assert!(
        manifest["inputs"]
            .as_array()
            .unwrap()
            .iter()
            .all(|i| i["sha256"].as_str().unwrap().len() == 64)
    );
    assert_eq!(d["skipped_files"].as_array().unwrap().len(), 0);

    // trials.csv agrees with the golden per-trial counts and with the window formula.
    let csv = std::fs::read_to_string(dir.join("trials.csv")).unwrap();
    let mut rd = csv::Reader::from_reader(csv.as_bytes());
    let header = rd.headers().unwrap().clone();
    let col = |name: &str| header.iter().position(|h| h == name).unwrap();
    let mut total_kept = 0u64;
    let mut adl_windows = 0u64;
    let mut by_file = BTreeMap::new();
    for rec in rd.records() {
        let r = rec.unwrap();
        let resampled: u64 = r[col("resampled_rows")].parse().unwrap();
        let n_windows: u64 = r[col("n_windows")].parse().unwrap();
        let kept: u64 = r[col("kept_windows")].parse().unwrap();
        let raw: u64 = r[col("raw_rows")].parse().unwrap();
        assert_eq!(resampled, raw.div_ceil(10), "20 Hz from 200 Hz");
        let expect = if resampled >= 40 {
            (resampled - 40) / 10 + 1
        } else {
            0
        };
        assert_eq!(n_windows, expect);
        if r[col("activity")].starts_with('D') {
            assert_eq!(kept, n_windows, "ADL windows are all kept");
            adl_windows += kept;
        } else {
            assert!(kept <= n_windows);
        }
        total_kept += kept;
        let file = format!(
            "{}/{}_{}_{}.txt",
            &r[col("subject")],
            &r[col("activity")],
            &r[col("subject")],
            &r[col("trial")]
        );
        by_file.insert(file, (raw, resampled, n_windows, kept));
    }
    assert_eq!(by_file.len(), 308);
    let g = golden();
    for (name, want) in g.as_object().unwrap() {
        if name == "note" {
            continue;
        }
        let (raw, resampled, n_windows, kept) = by_file[name.as_str()];
        assert_eq!(raw, want["raw_rows"].as_u64().unwrap(), "{name}");
        assert_eq!(resampled, want["rows_20hz"].as_u64().unwrap(), "{name}");
        assert_eq!(n_windows, want["n_windows"].as_u64().unwrap(), "{name}");
        assert_eq!(
            kept,
            want["kept_windows"].as_array().unwrap().len() as u64,
            "{name}"
        );
    }

    // windows.parquet: one row per kept window, the contract's columns and counts.
    let df = read_windows(&dir);
    assert_eq!(df.height() as u64, total_kept);
    assert_eq!(summary["windows"].as_u64().unwrap(), total_kept);
    let names: Vec<String> = df
        .get_column_names()
        .iter()
        .map(|s| s.to_string())
        .collect();
    assert_eq!(
        names,
        [
            "subject",
            "age_group",
            "activity",
            "description",
            "trial",
            "start_row",
            "label",
            "split",
            "window"
        ]
    );
    assert_eq!(
        df.column("window").unwrap().dtype(),
        &DataType::Array(Box::new(DataType::Float32), 240)
    );
    assert_eq!(df.column("label").unwrap().dtype(), &DataType::UInt8);
    let labels: Vec<u8> = df
        .column("label")
        .unwrap()
        .u8()
        .unwrap()
        .into_no_null_iter()
        .collect();
    let activity = strs(&df, "activity");
    for (l, a) in labels.iter().zip(&activity) {
        assert_eq!(*l == 1, a.starts_with('F'));
    }
    assert_eq!(
        labels.iter().filter(|&&l| l == 0).count() as u64,
        adl_windows
    );
    let desc = strs(&df, "description");
    let i = activity.iter().position(|a| a == "D07").unwrap();
    assert!(desc[i].starts_with("Slowly sit in a half-height chair"));
    let ages = strs(&df, "age_group");
    let subjects = strs(&df, "subject");
    for (s, a) in subjects.iter().zip(&ages) {
        assert_eq!(a, if s == "SA01" { "young" } else { "elderly" });
    }

    // The kept fall windows start where the authors' rule says.
    let starts = start_rows(&df);
    for (name, want) in g.as_object().unwrap() {
        if name == "note" {
            continue;
        }
        let got: Vec<u32> = rows_of_trial(&df, name)
            .iter()
            .map(|&i| starts[i])
            .collect();
        let want: Vec<u32> = want["kept_windows"]
            .as_array()
            .unwrap()
            .iter()
            .map(|k| k.as_u64().unwrap() as u32 * 10)
            .collect();
        assert_eq!(got, want, "{name}");
    }

    // Subject split: every window of a subject is in the subject's split; per split × label
    // counts in the manifest equal the table's.
    let split = strs(&df, "split");
    let per_subject = &d["per_subject"];
    for (s, sp) in subjects.iter().zip(&split) {
        assert_eq!(per_subject[s]["split"].as_str().unwrap(), sp);
    }
    for sp in ["labeled", "d_train", "d_test"] {
        for (lname, lv) in [("fall", 1u8), ("adl", 0u8)] {
            let n = split
                .iter()
                .zip(&labels)
                .filter(|(s, l)| s.as_str() == sp && **l == lv)
                .count() as u64;
            assert_eq!(d["counts"][sp][lname].as_u64().unwrap(), n, "{sp} {lname}");
        }
    }
    assert_eq!(
        d["leakage"]["d_test_windows_sharing_a_trial_with_training"],
        0
    );
    assert_eq!(d["preprocessing"]["rate_hz"], 20.0);
    assert_eq!(d["preprocessing"]["resampling"], "linear");
    assert_eq!(d["preprocessing"]["window"], 40);

    // Scaler: fitted on L ∪ D_train, so those windows span exactly [-1, 1] per channel.
    let scaler = read_json(&dir.join("scaler.json"));
    assert_eq!(
        scaler["fitted_on"],
        serde_json::json!(["labeled", "d_train"])
    );
    assert_eq!(scaler["applied"], true);
    let mut lo = [f32::INFINITY; 6];
    let mut hi = [f32::NEG_INFINITY; 6];
    for (i, sp) in split.iter().enumerate() {
        if sp == "d_test" {
            continue;
        }
        for (k, v) in window_values(&df, i).iter().enumerate() {
            lo[k % 6] = lo[k % 6].min(*v);
            hi[k % 6] = hi[k % 6].max(*v);
        }
    }
    for c in 0..6 {
        assert!((lo[c] + 1.0).abs() < 1e-6, "channel {c} min {}", lo[c]);
        assert!((hi[c] - 1.0).abs() < 1e-6, "channel {c} max {}", hi[c]);
    }
}

/// The golden windows are pre-scaling values: run the paper's chain with every fall window
/// kept and --no-scale, and compare the first and last window of each golden trial (to f32
/// precision; the domain test checks the same windows in f64 to 1e-9).
#[test]
fn unscaled_windows_equal_the_authors_pipeline() {
    let t = CliTest::new();
    let golden_files = [
        "SA01/F01_SA01_R01.txt",
        "SA01/D07_SA01_R01.txt",
        "SE06/F05_SE06_R01.txt",
        "SA01/F07_SA01_R01.txt",
    ];
    let root = small_root(&t, &golden_files, &[]);
    t.cmd()
        .args(["sisfall-prep", "--no-scale", "--fall-windows", "all", "-q"])
        .args(["--rate", "20", "--resample", "linear", "--smooth", "ewm"])
        .args([
            "--ewm-span",
            "5",
            "--ewm-adjust",
            "false",
            "--window",
            "40",
            "--step",
            "10",
        ])
        .arg("--input")
        .arg(&root)
        .args(["--out", "prep"])
        .assert()
        .success();
    let dir = t.path("prep");
    let df = read_windows(&dir);
    assert_eq!(read_json(&dir.join("scaler.json"))["applied"], false);
    let g = golden();
    for name in golden_files {
        let want = &g[name];
        let rows = rows_of_trial(&df, name);
        assert_eq!(rows.len() as u64, want["n_windows"].as_u64().unwrap());
        for (key, row) in [("window0", rows[0]), ("window_last", *rows.last().unwrap())] {
            let got = window_values(&df, row);
            let exp: Vec<f64> = want[key]
                .as_array()
                .unwrap()
                .iter()
                .flat_map(|r| r.as_array().unwrap().iter().map(|v| v.as_f64().unwrap()))
                .collect();
            assert_eq!(got.len(), exp.len());
            for (k, (a, e)) in got.iter().zip(&exp).enumerate() {
                // f32 rounding of the f64 value: within one f32 ulp.
                let tol = e.abs() * f64::from(f32::EPSILON) + 1e-30;
                assert!(
                    (f64::from(*a) - e).abs() <= tol,
                    "{name} {key} value {k}: {a} vs {e}"
                );
            }
        }
    }
}

#[test]
fn same_seed_gives_identical_outputs_and_existing_output_needs_force() {
    let t = CliTest::new();
    let root = small_root(
        &t,
        &[
            "SA01/F01_SA01_R01.txt",
            "SA01/D07_SA01_R01.txt",
            "SE06/F05_SE06_R01.txt",
            "SE06/D07_SE06_R01.txt",
        ],
        &[],
    );
    for out in ["a", "b"] {
        t.cmd()
            .args(["sisfall-prep", "-q", "--out", out])
            .arg("--input")
            .arg(&root)
            .assert()
            .success();
    }
    for f in ["windows.parquet", "scaler.json", "trials.csv"] {
        assert_eq!(
            std::fs::read(t.path(&format!("a/{f}"))).unwrap(),
            std::fs::read(t.path(&format!("b/{f}"))).unwrap(),
            "{f}"
        );
    }
    t.cmd()
        .args(["sisfall-prep", "-q", "--out", "a"])
        .arg("--input")
        .arg(&root)
        .assert()
        .code(2)
        .stderr(predicate::str::contains("already exists"));
    t.cmd()
        .args(["sisfall-prep", "-q", "--out", "a", "--force", "--seed", "7"])
        .arg("--input")
        .arg(&root)
        .assert()
        .success();
}

const GOOD: &str = "  -9,-257,  -25,   84,  247,   27, -120, -987,   63;\n";

fn lines(n: usize) -> String {
    GOOD.repeat(n)
}

#[test]
fn malformed_files_exit_2_naming_file_and_line() {
    let cases: [(&str, String, &str); 5] = [
        (
            "SA01/D01_SA01_R01.txt",
            format!("{}  -9,-257,  -25,   84\n{}", lines(3), lines(2)),
            "line 4: expected 9 comma-separated values, found 4",
        ),
        (
            "SA01/D01_SA01_R01.txt",
            format!(
                "{}1,2,3,4,5,6,7,8,9,10;\r\n",
                lines(5).replace('\n', "\r\n")
            ),
            "line 6: expected 9 comma-separated values, found 10",
        ),
        (
            "SA01/D01_SA01_R01.txt",
            String::new(),
            "line 1: the file has no data rows",
        ),
        (
            "SA01/D01_SA01_R01.txt",
            format!("{}1,2,3,4,5,6,7,8,9\n", lines(2)),
            "line 3: missing the ';'",
        ),
        (
            "SA01/D20_SA01_R01.txt",
            lines(500),
            "unknown activity code \"D20\"",
        ),
    ];
    for (rel, text, message) in cases {
        let t = CliTest::new();
        let root = small_root(&t, &["SA01/D07_SA01_R01.txt"], &[(rel, &text)]);
        let name = rel.split('/').nth(1).unwrap();
        t.cmd()
            .args(["sisfall-prep", "-q", "--out", "prep"])
            .arg("--input")
            .arg(&root)
            .assert()
            .code(2)
            .stderr(predicate::str::starts_with("error: "))
            .stderr(predicate::str::contains(name))
            .stderr(predicate::str::contains(message));
        assert!(!t.path("prep").exists(), "no half-written output");
    }
}

#[test]
fn skip_bad_skips_counts_and_lists_and_short_trials_are_counted() {
    let t = CliTest::new();
    let root = small_root(
        &t,
        &["SA01/D07_SA01_R01.txt", "SA01/F01_SA01_R01.txt"],
        &[
            ("SA01/D01_SA01_R01.txt", &lines(0)),
            ("SA01/D02_SA01_R01.txt", &format!("{}1,2;\n", lines(4))),
            // 390 rows at 200 Hz = 39 rows at 20 Hz: shorter than one 40-row window.
            ("SA01/D03_SA01_R01.txt", &format!("{} \n", lines(390))),
            ("SA01/notes.md", "not a trial"),
        ],
    );
    let out = t
        .cmd()
        .args(["sisfall-prep", "--skip-bad", "--json", "--out", "prep"])
        .arg("--input")
        .arg(&root)
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(0));
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(
        stderr.contains("skipping SA01/D01_SA01_R01.txt"),
        "{stderr}"
    );
    let s = stdout_json(&out);
    assert_eq!(s["skipped_files"], 2);
    assert_eq!(s["trials"], 3);
    assert_eq!(s["short_trials"], 1);
    let d = read_json(&t.path("prep/manifest.json"))["details"].clone();
    let skipped: Vec<&str> = d["skipped_files"]
        .as_array()
        .unwrap()
        .iter()
        .map(|f| f["file"].as_str().unwrap())
        .collect();
    assert_eq!(skipped, ["SA01/D01_SA01_R01.txt", "SA01/D02_SA01_R01.txt"]);
    assert!(
        d["skipped_files"][1]["error"]
            .as_str()
            .unwrap()
            .contains("line 5")
    );
    assert_eq!(
        d["short_trials"],
        serde_json::json!(["SA01/D03_SA01_R01.txt"])
    );
    assert_eq!(d["ignored_files"], serde_json::json!(["SA01/notes.md"]));
    let csv = std::fs::read_to_string(t.path("prep/trials.csv")).unwrap();
    let short = csv.lines().find(|l| l.contains("D03")).unwrap();
    assert!(short.ends_with(",390,39,1.95,0,0,"), "{short}");
}

#[test]
fn window_split_is_leaky_and_the_leak_is_measured() {
    let t = CliTest::new();
    let root = small_root(
        &t,
        &[
            "SA01/D07_SA01_R01.txt",
            "SA01/D08_SA01_R01.txt",
            "SE06/D07_SE06_R01.txt",
        ],
        &[],
    );
    let out = t
        .cmd()
        .args([
            "sisfall-prep",
            "--split",
            "windows",
            "--json",
            "--out",
            "prep",
        ])
        .arg("--input")
        .arg(&root)
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(0));
    let s = stdout_json(&out);
    let leak = &s["leakage"];
    let test_windows = leak["d_test_windows"].as_u64().unwrap();
    assert!(test_windows > 0);
    assert!(
        leak["d_test_windows_overlapping_training_windows"]
            .as_u64()
            .unwrap()
            > 0
    );
    let df = read_windows(&t.path("prep"));
    let split = strs(&df, "split");
    assert_eq!(
        split.iter().filter(|s| *s == "d_test").count() as u64,
        test_windows
    );
    // A trial's windows land in several splits.
    let rows = rows_of_trial(&df, "SA01/D07_SA01_R01.txt");
    let kinds: std::collections::BTreeSet<&str> = rows.iter().map(|&i| split[i].as_str()).collect();
    assert!(kinds.len() >= 2, "{kinds:?}");
    let m = read_json(&t.path("prep/manifest.json"));
    assert!(
        m["details"]["split_warning"]
            .as_str()
            .unwrap()
            .contains("leaky")
    );
}

#[test]
fn poly_resampling_and_savgol_run_and_preset_refuses_processing_flags() {
    let t = CliTest::new();
    let root = small_root(&t, &["SA01/D07_SA01_R01.txt", "SE06/D07_SE06_R01.txt"], &[]);
    let out = t
        .cmd()
        .args(["sisfall-prep", "--resample", "poly", "--rate", "50"])
        .args([
            "--smooth",
            "ewm,savgol",
            "--accel",
            "mma8451q",
            "--window",
            "100",
        ])
        .args(["--step", "50", "--json", "--no-scale", "--out", "prep"])
        .arg("--input")
        .arg(&root)
        .output()
        .unwrap();
    assert_eq!(
        out.status.code(),
        Some(0),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let csv = std::fs::read_to_string(t.path("prep/trials.csv")).unwrap();
    // 2400 rows at 200 Hz -> 600 at 50 Hz -> (600 - 100) / 50 + 1 = 11 windows.
    assert!(
        csv.lines()
            .nth(1)
            .unwrap()
            .ends_with(",2400,600,12.0,11,11,"),
        "{csv}"
    );
    let m = read_json(&t.path("prep/manifest.json"));
    let smoothing = &m["details"]["preprocessing"]["smoothing"];
    assert_eq!(smoothing[0]["filter"], "ewm");
    assert_eq!(smoothing[1]["filter"], "savgol");
    assert_eq!(m["details"]["preprocessing"]["accel"], "mma8451q");
    let df = read_windows(&t.path("prep"));
    // Sitting still at the start, the MMA8451Q reads about 1 g along y (row 50 of the first
    // window, clear of the zero-padded edge that resample_poly attenuates).
    let w = window_values(&df, 0);
    assert_eq!(w.len(), 600);
    assert!((w[50 * 6 + 1].abs() - 1.0).abs() < 0.2, "{}", w[50 * 6 + 1]);
    assert!(
        w[1].abs() < w[50 * 6 + 1].abs(),
        "edge attenuation of the zero padding"
    );

    t.cmd()
        .args([
            "sisfall-prep",
            "--preset",
            "paper",
            "--rate",
            "50",
            "--out",
            "x",
        ])
        .arg("--input")
        .arg(&root)
        .assert()
        .code(2)
        .stderr(predicate::str::contains("cannot be used with"));
    t.cmd()
        .args([
            "sisfall-prep",
            "--resample",
            "poly",
            "--rate",
            "3.14159",
            "--out",
            "x",
        ])
        .arg("--input")
        .arg(&root)
        .assert()
        .code(2)
        .stderr(predicate::str::contains("--rate"));
}

/// The real dataset's SA15/ holds D17_SE15_R0n.txt (SA15's car trials, misnamed): the folder
/// decides the subject and the mismatch is listed.
#[test]
fn folder_names_the_subject_when_the_file_name_disagrees() {
    let t = CliTest::new();
    let root = small_root(&t, &["SA01/D07_SA01_R01.txt", "SE06/D07_SE06_R01.txt"], &[]);
    std::fs::create_dir_all(root.join("SA15")).unwrap();
    std::fs::copy(
        subset().join("SA01/D08_SA01_R01.txt"),
        root.join("SA15/D17_SE15_R01.txt"),
    )
    .unwrap();
    let out = t
        .cmd()
        .args(["sisfall-prep", "--out", "prep"])
        .arg("--input")
        .arg(&root)
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(0));
    assert!(String::from_utf8_lossy(&out.stderr).contains("SA15/D17_SE15_R01.txt"));
    let m = read_json(&t.path("prep/manifest.json"));
    let mm = &m["details"]["subject_name_mismatches"][0];
    assert_eq!(mm["subject_in_name"], "SE15");
    assert_eq!(mm["subject_used"], "SA15");
    assert_eq!(m["details"]["per_subject"]["SA15"]["age_group"], "young");
    let df = read_windows(&t.path("prep"));
    let rows = rows_of_trial(&df, "SA15/D17_SA15_R01.txt");
    assert!(!rows.is_empty());
    let ages = strs(&df, "age_group");
    assert!(rows.iter().all(|&i| ages[i] == "young"));

    // A folder that is not a SisFall subject is an error.
    std::fs::create_dir_all(root.join("SX99")).unwrap();
    std::fs::copy(
        subset().join("SA01/D08_SA01_R01.txt"),
        root.join("SX99/D08_SA01_R01.txt"),
    )
    .unwrap();
    t.cmd()
        .args(["sisfall-prep", "--out", "prep2"])
        .arg("--input")
        .arg(&root)
        .assert()
        .code(2)
        .stderr(predicate::str::contains("unknown subject \"SX99\""));
}
