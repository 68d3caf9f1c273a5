//! The E-FPDS (extended Fallen Person Dataset, Maldonado-Bascón et al. 2019) annotation format and
//! its conversion to the Ultralytics YOLO layout (paper §"Dataset", Table `tab:fallen_count`).
//!
//! E-FPDS facts (from third-party tools that read it): folders `split1 … split13`; each image has
//! a `.txt` of the same stem with one row per person, `class left right top bottom` in absolute
//! pixels (both x values, then both y values); class `1` fallen, `-1` not fallen; an empty file
//! means no person in the image.

use std::collections::BTreeSet;

use serde::Serialize;

use super::preprocess::ResizePlan;

/// The YOLO class names written to `data.yaml`, in class-id order.
pub const YOLO_NAMES: [&str; 2] = ["fallen", "not_fallen"];

/// A person's class in E-FPDS (`1` fallen, `-1` not fallen).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum PersonClass {
    Fallen,
    NotFallen,
}

impl PersonClass {
    /// The YOLO class id (index into [`YOLO_NAMES`]).
    pub fn yolo_id(self) -> usize {
        match self {
            PersonClass::Fallen => 0,
            PersonClass::NotFallen => 1,
        }
    }
}

/// One annotated person, in absolute pixels of the original image.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct EfpdsBox {
    pub class: PersonClass,
    pub left: f64,
    pub right: f64,
    pub top: f64,
    pub bottom: f64,
}

/// A row that was not converted, and why (1-based line number in the annotation file).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct RowIssue {
    pub line: usize,
    pub reason: String,
}

/// The rows of one annotation file that parsed, and the ones that did not.
#[derive(Debug, Clone, Default)]
pub struct ParsedAnnotation {
    pub boxes: Vec<EfpdsBox>,
    pub issues: Vec<RowIssue>,
}

/// Parses an E-FPDS annotation (`class left right top bottom` per line, whitespace- or
/// comma-separated) for an image of `width × height` pixels. Bad rows (wrong column count,
/// non-numbers, unknown class, left > right or top > bottom, a box entirely outside the image)
/// are returned as issues with their line; boxes partly outside are kept (clipped later).
pub fn parse_annotation(text: &str, width: u32, height: u32) -> ParsedAnnotation {
    let mut out = ParsedAnnotation::default();
    for (i, raw) in text.lines().enumerate() {
        let line = i + 1;
        let fields: Vec<&str> = raw
            .split(|c: char| c.is_whitespace() || c == ',')
            .filter(|f| !f.is_empty())
            .collect();
        if fields.is_empty() {
            continue;
        }
        let mut issue = |reason: String| out.issues.push(RowIssue { line, reason });
        if fields.len() != 5 {
            issue(format!(
                "expected 5 columns (class left right top bottom), found {}",
                fields.len()
            ));
            continue;
        }
        let mut values = [0.0f64; 5];
        let mut bad_number = None;
        for (v, f) in values.iter_mut().zip(&fields) {
            match f.parse::<f64>() {
                Ok(x) if x.is_finite() => *v = x,
                _ => {
                    bad_number = Some(*f);
                    break;
                }
            }
        }
        if let Some(f) = bad_number {
            issue(format!("{f:?} is not a number"));
            continue;
        }
        let class = if values[0] == 1.0 {
            PersonClass::Fallen
        } else if values[0] == -1.0 {
            PersonClass::NotFallen
        } else {
            issue(format!(
                "unknown class {} (E-FPDS uses 1 fallen, -1 not fallen)",
                fields[0]
            ));
            continue;
        };
        let [_, left, right, top, bottom] = values;
        if left > right {
            issue(format!("left {left} > right {right}"));
            continue;
        }
        if top > bottom {
            issue(format!("top {top} > bottom {bottom}"));
            continue;
        }
        let (w, h) = (f64::from(width), f64::from(height));
        if right <= 0.0 || bottom <= 0.0 || left >= w || top >= h {
            issue(format!(
                "box ({left}, {top})-({right}, {bottom}) lies outside the {width}x{height} image"
            ));
            continue;
        }
        out.boxes.push(EfpdsBox {
            class,
            left,
            right,
            top,
            bottom,
        });
    }
    out
}

/// One YOLO label row: class id and centre/size normalised to [0, 1].
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct YoloRow {
    pub class: usize,
    pub xc: f64,
    pub yc: f64,
    pub w: f64,
    pub h: f64,
}

impl YoloRow {
    /// The row as written to `labels/*.txt` (6 decimals, as Ultralytics' own converters).
    pub fn format(&self) -> String {
        format!(
            "{} {:.6} {:.6} {:.6} {:.6}",
            self.class, self.xc, self.yc, self.w, self.h
        )
    }
}

/// A converted box and whether clipping changed it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ConvertedBox {
    pub row: YoloRow,
    pub clipped: bool,
}

/// Maps an E-FPDS box through the resize plan into the output image, clips it to the output
/// image and normalises it. Returns `None` when nothing of the box is left after clipping.
pub fn convert_box(b: &EfpdsBox, plan: &ResizePlan) -> Option<ConvertedBox> {
    let (ow, oh) = (f64::from(plan.out_w), f64::from(plan.out_h));
    let x1 = b.left * plan.scale_x + plan.pad_left;
    let x2 = b.right * plan.scale_x + plan.pad_left;
    let y1 = b.top * plan.scale_y + plan.pad_top;
    let y2 = b.bottom * plan.scale_y + plan.pad_top;
    // The image content occupies [pad, pad + new) in the output: clip to it, not only to the
    // canvas, so that a box never extends into letterbox padding.
    let (cx0, cx1) = (plan.pad_left, plan.pad_left + f64::from(plan.new_w));
    let (cy0, cy1) = (plan.pad_top, plan.pad_top + f64::from(plan.new_h));
    let (c1, c2) = (x1.clamp(cx0, cx1), x2.clamp(cx0, cx1));
    let (d1, d2) = (y1.clamp(cy0, cy1), y2.clamp(cy0, cy1));
    let clipped = c1 != x1 || c2 != x2 || d1 != y1 || d2 != y2;
    if c2 - c1 <= 0.0 || d2 - d1 <= 0.0 {
        return None;
    }
    Some(ConvertedBox {
        row: YoloRow {
            class: b.class.yolo_id(),
            xc: (c1 + c2) / 2.0 / ow,
            yc: (d1 + d2) / 2.0 / oh,
            w: (c2 - c1) / ow,
            h: (d2 - d1) / oh,
        },
        clipped,
    })
}

/// Ultralytics' label checks (`verify_image_label`): 5 columns, every value ≥ 0, coordinates
/// ≤ 1, class < `nc`; exact duplicate rows are dropped. Returns the kept text rows and the
/// violations found (the rows are checked as written, after formatting).
pub fn ultralytics_label_check(rows: &[String], nc: usize) -> (Vec<String>, Vec<String>) {
    let mut kept = Vec::new();
    let mut violations = Vec::new();
    let mut seen = BTreeSet::new();
    for (i, row) in rows.iter().enumerate() {
        let fields: Vec<&str> = row.split_whitespace().collect();
        if fields.len() != 5 {
            violations.push(format!(
                "row {}: {} columns, expected 5",
                i + 1,
                fields.len()
            ));
            continue;
        }
        let values: Option<Vec<f64>> = fields.iter().map(|f| f.parse().ok()).collect();
        let Some(values) = values else {
            violations.push(format!("row {}: not numeric", i + 1));
            continue;
        };
        if values.iter().any(|v| *v < 0.0) {
            violations.push(format!("row {}: negative value", i + 1));
            continue;
        }
        if values[1..].iter().any(|v| *v > 1.0) {
            violations.push(format!("row {}: non-normalised coordinate > 1", i + 1));
            continue;
        }
        if values[0].fract() != 0.0 || values[0] as usize >= nc {
            violations.push(format!(
                "row {}: class {} exceeds dataset class count {nc}",
                i + 1,
                fields[0]
            ));
            continue;
        }
        if !seen.insert(row.clone()) {
            violations.push(format!("row {}: duplicate label removed", i + 1));
            continue;
        }
        kept.push(row.clone());
    }
    (kept, violations)
}

/// Which E-FPDS folders (`splitN`) go to train, val and test.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct SplitMap {
    pub train: Vec<u32>,
    pub val: Vec<u32>,
    pub test: Vec<u32>,
}

impl Default for SplitMap {
    /// The dataset authors' split, used by the paper: train = split1, 2, 3, 10, 11;
    /// val = split12, 13; test = split4–8.
    fn default() -> Self {
        Self {
            train: vec![1, 2, 3, 10, 11],
            val: vec![12, 13],
            test: vec![4, 5, 6, 7, 8],
        }
    }
}

impl SplitMap {
    /// The YOLO split (`train`, `val`, `test`) a folder number belongs to, if any.
    pub fn split_of(&self, folder: u32) -> Option<&'static str> {
        if self.train.contains(&folder) {
            Some("train")
        } else if self.val.contains(&folder) {
            Some("val")
        } else if self.test.contains(&folder) {
            Some("test")
        } else {
            None
        }
    }

    /// Every folder number mentioned, in ascending order.
    pub fn folders(&self) -> Vec<u32> {
        let set: BTreeSet<u32> = self
            .train
            .iter()
            .chain(&self.val)
            .chain(&self.test)
            .copied()
            .collect();
        set.into_iter().collect()
    }
}

/// The most folders a split list may name (E-FPDS has a few dozen).
pub const MAX_LISTED_FOLDERS: usize = 10_000;

/// Parses a folder list such as `1,2,3,10,11` or `4-8` (ranges inclusive).
pub fn parse_folder_list(text: &str) -> Result<Vec<u32>, String> {
    let mut out = Vec::new();
    for part in text.split(',').map(str::trim).filter(|p| !p.is_empty()) {
        let part = part.trim_start_matches("split");
        if let Some((a, b)) = part.split_once('-') {
            let a: u32 = a
                .trim()
                .trim_start_matches("split")
                .parse()
                .map_err(|_| format!("{part:?} is not a range such as 4-8"))?;
            let b: u32 = b
                .trim()
                .trim_start_matches("split")
                .parse()
                .map_err(|_| format!("{part:?} is not a range such as 4-8"))?;
            if a > b {
                return Err(format!("range {part:?} is empty"));
            }
            // A mistyped bound (4-80000000) would list millions of folders that cannot exist.
            let n = usize::try_from(b - a)
                .unwrap_or(usize::MAX)
                .saturating_add(1);
            if out.len().saturating_add(n) > MAX_LISTED_FOLDERS {
                return Err(format!(
                    "range {part:?} makes the list longer than {MAX_LISTED_FOLDERS} folders"
                ));
            }
            out.extend(a..=b);
        } else {
            out.push(
                part.parse()
                    .map_err(|_| format!("{part:?} is not a folder number"))?,
            );
        }
    }
    Ok(out)
}

/// One column of the paper's split table (Table `tab:fallen_count`): images with fallen people
/// only, not-fallen people only, no person, both; people and images in total.
#[derive(Debug, Clone, Default, PartialEq, Serialize)]
pub struct SplitCounts {
    pub split: String,
    pub fallen_only: usize,
    pub not_fallen_only: usize,
    pub no_person: usize,
    pub both: usize,
    pub fallen_people: usize,
    pub not_fallen_people: usize,
    pub total_people: usize,
    pub total_images: usize,
}

impl SplitCounts {
    pub fn new(split: &str) -> Self {
        Self {
            split: split.to_string(),
            ..Default::default()
        }
    }

    /// Counts one image with its (kept) classes.
    pub fn add_image(&mut self, classes: &[usize]) {
        let fallen = classes.iter().filter(|c| **c == 0).count();
        let not_fallen = classes.len() - fallen;
        match (fallen > 0, not_fallen > 0) {
            (true, true) => self.both += 1,
            (true, false) => self.fallen_only += 1,
            (false, true) => self.not_fallen_only += 1,
            (false, false) => self.no_person += 1,
        }
        self.fallen_people += fallen;
        self.not_fallen_people += not_fallen;
        self.total_people += classes.len();
        self.total_images += 1;
    }
}

/// The split table as CSV (one row per split), the rows of the paper's table as columns.
pub fn split_table_csv(counts: &[SplitCounts]) -> String {
    let mut s = String::from(
        "split,fallen_only,not_fallen_only,no_person,both,fallen_people,not_fallen_people,total_people,total_images\n",
    );
    for c in counts {
        s.push_str(&format!(
            "{},{},{},{},{},{},{},{},{}\n",
            c.split,
            c.fallen_only,
            c.not_fallen_only,
            c.no_person,
            c.both,
            c.fallen_people,
            c.not_fallen_people,
            c.total_people,
            c.total_images
        ));
    }
    s
}

/// The split table laid out like the paper's (classes as rows, splits as columns).
pub fn split_table_text(counts: &[SplitCounts]) -> String {
    let mut s = format!("{:<14}", "Class");
    for c in counts {
        s.push_str(&format!("{:>10}", c.split));
    }
    s.push('\n');
    type Getter = fn(&SplitCounts) -> usize;
    let rows: [(&str, Getter); 6] = [
        ("Fallen", |c| c.fallen_only),
        ("Not Fallen", |c| c.not_fallen_only),
        ("No Person", |c| c.no_person),
        ("Both", |c| c.both),
        ("Total People", |c| c.total_people),
        ("Total Images", |c| c.total_images),
    ];
    for (name, get) in rows {
        s.push_str(&format!("{name:<14}"));
        for c in counts {
            s.push_str(&format!("{:>10}", get(c)));
        }
        s.push('\n');
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::vision::preprocess::{ResizeMode, plan_resize};

    #[test]
    fn parses_hand_checked_rows() {
        let text = "1 100 300 200 260\n-1 10 60 20 220\n\n";
        let p = parse_annotation(text, 640, 480);
        assert!(p.issues.is_empty(), "{:?}", p.issues);
        assert_eq!(p.boxes.len(), 2);
        assert_eq!(p.boxes[0].class, PersonClass::Fallen);
        assert_eq!(
            (
                p.boxes[0].left,
                p.boxes[0].right,
                p.boxes[0].top,
                p.boxes[0].bottom
            ),
            (100.0, 300.0, 200.0, 260.0)
        );
        assert_eq!(p.boxes[1].class, PersonClass::NotFallen);
        // Without resizing: fallen box centre (200, 230) / (640, 480), size 200x60.
        let plan = plan_resize(640, 480, None, ResizeMode::Letterbox);
        let c = convert_box(&p.boxes[0], &plan).unwrap();
        assert_eq!(c.row.format(), "0 0.312500 0.479167 0.312500 0.125000");
        assert!(!c.clipped);
    }

    #[test]
    fn bad_rows_are_reported_with_their_line() {
        let text = "1 10 20 30\n1 50 40 10 20\n2 1 2 3 4\n1 700 800 10 20\n-1 1 2 x 4\n1 1 2 3 4\n";
        let p = parse_annotation(text, 640, 480);
        let lines: Vec<usize> = p.issues.iter().map(|i| i.line).collect();
        assert_eq!(lines, vec![1, 2, 3, 4, 5]);
        assert!(p.issues[0].reason.contains("found 4"));
        assert!(p.issues[1].reason.contains("left 50 > right 40"));
        assert!(p.issues[2].reason.contains("unknown class 2"));
        assert!(p.issues[3].reason.contains("outside"));
        assert_eq!(p.boxes.len(), 1);
    }

    #[test]
    fn letterbox_moves_and_clips_boxes() {
        // 640x480 into 320x320: scale 0.5, content 320x240, padding 40 above and below.
        let plan = plan_resize(640, 480, Some((320, 320)), ResizeMode::Letterbox);
        assert_eq!((plan.new_w, plan.new_h, plan.pad_top), (320, 240, 40.0));
        let b = EfpdsBox {
            class: PersonClass::NotFallen,
            left: -20.0,
            right: 100.0,
            top: 0.0,
            bottom: 480.0,
        };
        let c = convert_box(&b, &plan).unwrap();
        assert!(c.clipped);
        // x: [0, 50] of 320; y: [40, 280] of 320.
        assert_eq!(c.row.format(), "1 0.078125 0.500000 0.156250 0.750000");
    }

    #[test]
    fn ultralytics_checks_drop_duplicates_and_bad_classes() {
        let rows = vec![
            "0 0.5 0.5 0.1 0.1".to_string(),
            "0 0.5 0.5 0.1 0.1".to_string(),
            "3 0.5 0.5 0.1 0.1".to_string(),
            "1 1.5 0.5 0.1 0.1".to_string(),
        ];
        let (kept, v) = ultralytics_label_check(&rows, 2);
        assert_eq!(kept.len(), 1);
        assert_eq!(v.len(), 3);
        assert!(v[0].contains("duplicate"));
    }

    #[test]
    fn split_lists_and_table() {
        assert_eq!(parse_folder_list("4-8").unwrap(), vec![4, 5, 6, 7, 8]);
        assert_eq!(parse_folder_list("split1,2, 10").unwrap(), vec![1, 2, 10]);
        assert!(parse_folder_list("8-4").is_err());
        // Found by fuzzing: a range of a billion folders allocated 4 GB.
        let e = parse_folder_list("4441-1231211134,04-22").unwrap_err();
        assert!(e.contains("longer than 10000 folders"), "{e}");
        assert_eq!(parse_folder_list("1-10000").unwrap().len(), 10_000);
        assert!(parse_folder_list("1-5000,1-5001").is_err());
        let m = SplitMap::default();
        assert_eq!(m.split_of(10), Some("train"));
        assert_eq!(m.split_of(9), None);
        let mut c = SplitCounts::new("train");
        c.add_image(&[0, 0]);
        c.add_image(&[1]);
        c.add_image(&[]);
        c.add_image(&[0, 1]);
        assert_eq!(
            (
                c.fallen_only,
                c.not_fallen_only,
                c.no_person,
                c.both,
                c.total_people,
                c.total_images
            ),
            (1, 1, 1, 1, 5, 4)
        );
    }
}
