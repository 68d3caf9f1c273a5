//! The real models behind the replay's [`Stages`]: the fl-sim fall detector, the
//! train-localizer model, the A* planner on the scenario's grid, and the vision stage (an
//! end-to-end fallen-person detector, or a COCO detector followed by the second-stage
//! [`SceneClassifier`] on the scene features: the paper's two vision configurations).

use std::collections::{BTreeMap, HashMap};
use std::rc::Rc;

use super::{FrameVerdict, JudgedFrame, Judgement, StageError, Stages};
use crate::fl::FallDetector;
use crate::localize::Localizer;
use crate::map::OccupancyGrid;
use crate::map::planner::{Plan, PlanError, PlannerConfig};
use crate::vision::classify::SceneClassifier;
use crate::vision::{Detection, Detector};

/// Which detector classes mean what, for an end-to-end vision model.
#[derive(Debug, Clone, Default)]
pub struct VisionClasses {
    /// Classes that mean a fallen person (case-insensitive).
    pub fallen: Vec<String>,
    /// Classes that mean a person who has not fallen.
    pub person: Vec<String>,
}

fn class_in(d: &Detection, list: &[String]) -> bool {
    list.iter().any(|c| c.eq_ignore_ascii_case(&d.class_name))
}

/// How the vision stage turns detections into a verdict.
pub enum VisionRule<'a> {
    /// The detector's own classes say fallen or not.
    EndToEnd(&'a VisionClasses),
    /// A COCO detector's boxes → scene features → the second-stage classifier.
    MultiStage(&'a SceneClassifier),
}

impl VisionRule<'_> {
    fn verdict(&self, detections: &[Detection], img: &image::RgbImage) -> FrameVerdict {
        match self {
            VisionRule::MultiStage(stage) => {
                if !detections.iter().any(|d| d.class_name == "person") {
                    FrameVerdict::NoPerson
                } else {
                    let f = crate::vision::features::extract_features(
                        detections,
                        img.width(),
                        img.height(),
                    );
                    if stage.is_fallen(&f) {
                        FrameVerdict::Fallen
                    } else {
                        FrameVerdict::NotFallen
                    }
                }
            }
            VisionRule::EndToEnd(classes) => {
                if detections.iter().any(|d| class_in(d, &classes.fallen)) {
                    FrameVerdict::Fallen
                } else if detections.iter().any(|d| class_in(d, &classes.person)) {
                    FrameVerdict::NotFallen
                } else {
                    FrameVerdict::NoPerson
                }
            }
        }
    }

    /// Whether a box of a judged frame is drawn as a fallen person: with the multi-stage
    /// vision, the persons of a frame judged fallen.
    pub fn is_fallen_box(&self, frame: &JudgedFrame, d: &Detection) -> bool {
        match self {
            VisionRule::MultiStage(_) => {
                frame.judgement.verdict == FrameVerdict::Fallen && d.class_name == "person"
            }
            VisionRule::EndToEnd(classes) => class_in(d, &classes.fallen),
        }
    }
}

/// The loaded models of the online phase, shared by every scenario.
pub struct Models<'a> {
    pub detector: &'a FallDetector,
    pub localizer: &'a Localizer,
    pub vision: &'a mut Detector,
    pub rule: VisionRule<'a>,
}

/// The models on one scenario's map.
pub struct ModelStages<'m, 'a> {
    models: &'m mut Models<'a>,
    grid: &'m OccupancyGrid,
    planner: &'m PlannerConfig,
    /// Encoded frames by key (a recording's); other keys are image paths.
    encoded: &'m HashMap<String, Rc<[u8]>>,
    /// Decoded frames by key: a replay shows the same recorded image more than once.
    images: HashMap<String, Rc<image::RgbImage>>,
}

impl<'m, 'a> ModelStages<'m, 'a> {
    pub fn new(
        models: &'m mut Models<'a>,
        grid: &'m OccupancyGrid,
        planner: &'m PlannerConfig,
        encoded: &'m HashMap<String, Rc<[u8]>>,
    ) -> Self {
        Self {
            models,
            grid,
            planner,
            encoded,
            images: HashMap::new(),
        }
    }

    pub fn rule(&self) -> &VisionRule<'a> {
        &self.models.rule
    }

    /// The decoded frame with this key (a recording's frame, or an image path).
    pub fn image(&mut self, frame: &str) -> Result<Rc<image::RgbImage>, StageError> {
        if let Some(img) = self.images.get(frame) {
            return Ok(img.clone());
        }
        let decoded = match self.encoded.get(frame) {
            Some(bytes) => image::load_from_memory(bytes),
            None => image::open(frame),
        };
        let img = decoded
            .map_err(|e| StageError {
                stage: "vision",
                message: format!("cannot read frame {frame}: {e}"),
            })?
            .to_rgb8();
        let img = Rc::new(img);
        self.images.insert(frame.to_string(), img.clone());
        Ok(img)
    }
}

impl Stages for ModelStages<'_, '_> {
    fn classify(&mut self, windows: &[f32]) -> Result<Vec<f64>, StageError> {
        let predictions = self
            .models
            .detector
            .classify_raw(windows)
            .map_err(|e| StageError {
                stage: "detector",
                message: e.to_string(),
            })?;
        Ok(predictions
            .iter()
            .map(|p| f64::from(p.fall_probability))
            .collect())
    }

    fn locate(&mut self, rssi: &BTreeMap<String, f64>) -> Result<(f64, f64), StageError> {
        let (x, y) = self.models.localizer.predict(rssi);
        if !(x.is_finite() && y.is_finite()) {
            return Err(StageError {
                stage: "localizer",
                message: format!("no position from RSSI {rssi:?}"),
            });
        }
        Ok((x, y))
    }

    fn plan(&mut self, start: (f64, f64), goal: (f64, f64)) -> Result<Plan, PlanError> {
        crate::map::planner::plan(self.grid, start, goal, self.planner)
    }

    fn judge(&mut self, frame: &str) -> Result<Judgement, StageError> {
        let img = self.image(frame)?;
        let detections: Vec<Detection> =
            self.models.vision.detect(&img).map_err(|e| StageError {
                stage: "vision",
                message: format!("{frame}: {e}"),
            })?;
        let verdict = self.models.rule.verdict(&detections, &img);
        Ok(Judgement {
            verdict,
            detections,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn detection(class: &str) -> Detection {
        Detection {
            xyxy: [10.0, 10.0, 50.0, 30.0],
            score: 0.9,
            class_id: 0,
            class_name: class.to_string(),
        }
    }

    #[test]
    fn end_to_end_classes_decide_the_verdict_case_insensitively() {
        let classes = VisionClasses {
            fallen: vec!["fall".into()],
            person: vec!["person".into()],
        };
        let rule = VisionRule::EndToEnd(&classes);
        let img = image::RgbImage::new(64, 64);
        let verdict = |names: &[&str]| {
            let d: Vec<Detection> = names.iter().map(|n| detection(n)).collect();
            rule.verdict(&d, &img)
        };
        assert_eq!(verdict(&["Person", "FALL"]), FrameVerdict::Fallen);
        assert_eq!(verdict(&["person"]), FrameVerdict::NotFallen);
        assert_eq!(verdict(&["chair"]), FrameVerdict::NoPerson);
        let frame = JudgedFrame {
            trigger: 0,
            time_s: 0.0,
            view: "arrival",
            frame: "f.png".into(),
            judgement: Judgement {
                verdict: FrameVerdict::Fallen,
                detections: vec![],
            },
        };
        assert!(rule.is_fallen_box(&frame, &detection("Fall")));
        assert!(!rule.is_fallen_box(&frame, &detection("person")));
    }
}
