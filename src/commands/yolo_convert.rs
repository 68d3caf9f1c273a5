//! `falltool yolo-convert`: E-FPDS → Ultralytics YOLO dataset, with the paper's split table.

use std::path::{Path, PathBuf};

use anyhow::{Context, Result, bail};
use rayon::prelude::*;
use serde::Serialize;

use super::{FileDoc, Outcome, RunContext};
use crate::io::{Manifest, OutputDir, progress_bar};
use crate::vision::efpds::{
    self, RowIssue, SplitCounts, SplitMap, YOLO_NAMES, convert_box, parse_annotation,
    parse_folder_list, ultralytics_label_check,
};
use crate::vision::preprocess::{self, ResizeMode};

pub const FILES: &[FileDoc] = &[
    FileDoc {
        path: "INPUT/splitN/*.{png,jpg,jpeg,bmp} and INPUT/splitN/*.txt (--input)",
        what: "The E-FPDS tree: folders split1 … split13; each image with a .txt of the same \
               stem, one row per person `class left right top bottom` in absolute pixels \
               (class 1 fallen, -1 not fallen); an empty file means no person. An image \
               without .txt is taken as having no person (warning); a .txt without image is an \
               error.",
    },
    FileDoc {
        path: "OUT/images/{train,val,test}/splitN_STEM.EXT (--out)",
        what: "The images, copied unchanged, or (with --imgsz) resized and written as PNG.",
    },
    FileDoc {
        path: "OUT/labels/{train,val,test}/splitN_STEM.txt",
        what: "One `class xc yc w h` row per kept box, normalised to [0, 1], 6 decimals; class \
               0 fallen, 1 not_fallen; empty for images without people.",
    },
    FileDoc {
        path: "OUT/data.yaml",
        what: "Ultralytics dataset file: path (absolute), train, val, test, names {0: fallen, \
               1: not_fallen}.",
    },
    FileDoc {
        path: "OUT/split_table.csv",
        what: "The paper's split table (Table tab:fallen_count): per split the images with \
               fallen only, not-fallen only, no person, both; fallen and not-fallen people; \
               total people; total images.",
    },
    FileDoc {
        path: "OUT/conversion_report.json",
        what: "Every dropped annotation row (file, line, reason), every Ultralytics label-check \
               violation (file, reason), clipped boxes, images without annotation.",
    },
    FileDoc {
        path: "OUT/manifest.json",
        what: "Parameters, the annotation files read (size and SHA-256; images are counted, \
               not hashed), counts, times.",
    },
];

const AFTER_HELP: &str = "\
Examples:
  falltool yolo-convert --input E-FPDS --out efpds-yolo
  falltool yolo-convert --input E-FPDS --out efpds-640 --imgsz 640 --resize letterbox
  falltool yolo-convert --input E-FPDS --out efpds-yolo --train 1-3,10,11 --val 12,13 --test 4-8 --strict";

/// Restructure the E-FPDS fallen-person dataset into the Ultralytics YOLO layout.
///
/// Converts each `class left right top bottom` row (absolute pixels) to a normalised
/// `class xc yc w h` row (1 → 0 fallen, -1 → 1 not_fallen), optionally resizing every image to
/// a uniform size with the boxes mapped along, clips boxes to the image, applies Ultralytics'
/// label checks (5 columns, coordinates in [0, 1], class < 2, duplicates dropped) and reports
/// every bad row with its file and line. Prints and writes the paper's split table. The
/// default split is the dataset authors' (train split1, 2, 3, 10, 11; val split12, 13; test
/// split4–8); folders not assigned are skipped.
#[derive(Debug, Clone, clap::Args, Serialize)]
#[command(after_help = AFTER_HELP)]
pub struct Args {
    /// The E-FPDS root (the folder holding split1 … split13).
    #[arg(long, value_name = "DIR")]
    pub input: PathBuf,

    /// The YOLO dataset folder to create.
    #[arg(long, value_name = "DIR")]
    pub out: PathBuf,

    /// Resize every image to this size: N (N×N) or WxH. Default: keep the original size.
    #[arg(long, value_name = "N|WxH")]
    pub imgsz: Option<String>,

    /// How --imgsz resizes: letterbox (keep aspect ratio, pad with grey 114 to exactly the
    /// size, as Ultralytics), fit (keep aspect ratio, no padding) or stretch.
    #[arg(long, value_enum, default_value_t = ResizeMode::Letterbox)]
    pub resize: ResizeMode,

    /// E-FPDS folders for the train split (numbers and ranges, e.g. 1-3,10,11).
    #[arg(long, value_name = "LIST", default_value = "1,2,3,10,11")]
    pub train: String,

    /// E-FPDS folders for the val split.
    #[arg(long, value_name = "LIST", default_value = "12,13")]
    pub val: String,

    /// E-FPDS folders for the test split.
    #[arg(long, value_name = "LIST", default_value = "4-8")]
    pub test: String,

    /// Treat any dropped annotation row as an error (exit 2) instead of a warning.
    #[arg(long)]
    pub strict: bool,

    /// Replace an existing --out folder.
    #[arg(long)]
    pub force: bool,
}

fn parse_imgsz(text: &str) -> Result<(u32, u32)> {
    let t = text.trim().to_ascii_lowercase();
    let (w, h) = match t.split_once('x') {
        Some((w, h)) => (w.trim().parse::<u32>(), h.trim().parse::<u32>()),
        None => (t.parse::<u32>(), t.parse::<u32>()),
    };
    match (w, h) {
        (Ok(w), Ok(h)) if w > 0 && h > 0 => Ok((w, h)),
        _ => bail!("--imgsz {text:?}: expected N or WxH with positive integers"),
    }
}

const IMAGE_EXTENSIONS: [&str; 6] = ["png", "jpg", "jpeg", "bmp", "ppm", "pgm"];

fn is_image(p: &Path) -> bool {
    p.extension()
        .and_then(|e| e.to_str())
        .is_some_and(|e| IMAGE_EXTENSIONS.contains(&e.to_ascii_lowercase().as_str()))
}

/// One image to convert.
struct Job {
    folder: u32,
    split: &'static str,
    image: PathBuf,
    annotation: Option<PathBuf>,
}

#[derive(Debug, Clone, Serialize)]
struct FileIssue {
    file: String,
    line: usize,
    reason: String,
}

#[derive(Debug, Clone, Serialize)]
struct LabelViolation {
    file: String,
    reason: String,
}

struct JobResult {
    split: &'static str,
    image_rel: String,
    image_bytes: Vec<u8>,
    label_rel: String,
    label_text: String,
    classes: Vec<usize>,
    row_issues: Vec<RowIssue>,
    violations: Vec<String>,
    clipped: usize,
    dropped_after_clip: usize,
}

#[derive(Debug, Clone, Serialize)]
struct Report {
    images: usize,
    boxes_written: usize,
    rows_dropped: Vec<FileIssue>,
    label_check_violations: Vec<LabelViolation>,
    boxes_clipped: usize,
    boxes_empty_after_clipping: usize,
    images_without_annotation: Vec<String>,
    folders_skipped: Vec<String>,
}

#[derive(Debug, Clone, Serialize)]
struct Summary {
    out: String,
    split_table: Vec<SplitCounts>,
    report: Report,
}

fn convert_one(job: &Job, target: Option<(u32, u32)>, mode: ResizeMode) -> Result<JobResult> {
    let stem = job
        .image
        .file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_default();
    let ext = job
        .image
        .extension()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_default();
    let bytes = std::fs::read(&job.image)
        .with_context(|| format!("cannot read {}", job.image.display()))?;
    let (w, h, decoded) = if target.is_some() {
        let img = image::load_from_memory(&bytes)
            .with_context(|| format!("image {} does not decode", job.image.display()))?
            .to_rgb8();
        (img.width(), img.height(), Some(img))
    } else {
        let (w, h) = image::ImageReader::new(std::io::Cursor::new(&bytes))
            .with_guessed_format()
            .ok()
            .and_then(|r| r.into_dimensions().ok())
            .with_context(|| format!("image {} does not decode", job.image.display()))?;
        (w, h, None)
    };
    let text = match &job.annotation {
        Some(p) => {
            std::fs::read_to_string(p).with_context(|| format!("cannot read {}", p.display()))?
        }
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
    let (image_rel, image_bytes) = match decoded {
        Some(img) => {
            let out = preprocess::apply_plan(&img, &plan);
            let mut buf = std::io::Cursor::new(Vec::new());
            out.write_to(&mut buf, image::ImageFormat::Png)
                .with_context(|| format!("cannot encode {}", job.image.display()))?;
            (
                format!("images/{}/split{}_{stem}.png", job.split, job.folder),
                buf.into_inner(),
            )
        }
        None => (
            format!("images/{}/split{}_{stem}.{ext}", job.split, job.folder),
            bytes,
        ),
    };
    let mut label_text = kept.join("\n");
    if !label_text.is_empty() {
        label_text.push('\n');
    }
    Ok(JobResult {
        split: job.split,
        image_rel,
        image_bytes,
        label_rel: format!("labels/{}/split{}_{stem}.txt", job.split, job.folder),
        label_text,
        classes,
        row_issues: parsed.issues,
        violations,
        clipped,
        dropped_after_clip,
    })
}

fn collect_jobs(input: &Path, map: &SplitMap) -> Result<(Vec<Job>, Vec<String>)> {
    if !input.is_dir() {
        bail!("E-FPDS root {} is not a folder", input.display());
    }
    let mut jobs = Vec::new();
    for folder in map.folders() {
        let Some(split) = map.split_of(folder) else {
            continue;
        };
        let dir = input.join(format!("split{folder}"));
        if !dir.is_dir() {
            bail!(
                "E-FPDS folder {} is missing (the split map names split{folder}; see --train/--val/--test)",
                dir.display()
            );
        }
        let mut files: Vec<PathBuf> = std::fs::read_dir(&dir)
            .with_context(|| format!("cannot list {}", dir.display()))?
            .flatten()
            .map(|e| e.path())
            .filter(|p| p.is_file())
            .collect();
        files.sort();
        let images: Vec<&PathBuf> = files.iter().filter(|p| is_image(p)).collect();
        for txt in files
            .iter()
            .filter(|p| p.extension().is_some_and(|e| e == "txt"))
        {
            if !images.iter().any(|i| i.with_extension("txt") == *txt) {
                bail!(
                    "annotation {} refers to a missing image (no {}.png/.jpg beside it)",
                    txt.display(),
                    txt.file_stem().unwrap_or_default().to_string_lossy()
                );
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

fn data_yaml(root: &Path) -> String {
    let path = root.display().to_string().replace('\'', "''");
    let mut s = format!(
        "# Ultralytics YOLO dataset written by falltool yolo-convert (E-FPDS)\npath: '{path}'\ntrain: images/train\nval: images/val\ntest: images/test\nnames:\n"
    );
    for (i, n) in YOLO_NAMES.iter().enumerate() {
        s.push_str(&format!("  {i}: {n}\n"));
    }
    s
}

pub fn run(args: Args, ctx: &RunContext) -> Result<Outcome> {
    let target = args.imgsz.as_deref().map(parse_imgsz).transpose()?;
    let parse = |flag: &str, v: &str| {
        parse_folder_list(v).map_err(|e| anyhow::anyhow!("--{flag} {v:?}: {e}"))
    };
    let map = SplitMap {
        train: parse("train", &args.train)?,
        val: parse("val", &args.val)?,
        test: parse("test", &args.test)?,
    };
    for f in map.folders() {
        let n = [&map.train, &map.val, &map.test]
            .iter()
            .filter(|l| l.contains(&f))
            .count();
        if n > 1 {
            bail!("split{f} is assigned to more than one of --train, --val, --test");
        }
    }
    let out = OutputDir::create(&args.out, args.force)?;
    let mut manifest = Manifest::start("yolo-convert", &args, None);
    let (jobs, skipped) = collect_jobs(&args.input, &map)?;
    if jobs.is_empty() {
        bail!("no images found under {}", args.input.display());
    }
    let bar = progress_bar(jobs.len() as u64, "converting", ctx.quiet);
    let results: Vec<JobResult> = jobs
        .par_iter()
        .map(|j| {
            let r = convert_one(j, target, args.resize);
            bar.inc(1);
            r
        })
        .collect::<Result<_>>()?;
    bar.finish_and_clear();

    let mut counts: Vec<SplitCounts> = ["train", "val", "test"]
        .iter()
        .map(|s| SplitCounts::new(s))
        .collect();
    let mut report = Report {
        images: results.len(),
        boxes_written: 0,
        rows_dropped: Vec::new(),
        label_check_violations: Vec::new(),
        boxes_clipped: 0,
        boxes_empty_after_clipping: 0,
        images_without_annotation: Vec::new(),
        folders_skipped: skipped,
    };
    for (job, r) in jobs.iter().zip(&results) {
        let ann = job.image.with_extension("txt");
        match &job.annotation {
            Some(a) => manifest.add_input(a)?,
            None => {
                ctx.warn(format!(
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
            ctx.warn(format!(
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
            ctx.warn(format!("{}: label check: {v}", r.label_rel));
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
    if args.strict && !report.rows_dropped.is_empty() {
        let first: Vec<String> = report
            .rows_dropped
            .iter()
            .take(5)
            .map(|i| format!("{}:{}: {}", i.file, i.line, i.reason))
            .collect();
        bail!(
            "--strict: {} bad annotation row(s), nothing written; first: {}",
            report.rows_dropped.len(),
            first.join("; ")
        );
    }
    for r in &results {
        out.write(&r.image_rel, &r.image_bytes)?;
        out.write(&r.label_rel, r.label_text.as_bytes())?;
    }
    for s in ["train", "val", "test"] {
        out.subdir(format!("images/{s}"))?;
        out.subdir(format!("labels/{s}"))?;
    }
    let root = std::path::absolute(&args.out)
        .with_context(|| format!("cannot resolve {}", args.out.display()))?;
    out.write("data.yaml", data_yaml(&root).as_bytes())?;
    out.write(
        "split_table.csv",
        efpds::split_table_csv(&counts).as_bytes(),
    )?;
    out.write_json("conversion_report.json", &report)?;
    for f in ["data.yaml", "split_table.csv", "conversion_report.json"] {
        manifest.add_output(f);
    }
    manifest.add_output("images/");
    manifest.add_output("labels/");
    manifest.detail("images", report.images);
    manifest.detail("boxes_written", report.boxes_written);
    manifest.detail("rows_dropped", report.rows_dropped.len());
    manifest.detail(
        "label_check_violations",
        report.label_check_violations.len(),
    );
    manifest.detail("boxes_clipped", report.boxes_clipped);
    manifest.detail("split_table", &counts);
    manifest.finish();
    out.write_json("manifest.json", &manifest)?;
    let dir = out.commit()?;
    ctx.info(format!("wrote {}", dir.display()));

    let mut table = efpds::split_table_text(&counts);
    table.push_str(&format!(
        "\n{} images, {} boxes; {} rows dropped, {} boxes clipped, {} label-check violations\n",
        report.images,
        report.boxes_written,
        report.rows_dropped.len(),
        report.boxes_clipped,
        report.label_check_violations.len()
    ));
    let summary = Summary {
        out: dir.display().to_string(),
        split_table: counts,
        report,
    };
    ctx.print_summary(&summary, &table)?;
    Ok(Outcome::Success)
}
