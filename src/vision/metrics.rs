//! Detection metrics (paper §"End-to-End YOLO", Eq. `eq:map`, Tables `tab:yolo_performance`
//! and `tab:precision_recall`).
//!
//! - **COCO AP** reproduces pycocotools' `COCOeval` (bbox, area "all", `maxDets` 300): per image
//!   and class, detections sorted by descending score (stable) are matched greedily to the
//!   unmatched ground truth box of highest IoU ≥ t (ties go to the later box, as pycocotools);
//!   per class all detections are sorted by score (stable, images in order), precision is made
//!   monotone from the right and read at the 101 recall thresholds 0, 0.01, …, 1
//!   (`searchsorted` left; 0 beyond the last recall); AP is their mean. AP50–95 averages
//!   t = 0.50, 0.55, …, 0.95. Classes without ground truth are left out of the mean.
//! - **Ultralytics-style AP** integrates the same matches the way Ultralytics' `compute_ap`
//!   does: the precision envelope with sentinels (recall 0 → precision 1, recall 1 → 0),
//!   linearly interpolated at 101 points and integrated with the trapezoid rule.
//! - Precision and recall at the chosen confidence use the IoU-0.5 matches of the detections
//!   scoring at least `conf`.
//! - The confusion matrix follows Ultralytics' layout: rows predicted class, columns true
//!   class, the last row/column "background"; detections ≥ `conf` matched (class-agnostic,
//!   greedy by score) to ground truth at IoU ≥ 0.45.

use serde::Serialize;

/// A ground-truth box (`x1 y1 x2 y2`, pixels).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct GtBox {
    pub image: usize,
    pub class: usize,
    pub xyxy: [f64; 4],
}

/// A scored detection (`x1 y1 x2 y2`, pixels).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct DetBox {
    pub image: usize,
    pub class: usize,
    pub xyxy: [f64; 4],
    pub score: f64,
}

/// pycocotools' maximum detections per image for AP.
pub const MAX_DETS: usize = 300;

/// `np.linspace(.5, .95, 10)`.
pub fn iou_thresholds() -> [f64; 10] {
    let step = (0.95 - 0.5) / 9.0;
    let mut t = [0.0; 10];
    for (i, v) in t.iter_mut().enumerate() {
        *v = i as f64 * step + 0.5;
    }
    t[9] = 0.95;
    t
}

/// `np.linspace(0, 1, 101)`.
pub fn recall_thresholds() -> [f64; 101] {
    let step = 1.0 / 100.0;
    let mut r = [0.0; 101];
    for (i, v) in r.iter_mut().enumerate() {
        *v = i as f64 * step;
    }
    r[100] = 1.0;
    r
}

/// IoU as pycocotools' `bbIou` computes it (no +1).
pub fn box_iou(d: &[f64; 4], g: &[f64; 4]) -> f64 {
    let w = d[2].min(g[2]) - d[0].max(g[0]);
    if w <= 0.0 {
        return 0.0;
    }
    let h = d[3].min(g[3]) - d[1].max(g[1]);
    if h <= 0.0 {
        return 0.0;
    }
    let i = w * h;
    let da = (d[2] - d[0]) * (d[3] - d[1]);
    let ga = (g[2] - g[0]) * (g[3] - g[1]);
    i / (da + ga - i)
}

/// One class's detections in pycocotools' accumulation order, with match flags per IoU
/// threshold, and its ground-truth count.
#[derive(Debug, Clone, Default)]
struct ClassMatches {
    scores: Vec<f64>,
    /// `tp[t][i]`: detection i matched at threshold t.
    tp: Vec<Vec<bool>>,
    n_gt: usize,
}

fn match_class(n_images: usize, class: usize, gts: &[GtBox], dets: &[DetBox]) -> ClassMatches {
    let thrs = iou_thresholds();
    let mut by_image_gt: Vec<Vec<&GtBox>> = vec![Vec::new(); n_images];
    for g in gts.iter().filter(|g| g.class == class) {
        if g.image < n_images {
            by_image_gt[g.image].push(g);
        }
    }
    let mut by_image_dt: Vec<Vec<&DetBox>> = vec![Vec::new(); n_images];
    for d in dets.iter().filter(|d| d.class == class) {
        if d.image < n_images {
            by_image_dt[d.image].push(d);
        }
    }
    let mut out = ClassMatches {
        tp: vec![Vec::new(); thrs.len()],
        n_gt: by_image_gt.iter().map(Vec::len).sum(),
        ..Default::default()
    };
    for (gt, mut dt) in by_image_gt.into_iter().zip(by_image_dt) {
        // Stable sort by descending score (np.argsort(-score, kind='mergesort')).
        dt.sort_by(|a, b| b.score.total_cmp(&a.score));
        dt.truncate(MAX_DETS);
        let ious: Vec<Vec<f64>> = dt
            .iter()
            .map(|d| gt.iter().map(|g| box_iou(&d.xyxy, &g.xyxy)).collect())
            .collect();
        for (ti, &t) in thrs.iter().enumerate() {
            let mut gt_matched = vec![false; gt.len()];
            for row in &ious {
                let mut best = t.min(1.0 - 1e-10);
                let mut m = None;
                for (gi, &iou) in row.iter().enumerate() {
                    if gt_matched[gi] || iou < best {
                        continue;
                    }
                    best = iou;
                    m = Some(gi);
                }
                if let Some(gi) = m {
                    gt_matched[gi] = true;
                }
                out.tp[ti].push(m.is_some());
            }
        }
        out.scores.extend(dt.iter().map(|d| d.score));
    }
    // Accumulate: one stable sort of the concatenation by descending score.
    let mut order: Vec<usize> = (0..out.scores.len()).collect();
    order.sort_by(|&a, &b| out.scores[b].total_cmp(&out.scores[a]));
    out.scores = order.iter().map(|&i| out.scores[i]).collect();
    for tp in &mut out.tp {
        *tp = order.iter().map(|&i| tp[i]).collect();
    }
    out
}

/// Cumulative recall and precision (pycocotools: `tp / (tp + fp + eps)`).
fn pr_arrays(tp: &[bool], n_gt: usize, eps: f64) -> (Vec<f64>, Vec<f64>) {
    let (mut tps, mut fps) = (0.0, 0.0);
    let mut rc = Vec::with_capacity(tp.len());
    let mut pr = Vec::with_capacity(tp.len());
    for &m in tp {
        if m {
            tps += 1.0;
        } else {
            fps += 1.0;
        }
        rc.push(tps / n_gt as f64);
        pr.push(tps / (fps + tps + eps));
    }
    (rc, pr)
}

/// pycocotools' 101-point interpolated precision at the recall thresholds.
fn coco_precision_at_recalls(tp: &[bool], n_gt: usize) -> [f64; 101] {
    let (rc, mut pr) = pr_arrays(tp, n_gt, f64::EPSILON);
    for i in (1..pr.len()).rev() {
        if pr[i] > pr[i - 1] {
            pr[i - 1] = pr[i];
        }
    }
    let mut q = [0.0; 101];
    for (qi, r) in q.iter_mut().zip(recall_thresholds()) {
        let pi = rc.partition_point(|&x| x < r);
        if pi >= pr.len() {
            break;
        }
        *qi = pr[pi];
    }
    q
}

/// `np.interp(x, xp, fp)` for non-decreasing `xp`.
fn np_interp(x: f64, xp: &[f64], fp: &[f64]) -> f64 {
    let n = xp.len();
    if x <= xp[0] {
        return if x < xp[0] {
            fp[0]
        } else {
            fp[xp.partition_point(|&v| v <= x) - 1]
        };
    }
    if x >= xp[n - 1] {
        return fp[n - 1];
    }
    let j = xp.partition_point(|&v| v <= x) - 1;
    let slope = (fp[j + 1] - fp[j]) / (xp[j + 1] - xp[j]);
    let mut y = slope * (x - xp[j]) + fp[j];
    if y.is_nan() {
        y = slope * (x - xp[j + 1]) + fp[j + 1];
        if y.is_nan() && fp[j] == fp[j + 1] {
            y = fp[j];
        }
    }
    y
}

/// Ultralytics' `compute_ap` (method "interp"): envelope with sentinels, 101-point trapezoid.
pub fn ultralytics_ap(recall: &[f64], precision: &[f64]) -> f64 {
    let mut mrec = Vec::with_capacity(recall.len() + 2);
    mrec.push(0.0);
    mrec.extend_from_slice(recall);
    mrec.push(1.0);
    let mut mpre = Vec::with_capacity(precision.len() + 2);
    mpre.push(1.0);
    mpre.extend_from_slice(precision);
    mpre.push(0.0);
    for i in (0..mpre.len() - 1).rev() {
        mpre[i] = mpre[i].max(mpre[i + 1]);
    }
    let xs = recall_thresholds();
    let ys: Vec<f64> = xs.iter().map(|&x| np_interp(x, &mrec, &mpre)).collect();
    xs.windows(2)
        .zip(ys.windows(2))
        .map(|(x, y)| (x[1] - x[0]) * (y[0] + y[1]) / 2.0)
        .sum()
}

/// Metrics of one class.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ClassMetrics {
    pub class: String,
    pub n_gt: usize,
    /// Detections scoring ≥ conf.
    pub n_det: usize,
    pub precision: f64,
    pub recall: f64,
    pub ap50_coco: f64,
    pub ap50_95_coco: f64,
    pub ap50_ultralytics: f64,
    pub ap50_95_ultralytics: f64,
}

/// Means over the classes that have ground truth.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct MeanMetrics {
    pub precision: f64,
    pub recall: f64,
    pub map50_coco: f64,
    pub map50_95_coco: f64,
    pub map50_ultralytics: f64,
    pub map50_95_ultralytics: f64,
}

/// A class's interpolated PR curve at IoU 0.5 (pycocotools' 101 recall points).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct PrCurve {
    pub class: String,
    pub recall: Vec<f64>,
    pub precision: Vec<f64>,
}

/// Everything `eval-vision` reports for one model.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct DetectionMetrics {
    pub conf: f64,
    pub per_class: Vec<ClassMetrics>,
    pub mean: MeanMetrics,
    pub pr_curves: Vec<PrCurve>,
    /// Rows predicted (classes then background), columns true (classes then background).
    pub confusion_matrix: Vec<Vec<usize>>,
}

fn mean(v: impl Iterator<Item = f64>) -> f64 {
    let (s, n) = v.fold((0.0, 0usize), |(s, n), x| (s + x, n + 1));
    if n == 0 { 0.0 } else { s / n as f64 }
}

/// Evaluates detections against ground truth over `n_images` images and `names.len()` classes.
pub fn evaluate(
    n_images: usize,
    names: &[String],
    gts: &[GtBox],
    dets: &[DetBox],
    conf: f64,
) -> DetectionMetrics {
    let mut per_class = Vec::new();
    let mut pr_curves = Vec::new();
    for (k, name) in names.iter().enumerate() {
        let m = match_class(n_images, k, gts, dets);
        let mut coco = [0.0; 10];
        let mut ultra = [0.0; 10];
        let mut curve50 = [0.0; 101];
        if m.n_gt > 0 {
            for (t, tp) in m.tp.iter().enumerate() {
                let q = coco_precision_at_recalls(tp, m.n_gt);
                coco[t] = q.iter().sum::<f64>() / q.len() as f64;
                if t == 0 {
                    curve50 = q;
                }
                let (rc, pr) = pr_arrays(tp, m.n_gt, 0.0);
                // Ultralytics divides by n_l + 1e-16 and tpc + fpc (never 0 here).
                let rc: Vec<f64> = rc
                    .iter()
                    .map(|r| r * m.n_gt as f64 / (m.n_gt as f64 + 1e-16))
                    .collect();
                ultra[t] = if rc.is_empty() {
                    0.0
                } else {
                    ultralytics_ap(&rc, &pr)
                };
            }
        }
        let n_det = m.scores.iter().filter(|&&s| s >= conf).count();
        let tp_at_conf = m.tp[0][..n_det].iter().filter(|&&b| b).count();
        per_class.push(ClassMetrics {
            class: name.clone(),
            n_gt: m.n_gt,
            n_det,
            precision: if n_det == 0 {
                0.0
            } else {
                tp_at_conf as f64 / n_det as f64
            },
            recall: if m.n_gt == 0 {
                0.0
            } else {
                tp_at_conf as f64 / m.n_gt as f64
            },
            ap50_coco: coco[0],
            ap50_95_coco: coco.iter().sum::<f64>() / 10.0,
            ap50_ultralytics: ultra[0],
            ap50_95_ultralytics: ultra.iter().sum::<f64>() / 10.0,
        });
        pr_curves.push(PrCurve {
            class: name.clone(),
            recall: recall_thresholds().to_vec(),
            precision: curve50.to_vec(),
        });
    }
    let with_gt = || per_class.iter().filter(|c| c.n_gt > 0);
    let mean = MeanMetrics {
        precision: mean(with_gt().map(|c| c.precision)),
        recall: mean(with_gt().map(|c| c.recall)),
        map50_coco: mean(with_gt().map(|c| c.ap50_coco)),
        map50_95_coco: mean(with_gt().map(|c| c.ap50_95_coco)),
        map50_ultralytics: mean(with_gt().map(|c| c.ap50_ultralytics)),
        map50_95_ultralytics: mean(with_gt().map(|c| c.ap50_95_ultralytics)),
    };
    DetectionMetrics {
        conf,
        confusion_matrix: confusion_matrix(n_images, names.len(), gts, dets, conf, 0.45),
        per_class,
        mean,
        pr_curves,
    }
}

/// Ultralytics-layout confusion matrix (see the module docs).
pub fn confusion_matrix(
    n_images: usize,
    nc: usize,
    gts: &[GtBox],
    dets: &[DetBox],
    conf: f64,
    iou_thr: f64,
) -> Vec<Vec<usize>> {
    let mut m = vec![vec![0usize; nc + 1]; nc + 1];
    for img in 0..n_images {
        let gt: Vec<&GtBox> = gts
            .iter()
            .filter(|g| g.image == img && g.class < nc)
            .collect();
        let mut dt: Vec<&DetBox> = dets
            .iter()
            .filter(|d| d.image == img && d.score >= conf && d.class < nc)
            .collect();
        dt.sort_by(|a, b| b.score.total_cmp(&a.score));
        let mut used = vec![false; gt.len()];
        for d in dt {
            let mut best = (iou_thr, None);
            for (gi, g) in gt.iter().enumerate() {
                let iou = box_iou(&d.xyxy, &g.xyxy);
                if !used[gi] && iou >= best.0 {
                    best = (iou, Some(gi));
                }
            }
            match best.1 {
                Some(gi) => {
                    used[gi] = true;
                    m[d.class][gt[gi].class] += 1;
                }
                None => m[d.class][nc] += 1,
            }
        }
        for (gi, g) in gt.iter().enumerate() {
            if !used[gi] {
                m[nc][g.class] += 1;
            }
        }
    }
    m
}

#[cfg(test)]
mod tests {
    use super::*;

    fn xywh(b: &serde_json::Value) -> [f64; 4] {
        let v: Vec<f64> = b
            .as_array()
            .unwrap()
            .iter()
            .map(|x| x.as_f64().unwrap())
            .collect();
        [v[0], v[1], v[0] + v[2], v[1] + v[3]]
    }

    /// `../shared/fixtures/coco_ap.json`: pycocotools 2.0 on a two-class detection set.
    #[test]
    fn coco_ap_equals_pycocotools() {
        let path = concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/../shared/fixtures/coco_ap.json"
        );
        let text = std::fs::read_to_string(path).expect("the shared fixtures sit beside the repo");
        let f: serde_json::Value = serde_json::from_str(&text).unwrap();
        let gt = &f["ground_truth"];
        let images: Vec<i64> = gt["images"]
            .as_array()
            .unwrap()
            .iter()
            .map(|i| i["id"].as_i64().unwrap())
            .collect();
        let mut sorted = images.clone();
        sorted.sort();
        let img_index = |id: i64| sorted.iter().position(|&x| x == id).unwrap();
        let cats: Vec<(i64, String)> = gt["categories"]
            .as_array()
            .unwrap()
            .iter()
            .map(|c| {
                (
                    c["id"].as_i64().unwrap(),
                    c["name"].as_str().unwrap().to_string(),
                )
            })
            .collect();
        let cat_index = |id: i64| cats.iter().position(|c| c.0 == id).unwrap();
        let gts: Vec<GtBox> = gt["annotations"]
            .as_array()
            .unwrap()
            .iter()
            .map(|a| GtBox {
                image: img_index(a["image_id"].as_i64().unwrap()),
                class: cat_index(a["category_id"].as_i64().unwrap()),
                xyxy: xywh(&a["bbox"]),
            })
            .collect();
        let dets: Vec<DetBox> = f["detections"]
            .as_array()
            .unwrap()
            .iter()
            .map(|d| DetBox {
                image: img_index(d["image_id"].as_i64().unwrap()),
                class: cat_index(d["category_id"].as_i64().unwrap()),
                xyxy: xywh(&d["bbox"]),
                score: d["score"].as_f64().unwrap(),
            })
            .collect();
        let names: Vec<String> = cats.iter().map(|c| c.1.clone()).collect();
        let m = evaluate(images.len(), &names, &gts, &dets, 0.25);
        let want50 = f["mAP50"].as_f64().unwrap();
        let want = f["mAP50_95"].as_f64().unwrap();
        assert!(
            (m.mean.map50_coco - want50).abs() < 1e-6,
            "{} vs {want50}",
            m.mean.map50_coco
        );
        assert!(
            (m.mean.map50_95_coco - want).abs() < 1e-6,
            "{} vs {want}",
            m.mean.map50_95_coco
        );
        for (c, w) in m
            .per_class
            .iter()
            .zip(f["AP50_per_class"].as_array().unwrap())
        {
            assert!((c.ap50_coco - w.as_f64().unwrap()).abs() < 1e-6);
        }
        // The Ultralytics-style figure is a different integration of the same matches.
        assert!(m.mean.map50_ultralytics > 0.0 && m.mean.map50_ultralytics <= 1.0);
    }

    #[test]
    fn perfect_and_missing_detections() {
        let names = vec!["a".to_string(), "b".to_string()];
        let gts = vec![
            GtBox {
                image: 0,
                class: 0,
                xyxy: [0.0, 0.0, 10.0, 10.0],
            },
            GtBox {
                image: 1,
                class: 0,
                xyxy: [5.0, 5.0, 15.0, 15.0],
            },
        ];
        let dets = vec![DetBox {
            image: 0,
            class: 0,
            xyxy: [0.0, 0.0, 10.0, 10.0],
            score: 0.9,
        }];
        let m = evaluate(2, &names, &gts, &dets, 0.5);
        let a = &m.per_class[0];
        // Recall 0.5 reached at precision 1: 51 of 101 recall points → 51/101.
        assert!((a.ap50_coco - 51.0 / 101.0).abs() < 1e-12);
        assert_eq!((a.precision, a.recall), (1.0, 0.5));
        // Ultralytics: envelope 1 up to recall 0.5, then a linear fall to 0 at recall 1
        // between the points 0.5 and 1: trapezoids give 0.5 + 0.25 - tiny grid effects.
        assert!(
            (a.ap50_ultralytics - 0.75).abs() < 1e-9,
            "{}",
            a.ap50_ultralytics
        );
        // Class b has no ground truth: excluded from the mean.
        assert_eq!(m.mean.map50_coco, a.ap50_coco);
        assert_eq!(
            m.confusion_matrix,
            vec![vec![1, 0, 0], vec![0, 0, 0], vec![1, 0, 0]]
        );
    }

    #[test]
    fn interp_matches_numpy_edge_cases() {
        let xp = [0.0, 0.5, 0.5, 1.0];
        let fp = [1.0, 1.0, 0.5, 0.0];
        assert_eq!(np_interp(0.5, &xp, &fp), 0.5);
        assert_eq!(np_interp(0.75, &xp, &fp), 0.25);
        assert_eq!(np_interp(1.0, &xp, &fp), 0.0);
        assert_eq!(np_interp(0.25, &xp, &fp), 1.0);
    }
}
