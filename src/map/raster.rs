//! Map images as nav2 sees them: every pixel as 16-bit red, green, blue and alpha quanta.
//!
//! nav2 reads images with GraphicsMagick (16-bit quanta), which scales a sample `v` of an image
//! with maximum value `maxval` to `round(65535 · v / maxval)` (exactly `257 · v` for 8-bit
//! images). A grey image has red = green = blue = grey. Whether the image has an alpha channel
//! at all (`matte`) matters to nav2's trinary mode, so it is kept.
//!
//! PGM (P5 binary and P2 ASCII, 8 or 16 bit, `#` comments anywhere in the header, as written
//! by GIMP and map_saver) is parsed here so that odd maximum values are scaled exactly; PNG
//! (grey, grey+alpha, RGB, RGBA, palette) goes through the `image` crate.

use super::MapError;

/// A decoded image, row 0 at the top (as stored in the file).
#[derive(Debug, Clone, PartialEq)]
pub struct Raster {
    pub width: usize,
    pub height: usize,
    /// Row-major `[r, g, b, a]` quanta in 0..=65535; `a` = 65535 is fully opaque.
    pub pixels: Vec<[u16; 4]>,
    /// The image has an alpha channel (GraphicsMagick's `matte()`).
    pub has_alpha: bool,
}

impl Raster {
    pub fn pixel(&self, col: usize, row: usize) -> [u16; 4] {
        self.pixels[row * self.width + col]
    }
}

/// Decodes PGM or PNG bytes (recognised by their magic numbers, not by the file name).
pub fn decode_image(bytes: &[u8]) -> Result<Raster, MapError> {
    if bytes.starts_with(b"P5") || bytes.starts_with(b"P2") {
        decode_pgm(bytes)
    } else if bytes.starts_with(b"\x89PNG") {
        decode_png(bytes)
    } else {
        Err(MapError::Decode(
            "not a PGM (P5/P2) or PNG image (unrecognised magic number)".into(),
        ))
    }
}

fn decode_png(bytes: &[u8]) -> Result<Raster, MapError> {
    let img = image::load_from_memory_with_format(bytes, image::ImageFormat::Png)
        .map_err(|e| MapError::Decode(format!("invalid PNG: {e}")))?;
    let has_alpha = img.color().has_alpha();
    let rgba = img.to_rgba16();
    let (w, h) = rgba.dimensions();
    Ok(Raster {
        width: w as usize,
        height: h as usize,
        pixels: rgba.pixels().map(|p| p.0).collect(),
        has_alpha,
    })
}

/// Reads one header token, skipping whitespace and `#` comments (which run to the end of the
/// line). Returns the token and the position just after it.
fn header_token(bytes: &[u8], mut pos: usize) -> Option<(&[u8], usize)> {
    loop {
        while pos < bytes.len() && bytes[pos].is_ascii_whitespace() {
            pos += 1;
        }
        if pos < bytes.len() && bytes[pos] == b'#' {
            while pos < bytes.len() && bytes[pos] != b'\n' && bytes[pos] != b'\r' {
                pos += 1;
            }
            continue;
        }
        break;
    }
    let start = pos;
    while pos < bytes.len() && !bytes[pos].is_ascii_whitespace() && bytes[pos] != b'#' {
        pos += 1;
    }
    (pos > start).then(|| (&bytes[start..pos], pos))
}

fn header_number(bytes: &[u8], pos: usize, what: &str) -> Result<(usize, usize), MapError> {
    let (tok, next) = header_token(bytes, pos)
        .ok_or_else(|| MapError::Decode(format!("PGM header ends before the {what}")))?;
    let text = std::str::from_utf8(tok).unwrap_or("?");
    let n = text
        .parse::<usize>()
        .map_err(|_| MapError::Decode(format!("PGM {what} '{text}' is not a whole number")))?;
    Ok((n, next))
}

/// Parses a PGM image (P5 binary or P2 ASCII).
pub fn decode_pgm(bytes: &[u8]) -> Result<Raster, MapError> {
    let binary = bytes.starts_with(b"P5");
    let (width, p) = header_number(bytes, 2, "width")?;
    let (height, p) = header_number(bytes, p, "height")?;
    let (maxval, p) = header_number(bytes, p, "maximum value")?;
    if width == 0 || height == 0 {
        return Err(MapError::Decode(format!(
            "PGM size {width}x{height} is empty"
        )));
    }
    if !(1..=65535).contains(&maxval) {
        return Err(MapError::Decode(format!(
            "PGM maximum value {maxval} is outside 1..65535"
        )));
    }
    let n = width
        .checked_mul(height)
        .filter(|n| *n <= 1 << 30)
        .ok_or_else(|| MapError::Decode(format!("PGM size {width}x{height} is too large")))?;
    // Reserve only what the file can hold: a header may claim 2³⁰ pixels in a few bytes.
    let mut samples = Vec::with_capacity(n.min(bytes.len()));
    if binary {
        // Exactly one whitespace byte separates the maximum value from the raster.
        let start = p + 1;
        let bytes_per = if maxval < 256 { 1 } else { 2 };
        let need = n * bytes_per;
        let data = bytes.get(start..).unwrap_or(&[]);
        if data.len() < need {
            return Err(MapError::Decode(format!(
                "PGM raster is truncated: {width}x{height} needs {need} bytes, the file has {}",
                data.len()
            )));
        }
        if bytes_per == 1 {
            samples.extend(data[..need].iter().map(|&b| b as usize));
        } else {
            samples.extend(
                data[..need]
                    .chunks_exact(2)
                    .map(|c| u16::from_be_bytes([c[0], c[1]]) as usize),
            );
        }
    } else {
        let mut pos = p;
        for i in 0..n {
            let (v, next) = header_number(bytes, pos, "sample").map_err(|_| {
                MapError::Decode(format!(
                    "PGM (P2) has {i} samples, {width}x{height} needs {n}"
                ))
            })?;
            samples.push(v);
            pos = next;
        }
    }
    let mut pixels = Vec::with_capacity(n);
    for (i, &v) in samples.iter().enumerate() {
        if v > maxval {
            return Err(MapError::Decode(format!(
                "PGM sample {v} at row {}, column {} exceeds the maximum value {maxval}",
                i / width,
                i % width
            )));
        }
        let q = scale_to_quantum(v, maxval);
        pixels.push([q, q, q, u16::MAX]);
    }
    Ok(Raster {
        width,
        height,
        pixels,
        has_alpha: false,
    })
}

/// GraphicsMagick's scaling of a `maxval`-based sample to a 16-bit quantum (rounded).
fn scale_to_quantum(v: usize, maxval: usize) -> u16 {
    ((v as u64 * 65535 + maxval as u64 / 2) / maxval as u64) as u16
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn pgm_with_comments_everywhere() {
        let mut bytes = b"P5\n# made by hand\n3 # width\n2\n# maxval next\n255\n".to_vec();
        bytes.extend([0u8, 127, 255, 254, 1, 205]);
        let r = decode_pgm(&bytes).unwrap();
        assert_eq!((r.width, r.height), (3, 2));
        assert_eq!(r.pixel(0, 0), [0, 0, 0, 65535]);
        assert_eq!(r.pixel(1, 0)[0], 127 * 257);
        assert_eq!(r.pixel(2, 1)[0], 205 * 257);
        assert!(!r.has_alpha);
    }

    #[test]
    fn pgm_ascii_and_16_bit_and_odd_maxval() {
        let r = decode_pgm(b"P2 2 1 100\n0 100\n").unwrap();
        assert_eq!(r.pixel(1, 0)[0], 65535);
        let mut b = b"P5 1 1 65535\n".to_vec();
        b.extend(1000u16.to_be_bytes());
        assert_eq!(decode_pgm(&b).unwrap().pixel(0, 0)[0], 1000);
        // 50 of 100 is half the quantum range, rounded.
        assert_eq!(decode_pgm(b"P2 1 1 100 50").unwrap().pixel(0, 0)[0], 32768);
    }

    #[test]
    fn truncated_and_garbage_pgm_are_errors() {
        let e = decode_pgm(b"P5 4 4 255\n\x00\x00").unwrap_err();
        assert!(e.to_string().contains("truncated"), "{e}");
        let e = decode_pgm(b"P5 4 x 255\n").unwrap_err();
        assert!(e.to_string().contains("height"), "{e}");
        let e = decode_image(b"GIF89a").unwrap_err();
        assert!(e.to_string().contains("magic"), "{e}");
    }
}
