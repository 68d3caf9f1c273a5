//! One scenario through the real models (the paper's Online steps 1–8), and the files it
//! leaves: the classified windows, a map figure per trip, each judged frame with its boxes,
//! the stage events and the refuted triggers labelled for retraining.

use std::path::PathBuf;

use super::report::{labelled_false_positive, windows_csv};
use super::scenario::Scenario;
use super::stages::{ModelStages, Models};
use super::{Decision, Replay, ReplayInput, ReplayParams, StageError, prepare, replay};
use crate::imu::{Preprocessing, SignalError};
use crate::map::planner::PlannerConfig;
use crate::plot::trip::{TripFigure, TripPlotError, annotate_frame, render_trip};

#[derive(Debug, thiserror::Error)]
pub enum SessionError {
    #[error("scenario {scenario}: cannot prepare the IMU stream")]
    Prepare {
        scenario: String,
        #[source]
        source: SignalError,
    },
    #[error(
        "{}: the IMU stream ({duration_s:.2} s) is shorter than one detector window",
        file.display()
    )]
    TooShort { file: PathBuf, duration_s: f64 },
    #[error("scenario {scenario} ({})", dir.display())]
    Stage {
        scenario: String,
        dir: PathBuf,
        #[source]
        source: StageError,
    },
    #[error(transparent)]
    Plot(#[from] TripPlotError),
    #[error(transparent)]
    Json(#[from] serde_json::Error),
    #[error(transparent)]
    Csv(#[from] csv::Error),
}

/// How every scenario of a run is replayed.
#[derive(Debug, Clone, Copy)]
pub struct Session<'a> {
    pub params: &'a ReplayParams,
    pub planner: &'a PlannerConfig,
    /// The detector's chain, applied to the stream.
    pub preprocessing: &'a Preprocessing,
}

/// What one scenario's replay produced.
pub struct ScenarioRun {
    pub replay: Replay,
    /// Files under `OUT/`, by relative path: `NAME/windows.csv`, `NAME/trip-K.png`,
    /// `NAME/frames/K-NN-VIEW.png`.
    pub files: Vec<(String, Vec<u8>)>,
    /// Lines of `events.jsonl`.
    pub events: String,
    /// Lines of `labelled_false_positives.jsonl`.
    pub labelled_false_positives: String,
}

/// Replays `sc` through `models` and renders its files.
pub fn replay_scenario(
    sc: &Scenario,
    models: &mut Models,
    session: &Session,
) -> Result<ScenarioRun, SessionError> {
    let stream = prepare(&sc.stream, session.preprocessing, sc.packet_s).map_err(|source| {
        SessionError::Prepare {
            scenario: sc.name.clone(),
            source,
        }
    })?;
    if stream.windows.is_empty() {
        return Err(SessionError::TooShort {
            file: sc.file.clone(),
            duration_s: sc.stream.duration_s(),
        });
    }
    let stage_err = |source| SessionError::Stage {
        scenario: sc.name.clone(),
        dir: sc.dir.clone(),
        source,
    };
    let mut stages = ModelStages::new(models, &sc.grid, session.planner, &sc.images);
    let input = ReplayInput {
        name: &sc.name,
        stream: &stream,
        rssi: &sc.rssi,
        robot: sc.robot,
        track: sc.track.as_deref(),
        camera: &sc.camera,
        truth: sc.truth,
        contact: sc.contact.as_ref(),
    };
    let r = replay(&input, session.params, &mut stages).map_err(stage_err)?;

    let mut files = vec![(
        format!("{}/windows.csv", sc.name),
        windows_csv(&r, &stream)?,
    )];
    for trip in &r.trips {
        let title = format!(
            "{}: trip {} ({})",
            sc.name,
            trip.trigger,
            if trip.plan.is_some() {
                "planned"
            } else {
                "no path"
            }
        );
        let png = render_trip(&TripFigure {
            grid: &sc.grid,
            title: &title,
            start: trip.start,
            estimate: Some(trip.estimate),
            truth: sc.truth.position,
            path: trip.plan.as_ref().map_or(&[], |p| p.waypoints.as_slice()),
        })?;
        files.push((format!("{}/trip-{}.png", sc.name, trip.trigger), png));
    }
    for (k, f) in r.frames.iter().enumerate() {
        let img = stages.image(&f.frame).map_err(stage_err)?;
        let caption = format!(
            "{} t={:.1} s {} → {:?}",
            sc.name, f.time_s, f.view, f.judgement.verdict
        );
        let rule = stages.rule();
        let fallen = |d: &crate::vision::Detection| rule.is_fallen_box(f, d);
        let png = annotate_frame(&img, &f.judgement.detections, &fallen, &caption)?;
        files.push((
            format!("{}/frames/{}-{:02}-{}.png", sc.name, f.trigger, k, f.view),
            png,
        ));
    }
    // Triggers the robot refuted, with the windows that fired them, labelled ADL: data for
    // retraining the detector (the paper's Online step 8).
    let mut labelled = String::new();
    for t in r
        .outcome
        .triggers
        .iter()
        .filter(|t| matches!(t.decision, Decision::LabelledFalsePositive))
    {
        let record = labelled_false_positive(
            &sc.name,
            t,
            &stream,
            session.params.debounce.n,
            session.preprocessing.window,
        );
        labelled.push_str(&serde_json::to_string(&record)?);
        labelled.push('\n');
    }
    let mut events = String::new();
    for e in &r.events {
        events.push_str(&serde_json::to_string(e)?);
        events.push('\n');
    }
    Ok(ScenarioRun {
        replay: r,
        files,
        events,
        labelled_false_positives: labelled,
    })
}
