//! The replay itself: packets of IMU windows through the detector and the debouncer; on a
//! trigger, RSSI → position → path → camera frames → decision, all on the scenario clock.
//!
//! Scenario times are computed, not measured, so a replay is reproducible: the wearable's
//! packets arrive every `packet_s`, the RSSI scan takes `rssi_window_s`, the robot drives the
//! planned path at its speed, and the vision stage takes one frame every `1 / vision_fps`
//! seconds (the paper's 2 FPS) and answers before the next. A trial recording that holds the
//! robot's poses replaces the simulated trip: where the robot was, when it stopped at the goal
//! and which recorded frames it saw there are read from the recording. The wall-clock time
//! each stage needed is measured too and logged beside, as `latency_ms`.

use std::collections::BTreeMap;
use std::time::Instant;

use serde::Serialize;
use serde_json::json;

use super::debounce::{DebounceConfig, Debouncer};
use super::replay::{
    Decision, Event, FrameVerdict, NavigationOutcome, ReplayConfig, ScenarioOutcome,
    TriggerOutcome, Truth, WindowScore, decide,
};
use super::scenario::{Contact, RssiSample};
use super::stream::PreparedStream;
use crate::map::planner::{Plan, PlanError};
use crate::vision::Detection;

/// A stage that could not do its job on this input (an unreadable frame, a model error): the
/// replay stops with it.
#[derive(Debug, thiserror::Error)]
#[error("{stage}: {message}")]
pub struct StageError {
    pub stage: &'static str,
    pub message: String,
}

/// What the vision stage says about one frame.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Judgement {
    pub verdict: FrameVerdict,
    pub detections: Vec<Detection>,
}

/// The four models of the online phase.
pub trait Stages {
    /// Fall probability of each window (`window_len` unscaled values each, concatenated).
    fn classify(&mut self, windows: &[f32]) -> Result<Vec<f64>, StageError>;
    /// Position (map frame, metres) from mean RSSI by anchor id.
    fn locate(&mut self, rssi: &BTreeMap<String, f64>) -> Result<(f64, f64), StageError>;
    fn plan(&mut self, start: (f64, f64), goal: (f64, f64)) -> Result<Plan, PlanError>;
    /// Judges the frame with this key (as given in [`Camera`]).
    fn judge(&mut self, frame: &str) -> Result<Judgement, StageError>;
}

/// The robot camera, frames named by keys the [`Stages::judge`] understands.
#[derive(Debug, Clone)]
pub enum Camera {
    /// Frames with scenario timestamps; the vision stage takes the newest frame at each tick.
    Timed(Vec<(f64, String)>),
    /// Frames per viewpoint, played at the vision rate: the last approach frames just before
    /// arrival, then the arrival frames.
    Viewpoints {
        approach: Vec<String>,
        arrival: Vec<String>,
    },
    /// The frames a recording holds, with their capture times: the vision stage judges those
    /// taken from the robot's arrival to the end of its watch, at most one per vision tick,
    /// each at its capture time.
    Recorded(Vec<(f64, String)>),
}

/// A pose of the robot a recording holds (map frame).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct TrackPose {
    pub t_s: f64,
    pub x: f64,
    pub y: f64,
    pub yaw: f64,
}

/// Within this of the goal, and stopped, the recorded robot has arrived (nav2's default
/// `xy_goal_tolerance`).
pub const ARRIVAL_TOLERANCE_M: f64 = 0.25;
/// Slower than this to its next recorded pose, the robot has stopped.
pub const STOPPED_M_S: f64 = 0.05;

/// The recorded pose at `t`: the last one at or before it (the first before the track begins).
pub fn pose_at(track: &[TrackPose], t: f64) -> Option<TrackPose> {
    let k = track.partition_point(|p| p.t_s <= t + 1e-9);
    track.get(k.saturating_sub(1)).copied()
}

/// When the recorded robot arrived at `goal` after `depart`: the first pose within
/// [`ARRIVAL_TOLERANCE_M`] of it at which the robot has stopped, within `timeout_s`.
pub fn recorded_arrival(
    track: &[TrackPose],
    depart: f64,
    goal: (f64, f64),
    timeout_s: f64,
) -> Option<f64> {
    let from = track.partition_point(|p| p.t_s < depart - 1e-9);
    track[from..].windows(2).find_map(|w| {
        let (p, next) = (w[0], w[1]);
        if p.t_s - depart > timeout_s + 1e-9 {
            return None;
        }
        let near = (p.x - goal.0).hypot(p.y - goal.1) <= ARRIVAL_TOLERANCE_M;
        let dt = next.t_s - p.t_s;
        let stopped = dt > 0.0 && (next.x - p.x).hypot(next.y - p.y) / dt < STOPPED_M_S;
        (near && stopped).then_some(p.t_s)
    })
}

/// Where the robot is and how it drives.
#[derive(Debug, Clone, Copy)]
pub struct Robot {
    pub start: (f64, f64),
    pub speed_m_s: f64,
    pub timeout_s: f64,
}

#[derive(Debug, Clone, Copy, Serialize)]
pub struct ReplayParams {
    pub debounce: DebounceConfig,
    pub decision: ReplayConfig,
    /// How long the wearable scans for RSSI after a trigger; the reports in
    /// `[trigger, trigger + rssi_window_s]` are averaged per anchor.
    pub rssi_window_s: f64,
    pub vision_fps: f64,
    /// How long the robot looks after arriving.
    pub arrival_watch_s: f64,
    /// A trigger matches the fall when it lies in `[fall − before, fall + after]`.
    pub match_before_s: f64,
    pub match_after_s: f64,
}

impl Default for ReplayParams {
    fn default() -> Self {
        Self {
            debounce: DebounceConfig::default(),
            decision: ReplayConfig {
                policy: crate::reliability::Policy::STRICT,
                confirm_frames: 2,
            },
            rssi_window_s: 2.0,
            vision_fps: 2.0,
            arrival_watch_s: 10.0,
            match_before_s: 5.0,
            match_after_s: 15.0,
        }
    }
}

/// One scenario's recorded inputs, prepared.
pub struct ReplayInput<'a> {
    pub name: &'a str,
    pub stream: &'a PreparedStream,
    pub rssi: &'a [RssiSample],
    pub robot: Robot,
    /// The robot as a recording holds it: then where it was and when it arrived are read
    /// from the poses, not simulated.
    pub track: Option<&'a [TrackPose]>,
    pub camera: &'a Camera,
    pub truth: Truth,
    pub contact: Option<&'a Contact>,
}

/// A frame the vision stage judged.
#[derive(Debug, Clone, Serialize)]
pub struct JudgedFrame {
    pub trigger: usize,
    pub time_s: f64,
    /// `approach`, `arrival`, or `timed` for timestamped frames.
    pub view: &'static str,
    pub frame: String,
    pub judgement: Judgement,
}

/// One trip, for drawing.
#[derive(Debug, Clone, Serialize)]
pub struct Trip {
    pub trigger: usize,
    pub start: (f64, f64),
    pub estimate: (f64, f64),
    pub plan: Option<Plan>,
}

/// Everything one replay produced.
#[derive(Debug, Clone)]
pub struct Replay {
    pub outcome: ScenarioOutcome,
    pub events: Vec<Event>,
    pub scores: Vec<WindowScore>,
    pub frames: Vec<JudgedFrame>,
    pub trips: Vec<Trip>,
    /// Measured time to classify each packet's windows, milliseconds.
    pub packet_latency_ms: Vec<f64>,
}

fn ms(t: Instant) -> f64 {
    t.elapsed().as_secs_f64() * 1e3
}

struct Log<'a> {
    scenario: &'a str,
    events: Vec<Event>,
}

impl Log<'_> {
    fn push(
        &mut self,
        time_s: f64,
        stage: &'static str,
        event: &str,
        latency_ms: f64,
        details: serde_json::Value,
    ) {
        self.events.push(Event {
            scenario: self.scenario.to_string(),
            time_s,
            stage,
            event: event.to_string(),
            latency_ms,
            details,
        });
    }
}

/// The frames the vision stage takes on one trip: `(time, view, key)`.
pub(super) fn schedule(
    camera: &Camera,
    depart_s: f64,
    arrive_s: f64,
    fps: f64,
    watch_s: f64,
) -> Vec<(f64, &'static str, String)> {
    let tick = 1.0 / fps;
    let end = arrive_s + watch_s;
    match camera {
        Camera::Timed(frames) => {
            let mut out = Vec::new();
            let mut last_taken = f64::NEG_INFINITY;
            let mut k = 0usize;
            loop {
                let now = depart_s + k as f64 * tick;
                if now > end + 1e-9 {
                    break;
                }
                k += 1;
                // The newest frame captured by now that was not judged yet.
                let newest = frames
                    .iter()
                    .rev()
                    .find(|(t, _)| *t <= now + 1e-9 && *t > last_taken);
                if let Some((t, key)) = newest {
                    last_taken = *t;
                    out.push((now, "timed", key.clone()));
                }
            }
            out
        }
        Camera::Viewpoints { approach, arrival } => {
            let slots = ((arrive_s - depart_s) * fps + 1e-9).floor().max(0.0) as usize;
            let n = approach.len().min(slots);
            let mut out: Vec<_> = approach[approach.len() - n..]
                .iter()
                .enumerate()
                .map(|(i, key)| (arrive_s - (n - i) as f64 * tick, "approach", key.clone()))
                .collect();
            let watch_slots = (watch_s * fps + 1e-9).floor() as usize + 1;
            out.extend(
                arrival
                    .iter()
                    .take(watch_slots)
                    .enumerate()
                    .map(|(i, key)| (arrive_s + i as f64 * tick, "arrival", key.clone())),
            );
            out
        }
        Camera::Recorded(frames) => {
            let mut out = Vec::new();
            let mut next_tick = arrive_s;
            for (t, key) in frames {
                if *t > end + 1e-9 {
                    break;
                }
                if *t >= next_tick - 1e-9 {
                    out.push((*t, "recorded", key.clone()));
                    next_tick = t + tick;
                }
            }
            out
        }
    }
}

/// How far the recorded robot drove between `from` and `to`.
fn recorded_distance(track: &[TrackPose], from: f64, to: f64) -> f64 {
    let a = track
        .partition_point(|p| p.t_s < from - 1e-9)
        .saturating_sub(1);
    let b = track.partition_point(|p| p.t_s <= to + 1e-9);
    track[a..b.max(a)]
        .windows(2)
        .map(|w| (w[1].x - w[0].x).hypot(w[1].y - w[0].y))
        .sum()
}

/// Mean dBm per anchor over the reports in `[from, to]`, and how many reports there were.
fn mean_rssi(samples: &[RssiSample], from: f64, to: f64) -> (BTreeMap<String, f64>, usize) {
    let mut sums: BTreeMap<String, (f64, usize)> = BTreeMap::new();
    let mut n = 0;
    for s in samples.iter().filter(|s| s.t_s >= from && s.t_s <= to) {
        n += 1;
        for (id, v) in &s.rssi {
            let e = sums.entry(id.clone()).or_default();
            e.0 += v;
            e.1 += 1;
        }
    }
    (
        sums.into_iter()
            .map(|(id, (sum, k))| (id, sum / k as f64))
            .collect(),
        n,
    )
}

fn point(p: (f64, f64)) -> serde_json::Value {
    json!([p.0, p.1])
}

/// Replays one scenario through `stages`.
pub fn replay(
    input: &ReplayInput,
    params: &ReplayParams,
    stages: &mut dyn Stages,
) -> Result<Replay, StageError> {
    let stream = input.stream;
    let truth = input.truth;
    let mut log = Log {
        scenario: input.name,
        events: Vec::new(),
    };
    log.push(
        0.0,
        "imu",
        "stream_start",
        0.0,
        json!({
            "windows": stream.windows.len(),
            "packet_s": stream.packet_s,
            "duration_s": stream.end_s,
        }),
    );
    let mut debouncer = Debouncer::new(params.debounce);
    let mut scores = Vec::with_capacity(stream.windows.len());
    let mut triggers: Vec<TriggerOutcome> = Vec::new();
    let mut frames_out = Vec::new();
    let mut trips = Vec::new();
    let mut ignored = 0;
    let mut positives = 0;
    let mut robot_free_at = f64::NEG_INFINITY;
    let mut packet_latency = Vec::new();
    let tick = 1.0 / params.vision_fps;

    let mut next = 0;
    while next < stream.windows.len() {
        // One packet: every window that its arrival completes.
        let arrival = stream.windows[next].available_s;
        let end = stream.windows[next..]
            .iter()
            .position(|w| w.available_s != arrival)
            .map_or(stream.windows.len(), |k| next + k);
        let t0 = Instant::now();
        let probs =
            stages.classify(&stream.values[next * stream.window_len..end * stream.window_len])?;
        let classify_ms = ms(t0);
        packet_latency.push(classify_ms);
        if probs.len() != end - next {
            return Err(StageError {
                stage: "detector",
                message: format!("{} probabilities for {} windows", probs.len(), end - next),
            });
        }
        let mut fired = None;
        for (w, &p) in stream.windows[next..end].iter().zip(&probs) {
            scores.push(WindowScore {
                end_s: w.end_s,
                fall_probability: p,
            });
            if p >= params.debounce.threshold {
                positives += 1;
            }
            if debouncer.push(arrival, p) && fired.is_none() {
                fired = Some((w.index, p));
            }
        }
        next = end;
        let Some((window, probability)) = fired else {
            continue;
        };

        let t = arrival;
        let index = triggers.len() + ignored;
        log.push(
            t,
            "detector",
            "trigger",
            classify_ms,
            json!({"trigger": index, "window": window, "fall_probability": probability}),
        );
        if t < robot_free_at {
            ignored += 1;
            log.push(
                t,
                "robot",
                "busy",
                0.0,
                json!({"trigger": index, "free_at_s": robot_free_at}),
            );
            continue;
        }
        let matches_fall = truth.fall
            && truth
                .fall_time_s
                .is_some_and(|f| t >= f - params.match_before_s && t <= f + params.match_after_s);
        let located_at = t + params.rssi_window_s;
        let (rssi, reports) = mean_rssi(input.rssi, t, located_at);
        let mut outcome = TriggerOutcome {
            time_s: t,
            window,
            matches_fall,
            rssi_samples: reports,
            estimated_position: None,
            localization_error_m: None,
            navigation: None,
            verdicts: Vec::new(),
            decision: Decision::Dropped {
                reason: String::new(),
            },
            alert_s: None,
        };
        let decided_at;
        if rssi.is_empty() {
            log.push(
                located_at,
                "localizer",
                "no_rssi",
                0.0,
                json!({"trigger": index, "reports": reports}),
            );
            outcome.decision = Decision::unconfirmed(
                &params.decision,
                "no RSSI reported after the trigger".to_string(),
            );
            decided_at = located_at;
        } else {
            let t0 = Instant::now();
            let estimate = stages.locate(&rssi)?;
            let locate_ms = ms(t0);
            outcome.estimated_position = Some(estimate);
            outcome.localization_error_m = truth
                .position
                .map(|(x, y)| ((estimate.0 - x).powi(2) + (estimate.1 - y).powi(2)).sqrt());
            log.push(
                located_at,
                "localizer",
                "position",
                locate_ms,
                json!({
                    "trigger": index,
                    "reports": reports,
                    "mean_rssi_dbm": rssi,
                    "estimate": point(estimate),
                    "error_m": outcome.localization_error_m,
                }),
            );
            let start = match input.track.and_then(|track| pose_at(track, located_at)) {
                Some(p) => (p.x, p.y),
                None => input.robot.start,
            };
            let t0 = Instant::now();
            let planned = stages.plan(start, estimate);
            let plan_ms = ms(t0);
            let (navigation, plan) = match (planned, input.track) {
                (planned, Some(track)) => {
                    let goal = planned.as_ref().map_or(estimate, |p| p.goal);
                    let navigation =
                        match recorded_arrival(track, located_at, goal, input.robot.timeout_s) {
                            Some(arrived) => NavigationOutcome::Reached {
                                path_m: recorded_distance(track, located_at, arrived),
                                travel_s: arrived - located_at,
                            },
                            // The planner's reason when it found no path: the recording
                            // then shows the robot staying, as a simulated one would.
                            None => NavigationOutcome::Failed {
                                reason: match &planned {
                                    Err(e) => e.to_string(),
                                    Ok(_) => format!(
                                        "the recorded robot did not stop within \
                                         {ARRIVAL_TOLERANCE_M} m of ({:.2}, {:.2}) within {} s",
                                        goal.0, goal.1, input.robot.timeout_s
                                    ),
                                },
                            },
                        };
                    (navigation, planned.ok())
                }
                (Ok(plan), None) => {
                    let travel_s = plan.length_m / input.robot.speed_m_s;
                    if travel_s > input.robot.timeout_s {
                        let reason = format!(
                            "time-out: the {:.1} m path takes {travel_s:.1} s, more than {} s",
                            plan.length_m, input.robot.timeout_s
                        );
                        (NavigationOutcome::Failed { reason }, Some(plan))
                    } else {
                        (
                            NavigationOutcome::Reached {
                                path_m: plan.length_m,
                                travel_s,
                            },
                            Some(plan),
                        )
                    }
                }
                (Err(e), None) => (
                    NavigationOutcome::Failed {
                        reason: e.to_string(),
                    },
                    None,
                ),
            };
            log.push(
                located_at,
                "navigation",
                match navigation {
                    NavigationOutcome::Reached { .. } => "dispatched",
                    NavigationOutcome::Failed { .. } => "failed",
                },
                plan_ms,
                json!({
                    "trigger": index,
                    "start": point(start),
                    "goal": plan.as_ref().map(|p| point(p.goal)),
                    "goal_snap_m": plan.as_ref().map(|p| p.goal_snap_m),
                    "navigation": &navigation,
                }),
            );
            trips.push(Trip {
                trigger: index,
                start,
                estimate,
                plan,
            });
            match navigation {
                NavigationOutcome::Failed { .. } => {
                    outcome.decision = decide(&params.decision, &navigation, &[]);
                    decided_at = located_at;
                    robot_free_at = located_at;
                }
                NavigationOutcome::Reached { travel_s, .. } => {
                    let arrive = located_at + travel_s;
                    log.push(
                        arrive,
                        "navigation",
                        "arrived",
                        0.0,
                        json!({"trigger": index}),
                    );
                    let plan_frames = schedule(
                        input.camera,
                        located_at,
                        arrive,
                        params.vision_fps,
                        params.arrival_watch_s,
                    );
                    let mut last = arrive;
                    let mut fallen = 0;
                    for (time_s, view, key) in plan_frames {
                        let t0 = Instant::now();
                        let judgement = stages.judge(&key)?;
                        let judge_ms = ms(t0);
                        log.push(
                            time_s,
                            "vision",
                            "frame",
                            judge_ms,
                            json!({
                                "trigger": index,
                                "view": view,
                                "frame": key,
                                "verdict": judgement.verdict,
                                "detections": judgement.detections.len(),
                            }),
                        );
                        outcome.verdicts.push(judgement.verdict);
                        last = time_s + tick;
                        if judgement.verdict == FrameVerdict::Fallen {
                            fallen += 1;
                        }
                        frames_out.push(JudgedFrame {
                            trigger: index,
                            time_s,
                            view,
                            frame: key,
                            judgement,
                        });
                        if fallen >= params.decision.confirm_frames.max(1) {
                            break;
                        }
                    }
                    if outcome.verdicts.is_empty() {
                        last = arrive + params.arrival_watch_s;
                    }
                    outcome.navigation = Some(navigation.clone());
                    outcome.decision = decide(&params.decision, &navigation, &outcome.verdicts);
                    decided_at = last;
                    // The robot drives back to its station before it can take another trip.
                    robot_free_at = last + travel_s;
                }
            }
            if outcome.navigation.is_none() {
                outcome.navigation = Some(navigation);
            }
        }
        let details = json!({
            "trigger": index,
            "decision": &outcome.decision,
            "matches_fall": matches_fall,
            "emergency_contact": outcome.decision.is_alert().then_some(input.contact).flatten(),
        });
        let name = match &outcome.decision {
            Decision::Alert { .. } => "alert",
            Decision::LabelledFalsePositive => "labelled_false_positive",
            Decision::Dropped { .. } => "dropped",
        };
        log.push(decided_at, "decision", name, 0.0, details);
        if outcome.decision.is_alert() {
            outcome.alert_s = Some(decided_at);
        }
        triggers.push(outcome);
    }
    log.push(
        stream.end_s,
        "imu",
        "stream_end",
        0.0,
        json!({"windows": scores.len(), "positive_windows": positives}),
    );
    // Stage events of a trip come after later packets' triggers in time only when a trip
    // outlasts them; keep the log in scenario-time order (stable, so ties keep their order).
    log.events.sort_by(|a, b| a.time_s.total_cmp(&b.time_s));
    Ok(Replay {
        outcome: ScenarioOutcome {
            scenario: input.name.to_string(),
            duration_s: stream.end_s,
            truth,
            windows: scores.len(),
            positive_windows: positives,
            triggers,
            ignored_triggers: ignored,
        },
        events: log.events,
        scores,
        frames: frames_out,
        trips,
        packet_latency_ms: packet_latency,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::pipeline::stream::StreamWindow;
    use crate::reliability::Policy;

    /// Windows whose single value is their fall probability; a straight-line planner that
    /// fails beyond x = 100; frames named by their verdict.
    struct Fake;

    impl Stages for Fake {
        fn classify(&mut self, windows: &[f32]) -> Result<Vec<f64>, StageError> {
            Ok(windows.iter().map(|&v| v as f64).collect())
        }
        fn locate(&mut self, rssi: &BTreeMap<String, f64>) -> Result<(f64, f64), StageError> {
            Ok((-rssi["1"] / 10.0, 0.0))
        }
        fn plan(&mut self, start: (f64, f64), goal: (f64, f64)) -> Result<Plan, PlanError> {
            if goal.0 > 100.0 {
                return Err(PlanError::Unreachable {
                    x: goal.0,
                    y: goal.1,
                });
            }
            Ok(Plan {
                cells: vec![],
                waypoints: vec![start, goal],
                length_m: (goal.0 - start.0).abs(),
                goal,
                goal_snap_m: 0.0,
            })
        }
        fn judge(&mut self, frame: &str) -> Result<Judgement, StageError> {
            let verdict = match frame {
                "fallen" => FrameVerdict::Fallen,
                "standing" => FrameVerdict::NotFallen,
                "empty" => FrameVerdict::NoPerson,
                other => {
                    return Err(StageError {
                        stage: "vision",
                        message: format!("unknown frame {other}"),
                    });
                }
            };
            Ok(Judgement {
                verdict,
                detections: vec![],
            })
        }
    }

    fn stream(probs: &[f32]) -> PreparedStream {
        PreparedStream {
            windows: probs
                .iter()
                .enumerate()
                .map(|(i, _)| StreamWindow {
                    index: i,
                    start_row: i,
                    end_s: i as f64 * 0.5 + 0.25,
                    available_s: (i + 1) as f64 * 0.5,
                })
                .collect(),
            values: probs.to_vec(),
            window_len: 1,
            end_s: probs.len() as f64 * 0.5,
            packet_s: 0.5,
        }
    }

    fn rssi(t: f64, dbm: f64) -> RssiSample {
        RssiSample {
            t_s: t,
            rssi: [("1".to_string(), dbm)].into_iter().collect(),
        }
    }

    fn params(k: usize, n: usize) -> ReplayParams {
        ReplayParams {
            debounce: DebounceConfig {
                k,
                n,
                refractory_s: 30.0,
                threshold: 0.5,
            },
            ..Default::default()
        }
    }

    fn fall_truth(at: f64) -> Truth {
        Truth {
            fall: true,
            fall_time_s: Some(at),
            position: Some((5.0, 0.0)),
        }
    }

    #[test]
    fn a_confirmed_fall_alerts_on_the_scenario_clock() {
        let mut probs = vec![0.1f32; 40];
        probs[20] = 0.9;
        probs[21] = 0.95;
        let s = stream(&probs);
        let samples = [rssi(11.0, -50.0), rssi(12.0, -60.0), rssi(30.0, -10.0)];
        let camera = Camera::Viewpoints {
            approach: vec!["empty".into(); 5],
            arrival: vec!["fallen".into(); 5],
        };
        let contact = Contact {
            name: "A".into(),
            phone: "1".into(),
            relation: None,
        };
        let input = ReplayInput {
            name: "fall",
            stream: &s,
            rssi: &samples,
            robot: Robot {
                start: (0.0, 0.0),
                speed_m_s: 0.5,
                timeout_s: 60.0,
            },
            track: None,
            camera: &camera,
            truth: fall_truth(10.0),
            contact: Some(&contact),
        };
        let r = replay(&input, &params(2, 3), &mut Fake).unwrap();
        let o = &r.outcome;
        assert_eq!(o.triggers.len(), 1);
        let t = &o.triggers[0];
        // Windows 20 and 21 arrive at 10.5 and 11.0 s; 2 of 3 positive fires at 11.0 s.
        assert_eq!(t.time_s, 11.0);
        assert!(t.matches_fall);
        // RSSI in [11, 13]: mean −55 dBm → x = 5.5; error 0.5 m.
        assert_eq!(t.rssi_samples, 2);
        assert_eq!(t.estimated_position, Some((5.5, 0.0)));
        assert!((t.localization_error_m.unwrap() - 0.5).abs() < 1e-12);
        // 5.5 m at 0.5 m/s: 11 s; departs 13 s, arrives 24 s; approach frames at 21.5…23.5;
        // two fallen frames at 24 and 24.5 confirm, answered by 25 s.
        assert_eq!(
            t.navigation,
            Some(NavigationOutcome::Reached {
                path_m: 5.5,
                travel_s: 11.0
            })
        );
        assert_eq!(r.frames.len(), 7);
        assert_eq!(r.frames[0].time_s, 21.5);
        assert!(t.decision.is_confirmed_alert());
        assert_eq!(t.alert_s, Some(25.0));
        let alert = r.events.iter().find(|e| e.event == "alert").unwrap();
        assert_eq!(alert.details["emergency_contact"]["name"], "A");
        assert!(r.events.windows(2).all(|e| e[0].time_s <= e[1].time_s));
        assert_eq!(r.scores.len(), 40);
        assert_eq!(o.positive_windows, 2);
    }

    /// A robot that waits at (0, 0), leaves at 14 s, drives to (5.5, 0) at 0.5 m/s and stops
    /// there at 25 s, sampled at 10 Hz.
    fn recorded_trip() -> Vec<TrackPose> {
        (0..=400)
            .map(|k| {
                let t = k as f64 / 10.0;
                let x = ((t - 14.0) * 0.5).clamp(0.0, 5.5);
                TrackPose {
                    t_s: t,
                    x,
                    y: 0.0,
                    yaw: 0.0,
                }
            })
            .collect()
    }

    #[test]
    fn a_recorded_robot_arrives_when_it_stops_at_the_goal_and_judges_what_it_saw_there() {
        let mut probs = vec![0.1f32; 40];
        probs[20] = 0.9;
        probs[21] = 0.95;
        let s = stream(&probs);
        let samples = [rssi(11.0, -50.0), rssi(12.0, -60.0)];
        // Frames at 2 per second from 20 s: standing before the robot is there, then fallen.
        // Frames 0.1 s apart after arrival are taken at most one per vision tick.
        let mut frames: Vec<(f64, String)> = (0..10)
            .map(|k| (20.0 + k as f64 * 0.5, "standing".to_string()))
            .collect();
        frames.extend([
            (25.0, "fallen".into()),
            (25.1, "empty".into()),
            (25.5, "fallen".into()),
        ]);
        let camera = Camera::Recorded(frames);
        let track = recorded_trip();
        let input = ReplayInput {
            name: "recorded",
            stream: &s,
            rssi: &samples,
            robot: Robot {
                start: (9.0, 9.0),
                speed_m_s: 0.5,
                timeout_s: 60.0,
            },
            track: Some(&track),
            camera: &camera,
            truth: fall_truth(10.0),
            contact: None,
        };
        let r = replay(&input, &params(2, 3), &mut Fake).unwrap();
        let t = &r.outcome.triggers[0];
        // Departs at 13 s from where the recording has it (not the station given), reaches
        // 5.5 m at 25 s, and has stopped there.
        assert_eq!(r.trips[0].start, (0.0, 0.0));
        let Some(NavigationOutcome::Reached { path_m, travel_s }) = t.navigation.clone() else {
            panic!("{:?}", t.navigation)
        };
        assert!((travel_s - 12.0).abs() < 1e-9, "{travel_s}");
        assert!((path_m - 5.5).abs() < 1e-9, "{path_m}");
        // Judged: 25.0 fallen, 25.5 fallen (25.1 is inside the first tick): confirmed at 26 s.
        let judged: Vec<(f64, &str)> = r
            .frames
            .iter()
            .map(|f| (f.time_s, f.frame.as_str()))
            .collect();
        assert_eq!(judged, [(25.0, "fallen"), (25.5, "fallen")]);
        assert!(t.decision.is_confirmed_alert());
        assert_eq!(t.alert_s, Some(26.0));

        // A robot that never gets there fails navigation, saying so.
        let idle: Vec<TrackPose> = track.iter().map(|p| TrackPose { x: 0.0, ..*p }).collect();
        let input = ReplayInput {
            track: Some(&idle),
            ..input
        };
        let r = replay(&input, &params(2, 3), &mut Fake).unwrap();
        let Some(NavigationOutcome::Failed { reason }) = &r.outcome.triggers[0].navigation else {
            panic!()
        };
        assert!(
            reason.contains("did not stop within 0.25 m of (5.50, 0.00)"),
            "{reason}"
        );
        assert!(r.frames.is_empty());
    }

    #[test]
    fn arrival_needs_the_robot_near_the_goal_and_stopped() {
        let track = recorded_trip();
        // Within 0.25 m from 24.5 s, but still moving until 25 s.
        assert_eq!(recorded_arrival(&track, 13.0, (5.5, 0.0), 60.0), Some(25.0));
        // Passing by a goal on the way is not arriving.
        assert_eq!(recorded_arrival(&track, 13.0, (2.0, 0.0), 60.0), None);
        // Too late for the time-out.
        assert_eq!(recorded_arrival(&track, 13.0, (5.5, 0.0), 5.0), None);
        assert_eq!(pose_at(&track, 20.05).unwrap().t_s, 20.0);
    }

    #[test]
    fn a_sit_down_seen_standing_is_a_labelled_false_positive() {
        let mut probs = vec![0.1f32; 20];
        probs[5] = 0.9;
        let s = stream(&probs);
        let samples = [rssi(3.0, -20.0)];
        let camera = Camera::Timed(vec![(0.0, "empty".into()), (5.0, "standing".into())]);
        let input = ReplayInput {
            name: "sit",
            stream: &s,
            rssi: &samples,
            robot: Robot {
                start: (0.0, 0.0),
                speed_m_s: 1.0,
                timeout_s: 60.0,
            },
            track: None,
            camera: &camera,
            truth: Truth {
                fall: false,
                fall_time_s: None,
                position: Some((2.0, 0.0)),
            },
            contact: None,
        };
        let r = replay(&input, &params(1, 1), &mut Fake).unwrap();
        let t = &r.outcome.triggers[0];
        assert!(!t.matches_fall);
        assert_eq!(t.decision, Decision::LabelledFalsePositive);
        // Timed frames: the newest unseen frame at each 0.5 s tick from departure (5 s).
        let judged: Vec<&str> = r.frames.iter().map(|f| f.frame.as_str()).collect();
        assert_eq!(judged, ["standing"]);
    }

    #[test]
    fn unreachable_goals_follow_the_policy() {
        let mut probs = vec![0.1f32; 20];
        probs[4] = 0.9;
        let s = stream(&probs);
        let samples = [rssi(2.5, -2000.0)];
        let camera = Camera::Viewpoints {
            approach: vec![],
            arrival: vec!["fallen".into()],
        };
        let mut input = ReplayInput {
            name: "far",
            stream: &s,
            rssi: &samples,
            robot: Robot {
                start: (0.0, 0.0),
                speed_m_s: 1.0,
                timeout_s: 60.0,
            },
            track: None,
            camera: &camera,
            truth: fall_truth(2.0),
            contact: None,
        };
        let mut p = params(1, 1);
        let strict = replay(&input, &p, &mut Fake).unwrap();
        let t = &strict.outcome.triggers[0];
        assert!(matches!(
            t.navigation,
            Some(NavigationOutcome::Failed { .. })
        ));
        assert!(matches!(t.decision, Decision::Dropped { .. }));
        assert!(strict.frames.is_empty());
        p.decision.policy = Policy::parse("escalate").unwrap();
        let esc = replay(&input, &p, &mut Fake).unwrap();
        let t = &esc.outcome.triggers[0];
        assert!(t.decision.is_alert() && !t.decision.is_confirmed_alert());
        assert_eq!(t.alert_s, Some(4.5));
        // A reachable goal beyond the robot's time-out is a navigation failure too.
        let near = [rssi(2.5, -500.0)];
        input.rssi = &near;
        input.robot.timeout_s = 10.0;
        let r = replay(&input, &params(1, 1), &mut Fake).unwrap();
        match &r.outcome.triggers[0].navigation {
            Some(NavigationOutcome::Failed { reason }) => assert!(reason.contains("time-out")),
            other => panic!("{other:?}"),
        }
    }

    #[test]
    fn triggers_during_a_trip_are_ignored_and_stage_errors_stop_the_replay() {
        let probs = vec![0.9f32; 160];
        let s = stream(&probs);
        let samples: Vec<_> = (0..160).map(|i| rssi(i as f64 * 0.5, -100.0)).collect();
        let camera = Camera::Viewpoints {
            approach: vec![],
            arrival: vec!["empty".into(); 30],
        };
        let input = ReplayInput {
            name: "busy",
            stream: &s,
            rssi: &samples,
            robot: Robot {
                start: (0.0, 0.0),
                speed_m_s: 0.5,
                timeout_s: 60.0,
            },
            track: None,
            camera: &camera,
            truth: Truth {
                fall: false,
                fall_time_s: None,
                position: None,
            },
            contact: None,
        };
        let mut p = params(1, 1);
        p.debounce.refractory_s = 1.0;
        let r = replay(&input, &p, &mut Fake).unwrap();
        // First trigger at 0.5 s: 10 m → 20 s out, 10 s watching (21 frames), 20 s back.
        assert_eq!(r.outcome.triggers[0].time_s, 0.5);
        assert!(r.outcome.ignored_triggers > 0);
        assert!(r.outcome.triggers[1].time_s >= 0.5 + 2.0 + 20.0 + 10.5 + 20.0);
        let bad = Camera::Viewpoints {
            approach: vec![],
            arrival: vec!["corrupt".into()],
        };
        let input = ReplayInput {
            track: None,
            camera: &bad,
            ..input
        };
        let e = replay(&input, &p, &mut Fake).unwrap_err();
        assert!(e.to_string().contains("unknown frame corrupt"));
    }
}
