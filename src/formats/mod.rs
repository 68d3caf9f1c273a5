//! One module per file format that more than one subcommand reads or writes: the reader and
//! the writer live together, with one set of validation rules and error locations, so a file
//! written by one subcommand is read back by every other one the same way.

pub mod features;
pub mod fingerprint;
pub mod images;
pub mod onnx;
pub mod scenario;
pub mod windows;
pub mod yolo;

/// Rows of already formatted cells as CSV bytes (`\n` line ends, quoted only where needed).
/// Cells are formatted by the caller so that numbers keep falltool's own text (csv would
/// write `1.0` for `1`).
pub fn csv_bytes<R, C>(rows: impl IntoIterator<Item = R>) -> Vec<u8>
where
    R: IntoIterator<Item = C>,
    C: AsRef<[u8]>,
{
    let mut w = csv::Writer::from_writer(Vec::new());
    for row in rows {
        // Writing to memory cannot fail.
        w.write_record(row).expect("in-memory CSV");
    }
    w.into_inner().expect("in-memory CSV")
}

/// Rows serialised by serde as CSV with a header (the struct's field names), in memory.
pub fn csv_serialized<T: serde::Serialize>(
    rows: impl IntoIterator<Item = T>,
) -> Result<Vec<u8>, csv::Error> {
    let mut w = csv::Writer::from_writer(Vec::new());
    for row in rows {
        w.serialize(row)?;
    }
    w.into_inner().map_err(|e| e.into_error().into())
}

/// [`csv_bytes`] as text (cells are strings, so the bytes are UTF-8).
pub fn csv_text<R, C>(rows: impl IntoIterator<Item = R>) -> String
where
    R: IntoIterator<Item = C>,
    C: AsRef<[u8]>,
{
    String::from_utf8(csv_bytes(rows)).expect("UTF-8 cells")
}
