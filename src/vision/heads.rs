//! Decoding detector outputs and class-wise non-maximum suppression.
//!
//! Supported heads (output of the first graph output, batch 1):
//! - [`Head::V8`] — Ultralytics YOLOv8/11/12: `[1, 4+nc, N]`, rows `cx cy w h` then one score per
//!   class (already sigmoid); a candidate's confidence is its best class score
//!   (`multi_label=False`), candidates need NMS.
//! - [`Head::V10`] — YOLOv10 end-to-end: `[1, 300, 6]`, `x1 y1 x2 y2 score class`, no NMS.
//! - [`Head::V5`] — YOLOv5: `[1, N, 5+nc]`, `cx cy w h objectness` then class scores;
//!   confidence = objectness × class score (Ultralytics' v5 `non_max_suppression`).
//! - [`Head::FastestDet`] — FastestDet: `[1, 5+nc, H, W]`, per cell `obj, dx, dy, w, h` then class
//!   scores (obj and classes already activated in the exported graph); score =
//!   obj^0.6 · cls^0.4, centre `((col + tanh dx)/W, (row + tanh dy)/H)`, size `(σ(w), σ(h))`,
//!   all relative to the input image (FastestDet's own `runtime.py`).
//!
//! All boxes come out as `x1 y1 x2 y2` in network-input pixels.

use serde::Serialize;

/// A detector output layout.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Head {
    /// Ultralytics YOLOv8 / YOLO11 / YOLO12, `[1, 4+nc, N]`.
    V8,
    /// YOLOv10 end-to-end, `[1, 300, 6]`.
    V10,
    /// YOLOv5, `[1, N, 5+nc]`.
    V5,
    /// FastestDet, `[1, 5+nc, H, W]`.
    #[value(name = "fastestdet")]
    #[serde(rename = "fastestdet")]
    FastestDet,
}

impl Head {
    pub fn as_str(self) -> &'static str {
        match self {
            Head::V8 => "v8",
            Head::V10 => "v10",
            Head::V5 => "v5",
            Head::FastestDet => "fastestdet",
        }
    }

    /// Whether the head's candidates still need NMS.
    pub fn needs_nms(self) -> bool {
        !matches!(self, Head::V10)
    }
}

#[derive(Debug, thiserror::Error, PartialEq)]
pub enum HeadError {
    #[error(
        "output shape {0:?} fits no known head (v8/v11/v12 [1, 4+nc, N], v10 [1, 300, 6], \
         v5 [1, N, 5+nc], FastestDet [1, 5+nc, H, W])"
    )]
    NoHead(Vec<usize>),
    #[error("output shape {shape:?} does not fit the {head} head{why}")]
    Mismatch {
        shape: Vec<usize>,
        head: &'static str,
        why: String,
    },
    #[error("output has {got} values, but its shape {shape:?} needs {want}")]
    Length {
        shape: Vec<usize>,
        got: usize,
        want: usize,
    },
}

/// A decoded candidate in network-input pixels.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct RawBox {
    pub xyxy: [f32; 4],
    pub score: f32,
    pub class: usize,
}

/// The number of classes a head with this output shape predicts.
pub fn class_count(head: Head, shape: &[usize]) -> Result<usize, HeadError> {
    let mismatch = |why: &str| HeadError::Mismatch {
        shape: shape.to_vec(),
        head: head.as_str(),
        why: why.to_string(),
    };
    match (head, shape) {
        (Head::V8, [1, c, _]) if *c > 4 => Ok(c - 4),
        (Head::V5, [1, _, c]) if *c > 5 => Ok(c - 5),
        (Head::V10, [1, _, 6]) => Ok(0),
        (Head::FastestDet, [1, c, _, _]) if *c > 5 => Ok(c - 5),
        (Head::V8, _) => Err(mismatch(" (expected [1, 4+nc, N])")),
        (Head::V5, _) => Err(mismatch(" (expected [1, N, 5+nc])")),
        (Head::V10, _) => Err(mismatch(" (expected [1, N, 6])")),
        (Head::FastestDet, _) => Err(mismatch(" (expected [1, 5+nc, H, W])")),
    }
}

/// Picks the head from the output shape, the class count from the model's metadata (if any)
/// and Ultralytics' `end2end` metadata flag. Rules: rank 4 → FastestDet; `end2end` or
/// `[1, 300, 6]` → v10; `[1, a, b]` with `a < b` → v8 (channels first, as Ultralytics exports
/// it), otherwise v5; a metadata class count must agree.
pub fn detect_head(
    shape: &[usize],
    meta_nc: Option<usize>,
    end2end: bool,
) -> Result<Head, HeadError> {
    let head = match shape {
        [1, c, h, w] if *c > 5 && *h > 0 && *w > 0 => Head::FastestDet,
        [1, n, 6] if end2end || *n == 300 => Head::V10,
        [1, a, b] if a < b && *a > 4 => Head::V8,
        [1, a, b] if a > b && *b > 5 => Head::V5,
        _ => return Err(HeadError::NoHead(shape.to_vec())),
    };
    if let Some(nc) = meta_nc
        && head != Head::V10
    {
        let got = class_count(head, shape)?;
        if got != nc {
            return Err(HeadError::Mismatch {
                shape: shape.to_vec(),
                head: head.as_str(),
                why: format!(": it predicts {got} classes, the model's names list {nc}"),
            });
        }
    }
    Ok(head)
}

fn xywh_to_xyxy(cx: f32, cy: f32, w: f32, h: f32) -> [f32; 4] {
    [cx - w / 2.0, cy - h / 2.0, cx + w / 2.0, cy + h / 2.0]
}

fn sigmoid(x: f32) -> f32 {
    1.0 / (1.0 + (-x).exp())
}

/// Decodes candidates with confidence above `conf` (strictly, as Ultralytics). `in_w`, `in_h`
/// are the network input size (FastestDet's relative boxes are scaled to it).
pub fn decode(
    head: Head,
    shape: &[usize],
    data: &[f32],
    conf: f32,
    in_w: u32,
    in_h: u32,
) -> Result<Vec<RawBox>, HeadError> {
    let want: usize = shape.iter().product();
    if data.len() != want {
        return Err(HeadError::Length {
            shape: shape.to_vec(),
            got: data.len(),
            want,
        });
    }
    class_count(head, shape)?;
    let mut out = Vec::new();
    match head {
        Head::V8 => {
            let (c, n) = (shape[1], shape[2]);
            let at = |row: usize, i: usize| data[row * n + i];
            for i in 0..n {
                let (mut best, mut cls) = (f32::NEG_INFINITY, 0);
                for k in 4..c {
                    let s = at(k, i);
                    if s > best {
                        best = s;
                        cls = k - 4;
                    }
                }
                if best > conf {
                    out.push(RawBox {
                        xyxy: xywh_to_xyxy(at(0, i), at(1, i), at(2, i), at(3, i)),
                        score: best,
                        class: cls,
                    });
                }
            }
        }
        Head::V5 => {
            let c = shape[2];
            for row in data.chunks_exact(c) {
                let obj = row[4];
                if obj <= conf {
                    continue;
                }
                let (mut best, mut cls) = (f32::NEG_INFINITY, 0);
                for (k, s) in row[5..].iter().enumerate() {
                    let s = s * obj;
                    if s > best {
                        best = s;
                        cls = k;
                    }
                }
                if best > conf {
                    out.push(RawBox {
                        xyxy: xywh_to_xyxy(row[0], row[1], row[2], row[3]),
                        score: best,
                        class: cls,
                    });
                }
            }
        }
        Head::V10 => {
            for row in data.chunks_exact(6) {
                if row[4] > conf && row[5] >= 0.0 && row[5].is_finite() {
                    out.push(RawBox {
                        xyxy: [row[0], row[1], row[2], row[3]],
                        score: row[4],
                        class: row[5].round() as usize,
                    });
                }
            }
        }
        Head::FastestDet => {
            let (c, h, w) = (shape[1], shape[2], shape[3]);
            let plane = h * w;
            for gy in 0..h {
                for gx in 0..w {
                    let at = |k: usize| data[k * plane + gy * w + gx];
                    let obj = at(0);
                    let (mut best, mut cls) = (f32::NEG_INFINITY, 0);
                    for k in 5..c {
                        if at(k) > best {
                            best = at(k);
                            cls = k - 5;
                        }
                    }
                    let score = obj.max(0.0).powf(0.6) * best.max(0.0).powf(0.4);
                    if score > conf {
                        let cx = (gx as f32 + at(1).tanh()) / w as f32;
                        let cy = (gy as f32 + at(2).tanh()) / h as f32;
                        let (bw, bh) = (sigmoid(at(3)), sigmoid(at(4)));
                        let (iw, ih) = (in_w as f32, in_h as f32);
                        out.push(RawBox {
                            xyxy: [
                                (cx - bw / 2.0) * iw,
                                (cy - bh / 2.0) * ih,
                                (cx + bw / 2.0) * iw,
                                (cy + bh / 2.0) * ih,
                            ],
                            score,
                            class: cls,
                        });
                    }
                }
            }
        }
    }
    Ok(out)
}

/// Intersection over union of two `x1 y1 x2 y2` boxes (no +1, as torchvision).
pub fn iou(a: &[f32; 4], b: &[f32; 4]) -> f32 {
    let iw = (a[2].min(b[2]) - a[0].max(b[0])).max(0.0);
    let ih = (a[3].min(b[3]) - a[1].max(b[1])).max(0.0);
    let inter = iw * ih;
    let area = |r: &[f32; 4]| (r[2] - r[0]).max(0.0) * (r[3] - r[1]).max(0.0);
    let union = area(a) + area(b) - inter;
    if union <= 0.0 { 0.0 } else { inter / union }
}

/// Ultralytics' cap on boxes going into NMS.
pub const MAX_NMS: usize = 30_000;

/// Class-wise greedy NMS (torchvision semantics: a box is suppressed by a higher-scoring box of
/// the same class with IoU > `iou_thr`), keeping at most `max_det` boxes, highest score first.
/// Ties in score keep the original order.
pub fn nms_classwise(mut boxes: Vec<RawBox>, iou_thr: f32, max_det: usize) -> Vec<RawBox> {
    boxes.sort_by(|a, b| b.score.total_cmp(&a.score));
    boxes.truncate(MAX_NMS);
    let mut keep: Vec<RawBox> = Vec::new();
    let mut suppressed = vec![false; boxes.len()];
    for i in 0..boxes.len() {
        if suppressed[i] {
            continue;
        }
        keep.push(boxes[i]);
        if keep.len() >= max_det {
            break;
        }
        for j in i + 1..boxes.len() {
            if !suppressed[j]
                && boxes[j].class == boxes[i].class
                && iou(&boxes[i].xyxy, &boxes[j].xyxy) > iou_thr
            {
                suppressed[j] = true;
            }
        }
    }
    keep
}

/// Post-processing thresholds (Ultralytics' `conf`, `iou`, `max_det`).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct NmsParams {
    pub conf: f32,
    pub iou: f32,
    pub max_det: usize,
}

/// Decode, NMS where the head needs it, and the `max_det` cap.
pub fn postprocess(
    head: Head,
    shape: &[usize],
    data: &[f32],
    p: &NmsParams,
    in_w: u32,
    in_h: u32,
) -> Result<Vec<RawBox>, HeadError> {
    let raw = decode(head, shape, data, p.conf, in_w, in_h)?;
    Ok(if head.needs_nms() {
        nms_classwise(raw, p.iou, p.max_det)
    } else {
        let mut raw = raw;
        raw.sort_by(|a, b| b.score.total_cmp(&a.score));
        raw.truncate(p.max_det);
        raw
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn heads_are_recognised_from_shapes() {
        assert_eq!(detect_head(&[1, 6, 8400], Some(2), false), Ok(Head::V8));
        assert_eq!(detect_head(&[1, 84, 8400], None, false), Ok(Head::V8));
        assert_eq!(detect_head(&[1, 300, 6], Some(2), false), Ok(Head::V10));
        assert_eq!(detect_head(&[1, 25200, 85], None, false), Ok(Head::V5));
        assert_eq!(
            detect_head(&[1, 85, 22, 22], None, false),
            Ok(Head::FastestDet)
        );
        assert!(matches!(
            detect_head(&[1, 10], None, false),
            Err(HeadError::NoHead(_))
        ));
        assert!(matches!(
            detect_head(&[1, 7, 8400], Some(2), false),
            Err(HeadError::Mismatch { .. })
        ));
    }

    #[test]
    fn v8_decoding_and_nms() {
        // Three anchors, two classes; anchors 0 and 1 overlap (same class), anchor 2 is class 1.
        let n = 3;
        let rows: [[f32; 3]; 6] = [
            [50.0, 52.0, 200.0],
            [50.0, 50.0, 200.0],
            [20.0, 20.0, 40.0],
            [20.0, 20.0, 40.0],
            [0.9, 0.8, 0.1],
            [0.1, 0.2, 0.7],
        ];
        let data: Vec<f32> = rows.iter().flatten().copied().collect();
        let p = |iou, max_det| NmsParams {
            conf: 0.25,
            iou,
            max_det,
        };
        let out = postprocess(Head::V8, &[1, 6, n], &data, &p(0.7, 300), 640, 640).unwrap();
        assert_eq!(out.len(), 2);
        assert_eq!(out[0].class, 0);
        assert_eq!(out[0].score, 0.9);
        assert_eq!(out[0].xyxy, [40.0, 40.0, 60.0, 60.0]);
        assert_eq!(out[1].class, 1);
        assert_eq!(out[1].xyxy, [180.0, 180.0, 220.0, 220.0]);
        // Raising the IoU threshold above their overlap keeps both class-0 boxes.
        let out = postprocess(Head::V8, &[1, 6, n], &data, &p(0.95, 300), 640, 640).unwrap();
        assert_eq!(out.len(), 3);
        // max_det caps.
        let out = postprocess(Head::V8, &[1, 6, n], &data, &p(0.95, 1), 640, 640).unwrap();
        assert_eq!(out.len(), 1);
    }

    #[test]
    fn v5_multiplies_objectness() {
        let data = [
            10.0, 10.0, 4.0, 4.0, 0.5, 0.9, 0.2, // 0.45 class 0
            30.0, 30.0, 4.0, 4.0, 0.2, 0.1, 1.0, // obj below conf
        ];
        let out = decode(Head::V5, &[1, 2, 7], &data, 0.25, 64, 64).unwrap();
        assert_eq!(out.len(), 1);
        assert!((out[0].score - 0.45).abs() < 1e-6);
        assert_eq!(out[0].xyxy, [8.0, 8.0, 12.0, 12.0]);
    }

    #[test]
    fn fastestdet_cell_decoding() {
        // One 1x2 grid, 1 class: cell 1 has obj 0.8, cls 0.5, offsets 0, size logits 0.
        let (c, h, w) = (6, 1, 2);
        let mut data = vec![0f32; c * h * w];
        data[1] = 0.8; // obj at cell 1
        data[5 * 2 + 1] = 0.5; // class score at cell 1
        let out = decode(Head::FastestDet, &[1, c, h, w], &data, 0.3, 100, 50).unwrap();
        assert_eq!(out.len(), 1);
        let s = 0.8f32.powf(0.6) * 0.5f32.powf(0.4);
        assert!((out[0].score - s).abs() < 1e-6);
        // centre (1 + 0)/2 = 0.5, (0 + 0)/1 = 0; size 0.5 x 0.5.
        let b = out[0].xyxy;
        assert!((b[0] - 25.0).abs() < 1e-4 && (b[2] - 75.0).abs() < 1e-4);
        assert!((b[1] + 12.5).abs() < 1e-4 && (b[3] - 12.5).abs() < 1e-4);
    }

    #[test]
    fn wrong_length_is_an_error() {
        assert!(matches!(
            decode(Head::V8, &[1, 6, 3], &[0.0; 5], 0.1, 1, 1),
            Err(HeadError::Length { .. })
        ));
    }
}
