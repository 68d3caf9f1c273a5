//! Scoring many replayed scenarios: recall, false alarms per hour, time to alert, and the
//! measured per-stage counts in the form `combine-reliability --input` reads, so the measured
//! chain can be compared with the product of its stages.

use serde::Serialize;

use super::replay::{Decision, NavigationOutcome, ScenarioOutcome};
use crate::reliability::{ReliabilitySpec, StageSpec};

#[derive(Debug, Clone, Default, Serialize)]
pub struct StageCounts {
    pub detector_tp: u64,
    pub detector_fn: u64,
    pub detector_tn: u64,
    pub detector_fp: u64,
    pub navigation_successes: u64,
    pub navigation_trials: u64,
    pub confirmer_tp: u64,
    pub confirmer_fn: u64,
    pub confirmer_tn: u64,
    pub confirmer_fp: u64,
}

impl StageCounts {
    /// The counts as a combine-reliability stages file (one scenario = one event).
    pub fn to_spec(&self) -> ReliabilitySpec {
        ReliabilitySpec {
            stages: vec![
                StageSpec {
                    name: Some("detector (measured)".into()),
                    role: Some("detector".into()),
                    tp: Some(self.detector_tp),
                    fn_: Some(self.detector_fn),
                    tn: Some(self.detector_tn),
                    fp: Some(self.detector_fp),
                    ..Default::default()
                },
                StageSpec {
                    name: Some("navigation (measured)".into()),
                    role: Some("navigation".into()),
                    successes: Some(self.navigation_successes),
                    trials: Some(self.navigation_trials),
                    ..Default::default()
                },
                StageSpec {
                    name: Some("confirmer (measured)".into()),
                    role: Some("confirmer".into()),
                    tp: Some(self.confirmer_tp),
                    fn_: Some(self.confirmer_fn),
                    tn: Some(self.confirmer_tn),
                    fp: Some(self.confirmer_fp),
                    ..Default::default()
                },
            ],
            load: Default::default(),
        }
    }
}

#[derive(Debug, Clone, Serialize)]
pub struct Summary {
    pub scenarios: usize,
    pub fall_scenarios: usize,
    /// Fall scenarios in which a trigger matching the fall led to an alert.
    pub alerts_on_falls: usize,
    /// Of those, alerts the robot confirmed (the rest were escalated unconfirmed).
    pub confirmed_alerts_on_falls: usize,
    /// Alerts on fall scenarios / fall scenarios.
    pub recall: Option<f64>,
    pub triggers: usize,
    /// Alerts raised by triggers that match no fall.
    pub false_alarms: usize,
    /// Recording time without a fall: non-fall scenarios, and fall scenarios up to the start of
    /// their fall-matching interval.
    pub non_fall_hours: f64,
    pub false_alarms_per_hour: Option<f64>,
    /// Detector triggers that match no fall, per hour of non-fall recording.
    pub false_triggers_per_hour: Option<f64>,
    /// Seconds from the true fall time to the alert, for each alerted fall.
    pub time_to_alert_s: Vec<f64>,
    pub time_to_alert_median_s: Option<f64>,
    pub time_to_alert_p90_s: Option<f64>,
    pub time_to_alert_max_s: Option<f64>,
    pub localization_error_median_m: Option<f64>,
    pub labelled_false_positives: usize,
    pub stage_counts: StageCounts,
}

/// Scores replayed scenarios. Each scenario is one detector trial (a fall scenario is a true
/// positive when a trigger matches its fall; a non-fall scenario a false positive when anything
/// triggers); each dispatched trip a navigation trial; each completed trip a confirmer trial,
/// positive when its trigger matched a fall. `match_before_s` is how long before the fall the
/// matching interval starts (that time does not count as non-fall recording).
pub fn summarise(outcomes: &[ScenarioOutcome], match_before_s: f64) -> Summary {
    let mut counts = StageCounts::default();
    let mut time_to_alert = Vec::new();
    let mut localization_errors = Vec::new();
    let (mut falls, mut caught, mut confirmed_caught) = (0, 0, 0);
    let (mut triggers, mut false_alarms, mut false_triggers, mut labelled) = (0, 0, 0, 0);
    let mut non_fall_s = 0.0;
    for o in outcomes {
        let fall = o.truth.fall;
        match (fall, o.truth.fall_time_s) {
            (true, Some(t)) => non_fall_s += (t - match_before_s).clamp(0.0, o.duration_s),
            _ => non_fall_s += o.duration_s,
        }
        let detected = o.detection().is_some();
        match (fall, detected, o.triggers.is_empty()) {
            (true, true, _) => counts.detector_tp += 1,
            (true, false, _) => counts.detector_fn += 1,
            (false, _, false) => counts.detector_fp += 1,
            (false, _, true) => counts.detector_tn += 1,
        }
        if fall {
            falls += 1;
            let alert = o
                .triggers
                .iter()
                .find(|t| t.matches_fall && t.decision.is_alert());
            if let Some(t) = alert {
                caught += 1;
                if t.decision.is_confirmed_alert() {
                    confirmed_caught += 1;
                }
                if let (Some(a), Some(f)) = (t.alert_s, o.truth.fall_time_s) {
                    time_to_alert.push(a - f);
                }
            }
        }
        for t in &o.triggers {
            triggers += 1;
            if !t.matches_fall {
                false_triggers += 1;
                if t.decision.is_alert() {
                    false_alarms += 1;
                }
            }
            if matches!(t.decision, Decision::LabelledFalsePositive) {
                labelled += 1;
            }
            if let Some(e) = t.localization_error_m {
                localization_errors.push(e);
            }
            let Some(nav) = &t.navigation else { continue };
            counts.navigation_trials += 1;
            if matches!(nav, NavigationOutcome::Reached { .. }) {
                counts.navigation_successes += 1;
                match (t.matches_fall, t.decision.is_confirmed_alert()) {
                    (true, true) => counts.confirmer_tp += 1,
                    (true, false) => counts.confirmer_fn += 1,
                    (false, true) => counts.confirmer_fp += 1,
                    (false, false) => counts.confirmer_tn += 1,
                }
            }
        }
    }
    let sorted = |mut v: Vec<f64>| {
        v.sort_by(f64::total_cmp);
        v
    };
    let tta = sorted(time_to_alert.clone());
    let loc = sorted(localization_errors);
    let pct = |v: &[f64], q: f64| (!v.is_empty()).then(|| crate::stats::percentile(v, q));
    let non_fall_hours = non_fall_s / 3600.0;
    let per_hour = |n: usize| (non_fall_hours > 0.0).then(|| n as f64 / non_fall_hours);
    Summary {
        scenarios: outcomes.len(),
        fall_scenarios: falls,
        alerts_on_falls: caught,
        confirmed_alerts_on_falls: confirmed_caught,
        recall: (falls > 0).then(|| caught as f64 / falls as f64),
        triggers,
        false_alarms,
        non_fall_hours,
        false_alarms_per_hour: per_hour(false_alarms),
        false_triggers_per_hour: per_hour(false_triggers),
        time_to_alert_median_s: pct(&tta, 50.0),
        time_to_alert_p90_s: pct(&tta, 90.0),
        time_to_alert_max_s: tta.last().copied(),
        time_to_alert_s: time_to_alert,
        localization_error_median_m: pct(&loc, 50.0),
        labelled_false_positives: labelled,
        stage_counts: counts,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::pipeline::{TriggerOutcome, Truth};

    fn trigger(matches_fall: bool, nav_ok: Option<bool>, decision: Decision) -> TriggerOutcome {
        TriggerOutcome {
            time_s: 11.0,
            window: 20,
            matches_fall,
            rssi_samples: 3,
            estimated_position: Some((1.0, 1.0)),
            localization_error_m: Some(0.5),
            navigation: nav_ok.map(|ok| {
                if ok {
                    NavigationOutcome::Reached {
                        path_m: 1.0,
                        travel_s: 5.0,
                    }
                } else {
                    NavigationOutcome::Failed { reason: "x".into() }
                }
            }),
            verdicts: vec![],
            alert_s: decision.is_alert().then_some(20.0),
            decision,
        }
    }

    fn scenario(fall: bool, triggers: Vec<TriggerOutcome>) -> ScenarioOutcome {
        ScenarioOutcome {
            scenario: "s".into(),
            duration_s: 60.0,
            truth: Truth {
                fall,
                fall_time_s: fall.then_some(10.0),
                position: None,
            },
            windows: 100,
            positive_windows: triggers.len(),
            triggers,
            ignored_triggers: 0,
        }
    }

    #[test]
    fn counts_and_rates() {
        let alert = |c| Decision::Alert {
            confirmed: c,
            reason: String::new(),
        };
        let outs = vec![
            scenario(true, vec![trigger(true, Some(true), alert(true))]),
            scenario(true, vec![trigger(true, Some(false), alert(false))]),
            scenario(true, vec![]),
            scenario(
                false,
                vec![trigger(false, Some(true), Decision::LabelledFalsePositive)],
            ),
            scenario(false, vec![]),
            // A false trigger before the fall, then the fall missed by the robot.
            scenario(
                true,
                vec![
                    trigger(false, Some(true), alert(true)),
                    trigger(
                        true,
                        Some(true),
                        Decision::Dropped {
                            reason: String::new(),
                        },
                    ),
                ],
            ),
        ];
        let s = summarise(&outs, 5.0);
        assert_eq!(s.fall_scenarios, 4);
        assert_eq!(s.recall, Some(2.0 / 4.0));
        assert_eq!(s.confirmed_alerts_on_falls, 1);
        assert_eq!(s.false_alarms, 1);
        assert_eq!(s.labelled_false_positives, 1);
        assert_eq!(s.time_to_alert_s, vec![10.0, 10.0]);
        let c = &s.stage_counts;
        assert_eq!(
            (c.detector_tp, c.detector_fn, c.detector_fp, c.detector_tn),
            (3, 1, 1, 1)
        );
        assert_eq!((c.navigation_successes, c.navigation_trials), (4, 5));
        assert_eq!(
            (
                c.confirmer_tp,
                c.confirmer_fn,
                c.confirmer_tn,
                c.confirmer_fp
            ),
            (1, 1, 1, 1)
        );
        assert_eq!(c.to_spec().stages.len(), 3);
        // Two non-fall scenarios (120 s) and 5 s before each of the four falls.
        assert!((s.non_fall_hours - 140.0 / 3600.0).abs() < 1e-12);
        assert_eq!(s.triggers, 5);
    }
}
