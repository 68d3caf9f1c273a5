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

fn open(path: &Path) -> Result<Connection, BagError> {
    let conn = Connection::open_with_flags(
        path,
        OpenFlags::SQLITE_OPEN_READ_ONLY | OpenFlags::SQLITE_OPEN_NO_MUTEX,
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
