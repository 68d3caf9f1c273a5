//! The end-to-end detector evaluation of eval-vision (paper §"End-to-End YOLO", Table
//! `tab:yolo_performance`), as Ultralytics' validator: a [`Validator`] holds one dataset split
//! and its ground truth and runs each detector over it, collecting the detections and the
//! time per stage; the metrics themselves are the pure functions of [`super::metrics`].

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use image::RgbImage;
use serde::Serialize;

use super::Detector;
use super::detector::{Detection, DetectorError, StageTimes};
use super::metrics::{self, DetBox, DetectionMetrics, GtBox};
use crate::formats::yolo::SplitImage;

#[derive(Debug, thiserror::Error)]
pub enum EvalError {
    #[error("--class-map: {pair:?} is not MODEL=DATA")]
    ClassMapSyntax { pair: String },
    #[error("--class-map: the model has no class {name:?} (its classes: {})", classes.join(", "))]
    NoModelClass { name: String, classes: Vec<String> },
    #[error("--class-map: the dataset has no class {name:?} (its classes: {})", classes.join(", "))]
    NoDataClass { name: String, classes: Vec<String> },
    #[error(
        "dataset class(es) {} match no model class (model classes: {}); use --class-map",
        missing.iter().map(|s| format!("{s:?}")).collect::<Vec<_>>().join(", "),
        model.join(", ")
    )]
    Unmatched {
        missing: Vec<String>,
        model: Vec<String>,
    },
    #[error("image {} does not decode", path.display())]
    Image {
        path: PathBuf,
        #[source]
        error: image::ImageError,
    },
    #[error("model {} on {}", model.display(), image.display())]
    Detect {
        model: PathBuf,
        image: PathBuf,
        #[source]
        error: Box<DetectorError>,
    },
}

/// What a validator runs: a detector that reports its time per stage (a trait so that the
/// loop is tested without an ONNX model).
pub trait TimedDetector {
    fn detect_timed(
        &mut self,
        img: &RgbImage,
    ) -> Result<(Vec<Detection>, StageTimes), DetectorError>;
}

impl TimedDetector for Detector {
    fn detect_timed(
        &mut self,
        img: &RgbImage,
    ) -> Result<(Vec<Detection>, StageTimes), DetectorError> {
        Detector::detect_timed(self, img)
    }
}

fn norm_name(s: &str) -> String {
    s.trim()
        .to_lowercase()
        .chars()
        .map(|c| if c == '-' || c == ' ' { '_' } else { c })
        .collect()
}

/// Maps each model class to a dataset class (`None`: not evaluated): by `class_map`
/// (`MODEL=DATA,...`) if given, else by name (case-insensitive; '_', '-' and ' ' alike).
/// Every dataset class must be predicted by some model class.
pub fn match_classes(
    model: &[String],
    data: &[String],
    class_map: Option<&str>,
) -> Result<Vec<Option<usize>>, EvalError> {
    let mut explicit: BTreeMap<String, String> = BTreeMap::new();
    if let Some(spec) = class_map {
        for pair in spec.split(',').map(str::trim).filter(|p| !p.is_empty()) {
            let Some((m, d)) = pair.split_once('=') else {
                return Err(EvalError::ClassMapSyntax {
                    pair: pair.to_string(),
                });
            };
            let (m, d) = (m.trim(), d.trim());
            if !model.iter().any(|n| n == m) {
                return Err(EvalError::NoModelClass {
                    name: m.to_string(),
                    classes: model.to_vec(),
                });
            }
            if !data.iter().any(|n| n == d) {
                return Err(EvalError::NoDataClass {
                    name: d.to_string(),
                    classes: data.to_vec(),
                });
            }
            explicit.insert(m.to_string(), d.to_string());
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
    let missing: Vec<String> = data
        .iter()
        .enumerate()
        .filter(|(i, _)| !mapping.contains(&Some(*i)))
        .map(|(_, n)| n.clone())
        .collect();
    if !missing.is_empty() {
        return Err(EvalError::Unmatched {
            missing,
            model: model.to_vec(),
        });
    }
    Ok(mapping)
}

/// Mean seconds per image of each stage, and the load time.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize)]
pub struct Timing {
    pub load_s: f64,
    pub preprocess_s: f64,
    pub inference_s: f64,
    pub postprocess_s: f64,
    pub total_per_image_s: f64,
    pub runs: usize,
    pub images: usize,
}

/// One detection kept for `detections.json` (mapped to a dataset class).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct DetectionRecord {
    pub image: String,
    pub class: String,
    pub score: f32,
    pub xyxy: [f32; 4],
}

/// A detector's run over the split: metrics, timing and every mapped detection.
#[derive(Debug, Clone)]
pub struct ModelEvaluation {
    pub metrics: DetectionMetrics,
    pub timing: Timing,
    pub detections: Vec<DetectionRecord>,
}

/// One dataset split with its ground truth, ready to evaluate detectors on.
#[derive(Debug, Clone)]
pub struct Validator<'a> {
    images: &'a [SplitImage],
    classes: &'a [String],
    ground_truth: Vec<GtBox>,
    /// Confidence of precision, recall and the confusion matrix.
    conf: f32,
    /// Passes over the split for timing (detections come from the first).
    runs: usize,
}

impl<'a> Validator<'a> {
    pub fn new(images: &'a [SplitImage], classes: &'a [String], conf: f32, runs: usize) -> Self {
        let ground_truth = images
            .iter()
            .enumerate()
            .flat_map(|(i, im)| {
                im.labels.iter().map(move |l| GtBox {
                    image: i,
                    class: l.class,
                    xyxy: l.to_xyxy(im.width, im.height),
                })
            })
            .collect();
        Self {
            images,
            classes,
            ground_truth,
            conf,
            runs: runs.max(1),
        }
    }

    pub fn ground_truth_boxes(&self) -> usize {
        self.ground_truth.len()
    }

    /// Runs `detector` (its classes mapped by `mapping`, from [`match_classes`]) over every
    /// image `runs` times; `load_s` is the detector's load time, `model` names it in errors;
    /// `on_image` is called after each image (a progress bar).
    pub fn evaluate(
        &self,
        detector: &mut dyn TimedDetector,
        model: &Path,
        load_s: f64,
        mapping: &[Option<usize>],
        on_image: &mut dyn FnMut(),
    ) -> Result<ModelEvaluation, EvalError> {
        let mut timing = Timing {
            load_s,
            runs: self.runs,
            images: self.images.len(),
            ..Default::default()
        };
        let mut boxes = Vec::new();
        let mut detections = Vec::new();
        for (i, im) in self.images.iter().enumerate() {
            let img = image::open(&im.path)
                .map_err(|error| EvalError::Image {
                    path: im.path.clone(),
                    error,
                })?
                .to_rgb8();
            for run in 0..self.runs {
                let (found, t) =
                    detector
                        .detect_timed(&img)
                        .map_err(|error| EvalError::Detect {
                            model: model.to_path_buf(),
                            image: im.path.clone(),
                            error: Box::new(error),
                        })?;
                timing.preprocess_s += t.preprocess_s;
                timing.inference_s += t.inference_s;
                timing.postprocess_s += t.postprocess_s;
                if run > 0 {
                    continue;
                }
                for d in found {
                    let Some(class) = mapping.get(d.class_id).copied().flatten() else {
                        continue;
                    };
                    boxes.push(DetBox {
                        image: i,
                        class,
                        xyxy: d.xyxy.map(f64::from),
                        score: f64::from(d.score),
                    });
                    detections.push(DetectionRecord {
                        image: im.file_name(),
                        class: self.classes[class].clone(),
                        score: d.score,
                        xyxy: d.xyxy,
                    });
                }
            }
            on_image();
        }
        let per = (self.images.len() * self.runs).max(1) as f64;
        timing.preprocess_s /= per;
        timing.inference_s /= per;
        timing.postprocess_s /= per;
        timing.total_per_image_s = timing.preprocess_s + timing.inference_s + timing.postprocess_s;
        let metrics = metrics::evaluate(
            self.images.len(),
            self.classes,
            &self.ground_truth,
            &boxes,
            f64::from(self.conf),
        );
        Ok(ModelEvaluation {
            metrics,
            timing,
            detections,
        })
    }
}

/// Output names for models: file stems, with `-2`, `-3`, … for repeated stems.
pub fn unique_names(models: &[PathBuf]) -> Vec<String> {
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::formats::yolo::YoloLabel;

    /// Always finds the same boxes: class 0 where the ground truth is, class 1 elsewhere.
    struct Fixed(Vec<Detection>);

    impl TimedDetector for Fixed {
        fn detect_timed(
            &mut self,
            _: &RgbImage,
        ) -> Result<(Vec<Detection>, StageTimes), DetectorError> {
            let t = StageTimes {
                preprocess_s: 1.0,
                inference_s: 2.0,
                postprocess_s: 3.0,
            };
            Ok((self.0.clone(), t))
        }
    }

    fn det(class_id: usize, xyxy: [f32; 4], score: f32) -> Detection {
        Detection {
            xyxy,
            score,
            class_id,
            class_name: String::new(),
        }
    }

    #[test]
    fn class_matching_by_name_and_by_map() {
        let data = vec!["fallen".to_string(), "not_fallen".to_string()];
        let model = vec!["Not-Fallen".to_string(), "FALLEN".to_string(), "x".into()];
        assert_eq!(
            match_classes(&model, &data, None).unwrap(),
            [Some(1), Some(0), None]
        );
        let m = match_classes(&model, &data, Some("x=fallen, Not-Fallen=not_fallen")).unwrap();
        assert_eq!(m, [Some(1), None, Some(0)]);
        let e = match_classes(&model, &data, Some("x=fallen")).unwrap_err();
        assert!(
            e.to_string()
                .contains("\"not_fallen\" match no model class"),
            "{e}"
        );
        let e = match_classes(&model, &data, Some("Fall=fallen")).unwrap_err();
        assert!(e.to_string().contains("the model has no class \"Fall\""));
        assert!(matches!(
            match_classes(&model, &data, Some("x")),
            Err(EvalError::ClassMapSyntax { .. })
        ));
    }

    #[test]
    fn validator_collects_mapped_detections_and_mean_times() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("a.png");
        RgbImage::new(100, 50).save(&path).unwrap();
        let images = vec![SplitImage {
            path,
            width: 100,
            height: 50,
            labels: vec![YoloLabel {
                class: 0,
                xc: 0.5,
                yc: 0.5,
                w: 0.2,
                h: 0.4,
            }],
        }];
        let classes = vec!["fallen".to_string()];
        let v = Validator::new(&images, &classes, 0.25, 2);
        assert_eq!(v.ground_truth_boxes(), 1);
        let mut d = Fixed(vec![
            det(0, [40.0, 15.0, 60.0, 35.0], 0.9),
            det(1, [0.0, 0.0, 5.0, 5.0], 0.8),
        ]);
        let mut ticks = 0;
        let r = v
            .evaluate(
                &mut d,
                Path::new("m.onnx"),
                0.5,
                &[Some(0), None],
                &mut || ticks += 1,
            )
            .unwrap();
        assert_eq!(ticks, 1);
        assert_eq!(r.detections.len(), 1, "the unmapped class is dropped");
        assert_eq!(r.detections[0].image, "a.png");
        assert_eq!(r.metrics.mean.precision, 1.0);
        assert_eq!(r.metrics.mean.recall, 1.0);
        assert!((r.metrics.mean.map50_coco - 1.0).abs() < 1e-12);
        assert_eq!(
            (r.timing.runs, r.timing.images, r.timing.load_s),
            (2, 1, 0.5)
        );
        assert_eq!(r.timing.inference_s, 2.0);
        assert_eq!(r.timing.total_per_image_s, 6.0);
    }

    #[test]
    fn repeated_stems_get_numbered() {
        let names = unique_names(&[
            PathBuf::from("a/yolo.onnx"),
            PathBuf::from("b/yolo.onnx"),
            PathBuf::from("fd.onnx"),
        ]);
        assert_eq!(names, ["yolo", "yolo-2", "fd"]);
    }
}
