//! `falltool bag-to-fingerprint`.

use std::path::{Path, PathBuf};

use crate::common::{CliTest, read_json, repo, shared, stdout_json};
use predicates::prelude::*;

fn nav2_mcap() -> PathBuf {
    shared("data/ros2bags/nav2_turtlebot/nav2_turtlebot.mcap")
}

fn ble_bag(storage: &str) -> PathBuf {
    repo().join(format!("sample-data/ble-bag/calib4_{storage}"))
}

const BLE_FIELDS: [&str; 6] = [
    "--rssi-topic",
    "/ble_scan",
    "--rssi-id-field",
    "readings[].anchor_id",
    "--rssi-value-field",
    "readings[].rssi",
];

fn read_csv(path: &Path) -> (Vec<String>, Vec<Vec<String>>) {
    let text = std::fs::read_to_string(path).unwrap();
    let mut lines = text.lines();
    let header = lines
        .next()
        .unwrap()
        .split(',')
        .map(str::to_string)
        .collect();
    let rows = lines
        .map(|l| l.split(',').map(str::to_string).collect())
        .collect();
    (header, rows)
}

/// Every odometry pose and map→odom transform of the real nav2 bag decodes exactly to the
/// values in poses_golden.csv, from MCAP (zstd chunk) and from the sqlite3 conversion.
#[test]
fn nav2_bag_decodes_exactly_in_both_storages() {
    let t = CliTest::new();
    let (gh, golden) = read_csv(&shared("data/ros2bags/nav2_turtlebot/poses_golden.csv"));
    assert_eq!(golden.len(), 2639 + 921);
    for (name, bag) in [
        ("mcap", nav2_mcap()),
        ("db3", shared("data/ros2bags/nav2_turtlebot_sqlite3")),
    ] {
        let out = t.path(&format!("{name}.csv"));
        t.cmd()
            .args(["bag-to-fingerprint", "--bag"])
            .arg(&bag)
            .arg("--poses-csv")
            .arg(&out)
            .assert()
            .success();
        let (h, rows) = read_csv(&out);
        assert_eq!(h, gh);
        assert_eq!(rows.len(), golden.len(), "{name}");
        for (r, g) in rows.iter().zip(&golden) {
            assert_eq!(r[..6], g[..6], "{name}: {r:?} vs {g:?}");
            for k in 6..13 {
                let (a, b): (f64, f64) = (r[k].parse().unwrap(), g[k].parse().unwrap());
                assert_eq!(a, b, "{name} column {} of {r:?}", gh[k]);
            }
        }
    }
}

fn df_table() -> Vec<(f64, f64, f64, Vec<Option<f64>>)> {
    let text =
        std::fs::read_to_string(shared("data/rssi/calib2021/calibration/calib4_df.csv")).unwrap();
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    assert_eq!(
        header,
        [
            "", "ts", "x", "heading", "y", "rssi_3", "rssi_4", "rssi_5", "rssi_8", "rssi_10",
            "rssi_11"
        ]
    );
    lines
        .map(|l| {
            let f: Vec<&str> = l.split(',').collect();
            let num = |s: &str| s.parse::<f64>().ok();
            (
                num(f[1]).unwrap() / 1e9,
                num(f[2]).unwrap(),
                num(f[4]).unwrap(),
                f[5..11].iter().map(|s| num(s)).collect(),
            )
        })
        .collect()
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

/// The bag made from calib2021 session 4 (scripts/make_ble_bag.py) against the authors' own
/// fingerprint table calib4_df.csv: positions agree to the drift model's few millimetres
/// (nearest) and the RSSI to about 2 dB (the authors bin single packets into 1/3 s rows; the
/// bag carries one reading per anchor report, the mean of its packets in dB).
#[test]
fn ble_bag_matches_the_datasets_fingerprint_table() {
    let t = CliTest::new();
    let table = df_table();
    let times: Vec<f64> = table.iter().map(|r| r.0).collect();
    let mut outputs = Vec::new();
    for (storage, align) in [("mcap", "nearest"), ("sqlite3", "nearest"), ("mcap", "dtw")] {
        let out = t.path(&format!("{storage}-{align}.csv"));
        let o = t
            .cmd()
            .args(["--json", "bag-to-fingerprint", "--bag"])
            .arg(ble_bag(storage))
            .arg("--out")
            .arg(&out)
            .args(BLE_FIELDS)
            .args(["--align", align, "--tolerance", "0.6"])
            .output()
            .unwrap();
        assert_eq!(
            o.status.code(),
            Some(0),
            "{}",
            String::from_utf8_lossy(&o.stderr)
        );
        let s = stdout_json(&o);
        assert_eq!(s["rssi_messages"], 276);
        assert_eq!(s["definitions"]["/ble_scan"], "bag");
        assert!(s["rssi_residuals"]["max_abs_s"].as_f64().unwrap() < 1.0);
        let (header, rows) = read_csv(&out);
        assert_eq!(
            header,
            [
                "Timestamp",
                "X_Pos",
                "Y_Pos",
                "3",
                "4",
                "5",
                "8",
                "10",
                "11"
            ]
        );
        let mut pos_err = Vec::new();
        let mut rssi_err = Vec::new();
        for r in &rows {
            let ts: f64 = r[0].parse().unwrap();
            let k = times.partition_point(|&x| x < ts);
            let k = if k == times.len() || (k > 0 && ts - times[k - 1] <= times[k] - ts) {
                k - 1
            } else {
                k
            };
            let (x, y): (f64, f64) = (r[1].parse().unwrap(), r[2].parse().unwrap());
            pos_err.push((x - table[k].1).hypot(y - table[k].2));
            for a in 0..6 {
                let ours: f64 = r[3 + a].parse().unwrap();
                if ours.is_nan() {
                    continue;
                }
                let theirs = table[k].3[a].expect("the authors' row has every anchor we heard");
                rssi_err.push((ours - theirs).abs());
            }
        }
        assert_eq!(rssi_err.len(), 359);
        let max_pos = pos_err.iter().copied().fold(0.0, f64::max);
        if align == "nearest" {
            assert!(max_pos < 0.005, "{storage}: max position error {max_pos}");
        } else {
            // DTW may warp a sample onto a pose up to ~0.7 s away (0.15 m/s robot).
            assert!(median(pos_err.clone()) < 0.005);
            assert!(max_pos < 0.25, "dtw max position error {max_pos}");
        }
        let m = median(rssi_err);
        assert!((1.0..3.0).contains(&m), "median RSSI difference {m} dB");
        outputs.push(std::fs::read(&out).unwrap());
        let anchors = read_json(&t.path(&format!("{storage}-{align}.anchors.json")));
        assert_eq!(anchors["anchors"][5]["id"], "11");
        assert_eq!(anchors["anchors"][5]["column"], 8);
        let manifest = read_json(&t.path(&format!("{storage}-{align}.manifest.json")));
        assert_eq!(manifest["subcommand"], "bag-to-fingerprint");
        assert_eq!(manifest["inputs"].as_array().unwrap().len(), 1);
    }
    assert_eq!(
        outputs[0], outputs[1],
        "MCAP and sqlite3 give the same table"
    );
}

#[test]
fn fill_and_refusing_to_overwrite() {
    let t = CliTest::new();
    let run = |extra: &[&str]| {
        t.cmd()
            .args(["-q", "bag-to-fingerprint", "--bag"])
            .arg(ble_bag("mcap"))
            .args(["--out", "fp.csv"])
            .args(BLE_FIELDS)
            .args(extra)
            .assert()
    };
    run(&["--fill", "-100", "--align", "interp"]).success();
    let (_, rows) = read_csv(&t.path("fp.csv"));
    assert!(rows.iter().all(|r| !r.iter().any(|c| c == "NaN")));
    assert!(rows.iter().any(|r| r.iter().any(|c| c == "-100.0")));
    run(&[])
        .code(2)
        .stderr(predicate::str::contains("already exists"));
    run(&["--force"]).success();
    let (_, rows) = read_csv(&t.path("fp.csv"));
    assert!(rows.iter().any(|r| r.iter().any(|c| c == "NaN")));
}

fn first_chunk_crc_offset(bytes: &[u8]) -> usize {
    // Magic (8 bytes), then records: opcode (1), length (8), body. Chunk = 0x06; its body starts
    // with start time, end time, uncompressed size (8 each), then the uncompressed CRC.
    let mut pos = 8;
    loop {
        let op = bytes[pos];
        let len = u64::from_le_bytes(bytes[pos + 1..pos + 9].try_into().unwrap()) as usize;
        if op == 0x06 {
            return pos + 9 + 24;
        }
        pos += 9 + len;
    }
}

#[test]
fn corrupt_bags_exit_2_with_a_clear_message() {
    let t = CliTest::new();
    let bytes = std::fs::read(nav2_mcap()).unwrap();
    // A recording cut short is no longer an error: it is read front to back with a warning
    // (issue 17; a_recording_cut_short_is_read_front_to_back_with_a_warning).
    let mut bad_crc = bytes.clone();
    let at = first_chunk_crc_offset(&bad_crc);
    bad_crc[at] ^= 0xff;
    std::fs::write(t.path("badcrc.mcap"), &bad_crc).unwrap();
    {
        let c = rusqlite::Connection::open(t.path("other.db3")).unwrap();
        c.execute_batch("CREATE TABLE people(name TEXT); INSERT INTO people VALUES ('x');")
            .unwrap();
    }
    std::fs::write(t.path("text.db3"), "not a database at all, just text\n").unwrap();
    let cases: [(&str, &[&str], &str); 6] = [
        ("badcrc.mcap", &[], "Chunk CRC failed"),
        (
            "other.db3",
            &[],
            "is not a rosbag2 sqlite3 database: it has no `topics` table",
        ),
        (
            "text.db3",
            &[],
            "is neither an MCAP file, a sqlite3 file nor a rosbag2 folder",
        ),
        (
            "NAV2",
            &["--odom-topic", "/odometry"],
            "topic /odometry is not in the bag",
        ),
        (
            "BLE",
            &["--rssi-value-field", "readings[].rsi"],
            "has no field `rsi`",
        ),
        (
            "BLE",
            &["--rssi-topic", "/wifi"],
            "topic /wifi is not in the bag",
        ),
    ];
    for (bag, extra, message) in cases {
        let bag_path = match bag {
            "NAV2" => nav2_mcap(),
            "BLE" => ble_bag("sqlite3"),
            b => t.path(b),
        };
        let mut cmd = t.cmd();
        cmd.args(["bag-to-fingerprint", "--bag"]).arg(&bag_path);
        if bag == "BLE" {
            cmd.args(["--out", "fp.csv"]);
            // The BLE flags, less the one this case overrides.
            for pair in BLE_FIELDS.chunks(2) {
                if !extra.contains(&pair[0]) {
                    cmd.args(pair);
                }
            }
        } else {
            cmd.args(["--poses-csv", "poses.csv"]);
        }
        cmd.args(extra)
            .assert()
            .code(2)
            .stderr(predicate::str::starts_with("error: "))
            .stderr(predicate::str::contains(message));
        assert!(!t.path("fp.csv").exists() && !t.path("poses.csv").exists());
    }
}

#[test]
fn rosbag2_test_bags_open_in_both_storages() {
    // Metadata versions 4 and 7, no odometry: a clear error naming the topics that exist.
    for bag in [
        "talker_mcap",
        "talker_sqlite3",
        "cdr_test_mcap",
        "cdr_test_sqlite3",
    ] {
        let t = CliTest::new();
        t.cmd()
            .args(["bag-to-fingerprint", "--bag"])
            .arg(shared(&format!("data/ros2bags/rosbag2_tests/{bag}")))
            .args(["--poses-csv", "p.csv"])
            .assert()
            .code(2)
            .stderr(predicate::str::contains("topic /odom is not in the bag"))
            .stderr(predicate::str::contains("/topic").or(predicate::str::contains("/test_topic")));
    }
}

/// The nav2 bag rewritten without chunks: its messages are then covered only by the data
/// section CRC.
fn unchunked_nav2() -> Vec<u8> {
    let bytes = std::fs::read(nav2_mcap()).unwrap();
    let mut out = std::io::Cursor::new(Vec::new());
    {
        let mut w = mcap::WriteOptions::new()
            .use_chunks(false)
            .create(&mut out)
            .unwrap();
        for m in mcap::MessageStream::new(&bytes).unwrap() {
            w.write(&m.unwrap()).unwrap();
        }
        w.finish().unwrap();
    }
    out.into_inner()
}

/// Top-level records of an MCAP file: (offset, opcode, body length).
fn mcap_records(bytes: &[u8]) -> Vec<(usize, u8, usize)> {
    let mut out = Vec::new();
    let mut pos = 8;
    while pos + 9 <= bytes.len() {
        let len = u64::from_le_bytes(bytes[pos + 1..pos + 9].try_into().unwrap()) as usize;
        out.push((pos, bytes[pos], len));
        pos += 9 + len;
    }
    out
}

fn poses(t: &CliTest, bag: &Path, out: &str) -> std::process::Output {
    t.cmd()
        .args(["bag-to-fingerprint", "--bag"])
        .arg(bag)
        .args(["--poses-csv", out])
        .output()
        .unwrap()
}

#[test]
fn a_recording_cut_short_is_read_front_to_back_with_a_warning() {
    let t = CliTest::new();
    let full = poses(&t, &nav2_mcap(), "full.csv");
    assert!(full.status.success());
    let (header, full_rows) = read_csv(&t.path("full.csv"));
    let bytes = std::fs::read(nav2_mcap()).unwrap();
    // Cut inside the first chunk (a recorder that lost power) and at a record boundary after
    // it (no data end, summary or end magic).
    let records = mcap_records(&bytes);
    let (chunk_at, _, chunk_len) = *records.iter().find(|r| r.1 == 0x06).unwrap();
    let after_chunk = chunk_at + 9 + chunk_len;
    for (name, cut) in [
        ("mid_chunk.mcap", chunk_at + chunk_len / 2),
        ("boundary.mcap", after_chunk),
    ] {
        std::fs::write(t.path(name), &bytes[..cut]).unwrap();
        let out = poses(&t, &t.path(name), "cut.csv");
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert!(out.status.success(), "{name}: {stderr}");
        assert!(stderr.contains("warning: "), "{stderr}");
        assert!(
            stderr.contains(name) && stderr.contains("cut short"),
            "{stderr}"
        );
        assert!(stderr.contains("bytes are unreadable"), "{stderr}");
        let (h, rows) = read_csv(&t.path("cut.csv"));
        assert_eq!(h, header);
        // The bag has one chunk: a cut inside it loses poses, one after it none.
        assert!(!rows.is_empty() && rows.len() <= full_rows.len(), "{name}");
        assert_eq!(rows.len() < full_rows.len(), name == "mid_chunk.mcap");
        // Every pose read is the full bag's, in order.
        assert_eq!(rows[..], full_rows[..rows.len()], "{name}");
        std::fs::remove_file(t.path("cut.csv")).unwrap();
    }
}

#[test]
fn a_flipped_byte_in_an_unchunked_message_fails_the_data_section_crc() {
    let t = CliTest::new();
    let mut bytes = unchunked_nav2();
    std::fs::write(t.path("clean.mcap"), &bytes).unwrap();
    assert!(
        poses(&t, &t.path("clean.mcap"), "clean.csv")
            .status
            .success()
    );
    let (at, _, len) = *mcap_records(&bytes).iter().find(|r| r.1 == 0x05).unwrap();
    bytes[at + 9 + len - 3] ^= 0x40;
    std::fs::write(t.path("flipped.mcap"), &bytes).unwrap();
    let out = poses(&t, &t.path("flipped.mcap"), "flipped.csv");
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{stderr}");
    assert!(stderr.contains("flipped.mcap"), "{stderr}");
    assert!(stderr.contains("Data section CRC failed"), "{stderr}");
    assert!(stderr.contains("bytes 8.."), "{stderr}");
    assert!(!t.path("flipped.csv").exists());
}

#[test]
fn a_record_length_past_the_end_fails_early_naming_the_record() {
    let t = CliTest::new();
    let mut bytes = std::fs::read(nav2_mcap()).unwrap();
    let (at, _, _) = *mcap_records(&bytes).iter().find(|r| r.1 == 0x06).unwrap();
    // Length ~1.9 GB: the reader must not try to buffer it (it used to allocate it all, then
    // fail; reads are now clamped to what the file still holds).
    bytes[at + 1 + 3] = 0x71;
    std::fs::write(t.path("long.mcap"), &bytes).unwrap();
    let out = poses(&t, &t.path("long.mcap"), "p.csv");
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{stderr}");
    assert!(stderr.contains("long.mcap"), "{stderr}");
    assert!(
        stderr.contains(&format!("chunk 0 (record 1) at byte {at}")),
        "{stderr}"
    );
    assert!(stderr.contains("runs past the end of the file"), "{stderr}");
}

#[test]
fn a_relative_folder_without_metadata_yaml_is_found() {
    let t = CliTest::new();
    std::fs::create_dir(t.path("no_yaml")).unwrap();
    std::fs::copy(nav2_mcap(), t.path("no_yaml/no_yaml_0.mcap")).unwrap();
    t.cmd()
        .args([
            "bag-to-fingerprint",
            "--bag",
            "no_yaml",
            "--poses-csv",
            "p.csv",
        ])
        .assert()
        .success();
    assert!(t.path("p.csv").exists());
}

#[test]
fn a_garbage_message_definitions_row_is_named() {
    let t = CliTest::new();
    let src = ble_bag("sqlite3");
    let db = std::fs::read_dir(&src)
        .unwrap()
        .map(|e| e.unwrap().path())
        .find(|p| p.extension().is_some_and(|e| e == "db3"))
        .unwrap();
    std::fs::copy(&db, t.path("bag.db3")).unwrap();
    {
        let c = rusqlite::Connection::open(t.path("bag.db3")).unwrap();
        c.execute_batch(
            "CREATE TABLE IF NOT EXISTS message_definitions(id INTEGER PRIMARY KEY, \
             topic_type TEXT, encoding TEXT, encoded_message_definition TEXT, \
             type_description_hash TEXT); \
             INSERT INTO message_definitions(topic_type, encoding, \
             encoded_message_definition, type_description_hash) \
             VALUES ('x/msg/Y', 'ros2msg', x'00ff00ff', '');",
        )
        .unwrap();
    }
    let out = poses(&t, &t.path("bag.db3"), "p.csv");
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{stderr}");
    assert!(stderr.contains("bag.db3"), "{stderr}");
    assert!(stderr.contains("message_definitions row "), "{stderr}");
}

#[test]
fn a_failed_run_leaves_no_poses_csv_and_a_table_never_appears_without_its_sidecars() {
    let t = CliTest::new();
    let run = |extra: &[&str]| {
        t.cmd()
            .args(["-q", "bag-to-fingerprint", "--bag"])
            .arg(ble_bag("mcap"))
            .args(["--out", "fp.csv", "--poses-csv", "poses.csv"])
            .args(BLE_FIELDS)
            .args(extra)
            .output()
            .unwrap()
    };
    // The poses decode, then the survey fails (no such map frame): nothing may be left.
    let o = run(&["--map-frame", "nowhere"]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(err.contains("no nowhere→odom transform"), "{err}");
    let left: Vec<_> = std::fs::read_dir(t.path("")).unwrap().flatten().collect();
    assert!(left.is_empty(), "{left:?}");
    // A good run writes all four, the table last.
    assert!(run(&[]).status.success());
    // A rename sets the file's ctime: the table was renamed in after the others.
    use std::os::unix::fs::MetadataExt as _;
    let renamed = |f: &str| {
        let m = std::fs::metadata(t.path(f)).unwrap();
        (m.ctime(), m.ctime_nsec())
    };
    for sidecar in ["fp.anchors.json", "fp.manifest.json", "poses.csv"] {
        assert!(renamed("fp.csv") >= renamed(sidecar), "{sidecar}");
    }
}

/// Every file of a folder: name, bytes and modification time.
fn folder_state(dir: &Path) -> Vec<(String, Vec<u8>, std::time::SystemTime)> {
    let mut files: Vec<_> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| {
            let p = e.unwrap().path();
            let meta = std::fs::metadata(&p).unwrap();
            (
                p.file_name().unwrap().to_string_lossy().into_owned(),
                std::fs::read(&p).unwrap(),
                meta.modified().unwrap(),
            )
        })
        .collect();
    files.sort();
    files
}

/// The sample bags copied into `root`: the MCAP folder, and the sqlite3 folder switched to
/// WAL mode (rosbag2's resilient preset), where a plain read-only open leaves `-shm` and
/// `-wal` files behind.
fn writable_bag_copies(root: &Path) -> [PathBuf; 2] {
    ["mcap", "sqlite3"].map(|storage| {
        let src = ble_bag(storage);
        let dst = root.join(src.file_name().unwrap());
        std::fs::create_dir_all(&dst).unwrap();
        for e in std::fs::read_dir(&src).unwrap() {
            let p = e.unwrap().path();
            std::fs::copy(&p, dst.join(p.file_name().unwrap())).unwrap();
        }
        if storage == "sqlite3" {
            let conn = rusqlite::Connection::open(dst.join("calib4_sqlite3.db3")).unwrap();
            let mode: String = conn
                .query_row("PRAGMA journal_mode=WAL", [], |r| r.get(0))
                .unwrap();
            assert_eq!(mode, "wal");
        }
        dst
    })
}

/// Reading a bag, as a folder or as its storage file, leaves the folder as it was: the same
/// listing, and every file's bytes and modification time.
fn assert_reads_leave_bags_untouched(t: &CliTest, bags: &[PathBuf], tag: &str) {
    for bag in bags {
        let before = folder_state(bag);
        let file = before
            .iter()
            .map(|(n, ..)| bag.join(n))
            .find(|p| p.extension().is_some_and(|e| e != "yaml"))
            .unwrap();
        for (k, input) in [bag, &file].into_iter().enumerate() {
            let out = t.path(&format!(
                "{tag}-{}-{k}.csv",
                bag.file_name().unwrap().to_string_lossy()
            ));
            let o = t
                .cmd()
                .args(["bag-to-fingerprint", "-q", "--bag"])
                .arg(input)
                .args(BLE_FIELDS)
                .arg("--out")
                .arg(&out)
                .output()
                .unwrap();
            assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
            assert!(out.is_file());
            let after = folder_state(bag);
            let names = |s: &[(String, Vec<u8>, std::time::SystemTime)]| {
                s.iter().map(|(n, ..)| n.clone()).collect::<Vec<_>>()
            };
            assert_eq!(names(&after), names(&before), "{}", input.display());
            assert!(after == before, "{}: a file changed", input.display());
        }
    }
}

#[test]
fn reading_a_bag_leaves_its_folder_untouched() {
    let t = CliTest::new();
    let root = t.path("bags");
    std::fs::create_dir_all(&root).unwrap();
    let bags = writable_bag_copies(&root);
    assert_reads_leave_bags_untouched(&t, &bags, "rw");
}

/// A bag on read-only storage (a recording on a write-protected card, a shared dataset) is
/// read as any other: root, whom permissions do not stop, gets a tmpfs remounted read-only.
#[test]
fn a_bag_in_a_read_only_folder_is_read() {
    use std::os::unix::fs::PermissionsExt as _;
    let t = CliTest::new();
    let root = t.path("ro");
    std::fs::create_dir_all(&root).unwrap();
    // SAFETY: geteuid has no preconditions.
    let as_root = unsafe { libc::geteuid() } == 0;
    let mount = |args: &[&str]| {
        std::process::Command::new("mount")
            .args(args)
            .arg(&root)
            .stderr(std::process::Stdio::null())
            .status()
            .is_ok_and(|s| s.success())
    };
    let mounted = as_root && mount(&["-t", "tmpfs", "-o", "size=16m", "tmpfs"]);
    if as_root && !mounted {
        let _ = crate::common::require(None::<()>, "mount (a tmpfs for a read-only folder)");
        return;
    }
    /// Unmounts the tmpfs (or makes the folders writable again) even when an assert fails.
    struct Restore(Vec<PathBuf>, bool);
    impl Drop for Restore {
        fn drop(&mut self) {
            if self.1 {
                let _ = std::process::Command::new("umount")
                    .arg(&self.0[0])
                    .status();
            } else {
                for dir in &self.0 {
                    let _ = std::fs::set_permissions(dir, std::fs::Permissions::from_mode(0o755));
                }
            }
        }
    }
    let bags = writable_bag_copies(&root);
    let _restore = Restore(
        std::iter::once(root.clone())
            .chain(bags.iter().cloned())
            .collect(),
        mounted,
    );
    if mounted {
        assert!(mount(&["-o", "remount,ro"]), "remount read-only");
    } else {
        for dir in bags.iter().chain([&root]) {
            std::fs::set_permissions(dir, std::fs::Permissions::from_mode(0o555)).unwrap();
        }
    }
    // Really read-only: creating a file fails.
    assert!(std::fs::write(bags[1].join("probe"), b"x").is_err());
    assert_reads_leave_bags_untouched(&t, &bags, "ro");
}
