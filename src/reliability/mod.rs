//! Reliability of the serial detect → navigate → confirm chain (the paper's "Quantitative
//! Evaluation" in Results / End-to-End Evaluation), done the way a reviewer would.
//!
//! The paper multiplies the stages' failure rates and calls one minus that the system's
//! accuracy. That product is the probability that *every* stage fails at once — the
//! unreliability of a redundant system. The framework is a serial chain: a fall is reported only
//! when the detector fires, the robot gets there and the camera confirms. This module computes
//! both, keeps the paper's figure under its honest name, and adds policies and uncertainty.

mod model;
mod spec;
mod stats;

pub use model::{
    ChainParams, Policy, PolicyResult, ReliabilityReport, StageParams, StageRole, StageSummary,
    analyse,
};
pub use spec::{LoadSpec, ReliabilityError, ReliabilitySpec, SpecSyntax, StageSpec, paper_spec};
pub use stats::{Interval, percentile, wilson_interval};
