//! rosbag2 `metadata.yaml`, versions 1–9. Every field is optional: rosbag2 has added and
//! renamed fields over time (`custom_data` appears in v6 and may be `null` or missing,
//! `type_description_hash` in v8, `offered_qos_profiles` is a string in some writers and a
//! list in others), so only what falltool uses is read, leniently. Two fields are strict, as
//! in rosbag2 and Python `rosbags`: a `version` newer than falltool knows and a
//! `storage_identifier` it has no reader for are refused, not guessed at by sniffing.

use serde_yaml_ng::Value;

use super::BagError;

#[derive(Debug, Clone, Default, PartialEq)]
pub struct BagMetadata {
    pub version: Option<u64>,
    pub storage_identifier: Option<String>,
    pub relative_file_paths: Vec<String>,
    pub message_count: Option<u64>,
    pub topics: Vec<TopicMetadata>,
}

#[derive(Debug, Clone, Default, PartialEq)]
pub struct TopicMetadata {
    pub name: String,
    pub type_name: String,
    pub serialization_format: String,
    pub message_count: Option<u64>,
}

fn get<'a>(v: &'a Value, key: &str) -> Option<&'a Value> {
    v.as_mapping().and_then(|m| m.get(key))
}

fn text(v: Option<&Value>) -> Option<String> {
    match v? {
        Value::String(s) => Some(s.clone()),
        Value::Number(n) => Some(n.to_string()),
        _ => None,
    }
}

/// The metadata versions rosbag2 has written (1 in Dashing … 9 in Jazzy); like rosbag2 and
/// Python `rosbags`, a newer one is refused rather than guessed at.
pub const SUPPORTED_VERSIONS: std::ops::RangeInclusive<u64> = 1..=9;

/// The storage plugins falltool reads; rosbag2 refuses a bag whose plugin it does not have.
pub const STORAGE_IDENTIFIERS: [&str; 2] = ["mcap", "sqlite3"];

fn parse_version(v: &Value) -> Result<u64, BagError> {
    match v.as_u64() {
        Some(n) if SUPPORTED_VERSIONS.contains(&n) => Ok(n),
        _ => Err(BagError::Metadata {
            why: format!(
                "`version: {}` is not a supported rosbag2 metadata version ({}–{})",
                display(v),
                SUPPORTED_VERSIONS.start(),
                SUPPORTED_VERSIONS.end()
            ),
        }),
    }
}

fn parse_storage_identifier(v: &Value) -> Result<String, BagError> {
    match text(Some(v)) {
        Some(id) if STORAGE_IDENTIFIERS.contains(&id.as_str()) => Ok(id),
        _ => Err(BagError::Metadata {
            why: format!(
                "`storage_identifier: {}` is not a storage falltool reads ({})",
                display(v),
                STORAGE_IDENTIFIERS.join(", ")
            ),
        }),
    }
}

/// A scalar as it was written, for an error message.
fn display(v: &Value) -> String {
    serde_yaml_ng::to_string(v)
        .map(|s| s.trim_end().to_string())
        .unwrap_or_else(|_| "?".into())
}

/// Parses the text of a `metadata.yaml`.
pub fn parse(yaml: &str) -> Result<BagMetadata, BagError> {
    let doc: Value =
        serde_yaml_ng::from_str(yaml).map_err(|e| BagError::Metadata { why: e.to_string() })?;
    let info = get(&doc, "rosbag2_bagfile_information").ok_or_else(|| BagError::Metadata {
        why: "no `rosbag2_bagfile_information` mapping".into(),
    })?;
    let mut md = BagMetadata {
        version: get(info, "version").map(parse_version).transpose()?,
        storage_identifier: get(info, "storage_identifier")
            .map(parse_storage_identifier)
            .transpose()?,
        message_count: get(info, "message_count").and_then(Value::as_u64),
        ..Default::default()
    };
    if let Some(paths) = get(info, "relative_file_paths").and_then(Value::as_sequence) {
        md.relative_file_paths = paths.iter().filter_map(|p| text(Some(p))).collect();
    } else if let Some(files) = get(info, "files").and_then(Value::as_sequence) {
        md.relative_file_paths = files.iter().filter_map(|f| text(get(f, "path"))).collect();
    }
    if let Some(topics) = get(info, "topics_with_message_count").and_then(Value::as_sequence) {
        for t in topics {
            let Some(tm) = get(t, "topic_metadata") else {
                continue;
            };
            md.topics.push(TopicMetadata {
                name: text(get(tm, "name")).unwrap_or_default(),
                type_name: text(get(tm, "type")).unwrap_or_default(),
                serialization_format: text(get(tm, "serialization_format"))
                    .unwrap_or_else(|| "cdr".into()),
                message_count: get(t, "message_count").and_then(Value::as_u64),
            });
        }
    }
    Ok(md)
}

/// A topic as [`render`] lists it.
#[derive(Debug, Clone, PartialEq)]
pub struct WrittenTopic {
    pub name: String,
    pub type_name: String,
    /// rosbag2's YAML text of the offered QoS profiles.
    pub offered_qos_profiles: String,
    pub message_count: u64,
}

/// The one storage file of a written bag.
#[derive(Debug, Clone, PartialEq)]
pub struct WrittenFile {
    /// Relative to the bag folder.
    pub path: String,
    pub start_ns: i64,
    pub duration_ns: i64,
    pub message_count: u64,
}

/// The metadata version falltool writes: rosbag2 Humble's (5, with `files`), which every
/// later rosbag2 and Python `rosbags` read as well.
pub const WRITTEN_VERSION: u64 = 5;

/// `metadata.yaml` of a bag of one storage file, in rosbag2 Humble's layout.
pub fn render(storage: super::Storage, topics: &[WrittenTopic], file: &WrittenFile) -> String {
    use serde_yaml_ng::{Mapping, Value as Y};
    fn map(entries: Vec<(&str, Y)>) -> Y {
        let mut m = Mapping::new();
        for (k, v) in entries {
            m.insert(Y::String(k.into()), v);
        }
        Y::Mapping(m)
    }
    let ns = |v: i64| map(vec![("nanoseconds", Y::Number(v.into()))]);
    let since_epoch = |v: i64| map(vec![("nanoseconds_since_epoch", Y::Number(v.into()))]);
    let topics = topics
        .iter()
        .map(|t| {
            map(vec![
                (
                    "topic_metadata",
                    map(vec![
                        ("name", Y::String(t.name.clone())),
                        ("type", Y::String(t.type_name.clone())),
                        ("serialization_format", Y::String("cdr".into())),
                        (
                            "offered_qos_profiles",
                            Y::String(t.offered_qos_profiles.clone()),
                        ),
                    ]),
                ),
                ("message_count", Y::Number(t.message_count.into())),
            ])
        })
        .collect();
    let doc = map(vec![(
        "rosbag2_bagfile_information",
        map(vec![
            ("version", Y::Number(WRITTEN_VERSION.into())),
            ("storage_identifier", Y::String(storage.identifier().into())),
            ("duration", ns(file.duration_ns)),
            ("starting_time", since_epoch(file.start_ns)),
            ("message_count", Y::Number(file.message_count.into())),
            ("topics_with_message_count", Y::Sequence(topics)),
            ("compression_format", Y::String(String::new())),
            ("compression_mode", Y::String(String::new())),
            (
                "relative_file_paths",
                Y::Sequence(vec![Y::String(file.path.clone())]),
            ),
            (
                "files",
                Y::Sequence(vec![map(vec![
                    ("path", Y::String(file.path.clone())),
                    ("starting_time", since_epoch(file.start_ns)),
                    ("duration", ns(file.duration_ns)),
                    ("message_count", Y::Number(file.message_count.into())),
                ])]),
            ),
        ]),
    )]);
    // A mapping of strings and numbers always serialises.
    serde_yaml_ng::to_string(&doc).unwrap_or_default()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn accepts_minimal_and_null_custom_data() {
        let md =
            parse("rosbag2_bagfile_information:\n  version: 9\n  custom_data: null\n").unwrap();
        assert_eq!(md.version, Some(9));
        assert!(md.relative_file_paths.is_empty());
        let md = parse(
            "rosbag2_bagfile_information:\n  version: 5\n  storage_identifier: sqlite3\n  \
             files:\n  - path: a.db3\n  topics_with_message_count:\n  - message_count: 3\n    \
             topic_metadata:\n      name: /odom\n      type: nav_msgs/msg/Odometry\n      \
             offered_qos_profiles: ''\n",
        )
        .unwrap();
        assert_eq!(md.relative_file_paths, ["a.db3"]);
        assert_eq!(md.topics[0].name, "/odom");
        assert_eq!(md.topics[0].message_count, Some(3));
        assert!(parse("just: text").is_err());
        let e = parse("rosbag2_bagfile_information:\n  version: 99\n").unwrap_err();
        assert!(e.to_string().contains("`version: 99`"), "{e}");
        assert!(e.to_string().contains("1–9"), "{e}");
        let e = parse("rosbag2_bagfile_information:\n  version: 8\n  storage_identifier: foo\n")
            .unwrap_err();
        assert!(e.to_string().contains("`storage_identifier: foo`"), "{e}");
        assert!(e.to_string().contains("mcap, sqlite3"), "{e}");
        assert!(parse(": : :").is_err());
    }
}
