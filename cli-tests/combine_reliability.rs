//! `falltool combine-reliability`.

use crate::common::{CliTest, approx, assert_success, read_json, repo, stdout_json};
use predicates::prelude::*;

fn reference() -> serde_json::Value {
    read_json(&repo().join("cli-tests/fixtures/reliability_reference.json"))
}

#[test]
fn paper_inputs_give_the_paper_figure_and_the_corrected_ones() {
    let t = CliTest::new();
    let out = t
        .cmd()
        .args(["combine-reliability", "--paper", "--json"])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(0));
    let r = stdout_json(&out);
    approx(r["all_stages_fail"].as_f64().unwrap(), 1.486e-5, 5e-9);
    approx(
        r["paper_combined_accuracy"].as_f64().unwrap(),
        0.999985,
        1e-6,
    );
    let policies = r["policies"].as_array().unwrap();
    let by_name = |n: &str| {
        policies
            .iter()
            .find(|p| p["policy"] == n)
            .unwrap_or_else(|| panic!("no policy {n}"))
    };
    approx(by_name("strict")["recall"].as_f64().unwrap(), 0.9077, 5e-5);
    approx(by_name("escalate")["recall"].as_f64().unwrap(), 0.957, 5e-4);
    // retries=3: P_n,eff = 1 - 0.05^3.
    let p_eff = 1.0 - 0.05f64.powi(3);
    approx(
        by_name("retries=3")["recall"].as_f64().unwrap(),
        0.9919 * p_eff * 0.9633,
        1e-12,
    );
    // 172,800 windows a day at 20 Hz, step 10.
    approx(
        r["non_fall_triggers_per_day"].as_f64().unwrap(),
        172_800.0 * 0.0081,
        1e-6,
    );
    approx(
        by_name("strict")["false_alarms_per_day"].as_f64().unwrap(),
        172_800.0 * 0.0081 * 0.95 * 0.0367,
        1e-6,
    );
}

#[test]
fn paper_table_snapshot() {
    let t = CliTest::new();
    let out = t
        .cmd()
        .args(["combine-reliability", "--paper"])
        .output()
        .unwrap();
    assert!(out.status.success());
    let text = String::from_utf8(out.stdout).unwrap();
    assert!(text.contains("P(all stages fail)"));
    t.insta_settings()
        .bind(|| insta::assert_snapshot!("combine_reliability_paper", text));
}

#[test]
fn rate_per_day_from_50hz() {
    let t = CliTest::new();
    let out = t
        .cmd()
        .args([
            "combine-reliability",
            "--stage",
            "detector:sensitivity=0.99,specificity=0.999",
            "--stage",
            "navigation:success=0.9",
            "--stage",
            "confirmer:sensitivity=0.95,specificity=0.9",
            "--rate-hz",
            "50",
            "--step",
            "10",
            "--policy",
            "strict",
            "--json",
        ])
        .output()
        .unwrap();
    assert_success(&out);
    let r = stdout_json(&out);
    approx(
        r["non_fall_triggers_per_day"].as_f64().unwrap(),
        432.0,
        1e-9,
    );
    approx(
        r["policies"][0]["false_alarms_per_day"].as_f64().unwrap(),
        432_000.0 * 0.001 * 0.9 * 0.1,
        1e-9,
    );
    approx(
        r["policies"][0]["recall"].as_f64().unwrap(),
        0.99 * 0.9 * 0.95,
        1e-12,
    );
}

fn counts_chain_args() -> Vec<String> {
    let f = reference();
    let c = &f["chain"];
    let d = &c["detector"];
    let n = &c["navigation"];
    let k = &c["confirmer"];
    vec![
        "combine-reliability".into(),
        "--stage".into(),
        format!(
            "detector:tp={},fn={},tn={},fp={}",
            d["tp"], d["fn"], d["tn"], d["fp"]
        ),
        "--stage".into(),
        format!(
            "navigation:successes={},trials={}",
            n["successes"], n["trials"]
        ),
        "--stage".into(),
        format!(
            "confirmer:tp={},fn={},tn={},fp={}",
            k["tp"], k["fn"], k["tn"], k["fp"]
        ),
        "--triggers-per-day".into(),
        c["triggers_per_day"].to_string(),
        "--policy".into(),
        "strict".into(),
        "--policy".into(),
        "escalate".into(),
        "--draws".into(),
        "200000".into(),
        "--json".into(),
    ]
}

#[test]
fn intervals_match_an_independent_scipy_calculation() {
    let f = reference();
    let t = CliTest::new();
    let out = t.cmd().args(counts_chain_args()).output().unwrap();
    assert_success(&out);
    let r = stdout_json(&out);

    // Wilson intervals of the detector's sensitivity (972/980) and navigation (57/60).
    let wilson = f["wilson"].as_array().unwrap();
    let det = &r["stages"][0]["pass_on_fall_wilson95"];
    approx(
        det["low"].as_f64().unwrap(),
        wilson[0]["low"].as_f64().unwrap(),
        1e-12,
    );
    approx(
        det["high"].as_f64().unwrap(),
        wilson[0]["high"].as_f64().unwrap(),
        1e-12,
    );
    let nav = &r["stages"][1]["pass_on_fall_wilson95"];
    approx(
        nav["low"].as_f64().unwrap(),
        wilson[1]["low"].as_f64().unwrap(),
        1e-12,
    );
    approx(
        nav["high"].as_f64().unwrap(),
        wilson[1]["high"].as_f64().unwrap(),
        1e-12,
    );

    // Monte Carlo medians and 95 % intervals agree with SciPy's to Monte Carlo error.
    for (i, policy) in ["strict", "escalate"].iter().enumerate() {
        let mine = &r["policies"][i];
        assert_eq!(mine["policy"], *policy);
        let theirs = &f["chain"][policy];
        for (key, tol) in [("recall", 1.5e-3), ("false_alarms_per_day", 4e-3)] {
            let m = &mine[format!("{key}_interval")];
            let t = &theirs[key];
            for q in ["median", "low95", "high95"] {
                approx(m[q].as_f64().unwrap(), t[q].as_f64().unwrap(), tol);
            }
        }
    }
    // The point estimate is the product of the observed rates.
    approx(
        r["policies"][0]["recall"].as_f64().unwrap(),
        (972.0 / 980.0) * (57.0 / 60.0) * (190.0 / 200.0),
        1e-12,
    );
}

#[test]
fn same_seed_same_bytes_other_seed_other_draws() {
    let t = CliTest::new();
    let run = |dir: &str, seed: &str| {
        let mut args = counts_chain_args();
        args.extend(["--seed".into(), seed.into(), "--out".into(), dir.into()]);
        t.cmd().args(&args).assert().success();
        std::fs::read(t.path(dir).join("report.json")).unwrap()
    };
    let a = run("a", "1");
    let b = run("b", "1");
    let c = run("c", "2");
    assert_eq!(a, b);
    assert_ne!(a, c);
    let m = read_json(&t.path("a/manifest.json"));
    assert_eq!(m["subcommand"], "combine-reliability");
    assert_eq!(m["seed"], 1);
    assert_eq!(m["parameters"]["draws"], 200000);
    assert!(m["finished_at"].is_string());
}

#[test]
fn out_folder_is_not_overwritten_without_force() {
    let t = CliTest::new();
    t.cmd()
        .args(["combine-reliability", "--paper", "--out", "r"])
        .assert()
        .success();
    std::fs::write(t.path("r/keep.txt"), "mine").unwrap();
    t.cmd()
        .args(["combine-reliability", "--paper", "--out", "r"])
        .assert()
        .code(2)
        .stderr(predicate::str::contains("already exists"));
    assert!(t.path("r/keep.txt").exists());
    t.cmd()
        .args(["combine-reliability", "--paper", "--out", "r", "--force"])
        .assert()
        .success();
    assert!(!t.path("r/keep.txt").exists());
    assert!(t.path("r/report.json").exists());
}

#[test]
fn requested_checks_exit_1_when_they_fail() {
    let t = CliTest::new();
    t.cmd()
        .args([
            "combine-reliability",
            "--paper",
            "--policy",
            "strict",
            "--min-recall",
            "0.95",
        ])
        .assert()
        .code(1)
        .stderr(predicate::str::contains("strict: recall 0.9077 < 0.95"));
    t.cmd()
        .args([
            "combine-reliability",
            "--paper",
            "--policy",
            "escalate",
            "--min-recall",
            "0.95",
        ])
        .assert()
        .success();
    t.cmd()
        .args([
            "combine-reliability",
            "--paper",
            "--policy",
            "strict",
            "--max-false-alarms-per-day",
            "1",
        ])
        .assert()
        .code(1)
        .stderr(predicate::str::contains("false alarms per day"));
}

#[test]
fn stages_file_in_toml_and_json() {
    let t = CliTest::new();
    t.write(
        "s.toml",
        r#"
[[stages]]
name = "imu"
role = "detector"
tp = 99
fn = 1
tn = 990
fp = 10

[[stages]]
role = "navigation"
success = 0.9

[[stages]]
role = "confirmer"
sensitivity = 0.95
specificity = 0.9

[load]
triggers_per_day = 2
"#,
    );
    t.write(
        "s.json",
        r#"{"stages": [
            {"name": "imu", "role": "detector", "tp": 99, "fn": 1, "tn": 990, "fp": 10},
            {"role": "navigation", "success": 0.9},
            {"role": "confirmer", "sensitivity": 0.95, "specificity": 0.9}],
           "load": {"triggers_per_day": 2}}"#,
    );
    let run = |f: &str| {
        let out = t
            .cmd()
            .args([
                "combine-reliability",
                "--input",
                f,
                "--policy",
                "strict",
                "--json",
                "--draws",
                "1000",
            ])
            .output()
            .unwrap();
        assert_success(&out);
        stdout_json(&out)
    };
    let a = run("s.toml");
    let b = run("s.json");
    assert_eq!(a, b);
    approx(
        a["policies"][0]["recall"].as_f64().unwrap(),
        0.99 * 0.9 * 0.95,
        1e-12,
    );
    approx(
        a["policies"][0]["false_alarms_per_day"].as_f64().unwrap(),
        2.0 * 0.9 * 0.1,
        1e-12,
    );
    assert_eq!(a["stages"][0]["name"], "imu");
}

fn expect_error(t: &CliTest, args: &[&str], needle: &str) {
    t.cmd()
        .arg("combine-reliability")
        .args(args)
        .assert()
        .code(2)
        .stderr(predicate::str::starts_with("error: "))
        .stderr(predicate::str::contains(needle));
}

#[test]
fn bad_input_names_the_offending_field() {
    let t = CliTest::new();
    expect_error(
        &t,
        &["--stage", "detector:sensitivity=-0.1,specificity=0.9"],
        "stages[0].sensitivity: -0.1 is not a probability",
    );
    expect_error(
        &t,
        &[
            "--stage",
            "detector:sensitivity=0.9,specificity=0.9",
            "--stage",
            "navigation:success=1.5",
        ],
        "stages[1].success: 1.5 is not a probability",
    );
    expect_error(
        &t,
        &["--stage", "navigation:successes=0,trials=0"],
        "stages[0].trials: zero trials",
    );
    expect_error(
        &t,
        &["--stage", "confirmer:tp=0,fn=0,tn=5,fp=1"],
        "stages[0].tp + stages[0].fn: zero trials",
    );
    expect_error(
        &t,
        &["--stage", "teleporter:success=0.5"],
        "unknown role `teleporter`",
    );
    expect_error(
        &t,
        &["--stage", "navigation:speed=3"],
        "unknown field `speed`",
    );
    expect_error(&t, &[], "no stages were given");
    t.write(
        "bad.toml",
        "[[stages]]\nrole = \"navigation\"\nsuccess = 0.9\nsucess_rate = 0.8\n",
    );
    expect_error(&t, &["--input", "bad.toml"], "unknown field `sucess_rate`");
    t.write(
        "bad.json",
        r#"{"stages": [{"role": "detector", "accuracy": 0.9, "colour": 1}]}"#,
    );
    expect_error(&t, &["--input", "bad.json"], "unknown field `colour`");
    expect_error(
        &t,
        &["--input", "missing.toml"],
        "cannot open input missing.toml",
    );
    expect_error(
        &t,
        &["--paper", "--policy", "lenient"],
        "unknown policy `lenient`",
    );
}

#[test]
fn manifest_snapshot_with_paths_and_times_filtered() {
    let t = CliTest::new();
    let input = t.write(
        "stages.toml",
        "[[stages]]\nrole = \"detector\"\nsensitivity = 0.99\nspecificity = 0.98\n\n\
         [[stages]]\nrole = \"navigation\"\nsuccesses = 9\ntrials = 10\n",
    );
    t.cmd()
        .args([
            "combine-reliability",
            "--quiet",
            "--draws",
            "100",
            "--out",
            "r",
            "--input",
        ])
        .arg(&input)
        .assert()
        .success();
    let manifest = std::fs::read_to_string(t.path("r/manifest.json")).unwrap();
    let mut settings = t.insta_settings();
    settings.add_filter(
        r#""(started|finished)_at": "[^"]+""#,
        r#""${1}_at": "[TIME]""#,
    );
    settings.add_filter(r#""version": "[^"]+""#, r#""version": "[VERSION]""#);
    settings.add_filter(r#""/[^"]*/falltool""#, r#""[BIN]""#);
    settings.bind(|| insta::assert_snapshot!("combine_reliability_manifest", manifest));
}
