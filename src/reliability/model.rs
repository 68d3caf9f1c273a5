//! The serial chain, its policies, and Monte Carlo propagation of stage uncertainty.

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Beta, Distribution};
use serde::Serialize;

use super::spec::{ReliabilityError, ReliabilitySpec};
use super::stats::{Interval, Z_95, percentile, wilson_interval};

#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum StageRole {
    Detector,
    Navigation,
    Confirmer,
}

impl StageRole {
    pub fn parse(text: &str) -> Option<Self> {
        match text.trim().to_ascii_lowercase().as_str() {
            "detector" | "imu" | "detect" => Some(Self::Detector),
            "navigation" | "nav" | "navigate" => Some(Self::Navigation),
            "confirmer" | "vision" | "confirm" => Some(Self::Confirmer),
            _ => None,
        }
    }

    pub fn as_str(self) -> &'static str {
        match self {
            Self::Detector => "detector",
            Self::Navigation => "navigation",
            Self::Confirmer => "confirmer",
        }
    }
}

/// A probability, known either as a point value or from counts (`successes` of `successes +
/// failures`), in which case its uncertainty is the Beta(1 + successes, 1 + failures) posterior
/// under a uniform prior.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Rate {
    pub value: f64,
    pub successes: Option<u64>,
    pub failures: Option<u64>,
}

impl Rate {
    pub fn point(value: f64) -> Self {
        Self {
            value,
            successes: None,
            failures: None,
        }
    }

    pub fn from_counts(successes: u64, failures: u64) -> Self {
        Self {
            value: successes as f64 / (successes + failures) as f64,
            successes: Some(successes),
            failures: Some(failures),
        }
    }

    /// The probability of the opposite outcome, with the counts swapped.
    pub fn complement(&self) -> Self {
        Self {
            value: 1.0 - self.value,
            successes: self.failures,
            failures: self.successes,
        }
    }

    fn counts(&self) -> Option<(u64, u64)> {
        self.successes.zip(self.failures)
    }

    fn wilson(&self) -> Option<Interval> {
        self.counts()
            .and_then(|(s, f)| wilson_interval(s, s + f, Z_95))
    }

    fn posterior(&self) -> Option<Beta<f64>> {
        self.counts()
            .and_then(|(s, f)| Beta::new(1.0 + s as f64, 1.0 + f as f64).ok())
    }
}

/// One stage of the chain: the probability that a trigger passes it when the person really
/// fell (sensitivity, or navigation success), and when they did not (1 − specificity, or
/// navigation success again: the robot drives whether or not the person fell).
#[derive(Debug, Clone, Serialize)]
pub struct StageParams {
    pub name: String,
    pub role: StageRole,
    pub pass_on_fall: Rate,
    pub pass_on_non_fall: Rate,
    /// True when only an accuracy was given and it stands in for specificity.
    pub assumed_specificity: bool,
}

/// The daily load of non-fall events.
#[derive(Debug, Clone, Serialize)]
pub enum Load {
    /// Detector firings on non-falls per day.
    Triggers(f64),
    /// Windows classified per day, each a false positive with `fp_rate` (default: 1 − the
    /// detector's specificity).
    Windows { per_day: f64, fp_rate: Option<f64> },
}

/// What happens to a trigger that a stage does not pass.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
pub struct Policy {
    /// A navigation failure or time-out raises an "unconfirmed fall" alert instead of dropping.
    pub escalate: bool,
    /// Navigation attempts; a stage succeeding with p then succeeds with 1 − (1 − p)^retries.
    pub retries: u32,
}

impl Policy {
    pub const STRICT: Self = Self {
        escalate: false,
        retries: 1,
    };

    /// Parses `strict`, `escalate`, `retries=K` or a `+`-joined mix such as `escalate+retries=2`.
    pub fn parse(text: &str) -> Result<Self, String> {
        let mut policy = Self::STRICT;
        for part in text.split('+').map(str::trim) {
            if part == "strict" {
                continue;
            } else if part == "escalate" {
                policy.escalate = true;
            } else if let Some(k) = part.strip_prefix("retries=") {
                policy.retries = k
                    .parse::<u32>()
                    .ok()
                    .filter(|k| *k >= 1)
                    .ok_or_else(|| format!("retries must be an integer ≥ 1, got `{k}`"))?;
            } else {
                return Err(format!(
                    "unknown policy `{part}` (expected strict, escalate or retries=K)"
                ));
            }
        }
        Ok(policy)
    }

    pub fn label(&self) -> String {
        match (self.escalate, self.retries) {
            (false, 1) => "strict".to_string(),
            (true, 1) => "escalate".to_string(),
            (false, k) => format!("retries={k}"),
            (true, k) => format!("escalate+retries={k}"),
        }
    }
}

/// The stages of one chain with their probabilities fixed (a point estimate or one draw).
#[derive(Debug, Clone)]
pub struct ChainParams {
    pub roles: Vec<StageRole>,
    pub pass_on_fall: Vec<f64>,
    pub pass_on_non_fall: Vec<f64>,
}

impl ChainParams {
    /// P(alert | the event enters the chain at stage `from`), walking the stages in order.
    fn alert_probability(&self, pass: &[f64], from: usize, policy: Policy) -> f64 {
        let mut p_alert = 1.0;
        for i in (from..self.roles.len()).rev() {
            let (p, escalates) = if self.roles[i] == StageRole::Navigation {
                (
                    1.0 - (1.0 - pass[i]).powi(policy.retries as i32),
                    policy.escalate,
                )
            } else {
                (pass[i], false)
            };
            p_alert = p * p_alert + if escalates { 1.0 - p } else { 0.0 };
        }
        p_alert
    }

    /// Probability that a real fall is reported.
    pub fn recall(&self, policy: Policy) -> f64 {
        self.alert_probability(&self.pass_on_fall, 0, policy)
    }

    /// Probability that a non-fall event (one window, or one activity) reaches a caregiver.
    pub fn false_alert_probability(&self, policy: Policy) -> f64 {
        self.alert_probability(&self.pass_on_non_fall, 0, policy)
    }

    fn first_detector(&self) -> Option<usize> {
        self.roles.iter().position(|r| *r == StageRole::Detector)
    }

    /// False alarms a day under `load`.
    pub fn false_alarms_per_day(&self, load: &Load, policy: Policy) -> f64 {
        let after_detector = self.first_detector().map_or(0, |d| d + 1);
        match load {
            Load::Triggers(t) => {
                t * self.alert_probability(&self.pass_on_non_fall, after_detector, policy)
            }
            Load::Windows {
                per_day,
                fp_rate: Some(q),
            } => {
                per_day * q * self.alert_probability(&self.pass_on_non_fall, after_detector, policy)
            }
            Load::Windows {
                per_day,
                fp_rate: None,
            } => per_day * self.false_alert_probability(policy),
        }
    }

    /// The paper's "combined failure rate": the product of every stage's failure probability
    /// on a real fall, i.e. P(all stages fail at once).
    pub fn all_stages_fail(&self) -> f64 {
        self.pass_on_fall.iter().map(|p| 1.0 - p).product()
    }
}

#[derive(Debug, Clone, Serialize)]
pub struct StageSummary {
    pub name: String,
    pub role: StageRole,
    /// Sensitivity, or navigation success.
    pub pass_on_fall: f64,
    /// 1 − specificity, or navigation success.
    pub pass_on_non_fall: f64,
    pub pass_on_fall_wilson95: Option<Interval>,
    pub pass_on_non_fall_wilson95: Option<Interval>,
    pub assumed_specificity: bool,
}

#[derive(Debug, Clone, Serialize)]
pub struct Spread {
    pub median: f64,
    pub low95: f64,
    pub high95: f64,
}

#[derive(Debug, Clone, Serialize)]
pub struct PolicyResult {
    pub policy: String,
    pub recall: f64,
    pub false_alert_probability: f64,
    pub false_alarms_per_day: Option<f64>,
    pub recall_interval: Option<Spread>,
    pub false_alarms_per_day_interval: Option<Spread>,
}

#[derive(Debug, Clone, Serialize)]
pub struct ReliabilityReport {
    pub stages: Vec<StageSummary>,
    /// The paper's figure: Π (1 − P(pass | fall)), correctly named.
    pub all_stages_fail: f64,
    /// 1 − that, which the paper calls the system's accuracy.
    pub paper_combined_accuracy: f64,
    pub non_fall_triggers_per_day: Option<f64>,
    pub load: Option<Load>,
    pub policies: Vec<PolicyResult>,
    pub monte_carlo_draws: Option<usize>,
    pub seed: u64,
}

fn spread(mut values: Vec<f64>) -> Spread {
    values.sort_by(f64::total_cmp);
    Spread {
        median: percentile(&values, 50.0),
        low95: percentile(&values, 2.5),
        high95: percentile(&values, 97.5),
    }
}

/// Validates the spec and computes the report. Monte Carlo runs only when some stage was given
/// as counts; it draws each counted rate from its Beta posterior, `draws` times, seeded.
pub fn analyse(
    spec: &ReliabilitySpec,
    policies: &[Policy],
    draws: usize,
    seed: u64,
) -> Result<ReliabilityReport, ReliabilityError> {
    if spec.stages.is_empty() {
        return Err(ReliabilityError::NoStages);
    }
    let stages = spec
        .stages
        .iter()
        .enumerate()
        .map(|(i, s)| s.resolve(i))
        .collect::<Result<Vec<_>, _>>()?;
    let load = spec.load.resolve()?;
    let point = ChainParams {
        roles: stages.iter().map(|s| s.role).collect(),
        pass_on_fall: stages.iter().map(|s| s.pass_on_fall.value).collect(),
        pass_on_non_fall: stages.iter().map(|s| s.pass_on_non_fall.value).collect(),
    };
    let uncertain = stages
        .iter()
        .any(|s| s.pass_on_fall.counts().is_some() || s.pass_on_non_fall.counts().is_some());

    let mut samples: Vec<(Vec<f64>, Vec<f64>)> = vec![(Vec::new(), Vec::new()); policies.len()];
    if uncertain && draws > 0 {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let fall_posteriors: Vec<_> = stages.iter().map(|s| s.pass_on_fall.posterior()).collect();
        // Navigation success is one quantity whether or not the person fell: draw it once.
        let non_fall_posteriors: Vec<_> = stages
            .iter()
            .map(|s| {
                if s.role == StageRole::Navigation {
                    None
                } else {
                    s.pass_on_non_fall.posterior()
                }
            })
            .collect();
        let mut chain = point.clone();
        for _ in 0..draws {
            for i in 0..stages.len() {
                if let Some(beta) = &fall_posteriors[i] {
                    chain.pass_on_fall[i] = beta.sample(&mut rng);
                }
                if stages[i].role == StageRole::Navigation {
                    chain.pass_on_non_fall[i] = chain.pass_on_fall[i];
                } else if let Some(beta) = &non_fall_posteriors[i] {
                    chain.pass_on_non_fall[i] = beta.sample(&mut rng);
                }
            }
            for (k, policy) in policies.iter().enumerate() {
                samples[k].0.push(chain.recall(*policy));
                if let Some(load) = &load {
                    samples[k].1.push(chain.false_alarms_per_day(load, *policy));
                }
            }
        }
    }

    let policy_results = policies
        .iter()
        .zip(samples)
        .map(|(policy, (recalls, alarms))| PolicyResult {
            policy: policy.label(),
            recall: point.recall(*policy),
            false_alert_probability: point.false_alert_probability(*policy),
            false_alarms_per_day: load
                .as_ref()
                .map(|l| point.false_alarms_per_day(l, *policy)),
            recall_interval: (!recalls.is_empty()).then(|| spread(recalls)),
            false_alarms_per_day_interval: (!alarms.is_empty()).then(|| spread(alarms)),
        })
        .collect();

    let non_fall_triggers_per_day = load.as_ref().map(|l| match l {
        Load::Triggers(t) => *t,
        Load::Windows {
            per_day,
            fp_rate: Some(q),
        } => per_day * q,
        Load::Windows {
            per_day,
            fp_rate: None,
        } => {
            per_day
                * point
                    .first_detector()
                    .map_or(1.0, |d| point.pass_on_non_fall[d])
        }
    });

    let all_fail = point.all_stages_fail();
    Ok(ReliabilityReport {
        stages: stages
            .iter()
            .map(|s| StageSummary {
                name: s.name.clone(),
                role: s.role,
                pass_on_fall: s.pass_on_fall.value,
                pass_on_non_fall: s.pass_on_non_fall.value,
                pass_on_fall_wilson95: s.pass_on_fall.wilson(),
                pass_on_non_fall_wilson95: if s.role == StageRole::Navigation {
                    None
                } else {
                    s.pass_on_non_fall.wilson()
                },
                assumed_specificity: s.assumed_specificity,
            })
            .collect(),
        all_stages_fail: all_fail,
        paper_combined_accuracy: 1.0 - all_fail,
        non_fall_triggers_per_day,
        load,
        policies: policy_results,
        monte_carlo_draws: (uncertain && draws > 0).then_some(draws),
        seed,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::reliability::paper_spec;

    fn paper(policies: &[Policy]) -> ReliabilityReport {
        analyse(&paper_spec(), policies, 0, 0).unwrap()
    }

    #[test]
    fn paper_inputs_reproduce_the_paper_figure() {
        let r = paper(&[Policy::STRICT]);
        assert!(
            (r.all_stages_fail - 1.486_35e-5).abs() < 1e-9,
            "{}",
            r.all_stages_fail
        );
        assert!((r.paper_combined_accuracy * 100.0 - 99.9985).abs() < 1e-4);
    }

    #[test]
    fn serial_recall_under_each_policy() {
        let escalate = Policy::parse("escalate").unwrap();
        let retries = Policy::parse("retries=2").unwrap();
        let r = paper(&[Policy::STRICT, escalate, retries]);
        let (se_d, p_n, se_c) = (0.9919, 0.95, 0.9633);
        assert!((r.policies[0].recall - se_d * p_n * se_c).abs() < 1e-12);
        assert!((r.policies[0].recall - 0.9077).abs() < 5e-5);
        assert!((r.policies[1].recall - se_d * (p_n * se_c + 1.0 - p_n)).abs() < 1e-12);
        assert!((r.policies[1].recall - 0.957).abs() < 5e-4);
        let p_eff = 1.0 - (1.0 - p_n) * (1.0 - p_n);
        assert!((r.policies[2].recall - se_d * p_eff * se_c).abs() < 1e-12);
    }

    #[test]
    fn false_alarms_per_day_from_window_load() {
        let r = paper(&[Policy::STRICT]);
        // 20 Hz, step 10: 172 800 windows a day, each a false positive with 1 − 0.9919.
        let expected = 172_800.0 * 0.0081 * 0.95 * 0.0367;
        let got = r.policies[0].false_alarms_per_day.unwrap();
        assert!(
            (got - expected).abs() < 1e-9 * expected,
            "{got} vs {expected}"
        );
        assert!((r.non_fall_triggers_per_day.unwrap() - 172_800.0 * 0.0081).abs() < 1e-6);
    }

    #[test]
    fn triggers_load_skips_the_detector_factor() {
        let mut spec = paper_spec();
        spec.load = super::super::LoadSpec {
            triggers_per_day: Some(10.0),
            ..Default::default()
        };
        let r = analyse(&spec, &[Policy::parse("escalate").unwrap()], 0, 0).unwrap();
        let expected = 10.0 * (0.95 * 0.0367 + 0.05);
        assert!((r.policies[0].false_alarms_per_day.unwrap() - expected).abs() < 1e-12);
    }

    #[test]
    fn policy_parsing() {
        assert_eq!(Policy::parse("strict").unwrap(), Policy::STRICT);
        let p = Policy::parse("escalate+retries=3").unwrap();
        assert!(p.escalate && p.retries == 3);
        assert_eq!(p.label(), "escalate+retries=3");
        assert!(Policy::parse("retries=0").is_err());
        assert!(Policy::parse("lenient").is_err());
    }

    #[test]
    fn monte_carlo_is_seeded_and_brackets_the_point_estimate() {
        let spec = ReliabilitySpec {
            stages: vec![
                crate::reliability::StageSpec::parse_flag("detector:tp=95,fn=5,tn=990,fp=10")
                    .unwrap(),
                crate::reliability::StageSpec::parse_flag("navigation:successes=18,trials=20")
                    .unwrap(),
            ],
            load: super::super::LoadSpec {
                triggers_per_day: Some(4.0),
                ..Default::default()
            },
        };
        let a = analyse(&spec, &[Policy::STRICT], 20_000, 7).unwrap();
        let b = analyse(&spec, &[Policy::STRICT], 20_000, 7).unwrap();
        let c = analyse(&spec, &[Policy::STRICT], 20_000, 8).unwrap();
        let ia = a.policies[0].recall_interval.as_ref().unwrap();
        let ib = b.policies[0].recall_interval.as_ref().unwrap();
        let ic = c.policies[0].recall_interval.as_ref().unwrap();
        assert_eq!(ia.median, ib.median);
        assert_ne!(ia.median, ic.median);
        assert!(ia.low95 < a.policies[0].recall && a.policies[0].recall < ia.high95);
    }
}
