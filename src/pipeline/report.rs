//! What a pipeline run reports (the paper's End-to-End Evaluation): the score over all
//! scenarios, the measured stage counts for combine-reliability, the per-stage latencies, the
//! table on stdout, and the per-scenario records (classified windows, labelled false
//! positives).

use std::collections::BTreeMap;
use std::fmt::Write as _;

use serde::Serialize;

use super::stream::PreparedStream;
use super::{
    Decision, NavigationOutcome, Replay, ReplayParams, ScenarioOutcome, Summary, TriggerOutcome,
    summarise,
};
use crate::map::planner::PlannerConfig;
use crate::reliability::ReliabilitySpec;

/// `windows.csv`: every classified window (`index,start_row,end_s,available_s,
/// fall_probability`), numbers in Rust's shortest round-trip form.
pub fn windows_csv(r: &Replay, stream: &PreparedStream) -> Result<Vec<u8>, csv::Error> {
    let mut w = csv::Writer::from_writer(Vec::new());
    w.write_record([
        "index",
        "start_row",
        "end_s",
        "available_s",
        "fall_probability",
    ])?;
    for (win, score) in stream.windows.iter().zip(&r.scores) {
        // Formatted here rather than serialised: csv's float form would differ ("1.0", not "1").
        w.write_record([
            win.index.to_string(),
            win.start_row.to_string(),
            win.end_s.to_string(),
            win.available_s.to_string(),
            score.fall_probability.to_string(),
        ])?;
    }
    w.into_inner().map_err(|e| e.into_error().into())
}

/// One line of `labelled_false_positives.jsonl`: a refuted trigger labelled ADL (0) with the
/// `n` windows that fired it (`window_rows` × 6 unscaled values each).
pub fn labelled_false_positive(
    scenario: &str,
    trigger: &TriggerOutcome,
    stream: &PreparedStream,
    n: usize,
    window_rows: usize,
) -> serde_json::Value {
    let first = (trigger.window + 1).saturating_sub(n);
    let windows: Vec<&[f32]> = (first..=trigger.window)
        .map(|w| stream.window_values(w))
        .collect();
    serde_json::json!({
        "scenario": scenario,
        "trigger_s": trigger.time_s,
        "label": 0,
        "class": "adl",
        "first_window": first,
        "window_rows": window_rows,
        "channels": crate::imu::CHANNEL_NAMES,
        "windows": windows,
    })
}

/// The score of a run over many scenarios.
#[derive(Debug, Clone)]
pub struct RunReport {
    pub summary: Summary,
    pub outcomes: Vec<ScenarioOutcome>,
    /// The measured stage counts as `combine-reliability --input` reads them.
    pub stages: ReliabilitySpec,
}

impl RunReport {
    pub fn new(replays: &[Replay], match_before_s: f64) -> Self {
        let outcomes: Vec<_> = replays.iter().map(|r| r.outcome.clone()).collect();
        let summary = summarise(&outcomes, match_before_s);
        let mut stages = summary.stage_counts.to_spec();
        stages.load.triggers_per_day = summary.false_triggers_per_hour.map(|h| h * 24.0);
        Self {
            summary,
            outcomes,
            stages,
        }
    }

    /// `summary.json`.
    pub fn summary_json(
        &self,
        params: &ReplayParams,
        planner: &PlannerConfig,
    ) -> serde_json::Value {
        serde_json::json!({
            "summary": &self.summary,
            "scenarios": &self.outcomes,
            "params": params,
            "planner": planner,
        })
    }

    /// The `--json` summary on stdout.
    pub fn stdout_json(&self) -> serde_json::Value {
        serde_json::json!({"summary": &self.summary, "scenarios": &self.outcomes})
    }

    /// The checks the user asked for that the run fails, as messages naming the flag.
    pub fn failed_checks(
        &self,
        min_recall: Option<f64>,
        max_false_alarms_per_hour: Option<f64>,
    ) -> Vec<String> {
        let s = &self.summary;
        let mut failed = Vec::new();
        if let Some(min) = min_recall {
            match s.recall {
                Some(r) if r >= min => {}
                r => failed.push(format!(
                    "recall {} is below --min-recall {min}",
                    fmt_opt(r, 3)
                )),
            }
        }
        if let Some(max) = max_false_alarms_per_hour
            && s.false_alarms_per_hour.is_some_and(|f| f > max)
        {
            failed.push(format!(
                "{} false alarms per hour exceed --max-false-alarms-per-hour {max}",
                fmt_opt(s.false_alarms_per_hour, 2)
            ));
        }
        failed
    }
}

#[derive(Debug, Serialize)]
pub struct LatencyStats {
    pub count: usize,
    pub median_ms: Option<f64>,
    pub max_ms: Option<f64>,
}

/// Measured latency per stage event (`stage.event`), and per IMU packet.
pub fn latency_stats(replays: &[Replay]) -> BTreeMap<String, LatencyStats> {
    let mut by_stage: BTreeMap<String, Vec<f64>> = BTreeMap::new();
    by_stage.insert(
        "detector.packet".into(),
        replays
            .iter()
            .flat_map(|r| r.packet_latency_ms.iter().copied())
            .collect(),
    );
    for e in replays
        .iter()
        .flat_map(|r| &r.events)
        .filter(|e| e.latency_ms > 0.0)
    {
        by_stage
            .entry(format!("{}.{}", e.stage, e.event))
            .or_default()
            .push(e.latency_ms);
    }
    by_stage
        .into_iter()
        .map(|(k, mut v)| {
            v.sort_by(f64::total_cmp);
            let stats = LatencyStats {
                count: v.len(),
                median_ms: (!v.is_empty()).then(|| crate::stats::percentile(&v, 50.0)),
                max_ms: v.last().copied(),
            };
            (k, stats)
        })
        .collect()
}

fn fmt_opt(v: Option<f64>, digits: usize) -> String {
    v.map_or_else(|| "—".to_string(), |v| format!("{v:.digits$}"))
}

fn navigation_cell(t: Option<&TriggerOutcome>) -> String {
    t.and_then(|t| t.navigation.as_ref())
        .map_or("—".to_string(), |n| match n {
            NavigationOutcome::Reached { travel_s, .. } => format!("{travel_s:.1} s"),
            NavigationOutcome::Failed { .. } => "failed".to_string(),
        })
}

fn decision_cell(t: Option<&TriggerOutcome>) -> String {
    t.map_or("no trigger".to_string(), |t| match &t.decision {
        Decision::Alert {
            confirmed: true, ..
        } => "alert (confirmed)".into(),
        Decision::Alert { .. } => "alert (unconfirmed)".into(),
        Decision::LabelledFalsePositive => "labelled false positive".into(),
        Decision::Dropped { .. } => "dropped".into(),
    })
}

/// The table on stdout: one row per scenario (its first trigger), then the score.
pub fn table(summary: &Summary, replays: &[Replay]) -> String {
    let mut s = String::new();
    let _ = writeln!(
        s,
        "{:<24} {:>5} {:>9} {:>9} {:>10} {:>14} {:>26}",
        "scenario", "fall", "triggers", "trigger", "loc. err", "navigation", "decision"
    );
    for r in replays {
        let o = &r.outcome;
        let first = o.triggers.first();
        let _ = writeln!(
            s,
            "{:<24} {:>5} {:>9} {:>9} {:>10} {:>14} {:>26}",
            o.scenario,
            if o.truth.fall { "yes" } else { "no" },
            o.triggers.len(),
            first.map_or("—".into(), |t| format!("{:.1} s", t.time_s)),
            fmt_opt(first.and_then(|t| t.localization_error_m), 2),
            navigation_cell(first),
            decision_cell(first)
        );
    }
    let _ = writeln!(
        s,
        "\nrecall {} ({} of {} falls alerted, {} confirmed); false alarms {} ({} per hour of {:.3} h \
         without a fall); time to alert median {} s, max {} s; labelled false positives {}",
        fmt_opt(summary.recall, 3),
        summary.alerts_on_falls,
        summary.fall_scenarios,
        summary.confirmed_alerts_on_falls,
        summary.false_alarms,
        fmt_opt(summary.false_alarms_per_hour, 2),
        summary.non_fall_hours,
        fmt_opt(summary.time_to_alert_median_s, 1),
        fmt_opt(summary.time_to_alert_max_s, 1),
        summary.labelled_false_positives
    );
    s
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::pipeline::stream::StreamWindow;
    use crate::pipeline::{ScenarioOutcome, Truth, WindowScore};

    fn stream() -> PreparedStream {
        PreparedStream {
            windows: (0..3)
                .map(|i| StreamWindow {
                    index: i,
                    start_row: i * 20,
                    end_s: 1.0 + i as f64 * 0.5,
                    available_s: 1.5,
                })
                .collect(),
            values: (0..6).map(|v| v as f32).collect(),
            window_len: 2,
            end_s: 2.5,
            packet_s: 0.5,
        }
    }

    fn replay(scores: &[f64]) -> Replay {
        Replay {
            outcome: ScenarioOutcome {
                scenario: "s".into(),
                duration_s: 2.5,
                truth: Truth {
                    fall: false,
                    fall_time_s: None,
                    position: None,
                },
                windows: scores.len(),
                positive_windows: 0,
                triggers: vec![],
                ignored_triggers: 0,
            },
            events: vec![],
            scores: scores
                .iter()
                .map(|&p| WindowScore {
                    end_s: 0.0,
                    fall_probability: p,
                })
                .collect(),
            frames: vec![],
            trips: vec![],
            packet_latency_ms: vec![3.0, 1.0, 2.0],
        }
    }

    #[test]
    fn windows_csv_keeps_rusts_number_form() {
        let csv = windows_csv(&replay(&[1.0, 0.25, 1e-7]), &stream()).unwrap();
        assert_eq!(
            String::from_utf8(csv).unwrap(),
            "index,start_row,end_s,available_s,fall_probability\n\
             0,0,1,1.5,1\n1,20,1.5,1.5,0.25\n2,40,2,1.5,0.0000001\n"
        );
    }

    #[test]
    fn a_quiet_run_scores_and_checks() {
        let replays = [replay(&[0.1])];
        let report = RunReport::new(&replays, 5.0);
        assert_eq!(report.summary.scenarios, 1);
        assert_eq!(report.summary.recall, None);
        let failed = report.failed_checks(Some(0.5), Some(1.0));
        assert_eq!(failed, ["recall — is below --min-recall 0.5"]);
        let t = table(&report.summary, &replays);
        assert!(t.lines().nth(1).unwrap().ends_with("no trigger"), "{t}");
        let lat = latency_stats(&replays);
        assert_eq!(lat["detector.packet"].count, 3);
        assert_eq!(lat["detector.packet"].max_ms, Some(3.0));
    }

    #[test]
    fn labelled_windows_are_the_n_that_fired() {
        let s = stream();
        let t = TriggerOutcome {
            time_s: 1.5,
            window: 2,
            matches_fall: false,
            rssi_samples: 0,
            estimated_position: None,
            localization_error_m: None,
            navigation: None,
            verdicts: vec![],
            decision: Decision::LabelledFalsePositive,
            alert_s: None,
        };
        let v = labelled_false_positive("s", &t, &s, 2, 40);
        assert_eq!(v["first_window"], 1);
        assert_eq!(v["windows"], serde_json::json!([[2.0, 3.0], [4.0, 5.0]]));
        assert_eq!(v["label"], 0);
    }
}
