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
    pub alerts_on_falls: usize,
    /// Alerts on fall scenarios / fall scenarios.
    pub recall: Option<f64>,
    pub false_alarms: usize,
    pub non_fall_hours: f64,
    pub false_alarms_per_hour: Option<f64>,
    /// Seconds from the true fall time to the alert, for each alerted fall.
    pub time_to_alert_s: Vec<f64>,
    pub time_to_alert_median_s: Option<f64>,
    pub time_to_alert_max_s: Option<f64>,
    pub labelled_false_positives: usize,
    pub stage_counts: StageCounts,
}

pub fn summarise(outcomes: &[ScenarioOutcome]) -> Summary {
    let mut counts = StageCounts::default();
    let mut time_to_alert = Vec::new();
    let (mut falls, mut caught, mut false_alarms, mut labelled) = (0, 0, 0, 0);
    let mut non_fall_s = 0.0;
    for o in outcomes {
        let fall = o.truth.fall;
        let alerted = o.decision.as_ref().is_some_and(Decision::is_alert);
        if fall {
            falls += 1;
            if alerted {
                caught += 1;
                if let (Some(a), Some(t)) = (o.alert_s, o.truth.fall_time_s) {
                    time_to_alert.push(a - t);
                }
            }
        } else {
            non_fall_s += o.duration_s;
            if alerted {
                false_alarms += 1;
            }
        }
        if matches!(o.decision, Some(Decision::LabelledFalsePositive)) {
            labelled += 1;
        }
        match (fall, o.trigger_s.is_some()) {
            (true, true) => counts.detector_tp += 1,
            (true, false) => counts.detector_fn += 1,
            (false, true) => counts.detector_fp += 1,
            (false, false) => counts.detector_tn += 1,
        }
        if let Some(nav) = &o.navigation {
            counts.navigation_trials += 1;
            if matches!(nav, NavigationOutcome::Reached { .. }) {
                counts.navigation_successes += 1;
                let confirmed = o.decision.as_ref().is_some_and(|d| {
                    matches!(
                        d,
                        Decision::Alert {
                            confirmed: true,
                            ..
                        }
                    )
                });
                match (fall, confirmed) {
                    (true, true) => counts.confirmer_tp += 1,
                    (true, false) => counts.confirmer_fn += 1,
                    (false, true) => counts.confirmer_fp += 1,
                    (false, false) => counts.confirmer_tn += 1,
                }
            }
        }
    }
    let mut sorted = time_to_alert.clone();
    sorted.sort_by(f64::total_cmp);
    let non_fall_hours = non_fall_s / 3600.0;
    Summary {
        scenarios: outcomes.len(),
        fall_scenarios: falls,
        alerts_on_falls: caught,
        recall: (falls > 0).then(|| caught as f64 / falls as f64),
        false_alarms,
        non_fall_hours,
        false_alarms_per_hour: (non_fall_hours > 0.0).then(|| false_alarms as f64 / non_fall_hours),
        time_to_alert_median_s: (!sorted.is_empty())
            .then(|| crate::reliability::percentile(&sorted, 50.0)),
        time_to_alert_max_s: sorted.last().copied(),
        time_to_alert_s: time_to_alert,
        labelled_false_positives: labelled,
        stage_counts: counts,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::pipeline::Truth;

    fn outcome(
        fall: bool,
        trigger: bool,
        nav_ok: bool,
        decision: Option<Decision>,
    ) -> ScenarioOutcome {
        ScenarioOutcome {
            scenario: "s".into(),
            duration_s: 60.0,
            truth: Truth {
                fall,
                fall_time_s: fall.then_some(10.0),
                position: None,
            },
            trigger_s: trigger.then_some(11.0),
            estimated_position: None,
            localization_error_m: None,
            navigation: trigger.then(|| {
                if nav_ok {
                    NavigationOutcome::Reached {
                        path_m: 1.0,
                        travel_s: 5.0,
                    }
                } else {
                    NavigationOutcome::Failed { reason: "x".into() }
                }
            }),
            verdicts: vec![],
            alert_s: decision.as_ref().filter(|d| d.is_alert()).map(|_| 20.0),
            decision,
        }
    }

    #[test]
    fn counts_and_rates() {
        let alert = |c| {
            Some(Decision::Alert {
                confirmed: c,
                reason: String::new(),
            })
        };
        let outs = vec![
            outcome(true, true, true, alert(true)),
            outcome(true, true, false, alert(false)),
            outcome(true, false, false, None),
            outcome(false, true, true, Some(Decision::LabelledFalsePositive)),
            outcome(false, false, false, None),
        ];
        let s = summarise(&outs);
        assert_eq!(s.recall, Some(2.0 / 3.0));
        assert_eq!(s.false_alarms, 0);
        assert_eq!(s.labelled_false_positives, 1);
        assert_eq!(s.time_to_alert_s, vec![10.0, 10.0]);
        let c = &s.stage_counts;
        assert_eq!(
            (c.detector_tp, c.detector_fn, c.detector_fp, c.detector_tn),
            (2, 1, 1, 1)
        );
        assert_eq!((c.navigation_successes, c.navigation_trials), (2, 3));
        assert_eq!(
            (
                c.confirmer_tp,
                c.confirmer_fn,
                c.confirmer_tn,
                c.confirmer_fp
            ),
            (1, 0, 1, 0)
        );
        let spec = c.to_spec();
        assert_eq!(spec.stages.len(), 3);
        assert!((s.non_fall_hours - 120.0 / 3600.0).abs() < 1e-12);
    }
}
