//! MCAP storage through the `mcap` crate: its sans-io readers, streaming, and its writer
//! ([`McapFileWriter`], for [`super::writer::BagWriter`]).
//!
//! Topics come from the summary section when it lists them with their schemas; otherwise
//! (no summary, a summary that repeats channels but not schemas, a damaged summary) from one
//! pass over the data section. Messages are always read front to back, as
//! `mcap::MessageStream` and `mcap recover` do. A file that does not end in the MCAP magic is
//! a recording that was cut short (power loss, a crashed recorder): every complete message is
//! kept and a warning says how many bytes at the end were unreadable. In a file that does end
//! in the magic, any damage is an error naming the file and the record at fault.

use std::io::{BufReader, Read, Seek, SeekFrom, Write as _};
use std::path::Path;

use mcap::sans_io::LinearReaderOptions;
use mcap::sans_io::message_reader::{MessageReadEvent, MessageReader};
use mcap::sans_io::summary_reader::{SummaryReadEvent, SummaryReader, SummaryReaderOptions};

use super::{BagError, MCAP_MAGIC, McapListing, RawMessage, Topic};

fn mcap_err(path: &Path, why: impl std::fmt::Display) -> BagError {
    BagError::Mcap {
        path: path.to_path_buf(),
        why: why.to_string(),
    }
}

fn io_err(path: &Path) -> impl Fn(std::io::Error) -> BagError + '_ {
    move |source| BagError::Io {
        path: path.to_path_buf(),
        source,
    }
}

fn open(path: &Path) -> Result<std::fs::File, BagError> {
    std::fs::File::open(path).map_err(io_err(path))
}

fn file_size(path: &Path) -> Result<u64, BagError> {
    Ok(std::fs::metadata(path).map_err(io_err(path))?.len())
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

/// The most one record, or one chunk once decompressed, may claim: a record cannot be longer
/// than the file, and a chunk's decompressed size is allowed a generous compression ratio, so
/// a flipped length byte fails before a large allocation instead of after it.
fn record_length_limit(file_size: u64) -> usize {
    let limit = file_size.saturating_mul(64).clamp(64 << 20, 1 << 31);
    usize::try_from(limit).unwrap_or(usize::MAX)
}

fn options(file_size: u64) -> LinearReaderOptions {
    // A chunk's CRC is checked before any of its messages is handed out, so a damaged chunk
    // never yields wrong values. Unchunked messages are covered only by the data section CRC,
    // checked at the data end record: a mismatch there fails the whole read.
    LinearReaderOptions::default()
        .with_prevalidate_chunk_crcs(true)
        .with_validate_chunk_crcs(true)
        .with_validate_data_section_crc(true)
        .with_record_length_limit(record_length_limit(file_size))
}

/// Where the footer (the last record before the closing magic) says the summary starts.
fn summary_start(path: &Path, size: u64) -> Result<Option<u64>, BagError> {
    // Footer: opcode 0x02, length 20, summary start, summary offset start, CRC.
    const FOOTER: u64 = 1 + 8 + 20;
    let magic = MCAP_MAGIC.len() as u64;
    if size < 2 * magic + FOOTER {
        return Ok(None);
    }
    let mut file = open(path)?;
    let mut footer = [0u8; FOOTER as usize];
    file.seek(SeekFrom::Start(size - magic - FOOTER))
        .and_then(|_| file.read_exact(&mut footer))
        .map_err(io_err(path))?;
    // The summary reader ignores the footer's length field, and so does this.
    let start = u64::from_le_bytes(footer[9..17].try_into().expect("8 bytes"));
    Ok((footer[0] == 0x02 && start != 0 && start < size).then_some(start))
}

/// The summary, when the file has a readable one.
fn read_summary(path: &Path, size: u64) -> Result<Option<mcap::Summary>, BagError> {
    if let Some(start) = summary_start(path, size)? {
        check_uncompressed_chunks(path, size, start)?;
    }
    let mut file = open(path)?;
    let mut reader = SummaryReader::new_with_options(
        SummaryReaderOptions::default()
            .with_file_size(size)
            .with_record_length_limit(record_length_limit(size)),
    );
    while let Some(event) = reader.next_event() {
        match event.map_err(|e| mcap_err(path, e))? {
            SummaryReadEvent::ReadRequest(need) => {
                let n = file.read(reader.insert(need)).map_err(io_err(path))?;
                reader.notify_read(n);
            }
            SummaryReadEvent::SeekRequest(to) => {
                let pos = file.seek(to).map_err(io_err(path))?;
                reader.notify_seeked(pos);
            }
        }
    }
    Ok(reader.finish())
}

/// Topics from the summary section, or, where it cannot give them, from one pass over the data.
pub fn topics(path: &Path) -> Result<Vec<Topic>, BagError> {
    let size = file_size(path)?;
    // A summary may repeat channels without their schemas (they are in the data section
    // only), which the summary reader refuses; the data pass then links them.
    if let Ok(Some(summary)) = read_summary(path, size)
        && !summary.channels.is_empty()
    {
        return Ok(summary.channels.values().map(|c| topic_of(c)).collect());
    }
    let mut found = std::collections::BTreeMap::new();
    let cut = scan(path, size, &mut |m| {
        found
            .entry(m.channel.id)
            .or_insert_with(|| topic_of(&m.channel));
        Ok::<(), BagError>(())
    })?;
    // A recording cut before its first complete message has no topic to offer: saying so
    // beats the empty topic list a caller's lookup would print.
    if let Some(t) = cut.filter(|_| found.is_empty()) {
        return Err(mcap_err(
            path,
            format!(
                "{}; no message was complete before the cut",
                truncation_place(&t)
            ),
        ));
    }
    Ok(found.into_values().collect())
}

/// A top-level record of the file, found by walking record headers.
#[derive(Debug, Clone, PartialEq, Eq)]
struct RecordPlace {
    /// 0-based index among the top-level records.
    index: u64,
    /// 0-based index among the chunks, for a chunk.
    chunk: Option<u64>,
    opcode: Option<u8>,
    offset: u64,
    /// The length the record claims (body only).
    len: Option<u64>,
    /// Whether the whole record lies inside the file.
    complete: bool,
}

fn opcode_name(op: u8) -> &'static str {
    match op {
        0x01 => "header",
        0x02 => "footer",
        0x03 => "schema",
        0x04 => "channel",
        0x05 => "message",
        0x06 => "chunk",
        0x07 => "message index",
        0x08 => "chunk index",
        0x09 => "attachment",
        0x0A => "attachment index",
        0x0B => "statistics",
        0x0C => "metadata",
        0x0D => "metadata index",
        0x0E => "summary offset",
        0x0F => "data end",
        _ => "unknown",
    }
}

impl std::fmt::Display for RecordPlace {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let Some(op) = self.opcode else {
            return write!(
                f,
                "an incomplete record header at byte {} (record {})",
                self.offset, self.index
            );
        };
        match self.chunk {
            Some(k) => write!(f, "chunk {k} (record {}", self.index)?,
            None => write!(
                f,
                "{} record {} (opcode 0x{op:02x}",
                opcode_name(op),
                self.index
            )?,
        }
        write!(f, ") at byte {}", self.offset)?;
        if let Some(len) = self.len {
            write!(f, " ({len} bytes)")?;
        }
        Ok(())
    }
}

/// The top-level record that holds byte `pos - 1` (the last byte the reader was given), or
/// the first record that runs past the end of the file.
fn locate(path: &Path, size: u64, pos: u64) -> Result<RecordPlace, BagError> {
    let mut file = BufReader::with_capacity(64, open(path)?);
    let mut offset = MCAP_MAGIC.len() as u64;
    let mut index = 0;
    let mut chunks = 0;
    loop {
        let mut head = [0u8; 9];
        if offset + 9 > size {
            return Ok(RecordPlace {
                index,
                chunk: None,
                opcode: None,
                offset,
                len: None,
                complete: false,
            });
        }
        file.seek(SeekFrom::Start(offset)).map_err(io_err(path))?;
        file.read_exact(&mut head).map_err(io_err(path))?;
        let len = u64::from_le_bytes(head[1..].try_into().expect("8 bytes"));
        let end = (offset + 9).checked_add(len);
        let complete = end.is_some_and(|e| e <= size);
        let chunk = (head[0] == 0x06).then_some(chunks);
        if !complete || end.is_some_and(|e| pos <= e) {
            return Ok(RecordPlace {
                index,
                chunk,
                opcode: Some(head[0]),
                offset,
                len: Some(len),
                complete,
            });
        }
        chunks += u64::from(head[0] == 0x06);
        index += 1;
        offset = end.expect("complete");
    }
}

fn ends_with_magic(path: &Path, size: u64) -> Result<bool, BagError> {
    let n = MCAP_MAGIC.len() as u64;
    if size < 2 * n {
        return Ok(false);
    }
    let mut file = open(path)?;
    file.seek(SeekFrom::Start(size - n)).map_err(io_err(path))?;
    let mut tail = [0u8; 8];
    file.read_exact(&mut tail).map_err(io_err(path))?;
    Ok(tail == MCAP_MAGIC)
}

/// What a read of a cut-short recording could not use.
#[derive(Debug, Clone, PartialEq, Eq)]
struct Truncation {
    at: RecordPlace,
    unreadable_bytes: u64,
    messages_kept: u64,
}

/// Why the reader stopped, in words, with the record at fault.
fn explain(e: &mcap::McapError, at: &RecordPlace, size: u64) -> String {
    use mcap::McapError as M;
    match e {
        M::UnexpectedEof | M::RecordTooLarge { .. } | M::ChunkTooLarge(_) if !at.complete => {
            format!(
                "{at} runs past the end of the file ({size} bytes): the file is truncated or \
                 the record length is damaged"
            )
        }
        M::BadDataCrc { .. } => format!(
            "{e}: the data section, bytes 8..{} (up to its data end record), is damaged",
            at.offset
        ),
        M::BadChunkCrc { .. } => format!("{e} in {at}: the chunk is damaged"),
        other => format!("{other} in {at}"),
    }
}

/// Refuses an uncompressed chunk whose records do not fit in it. The mcap crate's linear
/// reader (0.26) subtracts each inner record's length from what the chunk has left without a
/// check: an overflow panic in a debug build, and in a release build a chunk that swallows the
/// records after it. Only record headers are read; compressed chunks are the crate's to check
/// (it bounds their decompressed records).
/// The walk starts at `offset`: the data section's start for the message reader, the summary's
/// start for the summary reader (which reads its section the same way).
fn check_uncompressed_chunks(path: &Path, size: u64, offset: u64) -> Result<(), BagError> {
    // Small reads: every header is reached by a seek, which empties the buffer.
    let mut file = BufReader::with_capacity(64, open(path)?);
    let mut offset = offset;
    let (mut index, mut chunks) = (0u64, 0u64);
    let mut read_u64 = |at: u64| -> Result<u64, BagError> {
        let mut b = [0u8; 8];
        file.seek(SeekFrom::Start(at))
            .and_then(|_| file.read_exact(&mut b))
            .map_err(io_err(path))?;
        Ok(u64::from_le_bytes(b))
    };
    // The reader goes on past the data end record, so chunks there count too; it streams an
    // uncompressed chunk's records, so a chunk cut short by the end of the file counts too.
    while offset + 9 <= size {
        let opcode_and_len = read_u64(offset)?;
        let opcode = opcode_and_len as u8;
        let len = read_u64(offset + 1)?;
        // A chunk's fixed header: start and end time, uncompressed size, CRC, name length.
        let name_len_at = offset + 9 + 28;
        if opcode == 0x06 && name_len_at + 12 <= size {
            let name_len = read_u64(name_len_at)? & 0xFFFF_FFFF;
            let records_at = name_len_at + 4 + 8;
            if name_len == 0 {
                let records_end = records_at.saturating_add(read_u64(name_len_at + 4)?);
                let mut inner = records_at;
                while inner < records_end.min(size) && inner + 9 <= size {
                    let inner_len = read_u64(inner + 1)?;
                    let inner_end = (inner + 9).saturating_add(inner_len);
                    if inner_end > records_end {
                        return Err(mcap_err(
                            path,
                            format!(
                                "chunk {chunks} (record {index}) at byte {offset}: its record at \
                                 byte {inner} ({inner_len} bytes) runs past the chunk's records \
                                 (which end at byte {records_end}): the chunk is damaged"
                            ),
                        ));
                    }
                    inner = inner_end;
                }
            }
        }
        let Some(end) = (offset + 9).checked_add(len).filter(|&e| e <= size) else {
            return Ok(()); // cut short: the reader says where
        };
        chunks += u64::from(opcode == 0x06);
        index += 1;
        offset = end;
    }
    Ok(())
}

/// Reads every message front to back into `on`. Returns what was cut off the end of a
/// recording that does not end in the MCAP magic; any other damage is an error.
fn scan<E: From<BagError>>(
    path: &Path,
    size: u64,
    on: &mut impl FnMut(&mcap::Message<'static>) -> Result<(), E>,
) -> Result<Option<Truncation>, E> {
    let cut_short = !ends_with_magic(path, size)?;
    check_uncompressed_chunks(path, size, MCAP_MAGIC.len() as u64)?;
    let mut file = BufReader::with_capacity(1 << 16, open(path)?);
    let mut reader = MessageReader::new_with_options(options(size));
    let mut fed: u64 = 0;
    let mut kept: u64 = 0;
    // Bytes handed to the reader when the last message came out: a chunk whose CRC is not
    // recorded streams its messages, so a cut-short chunk still yields those before the cut.
    let mut fed_at_last_message: u64 = 0;
    while let Some(event) = reader.next_event() {
        match event {
            Ok(MessageReadEvent::ReadRequest(need)) => {
                // Never ask for more than the file still holds: a damaged length then costs
                // no allocation, only an early end.
                let room = need.min(usize::try_from(size - fed).unwrap_or(usize::MAX));
                let n = if room == 0 {
                    0
                } else {
                    file.read(reader.insert(room)).map_err(io_err(path))?
                };
                reader.notify_read(n);
                fed += n as u64;
            }
            Ok(MessageReadEvent::Message(m)) => {
                on(&m)?;
                kept += 1;
                fed_at_last_message = fed;
            }
            Err(e) => {
                let at = locate(path, size, fed)?;
                let ran_out = matches!(
                    e,
                    mcap::McapError::UnexpectedEof
                        | mcap::McapError::RecordTooLarge { .. }
                        | mcap::McapError::ChunkTooLarge(_)
                ) && (!at.complete || fed >= size);
                if cut_short && ran_out {
                    let unreadable_bytes = if at.complete {
                        0
                    } else {
                        size.saturating_sub(at.offset.max(fed_at_last_message))
                    };
                    return Ok(Some(Truncation {
                        at,
                        unreadable_bytes,
                        messages_kept: kept,
                    }));
                }
                return Err(mcap_err(path, explain(&e, &at, size)).into());
            }
        }
    }
    Ok(None)
}

pub fn messages<E: From<BagError>>(
    path: &Path,
    topics: &[&str],
    visit: &mut impl FnMut(RawMessage<'_>) -> Result<(), E>,
) -> Result<(), E> {
    let size = file_size(path)?;
    let cut = scan(path, size, &mut |m| {
        if !topics.contains(&m.channel.topic.as_str()) {
            return Ok(());
        }
        visit(RawMessage {
            topic: &m.channel.topic,
            log_time_ns: m.log_time as i64,
            data: &m.data,
        })
    })?;
    if let Some(t) = cut {
        // The library has no other channel to the user; this matches the commands' warnings.
        let _ = writeln!(
            std::io::stderr(),
            "warning: {}",
            truncation_warning(path, &t)
        );
    }
    Ok(())
}

fn truncation_place(t: &Truncation) -> String {
    let place = if t.at.complete {
        "it ends after its last complete record, with no summary or end magic".to_string()
    } else {
        format!("it ends inside {}", t.at)
    };
    format!("the recording was cut short ({place})")
}

fn truncation_warning(path: &Path, t: &Truncation) -> String {
    format!(
        "{}: {}; read its {} complete messages, the last {} bytes are unreadable",
        path.display(),
        truncation_place(t),
        t.messages_kept,
        t.unreadable_bytes
    )
}

/// Every message of the file as (topic, log time), in file order; see [`McapListing`].
pub fn listing(path: &Path) -> Result<McapListing, BagError> {
    let size = file_size(path)?;
    let mut messages = Vec::new();
    let cut = scan(path, size, &mut |m| {
        messages.push((m.channel.topic.clone(), m.log_time));
        Ok::<(), BagError>(())
    })?;
    Ok(McapListing {
        messages,
        unreadable_tail_bytes: cut.map(|t| t.unreadable_bytes),
    })
}

/// One MCAP storage file being written as rosbag2's MCAP plugin writes it: the `ros2` profile,
/// one `ros2msg` schema per type, one `cdr` channel per topic with its offered QoS profiles in
/// the channel metadata, messages in compressed chunks, and the summary (statistics, chunk and
/// message indexes, summary offsets) with every CRC.
pub(super) struct McapFileWriter {
    path: std::path::PathBuf,
    writer: mcap::Writer<std::io::BufWriter<std::fs::File>>,
    schemas: std::collections::BTreeMap<String, u16>,
}

impl McapFileWriter {
    pub(super) fn create(
        path: &Path,
        compression: super::writer::ChunkCompression,
    ) -> Result<Self, BagError> {
        use super::writer::ChunkCompression;
        let file = std::fs::File::create_new(path).map_err(io_err(path))?;
        let options = mcap::WriteOptions::new()
            .profile("ros2")
            .compression(match compression {
                ChunkCompression::None => None,
                ChunkCompression::Zstd => Some(mcap::Compression::Zstd),
                ChunkCompression::Lz4 => Some(mcap::Compression::Lz4),
            })
            // In the calling thread: the same bytes whatever the machine's core count.
            .compression_threads(0);
        let writer = options
            .create(std::io::BufWriter::new(file))
            .map_err(|e| mcap_err(path, e))?;
        Ok(Self {
            path: path.to_path_buf(),
            writer,
            schemas: Default::default(),
        })
    }

    pub(super) fn add_channel(
        &mut self,
        topic: &super::writer::TopicSpec,
        definition: &str,
        qos: &str,
    ) -> Result<i64, BagError> {
        let schema = match self.schemas.get(&topic.type_name) {
            Some(&id) => id,
            None => {
                let id = self
                    .writer
                    .add_schema(&topic.type_name, "ros2msg", definition.as_bytes())
                    .map_err(|e| mcap_err(&self.path, e))?;
                self.schemas.insert(topic.type_name.clone(), id);
                id
            }
        };
        let metadata = [("offered_qos_profiles".to_string(), qos.to_string())].into();
        let channel = self
            .writer
            .add_channel(schema, &topic.name, "cdr", &metadata)
            .map_err(|e| mcap_err(&self.path, e))?;
        Ok(i64::from(channel))
    }

    pub(super) fn write(
        &mut self,
        channel: i64,
        sequence: u64,
        log_time_ns: i64,
        data: &[u8],
    ) -> Result<(), BagError> {
        let header = mcap::records::MessageHeader {
            channel_id: channel as u16,
            // rosbag2 numbers messages per channel; MCAP's field is 32 bits and may wrap.
            sequence: sequence as u32,
            log_time: log_time_ns as u64,
            publish_time: log_time_ns as u64,
        };
        self.writer
            .write_to_known_channel(&header, data)
            .map_err(|e| mcap_err(&self.path, e))
    }

    pub(super) fn finish(mut self) -> Result<(), BagError> {
        self.writer.finish().map_err(|e| mcap_err(&self.path, e))?;
        let mut file = self.writer.into_inner();
        file.flush().map_err(io_err(&self.path))?;
        file.get_ref().sync_all().map_err(io_err(&self.path))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A small MCAP file: two topics, `n` messages each, written with `opts`.
    fn write_mcap(opts: mcap::WriteOptions, n: u64) -> Vec<u8> {
        let mut out = std::io::Cursor::new(Vec::new());
        {
            let mut w = opts.create(&mut out).unwrap();
            let schema = w
                .add_schema("std_msgs/msg/String", "ros2msg", b"string data")
                .unwrap();
            let meta = Default::default();
            let a = w.add_channel(schema, "/a", "cdr", &meta).unwrap();
            let b = w.add_channel(schema, "/b", "cdr", &meta).unwrap();
            for k in 0..n {
                for (ch, topic) in [(a, 0u64), (b, 1)] {
                    let header = mcap::records::MessageHeader {
                        channel_id: ch,
                        sequence: k as u32,
                        log_time: 10 * k + topic,
                        publish_time: 10 * k + topic,
                    };
                    w.write_to_known_channel(&header, &[0, 1, 0, 0, 1, 0, 0, 0, 0, 0, 0, 0])
                        .unwrap();
                }
            }
            w.finish().unwrap();
        }
        out.into_inner()
    }

    struct TempFile(std::path::PathBuf);

    impl TempFile {
        fn new(name: &str, bytes: &[u8]) -> Self {
            let p = std::env::temp_dir()
                .join(format!("falltool-mcap-{}-{name}.mcap", std::process::id()));
            std::fs::write(&p, bytes).unwrap();
            Self(p)
        }
    }

    impl Drop for TempFile {
        fn drop(&mut self) {
            let _ = std::fs::remove_file(&self.0);
        }
    }

    fn expected(n: u64) -> Vec<(String, u64)> {
        (0..n)
            .flat_map(|k| [("/a".to_string(), 10 * k), ("/b".to_string(), 10 * k + 1)])
            .collect()
    }

    #[test]
    fn channels_repeated_in_the_summary_without_schemas_are_linked_from_the_data() {
        let bytes = write_mcap(
            mcap::WriteOptions::new()
                .repeat_channels(true)
                .repeat_schemas(false),
            3,
        );
        let f = TempFile::new("rch", &bytes);
        let topics = topics(&f.0).unwrap();
        let names: Vec<_> = topics.iter().map(|t| t.name.as_str()).collect();
        assert_eq!(names, ["/a", "/b"]);
        assert_eq!(topics[0].type_name, "std_msgs/msg/String");
        assert_eq!(topics[0].definition.as_deref(), Some("string data"));
    }

    #[test]
    fn every_cut_of_a_recording_yields_a_prefix_of_its_messages() {
        for chunked in [false, true] {
            let bytes = write_mcap(mcap::WriteOptions::new().use_chunks(chunked), 4);
            let whole = TempFile::new("whole", &bytes);
            let all = listing(&whole.0).unwrap();
            assert_eq!(all.messages, expected(4));
            assert_eq!(all.unreadable_tail_bytes, None);
            for cut in 0..bytes.len() - 1 {
                let f = TempFile::new("cut", &bytes[..cut]);
                let l = listing(&f.0).unwrap_or_else(|e| panic!("cut at {cut}: {e}"));
                assert_eq!(
                    l.messages[..],
                    all.messages[..l.messages.len()],
                    "cut at {cut}"
                );
                let lost = l.unreadable_tail_bytes.expect("a cut file is cut short");
                assert!(lost <= cut as u64, "cut at {cut}: {lost} bytes lost");
            }
        }
    }

    #[test]
    fn a_flipped_byte_in_an_unchunked_message_fails_the_data_section_crc() {
        let mut bytes = write_mcap(mcap::WriteOptions::new().use_chunks(false), 2);
        let first_message = locate_opcode(&bytes, 0x05);
        bytes[first_message + 9 + 20] ^= 0x10;
        let f = TempFile::new("crc", &bytes);
        let e = listing(&f.0).unwrap_err().to_string();
        assert!(e.contains("Data section CRC failed"), "{e}");
        assert!(e.contains(&f.0.display().to_string()), "{e}");
    }

    /// Found by fuzzing (fuzz/regressions/mcap_stream): the crate's reader underflowed on a
    /// record longer than its uncompressed chunk.
    #[test]
    fn a_record_longer_than_its_uncompressed_chunk_is_an_error() {
        let mut bytes = write_mcap(mcap::WriteOptions::new().compression(None), 3);
        let chunk = locate_opcode(&bytes, 0x06);
        // The chunk's first inner record (schema) follows the 41-byte header and the empty
        // compression name and records length: make its length reach past the chunk.
        let inner = chunk + 9 + 32 + 8;
        assert_eq!(bytes[inner], 0x03, "the chunk starts with its schema");
        bytes[inner + 1..inner + 9].copy_from_slice(&100_000u64.to_le_bytes());
        let f = TempFile::new("inner", &bytes);
        let e = listing(&f.0).unwrap_err().to_string();
        assert!(
            e.contains(&format!("chunk 0 (record 1) at byte {chunk}")),
            "{e}"
        );
        assert!(
            e.contains(&format!("its record at byte {inner} (100000 bytes)")),
            "{e}"
        );
    }

    /// The reproducer for upstream (RELIABILITY.md): 91 bytes, an uncompressed chunk holding
    /// 9 bytes whose one record claims 10. `mcap` 0.26's own linear reader, given the file
    /// directly, panics on the subtraction where overflow checks are on (and wraps where they
    /// are off); falltool's check turns it into an error naming the chunk. When this test
    /// fails because the crate no longer panics, the check can go.
    #[test]
    fn the_upstream_reproducer_panics_the_crate_and_is_an_error_here() {
        let bytes = std::fs::read(
            Path::new(env!("CARGO_MANIFEST_DIR"))
                .join("fuzz/regressions/mcap_stream/upstream-minimal.mcap"),
        )
        .unwrap();
        assert_eq!(bytes.len(), 91);
        let crate_alone = std::panic::catch_unwind(|| {
            let mut reader = mcap::sans_io::LinearReader::new();
            let mut fed = 0;
            let mut records = 0;
            while let Some(event) = reader.next_event() {
                match event {
                    Ok(mcap::sans_io::LinearReadEvent::ReadRequest(n)) => {
                        let n = n.min(bytes.len() - fed);
                        reader.insert(n).copy_from_slice(&bytes[fed..fed + n]);
                        reader.notify_read(n);
                        fed += n;
                    }
                    Ok(mcap::sans_io::LinearReadEvent::Record { .. }) => records += 1,
                    Err(_) => break,
                }
            }
            records
        });
        if cfg!(debug_assertions) {
            assert!(
                crate_alone.is_err(),
                "mcap no longer underflows: {crate_alone:?}"
            );
        }
        let f = TempFile::new("upstream", &bytes);
        let e = listing(&f.0).unwrap_err().to_string();
        assert!(e.contains("chunk 0 (record 1) at byte 25"), "{e}");
        assert!(e.contains("its record at byte 74 (1 bytes)"), "{e}");
    }

    #[test]
    fn a_damaged_length_in_a_complete_file_names_the_record() {
        let mut bytes = write_mcap(mcap::WriteOptions::new(), 2);
        let chunk = locate_opcode(&bytes, 0x06);
        bytes[chunk + 1 + 5] = 0x40;
        let f = TempFile::new("len", &bytes);
        let e = listing(&f.0).unwrap_err().to_string();
        assert!(
            e.contains(&format!("chunk 0 (record 3) at byte {chunk}"))
                || e.contains(&format!("at byte {chunk}")),
            "{e}"
        );
        assert!(e.contains("runs past the end of the file"), "{e}");
        assert!(record_length_limit(1000) == 64 << 20);
        assert!(record_length_limit(u64::MAX) == 1 << 31);
    }

    #[test]
    fn a_chunk_never_closed_keeps_the_messages_before_it() {
        // What the mcap writer leaves when the recorder dies inside a chunk: the chunk's
        // placeholder length (all ones) is never patched and the file simply ends.
        let bytes = write_mcap(
            mcap::WriteOptions::new()
                .compression(None)
                .chunk_size(Some(64)),
            6,
        );
        let mut chunks = Vec::new();
        let mut pos = 8;
        while pos + 9 <= bytes.len() {
            let len = u64::from_le_bytes(bytes[pos + 1..pos + 9].try_into().unwrap());
            if bytes[pos] == 0x06 {
                chunks.push(pos);
            }
            pos += 9 + len as usize;
        }
        assert!(chunks.len() >= 2, "{chunks:?}");
        let last = *chunks.last().unwrap();
        let mut cut = bytes[..last + 60].to_vec();
        cut[last + 1..last + 9].copy_from_slice(&[0xff; 8]);
        let f = TempFile::new("unclosed", &cut);
        let whole = TempFile::new("unclosed-whole", &bytes);
        let before = {
            let l = listing(&whole.0).unwrap().messages;
            let t = TempFile::new("unclosed-prefix", &bytes[..last]);
            let p = listing(&t.0).unwrap().messages;
            assert_eq!(p[..], l[..p.len()]);
            p
        };
        let l = listing(&f.0).unwrap();
        assert_eq!(l.messages, before);
        assert_eq!(l.unreadable_tail_bytes, Some(60));
    }

    fn locate_opcode(bytes: &[u8], opcode: u8) -> usize {
        let mut pos = 8;
        while bytes[pos] != opcode {
            let len = u64::from_le_bytes(bytes[pos + 1..pos + 9].try_into().unwrap());
            pos += 9 + len as usize;
        }
        pos
    }
}
