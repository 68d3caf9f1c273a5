//! Vision-based fallen-person detection (paper §"Vision-based Fallen People Detection").
//!
//! - [`efpds`]: the E-FPDS annotation format, its conversion to the Ultralytics YOLO layout
//!   (resizing/letterboxing, clipping, Ultralytics' label checks) and the paper's split table
//!   (Table `tab:fallen_count`).
//! - [`crate::formats::yolo`]: the YOLO dataset (`data.yaml`, `labels/*.txt`) they read and
//!   yolo-convert writes.
//! - [`preprocess`]: Ultralytics' letterbox and FastestDet's plain resize.
//! - [`heads`]: decoding the output tensors of YOLOv8/11/12, YOLOv10, YOLOv5 and FastestDet,
//!   class-wise NMS.
//! - [`backend`]: ONNX inference with ONNX Runtime (`ort`, loaded dynamically) or `tract`.
//! - [`detector`]: the detector API (load a model, detect on an image) used by eval-vision and
//!   pipeline-run.
//! - [`metrics`]: COCO AP (pycocotools' algorithm), Ultralytics-style AP, P/R, confusion matrix.
//! - [`features`]: the paper's `extract_features` vector for the multi-stage classifier.
//! - [`classify`]: the multi-stage classifiers and their metrics.
//! - [`classify`]'s [`classify::SceneClassifier`]: the second stage fitted once, saved as JSON.
//! - [`evaluate`]: the [`evaluate::Validator`] that runs a detector over a dataset split (the
//!   evaluation loop of eval-vision), class matching; [`report`]: its tables and figures.
//! - [`multistage`]: eval-vision --multi-stage's features, fitted classifiers and tables.
//! - [`convert`]: yolo-convert's E-FPDS → YOLO conversion of a whole tree.
//! - [`plots`]: the paper's PNG figures.

pub mod backend;
pub mod classify;
pub mod convert;
pub mod detector;
pub mod efpds;
pub mod evaluate;
pub mod features;
pub mod heads;
pub mod metrics;
pub mod multistage;
pub mod plots;
pub mod preprocess;
pub mod report;

pub use detector::{Detection, Detector, DetectorOptions};
