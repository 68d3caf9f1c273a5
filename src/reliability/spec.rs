//! What the user tells us about each stage, from flags or a JSON/TOML file, and its validation.

use serde::{Deserialize, Serialize};
use thiserror::Error;

use super::model::{Load, Rate, StageParams, StageRole};

#[derive(Debug, Error)]
pub enum ReliabilityError {
    #[error("{field}: {message}")]
    Field { field: String, message: String },
    #[error("no stages were given (use --paper, --stage or --input)")]
    NoStages,
    #[error("not valid {syntax}: {why}")]
    Syntax { syntax: SpecSyntax, why: String },
}

/// The two syntaxes of a stages file.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SpecSyntax {
    Toml,
    Json,
}

impl std::fmt::Display for SpecSyntax {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            Self::Toml => "TOML",
            Self::Json => "JSON",
        })
    }
}

impl SpecSyntax {
    /// The syntax a file name's extension (`.toml`, `.json`, any case) stands for.
    pub fn from_extension(ext: &str) -> Option<Self> {
        match ext.to_ascii_lowercase().as_str() {
            "toml" => Some(Self::Toml),
            "json" => Some(Self::Json),
            _ => None,
        }
    }
}

fn field_error(field: impl Into<String>, message: impl Into<String>) -> ReliabilityError {
    ReliabilityError::Field {
        field: field.into(),
        message: message.into(),
    }
}

/// The whole input: stages in series, in the order a trigger passes through them, and the load.
#[derive(Debug, Clone, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ReliabilitySpec {
    #[serde(default)]
    pub stages: Vec<StageSpec>,
    #[serde(default)]
    pub load: LoadSpec,
}

/// One stage. Give rates or raw counts (counts also give intervals):
/// - detector / confirmer: `sensitivity` + `specificity`, or `tp`, `fn`, `tn`, `fp`, or
///   `accuracy` alone (the paper's style; then used as both sensitivity and specificity);
/// - navigation: `success`, or `successes` + `trials`.
#[derive(Debug, Clone, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct StageSpec {
    pub name: Option<String>,
    pub role: Option<String>,
    pub sensitivity: Option<f64>,
    pub specificity: Option<f64>,
    pub accuracy: Option<f64>,
    pub success: Option<f64>,
    pub tp: Option<u64>,
    #[serde(rename = "fn")]
    pub fn_: Option<u64>,
    pub tn: Option<u64>,
    pub fp: Option<u64>,
    pub successes: Option<u64>,
    pub trials: Option<u64>,
}

/// How many non-fall events reach the chain per day, to turn probabilities into alarms per day.
/// Give `triggers_per_day` (detector firings on non-falls), or `windows_per_day` (or `rate_hz`
/// and `step`, giving 86 400 · rate / step windows) with an optional per-window false-positive
/// rate `window_fp_rate` (default: 1 − the detector's specificity).
#[derive(Debug, Clone, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LoadSpec {
    pub triggers_per_day: Option<f64>,
    pub windows_per_day: Option<f64>,
    pub window_fp_rate: Option<f64>,
    pub rate_hz: Option<f64>,
    pub step: Option<f64>,
}

impl ReliabilitySpec {
    /// Parses a stages file's text; the error carries the parser's line and column.
    pub fn parse(text: &str, syntax: SpecSyntax) -> Result<Self, ReliabilityError> {
        let syntax_error = |why: String| ReliabilityError::Syntax { syntax, why };
        match syntax {
            SpecSyntax::Toml => toml::from_str(text).map_err(|e| syntax_error(e.to_string())),
            SpecSyntax::Json => serde_json::from_str(text).map_err(|e| syntax_error(e.to_string())),
        }
    }
}

/// The paper's own inputs: 99.19 % fall-detection accuracy (failure 0.0081), 95 % navigation
/// success, vision failure 0.0367, and the detector run on every window of a 20 Hz stream with
/// step 10 (172 800 windows a day). The paper reports accuracies only, so they stand in for
/// both sensitivity and specificity.
pub fn paper_spec() -> ReliabilitySpec {
    ReliabilitySpec {
        stages: vec![
            StageSpec {
                name: Some("detector (SF2D, IMU)".into()),
                role: Some("detector".into()),
                accuracy: Some(1.0 - 0.0081),
                ..Default::default()
            },
            StageSpec {
                name: Some("navigation (Nav2)".into()),
                role: Some("navigation".into()),
                success: Some(0.95),
                ..Default::default()
            },
            StageSpec {
                name: Some("confirmer (vision)".into()),
                role: Some("confirmer".into()),
                accuracy: Some(1.0 - 0.0367),
                ..Default::default()
            },
        ],
        load: LoadSpec {
            rate_hz: Some(20.0),
            step: Some(10.0),
            ..Default::default()
        },
    }
}

impl StageSpec {
    /// Parses a `--stage` flag value: `ROLE[:key=value,key=value…]`, e.g.
    /// `detector:tp=980,fn=20,tn=9900,fp=100` or `navigation:success=0.95`.
    pub fn parse_flag(text: &str) -> Result<Self, ReliabilityError> {
        let (role, rest) = match text.split_once(':') {
            Some((r, rest)) => (r.trim(), rest),
            None => (text.trim(), ""),
        };
        let mut map = serde_json::Map::new();
        map.insert("role".into(), serde_json::Value::String(role.to_string()));
        for pair in rest.split(',').map(str::trim).filter(|p| !p.is_empty()) {
            let (key, value) = pair.split_once('=').ok_or_else(|| {
                field_error(
                    format!("--stage {text}"),
                    format!("`{pair}` is not key=value"),
                )
            })?;
            let key = key.trim();
            let value = value.trim();
            let json = if key == "name" || key == "role" {
                serde_json::Value::String(value.to_string())
            } else if let Ok(n) = value.parse::<u64>() {
                serde_json::Value::from(n)
            } else if let Ok(x) = value.parse::<f64>() {
                serde_json::Value::from(x)
            } else {
                return Err(field_error(
                    format!("--stage {text}: {key}"),
                    format!("`{value}` is not a number"),
                ));
            };
            // serde_json keeps the last of two equal keys: refuse the ambiguity instead.
            if map.insert(key.to_string(), json).is_some() {
                return Err(field_error(format!("--stage {text}: {key}"), "given twice"));
            }
        }
        serde_json::from_value(serde_json::Value::Object(map))
            .map_err(|e| field_error(format!("--stage {text}"), e.to_string()))
    }

    /// Checks the stage and turns it into probabilities (with counts kept for intervals).
    pub(crate) fn resolve(&self, index: usize) -> Result<StageParams, ReliabilityError> {
        let at = |field: &str| format!("stages[{index}].{field}");
        let role_text = self
            .role
            .clone()
            .or_else(|| self.name.clone())
            .ok_or_else(|| {
                field_error(at("role"), "missing (detector, navigation or confirmer)")
            })?;
        let role = StageRole::parse(&role_text).ok_or_else(|| {
            field_error(
                at("role"),
                format!("unknown role `{role_text}` (expected detector, navigation or confirmer)"),
            )
        })?;
        let name = self
            .name
            .clone()
            .unwrap_or_else(|| role.as_str().to_string());
        let prob = |field: &str, v: Option<f64>| -> Result<Option<f64>, ReliabilityError> {
            match v {
                Some(x) if !x.is_finite() || !(0.0..=1.0).contains(&x) => Err(field_error(
                    at(field),
                    format!("{x} is not a probability in [0, 1]"),
                )),
                other => Ok(other),
            }
        };
        let count_rate = |s_field: &str,
                          f_field: &str,
                          s: Option<u64>,
                          f: Option<u64>|
         -> Result<Option<Rate>, ReliabilityError> {
            match (s, f) {
                (None, None) => Ok(None),
                (Some(s), Some(f)) => {
                    if s + f == 0 {
                        Err(field_error(
                            format!("{} + {}", at(s_field), at(f_field)),
                            "zero trials: cannot estimate a rate from no observations",
                        ))
                    } else {
                        Ok(Some(Rate::from_counts(s, f)))
                    }
                }
                (Some(_), None) => Err(field_error(
                    at(f_field),
                    format!("missing (given with {s_field})"),
                )),
                (None, Some(_)) => Err(field_error(
                    at(s_field),
                    format!("missing (given with {f_field})"),
                )),
            }
        };
        let forbid = |fields: &[(&str, bool)]| -> Result<(), ReliabilityError> {
            for (f, present) in fields {
                if *present {
                    return Err(field_error(
                        at(f),
                        format!("does not apply to a {} stage", role.as_str()),
                    ));
                }
            }
            Ok(())
        };
        match role {
            StageRole::Navigation => {
                forbid(&[
                    ("sensitivity", self.sensitivity.is_some()),
                    ("specificity", self.specificity.is_some()),
                    ("accuracy", self.accuracy.is_some()),
                    ("tp", self.tp.is_some()),
                    ("fn", self.fn_.is_some()),
                    ("tn", self.tn.is_some()),
                    ("fp", self.fp.is_some()),
                ])?;
                let success = prob("success", self.success)?;
                let counted = match (self.successes, self.trials) {
                    (None, None) => None,
                    (Some(_), None) => {
                        return Err(field_error(at("trials"), "missing (given with successes)"));
                    }
                    (None, Some(_)) => {
                        return Err(field_error(at("successes"), "missing (given with trials)"));
                    }
                    (Some(_), Some(0)) => {
                        return Err(field_error(
                            at("trials"),
                            "zero trials: cannot estimate a rate from no observations",
                        ));
                    }
                    (Some(s), Some(t)) if s > t => {
                        return Err(field_error(
                            at("successes"),
                            format!("{s} successes out of {t} trials"),
                        ));
                    }
                    (Some(s), Some(t)) => Some(Rate::from_counts(s, t - s)),
                };
                let rate = match (success, counted) {
                    (Some(_), Some(_)) => {
                        return Err(field_error(
                            at("success"),
                            "give either success or successes/trials, not both",
                        ));
                    }
                    (Some(p), None) => Rate::point(p),
                    (None, Some(r)) => r,
                    (None, None) => {
                        return Err(field_error(
                            at("success"),
                            "missing (give success, or successes and trials)",
                        ));
                    }
                };
                Ok(StageParams {
                    name,
                    role,
                    pass_on_fall: rate.clone(),
                    pass_on_non_fall: rate,
                    assumed_specificity: false,
                })
            }
            StageRole::Detector | StageRole::Confirmer => {
                forbid(&[
                    ("success", self.success.is_some()),
                    ("successes", self.successes.is_some()),
                    ("trials", self.trials.is_some()),
                ])?;
                let sens = prob("sensitivity", self.sensitivity)?;
                let spec = prob("specificity", self.specificity)?;
                let acc = prob("accuracy", self.accuracy)?;
                let sens_counts = count_rate("tp", "fn", self.tp, self.fn_)?;
                let spec_counts = count_rate("tn", "fp", self.tn, self.fp)?;
                if sens.is_some() && sens_counts.is_some() {
                    return Err(field_error(
                        at("sensitivity"),
                        "give either sensitivity or tp/fn, not both",
                    ));
                }
                if spec.is_some() && spec_counts.is_some() {
                    return Err(field_error(
                        at("specificity"),
                        "give either specificity or tn/fp, not both",
                    ));
                }
                let sensitivity = sens.map(Rate::point).or(sens_counts);
                let specificity = spec.map(Rate::point).or(spec_counts);
                let (sensitivity, specificity, assumed) = match (sensitivity, specificity, acc) {
                    (Some(se), Some(sp), None) => (se, sp, false),
                    (None, None, Some(a)) => (Rate::point(a), Rate::point(a), true),
                    (Some(se), None, Some(a)) => (se, Rate::point(a), true),
                    (None, Some(sp), Some(a)) => (Rate::point(a), sp, false),
                    (Some(_), Some(_), Some(_)) => {
                        return Err(field_error(
                            at("accuracy"),
                            "give accuracy only when sensitivity or specificity is unknown",
                        ));
                    }
                    (None, _, None) => {
                        return Err(field_error(
                            at("sensitivity"),
                            "missing (give sensitivity, tp/fn, or accuracy)",
                        ));
                    }
                    (_, None, None) => {
                        return Err(field_error(
                            at("specificity"),
                            "missing (give specificity, tn/fp, or accuracy)",
                        ));
                    }
                };
                Ok(StageParams {
                    name,
                    role,
                    pass_on_fall: sensitivity,
                    pass_on_non_fall: specificity.complement(),
                    assumed_specificity: assumed,
                })
            }
        }
    }
}

impl LoadSpec {
    /// The daily load, if one was given.
    pub(crate) fn resolve(&self) -> Result<Option<Load>, ReliabilityError> {
        let positive = |field: &str, v: Option<f64>| -> Result<Option<f64>, ReliabilityError> {
            match v {
                Some(x) if !x.is_finite() || x < 0.0 => Err(field_error(
                    format!("load.{field}"),
                    format!("{x} must be a finite number ≥ 0"),
                )),
                other => Ok(other),
            }
        };
        let triggers = positive("triggers_per_day", self.triggers_per_day)?;
        let windows = positive("windows_per_day", self.windows_per_day)?;
        let rate_hz = positive("rate_hz", self.rate_hz)?;
        let step = positive("step", self.step)?;
        let fp_rate = match self.window_fp_rate {
            Some(x) if !x.is_finite() || !(0.0..=1.0).contains(&x) => {
                return Err(field_error(
                    "load.window_fp_rate",
                    format!("{x} is not a probability in [0, 1]"),
                ));
            }
            other => other,
        };
        let windows = match (windows, rate_hz, step) {
            (Some(_), Some(_), _) | (Some(_), _, Some(_)) => {
                return Err(field_error(
                    "load.windows_per_day",
                    "give windows_per_day or rate_hz and step, not both",
                ));
            }
            (Some(w), None, None) => Some(w),
            (None, Some(r), Some(s)) => {
                if s == 0.0 {
                    return Err(field_error("load.step", "must be > 0"));
                }
                Some(86_400.0 * r / s)
            }
            (None, Some(_), None) => {
                return Err(field_error("load.step", "missing (given with rate_hz)"));
            }
            (None, None, Some(_)) => {
                return Err(field_error("load.rate_hz", "missing (given with step)"));
            }
            (None, None, None) => None,
        };
        match (triggers, windows) {
            (Some(_), Some(_)) => Err(field_error(
                "load.triggers_per_day",
                "give triggers_per_day or a window load, not both",
            )),
            (Some(t), None) => {
                if fp_rate.is_some() {
                    return Err(field_error(
                        "load.window_fp_rate",
                        "applies only with windows_per_day or rate_hz/step",
                    ));
                }
                Ok(Some(Load::Triggers(t)))
            }
            (None, Some(w)) => Ok(Some(Load::Windows {
                per_day: w,
                fp_rate,
            })),
            (None, None) => {
                if fp_rate.is_some() {
                    return Err(field_error(
                        "load.windows_per_day",
                        "missing (window_fp_rate needs a window load)",
                    ));
                }
                Ok(None)
            }
        }
    }
}
