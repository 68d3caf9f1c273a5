//! The online phase (the paper's Methodology "Online" section and End-to-End Evaluation),
//! replayed from recorded inputs: IMU packets → windows → debounced trigger → RSSI
//! localization → navigation → vision confirmation → decision.
//!
//! The models are behind the [`Stages`] trait so that the replay logic, the policies and the
//! scoring are tested on their own; `commands::pipeline_run` plugs in the real models.

mod debounce;
mod engine;
mod replay;
pub mod scenario;
mod score;
pub mod stream;

pub use debounce::{DebounceConfig, Debouncer};
pub use engine::{
    Camera, JudgedFrame, Judgement, Replay, ReplayInput, ReplayParams, Robot, StageError, Stages,
    Trip, replay,
};
pub use replay::{
    Decision, Event, FrameVerdict, NavigationOutcome, ReplayConfig, ScenarioOutcome,
    TriggerOutcome, Truth, WindowScore, decide,
};
pub use scenario::{ScenarioError, ScenarioSpec};
pub use score::{StageCounts, Summary, summarise};
pub use stream::{PreparedStream, StreamWindow, prepare};
