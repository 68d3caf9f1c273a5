//! The authors' protocol (issue 14) end to end on the two real subjects of
//! `../shared/data/sisfall/subset` (SA01, SE06): `sisfall-prep --preset authors` then
//! `fl-sim --preset authors`, the streaming evaluation and the reuse of a saved model.

use std::collections::BTreeMap;
use std::path::Path;

use falltool::fl::{Split, WindowSet};

use crate::common::{CliTest, assert_success, prep_subset, read_json, shared};

fn windows(path: &Path) -> WindowSet {
    falltool::formats::windows::read(path, None).unwrap().set
}

fn prep_authors(t: &CliTest) -> std::path::PathBuf {
    prep_subset(t, "authors", "prep")
}

fn fl_sim(t: &CliTest, prep: &Path, out: &str, extra: &[&str]) -> serde_json::Value {
    let o = t
        .cmd()
        .args(["fl-sim", "--quiet", "--data"])
        .arg(prep)
        .args(["--out", out, "--rounds", "2", "--classifier-epochs", "3"])
        .args(extra)
        .output()
        .unwrap();
    assert_success(&o);
    read_json(&t.path(&format!("{out}/metrics.json")))
}

#[test]
fn sisfall_prep_splits_scales_and_streams_like_the_authors_code() {
    let t = CliTest::new();
    let prep = prep_authors(&t);
    let manifest = read_json(&prep.join("manifest.json"));
    let d = &manifest["details"];
    assert_eq!(d["split"], "authors");
    // scikit-learn's split of the user numbers [1, 29] puts SE06 (29) in the 40 % part, L.
    assert_eq!(
        d["subjects_by_split"]["labeled"],
        serde_json::json!(["SE06"])
    );
    assert_eq!(
        d["subjects_by_split"]["d_train"],
        serde_json::json!(["SA01"])
    );
    assert_eq!(
        d["subjects_by_split"]["d_test"],
        serde_json::json!(["SA01"])
    );

    let set = windows(&prep.join("windows.parquet"));
    let count = |split: Split, label: u8| {
        set.meta
            .iter()
            .filter(|m| m.split == split && m.label == label)
            .count()
    };
    // D_test: ⌈15 %⌉ of SA01's ADL windows and none of its falls.
    let adl_d = count(Split::DTrain, 0) + count(Split::DTest, 0);
    assert_eq!(
        count(Split::DTest, 0),
        (adl_d as f64 * 0.15).ceil() as usize
    );
    assert_eq!(count(Split::DTest, 1), 0);
    assert!(count(Split::DTrain, 1) > 0);

    // The scaler is fitted on D: D's windows span exactly [-1, 1] in every channel.
    let scaler = read_json(&prep.join("scaler.json"));
    assert_eq!(
        scaler["fitted_on"],
        serde_json::json!(["d_train", "d_test"])
    );
    let width = set.window * set.channels;
    for c in 0..set.channels {
        let (mut lo, mut hi) = (f32::INFINITY, f32::NEG_INFINITY);
        for (i, m) in set.meta.iter().enumerate() {
            if m.split != Split::Labeled {
                for v in set.values[i * width..(i + 1) * width]
                    .iter()
                    .skip(c)
                    .step_by(set.channels)
                {
                    lo = lo.min(*v);
                    hi = hi.max(*v);
                }
            }
        }
        assert!(
            (lo + 1.0).abs() < 1e-6 && (hi - 1.0).abs() < 1e-6,
            "channel {c}: {lo}..{hi}"
        );
    }

    // fall_trials.parquet: every window of every fall trial (trials.csv's n_windows), a
    // superset of the kept ones, each fall trial with an impact inside the recording.
    let falls = windows(&prep.join("fall_trials.parquet"));
    let csv = std::fs::read_to_string(prep.join("trials.csv")).unwrap();
    let mut rows = csv.lines();
    let header: Vec<&str> = rows.next().unwrap().split(',').collect();
    let col = |name: &str| header.iter().position(|h| *h == name).unwrap();
    let mut fall_windows = 0;
    let mut impacts = 0;
    for line in rows {
        let r: Vec<&str> = line.split(',').collect();
        if r[col("activity")].starts_with('F') {
            fall_windows += r[col("n_windows")].parse::<usize>().unwrap();
            let impact: f64 = r[col("impact_s")].parse().unwrap();
            let duration: f64 = r[col("duration_s")].parse().unwrap();
            assert!((0.0..=duration).contains(&impact), "{line}");
            impacts += 1;
        } else {
            assert_eq!(r[col("impact_s")], "", "{line}");
        }
    }
    assert_eq!(falls.len(), fall_windows);
    assert!(falls.len() > set.meta.iter().filter(|m| m.label == 1).count());
    assert!(falls.meta.iter().all(|m| m.label == 1));
    let mut kept: BTreeMap<(&str, &str, &str), Vec<u32>> = BTreeMap::new();
    for m in set.meta.iter().filter(|m| m.label == 1) {
        kept.entry((&m.subject, &m.activity, &m.trial))
            .or_default()
            .push(m.start_row);
    }
    assert_eq!(kept.len(), impacts);
    for m in &falls.meta {
        let key = (m.subject.as_str(), m.activity.as_str(), m.trial.as_str());
        assert!(kept.contains_key(&key), "{key:?} has no kept window");
    }
}

#[test]
fn fl_sim_preset_trains_their_effective_model_and_evaluates_the_stream() {
    let t = CliTest::new();
    let prep = prep_authors(&t);
    let m = fl_sim(&t, &prep, "run", &["--preset", "authors"]);
    let cfg = read_json(&t.path("run/model/config.json"));
    assert_eq!(cfg["architecture"]["l2"], 0.0);
    assert_eq!(
        cfg["architecture"]["classifier_units"],
        serde_json::json!([256, 64])
    );
    assert_eq!(
        cfg["architecture"]["encoder_units"],
        serde_json::json!([64, 32])
    );
    assert_eq!(m["network"]["l2"], 0.0);
    let params = &read_json(&t.path("run/manifest.json"))["parameters"];
    assert_eq!(params["preset"], "authors");
    assert_eq!(params["batch_size"], 256);

    // Every convention is reported, consistent with the confusion matrix.
    assert_eq!(m["paper_convention"], "adl_positive");
    let w = &m["d"]["window"];
    let c: Vec<Vec<f64>> = serde_json::from_value(w["confusion"].clone()).unwrap();
    let (tn, fp, fn_, tp) = (c[0][0], c[0][1], c[1][0], c[1][1]);
    crate::common::approx(
        w["adl_positive"]["recall"].as_f64().unwrap(),
        tn / (tn + fp),
        1e-12,
    );
    crate::common::approx(
        w["adl_positive"]["precision"].as_f64().unwrap(),
        tn / (tn + fn_),
        1e-12,
    );
    crate::common::approx(
        w["fall_positive"]["recall"].as_f64().unwrap(),
        tp / (tp + fn_),
        1e-12,
    );
    crate::common::approx(
        w["weighted"]["recall"].as_f64().unwrap(),
        w["accuracy"].as_f64().unwrap(),
        1e-12,
    );

    // The stream: all 75 of SA01's fall trials and its 79 ADL trials, one events.csv row each.
    let s = &m["d"]["streaming"];
    assert_eq!(s["overall"]["fall_trials"], 75);
    assert_eq!(s["overall"]["adl_trials"], 79);
    assert_eq!(s["settings"]["debounce"]["k"], 2);
    let events = std::fs::read_to_string(t.path("run/events.csv")).unwrap();
    assert_eq!(events.lines().count(), 1 + 75 + 79);
    let detected = events
        .lines()
        .filter(|l| l.split(',').nth(8) == Some("true"))
        .count();
    assert_eq!(
        detected as u64,
        s["overall"]["fall_trials_detected"].as_u64().unwrap()
    );

    // An explicit flag overrides the preset.
    fl_sim(&t, &prep, "l2", &["--preset", "authors", "--l2", "0.01"]);
    let cfg = read_json(&t.path("l2/model/config.json"));
    assert_eq!(cfg["architecture"]["l2"], 0.01);

    // Reusing the saved model reproduces the run: only evaluating, or retraining the
    // classifier on the saved autoencoder with the same seed.
    let again = fl_sim(
        &t,
        &prep,
        "eval",
        &["--evaluate-model", t.path("run").to_str().unwrap()],
    );
    assert_eq!(again["d"], m["d"]);
    assert_eq!(
        std::fs::read_to_string(t.path("eval/events.csv")).unwrap(),
        events
    );
    let retrained = fl_sim(
        &t,
        &prep,
        "clf",
        &[
            "--preset",
            "authors",
            "--autoencoder",
            t.path("run/model").to_str().unwrap(),
        ],
    );
    assert_eq!(retrained["d"], m["d"]);
    assert!(retrained["rounds"].as_array().unwrap().is_empty());

    // Bare weights (a safetensors file, as a Flower run's arrays are too) of the architecture
    // the flags describe: the same classifier, bit for bit.
    let bare = fl_sim(
        &t,
        &prep,
        "bare",
        &[
            "--preset",
            "authors",
            "--autoencoder",
            t.path("run/model/autoencoder.safetensors")
                .to_str()
                .unwrap(),
        ],
    );
    assert_eq!(bare["d"], m["d"]);
    assert_eq!(
        std::fs::read(t.path("bare/model/classifier.safetensors")).unwrap(),
        std::fs::read(t.path("run/model/classifier.safetensors")).unwrap()
    );
}

#[test]
fn a_prep_folder_without_the_authors_split_is_warned_about() {
    let t = CliTest::new();
    let out = t.path("prep");
    let o = t
        .cmd()
        .args(["sisfall-prep", "--quiet", "--preset", "paper", "--input"])
        .arg(shared("data/sisfall/subset"))
        .arg("--out")
        .arg(&out)
        .output()
        .unwrap();
    assert!(o.status.success());
    let o = t
        .cmd()
        .args(["fl-sim", "--data"])
        .arg(&out)
        .args(["--out", "run", "--preset", "authors", "--quick"])
        .output()
        .unwrap();
    assert_success(&o);
    let stderr = String::from_utf8_lossy(&o.stderr);
    assert!(
        stderr.contains("--preset authors on data split \"subjects\""),
        "{stderr}"
    );
}

#[test]
fn classifier_and_reuse_flags_refuse_what_cannot_work() {
    let t = CliTest::new();
    let prep = prep_authors(&t);
    let fails = |extra: &[&str], needle: &str| {
        let o = t
            .cmd()
            .args(["fl-sim", "--quiet", "--data"])
            .arg(&prep)
            .args(["--out", "bad", "--quick"])
            .args(extra)
            .output()
            .unwrap();
        assert_eq!(o.status.code(), Some(2), "{extra:?}");
        let err = String::from_utf8_lossy(&o.stderr);
        assert!(err.contains(needle), "{extra:?}: {err}");
        assert!(!t.path("bad").exists());
    };
    // L is one subject (SE06) here.
    fails(
        &["--validation-subjects", "1"],
        "--validation-subjects 1 leaves no subject of L's 1",
    );
    fails(
        &["--validation-subjects", "1", "--patience", "0"],
        "--patience",
    );
    fails(
        &["--threshold", "1.5"],
        "--threshold 1.5 must be a probability",
    );
    // A model trained on 40-row windows cannot evaluate 20-row ones.
    fl_sim(&t, &prep, "run", &[]);
    let short = t.path("short");
    let o = t
        .cmd()
        .args(["sisfall-prep", "--quiet", "--window", "20", "--input"])
        .arg(shared("data/sisfall/subset"))
        .arg("--out")
        .arg(&short)
        .output()
        .unwrap();
    assert_success(&o);
    let o = t
        .cmd()
        .args(["fl-sim", "--quiet", "--data"])
        .arg(&short)
        .args(["--out", "bad", "--evaluate-model", "run"])
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(2));
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        err.contains("was trained on windows of 40×6 values") && err.contains("has 20×6"),
        "{err}"
    );
    assert!(!t.path("bad").exists());
    // A model folder brings its architecture; bare weights must fit the flags'.
    fails(
        &[
            "--autoencoder",
            t.path("run").to_str().unwrap(),
            "--lstm-units",
            "32",
        ],
        "its architecture is the folder's",
    );
    let weights = t.path("run/model/autoencoder.safetensors");
    fails(
        &[
            "--autoencoder",
            weights.to_str().unwrap(),
            "--lstm-units",
            "32",
        ],
        "does not fit the architecture of --lstm-units 32 --latent-units 32",
    );
    fails(&["--proximal-mu=-1"], "--proximal-mu -1 must be");
}

/// The column `column` of a per-trial CSV (falltool's `trials.csv`, or
/// `cli-tests/fixtures/authors_int16/trials.csv`: pandas 2.0.3 running the authors' loading
/// steps, `bench/sisfall/authors_int16.py`), by `SUBJECT/ACTIVITY_TRIAL`.
fn trial_counts(path: &Path, column: &str) -> BTreeMap<String, u64> {
    let mut reader = csv::Reader::from_path(path).unwrap();
    let headers = reader.headers().unwrap().clone();
    let at = |name: &str| headers.iter().position(|h| h == name).unwrap();
    let (subject, activity, trial, count) =
        (at("subject"), at("activity"), at("trial"), at(column));
    reader
        .records()
        .map(|r| {
            let r = r.unwrap();
            let name = format!("{}/{}_{}", &r[subject], &r[activity], &r[trial]);
            (name, r[count].parse().unwrap())
        })
        .collect()
}

#[test]
fn authors_exact_counts_the_windows_pandas_made_of_the_authors_code() {
    let t = CliTest::new();
    let exact = prep_subset(&t, "authors-exact", "exact");
    let manifest = read_json(&exact.join("manifest.json"));
    let chain = &manifest["details"]["preprocessing"];
    assert_eq!(chain["resampling"], "linear-int16", "{chain}");
    assert_eq!(chain["fall_windows"]["rule"], "momentum-both", "{chain}");
    assert_eq!(manifest["details"]["split"], "authors");

    // The same trials without the overflow: plain linear stamps, the same fall rule.
    let unwrapped = t.path("unwrapped");
    let o = t
        .cmd()
        .args([
            "sisfall-prep",
            "--quiet",
            "--split",
            "authors",
            "--scaler-fit",
            "d",
        ])
        .args(["--fall-windows", "momentum-both", "--input"])
        .arg(shared("data/sisfall/subset"))
        .arg("--out")
        .arg(&unwrapped)
        .output()
        .unwrap();
    assert_success(&o);

    let pandas =
        Path::new(env!("CARGO_MANIFEST_DIR")).join("cli-tests/fixtures/authors_int16/trials.csv");
    for (prep, suffix) in [(&exact, "int16"), (&unwrapped, "int32")] {
        let ours_windows = trial_counts(&prep.join("trials.csv"), "n_windows");
        let ours_kept = trial_counts(&prep.join("trials.csv"), "kept_windows");
        assert_eq!(ours_windows.len(), 308);
        let theirs_windows = trial_counts(&pandas, &format!("windows_{suffix}"));
        let theirs_kept = trial_counts(&pandas, &format!("kept_{suffix}"));
        for (trial, n) in &ours_windows {
            assert_eq!(
                Some(n),
                theirs_windows.get(trial),
                "{suffix} windows of {trial}"
            );
            assert_eq!(
                theirs_kept.get(trial),
                ours_kept.get(trial),
                "{suffix} kept windows of {trial}"
            );
        }
    }
    // The 100 s walking and jogging trials (D01–D04) are the ones that wrap.
    let exact_windows = trial_counts(&exact.join("trials.csv"), "n_windows");
    let plain_windows = trial_counts(&unwrapped.join("trials.csv"), "n_windows");
    let wrapped: Vec<&String> = exact_windows
        .iter()
        .filter(|(trial, n)| plain_windows[*trial] != **n)
        .map(|(trial, _)| trial)
        .collect();
    assert_eq!(wrapped.len(), 8, "{wrapped:?}");
    assert!(wrapped.iter().all(|t| t.contains("/D0")), "{wrapped:?}");
    assert!(
        wrapped.iter().all(|t| exact_windows[*t] == 128),
        "{exact_windows:?}"
    );
}
