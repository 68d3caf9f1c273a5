//! The multi-stage scene-features CSV (eval-vision --multi-stage's `OUT/MODEL/features_SPLIT.csv`,
//! read back by pipeline-run): header `image,label_fallen,<FEATURE_NAMES>`, then one row per
//! image: the image's file name, 1 if any person in it is fallen else 0, and the paper's
//! `extract_features` vector with 6 decimals (paper §"Multi Stage Detection").
//!
//! Rows go through `csv::Writer` (an image name with a comma or quote is quoted); the
//! numbers are formatted here, so the bytes do not depend on the csv crate's float format.

use std::path::{Path, PathBuf};

use crate::vision::features::FEATURE_NAMES;

#[derive(Debug, thiserror::Error)]
pub enum FeaturesError {
    #[error("cannot read {}: {error}", path.display())]
    Io {
        path: PathBuf,
        error: std::io::Error,
    },
    #[error("{}: line {line}: {reason}", file.display())]
    Row {
        file: PathBuf,
        line: u64,
        reason: String,
    },
}

/// One split's scene features: image names, 0/1 labels (1 = fallen) and feature rows.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct FeatureTable {
    pub images: Vec<String>,
    pub labels: Vec<usize>,
    pub rows: Vec<Vec<f64>>,
}

impl FeatureTable {
    pub fn len(&self) -> usize {
        self.images.len()
    }

    pub fn is_empty(&self) -> bool {
        self.images.is_empty()
    }

    /// The header row's cells.
    pub fn header() -> Vec<String> {
        let mut h = vec!["image".to_string(), "label_fallen".to_string()];
        h.extend(FEATURE_NAMES.iter().map(|s| s.to_string()));
        h
    }

    /// The CSV text (header, then one row per image; `\n` line ends).
    pub fn to_csv(&self) -> String {
        let rows =
            self.images
                .iter()
                .zip(&self.labels)
                .zip(&self.rows)
                .map(|((image, label), row)| {
                    let mut cells = vec![image.clone(), label.to_string()];
                    cells.extend(row.iter().map(|v| format!("{v:.6}")));
                    cells
                });
        super::csv_text(std::iter::once(Self::header()).chain(rows))
    }

    /// Reads a features CSV; errors name the file, the line and the field.
    pub fn read(path: &Path) -> Result<Self, FeaturesError> {
        let text = std::fs::read_to_string(path).map_err(|error| FeaturesError::Io {
            path: path.to_path_buf(),
            error,
        })?;
        Self::parse(&text, path)
    }

    /// Parses CSV text; `file` is only used in error messages.
    pub fn parse(text: &str, file: &Path) -> Result<Self, FeaturesError> {
        let err = |line: u64, reason: String| FeaturesError::Row {
            file: file.to_path_buf(),
            line,
            reason,
        };
        let mut reader = csv::ReaderBuilder::new()
            .has_headers(false)
            .flexible(true)
            .from_reader(text.as_bytes());
        let want = Self::header();
        let mut records = reader.records();
        match records.next() {
            Some(Ok(h))
                if h.iter()
                    .map(str::trim_end)
                    .eq(want.iter().map(String::as_str)) => {}
            Some(Err(e)) => return Err(err(1, e.to_string())),
            _ => {
                return Err(err(1, format!("header must be `{}`", want.join(","))));
            }
        }
        let mut table = Self::default();
        for record in records {
            let record = record.map_err(|e| {
                let line = e.position().map_or(0, |p| p.line());
                err(line, e.to_string())
            })?;
            let line = record.position().map_or(0, |p| p.line());
            if record.len() != want.len() {
                return Err(err(
                    line,
                    format!("{} columns, expected {}", record.len(), want.len()),
                ));
            }
            let label = match record[1].trim_end() {
                "0" => 0,
                "1" => 1,
                other => return Err(err(line, format!("label_fallen `{other}` is not 0 or 1"))),
            };
            let mut row = Vec::with_capacity(FEATURE_NAMES.len());
            for (name, cell) in FEATURE_NAMES.iter().zip(record.iter().skip(2)) {
                let cell = cell.trim_end();
                match cell.parse::<f64>() {
                    Ok(v) if v.is_finite() => row.push(v),
                    _ => return Err(err(line, format!("{name} `{cell}` is not a finite number"))),
                }
            }
            table.images.push(record[0].to_string());
            table.labels.push(label);
            table.rows.push(row);
        }
        Ok(table)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn table() -> FeatureTable {
        FeatureTable {
            images: vec!["a.png".into(), "odd, \"name\".jpg".into()],
            labels: vec![1, 0],
            rows: vec![
                (0..FEATURE_NAMES.len()).map(|i| i as f64 / 3.0).collect(),
                vec![0.0; FEATURE_NAMES.len()],
            ],
        }
    }

    #[test]
    fn writes_six_decimals_and_quotes_only_when_needed() {
        let text = table().to_csv();
        let mut lines = text.lines();
        assert_eq!(
            lines.next().unwrap(),
            format!("image,label_fallen,{}", FEATURE_NAMES.join(","))
        );
        assert!(
            lines
                .next()
                .unwrap()
                .starts_with("a.png,1,0.000000,0.333333,0.666667,")
        );
        assert!(
            lines
                .next()
                .unwrap()
                .starts_with("\"odd, \"\"name\"\".jpg\",0,0.000000")
        );
        assert!(text.ends_with('\n') && !text.contains('\r'));
    }

    #[test]
    fn round_trips_at_six_decimals() {
        let back = FeatureTable::parse(&table().to_csv(), Path::new("f.csv")).unwrap();
        assert_eq!(back.images, table().images);
        assert_eq!(back.labels, vec![1, 0]);
        assert!((back.rows[0][1] - 0.333333).abs() < 1e-12);
    }

    #[test]
    fn errors_name_file_line_and_field() {
        let good = table().to_csv();
        let bad_label = good.replacen("a.png,1,", "a.png,2,", 1);
        let e = FeatureTable::parse(&bad_label, Path::new("f.csv")).unwrap_err();
        assert_eq!(
            e.to_string(),
            "f.csv: line 2: label_fallen `2` is not 0 or 1"
        );
        let bad_value = good.replacen("0.333333", "nan", 1);
        let e = FeatureTable::parse(&bad_value, Path::new("f.csv")).unwrap_err();
        assert!(
            e.to_string()
                .starts_with(&format!("f.csv: line 2: {} `nan`", FEATURE_NAMES[1])),
            "{e}"
        );
        let short = format!("{}\nx.png,1,0.5\n", FeatureTable::header().join(","));
        let e = FeatureTable::parse(&short, Path::new("f.csv")).unwrap_err();
        assert!(e.to_string().contains("line 2: 3 columns"), "{e}");
        let e = FeatureTable::parse("image,label\n", Path::new("f.csv")).unwrap_err();
        assert!(
            e.to_string().starts_with("f.csv: line 1: header must be"),
            "{e}"
        );
    }

    #[test]
    fn accepts_crlf_and_blank_lines() {
        let text = table().to_csv().replace('\n', "\r\n") + "\r\n";
        let back = FeatureTable::parse(&text, Path::new("f.csv")).unwrap();
        assert_eq!(back.len(), 2);
    }
}
