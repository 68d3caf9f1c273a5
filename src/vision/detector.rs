//! The detector API: load an ONNX detector, detect on an image → boxes with class names and
//! scores in original-image pixels. Used by `eval-vision` and by `pipeline-run`.
//!
//! ```no_run
//! use falltool::vision::{Detector, DetectorOptions};
//! let mut det = Detector::load("model.onnx".as_ref(), &DetectorOptions::default())?;
//! let img = image::open("frame.png")?.to_rgb8();
//! for d in det.detect(&img)? {
//!     println!("{} {:.2} {:?}", d.class_name, d.score, d.xyxy);
//! }
//! # Ok::<(), anyhow::Error>(())
//! ```

use std::path::{Path, PathBuf};
use std::time::Instant;

use image::RgbImage;
use serde::Serialize;

use super::backend::{BackendChoice, BackendError, BackendKind, Engine};
use super::heads::{self, Head, HeadError, NmsParams};
use super::preprocess::{self, ChannelOrder};

/// The 80 COCO class names in the order COCO-trained detectors (and FastestDet's `coco.names`)
/// use.
pub const COCO_NAMES: [&str; 80] = [
    "person",
    "bicycle",
    "car",
    "motorcycle",
    "airplane",
    "bus",
    "train",
    "truck",
    "boat",
    "traffic light",
    "fire hydrant",
    "stop sign",
    "parking meter",
    "bench",
    "bird",
    "cat",
    "dog",
    "horse",
    "sheep",
    "cow",
    "elephant",
    "bear",
    "zebra",
    "giraffe",
    "backpack",
    "umbrella",
    "handbag",
    "tie",
    "suitcase",
    "frisbee",
    "skis",
    "snowboard",
    "sports ball",
    "kite",
    "baseball bat",
    "baseball glove",
    "skateboard",
    "surfboard",
    "tennis racket",
    "bottle",
    "wine glass",
    "cup",
    "fork",
    "knife",
    "spoon",
    "bowl",
    "banana",
    "apple",
    "sandwich",
    "orange",
    "broccoli",
    "carrot",
    "hot dog",
    "pizza",
    "donut",
    "cake",
    "chair",
    "couch",
    "potted plant",
    "bed",
    "dining table",
    "toilet",
    "tv",
    "laptop",
    "mouse",
    "remote",
    "keyboard",
    "cell phone",
    "microwave",
    "oven",
    "toaster",
    "sink",
    "refrigerator",
    "book",
    "clock",
    "vase",
    "scissors",
    "teddy bear",
    "hair drier",
    "toothbrush",
];

#[derive(Debug, thiserror::Error)]
pub enum DetectorError {
    #[error("cannot read ONNX model {path}: {why}")]
    Read { path: PathBuf, why: String },
    #[error("model {path}: {why}")]
    Model { path: PathBuf, why: String },
    #[error("model {path}: {source}")]
    Head {
        path: PathBuf,
        #[source]
        source: HeadError,
    },
    #[error(transparent)]
    Backend(#[from] BackendError),
}

/// What the ONNX file says about itself.
#[derive(Debug, Clone, Serialize)]
pub struct ModelInfo {
    pub path: PathBuf,
    pub size_bytes: u64,
    pub input_name: String,
    /// `None` for a symbolic dimension.
    pub input_shape: Vec<Option<usize>>,
    pub output_shape: Vec<Option<usize>>,
    /// Class names from Ultralytics' `names` metadata.
    pub names: Option<Vec<String>>,
    /// Ultralytics' `imgsz` metadata (height, width).
    pub imgsz: Option<(u32, u32)>,
    /// Ultralytics' `end2end` metadata (YOLOv10-style output).
    pub end2end: bool,
    /// All metadata entries, sorted by key.
    pub metadata: Vec<(String, String)>,
}

/// Parses Ultralytics' `names` metadata, a Python dict literal such as
/// `{0: 'Normal', 1: 'Fall'}`, into names ordered by class id.
pub fn parse_names_literal(text: &str) -> Option<Vec<String>> {
    let inner = text.trim().strip_prefix('{')?.strip_suffix('}')?;
    let mut chars = inner.chars().peekable();
    let mut pairs: Vec<(usize, String)> = Vec::new();
    loop {
        while chars.peek().is_some_and(|c| c.is_whitespace() || *c == ',') {
            chars.next();
        }
        if chars.peek().is_none() {
            break;
        }
        let mut num = String::new();
        while let Some(c) = chars.peek().copied().filter(char::is_ascii_digit) {
            num.push(c);
            chars.next();
        }
        let id: usize = num.parse().ok()?;
        while chars.peek().is_some_and(|c| c.is_whitespace()) {
            chars.next();
        }
        if chars.next()? != ':' {
            return None;
        }
        while chars.peek().is_some_and(|c| c.is_whitespace()) {
            chars.next();
        }
        let quote = chars.next()?;
        if quote != '\'' && quote != '"' {
            return None;
        }
        let mut name = String::new();
        loop {
            match chars.next()? {
                '\\' => name.push(chars.next()?),
                c if c == quote => break,
                c => name.push(c),
            }
        }
        pairs.push((id, name));
    }
    pairs.sort_by_key(|p| p.0);
    if pairs.iter().enumerate().any(|(i, p)| p.0 != i) {
        return None;
    }
    Some(pairs.into_iter().map(|p| p.1).collect())
}

/// Reads the model's input/output shapes and metadata.
pub fn read_model_info(path: &Path) -> Result<ModelInfo, DetectorError> {
    let size_bytes = std::fs::metadata(path)
        .map_err(|e| DetectorError::Read {
            path: path.to_path_buf(),
            why: e.to_string(),
        })?
        .len();
    let bytes = std::fs::read(path).map_err(|e| DetectorError::Read {
        path: path.to_path_buf(),
        why: e.to_string(),
    })?;
    let interface = crate::formats::onnx::read_interface(&bytes).map_err(|e| match e {
        crate::formats::onnx::OnnxError::Decode(_) => DetectorError::Read {
            path: path.to_path_buf(),
            why: e.to_string(),
        },
        _ => DetectorError::Model {
            path: path.to_path_buf(),
            why: e.to_string(),
        },
    })?;
    let metadata = interface.metadata;
    let get = |k: &str| {
        metadata
            .iter()
            .find(|(key, _)| key == k)
            .map(|(_, v)| v.as_str())
    };
    let names = get("names").and_then(parse_names_literal);
    let imgsz = get("imgsz").and_then(|v| {
        let nums: Vec<u32> = v
            .trim_matches(|c| c == '[' || c == ']' || c == '(' || c == ')')
            .split(',')
            .filter_map(|s| s.trim().parse().ok())
            .collect();
        match nums.as_slice() {
            [h, w] => Some((*h, *w)),
            [s] => Some((*s, *s)),
            _ => None,
        }
    });
    let end2end = get("end2end").is_some_and(|v| v.eq_ignore_ascii_case("true"));
    Ok(ModelInfo {
        path: path.to_path_buf(),
        size_bytes,
        input_name: interface.input_name,
        input_shape: interface.input_shape,
        output_shape: interface.output_shape,
        names,
        imgsz,
        end2end,
        metadata,
    })
}

/// How to load and run a detector.
#[derive(Debug, Clone, Serialize)]
pub struct DetectorOptions {
    pub backend: BackendChoice,
    /// Output layout; `None` detects it from the output shape and metadata.
    pub head: Option<Head>,
    pub nms: NmsParams,
    /// Input size for models with symbolic input dimensions (default: metadata `imgsz`, else
    /// 640).
    pub imgsz: Option<u32>,
    /// Class names when the model carries none (default for 80 classes: COCO).
    pub names: Option<Vec<String>>,
    /// ONNX Runtime intra-op threads (0: its default).
    pub threads: usize,
}

impl Default for DetectorOptions {
    /// Ultralytics' prediction defaults: conf 0.25, IoU 0.7, 300 detections.
    fn default() -> Self {
        Self {
            backend: BackendChoice::Auto,
            head: None,
            nms: NmsParams {
                conf: 0.25,
                iou: 0.7,
                max_det: 300,
            },
            imgsz: None,
            names: None,
            threads: 0,
        }
    }
}

/// One detection in original-image pixels.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Detection {
    /// `x1 y1 x2 y2`.
    pub xyxy: [f32; 4],
    pub score: f32,
    pub class_id: usize,
    pub class_name: String,
}

/// Seconds spent per stage on one image.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize)]
pub struct StageTimes {
    pub preprocess_s: f64,
    pub inference_s: f64,
    pub postprocess_s: f64,
}

/// A loaded detector.
#[derive(Debug)]
pub struct Detector {
    engine: Engine,
    backend: BackendKind,
    head: Head,
    names: Vec<String>,
    in_w: u32,
    in_h: u32,
    nms: NmsParams,
    info: ModelInfo,
    /// Seconds spent loading (reading, building the session, first-shape check).
    pub load_s: f64,
}

impl Detector {
    /// Loads an ONNX detector.
    pub fn load(path: &Path, opts: &DetectorOptions) -> Result<Self, DetectorError> {
        let t0 = Instant::now();
        let info = read_model_info(path)?;
        let model_err = |why: String| DetectorError::Model {
            path: path.to_path_buf(),
            why,
        };
        let (def_h, def_w) = info
            .imgsz
            .unwrap_or((opts.imgsz.unwrap_or(640), opts.imgsz.unwrap_or(640)));
        let (in_h, in_w) = match info.input_shape.as_slice() {
            [_, c, h, w] => {
                if c.is_some_and(|c| c != 3) {
                    return Err(model_err(format!(
                        "input {:?} has {} channels, expected 3",
                        info.input_name,
                        c.unwrap_or(0)
                    )));
                }
                (h.map_or(def_h, |v| v as u32), w.map_or(def_w, |v| v as u32))
            }
            other => {
                return Err(model_err(format!(
                    "input {:?} has shape {other:?}, expected [1, 3, H, W]",
                    info.input_name
                )));
            }
        };
        let shape = [1, 3, in_h as usize, in_w as usize];
        let (mut engine, backend) = Engine::load(path, opts.backend, shape, opts.threads)?;
        let out_shape: Vec<usize> =
            if info.output_shape.iter().all(Option::is_some) && !info.output_shape.is_empty() {
                info.output_shape.iter().map(|d| d.unwrap_or(0)).collect()
            } else {
                let zeros = vec![0f32; shape.iter().product()];
                engine.run(&zeros, shape)?.0
            };
        let meta_nc = info.names.as_ref().map(Vec::len);
        let head = match opts.head {
            Some(h) => {
                heads::class_count(h, &out_shape).map_err(|source| DetectorError::Head {
                    path: path.to_path_buf(),
                    source,
                })?;
                h
            }
            None => heads::detect_head(&out_shape, meta_nc, info.end2end).map_err(|source| {
                DetectorError::Head {
                    path: path.to_path_buf(),
                    source,
                }
            })?,
        };
        let nc = heads::class_count(head, &out_shape).unwrap_or(0);
        let names = match (&info.names, &opts.names) {
            (Some(n), _) => n.clone(),
            (None, Some(n)) => {
                if nc != 0 && n.len() != nc {
                    return Err(model_err(format!(
                        "the model predicts {nc} classes but {} names were given",
                        n.len()
                    )));
                }
                n.clone()
            }
            (None, None) if nc == 80 => COCO_NAMES.iter().map(|s| s.to_string()).collect(),
            (None, None) => (0..nc.max(1)).map(|i| i.to_string()).collect(),
        };
        Ok(Self {
            engine,
            backend,
            head,
            names,
            in_w,
            in_h,
            nms: opts.nms,
            info,
            load_s: t0.elapsed().as_secs_f64(),
        })
    }

    pub fn head(&self) -> Head {
        self.head
    }
    pub fn backend(&self) -> BackendKind {
        self.backend
    }
    pub fn names(&self) -> &[String] {
        &self.names
    }
    pub fn info(&self) -> &ModelInfo {
        &self.info
    }
    /// Network input size (width, height).
    pub fn input_size(&self) -> (u32, u32) {
        (self.in_w, self.in_h)
    }
    pub fn nms(&self) -> NmsParams {
        self.nms
    }
    /// Changes the post-processing thresholds.
    pub fn set_nms(&mut self, nms: NmsParams) {
        self.nms = nms;
    }

    /// The network input for an image (FastestDet: plain `INTER_AREA` resize, BGR; the others:
    /// Ultralytics letterbox, RGB), as a planar `1 × 3 × H × W` tensor.
    pub fn preprocess(&self, img: &RgbImage) -> Vec<f32> {
        match self.head {
            Head::FastestDet => {
                let resized = preprocess::resize_area(img, self.in_w, self.in_h);
                preprocess::to_chw_tensor(&resized, ChannelOrder::Bgr)
            }
            _ => {
                let (w, h) = img.dimensions();
                let plan = preprocess::letterbox_plan(w, h, self.in_w, self.in_h, None);
                let boxed = preprocess::apply_plan(img, &plan);
                preprocess::to_chw_tensor(&boxed, ChannelOrder::Rgb)
            }
        }
    }

    /// Detects on an image.
    pub fn detect(&mut self, img: &RgbImage) -> Result<Vec<Detection>, DetectorError> {
        Ok(self.detect_timed(img)?.0)
    }

    /// Detects on an image and reports the time of each stage.
    pub fn detect_timed(
        &mut self,
        img: &RgbImage,
    ) -> Result<(Vec<Detection>, StageTimes), DetectorError> {
        let t0 = Instant::now();
        let input = self.preprocess(img);
        let t1 = Instant::now();
        let (shape, data) = self
            .engine
            .run(&input, [1, 3, self.in_h as usize, self.in_w as usize])?;
        let t2 = Instant::now();
        let dets = self.postprocess(&shape, &data, img.dimensions())?;
        let t3 = Instant::now();
        Ok((
            dets,
            StageTimes {
                preprocess_s: (t1 - t0).as_secs_f64(),
                inference_s: (t2 - t1).as_secs_f64(),
                postprocess_s: (t3 - t2).as_secs_f64(),
            },
        ))
    }

    /// Decodes a raw output into detections on an image of `(w, h)` pixels.
    pub fn postprocess(
        &self,
        shape: &[usize],
        data: &[f32],
        (w, h): (u32, u32),
    ) -> Result<Vec<Detection>, DetectorError> {
        let raw = heads::postprocess(self.head, shape, data, &self.nms, self.in_w, self.in_h)
            .map_err(|source| DetectorError::Head {
                path: self.info.path.clone(),
                source,
            })?;
        Ok(raw
            .into_iter()
            .map(|r| {
                let xyxy = match self.head {
                    Head::FastestDet => {
                        let sx = w as f32 / self.in_w as f32;
                        let sy = h as f32 / self.in_h as f32;
                        [
                            (r.xyxy[0] * sx).clamp(0.0, w as f32),
                            (r.xyxy[1] * sy).clamp(0.0, h as f32),
                            (r.xyxy[2] * sx).clamp(0.0, w as f32),
                            (r.xyxy[3] * sy).clamp(0.0, h as f32),
                        ]
                    }
                    _ => preprocess::unletterbox_box(r.xyxy, self.in_w, self.in_h, w, h),
                };
                Detection {
                    xyxy,
                    score: r.score,
                    class_id: r.class,
                    class_name: self
                        .names
                        .get(r.class)
                        .cloned()
                        .unwrap_or_else(|| r.class.to_string()),
                }
            })
            .collect())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn parses_ultralytics_names() {
        assert_eq!(
            parse_names_literal("{0: 'Normal', 1: 'Fall'}").unwrap(),
            vec!["Normal", "Fall"]
        );
        assert_eq!(
            parse_names_literal("{1: \"b\", 0: 'it\\'s'}").unwrap(),
            vec!["it's", "b"]
        );
        assert!(parse_names_literal("{0: 'a', 2: 'c'}").is_none());
        assert!(parse_names_literal("[a, b]").is_none());
    }
}
