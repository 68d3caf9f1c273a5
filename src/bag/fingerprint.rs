//! From a bag's decoded streams to the paper's fingerprint table (Section "Fingerprinting
//! Dataset Creation"): put odometry, the SLAM drift and the RSSI samples on one clock, align
//! them ([`align_survey`]), and write one row per RSSI sample that found a pose, with one
//! column per anchor in a stable order.

use std::collections::{BTreeMap, BTreeSet};

use std::fmt::Write as _;

use super::Storage;
use super::extract::{Extracted, RssiMessage, TimeBase};
use super::msgdef::DefinitionSource;
use crate::align::Residuals;
use crate::align::dtw::DtwError;
use crate::align::survey::{Method, SurveyAlignment, SurveyInput, align_survey};
use crate::formats::fingerprint::FingerprintWriter;

/// How to build the table from the streams.
#[derive(Debug, Clone, PartialEq)]
pub struct SurveySettings {
    pub time: TimeBase,
    /// The RSSI stamp's field path (named when a message lacks it).
    pub stamp_field: String,
    pub method: Method,
    /// Compose with the map→odom drift (false: the map frame is the odometry frame).
    pub use_drift: bool,
    /// Written instead of NaN for an anchor not heard.
    pub fill: Option<f64>,
    /// Anchor order to keep (an earlier table's); new anchors are appended.
    pub prior_anchors: Vec<String>,
}

#[derive(Debug, thiserror::Error)]
pub enum SurveyError {
    #[error(
        "RSSI message at log time {log_ns} ns has no stamp at `{field}` (use --time log or --rssi-stamp-field)"
    )]
    NoStamp { log_ns: i64, field: String },
    #[error("alignment failed")]
    Align(#[from] DtwError),
    #[error(
        "no RSSI sample found a pose (see the residuals; try --align interp or a larger --tolerance)"
    )]
    NoPoses,
    #[error("cannot write the fingerprint table")]
    Csv(#[from] csv::Error),
}

/// The table and how it was aligned.
#[derive(Debug)]
pub struct SurveyTable {
    pub csv: Vec<u8>,
    pub anchors: Vec<String>,
    pub rows: usize,
    pub alignment: SurveyAlignment,
    /// Whether the odometry and RSSI times overlap on the chosen clock (if not, the other
    /// clock is probably the right one).
    pub clocks_overlap: bool,
}

/// Anchor ids in a stable order: `prior` first, then the rest numerically when all are
/// integers, else as text.
pub fn anchor_order(ids: impl IntoIterator<Item = String>, prior: Vec<String>) -> Vec<String> {
    let mut seen: BTreeSet<String> = ids.into_iter().collect();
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

/// Sorts the streams by time on the chosen clock (file order is receive order), aligns them
/// and writes the table. The streams must not be empty (the subcommand says which is).
pub fn fingerprint_table(
    ex: &mut Extracted,
    settings: &SurveySettings,
) -> Result<SurveyTable, SurveyError> {
    let base = settings.time;
    let rssi_time = |m: &RssiMessage| match base {
        TimeBase::Log => Ok(m.log_ns),
        TimeBase::Header => m.stamp_ns.ok_or_else(|| SurveyError::NoStamp {
            log_ns: m.log_ns,
            field: settings.stamp_field.clone(),
        }),
    };
    ex.odom.sort_by_key(|p| p.time_ns(base));
    ex.drift.sort_by_key(|p| p.time_ns(base));
    let mut rssi: Vec<(i64, &RssiMessage)> = ex
        .rssi
        .iter()
        .map(|m| Ok((rssi_time(m)?, m)))
        .collect::<Result<_, SurveyError>>()?;
    rssi.sort_by_key(|r| r.0);
    let t0 = ex.odom[0].time_ns(base).min(rssi[0].0);
    let secs = |ns: i64| (ns - t0) as f64 / 1e9;
    let odom_t: Vec<f64> = ex.odom.iter().map(|p| secs(p.time_ns(base))).collect();
    let odom: Vec<_> = ex.odom.iter().map(|p| p.transform).collect();
    let drift_t: Vec<f64> = ex.drift.iter().map(|p| secs(p.time_ns(base))).collect();
    let drift: Vec<_> = ex.drift.iter().map(|p| p.transform).collect();
    let rssi_t: Vec<f64> = rssi.iter().map(|r| secs(r.0)).collect();
    let clocks_overlap = odom_t.first() <= rssi_t.last() && rssi_t.first() <= odom_t.last();
    let input = SurveyInput {
        odom_t: &odom_t,
        odom: &odom,
        drift: settings
            .use_drift
            .then_some((drift_t.as_slice(), drift.as_slice())),
        rssi_t: &rssi_t,
    };
    let alignment = align_survey(&input, settings.method)?;

    let anchors = anchor_order(
        rssi.iter()
            .flat_map(|(_, m)| m.readings.iter().map(|(id, _)| id.clone())),
        settings.prior_anchors.clone(),
    );
    let column: BTreeMap<&str, usize> = anchors
        .iter()
        .enumerate()
        .map(|(i, a)| (a.as_str(), i))
        .collect();
    let mut table = FingerprintWriter::new(&anchors)?;
    let missing = settings.fill.unwrap_or(f64::NAN);
    for ((ns, m), pose) in rssi.iter().zip(&alignment.pose_of_rssi) {
        let Some(pose) = pose else { continue };
        let mut values = vec![missing; anchors.len()];
        for (id, v) in &m.readings {
            values[column[id.as_str()]] = *v;
        }
        table.row(*ns, pose.translation[0], pose.translation[1], &values)?;
    }
    let rows = table.rows();
    if rows == 0 {
        return Err(SurveyError::NoPoses);
    }
    Ok(SurveyTable {
        csv: table.finish()?,
        anchors,
        rows,
        alignment,
        clocks_overlap,
    })
}

/// `POSES.csv`: every decoded odometry pose and map→odom transform in log-time order
/// (odometry first on ties).
pub fn poses_csv(ex: &Extracted, odom_topic: &str, tf_topic: &str) -> csv::Result<Vec<u8>> {
    let mut rows: Vec<(i64, usize, Vec<String>)> = Vec::new();
    let streams = [(&ex.odom, odom_topic), (&ex.drift, tf_topic)];
    for (stream, topic) in streams {
        for p in stream.iter() {
            let t = &p.transform;
            let mut cells = vec![
                p.log_ns.to_string(),
                topic.to_string(),
                p.stamp_ns.div_euclid(1_000_000_000).to_string(),
                p.stamp_ns.rem_euclid(1_000_000_000).to_string(),
                p.frame_id.clone(),
                p.child_frame_id.clone(),
            ];
            cells.extend(t.translation.iter().chain(&t.rotation).map(f64::to_string));
            rows.push((p.log_ns, rows.len(), cells));
        }
    }
    rows.sort_by_key(|r| (r.0, r.1));
    let mut w = csv::Writer::from_writer(Vec::new());
    w.write_record([
        "log_time_ns",
        "topic",
        "stamp_sec",
        "stamp_nanosec",
        "frame_id",
        "child_frame_id",
        "x",
        "y",
        "z",
        "qx",
        "qy",
        "qz",
        "qw",
    ])?;
    for (_, _, cells) in rows {
        w.write_record(&cells)?;
    }
    w.into_inner().map_err(|e| csv::Error::from(e.into_error()))
}

/// The alignment method as the user names it (`--align`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, clap::ValueEnum)]
#[serde(rename_all = "snake_case")]
pub enum Alignment {
    /// DTW on the timestamp sequences, as the paper does.
    Dtw,
    /// As-of join (pandas merge_asof) within --tolerance.
    Nearest,
    /// tf2-style interpolation at the RSSI time (linear translation, slerp rotation).
    Interp,
}

/// What the subcommand prints (and records in its manifest).
#[derive(Debug, serde::Serialize)]
pub struct SurveySummary {
    pub bag: String,
    pub storage: Storage,
    pub time_base: TimeBase,
    pub align: Alignment,
    pub messages: BTreeMap<String, usize>,
    pub odom_poses: usize,
    pub drift_transforms: usize,
    pub rssi_messages: usize,
    pub rows: usize,
    pub anchors: Vec<String>,
    pub drift_residuals: Option<Residuals>,
    pub rssi_residuals: Option<Residuals>,
    pub dtw_distances_s: Vec<f64>,
    pub definitions: BTreeMap<String, DefinitionSource>,
}

fn residual_line(s: &mut String, name: &str, r: &Residuals) {
    let _ = writeln!(
        s,
        "  {name:<18} {:>7} {:>9} {:>10.4} {:>10.4} {:>10.4} {:>10.4} {:>10.4}",
        r.matched, r.unmatched, r.mean_s, r.mean_abs_s, r.median_abs_s, r.p95_abs_s, r.max_abs_s
    );
}

impl SurveySummary {
    pub fn new(
        bag: String,
        storage: Storage,
        time_base: TimeBase,
        align: Alignment,
        ex: &Extracted,
        table: &SurveyTable,
    ) -> Self {
        let aligned = &table.alignment;
        Self {
            bag,
            storage,
            time_base,
            align,
            messages: ex.messages.clone(),
            odom_poses: ex.odom.len(),
            drift_transforms: ex.drift.len(),
            rssi_messages: ex.rssi.len(),
            rows: table.rows,
            anchors: table.anchors.clone(),
            drift_residuals: aligned.drift_residuals.clone(),
            rssi_residuals: Some(aligned.rssi_residuals.clone()),
            dtw_distances_s: aligned.dtw_distances.clone(),
            definitions: ex.definitions.clone(),
        }
    }

    /// The human-readable summary: counts and the residuals of each alignment stage.
    pub fn render_table(&self) -> String {
        let s = self;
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
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::align::Transform;
    use crate::bag::extract::StampedTransform;

    fn pose(ns: i64, x: f64) -> StampedTransform {
        StampedTransform {
            log_ns: ns,
            stamp_ns: ns,
            frame_id: "odom".into(),
            child_frame_id: "base_link".into(),
            transform: Transform::from_xyz_yaw(x, 0.0, 0.0, 0.0),
        }
    }

    #[test]
    fn anchors_keep_prior_order_then_sort_numerically() {
        assert_eq!(
            anchor_order(["10".into(), "3".into(), "4".into()], vec![]),
            ["3", "4", "10"]
        );
        assert_eq!(
            anchor_order(["b".into(), "a".into()], vec!["b".into()]),
            ["b", "a"]
        );
    }

    #[test]
    fn interpolated_table_has_one_row_per_rssi_sample() {
        let mut ex = Extracted {
            odom: vec![pose(2_000_000_000, 2.0), pose(0, 0.0)],
            rssi: vec![RssiMessage {
                log_ns: 1_000_000_000,
                stamp_ns: Some(1_000_000_000),
                readings: vec![("7".into(), -60.0)],
            }],
            ..Extracted::default()
        };
        let settings = SurveySettings {
            time: TimeBase::Header,
            stamp_field: "header.stamp".into(),
            method: Method::Interp,
            use_drift: false,
            fill: None,
            prior_anchors: vec!["2".into()],
        };
        let t = fingerprint_table(&mut ex, &settings).unwrap();
        assert!(t.clocks_overlap);
        assert_eq!(
            String::from_utf8(t.csv).unwrap(),
            "Timestamp,X_Pos,Y_Pos,2,7\n1.000000000,1.0,0.0,NaN,-60.0\n"
        );
        let poses = String::from_utf8(poses_csv(&ex, "/odom", "/tf").unwrap()).unwrap();
        assert_eq!(poses.lines().count(), 3);
        assert!(
            poses
                .lines()
                .nth(1)
                .unwrap()
                .starts_with("0,/odom,0,0,odom,base_link,0,")
        );
    }

    #[test]
    fn missing_stamp_is_named() {
        let mut ex = Extracted {
            odom: vec![pose(0, 0.0)],
            rssi: vec![RssiMessage {
                log_ns: 5,
                stamp_ns: None,
                readings: vec![],
            }],
            ..Extracted::default()
        };
        let settings = SurveySettings {
            time: TimeBase::Header,
            stamp_field: "hdr".into(),
            method: Method::Interp,
            use_drift: false,
            fill: None,
            prior_anchors: vec![],
        };
        let err = fingerprint_table(&mut ex, &settings).unwrap_err();
        assert!(err.to_string().contains("`hdr`"), "{err}");
    }
}
