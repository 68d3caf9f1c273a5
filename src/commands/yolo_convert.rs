//! `falltool yolo-convert`: E-FPDS → Ultralytics YOLO dataset, with the paper's split table.

use std::path::PathBuf;

use anyhow::{Context, Result, bail};
use serde::Serialize;

use super::{FileDoc, Outcome, RunContext};
use crate::formats::yolo::data_yaml_text;
use crate::io::{RunOutput, progress_bar};
use crate::vision::convert::{self, Report};
use crate::vision::efpds::{self, SplitCounts, SplitMap, YOLO_NAMES, parse_folder_list};
use crate::vision::preprocess::ResizeMode;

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

/// The resolved, validated flags.
struct Settings {
    target: Option<(u32, u32)>,
    map: SplitMap,
}

impl Settings {
    fn from_args(args: &Args) -> Result<Self> {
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
        Ok(Self { target, map })
    }
}

fn parse_imgsz(text: &str) -> Result<(u32, u32)> {
    let t = text.trim().to_ascii_lowercase();
    let (w, h) = match t.split_once('x') {
        Some((w, h)) => (w.trim().parse::<u32>(), h.trim().parse::<u32>()),
        None => (t.parse::<u32>(), t.parse::<u32>()),
    };
    match (w, h) {
        (Ok(w), Ok(h)) if w > MAX_SIDE || h > MAX_SIDE => {
            bail!("--imgsz {text:?}: at most {MAX_SIDE} pixels a side")
        }
        (Ok(w), Ok(h)) if w > 0 && h > 0 => Ok((w, h)),
        _ => bail!("--imgsz {text:?}: expected N or WxH with positive integers"),
    }
}

/// The largest output side: a 70000×70000 canvas is 14 GB per image.
const MAX_SIDE: u32 = 8192;

#[derive(Debug, Clone, Serialize)]
struct Summary {
    out: String,
    split_table: Vec<SplitCounts>,
    report: Report,
}

pub fn run(args: Args, ctx: &RunContext) -> Result<Outcome> {
    let settings = Settings::from_args(&args)?;
    let mut run = RunOutput::create(&args.out, args.force, "yolo-convert", &args, None)?;
    let (jobs, skipped) = convert::collect_jobs(&args.input, &settings.map)?;
    if jobs.is_empty() {
        bail!("no images found under {}", args.input.display());
    }
    let bar = progress_bar(jobs.len() as u64, "converting", ctx.quiet);
    let conversion =
        convert::convert_all(&jobs, skipped, settings.target, args.resize, &|| bar.inc(1))?;
    bar.finish_and_clear();
    for a in &conversion.annotations {
        run.manifest().add_input(a)?;
    }
    for w in &conversion.warnings {
        ctx.warn(w);
    }
    let report = &conversion.report;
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
    // Images and labels are listed as their folders (`images/`, `labels/`), not one by one.
    let dir = run.dir();
    for r in &conversion.converted {
        dir.write(&r.image_rel, &r.image_bytes)?;
        dir.write(&r.label_rel, r.label_text.as_bytes())?;
    }
    for s in ["train", "val", "test"] {
        dir.subdir(format!("images/{s}"))?;
        dir.subdir(format!("labels/{s}"))?;
    }
    let root = std::path::absolute(&args.out)
        .with_context(|| format!("cannot resolve {}", args.out.display()))?;
    let yaml = data_yaml_text(
        &root,
        &YOLO_NAMES,
        "Ultralytics YOLO dataset written by falltool yolo-convert (E-FPDS)",
    );
    let counts = &conversion.counts;
    run.write("data.yaml", yaml.as_bytes())?;
    run.write("split_table.csv", efpds::split_table_csv(counts).as_bytes())?;
    run.write_json("conversion_report.json", report)?;
    run.manifest().add_output("images/");
    run.manifest().add_output("labels/");
    run.detail("images", report.images);
    run.detail("boxes_written", report.boxes_written);
    run.detail("rows_dropped", report.rows_dropped.len());
    run.detail(
        "label_check_violations",
        report.label_check_violations.len(),
    );
    run.detail("boxes_clipped", report.boxes_clipped);
    run.detail("split_table", counts);
    let dir = run.commit()?;
    ctx.info(format!("wrote {}", dir.display()));
    let mut table = efpds::split_table_text(counts);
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
        split_table: conversion.counts,
        report: conversion.report,
    };
    ctx.print_summary(&summary, &table)?;
    Ok(Outcome::Success)
}
