//! The SisFall line format (Sucerquia et al. 2017, the dataset's `Readme.txt`).
//!
//! Each line holds 9 right-aligned integers separated by commas and ends in `;`: ADXL345
//! accelerometer x y z, ITG3200 gyroscope x y z, MMA8451Q accelerometer x y z, sampled at
//! 200 Hz. Files use LF or CRLF endings and some end with whitespace-only lines.
//!
//! The parser works on the file's bytes in place and writes into a caller-owned buffer: no
//! allocation per line (the only allocations are the buffer's growth and an error message).

use thiserror::Error;

/// Columns per SisFall line.
pub const COLUMNS: usize = 9;

/// Why a line of a SisFall file is not a valid record.
#[derive(Debug, Clone, PartialEq, Eq, Error)]
pub enum LineErrorKind {
    #[error("expected {COLUMNS} comma-separated values, found {found}")]
    WrongColumnCount { found: usize },
    #[error("value {column} is not an integer: {text:?}")]
    NotInteger { column: usize, text: String },
    #[error("value {column} does not fit a 32-bit integer")]
    Overflow { column: usize },
    #[error("missing the ';' that ends a record")]
    MissingSemicolon,
    #[error("unexpected text after the ';': {text:?}")]
    TrailingText { text: String },
    #[error("blank line before the end of the file")]
    BlankLine,
    #[error("the file has no data rows")]
    Empty,
}

/// A malformed SisFall file: the 1-based line and what is wrong with it.
#[derive(Debug, Clone, PartialEq, Eq, Error)]
#[error("line {line}: {kind}")]
pub struct ParseError {
    pub line: usize,
    pub kind: LineErrorKind,
}

#[inline]
fn is_blank(b: u8) -> bool {
    matches!(b, b' ' | b'\t' | b'\r' | b'\x0b' | b'\x0c')
}

/// Parses a whole SisFall file into `out` (cleared first), one `[i32; 9]` per record.
///
/// Accepts LF and CRLF endings and any number of whitespace-only lines at the end of the
/// file; a blank line followed by more records, a malformed record or a file without
/// records is an error naming the line.
pub fn parse_sisfall(text: &[u8], out: &mut Vec<[i32; COLUMNS]>) -> Result<(), ParseError> {
    out.clear();
    // SisFall trials are ~50 bytes a line; reserving avoids most regrowth.
    out.reserve(text.len() / 48 + 1);
    let mut first_blank: Option<usize> = None;
    let mut line_no = 0usize;
    for line in text.split(|&b| b == b'\n') {
        line_no += 1;
        if line.iter().all(|&b| is_blank(b)) {
            first_blank.get_or_insert(line_no);
            continue;
        }
        if let Some(blank) = first_blank {
            return Err(ParseError {
                line: blank,
                kind: LineErrorKind::BlankLine,
            });
        }
        let mut row = [0i32; COLUMNS];
        parse_line(line, &mut row).map_err(|kind| ParseError {
            line: line_no,
            kind,
        })?;
        out.push(row);
    }
    if out.is_empty() {
        return Err(ParseError {
            line: 1,
            kind: LineErrorKind::Empty,
        });
    }
    Ok(())
}

/// Counts the comma-separated fields of a bad line (only on the error path).
fn count_fields(line: &[u8]) -> usize {
    let body = match line.iter().position(|&b| b == b';') {
        Some(p) => &line[..p],
        None => line,
    };
    body.split(|&b| b == b',')
        .filter(|f| !f.iter().all(|&b| is_blank(b)))
        .count()
}

fn field_text(line: &[u8], start: usize) -> String {
    let end = line[start..]
        .iter()
        .position(|&b| b == b',' || b == b';')
        .map_or(line.len(), |p| start + p);
    String::from_utf8_lossy(&line[start..end])
        .trim()
        .to_string()
}

fn parse_line(line: &[u8], row: &mut [i32; COLUMNS]) -> Result<(), LineErrorKind> {
    let n = line.len();
    let mut i = 0usize;
    for (col, slot) in row.iter_mut().enumerate() {
        while i < n && is_blank(line[i]) {
            i += 1;
        }
        let field_start = i;
        let negative = i < n && line[i] == b'-';
        if i < n && (line[i] == b'-' || line[i] == b'+') {
            i += 1;
        }
        let digits_start = i;
        let mut value: i64 = 0;
        while i < n && line[i].is_ascii_digit() {
            value = value * 10 + i64::from(line[i] - b'0');
            if value > i64::from(i32::MAX) + 1 {
                return Err(LineErrorKind::Overflow { column: col + 1 });
            }
            i += 1;
        }
        if i == digits_start {
            // No digits: either the line ended early (too few values) or a non-number.
            if field_start == n || line[field_start] == b';' {
                return Err(LineErrorKind::WrongColumnCount {
                    found: count_fields(line),
                });
            }
            return Err(LineErrorKind::NotInteger {
                column: col + 1,
                text: field_text(line, field_start),
            });
        }
        let value = if negative { -value } else { value };
        *slot = i32::try_from(value).map_err(|_| LineErrorKind::Overflow { column: col + 1 })?;
        while i < n && is_blank(line[i]) {
            i += 1;
        }
        let last = col + 1 == COLUMNS;
        match (line.get(i), last) {
            (Some(b','), false) | (Some(b';'), true) => i += 1,
            (None, false) | (Some(b';'), false) | (Some(b','), true) => {
                return Err(LineErrorKind::WrongColumnCount {
                    found: count_fields(line),
                });
            }
            (None, true) => return Err(LineErrorKind::MissingSemicolon),
            (Some(_), _) => {
                return Err(LineErrorKind::NotInteger {
                    column: col + 1,
                    text: field_text(line, field_start),
                });
            }
        }
    }
    if line[i..].iter().all(|&b| is_blank(b)) {
        Ok(())
    } else {
        Err(LineErrorKind::TrailingText {
            text: String::from_utf8_lossy(&line[i..]).trim().to_string(),
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn parse(text: &str) -> Result<Vec<[i32; 9]>, ParseError> {
        let mut v = Vec::new();
        parse_sisfall(text.as_bytes(), &mut v).map(|_| v)
    }

    #[test]
    fn parses_lf_crlf_and_trailing_whitespace_lines() {
        let lf = "  -9,-257,  -25,   84,  247,   27, -120, -987,   63;\n   -3,-263,  -23,   99,  258,   35, -110,-1016,   68;\n";
        let crlf = lf.replace('\n', "\r\n");
        let trailing = format!("{lf}   \r\n \n");
        for text in [lf.to_string(), crlf, trailing] {
            let rows = parse(&text).unwrap();
            assert_eq!(rows.len(), 2);
            assert_eq!(rows[0], [-9, -257, -25, 84, 247, 27, -120, -987, 63]);
            assert_eq!(rows[1][8], 68);
        }
        // No final newline is fine too.
        assert_eq!(parse("1,2,3,4,5,6,7,8,9;").unwrap().len(), 1);
    }

    #[test]
    fn malformed_lines_name_line_and_problem() {
        let good = "1,2,3,4,5,6,7,8,9;\n";
        let cases = [
            ("1,2,3,4\n", LineErrorKind::WrongColumnCount { found: 4 }),
            (
                "1,2,3,4,5,6,7,8,9,10;\n",
                LineErrorKind::WrongColumnCount { found: 10 },
            ),
            ("1,2,3,4,5,6,7,8,9\n", LineErrorKind::MissingSemicolon),
            (
                "1,2,x3,4,5,6,7,8,9;\n",
                LineErrorKind::NotInteger {
                    column: 3,
                    text: "x3".into(),
                },
            ),
            (
                "1,2,3.5,4,5,6,7,8,9;\n",
                LineErrorKind::NotInteger {
                    column: 3,
                    text: "3.5".into(),
                },
            ),
            (
                "1,2,3,4,5,6,7,8,9; x\n",
                LineErrorKind::TrailingText { text: "x".into() },
            ),
            (
                "1,2,3,4,5,6,7,8,99999999999;\n",
                LineErrorKind::Overflow { column: 9 },
            ),
        ];
        for (bad, kind) in cases {
            let text = format!("{good}{bad}{good}");
            assert_eq!(parse(&text), Err(ParseError { line: 2, kind }), "{bad:?}");
        }
        assert_eq!(
            parse(&format!("{good}\n{good}")),
            Err(ParseError {
                line: 2,
                kind: LineErrorKind::BlankLine
            })
        );
        for empty in ["", "\n", "  \r\n"] {
            assert_eq!(
                parse(empty),
                Err(ParseError {
                    line: 1,
                    kind: LineErrorKind::Empty
                })
            );
        }
    }

    #[test]
    fn extreme_values_parse() {
        let rows = parse("-2147483648,2147483647,0,0,0,0,0,0,-0;").unwrap();
        assert_eq!(rows[0][0], i32::MIN);
        assert_eq!(rows[0][1], i32::MAX);
    }
}
