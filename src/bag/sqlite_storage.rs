//! rosbag2 sqlite3 storage (`.db3`) through rusqlite: tables `topics(id, name, type,
//! serialization_format, …)`, `messages(id, topic_id, timestamp, data)` and, from rosbag2 Iron
//! on, `message_definitions(topic_type, encoding, encoded_message_definition, …)`.

use std::collections::BTreeMap;
use std::path::Path;

use rusqlite::{Connection, OpenFlags};

use super::{BagError, RawMessage, Topic};

fn sql_err(path: &Path, e: rusqlite::Error) -> BagError {
    let why = e.to_string();
    if why.contains("not a database") {
        BagError::NotRosbag2Sqlite {
            path: path.to_path_buf(),
            why,
        }
    } else {
        BagError::Sqlite {
            path: path.to_path_buf(),
            why,
        }
    }
}

/// The `file:` URI that opens `path` read-only and, unless it has a write-ahead log to
/// replay, immutable: SQLite then takes no lock and creates no `-shm`/`-wal` file beside the
/// user's recording (a plain read-only open of a WAL-mode database creates both). A
/// non-empty `-wal` holds committed messages that are not yet in the database (a recorder
/// that stopped before its checkpoint), which an immutable open would silently skip.
fn read_only_uri(path: &Path) -> String {
    use std::os::unix::ffi::OsStrExt as _;
    let mut wal = path.as_os_str().to_owned();
    wal.push("-wal");
    let has_wal = std::fs::metadata(&wal).is_ok_and(|m| m.len() > 0);
    // An absolute path gets an empty authority (`file:///…`), so a leading `//` stays a path.
    let mut uri = String::from(if path.is_absolute() {
        "file://"
    } else {
        "file:"
    });
    for &b in path.as_os_str().as_bytes() {
        // RFC 3986 unreserved characters and the path separator stay; everything else
        // (`?`, `#`, `%`, spaces, non-ASCII bytes) is percent-encoded.
        if b.is_ascii_alphanumeric() || b"-._~/".contains(&b) {
            uri.push(b as char);
        } else {
            uri.push_str(&format!("%{b:02X}"));
        }
    }
    uri.push_str(if has_wal {
        "?mode=ro"
    } else {
        "?mode=ro&immutable=1"
    });
    uri
}

fn open(path: &Path) -> Result<Connection, BagError> {
    let conn = Connection::open_with_flags(
        read_only_uri(path),
        OpenFlags::SQLITE_OPEN_READ_ONLY
            | OpenFlags::SQLITE_OPEN_NO_MUTEX
            | OpenFlags::SQLITE_OPEN_URI,
    )
    .map_err(|e| sql_err(path, e))?;
    let tables: Vec<String> = conn
        .prepare("SELECT name FROM sqlite_master WHERE type = 'table'")
        .and_then(|mut s| {
            s.query_map([], |r| r.get::<_, String>(0))?
                .collect::<Result<Vec<_>, _>>()
        })
        .map_err(|e| sql_err(path, e))?;
    for needed in ["topics", "messages"] {
        if !tables.iter().any(|t| t == needed) {
            return Err(BagError::NotRosbag2Sqlite {
                path: path.to_path_buf(),
                why: format!(
                    "it has no `{needed}` table (tables: {})",
                    if tables.is_empty() {
                        "none".to_string()
                    } else {
                        tables.join(", ")
                    }
                ),
            });
        }
    }
    Ok(conn)
}

pub fn topics(path: &Path) -> Result<Vec<Topic>, BagError> {
    let conn = open(path)?;
    let mut definitions: BTreeMap<String, String> = BTreeMap::new();
    let has_defs: bool = conn
        .query_row(
            "SELECT count(*) FROM sqlite_master WHERE type = 'table' AND name = 'message_definitions'",
            [],
            |r| r.get::<_, i64>(0),
        )
        .map_err(|e| sql_err(path, e))?
        > 0;
    if has_defs {
        let mut s = conn
            .prepare(
                "SELECT rowid, topic_type, encoding, encoded_message_definition \
                 FROM message_definitions ORDER BY rowid",
            )
            .map_err(|e| sql_err(path, e))?;
        let mut rows = s.query([]).map_err(|e| sql_err(path, e))?;
        while let Some(row) = rows.next().map_err(|e| sql_err(path, e))? {
            let rowid: i64 = row.get(0).map_err(|e| sql_err(path, e))?;
            let text = |k: usize| {
                row.get::<_, String>(k).map_err(|e| BagError::Sqlite {
                    path: path.to_path_buf(),
                    why: format!("message_definitions row {rowid}: {e}"),
                })
            };
            let (ty, enc, definition) = (text(1)?, text(2)?, text(3)?);
            if enc == "ros2msg" {
                definitions.insert(ty, definition);
            }
        }
    }
    let mut s = conn
        .prepare("SELECT name, type, serialization_format FROM topics ORDER BY id")
        .map_err(|e| BagError::NotRosbag2Sqlite {
            path: path.to_path_buf(),
            why: format!("its `topics` table lacks rosbag2's columns ({e})"),
        })?;
    let rows = s
        .query_map([], |r| {
            Ok((
                r.get::<_, String>(0)?,
                r.get::<_, String>(1)?,
                r.get::<_, String>(2)?,
            ))
        })
        .map_err(|e| sql_err(path, e))?;
    let mut out = Vec::new();
    for row in rows {
        let (name, type_name, fmt) = row.map_err(|e| sql_err(path, e))?;
        out.push(Topic {
            definition: definitions.get(&type_name).cloned(),
            name,
            type_name,
            serialization_format: fmt,
        });
    }
    Ok(out)
}

pub fn messages<E: From<BagError>>(
    path: &Path,
    topics: &[&str],
    visit: &mut impl FnMut(RawMessage<'_>) -> Result<(), E>,
) -> Result<(), E> {
    let conn = open(path)?;
    let mut ids: BTreeMap<i64, String> = BTreeMap::new();
    {
        let mut s = conn
            .prepare("SELECT id, name FROM topics")
            .map_err(|e| sql_err(path, e))?;
        let rows = s
            .query_map([], |r| Ok((r.get::<_, i64>(0)?, r.get::<_, String>(1)?)))
            .map_err(|e| sql_err(path, e))?;
        for row in rows {
            let (id, name) = row.map_err(|e| sql_err(path, e))?;
            if topics.contains(&name.as_str()) {
                ids.insert(id, name);
            }
        }
    }
    if ids.is_empty() {
        return Ok(());
    }
    let list = ids.keys().map(i64::to_string).collect::<Vec<_>>().join(",");
    // Rows are read one at a time in insertion (receive) order, the rowid order, which needs
    // no sort: memory stays bounded.
    let mut s = conn
        .prepare(&format!(
            "SELECT id, topic_id, timestamp, data FROM messages WHERE topic_id IN ({list}) \
             ORDER BY id"
        ))
        .map_err(|e| sql_err(path, e))?;
    let mut rows = s.query([]).map_err(|e| sql_err(path, e))?;
    while let Some(row) = rows.next().map_err(|e| sql_err(path, e))? {
        let rowid: i64 = row.get(0).map_err(|e| sql_err(path, e))?;
        let at_row = |e: rusqlite::Error| BagError::Sqlite {
            path: path.to_path_buf(),
            why: format!("messages row {rowid}: {e}"),
        };
        let id: i64 = row.get(1).map_err(at_row)?;
        let ts: i64 = row.get(2).map_err(at_row)?;
        let data = row
            .get_ref(3)
            .and_then(|v| v.as_blob().map_err(Into::into))
            .map_err(at_row)?;
        let topic = &ids[&id];
        visit(RawMessage {
            topic,
            log_time_ns: ts,
            data,
        })?;
    }
    Ok(())
}

/// One `.db3` storage file being written: rosbag2's sqlite3 schema version 4 (Jazzy's:
/// `schema`, `metadata`, `topics` with offered QoS profiles and a type description hash
/// column, `message_definitions` holding each type's `ros2msg` text, `messages` indexed by
/// time), which Humble's rosbag2 and Python `rosbags` read too. Messages go into one
/// transaction, committed by [`Db3Writer::finish`]; until then the file holds no message.
pub(super) struct Db3Writer {
    path: std::path::PathBuf,
    conn: Connection,
    types: std::collections::BTreeSet<String>,
}

impl Db3Writer {
    pub(super) fn create(path: &Path) -> Result<Self, BagError> {
        if path.exists() {
            return Err(BagError::Io {
                path: path.to_path_buf(),
                source: std::io::Error::from(std::io::ErrorKind::AlreadyExists),
            });
        }
        let conn = Connection::open(path).map_err(|e| sql_err(path, e))?;
        conn.execute_batch(
            "CREATE TABLE schema(schema_version INTEGER PRIMARY KEY, ros_distro TEXT NOT NULL);
             INSERT INTO schema VALUES (4, 'jazzy');
             CREATE TABLE metadata(id INTEGER PRIMARY KEY, metadata_version INTEGER NOT NULL,
                 metadata TEXT NOT NULL);
             CREATE TABLE topics(id INTEGER PRIMARY KEY, name TEXT NOT NULL, type TEXT NOT NULL,
                 serialization_format TEXT NOT NULL, offered_qos_profiles TEXT NOT NULL,
                 type_description_hash TEXT NOT NULL);
             CREATE TABLE message_definitions(id INTEGER PRIMARY KEY, topic_type TEXT NOT NULL,
                 encoding TEXT NOT NULL, encoded_message_definition TEXT NOT NULL,
                 type_description_hash TEXT NOT NULL);
             CREATE TABLE messages(id INTEGER PRIMARY KEY, topic_id INTEGER NOT NULL,
                 timestamp INTEGER NOT NULL, data BLOB NOT NULL);
             CREATE INDEX timestamp_idx ON messages (timestamp ASC);
             BEGIN;",
        )
        .map_err(|e| sql_err(path, e))?;
        Ok(Self {
            path: path.to_path_buf(),
            conn,
            types: Default::default(),
        })
    }

    pub(super) fn add_topic(
        &mut self,
        topic: &super::writer::TopicSpec,
        definition: &str,
        type_hash: &str,
        qos: &str,
    ) -> Result<i64, BagError> {
        if self.types.insert(topic.type_name.clone()) {
            self.conn
                .execute(
                    "INSERT INTO message_definitions (topic_type, encoding, \
                     encoded_message_definition, type_description_hash) VALUES (?1, 'ros2msg', ?2, ?3)",
                    (&topic.type_name, definition, type_hash),
                )
                .map_err(|e| sql_err(&self.path, e))?;
        }
        self.conn
            .execute(
                "INSERT INTO topics (name, type, serialization_format, offered_qos_profiles, \
                 type_description_hash) VALUES (?1, ?2, 'cdr', ?3, ?4)",
                (&topic.name, &topic.type_name, qos, type_hash),
            )
            .map_err(|e| sql_err(&self.path, e))?;
        Ok(self.conn.last_insert_rowid())
    }

    pub(super) fn write(
        &mut self,
        topic: i64,
        log_time_ns: i64,
        data: &[u8],
    ) -> Result<(), BagError> {
        let mut insert = self
            .conn
            .prepare_cached("INSERT INTO messages (topic_id, timestamp, data) VALUES (?1, ?2, ?3)")
            .map_err(|e| sql_err(&self.path, e))?;
        insert
            .execute((topic, log_time_ns, data))
            .map_err(|e| sql_err(&self.path, e))?;
        Ok(())
    }

    pub(super) fn finish(self) -> Result<(), BagError> {
        self.conn
            .execute_batch("COMMIT;")
            .map_err(|e| sql_err(&self.path, e))?;
        self.conn.close().map_err(|(_, e)| sql_err(&self.path, e))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sample_db(dir: &Path, name: &str) -> std::path::PathBuf {
        let src = Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("sample-data/ble-bag/calib4_sqlite3/calib4_sqlite3.db3");
        let p = dir.join(name);
        std::fs::copy(src, &p).unwrap();
        p
    }

    fn listing(dir: &Path) -> Vec<String> {
        let mut names: Vec<String> = std::fs::read_dir(dir)
            .unwrap()
            .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
            .collect();
        names.sort();
        names
    }

    /// A WAL-mode database (as rosbag2's resilient preset writes) read through an odd file
    /// name leaves nothing beside it.
    #[test]
    fn a_wal_mode_bag_is_read_without_side_files() {
        let dir = tempfile::tempdir().unwrap();
        let name = "odd ?#% näme.db3";
        let p = sample_db(dir.path(), name);
        let conn = Connection::open(&p).unwrap();
        let mode: String = conn
            .query_row("PRAGMA journal_mode=WAL", [], |r| r.get(0))
            .unwrap();
        assert_eq!(mode, "wal");
        drop(conn);
        assert_eq!(listing(dir.path()), [name]);
        let before = std::fs::read(&p).unwrap();
        let topics = topics(&p).unwrap();
        assert!(topics.iter().any(|t| t.name == "/ble_scan"), "{topics:?}");
        let mut n = 0;
        messages(&p, &["/ble_scan"], &mut |_| {
            n += 1;
            Ok::<(), BagError>(())
        })
        .unwrap();
        assert!(n > 0);
        assert_eq!(listing(dir.path()), [name]);
        assert_eq!(std::fs::read(&p).unwrap(), before);
    }

    /// Messages committed to a write-ahead log that was never checkpointed are still read.
    #[test]
    fn a_pending_write_ahead_log_is_replayed() {
        let dir = tempfile::tempdir().unwrap();
        let p = sample_db(dir.path(), "b.db3");
        let count = |p: &Path| {
            let mut n = 0;
            messages(p, &["/ble_scan"], &mut |_| {
                n += 1;
                Ok::<(), BagError>(())
            })
            .unwrap();
            n
        };
        let before = count(&p);
        let conn = Connection::open(&p).unwrap();
        conn.query_row("PRAGMA journal_mode=WAL", [], |r| r.get::<_, String>(0))
            .unwrap();
        conn.execute_batch(
            "PRAGMA wal_autocheckpoint=0;
             INSERT INTO messages (topic_id, timestamp, data)
             SELECT topic_id, timestamp + 1, data FROM messages
             WHERE topic_id = (SELECT id FROM topics WHERE name = '/ble_scan') LIMIT 3;",
        )
        .unwrap();
        // Leave the log un-checkpointed, as a recorder killed mid-run does.
        std::mem::forget(conn);
        assert!(
            std::fs::metadata(dir.path().join("b.db3-wal"))
                .unwrap()
                .len()
                > 0
        );
        assert_eq!(count(&p), before + 3);
    }
}
