//! pipeline-run on trial recordings: the shipped scenarios recorded as rosbag2 bags (both
//! storages), read by independent readers, and replayed from the bags to the same outcome as
//! from their folders.

#![cfg_attr(not(feature = "tract"), allow(dead_code, unused_imports))]

use std::path::Path;

use serde_json::Value;

use crate::common::{
    CliTest, assert_success, bench_python, fall_model, foxglove_readers, onnxruntime_library,
    read_json, repo, shared,
};
use crate::pipeline_run::{sample, train_localizer};

fn base(t: &CliTest, localizer: &Path, model: &Path, out: &str) -> assert_cmd::Command {
    let mut cmd = t.cmd();
    if let Some(lib) = onnxruntime_library() {
        cmd.env("ORT_DYLIB_PATH", lib);
    }
    cmd.arg("pipeline-run")
        .arg("--detector")
        .arg(sample("pipeline/detector"))
        .arg("--localizer")
        .arg(localizer)
        .arg("--vision-model")
        .arg(model)
        .args(["--out", out, "-q"]);
    cmd
}

/// The `field` stamps of every message on `topic`, read with falltool's own bag reader.
fn stamps(bag: &Path, topic: &str, field: &str) -> Vec<i64> {
    use falltool::bag::cdr::{FieldPath, stamp_ns};
    let bag = falltool::bag::Bag::open(bag).unwrap();
    let (decoder, _) = bag.decoder(topic).unwrap();
    let path = FieldPath::compile(&decoder, field).unwrap();
    let mut out = Vec::new();
    bag.for_each_message(&[topic], |m| -> Result<(), falltool::bag::BagError> {
        let v = decoder.decode(m.data)?;
        // A message whose path leads nowhere (an empty array) has no stamp.
        out.extend(path.get_one(&v).and_then(stamp_ns));
        Ok(())
    })
    .unwrap();
    out
}

fn close(a: &Value, b: &Value, tol: f64, what: &str) {
    match (a.as_f64(), b.as_f64()) {
        (Some(x), Some(y)) => assert!((x - y).abs() <= tol, "{what}: {x} vs {y}"),
        _ => assert_eq!(a, b, "{what}"),
    }
}

/// Every scenario's outcome from its recording equals the one from its folder: triggers,
/// localization, trip, verdicts and decision. What differs, by design: a recording's robot is
/// judged only on the frames after its arrival (the folder replay also judges the approach
/// viewpoints), and its driven distance starts at the station itself, not at its cell's
/// centre where the plan starts.
fn assert_same_outcomes(folder: &Value, bag: &Value, storage: &str) {
    let (fs, bs) = (
        folder["scenarios"].as_array().unwrap(),
        bag["scenarios"].as_array().unwrap(),
    );
    assert_eq!(fs.len(), bs.len(), "{storage}");
    for (f, b) in fs.iter().zip(bs) {
        let name = f["scenario"].as_str().unwrap();
        let what = |field: &str| format!("{storage} {name}: {field}");
        assert_eq!(f["scenario"], b["scenario"]);
        assert_eq!(f["truth"], b["truth"], "{}", what("truth"));
        for k in ["windows", "positive_windows", "ignored_triggers"] {
            assert_eq!(f[k], b[k], "{}", what(k));
        }
        close(
            &f["duration_s"],
            &b["duration_s"],
            1e-9,
            &what("duration_s"),
        );
        let (ft, bt) = (
            f["triggers"].as_array().unwrap(),
            b["triggers"].as_array().unwrap(),
        );
        assert_eq!(ft.len(), bt.len(), "{}", what("triggers"));
        for (x, y) in ft.iter().zip(bt) {
            for k in ["window", "matches_fall", "rssi_samples", "decision"] {
                assert_eq!(x[k], y[k], "{}", what(k));
            }
            close(&x["time_s"], &y["time_s"], 1e-9, &what("time_s"));
            close(&x["alert_s"], &y["alert_s"], 1e-6, &what("alert_s"));
            // RSSI travels as float32 dBm: the estimate may move by that rounding.
            for i in 0..2 {
                close(
                    &x["estimated_position"][i],
                    &y["estimated_position"][i],
                    1e-3,
                    &what("estimated_position"),
                );
            }
            let (xn, yn) = (&x["navigation"], &y["navigation"]);
            assert_eq!(xn["outcome"], yn["outcome"], "{}", what("navigation"));
            assert_eq!(xn["reason"], yn["reason"], "{}", what("navigation reason"));
            close(&xn["travel_s"], &yn["travel_s"], 1e-6, &what("travel_s"));
            close(&xn["path_m"], &yn["path_m"], 0.05, &what("path_m"));
            // The folder replay's verdicts are the approach frames' and then the arrival
            // frames'; the recording's are the arrival frames' alone.
            let xv = x["verdicts"].as_array().unwrap();
            let yv = y["verdicts"].as_array().unwrap();
            assert!(!yv.is_empty() || xv.is_empty(), "{}", what("verdicts"));
            assert_eq!(&xv[xv.len() - yv.len()..], &yv[..], "{}", what("verdicts"));
        }
    }
}

#[test]
fn recordings_of_the_sample_scenarios_replay_as_their_folders() {
    let Some(model) = fall_model() else { return };
    let t = CliTest::new();
    let localizer = train_localizer(&t);
    base(&t, &localizer, &model, "F")
        .arg("--scenario")
        .arg(sample("pipeline/scenarios"))
        .arg("--shared")
        .arg(shared(""))
        .args(["--record", "mcap,sqlite3"])
        .assert()
        .success();
    let folder = read_json(&t.path("F/summary.json"));
    let names = [
        "adl-no-fall",
        "fall-living-room",
        "fall-unreachable-corner",
        "sit-down-false-alarm",
    ];
    for storage in ["mcap", "sqlite3"] {
        let recordings = t.path("F/recordings").join(storage);
        for name in names {
            let meta =
                std::fs::read_to_string(recordings.join(name).join("metadata.yaml")).unwrap();
            assert!(
                meta.contains(&format!("storage_identifier: {storage}")),
                "{meta}"
            );
        }
        let out = format!("B-{storage}");
        base(&t, &localizer, &model, &out)
            .arg("--bag")
            .arg(&recordings)
            .assert()
            .success();
        let bag = read_json(&t.path(&out).join("summary.json"));
        assert_same_outcomes(&folder, &bag, storage);
        // The recording's files are the run's inputs.
        let manifest = read_json(&t.path(&out).join("manifest.json"));
        let inputs = manifest["inputs"].to_string();
        assert!(
            inputs.contains("fall-living-room/metadata.yaml"),
            "{inputs}"
        );
    }
    // One alert, confirmed, with the scenario's emergency contact: the recording carries it.
    let events = std::fs::read_to_string(t.path("B-mcap/events.jsonl")).unwrap();
    assert!(events.contains("\"phone\":\"+1-555-0100\""), "{events}");
    // The run as a recording: every judged frame's detections carry the frame's own stamp
    // (so a viewer overlays them on it), for the folder's run and the recording's.
    for run in ["F", "B-mcap"] {
        let bag = t.path(run).join("run/fall-living-room");
        let detections = stamps(&bag, "/falltool/detections", "header.stamp");
        let frames = stamps(&bag, "/camera/image_raw/compressed", "header.stamp");
        assert!(!detections.is_empty(), "{run}");
        // One ImageAnnotations per judged frame, its boxes stamped with the frame's stamp.
        let boxes = stamps(&bag, "/falltool/annotations", "points[0].timestamp");
        assert!(!boxes.is_empty(), "{run}");
        assert!(boxes.iter().all(|s| frames.contains(s)), "{run}: {boxes:?}");
        let mut count = 0;
        falltool::bag::Bag::open(&bag)
            .unwrap()
            .for_each_message(
                &["/falltool/annotations"],
                |_| -> Result<(), falltool::bag::BagError> {
                    count += 1;
                    Ok(())
                },
            )
            .unwrap();
        assert_eq!(count, detections.len(), "{run}");
        assert!(
            detections.iter().all(|s| frames.contains(s)),
            "{run}: {detections:?} {frames:?}"
        );
        let events = std::fs::read_to_string(t.path(run).join("events.jsonl")).unwrap();
        let logged = stamps(&bag, "/falltool/events", "stamp").len();
        let lines = events
            .lines()
            .filter(|l| l.contains("\"fall-living-room\""))
            .count();
        assert_eq!(logged, lines, "{run}: one log line per stage event");
        assert_eq!(stamps(&bag, "/falltool/estimate", "header.stamp").len(), 1);
        assert_eq!(stamps(&bag, "/falltool/plan", "header.stamp").len(), 1);
    }

    // The run recordings as Foxglove and Lichtblick load them: their own MCAP reader and ROS 2
    // message libraries decode every message of every topic, and the Image panel finds each
    // box annotation's frame by its stamp.
    if let Some((node, modules)) = foxglove_readers() {
        let script = repo().join("scripts/read_bag_foxglove.mjs");
        for run in ["F", "B-mcap"] {
            let file = t
                .path(run)
                .join("run/fall-living-room/fall-living-room_0.mcap");
            let out = std::process::Command::new(&node)
                .arg(&script)
                .arg(&file)
                .env("NODE_PATH", &modules)
                .output()
                .unwrap();
            assert_success(&out);
            let seen: Value = serde_json::from_slice(&out.stdout).unwrap();
            let counts = seen["messages"].as_object().unwrap();
            assert_eq!(counts.len(), 14, "{run}: {seen}");
            let total: u64 = counts.values().map(|v| v.as_u64().unwrap()).sum();
            assert_eq!(seen["statistics_messages"], total, "{run}");
            assert_eq!(seen["encodings"], serde_json::json!(["cdr/ros2msg"]));
            let frames = seen["frames"].as_array().unwrap();
            let boxes = seen["annotations"].as_array().unwrap();
            assert!(!boxes.is_empty(), "{run}: {seen}");
            for b in boxes {
                assert!(frames.contains(&b["stamp"]), "{run}: {b} on no frame");
                assert_eq!(
                    (b["points"].as_u64(), b["type"].as_u64()),
                    (Some(4), Some(2))
                );
            }
        }
    }

    let Some(py) = bench_python() else { return };
    let script = repo().join("scripts/read_bag_independently.py");
    let runs = [
        t.path("F/run/fall-living-room"),
        t.path("B-mcap/run/fall-living-room"),
    ];
    for bag in &runs {
        let out = std::process::Command::new(&py)
            .arg(&script)
            .arg(bag)
            .output()
            .unwrap();
        assert_success(&out);
        let seen: Value = serde_json::from_slice(&out.stdout).unwrap();
        // The seven input topics passed through and falltool's seven.
        assert_eq!(seen["rosbags"].as_object().unwrap().len(), 14, "{seen}");
        assert_eq!(seen["mcap"], seen["rosbags"]);
        assert_eq!(seen["rosbags"]["/imu"], 9000);
    }
    for storage in ["mcap", "sqlite3"] {
        let bag = t
            .path("F/recordings")
            .join(storage)
            .join("fall-living-room");
        let out = std::process::Command::new(&py)
            .arg(&script)
            .arg(&bag)
            .output()
            .unwrap();
        assert_success(&out);
        let seen: Value = serde_json::from_slice(&out.stdout).unwrap();
        let meta = std::fs::read_to_string(bag.join("metadata.yaml")).unwrap();
        // Every topic falltool wrote, with every message, decoded by rosbags (and, for MCAP,
        // by the mcap package with CRCs checked): 30 s + the fall trial of IMU at 200 Hz, the
        // five camera frames of the trip, the map and the scenario record once.
        let rosbags = seen["rosbags"].as_object().unwrap();
        assert_eq!(rosbags.len(), 7, "{seen}");
        assert_eq!(seen["rosbags"]["/map"], 1);
        assert_eq!(seen["rosbags"]["/falltool/scenario"], 1);
        assert_eq!(seen["rosbags"]["/camera/image_raw/compressed"], 5);
        assert_eq!(seen["rosbags"]["/imu"], 9000);
        let total: u64 = rosbags.values().map(|v| v.as_u64().unwrap()).sum();
        assert!(meta.contains(&format!("message_count: {total}")), "{meta}");
        if storage == "mcap" {
            assert_eq!(seen["mcap"], seen["rosbags"]);
            assert_eq!(seen["mcap_summary_message_count"], total);
            assert_eq!(seen["mcap_profile"], "ros2");
        }
    }
}

/// The JSON-in-String RSSI layout some scanners publish reads like the BleScan layout.
#[test]
fn json_string_rssi_recordings_give_the_same_estimate() {
    let Some(model) = fall_model() else { return };
    let t = CliTest::new();
    let localizer = train_localizer(&t);
    let scenario = sample("pipeline/scenarios/sit-down-false-alarm");
    base(&t, &localizer, &model, "F")
        .arg("--scenario")
        .arg(&scenario)
        .arg("--shared")
        .arg(shared(""))
        .args(["--record", "mcap", "--rssi-layout", "json-string"])
        .assert()
        .success();
    base(&t, &localizer, &model, "B")
        .arg("--bag")
        .arg(t.path("F/recordings/mcap/sit-down-false-alarm"))
        .args(["--rssi-topic", "/ble_scan"])
        .assert()
        .success();
    let folder = read_json(&t.path("F/summary.json"));
    assert_same_outcomes(
        &folder,
        &read_json(&t.path("B/summary.json")),
        "json-string",
    );
    // Without the robot's poses (--odom-topic none) the robot is simulated on the recorded
    // map from the scenario record's station, as for the folder: the very same trip.
    base(&t, &localizer, &model, "S")
        .arg("--bag")
        .arg(t.path("F/recordings/mcap/sit-down-false-alarm"))
        .args(["--rssi-topic", "/ble_scan", "--odom-topic", "none"])
        .assert()
        .success();
    let simulated = read_json(&t.path("S/summary.json"));
    assert_same_outcomes(&folder, &simulated, "simulated robot");
    let (f, s) = (
        &folder["scenarios"][0]["triggers"][0]["navigation"],
        &simulated["scenarios"][0]["triggers"][0]["navigation"],
    );
    assert_eq!(f["path_m"], s["path_m"], "the planned path itself");
    assert_eq!(f["travel_s"], s["travel_s"]);

    // A recording cut short (its summary and footer lost, as when the recorder dies) is read
    // in one pass, the robot's poses included: its truncation is reported once.
    let cut = t.path("cut");
    std::fs::create_dir_all(&cut).unwrap();
    for entry in std::fs::read_dir(t.path("F/recordings/mcap/sit-down-false-alarm")).unwrap() {
        let from = entry.unwrap().path();
        let to = cut.join(from.file_name().unwrap());
        std::fs::copy(&from, &to).unwrap();
        if to.extension().is_some_and(|e| e == "mcap") {
            let len = std::fs::metadata(&to).unwrap().len();
            let file = std::fs::OpenOptions::new().write(true).open(&to).unwrap();
            file.set_len(len * 9 / 10).unwrap();
        }
    }
    let run = base(&t, &localizer, &model, "C")
        .arg("--bag")
        .arg(&cut)
        // Passing the input topics through to the run recording is a read of its own.
        .args(["--rssi-topic", "/ble_scan", "--no-passthrough"])
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&run.stderr);
    assert_eq!(
        stderr.matches("complete messages, the last").count(),
        1,
        "{stderr}"
    );
    assert_success(&run);
    let cut_run = read_json(&t.path("C/summary.json"));
    assert!(cut_run["scenarios"][0]["triggers"][0]["navigation"]["path_m"].is_number());
}
