//! `falltool eval-vision`: evaluate ONNX YOLO detectors on a YOLO dataset split.

use std::path::{Path, PathBuf};

use anyhow::{Context, Result, bail};
use serde::Serialize;

use super::{FileDoc, Outcome, RunContext};
use crate::formats::yolo::{Dataset, SplitImage};
use crate::io::{OutputDir, RunOutput, progress_bar};
use crate::vision::backend::{self, BackendChoice};
use crate::vision::classify::SceneClassifier;
use crate::vision::evaluate::{Validator, match_classes, unique_names};
use crate::vision::features::FEATURE_NAMES;
use crate::vision::heads::{Head, NmsParams};
use crate::vision::multistage::{self, MultiStageModel};
use crate::vision::report::{ModelReport, Report};
use crate::vision::{Detector, DetectorOptions};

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
    FileDoc {
        path: "--multi-stage: OUT/multi_stage.json, OUT/multi_stage.csv",
        what: "The multi-stage layout replaces all of the above but the manifest. Per detector \
               and classifier (random forest, logistic regression, gradient boosting, SVM): \
               accuracy, per-class and macro/weighted precision, recall and F1, confusion \
               matrix, average precision, ROC AUC (the CSV: one row each, 6 decimals; the \
               JSON also the PR and ROC curves and the score of every --split image).",
    },
    FileDoc {
        path: "--multi-stage: OUT/classifier_averages.csv",
        what: "The paper's Table tab:classifier_averages: per classifier, macro precision, \
               recall, F1 and accuracy averaged over the detectors.",
    },
    FileDoc {
        path: "--multi-stage: OUT/MODEL/features_TRAIN.csv, OUT/MODEL/features_SPLIT.csv",
        what: "The scene features of every image: image,label_fallen,<13 extract_features \
               values> with 6 decimals (label 1: some person in the image is fallen); \
               pipeline-run --second-stage-features reads the train file.",
    },
    FileDoc {
        path: "--multi-stage: OUT/MODEL/classifier_KIND.json",
        what: "Each classifier (KIND RandomForest, LogisticRegression, GradientBoosting, SVM) \
               fitted on the train split, to load instead of refitting \
               (vision::classify::SceneClassifier, format falltool-scene-classifier/1; floats \
               are exact decimal strings).",
    },
    FileDoc {
        path: "--multi-stage: OUT/MODEL/confusion_KIND.png, OUT/MODEL/multi_stage_pr.png, \
               OUT/MODEL/multi_stage_roc.png",
        what: "Per detector: each classifier's confusion matrix on --split, and the PR and ROC \
               curves of the four classifiers.",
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

    /// ONNX Runtime intra-op threads (0: its default; more than the CPUs are capped).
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

/// The resolved, validated flags.
struct Settings {
    detector: DetectorOptions,
    conf: f32,
    runs: usize,
}

impl Settings {
    fn from_args(args: &Args) -> Result<Self> {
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
        if args.runs == 0 {
            bail!("--runs must be at least 1");
        }
        // A symbolic-size model is run at --imgsz²: beyond 8192 one image is gigabytes.
        if let Some(n) = args.imgsz.filter(|n| !(32..=MAX_IMGSZ).contains(n)) {
            bail!("--imgsz {n} must be between 32 and {MAX_IMGSZ} pixels");
        }
        Ok(Self {
            detector: DetectorOptions {
                backend: args.backend,
                head: args.head,
                nms: NmsParams {
                    conf: args.ap_conf,
                    iou: args.iou,
                    max_det: args.max_det,
                },
                imgsz: args.imgsz,
                names: None,
                threads: args.threads,
            },
            conf: args.conf,
            runs: args.runs,
        })
    }
}

/// The largest --imgsz.
const MAX_IMGSZ: u32 = 8192;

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

pub fn run(mut args: Args, ctx: &RunContext) -> Result<Outcome> {
    args.threads = ctx.worker_threads("--threads", args.threads);
    let mut settings = Settings::from_args(&args)?;
    let mut run = RunOutput::create(&args.out, args.force, "eval-vision", &args, None)?;
    run.manifest().add_input(&args.data)?;
    for m in &args.model {
        if !m.is_file() {
            bail!("model {} does not exist", m.display());
        }
        run.manifest().add_input(m)?;
    }
    let dataset = Dataset::open(&args.data)?;
    let images = dataset.load_split(&args.split, args.limit)?;
    settings.detector.names = args.names.as_deref().map(read_names_file).transpose()?;
    if args.multi_stage {
        return run_multi_stage(&args, &settings, ctx, run, &dataset, &images);
    }
    let classes = dataset.names();
    let validator = Validator::new(&images, classes, settings.conf, settings.runs);
    let mut models = Vec::new();
    for (path, name) in args.model.iter().zip(unique_names(&args.model)) {
        let mut det = Detector::load(path, &settings.detector)
            .with_context(|| format!("cannot load model {}", path.display()))?;
        let mapping = match_classes(det.names(), classes, args.class_map.as_deref())
            .with_context(|| format!("model {}", path.display()))?;
        ctx.info(format!(
            "{name}: {} backend, {} head, input {}x{}, classes {}",
            det.backend().as_str(),
            det.head().as_str(),
            det.input_size().0,
            det.input_size().1,
            det.names().join(", ")
        ));
        let load_s = det.load_s;
        let bar = progress_bar(images.len() as u64, &name, ctx.quiet);
        let eval = validator.evaluate(&mut det, path, load_s, &mapping, &mut || bar.inc(1))?;
        bar.finish_and_clear();
        let report = ModelReport::new(
            &name,
            path,
            &det,
            &mapping,
            classes,
            eval.metrics,
            eval.timing,
        );
        run.write_json(&format!("{name}/detections.json"), &eval.detections)?;
        run.write(&format!("{name}/pr_curve.png"), &report.pr_curve_png()?)?;
        let confusion = report.confusion_png(classes, settings.conf)?;
        run.write(&format!("{name}/confusion_matrix.png"), &confusion)?;
        models.push(report);
    }
    let report = Report {
        data: args.data.display().to_string(),
        split: args.split.clone(),
        images: images.len(),
        ground_truth_boxes: validator.ground_truth_boxes(),
        dataset_classes: classes.to_vec(),
        onnxruntime_library: backend::ort_library().map(|p| p.display().to_string()),
        models,
    };
    let timing = report.timing();
    run.write_json("metrics.json", &report.untimed())?;
    run.write_json("timing.json", &timing)?;
    run.write("comparison.csv", report.comparison_csv().as_bytes())?;
    for (file, png) in report.comparison_pngs()? {
        run.write(file, &png)?;
    }
    run.detail("images", report.images);
    run.detail("ground_truth_boxes", report.ground_truth_boxes);
    run.detail("onnxruntime_library", &report.onnxruntime_library);
    let dir = run.commit()?;
    ctx.info(format!("wrote {}", dir.display()));
    ctx.print_summary(&report, &report.table())?;
    Ok(Outcome::Success)
}

/// The multi-stage mode: per detector, scene features of the train split and --split, the
/// four classifiers fitted on train (saved) and reported on --split.
fn run_multi_stage(
    args: &Args,
    settings: &Settings,
    ctx: &RunContext,
    mut run: RunOutput,
    dataset: &Dataset,
    test_images: &[SplitImage],
) -> Result<Outcome> {
    let classes = dataset.names();
    let Some(fallen) = classes.iter().position(|n| n == "fallen") else {
        bail!(
            "--multi-stage needs a dataset class named \"fallen\" (classes: {})",
            classes.join(", ")
        );
    };
    let train_images = dataset.load_split(&args.train_split, args.limit)?;
    let y_train = multistage::image_labels(&train_images, fallen);
    let y_test = multistage::image_labels(test_images, fallen);
    let mut models = Vec::new();
    for (path, name) in args.model.iter().zip(unique_names(&args.model)) {
        let mut det = Detector::load(path, &settings.detector)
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
        let mut features = |images: &[SplitImage]| -> Result<Vec<Vec<f64>>> {
            let bar = progress_bar(images.len() as u64, &name, ctx.quiet);
            let x =
                multistage::split_features(&mut det, images, settings.conf, &mut || bar.inc(1))?;
            bar.finish_and_clear();
            Ok(x)
        };
        let x_train = features(&train_images)?;
        let x_test = features(test_images)?;
        // The per-model folder is listed once in the manifest (`MODEL/`), as before.
        let dir = run.dir();
        for (split, images, x, y) in [
            (&args.train_split, &train_images[..], &x_train, &y_train),
            (&args.split, test_images, &x_test, &y_test),
        ] {
            let table = multistage::feature_table(images, x, y);
            dir.write(
                format!("{name}/features_{split}.csv"),
                table.to_csv().as_bytes(),
            )?;
        }
        let fitted = multistage::fit_all(&x_train, &y_train, &x_test, &y_test, args.seed).map_err(
            |(kind, e)| anyhow::Error::new(e).context(format!("{name}: {}", kind.as_str())),
        )?;
        let (classifiers, reports): (Vec<_>, Vec<_>) = fitted.into_iter().unzip();
        let model = MultiStageModel {
            model: name.clone(),
            path: path.display().to_string(),
            backend: det.backend().as_str(),
            head: det.head().as_str(),
            train_images: train_images.len(),
            test_images: test_images.len(),
            train_fallen: y_train.iter().sum(),
            test_fallen: y_test.iter().sum(),
            classifiers: reports,
        };
        write_classifiers(dir, &model, &classifiers)?;
        models.push(model);
    }
    run.write(
        "multi_stage.csv",
        multistage::multi_stage_csv(&models).as_bytes(),
    )?;
    let averages = multistage::classifier_averages_csv(&models);
    run.write("classifier_averages.csv", averages.as_bytes())?;
    run.write_json("multi_stage.json", &models)?;
    for m in &models {
        run.manifest().add_output(format!("{}/", m.model));
    }
    run.detail("train_images", train_images.len());
    run.detail("test_images", test_images.len());
    run.detail("feature_names", FEATURE_NAMES);
    let dir = run.commit()?;
    ctx.info(format!("wrote {}", dir.display()));
    ctx.print_summary(&models, &multistage::table(&models))?;
    Ok(Outcome::Success)
}

/// `MODEL/classifier_KIND.json`, `MODEL/confusion_KIND.png` and the PR and ROC plots (under
/// the manifest's `MODEL/` entry).
fn write_classifiers(
    dir: &OutputDir,
    model: &MultiStageModel,
    classifiers: &[SceneClassifier],
) -> Result<()> {
    let name = &model.model;
    for (c, r) in classifiers.iter().zip(&model.classifiers) {
        let kind = c.kind().as_str();
        let json = c.to_json();
        dir.write(format!("{name}/classifier_{kind}.json"), json.as_bytes())?;
        dir.write(
            format!("{name}/confusion_{kind}.png"),
            &model.confusion_png(r)?,
        )?;
    }
    dir.write(format!("{name}/multi_stage_pr.png"), &model.pr_png()?)?;
    dir.write(format!("{name}/multi_stage_roc.png"), &model.roc_png()?)?;
    Ok(())
}
