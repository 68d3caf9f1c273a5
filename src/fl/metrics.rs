//! Evaluation: window-level metrics as scikit-learn computes them (the paper's Table of FL and
//! CL results), and, beyond the paper, event-level sensitivity per fall trial and false alarms
//! per hour of ADL recording.

use std::collections::BTreeMap;

use serde::Serialize;

use crate::stats::rate;

pub use crate::classification::{
    Prf, accuracy, confusion, macro_average, per_class, weighted_average,
};

/// Which convention the paper's precision, recall and F1 follow: binary metrics with ADL as
/// the positive class. Weighted recall always equals accuracy, and the paper's recall
/// (99.47 %) differs from its accuracy (99.19 %); solving the binary equations for its
/// figures puts the positive class at ~96.5 % of the windows, which is ADL.
pub const PAPER_CONVENTION: &str = "adl_positive";

/// Window-level metrics, every convention at once (scikit-learn's
/// `precision_recall_fscore_support` semantics, `zero_division=0`).
#[derive(Debug, Clone, Serialize)]
pub struct WindowMetrics {
    pub windows: usize,
    pub accuracy: f64,
    /// Fall-positive binary precision (`pos_label=1`), as `fall_positive.precision`.
    pub precision: f64,
    /// Fall-positive binary recall: the share of fall windows caught.
    pub recall: f64,
    pub f1: f64,
    /// `[[tn, fp], [fn, tp]]` (rows true ADL / fall, columns predicted).
    pub confusion: Vec<Vec<u64>>,
    /// Binary with fall (1) positive: `average="binary", pos_label=1`.
    pub fall_positive: Prf,
    /// Binary with ADL (0) positive: `average="binary", pos_label=0` — the paper's convention
    /// ([`PAPER_CONVENTION`]).
    pub adl_positive: Prf,
    /// `average="weighted"` over ADL and fall (its recall always equals accuracy).
    pub weighted: Prf,
    /// `average="macro"`.
    pub macro_avg: Prf,
}

pub fn window_metrics(y_true: &[u8], y_pred: &[u8]) -> WindowMetrics {
    let m = confusion(y_true, y_pred, 2);
    let classes = per_class(&m);
    let (adl, fall) = (classes[0], classes[1]);
    WindowMetrics {
        windows: y_true.len(),
        accuracy: accuracy(&m),
        precision: fall.precision,
        recall: fall.recall,
        f1: fall.f1,
        fall_positive: fall,
        adl_positive: adl,
        weighted: weighted_average(&m),
        macro_avg: macro_average(&m),
        confusion: m,
    }
}

/// What the event-level metrics need to know about each window.
#[derive(Debug, Clone)]
pub struct WindowEvent<'a> {
    /// Subject, activity, trial.
    pub trial: (&'a str, &'a str, &'a str),
    pub start_row: u32,
    pub label: u8,
    pub predicted: u8,
}

/// Event-level results: a fall trial is detected when any of its windows is classified a fall;
/// on ADL trials, overlapping positive windows form one false alarm.
#[derive(Debug, Clone, Serialize)]
pub struct EventMetrics {
    pub fall_trials: usize,
    pub fall_trials_detected: usize,
    pub event_sensitivity: f64,
    pub adl_trials: usize,
    pub adl_hours: f64,
    pub false_positive_windows: usize,
    pub false_alarms: usize,
    pub false_alarms_per_hour: f64,
}

/// `adl_seconds` gives each ADL trial's recording length (trials.csv's duration_s);
/// `window` is the window length in rows, to decide which positive windows overlap.
pub fn event_metrics(
    windows: &[WindowEvent<'_>],
    window: u32,
    adl_seconds: impl Fn((&str, &str, &str)) -> f64,
) -> EventMetrics {
    let mut trials: BTreeMap<(&str, &str, &str), Vec<&WindowEvent<'_>>> = BTreeMap::new();
    for w in windows {
        trials.entry(w.trial).or_default().push(w);
    }
    let (mut falls, mut detected, mut adl, mut seconds, mut fp, mut alarms) = (0, 0, 0, 0.0, 0, 0);
    for (key, mut ws) in trials {
        if ws.iter().any(|w| w.label == 1) {
            falls += 1;
            if ws.iter().any(|w| w.predicted == 1) {
                detected += 1;
            }
            continue;
        }
        adl += 1;
        seconds += adl_seconds(key);
        ws.sort_by_key(|w| w.start_row);
        let mut alarm_end: Option<u32> = None;
        for w in ws.iter().filter(|w| w.predicted == 1) {
            fp += 1;
            match alarm_end {
                Some(end) if w.start_row < end => {}
                _ => alarms += 1,
            }
            alarm_end = Some(w.start_row + window);
        }
    }
    let hours = seconds / 3600.0;
    EventMetrics {
        fall_trials: falls,
        fall_trials_detected: detected,
        event_sensitivity: rate(detected as f64, falls as f64),
        adl_trials: adl,
        adl_hours: hours,
        false_positive_windows: fp,
        false_alarms: alarms,
        false_alarms_per_hour: rate(alarms as f64, hours),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn fixture() -> serde_json::Value {
        let p = concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/../shared/fixtures/classification_metrics.json"
        );
        let text =
            std::fs::read_to_string(p).expect("shared fixture (../shared beside the repository)");
        serde_json::from_str(&text).unwrap()
    }

    fn labels(v: &serde_json::Value) -> Vec<u8> {
        v.as_array()
            .unwrap()
            .iter()
            .map(|x| x.as_u64().unwrap() as u8)
            .collect()
    }

    #[test]
    fn matches_scikit_learn_fixture() {
        let f = fixture();
        let (t, p) = (labels(&f["y_true"]), labels(&f["y_pred"]));
        let m = confusion(&t, &p, 3);
        let expected: Vec<Vec<u64>> = serde_json::from_value(f["confusion"].clone()).unwrap();
        assert_eq!(m, expected);
        assert!((accuracy(&m) - f["accuracy"].as_f64().unwrap()).abs() < 1e-12);
        let close = |a: f64, b: &serde_json::Value| {
            assert!((a - b.as_f64().unwrap()).abs() < 1e-12, "{a} vs {b}")
        };
        let ma = macro_average(&m);
        close(ma.precision, &f["macro"]["precision"]);
        close(ma.recall, &f["macro"]["recall"]);
        close(ma.f1, &f["macro"]["f1"]);
        let wa = weighted_average(&m);
        close(wa.precision, &f["weighted"]["precision"]);
        close(wa.recall, &f["weighted"]["recall"]);
        close(wa.f1, &f["weighted"]["f1"]);
        let c2 = per_class(&m)[2];
        close(c2.precision, &f["binary_pos2"]["precision"]);
        close(c2.recall, &f["binary_pos2"]["recall"]);
        close(c2.f1, &f["binary_pos2"]["f1"]);
    }

    #[test]
    fn binary_metrics_match_scikit_learn_both_ways() {
        // scripts/make_binary_metrics_fixture.py: precision_recall_fscore_support with
        // pos_label=0 and 1 and average='weighted' / 'macro' on an imbalanced binary example.
        let p = concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/cli-tests/fixtures/binary_metrics.json"
        );
        let f: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(p).unwrap()).unwrap();
        for case in f["cases"].as_array().unwrap() {
            let (t, p) = (labels(&case["y_true"]), labels(&case["y_pred"]));
            let m = window_metrics(&t, &p);
            let close = |a: f64, b: &serde_json::Value, what: &str| {
                assert!(
                    (a - b.as_f64().unwrap()).abs() < 1e-12,
                    "{what}: {a} vs {b}"
                )
            };
            close(m.accuracy, &case["accuracy"], "accuracy");
            for (name, prf) in [
                ("pos_label_0", m.adl_positive),
                ("pos_label_1", m.fall_positive),
                ("weighted", m.weighted),
                ("macro", m.macro_avg),
            ] {
                close(prf.precision, &case[name]["precision"], name);
                close(prf.recall, &case[name]["recall"], name);
                close(prf.f1, &case[name]["f1"], name);
            }
            assert_eq!(m.recall, m.fall_positive.recall);
            // Weighted recall is accuracy, whatever the data: not a metric of its own.
            close(m.weighted.recall, &case["accuracy"], "weighted recall");
        }
    }

    #[test]
    fn events_count_detected_falls_and_merged_alarms() {
        let w = |trial, start_row, label, predicted| WindowEvent {
            trial,
            start_row,
            label,
            predicted,
        };
        let fall_a = ("SA01", "F01", "R01");
        let fall_b = ("SA01", "F02", "R01");
        let adl = ("SA01", "D01", "R01");
        let ws = vec![
            w(fall_a, 0, 1, 0),
            w(fall_a, 10, 1, 1),
            w(fall_b, 0, 1, 0),
            // Overlapping positives 0 and 10 are one alarm; 100 is another.
            w(adl, 10, 0, 1),
            w(adl, 0, 0, 1),
            w(adl, 50, 0, 0),
            w(adl, 100, 0, 1),
        ];
        let e = event_metrics(&ws, 40, |_| 1800.0);
        assert_eq!((e.fall_trials, e.fall_trials_detected), (2, 1));
        assert_eq!(e.event_sensitivity, 0.5);
        assert_eq!(
            (e.adl_trials, e.false_positive_windows, e.false_alarms),
            (1, 3, 2)
        );
        assert!((e.false_alarms_per_hour - 4.0).abs() < 1e-12);
    }
}
