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
///
/// Almost every real line is taken by a recogniser that checks and converts it in bulk: from
/// 64-byte SIMD bit masks with AVX-512BW or AVX2 (detected at run time), else 8 bytes at a time
/// (SWAR). Any line a recogniser does not take (tabs, a `+` sign, blanks before a comma, a value
/// over 7 characters, the file's first and last few lines, every malformed line) is parsed again
/// byte by byte, which defines what is accepted and names the error; so the recognisers change
/// speed, never results (tested against the byte parser on every real file and odd lines).
pub fn parse_sisfall(text: &[u8], out: &mut Vec<[i32; COLUMNS]>) -> Result<(), ParseError> {
    parse_with(text, out, FastPath::best(), |_| true)
}

/// [`parse_sisfall`] that reads the values of only the records for which `keep(row)` is true
/// (`keep` is asked about the rows in increasing order from 0, possibly twice about one); the
/// other rows are `[0; 9]`.
/// Every line is still checked, so the errors are those of [`parse_sisfall`]. Linear
/// resampling to 20 Hz reads every 10th record, so this skips most of the number conversion.
pub fn parse_sisfall_rows(
    text: &[u8],
    out: &mut Vec<[i32; COLUMNS]>,
    keep: impl FnMut(usize) -> bool,
) -> Result<(), ParseError> {
    parse_with(text, out, FastPath::best(), keep)
}

/// Which recogniser [`parse_with`] tries before the byte-by-byte parser.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum FastPath {
    /// [`simd::record512`] (x86-64 with AVX-512BW, detected at run time).
    #[cfg(target_arch = "x86_64")]
    Avx512,
    /// [`simd::record`] (x86-64 with AVX2, detected at run time).
    #[cfg(target_arch = "x86_64")]
    Avx2,
    /// [`fast_record`] (portable, 8 bytes at a time).
    Swar,
    /// None: every line through [`parse_line`] (the reference the others are tested against).
    #[cfg(test)]
    Off,
}

impl FastPath {
    fn best() -> Self {
        #[cfg(target_arch = "x86_64")]
        {
            if std::arch::is_x86_feature_detected!("avx512bw") {
                return FastPath::Avx512;
            }
            if std::arch::is_x86_feature_detected!("avx2") {
                return FastPath::Avx2;
            }
        }
        FastPath::Swar
    }
}

fn parse_with(
    text: &[u8],
    out: &mut Vec<[i32; COLUMNS]>,
    fast: FastPath,
    keep: impl FnMut(usize) -> bool,
) -> Result<(), ParseError> {
    match fast {
        // SAFETY: these paths are only chosen when the CPU has the features.
        #[cfg(target_arch = "x86_64")]
        FastPath::Avx512 => unsafe { parse_avx512(text, out, keep) },
        #[cfg(target_arch = "x86_64")]
        FastPath::Avx2 => unsafe { parse_avx2(text, out, keep) },
        _ => parse_loop(text, out, fast, keep),
    }
}

/// [`parse_loop`] compiled for AVX2, so that [`simd::record`] is inlined into it and its
/// constants stay in registers from line to line.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
fn parse_avx2(
    text: &[u8],
    out: &mut Vec<[i32; COLUMNS]>,
    keep: impl FnMut(usize) -> bool,
) -> Result<(), ParseError> {
    parse_loop(text, out, FastPath::Avx2, keep)
}

/// [`parse_loop`] compiled for AVX-512BW (see [`parse_avx2`]).
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512bw")]
fn parse_avx512(
    text: &[u8],
    out: &mut Vec<[i32; COLUMNS]>,
    keep: impl FnMut(usize) -> bool,
) -> Result<(), ParseError> {
    parse_loop(text, out, FastPath::Avx512, keep)
}

#[inline(always)]
fn parse_loop(
    text: &[u8],
    out: &mut Vec<[i32; COLUMNS]>,
    fast: FastPath,
    mut keep: impl FnMut(usize) -> bool,
) -> Result<(), ParseError> {
    out.clear();
    // SisFall trials are ~50 bytes a line; reserving avoids most regrowth.
    out.reserve(text.len() / 48 + 1);
    let mut first_blank: Option<usize> = None;
    let mut line_no = 0usize;
    let mut pos = 0usize;
    while pos < text.len() {
        line_no += 1;
        let mut wanted = None;
        if first_blank.is_none() {
            let values = keep(out.len());
            wanted = Some(values);
            let record = match fast {
                // SAFETY: these paths are only chosen when the CPU has the features.
                #[cfg(target_arch = "x86_64")]
                FastPath::Avx512 => unsafe { simd::record512(text, pos, values) },
                #[cfg(target_arch = "x86_64")]
                FastPath::Avx2 => unsafe { simd::record(text, pos, values) },
                FastPath::Swar => fast_record(text, pos),
                #[cfg(test)]
                FastPath::Off => None,
            };
            if let Some((row, next)) = record {
                out.push(if values { row } else { [0; COLUMNS] });
                pos = next;
                continue;
            }
        }
        let end = text[pos..]
            .iter()
            .position(|&b| b == b'\n')
            .map_or(text.len(), |p| pos + p);
        let line = &text[pos..end];
        pos = end + 1;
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
        out.push(if wanted.unwrap_or(true) {
            row
        } else {
            [0; COLUMNS]
        });
    }
    if out.is_empty() {
        return Err(ParseError {
            line: 1,
            kind: LineErrorKind::Empty,
        });
    }
    Ok(())
}

/// The value of up to 7 ASCII digits in the top bytes of `d` (the bytes below them zero, the
/// most significant digit in the lowest of them): Lemire's eight-digit SWAR conversion.
#[inline(always)]
fn swar_digits(d: u64) -> i32 {
    let d = (d & 0x0f0f_0f0f_0f0f_0f0f).wrapping_mul(2561) >> 8;
    let d = (d & 0x00ff_00ff_00ff_00ff).wrapping_mul(6_553_601) >> 16;
    ((d & 0x0000_ffff_0000_ffff).wrapping_mul(42_949_672_960_001) >> 32) as i32
}

/// The AVX2 recogniser: one record classified 64 bytes at a time into bit masks (digits,
/// commas, minus signs, spaces, the `;`), the record's shape checked on the masks, then each
/// value read with [`swar_digits`] from the 8 bytes before its separator.
#[cfg(target_arch = "x86_64")]
mod simd {
    use super::{COLUMNS, swar_digits};
    use std::arch::x86_64::{
        __m256i, __m512i, _mm256_and_si256, _mm256_cmpeq_epi8, _mm256_cmpgt_epi8,
        _mm256_loadu_si256, _mm256_movemask_epi8, _mm256_set1_epi8, _mm512_cmpeq_epi8_mask,
        _mm512_cmplt_epu8_mask, _mm512_loadu_si512, _mm512_set1_epi8, _mm512_sub_epi8,
    };

    #[target_feature(enable = "avx2")]
    #[inline]
    fn mask(lo: __m256i, hi: __m256i) -> u64 {
        u64::from(_mm256_movemask_epi8(lo) as u32)
            | (u64::from(_mm256_movemask_epi8(hi) as u32) << 32)
    }

    #[target_feature(enable = "avx2")]
    #[inline]
    fn equal(lo: __m256i, hi: __m256i, b: u8) -> u64 {
        let c = _mm256_set1_epi8(b as i8);
        mask(_mm256_cmpeq_epi8(lo, c), _mm256_cmpeq_epi8(hi, c))
    }

    /// The record starting at `text[start]` if it is 9 fields `spaces* '-'? digits{1,7}`
    /// separated by commas, then `;` and LF or CRLF, all within 64 bytes: its values and the
    /// start of the next line (the values only if `values`, else zeros). `None` sends the line
    /// to the byte-by-byte parser.
    #[target_feature(enable = "avx2")]
    pub(super) fn record(
        text: &[u8],
        start: usize,
        values: bool,
    ) -> Option<([i32; COLUMNS], usize)> {
        // Values are read from the 8 bytes before each separator, so the line must not be
        // the file's first 8 bytes; the byte before `start` is then the previous line's LF.
        if start < 8 {
            return None;
        }
        let chunk: &[u8; 64] = text.get(start..start + 64)?.try_into().ok()?;
        // SAFETY: both loads read 32 bytes inside `chunk`; loadu has no alignment requirement.
        let (lo, hi) = unsafe {
            (
                _mm256_loadu_si256(chunk.as_ptr().cast()),
                _mm256_loadu_si256(chunk.as_ptr().add(32).cast()),
            )
        };
        let digit = {
            let (zero, nine) = (_mm256_set1_epi8(b'/' as i8), _mm256_set1_epi8(b':' as i8));
            // Signed compares: bytes >= 0x80 are negative, so never digits.
            mask(
                _mm256_and_si256(_mm256_cmpgt_epi8(lo, zero), _mm256_cmpgt_epi8(nine, lo)),
                _mm256_and_si256(_mm256_cmpgt_epi8(hi, zero), _mm256_cmpgt_epi8(nine, hi)),
            )
        };
        let masks = Masks {
            semi: equal(lo, hi, b';'),
            digit,
            comma: equal(lo, hi, b','),
            minus: equal(lo, hi, b'-'),
            space: equal(lo, hi, b' '),
        };
        from_masks(text, start, chunk, &masks, values)
    }

    #[target_feature(enable = "avx512bw")]
    #[inline]
    fn equal512(v: __m512i, b: u8) -> u64 {
        _mm512_cmpeq_epi8_mask(v, _mm512_set1_epi8(b as i8))
    }

    /// [`record`] with one 64-byte AVX-512 load and compares straight into bit masks.
    #[target_feature(enable = "avx512bw")]
    pub(super) fn record512(
        text: &[u8],
        start: usize,
        values: bool,
    ) -> Option<([i32; COLUMNS], usize)> {
        if start < 8 {
            return None;
        }
        let chunk: &[u8; 64] = text.get(start..start + 64)?.try_into().ok()?;
        // SAFETY: the load reads the 64 bytes of `chunk`; loadu has no alignment requirement.
        let v = unsafe { _mm512_loadu_si512(chunk.as_ptr().cast()) };
        let digit = _mm512_cmplt_epu8_mask(
            _mm512_sub_epi8(v, _mm512_set1_epi8(b'0' as i8)),
            _mm512_set1_epi8(10),
        );
        let masks = Masks {
            semi: equal512(v, b';'),
            digit,
            comma: equal512(v, b','),
            minus: equal512(v, b'-'),
            space: equal512(v, b' '),
        };
        from_masks(text, start, chunk, &masks, values)
    }

    /// Bit i set when byte i of the 64 bytes at the line start is that character.
    struct Masks {
        semi: u64,
        digit: u64,
        comma: u64,
        minus: u64,
        space: u64,
    }

    /// The record's shape checked on the masks, then its values.
    #[inline(always)]
    fn from_masks(
        text: &[u8],
        start: usize,
        chunk: &[u8; 64],
        m: &Masks,
        values: bool,
    ) -> Option<([i32; COLUMNS], usize)> {
        let s = m.semi.trailing_zeros() as usize;
        if s > 61 {
            return None;
        }
        let body = (1u64 << s) - 1;
        let (digit, comma, minus, space) = (
            m.digit & body,
            m.comma & body,
            m.minus & body,
            m.space & body,
        );
        let sep = comma | (1u64 << s);
        let ok = (digit | comma | minus | space) == body
            && comma.count_ones() as usize == COLUMNS - 1
            // every separator follows a digit (so no field is empty, none starts the line)
            && sep & 1 == 0
            && (sep >> 1) & !digit == 0
            // a digit is followed by a digit or a separator: digits end their field
            && (digit << 1) & !(digit | sep) == 0
            // a minus sign comes right before the digits, after a space, comma or line start
            && (minus << 1) & !digit == 0
            && (minus >> 1) & !(space | comma) == 0
            // spaces only lead a field
            && (space << 1) & !(space | minus | digit) == 0;
        if !ok {
            return None;
        }
        // At most 7 digits per value (no run of 8), so values fit without overflow checks.
        let r2 = digit & (digit >> 1);
        let r4 = r2 & (r2 >> 2);
        if r4 & (r4 >> 4) != 0 {
            return None;
        }
        let next = match (chunk[s + 1], chunk[s + 2]) {
            (b'\n', _) => s + 2,
            (b'\r', b'\n') => s + 3,
            _ => return None,
        };
        let mut row = [0i32; COLUMNS];
        if !values {
            return Some((row, start + next));
        }
        let mut seps = sep;
        for slot in &mut row {
            let e = seps.trailing_zeros() as usize;
            seps &= seps - 1;
            let at = start + e;
            let w = u64::from_le_bytes(text[at - 8..at].try_into().ok()?);
            // Digit bits of those 8 bytes, bit 7 = the byte before the separator.
            let g = if e >= 8 {
                digit >> (e - 8)
            } else {
                digit << (8 - e)
            } & 0xff;
            let k = (!(g << 56)).leading_zeros() as usize;
            let value = swar_digits(w & (u64::MAX << (64 - 8 * k)));
            *slot = if (w >> (8 * (7 - k))) as u8 == b'-' {
                -value
            } else {
                value
            };
        }
        Some((row, start + next))
    }
}

const ONES: u64 = 0x0101_0101_0101_0101;
const HIGH: u64 = 0x8080_8080_8080_8080;
const LOW7: u64 = 0x7f7f_7f7f_7f7f_7f7f;

/// The high bit of every byte of `w` equal to `b`, exactly (no false positives: the sum
/// `(x & 0x7f) + 0x7f` cannot carry into the next byte).
#[inline(always)]
fn bytes_equal(w: u64, b: u8) -> u64 {
    let x = w ^ (ONES * u64::from(b));
    !(((x & LOW7) + LOW7) | x) & HIGH
}

/// One field `spaces* '-'? digits+` of at most 7 bytes followed by `,` or `;`, from the 8
/// bytes `w` (little-endian, so byte 0 is the field's first character). Returns the value and
/// the separator's position, or `None` for anything else.
#[inline(always)]
fn fast_field(w: u64) -> Option<(i32, usize)> {
    let seps = bytes_equal(w, b',') | bytes_equal(w, b';');
    // The lowest set bit of each mask is exact, so that of the union is the first separator.
    let p = (seps.trailing_zeros() / 8) as usize;
    if p == 0 || p >= 8 {
        return None;
    }
    // High bits of the field's bytes 0..p.
    let field = HIGH >> (8 * (8 - p));
    if w & field != 0 {
        return None; // not ASCII
    }
    // Byte-wise comparisons, exact for ASCII bytes (no carries).
    let at_least_0 = ((w & LOW7) + ONES * (0x80 - u64::from(b'0'))) & HIGH;
    let above_9 = ((w & LOW7) + ONES * (0x80 - u64::from(b'9') - 1)) & HIGH;
    let digits = at_least_0 & !above_9 & field;
    let other = field & !digits;
    // The digits must be the field's last bytes: q = one past the last non-digit.
    let q = ((71 - other.leading_zeros()) / 8) as usize;
    if q >= p {
        return None;
    }
    let mut negative = false;
    if q > 0 {
        // Bytes 0..q: spaces, and at q − 1 perhaps the sign.
        let below = HIGH >> (8 * (8 - q));
        let sign = bytes_equal(w, b'-') & (0x80u64 << (8 * (q - 1)));
        negative = sign != 0;
        if below & !(bytes_equal(w, b' ') | sign) != 0 {
            return None;
        }
    }
    // Move the digits (bytes q..p) to the top of the word: the bytes below are zeros, i.e.
    // leading zeros, and the most significant digit is the lowest byte.
    let mask = (u64::MAX << (8 * q)) & (u64::MAX >> (8 * (8 - p)));
    let value = swar_digits((w & mask) << (8 * (8 - p)));
    Some((if negative { -value } else { value }, p))
}

/// The common SisFall record (9 fields as [`fast_field`] takes them, `;`, LF or CRLF) at
/// `text[start..]`: the values and the start of the next line, or `None` to take the slow path.
#[inline]
fn fast_record(text: &[u8], start: usize) -> Option<([i32; COLUMNS], usize)> {
    // At most 9 fields × 8 bytes + CRLF: every load below stays in this slice.
    let chunk = text.get(start..start + COLUMNS * 8 + 2)?;
    let mut row = [0i32; COLUMNS];
    let mut i = 0usize;
    for (col, slot) in row.iter_mut().enumerate() {
        let bytes: [u8; 8] = chunk[i..i + 8].try_into().ok()?;
        let w = u64::from_le_bytes(bytes);
        let (value, p) = fast_field(w)?;
        let want = if col + 1 == COLUMNS { b';' } else { b',' };
        if bytes[p] != want {
            return None;
        }
        *slot = value;
        i += p + 1;
    }
    match (chunk[i], chunk[i + 1]) {
        (b'\n', _) => Some((row, start + i + 1)),
        (b'\r', b'\n') => Some((row, start + i + 2)),
        _ => None,
    }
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

    /// Every fast path against the byte-by-byte parser it falls back on.
    fn paths_agree(text: &[u8]) {
        let mut want = Vec::new();
        let want_result = parse_with(text, &mut want, FastPath::Off, |_| true);
        let mut paths = vec![FastPath::Swar];
        #[cfg(target_arch = "x86_64")]
        if std::arch::is_x86_feature_detected!("avx2") {
            paths.push(FastPath::Avx2);
        }
        #[cfg(target_arch = "x86_64")]
        if std::arch::is_x86_feature_detected!("avx512bw") {
            paths.push(FastPath::Avx512);
        }
        for path in paths {
            let mut got = Vec::new();
            let result = parse_with(text, &mut got, path, |_| true);
            assert_eq!(
                result,
                want_result,
                "{path:?} on {:?}",
                String::from_utf8_lossy(text)
            );
            if result.is_ok() {
                assert_eq!(got, want, "{path:?} on {:?}", String::from_utf8_lossy(text));
            }
        }
    }

    #[test]
    fn fast_paths_agree_with_the_byte_parser_on_real_files() {
        let root =
            std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../shared/data/sisfall/subset");
        let mut files = 0;
        for subject in ["SA01", "SE06"] {
            for entry in std::fs::read_dir(root.join(subject)).unwrap() {
                let text = std::fs::read(entry.unwrap().path()).unwrap();
                paths_agree(&text);
                // Also from every cut inside the first lines (loads near the buffer's start).
                for cut in [1, 7, 8, 9, 50, 63, 64, 65] {
                    paths_agree(&text[cut.min(text.len())..]);
                }
                files += 1;
            }
        }
        assert!(files > 300, "{files}");
    }

    #[test]
    fn fast_paths_agree_with_the_byte_parser_on_odd_lines() {
        let good = "  -9,-257,  -25,   84,  247,   27, -120, -987,   63;\r\n";
        let odd = [
            "1,2,3,4,5,6,7,8,9;\n",
            "-1,-2,-3,-4,-5,-6,-7,-8,-9;\n",
            "\t1,2,3,4,5,6,7,8,9;\n",
            "+1,2,3,4,5,6,7,8,9;\n",
            "1 ,2,3,4,5,6,7,8,9;\n",
            "1,2,3,4,5,6,7,8,9 ;\n",
            "1,2,3,4,5,6,7,8,9; \n",
            "1,2,3,4,5,6,7,8,9;x\n",
            "1,2,3,4,5,6,7,8,9\n",
            "1,2,3,4,5,6,7,8;\n",
            "1,2,3,4,5,6,7,8,9,10;\n",
            ",1,2,3,4,5,6,7,8;\n",
            "1,,2,3,4,5,6,7,8;\n",
            "--1,2,3,4,5,6,7,8,9;\n",
            "- 1,2,3,4,5,6,7,8,9;\n",
            "1-,2,3,4,5,6,7,8,9;\n",
            "1 2,3,4,5,6,7,8,9,1;\n",
            "-0,0,-0,0,0,0,0,0,0;\n",
            "1234567,-1234567,0,0,0,0,0,0,0;\n",
            "12345678,-12345678,0,0,0,0,0,0,0;\n",
            "       1,2,3,4,5,6,7,8,9;\n",
            "      -1,2,3,4,5,6,7,8,9;\n",
            "-2147483648,2147483647,0,0,0,0,0,0,-0;\n",
            "99999999999,0,0,0,0,0,0,0,0;\n",
            "1,2,3,4,5,6,7,8,9;\r\r\n",
            "1,2,3,4,5,6,7,8,9;\r",
            "1,2,3,4,5,6,7,8,9;;\n",
            "1,2,3,4,5,6,7,8,\u{e9};\n",
            "    1,    2,    3,    4,    5,    6,    7,    8,    9,   10,   11;\n",
            "   \n",
            "\n",
        ];
        for line in odd {
            for (before, after) in [(0, 0), (1, 0), (1, 3), (0, 3)] {
                let text = format!("{}{line}{}", good.repeat(before), good.repeat(after));
                paths_agree(text.as_bytes());
            }
        }
    }

    #[test]
    fn rows_not_kept_are_zero_and_errors_unchanged() {
        let good = "  -9,-257,  -25,   84,  247,   27, -120, -987,   63;\n";
        let text = good.repeat(30);
        let mut v = Vec::new();
        parse_sisfall_rows(text.as_bytes(), &mut v, |r| r % 10 == 0).unwrap();
        assert_eq!(v.len(), 30);
        for (r, row) in v.iter().enumerate() {
            let want = if r % 10 == 0 {
                [-9, -257, -25, 84, 247, 27, -120, -987, 63]
            } else {
                [0; 9]
            };
            assert_eq!(*row, want, "row {r}");
        }
        let bad = format!("{}1,2,3;\n{}", good.repeat(12), good.repeat(20));
        assert_eq!(
            parse_sisfall_rows(bad.as_bytes(), &mut v, |r| r % 10 == 0),
            Err(ParseError {
                line: 13,
                kind: LineErrorKind::WrongColumnCount { found: 3 }
            })
        );
    }

    #[test]
    fn extreme_values_parse() {
        let rows = parse("-2147483648,2147483647,0,0,0,0,0,0,-0;").unwrap();
        assert_eq!(rows[0][0], i32::MIN);
        assert_eq!(rows[0][1], i32::MAX);
    }
}
