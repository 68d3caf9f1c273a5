//! ROS 2 bags: rosbag2 folders (`metadata.yaml` + storage files) and single `.mcap` / `.db3`
//! files, read as a stream of raw CDR messages in bounded memory, plus the `.msg` parser and
//! dynamic CDR decoder that turn those bytes into values.
//!
//! MCAP goes through the `mcap` crate's streaming reader (chunked, zstd or lz4, chunk CRCs
//! checked before a chunk's messages are used, the data section CRC at its end; a recording
//! cut short is read up to its last complete message, with a warning); sqlite3 through
//! rusqlite, row by row. Container errors name the file and the record (MCAP: record and
//! chunk index and byte offset; sqlite3: table and row).

pub mod cdr;
pub mod extract;
pub mod fingerprint;
mod mcap_storage;
pub mod metadata;
pub mod msgdef;
mod sqlite_storage;
pub mod typed;
pub mod writer;

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

pub use cdr::{Decoder, Encoder, FieldPath, Value};
pub use metadata::BagMetadata;
pub use writer::{BagWriter, ChunkCompression, TopicSpec};

/// Python `rosbags`' side of the bag tests (`scripts/make_cdr_fixture.py`,
/// `cli-tests/fixtures/cdr_rosbags.json`).
#[cfg(test)]
pub(crate) mod rosbags_fixture {
    /// The whole fixture: `cdr` (type → hex of one message rosbags serialized) and `rihs01`
    /// (type → the type description hash rosbags computes).
    pub fn load() -> serde_json::Value {
        let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("cli-tests/fixtures/cdr_rosbags.json");
        serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap()
    }

    /// The serialized messages, by type name.
    pub fn messages() -> Vec<(String, Vec<u8>)> {
        load()["cdr"]
            .as_object()
            .unwrap()
            .iter()
            .map(|(name, hex)| {
                let hex = hex.as_str().unwrap();
                let bytes = (0..hex.len())
                    .step_by(2)
                    .map(|i| u8::from_str_radix(&hex[i..i + 2], 16).unwrap())
                    .collect();
                (name.clone(), bytes)
            })
            .collect()
    }
}

/// Errors reading a bag or decoding its messages.
#[derive(Debug, thiserror::Error)]
pub enum BagError {
    #[error("cannot read {path}")]
    Io {
        path: PathBuf,
        source: std::io::Error,
    },
    #[error("{path} is neither an MCAP file, a sqlite3 file nor a rosbag2 folder")]
    UnknownFormat { path: PathBuf },
    #[error("invalid metadata.yaml: {why}")]
    Metadata { why: String },
    #[error("{path}: MCAP error: {why}")]
    Mcap { path: PathBuf, why: String },
    #[error("{path} is {found} storage, but metadata.yaml's `storage_identifier` says {declared}")]
    StorageMismatch {
        path: PathBuf,
        declared: String,
        found: &'static str,
    },
    #[error("{path} is not a rosbag2 sqlite3 database: {why}")]
    NotRosbag2Sqlite { path: PathBuf, why: String },
    #[error("{path}: sqlite error: {why}")]
    Sqlite { path: PathBuf, why: String },
    #[error("message definition of {type_name}: {why}")]
    Definition { type_name: String, why: String },
    #[error("CDR data at byte {offset}: {why}")]
    Cdr { offset: usize, why: String },
    #[error("cannot write {folder}: {why}")]
    Write { folder: PathBuf, why: String },
    #[error("cannot encode {type_name} as CDR: field `{field}`: {why}")]
    CdrEncode {
        type_name: String,
        field: String,
        why: String,
    },
    #[error("field path `{path}`: {type_name} has no field `{field}` (fields: {available})")]
    NoSuchField {
        path: String,
        type_name: String,
        field: String,
        available: String,
    },
    #[error("field path `{path}`: {why}")]
    BadPath { path: String, why: String },
    #[error("topic {topic} is not in the bag (topics: {available})")]
    NoSuchTopic { topic: String, available: String },
    #[error("topic {topic} uses serialization `{format}`; only cdr is supported")]
    NotCdr { topic: String, format: String },
}

/// Storage format of one bag file.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Storage {
    Mcap,
    Sqlite3,
}

impl Storage {
    /// The rosbag2 `storage_identifier` of this storage.
    pub fn identifier(self) -> &'static str {
        match self {
            Self::Mcap => "mcap",
            Self::Sqlite3 => "sqlite3",
        }
    }
}

/// A topic as the storage describes it.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Topic {
    pub name: String,
    pub type_name: String,
    pub serialization_format: String,
    /// The `ros2msg` text the bag carries for the type, if any.
    pub definition: Option<String>,
}

/// One raw message.
#[derive(Debug, Clone, Copy)]
pub struct RawMessage<'a> {
    pub topic: &'a str,
    /// rosbag2 / MCAP log time: when the recorder received it, ns since the epoch.
    pub log_time_ns: i64,
    pub data: &'a [u8],
}

/// An opened bag: its storage files in order and its topics.
#[derive(Debug, Clone)]
pub struct Bag {
    pub files: Vec<(PathBuf, Storage)>,
    pub metadata: Option<BagMetadata>,
    pub topics: Vec<Topic>,
}

const MCAP_MAGIC: &[u8] = b"\x89MCAP0\r\n";
const SQLITE_MAGIC: &[u8] = b"SQLite format 3\0";

fn sniff(path: &Path) -> Result<Storage, BagError> {
    use std::io::Read;
    let mut f = std::fs::File::open(path).map_err(|source| BagError::Io {
        path: path.to_path_buf(),
        source,
    })?;
    let mut head = [0u8; 16];
    let mut n = 0;
    while n < head.len() {
        let k = f.read(&mut head[n..]).map_err(|source| BagError::Io {
            path: path.to_path_buf(),
            source,
        })?;
        if k == 0 {
            break;
        }
        n += k;
    }
    if head[..n].starts_with(MCAP_MAGIC) {
        Ok(Storage::Mcap)
    } else if head[..n].starts_with(SQLITE_MAGIC) {
        Ok(Storage::Sqlite3)
    } else {
        Err(BagError::UnknownFormat {
            path: path.to_path_buf(),
        })
    }
}

impl Bag {
    /// Opens a rosbag2 folder or a single `.mcap` / `.db3` file (recognised by content).
    pub fn open(path: &Path) -> Result<Self, BagError> {
        let meta = std::fs::metadata(path).map_err(|source| BagError::Io {
            path: path.to_path_buf(),
            source,
        })?;
        let (files, metadata) = if meta.is_dir() {
            let yaml_path = path.join("metadata.yaml");
            let metadata = if yaml_path.is_file() {
                let text = std::fs::read_to_string(&yaml_path).map_err(|source| BagError::Io {
                    path: yaml_path.clone(),
                    source,
                })?;
                Some(metadata::parse(&text)?)
            } else {
                None
            };
            // Paths relative to the folder, from the metadata; or, without a list, the
            // folder's own entries, which `read_dir` already gives joined to the folder.
            let listed: Vec<PathBuf> = metadata
                .as_ref()
                .map(|m| m.relative_file_paths.iter().map(PathBuf::from).collect())
                .unwrap_or_default();
            let mut paths: Vec<PathBuf> = listed
                .into_iter()
                .map(|r| if r.is_absolute() { r } else { path.join(r) })
                .collect();
            if paths.is_empty() {
                // No list: every storage file in the folder, in name order.
                let entries = std::fs::read_dir(path).map_err(|source| BagError::Io {
                    path: path.to_path_buf(),
                    source,
                })?;
                let mut names: Vec<PathBuf> = entries
                    .filter_map(Result::ok)
                    .map(|e| e.path())
                    .filter(|p| {
                        matches!(p.extension().and_then(|e| e.to_str()), Some("mcap" | "db3"))
                    })
                    .collect();
                names.sort();
                paths = names;
            }
            let declared = metadata
                .as_ref()
                .and_then(|m| m.storage_identifier.as_deref());
            let mut files = Vec::new();
            for p in paths {
                let storage = sniff(&p)?;
                if let Some(declared) = declared
                    && declared != storage.identifier()
                {
                    return Err(BagError::StorageMismatch {
                        path: p,
                        declared: declared.to_string(),
                        found: storage.identifier(),
                    });
                }
                files.push((p, storage));
            }
            if files.is_empty() {
                return Err(BagError::UnknownFormat {
                    path: path.to_path_buf(),
                });
            }
            (files, metadata)
        } else {
            (vec![(path.to_path_buf(), sniff(path)?)], None)
        };
        let mut topics: BTreeMap<String, Topic> = BTreeMap::new();
        for (p, storage) in &files {
            let found = match storage {
                Storage::Mcap => mcap_storage::topics(p)?,
                Storage::Sqlite3 => sqlite_storage::topics(p)?,
            };
            for t in found {
                topics.entry(t.name.clone()).or_insert(t);
            }
        }
        if let Some(md) = &metadata {
            for t in &md.topics {
                topics.entry(t.name.clone()).or_insert_with(|| Topic {
                    name: t.name.clone(),
                    type_name: t.type_name.clone(),
                    serialization_format: t.serialization_format.clone(),
                    definition: None,
                });
            }
        }
        Ok(Self {
            files,
            metadata,
            topics: topics.into_values().collect(),
        })
    }

    pub fn topic(&self, name: &str) -> Result<&Topic, BagError> {
        self.topics
            .iter()
            .find(|t| t.name == name)
            .ok_or_else(|| BagError::NoSuchTopic {
                topic: name.to_string(),
                available: self
                    .topics
                    .iter()
                    .map(|t| format!("{} ({})", t.name, t.type_name))
                    .collect::<Vec<_>>()
                    .join(", "),
            })
    }

    /// A decoder for `topic`, from the bag's definition or the built-in one.
    pub fn decoder(&self, topic: &str) -> Result<(Decoder, msgdef::DefinitionSource), BagError> {
        let t = self.topic(topic)?;
        if t.serialization_format != "cdr" {
            return Err(BagError::NotCdr {
                topic: t.name.clone(),
                format: t.serialization_format.clone(),
            });
        }
        let (reg, src) = msgdef::resolve(&t.type_name, t.definition.as_deref())?;
        Ok((Decoder::new(reg, &t.type_name)?, src))
    }

    /// Streams the messages of `topics`, file by file, in each file's order, into `visit`.
    pub fn for_each_message<E: From<BagError>>(
        &self,
        topics: &[&str],
        mut visit: impl FnMut(RawMessage<'_>) -> Result<(), E>,
    ) -> Result<(), E> {
        for (p, storage) in &self.files {
            match storage {
                Storage::Mcap => mcap_storage::messages(p, topics, &mut visit)?,
                Storage::Sqlite3 => sqlite_storage::messages(p, topics, &mut visit)?,
            }
        }
        Ok(())
    }

    pub fn storage(&self) -> Storage {
        self.files[0].1
    }
}

/// The messages of one MCAP file, for checking the container reader against record listings
/// (the MCAP conformance suite); nothing is decoded.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct McapListing {
    /// (topic, log time ns) of every message, in file order.
    pub messages: Vec<(String, u64)>,
    /// For a recording cut short, how many bytes at its end were unreadable.
    pub unreadable_tail_bytes: Option<u64>,
}

/// Lists every message of one MCAP file, read front to back as [`Bag::for_each_message`] does.
pub fn mcap_message_listing(path: &Path) -> Result<McapListing, BagError> {
    mcap_storage::listing(path)
}
