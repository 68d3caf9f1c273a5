//! The E-FPDS → Ultralytics YOLO conversion of yolo-convert (paper §"Vision-based Fallen
//! People Detection", Table `tab:fallen_count`): find the images of the mapped split folders,
//! convert each (optionally resized) with its annotation rows, and gather the report and the
//! split table. Writing the files is the caller's.

use std::path::{Path, PathBuf};

use rayon::prelude::*;
use serde::Serialize;

use super::efpds::{
    RowIssue, SplitCounts, SplitMap, YOLO_NAMES, convert_box, parse_annotation,
    ultralytics_label_check,
};
use super::preprocess::{self, ResizeMode};
use crate::formats::images::{ListError, is_image, list_files};

#[derive(Debug, thiserror::Error)]
pub enum ConvertError {
    #[error("E-FPDS root {} is not a folder", .0.display())]
    NoRoot(PathBuf),
    #[error(
        "E-FPDS folder {} is missing (the split map names split{folder}; see --train/--val/--test)",
        dir.display()
    )]
    MissingFolder { dir: PathBuf, folder: u32 },
    #[error(transparent)]
    List(#[from] ListError),
    #[error(
        "annotation {} refers to a missing image (no {stem}.png/.jpg beside it)",
        txt.display()
    )]
    OrphanAnnotation { txt: PathBuf, stem: String },
    #[error("cannot read {}", path.display())]
    Read {
        path: PathBuf,
        #[source]
        error: std::io::Error,
    },
    #[error("image {} does not decode", .0.display())]
    Decode(PathBuf),
    #[error("cannot encode {}", path.display())]
    Encode {
        path: PathBuf,
        #[source]
        error: image::ImageError,
    },
}

/// One image to convert.
#[derive(Debug, Clone, PartialEq)]
pub struct Job {
    pub folder: u32,
    pub split: &'static str,
    pub image: PathBuf,
    pub annotation: Option<PathBuf>,
}

/// One converted image: the files to write (paths relative to the dataset root) and what was
/// found on the way.
#[derive(Debug, Clone)]
pub struct Converted {
    pub split: &'static str,
    pub image_rel: String,
    pub image_bytes: Vec<u8>,
    pub label_rel: String,
    pub label_text: String,
    pub classes: Vec<usize>,
    pub row_issues: Vec<RowIssue>,
    pub violations: Vec<String>,
    pub clipped: usize,
    pub dropped_after_clip: usize,
}

#[derive(Debug, Clone, Serialize)]
pub struct FileIssue {
    pub file: String,
    pub line: usize,
    pub reason: String,
}

#[derive(Debug, Clone, Serialize)]
pub struct LabelViolation {
    pub file: String,
    pub reason: String,
}

/// `conversion_report.json`.
#[derive(Debug, Clone, Serialize)]
pub struct Report {
    pub images: usize,
    pub boxes_written: usize,
    pub rows_dropped: Vec<FileIssue>,
    pub label_check_violations: Vec<LabelViolation>,
    pub boxes_clipped: usize,
    pub boxes_empty_after_clipping: usize,
    pub images_without_annotation: Vec<String>,
    pub folders_skipped: Vec<String>,
}

/// A finished conversion: every image's files, the report, the split table, the warnings
/// (in job order) and the annotation files read.
#[derive(Debug, Clone)]
pub struct Conversion {
    pub converted: Vec<Converted>,
    pub report: Report,
    pub counts: Vec<SplitCounts>,
    pub warnings: Vec<String>,
    pub annotations: Vec<PathBuf>,
}

/// The images of every mapped `splitN` folder under `input` (sorted by path) with their
/// annotations, and the sub-folders not in the map (skipped).
pub fn collect_jobs(input: &Path, map: &SplitMap) -> Result<(Vec<Job>, Vec<String>), ConvertError> {
    if !input.is_dir() {
        return Err(ConvertError::NoRoot(input.to_path_buf()));
    }
    let mut jobs = Vec::new();
    for folder in map.folders() {
        let Some(split) = map.split_of(folder) else {
            continue;
        };
        let dir = input.join(format!("split{folder}"));
        if !dir.is_dir() {
            return Err(ConvertError::MissingFolder { dir, folder });
        }
        let files = list_files(&dir)?;
        let images: Vec<&PathBuf> = files.iter().filter(|p| is_image(p)).collect();
        for txt in files
            .iter()
            .filter(|p| p.extension().is_some_and(|e| e == "txt"))
        {
            if !images.iter().any(|i| i.with_extension("txt") == *txt) {
                return Err(ConvertError::OrphanAnnotation {
                    txt: txt.clone(),
                    stem: txt.file_stem().unwrap_or_default().to_string_lossy().into(),
                });
            }
        }
        for img in images {
            let ann = img.with_extension("txt");
            jobs.push(Job {
                folder,
                split,
                image: img.clone(),
                annotation: ann.is_file().then_some(ann),
            });
        }
    }
    let mut skipped = Vec::new();
    if let Ok(entries) = std::fs::read_dir(input) {
        let mut names: Vec<String> = entries
            .flatten()
            .filter(|e| e.path().is_dir())
            .map(|e| e.file_name().to_string_lossy().into_owned())
            .collect();
        names.sort();
        for n in names {
            let num = n.strip_prefix("split").and_then(|x| x.parse::<u32>().ok());
            if num.is_none_or(|k| map.split_of(k).is_none()) {
                skipped.push(n);
            }
        }
    }
    Ok((jobs, skipped))
}

/// Converts one image and its annotation: rows to normalised YOLO rows (boxes mapped through
/// the resize and clipped), Ultralytics' label check, the image copied or resized to PNG.
pub fn convert_one(
    job: &Job,
    target: Option<(u32, u32)>,
    mode: ResizeMode,
) -> Result<Converted, ConvertError> {
    let name = |p: Option<&std::ffi::OsStr>| p.map(|s| s.to_string_lossy().into_owned());
    let stem = name(job.image.file_stem()).unwrap_or_default();
    let ext = name(job.image.extension()).unwrap_or_default();
    let read_err = |path: &Path| {
        let path = path.to_path_buf();
        move |error| ConvertError::Read { path, error }
    };
    let bytes = std::fs::read(&job.image).map_err(read_err(&job.image))?;
    let decode_err = || ConvertError::Decode(job.image.clone());
    let (w, h, decoded) = if target.is_some() {
        let img = image::load_from_memory(&bytes)
            .map_err(|_| decode_err())?
            .to_rgb8();
        (img.width(), img.height(), Some(img))
    } else {
        let (w, h) = image::ImageReader::new(std::io::Cursor::new(&bytes))
            .with_guessed_format()
            .ok()
            .and_then(|r| r.into_dimensions().ok())
            .ok_or_else(decode_err)?;
        (w, h, None)
    };
    let text = match &job.annotation {
        Some(p) => std::fs::read_to_string(p).map_err(read_err(p))?,
        None => String::new(),
    };
    let parsed = parse_annotation(&text, w, h);
    let plan = preprocess::plan_resize(w, h, target, mode);
    let mut rows = Vec::new();
    let (mut clipped, mut dropped_after_clip) = (0, 0);
    for b in &parsed.boxes {
        match convert_box(b, &plan) {
            Some(c) => {
                clipped += usize::from(c.clipped);
                rows.push(c.row.format());
            }
            None => dropped_after_clip += 1,
        }
    }
    let (kept, violations) = ultralytics_label_check(&rows, YOLO_NAMES.len());
    let classes = kept
        .iter()
        .filter_map(|r| r.split_whitespace().next()?.parse().ok())
        .collect();
    let prefix = format!("{}/split{}_{stem}", job.split, job.folder);
    let (image_rel, image_bytes) = match decoded {
        Some(img) => {
            let out = preprocess::apply_plan(&img, &plan);
            let mut buf = std::io::Cursor::new(Vec::new());
            out.write_to(&mut buf, image::ImageFormat::Png)
                .map_err(|error| ConvertError::Encode {
                    path: job.image.clone(),
                    error,
                })?;
            (format!("images/{prefix}.png"), buf.into_inner())
        }
        None => (format!("images/{prefix}.{ext}"), bytes),
    };
    let mut label_text = kept.join("\n");
    if !label_text.is_empty() {
        label_text.push('\n');
    }
    Ok(Converted {
        split: job.split,
        image_rel,
        image_bytes,
        label_rel: format!("labels/{prefix}.txt"),
        label_text,
        classes,
        row_issues: parsed.issues,
        violations,
        clipped,
        dropped_after_clip,
    })
}

/// Converts every job in parallel (`on_image` after each) and gathers the report.
pub fn convert_all(
    jobs: &[Job],
    skipped: Vec<String>,
    target: Option<(u32, u32)>,
    mode: ResizeMode,
    on_image: &(dyn Fn() + Sync),
) -> Result<Conversion, ConvertError> {
    let converted: Vec<Converted> = jobs
        .par_iter()
        .map(|j| {
            let r = convert_one(j, target, mode);
            on_image();
            r
        })
        .collect::<Result<_, _>>()?;
    let mut counts: Vec<SplitCounts> = ["train", "val", "test"]
        .iter()
        .map(|s| SplitCounts::new(s))
        .collect();
    let mut report = Report {
        images: converted.len(),
        boxes_written: 0,
        rows_dropped: Vec::new(),
        label_check_violations: Vec::new(),
        boxes_clipped: 0,
        boxes_empty_after_clipping: 0,
        images_without_annotation: Vec::new(),
        folders_skipped: skipped,
    };
    let (mut warnings, mut annotations) = (Vec::new(), Vec::new());
    for (job, r) in jobs.iter().zip(&converted) {
        let ann = job.image.with_extension("txt");
        match &job.annotation {
            Some(a) => annotations.push(a.clone()),
            None => {
                warnings.push(format!(
                    "{} has no annotation {}: counted as no person",
                    job.image.display(),
                    ann.display()
                ));
                report
                    .images_without_annotation
                    .push(job.image.display().to_string());
            }
        }
        for issue in &r.row_issues {
            warnings.push(format!(
                "{}:{}: {} (row dropped)",
                ann.display(),
                issue.line,
                issue.reason
            ));
            report.rows_dropped.push(FileIssue {
                file: ann.display().to_string(),
                line: issue.line,
                reason: issue.reason.clone(),
            });
        }
        for v in &r.violations {
            warnings.push(format!("{}: label check: {v}", r.label_rel));
            report.label_check_violations.push(LabelViolation {
                file: r.label_rel.clone(),
                reason: v.clone(),
            });
        }
        report.boxes_clipped += r.clipped;
        report.boxes_empty_after_clipping += r.dropped_after_clip;
        report.boxes_written += r.classes.len();
        if let Some(c) = counts.iter_mut().find(|c| c.split == r.split) {
            c.add_image(&r.classes);
        }
    }
    Ok(Conversion {
        converted,
        report,
        counts,
        warnings,
        annotations,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn efpds(root: &Path) {
        for (rel, ann) in [
            ("split1/a.png", Some("1 10 30 5 25\n-1 0 8 0 8\n")),
            ("split1/b.png", None),
            ("split2/c.png", Some("1 1 2 3\n")),
        ] {
            let p = root.join(rel);
            std::fs::create_dir_all(p.parent().unwrap()).unwrap();
            image::RgbImage::new(40, 30).save(&p).unwrap();
            if let Some(a) = ann {
                std::fs::write(p.with_extension("txt"), a).unwrap();
            }
        }
        std::fs::create_dir_all(root.join("other")).unwrap();
    }

    fn map() -> SplitMap {
        SplitMap {
            train: vec![1],
            val: vec![],
            test: vec![2],
        }
    }

    #[test]
    fn converts_a_small_tree_and_reports_issues() {
        let dir = tempfile::tempdir().unwrap();
        efpds(dir.path());
        let (jobs, skipped) = collect_jobs(dir.path(), &map()).unwrap();
        assert_eq!(jobs.len(), 3);
        assert_eq!(skipped, ["other"]);
        let ticks = std::sync::atomic::AtomicUsize::new(0);
        let c = convert_all(&jobs, skipped, None, ResizeMode::Letterbox, &|| {
            ticks.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
        })
        .unwrap();
        assert_eq!(ticks.into_inner(), 3);
        assert_eq!(c.converted[0].label_rel, "labels/train/split1_a.txt");
        assert_eq!(
            c.converted[0].label_text,
            "0 0.500000 0.500000 0.500000 0.666667\n1 0.100000 0.133333 0.200000 0.266667\n"
        );
        assert_eq!(c.report.boxes_written, 2);
        assert_eq!(c.report.images_without_annotation.len(), 1);
        assert_eq!(c.report.rows_dropped.len(), 1);
        assert_eq!(c.annotations.len(), 2);
        assert_eq!(c.warnings.len(), 2);
        assert!(
            c.warnings[1].contains("split2/c.txt:1:"),
            "{:?}",
            c.warnings
        );
        let resized = convert_one(&jobs[0], Some((20, 20)), ResizeMode::Letterbox).unwrap();
        assert_eq!(resized.image_rel, "images/train/split1_a.png");
        let img = image::load_from_memory(&resized.image_bytes).unwrap();
        assert_eq!((img.width(), img.height()), (20, 20));
    }

    #[test]
    fn orphan_annotations_and_missing_folders_are_errors() {
        let dir = tempfile::tempdir().unwrap();
        efpds(dir.path());
        std::fs::write(dir.path().join("split1/ghost.txt"), "").unwrap();
        let e = collect_jobs(dir.path(), &map()).unwrap_err();
        assert!(
            e.to_string()
                .contains("ghost.txt refers to a missing image")
        );
        let three = SplitMap {
            train: vec![3],
            val: vec![],
            test: vec![],
        };
        assert!(matches!(
            collect_jobs(dir.path(), &three),
            Err(ConvertError::MissingFolder { folder: 3, .. })
        ));
    }
}
