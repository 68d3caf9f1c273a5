//! The multi-stage evaluation of eval-vision --multi-stage (paper §"Multi Stage Detection",
//! Tables `tab:classifier_averages`, `tab:top_3_dombination`, Fig.
//! `fig:classifiers_results`): a COCO detector's boxes become scene features per image, and
//! each classifier kind is fitted once on the train split ([`SceneClassifier`]) and reported
//! on the test split.

use std::fmt::Write;

use serde::Serialize;

use super::Detector;
use super::classify::{ClassifierKind, ClassifierReport, ClassifyError, SceneClassifier};
use super::evaluate::EvalError;
use super::features::extract_features;
use super::plots::{self, PlotError};
use crate::formats::csv_text;
use crate::formats::features::FeatureTable;
use crate::formats::yolo::SplitImage;

/// The scene-feature vector of every image of a split through `detector` at confidence
/// `conf`; `on_image` is called after each image.
pub fn split_features(
    detector: &mut Detector,
    images: &[SplitImage],
    conf: f32,
    on_image: &mut dyn FnMut(),
) -> Result<Vec<Vec<f64>>, EvalError> {
    let mut nms = detector.nms();
    nms.conf = conf;
    detector.set_nms(nms);
    let mut out = Vec::with_capacity(images.len());
    for im in images {
        let img = image::open(&im.path)
            .map_err(|error| EvalError::Image {
                path: im.path.clone(),
                error,
            })?
            .to_rgb8();
        let dets = detector.detect(&img).map_err(|error| EvalError::Detect {
            model: detector.info().path.clone(),
            image: im.path.clone(),
            error: Box::new(error),
        })?;
        out.push(extract_features(&dets, im.width, im.height).to_vec());
        on_image();
    }
    Ok(out)
}

/// Image labels: 1 if any ground-truth box has class `fallen`, else 0.
pub fn image_labels(images: &[SplitImage], fallen: usize) -> Vec<usize> {
    images
        .iter()
        .map(|im| usize::from(im.has_class(fallen)))
        .collect()
}

/// A split's features as the `features_SPLIT.csv` table.
pub fn feature_table(images: &[SplitImage], x: &[Vec<f64>], y: &[usize]) -> FeatureTable {
    FeatureTable {
        images: images.iter().map(SplitImage::file_name).collect(),
        labels: y.to_vec(),
        rows: x.to_vec(),
    }
}

/// Every classifier kind fitted on the train features and reported on the test features.
pub fn fit_all(
    x_train: &[Vec<f64>],
    y_train: &[usize],
    x_test: &[Vec<f64>],
    y_test: &[usize],
    seed: u64,
) -> Result<Vec<(SceneClassifier, ClassifierReport)>, (ClassifierKind, ClassifyError)> {
    ClassifierKind::ALL
        .iter()
        .map(|&kind| {
            let c = SceneClassifier::fit(kind, x_train, y_train, seed).map_err(|e| (kind, e))?;
            if x_test.is_empty() {
                return Err((kind, ClassifyError::Empty));
            }
            let r = c.report(x_test, y_test);
            Ok((c, r))
        })
        .collect()
}

/// One detector's multi-stage results (`multi_stage.json`).
#[derive(Debug, Clone, Serialize)]
pub struct MultiStageModel {
    pub model: String,
    pub path: String,
    pub backend: &'static str,
    pub head: &'static str,
    pub train_images: usize,
    pub test_images: usize,
    pub train_fallen: usize,
    pub test_fallen: usize,
    pub classifiers: Vec<ClassifierReport>,
}

impl MultiStageModel {
    /// `MODEL/confusion_KIND.png` for one classifier.
    pub fn confusion_png(&self, r: &ClassifierReport) -> Result<Vec<u8>, PlotError> {
        plots::confusion_matrix_axes(
            &format!("{} + {}", self.model, r.classifier),
            &["not fallen".to_string(), "fallen".to_string()],
            &r.metrics.confusion,
            "predicted",
            "true",
        )
    }

    /// `MODEL/multi_stage_pr.png`: the classifiers' PR curves.
    pub fn pr_png(&self) -> Result<Vec<u8>, PlotError> {
        let pr: Vec<plots::Curve> = self
            .classifiers
            .iter()
            .map(|r| plots::Curve {
                label: format!("{} AP {:.3}", r.classifier, r.average_precision),
                x: r.pr_recall.clone(),
                y: r.pr_precision.clone(),
            })
            .collect();
        plots::line_plot(
            &format!("{}: PR curves (fallen)", self.model),
            "recall",
            "precision",
            &pr,
        )
    }

    /// `MODEL/multi_stage_roc.png`: the classifiers' ROC curves.
    pub fn roc_png(&self) -> Result<Vec<u8>, PlotError> {
        let rocs: Vec<plots::Curve> = self
            .classifiers
            .iter()
            .map(|r| plots::Curve {
                label: format!("{} AUC {:.3}", r.classifier, r.roc_auc),
                x: r.roc_fpr.clone(),
                y: r.roc_tpr.clone(),
            })
            .collect();
        plots::line_plot(
            &format!("{}: ROC curves (fallen)", self.model),
            "false positive rate",
            "true positive rate",
            &rocs,
        )
    }
}

fn metric_cells(r: &ClassifierReport) -> [f64; 9] {
    let k = &r.metrics;
    [
        k.accuracy,
        k.macro_precision,
        k.macro_recall,
        k.macro_f1,
        k.weighted_precision,
        k.weighted_recall,
        k.weighted_f1,
        r.average_precision,
        r.roc_auc,
    ]
}

/// `multi_stage.csv`: one row per detector and classifier.
pub fn multi_stage_csv(models: &[MultiStageModel]) -> String {
    let header = "model,classifier,accuracy,macro_precision,macro_recall,macro_f1,\
                  weighted_precision,weighted_recall,weighted_f1,average_precision,roc_auc";
    let mut rows = vec![header.split(',').map(String::from).collect::<Vec<_>>()];
    for m in models {
        for r in &m.classifiers {
            let mut row = vec![m.model.clone(), r.classifier.to_string()];
            row.extend(metric_cells(r).iter().map(|v| format!("{v:.6}")));
            rows.push(row);
        }
    }
    csv_text(&rows)
}

/// `classifier_averages.csv`, the paper's Table tab:classifier_averages: per classifier, the
/// macro metrics averaged over the detectors.
pub fn classifier_averages_csv(models: &[MultiStageModel]) -> String {
    let mut rows = vec![
        ["classifier", "precision", "recall", "f1", "accuracy"]
            .map(String::from)
            .to_vec(),
    ];
    for kind in ClassifierKind::ALL {
        let rs: Vec<&ClassifierReport> = models
            .iter()
            .flat_map(|m| m.classifiers.iter())
            .filter(|r| r.classifier == kind.as_str())
            .collect();
        let n = rs.len().max(1) as f64;
        let mean = |f: fn(&ClassifierReport) -> f64| rs.iter().map(|r| f(r)).sum::<f64>() / n;
        let mut row = vec![kind.as_str().to_string()];
        for v in [
            mean(|r| r.metrics.macro_precision),
            mean(|r| r.metrics.macro_recall),
            mean(|r| r.metrics.macro_f1),
            mean(|r| r.metrics.accuracy),
        ] {
            row.push(format!("{v:.6}"));
        }
        rows.push(row);
    }
    csv_text(&rows)
}

/// The text summary: one line per detector and classifier.
pub fn table(models: &[MultiStageModel]) -> String {
    let mut s = format!(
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
    for m in models {
        for r in &m.classifiers {
            let c = metric_cells(r);
            let _ = writeln!(
                s,
                "{:<24} {:<20} {:>6.3} {:>8.3} {:>8.3} {:>8.3} {:>8.3} {:>8.3} {:>8.3} {:>6.3} {:>6.3}",
                m.model, r.classifier, c[0], c[1], c[2], c[3], c[4], c[5], c[6], c[7], c[8]
            );
        }
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::formats::yolo::YoloLabel;

    fn label(class: usize) -> YoloLabel {
        YoloLabel {
            class,
            xc: 0.5,
            yc: 0.5,
            w: 0.1,
            h: 0.1,
        }
    }

    #[test]
    fn fits_every_kind_and_tabulates() {
        let mut x = Vec::new();
        let mut y = Vec::new();
        for i in 0..30 {
            let fallen = i % 2;
            x.push(vec![fallen as f64 + (i % 4) as f64 * 0.1, (i % 3) as f64]);
            y.push(fallen);
        }
        let fitted = fit_all(&x[..20], &y[..20], &x[20..], &y[20..], 3).unwrap();
        assert_eq!(fitted.len(), 4);
        let model = MultiStageModel {
            model: "det".into(),
            path: "det.onnx".into(),
            backend: "tract",
            head: "v8",
            train_images: 20,
            test_images: 10,
            train_fallen: 10,
            test_fallen: 5,
            classifiers: fitted.into_iter().map(|(_, r)| r).collect(),
        };
        let csv = multi_stage_csv(std::slice::from_ref(&model));
        assert_eq!(csv.lines().count(), 5);
        assert!(
            csv.lines()
                .nth(1)
                .unwrap()
                .starts_with("det,RandomForest,1.000000,")
        );
        let avg = classifier_averages_csv(std::slice::from_ref(&model));
        assert!(avg.lines().nth(4).unwrap().starts_with("SVM,"));
        assert!(table(&[model]).contains("LogisticRegression"));
        assert!(matches!(
            fit_all(&x[..20], &[0; 20], &x[20..], &y[20..], 3),
            Err((ClassifierKind::RandomForest, ClassifyError::OneClass(_)))
        ));
    }

    #[test]
    fn labels_and_feature_tables() {
        let images = vec![
            SplitImage {
                path: "a/x.png".into(),
                width: 1,
                height: 1,
                labels: vec![label(1), label(0)],
            },
            SplitImage {
                path: "a/y.png".into(),
                width: 1,
                height: 1,
                labels: vec![label(1)],
            },
        ];
        let y = image_labels(&images, 0);
        assert_eq!(y, [1, 0]);
        let t = feature_table(&images, &[vec![0.5; 13], vec![0.0; 13]], &y);
        assert_eq!(t.images, ["x.png", "y.png"]);
        assert!(
            t.to_csv()
                .lines()
                .nth(1)
                .unwrap()
                .starts_with("x.png,1,0.500000")
        );
    }
}
