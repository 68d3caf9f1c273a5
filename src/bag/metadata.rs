//! rosbag2 `metadata.yaml`, versions 4–9. Every field is optional: rosbag2 has added and
//! renamed fields over time (`custom_data` appears in v6 and may be `null` or missing,
//! `type_description_hash` in v8, `offered_qos_profiles` is a string in some writers and a
//! list in others), so only what falltool uses is read, leniently.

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

/// Parses the text of a `metadata.yaml`.
pub fn parse(yaml: &str) -> Result<BagMetadata, BagError> {
    let doc: Value =
        serde_yaml_ng::from_str(yaml).map_err(|e| BagError::Metadata { why: e.to_string() })?;
    let info = get(&doc, "rosbag2_bagfile_information").ok_or_else(|| BagError::Metadata {
        why: "no `rosbag2_bagfile_information` mapping".into(),
    })?;
    let mut md = BagMetadata {
        version: get(info, "version").and_then(Value::as_u64),
        storage_identifier: text(get(info, "storage_identifier")),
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
        assert!(parse(": : :").is_err());
    }
}
