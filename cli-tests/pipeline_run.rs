//! pipeline-run: the shipped sample scenarios (real SisFall trials, calib2021 RSSI and map, the
//! YOLOv8 fall model) replayed end to end, and bad scenarios rejected.

// Tests that need the tract engine run only in a build with it (CI: --all-features).
#![cfg_attr(not(feature = "tract"), allow(dead_code, unused_imports))]

use std::path::{Path, PathBuf};

use predicates::prelude::*;
use serde_json::Value;

use crate::common::{
    CliTest, fall_model, onnxruntime_library, read_json, repo, shared, stdout_json,
};

pub(crate) fn sample(rel: &str) -> PathBuf {
    repo().join("sample-data").join(rel)
}

/// The demo's localizer: a random forest on calib2021's merged fingerprint table.
pub(crate) fn train_localizer(t: &CliTest) -> PathBuf {
    t.cmd()
        .arg("train-localizer")
        .arg("--fingerprint")
        .arg(sample("calib2021/calibration_df.csv"))
        .args(["--x-col", "x", "--y-col", "y", "--rssi-cols", "rssi_*"])
        .args(["--models", "random-forest", "--out", "L", "-q"])
        .assert()
        .success();
    t.path("L")
}

fn pipeline(
    t: &CliTest,
    scenario: &Path,
    localizer: &Path,
    model: &Path,
    out: &str,
) -> assert_cmd::Command {
    let mut cmd = t.cmd();
    if let Some(lib) = onnxruntime_library() {
        cmd.env("ORT_DYLIB_PATH", lib);
    }
    cmd.arg("pipeline-run")
        .arg("--scenario")
        .arg(scenario)
        .arg("--shared")
        .arg(shared(""))
        .arg("--detector")
        .arg(sample("pipeline/detector"))
        .arg("--localizer")
        .arg(localizer)
        .arg("--vision-model")
        .arg(model)
        .args(["--out", out, "-q"]);
    cmd
}

fn scenario<'a>(outcomes: &'a Value, name: &str) -> &'a Value {
    outcomes
        .as_array()
        .unwrap()
        .iter()
        .find(|o| o["scenario"] == name)
        .unwrap_or_else(|| panic!("no scenario {name}"))
}

/// events.jsonl without the measured latencies (the only field that differs between runs).
fn events_without_latency(path: &Path) -> Vec<Value> {
    std::fs::read_to_string(path)
        .unwrap()
        .lines()
        .map(|l| {
            let mut v: Value = serde_json::from_str(l).unwrap();
            assert!(v["latency_ms"].as_f64().unwrap() >= 0.0);
            v.as_object_mut().unwrap().remove("latency_ms");
            v
        })
        .collect()
}

#[test]
fn sample_scenarios_replay_as_documented() {
    let Some(model) = fall_model() else { return };
    let t = CliTest::new();
    let localizer = train_localizer(&t);
    let scenarios = sample("pipeline/scenarios");
    let out = pipeline(&t, &scenarios, &localizer, &model, "P")
        .arg("--json")
        .assert()
        .success()
        .get_output()
        .clone();
    let j = stdout_json(&out);
    let s = &j["summary"];
    assert_eq!(s["scenarios"], 4);
    assert_eq!(s["fall_scenarios"], 2);
    // The living-room fall is confirmed; the fall behind the shut door is dropped (strict).
    assert_eq!(s["alerts_on_falls"], 1);
    assert_eq!(s["confirmed_alerts_on_falls"], 1);
    assert_eq!(s["recall"], 0.5);
    assert_eq!(s["false_alarms"], 0);
    assert_eq!(s["labelled_false_positives"], 1);
    let counts = &s["stage_counts"];
    assert_eq!(
        (
            &counts["detector_tp"],
            &counts["detector_tn"],
            &counts["detector_fp"]
        ),
        (&2.into(), &1.into(), &1.into())
    );
    assert_eq!(
        (
            &counts["navigation_successes"],
            &counts["navigation_trials"]
        ),
        (&2.into(), &3.into())
    );

    let outcomes = &j["scenarios"];
    let fall = scenario(outcomes, "fall-living-room");
    let trig = &fall["triggers"][0];
    assert_eq!(trig["matches_fall"], true);
    assert_eq!(trig["decision"]["decision"], "alert");
    assert_eq!(trig["decision"]["confirmed"], true);
    assert_eq!(trig["navigation"]["outcome"], "reached");
    let fall_time = fall["truth"]["fall_time_s"].as_f64().unwrap();
    let tta = s["time_to_alert_s"][0].as_f64().unwrap();
    assert!((trig["alert_s"].as_f64().unwrap() - fall_time - tta).abs() < 1e-9);
    assert!(tta > 0.0 && tta < 60.0, "time to alert {tta}");
    assert!(trig["localization_error_m"].as_f64().unwrap() < 3.0);
    let verdicts: Vec<&str> = trig["verdicts"]
        .as_array()
        .unwrap()
        .iter()
        .map(|v| v.as_str().unwrap())
        .collect();
    assert_eq!(verdicts.iter().filter(|v| **v == "fallen").count(), 2);

    let sit = scenario(outcomes, "sit-down-false-alarm");
    assert_eq!(sit["triggers"][0]["matches_fall"], false);
    assert_eq!(
        sit["triggers"][0]["decision"]["decision"],
        "labelled_false_positive"
    );
    let corner = scenario(outcomes, "fall-unreachable-corner");
    assert_eq!(corner["triggers"][0]["navigation"]["outcome"], "failed");
    assert!(
        corner["triggers"][0]["navigation"]["reason"]
            .as_str()
            .unwrap()
            .contains("no path")
    );
    assert_eq!(corner["triggers"][0]["decision"]["decision"], "dropped");
    let quiet = scenario(outcomes, "adl-no-fall");
    assert_eq!(quiet["triggers"].as_array().unwrap().len(), 0);
    assert!(quiet["windows"].as_u64().unwrap() > 100);

    // The event log: one alert with the emergency contact, each scenario in time order.
    let events = events_without_latency(&t.path("P/events.jsonl"));
    let alerts: Vec<&Value> = events.iter().filter(|e| e["event"] == "alert").collect();
    assert_eq!(alerts.len(), 1);
    assert_eq!(
        alerts[0]["details"]["emergency_contact"]["name"],
        "Alex Doe"
    );
    for name in ["fall-living-room", "sit-down-false-alarm", "adl-no-fall"] {
        let times: Vec<f64> = events
            .iter()
            .filter(|e| e["scenario"] == name)
            .map(|e| e["time_s"].as_f64().unwrap())
            .collect();
        assert!(times.windows(2).all(|w| w[0] <= w[1]), "{name}: {times:?}");
    }

    // Figures: trips on the map, and the fallen person boxed in red.
    for name in [
        "fall-living-room",
        "sit-down-false-alarm",
        "fall-unreachable-corner",
    ] {
        assert!(t.path(&format!("P/{name}/trip-0.png")).is_file(), "{name}");
    }
    assert!(!t.path("P/adl-no-fall/trip-0.png").exists());
    let arrival: Vec<PathBuf> = std::fs::read_dir(t.path("P/fall-living-room/frames"))
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.to_string_lossy().ends_with("arrival.png"))
        .collect();
    assert_eq!(arrival.len(), 2);
    let img = image::open(&arrival[0]).unwrap().to_rgb8();
    assert!(img.pixels().any(|p| p.0 == [220, 30, 30]), "no red box");

    // The refuted trigger is kept, labelled, with the windows that fired it.
    let fp = std::fs::read_to_string(t.path("P/labelled_false_positives.jsonl")).unwrap();
    let fp: Vec<Value> = fp
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect();
    assert_eq!(fp.len(), 1);
    assert_eq!(fp[0]["scenario"], "sit-down-false-alarm");
    assert_eq!(fp[0]["label"], 0);
    let windows = fp[0]["windows"].as_array().unwrap();
    assert_eq!(windows.len(), 3);
    assert!(
        windows
            .iter()
            .all(|w| w.as_array().unwrap().len() == 40 * 6)
    );

    // The measured stage counts feed combine-reliability.
    let rel = t
        .cmd()
        .args(["combine-reliability", "--input", "P/stages.json", "--json"])
        .assert()
        .success()
        .get_output()
        .clone();
    let r = stdout_json(&rel);
    assert_eq!(r["stages"][0]["name"], "detector (measured)");

    // Same inputs, same outputs (latencies aside).
    pipeline(&t, &scenarios, &localizer, &model, "P2")
        .assert()
        .success();
    assert_eq!(
        std::fs::read(t.path("P/summary.json")).unwrap(),
        std::fs::read(t.path("P2/summary.json")).unwrap()
    );
    assert_eq!(events, events_without_latency(&t.path("P2/events.jsonl")));
    assert_eq!(
        std::fs::read(t.path("P/stages.json")).unwrap(),
        std::fs::read(t.path("P2/stages.json")).unwrap()
    );

    // The unreachable fall under the escalate policy becomes an unconfirmed alert; a recall
    // check the run cannot meet exits 1, with its outputs written.
    let corner_dir = scenarios.join("fall-unreachable-corner");
    let esc = pipeline(&t, &corner_dir, &localizer, &model, "E")
        .args(["--policy", "escalate", "--min-recall", "1", "--json"])
        .assert()
        .success()
        .get_output()
        .clone();
    let trig = &stdout_json(&esc)["scenarios"][0]["triggers"][0];
    assert_eq!(trig["decision"]["decision"], "alert");
    assert_eq!(trig["decision"]["confirmed"], false);
    pipeline(&t, &corner_dir, &localizer, &model, "S")
        .args(["--min-recall", "1"])
        .assert()
        .code(1)
        .stderr(predicate::str::contains("below --min-recall"));
    assert!(t.path("S/summary.json").is_file());
    let m = read_json(&t.path("S/manifest.json"));
    assert_eq!(m["parameters"]["policy"], "strict");
}

/// A scenario folder made from the living-room sample with absolute paths, edited by `edit`.
fn edited_scenario(t: &CliTest, edit: impl Fn(&mut Value)) -> PathBuf {
    copied_scenario(t, "fall-living-room", "S", edit)
}

/// A copy of sample scenario `name` at `to`, its relative paths made absolute.
fn copied_scenario(t: &CliTest, name: &str, to: &str, edit: impl Fn(&mut Value)) -> PathBuf {
    let src = sample(&format!("pipeline/scenarios/{name}"));
    let mut spec = read_json(&src.join("scenario.json"));
    spec["map"] = sample("calib2021-map/map.yaml")
        .display()
        .to_string()
        .into();
    spec["camera"]["viewpoints"]["approach"] =
        serde_json::json!([sample("pipeline/frames/empty-room.png")]);
    edit(&mut spec);
    let dir = t.path(to);
    std::fs::create_dir_all(&dir).unwrap();
    std::fs::copy(src.join("rssi.csv"), dir.join("rssi.csv")).unwrap();
    std::fs::write(dir.join("scenario.json"), spec.to_string()).unwrap();
    dir
}

fn rejects(t: &CliTest, dir: &Path, needles: &[&str]) {
    let mut cmd = t.cmd();
    cmd.arg("pipeline-run")
        .arg("--scenario")
        .arg(dir)
        .arg("--shared")
        .arg(shared(""))
        .arg("--detector")
        .arg(sample("pipeline/detector"))
        // Scenarios are checked before these are loaded.
        .args([
            "--localizer",
            "none",
            "--vision-model",
            "none.onnx",
            "--out",
            "P",
        ]);
    let mut assert = cmd
        .assert()
        .code(2)
        .stderr(predicate::str::starts_with("error:"));
    for n in needles {
        assert = assert.stderr(predicate::str::contains(*n));
    }
    assert!(!t.path("P").exists(), "a failed run left an output folder");
}

#[test]
fn bad_scenarios_exit_2_naming_the_problem_and_write_nothing() {
    let t = CliTest::new();
    // The IMU stream is missing.
    let d = edited_scenario(&t, |s| s["imu"]["segments"] = serde_json::json!([]));
    rejects(&t, &d, &["scenario.json", "IMU stream is missing"]);
    let d = edited_scenario(&t, |s| {
        s["imu"]["segments"] = serde_json::json!([{"csv": "imu.csv"}])
    });
    rejects(&t, &d, &["imu.segments[0]", "imu.csv does not exist"]);
    // Timestamps going backwards, in the IMU and in the RSSI stream.
    let d = edited_scenario(&t, |s| {
        s["imu"]["segments"] = serde_json::json!([{"csv": "imu.csv"}])
    });
    std::fs::write(
        d.join("imu.csv"),
        "t_s,acc_x_g,acc_y_g,acc_z_g,gyro_x_dps,gyro_y_dps,gyro_z_dps\n\
         0.000,0,0,1,0,0,0\n0.005,0,0,1,0,0,0\n0.001,0,0,1,0,0,0\n",
    )
    .unwrap();
    rejects(&t, &d, &["imu.csv", "line 4", "backwards"]);
    let d = edited_scenario(&t, |_| {});
    std::fs::write(d.join("rssi.csv"), "t_s,rssi_1\n1.0,-60\n0.5,-61\n").unwrap();
    rejects(&t, &d, &["rssi.csv", "line 3", "backwards"]);
    // A fall location (the robot's goal) or a robot start outside the map.
    let d = edited_scenario(&t, |s| {
        s["truth"]["position"] = serde_json::json!([100.0, 100.0])
    });
    rejects(&t, &d, &["truth.position", "outside the map"]);
    let d = edited_scenario(&t, |s| {
        s["robot"]["start"] = serde_json::json!([-50.0, 0.0])
    });
    rejects(&t, &d, &["robot.start", "outside the map"]);
    // A reference-data path without a --shared folder, and an unknown key.
    let d = edited_scenario(&t, |s| s["typo"] = 1.into());
    rejects(&t, &d, &["unknown field `typo`"]);
    let d = edited_scenario(&t, |s| s["truth"]["fall_time_s"] = 1e6.into());
    rejects(
        &t,
        &d,
        &["truth.fall_time_s", "after the end of the IMU stream"],
    );
}

#[test]
fn shared_paths_need_a_shared_folder() {
    let t = CliTest::new();
    let d = edited_scenario(&t, |_| {});
    t.cmd()
        .arg("pipeline-run")
        .arg("--scenario")
        .arg(&d)
        .arg("--detector")
        .arg(sample("pipeline/detector"))
        .args([
            "--localizer",
            "none",
            "--vision-model",
            "none.onnx",
            "--out",
            "P",
        ])
        .assert()
        .code(2)
        .stderr(predicate::str::contains("--shared"));
    assert!(!t.path("P").exists());
}

/// The multi-stage inputs: FastestDet, eval-vision --multi-stage's output folder `O` (fitted on
/// crops of the two sample images), the demo's localizer, and the fall and sit-down scenarios in
/// `SC`.
struct MultiStage {
    fastestdet: PathBuf,
    localizer: PathBuf,
}

impl MultiStage {
    fn new(t: &CliTest) -> Self {
        let fp1 = image::open(shared("data/images/fp1.png")).unwrap();
        let fp2 = image::open(shared("data/images/fp2.png")).unwrap();
        std::fs::create_dir_all(t.path("M/images/train")).unwrap();
        for i in 0..8u32 {
            for (name, img, class) in [("fp1", &fp1, 0), ("fp2", &fp2, 1)] {
                img.crop_imm(i * 8, i * 4, 576, 432)
                    .save(t.path(&format!("M/images/train/{name}_{i}.png")))
                    .unwrap();
                t.write(
                    &format!("M/labels/train/{name}_{i}.txt"),
                    &format!("{class} 0.5 0.6 0.6 0.3\n"),
                );
            }
        }
        std::fs::create_dir_all(t.path("M/images/test")).unwrap();
        fp1.save(t.path("M/images/test/fp1.png")).unwrap();
        fp2.save(t.path("M/images/test/fp2.png")).unwrap();
        t.write("M/labels/test/fp1.txt", "0 0.45 0.76 0.47 0.15\n");
        t.write("M/labels/test/fp2.txt", "1 0.5 0.65 0.9 0.27\n");
        t.write(
            "M/data.yaml",
            "path: .\ntrain: images/train\ntest: images/test\nnames:\n  0: fallen\n  1: not_fallen\n",
        );
        let fastestdet = shared("data/models/fastestdet/FastestDet.onnx");
        t.cmd()
            .args([
                "eval-vision",
                "--multi-stage",
                "--data",
                "M/data.yaml",
                "--out",
                "O",
            ])
            .args(["--backend", "tract", "-q", "--model"])
            .arg(&fastestdet)
            .assert()
            .success();
        let localizer = train_localizer(t);
        copied_scenario(t, "fall-living-room", "SC/fall", |_| {});
        copied_scenario(t, "sit-down-false-alarm", "SC/sit", |_| {});
        Self {
            fastestdet,
            localizer,
        }
    }

    /// pipeline-run on `SC` with FastestDet and the second stage given by `stage2` (flags).
    fn run(&self, t: &CliTest, stage2: &[&std::ffi::OsStr], out: &str) -> assert_cmd::Command {
        let mut cmd = t.cmd();
        cmd.arg("pipeline-run")
            .args(["--scenario", "SC", "--shared"])
            .arg(shared(""))
            .arg("--detector")
            .arg(sample("pipeline/detector"))
            .arg("--localizer")
            .arg(&self.localizer)
            .arg("--vision-model")
            .arg(&self.fastestdet)
            .args(stage2)
            .args(["--backend", "tract", "--out", out, "--json", "-q"]);
        cmd
    }
}

/// Multi-stage vision: FastestDet (COCO) boxes → scene features → a random forest trained on
/// the features eval-vision --multi-stage wrote for crops of the two sample images.
#[test]
#[cfg(feature = "tract")]
fn multi_stage_vision_confirms_a_fall_with_a_coco_detector_and_a_classifier() {
    let t = CliTest::new();
    let inputs = MultiStage::new(&t);
    let features = t.path("O/FastestDet/features_train.csv");
    assert!(features.is_file());
    let run = |features: &Path, out: &str| {
        inputs.run(
            &t,
            &["--stage2-features".as_ref(), features.as_os_str()],
            out,
        )
    };
    let out = run(&features, "P").assert().success().get_output().clone();
    let j = stdout_json(&out);
    let fall = scenario(&j["scenarios"], "fall");
    assert_eq!(fall["triggers"][0]["decision"]["decision"], "alert");
    assert_eq!(fall["triggers"][0]["decision"]["confirmed"], true);
    let verdicts = &fall["triggers"][0]["verdicts"];
    assert_eq!(verdicts[0], "no_person", "the empty room: {verdicts}");
    assert_eq!(verdicts[1], "fallen");
    // FastestDet finds no person on the bench in fp2 (28 boxes, none a person), so the robot
    // sees nobody: dropped under strict, not an alert.
    let sit = scenario(&j["scenarios"], "sit");
    let sit = &sit["triggers"][0];
    assert_eq!(sit["decision"]["decision"], "dropped");
    assert!(
        sit["verdicts"]
            .as_array()
            .unwrap()
            .iter()
            .all(|v| v == "no_person")
    );
    let m = read_json(&t.path("P/manifest.json"));
    assert_eq!(m["parameters"]["stage2_classifier"], "random-forest");
    // A features file with one class only cannot train the second stage.
    let one_class: String = std::fs::read_to_string(&features)
        .unwrap()
        .lines()
        .filter(|l| !l.contains(",1,"))
        .map(|l| format!("{l}\n"))
        .collect();
    let one = t.write("one_class.csv", &one_class);
    run(&one, "Q")
        .assert()
        .code(2)
        .stderr(predicate::str::contains("one_class.csv").and(predicate::str::contains("both")));
    assert!(!t.path("Q").exists());
}

/// --stage2-model uses the classifier eval-vision saved as it is: the same frame verdicts as
/// fitting the same kind with the same seed on eval-vision's training features.
#[test]
#[cfg(feature = "tract")]
fn a_saved_second_stage_judges_frames_as_one_fitted_on_the_features() {
    let t = CliTest::new();
    let inputs = MultiStage::new(&t);
    let features = t.path("O/FastestDet/features_train.csv");
    let verdicts = |out: &std::process::Output| -> Vec<(Value, Value)> {
        let j = stdout_json(out);
        ["fall", "sit"]
            .iter()
            .flat_map(|name| {
                let sc = scenario(&j["scenarios"], name).clone();
                sc["triggers"]
                    .as_array()
                    .unwrap()
                    .iter()
                    .map(|tr| (tr["verdicts"].clone(), tr["decision"].clone()))
                    .collect::<Vec<_>>()
            })
            .collect()
    };
    for (flag, kind) in [("random-forest", "RandomForest"), ("svm", "SVM")] {
        let model = t.path(&format!("O/FastestDet/classifier_{kind}.json"));
        let (fit_out, load_out) = (format!("F-{kind}"), format!("L-{kind}"));
        let fitted = inputs
            .run(
                &t,
                &[
                    "--stage2-features".as_ref(),
                    features.as_os_str(),
                    "--stage2-classifier".as_ref(),
                    flag.as_ref(),
                    "--seed".as_ref(),
                    "42".as_ref(),
                ],
                &fit_out,
            )
            .assert()
            .success()
            .get_output()
            .clone();
        let loaded = inputs
            .run(
                &t,
                &["--stage2-model".as_ref(), model.as_os_str()],
                &load_out,
            )
            .assert()
            .success()
            .get_output()
            .clone();
        let (a, b) = (verdicts(&fitted), verdicts(&loaded));
        assert!(!a.is_empty());
        assert_eq!(a, b, "{kind}");
        let m = read_json(&t.path(&format!("{load_out}/manifest.json")));
        assert_eq!(m["parameters"]["stage2_model"], model.display().to_string());
        assert!(
            m["inputs"]
                .as_array()
                .unwrap()
                .iter()
                .any(|i| i.to_string().contains(&format!("classifier_{kind}.json"))),
            "{}",
            m["inputs"]
        );
    }
    // The two sources exclude each other, and a bad model file is named.
    let model = t.path("O/FastestDet/classifier_SVM.json");
    inputs
        .run(
            &t,
            &[
                "--stage2-model".as_ref(),
                model.as_os_str(),
                "--stage2-features".as_ref(),
                features.as_os_str(),
            ],
            "X",
        )
        .assert()
        .code(2)
        .stderr(predicate::str::contains("cannot be used with"));
    let bad = t.write("classifier_bad.json", "{\"format\": \"x\"}\n");
    inputs
        .run(&t, &["--stage2-model".as_ref(), bad.as_os_str()], "Y")
        .assert()
        .code(2)
        .stderr(predicate::str::contains("classifier_bad.json"));
    assert!(!t.path("X").exists() && !t.path("Y").exists());
}
