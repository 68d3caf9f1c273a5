//! Event debouncing: one fall makes several overlapping windows positive; an alarm should fire
//! once, and a lone positive window should not fire at all.

use serde::{Deserialize, Serialize};

/// Fire when at least `k` of the last `n` windows are positive, then stay silent for
/// `refractory_s` seconds of scenario time.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct DebounceConfig {
    pub k: usize,
    pub n: usize,
    pub refractory_s: f64,
    /// A window is positive when its fall probability is at least this.
    pub threshold: f64,
}

impl Default for DebounceConfig {
    fn default() -> Self {
        Self {
            k: 1,
            n: 1,
            refractory_s: 30.0,
            threshold: 0.5,
        }
    }
}

#[derive(Debug, Clone)]
pub struct Debouncer {
    config: DebounceConfig,
    recent: std::collections::VecDeque<bool>,
    silent_until: f64,
}

impl Debouncer {
    pub fn new(config: DebounceConfig) -> Self {
        Self {
            config,
            recent: std::collections::VecDeque::with_capacity(config.n),
            silent_until: f64::NEG_INFINITY,
        }
    }

    /// Feeds one window (its end time and fall probability); returns true when it triggers.
    pub fn push(&mut self, time_s: f64, fall_probability: f64) -> bool {
        if time_s < self.silent_until {
            return false;
        }
        if self.recent.len() == self.config.n {
            self.recent.pop_front();
        }
        self.recent
            .push_back(fall_probability >= self.config.threshold);
        let positives = self.recent.iter().filter(|p| **p).count();
        if positives >= self.config.k {
            self.recent.clear();
            self.silent_until = time_s + self.config.refractory_s;
            true
        } else {
            false
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn run(config: DebounceConfig, probs: &[f64]) -> Vec<usize> {
        let mut d = Debouncer::new(config);
        probs
            .iter()
            .enumerate()
            .filter(|(i, p)| d.push(*i as f64 * 0.5, **p))
            .map(|(i, _)| i)
            .collect()
    }

    #[test]
    fn k_of_n_needs_enough_positives() {
        let c = DebounceConfig {
            k: 2,
            n: 3,
            refractory_s: 0.0,
            threshold: 0.5,
        };
        assert_eq!(run(c, &[0.9, 0.1, 0.1, 0.9, 0.1, 0.1]), Vec::<usize>::new());
        assert_eq!(run(c, &[0.9, 0.1, 0.9, 0.1]), vec![2]);
    }

    #[test]
    fn refractory_period_suppresses_repeats() {
        let c = DebounceConfig {
            k: 1,
            n: 1,
            refractory_s: 2.0,
            threshold: 0.5,
        };
        // Windows every 0.5 s: triggers at 0 s, silent until 2 s, triggers again at 2 s.
        assert_eq!(run(c, &[0.9; 6]), vec![0, 4]);
    }
}
