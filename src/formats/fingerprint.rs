//! The RSSI fingerprint table (paper, Table "Fingerprinting Dataset Format"): header
//! `Timestamp,X_Pos,Y_Pos,<anchor…>`, one row per RSSI sample, positions in metres in the map
//! frame, RSSI in dBm, `NaN` where an anchor was not heard. bag-to-fingerprint writes it;
//! heatmap and train-localizer read it (or any table with a column map) through one reader,
//! so a missing reading, a glob in `--rssi-cols` and an error location mean the same in both.

use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

pub const TIMESTAMP: &str = "Timestamp";
pub const X_POS: &str = "X_Pos";
pub const Y_POS: &str = "Y_Pos";

/// Time columns recognised without `--time-col` (kept out of the default RSSI columns).
const DEFAULT_TIME_COLUMNS: [&str; 2] = [TIMESTAMP, "ts"];

/// Cell texts that mean "no reading" (compared without case, after trimming): what pandas,
/// numpy and C printf write for a missing float, and an empty cell.
const MISSING_TOKENS: [&str; 6] = ["nan", "-nan", "na", "n/a", "null", "none"];

/// The column-map flags shared by every subcommand that reads a fingerprint table.
#[derive(Debug, Clone, Default, PartialEq, clap::Args, Serialize)]
pub struct FingerprintColumns {
    /// Position column x [m, map frame] (default X_Pos; train-localizer also tries x).
    #[arg(long, value_name = "NAME")]
    pub x_col: Option<String>,

    /// Position column y [m, map frame] (default Y_Pos; train-localizer also tries y).
    #[arg(long, value_name = "NAME")]
    pub y_col: Option<String>,

    /// RSSI (anchor) columns, comma-separated names or globs (* and ?, e.g. rssi_*), in the
    /// order that becomes the anchor -> column map. Default: heatmap, the anchor columns of a
    /// bag-to-fingerprint table; train-localizer, every column but the position, time and
    /// session columns.
    #[arg(long, value_name = "LIST", value_delimiter = ',')]
    pub rssi_cols: Vec<String>,

    /// Treat this RSSI value as "no reading" (e.g. -100 for a table written with --fill -100).
    #[arg(long, value_name = "DBM", allow_negative_numbers = true, value_parser = parse_dbm)]
    pub missing_value: Option<f64>,
}

/// An RSSI value given on the command line (`--missing-value`, `--fill`, …): a finite number
/// of dBm. NaN is refused because it is already what "not heard" means in a table, and NaN
/// compares equal to nothing, so as a marker it would silently mark nothing.
pub fn parse_dbm(text: &str) -> Result<f64, String> {
    match text.trim().parse::<f64>() {
        Ok(v) if v.is_finite() => Ok(v),
        Ok(_) => Err("not a finite dBm value (NaN already means \"not heard\")".into()),
        Err(e) => Err(e.to_string()),
    }
}

/// Each subcommand's manifest `parameters` keep the shape they had before the column flags
/// were shared (so manifests compare equal across the change); use with
/// `#[serde(flatten, serialize_with = ...)]`.
impl FingerprintColumns {
    /// heatmap's: the position columns as resolved against bag-to-fingerprint's names,
    /// `rssi_cols` a list.
    pub fn serialize_resolved<S: serde::Serializer>(c: &Self, s: S) -> Result<S::Ok, S::Error> {
        #[derive(Serialize)]
        struct Resolved<'a> {
            x_col: &'a str,
            y_col: &'a str,
            rssi_cols: &'a [String],
            missing_value: Option<f64>,
        }
        Resolved {
            x_col: c.x_col.as_deref().unwrap_or(X_POS),
            y_col: c.y_col.as_deref().unwrap_or(Y_POS),
            rssi_cols: &c.rssi_cols,
            missing_value: c.missing_value,
        }
        .serialize(s)
    }

    /// train-localizer's: `rssi_cols` one comma-separated string, `missing_value` only when
    /// given.
    pub fn serialize_compact<S: serde::Serializer>(c: &Self, s: S) -> Result<S::Ok, S::Error> {
        #[derive(Serialize)]
        struct Compact<'a> {
            x_col: &'a Option<String>,
            y_col: &'a Option<String>,
            rssi_cols: Option<String>,
            #[serde(skip_serializing_if = "Option::is_none")]
            missing_value: Option<f64>,
        }
        Compact {
            x_col: &c.x_col,
            y_col: &c.y_col,
            rssi_cols: (!c.rssi_cols.is_empty()).then(|| c.rssi_cols.join(",")),
            missing_value: c.missing_value,
        }
        .serialize(s)
    }
}

/// Column names a subcommand falls back on when a flag is not given.
#[derive(Debug, Clone, Copy)]
pub struct ColumnDefaults {
    pub x: &'static [&'static str],
    pub y: &'static [&'static str],
    pub rssi: DefaultRssi,
}

impl ColumnDefaults {
    /// bag-to-fingerprint's layout only: X_Pos, Y_Pos, and the header must start with
    /// `Timestamp,X_Pos,Y_Pos` for the anchors to be the remaining columns.
    pub const BAG_LAYOUT: Self = Self {
        x: &[X_POS],
        y: &[Y_POS],
        rssi: DefaultRssi::BagLayout,
    };
    /// Any table: X_Pos else x, Y_Pos else y, and every other named column is an anchor.
    pub const ANY_TABLE: Self = Self {
        x: &[X_POS, "x"],
        y: &[Y_POS, "y"],
        rssi: DefaultRssi::AllOthers,
    };
}

/// Which columns are anchors when `--rssi-cols` is not given.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum DefaultRssi {
    /// Columns after `Timestamp,<x>,<y>`; any other header is refused.
    BagLayout,
    /// Every named column except the position, time and session columns.
    AllOthers,
}

/// What to do with a row whose position is missing.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Positions {
    /// A missing position is an error naming the line.
    Required,
    /// Rows without a finite position are counted and left out.
    SkipMissing,
    /// The position columns may be absent, and cells empty (predictions against truth).
    Optional,
}

/// Which RSSI columns to read.
#[derive(Debug, Clone, Copy)]
pub enum Anchors<'a> {
    /// From `--rssi-cols` or the defaults.
    FromColumns,
    /// Exactly these names (a saved model's anchors); a name without a column is not heard.
    Named(&'a [String]),
}

/// A read request: the user's column map plus what the subcommand needs.
#[derive(Debug, Clone, Copy)]
pub struct ReadSpec<'a> {
    pub columns: &'a FingerprintColumns,
    pub defaults: ColumnDefaults,
    pub positions: Positions,
    pub anchors: Anchors<'a>,
    /// Session column (`--group-col`), kept as text.
    pub group_col: Option<&'a str>,
    /// Time column (`--time-col`; default Timestamp, else ts).
    pub time_col: Option<&'a str>,
    /// Parse the time column's numbers (for `--group-gap`); it must then exist.
    pub read_times: bool,
}

impl<'a> ReadSpec<'a> {
    pub fn new(columns: &'a FingerprintColumns, defaults: ColumnDefaults) -> Self {
        Self {
            columns,
            defaults,
            positions: Positions::Required,
            anchors: Anchors::FromColumns,
            group_col: None,
            time_col: None,
            read_times: false,
        }
    }
}

/// One data row.
#[derive(Debug, Clone, PartialEq)]
pub struct Row {
    /// Line of the record in the file (1-based, the header is line 1).
    pub line: usize,
    pub position: Option<(f64, f64)>,
    /// One value per anchor, NaN where not heard.
    pub rssi: Vec<f64>,
    pub group: Option<String>,
    pub time: Option<f64>,
}

/// A fingerprint table as read.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct FingerprintTable {
    /// Anchor ids in column order (the anchor -> column map).
    pub anchors: Vec<String>,
    /// Requested anchors without a column ([`Anchors::Named`] only).
    pub absent_anchors: Vec<String>,
    pub rows: Vec<Row>,
    /// Rows left out by [`Positions::SkipMissing`].
    pub rows_without_position: usize,
    /// Whether the position columns exist (always, unless [`Positions::Optional`]).
    pub has_positions: bool,
}

/// Errors of the fingerprint reader; each names the file and, for a cell, line and column.
#[derive(Debug, thiserror::Error)]
pub enum FingerprintError {
    #[error("cannot read {}", path.display())]
    Io {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    #[error("{}: cannot read the CSV header", path.display())]
    Header {
        path: PathBuf,
        #[source]
        source: csv::Error,
    },
    #[error("{}: line 1: column {column:?} appears twice (columns {first} and {second})", path.display())]
    DuplicateColumn {
        path: PathBuf,
        column: String,
        first: usize,
        second: usize,
    },
    #[error("--missing-value {value}: must be a finite dBm value (empty cells are always missing)")]
    MissingValue { value: f64 },
    #[error("{}: line {line}: malformed CSV record", path.display())]
    Record {
        path: PathBuf,
        line: usize,
        #[source]
        source: csv::Error,
    },
    #[error("{}: no column {} ({flag}); columns: {columns}", path.display(), quoted_names(names, " or "))]
    NoColumn {
        path: PathBuf,
        names: Vec<String>,
        flag: &'static str,
        columns: String,
    },
    #[error("{}: --rssi-cols '{pattern}' matches no column (columns: {columns})", path.display())]
    NoMatch {
        path: PathBuf,
        pattern: String,
        columns: String,
    },
    #[error("{}: no RSSI columns (columns: {columns}); name them with --rssi-cols", path.display())]
    NoRssiColumns { path: PathBuf, columns: String },
    #[error(
        "{}: the header does not start with Timestamp,{x},{y} (bag-to-fingerprint's layout); \
         name the anchor columns with --rssi-cols",
        path.display()
    )]
    NotBagLayout { path: PathBuf, x: String, y: String },
    #[error("{}: --group-gap needs a time column (--time-col)", path.display())]
    NoTimeColumn { path: PathBuf },
    #[error("{}: line {line}, column '{column}': '{text}' is not a number", path.display())]
    NotANumber {
        path: PathBuf,
        line: usize,
        column: String,
        text: String,
    },
    #[error(
        "{}: line {line}, column '{column}': '{text}' is not a finite number",
        path.display()
    )]
    NotFinite {
        path: PathBuf,
        line: usize,
        column: String,
        text: String,
    },
    #[error(
        "{}: every RSSI cell of the {} rows is missing (empty, NaN or --missing-value) in \
         columns {}: there is nothing to learn from or draw",
        path.display(),
        rows,
        quoted_names(columns, ", ")
    )]
    AllRssiMissing {
        path: PathBuf,
        rows: usize,
        columns: Vec<String>,
    },
    #[error("{}: line {line}, column '{column}': the position is missing", path.display())]
    MissingPosition {
        path: PathBuf,
        line: usize,
        column: String,
    },
}

impl FingerprintError {
    /// The column a cell error is about.
    pub fn column(&self) -> Option<&str> {
        match self {
            Self::NotANumber { column, .. }
            | Self::NotFinite { column, .. }
            | Self::MissingPosition { column, .. } => Some(column),
            _ => None,
        }
    }
}

/// `'a' or 'b'` (alternatives) or `'a', 'b'` (a list), as `separator` says.
fn quoted_names(names: &[String], separator: &str) -> String {
    names
        .iter()
        .map(|n| format!("'{n}'"))
        .collect::<Vec<_>>()
        .join(separator)
}

/// Whether a cell means "no reading".
pub fn is_missing(cell: &str) -> bool {
    let t = cell.trim();
    t.is_empty() || MISSING_TOKENS.iter().any(|m| t.eq_ignore_ascii_case(m))
}

/// `*` (any run) and `?` (any one character) wildcard match; other characters are literal.
pub fn wildcard(pattern: &str, text: &str) -> bool {
    let (p, t): (Vec<char>, Vec<char>) = (pattern.chars().collect(), text.chars().collect());
    let (mut pi, mut ti, mut star, mut mark) = (0, 0, None, 0);
    while ti < t.len() {
        if pi < p.len() && (p[pi] == '?' || p[pi] == t[ti]) {
            pi += 1;
            ti += 1;
        } else if pi < p.len() && p[pi] == '*' {
            star = Some(pi);
            mark = ti;
            pi += 1;
        } else if let Some(s) = star {
            pi = s + 1;
            mark += 1;
            ti = mark;
        } else {
            return false;
        }
    }
    p[pi..].iter().all(|&c| c == '*')
}

/// Reads a fingerprint table from a file.
pub fn read_path(path: &Path, spec: &ReadSpec<'_>) -> Result<FingerprintTable, FingerprintError> {
    let bytes = std::fs::read(path).map_err(|source| FingerprintError::Io {
        path: path.to_path_buf(),
        source,
    })?;
    read(path, &bytes, spec)
}

/// The header's column indices for one request.
struct Layout {
    x: Option<usize>,
    y: Option<usize>,
    group: Option<usize>,
    time: Option<usize>,
    /// Per anchor its column (None: a named anchor without one).
    rssi: Vec<Option<usize>>,
    anchors: Vec<String>,
}

/// Reads a fingerprint table already in memory; `path` names it in errors.
pub fn read(
    path: &Path,
    bytes: &[u8],
    spec: &ReadSpec<'_>,
) -> Result<FingerprintTable, FingerprintError> {
    let mut reader = csv::ReaderBuilder::new()
        .flexible(false)
        .trim(csv::Trim::All)
        .from_reader(bytes);
    let header: Vec<String> = reader
        .headers()
        .map_err(|source| FingerprintError::Header {
            path: path.to_path_buf(),
            source,
        })?
        .iter()
        .map(str::to_string)
        .collect();
    // NaN equals no cell, so a NaN marker would silently mark nothing.
    if let Some(value) = spec.columns.missing_value.filter(|v| !v.is_finite()) {
        return Err(FingerprintError::MissingValue { value });
    }
    // Which of two same-named columns a flag means is anyone's guess: refuse the table.
    for (second, name) in header.iter().enumerate() {
        if let Some(first) = header[..second]
            .iter()
            .position(|h| h == name && !name.is_empty())
        {
            return Err(FingerprintError::DuplicateColumn {
                path: path.to_path_buf(),
                column: name.clone(),
                first: first + 1,
                second: second + 1,
            });
        }
    }
    let layout = layout(path, &header, spec)?;
    let mut table = FingerprintTable {
        anchors: layout.anchors.clone(),
        absent_anchors: layout
            .anchors
            .iter()
            .zip(&layout.rssi)
            .filter(|(_, c)| c.is_none())
            .map(|(a, _)| a.clone())
            .collect(),
        has_positions: layout.x.is_some() && layout.y.is_some(),
        ..FingerprintTable::default()
    };
    for (i, record) in reader.records().enumerate() {
        let record = record.map_err(|source| FingerprintError::Record {
            path: path.to_path_buf(),
            line: i + 2,
            source,
        })?;
        let line = record.position().map_or(i + 2, |p| p.line() as usize);
        match read_row(path, &header, &layout, spec, &record, line)? {
            Some(row) => table.rows.push(row),
            None => table.rows_without_position += 1,
        }
    }
    if !table.rows.is_empty() && table.rows.iter().all(|r| r.rssi.iter().all(|v| v.is_nan())) {
        return Err(FingerprintError::AllRssiMissing {
            path: path.to_path_buf(),
            rows: table.rows.len(),
            columns: table.anchors.clone(),
        });
    }
    Ok(table)
}

fn layout(path: &Path, header: &[String], spec: &ReadSpec<'_>) -> Result<Layout, FingerprintError> {
    let columns = || header.join(", ");
    let find = |given: Option<&str>, defaults: &[&str], flag: &'static str| {
        let names: Vec<String> = match given {
            Some(name) => vec![name.to_string()],
            None => defaults.iter().map(|d| d.to_string()).collect(),
        };
        names
            .iter()
            .find_map(|n| header.iter().position(|h| h == n))
            .ok_or_else(|| FingerprintError::NoColumn {
                path: path.to_path_buf(),
                names,
                flag,
                columns: columns(),
            })
    };
    let c = spec.columns;
    let (x, y) = match spec.positions {
        Positions::Optional => (
            find(c.x_col.as_deref(), spec.defaults.x, "--x-col").ok(),
            find(c.y_col.as_deref(), spec.defaults.y, "--y-col").ok(),
        ),
        _ => (
            Some(find(c.x_col.as_deref(), spec.defaults.x, "--x-col")?),
            Some(find(c.y_col.as_deref(), spec.defaults.y, "--y-col")?),
        ),
    };
    let group = spec
        .group_col
        .map(|g| find(Some(g), &[], "--group-col"))
        .transpose()?;
    let time = match spec.time_col {
        Some(t) => Some(find(Some(t), &[], "--time-col")?),
        None => find(None, &DEFAULT_TIME_COLUMNS, "--time-col").ok(),
    };
    if spec.read_times && time.is_none() {
        return Err(FingerprintError::NoTimeColumn {
            path: path.to_path_buf(),
        });
    }
    let excluded: Vec<usize> = [x, y, group, time].into_iter().flatten().collect();
    let rssi: Vec<Option<usize>> = match spec.anchors {
        Anchors::Named(names) => names
            .iter()
            .map(|a| header.iter().position(|h| h == a))
            .collect(),
        Anchors::FromColumns => select_rssi(path, header, spec, &excluded)?
            .into_iter()
            .map(Some)
            .collect(),
    };
    if rssi.iter().all(Option::is_none) {
        return Err(FingerprintError::NoRssiColumns {
            path: path.to_path_buf(),
            columns: columns(),
        });
    }
    let anchors = match spec.anchors {
        Anchors::Named(names) => names.to_vec(),
        Anchors::FromColumns => rssi.iter().flatten().map(|&i| header[i].clone()).collect(),
    };
    Ok(Layout {
        x,
        y,
        group,
        time,
        rssi,
        anchors,
    })
}

fn select_rssi(
    path: &Path,
    header: &[String],
    spec: &ReadSpec<'_>,
    excluded: &[usize],
) -> Result<Vec<usize>, FingerprintError> {
    let patterns: Vec<&str> = spec
        .columns
        .rssi_cols
        .iter()
        .map(|p| p.trim())
        .filter(|p| !p.is_empty())
        .collect();
    if patterns.is_empty() {
        return Ok(match spec.defaults.rssi {
            DefaultRssi::AllOthers => (0..header.len())
                .filter(|i| !excluded.contains(i) && !header[*i].is_empty())
                .collect(),
            DefaultRssi::BagLayout => {
                let (x, y) = (
                    spec.columns.x_col.as_deref().unwrap_or(spec.defaults.x[0]),
                    spec.columns.y_col.as_deref().unwrap_or(spec.defaults.y[0]),
                );
                if !(header.len() >= 3
                    && header[0] == TIMESTAMP
                    && header[1] == x
                    && header[2] == y)
                {
                    return Err(FingerprintError::NotBagLayout {
                        path: path.to_path_buf(),
                        x: x.to_string(),
                        y: y.to_string(),
                    });
                }
                (3..header.len()).collect()
            }
        });
    }
    let mut chosen = Vec::new();
    for pattern in patterns {
        let matched: Vec<usize> = (0..header.len())
            .filter(|i| !excluded.contains(i) && wildcard(pattern, &header[*i]))
            .collect();
        if matched.is_empty() {
            return Err(FingerprintError::NoMatch {
                path: path.to_path_buf(),
                pattern: pattern.to_string(),
                columns: header.join(", "),
            });
        }
        for m in matched {
            if !chosen.contains(&m) {
                chosen.push(m);
            }
        }
    }
    Ok(chosen)
}

fn read_row(
    path: &Path,
    header: &[String],
    layout: &Layout,
    spec: &ReadSpec<'_>,
    record: &csv::StringRecord,
    line: usize,
) -> Result<Option<Row>, FingerprintError> {
    let cell = |c: usize| record.get(c).unwrap_or("");
    // Missing cells are caught before this; a number that parses but is not finite (`inf`,
    // or `NaN` in a time column) would only surface later as a meaningless distance.
    let number = |c: usize| {
        let text = cell(c);
        let v = text
            .parse::<f64>()
            .map_err(|_| FingerprintError::NotANumber {
                path: path.to_path_buf(),
                line,
                column: header[c].clone(),
                text: text.to_string(),
            })?;
        if v.is_finite() {
            Ok(v)
        } else {
            Err(FingerprintError::NotFinite {
                path: path.to_path_buf(),
                line,
                column: header[c].clone(),
                text: text.to_string(),
            })
        }
    };
    let reading = |c: usize| {
        if is_missing(cell(c)) {
            Ok(f64::NAN)
        } else {
            number(c)
        }
    };
    let position = match (layout.x, layout.y) {
        (Some(xc), Some(yc)) => match spec.positions {
            Positions::Required => {
                let mut xy = [0.0; 2];
                for (k, c) in [xc, yc].into_iter().enumerate() {
                    if is_missing(cell(c)) {
                        return Err(FingerprintError::MissingPosition {
                            path: path.to_path_buf(),
                            line,
                            column: header[c].clone(),
                        });
                    }
                    xy[k] = number(c)?;
                }
                Some((xy[0], xy[1]))
            }
            Positions::SkipMissing => {
                let (x, y) = (reading(xc)?, reading(yc)?);
                if !(x.is_finite() && y.is_finite()) {
                    return Ok(None);
                }
                Some((x, y))
            }
            Positions::Optional => {
                if is_missing(cell(xc)) || is_missing(cell(yc)) {
                    None
                } else {
                    Some((number(xc)?, number(yc)?))
                }
            }
        },
        _ => None,
    };
    let mut rssi = Vec::with_capacity(layout.rssi.len());
    for c in &layout.rssi {
        let v = match c {
            Some(c) => reading(*c)?,
            None => f64::NAN,
        };
        let not_heard = spec.columns.missing_value.is_some_and(|m| v == m);
        rssi.push(if not_heard { f64::NAN } else { v });
    }
    let time = match (spec.read_times, layout.time) {
        (true, Some(t)) => Some(number(t)?),
        _ => None,
    };
    Ok(Some(Row {
        line,
        position,
        rssi,
        group: layout.group.map(|g| cell(g).to_string()),
        time,
    }))
}

/// Exact decimal seconds from nanoseconds (the Timestamp column).
pub fn seconds_text(ns: i64) -> String {
    let sign = if ns < 0 { "-" } else { "" };
    let a = ns.unsigned_abs();
    format!("{sign}{}.{:09}", a / 1_000_000_000, a % 1_000_000_000)
}

/// A position or RSSI cell as pandas prints it: `NaN`, `-60.0`, `-60.25`.
pub fn float_text(v: f64) -> String {
    if v.is_nan() {
        "NaN".into()
    } else if v == v.trunc() && v.abs() < 1e15 {
        format!("{v:.1}")
    } else {
        format!("{v}")
    }
}

/// Writes the table in bag-to-fingerprint's layout. Cells are formatted here (the exact
/// decimal texts above) and quoted by `csv` where needed.
#[derive(Debug)]
pub struct FingerprintWriter {
    csv: csv::Writer<Vec<u8>>,
    rows: usize,
}

impl FingerprintWriter {
    pub fn new(anchors: &[String]) -> csv::Result<Self> {
        let mut csv = csv::Writer::from_writer(Vec::new());
        let mut header = vec![TIMESTAMP, X_POS, Y_POS];
        header.extend(anchors.iter().map(String::as_str));
        csv.write_record(&header)?;
        Ok(Self { csv, rows: 0 })
    }

    /// One row: the sample's time in nanoseconds, its map-frame position and one RSSI per
    /// anchor (NaN where not heard).
    pub fn row(&mut self, time_ns: i64, x: f64, y: f64, rssi: &[f64]) -> csv::Result<()> {
        let mut cells = vec![seconds_text(time_ns), float_text(x), float_text(y)];
        cells.extend(rssi.iter().map(|&v| float_text(v)));
        self.rows += 1;
        self.csv.write_record(&cells)
    }

    pub fn rows(&self) -> usize {
        self.rows
    }

    pub fn finish(self) -> csv::Result<Vec<u8>> {
        self.csv
            .into_inner()
            .map_err(|e| csv::Error::from(e.into_error()))
    }
}

/// `FILE.anchors.json`: the anchor id -> column map written beside the table.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct AnchorsDoc {
    pub anchors: Vec<AnchorEntry>,
    pub fill: Option<f64>,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct AnchorEntry {
    pub id: String,
    /// Counts anchor columns from 0.
    pub index: usize,
    /// The CSV column (after Timestamp, X_Pos, Y_Pos).
    pub column: usize,
}

impl AnchorsDoc {
    pub fn new(anchors: &[String], fill: Option<f64>) -> Self {
        Self {
            anchors: anchors
                .iter()
                .enumerate()
                .map(|(i, a)| AnchorEntry {
                    id: a.clone(),
                    index: i,
                    column: 3 + i,
                })
                .collect(),
            fill,
        }
    }

    /// The anchor ids of an anchors document, in order.
    pub fn read_ids(path: &Path) -> anyhow::Result<Vec<String>> {
        use anyhow::Context;
        let text = std::fs::read_to_string(path)
            .with_context(|| format!("cannot read {}", path.display()))?;
        let doc: serde_json::Value = serde_json::from_str(&text)
            .with_context(|| format!("{} is not JSON", path.display()))?;
        let list = doc["anchors"]
            .as_array()
            .with_context(|| format!("{}: no \"anchors\" array", path.display()))?;
        list.iter()
            .enumerate()
            .map(|(i, a)| {
                a["id"].as_str().map(str::to_string).with_context(|| {
                    format!("{}: anchors[{i}] has no string \"id\"", path.display())
                })
            })
            .collect()
    }
}

/// The sidecar path `DIR/STEM<suffix>` of a table `DIR/STEM.csv`.
pub fn sidecar(table: &Path, suffix: &str) -> PathBuf {
    let name = table
        .file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_else(|| "fingerprint".into());
    table.with_file_name(format!("{name}{suffix}"))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn columns(x: Option<&str>, rssi: &[&str]) -> FingerprintColumns {
        FingerprintColumns {
            x_col: x.map(str::to_string),
            y_col: x.map(|_| "y".to_string()),
            rssi_cols: rssi.iter().map(|s| s.to_string()).collect(),
            missing_value: None,
        }
    }

    fn read_text(text: &str, spec: &ReadSpec<'_>) -> Result<FingerprintTable, FingerprintError> {
        read(Path::new("t.csv"), text.as_bytes(), spec)
    }

    #[test]
    fn wildcards() {
        assert!(wildcard("rssi_*", "rssi_12"));
        assert!(wildcard("a?c", "abc"));
        assert!(!wildcard("rssi_*", "x"));
        assert!(wildcard("*", ""));
        assert!(!wildcard("a*b", "acbd"));
        assert!(wildcard("exact", "exact"));
    }

    #[test]
    fn missing_tokens_are_the_union_of_both_old_readers() {
        for t in ["", " ", "NaN", "-nan", "NA", "n/a", "null", "None"] {
            assert!(is_missing(t), "{t:?}");
        }
        assert!(!is_missing("-100"));
    }

    #[test]
    fn writer_output_reads_back() {
        let anchors = vec!["1".to_string(), "a,b".to_string()];
        let mut w = FingerprintWriter::new(&anchors).unwrap();
        w.row(1_500_000_001, 1.0, -2.25, &[-60.0, f64::NAN])
            .unwrap();
        let bytes = w.finish().unwrap();
        assert_eq!(
            String::from_utf8(bytes.clone()).unwrap(),
            "Timestamp,X_Pos,Y_Pos,1,\"a,b\"\n1.500000001,1.0,-2.25,-60.0,NaN\n"
        );
        let cols = FingerprintColumns::default();
        for defaults in [ColumnDefaults::BAG_LAYOUT, ColumnDefaults::ANY_TABLE] {
            let t = read(Path::new("fp.csv"), &bytes, &ReadSpec::new(&cols, defaults)).unwrap();
            assert_eq!(t.anchors, anchors);
            assert_eq!(t.rows[0].position, Some((1.0, -2.25)));
            assert_eq!(t.rows[0].rssi[0], -60.0);
            assert!(t.rows[0].rssi[1].is_nan());
        }
    }

    #[test]
    fn globs_exclude_position_time_and_session_columns() {
        let cols = columns(Some("x"), &["*"]);
        let mut spec = ReadSpec::new(&cols, ColumnDefaults::ANY_TABLE);
        spec.group_col = Some("g");
        let t = read_text("ts,x,y,r1,g,r2\n0,1,2,-50,s1,n/a\n", &spec).unwrap();
        assert_eq!(t.anchors, ["r1", "r2"]);
        assert_eq!(t.rows[0].group.as_deref(), Some("s1"));
        assert!(t.rows[0].rssi[1].is_nan());
    }

    #[test]
    fn defaults_differ_by_layout() {
        let cols = FingerprintColumns::default();
        let text = "ts,x,y,r1\n0,1,1,-50\n";
        let any = read_text(text, &ReadSpec::new(&cols, ColumnDefaults::ANY_TABLE)).unwrap();
        assert_eq!(any.anchors, ["r1"]);
        let err = read_text(text, &ReadSpec::new(&cols, ColumnDefaults::BAG_LAYOUT)).unwrap_err();
        assert_eq!(
            err.to_string(),
            "t.csv: no column 'X_Pos' (--x-col); columns: ts, x, y, r1"
        );
        let xy = columns(Some("x"), &[]);
        let err = read_text(text, &ReadSpec::new(&xy, ColumnDefaults::BAG_LAYOUT)).unwrap_err();
        assert!(matches!(err, FingerprintError::NotBagLayout { .. }));
    }

    #[test]
    fn cell_errors_name_line_and_column() {
        let cols = FingerprintColumns::default();
        let spec = ReadSpec::new(&cols, ColumnDefaults::ANY_TABLE);
        let err = read_text("X_Pos,Y_Pos,a1\n1,2,-50\n3,4,strong\n", &spec).unwrap_err();
        assert_eq!(
            err.to_string(),
            "t.csv: line 3, column 'a1': 'strong' is not a number"
        );
        assert_eq!(err.column(), Some("a1"));
        let err = read_text("X_Pos,Y_Pos,a1\n,2,-50\n", &spec).unwrap_err();
        assert!(matches!(
            err,
            FingerprintError::MissingPosition { line: 2, .. }
        ));
        let err = read_text("X_Pos,Y_Pos\n1,2\n", &spec).unwrap_err();
        assert!(matches!(err, FingerprintError::NoRssiColumns { .. }));
        for (text, column) in [
            ("X_Pos,Y_Pos,a1\n1,2,-50\n1,inf,-60\n", "Y_Pos"),
            ("X_Pos,Y_Pos,a1\n1,2,-50\n1,2,-inf\n", "a1"),
        ] {
            let err = read_text(text, &spec).unwrap_err();
            assert!(
                matches!(&err, FingerprintError::NotFinite { line: 3, .. }),
                "{err}"
            );
            assert_eq!(err.column(), Some(column));
        }
        let mut skipping = spec;
        skipping.positions = Positions::SkipMissing;
        let err = read_text("X_Pos,Y_Pos,a1\n1,2,-50\ninf,2,-60\n", &skipping).unwrap_err();
        assert!(matches!(err, FingerprintError::NotFinite { line: 3, .. }));
    }

    #[test]
    fn a_table_without_any_reading_is_refused() {
        let cols = FingerprintColumns {
            missing_value: Some(-100.0),
            ..FingerprintColumns::default()
        };
        let spec = ReadSpec::new(&cols, ColumnDefaults::ANY_TABLE);
        let err = read_text("X_Pos,Y_Pos,a1,a2\n1,2,,NaN\n3,4,-100,\n", &spec).unwrap_err();
        assert_eq!(
            err.to_string(),
            "t.csv: every RSSI cell of the 2 rows is missing (empty, NaN or --missing-value) in \
             columns 'a1', 'a2': there is nothing to learn from or draw"
        );
        let one = read_text("X_Pos,Y_Pos,a1,a2\n1,2,,NaN\n3,4,-100,-70\n", &spec).unwrap();
        assert_eq!(one.rows.len(), 2);
    }

    #[test]
    fn skipped_positions_and_missing_value() {
        let cols = FingerprintColumns {
            missing_value: Some(-100.0),
            ..FingerprintColumns::default()
        };
        let mut spec = ReadSpec::new(&cols, ColumnDefaults::BAG_LAYOUT);
        spec.positions = Positions::SkipMissing;
        let t = read_text(
            "Timestamp,X_Pos,Y_Pos,A\n0,NaN,1,junk\n1,1,1,-100\n2,1,1,-60\n",
            &spec,
        )
        .unwrap();
        assert_eq!(t.rows_without_position, 1);
        assert!(t.rows[0].rssi[0].is_nan());
        assert_eq!(t.rows[1].rssi[0], -60.0);
    }

    #[test]
    fn named_anchors_and_optional_positions() {
        let cols = FingerprintColumns::default();
        let named = vec!["b".to_string(), "zz".to_string()];
        let mut spec = ReadSpec::new(&cols, ColumnDefaults::ANY_TABLE);
        spec.positions = Positions::Optional;
        spec.anchors = Anchors::Named(&named);
        let t = read_text("b,c\n-50,-60\n", &spec).unwrap();
        assert!(!t.has_positions);
        assert_eq!(t.absent_anchors, ["zz"]);
        assert_eq!(t.rows[0].rssi[0], -50.0);
        assert!(t.rows[0].rssi[1].is_nan());
        let none = vec!["q".to_string()];
        spec.anchors = Anchors::Named(&none);
        assert!(matches!(
            read_text("b,c\n-50,-60\n", &spec),
            Err(FingerprintError::NoRssiColumns { .. })
        ));
    }

    #[test]
    fn times_are_required_when_asked_for() {
        let cols = FingerprintColumns::default();
        let mut spec = ReadSpec::new(&cols, ColumnDefaults::ANY_TABLE);
        spec.read_times = true;
        assert!(matches!(
            read_text("X_Pos,Y_Pos,a\n1,2,3\n", &spec),
            Err(FingerprintError::NoTimeColumn { .. })
        ));
        let t = read_text("ts,X_Pos,Y_Pos,a\n5,1,2,3\n", &spec).unwrap();
        assert_eq!(t.rows[0].time, Some(5.0));
        assert_eq!(t.anchors, ["a"]);
    }

    #[test]
    fn parameter_shapes_match_the_old_manifests() {
        #[derive(Serialize)]
        struct Heatmap {
            #[serde(flatten, serialize_with = "FingerprintColumns::serialize_resolved")]
            c: FingerprintColumns,
        }
        #[derive(Serialize)]
        struct Train {
            #[serde(flatten, serialize_with = "FingerprintColumns::serialize_compact")]
            c: FingerprintColumns,
        }
        let c = columns(None, &["rssi_*", "b"]);
        assert_eq!(
            serde_json::to_value(Heatmap { c: c.clone() }).unwrap(),
            serde_json::json!({"x_col": "X_Pos", "y_col": "Y_Pos",
                "rssi_cols": ["rssi_*", "b"], "missing_value": null})
        );
        assert_eq!(
            serde_json::to_value(Train { c }).unwrap(),
            serde_json::json!({"x_col": null, "y_col": null, "rssi_cols": "rssi_*,b"})
        );
    }

    #[test]
    fn text_forms_and_sidecars() {
        assert_eq!(seconds_text(1_500_000_001), "1.500000001");
        assert_eq!(seconds_text(-1_500_000_000), "-1.500000000");
        assert_eq!(float_text(f64::NAN), "NaN");
        assert_eq!(float_text(-60.0), "-60.0");
        assert_eq!(float_text(-60.25), "-60.25");
        assert_eq!(
            sidecar(Path::new("x/fp.csv"), ".anchors.json"),
            Path::new("x/fp.anchors.json")
        );
        let doc = AnchorsDoc::new(&["3".into(), "11".into()], Some(-100.0));
        assert_eq!(doc.anchors[1].column, 4);
    }
}
