//! `falltool heatmap`: real maps from `../shared/data/maps`, the calib2021 fingerprint table
//! over the committed calib2021 map, and the errors a user can run into.

use crate::common::{CliTest, approx, read_json, repo, shared, stdout_json};
use predicates::prelude::*;

fn calib_table() -> std::path::PathBuf {
    shared("data/rssi/calib2021/calibration/calibration_df.csv")
}

fn calib_map() -> std::path::PathBuf {
    repo().join("sample-data/calib2021-map/map.yaml")
}

fn blocks_csv(path: &std::path::Path) -> Vec<(String, u64, u64, u64, f64)> {
    let mut r = csv::Reader::from_path(path).unwrap();
    r.records()
        .map(|rec| {
            let rec = rec.unwrap();
            (
                rec[0].to_string(),
                rec[1].parse().unwrap(),
                rec[2].parse().unwrap(),
                rec[5].parse().unwrap(),
                rec[6].parse().unwrap(),
            )
        })
        .collect()
}

#[test]
fn calib2021_table_over_its_map_matches_pandas_block_means() {
    let t = CliTest::new();
    let out = t
        .cmd()
        .args(["--json", "heatmap", "--fingerprint"])
        .arg(calib_table())
        .args(["--x-col", "x", "--y-col", "y", "--rssi-cols", "rssi_*"])
        .arg("--map")
        .arg(calib_map())
        .arg("--anchor-positions")
        .arg(shared("data/rssi/calib2021/anchors.csv"))
        .args(["--out", "hm"])
        .output()
        .unwrap();
    assert_eq!(
        out.status.code(),
        Some(0),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let s = stdout_json(&out);
    let reference = read_json(&repo().join("cli-tests/fixtures/heatmap/calib2021_blocks.json"));
    assert_eq!(s["rows"], 4104);
    assert_eq!(
        s["positions_outside_map"],
        reference["positions_outside_map"]
    );
    let anchors = s["anchors"].as_array().unwrap();
    assert_eq!(anchors.len(), 6);
    let blocks = blocks_csv(&t.path("hm/blocks.csv"));
    for a in anchors {
        let name = a["anchor"].as_str().unwrap();
        let r = &reference["anchors"][name];
        for key in [
            "samples_used",
            "samples_missing",
            "samples_outside",
            "blocks",
        ] {
            assert_eq!(a[key], r[key], "{name} {key}");
        }
        approx(
            a["min_block_dbm"].as_f64().unwrap(),
            r["min_block_dbm"].as_f64().unwrap(),
            1e-9,
        );
        approx(
            a["max_block_dbm"].as_f64().unwrap(),
            r["max_block_dbm"].as_f64().unwrap(),
            1e-9,
        );
        for rb in r["largest_blocks"].as_array().unwrap() {
            let (bc, br) = (
                rb["block_col"].as_u64().unwrap(),
                rb["block_row"].as_u64().unwrap(),
            );
            let b = blocks
                .iter()
                .find(|b| b.0 == name && b.1 == bc && b.2 == br)
                .unwrap_or_else(|| panic!("{name}: no block ({bc}, {br}) in blocks.csv"));
            assert_eq!(b.3, rb["samples"].as_u64().unwrap());
            approx(b.4, rb["mean_dbm"].as_f64().unwrap(), 1e-9);
        }
        // The anchor id 1..6 matched the column rssi_1..rssi_6.
        assert!(a["anchor_position"].is_array(), "{name}");
        let png = image::open(t.path(&format!("hm/{}", a["png"].as_str().unwrap()))).unwrap();
        assert!(png.width() > 900 && png.height() > 600);
    }
    let manifest = read_json(&t.path("hm/manifest.json"));
    assert_eq!(manifest["inputs"].as_array().unwrap().len(), 4);
    assert_eq!(manifest["details"]["positions_outside_map"], 0);
}

#[test]
fn fingerprint_contract_table_over_a_nav2_map_counts_points_outside() {
    let t = CliTest::new();
    // tb3_sandbox: 384x384 px at 0.05 m, origin (-10, -10).
    t.write(
        "fp.csv",
        "Timestamp,X_Pos,Y_Pos,aa:bb:cc:dd:ee:01,aa:bb:cc:dd:ee:02\n\
         0.0,0.01,0.01,-50,NaN\n\
         0.1,0.39,0.39,-60,-70\n\
         0.2,0.41,0.01,-80,NaN\n\
         0.3,-10.0,-10.0,-40,-40\n\
         0.4,9.25,9.25,-45,-45\n\
         0.5,NaN,1.0,-45,-45\n",
    );
    let out = t
        .cmd()
        .args(["--json", "heatmap", "--fingerprint", "fp.csv", "--map"])
        .arg(shared("data/maps/nav2/nav2_bringup/maps/tb3_sandbox.yaml"))
        .args(["--out", "hm"])
        .output()
        .unwrap();
    assert_eq!(
        out.status.code(),
        Some(0),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(
        stderr.contains("1 of 5 positions lie outside the map"),
        "{stderr}"
    );
    assert!(stderr.contains("1 rows have no position"), "{stderr}");
    let s = stdout_json(&out);
    assert_eq!(s["positions_outside_map"], 1);
    assert_eq!(s["rows_without_position"], 1);
    let a1 = &s["anchors"][0];
    assert_eq!(a1["png"], "aa_bb_cc_dd_ee_01.png");
    assert_eq!(
        (a1["samples_used"].as_u64(), a1["samples_outside"].as_u64()),
        (Some(4), Some(1))
    );
    assert_eq!(s["anchors"][1]["samples_missing"], 2);
    // (0.01, 0.01) → column 200, row 383 − 200 = 183 → block (25, 22); (0.39, 0.39) → column
    // 207, row 176 → same block; (0.41, 0.01) → column 208 → block (26, 22).
    // (−10, −10) → column 0, row 383 → block (0, 47).
    let blocks = blocks_csv(&t.path("hm/blocks.csv"));
    let find = |anchor: &str, c: u64, r: u64| {
        blocks
            .iter()
            .find(|b| b.0 == anchor && b.1 == c && b.2 == r)
            .map(|b| (b.3, b.4))
    };
    assert_eq!(find("aa:bb:cc:dd:ee:01", 25, 22), Some((2, -55.0)));
    assert_eq!(find("aa:bb:cc:dd:ee:01", 26, 22), Some((1, -80.0)));
    assert_eq!(find("aa:bb:cc:dd:ee:01", 0, 47), Some((1, -40.0)));
    assert_eq!(find("aa:bb:cc:dd:ee:02", 25, 22), Some((1, -70.0)));
    assert_eq!(blocks.len(), 5);
    assert!(t.path("hm/aa_bb_cc_dd_ee_02.png").is_file());
}

#[test]
fn same_input_gives_byte_identical_pngs() {
    let t = CliTest::new();
    t.write(
        "fp.csv",
        "Timestamp,X_Pos,Y_Pos,A\n0,0.5,0.5,-60\n1,2.5,2.5,-70\n",
    );
    for out in ["a", "b"] {
        t.cmd()
            .args(["-q", "heatmap", "--fingerprint", "fp.csv", "--map"])
            .arg(shared(
                "data/maps/nav2/nav2_costmap_2d/test/map/TenByTen.yaml",
            ))
            .args(["--block", "2", "--out", out])
            .assert()
            .success();
    }
    let a = std::fs::read(t.path("a/A.png")).unwrap();
    assert_eq!(a, std::fs::read(t.path("b/A.png")).unwrap());
    assert_eq!(
        std::fs::read(t.path("a/blocks.csv")).unwrap(),
        std::fs::read(t.path("b/blocks.csv")).unwrap()
    );
}

#[test]
fn testmap_png_with_yaw_rotates_points_and_warns() {
    let t = CliTest::new();
    // testmap: 10x10 px at 0.1 m, origin (2, 3) with yaw 1 rad. The point 0.25 m along the
    // grid's columns and 0.05 m up its rows lands in column 2, bottom row 9.
    let (s, c) = 1.0f64.sin_cos();
    let (u, v) = (0.25, 0.05);
    let (x, y) = (2.0 + c * u - s * v, 3.0 + s * u + c * v);
    t.write(
        "fp.csv",
        &format!("Timestamp,X_Pos,Y_Pos,A\n0,{x},{y},-61\n1,2.25,3.05,-99\n"),
    );
    let out = t
        .cmd()
        .args(["--json", "heatmap", "--fingerprint", "fp.csv", "--map"])
        .arg(shared("data/maps/nav2/nav2_map_server/test/testmap.yaml"))
        .args(["--block", "1", "--out", "hm"])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(0));
    assert!(String::from_utf8_lossy(&out.stderr).contains("yaw of 1 rad"));
    let s = stdout_json(&out);
    assert_eq!(s["map"]["width"], 10);
    assert_eq!(s["map"]["cells"]["occupied"], 29);
    assert!(s["map"]["image"].as_str().unwrap().ends_with("testmap.png"));
    let blocks = blocks_csv(&t.path("hm/blocks.csv"));
    assert!(blocks.contains(&("A".into(), 2, 9, 1, -61.0)), "{blocks:?}");
    // Without the rotation (2.25, 3.05) would be the same cell; with it, it is elsewhere.
    assert!(!blocks.iter().any(|b| b.4 == -99.0 && (b.1, b.2) == (2, 9)));
}

#[test]
fn absolute_image_path_of_another_machine_falls_back_beside_the_yaml() {
    let t = CliTest::new();
    t.write("fp.csv", "Timestamp,X_Pos,Y_Pos,A\n0,1.0,1.0,-50\n");
    let out = t
        .cmd()
        .args(["--json", "heatmap", "--fingerprint", "fp.csv", "--map"])
        .arg(shared("data/maps/turtlebot3/maps/map_office.yaml"))
        .args(["--out", "hm"])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(0));
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(
        stderr.contains("/home/logbot/catkin_ws/src/maps/map_office.pgm does not exist"),
        "{stderr}"
    );
    let s = stdout_json(&out);
    assert_eq!(
        s["map"]["image_fallback_from"],
        "/home/logbot/catkin_ws/src/maps/map_office.pgm"
    );
    assert_eq!(
        (s["map"]["width"].as_u64(), s["map"]["height"].as_u64()),
        (Some(1202), Some(1337))
    );
    let manifest = read_json(&t.path("hm/manifest.json"));
    assert!(
        manifest["inputs"]
            .as_array()
            .unwrap()
            .iter()
            .any(|i| i["path"].as_str().unwrap().ends_with("maps/map_office.pgm"))
    );
}

#[test]
fn missing_map_image_is_exit_2_naming_it_and_writes_nothing() {
    let t = CliTest::new();
    t.write("fp.csv", "Timestamp,X_Pos,Y_Pos,A\n0,1.0,1.0,-50\n");
    t.cmd()
        .args(["heatmap", "--fingerprint", "fp.csv", "--map"])
        .arg(shared(
            "data/maps/nav2/nav2_system_tests/maps/empty_room.yaml",
        ))
        .args(["--out", "hm"])
        .assert()
        .code(2)
        .stderr(predicate::str::starts_with("error: cannot load the map"))
        .stderr(predicate::str::contains("empty_room.yaml"))
        .stderr(predicate::str::contains("empty.pgm does not exist"));
    assert!(!t.path("hm").exists());
}

#[test]
fn bad_tables_name_file_line_and_column() {
    let t = CliTest::new();
    let map = shared("data/maps/nav2/nav2_costmap_2d/test/map/TenByTen.yaml");
    t.write(
        "bad.csv",
        "Timestamp,X_Pos,Y_Pos,A\n0,1,1,-50\n1,1,1,strong\n",
    );
    t.cmd()
        .args(["heatmap", "--fingerprint", "bad.csv", "--map"])
        .arg(&map)
        .args(["--out", "hm"])
        .assert()
        .code(2)
        .stderr(predicate::str::contains(
            "bad.csv: line 3, column 'A': 'strong' is not a number",
        ));
    // A foreign table needs its anchor columns named.
    t.write("other.csv", "ts,x,y,r1\n0,1,1,-50\n");
    t.cmd()
        .args([
            "heatmap",
            "--fingerprint",
            "other.csv",
            "--x-col",
            "x",
            "--y-col",
            "y",
            "--map",
        ])
        .arg(&map)
        .args(["--out", "hm"])
        .assert()
        .code(2)
        .stderr(predicate::str::contains("--rssi-cols"));
    t.cmd()
        .args(["heatmap", "--fingerprint", "other.csv", "--map"])
        .arg(&map)
        .args(["--out", "hm"])
        .assert()
        .code(2)
        .stderr(predicate::str::contains("no column 'X_Pos' (--x-col)"));
    t.cmd()
        .args([
            "heatmap",
            "--fingerprint",
            "other.csv",
            "--x-col",
            "x",
            "--y-col",
            "y",
            "--rssi-cols",
            "rssi_*",
            "--map",
        ])
        .arg(&map)
        .args(["--out", "hm"])
        .assert()
        .code(2)
        .stderr(predicate::str::contains("'rssi_*' matches no column"));
    assert!(!t.path("hm").exists());
}

#[test]
fn existing_output_needs_force_and_missing_value_is_honoured() {
    let t = CliTest::new();
    let map = shared("data/maps/nav2/nav2_costmap_2d/test/map/TenByTen.yaml");
    t.write(
        "fp.csv",
        "Timestamp,X_Pos,Y_Pos,A\n0,1.5,1.5,-100\n1,1.5,1.5,-60\n",
    );
    let run = |extra: &[&str]| {
        let mut c = t.cmd();
        c.args(["--json", "heatmap", "--fingerprint", "fp.csv", "--map"])
            .arg(&map)
            .args(["--out", "hm"])
            .args(extra);
        c.output().unwrap()
    };
    let first = run(&[]);
    assert_eq!(first.status.code(), Some(0));
    assert_eq!(stdout_json(&first)["anchors"][0]["min_block_dbm"], -80.0);
    let again = run(&["--missing-value", "-100"]);
    assert_eq!(again.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&again.stderr).contains("--force"));
    let forced = run(&["--missing-value", "-100", "--force", "--range", "-90:-40"]);
    assert_eq!(forced.status.code(), Some(0));
    let s = stdout_json(&forced);
    assert_eq!(s["anchors"][0]["samples_missing"], 1);
    assert_eq!(s["anchors"][0]["min_block_dbm"], -60.0);
    assert_eq!(s["range_dbm"], serde_json::json!([-90.0, -40.0]));
}

/// The shared column flags: `?` globs, and missing-value spellings of either old reader.
#[test]
fn rssi_globs_and_missing_spellings_are_shared_with_train_localizer() {
    let t = CliTest::new();
    let map = shared("data/maps/nav2/nav2_costmap_2d/test/map/TenByTen.yaml");
    t.write(
        "fp.csv",
        "ts,x,y,r1,r2,r10\n0,1.5,1.5,-60,n/a,-70\n1,1.5,1.5,-NaN,-50,-70\n",
    );
    let out = t
        .cmd()
        .args(["--json", "heatmap", "--fingerprint", "fp.csv", "--map"])
        .arg(&map)
        .args(["--x-col", "x", "--y-col", "y", "--rssi-cols", "r?"])
        .args(["--out", "hm"])
        .output()
        .unwrap();
    assert_eq!(
        out.status.code(),
        Some(0),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let s = stdout_json(&out);
    assert_eq!(s["anchors"].as_array().unwrap().len(), 2, "r10 is not r?");
    assert_eq!(s["anchors"][0]["samples_missing"], 1);
    assert_eq!(s["anchors"][1]["samples_missing"], 1);
}

#[test]
fn a_panel_too_large_to_draw_is_exit_2_naming_the_flag_not_a_panic() {
    let t = CliTest::new();
    let o = t
        .cmd()
        .args(["heatmap", "--fingerprint"])
        .arg(calib_table())
        .args(["--x-col", "x", "--y-col", "y", "--rssi-cols", "rssi_*"])
        .arg("--map")
        .arg(calib_map())
        .args(["--size", "4000000000", "--out", "hm"])
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(
        err.contains("at most 16384 a side (a smaller --size"),
        "{err}"
    );
    assert!(!err.contains("panicked"), "{err}");
    assert!(!t.path("hm").exists());
}
