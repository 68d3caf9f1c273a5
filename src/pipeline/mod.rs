//! The online phase (the paper's Methodology "Online" section and End-to-End Evaluation),
//! replayed from recorded inputs: IMU packets → windows → debounced trigger → RSSI
//! localization → navigation → vision confirmation → decision.
//!
//! The models are behind the [`Stages`] trait so that the replay logic, the policies and the
//! scoring are tested on their own; [`stages::ModelStages`] plugs in the real models and
//! [`session::replay_scenario`] runs one scenario through them.

mod debounce;
mod engine;
pub mod recording;
mod replay;
pub mod report;
pub mod scenario;
mod score;
pub mod second_stage;
pub mod session;
pub mod stages;
pub mod stream;

pub use debounce::{DebounceConfig, Debouncer};
pub use engine::{
    ARRIVAL_TOLERANCE_M, Camera, JudgedFrame, Judgement, Replay, ReplayInput, ReplayParams, Robot,
    StageError, Stages, TrackPose, Trip, pose_at, recorded_arrival, replay,
};
pub use replay::{
    Decision, Event, FrameVerdict, NavigationOutcome, ReplayConfig, ScenarioOutcome,
    TriggerOutcome, Truth, WindowScore, decide,
};
pub use scenario::{Scenario, ScenarioError, ScenarioSpec, load_scenarios};
pub use score::{StageCounts, Summary, summarise};
pub use stream::{PreparedStream, StreamWindow, prepare};
