//! The paper's `extract_features` (§"Vision-based Fallen People Detection", Multi Stage
//! Detection): a fixed-length vector from a COCO detector's boxes for the image-level fall
//! classifier.
//!
//! Exact definition used here (the paper describes it in prose only). Boxes are taken in
//! coordinates normalised by the image width and height; the relevant classes are COCO
//! `person`, `chair`, `bed` and `couch`; everything else is ignored. In order:
//!
//! | # | name | definition |
//! |---|------|------------|
//! | 0 | `n_person` | number of person boxes |
//! | 1 | `n_chair` | number of chair boxes |
//! | 2 | `n_bed` | number of bed boxes |
//! | 3 | `n_couch` | number of couch boxes |
//! | 4 | `n_relevant` | sum of 0–3 |
//! | 5 | `relevant_mean_width` | mean width of the relevant boxes (0 if none) |
//! | 6 | `relevant_mean_height` | mean height of the relevant boxes (0 if none) |
//! | 7 | `person_yc_mean` | mean of the persons' box-centre y (0 if no person) |
//! | 8 | `person_yc_std` | population standard deviation of it (ddof 0; 0 if no person) |
//! | 9 | `person_yc_max` | maximum of it (0 if no person) |
//! | 10 | `person_yc_min` | minimum of it (0 if no person) |
//! | 11 | `person_wh_ratio_mean` | mean width / height of the person boxes (0 if no person) |
//! | 12 | `min_person_support_distance` | smallest Euclidean distance between the centre of a person box and the centre of a bed, chair or couch box; −1 when there is no person or no such object |

use super::Detection;

/// The feature names, in vector order.
pub const FEATURE_NAMES: [&str; 13] = [
    "n_person",
    "n_chair",
    "n_bed",
    "n_couch",
    "n_relevant",
    "relevant_mean_width",
    "relevant_mean_height",
    "person_yc_mean",
    "person_yc_std",
    "person_yc_max",
    "person_yc_min",
    "person_wh_ratio_mean",
    "min_person_support_distance",
];

/// The COCO classes the features look at.
pub const RELEVANT: [&str; 4] = ["person", "chair", "bed", "couch"];

/// The feature vector of one image's detections (image `w × h` pixels).
pub fn extract_features(dets: &[Detection], w: u32, h: u32) -> [f64; 13] {
    let (w, h) = (f64::from(w.max(1)), f64::from(h.max(1)));
    // (class index in RELEVANT, cx, cy, bw, bh), normalised.
    let boxes: Vec<(usize, f64, f64, f64, f64)> = dets
        .iter()
        .filter_map(|d| {
            let k = RELEVANT.iter().position(|r| *r == d.class_name)?;
            let [x1, y1, x2, y2] = d.xyxy.map(f64::from);
            Some((
                k,
                (x1 + x2) / 2.0 / w,
                (y1 + y2) / 2.0 / h,
                (x2 - x1) / w,
                (y2 - y1) / h,
            ))
        })
        .collect();
    let mut f = [0.0; 13];
    for b in &boxes {
        f[b.0] += 1.0;
    }
    f[4] = boxes.len() as f64;
    if !boxes.is_empty() {
        f[5] = boxes.iter().map(|b| b.3).sum::<f64>() / boxes.len() as f64;
        f[6] = boxes.iter().map(|b| b.4).sum::<f64>() / boxes.len() as f64;
    }
    let persons: Vec<_> = boxes.iter().filter(|b| b.0 == 0).collect();
    if !persons.is_empty() {
        let n = persons.len() as f64;
        let yc: Vec<f64> = persons.iter().map(|b| b.2).collect();
        let mean = yc.iter().sum::<f64>() / n;
        f[7] = mean;
        f[8] = (yc.iter().map(|y| (y - mean).powi(2)).sum::<f64>() / n).sqrt();
        f[9] = yc.iter().copied().fold(f64::NEG_INFINITY, f64::max);
        f[10] = yc.iter().copied().fold(f64::INFINITY, f64::min);
        f[11] = persons
            .iter()
            .map(|b| if b.4 > 0.0 { b.3 / b.4 } else { 0.0 })
            .sum::<f64>()
            / n;
    }
    let supports: Vec<_> = boxes.iter().filter(|b| b.0 != 0).collect();
    f[12] = -1.0;
    let mut best = f64::INFINITY;
    for p in &persons {
        for s in &supports {
            best = best.min(((p.1 - s.1).powi(2) + (p.2 - s.2).powi(2)).sqrt());
        }
    }
    if best.is_finite() {
        f[12] = best;
    }
    f
}

#[cfg(test)]
mod tests {
    use super::*;

    fn det(name: &str, xyxy: [f32; 4]) -> Detection {
        Detection {
            xyxy,
            score: 0.9,
            class_id: 0,
            class_name: name.to_string(),
        }
    }

    #[test]
    fn hand_computed_vector() {
        // 100x100 image: two persons, one bed, one irrelevant dog.
        let dets = vec![
            det("person", [0.0, 0.0, 20.0, 40.0]), // c (0.1, 0.2), 0.2 x 0.4
            det("person", [50.0, 60.0, 90.0, 80.0]), // c (0.7, 0.7), 0.4 x 0.2
            det("bed", [40.0, 40.0, 100.0, 100.0]), // c (0.7, 0.7), 0.6 x 0.6
            det("dog", [0.0, 0.0, 10.0, 10.0]),
        ];
        let f = extract_features(&dets, 100, 100);
        let want = [
            2.0,
            0.0,
            1.0,
            0.0,
            3.0,
            (0.2 + 0.4 + 0.6) / 3.0,
            (0.4 + 0.2 + 0.6) / 3.0,
            0.45,
            0.25,
            0.7,
            0.2,
            (0.5 + 2.0) / 2.0,
            0.0,
        ];
        for (i, (a, b)) in f.iter().zip(want).enumerate() {
            assert!((a - b).abs() < 1e-9, "{}: {a} vs {b}", FEATURE_NAMES[i]);
        }
        let empty = extract_features(&[], 10, 10);
        assert_eq!(empty[12], -1.0);
        assert_eq!(empty[..12], [0.0; 12]);
    }
}
