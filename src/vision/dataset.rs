//! The Ultralytics YOLO dataset format: `data.yaml` and `labels/*.txt`.

use std::path::{Path, PathBuf};

use serde::Serialize;

#[derive(Debug, thiserror::Error, PartialEq)]
pub enum DatasetError {
    #[error("not valid YAML: {0}")]
    Yaml(String),
    #[error("`names` is missing or is neither a list nor a map of id: name")]
    Names,
    #[error("split {0:?} is not listed")]
    NoSplit(String),
    #[error("line {line}: {reason}")]
    Label { line: usize, reason: String },
}

/// The parts of `data.yaml` eval-vision uses.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct DataYaml {
    pub path: Option<String>,
    /// Split name → image folders (relative to `path`, or absolute).
    pub splits: Vec<(String, Vec<String>)>,
    pub names: Vec<String>,
}

fn as_strings(v: &serde_yaml_ng::Value) -> Vec<String> {
    match v {
        serde_yaml_ng::Value::String(s) => vec![s.clone()],
        serde_yaml_ng::Value::Sequence(seq) => seq
            .iter()
            .filter_map(|x| x.as_str().map(str::to_string))
            .collect(),
        _ => Vec::new(),
    }
}

/// Parses `data.yaml` (`path`, `train`/`val`/`test` as a string or a list, `names` as a list or
/// an `id: name` map).
pub fn parse_data_yaml(text: &str) -> Result<DataYaml, DatasetError> {
    let v: serde_yaml_ng::Value =
        serde_yaml_ng::from_str(text).map_err(|e| DatasetError::Yaml(e.to_string()))?;
    let path = v.get("path").and_then(|p| p.as_str()).map(str::to_string);
    let mut splits = Vec::new();
    for s in ["train", "val", "test"] {
        if let Some(x) = v.get(s) {
            let list = as_strings(x);
            if !list.is_empty() {
                splits.push((s.to_string(), list));
            }
        }
    }
    let names = match v.get("names") {
        Some(serde_yaml_ng::Value::Sequence(seq)) => seq
            .iter()
            .map(|x| x.as_str().map(str::to_string).ok_or(DatasetError::Names))
            .collect::<Result<Vec<_>, _>>()?,
        Some(serde_yaml_ng::Value::Mapping(m)) => {
            let mut pairs: Vec<(u64, String)> = m
                .iter()
                .map(|(k, v)| {
                    let id = k
                        .as_u64()
                        .or_else(|| k.as_str().and_then(|s| s.parse().ok()))
                        .ok_or(DatasetError::Names)?;
                    let name = v.as_str().ok_or(DatasetError::Names)?.to_string();
                    Ok((id, name))
                })
                .collect::<Result<_, DatasetError>>()?;
            pairs.sort();
            if pairs.iter().enumerate().any(|(i, p)| p.0 != i as u64) {
                return Err(DatasetError::Names);
            }
            pairs.into_iter().map(|p| p.1).collect()
        }
        _ => return Err(DatasetError::Names),
    };
    Ok(DataYaml {
        path,
        splits,
        names,
    })
}

impl DataYaml {
    /// The image folders of a split.
    pub fn split(&self, name: &str) -> Result<&[String], DatasetError> {
        self.splits
            .iter()
            .find(|(s, _)| s == name)
            .map(|(_, v)| v.as_slice())
            .ok_or_else(|| DatasetError::NoSplit(name.to_string()))
    }

    /// The dataset root: `path` if absolute, else relative to the YAML's folder; when that
    /// folder does not exist (a moved dataset) the YAML's own folder.
    pub fn root(&self, yaml_dir: &Path) -> PathBuf {
        match &self.path {
            Some(p) if Path::new(p).is_absolute() && Path::new(p).is_dir() => PathBuf::from(p),
            Some(p) if !Path::new(p).is_absolute() && yaml_dir.join(p).is_dir() => yaml_dir.join(p),
            _ => yaml_dir.to_path_buf(),
        }
    }
}

/// Ultralytics' `img2label_paths`: the last `/images/` becomes `/labels/`, the extension
/// `.txt`.
pub fn label_path_for_image(image: &Path) -> PathBuf {
    let s = image.to_string_lossy();
    let sep = std::path::MAIN_SEPARATOR;
    let needle = format!("{sep}images{sep}");
    let replaced = match s.rfind(&needle) {
        Some(i) => format!("{}{sep}labels{sep}{}", &s[..i], &s[i + needle.len()..]),
        None => s.to_string(),
    };
    PathBuf::from(replaced).with_extension("txt")
}

/// One YOLO label row.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct YoloLabel {
    pub class: usize,
    pub xc: f64,
    pub yc: f64,
    pub w: f64,
    pub h: f64,
}

impl YoloLabel {
    /// `x1 y1 x2 y2` in pixels of a `w × h` image.
    pub fn to_xyxy(&self, w: u32, h: u32) -> [f64; 4] {
        let (w, h) = (f64::from(w), f64::from(h));
        [
            (self.xc - self.w / 2.0) * w,
            (self.yc - self.h / 2.0) * h,
            (self.xc + self.w / 2.0) * w,
            (self.yc + self.h / 2.0) * h,
        ]
    }
}

/// Parses a YOLO label file with Ultralytics' checks (5 columns, values ≥ 0, coordinates ≤ 1,
/// class < `nc`); exact duplicate rows are dropped as Ultralytics does.
pub fn parse_yolo_labels(text: &str, nc: usize) -> Result<Vec<YoloLabel>, DatasetError> {
    let mut out: Vec<YoloLabel> = Vec::new();
    for (i, line) in text.lines().enumerate() {
        let err = |reason: String| DatasetError::Label {
            line: i + 1,
            reason,
        };
        let f: Vec<&str> = line.split_whitespace().collect();
        if f.is_empty() {
            continue;
        }
        if f.len() != 5 {
            return Err(err(format!(
                "expected 5 columns (class xc yc w h), found {}",
                f.len()
            )));
        }
        let v: Vec<f64> = f
            .iter()
            .map(|x| {
                x.parse::<f64>()
                    .ok()
                    .filter(|v| v.is_finite())
                    .ok_or_else(|| err(format!("{x:?} is not a number")))
            })
            .collect::<Result<_, _>>()?;
        if v.iter().any(|x| *x < 0.0) {
            return Err(err("negative value".into()));
        }
        if v[1..].iter().any(|x| *x > 1.0) {
            return Err(err("coordinate > 1 (labels must be normalised)".into()));
        }
        if v[0].fract() != 0.0 || v[0] as usize >= nc {
            return Err(err(format!(
                "class {} is not below the dataset's {nc} classes",
                f[0]
            )));
        }
        let label = YoloLabel {
            class: v[0] as usize,
            xc: v[1],
            yc: v[2],
            w: v[3],
            h: v[4],
        };
        if !out.contains(&label) {
            out.push(label);
        }
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn reads_data_yaml_with_map_and_list_names() {
        let y = parse_data_yaml(
            "path: /d\ntrain: images/train\nval: [images/val]\nnames:\n  0: fallen\n  1: not_fallen\n",
        )
        .unwrap();
        assert_eq!(y.names, vec!["fallen", "not_fallen"]);
        assert_eq!(y.split("val").unwrap(), ["images/val"]);
        assert!(y.split("test").is_err());
        let y = parse_data_yaml("test: t\nnames: [a, b]\n").unwrap();
        assert_eq!(y.names, vec!["a", "b"]);
        assert_eq!(parse_data_yaml("names: 3\n"), Err(DatasetError::Names));
    }

    #[test]
    fn label_paths_and_rows() {
        let p = label_path_for_image(Path::new("/x/images/test/a.b.png"));
        assert_eq!(p, PathBuf::from("/x/labels/test/a.b.txt"));
        let l = parse_yolo_labels("0 0.5 0.5 0.2 0.4\n0 0.5 0.5 0.2 0.4\n", 2).unwrap();
        assert_eq!(l.len(), 1);
        assert_eq!(l[0].to_xyxy(100, 50), [40.0, 15.0, 60.0, 35.0]);
        let e = parse_yolo_labels("0 0.5 0.5 0.2\n", 2).unwrap_err();
        assert!(e.to_string().starts_with("line 1: expected 5 columns"));
        assert!(
            parse_yolo_labels("\n2 0.5 0.5 0.2 0.2\n", 2)
                .unwrap_err()
                .to_string()
                .starts_with("line 2")
        );
    }
}
