//! A trial as a ROS 2 recording: the topics a robot records during one trial (the wearable's
//! IMU, the BLE scanner, the robot's odometry, TF and map, its camera), written from a replayed
//! scenario folder and read back as the replay's input. One home for the layout, writer and
//! reader together.
//!
//! Written topics (defaults; [`TrialTopics`]):
//! - `/imu` `sensor_msgs/msg/Imu`: every sample of the stream, m/s² and rad/s (REP 103), no
//!   orientation (`orientation_covariance[0] = -1`, REP 145), `header.stamp` = sample time.
//! - `/ble_scan` `ble_survey_msgs/msg/BleScan` (the layout of `sample-data/ble-bag`: a header
//!   and `readings[]` of `anchor_id`, `rssi` (float32 dBm), `packets`), or `std_msgs/msg/String`
//!   holding a JSON object `{"<anchor id>": dBm, …}` as some BLE scanners publish.
//! - `/odom` `nav_msgs/msg/Odometry` (odom → base_link) and `/tf` (the same transform, and an
//!   identity map → odom at 1 Hz): the robot at its station, driving each trip's planned path,
//!   watching, and driving back, at 10 Hz and at every vertex and stop.
//! - `/map` `nav_msgs/msg/OccupancyGrid` once, latched, with the scenario's obstacles.
//! - `/camera/image_raw/compressed` `sensor_msgs/msg/CompressedImage` (JPEG): the frames the
//!   camera shows on each trip at the vision rate (viewpoint scenarios), or every timed frame.
//! - `/falltool/scenario` `std_msgs/msg/String`, latched: JSON with the scenario's name, packet
//!   size, robot (start, speed, time-out), emergency contact and ground truth, for scoring.
//!
//! Scenario time 0 is [`RECORDING_EPOCH_NS`]; log time equals `header.stamp`.

use std::collections::{BTreeMap, HashMap};
use std::path::{Path, PathBuf};
use std::rc::Rc;

use serde::{Deserialize, Serialize};
use serde_json::json;

use super::engine::schedule;
use super::scenario::{Contact, ImuStream, RssiSample};
use super::{Camera, Replay, ReplayParams, Robot, TrackPose, Truth};
use crate::bag::cdr::{FieldPath, stamp_ns};
use crate::bag::extract::{ExtractSpec, Extracted, Extractor};
use crate::bag::msgdef::{Registry, builtin_registry};
use crate::bag::{Bag, BagError, BagWriter, ChunkCompression, Encoder, Storage, TopicSpec, Value};
use crate::map::OccupancyGrid;

pub const RECORDING_FORMAT: &str = "falltool-recording/1";
/// 2026-01-01T00:00:00Z, scenario time 0 of the recordings falltool writes.
pub const RECORDING_EPOCH_NS: i64 = 1_767_225_600_000_000_000;
/// Standard gravity: SisFall's g to m/s².
const STANDARD_GRAVITY: f64 = 9.80665;
const ODOM_HZ: f64 = 10.0;
const JPEG_QUALITY: u8 = 95;

const BLE_SCAN_TYPE: &str = "ble_survey_msgs/msg/BleScan";
const BLE_SCAN_DEFINITION: &str = "std_msgs/Header header\nBleReading[] readings\n\
================================================================================\n\
MSG: ble_survey_msgs/BleReading\n\
# One anchor heard in one scan.\nstring anchor_id\nfloat32 rssi\nuint8 packets\n";

#[derive(Debug, thiserror::Error)]
pub enum RecordingError {
    #[error(transparent)]
    Bag(#[from] BagError),
    #[error("{}: topic {topic}, message {index} (stamp {stamp_ns} ns): {why}", bag.display())]
    Message {
        bag: PathBuf,
        topic: String,
        index: usize,
        stamp_ns: i64,
        why: String,
    },
    #[error("{}: topic {topic} is {found}, expected {expected}", bag.display())]
    WrongType {
        bag: PathBuf,
        topic: String,
        found: String,
        expected: String,
    },
    #[error("{}: {why}", bag.display())]
    Recording { bag: PathBuf, why: String },
    #[error("cannot read frame {key}: {why}")]
    Frame { key: String, why: String },
}

/// Topic names of a trial recording.
#[derive(Debug, Clone, PartialEq, Eq, Serialize)]
pub struct TrialTopics {
    pub imu: String,
    pub rssi: String,
    pub odom: String,
    pub tf: String,
    pub map: String,
    pub camera: String,
    pub scenario: String,
}

impl Default for TrialTopics {
    fn default() -> Self {
        Self {
            imu: "/imu".into(),
            rssi: "/ble_scan".into(),
            odom: "/odom".into(),
            tf: "/tf".into(),
            map: "/map".into(),
            camera: "/camera/image_raw/compressed".into(),
            scenario: "/falltool/scenario".into(),
        }
    }
}

/// How the RSSI reports are published.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum RssiLayout {
    /// `ble_survey_msgs/msg/BleScan`, as `sample-data/ble-bag`.
    BleScan,
    /// `std_msgs/msg/String` with a JSON object of dBm by anchor id.
    JsonString,
}

/// What the `/falltool/scenario` topic holds.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RecordingInfo {
    pub format: String,
    pub scenario: String,
    pub packet_s: f64,
    pub robot: RecordedRobot,
    pub emergency_contact: Option<Contact>,
    pub truth: RecordedTruth,
}

#[derive(Debug, Clone, Copy, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RecordedRobot {
    pub start: [f64; 2],
    pub speed_m_s: f64,
    pub timeout_s: f64,
}

#[derive(Debug, Clone, Copy, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RecordedTruth {
    pub fall: bool,
    pub fall_time_s: Option<f64>,
    pub position: Option<[f64; 2]>,
}

impl From<RecordedTruth> for Truth {
    fn from(t: RecordedTruth) -> Self {
        Truth {
            fall: t.fall,
            fall_time_s: t.fall_time_s,
            position: t.position.map(|p| (p[0], p[1])),
        }
    }
}

/// What one replayed scenario's recording is made of.
pub struct TrialToRecord<'a> {
    pub name: &'a str,
    pub stream: &'a ImuStream,
    pub packet_s: f64,
    pub rssi: &'a [RssiSample],
    /// The map with the scenario's obstacles (what the robot's map shows).
    pub grid: &'a OccupancyGrid,
    pub robot: Robot,
    pub camera: &'a Camera,
    pub truth: Truth,
    pub contact: Option<&'a Contact>,
    /// The replay, for the trips the robot drove.
    pub replay: &'a Replay,
    pub params: &'a ReplayParams,
}

/// How to write a recording.
#[derive(Debug, Clone, Serialize)]
pub struct RecordingOptions {
    pub storage: Storage,
    pub compression: ChunkCompression,
    pub rssi_layout: RssiLayout,
    pub topics: TrialTopics,
}

fn ns_of(t_s: f64) -> i64 {
    RECORDING_EPOCH_NS + (t_s * 1e9).round() as i64
}

fn time_json(ns: i64) -> serde_json::Value {
    json!({"sec": ns.div_euclid(1_000_000_000), "nanosec": ns.rem_euclid(1_000_000_000)})
}

fn header(ns: i64, frame: &str) -> serde_json::Value {
    json!({"stamp": time_json(ns), "frame_id": frame})
}

fn quaternion(yaw: f64) -> serde_json::Value {
    json!({"x": 0.0, "y": 0.0, "z": (yaw / 2.0).sin(), "w": (yaw / 2.0).cos()})
}

/// One trip as the robot drives it: out along the path, watching, back the same way.
struct Drive {
    depart: f64,
    arrive: f64,
    leave: f64,
    path: Vec<(f64, f64)>,
}

impl Drive {
    fn back(&self) -> f64 {
        self.leave + (self.arrive - self.depart)
    }
}

/// The trips the replay drove, from its events (departure, arrival, decision).
fn drives(replay: &Replay, robot: &Robot) -> Vec<Drive> {
    let time_of = |stage: &str, event: Option<&str>, trigger: usize| {
        replay
            .events
            .iter()
            .find(|e| {
                e.stage == stage
                    && event.is_none_or(|n| e.event == n)
                    && e.details["trigger"].as_u64() == Some(trigger as u64)
            })
            .map(|e| e.time_s)
    };
    replay
        .trips
        .iter()
        .filter_map(|trip| {
            let plan = trip.plan.as_ref()?;
            let depart = time_of("navigation", Some("dispatched"), trip.trigger)?;
            let arrive = time_of("navigation", Some("arrived"), trip.trigger)?;
            let leave = time_of("decision", None, trip.trigger).unwrap_or(arrive);
            // From the station itself (the plan starts at its cell's centre) to the goal.
            let mut path = vec![robot.start];
            path.extend(plan.waypoints.iter().skip(1).copied());
            if path.len() < 2 {
                path.push(plan.goal);
            }
            Some(Drive {
                depart,
                arrive,
                leave,
                path,
            })
        })
        .collect()
}

/// The point at fraction `f` of a polyline's length, and the heading there.
fn along(path: &[(f64, f64)], f: f64) -> (f64, f64, f64) {
    let lengths: Vec<f64> = path
        .windows(2)
        .map(|w| (w[1].0 - w[0].0).hypot(w[1].1 - w[0].1))
        .collect();
    let total: f64 = lengths.iter().sum();
    let mut left = f.clamp(0.0, 1.0) * total;
    for (k, len) in lengths.iter().enumerate() {
        let (a, b) = (path[k], path[k + 1]);
        let yaw = (b.1 - a.1).atan2(b.0 - a.0);
        if left <= *len || k + 1 == lengths.len() {
            let g = if *len > 0.0 {
                (left / len).min(1.0)
            } else {
                1.0
            };
            return (a.0 + g * (b.0 - a.0), a.1 + g * (b.1 - a.1), yaw);
        }
        left -= len;
    }
    let last = path[path.len() - 1];
    (last.0, last.1, 0.0)
}

/// The times at which each vertex of a path is reached, as fractions of the trip.
fn vertex_fractions(path: &[(f64, f64)]) -> Vec<f64> {
    let mut acc = vec![0.0];
    for w in path.windows(2) {
        acc.push(acc[acc.len() - 1] + (w[1].0 - w[0].0).hypot(w[1].1 - w[0].1));
    }
    let total = acc[acc.len() - 1];
    acc.iter()
        .map(|d| if total > 0.0 { d / total } else { 1.0 })
        .collect()
}

/// The robot's poses over `[0, end_s]`: at 10 Hz, and at every departure, vertex, arrival,
/// leave and return, so that a reader sees it stop exactly where and when the replay had it.
pub fn robot_track(replay: &Replay, robot: &Robot, end_s: f64) -> Vec<TrackPose> {
    let drives = drives(replay, robot);
    let mut times: Vec<f64> = (0..=(end_s * ODOM_HZ).floor() as usize)
        .map(|k| k as f64 / ODOM_HZ)
        .collect();
    for d in &drives {
        let travel = d.arrive - d.depart;
        for f in vertex_fractions(&d.path) {
            times.push(d.depart + f * travel);
            times.push(d.leave + (1.0 - f) * travel);
        }
    }
    times.retain(|t| *t <= end_s + 1e-9);
    times.sort_by(f64::total_cmp);
    // Times closer than a nanosecond are one stamp.
    times.dedup_by(|a, b| (*a - *b).abs() < 1e-9);
    let mut yaw = 0.0;
    times
        .into_iter()
        .map(|t| {
            let (x, y, heading) = match drives.iter().find(|d| t >= d.depart && t <= d.back()) {
                Some(d) if t <= d.arrive => {
                    along(&d.path, (t - d.depart) / (d.arrive - d.depart).max(1e-12))
                }
                Some(d) if t <= d.leave => {
                    let (x, y, h) = along(&d.path, 1.0);
                    (x, y, h)
                }
                Some(d) => {
                    let back: Vec<(f64, f64)> = d.path.iter().rev().copied().collect();
                    along(&back, (t - d.leave) / (d.arrive - d.depart).max(1e-12))
                }
                None => (robot.start.0, robot.start.1, yaw),
            };
            yaw = heading;
            TrackPose {
                t_s: t,
                x,
                y,
                yaw: heading,
            }
        })
        .collect()
}

/// A frame's bytes as JPEG: a JPEG file as it is, any other image re-encoded.
fn jpeg_of(key: &str) -> Result<Vec<u8>, RecordingError> {
    let bad = |why: String| RecordingError::Frame {
        key: key.to_string(),
        why,
    };
    let bytes = std::fs::read(key).map_err(|e| bad(e.to_string()))?;
    if bytes.starts_with(&[0xFF, 0xD8, 0xFF]) {
        return Ok(bytes);
    }
    let img = image::load_from_memory(&bytes)
        .map_err(|e| bad(e.to_string()))?
        .to_rgb8();
    let mut out = Vec::new();
    image::codecs::jpeg::JpegEncoder::new_with_quality(&mut out, JPEG_QUALITY)
        .encode_image(&img)
        .map_err(|e| bad(e.to_string()))?;
    Ok(out)
}

/// The frames the camera shows: per trip, the viewpoints at the vision rate; or every timed
/// frame. `(time, key)`, in time order.
fn camera_frames(trial: &TrialToRecord, drives: &[Drive]) -> Vec<(f64, String)> {
    let mut frames: Vec<(f64, String)> = match trial.camera {
        Camera::Timed(frames) | Camera::Recorded(frames) => frames.clone(),
        Camera::Viewpoints { .. } => drives
            .iter()
            .flat_map(|d| {
                schedule(
                    trial.camera,
                    d.depart,
                    d.arrive,
                    trial.params.vision_fps,
                    trial.params.arrival_watch_s,
                )
                .into_iter()
                .map(|(t, _, key)| (t, key))
            })
            .collect(),
    };
    frames.sort_by(|a, b| a.0.total_cmp(&b.0));
    frames
}

struct Encoders {
    reg: Registry,
    by_type: HashMap<&'static str, Encoder>,
}

impl Encoders {
    fn new(reg: Registry) -> Self {
        Self {
            reg,
            by_type: HashMap::new(),
        }
    }

    fn get(&mut self, type_name: &'static str) -> Result<&Encoder, BagError> {
        if !self.by_type.contains_key(type_name) {
            let e = Encoder::new(self.reg.clone(), type_name)?;
            self.by_type.insert(type_name, e);
        }
        Ok(&self.by_type[type_name])
    }

    fn encode(
        &mut self,
        type_name: &'static str,
        json: &serde_json::Value,
    ) -> Result<Vec<u8>, BagError> {
        let e = self.get(type_name)?;
        e.encode(&e.value_from_json(json)?)
    }
}

/// The registry of every type a recording holds.
fn recording_registry() -> Registry {
    let mut reg = builtin_registry();
    // A constant of this module; the unit tests parse it.
    if let Ok(ble) = Registry::parse(BLE_SCAN_TYPE, BLE_SCAN_DEFINITION) {
        for (name, def) in ble.types {
            reg.types.entry(name).or_insert(def);
        }
    }
    reg
}

/// A bag's topics and messages, gathered before it is written in time order (so that a
/// player streams it in order, whichever part of falltool made each message).
struct PendingBag {
    enc: Encoders,
    topics: Vec<TopicSpec>,
    /// (log time, topic slot, CDR bytes).
    messages: Vec<(i64, usize, Vec<u8>)>,
}

impl PendingBag {
    fn new(reg: Registry) -> Self {
        Self {
            enc: Encoders::new(reg),
            topics: Vec::new(),
            messages: Vec::new(),
        }
    }

    fn topic(&mut self, name: &str, type_name: &str, latched: bool) -> usize {
        self.topics.push(TopicSpec {
            name: name.to_string(),
            type_name: type_name.to_string(),
            latched,
        });
        self.topics.len() - 1
    }

    fn push(
        &mut self,
        ns: i64,
        slot: usize,
        type_name: &'static str,
        json: &serde_json::Value,
    ) -> Result<(), BagError> {
        let bytes = self.enc.encode(type_name, json)?;
        self.messages.push((ns, slot, bytes));
        Ok(())
    }

    fn write(
        mut self,
        folder: &Path,
        storage: Storage,
        compression: ChunkCompression,
    ) -> Result<PathBuf, BagError> {
        self.messages.sort_by_key(|(ns, slot, _)| (*ns, *slot));
        let mut writer = BagWriter::create(folder, storage, compression, self.enc.reg.clone())?;
        let mut ids = Vec::with_capacity(self.topics.len());
        for spec in self.topics {
            ids.push(writer.add_topic(spec)?);
        }
        for (ns, slot, bytes) in &self.messages {
            writer.write(ids[*slot], *ns, bytes)?;
        }
        writer.finish()
    }
}

/// Writes the trial's recording as the bag folder `folder` (which must not exist).
pub fn write_recording(
    folder: &Path,
    trial: &TrialToRecord,
    options: &RecordingOptions,
) -> Result<PathBuf, RecordingError> {
    let bag = trial_messages(trial, options)?;
    Ok(bag.write(folder, options.storage, options.compression)?)
}

fn trial_messages(
    trial: &TrialToRecord,
    options: &RecordingOptions,
) -> Result<PendingBag, RecordingError> {
    let topics = &options.topics;
    let mut enc = Encoders::new(recording_registry());
    let drives = drives(trial.replay, &trial.robot);
    let frames = camera_frames(trial, &drives);
    let last_drive = drives.iter().map(Drive::back).fold(0.0, f64::max);
    let last_frame = frames.last().map_or(0.0, |f| f.0);
    let end_s = trial
        .stream
        .duration_s()
        .max(last_drive)
        .max(last_frame)
        .ceil();

    // (log time, topic slot, bytes); sorted by time before writing, so a player streams the
    // recording in order.
    let mut messages: Vec<(i64, usize, Vec<u8>)> = Vec::new();
    let rssi_type = match options.rssi_layout {
        RssiLayout::BleScan => BLE_SCAN_TYPE,
        RssiLayout::JsonString => "std_msgs/msg/String",
    };
    let specs: [(&str, &'static str, bool); 7] = [
        (&topics.scenario, "std_msgs/msg/String", true),
        (&topics.map, "nav_msgs/msg/OccupancyGrid", true),
        (&topics.imu, "sensor_msgs/msg/Imu", false),
        (&topics.rssi, rssi_type, false),
        (&topics.odom, "nav_msgs/msg/Odometry", false),
        (&topics.tf, "tf2_msgs/msg/TFMessage", false),
        (&topics.camera, "sensor_msgs/msg/CompressedImage", false),
    ];
    const SCENARIO: usize = 0;
    const MAP: usize = 1;
    const IMU: usize = 2;
    const RSSI: usize = 3;
    const ODOM: usize = 4;
    const TF: usize = 5;
    const CAMERA: usize = 6;

    let info = RecordingInfo {
        format: RECORDING_FORMAT.into(),
        scenario: trial.name.to_string(),
        packet_s: trial.packet_s,
        robot: RecordedRobot {
            start: [trial.robot.start.0, trial.robot.start.1],
            speed_m_s: trial.robot.speed_m_s,
            timeout_s: trial.robot.timeout_s,
        },
        emergency_contact: trial.contact.cloned(),
        truth: RecordedTruth {
            fall: trial.truth.fall,
            fall_time_s: trial.truth.fall_time_s,
            position: trial.truth.position.map(|(x, y)| [x, y]),
        },
    };
    let info_text = serde_json::to_string(&info).map_err(|e| RecordingError::Recording {
        bag: PathBuf::from(trial.name),
        why: e.to_string(),
    })?;
    let t0 = ns_of(0.0);
    messages.push((
        t0,
        SCENARIO,
        enc.encode("std_msgs/msg/String", &json!({"data": info_text}))?,
    ));

    let g = trial.grid;
    let map_json = json!({
        "header": header(t0, "map"),
        "info": {
            "map_load_time": time_json(t0),
            "resolution": g.resolution,
            "width": g.width,
            "height": g.height,
            "origin": {
                "position": {"x": g.origin[0], "y": g.origin[1], "z": 0.0},
                "orientation": quaternion(g.origin[2]),
            },
        },
    });
    let map_enc = enc.get("nav_msgs/msg/OccupancyGrid")?;
    let mut map_value = map_enc.value_from_json(&map_json)?;
    map_enc.set_field(
        &mut map_value,
        "data",
        Value::Array(g.data.iter().map(|&c| Value::Int(i64::from(c))).collect()),
    )?;
    messages.push((t0, MAP, map_enc.encode(&map_value)?));

    let s = trial.stream;
    let mut no_covariance = [0.0; 9];
    // REP 145: no orientation estimate.
    no_covariance[0] = -1.0;
    for i in 0..s.len() {
        let ns = ns_of(i as f64 / s.rate_hz);
        let c = |k: usize| s.channels[k][i];
        let imu = crate::bag::typed::Imu {
            stamp_ns: ns,
            frame_id: "imu_link",
            orientation: [0.0; 4],
            orientation_covariance: no_covariance,
            angular_velocity: [c(3).to_radians(), c(4).to_radians(), c(5).to_radians()],
            angular_velocity_covariance: [0.0; 9],
            linear_acceleration: [
                c(0) * STANDARD_GRAVITY,
                c(1) * STANDARD_GRAVITY,
                c(2) * STANDARD_GRAVITY,
            ],
            linear_acceleration_covariance: [0.0; 9],
        };
        let mut bytes = Vec::with_capacity(336);
        imu.encode_into(&mut bytes)
            .ok_or_else(|| RecordingError::Recording {
                bag: PathBuf::from(trial.name),
                why: format!("IMU sample {i} at {ns} ns cannot be stamped"),
            })?;
        messages.push((ns, IMU, bytes));
    }

    for r in trial.rssi {
        let ns = ns_of(r.t_s);
        let bytes = match options.rssi_layout {
            RssiLayout::BleScan => {
                let readings: Vec<_> = r
                    .rssi
                    .iter()
                    .map(|(id, dbm)| json!({"anchor_id": id, "rssi": dbm, "packets": 1}))
                    .collect();
                enc.encode(
                    BLE_SCAN_TYPE,
                    &json!({"header": header(ns, "base_link"), "readings": readings}),
                )?
            }
            RssiLayout::JsonString => {
                let text = serde_json::to_string(&r.rssi).unwrap_or_default();
                enc.encode("std_msgs/msg/String", &json!({"data": text}))?
            }
        };
        messages.push((ns, RSSI, bytes));
    }

    let track = robot_track(trial.replay, &trial.robot, end_s);
    let moving = |k: usize| {
        k + 1 < track.len() && {
            let (a, b) = (track[k], track[k + 1]);
            (b.x - a.x).hypot(b.y - a.y) > 0.0
        }
    };
    for (k, p) in track.iter().enumerate() {
        let ns = ns_of(p.t_s);
        let pose = json!({
            "position": {"x": p.x, "y": p.y, "z": 0.0},
            "orientation": quaternion(p.yaw),
        });
        let speed = if moving(k) {
            trial.robot.speed_m_s
        } else {
            0.0
        };
        let odom = json!({
            "header": header(ns, "odom"),
            "child_frame_id": "base_link",
            "pose": {"pose": pose},
            "twist": {"twist": {"linear": {"x": speed}}},
        });
        messages.push((ns, ODOM, enc.encode("nav_msgs/msg/Odometry", &odom)?));
        let mut transforms = vec![json!({
            "header": header(ns, "odom"),
            "child_frame_id": "base_link",
            "transform": {
                "translation": {"x": p.x, "y": p.y, "z": 0.0},
                "rotation": quaternion(p.yaw),
            },
        })];
        // map → odom (identity: the simulated robot does not drift), once a second.
        if (p.t_s * 1e9).round() as i64 % 1_000_000_000 == 0 {
            transforms.push(json!({
                "header": header(ns, "map"),
                "child_frame_id": "odom",
                "transform": {"rotation": {"w": 1.0}},
            }));
        }
        messages.push((
            ns,
            TF,
            enc.encode("tf2_msgs/msg/TFMessage", &json!({"transforms": transforms}))?,
        ));
    }

    let mut jpegs: HashMap<String, Rc<Vec<u8>>> = HashMap::new();
    let image_enc = enc.get("sensor_msgs/msg/CompressedImage")?;
    for (t, key) in &frames {
        let jpeg = match jpegs.get(key) {
            Some(j) => j.clone(),
            None => {
                let j = Rc::new(jpeg_of(key)?);
                jpegs.insert(key.clone(), j.clone());
                j
            }
        };
        let ns = ns_of(*t);
        let mut v = image_enc
            .value_from_json(&json!({"header": header(ns, "camera"), "format": "jpeg"}))?;
        image_enc.set_field(&mut v, "data", Value::Bytes(jpeg.to_vec()))?;
        messages.push((ns, CAMERA, image_enc.encode(&v)?));
    }

    let mut bag = PendingBag {
        enc,
        topics: Vec::new(),
        messages,
    };
    for (name, type_name, latched) in specs {
        bag.topic(name, type_name, latched);
    }
    Ok(bag)
}

/// What the run adds to its recording.
pub struct RunToRecord<'a> {
    pub replay: &'a Replay,
    pub truth: Truth,
    /// Scenario time 0, ns since the epoch (the input recording's, or [`RECORDING_EPOCH_NS`]).
    pub origin_ns: i64,
}

/// Where the run recording's input topics come from.
pub enum Passthrough<'a> {
    /// A scenario folder: its trial recording, as [`write_recording`] makes it.
    Trial(&'a TrialToRecord<'a>, &'a RecordingOptions),
    /// A recording: every topic of it, message for message.
    Bag(&'a Path),
    /// Falltool's own topics only.
    None,
}

/// The topics falltool adds to a run's recording.
pub const RUN_TOPICS: [(&str, &str); 7] = [
    ("/falltool/fall_probability", "std_msgs/msg/Float32"),
    ("/falltool/events", "rcl_interfaces/msg/Log"),
    (
        "/falltool/estimate",
        "geometry_msgs/msg/PoseWithCovarianceStamped",
    ),
    ("/falltool/plan", "nav_msgs/msg/Path"),
    ("/falltool/markers", "visualization_msgs/msg/MarkerArray"),
    ("/falltool/detections", "vision_msgs/msg/Detection2DArray"),
    (
        "/falltool/annotations",
        "foxglove_msgs/msg/ImageAnnotations",
    ),
];

/// The topics of `path` copied into `bag`, with their definitions.
fn pass_bag_through(bag: &mut PendingBag, path: &Path) -> Result<(), BagError> {
    let source = Bag::open(path)?;
    let mut slots = HashMap::new();
    for t in &source.topics {
        let (reg, _) = crate::bag::msgdef::resolve(&t.type_name, t.definition.as_deref())?;
        for (name, def) in reg.types {
            bag.enc.reg.types.entry(name).or_insert(def);
        }
        let latched = matches!(
            t.name.as_str(),
            "/map" | "/tf_static" | "/falltool/scenario"
        );
        slots.insert(t.name.clone(), bag.topic(&t.name, &t.type_name, latched));
    }
    let names: Vec<&str> = source.topics.iter().map(|t| t.name.as_str()).collect();
    source.for_each_message(&names, |m| -> Result<(), BagError> {
        bag.messages
            .push((m.log_time_ns, slots[m.topic], m.data.to_vec()));
        Ok(())
    })
}

fn pose_json(x: f64, y: f64) -> serde_json::Value {
    json!({"position": {"x": x, "y": y}, "orientation": {"w": 1.0}})
}

fn sphere(
    ns_name: &str,
    id: i64,
    stamp: i64,
    (x, y): (f64, f64),
    rgb: [f64; 3],
) -> serde_json::Value {
    json!({
        "header": header(stamp, "map"),
        "ns": ns_name,
        "id": id,
        "type": 2,
        "action": 0,
        "pose": pose_json(x, y),
        "scale": {"x": 0.3, "y": 0.3, "z": 0.3},
        "color": {"r": rgb[0], "g": rgb[1], "b": rgb[2], "a": 1.0},
    })
}

/// Writes a run as a recording: the input topics (unless [`Passthrough::None`]) and
/// [`RUN_TOPICS`]: each window's fall probability at its last sample, every stage event as a
/// log line, the estimate, the planned path, the true and estimated positions as markers, and
/// each judged frame's detections stamped with the frame's own time.
pub fn write_run(
    folder: &Path,
    run: &RunToRecord,
    passthrough: Passthrough,
    storage: Storage,
    compression: ChunkCompression,
) -> Result<PathBuf, RecordingError> {
    let mut bag = match passthrough {
        Passthrough::Trial(trial, options) => trial_messages(trial, options)?,
        Passthrough::Bag(path) => {
            let mut bag = PendingBag::new(recording_registry());
            pass_bag_through(&mut bag, path)?;
            bag
        }
        Passthrough::None => PendingBag::new(recording_registry()),
    };
    let at = |t_s: f64| run.origin_ns + (t_s * 1e9).round() as i64;
    let slots: Vec<usize> = RUN_TOPICS
        .iter()
        .map(|(name, type_name)| bag.topic(name, type_name, false))
        .collect();
    let [
        probability,
        events,
        estimate,
        plan,
        markers,
        detections,
        annotations,
    ] = slots[..]
    else {
        unreachable!("seven run topics")
    };
    for w in &run.replay.scores {
        bag.push(
            at(w.end_s),
            probability,
            "std_msgs/msg/Float32",
            &json!({"data": w.fall_probability}),
        )?;
    }
    for e in &run.replay.events {
        let ns = at(e.time_s);
        // rcl_interfaces/Log levels: INFO 20, WARN 30.
        let level = if matches!(e.event.as_str(), "alert" | "failed" | "dropped") {
            30
        } else {
            20
        };
        bag.push(
            ns,
            events,
            "rcl_interfaces/msg/Log",
            &json!({
                "stamp": time_json(ns),
                "level": level,
                "name": format!("falltool.{}", e.stage),
                "msg": format!("{} {}", e.event, e.details),
            }),
        )?;
        if e.stage == "localizer" && e.event == "position" {
            let p = &e.details["estimate"];
            let (x, y) = (p[0].as_f64().unwrap_or(0.0), p[1].as_f64().unwrap_or(0.0));
            bag.push(
                ns,
                estimate,
                "geometry_msgs/msg/PoseWithCovarianceStamped",
                &json!({"header": header(ns, "map"), "pose": {"pose": pose_json(x, y)}}),
            )?;
            let mut list = vec![sphere("estimate", 0, ns, (x, y), [1.0, 0.2, 0.2])];
            if let Some(truth) = run.truth.position {
                list.push(sphere("truth", 1, ns, truth, [0.2, 0.8, 0.2]));
            }
            bag.push(
                ns,
                markers,
                "visualization_msgs/msg/MarkerArray",
                &json!({"markers": list}),
            )?;
        }
    }
    for trip in &run.replay.trips {
        let Some(p) = &trip.plan else { continue };
        let dispatched = run.replay.events.iter().find(|e| {
            e.stage == "navigation" && e.details["trigger"].as_u64() == Some(trip.trigger as u64)
        });
        let ns = at(dispatched.map_or(0.0, |e| e.time_s));
        let poses: Vec<_> = p
            .waypoints
            .iter()
            .map(|&(x, y)| json!({"header": header(ns, "map"), "pose": pose_json(x, y)}))
            .collect();
        bag.push(
            ns,
            plan,
            "nav_msgs/msg/Path",
            &json!({"header": header(ns, "map"), "poses": poses}),
        )?;
    }
    for f in &run.replay.frames {
        let ns = at(f.time_s);
        let list: Vec<_> = f
            .judgement
            .detections
            .iter()
            .map(|d| {
                let [x0, y0, x1, y1] = d.xyxy.map(f64::from);
                json!({
                    "header": header(ns, "camera"),
                    "results": [{"hypothesis": {"class_id": d.class_name, "score": f64::from(d.score)}}],
                    "bbox": {
                        "center": {"position": {"x": (x0 + x1) / 2.0, "y": (y0 + y1) / 2.0}},
                        "size_x": x1 - x0,
                        "size_y": y1 - y0,
                    },
                })
            })
            .collect();
        bag.push(
            ns,
            detections,
            "vision_msgs/msg/Detection2DArray",
            &json!({"header": header(ns, "camera"), "detections": list}),
        )?;
        // The boxes as Foxglove draws them over the frame with the same stamp: red on a frame
        // judged fallen, green otherwise, each labelled with its class and score.
        let rgb = if f.judgement.verdict == super::FrameVerdict::Fallen {
            [1.0, 0.1, 0.1]
        } else {
            [0.1, 0.9, 0.1]
        };
        let color = json!({"r": rgb[0], "g": rgb[1], "b": rgb[2], "a": 1.0});
        let (mut boxes, mut labels) = (Vec::new(), Vec::new());
        for d in &f.judgement.detections {
            let [x0, y0, x1, y1] = d.xyxy.map(f64::from);
            let corner = |x: f64, y: f64| json!({"x": x, "y": y});
            boxes.push(json!({
                "timestamp": time_json(ns),
                "type": 2,
                "points": [corner(x0, y0), corner(x1, y0), corner(x1, y1), corner(x0, y1)],
                "outline_color": color,
                "thickness": 2.0,
            }));
            labels.push(json!({
                "timestamp": time_json(ns),
                "position": corner(x0, y0),
                "text": format!("{} {:.2}", d.class_name, d.score),
                "font_size": 14.0,
                "text_color": {"r": 1.0, "g": 1.0, "b": 1.0, "a": 1.0},
                "background_color": color,
            }));
        }
        bag.push(
            ns,
            annotations,
            "foxglove_msgs/msg/ImageAnnotations",
            &json!({"points": boxes, "texts": labels}),
        )?;
    }
    Ok(bag.write(folder, storage, compression)?)
}

/// The recordings under `root`: `root` itself when it is a bag (a folder with
/// `metadata.yaml`, an `.mcap` or a `.db3` file), else every bag directly inside it, in name
/// order.
pub fn recording_paths(root: &Path) -> Result<Vec<PathBuf>, RecordingError> {
    let is_bag_file = |p: &Path| {
        p.is_file() && matches!(p.extension().and_then(|e| e.to_str()), Some("mcap" | "db3"))
    };
    let is_bag = |p: &Path| is_bag_file(p) || p.join("metadata.yaml").is_file();
    if is_bag(root) {
        return Ok(vec![root.to_path_buf()]);
    }
    let entries = std::fs::read_dir(root).map_err(|source| {
        RecordingError::Bag(BagError::Io {
            path: root.to_path_buf(),
            source,
        })
    })?;
    let mut found: Vec<PathBuf> = entries
        .filter_map(Result::ok)
        .map(|e| e.path())
        .filter(|p| is_bag(p))
        .collect();
    found.sort();
    if found.is_empty() {
        return Err(RecordingError::Recording {
            bag: root.to_path_buf(),
            why: "is neither a bag (a folder with metadata.yaml, an .mcap or .db3 file) nor a \
                  folder of bags"
                .into(),
        });
    }
    Ok(found)
}

/// Where the RSSI reports are in the recording's messages.
#[derive(Debug, Clone, Serialize)]
pub struct RssiSource {
    pub topic: String,
    /// Field paths of the anchor id and dBm (`readings[].anchor_id`); unused for a
    /// `std_msgs/msg/String` topic, whose data is a JSON object of dBm by anchor id.
    pub id_field: String,
    pub value_field: String,
    pub stamp_field: String,
}

/// Which topics to read.
#[derive(Debug, Clone, Serialize)]
pub struct RecordingTopics {
    pub imu: String,
    pub rssi: RssiSource,
    /// `None`: the recording holds no robot (it is simulated).
    pub odom: Option<String>,
    /// Where map → odom is (the SLAM drift); `None`: map = odom.
    pub tf: Option<String>,
    pub map_frame: String,
    pub odom_frame: String,
    /// `None`: the map comes from elsewhere.
    pub map: Option<String>,
    pub camera: String,
    pub scenario: Option<String>,
}

/// A recording, read.
pub struct RecordedTrial {
    pub stream: ImuStream,
    /// Scenario time 0 (the first IMU stamp), ns since the epoch.
    pub origin_ns: i64,
    pub rssi: Vec<RssiSample>,
    pub track: Option<Vec<TrackPose>>,
    pub grid: Option<OccupancyGrid>,
    /// `(time, key)` of every camera frame, and the encoded frames by key.
    pub frames: Vec<(f64, String)>,
    pub images: HashMap<String, Rc<[u8]>>,
    pub info: Option<RecordingInfo>,
    /// Messages read per topic.
    pub messages: BTreeMap<String, usize>,
}

struct TopicReader {
    name: String,
    decoder: crate::bag::Decoder,
}

fn open_topic(
    bag: &Bag,
    path: &Path,
    topic: &str,
    expected: &[&str],
) -> Result<TopicReader, RecordingError> {
    let t = bag.topic(topic)?;
    let found = crate::bag::msgdef::normalise_type_name(&t.type_name);
    if !expected.is_empty() && !expected.contains(&found.as_str()) {
        return Err(RecordingError::WrongType {
            bag: path.to_path_buf(),
            topic: topic.to_string(),
            found,
            expected: expected.join(" or "),
        });
    }
    let (decoder, _) = bag.decoder(topic)?;
    Ok(TopicReader {
        name: topic.to_string(),
        decoder,
    })
}

fn field(reader: &TopicReader, path: &str) -> Result<FieldPath, BagError> {
    FieldPath::compile(&reader.decoder, path)
}

/// The shortest decimal that rounds to the `float32` a map's resolution travels as: what the
/// map's YAML said (0.05, not 0.0500000007).
fn resolution_of(v: f64) -> f64 {
    format!("{}", v as f32).parse().unwrap_or(v)
}

/// Reads a trial recording: the IMU stream resampled from its stamps onto its own rate, the
/// RSSI reports, and (where the recording holds them) the robot's poses, the map, the camera
/// frames and falltool's scenario record.
pub fn read_recording(
    path: &Path,
    topics: &RecordingTopics,
) -> Result<RecordedTrial, RecordingError> {
    let bag = Bag::open(path)?;
    let msg_err = |topic: &str, index: usize, stamp_ns: i64, why: String| RecordingError::Message {
        bag: path.to_path_buf(),
        topic: topic.to_string(),
        index,
        stamp_ns,
        why,
    };
    let has = |t: &Option<String>| t.as_ref().filter(|t| bag.topic(t).is_ok()).cloned();

    let imu = open_topic(&bag, path, &topics.imu, &["sensor_msgs/msg/Imu"])?;
    let imu_f = [
        field(&imu, "linear_acceleration.x")?,
        field(&imu, "linear_acceleration.y")?,
        field(&imu, "linear_acceleration.z")?,
        field(&imu, "angular_velocity.x")?,
        field(&imu, "angular_velocity.y")?,
        field(&imu, "angular_velocity.z")?,
    ];
    let imu_stamp = field(&imu, "header.stamp")?;
    let rssi = open_topic(&bag, path, &topics.rssi.topic, &[])?;
    let rssi_is_json = rssi.decoder.root().name == "std_msgs/msg/String";
    let rssi_f = if rssi_is_json {
        None
    } else {
        let id = field(&rssi, &topics.rssi.id_field)?;
        let value = field(&rssi, &topics.rssi.value_field)?;
        if id.is_each() != value.is_each() {
            return Err(BagError::BadPath {
                path: format!("{} / {}", topics.rssi.id_field, topics.rssi.value_field),
                why: "the anchor-id and RSSI fields must both use `[]` or neither".into(),
            }
            .into());
        }
        Some((id, value, field(&rssi, &topics.rssi.stamp_field)?))
    };
    let odom = has(&topics.odom);
    if let Some(t) = &odom {
        open_topic(&bag, path, t, &["nav_msgs/msg/Odometry"])?;
    }
    let tf = has(&topics.tf);
    if let Some(t) = &tf {
        open_topic(&bag, path, t, &["tf2_msgs/msg/TFMessage"])?;
    }
    // The robot's poses come from the survey's own extractor, fed from this one pass.
    let mut pose_extractor = odom
        .as_ref()
        .map(|odom| {
            Extractor::new(
                &bag,
                &ExtractSpec {
                    odom_topic: odom.clone(),
                    tf_topic: tf.clone(),
                    map_frame: topics.map_frame.clone(),
                    odom_frame: topics.odom_frame.clone(),
                    rssi: None,
                },
            )
        })
        .transpose()?;
    let pose_topics = pose_extractor
        .as_ref()
        .map(Extractor::topics)
        .unwrap_or_default();
    let map = has(&topics.map)
        .map(|t| open_topic(&bag, path, &t, &["nav_msgs/msg/OccupancyGrid"]))
        .transpose()?;
    let camera = has(&Some(topics.camera.clone()))
        .map(|t| open_topic(&bag, path, &t, &["sensor_msgs/msg/CompressedImage"]))
        .transpose()?;
    let scenario = has(&topics.scenario)
        .map(|t| open_topic(&bag, path, &t, &["std_msgs/msg/String"]))
        .transpose()?;

    let mut imu_rows: Vec<(i64, [f64; 6])> = Vec::new();
    let mut rssi_rows: Vec<(i64, BTreeMap<String, f64>)> = Vec::new();
    let mut grid = None;
    let mut frames: Vec<(i64, Vec<u8>)> = Vec::new();
    let mut info = None;
    let mut counts: BTreeMap<String, usize> = BTreeMap::new();
    let mut names: Vec<&str> = vec![&imu.name, &rssi.name];
    for t in [&map, &camera, &scenario].into_iter().flatten() {
        names.push(&t.name);
    }
    names.extend(pose_topics.iter().map(String::as_str));
    bag.for_each_message(&names, |m| -> Result<(), RecordingError> {
        if let Some(poses) = pose_extractor.as_mut()
            && poses.push(&m)?
        {
            return Ok(());
        }
        let index = {
            let c = counts.entry(m.topic.to_string()).or_default();
            *c += 1;
            *c - 1
        };
        let decode = |r: &TopicReader| {
            r.decoder
                .decode(m.data)
                .map_err(|e| msg_err(m.topic, index, m.log_time_ns, e.to_string()))
        };
        if m.topic == imu.name {
            let v = decode(&imu)?;
            let stamp = imu_stamp
                .get_one(&v)
                .and_then(stamp_ns)
                .unwrap_or(m.log_time_ns);
            let mut row = [0.0; 6];
            for (k, f) in imu_f.iter().enumerate() {
                let x = f.get_one(&v).and_then(Value::as_f64).unwrap_or(f64::NAN);
                if !x.is_finite() {
                    return Err(msg_err(
                        m.topic,
                        index,
                        stamp,
                        format!("{} is {x}, not a finite number", f.text()),
                    ));
                }
                row[k] = x;
            }
            if let Some((last, _)) = imu_rows.last()
                && stamp <= *last
            {
                return Err(msg_err(
                    m.topic,
                    index,
                    stamp,
                    format!("the stamp does not increase (the previous message's is {last} ns)"),
                ));
            }
            imu_rows.push((stamp, row));
        } else if m.topic == rssi.name {
            let v = decode(&rssi)?;
            let (stamp, readings) = match &rssi_f {
                None => {
                    let Value::Struct(f) = &v else { return Ok(()) };
                    let Some(Value::Str(text)) = f.first() else {
                        return Ok(());
                    };
                    let parsed: BTreeMap<String, Option<f64>> = serde_json::from_str(text)
                        .map_err(|e| {
                            msg_err(
                                m.topic,
                                index,
                                m.log_time_ns,
                                format!("data is not a JSON object of dBm by anchor id: {e}"),
                            )
                        })?;
                    let readings = parsed
                        .into_iter()
                        .filter_map(|(id, dbm)| dbm.filter(|d| d.is_finite()).map(|d| (id, d)))
                        .collect();
                    (m.log_time_ns, readings)
                }
                Some((id, value, stamp)) => {
                    let stamp = stamp
                        .get_one(&v)
                        .and_then(stamp_ns)
                        .unwrap_or(m.log_time_ns);
                    let mut sums: BTreeMap<String, (f64, usize)> = BTreeMap::new();
                    for (i, x) in id.get(&v).into_iter().zip(value.get(&v)) {
                        if let (Some(i), Some(x)) = (i.as_id(), x.as_f64())
                            && x.is_finite()
                        {
                            let e = sums.entry(i).or_default();
                            e.0 += x;
                            e.1 += 1;
                        }
                    }
                    let readings = sums
                        .into_iter()
                        .map(|(id, (sum, n))| (id, sum / n as f64))
                        .collect();
                    (stamp, readings)
                }
            };
            rssi_rows.push((stamp, readings));
        } else if let Some(r) = map.as_ref().filter(|r| r.name == m.topic) {
            let v = decode(r)?;
            let num = |p: &str| {
                FieldPath::compile(&r.decoder, p)
                    .ok()
                    .and_then(|f| f.get_one(&v).and_then(Value::as_f64))
                    .unwrap_or(0.0)
            };
            let q = [
                num("info.origin.orientation.x"),
                num("info.origin.orientation.y"),
                num("info.origin.orientation.z"),
                num("info.origin.orientation.w"),
            ];
            let yaw = crate::align::Transform::new([0.0; 3], q).yaw();
            let data = FieldPath::compile(&r.decoder, "data")
                .ok()
                .and_then(|f| f.get_one(&v).cloned());
            let cells: Vec<i8> = match data {
                Some(Value::Array(a)) => {
                    a.iter().map(|c| c.as_f64().unwrap_or(-1.0) as i8).collect()
                }
                Some(Value::Bytes(b)) => b.iter().map(|&c| c as i8).collect(),
                _ => Vec::new(),
            };
            let (width, height) = (num("info.width") as usize, num("info.height") as usize);
            if cells.len() != width * height {
                return Err(msg_err(
                    m.topic,
                    index,
                    m.log_time_ns,
                    format!("{} cells for a {width} × {height} map", cells.len()),
                ));
            }
            grid = Some(OccupancyGrid {
                width,
                height,
                resolution: resolution_of(num("info.resolution")),
                origin: [
                    num("info.origin.position.x"),
                    num("info.origin.position.y"),
                    yaw,
                ],
                data: cells,
            });
        } else if let Some(r) = camera.as_ref().filter(|r| r.name == m.topic) {
            let v = decode(r)?;
            let stamp = FieldPath::compile(&r.decoder, "header.stamp")
                .ok()
                .and_then(|f| f.get_one(&v).and_then(stamp_ns))
                .unwrap_or(m.log_time_ns);
            let format = match FieldPath::compile(&r.decoder, "format")
                .ok()
                .and_then(|f| f.get_one(&v).cloned())
            {
                Some(Value::Str(s)) => s,
                _ => String::new(),
            };
            // image_transport writes "jpeg", "png" or "rgb8; jpeg compressed bgr8".
            let known = ["jpeg", "jpg", "png"];
            if !format
                .split([';', ' '])
                .any(|w| known.contains(&w.trim().to_ascii_lowercase().as_str()))
            {
                return Err(msg_err(
                    m.topic,
                    index,
                    stamp,
                    format!("image format {format:?} is not jpeg or png"),
                ));
            }
            let data = match FieldPath::compile(&r.decoder, "data")
                .ok()
                .and_then(|f| f.get_one(&v).cloned())
            {
                Some(Value::Bytes(b)) => b,
                _ => Vec::new(),
            };
            frames.push((stamp, data));
        } else if let Some(r) = scenario.as_ref().filter(|r| r.name == m.topic) {
            let v = decode(r)?;
            if let Value::Struct(f) = &v
                && let Some(Value::Str(text)) = f.first()
            {
                let parsed: RecordingInfo = serde_json::from_str(text).map_err(|e| {
                    msg_err(
                        m.topic,
                        index,
                        m.log_time_ns,
                        format!("not a falltool scenario record: {e}"),
                    )
                })?;
                if parsed.format != RECORDING_FORMAT {
                    return Err(msg_err(
                        m.topic,
                        index,
                        m.log_time_ns,
                        format!("format {:?}, expected {RECORDING_FORMAT:?}", parsed.format),
                    ));
                }
                info = Some(parsed);
            }
        }
        Ok(())
    })?;

    let Some(&(origin_ns, _)) = imu_rows.first() else {
        return Err(RecordingError::Recording {
            bag: path.to_path_buf(),
            why: format!("no messages on the IMU topic {}", topics.imu),
        });
    };
    let stream = resample_imu(&imu_rows, origin_ns);
    let secs = |ns: i64| (ns - origin_ns) as f64 / 1e9;
    rssi_rows.sort_by_key(|r| r.0);
    let rssi = rssi_rows
        .into_iter()
        .map(|(ns, rssi)| RssiSample {
            t_s: secs(ns),
            rssi,
        })
        .collect();
    let track = match pose_extractor {
        Some(extractor) => {
            let poses = robot_poses(extractor.finish());
            (!poses.is_empty()).then(|| {
                poses
                    .into_iter()
                    .map(|(ns, p)| TrackPose { t_s: secs(ns), ..p })
                    .collect()
            })
        }
        None => None,
    };
    frames.sort_by_key(|f| f.0);
    let mut images = HashMap::new();
    let mut frame_list = Vec::with_capacity(frames.len());
    for (k, (ns, bytes)) in frames.into_iter().enumerate() {
        let key = format!("{}#{k}", topics.camera);
        images.insert(key.clone(), Rc::<[u8]>::from(bytes));
        frame_list.push((secs(ns), key));
    }
    Ok(RecordedTrial {
        stream,
        origin_ns,
        rssi,
        track,
        grid,
        frames: frame_list,
        images,
        info,
        messages: counts,
    })
}

/// The robot's map-frame poses, by `header.stamp`: (map → odom) ∘ (odom → base_link), with
/// the newest map → odom transform on the TF topic at or before each odometry stamp (none yet:
/// identity).
fn robot_poses(ex: Extracted) -> Vec<(i64, TrackPose)> {
    let mut drift = ex.drift;
    drift.sort_by_key(|d| d.stamp_ns);
    let mut poses: Vec<(i64, TrackPose)> = ex
        .odom
        .iter()
        .map(|o| {
            let k = drift.partition_point(|d| d.stamp_ns <= o.stamp_ns);
            let pose = match k.checked_sub(1) {
                Some(k) => drift[k].transform.compose(&o.transform),
                None => o.transform,
            };
            (
                o.stamp_ns,
                TrackPose {
                    t_s: 0.0,
                    x: pose.translation[0],
                    y: pose.translation[1],
                    yaw: pose.yaw(),
                },
            )
        })
        .collect();
    poses.sort_by_key(|p| p.0);
    poses
}

/// The IMU messages as a uniform stream in SisFall's units (g, °/s), at the rate their median
/// stamp interval gives, linearly interpolated from the stamps (as sisfall-prep's linear
/// resampling does): equal to the samples when the stamps are uniform.
fn resample_imu(rows: &[(i64, [f64; 6])], origin_ns: i64) -> ImuStream {
    let mut gaps: Vec<i64> = rows.windows(2).map(|w| w[1].0 - w[0].0).collect();
    gaps.sort_unstable();
    let period_ns = gaps
        .get(gaps.len() / 2)
        .copied()
        .unwrap_or(5_000_000)
        .max(1) as f64;
    let rate_hz = 1e9 / period_ns;
    let last = rows[rows.len() - 1].0 - origin_ns;
    let n = (last as f64 / period_ns + 1e-6).floor() as usize + 1;
    let mut channels: [Vec<f64>; 6] = std::array::from_fn(|_| Vec::with_capacity(n));
    let mut k = 0;
    for i in 0..n {
        let t = i as f64 * period_ns;
        while k + 1 < rows.len() && ((rows[k + 1].0 - origin_ns) as f64) <= t {
            k += 1;
        }
        let (t0, a) = ((rows[k].0 - origin_ns) as f64, &rows[k].1);
        let sample: [f64; 6] = if k + 1 < rows.len() && t > t0 {
            let (t1, b) = ((rows[k + 1].0 - origin_ns) as f64, &rows[k + 1].1);
            let f = (t - t0) / (t1 - t0);
            std::array::from_fn(|c| a[c] + f * (b[c] - a[c]))
        } else {
            *a
        };
        for c in 0..3 {
            channels[c].push(sample[c] / STANDARD_GRAVITY);
            channels[c + 3].push(sample[c + 3].to_degrees());
        }
    }
    ImuStream { rate_hz, channels }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ble_scan_definition_parses_and_encodes() {
        let reg = recording_registry();
        let e = Encoder::new(reg.clone(), BLE_SCAN_TYPE).unwrap();
        let v = e
            .value_from_json(&json!({"readings": [{"anchor_id": "a", "rssi": -60.5}]}))
            .unwrap();
        let bytes = e.encode(&v).unwrap();
        let d = crate::bag::Decoder::new(reg, BLE_SCAN_TYPE).unwrap();
        assert_eq!(d.decode(&bytes).unwrap(), v);
    }

    #[test]
    fn uniform_stamps_resample_to_the_samples_themselves() {
        let rows: Vec<(i64, [f64; 6])> = (0..5)
            .map(|i| {
                (
                    1_000 + i * 5_000_000,
                    [i as f64 * STANDARD_GRAVITY, 0.0, 0.0, 0.0, 0.0, 1.0],
                )
            })
            .collect();
        let s = resample_imu(&rows, 1_000);
        assert_eq!(s.rate_hz, 200.0);
        assert_eq!(s.len(), 5);
        for i in 0..5 {
            assert!((s.channels[0][i] - i as f64).abs() < 1e-12);
            assert!((s.channels[5][i] - 1f64.to_degrees()).abs() < 1e-12);
        }
        // A late stamp is interpolated onto the grid.
        let mut late = rows.clone();
        late[2].0 += 2_500_000;
        let s = resample_imu(&late, 1_000);
        // At 10 ms, between 5 ms (1 g) and 12.5 ms (2 g).
        assert!(
            (s.channels[0][2] - (1.0 + 5.0 / 7.5)).abs() < 1e-9,
            "{}",
            s.channels[0][2]
        );
    }

    /// A minimal recording: IMU, JSON RSSI, odometry at x = 1 m and a map → odom drift of
    /// +2 m in x from 1 s on.
    fn drifting_bag(folder: &Path) {
        let reg = builtin_registry();
        let mut w =
            BagWriter::create(folder, Storage::Mcap, ChunkCompression::Lz4, reg.clone()).unwrap();
        let mut topic = |name: &str, t: &str| {
            w.add_topic(TopicSpec {
                name: name.into(),
                type_name: t.into(),
                latched: false,
            })
            .unwrap()
        };
        let (imu, rssi, odom, tf) = (
            topic("/imu", "sensor_msgs/msg/Imu"),
            topic("/rssi", "std_msgs/msg/String"),
            topic("/odom", "nav_msgs/msg/Odometry"),
            topic("/tf", "tf2_msgs/msg/TFMessage"),
        );
        let mut enc = Encoders::new(reg);
        let t0 = RECORDING_EPOCH_NS;
        for i in 0..3 {
            let ns = t0 + i * 1_000_000_000;
            let m = enc
                .encode("sensor_msgs/msg/Imu", &json!({"header": header(ns, "imu")}))
                .unwrap();
            w.write(imu, ns, &m).unwrap();
            let m = enc
                .encode("std_msgs/msg/String", &json!({"data": "{\"a\": -60}"}))
                .unwrap();
            w.write(rssi, ns, &m).unwrap();
            let m = enc
                .encode(
                    "nav_msgs/msg/Odometry",
                    &json!({"header": header(ns, "odom"), "child_frame_id": "base_link",
                            "pose": {"pose": pose_json(1.0, 0.0)}}),
                )
                .unwrap();
            w.write(odom, ns, &m).unwrap();
        }
        let drift = json!({"transforms": [{"header": header(t0 + 1_000_000_000, "map"),
            "child_frame_id": "odom",
            "transform": {"translation": {"x": 2.0}, "rotation": {"w": 1.0}}}]});
        let m = enc.encode("tf2_msgs/msg/TFMessage", &drift).unwrap();
        w.write(tf, t0 + 1_000_000_000, &m).unwrap();
        w.finish().unwrap();
    }

    #[test]
    fn recorded_poses_are_odometry_composed_with_the_drift() {
        let dir = tempfile::tempdir().unwrap();
        let bag = dir.path().join("b");
        drifting_bag(&bag);
        let topics = RecordingTopics {
            imu: "/imu".into(),
            rssi: RssiSource {
                topic: "/rssi".into(),
                id_field: String::new(),
                value_field: String::new(),
                stamp_field: String::new(),
            },
            odom: Some("/odom".into()),
            tf: Some("/tf".into()),
            map_frame: "map".into(),
            odom_frame: "odom".into(),
            map: None,
            camera: "/camera".into(),
            scenario: None,
        };
        let trial = read_recording(&bag, &topics).unwrap();
        let xs: Vec<(f64, f64)> = trial.track.unwrap().iter().map(|p| (p.t_s, p.x)).collect();
        // Before the first drift transform, map = odom; from it on, shifted by 2 m.
        assert_eq!(xs, [(0.0, 1.0), (1.0, 3.0), (2.0, 3.0)]);
        // The poses' topics are read in the same pass, but counted as before: not at all.
        let counted: Vec<(&str, usize)> = trial
            .messages
            .iter()
            .map(|(t, &n)| (t.as_str(), n))
            .collect();
        assert_eq!(counted, [("/imu", 3), ("/rssi", 3)]);
        assert_eq!(trial.rssi.len(), 3);
        assert_eq!(trial.rssi[0].rssi["a"], -60.0);
        // 1 Hz IMU: a stream of three samples at 1 Hz.
        assert_eq!((trial.stream.rate_hz, trial.stream.len()), (1.0, 3));
        // Without the TF topic: odometry as it is.
        let plain = RecordingTopics { tf: None, ..topics };
        let trial = read_recording(&bag, &plain).unwrap();
        assert!(trial.track.unwrap().iter().all(|p| p.x == 1.0));
    }

    #[test]
    fn resolution_reads_back_as_the_yaml_decimal() {
        assert_eq!(resolution_of(f64::from(0.05f32)), 0.05);
        assert_eq!(resolution_of(f64::from(0.025f32)), 0.025);
    }
}
