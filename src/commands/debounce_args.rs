//! The debouncer's flags, shared by pipeline-run (live triggers) and fl-sim (its streaming
//! evaluation), so both mean the same by a trigger.

use anyhow::{Result, bail};
use serde::Serialize;

use crate::pipeline::DebounceConfig;

#[derive(Debug, Clone, clap::Args, Serialize)]
pub struct DebounceArgs {
    /// Positive windows among the last --n that fire a trigger.
    #[arg(long, default_value_t = 2, value_name = "K")]
    pub k: usize,

    /// Windows the debouncer looks back over.
    #[arg(long, default_value_t = 3, value_name = "N")]
    pub n: usize,

    /// A window is positive when its fall probability is at least this.
    #[arg(long, default_value_t = 0.5, value_name = "P")]
    pub threshold: f64,

    /// After a trigger, no other trigger for this long.
    #[arg(long, default_value_t = 30.0, value_name = "S")]
    pub refractory_s: f64,
}

impl DebounceArgs {
    /// The debouncer these flags ask for, checked.
    pub fn config(&self) -> Result<DebounceConfig> {
        if self.k == 0 || self.n == 0 || self.k > self.n {
            bail!("--k {} and --n {} must satisfy 1 ≤ k ≤ n", self.k, self.n);
        }
        if !(self.refractory_s >= 0.0 && self.refractory_s.is_finite()) {
            bail!(
                "--refractory-s {} must be a non-negative number",
                self.refractory_s
            );
        }
        if !(0.0..=1.0).contains(&self.threshold) {
            bail!(
                "--threshold {} must be a probability in [0, 1]",
                self.threshold
            );
        }
        Ok(DebounceConfig {
            k: self.k,
            n: self.n,
            refractory_s: self.refractory_s,
            threshold: self.threshold,
        })
    }
}
