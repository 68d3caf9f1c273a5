//! `falltool yolo-convert` on a synthetic E-FPDS tree drawn by the test.

use std::path::Path;

use crate::common::{CliTest, read_json};
use predicates::prelude::*;

/// A 640×480 image with a dark rectangle where the first box is (E-FPDS frame size).
fn draw_image(path: &Path, w: u32, h: u32) {
    let mut img = image::RgbImage::from_pixel(w, h, image::Rgb([200, 190, 180]));
    for y in 200..260.min(h) {
        for x in 100..300.min(w) {
            img.put_pixel(x, y, image::Rgb([40, 30, 20]));
        }
    }
    std::fs::create_dir_all(path.parent().unwrap()).unwrap();
    img.save(path).unwrap();
}

/// split1 (train): a both, b fallen partly outside (clipped), c empty;
/// split4 (test): d with one good row and four bad rows; split12 (val): e (jpg) a duplicate row.
fn efpds_tree(t: &CliTest) {
    for (rel, ann) in [
        ("E/split1/a.png", "1 100 300 200 260\n-1 10 60 20 220\n"),
        ("E/split1/b.png", "1 600 700 400 470\n"),
        ("E/split1/c.png", ""),
        (
            "E/split4/d.png",
            "-1 50 150 100 400\n1 10 20 30\n2 1 2 3 4\n1 50 40 10 20\n1 700 800 10 20\n",
        ),
        ("E/split12/e.jpg", "1 100 300 200 260\n1 100 300 200 260\n"),
    ] {
        draw_image(&t.path(rel), 640, 480);
        t.write(&Path::new(rel).with_extension("txt").to_string_lossy(), ann);
    }
    // A folder not in the split map is skipped.
    draw_image(&t.path("E/split9/z.png"), 640, 480);
    t.write("E/split9/z.txt", "1 1 2 3 4\n");
}

fn read(t: &CliTest, rel: &str) -> String {
    std::fs::read_to_string(t.path(rel)).unwrap_or_else(|e| panic!("{rel}: {e}"))
}

/// `falltool yolo-convert` of the EFPDS-shaped tree `E` (see [`efpds_tree`]) into `out`, with
/// its splits 1 → train, 12 → val, 4 → test; the test adds flags.
fn convert_efpds(t: &CliTest, out: &str) -> assert_cmd::Command {
    let mut cmd = t.cmd();
    cmd.args(["yolo-convert", "--input", "E", "--out", out])
        .args(["--train", "1", "--val", "12", "--test", "4"]);
    cmd
}

#[test]
fn converts_synthetic_efpds_and_reports_bad_rows() {
    let t = CliTest::new();
    efpds_tree(&t);
    let out = convert_efpds(&t, "Y")
        .args(["--json"])
        .assert()
        .success()
        .stderr(predicate::str::contains(
            "split4/d.txt:2: expected 5 columns",
        ))
        .stderr(predicate::str::contains("split4/d.txt:3: unknown class 2"))
        .stderr(predicate::str::contains(
            "split4/d.txt:4: left 50 > right 40",
        ))
        .stderr(predicate::str::contains("split4/d.txt:5: box"))
        .get_output()
        .clone();
    // Hand-checked rows: fallen (100..300, 200..260) of 640x480 → centre (200, 230), 200x60.
    assert_eq!(
        read(&t, "Y/labels/train/split1_a.txt"),
        "0 0.312500 0.479167 0.312500 0.125000\n1 0.054688 0.250000 0.078125 0.416667\n"
    );
    // Clipped at the right and bottom edge: x 600..640, y 400..470.
    assert_eq!(
        read(&t, "Y/labels/train/split1_b.txt"),
        "0 0.968750 0.906250 0.062500 0.145833\n"
    );
    assert_eq!(read(&t, "Y/labels/train/split1_c.txt"), "");
    assert_eq!(
        read(&t, "Y/labels/test/split4_d.txt"),
        "1 0.156250 0.520833 0.156250 0.625000\n"
    );
    // The duplicate row is dropped by Ultralytics' check.
    assert_eq!(
        read(&t, "Y/labels/val/split12_e.txt"),
        "0 0.312500 0.479167 0.312500 0.125000\n"
    );
    assert!(t.path("Y/images/val/split12_e.jpg").is_file());
    assert!(!t.path("Y/images/train/split9_z.png").exists());
    // Unresized images are copied byte for byte.
    assert_eq!(
        std::fs::read(t.path("Y/images/train/split1_a.png")).unwrap(),
        std::fs::read(t.path("E/split1/a.png")).unwrap()
    );
    let yaml = read(&t, "Y/data.yaml");
    assert!(yaml.contains("train: images/train\nval: images/val\ntest: images/test\n"));
    assert!(yaml.contains("names:\n  0: fallen\n  1: not_fallen\n"));
    assert!(yaml.contains(&format!("path: '{}'", t.path("Y").display())));
    assert_eq!(
        read(&t, "Y/split_table.csv"),
        "split,fallen_only,not_fallen_only,no_person,both,fallen_people,not_fallen_people,total_people,total_images\n\
         train,1,0,1,1,2,1,3,3\nval,1,0,0,0,1,0,1,1\ntest,0,1,0,0,0,1,1,1\n"
    );
    let report = read_json(&t.path("Y/conversion_report.json"));
    let lines: Vec<i64> = report["rows_dropped"]
        .as_array()
        .unwrap()
        .iter()
        .map(|r| r["line"].as_i64().unwrap())
        .collect();
    assert_eq!(lines, vec![2, 3, 4, 5]);
    assert!(
        report["rows_dropped"][0]["file"]
            .as_str()
            .unwrap()
            .ends_with("split4/d.txt")
    );
    assert_eq!(report["boxes_clipped"], 1);
    assert_eq!(
        report["label_check_violations"].as_array().unwrap().len(),
        1
    );
    assert_eq!(report["folders_skipped"], serde_json::json!(["split9"]));
    let summary = crate::common::stdout_json(&out);
    assert_eq!(summary["split_table"][0]["total_people"], 3);
    let manifest = read_json(&t.path("Y/manifest.json"));
    assert_eq!(manifest["details"]["rows_dropped"], 4);
    assert_eq!(manifest["inputs"].as_array().unwrap().len(), 5);
}

#[test]
fn letterbox_resize_moves_boxes_and_pads_with_114() {
    let t = CliTest::new();
    efpds_tree(&t);
    convert_efpds(&t, "Y")
        .args(["--imgsz", "320", "-q"])
        .assert()
        .success();
    // Scale 0.5, content 320x240 with 40 px above: x 50..150, y 140..170 of 320x320.
    assert_eq!(
        read(&t, "Y/labels/train/split1_a.txt")
            .lines()
            .next()
            .unwrap(),
        "0 0.312500 0.484375 0.312500 0.093750"
    );
    assert!(t.path("Y/images/val/split12_e.png").is_file());
    let img = image::open(t.path("Y/images/train/split1_a.png"))
        .unwrap()
        .to_rgb8();
    assert_eq!(img.dimensions(), (320, 320));
    assert_eq!(img.get_pixel(5, 5).0, [114, 114, 114]);
    assert_eq!(img.get_pixel(100, 150).0, [40, 30, 20]);
    // Fit keeps the aspect ratio without padding.
    convert_efpds(&t, "F")
        .args(["--imgsz", "320", "--resize", "fit", "-q"])
        .assert()
        .success();
    let img = image::open(t.path("F/images/train/split1_a.png")).unwrap();
    assert_eq!((img.width(), img.height()), (320, 240));
}

#[test]
fn strict_mode_and_bad_trees_fail_naming_the_file() {
    let t = CliTest::new();
    efpds_tree(&t);
    convert_efpds(&t, "Y")
        .args(["--strict"])
        .assert()
        .code(2)
        .stderr(predicate::str::contains("4 bad annotation row(s)"))
        .stderr(predicate::str::contains("d.txt:2"));
    assert!(!t.path("Y").exists());
    // The default split map needs split2, which this tree lacks.
    t.cmd()
        .args(["yolo-convert", "--input", "E", "--out", "Y"])
        .assert()
        .code(2)
        .stderr(predicate::str::contains("split2 is missing"));
    // An annotation without its image.
    t.write("E/split1/ghost.txt", "1 1 2 3 4\n");
    convert_efpds(&t, "Y")
        .assert()
        .code(2)
        .stderr(predicate::str::contains(
            "ghost.txt refers to a missing image",
        ));
    std::fs::remove_file(t.path("E/split1/ghost.txt")).unwrap();
    // An image that does not decode.
    t.write("E/split4/broken.png", "not a png");
    t.write("E/split4/broken.txt", "");
    convert_efpds(&t, "Y")
        .args(["--imgsz", "64"])
        .assert()
        .code(2)
        .stderr(predicate::str::contains("broken.png does not decode"));
}
