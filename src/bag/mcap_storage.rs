//! MCAP storage through the `mcap` crate, streaming.

use std::io::{BufReader, Read, Seek};
use std::path::Path;

use mcap::sans_io::LinearReaderOptions;
use mcap::sans_io::summary_reader::{SummaryReadEvent, SummaryReader};

use super::{BagError, RawMessage, Topic};

fn mcap_err(path: &Path, e: impl std::fmt::Display) -> BagError {
    BagError::Mcap {
        path: path.to_path_buf(),
        why: e.to_string(),
    }
}

fn open(path: &Path) -> Result<std::fs::File, BagError> {
    std::fs::File::open(path).map_err(|source| BagError::Io {
        path: path.to_path_buf(),
        source,
    })
}

fn topic_of(channel: &mcap::Channel<'_>) -> Topic {
    let (type_name, definition) = match &channel.schema {
        Some(s) => (
            s.name.clone(),
            (s.encoding == "ros2msg").then(|| String::from_utf8_lossy(&s.data).into_owned()),
        ),
        None => (String::new(), None),
    };
    Topic {
        name: channel.topic.clone(),
        type_name,
        serialization_format: channel.message_encoding.clone(),
        definition,
    }
}

/// Topics from the summary section (read by seeking to the footer), or, for a file written
/// without a summary, from one pass over the data.
pub fn topics(path: &Path) -> Result<Vec<Topic>, BagError> {
    let mut file = open(path)?;
    let size = file
        .metadata()
        .map_err(|source| BagError::Io {
            path: path.to_path_buf(),
            source,
        })?
        .len();
    let mut reader = SummaryReader::new_with_options(
        mcap::sans_io::summary_reader::SummaryReaderOptions::default().with_file_size(size),
    );
    while let Some(event) = reader.next_event() {
        let event = event.map_err(|e| {
            mcap_err(
                path,
                format!("cannot read the summary ({e}); the file is truncated or damaged"),
            )
        })?;
        match event {
            SummaryReadEvent::ReadRequest(need) => {
                let n = file
                    .read(reader.insert(need))
                    .map_err(|source| BagError::Io {
                        path: path.to_path_buf(),
                        source,
                    })?;
                reader.notify_read(n);
            }
            SummaryReadEvent::SeekRequest(to) => {
                let pos = file.seek(to).map_err(|source| BagError::Io {
                    path: path.to_path_buf(),
                    source,
                })?;
                reader.notify_seeked(pos);
            }
        }
    }
    if let Some(summary) = reader.finish()
        && !summary.channels.is_empty()
    {
        return Ok(summary.channels.values().map(|c| topic_of(c)).collect());
    }
    let mut found = std::collections::BTreeMap::new();
    let stream = mcap::io::MessageReader::new_with_options(BufReader::new(open(path)?), options());
    for m in stream {
        let m = m.map_err(|e| mcap_err(path, e))?;
        found
            .entry(m.channel.id)
            .or_insert_with(|| topic_of(&m.channel));
    }
    Ok(found.into_values().collect())
}

fn options() -> LinearReaderOptions {
    // A chunk's CRC is checked before any of its messages is handed out, so a damaged chunk
    // never yields wrong values; memory is bounded by the largest chunk.
    LinearReaderOptions::default()
        .with_prevalidate_chunk_crcs(true)
        .with_validate_chunk_crcs(true)
        .with_record_length_limit(1 << 31)
}

pub fn messages<E: From<BagError>>(
    path: &Path,
    topics: &[&str],
    visit: &mut impl FnMut(RawMessage<'_>) -> Result<(), E>,
) -> Result<(), E> {
    let stream = mcap::io::MessageReader::new_with_options(
        BufReader::with_capacity(1 << 16, open(path)?),
        options(),
    );
    for m in stream {
        let m = m.map_err(|e| {
            let why = match e {
                mcap::McapError::UnexpectedEof => {
                    "the file ends unexpectedly (truncated MCAP)".to_string()
                }
                other => other.to_string(),
            };
            mcap_err(path, why)
        })?;
        if !topics.contains(&m.channel.topic.as_str()) {
            continue;
        }
        visit(RawMessage {
            topic: &m.channel.topic,
            log_time_ns: m.log_time as i64,
            data: &m.data,
        })?;
    }
    Ok(())
}
