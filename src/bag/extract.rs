//! Pulls the three streams that a fingerprint survey needs out of a bag: odometry
//! (odom→base_link), the SLAM drift (map→odom on /tf) and RSSI readings from a message type
//! described only by field paths.

use std::collections::BTreeMap;

use super::cdr::{FieldPath, Value, stamp_ns};
use super::msgdef::DefinitionSource;
use super::{Bag, BagError, Decoder, RawMessage};
use crate::align::Transform;

/// Which clock stamps a sample.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, clap::ValueEnum)]
#[serde(rename_all = "snake_case")]
pub enum TimeBase {
    /// `header.stamp`: when the measurement was taken, on the publisher's (ROS) clock.
    Header,
    /// The recorder's receive time (rosbag2 / MCAP log time, wall clock).
    Log,
}

/// A transform at a time, with the frames and both clocks kept for inspection.
#[derive(Debug, Clone, PartialEq)]
pub struct StampedTransform {
    pub log_ns: i64,
    pub stamp_ns: i64,
    pub frame_id: String,
    pub child_frame_id: String,
    pub transform: Transform,
}

impl StampedTransform {
    pub fn time_ns(&self, base: TimeBase) -> i64 {
        match base {
            TimeBase::Header => self.stamp_ns,
            TimeBase::Log => self.log_ns,
        }
    }
}

/// One RSSI message: its readings by anchor id (several readings of one anchor averaged).
#[derive(Debug, Clone, PartialEq)]
pub struct RssiMessage {
    pub log_ns: i64,
    pub stamp_ns: Option<i64>,
    pub readings: Vec<(String, f64)>,
}

/// Field paths inside the RSSI message type.
#[derive(Debug, Clone)]
pub struct RssiFields {
    pub id_field: String,
    pub value_field: String,
    /// `header.stamp` by default; needed only with `--time header`.
    pub stamp_field: Option<String>,
}

/// What to extract.
#[derive(Debug, Clone)]
pub struct ExtractSpec {
    pub odom_topic: String,
    /// `None`: no drift stream (map = odom).
    pub tf_topic: Option<String>,
    pub map_frame: String,
    pub odom_frame: String,
    pub rssi: Option<(String, RssiFields)>,
}

#[derive(Debug, Clone, Default)]
pub struct Extracted {
    pub odom: Vec<StampedTransform>,
    pub drift: Vec<StampedTransform>,
    pub rssi: Vec<RssiMessage>,
    /// Messages read per topic.
    pub messages: BTreeMap<String, usize>,
    /// Definition source per topic.
    pub definitions: BTreeMap<String, DefinitionSource>,
    /// RSSI readings whose value was not a finite number (skipped).
    pub bad_readings: usize,
}

fn strip(frame: &str) -> &str {
    frame.strip_prefix('/').unwrap_or(frame)
}

struct PoseFields {
    stamp: FieldPath,
    frame: FieldPath,
    child: Option<FieldPath>,
    pos: [FieldPath; 3],
    rot: [FieldPath; 4],
}

impl PoseFields {
    fn new(d: &Decoder, pose_prefix: &str, child: Option<&str>) -> Result<Self, BagError> {
        let p = |s: &str| FieldPath::compile(d, s);
        Ok(Self {
            stamp: p("header.stamp")?,
            frame: p("header.frame_id")?,
            child: child.map(p).transpose()?,
            pos: [
                p(&format!("{pose_prefix}.position.x"))?,
                p(&format!("{pose_prefix}.position.y"))?,
                p(&format!("{pose_prefix}.position.z"))?,
            ],
            rot: [
                p(&format!("{pose_prefix}.orientation.x"))?,
                p(&format!("{pose_prefix}.orientation.y"))?,
                p(&format!("{pose_prefix}.orientation.z"))?,
                p(&format!("{pose_prefix}.orientation.w"))?,
            ],
        })
    }

    fn read(&self, v: &Value, log_ns: i64) -> Option<StampedTransform> {
        let f = |p: &FieldPath| p.get_one(v).and_then(Value::as_f64);
        let text = |p: &FieldPath| match p.get_one(v) {
            Some(Value::Str(s)) => Some(s.clone()),
            _ => None,
        };
        Some(StampedTransform {
            log_ns,
            stamp_ns: self.stamp.get_one(v).and_then(stamp_ns)?,
            frame_id: text(&self.frame)?,
            child_frame_id: self.child.as_ref().and_then(text).unwrap_or_default(),
            transform: Transform {
                translation: [f(&self.pos[0])?, f(&self.pos[1])?, f(&self.pos[2])?],
                rotation: [
                    f(&self.rot[0])?,
                    f(&self.rot[1])?,
                    f(&self.rot[2])?,
                    f(&self.rot[3])?,
                ],
            },
        })
    }
}

fn odom_fields(d: &Decoder, type_name: &str) -> Result<PoseFields, BagError> {
    match super::msgdef::normalise_type_name(type_name).as_str() {
        "nav_msgs/msg/Odometry" => PoseFields::new(d, "pose.pose", Some("child_frame_id")),
        "geometry_msgs/msg/PoseWithCovarianceStamped" => PoseFields::new(d, "pose.pose", None),
        "geometry_msgs/msg/PoseStamped" => PoseFields::new(d, "pose", None),
        other => Err(BagError::Definition {
            type_name: other.to_string(),
            why: "the odometry topic must be nav_msgs/msg/Odometry, \
                  geometry_msgs/msg/PoseWithCovarianceStamped or geometry_msgs/msg/PoseStamped"
                .into(),
        }),
    }
}

/// Reads the streams in one pass over the bag.
pub fn extract(bag: &Bag, spec: &ExtractSpec) -> Result<Extracted, BagError> {
    let mut extractor = Extractor::new(bag, spec)?;
    let topics = extractor.topics();
    let topics: Vec<&str> = topics.iter().map(String::as_str).collect();
    bag.for_each_message::<BagError>(&topics, |m| extractor.push(&m).map(drop))?;
    Ok(extractor.finish())
}

/// A TF message's fields: stamps, parent and child frames, translation, rotation.
type TfFields = (
    FieldPath,
    FieldPath,
    FieldPath,
    [FieldPath; 3],
    [FieldPath; 4],
);

/// [`extract`] as a consumer of messages, so that a reader that needs other topics too can
/// feed it from its own pass over the bag instead of reading the bag a second time.
pub struct Extractor {
    odom_topic: String,
    odom: (Decoder, PoseFields),
    tf: Option<(String, Decoder, TfFields)>,
    rssi: Option<(String, Decoder, FieldPath, FieldPath, Option<FieldPath>)>,
    map_frame: String,
    odom_frame: String,
    out: Extracted,
}

impl Extractor {
    /// Compiles the spec's fields against the bag's definitions.
    pub fn new(bag: &Bag, spec: &ExtractSpec) -> Result<Self, BagError> {
        let mut out = Extracted::default();
        let odom_topic = bag.topic(&spec.odom_topic)?.clone();
        let (odom_dec, src) = bag.decoder(&spec.odom_topic)?;
        out.definitions.insert(spec.odom_topic.clone(), src);
        let odom_f = odom_fields(&odom_dec, &odom_topic.type_name)?;

        let tf = match &spec.tf_topic {
            Some(t) => {
                let (dec, src) = bag.decoder(t)?;
                out.definitions.insert(t.clone(), src);
                let p = |s: &str| FieldPath::compile(&dec, s);
                let fields = (
                    p("transforms[].header.stamp")?,
                    p("transforms[].header.frame_id")?,
                    p("transforms[].child_frame_id")?,
                    [
                        p("transforms[].transform.translation.x")?,
                        p("transforms[].transform.translation.y")?,
                        p("transforms[].transform.translation.z")?,
                    ],
                    [
                        p("transforms[].transform.rotation.x")?,
                        p("transforms[].transform.rotation.y")?,
                        p("transforms[].transform.rotation.z")?,
                        p("transforms[].transform.rotation.w")?,
                    ],
                );
                Some((t.clone(), dec, fields))
            }
            None => None,
        };

        let rssi = match &spec.rssi {
            Some((topic, f)) => {
                let (dec, src) = bag.decoder(topic)?;
                out.definitions.insert(topic.clone(), src);
                let id = FieldPath::compile(&dec, &f.id_field)?;
                let value = FieldPath::compile(&dec, &f.value_field)?;
                if id.is_each() != value.is_each() {
                    return Err(BagError::BadPath {
                        path: format!("{} / {}", f.id_field, f.value_field),
                        why: "the anchor-id and RSSI fields must both use `[]` or neither".into(),
                    });
                }
                let stamp = f
                    .stamp_field
                    .as_deref()
                    .map(|s| FieldPath::compile(&dec, s))
                    .transpose()?;
                Some((topic.clone(), dec, id, value, stamp))
            }
            None => None,
        };
        Ok(Self {
            map_frame: strip(&spec.map_frame).to_string(),
            odom_frame: strip(&spec.odom_frame).to_string(),
            odom_topic: spec.odom_topic.clone(),
            odom: (odom_dec, odom_f),
            tf,
            rssi,
            out,
        })
    }

    /// The topics [`Extractor::push`] wants.
    pub fn topics(&self) -> Vec<String> {
        let mut topics = vec![self.odom_topic.clone()];
        topics.extend(self.tf.as_ref().map(|(t, ..)| t.clone()));
        topics.extend(self.rssi.as_ref().map(|(t, ..)| t.clone()));
        topics
    }

    /// Takes one message if it is on one of [`Extractor::topics`] (true), else leaves it (false).
    pub fn push(&mut self, m: &RawMessage<'_>) -> Result<bool, BagError> {
        let wanted = m.topic == self.odom_topic
            || self.tf.as_ref().is_some_and(|(t, ..)| t == m.topic)
            || self.rssi.as_ref().is_some_and(|(t, ..)| t == m.topic);
        if !wanted {
            return Ok(false);
        }
        let out = &mut self.out;
        *out.messages.entry(m.topic.to_string()).or_default() += 1;
        let in_message = |e: BagError| BagError::Cdr {
            offset: 0,
            why: format!("{} message at log time {} ns: {e}", m.topic, m.log_time_ns),
        };
        if m.topic == self.odom_topic {
            let (dec, fields) = &self.odom;
            let v = dec.decode(m.data).map_err(in_message)?;
            if let Some(p) = fields.read(&v, m.log_time_ns) {
                out.odom.push(p);
            }
        }
        if let Some((t, dec, (stamp, frame, child, pos, rot))) = &self.tf
            && m.topic == t
        {
            let v = dec.decode(m.data).map_err(in_message)?;
            let stamps = stamp.get(&v);
            let frames = frame.get(&v);
            let children = child.get(&v);
            let nums = |p: &FieldPath| -> Vec<f64> {
                p.get(&v).into_iter().filter_map(Value::as_f64).collect()
            };
            let (px, py, pz) = (nums(&pos[0]), nums(&pos[1]), nums(&pos[2]));
            let (qx, qy, qz, qw) = (nums(&rot[0]), nums(&rot[1]), nums(&rot[2]), nums(&rot[3]));
            for k in 0..frames.len() {
                let (Some(Value::Str(fr)), Some(Value::Str(ch))) = (frames.get(k), children.get(k))
                else {
                    continue;
                };
                if strip(fr) != self.map_frame || strip(ch) != self.odom_frame {
                    continue;
                }
                let (Some(s), Some(&x), Some(&y), Some(&z), Some(&a), Some(&b), Some(&c), Some(&d)) = (
                    stamps.get(k).and_then(|s| stamp_ns(s)),
                    px.get(k),
                    py.get(k),
                    pz.get(k),
                    qx.get(k),
                    qy.get(k),
                    qz.get(k),
                    qw.get(k),
                ) else {
                    continue;
                };
                out.drift.push(StampedTransform {
                    log_ns: m.log_time_ns,
                    stamp_ns: s,
                    frame_id: fr.clone(),
                    child_frame_id: ch.clone(),
                    transform: Transform {
                        translation: [x, y, z],
                        rotation: [a, b, c, d],
                    },
                });
            }
        }
        if let Some((t, dec, id, value, stamp)) = &self.rssi
            && m.topic == t
        {
            let v = dec.decode(m.data).map_err(in_message)?;
            let ids = id.get(&v);
            let values = value.get(&v);
            if ids.len() != values.len() {
                return Err(BagError::BadPath {
                    path: format!("{} / {}", id.text(), value.text()),
                    why: format!(
                        "message at log time {} ns has {} anchor ids but {} RSSI values",
                        m.log_time_ns,
                        ids.len(),
                        values.len()
                    ),
                });
            }
            let mut by_anchor: BTreeMap<String, (f64, usize)> = BTreeMap::new();
            for (i, r) in ids.iter().zip(&values) {
                let (Some(i), Some(r)) = (i.as_id(), r.as_f64()) else {
                    out.bad_readings += 1;
                    continue;
                };
                if !r.is_finite() {
                    out.bad_readings += 1;
                    continue;
                }
                let e = by_anchor.entry(i).or_insert((0.0, 0));
                e.0 += r;
                e.1 += 1;
            }
            out.rssi.push(RssiMessage {
                log_ns: m.log_time_ns,
                stamp_ns: stamp
                    .as_ref()
                    .and_then(|s| s.get_one(&v))
                    .and_then(stamp_ns),
                readings: by_anchor
                    .into_iter()
                    .map(|(k, (s, n))| (k, s / n as f64))
                    .collect(),
            });
        }
        Ok(true)
    }

    /// The streams read so far.
    pub fn finish(self) -> Extracted {
        self.out
    }
}
