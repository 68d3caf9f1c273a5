//! The online phase (the paper's Methodology "Online" section and End-to-End Evaluation),
//! replayed from recorded inputs: IMU windows → debounced trigger → RSSI localization →
//! navigation → vision confirmation → decision.
//!
//! The stages are traits so that the replay logic, the policies and the scoring are tested on
//! their own; `commands::pipeline_run` plugs in the real models.

mod debounce;
mod replay;
mod score;

pub use debounce::{DebounceConfig, Debouncer};
pub use replay::{
    Decision, Event, FrameVerdict, NavigationOutcome, ReplayConfig, ScenarioOutcome, Truth,
    WindowScore, decide,
};
pub use score::{StageCounts, Summary, summarise};
