//! `falltool eval-vision`: evaluate ONNX YOLO detectors on a YOLO dataset split.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use anyhow::{Context, Result, bail};
use serde::Serialize;

use super::{FileDoc, Outcome, RunContext};
use crate::formats::yolo::{self as dataset, YoloLabel};
use crate::io::{Manifest, OutputDir, progress_bar};
use crate::vision::backend::{self, BackendChoice};
use crate::vision::classify::{self, ClassifierKind, ClassifierReport};
use crate::vision::features::{FEATURE_NAMES, extract_features};
use crate::vision::heads::{Head, NmsParams};
use crate::vision::metrics::{self, DetBox, DetectionMetrics, GtBox};
use crate::vision::{Detector, DetectorOptions, plots};

pub const FILES: &[FileDoc] = &[
    FileDoc {
        path: "MODEL.onnx (--model, repeatable)",
        what: "ONNX detectors: Ultralytics YOLOv8/11/12 [1, 4+nc, N], YOLOv10 [1, 300, 6], \
               YOLOv5 [1, N, 5+nc] or FastestDet [1, 5+nc, H, W]; class names from the \
               Ultralytics `names` metadata, else --names, else COCO-80 for 80 classes.",
    },
    FileDoc {
        path: "DATA.yaml (--data) and its images/SPLIT/*, labels/SPLIT/*.txt",
        what: "An Ultralytics dataset (as yolo-convert writes): path, train/val/test folders, \
               names. Labels are found by Ultralytics' rule (/images/ → /labels/, .txt); an \
               image without label has no objects; a label without image is an error.",
    },
    FileDoc {
        path: "OUT/metrics.json (--out)",
        what: "Per model: backend, head, size, class mapping, per-class and mean precision and \
               recall at --conf, COCO AP50 and AP50-95 (pycocotools' algorithm) and \
               Ultralytics-style AP50 and AP50-95, confusion matrix, PR curves. No times: \
               the file is byte-identical between runs on the same inputs.",
    },
    FileDoc {
        path: "OUT/timing.json",
        what: "Per model: model load time and the mean time per image of pre-processing, \
               inference and post-processing over --runs passes (also in the --json summary).",
    },
    FileDoc {
        path: "OUT/comparison.csv",
        what: "The comparison table (paper's Table tab:yolo_performance): one row per model: \
               size, mAP50 and mAP50-95 (COCO and Ultralytics-style), precision, recall, times \
               in ms.",
    },
    FileDoc {
        path: "OUT/map50_vs_inference_time.png, OUT/map50_vs_model_size.png, OUT/map50_ranking.png",
        what: "The paper's comparison plots (COCO mAP50 against inference time and model \
               size; sorted mAP50 bars).",
    },
    FileDoc {
        path: "OUT/MODEL/pr_curve.png, OUT/MODEL/confusion_matrix.png, OUT/MODEL/detections.json",
        what: "Per model: PR curve per class at IoU 0.5, confusion matrix at --conf, and every \
               detection (image, class, score, box) scoring at least --ap-conf.",
    },
    FileDoc {
        path: "OUT/manifest.json",
        what: "Parameters, models and data.yaml (size and SHA-256), ONNX Runtime library used, \
               counts, times.",
    },
];

const AFTER_HELP: &str = "\
Examples:
  falltool eval-vision --model yolo11n.onnx --model yolov10n.onnx --data efpds-yolo/data.yaml --out eval
  falltool eval-vision --model fall.onnx --class-map 'Fall=fallen,Normal=not_fallen' \\
      --data efpds-yolo/data.yaml --split test --backend tract --runs 3 --out eval-fall";

/// Evaluate YOLO detectors exported to ONNX (paper §"End-to-End YOLO").
///
/// Runs each model over a dataset split with Ultralytics' pre-processing (letterbox, grey 114)
/// and post-processing (confidence filter, class-wise NMS, --max-det), matches model classes to
/// the dataset's by name (or --class-map), and reports per class and mean: precision and recall
/// at --conf, AP50 and AP50-95 computed the COCO way (pycocotools' 101-point interpolation,
/// greedy matching by descending confidence) and Ultralytics' AP (its 101-point trapezoid
/// integration) beside it; the time per image of pre-processing, inference and post-processing
/// averaged over --runs passes, and model load time. Several models give one comparison table
/// and the paper's plots.
#[derive(Debug, Clone, clap::Args, Serialize)]
#[command(after_help = AFTER_HELP)]
pub struct Args {
    /// An ONNX detector; repeat to compare models.
    #[arg(long, value_name = "MODEL.onnx", required = true)]
    pub model: Vec<PathBuf>,

    /// The dataset's data.yaml.
    #[arg(long, value_name = "FILE")]
    pub data: PathBuf,

    /// Which split to evaluate.
    #[arg(long, default_value = "test")]
    pub split: String,

    /// Output folder.
    #[arg(long, value_name = "DIR")]
    pub out: PathBuf,

    /// Inference engine: auto (ONNX Runtime if found via ORT_DYLIB_PATH or an installed
    /// onnxruntime Python package, else tract), ort or tract.
    #[arg(long, value_enum, default_value_t = BackendChoice::Auto)]
    pub backend: BackendChoice,

    /// Output layout (default: detected from the output shape and metadata).
    #[arg(long, value_enum)]
    pub head: Option<Head>,

    /// Confidence for precision, recall and the confusion matrix.
    #[arg(long, default_value_t = 0.25)]
    pub conf: f32,

    /// Confidence floor of the detections that AP is computed from (Ultralytics' val: 0.001).
    #[arg(long, default_value_t = 0.001)]
    pub ap_conf: f32,

    /// IoU threshold of the class-wise NMS.
    #[arg(long, default_value_t = 0.7)]
    pub iou: f32,

    /// Maximum detections per image.
    #[arg(long, default_value_t = 300)]
    pub max_det: usize,

    /// Map model classes to dataset classes by name: 'Fall=fallen,Normal=not_fallen'. Without
    /// it classes match by name (case-insensitive; '_', '-' and ' ' alike).
    #[arg(long, value_name = "MODEL=DATA,...")]
    pub class_map: Option<String>,

    /// Class names, one per line, for models without Ultralytics `names` metadata.
    #[arg(long, value_name = "FILE")]
    pub names: Option<PathBuf>,

    /// Input size for models with symbolic input dimensions.
    #[arg(long, value_name = "N")]
    pub imgsz: Option<u32>,

    /// Passes over the split for timing (detections come from the first).
    #[arg(long, default_value_t = 1)]
    pub runs: usize,

    /// ONNX Runtime intra-op threads (0: its default).
    #[arg(long, default_value_t = 0)]
    pub threads: usize,

    /// Evaluate only the first N images of the split (sorted by path); with --multi-stage
    /// also of the train split.
    #[arg(long, value_name = "N")]
    pub limit: Option<usize>,

    /// Multi-stage mode (paper §"Multi Stage Detection"): each --model is a COCO detector;
    /// its boxes at --conf on the train split and on --split become extract_features vectors
    /// and random forest, logistic regression, gradient boosting and SVM classifiers are
    /// trained on train and reported on --split (image label: fallen if any person is fallen).
    /// No end-to-end detection metrics are computed in this mode.
    #[arg(long)]
    pub multi_stage: bool,

    /// The train split for --multi-stage.
    #[arg(long, default_value = "train")]
    pub train_split: String,

    /// Seed of the multi-stage classifiers.
    #[arg(long, default_value_t = 42)]
    pub seed: u64,

    /// Replace an existing --out folder.
    #[arg(long)]
    pub force: bool,
}

/// One image of the split with its ground truth.
pub struct SplitImage {
    pub path: PathBuf,
    pub width: u32,
    pub height: u32,
    pub labels: Vec<YoloLabel>,
}

const IMAGE_EXTENSIONS: [&str; 6] = ["png", "jpg", "jpeg", "bmp", "ppm", "pgm"];

fn list_images(dir: &Path) -> Result<Vec<PathBuf>> {
    let mut out: Vec<PathBuf> = std::fs::read_dir(dir)
        .with_context(|| format!("cannot list image folder {}", dir.display()))?
        .flatten()
        .map(|e| e.path())
        .filter(|p| {
            p.is_file()
                && p.extension()
                    .and_then(|e| e.to_str())
                    .is_some_and(|e| IMAGE_EXTENSIONS.contains(&e.to_ascii_lowercase().as_str()))
        })
        .collect();
    out.sort();
    Ok(out)
}

/// Loads a split of a YOLO dataset: images (sizes read from their headers) and labels.
pub fn load_split(data: &Path, split: &str, nc: usize) -> Result<Vec<SplitImage>> {
    let text =
        std::fs::read_to_string(data).with_context(|| format!("cannot read {}", data.display()))?;
    let y =
        dataset::parse_data_yaml(&text).with_context(|| format!("invalid {}", data.display()))?;
    let root = y.root(data.parent().unwrap_or(Path::new(".")));
    let mut out = Vec::new();
    for rel in y
        .split(split)
        .with_context(|| format!("invalid {}", data.display()))?
    {
        let dir = root.join(rel);
        if !dir.is_dir() {
            bail!(
                "{}: split {split:?} folder {} does not exist",
                data.display(),
                dir.display()
            );
        }
        let images = list_images(&dir)?;
        // A label without image is an error (a moved or deleted image).
        let label_dir = dataset::label_path_for_image(&dir.join("x.png"))
            .parent()
            .map(Path::to_path_buf);
        if let Some(ld) = label_dir.filter(|d| d.is_dir() && *d != dir) {
            let mut labels: Vec<PathBuf> = std::fs::read_dir(&ld)
                .with_context(|| format!("cannot list {}", ld.display()))?
                .flatten()
                .map(|e| e.path())
                .filter(|p| p.extension().is_some_and(|e| e == "txt"))
                .collect();
            labels.sort();
            let stems: std::collections::BTreeSet<_> =
                images.iter().filter_map(|i| i.file_stem()).collect();
            for l in labels {
                if !l.file_stem().is_some_and(|s| stems.contains(s)) {
                    bail!(
                        "label {} refers to a missing image (no {} in {})",
                        l.display(),
                        l.file_stem().unwrap_or_default().to_string_lossy(),
                        dir.display()
                    );
                }
            }
        }
        for img in images {
            let (width, height) = image::ImageReader::open(&img)
                .with_context(|| format!("cannot open image {}", img.display()))?
                .with_guessed_format()
                .with_context(|| format!("cannot read image {}", img.display()))?
                .into_dimensions()
                .with_context(|| format!("image {} does not decode", img.display()))?;
            let lp = dataset::label_path_for_image(&img);
            let labels = if lp.is_file() {
                let t = std::fs::read_to_string(&lp)
                    .with_context(|| format!("cannot read {}", lp.display()))?;
                dataset::parse_yolo_labels(&t, nc)
                    .with_context(|| format!("invalid label file {}", lp.display()))?
            } else {
                Vec::new()
            };
            out.push(SplitImage {
                path: img,
                width,
                height,
                labels,
            });
        }
    }
    Ok(out)
}

fn norm_name(s: &str) -> String {
    s.trim()
        .to_lowercase()
        .chars()
        .map(|c| if c == '-' || c == ' ' { '_' } else { c })
        .collect()
}

/// Maps each model class to a dataset class (`None`: not evaluated). Every dataset class must
/// be predicted by some model class.
pub fn match_classes(
    model: &[String],
    data: &[String],
    class_map: Option<&str>,
) -> Result<Vec<Option<usize>>> {
    let mut explicit: BTreeMap<String, String> = BTreeMap::new();
    if let Some(spec) = class_map {
        for pair in spec.split(',').map(str::trim).filter(|p| !p.is_empty()) {
            let Some((m, d)) = pair.split_once('=') else {
                bail!("--class-map: {pair:?} is not MODEL=DATA");
            };
            if !model.iter().any(|n| n == m.trim()) {
                bail!(
                    "--class-map: the model has no class {:?} (its classes: {})",
                    m.trim(),
                    model.join(", ")
                );
            }
            if !data.iter().any(|n| n == d.trim()) {
                bail!(
                    "--class-map: the dataset has no class {:?} (its classes: {})",
                    d.trim(),
                    data.join(", ")
                );
            }
            explicit.insert(m.trim().to_string(), d.trim().to_string());
        }
    }
    let mapping: Vec<Option<usize>> = model
        .iter()
        .map(|m| match explicit.get(m) {
            Some(d) => data.iter().position(|x| x == d),
            None if class_map.is_some() => None,
            None => data.iter().position(|x| norm_name(x) == norm_name(m)),
        })
        .collect();
    let missing: Vec<&String> = data
        .iter()
        .enumerate()
        .filter(|(i, _)| !mapping.contains(&Some(*i)))
        .map(|(_, n)| n)
        .collect();
    if !missing.is_empty() {
        bail!(
            "dataset class(es) {} match no model class (model classes: {}); use --class-map",
            missing
                .iter()
                .map(|s| format!("{s:?}"))
                .collect::<Vec<_>>()
                .join(", "),
            model.join(", ")
        );
    }
    Ok(mapping)
}

/// Mean seconds per image of each stage, and the load time.
#[derive(Debug, Clone, Copy, Default, Serialize)]
pub struct Timing {
    pub load_s: f64,
    pub preprocess_s: f64,
    pub inference_s: f64,
    pub postprocess_s: f64,
    pub total_per_image_s: f64,
    pub runs: usize,
    pub images: usize,
}

#[derive(Debug, Clone, Serialize)]
pub struct ModelReport {
    pub name: String,
    pub path: String,
    pub size_bytes: u64,
    pub size_mb: f64,
    pub backend: &'static str,
    pub head: &'static str,
    pub input_size: (u32, u32),
    pub model_classes: Vec<String>,
    /// Model class → dataset class (null: not evaluated).
    pub class_mapping: Vec<Option<String>>,
    /// Wall-clock times (left out of metrics.json, which stays byte-identical between runs;
    /// in timing.json and the summary).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub timing: Option<Timing>,
    pub metrics: DetectionMetrics,
}

#[derive(Debug, Clone, Serialize)]
struct DetectionRecord {
    image: String,
    class: String,
    score: f32,
    xyxy: [f32; 4],
}

#[derive(Debug, Clone, Serialize)]
struct Report {
    data: String,
    split: String,
    images: usize,
    ground_truth_boxes: usize,
    dataset_classes: Vec<String>,
    onnxruntime_library: Option<String>,
    models: Vec<ModelReport>,
}

fn read_names_file(p: &Path) -> Result<Vec<String>> {
    let t = std::fs::read_to_string(p).with_context(|| format!("cannot read {}", p.display()))?;
    let names: Vec<String> = t
        .lines()
        .map(str::trim)
        .filter(|l| !l.is_empty())
        .map(str::to_string)
        .collect();
    if names.is_empty() {
        bail!("{} lists no class names", p.display());
    }
    Ok(names)
}

fn unique_names(models: &[PathBuf]) -> Vec<String> {
    let mut seen: BTreeMap<String, usize> = BTreeMap::new();
    models
        .iter()
        .map(|m| {
            let stem = m
                .file_stem()
                .map(|s| s.to_string_lossy().into_owned())
                .unwrap_or_else(|| "model".into());
            let n = seen.entry(stem.clone()).or_insert(0);
            *n += 1;
            if *n == 1 { stem } else { format!("{stem}-{n}") }
        })
        .collect()
}

fn evaluate_model(
    args: &Args,
    ctx: &RunContext,
    model: &Path,
    name: &str,
    images: &[SplitImage],
    data_names: &[String],
    opts: &DetectorOptions,
) -> Result<(ModelReport, Vec<DetectionRecord>)> {
    let mut det = Detector::load(model, opts)
        .with_context(|| format!("cannot load model {}", model.display()))?;
    let mapping = match_classes(det.names(), data_names, args.class_map.as_deref())
        .with_context(|| format!("model {}", model.display()))?;
    ctx.info(format!(
        "{name}: {} backend, {} head, input {}x{}, classes {}",
        det.backend().as_str(),
        det.head().as_str(),
        det.input_size().0,
        det.input_size().1,
        det.names().join(", ")
    ));
    let mut gts = Vec::new();
    for (i, im) in images.iter().enumerate() {
        for l in &im.labels {
            gts.push(GtBox {
                image: i,
                class: l.class,
                xyxy: l.to_xyxy(im.width, im.height),
            });
        }
    }
    let runs = args.runs.max(1);
    let mut timing = Timing {
        load_s: det.load_s,
        runs,
        images: images.len(),
        ..Default::default()
    };
    let mut dets = Vec::new();
    let mut records = Vec::new();
    let bar = progress_bar(images.len() as u64, name, ctx.quiet);
    for (i, im) in images.iter().enumerate() {
        let img = image::open(&im.path)
            .with_context(|| format!("image {} does not decode", im.path.display()))?
            .to_rgb8();
        for run in 0..runs {
            let (found, t) = det
                .detect_timed(&img)
                .with_context(|| format!("model {} on {}", model.display(), im.path.display()))?;
            timing.preprocess_s += t.preprocess_s;
            timing.inference_s += t.inference_s;
            timing.postprocess_s += t.postprocess_s;
            if run == 0 {
                for d in found {
                    let Some(class) = mapping.get(d.class_id).copied().flatten() else {
                        continue;
                    };
                    dets.push(DetBox {
                        image: i,
                        class,
                        xyxy: d.xyxy.map(f64::from),
                        score: f64::from(d.score),
                    });
                    records.push(DetectionRecord {
                        image: im
                            .path
                            .file_name()
                            .map(|s| s.to_string_lossy().into_owned())
                            .unwrap_or_default(),
                        class: data_names[class].clone(),
                        score: d.score,
                        xyxy: d.xyxy,
                    });
                }
            }
        }
        bar.inc(1);
    }
    bar.finish_and_clear();
    let per = (images.len() * runs).max(1) as f64;
    timing.preprocess_s /= per;
    timing.inference_s /= per;
    timing.postprocess_s /= per;
    timing.total_per_image_s = timing.preprocess_s + timing.inference_s + timing.postprocess_s;
    let metrics = metrics::evaluate(images.len(), data_names, &gts, &dets, f64::from(args.conf));
    let info = det.info();
    Ok((
        ModelReport {
            name: name.to_string(),
            path: model.display().to_string(),
            size_bytes: info.size_bytes,
            size_mb: info.size_bytes as f64 / 1e6,
            backend: det.backend().as_str(),
            head: det.head().as_str(),
            input_size: det.input_size(),
            model_classes: det.names().to_vec(),
            class_mapping: mapping
                .iter()
                .map(|m| m.map(|i| data_names[i].clone()))
                .collect(),
            timing: Some(timing),
            metrics,
        },
        records,
    ))
}

fn comparison_csv(models: &[ModelReport]) -> String {
    let mut s = String::from(
        "model,backend,head,size_mb,map50_coco,map50_95_coco,map50_ultralytics,map50_95_ultralytics,precision,recall,load_ms,preprocess_ms,inference_ms,postprocess_ms,total_ms\n",
    );
    for m in models {
        let t = m.timing.unwrap_or_default();
        s.push_str(&format!(
            "{},{},{},{:.3},{:.6},{:.6},{:.6},{:.6},{:.6},{:.6},{:.3},{:.3},{:.3},{:.3},{:.3}\n",
            m.name,
            m.backend,
            m.head,
            m.size_mb,
            m.metrics.mean.map50_coco,
            m.metrics.mean.map50_95_coco,
            m.metrics.mean.map50_ultralytics,
            m.metrics.mean.map50_95_ultralytics,
            m.metrics.mean.precision,
            m.metrics.mean.recall,
            t.load_s * 1e3,
            t.preprocess_s * 1e3,
            t.inference_s * 1e3,
            t.postprocess_s * 1e3,
            t.total_per_image_s * 1e3
        ));
    }
    s
}

fn render_table(r: &Report) -> String {
    use std::fmt::Write;
    let mut s = String::new();
    let _ = writeln!(
        s,
        "{} split {:?}: {} images, {} boxes, classes {}",
        r.data,
        r.split,
        r.images,
        r.ground_truth_boxes,
        r.dataset_classes.join(", ")
    );
    let _ = writeln!(
        s,
        "{:<28} {:>7} {:>5} {:>8} {:>7} {:>7} {:>8} {:>8} {:>7} {:>7} {:>8} {:>8} {:>8} {:>8}",
        "model",
        "backend",
        "head",
        "size MB",
        "P",
        "R",
        "mAP50",
        "mAP50-95",
        "uAP50",
        "uAP5095",
        "load ms",
        "pre ms",
        "inf ms",
        "post ms"
    );
    for m in &r.models {
        let (mm, t) = (&m.metrics.mean, m.timing.unwrap_or_default());
        let _ = writeln!(
            s,
            "{:<28} {:>7} {:>5} {:>8.2} {:>7.3} {:>7.3} {:>8.4} {:>8.4} {:>7.4} {:>7.4} {:>8.1} {:>8.2} {:>8.2} {:>8.2}",
            m.name,
            m.backend,
            m.head,
            m.size_mb,
            mm.precision,
            mm.recall,
            mm.map50_coco,
            mm.map50_95_coco,
            mm.map50_ultralytics,
            mm.map50_95_ultralytics,
            t.load_s * 1e3,
            t.preprocess_s * 1e3,
            t.inference_s * 1e3,
            t.postprocess_s * 1e3
        );
        for c in &m.metrics.per_class {
            let _ = writeln!(
                s,
                "  {:<26} n={:<5} P {:.3} R {:.3} AP50 {:.4} AP50-95 {:.4} (Ultralytics-style {:.4} / {:.4})",
                c.class,
                c.n_gt,
                c.precision,
                c.recall,
                c.ap50_coco,
                c.ap50_95_coco,
                c.ap50_ultralytics,
                c.ap50_95_ultralytics
            );
        }
    }
    let _ = writeln!(
        s,
        "mAP50, mAP50-95: COCO (pycocotools) 101-point interpolation; uAP: Ultralytics-style \
         trapezoid integration; P, R at conf {}; times are means per image",
        r.models.first().map_or(0.0, |m| m.metrics.conf)
    );
    s
}

pub fn run(args: Args, ctx: &RunContext) -> Result<Outcome> {
    for (flag, v) in [
        ("--conf", args.conf),
        ("--ap-conf", args.ap_conf),
        ("--iou", args.iou),
    ] {
        if !(0.0..=1.0).contains(&v) {
            bail!("{flag} {v} is not in [0, 1]");
        }
    }
    if args.ap_conf > args.conf {
        bail!(
            "--ap-conf {} is above --conf {}: AP needs the low-confidence detections",
            args.ap_conf,
            args.conf
        );
    }
    if args.max_det == 0 {
        bail!("--max-det must be at least 1");
    }
    let out = OutputDir::create(&args.out, args.force)?;
    let mut manifest = Manifest::start("eval-vision", &args, None);
    manifest.add_input(&args.data)?;
    for m in &args.model {
        if !m.is_file() {
            bail!("model {} does not exist", m.display());
        }
        manifest.add_input(m)?;
    }
    let data_text = std::fs::read_to_string(&args.data)
        .with_context(|| format!("cannot read {}", args.data.display()))?;
    let data_names = dataset::parse_data_yaml(&data_text)
        .with_context(|| format!("invalid {}", args.data.display()))?
        .names;
    let mut images = load_split(&args.data, &args.split, data_names.len())?;
    if let Some(n) = args.limit {
        images.truncate(n);
    }
    if images.is_empty() {
        bail!(
            "{}: split {:?} has no images",
            args.data.display(),
            args.split
        );
    }
    let names = args.names.as_deref().map(read_names_file).transpose()?;
    let opts = DetectorOptions {
        backend: args.backend,
        head: args.head,
        nms: NmsParams {
            conf: args.ap_conf,
            iou: args.iou,
            max_det: args.max_det,
        },
        imgsz: args.imgsz,
        names,
        threads: args.threads,
    };
    let model_names = unique_names(&args.model);
    if args.multi_stage {
        return run_multi_stage(
            &args,
            ctx,
            out,
            manifest,
            &images,
            &data_names,
            &opts,
            &model_names,
        );
    }
    let mut reports = Vec::new();
    for (model, name) in args.model.iter().zip(&model_names) {
        let (report, records) =
            evaluate_model(&args, ctx, model, name, &images, &data_names, &opts)?;
        out.write_json(format!("{name}/detections.json"), &records)?;
        let m = &report.metrics;
        let curves: Vec<plots::Curve> = m
            .pr_curves
            .iter()
            .zip(&m.per_class)
            .map(|(c, pc)| plots::Curve {
                label: format!("{} AP50 {:.3}", c.class, pc.ap50_coco),
                x: c.recall.clone(),
                y: c.precision.clone(),
            })
            .collect();
        out.write(
            format!("{name}/pr_curve.png"),
            &plots::line_plot(
                &format!("{name}: precision-recall at IoU 0.5"),
                "recall",
                "precision",
                &curves,
            )?,
        )?;
        let mut labels = data_names.clone();
        labels.push("background".into());
        out.write(
            format!("{name}/confusion_matrix.png"),
            &plots::confusion_matrix(
                &format!("{name}: confusion matrix (conf {})", args.conf),
                &labels,
                &m.confusion_matrix,
            )?,
        )?;
        for f in ["detections.json", "pr_curve.png", "confusion_matrix.png"] {
            manifest.add_output(format!("{name}/{f}"));
        }
        reports.push(report);
    }
    let points = |x: fn(&ModelReport) -> f64| -> Vec<plots::Point> {
        reports
            .iter()
            .map(|r| plots::Point {
                label: r.name.clone(),
                x: x(r),
                y: r.metrics.mean.map50_coco,
            })
            .collect()
    };
    out.write(
        "map50_vs_inference_time.png",
        &plots::scatter(
            "mAP50 vs inference time",
            "inference time per image (ms)",
            "mAP50 (COCO)",
            &points(|r| r.timing.map_or(0.0, |t| t.inference_s) * 1e3),
        )?,
    )?;
    out.write(
        "map50_vs_model_size.png",
        &plots::scatter(
            "mAP50 vs model size",
            "model size (MB)",
            "mAP50 (COCO)",
            &points(|r| r.size_mb),
        )?,
    )?;
    let mut bars: Vec<(String, f64)> = reports
        .iter()
        .map(|r| (r.name.clone(), r.metrics.mean.map50_coco))
        .collect();
    bars.sort_by(|a, b| b.1.total_cmp(&a.1).then(a.0.cmp(&b.0)));
    out.write(
        "map50_ranking.png",
        &plots::bars("Models sorted by mAP50", "mAP50 (COCO)", &bars)?,
    )?;
    let report = Report {
        data: args.data.display().to_string(),
        split: args.split.clone(),
        images: images.len(),
        ground_truth_boxes: images.iter().map(|i| i.labels.len()).sum(),
        dataset_classes: data_names.clone(),
        onnxruntime_library: backend::ort_library().map(|p| p.display().to_string()),
        models: reports,
    };
    let timing: BTreeMap<&str, Option<Timing>> = report
        .models
        .iter()
        .map(|m| (m.name.as_str(), m.timing))
        .collect();
    out.write_json("timing.json", &timing)?;
    let mut untimed = report.clone();
    for m in &mut untimed.models {
        m.timing = None;
    }
    out.write_json("metrics.json", &untimed)?;
    out.write("comparison.csv", comparison_csv(&report.models).as_bytes())?;
    for f in [
        "metrics.json",
        "timing.json",
        "comparison.csv",
        "map50_vs_inference_time.png",
        "map50_vs_model_size.png",
        "map50_ranking.png",
    ] {
        manifest.add_output(f);
    }
    manifest.detail("images", report.images);
    manifest.detail("ground_truth_boxes", report.ground_truth_boxes);
    manifest.detail("onnxruntime_library", &report.onnxruntime_library);
    manifest.detail("timing", &timing);
    manifest.finish();
    out.write_json("manifest.json", &manifest)?;
    let dir = out.commit()?;
    ctx.info(format!("wrote {}", dir.display()));
    ctx.print_summary(&report, &render_table(&report))?;
    Ok(Outcome::Success)
}

/// Features of every image of a split through one detector.
fn split_features(
    det: &mut Detector,
    images: &[SplitImage],
    conf: f32,
    label: &str,
    ctx: &RunContext,
) -> Result<Vec<Vec<f64>>> {
    let mut nms = det.nms();
    nms.conf = conf;
    det.set_nms(nms);
    let bar = progress_bar(images.len() as u64, label, ctx.quiet);
    let mut out = Vec::with_capacity(images.len());
    for im in images {
        let img = image::open(&im.path)
            .with_context(|| format!("image {} does not decode", im.path.display()))?
            .to_rgb8();
        let dets = det
            .detect(&img)
            .with_context(|| format!("detector on {}", im.path.display()))?;
        out.push(extract_features(&dets, im.width, im.height).to_vec());
        bar.inc(1);
    }
    bar.finish_and_clear();
    Ok(out)
}

fn features_csv(images: &[SplitImage], x: &[Vec<f64>], y: &[usize]) -> String {
    let mut s = format!("image,label_fallen,{}\n", FEATURE_NAMES.join(","));
    for ((im, row), label) in images.iter().zip(x).zip(y) {
        let name = im
            .path
            .file_name()
            .map(|n| n.to_string_lossy().into_owned())
            .unwrap_or_default();
        let vals: Vec<String> = row.iter().map(|v| format!("{v:.6}")).collect();
        s.push_str(&format!("{name},{label},{}\n", vals.join(",")));
    }
    s
}

#[derive(Debug, Clone, Serialize)]
struct MultiStageModel {
    model: String,
    path: String,
    backend: &'static str,
    head: &'static str,
    train_images: usize,
    test_images: usize,
    train_fallen: usize,
    test_fallen: usize,
    classifiers: Vec<ClassifierReport>,
}

#[allow(clippy::too_many_arguments)]
fn run_multi_stage(
    args: &Args,
    ctx: &RunContext,
    out: OutputDir,
    mut manifest: Manifest,
    test_images: &[SplitImage],
    data_names: &[String],
    opts: &DetectorOptions,
    model_names: &[String],
) -> Result<Outcome> {
    let Some(fallen) = data_names.iter().position(|n| n == "fallen") else {
        bail!(
            "--multi-stage needs a dataset class named \"fallen\" (classes: {})",
            data_names.join(", ")
        );
    };
    let mut train_images = load_split(&args.data, &args.train_split, data_names.len())?;
    if let Some(n) = args.limit {
        train_images.truncate(n);
    }
    let image_label = |im: &SplitImage| usize::from(im.labels.iter().any(|l| l.class == fallen));
    let y_train: Vec<usize> = train_images.iter().map(image_label).collect();
    let y_test: Vec<usize> = test_images.iter().map(image_label).collect();
    let mut models = Vec::new();
    for (path, name) in args.model.iter().zip(model_names) {
        let mut det = Detector::load(path, opts)
            .with_context(|| format!("cannot load model {}", path.display()))?;
        if !det.names().iter().any(|n| n == "person") {
            bail!(
                "--multi-stage: model {} has no COCO \"person\" class (classes: {})",
                path.display(),
                det.names().join(", ")
            );
        }
        ctx.info(format!(
            "{name}: {} backend, {} head; features of {} train and {} {} images",
            det.backend().as_str(),
            det.head().as_str(),
            train_images.len(),
            test_images.len(),
            args.split
        ));
        let x_train = split_features(&mut det, &train_images, args.conf, name, ctx)?;
        let x_test = split_features(&mut det, test_images, args.conf, name, ctx)?;
        out.write(
            format!("{name}/features_{}.csv", args.train_split),
            features_csv(&train_images, &x_train, &y_train).as_bytes(),
        )?;
        out.write(
            format!("{name}/features_{}.csv", args.split),
            features_csv(test_images, &x_test, &y_test).as_bytes(),
        )?;
        let mut reports = Vec::new();
        for kind in ClassifierKind::ALL {
            let r = classify::train_and_test(kind, &x_train, &y_train, &x_test, &y_test, args.seed)
                .with_context(|| format!("{name}: {}", kind.as_str()))?;
            out.write(
                format!("{name}/confusion_{}.png", kind.as_str()),
                &plots::confusion_matrix_axes(
                    &format!("{name} + {}", kind.as_str()),
                    &["not fallen".to_string(), "fallen".to_string()],
                    &r.metrics.confusion,
                    "predicted",
                    "true",
                )?,
            )?;
            reports.push(r);
        }
        let pr: Vec<plots::Curve> = reports
            .iter()
            .map(|r| plots::Curve {
                label: format!("{} AP {:.3}", r.classifier, r.average_precision),
                x: r.pr_recall.clone(),
                y: r.pr_precision.clone(),
            })
            .collect();
        out.write(
            format!("{name}/multi_stage_pr.png"),
            &plots::line_plot(
                &format!("{name}: PR curves (fallen)"),
                "recall",
                "precision",
                &pr,
            )?,
        )?;
        let rocs: Vec<plots::Curve> = reports
            .iter()
            .map(|r| plots::Curve {
                label: format!("{} AUC {:.3}", r.classifier, r.roc_auc),
                x: r.roc_fpr.clone(),
                y: r.roc_tpr.clone(),
            })
            .collect();
        out.write(
            format!("{name}/multi_stage_roc.png"),
            &plots::line_plot(
                &format!("{name}: ROC curves (fallen)"),
                "false positive rate",
                "true positive rate",
                &rocs,
            )?,
        )?;
        models.push(MultiStageModel {
            model: name.clone(),
            path: path.display().to_string(),
            backend: det.backend().as_str(),
            head: det.head().as_str(),
            train_images: train_images.len(),
            test_images: test_images.len(),
            train_fallen: y_train.iter().sum(),
            test_fallen: y_test.iter().sum(),
            classifiers: reports,
        });
    }
    let mut csv = String::from(
        "model,classifier,accuracy,macro_precision,macro_recall,macro_f1,weighted_precision,weighted_recall,weighted_f1,average_precision,roc_auc\n",
    );
    let mut table = format!(
        "{:<24} {:<20} {:>6} {:>8} {:>8} {:>8} {:>8} {:>8} {:>8} {:>6} {:>6}\n",
        "YOLO model",
        "classifier",
        "ACC",
        "macroPR",
        "macroRE",
        "macroF1",
        "wPR",
        "wRE",
        "wF1",
        "AP",
        "AUC"
    );
    for m in &models {
        for r in &m.classifiers {
            let k = &r.metrics;
            csv.push_str(&format!(
                "{},{},{:.6},{:.6},{:.6},{:.6},{:.6},{:.6},{:.6},{:.6},{:.6}\n",
                m.model,
                r.classifier,
                k.accuracy,
                k.macro_precision,
                k.macro_recall,
                k.macro_f1,
                k.weighted_precision,
                k.weighted_recall,
                k.weighted_f1,
                r.average_precision,
                r.roc_auc
            ));
            table.push_str(&format!(
                "{:<24} {:<20} {:>6.3} {:>8.3} {:>8.3} {:>8.3} {:>8.3} {:>8.3} {:>8.3} {:>6.3} {:>6.3}\n",
                m.model,
                r.classifier,
                k.accuracy,
                k.macro_precision,
                k.macro_recall,
                k.macro_f1,
                k.weighted_precision,
                k.weighted_recall,
                k.weighted_f1,
                r.average_precision,
                r.roc_auc
            ));
        }
    }
    // The paper's Table tab:classifier_averages: per classifier, macro metrics averaged over
    // the YOLO models.
    let mut avg = String::from("classifier,precision,recall,f1,accuracy\n");
    for kind in ClassifierKind::ALL {
        let rs: Vec<&ClassifierReport> = models
            .iter()
            .flat_map(|m| m.classifiers.iter())
            .filter(|r| r.classifier == kind.as_str())
            .collect();
        let n = rs.len().max(1) as f64;
        let mean = |f: fn(&ClassifierReport) -> f64| rs.iter().map(|r| f(r)).sum::<f64>() / n;
        avg.push_str(&format!(
            "{},{:.6},{:.6},{:.6},{:.6}\n",
            kind.as_str(),
            mean(|r| r.metrics.macro_precision),
            mean(|r| r.metrics.macro_recall),
            mean(|r| r.metrics.macro_f1),
            mean(|r| r.metrics.accuracy)
        ));
    }
    out.write("multi_stage.csv", csv.as_bytes())?;
    out.write("classifier_averages.csv", avg.as_bytes())?;
    out.write_json("multi_stage.json", &models)?;
    for f in [
        "multi_stage.csv",
        "classifier_averages.csv",
        "multi_stage.json",
    ] {
        manifest.add_output(f);
    }
    for m in &models {
        manifest.add_output(format!("{}/", m.model));
    }
    manifest.detail("train_images", train_images.len());
    manifest.detail("test_images", test_images.len());
    manifest.detail("feature_names", FEATURE_NAMES);
    manifest.finish();
    out.write_json("manifest.json", &manifest)?;
    let dir = out.commit()?;
    ctx.info(format!("wrote {}", dir.display()));
    ctx.print_summary(&models, &table)?;
    Ok(Outcome::Success)
}
