//! `falltool combine-reliability`: the serial chain's recall and false alarms, per policy.

use std::path::{Path, PathBuf};

use anyhow::{Context, Result, bail};
use serde::Serialize;

use super::{FileDoc, Outcome, RunContext};
use crate::io::{Manifest, OutputDir};
use crate::reliability::{
    Policy, ReliabilityError, ReliabilityReport, ReliabilitySpec, SpecSyntax, StageSpec, analyse,
    paper_spec,
};

pub const FILES: &[FileDoc] = &[
    FileDoc {
        path: "STAGES.toml | STAGES.json (--input)",
        what: "Stages in series, in the order a trigger meets them, as [[stages]] tables (TOML) \
               or a \"stages\" array (JSON). Keys: name, role (detector | navigation | \
               confirmer); for detector and confirmer sensitivity and specificity, or counts \
               tp, fn, tn, fp, or accuracy alone (then used for both); for navigation success, \
               or counts successes and trials. An optional [load] table (or \"load\" object) \
               takes triggers_per_day, or windows_per_day (or rate_hz and step) with an \
               optional window_fp_rate. Unknown keys are errors.",
    },
    FileDoc {
        path: "OUT/report.json (--out)",
        what: "The full report: per-stage rates and Wilson intervals, the paper's all-fail \
               figure, and per policy the recall, false-alert probability, false alarms per day \
               and Monte Carlo intervals. The same document that --json prints.",
    },
    FileDoc {
        path: "OUT/manifest.json (--out)",
        what: "Tool version, every parameter, input file sizes and SHA-256, seed, start and \
               end time.",
    },
];

const AFTER_HELP: &str = "\
Examples:
  falltool combine-reliability --paper
  falltool combine-reliability --stage detector:tp=972,fn=8,tn=9811,fp=31 \\
      --stage navigation:successes=57,trials=60 --stage confirmer:sensitivity=0.96,specificity=0.95 \\
      --triggers-per-day 3 --policy strict --policy escalate --min-recall 0.9
  falltool combine-reliability --input stages.toml --json";

/// Combine per-stage rates or counts into the serial system's recall and false alarms.
///
/// The paper multiplies the three stages' failure rates (0.0081 × 0.05 × 0.0367 = 1.49e-5) and
/// calls one minus that the system's accuracy (99.9985 %). That product is the probability that
/// all stages fail at once, the unreliability of a redundant system. The framework is a serial
/// detect → navigate → confirm chain: a fall is reported only if every stage passes it. This
/// subcommand prints the paper's figure under its correct name, and the serial chain's recall
/// (probability that a real fall is reported), the probability that a non-fall trigger reaches
/// a caregiver, and false alarms per day, under the policies strict (an unconfirmed trigger is
/// dropped), escalate (a navigation failure or time-out raises an "unconfirmed fall" alert) and
/// retries=K (navigation is tried K times). When a stage is given as counts, each rate gets a
/// Wilson 95 % interval and a Beta(1 + successes, 1 + failures) posterior, propagated by seeded
/// Monte Carlo to a median and 95 % interval for recall and false alarms per day.
#[derive(Debug, Clone, clap::Args, Serialize)]
#[command(after_help = AFTER_HELP)]
pub struct Args {
    /// Use the paper's inputs: detector accuracy 0.9919, navigation success 0.95, vision
    /// accuracy 0.9633 (failure 0.0367), and a 20 Hz stream classified every 10 samples
    /// (172,800 windows a day). Accuracies stand in for specificities, as the paper gives no
    /// other figure.
    #[arg(long, conflicts_with_all = ["input", "stage"])]
    pub paper: bool,

    /// Read the stages (and optionally the load) from a TOML or JSON file (by extension).
    #[arg(long, value_name = "FILE", conflicts_with = "stage")]
    pub input: Option<PathBuf>,

    /// A stage, in series order: ROLE:key=value,... with ROLE detector, navigation or confirmer
    /// and the keys of the input file (e.g. detector:sensitivity=0.99,specificity=0.98 or
    /// navigation:successes=19,trials=20). Repeat for each stage.
    #[arg(long, value_name = "SPEC")]
    pub stage: Vec<String>,

    /// Non-fall detector triggers per day (overrides the file's load).
    #[arg(long, value_name = "N")]
    pub triggers_per_day: Option<f64>,

    /// Windows the detector classifies per day (overrides the file's load).
    #[arg(long, value_name = "N", conflicts_with = "triggers_per_day")]
    pub windows_per_day: Option<f64>,

    /// Sampling rate of the IMU stream in Hz; with --step gives 86,400 · rate / step windows a
    /// day (20 Hz, step 10: 172,800; 50 Hz, step 10: 432,000).
    #[arg(long, value_name = "HZ", requires = "step", conflicts_with_all = ["triggers_per_day", "windows_per_day"])]
    pub rate_hz: Option<f64>,

    /// Samples between the starts of consecutive windows (with --rate-hz).
    #[arg(long, value_name = "N", requires = "rate_hz")]
    pub step: Option<f64>,

    /// Per-window false-positive rate of the detector (default: 1 − its specificity).
    #[arg(long, value_name = "P")]
    pub window_fp_rate: Option<f64>,

    /// Decision policy: strict, escalate, retries=K, or a mix such as escalate+retries=2.
    /// Repeat to compare; default: strict, escalate and retries=3.
    #[arg(long, value_name = "POLICY")]
    pub policy: Vec<String>,

    /// Monte Carlo draws for the intervals (only used when some stage is given as counts).
    #[arg(long, default_value_t = 100_000, value_name = "N")]
    pub draws: usize,

    /// Seed for the Monte Carlo draws.
    #[arg(long, default_value_t = 42)]
    pub seed: u64,

    /// Check: fail (exit 1) if any requested policy's recall is below this.
    #[arg(long, value_name = "P")]
    pub min_recall: Option<f64>,

    /// Check: fail (exit 1) if any requested policy gives more false alarms per day than this.
    #[arg(long, value_name = "N")]
    pub max_false_alarms_per_day: Option<f64>,

    /// Also write report.json and manifest.json into this folder.
    #[arg(long, value_name = "DIR")]
    pub out: Option<PathBuf>,

    /// Replace an existing --out folder.
    #[arg(long)]
    pub force: bool,
}

fn read_spec_file(path: &Path) -> Result<ReliabilitySpec> {
    let text =
        std::fs::read_to_string(path).with_context(|| format!("cannot read {}", path.display()))?;
    let ext = path
        .extension()
        .map(|e| e.to_string_lossy())
        .unwrap_or_default();
    let Some(syntax) = SpecSyntax::from_extension(&ext) else {
        bail!(
            "{}: unknown file type (expected a .toml or .json stages file)",
            path.display()
        );
    };
    ReliabilitySpec::parse(&text, syntax)
        .with_context(|| format!("invalid stages file {}", path.display()))
}

fn build_spec(args: &Args) -> Result<ReliabilitySpec> {
    let mut spec = if args.paper {
        paper_spec()
    } else if let Some(path) = &args.input {
        read_spec_file(path)?
    } else {
        ReliabilitySpec {
            stages: args
                .stage
                .iter()
                .map(|s| StageSpec::parse_flag(s))
                .collect::<Result<_, _>>()?,
            ..Default::default()
        }
    };
    let load_flag_given =
        args.triggers_per_day.is_some() || args.windows_per_day.is_some() || args.rate_hz.is_some();
    if load_flag_given {
        spec.load = Default::default();
        spec.load.triggers_per_day = args.triggers_per_day;
        spec.load.windows_per_day = args.windows_per_day;
        spec.load.rate_hz = args.rate_hz;
        spec.load.step = args.step;
    }
    if args.window_fp_rate.is_some() {
        spec.load.window_fp_rate = args.window_fp_rate;
    }
    // The library names the file's fields (`load.triggers_per_day`); a value that came from a
    // flag is reported under the flag's name. The load flags replace the file's whole load;
    // --window-fp-rate only its own field.
    if load_flag_given || args.window_fp_rate.is_some() {
        spec.load.resolve().map_err(|e| match e {
            ReliabilityError::Field { field, message }
                if load_flag_given || field == "load.window_fp_rate" =>
            {
                let flag = field
                    .strip_prefix("load.")
                    .map_or(field.clone(), |f| format!("--{}", f.replace('_', "-")));
                anyhow::anyhow!("{flag}: {message}")
            }
            other => other.into(),
        })?;
    }
    Ok(spec)
}

fn parse_policies(args: &Args) -> Result<Vec<Policy>> {
    let texts: Vec<&str> = if args.policy.is_empty() {
        vec!["strict", "escalate", "retries=3"]
    } else {
        args.policy.iter().map(String::as_str).collect()
    };
    texts
        .iter()
        .map(|t| Policy::parse(t).map_err(|e| anyhow::anyhow!("--policy {t}: {e}")))
        .collect()
}

pub fn run(args: Args, ctx: &RunContext) -> Result<Outcome> {
    let output = args
        .out
        .as_deref()
        .map(|dir| OutputDir::create(dir, args.force))
        .transpose()?;
    let mut manifest = Manifest::start("combine-reliability", &args, Some(args.seed));
    if let Some(path) = &args.input {
        manifest.add_input(path)?;
    }
    for (name, value) in [
        ("--min-recall", args.min_recall),
        ("--window-fp-rate", args.window_fp_rate),
    ] {
        if let Some(v) = value
            && !(0.0..=1.0).contains(&v)
        {
            bail!("{name}: {v} is not a probability in [0, 1]");
        }
    }
    if args.draws == 0 {
        bail!("--draws must be at least 1");
    }
    if let Some(max) = args.max_false_alarms_per_day
        && !(max.is_finite() && max >= 0.0)
    {
        bail!("--max-false-alarms-per-day {max} must be a finite number ≥ 0");
    }
    let spec = build_spec(&args)?;
    let policies = parse_policies(&args)?;
    // A stage that fails its checks is named by where it came from.
    let from = match &args.input {
        Some(path) if !args.paper => Some(format!("invalid stages file {}", path.display())),
        _ if !args.paper && !args.stage.is_empty() => Some("invalid --stage values".to_string()),
        _ => None,
    };
    let report = analyse(&spec, &policies, args.draws, args.seed);
    let report = match from {
        Some(from) => report.context(from)?,
        None => report?,
    };

    let mut failures = Vec::new();
    for p in &report.policies {
        if let Some(min) = args.min_recall
            && p.recall < min
        {
            failures.push(format!("{}: recall {:.4} < {min}", p.policy, p.recall));
        }
        if let (Some(max), Some(fa)) = (args.max_false_alarms_per_day, p.false_alarms_per_day)
            && fa > max
        {
            failures.push(format!(
                "{}: {fa:.3} false alarms per day > {max}",
                p.policy
            ));
        }
    }
    if args.max_false_alarms_per_day.is_some() && report.load.is_none() {
        bail!(
            "--max-false-alarms-per-day needs a load (--triggers-per-day, --windows-per-day or --rate-hz/--step)"
        );
    }

    if let Some(out) = output {
        out.write_json("report.json", &report)?;
        manifest.add_output("report.json");
        manifest.detail("checks_failed", &failures);
        manifest.finish();
        out.write_json("manifest.json", &manifest)?;
        let dir = out.commit()?;
        ctx.info(format!("wrote {}", dir.display()));
    }
    ctx.print_summary(&report, &render_table(&report))?;
    if failures.is_empty() {
        Ok(Outcome::Success)
    } else {
        Ok(Outcome::CheckFailed(failures.join("; ")))
    }
}

fn fmt_interval(i: Option<crate::reliability::Interval>) -> String {
    i.map_or_else(
        || "-".to_string(),
        |i| format!("[{:.4}, {:.4}]", i.low, i.high),
    )
}

/// The human-readable report.
pub fn render_table(r: &ReliabilityReport) -> String {
    use std::fmt::Write;
    let mut s = String::new();
    let _ = writeln!(s, "Stages in series ({}):", r.stages.len());
    let _ = writeln!(
        s,
        "  {:<24} {:<11} {:>12} {:>16}  {:<18} {:<18}",
        "stage", "role", "P(pass|fall)", "P(pass|non-fall)", "Wilson95 fall", "Wilson95 non-fall"
    );
    for st in &r.stages {
        let _ = writeln!(
            s,
            "  {:<24} {:<11} {:>12.4} {:>16.4}  {:<18} {:<18}{}",
            st.name,
            st.role.as_str(),
            st.pass_on_fall,
            st.pass_on_non_fall,
            fmt_interval(st.pass_on_fall_wilson95),
            fmt_interval(st.pass_on_non_fall_wilson95),
            if st.assumed_specificity {
                "  (specificity assumed = accuracy)"
            } else {
                ""
            }
        );
    }
    let failures: Vec<String> = r
        .stages
        .iter()
        .map(|st| format!("{:.4}", 1.0 - st.pass_on_fall))
        .collect();
    let _ = writeln!(s);
    let _ = writeln!(s, "The paper's figure, correctly named:");
    let _ = writeln!(
        s,
        "  P(all stages fail) = {} = {:.4e}   (1 - that = {:.4} %, the paper's \"combined accuracy\")",
        failures.join(" x "),
        r.all_stages_fail,
        r.paper_combined_accuracy * 100.0
    );
    let _ = writeln!(
        s,
        "  This is the unreliability of a redundant system, where any one stage suffices. The \
         framework is a serial chain: a fall is reported only if every stage passes it."
    );
    let _ = writeln!(s);
    let _ = writeln!(s, "Serial chain:");
    if let Some(t) = r.non_fall_triggers_per_day {
        let _ = writeln!(s, "  non-fall detector triggers per day: {t:.1}");
    }
    let _ = writeln!(
        s,
        "  {:<20} {:>8} {:>22} {:>12} {:>26} {:>30}",
        "policy",
        "recall",
        "P(non-fall -> alert)",
        "FA/day",
        "recall median [95%]",
        "FA/day median [95%]"
    );
    for p in &r.policies {
        let fa = p
            .false_alarms_per_day
            .map_or_else(|| "-".to_string(), |v| format!("{v:.3}"));
        let ri = p.recall_interval.as_ref().map_or_else(
            || "-".to_string(),
            |i| format!("{:.4} [{:.4}, {:.4}]", i.median, i.low95, i.high95),
        );
        let fi = p.false_alarms_per_day_interval.as_ref().map_or_else(
            || "-".to_string(),
            |i| format!("{:.3} [{:.3}, {:.3}]", i.median, i.low95, i.high95),
        );
        let _ = writeln!(
            s,
            "  {:<20} {:>8.4} {:>22.4e} {:>12} {:>26} {:>30}",
            p.policy, p.recall, p.false_alert_probability, fa, ri, fi
        );
    }
    if let Some(d) = r.monte_carlo_draws {
        let _ = writeln!(
            s,
            "  intervals: {d} Monte Carlo draws from Beta posteriors, seed {}",
            r.seed
        );
    }
    s
}
