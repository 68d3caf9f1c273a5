//! What eval-vision writes for the end-to-end detectors (paper Table `tab:yolo_performance`
//! and its comparison plots): the per-model report, `comparison.csv`, the text table and the
//! PNGs, built from [`super::evaluate`]'s results.

use crate::formats::csv_text;
use std::fmt::Write;
use std::path::Path;

use serde::Serialize;

use super::Detector;
use super::evaluate::Timing;
use super::metrics::DetectionMetrics;
use super::plots::{self, PlotError};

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

impl ModelReport {
    pub fn new(
        name: &str,
        path: &Path,
        detector: &Detector,
        mapping: &[Option<usize>],
        classes: &[String],
        metrics: DetectionMetrics,
        timing: Timing,
    ) -> Self {
        let size_bytes = detector.info().size_bytes;
        Self {
            name: name.to_string(),
            path: path.display().to_string(),
            size_bytes,
            size_mb: size_bytes as f64 / 1e6,
            backend: detector.backend().as_str(),
            head: detector.head().as_str(),
            input_size: detector.input_size(),
            model_classes: detector.names().to_vec(),
            class_mapping: mapping
                .iter()
                .map(|m| m.map(|i| classes[i].clone()))
                .collect(),
            timing: Some(timing),
            metrics,
        }
    }

    /// `MODEL/pr_curve.png`: PR curve per class at IoU 0.5.
    pub fn pr_curve_png(&self) -> Result<Vec<u8>, PlotError> {
        let m = &self.metrics;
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
        plots::line_plot(
            &format!("{}: precision-recall at IoU 0.5", self.name),
            "recall",
            "precision",
            &curves,
        )
    }

    /// `MODEL/confusion_matrix.png` at the report's confidence.
    pub fn confusion_png(&self, classes: &[String], conf: f32) -> Result<Vec<u8>, PlotError> {
        let mut labels = classes.to_vec();
        labels.push("background".into());
        plots::confusion_matrix(
            &format!("{}: confusion matrix (conf {conf})", self.name),
            &labels,
            &self.metrics.confusion_matrix,
        )
    }
}

/// `metrics.json` (without times) and the `--json` summary (with them).
#[derive(Debug, Clone, Serialize)]
pub struct Report {
    pub data: String,
    pub split: String,
    pub images: usize,
    pub ground_truth_boxes: usize,
    pub dataset_classes: Vec<String>,
    pub onnxruntime_library: Option<String>,
    pub models: Vec<ModelReport>,
}

impl Report {
    /// The report without wall-clock times (byte-identical between runs).
    pub fn untimed(&self) -> Self {
        let mut r = self.clone();
        for m in &mut r.models {
            m.timing = None;
        }
        r
    }

    /// Per model name, its timing (`timing.json`).
    pub fn timing(&self) -> std::collections::BTreeMap<&str, Option<Timing>> {
        self.models
            .iter()
            .map(|m| (m.name.as_str(), m.timing))
            .collect()
    }

    /// The comparison PNGs, by file name: mAP50 against inference time and model size, and
    /// the sorted mAP50 bars.
    pub fn comparison_pngs(&self) -> Result<Vec<(&'static str, Vec<u8>)>, PlotError> {
        let points = |x: fn(&ModelReport) -> f64| -> Vec<plots::Point> {
            self.models
                .iter()
                .map(|r| plots::Point {
                    label: r.name.clone(),
                    x: x(r),
                    y: r.metrics.mean.map50_coco,
                })
                .collect()
        };
        let time = plots::scatter(
            "mAP50 vs inference time",
            "inference time per image (ms)",
            "mAP50 (COCO)",
            &points(|r| r.timing.map_or(0.0, |t| t.inference_s) * 1e3),
        )?;
        let size = plots::scatter(
            "mAP50 vs model size",
            "model size (MB)",
            "mAP50 (COCO)",
            &points(|r| r.size_mb),
        )?;
        let mut bars: Vec<(String, f64)> = self
            .models
            .iter()
            .map(|r| (r.name.clone(), r.metrics.mean.map50_coco))
            .collect();
        bars.sort_by(|a, b| b.1.total_cmp(&a.1).then(a.0.cmp(&b.0)));
        let ranking = plots::bars("Models sorted by mAP50", "mAP50 (COCO)", &bars)?;
        Ok(vec![
            ("map50_vs_inference_time.png", time),
            ("map50_vs_model_size.png", size),
            ("map50_ranking.png", ranking),
        ])
    }

    /// `comparison.csv`: one row per model (times in ms).
    pub fn comparison_csv(&self) -> String {
        let mut rows = vec![
            [
                "model",
                "backend",
                "head",
                "size_mb",
                "map50_coco",
                "map50_95_coco",
                "map50_ultralytics",
                "map50_95_ultralytics",
                "precision",
                "recall",
                "load_ms",
                "preprocess_ms",
                "inference_ms",
                "postprocess_ms",
                "total_ms",
            ]
            .map(String::from)
            .to_vec(),
        ];
        for m in &self.models {
            let t = m.timing.unwrap_or_default();
            let mm = &m.metrics.mean;
            let mut row = vec![m.name.clone(), m.backend.into(), m.head.into()];
            row.push(format!("{:.3}", m.size_mb));
            for v in [
                mm.map50_coco,
                mm.map50_95_coco,
                mm.map50_ultralytics,
                mm.map50_95_ultralytics,
                mm.precision,
                mm.recall,
            ] {
                row.push(format!("{v:.6}"));
            }
            for s in [
                t.load_s,
                t.preprocess_s,
                t.inference_s,
                t.postprocess_s,
                t.total_per_image_s,
            ] {
                row.push(format!("{:.3}", s * 1e3));
            }
            rows.push(row);
        }
        csv_text(&rows)
    }

    /// The text summary.
    pub fn table(&self) -> String {
        let mut s = String::new();
        let _ = writeln!(
            s,
            "{} split {:?}: {} images, {} boxes, classes {}",
            self.data,
            self.split,
            self.images,
            self.ground_truth_boxes,
            self.dataset_classes.join(", ")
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
        for m in &self.models {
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
            self.models.first().map_or(0.0, |m| m.metrics.conf)
        );
        s
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::vision::metrics::MeanMetrics;

    fn report() -> Report {
        let metrics = DetectionMetrics {
            conf: 0.25,
            per_class: Vec::new(),
            mean: MeanMetrics {
                precision: 1.0,
                recall: 0.5,
                map50_coco: 0.75,
                map50_95_coco: 0.5,
                map50_ultralytics: 0.7,
                map50_95_ultralytics: 0.4,
            },
            pr_curves: Vec::new(),
            confusion_matrix: vec![vec![0; 2]; 2],
        };
        let model = ModelReport {
            name: "m,1".into(),
            path: "m.onnx".into(),
            size_bytes: 2_000_000,
            size_mb: 2.0,
            backend: "tract",
            head: "v8",
            input_size: (64, 64),
            model_classes: vec!["a".into()],
            class_mapping: vec![Some("a".into())],
            timing: Some(Timing {
                inference_s: 0.002,
                ..Default::default()
            }),
            metrics,
        };
        Report {
            data: "d.yaml".into(),
            split: "test".into(),
            images: 1,
            ground_truth_boxes: 1,
            dataset_classes: vec!["a".into()],
            onnxruntime_library: None,
            models: vec![model],
        }
    }

    #[test]
    fn comparison_csv_formats_and_quotes() {
        let csv = report().comparison_csv();
        let row = csv.lines().nth(1).unwrap();
        assert_eq!(
            row,
            "\"m,1\",tract,v8,2.000,0.750000,0.500000,0.700000,0.400000,1.000000,0.500000,\
             0.000,0.000,2.000,0.000,0.000"
        );
        assert!(csv.starts_with("model,backend,head,size_mb,"));
    }

    #[test]
    fn untimed_report_drops_only_times() {
        let r = report();
        let json = serde_json::to_value(r.untimed()).unwrap();
        assert!(json["models"][0].get("timing").is_none());
        assert_eq!(json["models"][0]["size_mb"], 2.0);
        assert!(r.timing()["m,1"].is_some());
        assert!(r.table().contains("P, R at conf 0.25"));
    }
}
