//! What happens after a trigger, as a decision per the combine-reliability policies, and the
//! event log a replay writes.

use serde::Serialize;

use crate::reliability::Policy;

/// One classified IMU window.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct WindowScore {
    /// Scenario time of the window's last sample, in seconds.
    pub end_s: f64,
    pub fall_probability: f64,
}

/// The vision stage's reading of one camera frame.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum FrameVerdict {
    Fallen,
    NotFallen,
    NoPerson,
}

/// How the robot's trip ended.
#[derive(Debug, Clone, PartialEq, Serialize)]
#[serde(tag = "outcome", rename_all = "snake_case")]
pub enum NavigationOutcome {
    Reached { path_m: f64, travel_s: f64 },
    Failed { reason: String },
}

/// The framework's final word on one trigger (the paper's two outcomes, plus what a careful
/// deployment must do when navigation or confirmation fails).
#[derive(Debug, Clone, PartialEq, Serialize)]
#[serde(tag = "decision", rename_all = "snake_case")]
pub enum Decision {
    /// Caregivers are alerted; `confirmed` is false for an escalated, unconfirmed alert.
    Alert { confirmed: bool, reason: String },
    /// The person was seen not fallen: the trigger is kept as a labelled false positive for
    /// retraining the detector, and nobody is alerted.
    LabelledFalsePositive,
    /// Nothing confirmed the fall and the policy is strict: the trigger is dropped.
    Dropped { reason: String },
}

impl Decision {
    pub fn is_alert(&self) -> bool {
        matches!(self, Decision::Alert { .. })
    }

    pub fn is_confirmed_alert(&self) -> bool {
        matches!(
            self,
            Decision::Alert {
                confirmed: true,
                ..
            }
        )
    }

    /// What the policy does with a trigger nothing confirmed or refuted: escalate raises an
    /// unconfirmed alert, strict drops it.
    pub fn unconfirmed(config: &ReplayConfig, reason: String) -> Self {
        if config.policy.escalate {
            Decision::Alert {
                confirmed: false,
                reason,
            }
        } else {
            Decision::Dropped { reason }
        }
    }
}

/// What to do with the stage results.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct ReplayConfig {
    pub policy: Policy,
    /// Frames judged "fallen" needed to confirm.
    pub confirm_frames: usize,
}

/// Decides on one trigger from the navigation outcome and the frames judged on the way and on
/// arrival. A navigation failure, or a trip on which no frame showed a person either way, is
/// escalated as an unconfirmed alert under `escalate` and dropped under `strict`.
pub fn decide(
    config: &ReplayConfig,
    navigation: &NavigationOutcome,
    verdicts: &[FrameVerdict],
) -> Decision {
    let unconfirmed = |reason: String| Decision::unconfirmed(config, reason);
    if let NavigationOutcome::Failed { reason } = navigation {
        return unconfirmed(format!("navigation failed: {reason}"));
    }
    let fallen = verdicts
        .iter()
        .filter(|v| **v == FrameVerdict::Fallen)
        .count();
    if fallen >= config.confirm_frames.max(1) {
        return Decision::Alert {
            confirmed: true,
            reason: format!("{fallen} frame(s) show a fallen person"),
        };
    }
    if verdicts.contains(&FrameVerdict::NotFallen) {
        return Decision::LabelledFalsePositive;
    }
    unconfirmed("no person seen on arrival".to_string())
}

/// One line of `events.jsonl`.
#[derive(Debug, Clone, Serialize)]
pub struct Event {
    pub scenario: String,
    /// Scenario time in seconds.
    pub time_s: f64,
    pub stage: &'static str,
    pub event: String,
    /// Wall-clock time the stage took to compute, in milliseconds.
    pub latency_ms: f64,
    pub details: serde_json::Value,
}

/// Ground truth of a scenario, for scoring.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Truth {
    pub fall: bool,
    pub fall_time_s: Option<f64>,
    pub position: Option<(f64, f64)>,
}

/// Everything that followed one trigger of the detector.
#[derive(Debug, Clone, Serialize)]
pub struct TriggerOutcome {
    /// Scenario time of the trigger (arrival of the packet that completed the window).
    pub time_s: f64,
    /// Index of the window that fired it (the debouncer looked back over the `n` windows up
    /// to this one).
    pub window: usize,
    /// Whether the trigger lies in the scenario's fall-matching interval (a true detection).
    pub matches_fall: bool,
    pub rssi_samples: usize,
    pub estimated_position: Option<(f64, f64)>,
    pub localization_error_m: Option<f64>,
    /// `None` when the robot never set off (no position, or still busy with a trip).
    pub navigation: Option<NavigationOutcome>,
    pub verdicts: Vec<FrameVerdict>,
    pub decision: Decision,
    /// Scenario time at which caregivers were alerted.
    pub alert_s: Option<f64>,
}

/// Everything a replay found for one scenario.
#[derive(Debug, Clone, Serialize)]
pub struct ScenarioOutcome {
    pub scenario: String,
    pub duration_s: f64,
    pub truth: Truth,
    /// Windows classified, and how many of them the detector called falls.
    pub windows: usize,
    pub positive_windows: usize,
    pub triggers: Vec<TriggerOutcome>,
    /// Triggers that came while the robot was still on a trip (logged, not dispatched).
    pub ignored_triggers: usize,
}

impl ScenarioOutcome {
    /// The first trigger that matches the fall, if any.
    pub fn detection(&self) -> Option<&TriggerOutcome> {
        self.triggers.iter().find(|t| t.matches_fall)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn reached() -> NavigationOutcome {
        NavigationOutcome::Reached {
            path_m: 3.0,
            travel_s: 10.0,
        }
    }

    #[test]
    fn confirmed_fall_alerts() {
        let c = ReplayConfig {
            policy: Policy::STRICT,
            confirm_frames: 2,
        };
        use FrameVerdict::*;
        let d = decide(&c, &reached(), &[NoPerson, Fallen, Fallen]);
        assert!(matches!(
            d,
            Decision::Alert {
                confirmed: true,
                ..
            }
        ));
        let d = decide(&c, &reached(), &[NoPerson, Fallen, NotFallen]);
        assert_eq!(d, Decision::LabelledFalsePositive);
    }

    #[test]
    fn failures_follow_the_policy() {
        let failed = NavigationOutcome::Failed {
            reason: "unreachable".into(),
        };
        let strict = ReplayConfig {
            policy: Policy::STRICT,
            confirm_frames: 1,
        };
        let escalate = ReplayConfig {
            policy: Policy::parse("escalate").unwrap(),
            confirm_frames: 1,
        };
        assert!(matches!(
            decide(&strict, &failed, &[]),
            Decision::Dropped { .. }
        ));
        assert!(matches!(
            decide(&escalate, &failed, &[]),
            Decision::Alert {
                confirmed: false,
                ..
            }
        ));
        let nobody = [FrameVerdict::NoPerson; 3];
        assert!(matches!(
            decide(&strict, &reached(), &nobody),
            Decision::Dropped { .. }
        ));
        assert!(matches!(
            decide(&escalate, &reached(), &nobody),
            Decision::Alert {
                confirmed: false,
                ..
            }
        ));
    }
}
