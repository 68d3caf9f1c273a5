//! Writes a seed corpus for every fuzz target from the real files:
//! `cargo run --example fuzz-seeds -- SHARED SAMPLE_DATA OUT` (`fuzz/run.sh` calls it with
//! `../shared`, `sample-data` and its work folder). Multi-file
//! inputs are packed with `falltool::fuzzing`'s own encoders; large files are cut to their head,
//! which is itself a realistic input (a recording or a download cut short).

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use falltool::bag::{Bag, msgdef};
use falltool::fuzzing::{Db3Row, encode_db3_rows, encode_msgdef_cdr, join};

const HEAD: usize = 8 << 10;

struct Seeds {
    out: PathBuf,
    counts: BTreeMap<&'static str, usize>,
}

impl Seeds {
    fn add(&mut self, target: &'static str, name: &str, bytes: &[u8]) {
        let dir = self.out.join(target);
        std::fs::create_dir_all(&dir).expect("seed folder");
        let safe: String = name
            .chars()
            .map(|c| {
                if c.is_ascii_alphanumeric() || c == '.' || c == '-' {
                    c
                } else {
                    '_'
                }
            })
            .collect();
        std::fs::write(dir.join(safe), bytes).expect("seed file");
        *self.counts.entry(target).or_default() += 1;
    }

    fn add_file(&mut self, target: &'static str, path: &Path, limit: usize) {
        let Ok(bytes) = std::fs::read(path) else {
            return;
        };
        let name = path.display().to_string();
        self.add(target, &name, &bytes[..bytes.len().min(limit)]);
    }
}

fn files_under(root: &Path, keep: &dyn Fn(&Path) -> bool) -> Vec<PathBuf> {
    let mut out = Vec::new();
    let mut stack = vec![root.to_path_buf()];
    while let Some(dir) = stack.pop() {
        let Ok(entries) = std::fs::read_dir(&dir) else {
            continue;
        };
        for e in entries.flatten() {
            let p = e.path();
            if p.is_dir() {
                stack.push(p);
            } else if keep(&p) {
                out.push(p);
            }
        }
    }
    out.sort();
    out
}

fn ext_is(p: &Path, exts: &[&str]) -> bool {
    p.extension()
        .and_then(|e| e.to_str())
        .is_some_and(|e| exts.iter().any(|x| x.eq_ignore_ascii_case(e)))
}

/// A field path worth reading for the message types in the real bags.
fn field_for(type_name: &str) -> &'static str {
    match msgdef::normalise_type_name(type_name).as_str() {
        "nav_msgs/msg/Odometry" => "pose.pose.position.x",
        "tf2_msgs/msg/TFMessage" => "transforms[].transform.translation.x",
        "geometry_msgs/msg/PoseWithCovarianceStamped" => "pose.pose.orientation.w",
        "std_msgs/msg/String" => "data",
        _ => "header.stamp.sec",
    }
}

fn bag_seeds(seeds: &mut Seeds, path: &Path) {
    let Ok(bag) = Bag::open(path) else { return };
    for topic in &bag.topics {
        let mut payloads: Vec<Vec<u8>> = Vec::new();
        let _ = bag.for_each_message(&[topic.name.as_str()], |m| {
            if payloads.len() < 3 {
                payloads.push(m.data.to_vec());
            }
            Ok::<(), falltool::bag::BagError>(())
        });
        let definition = topic.definition.clone().unwrap_or_default();
        for (k, payload) in payloads.iter().enumerate() {
            let packed = encode_msgdef_cdr(
                &topic.type_name,
                &definition,
                payload,
                field_for(&topic.type_name),
            );
            let name = format!("{}-{}-{k}", path.display(), topic.name);
            seeds.add("msgdef_cdr", &name, &packed);
        }
    }
}

fn db3_seed(seeds: &mut Seeds, path: &Path) {
    let Ok(conn) =
        rusqlite::Connection::open_with_flags(path, rusqlite::OpenFlags::SQLITE_OPEN_READ_ONLY)
    else {
        return;
    };
    let mut rows = Vec::new();
    let topics: Vec<(i64, String, String, String)> = conn
        .prepare("SELECT id, name, type, serialization_format FROM topics ORDER BY id")
        .and_then(|mut s| {
            s.query_map([], |r| Ok((r.get(0)?, r.get(1)?, r.get(2)?, r.get(3)?)))?
                .collect()
        })
        .unwrap_or_default();
    for (id, name, type_name, format) in &topics {
        rows.push(Db3Row::Topic {
            id: *id,
            name: name.clone().into_bytes(),
            type_name: type_name.clone().into_bytes(),
            format: format.clone().into_bytes(),
        });
    }
    let definitions: Vec<(String, String, String)> = conn
        .prepare("SELECT topic_type, encoding, encoded_message_definition FROM message_definitions")
        .and_then(|mut s| {
            s.query_map([], |r| Ok((r.get(0)?, r.get(1)?, r.get(2)?)))?
                .collect()
        })
        .unwrap_or_default();
    for (type_name, encoding, text) in definitions {
        rows.push(Db3Row::Definition {
            type_name: type_name.into_bytes(),
            encoding: encoding.into_bytes(),
            text: text.into_bytes(),
        });
    }
    for (id, ..) in &topics {
        let messages: Vec<(i64, Vec<u8>)> = conn
            .prepare("SELECT timestamp, data FROM messages WHERE topic_id = ?1 ORDER BY id LIMIT 4")
            .and_then(|mut s| s.query_map([id], |r| Ok((r.get(0)?, r.get(1)?)))?.collect())
            .unwrap_or_default();
        for (timestamp, data) in messages {
            rows.push(Db3Row::Message {
                topic_id: *id,
                timestamp,
                data,
            });
        }
    }
    seeds.add(
        "db3_rows",
        &path.display().to_string(),
        &encode_db3_rows(&rows),
    );
}

fn main() {
    let args: Vec<PathBuf> = std::env::args_os().skip(1).map(PathBuf::from).collect();
    let [shared, sample, out] = args.as_slice() else {
        eprintln!("usage: fuzz-seeds SHARED SAMPLE_DATA OUT");
        std::process::exit(2);
    };
    let data = shared.join("data");
    let mut seeds = Seeds {
        out: out.clone(),
        counts: BTreeMap::new(),
    };

    // SisFall: every activity of one subject of each age group, cut to its first lines.
    for p in files_under(&data.join("sisfall/subset"), &|p| ext_is(p, &["txt"])) {
        let name = p.file_name().unwrap().to_string_lossy();
        if name.ends_with("_R01.txt") && (name.starts_with("F0") || name.starts_with("D0")) {
            seeds.add_file("sisfall_text", &p, HEAD);
        }
    }

    // Bags: MCAP files whole when small (the conformance suite), else their head; sqlite3
    // bags as rows; every topic's definition with its first payloads.
    let small_mcap = |p: &Path| ext_is(p, &["mcap"]);
    for p in files_under(&data.join("mcap-conformance"), &small_mcap) {
        let name = p.file_name().unwrap().to_string_lossy();
        // One file per layout family is enough to seed; libFuzzer finds the rest.
        if name.ends_with("-st-sum.mcap") || !name.contains('-') || name.contains("-rch-") {
            seeds.add_file("mcap_stream", &p, 64 << 10);
        }
    }
    for root in [data.join("ros2bags"), sample.to_path_buf()] {
        for p in files_under(&root, &small_mcap) {
            seeds.add_file("mcap_stream", &p, 64 << 10);
            bag_seeds(&mut seeds, &p);
        }
        for p in files_under(&root, &|p| ext_is(p, &["db3"])) {
            db3_seed(&mut seeds, &p);
            bag_seeds(&mut seeds, &p);
        }
        for p in files_under(&root, &|p| {
            p.file_name().is_some_and(|n| n == "metadata.yaml")
        }) {
            seeds.add_file("bag_metadata", &p, HEAD);
        }
    }

    // Maps: every YAML, and the images small enough to mutate quickly.
    for root in [data.join("maps"), sample.to_path_buf()] {
        for p in files_under(&root, &|p| {
            ext_is(p, &["yaml"]) && !p.ends_with("metadata.yaml")
        }) {
            seeds.add_file("map_yaml", &p, HEAD);
        }
        for p in files_under(&root, &|p| ext_is(p, &["pgm", "png"])) {
            if std::fs::metadata(&p).is_ok_and(|m| m.len() <= 64 << 10) {
                seeds.add_file("map_image", &p, 64 << 10);
            }
        }
    }

    // Fingerprint tables: the authors' tables, the second source, and bag-to-fingerprint's.
    for p in files_under(&data.join("rssi"), &|p| ext_is(p, &["csv"])) {
        seeds.add_file("fingerprint_csv", &p, 4 << 10);
    }
    for p in files_under(sample, &|p| ext_is(p, &["csv"])) {
        seeds.add_file("fingerprint_csv", &p, 4 << 10);
    }

    // Formats falltool writes itself: seeds from its own writers and the documented layouts.
    let header = falltool::formats::features::FeatureTable::header().join(",");
    let row: Vec<String> = (0..falltool::formats::features::FeatureTable::header().len() - 2)
        .map(|i| format!("{:.6}", i as f64 * 0.125))
        .collect();
    seeds.add(
        "features_csv",
        "features.csv",
        format!(
            "{header}\nimages/a.png,1,{}\nimages/b.png,0,{}\n",
            row.join(","),
            row.join(",")
        )
        .as_bytes(),
    );
    let data_yaml =
        falltool::formats::yolo::data_yaml_text(Path::new("/d"), &["Normal", "Fall"], "# seed");
    seeds.add(
        "yolo",
        "data-yaml-and-labels",
        &join(&[
            data_yaml.as_bytes(),
            b"1 0.500000 0.500000 0.250000 0.125000\n0 0.1 0.2 0.3 0.4\n",
        ]),
    );
    seeds.add(
        "efpds",
        "annotation",
        b"1 120 360 200 420\n0,10,40,30,90\n2 0 640 0 480\n",
    );
    seeds.add("efpds", "folders", b"1\n2\n3-5\n# comment\n10\n");
    let spec = falltool::reliability::paper_spec();
    seeds.add(
        "stages",
        "paper.json",
        serde_json::to_string_pretty(&spec).unwrap().as_bytes(),
    );
    seeds.add(
        "stages",
        "counts.toml",
        b"[[stages]]\nrole = \"detector\"\ntp = 980\nfn = 20\ntn = 9900\nfp = 100\n\n\
          [[stages]]\nrole = \"navigation\"\nsuccesses = 19\ntrials = 20\n\n\
          [[stages]]\nrole = \"confirmer\"\naccuracy = 0.96\n\n[load]\nrate_hz = 20\nstep = 10\n",
    );
    for p in files_under(&sample.join("pipeline/scenarios"), &|p| {
        p.ends_with("scenario.json")
    }) {
        let json = std::fs::read(&p).unwrap_or_default();
        let rssi = std::fs::read(p.with_file_name("rssi.csv")).unwrap_or_default();
        let imu = format!(
            "{}\n0.000,0.1,0.2,9.8,0.0,0.0,0.0\n0.005,0.1,0.2,9.7,0.0,0.1,0.0\n",
            falltool::formats::scenario::imu_csv_header()
        );
        let frames = b"t_s,image\n0.0,frames/a.png\n0.5,frames/b.png\n";
        seeds.add(
            "scenario",
            &p.display().to_string(),
            &join(&[
                &json,
                imu.as_bytes(),
                &rssi[..rssi.len().min(4 << 10)],
                frames,
            ]),
        );
    }
    let fixtures = sample
        .parent()
        .unwrap_or(Path::new("."))
        .join("cli-tests/fixtures");
    for p in files_under(&fixtures, &|p| ext_is(p, &["onnx"])) {
        seeds.add_file("onnx_header", &p, 64 << 10);
    }

    windows_seeds(&mut seeds);
    model_seeds(&mut seeds, &sample.join("pipeline/detector/config.json"));
    scene_classifier_seeds(&mut seeds);
    flower_seeds(
        &mut seeds,
        &sample.parent().unwrap_or(Path::new(".")).join("flower"),
    );

    for (target, n) in &seeds.counts {
        println!("{target}: {n} seeds");
    }
}

/// windows.parquet files from falltool's own writer: a few windows of each label and split.
fn windows_seeds(seeds: &mut Seeds) {
    use falltool::formats::windows::{self, WindowColumns};
    let dir = tempfile::tempdir().expect("scratch folder");
    for (k, (n, rows)) in [(1usize, 1usize), (3, 4), (6, 2)].into_iter().enumerate() {
        let mut columns = WindowColumns::with_capacity(n);
        for i in 0..n {
            columns.subject.push(["SA01", "SE06"][i % 2]);
            columns.age_group.push(["adult", "elderly"][i % 2]);
            columns.activity.push(["F01", "D01"][i % 2]);
            columns.description.push(["", "Walking slowly"][i % 2]);
            columns.trial.push("R01");
            columns.start_row.push(i as u32 * 10);
            columns.label.push((i % 2 == 0) as u8);
            columns.split.push(falltool::imu::Split::ALL[i % 3]);
        }
        let width = rows * 6;
        let values: Vec<f32> = (0..n * width).map(|v| (v as f32 * 0.37).sin()).collect();
        let path = dir.path().join(format!("windows-{k}.parquet"));
        windows::write(&path, columns, width, values).expect("windows.parquet");
        let bytes = std::fs::read(&path).expect("windows.parquet");
        seeds.add("windows_parquet", &format!("windows-{k}.parquet"), &bytes);
    }
}

/// Detector folders packed as the target reads them: the sample detector's config with the
/// architecture shrunk (its 2.8 MB classifier is too large to mutate), and weights of that
/// architecture from falltool's own initialisers.
fn model_seeds(seeds: &mut Seeds, config: &Path) {
    use falltool::fl::model::{ModelConfig, to_safetensors};
    use falltool::fl::nn::{init_autoencoder, init_classifier};
    let Ok(bytes) = std::fs::read(config) else {
        return;
    };
    let Ok(mut config) = ModelConfig::from_json(&bytes) else {
        return;
    };
    let mut rng = <rand_chacha::ChaCha8Rng as rand::SeedableRng>::seed_from_u64(1);
    for (window, units) in [(4usize, [3usize, 2]), (2, [2, 1])] {
        let arch = &mut config.architecture;
        arch.window = window;
        arch.encoder_units = units.to_vec();
        arch.decoder_units = vec![units[0]];
        arch.classifier_units = vec![4];
        let ae = to_safetensors(&init_autoencoder(arch, &mut rng)).expect("safetensors");
        let cl = to_safetensors(&init_classifier(arch, &mut rng)).expect("safetensors");
        let json = serde_json::to_vec_pretty(&config).expect("config");
        seeds.add(
            "detector_model",
            &format!("detector-w{window}"),
            &join(&[&json, &ae, &cl]),
        );
    }
}

/// Every kind of scene classifier fitted on a small synthetic feature table.
fn scene_classifier_seeds(seeds: &mut Seeds) {
    use falltool::vision::classify::{ClassifierKind, SceneClassifier};
    use falltool::vision::features::FEATURE_NAMES;
    let x: Vec<Vec<f64>> = (0..12)
        .map(|i| {
            (0..FEATURE_NAMES.len())
                .map(|j| ((i * 7 + j * 3) % 11) as f64 / 11.0 + (i % 2) as f64 * 0.5)
                .collect()
        })
        .collect();
    let y: Vec<usize> = (0..12).map(|i| i % 2).collect();
    for kind in ClassifierKind::ALL {
        if let Ok(c) = SceneClassifier::fit(kind, &x, &y, 3) {
            let json = c.to_json();
            seeds.add(
                "scene_classifier",
                kind.as_str(),
                &json.as_bytes()[..json.len().min(64 << 10)],
            );
        }
    }
}

/// Flower's inputs to fl-client: a reply's objects (falltool's own deflation of a message with
/// arrays, metrics and configs), the FAB of falltool's Flower App (its pyproject.toml zipped),
/// and a PullMessages answer holding a message and its object tree.
fn flower_seeds(seeds: &mut Seeds, app: &Path) {
    use falltool::fl::flower::objects::{ArrayData, Record, RecordDict, Value, deflate_message};
    use falltool::fl::flower::proto;
    use falltool::fuzzing::encode_flower_objects;
    use prost::Message as _;
    let content = RecordDict(vec![
        (
            "arrays".into(),
            Record::Arrays(vec![(
                "lstm0.w_ih".into(),
                ArrayData::numpy_f32(&[2], vec![0, 0, 128, 63, 0, 0, 0, 64]),
            )]),
        ),
        (
            "metrics".into(),
            Record::Metrics(vec![("num-examples".into(), Value::Sint(7))]),
        ),
        (
            "config".into(),
            Record::Configs(vec![
                ("lr".into(), Value::Double(0.01)),
                ("subject".into(), Value::Str("SA01".into())),
            ]),
        ),
    ]);
    seeds.add(
        "flower_objects",
        "train-reply",
        &encode_flower_objects(&content),
    );
    if let Ok(pyproject) = std::fs::read(app.join("pyproject.toml")) {
        let mut zip = zip::ZipWriter::new(std::io::Cursor::new(Vec::new()));
        let opts = zip::write::SimpleFileOptions::default()
            .compression_method(zip::CompressionMethod::Deflated);
        if zip.start_file("pyproject.toml", opts).is_ok() {
            use std::io::Write as _;
            let _ = zip.write_all(&pyproject);
            if let Ok(cursor) = zip.finish() {
                seeds.add("flower_fab", "falltool-flower", &cursor.into_inner());
            }
        }
    }
    if let Ok((metadata, deflated)) = deflate_message(proto::Metadata::default(), Ok(&content)) {
        let pulled = proto::PullMessagesResponse {
            messages_list: vec![proto::Message {
                metadata: Some(metadata),
                content: None,
                error: None,
            }],
            message_object_trees: vec![deflated.tree],
            ..Default::default()
        };
        seeds.add("flower_pull", "train-message", &pulled.encode_to_vec());
    }
}
