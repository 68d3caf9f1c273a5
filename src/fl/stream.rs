//! Streaming (event-level) evaluation, as a deployment sees the detector: every window of each
//! trial in order — not only the windows the fall-window rule kept for training — each
//! window's fall probability through pipeline-run's debouncer, and the triggers scored per
//! trial. A fall trial is detected by a trigger at most one window length before its impact
//! or any time after it (the window that fires then covers the fall's descent); the time from
//! impact to that trigger is its latency. Triggers on ADL trials are false alarms, counted per
//! hour of ADL recording.

use std::collections::BTreeMap;

use serde::Serialize;

use crate::pipeline::{DebounceConfig, Debouncer};
use crate::stats::rate;

/// What replaying a stream needs besides the windows.
#[derive(Debug, Clone, Copy, Serialize)]
pub struct StreamSettings {
    pub debounce: DebounceConfig,
    /// Rows per second of the windows' series.
    pub rate_hz: f64,
    /// Rows per window.
    pub window: usize,
}

impl StreamSettings {
    fn window_s(&self) -> f64 {
        self.window as f64 / self.rate_hz
    }

    /// When the window starting at `start_row` is complete (and can be classified).
    fn end_s(&self, start_row: u32) -> f64 {
        (start_row as f64 + self.window as f64) / self.rate_hz
    }
}

/// One trial as a stream of windows.
#[derive(Debug, Clone)]
pub struct TrialStream<'a> {
    pub subject: &'a str,
    pub age_group: &'a str,
    pub activity: &'a str,
    pub trial: &'a str,
    /// Seconds from the start to the impact (fall trials), None for ADLs.
    pub impact_s: Option<f64>,
    /// Recording length in seconds (for false alarms per hour).
    pub duration_s: f64,
    /// `(start_row, fall probability)` of every window, in any order.
    pub windows: Vec<(u32, f32)>,
}

/// What happened on one trial (a row of events.csv).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct TrialOutcome {
    pub subject: String,
    pub age_group: String,
    pub activity: String,
    pub trial: String,
    pub fall: bool,
    pub windows: usize,
    pub triggers: usize,
    pub impact_s: Option<f64>,
    /// Fall trials: whether a trigger came at most one window before the impact, or later.
    pub detected: Option<bool>,
    /// Fall trials: seconds from the impact to the first detecting trigger (negative when the
    /// window that fired ends before the impact peak).
    pub latency_s: Option<f64>,
    /// Fall trials: triggers more than one window before the impact.
    pub early_triggers: usize,
}

/// Distribution of detection latencies, seconds.
#[derive(Debug, Clone, Default, PartialEq, Serialize)]
pub struct Latency {
    pub mean: f64,
    pub median: f64,
    pub p90: f64,
    pub max: f64,
}

impl Latency {
    /// Mean, max and linear-interpolated percentiles ([`crate::stats::percentile`], numpy's
    /// default); NaN for no value.
    fn of(values: &mut [f64]) -> Self {
        if values.is_empty() {
            return Self {
                mean: f64::NAN,
                median: f64::NAN,
                p90: f64::NAN,
                max: f64::NAN,
            };
        }
        values.sort_by(f64::total_cmp);
        let pct = |q: f64| crate::stats::percentile(values, q);
        Self {
            mean: values.iter().sum::<f64>() / values.len() as f64,
            median: pct(50.0),
            p90: pct(90.0),
            max: values[values.len() - 1],
        }
    }
}

/// Event-level results over a set of trials.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct StreamMetrics {
    pub fall_trials: usize,
    pub fall_trials_detected: usize,
    pub sensitivity: f64,
    pub latency_s: Latency,
    /// Fall trials with a trigger more than one window before the impact.
    pub fall_trials_with_early_triggers: usize,
    pub adl_trials: usize,
    pub adl_hours: f64,
    pub false_alarms: usize,
    pub false_alarms_per_hour: f64,
}

/// The streaming evaluation of a set of trials.
#[derive(Debug, Clone, Serialize)]
pub struct StreamEvaluation {
    pub settings: StreamSettings,
    pub windows: usize,
    pub overall: StreamMetrics,
    pub by_age_group: BTreeMap<String, StreamMetrics>,
    #[serde(skip)]
    pub trials: Vec<TrialOutcome>,
}

/// Replays one trial through a fresh debouncer (each trial is its own recording).
pub fn replay(stream: &TrialStream<'_>, s: &StreamSettings) -> TrialOutcome {
    let mut windows = stream.windows.clone();
    windows.sort_by_key(|w| w.0);
    let mut debouncer = Debouncer::new(s.debounce);
    let triggers: Vec<f64> = windows
        .iter()
        .map(|&(start, p)| (s.end_s(start), p))
        .filter(|&(t, p)| debouncer.push(t, f64::from(p)))
        .map(|(t, _)| t)
        .collect();
    let (mut detected, mut latency_s, mut early) = (None, None, 0);
    if let Some(impact) = stream.impact_s {
        let from = impact - s.window_s();
        early = triggers.iter().filter(|&&t| t < from).count();
        latency_s = triggers.iter().find(|&&t| t >= from).map(|t| t - impact);
        detected = Some(latency_s.is_some());
    }
    TrialOutcome {
        subject: stream.subject.to_string(),
        age_group: stream.age_group.to_string(),
        activity: stream.activity.to_string(),
        trial: stream.trial.to_string(),
        fall: stream.impact_s.is_some(),
        windows: windows.len(),
        triggers: triggers.len(),
        impact_s: stream.impact_s,
        detected,
        latency_s,
        early_triggers: early,
    }
}

/// Sums up trial outcomes; `durations` gives each ADL trial's length in seconds.
pub fn summarize<'a>(outcomes: impl IntoIterator<Item = (&'a TrialOutcome, f64)>) -> StreamMetrics {
    let (mut falls, mut detected, mut early, mut adl, mut seconds, mut alarms) =
        (0, 0, 0, 0, 0.0, 0);
    let mut latencies = Vec::new();
    for (o, duration_s) in outcomes {
        if o.fall {
            falls += 1;
            if o.detected == Some(true) {
                detected += 1;
            }
            if o.early_triggers > 0 {
                early += 1;
            }
            latencies.extend(o.latency_s);
        } else {
            adl += 1;
            seconds += duration_s;
            alarms += o.triggers;
        }
    }
    let hours = seconds / 3600.0;
    StreamMetrics {
        fall_trials: falls,
        fall_trials_detected: detected,
        sensitivity: rate(detected as f64, falls as f64),
        latency_s: Latency::of(&mut latencies),
        fall_trials_with_early_triggers: early,
        adl_trials: adl,
        adl_hours: hours,
        false_alarms: alarms,
        false_alarms_per_hour: rate(alarms as f64, hours),
    }
}

/// Replays every trial and sums up, overall and per age group.
pub fn evaluate(streams: &[TrialStream<'_>], s: &StreamSettings) -> StreamEvaluation {
    let trials: Vec<TrialOutcome> = streams.iter().map(|t| replay(t, s)).collect();
    let with_durations = || trials.iter().zip(streams.iter().map(|t| t.duration_s));
    let mut groups: Vec<&str> = streams.iter().map(|t| t.age_group).collect();
    groups.sort_unstable();
    groups.dedup();
    let by_age_group = groups
        .into_iter()
        .map(|g| {
            let of_group = with_durations().filter(|(o, _)| o.age_group == g);
            (g.to_string(), summarize(of_group))
        })
        .collect();
    StreamEvaluation {
        settings: *s,
        windows: streams.iter().map(|t| t.windows.len()).sum(),
        overall: summarize(with_durations()),
        by_age_group,
        trials,
    }
}

/// events.csv: one row per trial.
pub fn events_csv(outcomes: &[TrialOutcome]) -> Result<Vec<u8>, csv::Error> {
    crate::formats::csv_serialized(outcomes)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn settings() -> StreamSettings {
        StreamSettings {
            debounce: DebounceConfig {
                k: 2,
                n: 3,
                refractory_s: 30.0,
                threshold: 0.5,
            },
            rate_hz: 20.0,
            window: 40,
        }
    }

    /// A trial whose window `i` starts at row 10·i with probability `probs[i]`.
    fn stream<'a>(activity: &'a str, impact_s: Option<f64>, probs: &[f32]) -> TrialStream<'a> {
        TrialStream {
            subject: "SA01",
            age_group: if activity == "D01" {
                "young"
            } else {
                "elderly"
            },
            activity,
            trial: "R01",
            impact_s,
            duration_s: 1800.0,
            windows: probs
                .iter()
                .enumerate()
                .rev()
                .map(|(i, &p)| (10 * i as u32, p))
                .collect(),
        }
    }

    #[test]
    fn a_fall_is_detected_by_two_of_three_positive_windows_after_its_impact() {
        // Windows end at 2.0, 2.5, 3.0, … s; impact at 3.2 s; windows 2 and 3 positive.
        let o = replay(
            &stream("F01", Some(3.2), &[0.1, 0.2, 0.9, 0.8, 0.1]),
            &settings(),
        );
        assert_eq!(o.triggers, 1);
        assert_eq!(o.detected, Some(true));
        // The trigger is window 3's end, 3.5 s: 0.3 s after the impact.
        assert!((o.latency_s.unwrap() - 0.3).abs() < 1e-12);
        assert_eq!(o.early_triggers, 0);
        // One lone positive window does not fire.
        let lone = replay(
            &stream("F01", Some(3.2), &[0.1, 0.9, 0.1, 0.1]),
            &settings(),
        );
        assert_eq!((lone.triggers, lone.detected), (0, Some(false)));
    }

    #[test]
    fn a_trigger_long_before_the_impact_is_early_and_does_not_count() {
        // Triggers at 2.5 s; refractory hides everything after; impact at 20 s.
        let mut probs = vec![0.9, 0.9];
        probs.extend(std::iter::repeat_n(0.9, 40));
        let o = replay(&stream("F01", Some(20.0), &probs), &settings());
        assert_eq!((o.triggers, o.early_triggers), (1, 1));
        assert_eq!(o.detected, Some(false));
    }

    #[test]
    fn summary_counts_false_alarms_per_hour_and_groups() {
        let s = settings();
        let streams = vec![
            stream("F01", Some(3.2), &[0.1, 0.2, 0.9, 0.8, 0.1]),
            stream("F02", Some(3.2), &[0.1, 0.1, 0.1, 0.1, 0.1]),
            // Two alarms 30 s apart on 1800 s of ADL: 4 per hour.
            stream("D01", None, &{
                let mut p = vec![0.0f32; 100];
                p[0] = 0.9;
                p[1] = 0.9;
                p[70] = 0.9;
                p[71] = 0.9;
                p
            }),
        ];
        let e = evaluate(&streams, &s);
        assert_eq!(e.windows, 110);
        assert_eq!(
            (e.overall.fall_trials, e.overall.fall_trials_detected),
            (2, 1)
        );
        assert_eq!(e.overall.sensitivity, 0.5);
        assert_eq!(e.overall.false_alarms, 2);
        assert!((e.overall.false_alarms_per_hour - 4.0).abs() < 1e-12);
        assert_eq!(e.by_age_group["young"].false_alarms, 2);
        assert_eq!(e.by_age_group["elderly"].fall_trials, 2);
        assert!(e.by_age_group["elderly"].false_alarms_per_hour.is_nan());
        let csv = String::from_utf8(events_csv(&e.trials).unwrap()).unwrap();
        assert!(csv.starts_with("subject,age_group,activity,trial,fall,windows,triggers,"));
        assert_eq!(csv.lines().count(), 4);
    }

    #[test]
    fn latency_percentiles_interpolate_like_numpy() {
        // float(np.percentile([0.5, 1, 1.5, 4], q)) for q = 50, 90 (numpy 2.4.6).
        let l = Latency::of(&mut [4.0, 0.5, 1.5, 1.0]);
        assert_eq!((l.median, l.p90, l.max), (1.25, 3.2500000000000004, 4.0));
        assert!((l.mean - 1.75).abs() < 1e-12);
        assert!(Latency::of(&mut []).mean.is_nan());
    }
}
