//! One entry point per input format, for `cargo fuzz` (the targets under `fuzz/` are one line
//! each) and for the regression test that replays every committed crash input and corpus
//! file on stable. Each entry runs what a subcommand runs on such a file, from bytes to the
//! values it uses, and drops the result: an error is a correct answer, a panic, a hang or a
//! runaway allocation is a bug.
//!
//! Formats held in several files (a sqlite3 bag's rows, a message definition with a payload)
//! are packed into one input by the encoders here, which `fuzz/seeds.rs` uses to turn
//! the real files under `../shared/data` into seed corpora.

use std::io::Write as _;
use std::path::Path;

use crate::bag::{Bag, cdr, msgdef};
use crate::fl::model::{FallDetector, ModelConfig};
use crate::formats::{features, fingerprint, onnx, scenario, windows, yolo};
use crate::imu::{self, Preprocessing, prep};
use crate::map::{self, meta::MapMetadata, raster};
use crate::reliability::{self, ReliabilitySpec, SpecSyntax};
use crate::vision::classify::SceneClassifier;
use crate::vision::features::FEATURE_NAMES;
use crate::vision::{efpds, preprocess::letterbox_plan};

/// A target's entry point: one input, no result (only a panic, a hang or a runaway allocation
/// is a finding).
pub type Entry = fn(&[u8]);

/// Every target: its name (the file name under `fuzz/fuzz_targets/`) and its entry point.
pub const TARGETS: &[(&str, Entry)] = &[
    ("sisfall_text", sisfall_text),
    ("mcap_stream", mcap_stream),
    ("db3_rows", db3_rows),
    ("msgdef_cdr", msgdef_cdr),
    ("bag_metadata", bag_metadata),
    ("map_yaml", map_yaml),
    ("map_image", map_image),
    ("fingerprint_csv", fingerprint_csv),
    ("features_csv", features_csv),
    ("yolo", yolo_files),
    ("efpds", efpds_annotation),
    ("scenario", scenario_files),
    ("stages", stages_file),
    ("onnx_header", onnx_header),
    ("windows_parquet", windows_parquet),
    ("detector_model", detector_model),
    ("scene_classifier", scene_classifier),
    ("flower_objects", flower_objects),
    ("flower_fab", flower_fab),
    ("flower_pull", flower_pull),
];

/// The entry point of target `name`.
pub fn target(name: &str) -> Option<Entry> {
    TARGETS.iter().find(|(n, _)| *n == name).map(|(_, f)| *f)
}

/// Splits `data` at each occurrence of [`SEPARATOR`] into at most `n` parts (missing ones empty).
fn parts(data: &[u8], n: usize) -> Vec<&[u8]> {
    let mut out = Vec::with_capacity(n);
    let mut rest = data;
    while out.len() + 1 < n {
        match rest.windows(SEPARATOR.len()).position(|w| w == SEPARATOR) {
            Some(i) => {
                out.push(&rest[..i]);
                rest = &rest[i + SEPARATOR.len()..];
            }
            None => break,
        }
    }
    out.push(rest);
    out.resize(n, &[]);
    out
}

/// Separates the files of a multi-file input.
pub const SEPARATOR: &[u8] = b"\n\0\0\n";

/// Joins files into one multi-file input (the inverse of the splitting the targets do).
pub fn join(files: &[&[u8]]) -> Vec<u8> {
    files.join(SEPARATOR)
}

fn text(data: &[u8]) -> std::borrow::Cow<'_, str> {
    String::from_utf8_lossy(data)
}

/// A file holding `data`, removed when dropped: the bag readers take paths.
struct ScratchFile(tempfile::TempPath);

impl ScratchFile {
    fn new(suffix: &str, data: &[u8]) -> Option<Self> {
        let mut f = tempfile::Builder::new()
            .prefix("falltool-fuzz-")
            .suffix(suffix)
            .tempfile()
            .ok()?;
        f.write_all(data).ok()?;
        Some(Self(f.into_temp_path()))
    }

    fn path(&self) -> &Path {
        &self.0
    }
}

/// A SisFall trial through sisfall-prep's chain: parse, then the paper's preprocessing as a
/// fall and as an ADL.
pub fn sisfall_text(data: &[u8]) {
    let mut rows = Vec::new();
    if imu::parse_sisfall(data, &mut rows).is_err() {
        return;
    }
    let p = Preprocessing::paper();
    let mut sparse = Vec::new();
    if p.parse(data, &mut sparse).is_ok() {
        for is_fall in [true, false] {
            let _ = prep::process_trial(&sparse, is_fall, &p);
        }
    }
}

/// Opens a bag file the way bag-to-fingerprint does and decodes every CDR message of every
/// topic whose type it can resolve.
fn read_whole_bag(path: &Path) {
    let Ok(bag) = Bag::open(path) else { return };
    for topic in &bag.topics {
        let Ok((decoder, _)) = bag.decoder(&topic.name) else {
            continue;
        };
        let _ = bag.for_each_message(&[topic.name.as_str()], |m| {
            if let Ok(v) = decoder.decode(m.data) {
                let _ = cdr::stamp_ns(&v);
            }
            Ok::<(), crate::bag::BagError>(())
        });
    }
}

/// An MCAP file: topics (summary or data pass), every message decoded, and the record listing.
pub fn mcap_stream(data: &[u8]) {
    let Some(file) = ScratchFile::new(".mcap", data) else {
        return;
    };
    read_whole_bag(file.path());
    let _ = crate::bag::mcap_message_listing(file.path());
}

/// One row of a rosbag2 sqlite3 bag, as [`encode_db3_rows`] packs it.
#[derive(Debug, Clone, PartialEq)]
pub enum Db3Row {
    Topic {
        id: i64,
        name: Vec<u8>,
        type_name: Vec<u8>,
        format: Vec<u8>,
    },
    Definition {
        type_name: Vec<u8>,
        encoding: Vec<u8>,
        text: Vec<u8>,
    },
    Message {
        topic_id: i64,
        timestamp: i64,
        data: Vec<u8>,
    },
}

fn put_bytes(out: &mut Vec<u8>, b: &[u8]) {
    let n = u16::try_from(b.len()).unwrap_or(u16::MAX);
    out.extend_from_slice(&n.to_le_bytes());
    out.extend_from_slice(&b[..usize::from(n)]);
}

/// Packs rows into one fuzz input: a tag byte (`T`, `D`, `M`) then each field, integers as one
/// byte (ids) or 8 bytes little-endian (timestamps), byte strings as a u16 length and the bytes.
pub fn encode_db3_rows(rows: &[Db3Row]) -> Vec<u8> {
    let mut out = Vec::new();
    for row in rows {
        match row {
            Db3Row::Topic {
                id,
                name,
                type_name,
                format,
            } => {
                out.push(b'T');
                out.push(*id as u8);
                put_bytes(&mut out, name);
                put_bytes(&mut out, type_name);
                put_bytes(&mut out, format);
            }
            Db3Row::Definition {
                type_name,
                encoding,
                text,
            } => {
                out.push(b'D');
                put_bytes(&mut out, type_name);
                put_bytes(&mut out, encoding);
                put_bytes(&mut out, text);
            }
            Db3Row::Message {
                topic_id,
                timestamp,
                data,
            } => {
                out.push(b'M');
                out.push(*topic_id as u8);
                out.extend_from_slice(&timestamp.to_le_bytes());
                put_bytes(&mut out, data);
            }
        }
    }
    out
}

struct Cursor<'a>(&'a [u8]);

impl<'a> Cursor<'a> {
    fn take(&mut self, n: usize) -> Option<&'a [u8]> {
        (self.0.len() >= n).then(|| {
            let (a, b) = self.0.split_at(n);
            self.0 = b;
            a
        })
    }
    fn byte(&mut self) -> Option<u8> {
        self.take(1).map(|b| b[0])
    }
    fn bytes(&mut self) -> Option<Vec<u8>> {
        let n = u16::from_le_bytes(self.take(2)?.try_into().ok()?);
        self.take(usize::from(n)).map(<[u8]>::to_vec)
    }
}

/// The rows packed in `data`, up to the first incomplete one.
pub fn decode_db3_rows(data: &[u8]) -> Vec<Db3Row> {
    let mut c = Cursor(data);
    let mut rows = Vec::new();
    while let Some(tag) = c.byte() {
        let row = match tag {
            b'T' => (|| {
                Some(Db3Row::Topic {
                    id: i64::from(c.byte()?),
                    name: c.bytes()?,
                    type_name: c.bytes()?,
                    format: c.bytes()?,
                })
            })(),
            b'D' => (|| {
                Some(Db3Row::Definition {
                    type_name: c.bytes()?,
                    encoding: c.bytes()?,
                    text: c.bytes()?,
                })
            })(),
            b'M' => (|| {
                Some(Db3Row::Message {
                    topic_id: i64::from(c.byte()?),
                    timestamp: i64::from_le_bytes(c.take(8)?.try_into().ok()?),
                    data: c.bytes()?,
                })
            })(),
            _ => continue,
        };
        match row {
            Some(r) => rows.push(r),
            None => break,
        }
    }
    rows
}

/// Text columns get the bytes as TEXT when they are UTF-8 and as a BLOB otherwise, as a
/// damaged or foreign bag may hold them.
fn sql_text(b: &[u8]) -> rusqlite::types::Value {
    match std::str::from_utf8(b) {
        Ok(s) => rusqlite::types::Value::Text(s.to_string()),
        Err(_) => rusqlite::types::Value::Blob(b.to_vec()),
    }
}

/// Writes `rows` as a rosbag2 sqlite3 bag (the schema rosbag2 Jazzy writes).
pub fn write_db3(path: &Path, rows: &[Db3Row]) -> rusqlite::Result<()> {
    let conn = rusqlite::Connection::open(path)?;
    conn.execute_batch(
        "PRAGMA journal_mode = OFF; PRAGMA synchronous = OFF;
         CREATE TABLE topics(id INTEGER PRIMARY KEY, name TEXT NOT NULL, type TEXT NOT NULL,
             serialization_format TEXT NOT NULL, offered_qos_profiles TEXT NOT NULL DEFAULT '',
             type_description_hash TEXT NOT NULL DEFAULT '');
         CREATE TABLE messages(id INTEGER PRIMARY KEY, topic_id INTEGER NOT NULL,
             timestamp INTEGER NOT NULL, data BLOB NOT NULL);
         CREATE TABLE message_definitions(id INTEGER PRIMARY KEY, topic_type TEXT NOT NULL,
             encoding TEXT NOT NULL, encoded_message_definition TEXT NOT NULL,
             type_description_hash TEXT NOT NULL DEFAULT '');",
    )?;
    for row in rows {
        match row {
            Db3Row::Topic {
                id,
                name,
                type_name,
                format,
            } => {
                conn.execute(
                    "INSERT OR REPLACE INTO topics(id, name, type, serialization_format) \
                     VALUES (?1, ?2, ?3, ?4)",
                    rusqlite::params![id, sql_text(name), sql_text(type_name), sql_text(format)],
                )?;
            }
            Db3Row::Definition {
                type_name,
                encoding,
                text,
            } => {
                conn.execute(
                    "INSERT INTO message_definitions(topic_type, encoding, \
                     encoded_message_definition) VALUES (?1, ?2, ?3)",
                    rusqlite::params![sql_text(type_name), sql_text(encoding), sql_text(text)],
                )?;
            }
            Db3Row::Message {
                topic_id,
                timestamp,
                data,
            } => {
                conn.execute(
                    "INSERT INTO messages(topic_id, timestamp, data) VALUES (?1, ?2, ?3)",
                    rusqlite::params![topic_id, timestamp, data],
                )?;
            }
        }
    }
    Ok(())
}

/// A sqlite3 bag built from the packed rows, read as bag-to-fingerprint reads one. The
/// container is SQLite's (fuzzed upstream); what is ours is every value read from its rows.
pub fn db3_rows(data: &[u8]) {
    let rows = decode_db3_rows(data);
    let Ok(dir) = tempfile::Builder::new().prefix("falltool-fuzz-").tempdir() else {
        return;
    };
    let path = dir.path().join("bag_0.db3");
    if write_db3(&path, &rows).is_ok() {
        read_whole_bag(&path);
    }
}

/// Packs a message type, its `ros2msg` definition, a CDR payload and a field path.
pub fn encode_msgdef_cdr(
    type_name: &str,
    definition: &str,
    payload: &[u8],
    field: &str,
) -> Vec<u8> {
    join(&[
        type_name.as_bytes(),
        definition.as_bytes(),
        payload,
        field.as_bytes(),
    ])
}

/// A message definition as a bag carries it, resolved as bag-to-fingerprint resolves it,
/// driving the CDR decoder over a payload and a field path over the value; whatever decodes
/// and encodes again must decode to the same value (the writer mirrors the reader).
pub fn msgdef_cdr(data: &[u8]) {
    let p = parts(data, 4);
    let (type_name, definition, payload, field) = (text(p[0]), text(p[1]), p[2], text(p[3]));
    let _ = msgdef::Registry::parse(&type_name, &definition);
    let Ok((registry, _)) = msgdef::resolve(&type_name, Some(&definition)) else {
        return;
    };
    let Ok(decoder) = cdr::Decoder::new(registry, &type_name) else {
        return;
    };
    let value = decoder.decode(payload);
    if let Ok(path) = cdr::FieldPath::compile(&decoder, &field)
        && let Ok(v) = &value
    {
        for x in path.get(v) {
            let _ = (x.as_f64(), x.as_id());
        }
    }
    if let Ok(v) = &value
        && let Ok(encoder) = cdr::Encoder::new(decoder.registry().clone(), &type_name)
        && let Ok(bytes) = encoder.encode(v)
    {
        let again = decoder.decode(&bytes).expect("falltool's own CDR decodes");
        assert!(same_value(&again, v), "CDR round trip changed the value");
    }
}

/// Equality of decoded values, with NaN equal to NaN.
fn same_value(a: &cdr::Value, b: &cdr::Value) -> bool {
    use cdr::Value::{Array, Float, Struct};
    match (a, b) {
        (Float(x), Float(y)) => x == y || (x.is_nan() && y.is_nan()),
        (Array(x), Array(y)) | (Struct(x), Struct(y)) => {
            x.len() == y.len() && x.iter().zip(y).all(|(p, q)| same_value(p, q))
        }
        _ => a == b,
    }
}

/// A rosbag2 folder's `metadata.yaml`.
pub fn bag_metadata(data: &[u8]) {
    let _ = crate::bag::metadata::parse(&text(data));
}

/// A nav2 map YAML.
pub fn map_yaml(data: &[u8]) {
    let _ = MapMetadata::from_yaml_str(&text(data));
}

/// A map image (PGM, PNG, …) decoded and turned into an occupancy grid with default
/// thresholds, in each mode.
pub fn map_image(data: &[u8]) {
    let Ok(raster) = raster::decode_image(data) else {
        return;
    };
    for mode in ["trinary", "scale", "raw"] {
        let yaml = format!(
            "image: m.pgm\nresolution: 0.05\norigin: [0, 0, 0]\nnegate: 0\n\
             occupied_thresh: 0.65\nfree_thresh: 0.196\nmode: {mode}\n"
        );
        if let Ok(meta) = MapMetadata::from_yaml_str(&yaml) {
            let grid = map::OccupancyGrid::from_raster(&raster, &meta);
            let _ = grid.counts();
        }
    }
}

/// A fingerprint table, read with each default layout, once requiring positions and once
/// with session and time columns.
pub fn fingerprint_csv(data: &[u8]) {
    let path = Path::new("fuzz.csv");
    let columns = fingerprint::FingerprintColumns::default();
    for defaults in [
        fingerprint::ColumnDefaults::BAG_LAYOUT,
        fingerprint::ColumnDefaults::ANY_TABLE,
    ] {
        let spec = fingerprint::ReadSpec::new(&columns, defaults);
        let _ = fingerprint::read(path, data, &spec);
        let spec = fingerprint::ReadSpec {
            positions: fingerprint::Positions::SkipMissing,
            group_col: Some("session"),
            time_col: Some("ts"),
            read_times: true,
            ..spec
        };
        let _ = fingerprint::read(path, data, &spec);
    }
}

/// A features CSV (eval-vision's cached detector features).
pub fn features_csv(data: &[u8]) {
    let _ = features::FeatureTable::parse(&text(data), Path::new("features.csv"));
}

/// A YOLO label file and a `data.yaml`, packed with [`join`].
pub fn yolo_files(data: &[u8]) {
    let p = parts(data, 2);
    if let Ok(yaml) = yolo::parse_data_yaml(&text(p[0])) {
        let _ = yolo::parse_yolo_labels(&text(p[1]), yaml.names.len());
    }
    for nc in [1, 2, 80] {
        let _ = yolo::parse_yolo_labels(&text(p[1]), nc);
    }
}

/// An E-FPDS annotation file at the image sizes E-FPDS has, and a folder list.
pub fn efpds_annotation(data: &[u8]) {
    let t = text(data);
    for (w, h) in [(640, 480), (1, 1), (0, 0)] {
        let parsed = efpds::parse_annotation(&t, w, h);
        if w == 0 || h == 0 {
            continue;
        }
        let plan = letterbox_plan(w, h, 640, 640, None);
        let rows: Vec<String> = parsed
            .boxes
            .iter()
            .filter_map(|b| efpds::convert_box(b, &plan))
            .map(|c| c.row.format())
            .collect();
        let _ = efpds::ultralytics_label_check(&rows, 2);
    }
    let _ = efpds::parse_folder_list(&t);
}

/// A scenario: `scenario.json`, its IMU, RSSI and frames CSVs, packed with [`join`].
pub fn scenario_files(data: &[u8]) {
    let p = parts(data, 4);
    let _ = scenario::ScenarioSpec::parse(&text(p[0]));
    for rate in [200.0, 20.0] {
        let _ = scenario::parse_imu_csv(&text(p[1]), rate);
    }
    let _ = scenario::parse_rssi_csv(&text(p[2]));
    let _ = scenario::parse_frames_csv(&text(p[3]));
}

/// A combine-reliability stages file, as TOML and as JSON, analysed with the default policies.
pub fn stages_file(data: &[u8]) {
    let t = text(data);
    let policies: Vec<reliability::Policy> = ["strict", "escalate", "retries=3"]
        .iter()
        .filter_map(|p| reliability::Policy::parse(p).ok())
        .collect();
    for syntax in [SpecSyntax::Toml, SpecSyntax::Json] {
        if let Ok(spec) = ReliabilitySpec::parse(&t, syntax) {
            let _ = reliability::analyse(&spec, &policies, 64, 7);
        }
    }
}

/// An ONNX model's interface (inputs, outputs, metadata), read without an engine.
pub fn onnx_header(data: &[u8]) {
    let _ = onnx::read_interface(data);
}

/// A prep folder's windows.parquet, as fl-sim, fl-train-local and fl-client read it (a prep
/// folder can come from anywhere), with and without a declared window length.
pub fn windows_parquet(data: &[u8]) {
    let Some(file) = ScratchFile::new(".parquet", data) else {
        return;
    };
    if let Ok(read) = windows::read(file.path(), None) {
        let _ = windows::read(file.path(), Some(read.set.window));
    }
}

/// A detector folder (`config.json`, `autoencoder.safetensors`, `classifier.safetensors`,
/// packed with [`join`]) loaded as pipeline-run and fl-sim `--evaluate-model` load it, then
/// one window of zeros classified.
pub fn detector_model(data: &[u8]) {
    let [config, autoencoder, classifier] = parts(data, 3)[..] else {
        return;
    };
    let Ok(config) = ModelConfig::from_json(config) else {
        return;
    };
    let Ok(detector) = FallDetector::from_parts(config, autoencoder, classifier) else {
        return;
    };
    let _ = detector.classify_raw(&vec![0.0; detector.window_len()]);
}

/// A `classifier_KIND.json` that eval-vision --multi-stage saved, loaded as pipeline-run's
/// `--stage2-model` loads it, then one row of scene features scored.
pub fn scene_classifier(data: &[u8]) {
    let Ok(classifier) = SceneClassifier::from_json(&text(data)) else {
        return;
    };
    if classifier.features() == FEATURE_NAMES.len() {
        let _ = classifier.is_fallen(&[0.5; FEATURE_NAMES.len()]);
    }
}

/// A message's objects as fl-client receives them (one object's content per part, the
/// message itself last), packed with [`join`]; what [`encode_flower_objects`] writes.
pub fn flower_objects(data: &[u8]) {
    use crate::fl::flower::objects;
    let contents: Vec<&[u8]> = parts(data, 4096)
        .into_iter()
        .filter(|p| !p.is_empty())
        .collect();
    let store: objects::Store = contents
        .iter()
        .map(|c| (objects::object_id(c), c.to_vec()))
        .collect();
    if let Some(last) = contents.last() {
        let _ = objects::inflate_message(&store, &objects::object_id(last));
    }
}

/// The objects of a message with `content`, packed for [`flower_objects`].
pub fn encode_flower_objects(content: &crate::fl::flower::objects::RecordDict) -> Vec<u8> {
    use crate::fl::flower::{objects, proto};
    let Ok((_, deflated)) = objects::deflate_message(proto::Metadata::default(), Ok(content))
    else {
        return Vec::new();
    };
    // Children come before parents: the message object is the last.
    let files: Vec<&[u8]> = deflated
        .objects
        .iter()
        .map(|o| o.content.as_slice())
        .collect();
    join(&files)
}

/// A run's FAB (a zip holding the Flower App's pyproject.toml), fused into the run config as
/// fl-client fuses it, with no overrides.
pub fn flower_fab(data: &[u8]) {
    let _ = crate::fl::flower::run_config::RunConfig::fuse(data, &Default::default());
}

/// A PullMessages answer as the SuperLink sends it (protobuf), and the object ids of its
/// trees, which the node then pulls.
pub fn flower_pull(data: &[u8]) {
    use crate::fl::flower::{objects, proto};
    use prost::Message as _;
    if let Ok(pulled) = proto::PullMessagesResponse::decode(data) {
        for tree in &pulled.message_object_trees {
            let _ = objects::tree_ids(tree);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn fuzz_dir() -> std::path::PathBuf {
        Path::new(env!("CARGO_MANIFEST_DIR")).join("fuzz")
    }

    /// Every committed corpus file and every minimised crash input, through its target on
    /// stable: a crash fixed once stays fixed.
    #[test]
    fn committed_fuzz_inputs_replay_without_panic() {
        let manifest = std::fs::read_to_string(fuzz_dir().join("Cargo.toml")).unwrap();
        let mut failures = Vec::new();
        for (name, entry) in TARGETS {
            let source = fuzz_dir().join("fuzz_targets").join(format!("{name}.rs"));
            assert!(source.is_file(), "{} is missing", source.display());
            assert!(
                manifest.contains(&format!("name = \"{name}\"")),
                "fuzz/Cargo.toml lacks the target {name}"
            );
            let mut corpus = 0;
            for sub in ["corpus", "regressions"] {
                let Ok(entries) = std::fs::read_dir(fuzz_dir().join(sub).join(name)) else {
                    continue;
                };
                for e in entries.flatten() {
                    let bytes = std::fs::read(e.path()).unwrap();
                    corpus += usize::from(sub == "corpus");
                    if std::panic::catch_unwind(|| entry(&bytes)).is_err() {
                        failures.push(e.path().display().to_string());
                    }
                }
            }
            assert!(corpus > 0, "fuzz/corpus/{name} is empty");
        }
        assert!(failures.is_empty(), "panicked on: {failures:#?}");
    }

    #[test]
    fn packed_inputs_round_trip() {
        let rows = vec![
            Db3Row::Topic {
                id: 3,
                name: b"/ble".to_vec(),
                type_name: b"pkg/msg/T".to_vec(),
                format: b"cdr".to_vec(),
            },
            Db3Row::Definition {
                type_name: b"pkg/msg/T".to_vec(),
                encoding: b"ros2msg".to_vec(),
                text: b"int32 a\n".to_vec(),
            },
            Db3Row::Message {
                topic_id: 3,
                timestamp: -5,
                data: vec![0, 1, 0, 0, 7, 0, 0, 0],
            },
        ];
        assert_eq!(decode_db3_rows(&encode_db3_rows(&rows)), rows);
        // A row cut short ends the list.
        let packed = encode_db3_rows(&rows);
        assert_eq!(decode_db3_rows(&packed[..packed.len() - 1]), rows[..2]);
        let joined = join(&[b"a", b"", b"c"]);
        assert_eq!(parts(&joined, 4), vec![&b"a"[..], b"", b"c", b""]);
        assert_eq!(parts(&joined, 2), vec![&b"a"[..], &joined[5..]]);
    }
}
