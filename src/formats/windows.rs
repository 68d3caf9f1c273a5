//! windows.parquet, the contract between sisfall-prep (writer) and fl-sim (reader): one row
//! per kept window with its provenance, label, split and the window itself (time-major,
//! `window × 6` f32). Both sides go through this module, so one set of rules decides what a
//! valid file is, and every error names the file and the column or row at fault.

use std::path::{Path, PathBuf};

use polars::io::parquet::write::{ParquetCompression, StatisticsOptions, get_encodings};
use polars::prelude::{
    ArrayChunked, Column, CompatLevel, DataFrame, DataType, Float32Chunked, IntoColumn, IntoSeries,
    ParquetReader, ParquetWriter, SchemaExt, SerReader,
};
use polars_parquet::parquet::CowBuffer;
use polars_parquet::parquet::page::{DataPage, DataPageHeader, DataPageHeaderV1};
use polars_parquet::parquet::schema::Repetition;
use polars_parquet::parquet::schema::types::PrimitiveType as ParquetPrimitiveType;
use polars_parquet::parquet::statistics::PrimitiveStatistics;
use polars_parquet::read::ParquetError;
use polars_parquet::write::{
    CompressedPage, Compressor, Descriptor, Encoding, Page, ParquetPhysicalType, ParquetType,
    Version, WriteOptions, array_to_columns,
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
    #[error("cannot assemble the windows table")]
    Assemble(#[source] polars::error::PolarsError),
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
    let window_col = {
        let flat = Float32Chunked::from_vec("window".into(), values);
        let chunks = flat.rechunk().chunks().clone();
        ArrayChunked::from_aligned_values("window".into(), &DataType::Float32, width, chunks, rows)
            .into_series()
    };
    let split: Vec<&str> = columns.split.iter().map(|s| s.as_str()).collect();
    let df = DataFrame::new(
        rows,
        vec![
            Column::new("subject".into(), columns.subject),
            Column::new("age_group".into(), columns.age_group),
            Column::new("activity".into(), columns.activity),
            Column::new("description".into(), columns.description),
            Column::new("trial".into(), columns.trial),
            Column::new("start_row".into(), columns.start_row),
            Column::new("label".into(), columns.label),
            Column::new("split".into(), split),
            window_col.into_column(),
        ],
    )
    .map_err(WindowsError::Assemble)?;
    let file = std::fs::File::create(path).map_err(|source| WindowsError::Create {
        path: path.to_path_buf(),
        source,
    })?;
    write_parquet(&df, std::io::BufWriter::new(file)).map_err(|source| WindowsError::Write {
        path: path.to_path_buf(),
        source,
    })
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
    let p = || path.to_path_buf();
    let file =
        std::fs::File::open(path).map_err(|source| WindowsError::Open { path: p(), source })?;
    let df = ParquetReader::new(file)
        .finish()
        .map_err(|e| WindowsError::NotParquet {
            path: p(),
            message: e.to_string(),
        })?;
    let col = |name: &str| {
        df.column(name).map_err(|_| WindowsError::MissingColumn {
            path: p(),
            column: name.to_string(),
        })
    };
    let wrong_type = |name: &str, c: &Column, expected| WindowsError::ColumnType {
        path: p(),
        column: name.to_string(),
        found: c.dtype().to_string(),
        expected,
    };
    let null = |name: &str, row| WindowsError::Null {
        path: p(),
        column: name.to_string(),
        row,
    };
    let strings = |name: &str| -> Result<Vec<String>, WindowsError> {
        let c = col(name)?;
        let s = c.str().map_err(|_| wrong_type(name, c, "strings"))?;
        s.iter()
            .enumerate()
            .map(|(i, v)| v.map(str::to_string).ok_or_else(|| null(name, i)))
            .collect()
    };
    let ints = |name: &str| -> Result<Vec<i64>, WindowsError> {
        let c = col(name)?;
        let cast = c
            .cast(&DataType::Int64)
            .map_err(|_| wrong_type(name, c, "integers"))?;
        let ca = cast.i64().map_err(|e| WindowsError::Column {
            path: p(),
            column: name.to_string(),
            message: e.to_string(),
        })?;
        ca.iter()
            .enumerate()
            .map(|(i, v)| v.ok_or_else(|| null(name, i)))
            .collect()
    };
    let subject = strings("subject")?;
    let age_group = strings("age_group")?;
    let activity = strings("activity")?;
    let description = strings("description")?;
    let trial = strings("trial")?;
    let split = strings("split")?;
    let start_row = ints("start_row")?;
    let label = ints("label")?;
    let wcol = col("window")?;
    let arr = wcol
        .array()
        .map_err(|_| wrong_type("window", wcol, "FixedSizeList<f32>"))?;
    let width = arr.width();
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
    if arr.null_count() > 0 {
        return Err(WindowsError::NullWindows { path: p() });
    }
    let inner = arr
        .get_inner()
        .cast(&DataType::Float32)
        .map_err(|_| WindowsError::NotFloats { path: p() })?;
    let values: Vec<f32> = inner
        .f32()
        .map_err(|e| WindowsError::Column {
            path: p(),
            column: "window".into(),
            message: e.to_string(),
        })?
        .iter()
        .enumerate()
        .map(|(k, v)| {
            v.filter(|x| x.is_finite()).ok_or(WindowsError::NonFinite {
                path: p(),
                row: k / width,
            })
        })
        .collect::<Result<_, _>>()?;
    let mut meta = Vec::with_capacity(subject.len());
    for i in 0..subject.len() {
        let split = Split::parse(&split[i]).ok_or_else(|| WindowsError::BadSplit {
            path: p(),
            row: i,
            value: split[i].clone(),
        })?;
        let label = rules::label(label[i]).ok_or(WindowsError::BadLabel {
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
            subject: subject[i].clone(),
            age_group: age_group[i].clone(),
            activity: activity[i].clone(),
            trial: trial[i].clone(),
            start_row: start,
            label,
            split,
        });
    }
    Ok(WindowsFile {
        set: WindowSet {
            window,
            channels: CHANNELS,
            meta,
            values,
        },
        described: description.iter().filter(|d| !d.is_empty()).count(),
    })
}

/// Rows per row group of windows.parquet: 16 Ki windows of 40 × 6 f32 are 15 MiB, so the full
/// dataset has 7 row groups, encoded and compressed in parallel.
const ROW_GROUP_ROWS: usize = 16 * 1024;

/// windows.parquet's compression: LZ4 (the Parquet `LZ4_RAW` codec, read by pyarrow, pandas,
/// polars, DuckDB and Spark). The overlapping windows repeat each sample 4 times 720 bytes
/// apart, which LZ4 finds as well as zstd does, several times faster.
const PARQUET_COMPRESSION: ParquetCompression = ParquetCompression::Lz4Raw;

/// Writes `df` as Parquet with polars' encoder, one row group of [`ROW_GROUP_ROWS`] per rayon
/// task (polars' own `ParquetWriter::finish` encodes and compresses the pages of a file on one
/// thread); the row groups are then written in order. The pages of the `window` column are
/// built by [`fixed_size_list_pages`]; the schema is polars', so readers see the same
/// FixedSizeList column.
fn write_parquet(df: &DataFrame, sink: impl std::io::Write) -> Result<(), BoxError> {
    let compression = PARQUET_COMPRESSION;
    let statistics = StatisticsOptions::default();
    let mut writer = ParquetWriter::new(sink)
        .with_compression(compression)
        .with_statistics(statistics)
        .batched(df.schema())?;
    let options = WriteOptions {
        statistics,
        version: Version::V1,
        compression: compression.into(),
        data_page_size: None,
    };
    let encodings = get_encodings(&df.schema().to_arrow(CompatLevel::newest()));
    let fields = writer.parquet_schema().fields().to_vec();
    let windows = window_column(df, &fields);
    let groups: Vec<(usize, usize)> = (0..df.height())
        .step_by(ROW_GROUP_ROWS)
        .map(|start| (start, ROW_GROUP_ROWS.min(df.height() - start)))
        .collect();
    let encoded = groups
        .par_iter()
        .map(
            |&(start, len)| -> Result<(usize, Vec<Vec<CompressedPage>>), BoxError> {
                let chunk = df.slice(start as i64, len);
                let mut columns = Vec::with_capacity(fields.len());
                for batch in chunk.iter_chunks(CompatLevel::newest(), false) {
                    for (i, ((array, parquet_type), encoding)) in batch
                        .columns()
                        .iter()
                        .zip(&fields)
                        .zip(encodings.iter())
                        .enumerate()
                    {
                        let pages: Vec<Result<Page, ParquetError>> = match &windows {
                            Some(w) if w.index == i => w.pages(start, len)?,
                            _ => array_to_columns(array, parquet_type.clone(), options, encoding)?
                                .into_iter()
                                .flatten()
                                .map(|page| {
                                    page.map_err(|e| {
                                        ParquetError::FeatureNotSupported(e.to_string())
                                    })
                                })
                                .collect(),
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
                }
                Ok((len, columns))
            },
        )
        .collect::<Result<Vec<_>, BoxError>>()?;
    for (rows, columns) in &encoded {
        writer.write_row_group(*rows as u64, columns)?;
    }
    writer.finish()?;
    Ok(())
}

/// The `window` column when it is a FixedSizeList of f32 in one chunk under the Parquet schema
/// polars gives it (a list group over one float leaf: one repetition level).
struct WindowColumn {
    index: usize,
    width: usize,
    /// The list's values (all windows, row-major), sharing the DataFrame's buffer.
    values: polars::prelude::Series,
    leaf: ParquetPrimitiveType,
    max_def_level: i16,
}

fn window_column(df: &DataFrame, fields: &[ParquetType]) -> Option<WindowColumn> {
    let index = df.get_column_index("window")?;
    let column = df.column("window").ok()?;
    let width = match column.dtype() {
        DataType::Array(inner, width) if **inner == DataType::Float32 => *width,
        _ => return None,
    };
    let values = column.array().ok()?.get_inner();
    values.f32().ok()?.cont_slice().ok()?;
    if column.null_count() != 0 || values.null_count() != 0 {
        return None;
    }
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
    (rep == 1 && leaf.physical_type == ParquetPhysicalType::Float).then_some(WindowColumn {
        index,
        width,
        values,
        leaf,
        max_def_level: def,
    })
}

impl WindowColumn {
    /// The data pages of rows `start..start + rows`.
    fn pages(
        &self,
        start: usize,
        rows: usize,
    ) -> Result<Vec<Result<Page, ParquetError>>, BoxError> {
        let values = self.values.f32()?.cont_slice()?;
        let values = &values[start * self.width..(start + rows) * self.width];
        Ok(fixed_size_list_pages(
            values,
            self.width,
            &self.leaf,
            self.max_def_level,
        ))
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
    use polars::prelude::{NamedFrom, Series};

    fn windows_frame(rows: usize, width: usize) -> DataFrame {
        let values: Vec<f32> = (0..rows * width)
            .map(|i| ((i * 7919) % 1000) as f32 / 500.0 - 1.0)
            .collect();
        let flat = Float32Chunked::from_vec("window".into(), values);
        let window = ArrayChunked::from_aligned_values(
            "window".into(),
            &DataType::Float32,
            width,
            flat.chunks().clone(),
            rows,
        )
        .into_series();
        let subject: Vec<String> = (0..rows).map(|i| format!("SA{:02}", i % 23 + 1)).collect();
        let start: Vec<u32> = (0..rows as u32).map(|i| i * 10).collect();
        DataFrame::new(
            rows,
            vec![
                Series::new("subject".into(), subject).into_column(),
                Series::new("start_row".into(), start).into_column(),
                window.into_column(),
            ],
        )
        .unwrap()
    }

    /// Several row groups, a partial last one, and windows of one value or of many pages:
    /// polars reads back exactly the frame written.
    #[test]
    fn parallel_parquet_round_trips_through_polars() {
        for (rows, width) in [
            (2 * ROW_GROUP_ROWS + 123, 12),
            (5000, 1),
            (700, 2400),
            (1, 240),
        ] {
            let df = windows_frame(rows, width);
            let mut bytes = Vec::new();
            write_parquet(&df, &mut bytes).unwrap();
            let back = ParquetReader::new(std::io::Cursor::new(bytes))
                .finish()
                .unwrap();
            assert_eq!(back.height(), rows);
            assert!(back.equals(&df), "{rows} rows of {width}");
            assert_eq!(
                back.column("window").unwrap().dtype(),
                df.column("window").unwrap().dtype()
            );
        }
    }

    /// A window column with nulls is left to polars' own encoder.
    #[test]
    fn window_column_with_nulls_takes_polars_encoder() {
        let df = windows_frame(10, 4);
        let mut masked = df
            .column("window")
            .unwrap()
            .as_materialized_series()
            .clone();
        let mask: polars::prelude::BooleanChunked = (0..10).map(|i| Some(i % 3 != 0)).collect();
        masked = masked
            .zip_with(
                &mask,
                &Series::full_null("window".into(), 10, masked.dtype()),
            )
            .unwrap();
        let df = DataFrame::new(10, vec![masked.into_column()]).unwrap();
        let fields = ParquetWriter::new(Vec::new())
            .batched(df.schema())
            .unwrap()
            .parquet_schema()
            .fields()
            .to_vec();
        assert!(window_column(&df, &fields).is_none());
        let mut bytes = Vec::new();
        write_parquet(&df, &mut bytes).unwrap();
        let back = ParquetReader::new(std::io::Cursor::new(bytes))
            .finish()
            .unwrap();
        assert!(back.equals_missing(&df));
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
        let df = windows_frame(3, 12);
        let mut bytes = Vec::new();
        write_parquet(&df, &mut bytes).unwrap();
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
