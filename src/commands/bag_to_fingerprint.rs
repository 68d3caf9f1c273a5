//! `falltool bag-to-fingerprint`: a recorded ROS 2 bag → the paper's fingerprint table
//! (Table "Fingerprinting Dataset Format": Timestamp, X_Pos, Y_Pos, one column per anchor).

use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use anyhow::{Context, Result, bail};
use serde::Serialize;

use super::{FileDoc, Outcome, RunContext};
use crate::align::survey::{Method, SurveyInput, align_survey};
use crate::align::{AsofDirection, Residuals};
use crate::bag::extract::{ExtractSpec, Extracted, RssiFields, TimeBase, extract};
use crate::bag::{Bag, Storage};
use crate::io::{Manifest, write_file_atomic, write_json_atomic};

pub const FILES: &[FileDoc] = &[
    FileDoc {
        path: "BAG (--bag)",
        what: "A rosbag2 folder (metadata.yaml, versions 4-9, and its .mcap or .db3 files) or a \
               single .mcap or .db3 file, recognised by content. Messages are CDR, decoded from \
               the definitions the bag carries (MCAP ros2msg schemas, the db3 \
               message_definitions table) or built-in ones for nav_msgs/msg/Odometry, \
               tf2_msgs/msg/TFMessage, geometry_msgs pose types and std_msgs.",
    },
    FileDoc {
        path: "FILE.csv (--out)",
        what: "The fingerprint table: header Timestamp,X_Pos,Y_Pos,<anchor id...>; one row per \
               RSSI message that found a pose; Timestamp in seconds (the RSSI sample's time on \
               the --time clock), X_Pos/Y_Pos in metres in the map frame, RSSI in dBm (the mean \
               when a message holds several readings of one anchor), NaN where an anchor was \
               not heard unless --fill.",
    },
    FileDoc {
        path: "FILE.anchors.json (--out)",
        what: "The anchor id → column mapping: {\"anchors\": [{\"id\", \"index\", \"column\"}], \
               \"fill\"}; index counts anchor columns from 0, column is the CSV column.",
    },
    FileDoc {
        path: "FILE.manifest.json (--out)",
        what: "Tool version, every parameter, the bag's files with size and SHA-256, start and \
               end time, message counts and the alignment residuals.",
    },
    FileDoc {
        path: "POSES.csv (--poses-csv)",
        what: "Every decoded odometry pose and map→odom transform: log_time_ns, topic, \
               stamp_sec, stamp_nanosec, frame_id, child_frame_id, x, y, z, qx, qy, qz, qw.",
    },
];

const AFTER_HELP: &str = "\
Time base: --time header (the default) stamps every sample with its message's header.stamp, \
the time the measurement was taken on the publisher's clock; odometry and TF from one robot \
share that clock (simulation time in a Gazebo bag). --time log uses the recorder's receive \
time instead, which includes transport delays but is the only choice when the RSSI node \
stamps with another clock or its message has no header.

Examples:
  falltool bag-to-fingerprint --bag sample-data/ble-bag/calib4_mcap --out fp.csv \\
      --rssi-topic /ble_scan --rssi-id-field 'readings[].anchor_id' \\
      --rssi-value-field 'readings[].rssi'
  falltool bag-to-fingerprint --bag run.mcap --out fp.csv --align nearest --tolerance 0.2 --fill -100
  falltool bag-to-fingerprint --bag nav2_turtlebot.mcap --poses-csv poses.csv";

#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, clap::ValueEnum)]
#[serde(rename_all = "snake_case")]
pub enum AlignArg {
    /// DTW on the timestamp sequences, as the paper does.
    Dtw,
    /// As-of join (pandas merge_asof) within --tolerance.
    Nearest,
    /// tf2-style interpolation at the RSSI time (linear translation, slerp rotation).
    Interp,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, clap::ValueEnum)]
#[serde(rename_all = "snake_case")]
pub enum DirectionArg {
    Backward,
    Forward,
    Nearest,
}

/// Build the paper's RSSI fingerprint table from a ROS 2 bag.
///
/// Reads odometry (odom→base_link), the SLAM drift (map→odom on the TF topic) and RSSI
/// messages of any type (the anchor-id and RSSI fields are named by path, e.g.
/// readings[].mac), computes the map-frame pose (map→odom) ∘ (odom→base_link) with the yaw
/// from the quaternions, and aligns the streams: by default as the paper does, with DTW on the
/// timestamp sequences (odometry ↔ drift, then corrected pose ↔ RSSI), each sample matched to
/// its closest counterpart on the warping path. The alignment residuals (RSSI time − pose
/// time) are printed, so one can see what each method does to the clocks.
#[derive(Debug, Clone, clap::Args, Serialize)]
#[command(after_help = AFTER_HELP)]
pub struct Args {
    /// The bag: a rosbag2 folder, or a .mcap or .db3 file.
    #[arg(long, value_name = "BAG")]
    pub bag: PathBuf,

    /// The fingerprint CSV to write (with FILE.anchors.json and FILE.manifest.json beside it).
    #[arg(long, value_name = "FILE.csv", required_unless_present = "poses_csv")]
    pub out: Option<PathBuf>,

    /// Also (or only) write every decoded odometry pose and map→odom transform to this CSV.
    #[arg(long, value_name = "FILE.csv")]
    pub poses_csv: Option<PathBuf>,

    /// Odometry topic (nav_msgs/msg/Odometry, or a PoseStamped / PoseWithCovarianceStamped).
    #[arg(long, default_value = "/odom", value_name = "TOPIC")]
    pub odom_topic: String,

    /// TF topic carrying map→odom (the drift SLAM publishes); "none": map = odom.
    #[arg(long, default_value = "/tf", value_name = "TOPIC")]
    pub tf_topic: String,

    /// Map frame id.
    #[arg(long, default_value = "map", value_name = "FRAME")]
    pub map_frame: String,

    /// Odometry frame id.
    #[arg(long, default_value = "odom", value_name = "FRAME")]
    pub odom_frame: String,

    /// RSSI topic (any CDR message type the bag defines).
    #[arg(long, default_value = "/rssi", value_name = "TOPIC")]
    pub rssi_topic: String,

    /// Field path of the anchor id (MAC) in the RSSI message; `[]` reads every element of an
    /// array, for messages with several anchors (readings[].mac).
    #[arg(long, default_value = "mac", value_name = "PATH")]
    pub rssi_id_field: String,

    /// Field path of the RSSI value in dBm (readings[].rssi for several anchors per message).
    #[arg(long, default_value = "rssi", value_name = "PATH")]
    pub rssi_value_field: String,

    /// Field path of the RSSI message's stamp (used with --time header).
    #[arg(long, default_value = "header.stamp", value_name = "PATH")]
    pub rssi_stamp_field: String,

    /// Time base: header (measurement time, header.stamp) or log (recorder receive time).
    #[arg(long, value_enum, default_value_t = TimeBase::Header)]
    pub time: TimeBase,

    /// Alignment method.
    #[arg(long, value_enum, default_value_t = AlignArg::Dtw)]
    pub align: AlignArg,

    /// Sakoe–Chiba window for DTW in samples (dtaidistance's `window`); default: full matrix.
    #[arg(long, value_name = "N")]
    pub dtw_window: Option<usize>,

    /// Largest DTW band (cells, one byte each) before refusing.
    #[arg(long, default_value_t = 1_000_000_000, value_name = "CELLS")]
    pub dtw_max_cells: u64,

    /// --align nearest: seconds within which a counterpart must lie.
    #[arg(long, default_value_t = 0.5, value_name = "SECONDS")]
    pub tolerance: f64,

    /// --align nearest: which counterpart (pandas merge_asof direction).
    #[arg(long, value_enum, default_value_t = DirectionArg::Nearest)]
    pub direction: DirectionArg,

    /// Write this value (the paper uses -100 dBm) instead of NaN for anchors not heard.
    #[arg(long, value_name = "DBM", allow_hyphen_values = true)]
    pub fill: Option<f64>,

    /// Reuse the anchor order of an existing FILE.anchors.json (new anchors are appended).
    #[arg(long, value_name = "FILE")]
    pub anchors_from: Option<PathBuf>,

    /// Replace existing outputs.
    #[arg(long)]
    pub force: bool,
}

#[derive(Debug, Serialize)]
struct AnchorEntry {
    id: String,
    index: usize,
    column: usize,
}

#[derive(Debug, Serialize)]
struct AnchorsDoc {
    anchors: Vec<AnchorEntry>,
    fill: Option<f64>,
}

#[derive(Debug, Serialize)]
struct Summary {
    bag: String,
    storage: Storage,
    time_base: TimeBase,
    align: AlignArg,
    messages: BTreeMap<String, usize>,
    odom_poses: usize,
    drift_transforms: usize,
    rssi_messages: usize,
    rows: usize,
    anchors: Vec<String>,
    drift_residuals: Option<Residuals>,
    rssi_residuals: Option<Residuals>,
    dtw_distances_s: Vec<f64>,
    definitions: BTreeMap<String, crate::bag::msgdef::DefinitionSource>,
}

fn sidecar(out: &Path, suffix: &str) -> PathBuf {
    let name = out
        .file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_else(|| "fingerprint".into());
    out.with_file_name(format!("{name}{suffix}"))
}

/// Exact decimal seconds from nanoseconds.
fn seconds_text(ns: i64) -> String {
    let sign = if ns < 0 { "-" } else { "" };
    let a = ns.unsigned_abs();
    format!("{sign}{}.{:09}", a / 1_000_000_000, a % 1_000_000_000)
}

fn float_text(v: f64) -> String {
    if v.is_nan() {
        "NaN".into()
    } else if v == v.trunc() && v.abs() < 1e15 {
        format!("{v:.1}")
    } else {
        format!("{v}")
    }
}

/// Anchor ids in a stable order: numerically when all are integers, else as text.
fn anchor_order(ids: impl IntoIterator<Item = String>, prior: Vec<String>) -> Vec<String> {
    let mut seen: std::collections::BTreeSet<String> = ids.into_iter().collect();
    let mut order = Vec::new();
    for p in prior {
        seen.remove(&p);
        order.push(p);
    }
    let mut rest: Vec<String> = seen.into_iter().collect();
    if rest.iter().all(|s| s.parse::<i64>().is_ok()) {
        rest.sort_by_key(|s| s.parse::<i64>().unwrap_or(0));
    }
    order.extend(rest);
    order
}

fn read_prior_anchors(path: &Path) -> Result<Vec<String>> {
    let text =
        std::fs::read_to_string(path).with_context(|| format!("cannot read {}", path.display()))?;
    let doc: serde_json::Value =
        serde_json::from_str(&text).with_context(|| format!("{} is not JSON", path.display()))?;
    let list = doc["anchors"]
        .as_array()
        .with_context(|| format!("{}: no \"anchors\" array", path.display()))?;
    list.iter()
        .enumerate()
        .map(|(i, a)| {
            a["id"]
                .as_str()
                .map(str::to_string)
                .with_context(|| format!("{}: anchors[{i}] has no string \"id\"", path.display()))
        })
        .collect()
}

fn write_poses_csv(path: &Path, ex: &Extracted, args: &Args, force: bool) -> Result<()> {
    let mut rows: Vec<(i64, usize, String)> = Vec::new();
    let mut push = |p: &crate::bag::extract::StampedTransform, topic: &str, seq: usize| {
        let t = &p.transform;
        let line = format!(
            "{},{topic},{},{},{},{},{},{},{},{},{},{},{}\n",
            p.log_ns,
            p.stamp_ns.div_euclid(1_000_000_000),
            p.stamp_ns.rem_euclid(1_000_000_000),
            p.frame_id,
            p.child_frame_id,
            t.translation[0],
            t.translation[1],
            t.translation[2],
            t.rotation[0],
            t.rotation[1],
            t.rotation[2],
            t.rotation[3]
        );
        rows.push((p.log_ns, seq, line));
    };
    for (i, p) in ex.odom.iter().enumerate() {
        push(p, &args.odom_topic, i);
    }
    for (i, p) in ex.drift.iter().enumerate() {
        push(p, &args.tf_topic, ex.odom.len() + i);
    }
    rows.sort_by_key(|r| (r.0, r.1));
    let mut text = String::from(
        "log_time_ns,topic,stamp_sec,stamp_nanosec,frame_id,child_frame_id,x,y,z,qx,qy,qz,qw\n",
    );
    for r in rows {
        text.push_str(&r.2);
    }
    write_file_atomic(path, text.as_bytes(), force)
}

fn refuse_existing(path: &Path, force: bool) -> Result<()> {
    if path.exists() && !force {
        bail!(
            "{} already exists (use --force to replace it)",
            path.display()
        );
    }
    Ok(())
}

pub fn run(args: Args, ctx: &RunContext) -> Result<Outcome> {
    if let Some(out) = &args.out {
        for p in [
            out.clone(),
            sidecar(out, ".anchors.json"),
            sidecar(out, ".manifest.json"),
        ] {
            refuse_existing(&p, args.force)?;
        }
    }
    if let Some(p) = &args.poses_csv {
        refuse_existing(p, args.force)?;
    }
    if args.tolerance.is_nan() || args.tolerance < 0.0 {
        bail!("--tolerance must be a non-negative number of seconds");
    }
    let mut manifest = Manifest::start("bag-to-fingerprint", &args, None);
    let bag =
        Bag::open(&args.bag).with_context(|| format!("cannot open bag {}", args.bag.display()))?;
    for (p, _) in &bag.files {
        manifest.add_input(p)?;
    }
    let tf_topic = (args.tf_topic != "none").then(|| args.tf_topic.clone());
    let want_rssi = args.out.is_some();
    let spec = ExtractSpec {
        odom_topic: args.odom_topic.clone(),
        tf_topic: tf_topic.clone(),
        map_frame: args.map_frame.clone(),
        odom_frame: args.odom_frame.clone(),
        rssi: want_rssi.then(|| {
            (
                args.rssi_topic.clone(),
                RssiFields {
                    id_field: args.rssi_id_field.clone(),
                    value_field: args.rssi_value_field.clone(),
                    stamp_field: (args.time == TimeBase::Header)
                        .then(|| args.rssi_stamp_field.clone()),
                },
            )
        }),
    };
    let mut ex = extract(&bag, &spec)
        .with_context(|| format!("cannot read the streams from {}", args.bag.display()))?;
    ctx.info(format!(
        "read {} odometry poses, {} map→odom transforms, {} RSSI messages from {}",
        ex.odom.len(),
        ex.drift.len(),
        ex.rssi.len(),
        args.bag.display()
    ));
    if let Some(p) = &args.poses_csv {
        write_poses_csv(p, &ex, &args, args.force)?;
        ctx.info(format!("wrote {}", p.display()));
    }
    let Some(out) = args.out.clone() else {
        let summary = serde_json::json!({
            "bag": args.bag.display().to_string(),
            "storage": bag.storage(),
            "messages": ex.messages,
            "odom_poses": ex.odom.len(),
            "drift_transforms": ex.drift.len(),
        });
        ctx.print_summary(
            &summary,
            &format!(
                "{} odometry poses, {} map→odom transforms decoded\n",
                ex.odom.len(),
                ex.drift.len()
            ),
        )?;
        return Ok(Outcome::Success);
    };

    if ex.odom.is_empty() {
        bail!(
            "{}: no odometry messages on {}",
            args.bag.display(),
            args.odom_topic
        );
    }
    if tf_topic.is_some() && ex.drift.is_empty() {
        bail!(
            "{}: no {}→{} transform on {} (use --tf-topic none if the map frame is the odometry frame)",
            args.bag.display(),
            args.map_frame,
            args.odom_frame,
            args.tf_topic
        );
    }
    if ex.rssi.is_empty() {
        bail!(
            "{}: no messages on the RSSI topic {}",
            args.bag.display(),
            args.rssi_topic
        );
    }
    // Times on the chosen clock, sorted (file order is receive order, which may differ).
    let rssi_time = |m: &crate::bag::extract::RssiMessage| -> Result<i64> {
        match args.time {
            TimeBase::Log => Ok(m.log_ns),
            TimeBase::Header => m.stamp_ns.with_context(|| {
                format!(
                    "RSSI message at log time {} ns has no stamp at `{}` (use --time log or --rssi-stamp-field)",
                    m.log_ns, args.rssi_stamp_field
                )
            }),
        }
    };
    let base = args.time;
    ex.odom.sort_by_key(|p| p.time_ns(base));
    ex.drift.sort_by_key(|p| p.time_ns(base));
    let mut rssi: Vec<(i64, &crate::bag::extract::RssiMessage)> = ex
        .rssi
        .iter()
        .map(|m| Ok((rssi_time(m)?, m)))
        .collect::<Result<_>>()?;
    rssi.sort_by_key(|r| r.0);
    let t0 = ex.odom[0].time_ns(base).min(rssi[0].0);
    let secs = |ns: i64| (ns - t0) as f64 / 1e9;
    let odom_t: Vec<f64> = ex.odom.iter().map(|p| secs(p.time_ns(base))).collect();
    let odom: Vec<_> = ex.odom.iter().map(|p| p.transform).collect();
    let drift_t: Vec<f64> = ex.drift.iter().map(|p| secs(p.time_ns(base))).collect();
    let drift: Vec<_> = ex.drift.iter().map(|p| p.transform).collect();
    let rssi_t: Vec<f64> = rssi.iter().map(|r| secs(r.0)).collect();
    let overlap = |a: &[f64], b: &[f64]| a.first() <= b.last() && b.first() <= a.last();
    if !overlap(&odom_t, &rssi_t) {
        ctx.warn(format!(
            "the RSSI and odometry times do not overlap on the {} clock; try --time {}",
            if base == TimeBase::Header {
                "header"
            } else {
                "log"
            },
            if base == TimeBase::Header {
                "log"
            } else {
                "header"
            }
        ));
    }
    let method = match args.align {
        AlignArg::Dtw => Method::Dtw {
            window: args.dtw_window,
            max_cells: args.dtw_max_cells,
        },
        AlignArg::Nearest => Method::Nearest {
            direction: match args.direction {
                DirectionArg::Backward => AsofDirection::Backward,
                DirectionArg::Forward => AsofDirection::Forward,
                DirectionArg::Nearest => AsofDirection::Nearest,
            },
            tolerance_s: args.tolerance,
        },
        AlignArg::Interp => Method::Interp,
    };
    let input = SurveyInput {
        odom_t: &odom_t,
        odom: &odom,
        drift: tf_topic
            .as_ref()
            .map(|_| (drift_t.as_slice(), drift.as_slice())),
        rssi_t: &rssi_t,
    };
    let aligned = align_survey(&input, method).context("alignment failed")?;

    let prior = match &args.anchors_from {
        Some(p) => read_prior_anchors(p)?,
        None => Vec::new(),
    };
    let anchors = anchor_order(
        rssi.iter()
            .flat_map(|(_, m)| m.readings.iter().map(|(id, _)| id.clone())),
        prior,
    );
    let column: BTreeMap<&str, usize> = anchors
        .iter()
        .enumerate()
        .map(|(i, a)| (a.as_str(), i))
        .collect();
    let mut csv = String::from("Timestamp,X_Pos,Y_Pos");
    for a in &anchors {
        if a.contains([',', '"', '\n']) {
            let _ = write!(csv, ",\"{}\"", a.replace('"', "\"\""));
        } else {
            let _ = write!(csv, ",{a}");
        }
    }
    csv.push('\n');
    let missing = args.fill.unwrap_or(f64::NAN);
    let mut rows = 0usize;
    for ((ns, m), pose) in rssi.iter().zip(&aligned.pose_of_rssi) {
        let Some(pose) = pose else { continue };
        let mut values = vec![missing; anchors.len()];
        for (id, v) in &m.readings {
            values[column[id.as_str()]] = *v;
        }
        let _ = write!(
            csv,
            "{},{},{}",
            seconds_text(*ns),
            float_text(pose.translation[0]),
            float_text(pose.translation[1])
        );
        for v in values {
            let _ = write!(csv, ",{}", float_text(v));
        }
        csv.push('\n');
        rows += 1;
    }
    if rows == 0 {
        bail!(
            "no RSSI sample found a pose (see the residuals; try --align interp or a larger --tolerance)"
        );
    }
    let anchors_doc = AnchorsDoc {
        anchors: anchors
            .iter()
            .enumerate()
            .map(|(i, a)| AnchorEntry {
                id: a.clone(),
                index: i,
                column: 3 + i,
            })
            .collect(),
        fill: args.fill,
    };
    let summary = Summary {
        bag: args.bag.display().to_string(),
        storage: bag.storage(),
        time_base: base,
        align: args.align,
        messages: ex.messages.clone(),
        odom_poses: ex.odom.len(),
        drift_transforms: ex.drift.len(),
        rssi_messages: ex.rssi.len(),
        rows,
        anchors: anchors.clone(),
        drift_residuals: aligned.drift_residuals.clone(),
        rssi_residuals: Some(aligned.rssi_residuals.clone()),
        dtw_distances_s: aligned.dtw_distances.clone(),
        definitions: ex.definitions.clone(),
    };
    let anchors_path = sidecar(&out, ".anchors.json");
    let manifest_path = sidecar(&out, ".manifest.json");
    write_file_atomic(&out, csv.as_bytes(), args.force)?;
    write_json_atomic(&anchors_path, &anchors_doc, args.force)?;
    manifest.add_output(out.display().to_string());
    manifest.add_output(anchors_path.display().to_string());
    if let Some(p) = &args.poses_csv {
        manifest.add_output(p.display().to_string());
    }
    manifest.detail("summary", &summary);
    manifest.detail("bad_rssi_readings", ex.bad_readings);
    manifest.finish();
    write_json_atomic(&manifest_path, &manifest, args.force)?;
    ctx.info(format!("wrote {}", out.display()));
    ctx.print_summary(&summary, &render_table(&summary))?;
    Ok(Outcome::Success)
}

fn residual_line(s: &mut String, name: &str, r: &Residuals) {
    let _ = writeln!(
        s,
        "  {name:<18} {:>7} {:>9} {:>10.4} {:>10.4} {:>10.4} {:>10.4} {:>10.4}",
        r.matched, r.unmatched, r.mean_s, r.mean_abs_s, r.median_abs_s, r.p95_abs_s, r.max_abs_s
    );
}

fn render_table(s: &Summary) -> String {
    let mut t = String::new();
    let _ = writeln!(
        t,
        "bag {} ({:?}), time base {:?}, alignment {:?}",
        s.bag, s.storage, s.time_base, s.align
    );
    let _ = writeln!(
        t,
        "  {} odometry poses, {} map→odom transforms, {} RSSI messages → {} rows, {} anchors: {}",
        s.odom_poses,
        s.drift_transforms,
        s.rssi_messages,
        s.rows,
        s.anchors.len(),
        s.anchors.join(" ")
    );
    let _ = writeln!(
        t,
        "Alignment residuals (target time − matched time, seconds):"
    );
    let _ = writeln!(
        t,
        "  {:<18} {:>7} {:>9} {:>10} {:>10} {:>10} {:>10} {:>10}",
        "stage", "matched", "unmatched", "mean", "mean|.|", "median|.|", "p95|.|", "max|.|"
    );
    if let Some(r) = &s.drift_residuals {
        residual_line(&mut t, "odom ↔ map→odom", r);
    }
    if let Some(r) = &s.rssi_residuals {
        residual_line(&mut t, "pose ↔ RSSI", r);
    }
    if !s.dtw_distances_s.is_empty() {
        let d: Vec<String> = s
            .dtw_distances_s
            .iter()
            .map(|d| format!("{d:.4}"))
            .collect();
        let _ = writeln!(t, "  DTW distances (s): {}", d.join(", "));
    }
    t
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn text_forms() {
        assert_eq!(seconds_text(1_500_000_001), "1.500000001");
        assert_eq!(seconds_text(-1_500_000_000), "-1.500000000");
        assert_eq!(float_text(f64::NAN), "NaN");
        assert_eq!(float_text(-60.0), "-60.0");
        assert_eq!(float_text(-60.25), "-60.25");
        assert_eq!(
            anchor_order(["10".into(), "3".into(), "4".into()], vec![]),
            ["3", "4", "10"]
        );
        assert_eq!(
            anchor_order(["b".into(), "a".into()], vec!["b".into()]),
            ["b", "a"]
        );
        assert_eq!(
            sidecar(Path::new("x/fp.csv"), ".anchors.json"),
            Path::new("x/fp.anchors.json")
        );
    }
}
