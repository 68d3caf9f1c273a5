//! The bad-input corpus: small malformed files for all nine subcommands, each generated here
//! from a valid one by one defect. Every case must exit 2, name the file and where in it
//! (line, record, byte offset or field) or the flag that would fix it, and leave nothing at
//! the output path (no output, no staging folder). All cases run in one test that reports
//! every failure at once.

use std::ffi::OsString;
use std::path::{Path, PathBuf};

use crate::common::{CliTest, repo, shared};

/// One defective input and what its error must say.
struct Case {
    name: String,
    /// Files written into the case's folder: (relative path, contents).
    files: Vec<(String, Vec<u8>)>,
    args: Vec<OsString>,
    /// Each must occur in stderr.
    expect: Vec<String>,
    /// The output path (relative to the case's folder) that must not exist afterwards.
    out: String,
}

fn case(name: &str, args: &[&str], expect: &[&str]) -> Case {
    Case {
        name: name.to_string(),
        files: Vec::new(),
        args: args.iter().map(OsString::from).collect(),
        expect: expect.iter().map(|s| s.to_string()).collect(),
        out: "out".to_string(),
    }
}

impl Case {
    fn file(mut self, rel: &str, bytes: impl Into<Vec<u8>>) -> Self {
        self.files.push((rel.to_string(), bytes.into()));
        self
    }
    fn arg(mut self, a: impl Into<OsString>) -> Self {
        self.args.push(a.into());
        self
    }
    fn out(mut self, rel: &str) -> Self {
        self.out = rel.to_string();
        self
    }
}

/// The valid inputs every case starts from, made once.
struct Base {
    t: CliTest,
}

impl Base {
    fn new() -> Self {
        let t = CliTest::new();
        Self { t }
    }
    fn path(&self, rel: &str) -> PathBuf {
        self.t.path(rel)
    }
}

fn read(p: &Path) -> Vec<u8> {
    std::fs::read(p).unwrap_or_else(|e| panic!("{}: {e}", p.display()))
}

fn text(p: &Path) -> String {
    String::from_utf8(read(p)).unwrap()
}

/// Two real SisFall trials (one fall, one ADL) of a subject, with `bad` replacing one file.
fn sisfall_case(name: &str, bad_name: &str, bad: &[u8], expect: &[&str]) -> Case {
    let subset = shared("data/sisfall/subset");
    case(
        name,
        &["sisfall-prep", "-q", "--input", "S", "--out", "out"],
        expect,
    )
    .file(
        "S/SA01/F01_SA01_R01.txt",
        read(&subset.join("SA01/F01_SA01_R01.txt")),
    )
    .file(
        "S/SA01/D01_SA01_R01.txt",
        read(&subset.join("SA01/D01_SA01_R01.txt")),
    )
    .file(&format!("S/SA01/{bad_name}"), bad.to_vec())
}

fn sisfall_cases() -> Vec<Case> {
    let good = text(&shared("data/sisfall/subset/SA01/F02_SA01_R01.txt"));
    let lines: Vec<&str> = good.lines().collect();
    let with_line = |k: usize, replacement: &str| {
        let mut l = lines.clone();
        l[k] = replacement;
        l.join("\n") + "\n"
    };
    let f = "F02_SA01_R01.txt";
    vec![
        sisfall_case(
            "sisfall: 8 columns",
            f,
            with_line(2, "  17, -34, 246, 10, 20, 30, 1, 2;").as_bytes(),
            &[f, "line 3"],
        ),
        sisfall_case(
            "sisfall: not a number",
            f,
            with_line(4, "  17, -34, 2x6, 10, 20, 30, 1, 2, 3;").as_bytes(),
            &[f, "line 5"],
        ),
        sisfall_case(
            "sisfall: i32 overflow",
            f,
            with_line(1, "  99999999999, -34, 246, 10, 20, 30, 1, 2, 3;").as_bytes(),
            &[f, "line 2"],
        ),
        sisfall_case("sisfall: NUL bytes", f, b"\0\0\0\0 1, 2;\n", &[f, "line 1"]),
        sisfall_case("sisfall: empty trial", f, b"", &[f]),
        sisfall_case(
            "sisfall: unknown activity",
            "F99_SA01_R01.txt",
            good.as_bytes(),
            &["F99_SA01_R01.txt", "F99"],
        ),
        sisfall_case(
            "sisfall: malformed name",
            "F02-SA01-R01.txt",
            good.as_bytes(),
            &["F02-SA01-R01.txt"],
        ),
    ]
}

fn combine_cases() -> Vec<Case> {
    let run = |name: &str, file: &str, body: &str, expect: &[&str]| {
        case(
            name,
            &["combine-reliability", "-q", "--input", file, "--out", "out"],
            expect,
        )
        .file(file, body.as_bytes())
    };
    vec![
        run(
            "stages: TOML syntax",
            "s.toml",
            "[[stages]]\nrole = \"detector\"\naccuracy = = 1\n",
            &["s.toml", "line 3"],
        ),
        run(
            "stages: JSON syntax",
            "s.json",
            "{\"stages\": [{\"role\": \"detector\",\n \"accuracy\": 0.9,,}]}",
            &["s.json", "line 2"],
        ),
        run(
            "stages: unknown field",
            "s.json",
            "{\"stages\": [{\"role\": \"detector\", \"acuracy\": 0.9}]}",
            &["s.json", "acuracy"],
        ),
        run(
            "stages: rate above 1",
            "s.toml",
            "[[stages]]\nrole = \"detector\"\nsensitivity = 1.5\nspecificity = 0.9\n",
            &["s.toml", "sensitivity"],
        ),
        run(
            "stages: empty counts",
            "s.toml",
            "[[stages]]\nrole = \"detector\"\ntp = 0\nfn = 0\ntn = 5\nfp = 1\n",
            &["s.toml", "stages[0]"],
        ),
        run(
            "stages: unknown role",
            "s.toml",
            "[[stages]]\nrole = \"oracle\"\naccuracy = 0.9\n",
            &["s.toml", "role"],
        ),
        run(
            "stages: unknown extension",
            "s.yaml",
            "stages: []\n",
            &["s.yaml", ".toml"],
        ),
        run(
            "stages: negative load",
            "s.toml",
            "[[stages]]\nrole = \"detector\"\naccuracy = 0.9\n[load]\ntriggers_per_day = -3\n",
            &["s.toml", "triggers_per_day"],
        ),
        run(
            "stages: a key given twice (JSON)",
            "s.json",
            "{\"stages\": [{\"role\": \"detector\", \"accuracy\": 0.9, \"accuracy\": 0.1}]}",
            &["s.json", "accuracy"],
        ),
        run(
            "stages: a key given twice (TOML)",
            "s.toml",
            "[[stages]]\nrole = \"detector\"\naccuracy = 0.9\naccuracy = 0.1\n",
            &["s.toml", "accuracy", "line 4"],
        ),
        case(
            "--stage: a key given twice",
            &[
                "combine-reliability",
                "-q",
                "--stage",
                "detector:accuracy=0.9,accuracy=0.1",
                "--out",
                "out",
            ],
            &["--stage detector:accuracy=0.9,accuracy=0.1: accuracy: given twice"],
        ),
        case(
            "--triggers-per-day: negative",
            &[
                "combine-reliability",
                "-q",
                "--paper",
                "--triggers-per-day=-3",
                "--out",
                "out",
            ],
            &["--triggers-per-day: -3 must be a finite number ≥ 0"],
        ),
    ]
}

fn calibration_rows(n: usize) -> Vec<String> {
    let t = text(&repo().join("sample-data/calib2021/calibration_df.csv"));
    t.lines().take(n + 1).map(str::to_string).collect()
}

fn fingerprint_with(k: usize, replace: impl Fn(&str) -> String, n: usize) -> String {
    let mut rows = calibration_rows(n);
    rows[k] = replace(&rows[k]);
    rows.join("\n") + "\n"
}

/// Replaces the `col`-th cell of a CSV line.
fn cell(line: &str, col: usize, value: &str) -> String {
    let mut c: Vec<String> = line.split(',').map(str::to_string).collect();
    c[col] = value.to_string();
    c.join(",")
}

fn localizer_cases() -> Vec<Case> {
    let header = calibration_rows(0)[0].clone();
    let cols: Vec<&str> = header.split(',').collect();
    let x = cols.iter().position(|c| *c == "x").unwrap();
    let rssi = cols
        .iter()
        .position(|c| c.starts_with("rssi"))
        .unwrap_or(cols.len() - 1);
    let train = |name: &str, body: String, extra: &[&str], expect: &[&str]| {
        let mut c = case(
            name,
            &[
                "train-localizer",
                "-q",
                "--fingerprint",
                "f.csv",
                "--rssi-cols",
                "rssi_*",
                "--x-col",
                "x",
                "--y-col",
                "y",
                "--models",
                "decision-tree",
                "--out",
                "out",
            ],
            expect,
        )
        .file("f.csv", body.into_bytes());
        for a in extra {
            c = c.arg(a);
        }
        c
    };
    let map_yaml = text(&repo().join("sample-data/calib2021-map/map.yaml"));
    let map_pgm = read(&repo().join("sample-data/calib2021-map/map.pgm"));
    let heat = |name: &str, body: String, extra: &[&str], expect: &[&str]| {
        let mut c = case(
            name,
            &[
                "heatmap",
                "-q",
                "--fingerprint",
                "f.csv",
                "--rssi-cols",
                "rssi_*",
                "--x-col",
                "x",
                "--y-col",
                "y",
                "--map",
                "map.yaml",
                "--out",
                "out",
            ],
            expect,
        )
        .file("f.csv", body.into_bytes())
        .file("map.yaml", map_yaml.clone().into_bytes())
        .file("map.pgm", map_pgm.clone());
        for a in extra {
            c = c.arg(a);
        }
        c
    };
    let dup_header = {
        let mut rows = calibration_rows(40);
        rows[0] = rows[0].replacen(cols[rssi], cols[x], 1);
        rows.join("\n") + "\n"
    };
    let ragged = fingerprint_with(7, |l| format!("{l},-70"), 40);
    let word = fingerprint_with(9, |l| cell(l, rssi, "strong"), 40);
    let nan_x = fingerprint_with(5, |l| cell(l, x, "NaN"), 40);
    let no_positions = {
        let mut rows = calibration_rows(40);
        for r in rows.iter_mut().skip(1) {
            *r = cell(r, x, "");
        }
        rows.join("\n") + "\n"
    };
    let header_only = calibration_rows(0).join("\n") + "\n";
    let no_reading = {
        let mut rows = calibration_rows(40);
        for r in rows.iter_mut().skip(1) {
            let cells: Vec<&str> = r.split(',').collect();
            *r = cells
                .iter()
                .zip(&cols)
                .map(|(v, c)| if c.starts_with("rssi") { "" } else { v })
                .collect::<Vec<_>>()
                .join(",");
        }
        rows.join("\n") + "\n"
    };
    let inf_x = fingerprint_with(5, |l| cell(l, x, "inf"), 40);
    let bad_quote = fingerprint_with(3, |l| cell(l, x, "\"1.5"), 40);
    let bad_time = fingerprint_with(6, |l| cell(l, 0, "noon"), 40);
    vec![
        train(
            "fingerprint: ragged row",
            ragged.clone(),
            &[],
            &["f.csv", "line 8"],
        ),
        train(
            "fingerprint: RSSI word",
            word.clone(),
            &[],
            &["f.csv", "line 10", cols[rssi]],
        ),
        train(
            "fingerprint: NaN position",
            nan_x.clone(),
            &[],
            &["f.csv", "line 6", "x"],
        ),
        train(
            "fingerprint: header only",
            header_only.clone(),
            &[],
            &["f.csv", "has 0"],
        ),
        train(
            "fingerprint: duplicate column",
            dup_header.clone(),
            &[],
            &["f.csv", "line 1", "appears twice", cols[x]],
        ),
        train(
            "fingerprint: unterminated quote",
            bad_quote.clone(),
            &[],
            &["f.csv", "line 4"],
        ),
        train(
            "fingerprint: time not a number",
            bad_time,
            &["--time-col", cols[0], "--group-gap", "60"],
            &["f.csv", "line 7", cols[0]],
        ),
        train(
            "fingerprint: glob matches nothing",
            calibration_rows(40).join("\n"),
            &["--rssi-cols", "beacon_*"],
            &["--rssi-cols", "beacon_*"],
        ),
        train(
            "fingerprint: no such group column",
            calibration_rows(40).join("\n"),
            &["--group-col", "session"],
            &["--group-col", "session"],
        ),
        train(
            "fingerprint: no RSSI reading at all",
            no_reading.clone(),
            &[],
            &["f.csv", "every RSSI cell", cols[rssi]],
        ),
        train(
            "fingerprint: infinite position",
            inf_x.clone(),
            &[],
            &["f.csv", "line 6", "column 'x'", "not a finite number"],
        ),
        heat(
            "heatmap: no RSSI reading at all",
            no_reading,
            &[],
            &["f.csv", "every RSSI cell", cols[rssi]],
        ),
        heat(
            "heatmap: infinite position",
            inf_x,
            &[],
            &["f.csv", "line 6", "column 'x'", "not a finite number"],
        ),
        heat("heatmap: ragged row", ragged, &[], &["f.csv", "line 8"]),
        heat("heatmap: RSSI word", word, &[], &["f.csv", "line 10"]),
        heat(
            "heatmap: no position at all",
            no_positions,
            &[],
            &["f.csv", "no row has a position"],
        ),
        heat(
            "heatmap: duplicate column",
            dup_header,
            &[],
            &["f.csv", "line 1", "appears twice"],
        ),
        heat(
            "heatmap: header only",
            header_only,
            &[],
            &["f.csv", "no row has a position"],
        ),
    ]
}

fn map_cases() -> Vec<Case> {
    let map_dir = repo().join("sample-data/calib2021-map");
    let yaml = text(&map_dir.join("map.yaml"));
    let pgm = read(&map_dir.join("map.pgm"));
    let fp = calibration_rows(60).join("\n") + "\n";
    let heat = |name: &str, yaml: String, image: Vec<u8>, expect: &[&str]| {
        case(
            name,
            &[
                "heatmap",
                "-q",
                "--fingerprint",
                "f.csv",
                "--rssi-cols",
                "rssi_*",
                "--x-col",
                "x",
                "--y-col",
                "y",
                "--map",
                "m/map.yaml",
                "--out",
                "out",
            ],
            expect,
        )
        .file("f.csv", fp.clone().into_bytes())
        .file("m/map.yaml", yaml.into_bytes())
        .file("m/map.pgm", image)
    };
    let without = |key: &str| {
        yaml.lines()
            .filter(|l| !l.trim_start().starts_with(key))
            .collect::<Vec<_>>()
            .join("\n")
            + "\n"
    };
    let with = |key: &str, value: &str| {
        yaml.lines()
            .map(|l| {
                if l.trim_start().starts_with(key) {
                    format!("{key}: {value}")
                } else {
                    l.to_string()
                }
            })
            .collect::<Vec<_>>()
            .join("\n")
            + "\n"
    };
    let mut truncated = pgm.clone();
    truncated.truncate(pgm.len() / 2);
    let mut bad_magic = pgm.clone();
    bad_magic[0..2].copy_from_slice(b"Q5");
    vec![
        heat(
            "map: no resolution",
            without("resolution"),
            pgm.clone(),
            &["map.yaml", "resolution"],
        ),
        heat(
            "map: resolution zero",
            with("resolution", "0"),
            pgm.clone(),
            &["map.yaml", "resolution"],
        ),
        // Ran past 60 s before.
        heat(
            "map: infinite origin",
            with("origin", "[.inf, 0.0, 0.0]"),
            pgm.clone(),
            &["map.yaml", "origin", "inf is not a finite number"],
        ),
        heat(
            "map: NaN yaw",
            with("origin", "[0.0, 0.0, .nan]"),
            pgm.clone(),
            &["map.yaml", "origin", "NaN is not a finite number"],
        ),
        heat(
            "map: infinite resolution",
            with("resolution", ".inf"),
            pgm.clone(),
            &["map.yaml", "resolution"],
        ),
        heat(
            "map: threshold above 1",
            with("occupied_thresh", "1.5"),
            pgm.clone(),
            &["map.yaml", "occupied_thresh"],
        ),
        heat(
            "map: free above occupied",
            with("free_thresh", "0.9"),
            pgm.clone(),
            &["map.yaml", "free_thresh"],
        ),
        heat(
            "map: origin of two",
            with("origin", "[0.0, 0.0]"),
            pgm.clone(),
            &["map.yaml", "origin"],
        ),
        heat(
            "map: unknown mode",
            with("mode", "fuzzy"),
            pgm.clone(),
            &["map.yaml", "mode"],
        ),
        heat(
            "map: YAML syntax",
            yaml.replacen(':', "::\n  - [", 1),
            pgm.clone(),
            &["map.yaml", "line"],
        ),
        heat(
            "map: image missing",
            with("image", "nothere.pgm"),
            pgm.clone(),
            &["nothere.pgm"],
        ),
        heat("map: truncated PGM", yaml.clone(), truncated, &["map.pgm"]),
        heat("map: not an image", yaml.clone(), bad_magic, &["map.pgm"]),
    ]
}

/// bag-to-fingerprint of `bag` with sample-data's RSSI topic and fields, into `out.csv`.
fn bag_args(bag: &str) -> Vec<&str> {
    vec![
        "bag-to-fingerprint",
        "-q",
        "--bag",
        bag,
        "--rssi-topic",
        "/ble_scan",
        "--rssi-id-field",
        "readings[].anchor_id",
        "--rssi-value-field",
        "readings[].rssi",
        "--out",
        "out.csv",
    ]
}

/// A bag file copied from sample-data with `mutate` applied.
fn bag_case(
    name: &str,
    rel: &str,
    file_name: &str,
    mutate: impl Fn(&mut Vec<u8>),
    expect: &[&str],
) -> Case {
    let mut bytes = read(&repo().join("sample-data/ble-bag").join(rel));
    mutate(&mut bytes);
    case(name, &bag_args(file_name), expect)
        .file(file_name, bytes)
        .out("out.csv")
}

/// The byte offset of the first record with `opcode` after the magic (walking record headers).
fn mcap_record(bytes: &[u8], opcode: u8) -> usize {
    let mut at = 8;
    while at + 9 <= bytes.len() {
        let len = u64::from_le_bytes(bytes[at + 1..at + 9].try_into().unwrap()) as usize;
        if bytes[at] == opcode {
            return at;
        }
        at += 9 + len;
    }
    panic!("no record with opcode {opcode:#x}");
}

fn db3_with(name: &str, sql: &str, expect: &[&str]) -> Case {
    let src = repo().join("sample-data/ble-bag/calib4_sqlite3/calib4_sqlite3.db3");
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("b.db3");
    std::fs::copy(&src, &p).unwrap();
    let conn = rusqlite::Connection::open(&p).unwrap();
    conn.execute_batch(sql).unwrap();
    drop(conn);
    let bytes = read(&p);
    bag_case(
        name,
        "calib4_sqlite3/calib4_sqlite3.db3",
        "b.db3",
        move |b| *b = bytes.clone(),
        expect,
    )
}

fn bag_cases() -> Vec<Case> {
    let mcap = "calib4_mcap/calib4_mcap.mcap";
    vec![
        bag_case(
            "mcap: record length past the end",
            mcap,
            "b.mcap",
            |b| {
                let at = mcap_record(b, 0x03); // the first channel
                b[at + 1..at + 9].copy_from_slice(&(u64::MAX / 2).to_le_bytes());
            },
            &["b.mcap", "record", "at byte"],
        ),
        bag_case(
            "mcap: flipped byte in a chunk",
            mcap,
            "b.mcap",
            |b| {
                let at = mcap_record(b, 0x06); // the first chunk
                b[at + 80] ^= 0x5a;
            },
            &["b.mcap", "chunk 0", "at byte"],
        ),
        bag_case(
            "mcap: damaged footer magic",
            mcap,
            "b.mcap",
            |b| {
                let n = b.len();
                b[n - 3] = b'X';
            },
            &["b.mcap"],
        ),
        bag_case(
            "mcap: only the magic",
            mcap,
            "b.mcap",
            |b| b.truncate(8),
            &["b.mcap"],
        ),
        bag_case(
            "mcap: cut to 100 bytes",
            mcap,
            "b.mcap",
            |b| b.truncate(100),
            &["b.mcap", "cut short", "at byte", "no message was complete"],
        ),
        bag_case(
            "mcap: cut inside the first chunk",
            mcap,
            "b.mcap",
            |b| {
                let at = mcap_record(b, 0x06);
                b.truncate(at + 200);
            },
            &["b.mcap", "cut short", "chunk 0", "no message was complete"],
        ),
        bag_case(
            "bag: neither MCAP nor sqlite3",
            mcap,
            "b.mcap",
            |b| *b = b"Timestamp,X_Pos\n".to_vec(),
            &["b.mcap", "MCAP"],
        ),
        db3_with(
            "db3: no topics table",
            "DROP TABLE topics;",
            &["b.db3", "topics"],
        ),
        db3_with(
            "db3: garbage definition row",
            "UPDATE message_definitions SET encoded_message_definition = 'int32[ x\n%%%' ;",
            &["b.db3", "ble"],
        ),
        db3_with(
            "db3: message data as text",
            "UPDATE messages SET data = 'hello' WHERE id = (SELECT min(id) FROM messages WHERE topic_id = (SELECT id FROM topics WHERE name = '/ble_scan'));",
            &["b.db3", "row"],
        ),
        db3_with(
            "db3: truncated CDR payload",
            "UPDATE messages SET data = substr(data, 1, 9) WHERE id = (SELECT min(id) FROM messages WHERE topic_id = (SELECT id FROM topics WHERE name = '/ble_scan'));",
            &["b.db3", "/ble_scan"],
        ),
        db3_with(
            "db3: text timestamp",
            "UPDATE messages SET timestamp = 'soon' WHERE id = (SELECT min(id) FROM messages);",
            &["b.db3", "row"],
        ),
    ]
}

fn bag_folder_cases() -> Vec<Case> {
    let folder = repo().join("sample-data/ble-bag/calib4_mcap");
    let yaml = text(&folder.join("metadata.yaml"));
    let mcap = read(&folder.join("calib4_mcap.mcap"));
    let run = |name: &str, yaml: String, expect: &[&str]| {
        case(name, &bag_args("B"), expect)
            .file("B/metadata.yaml", yaml.into_bytes())
            .file("B/calib4_mcap.mcap", mcap.clone())
            .out("out.csv")
    };
    let field_topic = |flags: &[&str], expect: &[&str]| {
        let mut args = bag_args("B");
        for pair in flags.chunks(2) {
            match args.iter().position(|a| *a == pair[0]) {
                Some(i) => args[i + 1] = pair[1],
                None => args.extend(pair),
            }
        }
        case(&format!("bag: {}", flags.join(" ")), &args, expect)
            .file("B/metadata.yaml", yaml.clone().into_bytes())
            .file("B/calib4_mcap.mcap", mcap.clone())
            .file("anchors.json", b"{\"anchors\": [\"a\",\n 3]}".to_vec())
            .out("out.csv")
    };
    vec![
        run(
            "metadata.yaml: YAML syntax",
            yaml.replacen(':', ": [", 1),
            &["metadata.yaml", "line"],
        ),
        run(
            "metadata.yaml: lists a missing file",
            yaml.replace("calib4_mcap.mcap", "gone_0.mcap"),
            &["gone_0.mcap"],
        ),
        run(
            "metadata.yaml: not a mapping",
            "- 1\n- 2\n".into(),
            &["metadata.yaml"],
        ),
        run(
            "metadata.yaml: unsupported version",
            yaml.replacen("  version: 9\n", "  version: 99\n", 1),
            &["metadata.yaml", "version: 99", "1–9"],
        ),
        run(
            "metadata.yaml: unknown storage",
            yaml.replace("storage_identifier: mcap", "storage_identifier: foo"),
            &["metadata.yaml", "storage_identifier: foo", "mcap, sqlite3"],
        ),
        run(
            "metadata.yaml: storage disagrees with the file",
            yaml.replace("storage_identifier: mcap", "storage_identifier: sqlite3"),
            &["calib4_mcap.mcap", "storage_identifier", "sqlite3"],
        ),
        field_topic(&["--rssi-topic", "/nope"], &["/nope", "--rssi-topic"]),
        field_topic(
            &["--rssi-value-field", "readings[].power"],
            &["power", "--rssi-value-field"],
        ),
        field_topic(
            &["--anchors-from", "anchors.json"],
            &["anchors.json", "anchors[0]"],
        ),
        field_topic(
            &["--odom-topic", "/odometry"],
            &["/odometry", "--odom-topic"],
        ),
        field_topic(&["--tf-topic", "/tf_map"], &["/tf_map", "--tf-topic"]),
        field_topic(&["--map-frame", "world"], &["world", "--map-frame"]),
        field_topic(
            &["--align", "dtw", "--dtw-max-cells", "10"],
            &["--dtw-window", "--align"],
        ),
        field_topic(
            &["--rssi-id-field", "readings[0].anchor_id.x"],
            &["anchor_id", "--rssi-id-field"],
        ),
    ]
}

fn vision_cases() -> Vec<Case> {
    let img = {
        let mut png = Vec::new();
        image::RgbImage::from_pixel(64, 48, image::Rgb([90, 120, 150]))
            .write_to(&mut std::io::Cursor::new(&mut png), image::ImageFormat::Png)
            .unwrap();
        png
    };
    let model = repo().join("cli-tests/fixtures/eval-vision/v8.onnx");
    let yaml = "path: .\ntest: images/test\nnames:\n  0: fallen\n  1: not_fallen\n";
    let eval = |name: &str, yaml: &str, label: &str, image: Vec<u8>, expect: &[&str]| {
        case(
            name,
            &[
                "eval-vision",
                "-q",
                "--data",
                "D/data.yaml",
                "--split",
                "test",
                "--backend",
                "tract",
                "--out",
                "out",
            ],
            expect,
        )
        .arg("--model")
        .arg(&model)
        .file("D/data.yaml", yaml.as_bytes())
        .file("D/labels/test/a.txt", label.as_bytes())
        .file("D/images/test/a.png", image)
    };
    let good_label = "0 0.3 0.3 0.2 0.2\n";
    let mut cases = vec![
        eval(
            "data.yaml: YAML syntax",
            "path: .\ntest: [images/test\nnames: {0: a}\n",
            good_label,
            img.clone(),
            &["data.yaml", "line"],
        ),
        eval(
            "data.yaml: no names",
            "path: .\ntest: images/test\n",
            good_label,
            img.clone(),
            &["data.yaml", "names"],
        ),
        eval(
            "data.yaml: path names no folder",
            "path: moved/away\ntest: images/test\nnames: [a, b]\n",
            good_label,
            img.clone(),
            &["data.yaml", "path: moved/away", "does not exist"],
        ),
        eval(
            "data.yaml: no such split",
            "path: .\nval: images/test\nnames: [a, b]\n",
            good_label,
            img.clone(),
            &["data.yaml", "test"],
        ),
        eval(
            "labels: four columns",
            yaml,
            "0 0.3 0.3 0.2\n",
            img.clone(),
            &["a.txt", "line 1"],
        ),
        eval(
            "labels: class out of range",
            yaml,
            "0 0.3 0.3 0.2 0.2\n7 0.5 0.5 0.1 0.1\n",
            img.clone(),
            &["a.txt", "line 2"],
        ),
        eval(
            "labels: not a number",
            yaml,
            "0 0.3 centre 0.2 0.2\n",
            img.clone(),
            &["a.txt", "line 1"],
        ),
        eval(
            "labels: coordinate above 1",
            yaml,
            "1 1.7 0.3 0.2 0.2\n",
            img.clone(),
            &["a.txt", "line 1"],
        ),
        eval(
            "image: not a PNG",
            yaml,
            good_label,
            b"\x89PNG\r\n\x1a\nbroken".to_vec(),
            &["a.png"],
        ),
    ];
    cases.push(
        case(
            "model: not ONNX",
            &[
                "eval-vision",
                "-q",
                "--data",
                "D/data.yaml",
                "--split",
                "test",
                "--backend",
                "tract",
                "--model",
                "m.onnx",
                "--out",
                "out",
            ],
            &["m.onnx"],
        )
        .file("m.onnx", b"\x08\x07\x12\x04junk\xff\xff\xff".to_vec())
        .file("D/data.yaml", yaml.as_bytes())
        .file("D/labels/test/a.txt", good_label.as_bytes())
        .file("D/images/test/a.png", img.clone()),
    );
    let convert = |name: &str, ann: &str, image: Vec<u8>, expect: &[&str]| {
        case(
            name,
            &[
                "yolo-convert",
                "-q",
                "--input",
                "E",
                "--train",
                "1",
                "--val",
                "2",
                "--test",
                "3",
                "--out",
                "out",
            ],
            expect,
        )
        .file("E/split1/a.png", image)
        .file("E/split1/a.txt", ann.as_bytes())
        .file("E/split2/b.png", img.clone())
        .file("E/split2/b.txt", b"1 1 2 3 4\n".to_vec())
        .file("E/split3/c.png", img.clone())
        .file("E/split3/c.txt", b"".to_vec())
    };
    cases.extend([
        convert(
            "E-FPDS: image not decodable",
            "1 1 2 3 4\n",
            b"GIF89a....".to_vec(),
            &["a.png"],
        ),
        case(
            "E-FPDS: bad split list",
            &[
                "yolo-convert",
                "-q",
                "--input",
                "E",
                "--train",
                "1-x",
                "--val",
                "2",
                "--test",
                "3",
                "--out",
                "out",
            ],
            &["--train", "1-x"],
        )
        .file("E/split1/a.png", img.clone())
        .file("E/split1/a.txt", b"1 1 2 3 4\n".to_vec()),
        case(
            "E-FPDS: folder in two splits",
            &[
                "yolo-convert",
                "-q",
                "--input",
                "E",
                "--train",
                "1",
                "--val",
                "1",
                "--test",
                "3",
                "--out",
                "out",
            ],
            &["--val", "1"],
        )
        .file("E/split1/a.png", img.clone())
        .file("E/split1/a.txt", b"1 1 2 3 4\n".to_vec()),
    ]);
    let _ = convert;
    cases
}

/// sample-data's fall-living-room scenario, its relative paths made absolute so that a copy
/// anywhere reads the same files.
fn scenario_json() -> String {
    let src = repo().join("sample-data/pipeline/scenarios/fall-living-room");
    let mut json = text(&src.join("scenario.json"));
    // The scenario's relative map and frames resolve from the copy's place.
    let sample = repo().join("sample-data");
    json = json.replace(
        "../../../calib2021-map/map.yaml",
        &sample.join("calib2021-map/map.yaml").display().to_string(),
    );
    json = json.replace(
        "../../frames/empty-room.png",
        &sample
            .join("pipeline/frames/empty-room.png")
            .display()
            .to_string(),
    );
    json
}

/// A copy of that scenario with one file replaced.
fn scenario_case(name: &str, file: &str, body: &[u8], expect: &[&str]) -> Case {
    let src = repo().join("sample-data/pipeline/scenarios/fall-living-room");
    let json = scenario_json();
    let mut c = case(
        name,
        &[
            "pipeline-run",
            "-q",
            "--scenario",
            "sc",
            "--detector",
            "det",
            "--localizer",
            "loc",
            "--vision-model",
            "v.onnx",
            "--out",
            "out",
        ],
        expect,
    )
    .file("sc/scenario.json", json.into_bytes())
    .file("sc/rssi.csv", read(&src.join("rssi.csv")));
    c.files.retain(|(p, _)| p != &format!("sc/{file}"));
    // The detector loads before the scenarios are read; the localizer and the vision model
    // after, so they need not exist.
    c.args[5] = repo().join("sample-data/pipeline/detector").into();
    c.arg("--shared")
        .arg(shared(""))
        .file(&format!("sc/{file}"), body.to_vec())
}

fn scenario_cases() -> Vec<Case> {
    let src = repo().join("sample-data/pipeline/scenarios/fall-living-room");
    let json = scenario_json();
    let rssi = text(&src.join("rssi.csv"));
    let mut rssi_word: Vec<String> = rssi.lines().map(str::to_string).collect();
    rssi_word[4] = cell(&rssi_word[4], 2, "loud");
    let mut rssi_back: Vec<String> = rssi.lines().map(str::to_string).collect();
    rssi_back[6] = cell(&rssi_back[6], 0, "0.1");
    vec![
        scenario_case(
            "scenario.json: JSON syntax",
            "scenario.json",
            json.replacen(',', ",,", 1).as_bytes(),
            &["scenario.json", "line"],
        ),
        scenario_case(
            "scenario.json: wrong format",
            "scenario.json",
            json.replace("falltool-scenario/1", "falltool-scenario/9")
                .as_bytes(),
            &["scenario.json", "format"],
        ),
        scenario_case(
            "scenario.json: negative speed",
            "scenario.json",
            json.replace("\"speed_m_s\": 0.3", "\"speed_m_s\": -0.3")
                .as_bytes(),
            &["scenario.json", "speed_m_s"],
        ),
        scenario_case(
            "scenario.json: missing SisFall trial",
            "scenario.json",
            json.replace("F01_SE06_R01.txt", "F01_SE06_R09.txt")
                .as_bytes(),
            &["scenario.json", "F01_SE06_R09.txt"],
        ),
        scenario_case(
            "rssi.csv: not a number",
            "rssi.csv",
            (rssi_word.join("\n") + "\n").as_bytes(),
            &["rssi.csv", "line 5"],
        ),
        scenario_case(
            "rssi.csv: time goes back",
            "rssi.csv",
            (rssi_back.join("\n") + "\n").as_bytes(),
            &["rssi.csv", "line 7"],
        ),
        scenario_case(
            "rssi.csv: wrong header",
            "rssi.csv",
            b"time,a\n0,1\n",
            &["rssi.csv", "line 1"],
        ),
    ]
}

fn fl_cases(prep: &Path) -> Vec<Case> {
    let copy_prep = |c: Case, replace: &str, body: Vec<u8>| {
        let mut c = c;
        for e in std::fs::read_dir(prep).unwrap().flatten() {
            let name = e.file_name().to_string_lossy().to_string();
            if name != replace && e.path().is_file() {
                c = c.file(&format!("P/{name}"), read(&e.path()));
            }
        }
        c.file(&format!("P/{replace}"), body)
    };
    let sim = |name: &str, expect: &[&str]| {
        case(
            name,
            &["fl-sim", "-q", "--quick", "--data", "P", "--out", "out"],
            expect,
        )
    };
    let manifest = text(&prep.join("manifest.json"));
    let parquet = read(&prep.join("windows.parquet"));
    vec![
        copy_prep(
            sim("prep: windows.parquet not Parquet", &["windows.parquet"]),
            "windows.parquet",
            b"PAR1 this is not parquet PAR1".to_vec(),
        ),
        copy_prep(
            sim("prep: windows.parquet cut short", &["windows.parquet"]),
            "windows.parquet",
            parquet[..parquet.len() / 2].to_vec(),
        ),
        copy_prep(
            sim("prep: manifest.json syntax", &["manifest.json", "line"]),
            "manifest.json",
            manifest.replacen('{', "{{", 1).into_bytes(),
        ),
        copy_prep(
            sim("prep: scaler.json missing field", &["scaler.json"]),
            "scaler.json",
            b"{\"feature_range\": [-1, 1]}".to_vec(),
        ),
    ]
}

/// What [`trial_recording`] gets wrong.
#[derive(Clone, Copy)]
enum TrialDefect {
    None,
    ImuNan(usize),
    ImuBackwards(usize),
    ImageFormat,
    Short,
    RssiNotJson,
}

/// A small trial recording (one .mcap file): 10 s of IMU at 200 Hz, RSSI as JSON strings at
/// 1 Hz, a free 10 × 10 m map, one camera frame; with one defect.
fn trial_recording(defect: TrialDefect) -> Vec<u8> {
    use falltool::bag::msgdef::builtin_registry;
    use falltool::bag::{BagWriter, ChunkCompression, Encoder, Storage, TopicSpec, Value};
    use serde_json::json;
    let dir = tempfile::tempdir().unwrap();
    let folder = dir.path().join("rec");
    let reg = builtin_registry();
    let mut w =
        BagWriter::create(&folder, Storage::Mcap, ChunkCompression::Zstd, reg.clone()).unwrap();
    let topic = |w: &mut BagWriter, name: &str, type_name: &str| {
        w.add_topic(TopicSpec {
            name: name.into(),
            type_name: type_name.into(),
            latched: false,
        })
        .unwrap()
    };
    let enc = |t: &str| Encoder::new(reg.clone(), t).unwrap();
    let t0: i64 = 1_767_225_600_000_000_000;
    let stamp = |ns: i64| json!({"sec": ns / 1_000_000_000, "nanosec": ns % 1_000_000_000});
    let map = topic(&mut w, "/map", "nav_msgs/msg/OccupancyGrid");
    let e = enc("nav_msgs/msg/OccupancyGrid");
    let mut v = e
        .value_from_json(&json!({"header": {"stamp": stamp(t0), "frame_id": "map"},
            "info": {"resolution": 0.5, "width": 20, "height": 20,
                     "origin": {"orientation": {"w": 1.0}}}}))
        .unwrap();
    e.set_field(&mut v, "data", Value::Array(vec![Value::Int(0); 400]))
        .unwrap();
    w.write(map, t0, &e.encode(&v).unwrap()).unwrap();
    let imu = topic(&mut w, "/imu", "sensor_msgs/msg/Imu");
    let e = enc("sensor_msgs/msg/Imu");
    let n = if matches!(defect, TrialDefect::Short) {
        200
    } else {
        2000
    };
    for i in 0..n {
        let mut ns = t0 + i as i64 * 5_000_000;
        if matches!(defect, TrialDefect::ImuBackwards(k) if k == i) {
            ns -= 20_000_000;
        }
        let x = if matches!(defect, TrialDefect::ImuNan(k) if k == i) {
            f64::NAN
        } else {
            0.0
        };
        let mut v = e
            .value_from_json(&json!({"header": {"stamp": stamp(ns)},
                "linear_acceleration": {"z": 9.80665}}))
            .unwrap();
        if let Value::Struct(f) = &mut v
            && let Value::Struct(acc) = &mut f[5]
        {
            acc[0] = Value::Float(x);
        }
        w.write(imu, ns, &e.encode(&v).unwrap()).unwrap();
    }
    let rssi = topic(&mut w, "/rssi", "std_msgs/msg/String");
    let e = enc("std_msgs/msg/String");
    for k in 0..10 {
        let data = if matches!(defect, TrialDefect::RssiNotJson) {
            "rssi_1=-60".to_string()
        } else {
            json!({"rssi_1": -60.0, "rssi_2": -70.0}).to_string()
        };
        let ns = t0 + k * 1_000_000_000;
        w.write(
            rssi,
            ns,
            &e.encode(&e.value_from_json(&json!({"data": data})).unwrap())
                .unwrap(),
        )
        .unwrap();
    }
    let camera = topic(
        &mut w,
        "/camera/image_raw/compressed",
        "sensor_msgs/msg/CompressedImage",
    );
    let e = enc("sensor_msgs/msg/CompressedImage");
    let mut jpeg = Vec::new();
    image::RgbImage::new(8, 8)
        .write_to(
            &mut std::io::Cursor::new(&mut jpeg),
            image::ImageFormat::Jpeg,
        )
        .unwrap();
    let format = if matches!(defect, TrialDefect::ImageFormat) {
        "bmp"
    } else {
        "jpeg"
    };
    let ns = t0 + 5_000_000_000;
    let mut v = e
        .value_from_json(&json!({"header": {"stamp": stamp(ns)}, "format": format}))
        .unwrap();
    e.set_field(&mut v, "data", Value::Bytes(jpeg)).unwrap();
    w.write(camera, ns, &e.encode(&v).unwrap()).unwrap();
    let folder = w.finish().unwrap();
    std::fs::read(folder.join("rec_0.mcap")).unwrap()
}

fn recording_case(name: &str, defect: TrialDefect, extra: &[&str], expect: &[&str]) -> Case {
    let detector = repo().join("sample-data/pipeline/detector");
    let mut c = case(
        name,
        &[
            "pipeline-run",
            "-q",
            "--bag",
            "rec.mcap",
            "--localizer",
            "loc",
            "--vision-model",
            "v.onnx",
            "--out",
            "out",
            "--rssi-topic",
            "/rssi",
            "--robot-start",
            "1,1",
        ],
        expect,
    )
    .file("rec.mcap", trial_recording(defect))
    .arg("--detector")
    .arg(detector);
    for a in extra {
        c = c.arg(*a);
    }
    c
}

/// pipeline-run --bag: a recording's defects name the topic, the message and its stamp, or
/// the flag that would fix them.
fn recording_cases() -> Vec<Case> {
    use TrialDefect as D;
    vec![
        recording_case(
            "recording IMU not finite",
            D::ImuNan(50),
            &[],
            &[
                "rec.mcap",
                "topic /imu, message 50 (stamp 1767225600250000000 ns)",
                "NaN",
            ],
        ),
        recording_case(
            "recording IMU stamps backwards",
            D::ImuBackwards(60),
            &[],
            &["rec.mcap", "topic /imu, message 60", "does not increase"],
        ),
        recording_case(
            "recording image format",
            D::ImageFormat,
            &[],
            &[
                "topic /camera/image_raw/compressed, message 0",
                "\"bmp\" is not jpeg or png",
            ],
        ),
        recording_case(
            "recording shorter than a window",
            D::Short,
            &[],
            &["rec.mcap", "shorter than one detector window"],
        ),
        recording_case(
            "recording RSSI not JSON",
            D::RssiNotJson,
            &[],
            &[
                "topic /rssi, message 0",
                "not a JSON object of dBm by anchor id",
            ],
        ),
        recording_case(
            "recording topic missing",
            D::None,
            &["--imu-topic", "/nope"],
            &[
                "--imu-topic names a topic the recording does not have",
                "/nope",
                "/rssi (std_msgs/msg/String)",
            ],
        ),
        recording_case(
            "recording topic of the wrong type",
            D::None,
            &["--imu-topic", "/rssi"],
            &[
                "--imu-topic names a topic of another type",
                "/rssi is std_msgs/msg/String, expected sensor_msgs/msg/Imu",
            ],
        ),
        recording_case(
            "recording without a map",
            D::None,
            &["--map-topic", "none"],
            &["rec.mcap", "has no map", "--map"],
        ),
    ]
}

fn run_case(base: &Base, k: usize, c: &Case) -> Result<(), String> {
    let dir = base.path(&format!("case-{k:02}"));
    std::fs::create_dir_all(&dir).unwrap();
    for (rel, bytes) in &c.files {
        let p = dir.join(rel);
        std::fs::create_dir_all(p.parent().unwrap()).unwrap();
        std::fs::write(&p, bytes).unwrap();
    }
    let out = std::process::Command::new(assert_cmd::cargo::cargo_bin("falltool"))
        .env_clear()
        .current_dir(&dir)
        .args(&c.args)
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    let mut why = Vec::new();
    if out.status.code() != Some(2) {
        why.push(format!("exit {:?}, expected 2", out.status.code()));
    }
    for e in &c.expect {
        if !stderr.contains(e.as_str()) {
            why.push(format!("stderr lacks {e:?}"));
        }
    }
    if dir.join(&c.out).exists() {
        why.push(format!("{} was written", c.out));
    }
    let litter: Vec<String> = std::fs::read_dir(&dir)
        .unwrap()
        .flatten()
        .map(|e| e.file_name().to_string_lossy().to_string())
        .filter(|n| n.contains(".falltool-"))
        .collect();
    if !litter.is_empty() {
        why.push(format!("left {litter:?}"));
    }
    if why.is_empty() {
        Ok(())
    } else {
        Err(format!(
            "{} ({}): {}\n  stderr: {}",
            c.name,
            dir.display(),
            why.join("; "),
            stderr.trim()
        ))
    }
}

#[test]
fn every_bad_input_names_file_and_place_and_writes_nothing() {
    let base = Base::new();
    // A prepared folder for fl-sim's cases: two real trials per subject of the subset.
    let subset = shared("data/sisfall/subset");
    for rel in [
        "SA01/F01_SA01_R01.txt",
        "SA01/D01_SA01_R01.txt",
        "SE06/F01_SE06_R01.txt",
        "SE06/D01_SE06_R01.txt",
    ] {
        let p = base.path(&format!("S/{rel}"));
        std::fs::create_dir_all(p.parent().unwrap()).unwrap();
        std::fs::copy(subset.join(rel), p).unwrap();
    }
    let o = base
        .t
        .cmd()
        .args([
            "sisfall-prep",
            "-q",
            "--split",
            "windows",
            "--input",
            "S",
            "--out",
            "prep",
        ])
        .output()
        .unwrap();
    crate::common::assert_success(&o);

    let mut cases = Vec::new();
    cases.extend(sisfall_cases());
    cases.extend(fl_cases(&base.path("prep")));
    cases.extend(bag_cases());
    cases.extend(bag_folder_cases());
    cases.extend(localizer_cases());
    cases.extend(map_cases());
    cases.extend(vision_cases());
    cases.extend(scenario_cases());
    cases.extend(recording_cases());
    cases.extend(combine_cases());
    let failures: Vec<String> = cases
        .iter()
        .enumerate()
        .filter_map(|(k, c)| run_case(&base, k, c).err())
        .collect();
    let commands: std::collections::BTreeSet<String> = cases
        .iter()
        .map(|c| c.args[0].to_string_lossy().to_string())
        .collect();
    assert!(cases.len() >= 100, "only {} cases", cases.len());
    assert_eq!(commands.len(), 9, "cases cover {commands:?}");
    assert!(
        failures.is_empty(),
        "{} of {} bad inputs were not handled as they must be:\n{}",
        failures.len(),
        cases.len(),
        failures.join("\n")
    );
}
