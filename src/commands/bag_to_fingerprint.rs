//! `falltool bag-to-fingerprint`: a recorded ROS 2 bag → the paper's fingerprint table
//! (Table "Fingerprinting Dataset Format": Timestamp, X_Pos, Y_Pos, one column per anchor).

use std::path::{Path, PathBuf};

use anyhow::{Context, Result, bail};
use serde::Serialize;

use super::drift_args::DriftArgs;
use super::rssi_args::RssiArgs;
use super::{FileDoc, Outcome, RunContext};
use crate::align::AsofDirection;
use crate::align::survey::Method;
use crate::bag::extract::{ExtractSpec, Extracted, RssiFields, TimeBase, extract};
use crate::bag::fingerprint::{
    Alignment, SurveySettings, SurveySummary, fingerprint_table, poses_csv,
};
use crate::bag::{Bag, BagError};
use crate::formats::fingerprint::{AnchorsDoc, parse_dbm, sidecar};
use crate::io::{FileSet, Manifest};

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
  falltool bag-to-fingerprint --bag sample-data/ble-bag/calib4_mcap --out fp.csv
  falltool bag-to-fingerprint --bag wifi.db3 --out fp.csv --rssi-topic /wifi \\
      --rssi-id-field mac --rssi-value-field rssi
  falltool bag-to-fingerprint --bag run.mcap --out fp.csv --align nearest --tolerance 0.2 --fill -100
  falltool bag-to-fingerprint --bag nav2_turtlebot.mcap --poses-csv poses.csv";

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

    #[command(flatten)]
    #[serde(flatten)]
    pub drift: DriftArgs,

    #[command(flatten)]
    #[serde(flatten)]
    pub rssi: RssiArgs,

    /// Time base: header (measurement time, header.stamp) or log (recorder receive time).
    #[arg(long, value_enum, default_value_t = TimeBase::Header)]
    pub time: TimeBase,

    /// Alignment method.
    #[arg(long, value_enum, default_value_t = Alignment::Dtw)]
    pub align: Alignment,

    /// Sakoe–Chiba window for DTW in samples (dtaidistance's `window`); default: full matrix.
    #[arg(long, value_name = "N")]
    pub dtw_window: Option<usize>,

    /// Largest DTW band (cells, one byte each) before refusing.
    #[arg(long, default_value_t = 1_000_000_000, value_name = "CELLS")]
    pub dtw_max_cells: u64,

    /// --align nearest: how near in time a counterpart must lie, with its unit (500ms, 0.5s;
    /// a bare number is seconds).
    #[arg(long, default_value_t = 0.5, value_name = "DURATION", value_parser = super::parse_seconds, allow_hyphen_values = true)]
    pub tolerance: f64,

    /// --align nearest: which counterpart (pandas merge_asof direction).
    #[arg(long, value_enum, default_value_t = DirectionArg::Nearest)]
    pub direction: DirectionArg,

    /// Write this value (the paper uses -100 dBm) instead of NaN for anchors not heard.
    #[arg(long, value_name = "DBM", allow_hyphen_values = true, value_parser = parse_dbm)]
    pub fill: Option<f64>,

    /// Reuse the anchor order of an existing FILE.anchors.json (new anchors are appended).
    #[arg(long, value_name = "FILE")]
    pub anchors_from: Option<PathBuf>,

    /// Replace existing outputs.
    #[arg(long)]
    pub force: bool,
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

fn extract_spec(args: &Args) -> ExtractSpec {
    ExtractSpec {
        odom_topic: args.odom_topic.clone(),
        tf_topic: args.drift.tf_topic().map(str::to_string),
        map_frame: args.drift.map_frame.clone(),
        odom_frame: args.drift.odom_frame.clone(),
        rssi: args.out.is_some().then(|| {
            (
                args.rssi.rssi_topic.clone(),
                RssiFields {
                    id_field: args.rssi.rssi_id_field.clone(),
                    value_field: args.rssi.rssi_value_field.clone(),
                    stamp_field: (args.time == TimeBase::Header)
                        .then(|| args.rssi.rssi_stamp_field.clone()),
                },
            )
        }),
    }
}

fn survey_settings(args: &Args) -> Result<SurveySettings> {
    Ok(SurveySettings {
        time: args.time,
        stamp_field: args.rssi.rssi_stamp_field.clone(),
        method: match args.align {
            Alignment::Dtw => Method::Dtw {
                window: args.dtw_window,
                max_cells: args.dtw_max_cells,
            },
            Alignment::Nearest => Method::Nearest {
                direction: match args.direction {
                    DirectionArg::Backward => AsofDirection::Backward,
                    DirectionArg::Forward => AsofDirection::Forward,
                    DirectionArg::Nearest => AsofDirection::Nearest,
                },
                tolerance_s: args.tolerance,
            },
            Alignment::Interp => Method::Interp,
        },
        use_drift: args.drift.tf_topic().is_some(),
        fill: args.fill,
        prior_anchors: match &args.anchors_from {
            Some(p) => AnchorsDoc::read_ids(p)?,
            None => Vec::new(),
        },
    })
}

/// A topic the bag lacks or a field path its messages lack came from a flag: the error says
/// which, so the user knows what to fix.
fn name_topic_flag(args: &Args, e: BagError) -> anyhow::Error {
    let flag = match &e {
        BagError::NoSuchTopic { topic, .. } => [
            (&args.odom_topic, "--odom-topic"),
            (&args.drift.tf_topic, "--tf-topic (or --tf-topic none)"),
            (&args.rssi.rssi_topic, "--rssi-topic"),
        ]
        .into_iter()
        .find(|(value, _)| *value == topic)
        .map(|(_, flag)| format!("{flag} names a topic the bag does not have")),
        BagError::NoSuchField { path, .. } | BagError::BadPath { path, .. } => args
            .rssi
            .flag_naming(path)
            .map(|flag| format!("{flag} names a field the messages do not have")),
        _ => None,
    };
    match flag {
        Some(flag) => anyhow::Error::new(e).context(flag),
        None => e.into(),
    }
}

/// The streams the table needs, each named when it is empty.
fn check_streams(args: &Args, ex: &Extracted) -> Result<()> {
    let bag = args.bag.display();
    if ex.odom.is_empty() {
        bail!("{bag}: no odometry messages on {}", args.odom_topic);
    }
    if args.drift.tf_topic().is_some() && ex.drift.is_empty() {
        bail!(
            "{bag}: no {}→{} transform on {} (check --map-frame and --odom-frame, or use \
             --tf-topic none if the map frame is the odometry frame)",
            args.drift.map_frame,
            args.drift.odom_frame,
            args.drift.tf_topic
        );
    }
    if ex.rssi.is_empty() {
        bail!(
            "{bag}: no messages on the RSSI topic {}",
            args.rssi.rssi_topic
        );
    }
    Ok(())
}

/// With --poses-csv alone: what was decoded.
fn print_decoded(
    args: &Args,
    storage: crate::bag::Storage,
    ex: &Extracted,
    ctx: &RunContext,
) -> Result<Outcome> {
    let summary = serde_json::json!({
        "bag": args.bag.display().to_string(),
        "storage": storage,
        "messages": ex.messages,
        "odom_poses": ex.odom.len(),
        "drift_transforms": ex.drift.len(),
    });
    let table = format!(
        "{} odometry poses, {} map→odom transforms decoded\n",
        ex.odom.len(),
        ex.drift.len()
    );
    ctx.print_summary(&summary, &table)?;
    Ok(Outcome::Success)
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
    let mut ex = extract(&bag, &extract_spec(&args))
        .map_err(|e| name_topic_flag(&args, e))
        .with_context(|| format!("cannot read the streams from {}", args.bag.display()))?;
    ctx.info(format!(
        "read {} odometry poses, {} map→odom transforms, {} RSSI messages from {}",
        ex.odom.len(),
        ex.drift.len(),
        ex.rssi.len(),
        args.bag.display()
    ));
    // The table, its sidecars and --poses-csv appear together, or (a failed run) not at all.
    let mut files = FileSet::new(args.force);
    let Some(out) = args.out.clone() else {
        if let Some(p) = &args.poses_csv {
            files.add(p, &poses_csv(&ex, &args.odom_topic, &args.drift.tf_topic)?)?;
            files.commit()?;
            ctx.info(format!("wrote {}", p.display()));
        }
        return print_decoded(&args, bag.storage(), &ex, ctx);
    };
    check_streams(&args, &ex)?;
    let table = fingerprint_table(&mut ex, &survey_settings(&args)?)?;
    if !table.clocks_overlap {
        let (used, other) = match args.time {
            TimeBase::Header => ("header", "log"),
            TimeBase::Log => ("log", "header"),
        };
        ctx.warn(format!(
            "the RSSI and odometry times do not overlap on the {used} clock; try --time {other}"
        ));
    }
    let summary = SurveySummary::new(
        args.bag.display().to_string(),
        bag.storage(),
        args.time,
        args.align,
        &ex,
        &table,
    );
    let anchors_path = sidecar(&out, ".anchors.json");
    let manifest_path = sidecar(&out, ".manifest.json");
    files.add(&out, &table.csv)?;
    files.add_json(&anchors_path, &AnchorsDoc::new(&table.anchors, args.fill))?;
    manifest.add_output(out.display().to_string());
    manifest.add_output(anchors_path.display().to_string());
    if let Some(p) = &args.poses_csv {
        files.add(p, &poses_csv(&ex, &args.odom_topic, &args.drift.tf_topic)?)?;
        manifest.add_output(p.display().to_string());
    }
    manifest.detail("summary", &summary);
    manifest.detail("bad_rssi_readings", ex.bad_readings);
    manifest.finish();
    files.add_json(&manifest_path, &manifest)?;
    files.commit()?;
    ctx.info(format!("wrote {}", out.display()));
    ctx.print_summary(&summary, &summary.render_table())?;
    Ok(Outcome::Success)
}
