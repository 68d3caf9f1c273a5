//! windows.parquet, the contract between sisfall-prep (writer) and fl-sim (reader): one row
//! per kept window with its provenance, label, split and the window itself (time-major,
//! `window × 6` f32). Both sides go through this module, so one set of rules decides what a
//! valid file is, and every error names the file and the column or row at fault.

use std::io::Cursor;
use std::path::{Path, PathBuf};

use polars_arrow::array::{Array, FixedSizeListArray, PrimitiveArray, Utf8ViewArray};
use polars_arrow::datatypes::{ArrowDataType, ArrowSchema, Field};
use polars_buffer::Buffer;
use polars_compute::cast::{CastOptionsImpl, cast};
use polars_parquet::parquet::CowBuffer;
use polars_parquet::parquet::page::{DataPage, DataPageHeader, DataPageHeaderV1};
use polars_parquet::parquet::read::deserialize_metadata;
use polars_parquet::parquet::schema::Repetition;
use polars_parquet::parquet::schema::types::PrimitiveType as ParquetPrimitiveType;
use polars_parquet::parquet::statistics::PrimitiveStatistics;
use polars_parquet::read::{
    BasicDecompressor, FileMetadata, PageReader, ParquetError, column_iter_to_arrays, infer_schema,
};
use polars_parquet::write::{
    CompressedPage, CompressionOptions, Compressor, Descriptor, DynIter, DynStreamingIterator,
    Encoding, FileWriter, Page, ParquetPhysicalType, ParquetType, StatisticsOptions, Version,
    WriteOptions, array_to_columns, fallible_streaming_iterator, get_dtype_encoding,
};
use rayon::prelude::*;

use crate::fl::{WindowMeta, WindowSet};
use crate::imu::Split;

/// Values per time step: acc x y z, gyro x y z.
pub const CHANNELS: usize = 6;

type BoxError = Box<dyn std::error::Error + Send + Sync>;

/// What is wrong with a windows.parquet file (or why it could not be written).
#[derive(Debug, thiserror::Error)]
pub enum WindowsError {
    #[error("cannot open {}", path.display())]
    Open {
        path: PathBuf,
        source: std::io::Error,
    },
    #[error("{} is not a readable Parquet file: {message}", path.display())]
    NotParquet { path: PathBuf, message: String },
    #[error("{}: missing column {column:?}", path.display())]
    MissingColumn { path: PathBuf, column: String },
    #[error("{}: column {column:?} is {found}, expected {expected}", path.display())]
    ColumnType {
        path: PathBuf,
        column: String,
        found: String,
        expected: &'static str,
    },
    #[error("{}: column {column:?}: {message}", path.display())]
    Column {
        path: PathBuf,
        column: String,
        message: String,
    },
    #[error("{}: column {column:?} is null in row {row}", path.display())]
    Null {
        path: PathBuf,
        column: String,
        row: usize,
    },
    #[error(
        "{}: column \"window\" has {width} values per row, not a multiple of 6 channels",
        path.display()
    )]
    WindowWidth { path: PathBuf, width: usize },
    #[error(
        "{}: column \"window\" holds windows of {window} rows, but the prep manifest declares {declared}",
        path.display()
    )]
    DeclaredWindow {
        path: PathBuf,
        window: usize,
        declared: usize,
    },
    #[error("{}: column \"window\" has null rows", path.display())]
    NullWindows { path: PathBuf },
    #[error("{}: column \"window\" does not hold floats", path.display())]
    NotFloats { path: PathBuf },
    #[error("{}: column \"window\" row {row}: null or non-finite value", path.display())]
    NonFinite { path: PathBuf, row: usize },
    #[error("{}: row {row}: split {value:?} is not labeled, d_train or d_test", path.display())]
    BadSplit {
        path: PathBuf,
        row: usize,
        value: String,
    },
    #[error("{}: row {row}: label {value} is not 0 (ADL) or 1 (fall)", path.display())]
    BadLabel {
        path: PathBuf,
        row: usize,
        value: i64,
    },
    #[error("{}: row {row}: start_row {value} out of range", path.display())]
    StartRow {
        path: PathBuf,
        row: usize,
        value: i64,
        source: std::num::TryFromIntError,
    },
    #[error("{}: column {column:?} has {got} rows, the table {rows}", path.display())]
    Ragged {
        path: PathBuf,
        column: &'static str,
        got: usize,
        rows: usize,
    },
    #[error("cannot create {}", path.display())]
    Create {
        path: PathBuf,
        source: std::io::Error,
    },
    #[error("cannot write {}", path.display())]
    Write { path: PathBuf, source: BoxError },
}

/// The rows a file must satisfy, checked the same way when writing and when reading.
mod rules {
    /// Window length in rows for `width` values per row, when `width` is whole time steps.
    pub fn window_rows(width: usize) -> Option<usize> {
        (width != 0 && width.is_multiple_of(super::CHANNELS)).then_some(width / super::CHANNELS)
    }

    /// 1 fall, 0 ADL.
    pub fn label(value: i64) -> Option<u8> {
        match value {
            0 => Some(0),
            1 => Some(1),
            _ => None,
        }
    }
}

/// windows.parquet's columns besides `window`, one entry per window, in file order.
#[derive(Debug, Default, Clone)]
pub struct WindowColumns<'a> {
    pub subject: Vec<&'a str>,
    pub age_group: Vec<&'a str>,
    pub activity: Vec<&'a str>,
    /// The activity's description from the paper's table.
    pub description: Vec<&'a str>,
    pub trial: Vec<&'a str>,
    /// Row of the resampled trial the window starts at.
    pub start_row: Vec<u32>,
    /// 1 fall, 0 ADL.
    pub label: Vec<u8>,
    pub split: Vec<Split>,
}

impl WindowColumns<'_> {
    pub fn with_capacity(n: usize) -> Self {
        Self {
            subject: Vec::with_capacity(n),
            age_group: Vec::with_capacity(n),
            activity: Vec::with_capacity(n),
            description: Vec::with_capacity(n),
            trial: Vec::with_capacity(n),
            start_row: Vec::with_capacity(n),
            label: Vec::with_capacity(n),
            split: Vec::with_capacity(n),
        }
    }

    pub fn len(&self) -> usize {
        self.subject.len()
    }

    pub fn is_empty(&self) -> bool {
        self.subject.is_empty()
    }
}

/// Writes windows.parquet at `path`: `columns`, then `values` (`width` f32 per window,
/// time-major × channel) as a FixedSizeList<f32> column `window`.
pub fn write(
    path: &Path,
    columns: WindowColumns<'_>,
    width: usize,
    values: Vec<f32>,
) -> Result<(), WindowsError> {
    let rows = columns.len();
    if rules::window_rows(width).is_none() {
        return Err(WindowsError::WindowWidth {
            path: path.to_path_buf(),
            width,
        });
    }
    let lengths = [
        ("age_group", columns.age_group.len()),
        ("activity", columns.activity.len()),
        ("description", columns.description.len()),
        ("trial", columns.trial.len()),
        ("start_row", columns.start_row.len()),
        ("label", columns.label.len()),
        ("split", columns.split.len()),
        // Whole windows only: a partial one counts as a row too many.
        ("window", values.len().div_ceil(width)),
    ];
    if let Some(&(column, got)) = lengths.iter().find(|&&(_, got)| got != rows) {
        return Err(WindowsError::Ragged {
            path: path.to_path_buf(),
            column,
            got,
            rows,
        });
    }
    if let Some(row) = columns
        .label
        .iter()
        .position(|&l| rules::label(l.into()).is_none())
    {
        return Err(WindowsError::BadLabel {
            path: path.to_path_buf(),
            row,
            value: columns.label[row].into(),
        });
    }
    let split: Vec<&str> = columns.split.iter().map(|s| s.as_str()).collect();
    let table = Table::new(vec![
        ("subject", strings(&columns.subject)),
        ("age_group", strings(&columns.age_group)),
        ("activity", strings(&columns.activity)),
        ("description", strings(&columns.description)),
        ("trial", strings(&columns.trial)),
        (
            "start_row",
            PrimitiveArray::from_vec(columns.start_row).boxed(),
        ),
        ("label", PrimitiveArray::from_vec(columns.label).boxed()),
        ("split", strings(&split)),
        ("window", f32_lists(values, width, rows)),
    ]);
    let file = std::fs::File::create(path).map_err(|source| WindowsError::Create {
        path: path.to_path_buf(),
        source,
    })?;
    write_parquet(&table, std::io::BufWriter::new(file)).map_err(|source| WindowsError::Write {
        path: path.to_path_buf(),
        source,
    })
}

/// Columns of equal length under the Arrow schema polars gives a DataFrame of them (every
/// field nullable), so the file's embedded Arrow schema is the one polars wrote.
struct Table {
    schema: ArrowSchema,
    columns: Vec<Box<dyn Array>>,
    rows: usize,
}

impl Table {
    fn new(columns: Vec<(&str, Box<dyn Array>)>) -> Self {
        let rows = columns.first().map_or(0, |(_, c)| c.len());
        debug_assert!(columns.iter().all(|(_, c)| c.len() == rows));
        let schema = columns
            .iter()
            .map(|(name, c)| {
                let field = Field::new((*name).into(), c.dtype().clone(), true);
                (field.name.clone(), field)
            })
            .collect();
        let columns = columns.into_iter().map(|(_, c)| c).collect();
        Self {
            schema,
            columns,
            rows,
        }
    }
}

/// A string column as polars stores it (Arrow string views).
fn strings(values: &[&str]) -> Box<dyn Array> {
    Utf8ViewArray::from_slice_values(values).boxed()
}

/// `rows` lists of `width` f32 (polars' `Array(Float32, width)`: items named "item", nullable).
fn f32_lists(values: Vec<f32>, width: usize, rows: usize) -> Box<dyn Array> {
    let item = Field::new("item".into(), ArrowDataType::Float32, true);
    FixedSizeListArray::new(
        ArrowDataType::FixedSizeList(Box::new(item), width),
        rows,
        PrimitiveArray::from_vec(values).boxed(),
        None,
    )
    .boxed()
}

/// A windows.parquet file read back.
#[derive(Debug, Clone)]
pub struct WindowsFile {
    pub set: WindowSet,
    /// Windows whose `description` is not empty.
    pub described: usize,
}

/// Reads windows.parquet; `declared` is the window length the prep manifest names, if any,
/// which the file must match.
pub fn read(path: &Path, declared: Option<usize>) -> Result<WindowsFile, WindowsError> {
    read_selected(path, declared, |meta| (0..meta.len()).collect())
}

/// Reads the metadata of every window of windows.parquet, then the values of the windows
/// `select` picks from it (ascending row numbers), decoding only the row groups that hold them:
/// the returned set holds those windows alone, in that order. An edge node reads its own
/// subject's windows this way, so that it holds (and decodes) a 38th of the file.
pub fn read_selected(
    path: &Path,
    declared: Option<usize>,
    select: impl FnOnce(&[WindowMeta]) -> Vec<usize>,
) -> Result<WindowsFile, WindowsError> {
    let p = || path.to_path_buf();
    let handle =
        std::fs::File::open(path).map_err(|source| WindowsError::Open { path: p(), source })?;
    let file = ParquetFile::open(handle).map_err(|e| WindowsError::NotParquet {
        path: p(),
        message: e.to_string(),
    })?;
    let col = |name: &str| -> Result<(ArrowDataType, Vec<Box<dyn Array>>), WindowsError> {
        let field = file
            .schema
            .get(name)
            .ok_or_else(|| WindowsError::MissingColumn {
                path: p(),
                column: name.to_string(),
            })?;
        let chunks = file.column(field).map_err(|e| WindowsError::Column {
            path: p(),
            column: name.to_string(),
            message: e.to_string(),
        })?;
        Ok((field.dtype.clone(), chunks))
    };
    let wrong_type = |name: &str, dtype: &ArrowDataType, expected| WindowsError::ColumnType {
        path: p(),
        column: name.to_string(),
        found: format!("{dtype:?}"),
        expected,
    };
    let null = |name: &str, row| WindowsError::Null {
        path: p(),
        column: name.to_string(),
        row,
    };
    // The footer's row count sizes the columns, but it is the file's claim: a window takes
    // hundreds of bytes even compressed, so more rows than a 64th of the file's bytes is a lie.
    let row_hint = file.metadata.num_rows.min(file.len / 64);
    // Each column as polars' reader gave it: strings of any Arrow string type, integers cast
    // from any type polars casts (overflow or a failed parse reads as null).
    let strings = |name: &str| -> Result<Vec<String>, WindowsError> {
        let (dtype, chunks) = col(name)?;
        if !matches!(
            dtype,
            ArrowDataType::Utf8 | ArrowDataType::LargeUtf8 | ArrowDataType::Utf8View
        ) {
            return Err(wrong_type(name, &dtype, "strings"));
        }
        let mut out = Vec::with_capacity(row_hint);
        for chunk in &chunks {
            let views = cast(chunk.as_ref(), &ArrowDataType::Utf8View, Default::default())
                .map_err(|_| wrong_type(name, &dtype, "strings"))?;
            let views = downcast::<Utf8ViewArray>(&*views);
            for v in views.iter() {
                let row = out.len();
                out.push(v.ok_or_else(|| null(name, row))?.to_string());
            }
        }
        Ok(out)
    };
    let ints = |name: &str| -> Result<Vec<i64>, WindowsError> {
        let (dtype, chunks) = col(name)?;
        let mut out = Vec::with_capacity(row_hint);
        for chunk in &chunks {
            let cast = cast(chunk.as_ref(), &ArrowDataType::Int64, Default::default())
                .map_err(|_| wrong_type(name, &dtype, "integers"))?;
            for v in downcast::<PrimitiveArray<i64>>(&*cast).iter() {
                let row = out.len();
                out.push(*v.ok_or_else(|| null(name, row))?);
            }
        }
        Ok(out)
    };
    let mut subject = strings("subject")?;
    let mut age_group = strings("age_group")?;
    let mut activity = strings("activity")?;
    let description = strings("description")?;
    let described = description.iter().filter(|d| !d.is_empty()).count();
    let description_rows = description.len();
    drop(description);
    let mut trial = strings("trial")?;
    let split = strings("split")?;
    let start_row = ints("start_row")?;
    let label = ints("label")?;
    let wfield = (file.schema.get("window")).ok_or_else(|| WindowsError::MissingColumn {
        path: p(),
        column: "window".to_string(),
    })?;
    let wtype = wfield.dtype.clone();
    let ArrowDataType::FixedSizeList(_, width) = wtype else {
        return Err(wrong_type("window", &wtype, "FixedSizeList<f32>"));
    };
    let window = rules::window_rows(width).ok_or(WindowsError::WindowWidth { path: p(), width })?;
    if let Some(declared) = declared
        && declared != window
    {
        return Err(WindowsError::DeclaredWindow {
            path: p(),
            window,
            declared,
        });
    }
    if let Some((column, got)) = [
        ("age_group", age_group.len()),
        ("activity", activity.len()),
        ("description", description_rows),
        ("trial", trial.len()),
        ("start_row", start_row.len()),
        ("label", label.len()),
        ("split", split.len()),
    ]
    .into_iter()
    .find(|&(_, got)| got != subject.len())
    {
        return Err(WindowsError::Ragged {
            path: p(),
            column,
            got,
            rows: subject.len(),
        });
    }
    let mut meta = Vec::with_capacity(subject.len());
    for i in 0..subject.len() {
        let split = Split::parse(&split[i]).ok_or_else(|| WindowsError::BadSplit {
            path: p(),
            row: i,
            value: split[i].clone(),
        })?;
        let label = rules::label(label[i]).ok_or_else(|| WindowsError::BadLabel {
            path: p(),
            row: i,
            value: label[i],
        })?;
        let start = u32::try_from(start_row[i]).map_err(|source| WindowsError::StartRow {
            path: p(),
            row: i,
            value: start_row[i],
            source,
        })?;
        meta.push(WindowMeta {
            subject: std::mem::take(&mut subject[i]),
            age_group: std::mem::take(&mut age_group[i]),
            activity: std::mem::take(&mut activity[i]),
            trial: std::mem::take(&mut trial[i]),
            start_row: start,
            label,
            split,
        });
    }
    let rows = select(&meta);
    assert!(
        rows.windows(2).all(|w| w[0] < w[1]),
        "read_selected's rows must ascend"
    );
    // The row groups that hold a selected row, each with the file's row number it starts at.
    let mut groups = Vec::new();
    let mut first_row = 0;
    let mut next = rows.iter().peekable();
    for (g, group) in file.metadata.row_groups.iter().enumerate() {
        let end = first_row + group.num_rows();
        if next.peek().is_some_and(|&&r| r < end) {
            groups.push((g, first_row));
        }
        while next.next_if(|&&r| r < end).is_some() {}
        first_row = end;
    }
    if first_row != meta.len() || next.peek().is_some() {
        return Err(WindowsError::Ragged {
            path: p(),
            column: "window",
            got: first_row,
            rows: meta.len(),
        });
    }
    drop((subject, age_group, activity, trial, split, start_row, label));
    // Every row selected (the full read) keeps the metadata as it is, without a copy.
    let meta = match rows.len() == meta.len() {
        true => meta,
        false => rows.iter().map(|&r| meta[r].clone()).collect(),
    };
    let mut values: Vec<f32> = Vec::with_capacity(rows.len() * width);
    let mut wanted = rows.iter().copied().peekable();
    // As many row groups decoded at once as there are threads to decode them: a decoded
    // group is 15 MiB, of which a node keeps its subject's windows alone.
    let batches = groups.chunks(rayon::current_num_threads().max(1));
    for batch in batches {
        let indices: Vec<usize> = batch.iter().map(|&(g, _)| g).collect();
        let decoded = (file.column_groups(wfield, &indices)).map_err(|e| WindowsError::Column {
            path: p(),
            column: "window".to_string(),
            message: e.to_string(),
        })?;
        for (&(g, start), chunks) in batch.iter().zip(&decoded) {
            let mut row = start;
            for chunk in chunks {
                if chunk.null_count() > 0 {
                    return Err(WindowsError::NullWindows { path: p() });
                }
                let lists = downcast::<FixedSizeListArray>(&**chunk);
                let floats = cast(
                    lists.values().as_ref(),
                    &ArrowDataType::Float32,
                    CastOptionsImpl::default(),
                )
                .map_err(|_| WindowsError::NotFloats { path: p() })?;
                let floats = downcast::<PrimitiveArray<f32>>(&*floats);
                let chunk_rows = floats.len() / width;
                if let Some(validity) = floats.validity().filter(|v| v.unset_bits() > 0) {
                    let first = validity.iter().position(|valid| !valid).unwrap_or(0);
                    return Err(WindowsError::NonFinite {
                        path: p(),
                        row: row + first / width,
                    });
                }
                let floats = floats.values().as_slice();
                while let Some(r) = wanted.next_if(|&r| r < row + chunk_rows) {
                    let window = &floats[(r - row) * width..][..width];
                    if !window.iter().all(|x| x.is_finite()) {
                        return Err(WindowsError::NonFinite { path: p(), row: r });
                    }
                    values.extend_from_slice(window);
                }
                row += chunk_rows;
            }
            let group_end = start + file.metadata.row_groups[g].num_rows();
            if row != group_end {
                return Err(WindowsError::Ragged {
                    path: p(),
                    column: "window",
                    got: row - start,
                    rows: group_end - start,
                });
            }
        }
    }
    Ok(WindowsFile {
        set: WindowSet {
            window,
            channels: CHANNELS,
            meta,
            values,
        },
        described,
    })
}

/// Rows per row group of windows.parquet: 16 Ki windows of 40 × 6 f32 are 15 MiB, so the full
/// dataset has 7 row groups, encoded and compressed in parallel.
const ROW_GROUP_ROWS: usize = 16 * 1024;

/// windows.parquet's compression: LZ4 (the Parquet `LZ4_RAW` codec, read by pyarrow, pandas,
/// polars, DuckDB and Spark). The overlapping windows repeat each sample 4 times 720 bytes
/// apart, which LZ4 finds as well as zstd does, several times faster.
const PARQUET_COMPRESSION: CompressionOptions = CompressionOptions::Lz4Raw;

/// An open Parquet file: its footer, and the Arrow schema polars infers from it. Column chunks
/// are read from disk as they are decoded, so a reader of a few row groups holds those alone.
struct ParquetFile {
    file: std::sync::Mutex<std::fs::File>,
    len: usize,
    metadata: FileMetadata,
    schema: ArrowSchema,
}

/// The most values one page or column chunk may claim, for a file of `file_len` bytes: far
/// above what a real file holds per byte (plain floats take 4 bytes, the run-length encoded
/// label and split columns a few bits per row), and never above sisfall-prep's own cap of 2³¹
/// window values.
fn value_limit(file_len: usize) -> u64 {
    (1u64 << 20)
        .saturating_add((file_len as u64).saturating_mul(1024))
        .min(1 << 31)
}

/// Reads the footer's bytes and parses them with polars-parquet-format's Thrift reader before
/// polars' own decoder gets the same bytes (so the footer is read from disk once).
/// polars-parquet 0.55's footer reader sizes every list from its header (`with_capacity` of
/// up to 2³¹ row groups: a 135 GB allocation that aborts) and skips unknown fields without a
/// byte budget (a hang); the format crate's reader refuses a list longer than the bytes left,
/// so a footer it accepts is one polars' reader can read in bounded time and memory.
fn read_checked_footer(file: &mut std::fs::File, n: usize) -> Result<Vec<u8>, BoxError> {
    use polars_parquet_format::FileMetaData;
    use polars_parquet_format::thrift::protocol::TCompactInputProtocol;
    let (mut head, mut tail) = ([0u8; 4], [0u8; 8]);
    if n >= 12 {
        read_at(file, 0, &mut head)?;
        read_at(file, n - 8, &mut tail)?;
    }
    if n < 12 || &tail[4..] != b"PAR1" || &head != b"PAR1" {
        return Err("not a Parquet file (no PAR1 magic at both ends)".into());
    }
    let footer_len = u32::from_le_bytes(tail[..4].try_into().expect("4 bytes")) as usize;
    let start = n
        .checked_sub(8 + footer_len)
        .filter(|&start| start >= 4)
        .ok_or("the footer length points before the start of the file")?;
    let mut footer = vec![0u8; footer_len];
    read_at(file, start, &mut footer)?;
    // The reader's budget is what it may allocate (8 bytes a list element, a string's length):
    // generous for any real footer, and small enough that a list polars then sizes from the
    // same header stays bounded (a 64 KiB footer cannot ask for more than 2²¹ elements).
    let budget = footer.len().saturating_mul(64).max(16 << 20);
    FileMetaData::read_from_in_protocol(&mut TCompactInputProtocol::new(&footer[..], budget))
        .map_err(|e| format!("the footer is not valid Parquet metadata: {e}"))?;
    Ok(footer)
}

/// Walks the page headers of one column chunk before polars decodes it. polars-parquet sizes
/// its buffers from a page header's value count and uncompressed size before it reads the
/// page, so a header claiming 2⁶¹ values aborts the process on the allocation (fuzzing found
/// it): each page's counts and sizes are checked against the chunk, the file and
/// [`value_limit`] first.
fn check_page_headers(chunk: &[u8], chunk_values: i64, file_len: usize) -> Result<(), BoxError> {
    use polars_parquet_format::thrift::protocol::TCompactInputProtocol;
    use polars_parquet_format::{PageHeader, PageType};
    let limit = value_limit(file_len);
    let chunk_values = u64::try_from(chunk_values).map_err(|_| "a negative value count")?;
    if chunk_values > limit {
        return Err(
            format!("a column chunk claims {chunk_values} values, more than {limit}").into(),
        );
    }
    let mut cursor = Cursor::new(chunk);
    let mut seen: u64 = 0;
    while seen < chunk_values && (cursor.position() as usize) < chunk.len() {
        let remaining = chunk.len() - cursor.position() as usize;
        let header = PageHeader::read_from_in_protocol(&mut TCompactInputProtocol::new(
            &mut cursor,
            remaining,
        ))?;
        let uncompressed = u64::try_from(header.uncompressed_page_size).unwrap_or(u64::MAX);
        let compressed = usize::try_from(header.compressed_page_size).unwrap_or(usize::MAX);
        let after_header = chunk.len() - cursor.position() as usize;
        if compressed > after_header {
            return Err("a page runs past its column chunk".into());
        }
        // LZ4, the codec falltool writes, expands at most 255-fold; zstd on long runs some
        // 30,000-fold.
        let expansion_cap = (compressed as u64)
            .saturating_mul(1 << 16)
            .saturating_add(1 << 20);
        if uncompressed > limit.saturating_mul(8) || uncompressed > expansion_cap {
            return Err(format!("a page claims {uncompressed} uncompressed bytes").into());
        }
        let values = match header.type_ {
            PageType::DATA_PAGE => header.data_page_header.map(|h| h.num_values),
            PageType::DATA_PAGE_V2 => header.data_page_header_v2.map(|h| h.num_values),
            PageType::DICTIONARY_PAGE => header.dictionary_page_header.map(|h| h.num_values),
            _ => Some(0),
        }
        .ok_or("a page header lacks the header of its type")?;
        let values = u64::try_from(values).map_err(|_| "a negative value count")?;
        if values > limit {
            return Err(format!("a page claims {values} values, more than {limit}").into());
        }
        if header.type_ != PageType::DICTIONARY_PAGE {
            seen = seen.saturating_add(values);
            if seen > chunk_values {
                return Err(format!(
                    "the pages hold more values than their column chunk's {chunk_values}"
                )
                .into());
            }
        }
        cursor.set_position(cursor.position() + compressed as u64);
    }
    Ok(())
}

/// polars-parquet's panics on damaged files (see [`crate::io::contain`]) as errors.
fn decoder_panic(message: String) -> BoxError {
    format!("the Parquet decoder failed on damaged data ({message})").into()
}

/// Fills `buf` from `file` at byte `offset`.
fn read_at(file: &mut std::fs::File, offset: usize, buf: &mut [u8]) -> std::io::Result<()> {
    use std::io::{Read, Seek, SeekFrom};
    file.seek(SeekFrom::Start(offset as u64))?;
    file.read_exact(buf)
}

impl ParquetFile {
    fn open(file: std::fs::File) -> Result<Self, BoxError> {
        crate::io::contain::contain(|| Self::open_uncontained(file)).map_err(decoder_panic)?
    }

    fn open_uncontained(mut file: std::fs::File) -> Result<Self, BoxError> {
        let len = usize::try_from(file.metadata()?.len())?;
        let footer = read_checked_footer(&mut file, len)?;
        let metadata = deserialize_metadata(Buffer::from(footer))?;
        let schema = infer_schema(&metadata)?;
        Ok(Self {
            file: std::sync::Mutex::new(file),
            len,
            metadata,
            schema,
        })
    }

    /// Bytes `start..end` of the file, which must lie inside it.
    fn bytes(&self, start: u64, end: u64) -> Result<Buffer<u8>, BoxError> {
        let outside = || -> BoxError { "a column chunk lies outside the file".into() };
        let start = usize::try_from(start).map_err(|_| outside())?;
        let end = usize::try_from(end).map_err(|_| outside())?;
        if start > end || end > self.len {
            return Err(outside());
        }
        let mut buf = vec![0u8; end - start];
        let mut file = self
            .file
            .lock()
            .map_err(|_| "the file's lock is poisoned")?;
        read_at(&mut file, start, &mut buf)?;
        Ok(Buffer::from(buf))
    }

    /// One column, decoded, its Arrow arrays in file order (row groups in parallel).
    fn column(&self, field: &Field) -> Result<Vec<Box<dyn Array>>, BoxError> {
        let all: Vec<usize> = (0..self.metadata.row_groups.len()).collect();
        Ok(self
            .column_groups(field, &all)?
            .into_iter()
            .flatten()
            .collect())
    }

    /// One column of the row groups `groups`, decoded: each group's Arrow arrays.
    fn column_groups(
        &self,
        field: &Field,
        groups: &[usize],
    ) -> Result<Vec<Vec<Box<dyn Array>>>, BoxError> {
        crate::io::contain::contain(|| self.column_uncontained(field, groups))
            .map_err(decoder_panic)?
    }

    fn column_uncontained(
        &self,
        field: &Field,
        groups: &[usize],
    ) -> Result<Vec<Vec<Box<dyn Array>>>, BoxError> {
        groups
            .par_iter()
            .map(|&g| -> Result<Vec<Box<dyn Array>>, BoxError> {
                let group = &self.metadata.row_groups[g];
                let chunks: Vec<_> = group
                    .columns_under_root_iter(&field.name)
                    .ok_or("column missing from a row group")?
                    .collect();
                let mut decompressors = Vec::with_capacity(chunks.len());
                let mut types = Vec::with_capacity(chunks.len());
                for meta in &chunks {
                    let range = meta.byte_range();
                    let bytes = self.bytes(range.start, range.end)?;
                    check_page_headers(&bytes, meta.num_values(), self.len)?;
                    let pages = PageReader::new(Cursor::new(bytes), meta, vec![], usize::MAX);
                    decompressors.push(BasicDecompressor::new(pages, vec![]));
                    types.push(&meta.descriptor().descriptor.primitive_type);
                }
                Ok(column_iter_to_arrays(decompressors, types, field.clone(), None)?.0)
            })
            .collect()
    }
}

/// `array` as the concrete type its cast produced.
fn downcast<T: 'static>(array: &dyn Array) -> &T {
    array
        .as_any()
        .downcast_ref()
        .expect("a cast yields the array type of its target")
}

/// Writes `table` as Parquet with polars' encoder, one row group of [`ROW_GROUP_ROWS`] per
/// rayon task (polars' own `ParquetWriter::finish` encodes and compresses the pages of a file on
/// one thread); the row groups are then written in order. The pages of the `window` column are
/// built by [`fixed_size_list_pages`]. Options, schema and footer are those of polars'
/// `ParquetWriter` with LZ4, so the bytes are the ones polars wrote.
fn write_parquet(table: &Table, sink: impl std::io::Write) -> Result<(), BoxError> {
    let options = WriteOptions {
        statistics: StatisticsOptions::default(),
        version: Version::V1,
        compression: PARQUET_COMPRESSION,
        data_page_size: None,
    };
    let mut writer = FileWriter::try_new(sink, table.schema.clone(), options)?;
    let encodings: Vec<Vec<Encoding>> = table
        .schema
        .iter_values()
        .map(|f| get_dtype_encoding(&f.dtype))
        .collect();
    let fields = writer.parquet_schema().fields().to_vec();
    let windows = window_column(table, &fields);
    let groups: Vec<(usize, usize)> = (0..table.rows)
        .step_by(ROW_GROUP_ROWS)
        .map(|start| (start, ROW_GROUP_ROWS.min(table.rows - start)))
        .collect();
    let encoded = groups
        .par_iter()
        .map(
            |&(start, len)| -> Result<(usize, Vec<Vec<CompressedPage>>), BoxError> {
                let mut columns = Vec::with_capacity(fields.len());
                for (i, ((array, parquet_type), encoding)) in table
                    .columns
                    .iter()
                    .zip(&fields)
                    .zip(&encodings)
                    .enumerate()
                {
                    let pages: Vec<Result<Page, ParquetError>> = match &windows {
                        Some(w) if w.index == i => w.pages(start, len),
                        _ => {
                            let chunk = array.sliced(start, len);
                            array_to_columns(&chunk, parquet_type.clone(), options, encoding)?
                                .into_iter()
                                .flatten()
                                .map(|page| {
                                    page.map_err(|e| {
                                        ParquetError::FeatureNotSupported(e.to_string())
                                    })
                                })
                                .collect()
                        }
                    };
                    columns.push(
                        Compressor::new_from_vec(
                            pages.into_iter(),
                            options.compression,
                            Vec::new(),
                        )
                        .collect::<Result<Vec<_>, _>>()?,
                    );
                }
                Ok((len, columns))
            },
        )
        .collect::<Result<Vec<_>, BoxError>>()?;
    for (rows, columns) in &encoded {
        let group = DynIter::new(columns.iter().map(|pages| {
            Ok(DynStreamingIterator::new(
                fallible_streaming_iterator::convert(pages.iter().map(Ok)),
            ))
        }));
        writer.write(*rows as u64, group)?;
    }
    // No key-value metadata given: the footer carries the Arrow schema, as polars' does.
    writer.end(None)?;
    Ok(())
}

/// The `window` column when it is a FixedSizeList of f32 without nulls under the Parquet schema
/// polars gives it (a list group over one float leaf: one repetition level).
struct WindowColumn {
    index: usize,
    width: usize,
    /// The list's values (all windows, row-major), sharing the table's buffer.
    values: Buffer<f32>,
    leaf: ParquetPrimitiveType,
    max_def_level: i16,
}

fn window_column(table: &Table, fields: &[ParquetType]) -> Option<WindowColumn> {
    let index = table.schema.index_of("window")?;
    let column = table.columns[index]
        .as_any()
        .downcast_ref::<FixedSizeListArray>()?;
    let values = column
        .values()
        .as_any()
        .downcast_ref::<PrimitiveArray<f32>>()?;
    if column.null_count() != 0 || values.null_count() != 0 {
        return None;
    }
    let width = column.size();
    // Levels along the path from the column to its leaf.
    let (mut def, mut rep, mut node) = (0i16, 0i16, fields.get(index)?);
    let leaf = loop {
        match node.get_field_info().repetition {
            Repetition::Optional => def += 1,
            Repetition::Repeated => (def, rep) = (def + 1, rep + 1),
            Repetition::Required => {}
        }
        match node {
            ParquetType::PrimitiveType(leaf) => break leaf.clone(),
            ParquetType::GroupType { fields, .. } if fields.len() == 1 => node = &fields[0],
            ParquetType::GroupType { .. } => return None,
        }
    };
    (rep == 1 && leaf.physical_type == ParquetPhysicalType::Float).then(|| WindowColumn {
        index,
        width,
        values: values.values().clone(),
        leaf,
        max_def_level: def,
    })
}

impl WindowColumn {
    /// The data pages of rows `start..start + rows`.
    fn pages(&self, start: usize, rows: usize) -> Vec<Result<Page, ParquetError>> {
        let values = &self.values[start * self.width..(start + rows) * self.width];
        fixed_size_list_pages(values, self.width, &self.leaf, self.max_def_level)
    }
}

/// Parquet v1 data pages (about 1 MiB of values each) of a column of fixed-size lists of `width`
/// f32 without nulls: repetition levels 0 then `width − 1` times 1 per row and definition levels
/// all at the maximum, both as RLE runs, then the PLAIN values, with min/max/null-count page
/// statistics. The same column polars' encoder writes, without deriving the levels value by
/// value (Dremel), three times over.
fn fixed_size_list_pages(
    values: &[f32],
    width: usize,
    leaf: &ParquetPrimitiveType,
    max_def_level: i16,
) -> Vec<Result<Page, ParquetError>> {
    /// One RLE run of the hybrid encoding: ULEB128(count << 1), then the value in one byte
    /// (levels here fit in one byte's bit width).
    fn run(buf: &mut Vec<u8>, count: usize, value: u8) {
        let mut header = (count as u64) << 1;
        loop {
            let byte = (header & 0x7f) as u8;
            header >>= 7;
            if header == 0 {
                buf.push(byte);
                break;
            }
            buf.push(byte | 0x80);
        }
        buf.push(value);
    }
    /// Levels of a v1 page: a little-endian u32 byte length, then the runs.
    fn levels(buf: &mut Vec<u8>, runs: impl FnOnce(&mut Vec<u8>)) {
        let at = buf.len();
        buf.extend_from_slice(&[0; 4]);
        runs(buf);
        let len = (buf.len() - at - 4) as u32;
        buf[at..at + 4].copy_from_slice(&len.to_le_bytes());
    }
    let width = width.max(1);
    let rows_per_page = ((1 << 20) / (width * 4)).max(1);
    values
        .chunks(rows_per_page * width)
        .map(|page_values| {
            let rows = page_values.len() / width;
            let mut buf = Vec::with_capacity(page_values.len() * 4 + rows * 8 + 32);
            levels(&mut buf, |buf| {
                for _ in 0..rows {
                    run(buf, 1, 0);
                    if width > 1 {
                        run(buf, width - 1, 1);
                    }
                }
            });
            levels(&mut buf, |buf| {
                run(buf, page_values.len(), max_def_level as u8)
            });
            for v in page_values {
                buf.extend_from_slice(&v.to_le_bytes());
            }
            // The page statistics polars writes: min, max and null count of the values.
            let (min, max) = page_values
                .iter()
                .fold((f32::INFINITY, f32::NEG_INFINITY), |(lo, hi), &v| {
                    (lo.min(v), hi.max(v))
                });
            let statistics = PrimitiveStatistics::<f32> {
                primitive_type: leaf.clone(),
                null_count: Some(0),
                distinct_count: None,
                min_value: Some(min),
                max_value: Some(max),
            };
            let header = DataPageHeader::V1(DataPageHeaderV1 {
                num_values: page_values.len() as i32,
                encoding: Encoding::Plain.into(),
                definition_level_encoding: Encoding::Rle.into(),
                repetition_level_encoding: Encoding::Rle.into(),
                statistics: Some(statistics.serialize()),
            });
            let descriptor = Descriptor {
                primitive_type: leaf.clone(),
                max_def_level,
                max_rep_level: 1,
            };
            Ok(Page::Data(DataPage::new(
                header,
                CowBuffer::Owned(buf),
                descriptor,
                rows,
            )))
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use polars::prelude::{
        DataFrame, DataType, ParquetCompression, ParquetReader, ParquetWriter, SerReader,
    };

    fn window_values(rows: usize, width: usize) -> Vec<f32> {
        (0..rows * width)
            .map(|i| ((i * 7919) % 1000) as f32 / 500.0 - 1.0)
            .collect()
    }

    fn windows_table(rows: usize, width: usize) -> Table {
        let subject: Vec<String> = (0..rows).map(|i| format!("SA{:02}", i % 23 + 1)).collect();
        let subject: Vec<&str> = subject.iter().map(String::as_str).collect();
        let start: Vec<u32> = (0..rows as u32).map(|i| i * 10).collect();
        Table::new(vec![
            ("subject", strings(&subject)),
            ("start_row", PrimitiveArray::from_vec(start).boxed()),
            ("window", f32_lists(window_values(rows, width), width, rows)),
        ])
    }

    fn polars_read(bytes: Vec<u8>) -> DataFrame {
        ParquetReader::new(std::io::Cursor::new(bytes))
            .finish()
            .unwrap()
    }

    fn window_of(df: &DataFrame) -> Vec<f32> {
        let arr = df.column("window").unwrap().array().unwrap();
        let inner = arr.get_inner();
        inner.f32().unwrap().into_no_null_iter().collect()
    }

    /// Several row groups, a partial last one, and windows of one value or of many pages:
    /// polars reads back exactly the table written, with its types.
    #[test]
    fn parallel_parquet_round_trips_through_polars() {
        for (rows, width) in [
            (2 * ROW_GROUP_ROWS + 123, 12),
            (5000, 1),
            (700, 2400),
            (1, 240),
        ] {
            let mut bytes = Vec::new();
            write_parquet(&windows_table(rows, width), &mut bytes).unwrap();
            let back = polars_read(bytes);
            assert_eq!(back.height(), rows);
            assert_eq!(
                back.column("window").unwrap().dtype(),
                &DataType::Array(Box::new(DataType::Float32), width)
            );
            assert_eq!(back.column("start_row").unwrap().dtype(), &DataType::UInt32);
            assert_eq!(
                window_of(&back),
                window_values(rows, width),
                "{rows} × {width}"
            );
            let subjects = back.column("subject").unwrap();
            assert_eq!(
                subjects.str().unwrap().get(rows - 1).unwrap(),
                format!("SA{:02}", (rows - 1) % 23 + 1)
            );
        }
    }

    /// Schema, options and footer are polars': without the `window` column (whose pages
    /// [`fixed_size_list_pages`] lays out its own way), one row group is byte for byte what
    /// polars' own `ParquetWriter` with LZ4 writes.
    #[test]
    fn same_bytes_as_polars_writer_for_plain_columns() {
        let rows = 1000;
        let mut table = windows_table(rows, 6);
        let window = table.schema.index_of("window").unwrap();
        table.columns.remove(window);
        table.schema.shift_remove_index(window);
        let mut ours = Vec::new();
        write_parquet(&table, &mut ours).unwrap();
        let mut df = polars_read(ours.clone());
        assert_eq!(df.height(), rows);
        let mut theirs = Vec::new();
        ParquetWriter::new(&mut theirs)
            .with_compression(ParquetCompression::Lz4Raw)
            .finish(&mut df)
            .unwrap();
        assert!(ours == theirs);
    }

    /// A selected read decodes only the row groups that hold the rows asked for, and gives
    /// their values and metadata exactly as the full read does: a damaged row group that holds
    /// none of them does not stop it.
    #[test]
    fn a_selected_read_decodes_only_the_row_groups_it_needs() {
        let (rows, width) = (2 * ROW_GROUP_ROWS + 100, 12);
        let subjects: Vec<String> = (0..rows)
            .map(|i| format!("SA{:02}", i / ROW_GROUP_ROWS + 1))
            .collect();
        let mut columns = WindowColumns::with_capacity(rows);
        for (i, subject) in subjects.iter().enumerate() {
            columns.subject.push(subject);
            columns.age_group.push("adult");
            columns.activity.push("D01");
            columns.description.push("");
            columns.trial.push("D01_SA01_R01");
            columns.start_row.push(i as u32);
            columns.label.push((i % 2) as u8);
            columns.split.push(Split::DTrain);
        }
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("windows.parquet");
        write(&path, columns, width, window_values(rows, width)).unwrap();
        let full = read(&path, None).unwrap().set;
        let wanted = [3, 7, 2 * ROW_GROUP_ROWS + 50];
        let picked = read_selected(&path, None, |meta| {
            assert_eq!(meta.len(), rows);
            wanted.to_vec()
        })
        .unwrap()
        .set;
        assert_eq!(picked.len(), wanted.len());
        for (k, &r) in wanted.iter().enumerate() {
            assert_eq!(picked.meta[k].start_row, full.meta[r].start_row);
            assert_eq!(
                picked.values[k * width..][..width],
                full.values[r * width..][..width]
            );
        }
        // Damage the window column of the middle row group, which holds no wanted row.
        let mut bytes = std::fs::read(&path).unwrap();
        let metadata = polars_parquet::read::read_metadata(&mut Cursor::new(&bytes)).unwrap();
        let chunk = (metadata.row_groups[1].columns_under_root_iter("window"))
            .unwrap()
            .next()
            .unwrap();
        let start = chunk.byte_range().start as usize;
        bytes[start..start + 64].fill(0xff);
        std::fs::write(&path, &bytes).unwrap();
        assert!(read(&path, None).is_err());
        let again = read_selected(&path, None, |_| wanted.to_vec()).unwrap().set;
        assert_eq!(again.values, picked.values);
    }

    /// A window column with nulls is left to polars' generic encoder.
    #[test]
    fn window_column_with_nulls_takes_the_generic_encoder() {
        let (rows, width) = (10, 4);
        let item = Field::new("item".into(), ArrowDataType::Float32, true);
        let validity: polars_arrow::bitmap::Bitmap = (0..rows).map(|i| i % 3 != 0).collect();
        let lists = FixedSizeListArray::new(
            ArrowDataType::FixedSizeList(Box::new(item), width),
            rows,
            PrimitiveArray::from_vec(window_values(rows, width)).boxed(),
            Some(validity),
        );
        let table = Table::new(vec![("window", lists.boxed())]);
        let writer = FileWriter::try_new(
            Vec::new(),
            table.schema.clone(),
            WriteOptions {
                statistics: StatisticsOptions::default(),
                version: Version::V1,
                compression: PARQUET_COMPRESSION,
                data_page_size: None,
            },
        )
        .unwrap();
        let fields = writer.parquet_schema().fields().to_vec();
        assert!(window_column(&table, &fields).is_none());
        let mut bytes = Vec::new();
        write_parquet(&table, &mut bytes).unwrap();
        let back = polars_read(bytes);
        let nulls: Vec<bool> = back
            .column("window")
            .unwrap()
            .is_null()
            .iter()
            .map(|n| n == Some(true))
            .collect();
        assert_eq!(nulls, (0..rows).map(|i| i % 3 == 0).collect::<Vec<_>>());
    }

    fn columns(rows: usize) -> WindowColumns<'static> {
        const SUBJECTS: [&str; 3] = ["SA01", "SE02", "SA03"];
        let mut c = WindowColumns::with_capacity(rows);
        for i in 0..rows {
            c.subject.push(SUBJECTS[i % 3]);
            c.age_group
                .push(if i % 3 == 1 { "elderly" } else { "young" });
            c.activity.push(if i % 2 == 0 { "F01" } else { "D01" });
            c.description.push(if i % 4 == 0 { "" } else { "walking" });
            c.trial.push("R01");
            c.start_row.push(10 * i as u32);
            c.label.push(u8::from(i % 2 == 0));
            c.split.push(Split::ALL[i % 3]);
        }
        c
    }

    #[test]
    fn written_file_reads_back_with_its_metadata() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("windows.parquet");
        let (rows, window) = (7, 3);
        let values: Vec<f32> = (0..rows * window * CHANNELS)
            .map(|v| v as f32 / 10.0)
            .collect();
        write(&path, columns(rows), window * CHANNELS, values.clone()).unwrap();
        let back = read(&path, Some(window)).unwrap();
        assert_eq!(back.set.window, window);
        assert_eq!(back.set.values, values);
        assert_eq!(back.described, 5);
        assert_eq!(back.set.meta[1].subject, "SE02");
        assert_eq!(back.set.meta[1].split, Split::DTrain);
        assert_eq!(back.set.meta[2].label, 1);
        assert_eq!(back.set.meta[3].start_row, 30);
        let err = read(&path, Some(40)).unwrap_err().to_string();
        assert!(
            err.contains("windows.parquet") && err.contains("declares 40"),
            "{err}"
        );
    }

    #[test]
    fn writer_refuses_what_the_reader_would() {
        let path = Path::new("w.parquet");
        let err = write(path, columns(2), 7, vec![0.0; 14]).unwrap_err();
        assert!(
            matches!(err, WindowsError::WindowWidth { width: 7, .. }),
            "{err}"
        );
        let mut bad = columns(2);
        bad.label[1] = 2;
        let err = write(path, bad, 6, vec![0.0; 12]).unwrap_err().to_string();
        assert_eq!(err, "w.parquet: row 1: label 2 is not 0 (ADL) or 1 (fall)");
        let err = write(path, columns(2), 6, vec![0.0; 18])
            .unwrap_err()
            .to_string();
        assert!(err.contains("\"window\" has 3 rows"), "{err}");
        assert!(!path.exists());
    }

    #[test]
    fn reader_names_the_file_and_the_column() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("windows.parquet");
        let mut bytes = Vec::new();
        write_parquet(&windows_table(3, 12), &mut bytes).unwrap();
        std::fs::write(&path, &bytes).unwrap();
        let err = read(&path, None).unwrap_err().to_string();
        assert!(
            err.ends_with("windows.parquet: missing column \"age_group\""),
            "{err}"
        );
        std::fs::write(&path, b"not parquet").unwrap();
        let err = read(&path, None).unwrap_err().to_string();
        assert!(err.contains("is not a readable Parquet file"), "{err}");
    }
}
