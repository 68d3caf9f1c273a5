//! The Ultralytics YOLO dataset format: `data.yaml` and `labels/*.txt`, read by eval-vision
//! (one split's images with their ground truth) and written by yolo-convert.

use std::path::{Path, PathBuf};

use serde::Serialize;

use super::images::{ListError, list_images};

#[derive(Debug, thiserror::Error, PartialEq)]
pub enum DatasetError {
    #[error("not valid YAML: {0}")]
    Yaml(String),
    #[error("`names` is missing or is neither a list nor a map of id: name")]
    Names,
    #[error("split {0:?} is not listed")]
    NoSplit(String),
    #[error(
        "`path: {path}` names no folder ({} does not exist; a relative path is taken from the \
         YAML's folder, and without `path` the YAML's folder is the root)",
        resolved.display()
    )]
    MissingRoot { path: String, resolved: PathBuf },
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

    /// The dataset root: `path` if absolute, else relative to the YAML's folder; without
    /// `path`, the YAML's own folder. A `path` that is not a folder is an error, as in
    /// Ultralytics: evaluating whatever lies beside the YAML instead would score another
    /// dataset than the one named.
    pub fn root(&self, yaml_dir: &Path) -> Result<PathBuf, DatasetError> {
        let Some(p) = &self.path else {
            return Ok(yaml_dir.to_path_buf());
        };
        let root = if Path::new(p).is_absolute() {
            PathBuf::from(p)
        } else {
            yaml_dir.join(p)
        };
        if root.is_dir() {
            Ok(root)
        } else {
            Err(DatasetError::MissingRoot {
                path: p.clone(),
                resolved: root,
            })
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

/// Ultralytics' `data.yaml` for a dataset at `root` (absolute) with `images/{train,val,test}`
/// and class `names`; `comment` is the first line's text.
pub fn data_yaml_text(root: &Path, names: &[&str], comment: &str) -> String {
    use std::fmt::Write;
    let path = root.display().to_string().replace('\'', "''");
    let mut s = format!(
        "# {comment}\npath: '{path}'\ntrain: images/train\nval: images/val\ntest: images/test\nnames:\n"
    );
    for (i, n) in names.iter().enumerate() {
        let _ = writeln!(s, "  {i}: {n}");
    }
    s
}

/// Errors reading a dataset split; each names the file or folder.
#[derive(Debug, thiserror::Error)]
pub enum SplitError {
    #[error("cannot read {}", path.display())]
    Read {
        path: PathBuf,
        #[source]
        error: std::io::Error,
    },
    #[error("invalid {}", path.display())]
    Invalid {
        path: PathBuf,
        #[source]
        error: DatasetError,
    },
    #[error("{}: split {split:?} folder {} does not exist", data.display(), dir.display())]
    MissingFolder {
        data: PathBuf,
        split: String,
        dir: PathBuf,
    },
    #[error("{}: split {split:?} has no images", data.display())]
    NoImages { data: PathBuf, split: String },
    #[error(transparent)]
    List(#[from] ListError),
    #[error("label {} refers to a missing image (no {stem} in {})", label.display(), dir.display())]
    OrphanLabel {
        label: PathBuf,
        stem: String,
        dir: PathBuf,
    },
    #[error("image {} does not decode", path.display())]
    Image {
        path: PathBuf,
        #[source]
        error: image::ImageError,
    },
    #[error("invalid label file {}", path.display())]
    Label {
        path: PathBuf,
        #[source]
        error: DatasetError,
    },
}

/// One image of a split with its ground truth.
#[derive(Debug, Clone, PartialEq)]
pub struct SplitImage {
    pub path: PathBuf,
    pub width: u32,
    pub height: u32,
    pub labels: Vec<YoloLabel>,
}

impl SplitImage {
    /// The image's file name (what detections and feature rows are keyed by).
    pub fn file_name(&self) -> String {
        self.path
            .file_name()
            .map(|n| n.to_string_lossy().into_owned())
            .unwrap_or_default()
    }

    /// Whether any ground-truth box has class `class`.
    pub fn has_class(&self, class: usize) -> bool {
        self.labels.iter().any(|l| l.class == class)
    }
}

/// A dataset: its `data.yaml` parsed, and where it lies.
#[derive(Debug, Clone)]
pub struct Dataset {
    pub yaml_path: PathBuf,
    pub yaml: DataYaml,
}

impl Dataset {
    pub fn open(data: &Path) -> Result<Self, SplitError> {
        let text = std::fs::read_to_string(data).map_err(|error| SplitError::Read {
            path: data.to_path_buf(),
            error,
        })?;
        let yaml = parse_data_yaml(&text).map_err(|error| SplitError::Invalid {
            path: data.to_path_buf(),
            error,
        })?;
        Ok(Self {
            yaml_path: data.to_path_buf(),
            yaml,
        })
    }

    pub fn names(&self) -> &[String] {
        &self.yaml.names
    }

    /// The images of `split` sorted by path within each folder (sizes read from their
    /// headers), with their labels, the first `limit` if given. A label without an image is an
    /// error (a moved or deleted image); an image without a label has no objects.
    pub fn load_split(
        &self,
        split: &str,
        limit: Option<usize>,
    ) -> Result<Vec<SplitImage>, SplitError> {
        let data = &self.yaml_path;
        let nc = self.yaml.names.len();
        let root = self
            .yaml
            .root(data.parent().unwrap_or(Path::new(".")))
            .map_err(|error| SplitError::Invalid {
                path: data.clone(),
                error,
            })?;
        let folders = self
            .yaml
            .split(split)
            .map_err(|error| SplitError::Invalid {
                path: data.clone(),
                error,
            })?;
        let mut out = Vec::new();
        for rel in folders {
            let dir = root.join(rel);
            if !dir.is_dir() {
                return Err(SplitError::MissingFolder {
                    data: data.clone(),
                    split: split.to_string(),
                    dir,
                });
            }
            let images = list_images(&dir)?;
            check_no_orphan_labels(&dir, &images)?;
            for img in images {
                out.push(read_split_image(img, nc)?);
            }
        }
        if let Some(n) = limit {
            out.truncate(n);
        }
        if out.is_empty() {
            return Err(SplitError::NoImages {
                data: data.clone(),
                split: split.to_string(),
            });
        }
        Ok(out)
    }
}

fn check_no_orphan_labels(dir: &Path, images: &[PathBuf]) -> Result<(), SplitError> {
    let label_dir = label_path_for_image(&dir.join("x.png"))
        .parent()
        .map(Path::to_path_buf);
    let Some(ld) = label_dir.filter(|d| d.is_dir() && *d != dir) else {
        return Ok(());
    };
    let stems: std::collections::BTreeSet<_> =
        images.iter().filter_map(|i| i.file_stem()).collect();
    let labels = super::images::list_files(&ld)?;
    for l in labels
        .iter()
        .filter(|p| p.extension().is_some_and(|e| e == "txt"))
    {
        if !l.file_stem().is_some_and(|s| stems.contains(s)) {
            return Err(SplitError::OrphanLabel {
                label: l.clone(),
                stem: l
                    .file_stem()
                    .unwrap_or_default()
                    .to_string_lossy()
                    .into_owned(),
                dir: dir.to_path_buf(),
            });
        }
    }
    Ok(())
}

fn read_split_image(path: PathBuf, nc: usize) -> Result<SplitImage, SplitError> {
    let image_err = |error| SplitError::Image {
        path: path.clone(),
        error,
    };
    let (width, height) = image::ImageReader::open(&path)
        .map_err(|error| SplitError::Read {
            path: path.clone(),
            error,
        })?
        .with_guessed_format()
        .map_err(|error| SplitError::Read {
            path: path.clone(),
            error,
        })?
        .into_dimensions()
        .map_err(image_err)?;
    let lp = label_path_for_image(&path);
    let labels = if lp.is_file() {
        let t = std::fs::read_to_string(&lp).map_err(|error| SplitError::Read {
            path: lp.clone(),
            error,
        })?;
        parse_yolo_labels(&t, nc).map_err(|error| SplitError::Label {
            path: lp.clone(),
            error,
        })?
    } else {
        Vec::new()
    };
    Ok(SplitImage {
        path,
        width,
        height,
        labels,
    })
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

    #[test]
    fn loads_a_split_and_refuses_orphan_labels() {
        let dir = tempfile::tempdir().unwrap();
        let d = dir.path();
        std::fs::create_dir_all(d.join("images/test")).unwrap();
        std::fs::create_dir_all(d.join("labels/test")).unwrap();
        for (name, w) in [("b.png", 4), ("a.png", 6)] {
            image::RgbImage::new(w, 3)
                .save(d.join("images/test").join(name))
                .unwrap();
        }
        std::fs::write(d.join("labels/test/a.txt"), "1 0.5 0.5 0.5 0.5\n").unwrap();
        let yaml = data_yaml_text(d, &["fallen", "not_fallen"], "test");
        assert!(yaml.starts_with("# test\npath: '"));
        assert!(yaml.ends_with("names:\n  0: fallen\n  1: not_fallen\n"));
        std::fs::write(d.join("data.yaml"), &yaml).unwrap();
        let ds = Dataset::open(&d.join("data.yaml")).unwrap();
        assert_eq!(ds.names(), ["fallen", "not_fallen"]);
        let split = ds.load_split("test", None).unwrap();
        assert_eq!(split.len(), 2);
        assert_eq!(split[0].file_name(), "a.png");
        assert_eq!((split[0].width, split[0].height), (6, 3));
        assert!(split[0].has_class(1) && !split[0].has_class(0));
        assert!(split[1].labels.is_empty());
        assert_eq!(ds.load_split("test", Some(1)).unwrap().len(), 1);
        assert!(matches!(
            ds.load_split("train", None),
            Err(SplitError::MissingFolder { .. })
        ));
        std::fs::write(d.join("labels/test/ghost.txt"), "").unwrap();
        let e = ds.load_split("test", None).unwrap_err();
        assert!(
            e.to_string()
                .contains("ghost.txt refers to a missing image"),
            "{e}"
        );
    }
}
