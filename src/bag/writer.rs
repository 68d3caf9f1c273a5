//! Writes rosbag2 recordings: a bag folder with `metadata.yaml` and one MCAP (`ros2` profile,
//! `ros2msg` schemas, CDR messages, chunked, compressed, indexed, CRCs) or sqlite3 `.db3`
//! storage file, the mirror of [`super::Bag`]'s reader.
//!
//! Messages are written as they come (the storage streams them to disk); `metadata.yaml` is
//! written by [`BagWriter::finish`], which is also what makes the folder a bag for rosbag2.
//! The folder should be staged by the caller (a run's output folder is renamed into place
//! whole), so a crash never leaves a bag that looks complete.

use std::path::{Path, PathBuf};

use super::metadata::{self, WrittenFile, WrittenTopic};
use super::msgdef::{Registry, normalise_type_name};
use super::{BagError, Storage, mcap_storage, sqlite_storage};

/// Chunk compression of an MCAP bag.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum ChunkCompression {
    None,
    Zstd,
    Lz4,
}

/// A topic to record.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct TopicSpec {
    pub name: String,
    /// `pkg/msg/Name`.
    pub type_name: String,
    /// Offered as transient-local (latched), as `/map` and `/tf_static` are, so that a
    /// subscriber joining during `ros2 bag play` (RViz) still receives the last message.
    pub latched: bool,
}

/// The offered QoS profile rosbag2 records for a publisher, as the YAML text rosbag2 (Humble)
/// stores: reliable, keep-last, volatile or (latched) transient-local, default durations.
pub fn offered_qos_yaml(latched: bool) -> String {
    let infinite = "\n    sec: 9223372036\n    nsec: 854775807";
    format!(
        "- history: 1\n  depth: {}\n  reliability: 1\n  durability: {}\n  deadline:{infinite}\n  \
         lifespan:{infinite}\n  liveliness: 1\n  liveliness_lease_duration:{infinite}\n  \
         avoid_ros_namespace_conventions: false",
        if latched { 1 } else { 10 },
        if latched { 1 } else { 2 },
    )
}

/// An added topic's handle for [`BagWriter::write`].
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct TopicId(usize);

enum StorageWriter {
    Mcap(Box<mcap_storage::McapFileWriter>),
    Sqlite3(sqlite_storage::Db3Writer),
}

struct TopicState {
    spec: TopicSpec,
    /// Its offered QoS profiles (rosbag2's YAML text).
    qos: String,
    /// The storage's channel (MCAP) or topic row (sqlite3) id.
    storage_id: i64,
    messages: u64,
}

/// A rosbag2 folder being written.
pub struct BagWriter {
    folder: PathBuf,
    storage_file: PathBuf,
    storage: StorageWriter,
    registry: Registry,
    topics: Vec<TopicState>,
    first_ns: Option<i64>,
    last_ns: Option<i64>,
}

impl BagWriter {
    /// Creates `folder` (which must not exist) with one storage file named after it.
    /// `registry` holds the definitions of every type that will be recorded (the MCAP schemas
    /// and `.db3` `message_definitions` are written from it).
    pub fn create(
        folder: &Path,
        storage: Storage,
        compression: ChunkCompression,
        registry: Registry,
    ) -> Result<Self, BagError> {
        let io = |source| BagError::Io {
            path: folder.to_path_buf(),
            source,
        };
        std::fs::create_dir(folder).map_err(io)?;
        let stem = folder
            .file_name()
            .map(|n| n.to_string_lossy().into_owned())
            .unwrap_or_else(|| "bag".into());
        let (storage_file, writer) = match storage {
            Storage::Mcap => {
                let path = folder.join(format!("{stem}_0.mcap"));
                let w = mcap_storage::McapFileWriter::create(&path, compression)?;
                (path, StorageWriter::Mcap(Box::new(w)))
            }
            Storage::Sqlite3 => {
                let path = folder.join(format!("{stem}_0.db3"));
                let w = sqlite_storage::Db3Writer::create(&path)?;
                (path, StorageWriter::Sqlite3(w))
            }
        };
        Ok(Self {
            folder: folder.to_path_buf(),
            storage_file,
            storage: writer,
            registry,
            topics: Vec::new(),
            first_ns: None,
            last_ns: None,
        })
    }

    /// Adds a topic; its type's definition must be in the registry.
    pub fn add_topic(&mut self, spec: TopicSpec) -> Result<TopicId, BagError> {
        let spec = TopicSpec {
            type_name: normalise_type_name(&spec.type_name),
            ..spec
        };
        if self.topics.iter().any(|t| t.spec.name == spec.name) {
            return Err(BagError::Write {
                folder: self.folder.clone(),
                why: format!("topic {} is added twice", spec.name),
            });
        }
        let definition = self.registry.ros2msg(&spec.type_name)?;
        let qos = offered_qos_yaml(spec.latched);
        let storage_id = match &mut self.storage {
            StorageWriter::Mcap(w) => w.add_channel(&spec, &definition, &qos)?,
            StorageWriter::Sqlite3(w) => {
                let hash = self.registry.type_description_hash(&spec.type_name)?;
                w.add_topic(&spec, &definition, &hash, &qos)?
            }
        };
        self.topics.push(TopicState {
            spec,
            qos,
            storage_id,
            messages: 0,
        });
        Ok(TopicId(self.topics.len() - 1))
    }

    /// Records one serialized (CDR) message received at `log_time_ns` (ns since the epoch).
    pub fn write(&mut self, topic: TopicId, log_time_ns: i64, data: &[u8]) -> Result<(), BagError> {
        if log_time_ns < 0 {
            return Err(BagError::Write {
                folder: self.folder.clone(),
                why: format!(
                    "a message on {} logged at {log_time_ns} ns, before the epoch",
                    self.topics[topic.0].spec.name
                ),
            });
        }
        let t = &mut self.topics[topic.0];
        match &mut self.storage {
            StorageWriter::Mcap(w) => w.write(t.storage_id, t.messages, log_time_ns, data)?,
            StorageWriter::Sqlite3(w) => w.write(t.storage_id, log_time_ns, data)?,
        }
        t.messages += 1;
        self.first_ns = Some(self.first_ns.map_or(log_time_ns, |f| f.min(log_time_ns)));
        self.last_ns = Some(self.last_ns.map_or(log_time_ns, |l| l.max(log_time_ns)));
        Ok(())
    }

    /// Closes the storage file (the MCAP summary and footer, the sqlite3 transaction) and
    /// writes `metadata.yaml`. Returns the bag folder.
    pub fn finish(self) -> Result<PathBuf, BagError> {
        let storage = match self.storage {
            StorageWriter::Mcap(w) => {
                w.finish()?;
                Storage::Mcap
            }
            StorageWriter::Sqlite3(w) => {
                w.finish()?;
                Storage::Sqlite3
            }
        };
        let start_ns = self.first_ns.unwrap_or(0);
        let duration_ns = self.last_ns.unwrap_or(0) - start_ns;
        let message_count: u64 = self.topics.iter().map(|t| t.messages).sum();
        let file_name = self
            .storage_file
            .file_name()
            .map(|n| n.to_string_lossy().into_owned())
            .unwrap_or_default();
        let topics: Vec<WrittenTopic> = self
            .topics
            .iter()
            .map(|t| WrittenTopic {
                name: t.spec.name.clone(),
                type_name: t.spec.type_name.clone(),
                offered_qos_profiles: t.qos.clone(),
                message_count: t.messages,
            })
            .collect();
        let yaml = metadata::render(
            storage,
            &topics,
            &WrittenFile {
                path: file_name,
                start_ns,
                duration_ns,
                message_count,
            },
        );
        let path = self.folder.join("metadata.yaml");
        std::fs::write(&path, yaml).map_err(|source| BagError::Io { path, source })?;
        Ok(self.folder)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::bag::cdr::{Decoder, Encoder};
    use crate::bag::msgdef::builtin_registry;
    use crate::bag::{Bag, RawMessage};

    /// One topic per built-in type, three messages each: the rosbags-serialized fixture
    /// message of that type (`cli-tests/fixtures/cdr_rosbags.json`), decoded and encoded again.
    fn messages() -> Vec<(TopicSpec, Vec<u8>)> {
        let mut out = Vec::new();
        for (k, (type_name, bytes)) in crate::bag::rosbags_fixture::messages()
            .into_iter()
            .enumerate()
        {
            let value = Decoder::new(builtin_registry(), &type_name)
                .unwrap()
                .decode(&bytes)
                .unwrap();
            let data = Encoder::new(builtin_registry(), &type_name)
                .unwrap()
                .encode(&value)
                .unwrap();
            let spec = TopicSpec {
                name: format!("/fixture/t{k:02}"),
                latched: type_name == "nav_msgs/msg/OccupancyGrid",
                type_name,
            };
            out.push((spec, data));
        }
        out
    }

    const T0: i64 = 1_766_000_000_000_000_000;

    fn write_bag(folder: &Path, storage: Storage, compression: ChunkCompression) {
        let mut w = BagWriter::create(folder, storage, compression, builtin_registry()).unwrap();
        let msgs = messages();
        let ids: Vec<TopicId> = msgs
            .iter()
            .map(|(spec, _)| w.add_topic(spec.clone()).unwrap())
            .collect();
        for round in 0..3 {
            for (k, (id, (_, data))) in ids.iter().zip(&msgs).enumerate() {
                w.write(*id, T0 + round * 1_000_000 + k as i64, data)
                    .unwrap();
            }
        }
        w.finish().unwrap();
    }

    fn independent_python() -> Option<PathBuf> {
        let py = std::env::var_os("FALLTOOL_BENCH_PYTHON")
            .map(PathBuf::from)
            .unwrap_or_else(|| PathBuf::from("/var/tmp/venv-bench/bin/python"));
        if py.is_file() {
            return Some(py);
        }
        assert!(
            std::env::var("CI").as_deref() != Ok("true"),
            "{} missing: .ci/setup makes the venv of the independent bag readers",
            py.display()
        );
        eprintln!("skipped: no {} (rosbags, mcap)", py.display());
        None
    }

    #[test]
    fn written_bags_read_back_message_for_message_in_both_storages() {
        let dir = tempfile::tempdir().unwrap();
        let msgs = messages();
        for (storage, compression, name) in [
            (Storage::Mcap, ChunkCompression::Zstd, "zstd"),
            (Storage::Mcap, ChunkCompression::Lz4, "lz4"),
            (Storage::Mcap, ChunkCompression::None, "plain"),
            (Storage::Sqlite3, ChunkCompression::None, "db3"),
        ] {
            let folder = dir.path().join(name);
            write_bag(&folder, storage, compression);
            let bag = Bag::open(&folder).unwrap();
            assert_eq!(bag.files.len(), 1, "{name}");
            assert_eq!(bag.files[0].1, storage, "{name}");
            let meta = bag.metadata.as_ref().unwrap();
            assert_eq!(meta.version, Some(metadata::WRITTEN_VERSION));
            assert_eq!(meta.message_count, Some(3 * msgs.len() as u64));
            assert_eq!(bag.topics.len(), msgs.len());
            for (topic, (spec, _)) in bag.topics.iter().zip(&msgs) {
                assert_eq!(topic.name, spec.name);
                assert_eq!(topic.type_name, spec.type_name);
                // The stored definition is the built-in one, and parses back to it.
                let text = topic.definition.as_deref().unwrap();
                assert_eq!(text, builtin_registry().ros2msg(&spec.type_name).unwrap());
                let reparsed = Registry::parse(&spec.type_name, text).unwrap();
                assert_eq!(reparsed.ros2msg(&spec.type_name).unwrap(), text);
            }
            let names: Vec<&str> = msgs.iter().map(|(s, _)| s.name.as_str()).collect();
            let mut seen = Vec::new();
            bag.for_each_message::<BagError>(&names, |m: RawMessage<'_>| {
                seen.push((m.topic.to_string(), m.log_time_ns, m.data.to_vec()));
                Ok(())
            })
            .unwrap();
            assert_eq!(seen.len(), 3 * msgs.len(), "{name}");
            for (i, (topic, time, data)) in seen.iter().enumerate() {
                let (round, k) = (i / msgs.len(), i % msgs.len());
                assert_eq!(topic, &msgs[k].0.name, "{name}");
                assert_eq!(*time, T0 + round as i64 * 1_000_000 + k as i64, "{name}");
                assert_eq!(data, &msgs[k].1, "{name} {topic}");
            }
            // The same messages give the same bytes.
            let again = dir.path().join("again").join(name);
            std::fs::create_dir_all(again.parent().unwrap()).unwrap();
            write_bag(&again, storage, compression);
            let files = |f: &Path| {
                let mut entries: Vec<_> = std::fs::read_dir(f)
                    .unwrap()
                    .map(|e| e.unwrap().path())
                    .collect();
                entries.sort();
                entries
                    .into_iter()
                    .map(|p| {
                        (
                            p.file_name().unwrap().to_owned(),
                            std::fs::read(&p).unwrap(),
                        )
                    })
                    .collect::<Vec<_>>()
            };
            assert!(files(&folder) == files(&again), "{name}: two writes differ");
        }
    }

    #[test]
    fn a_topic_added_twice_and_a_time_before_the_epoch_are_refused() {
        let dir = tempfile::tempdir().unwrap();
        let folder = dir.path().join("bag");
        let mut w = BagWriter::create(
            &folder,
            Storage::Mcap,
            ChunkCompression::Zstd,
            builtin_registry(),
        )
        .unwrap();
        let spec = TopicSpec {
            name: "/imu".into(),
            type_name: "sensor_msgs/msg/Imu".into(),
            latched: false,
        };
        let id = w.add_topic(spec.clone()).unwrap();
        let e = w.add_topic(spec).unwrap_err().to_string();
        assert!(e.contains("topic /imu is added twice"), "{e}");
        let e = w.write(id, -1, &[0, 1, 0, 0]).unwrap_err().to_string();
        assert!(e.contains("/imu logged at -1 ns, before the epoch"), "{e}");
        let e = w
            .add_topic(TopicSpec {
                name: "/x".into(),
                type_name: "pkg/msg/Unknown".into(),
                latched: false,
            })
            .unwrap_err()
            .to_string();
        assert!(e.contains("pkg/msg/Unknown"), "{e}");
    }

    #[test]
    fn metadata_marks_latched_topics_transient_local() {
        let dir = tempfile::tempdir().unwrap();
        let folder = dir.path().join("bag");
        write_bag(&folder, Storage::Mcap, ChunkCompression::Zstd);
        let yaml: serde_yaml_ng::Value = serde_yaml_ng::from_str(
            &std::fs::read_to_string(folder.join("metadata.yaml")).unwrap(),
        )
        .unwrap();
        let topics = yaml["rosbag2_bagfile_information"]["topics_with_message_count"]
            .as_sequence()
            .unwrap();
        for t in topics {
            let meta = &t["topic_metadata"];
            let qos: serde_yaml_ng::Value =
                serde_yaml_ng::from_str(meta["offered_qos_profiles"].as_str().unwrap()).unwrap();
            let durability = qos[0]["durability"].as_u64().unwrap();
            let latched = meta["type"].as_str() == Some("nav_msgs/msg/OccupancyGrid");
            // rmw: 1 transient local, 2 volatile.
            assert_eq!(durability, if latched { 1 } else { 2 }, "{meta:?}");
            assert_eq!(t["message_count"].as_u64(), Some(3));
        }
    }

    #[test]
    fn python_rosbags_and_mcap_read_every_message() {
        let Some(py) = independent_python() else {
            return;
        };
        let dir = tempfile::tempdir().unwrap();
        let msgs = messages();
        let script =
            Path::new(env!("CARGO_MANIFEST_DIR")).join("scripts/read_bag_independently.py");
        for (storage, name) in [(Storage::Mcap, "mcap"), (Storage::Sqlite3, "db3")] {
            let folder = dir.path().join(name);
            write_bag(&folder, storage, ChunkCompression::Zstd);
            let out = std::process::Command::new(&py)
                .arg(&script)
                .arg(&folder)
                .output()
                .unwrap();
            assert!(
                out.status.success(),
                "{name}: {}",
                String::from_utf8_lossy(&out.stderr)
            );
            let seen: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
            for (spec, _) in &msgs {
                assert_eq!(
                    seen["rosbags"][&spec.name], 3,
                    "{name} {}: {seen}",
                    spec.name
                );
                if storage == Storage::Mcap {
                    assert_eq!(seen["mcap"][&spec.name], 3, "{name} {}: {seen}", spec.name);
                }
            }
            if storage == Storage::Mcap {
                assert_eq!(seen["mcap_profile"], "ros2");
                assert_eq!(seen["mcap_summary_message_count"], 3 * msgs.len());
                assert_eq!(
                    seen["mcap_schema_encodings"],
                    serde_json::json!(["ros2msg"])
                );
                assert!(seen["mcap_chunks"].as_u64().unwrap() >= 1);
            }
        }
    }
}
