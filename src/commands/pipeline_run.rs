//! `falltool pipeline-run`: replays recorded scenarios through the whole online framework with
//! the models the other subcommands trained.

use std::path::{Path, PathBuf};
use std::time::Instant;

use anyhow::{Context, Result, bail};
use serde::Serialize;

use super::debounce_args::DebounceArgs;
use super::drift_args::DriftArgs;
use super::rssi_args::RssiArgs;
use super::{FileDoc, Outcome, RunContext};
use crate::bag::{BagError, ChunkCompression, Storage};
use crate::fl::FallDetector;
use crate::imu::Preprocessing;
use crate::io::{Manifest, RunOutput};
use crate::localize::Localizer;
use crate::map::planner::PlannerConfig;
use crate::pipeline::recording::{
    Passthrough, RecordingError, RecordingOptions, RecordingTopics, RssiLayout, RssiSource,
    RunToRecord, TrialToRecord, TrialTopics, read_recording, recording_paths, write_recording,
    write_run,
};
use crate::pipeline::report::{RunReport, latency_stats, table};
use crate::pipeline::scenario::{
    RecordingFallbacks, Scenario, ScenarioReader, load_scenarios, unique_names,
};
use crate::pipeline::second_stage;
use crate::pipeline::session::{Session, replay_scenario};
use crate::pipeline::stages::{Models, VisionClasses, VisionRule};
use crate::pipeline::{Replay, ReplayConfig, ReplayParams};
use crate::reliability::Policy;
use crate::vision::backend::BackendChoice;
use crate::vision::classify::{ClassifierKind, SceneClassifier};
use crate::vision::{Detector, DetectorOptions};

pub const FILES: &[FileDoc] = &[
    FileDoc {
        path: "SCENARIO/scenario.json (--scenario)",
        what: "One scenario (or --scenario is a folder of scenario folders, replayed in name \
               order). JSON with: format \"falltool-scenario/1\"; description; map (nav2 \
               map.yaml); imu {packet_s (0.5), rate_hz (200), segments: [{sisfall: raw SisFall \
               trial file | csv: IMU CSV, from_s, to_s}] played one after the other}; rssi (RSSI \
               CSV); robot {start [x, y], speed_m_s, timeout_s (300)}; camera {frames: frames \
               CSV | viewpoints: {approach: [images], arrival: [images]} or a folder with \
               approach/ and arrival/ subfolders}; obstacles [[x0, y0, x1, y1], …] (segments \
               the map does not show, e.g. a closed door, marked occupied); emergency_contact {name, phone, relation}; \
               truth {fall, fall_time_s, position [x, y]}. Paths are relative to the scenario \
               folder; a path starting with shared: is relative to --shared. Unknown keys are \
               errors.",
    },
    FileDoc {
        path: "BAG (--bag)",
        what: "A trial recording: a rosbag2 folder, an .mcap or .db3 file, or a folder of them \
               (one scenario each, in name order). Read: --imu-topic (sensor_msgs/msg/Imu, m/s² \
               and rad/s, resampled from header.stamp onto its median rate; scenario time 0 is \
               the first IMU stamp), --rssi-topic (field paths --rssi-id-field and \
               --rssi-value-field, or a std_msgs/msg/String of JSON {anchor id: dBm}), \
               --odom-topic (nav_msgs/msg/Odometry: the robot's recorded poses; without it the \
               robot is simulated from --robot-start), --map-topic or --map, --camera-topic \
               (sensor_msgs/msg/CompressedImage, jpeg or png) and --scenario-topic (falltool's \
               JSON record of the name, packet size, robot, emergency contact and ground truth; \
               without it the trial is scored as one without a fall). Definitions come from the \
               bag, else built-in ones.",
    },
    FileDoc {
        path: "OUT/recordings/STORAGE/NAME/ (--record)",
        what: "Each scenario folder as a trial recording (rosbag2, mcap with zstd chunks or \
               sqlite3): /imu (sensor_msgs/msg/Imu at the stream's rate, m/s², rad/s, no \
               orientation), /ble_scan (ble_survey_msgs/msg/BleScan, or std_msgs/msg/String \
               JSON with --rssi-layout json-string), /odom and /tf (the robot at its station and \
               on each trip the replay drove, 10 Hz and at every vertex and stop; map→odom \
               identity at 1 Hz), /map (latched, with the scenario's obstacles), \
               /camera/image_raw/compressed (JPEG frames the camera shows on each trip), \
               /falltool/scenario (latched). Scenario time 0 is 2026-01-01T00:00:00Z. \
               pipeline-run --bag on it gives the folder's outcome.",
    },
    FileDoc {
        path: "OUT/run/NAME/",
        what: "The run as a recording (--run-storage): the input topics (a folder's trial \
               recording, or every message of the input recording; none with \
               --no-passthrough) and falltool's own: /falltool/fall_probability \
               (std_msgs/msg/Float32 per window, at its last sample), /falltool/events \
               (rcl_interfaces/msg/Log per stage event; WARN for alert, failed, dropped), \
               /falltool/estimate (geometry_msgs/msg/PoseWithCovarianceStamped, map), \
               /falltool/plan (nav_msgs/msg/Path), /falltool/markers \
               (visualization_msgs/msg/MarkerArray: estimate red, truth green), \
               /falltool/detections (vision_msgs/msg/Detection2DArray) and /falltool/annotations \
               (foxglove_msgs/msg/ImageAnnotations: the boxes, red on a frame judged fallen), \
               stamped with the judged frame's own header.stamp.",
    },
    FileDoc {
        path: "IMU CSV",
        what: "Header t_s,acc_x_g,acc_y_g,acc_z_g,gyro_x_dps,gyro_y_dps,gyro_z_dps; one row per \
               sample at imu.rate_hz (g and °/s); timestamps must increase by one sample period.",
    },
    FileDoc {
        path: "RSSI CSV",
        what: "Header t_s,<anchor id>,… (the ids the localizer was trained with); dBm, empty or \
               NaN when not heard; scenario time non-decreasing.",
    },
    FileDoc {
        path: "frames CSV",
        what: "Header t_s,image: camera frames with their scenario time (non-decreasing).",
    },
    FileDoc {
        path: "DETECTOR/ (--detector)",
        what: "fl-sim's model folder (config.json, autoencoder.safetensors, \
               classifier.safetensors), or the fl-sim output folder holding it. Its config gives \
               the preprocessing chain applied to the stream.",
    },
    FileDoc {
        path: "LOCALIZER/ (--localizer)",
        what: "train-localizer's model folder (localizer.json, model.safetensors), or the \
               train-localizer output folder holding it.",
    },
    FileDoc {
        path: "MODEL.onnx (--vision-model)",
        what: "An end-to-end fallen-person detector (YOLOv8/11 or any head eval-vision reads), \
               or, with --stage2-features or --stage2-model, a COCO detector for the \
               multi-stage vision.",
    },
    FileDoc {
        path: "FEATURES.csv (--stage2-features)",
        what: "eval-vision --multi-stage's OUT/MODEL/features_TRAIN.csv: image,label_fallen \
               (1 fallen, 0 not), then the 13 scene features; both labels must occur. The \
               --stage2-classifier is fitted on it once, at start-up, with --seed.",
    },
    FileDoc {
        path: "classifier_KIND.json (--stage2-model)",
        what: "A second-stage classifier eval-vision --multi-stage fitted and saved as \
               OUT/MODEL/classifier_KIND.json (KIND RandomForest, LogisticRegression, \
               GradientBoosting or SVM), used as saved: its kind is the file's, and it must \
               take the 13 scene features.",
    },
    FileDoc {
        path: "OUT/events.jsonl",
        what: "One JSON object per stage event, in scenario order then time: scenario, time_s \
               (scenario clock), stage (imu, detector, robot, localizer, navigation, vision, \
               decision), event, latency_ms (measured wall-clock time of the stage; the only \
               field that differs between runs), details.",
    },
    FileDoc {
        path: "OUT/labelled_false_positives.jsonl",
        what: "One JSON object per trigger the robot refuted (a person seen not fallen): \
               scenario, trigger_s, label 0 (\"adl\"), and the --n windows that fired it \
               (window_rows × 6 unscaled values each, the detector's channel order), for \
               retraining the detector.",
    },
    FileDoc {
        path: "OUT/summary.json",
        what: "Recall, false alarms (and detector false triggers) per hour of non-fall \
               recording, time-to-alert list, median, 90th percentile and maximum, median \
               localization error, labelled false positives, per-stage counts, every \
               scenario's outcome (triggers, positions, navigation, frame verdicts, decision) \
               and the replay parameters.",
    },
    FileDoc {
        path: "OUT/stages.json",
        what: "The measured per-stage counts (detector tp/fn/tn/fp per scenario, navigation \
               successes/trials per trip, confirmer tp/fn/tn/fp per completed trip) and the \
               measured false triggers per day, as `combine-reliability --input` reads them.",
    },
    FileDoc {
        path: "OUT/timing.json",
        what: "Measured latency per stage (count, median, maximum ms) and model load times.",
    },
    FileDoc {
        path: "OUT/SCENARIO/windows.csv",
        what: "Every classified window: index, start_row, end_s, available_s, \
               fall_probability.",
    },
    FileDoc {
        path: "OUT/SCENARIO/trip-K.png",
        what: "Trip K on the map: robot start, planned path, estimated and true positions.",
    },
    FileDoc {
        path: "OUT/SCENARIO/frames/K-NN-VIEW.png",
        what: "Each frame the vision stage judged on trip K, with its detections (red: fallen).",
    },
    FileDoc {
        path: "OUT/manifest.json",
        what: "Tool version, every parameter, input file sizes and SHA-256, start and end time.",
    },
];

const AFTER_HELP: &str = "\
Examples:
  falltool pipeline-run --scenario sample-data/scenarios --shared ../shared \\
      --detector out/fl --localizer out/localizer --vision-model fall.onnx --out out/pipeline
  falltool pipeline-run --scenario scenarios/fall --policy escalate --min-recall 1 --json ...";

/// Replay recorded scenarios through the online framework and measure it.
///
/// Each scenario's IMU stream is prepared with the detector's own preprocessing chain (as
/// sisfall-prep prepared its training data) and delivered in packets of imu.packet_s; the
/// windows each packet completes are classified, and a trigger fires when --k of the last --n
/// windows have a fall probability ≥ --threshold (then nothing fires for --refractory-s). On a
/// trigger the RSSI reports of the next --rssi-window-s seconds are averaged per anchor and
/// located; the robot plans from its start to the estimate (snapped to the nearest free cell;
/// A* on the occupancy grid with obstacles inflated by --inflation-radius-m) and drives it at
/// its speed; an unreachable goal, or a trip longer than its time-out, is a navigation
/// failure. The vision stage takes frames at --vision-fps while the robot approaches and for
/// --arrival-watch-s after it arrives; --confirm-frames frames showing a fallen person confirm
/// the fall (an alert with the scenario's emergency contact), a person seen not fallen makes
/// the trigger a labelled false positive, and a failure or no person seen is escalated as an
/// unconfirmed alert or dropped, per --policy. Scenario times follow from these rules, not
/// from the wall clock, so outputs are reproducible; measured latencies are logged beside.
/// With many scenarios the run scores recall, false alarms per hour and time to alert, and
/// writes the measured per-stage counts for combine-reliability.
#[derive(Debug, Clone, clap::Args, Serialize)]
#[command(after_help = AFTER_HELP)]
pub struct Args {
    /// A scenario folder (with scenario.json), or a folder of scenario folders.
    #[arg(
        long,
        value_name = "DIR",
        required_unless_present = "bag",
        conflicts_with = "bag"
    )]
    pub scenario: Option<PathBuf>,

    /// A trial recording instead: a rosbag2 folder, an .mcap or .db3 file, or a folder of
    /// them (each replayed as one scenario, in name order).
    #[arg(long, value_name = "BAG")]
    pub bag: Option<PathBuf>,

    #[command(flatten)]
    #[serde(flatten)]
    pub topics: RecordingArgs,

    /// Also write each scenario's trial recording (its inputs and the robot's trips) to
    /// OUT/recordings/STORAGE/NAME/, in these storages (mcap, sqlite3; comma-separated).
    #[arg(
        long,
        value_enum,
        value_delimiter = ',',
        value_name = "STORAGE",
        requires = "scenario"
    )]
    pub record: Vec<StorageArg>,

    /// Storage of the run's own recording, OUT/run/NAME/ (mcap or sqlite3).
    #[arg(long, value_enum, default_value_t = StorageArg::Mcap, value_name = "STORAGE")]
    pub run_storage: StorageArg,

    /// Leave the input topics out of OUT/run/NAME/ (only falltool's own topics).
    #[arg(long)]
    pub no_passthrough: bool,

    /// How the recordings publish RSSI: ble-scan (ble_survey_msgs/msg/BleScan, as
    /// sample-data/ble-bag) or json-string (std_msgs/msg/String with a JSON object).
    #[arg(long, value_enum, default_value_t = RssiLayoutArg::BleScan)]
    pub rssi_layout: RssiLayoutArg,

    /// Output folder.
    #[arg(long, value_name = "DIR")]
    pub out: PathBuf,

    /// Replace an existing --out folder.
    #[arg(long)]
    pub force: bool,

    /// fl-sim's model folder (or its output folder).
    #[arg(long, value_name = "DIR")]
    pub detector: PathBuf,

    /// train-localizer's model folder (or its output folder).
    #[arg(long, value_name = "DIR")]
    pub localizer: PathBuf,

    /// End-to-end fallen-person detector (ONNX).
    #[arg(long, value_name = "FILE")]
    pub vision_model: PathBuf,

    /// Inference engine for the vision model.
    #[arg(long, value_enum, default_value_t = BackendChoice::Auto)]
    pub backend: BackendChoice,

    /// Where `shared:` paths in scenarios point (default: $FALLTOOL_SHARED).
    #[arg(long, value_name = "DIR")]
    pub shared: Option<PathBuf>,

    /// Multi-stage vision (the paper's second configuration): --vision-model is then a COCO
    /// detector, and each frame's person/chair/bed/couch boxes become eval-vision's 13 scene
    /// features, classified by --stage2-classifier trained on this file (eval-vision
    /// --multi-stage writes it as OUT/MODEL/features_TRAIN.csv).
    #[arg(long, value_name = "CSV")]
    pub stage2_features: Option<PathBuf>,

    /// Multi-stage vision with a classifier eval-vision --multi-stage saved
    /// (OUT/MODEL/classifier_KIND.json) instead of one trained on --stage2-features.
    #[arg(long, value_name = "FILE", conflicts_with = "stage2_features")]
    #[serde(skip_serializing_if = "Option::is_none")]
    pub stage2_model: Option<PathBuf>,

    /// The multi-stage classifier (trained on --stage2-features with --seed).
    #[arg(
        long,
        value_enum,
        default_value = "random-forest",
        requires = "stage2_features"
    )]
    pub stage2_classifier: ClassifierKind,

    /// Seed of the multi-stage classifier.
    #[arg(long, default_value_t = 42)]
    pub seed: u64,

    /// Detections below this score are ignored (the detector's confidence threshold).
    #[arg(long, default_value_t = 0.25, value_name = "P")]
    pub conf: f32,

    /// Vision classes that mean a fallen person (comma-separated, case-insensitive).
    #[arg(long, value_delimiter = ',', default_value = "fall,fallen")]
    pub fallen_classes: Vec<String>,

    /// Vision classes that mean a person who has not fallen.
    #[arg(
        long,
        value_delimiter = ',',
        default_value = "normal,not_fallen,person"
    )]
    pub person_classes: Vec<String>,

    #[command(flatten)]
    #[serde(flatten)]
    pub debounce: DebounceArgs,

    /// How long the wearable scans RSSI after a trigger.
    #[arg(long, default_value_t = 2.0, value_name = "S")]
    pub rssi_window_s: f64,

    /// Obstacle inflation for the planner, metres.
    #[arg(long, default_value_t = 0.2, value_name = "M")]
    pub inflation_radius_m: f64,

    /// Let the planner cross unknown cells.
    #[arg(long)]
    pub allow_unknown: bool,

    /// Frames per second the vision stage processes (the paper: 2).
    #[arg(long, default_value_t = 2.0, value_name = "FPS")]
    pub vision_fps: f64,

    /// How long the robot looks after arriving.
    #[arg(long, default_value_t = 10.0, value_name = "S")]
    pub arrival_watch_s: f64,

    /// Frames showing a fallen person needed to confirm.
    #[arg(long, default_value_t = 2, value_name = "N")]
    pub confirm_frames: usize,

    /// What to do when navigation fails or nothing is seen: strict (drop) or escalate (an
    /// unconfirmed alert).
    #[arg(long, default_value = "strict", value_name = "POLICY")]
    pub policy: String,

    /// A trigger matches a fall from this long before the true fall time…
    #[arg(long, default_value_t = 5.0, value_name = "S")]
    pub match_before_s: f64,

    /// …to this long after it.
    #[arg(long, default_value_t = 15.0, value_name = "S")]
    pub match_after_s: f64,

    /// Exit 1 unless the recall over fall scenarios is at least this.
    #[arg(long, value_name = "R")]
    pub min_recall: Option<f64>,

    /// Exit 1 if false alarms per hour of non-fall recording exceed this.
    #[arg(long, value_name = "N")]
    pub max_false_alarms_per_hour: Option<f64>,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, clap::ValueEnum)]
#[serde(rename_all = "snake_case")]
pub enum StorageArg {
    Mcap,
    Sqlite3,
}

impl StorageArg {
    fn storage(self) -> Storage {
        match self {
            Self::Mcap => Storage::Mcap,
            Self::Sqlite3 => Storage::Sqlite3,
        }
    }
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, clap::ValueEnum)]
#[serde(rename_all = "kebab-case")]
pub enum RssiLayoutArg {
    BleScan,
    JsonString,
}

/// Where a recording's streams are (--bag), and what to use where it has none.
#[derive(Debug, Clone, clap::Args, Serialize)]
pub struct RecordingArgs {
    /// IMU topic (sensor_msgs/msg/Imu, m/s² and rad/s).
    #[arg(long, default_value = "/imu", value_name = "TOPIC")]
    pub imu_topic: String,

    #[command(flatten)]
    #[serde(flatten)]
    pub rssi: RssiArgs,

    /// The robot's odometry (nav_msgs/msg/Odometry, odom → base_link); "none", or a
    /// recording without the topic: the robot is simulated on the map.
    #[arg(long, default_value = "/odom", value_name = "TOPIC")]
    pub odom_topic: String,

    #[command(flatten)]
    #[serde(flatten)]
    pub drift: DriftArgs,

    /// Map topic (nav_msgs/msg/OccupancyGrid); "none": --map only.
    #[arg(long, default_value = "/map", value_name = "TOPIC")]
    pub map_topic: String,

    /// A nav2 map.yaml, used instead of the recording's map.
    #[arg(long, value_name = "FILE")]
    pub map: Option<PathBuf>,

    /// Camera topic (sensor_msgs/msg/CompressedImage, jpeg or png).
    #[arg(
        long,
        default_value = "/camera/image_raw/compressed",
        value_name = "TOPIC"
    )]
    pub camera_topic: String,

    /// falltool's scenario record (std_msgs/msg/String: name, robot, ground truth); "none".
    #[arg(long, default_value = "/falltool/scenario", value_name = "TOPIC")]
    pub scenario_topic: String,

    /// Robot station X,Y (map frame), for recordings without the scenario record.
    #[arg(
        long,
        value_name = "X,Y",
        value_delimiter = ',',
        allow_hyphen_values = true
    )]
    pub robot_start: Option<Vec<f64>>,

    /// Robot speed for --robot-start.
    #[arg(long, default_value_t = 0.5, value_name = "M/S")]
    pub robot_speed_m_s: f64,

    /// Robot trip time-out for --robot-start.
    #[arg(long, default_value_t = 300.0, value_name = "S")]
    pub robot_timeout_s: f64,

    /// Seconds of IMU samples per wearable packet, for recordings without the scenario record.
    #[arg(long, default_value_t = 0.5, value_name = "S")]
    pub packet_s: f64,
}

impl RecordingArgs {
    fn topics(&self) -> RecordingTopics {
        let some = |t: &str| (t != "none").then(|| t.to_string());
        RecordingTopics {
            imu: self.imu_topic.clone(),
            rssi: RssiSource {
                topic: self.rssi.rssi_topic.clone(),
                id_field: self.rssi.rssi_id_field.clone(),
                value_field: self.rssi.rssi_value_field.clone(),
                stamp_field: self.rssi.rssi_stamp_field.clone(),
            },
            odom: some(&self.odom_topic),
            tf: some(&self.drift.tf_topic),
            map_frame: self.drift.map_frame.clone(),
            odom_frame: self.drift.odom_frame.clone(),
            map: some(&self.map_topic),
            camera: self.camera_topic.clone(),
            scenario: some(&self.scenario_topic),
        }
    }

    /// The flag that names a topic or field the recording lacks.
    fn flag_naming(&self, value: &str) -> Option<&'static str> {
        [
            (&self.imu_topic, "--imu-topic"),
            (&self.odom_topic, "--odom-topic"),
            (&self.drift.tf_topic, "--tf-topic"),
            (&self.map_topic, "--map-topic"),
            (&self.camera_topic, "--camera-topic"),
            (&self.scenario_topic, "--scenario-topic"),
        ]
        .into_iter()
        .find(|(v, _)| *v == value)
        .map(|(_, flag)| flag)
        .or_else(|| self.rssi.flag_naming(value))
    }
}

/// pipeline-run's flags, checked and resolved into the replay's settings.
#[derive(Debug)]
struct Settings {
    params: ReplayParams,
    planner: PlannerConfig,
    /// Where `shared:` scenario paths point.
    shared: Option<PathBuf>,
}

impl Settings {
    fn from_args(args: &Args) -> Result<Self> {
        let policy = Policy::parse(&args.policy)
            .map_err(|e| anyhow::anyhow!("--policy {}: {e}", args.policy))?;
        if !(args.vision_fps > 0.0 && args.vision_fps.is_finite()) {
            bail!("--vision-fps {} must be positive", args.vision_fps);
        }
        if !(args.rssi_window_s > 0.0 && args.rssi_window_s.is_finite()) {
            bail!(
                "--rssi-window-s {} must be positive (a window of no time holds no scan)",
                args.rssi_window_s
            );
        }
        if args.confirm_frames == 0 {
            bail!("--confirm-frames must be at least 1");
        }
        if !(0.0..=1.0).contains(&args.conf) {
            bail!("--conf {} must be a probability in [0, 1]", args.conf);
        }
        if let Some(r) = args.min_recall.filter(|r| !(0.0..=1.0).contains(r)) {
            bail!("--min-recall {r} must be a fraction in [0, 1]");
        }
        if let Some(n) = args
            .max_false_alarms_per_hour
            .filter(|n| !(*n >= 0.0 && n.is_finite()))
        {
            bail!("--max-false-alarms-per-hour {n} must be a non-negative number");
        }
        for (name, v) in [
            ("--arrival-watch-s", args.arrival_watch_s),
            ("--match-before-s", args.match_before_s),
            ("--match-after-s", args.match_after_s),
            ("--inflation-radius-m", args.inflation_radius_m),
        ] {
            if !(v >= 0.0 && v.is_finite()) {
                bail!("{name} {v} must be a non-negative number");
            }
        }
        let params = ReplayParams {
            debounce: args.debounce.config()?,
            decision: ReplayConfig {
                policy,
                confirm_frames: args.confirm_frames,
            },
            rssi_window_s: args.rssi_window_s,
            vision_fps: args.vision_fps,
            arrival_watch_s: args.arrival_watch_s,
            match_before_s: args.match_before_s,
            match_after_s: args.match_after_s,
        };
        let planner = PlannerConfig {
            inflation_radius_m: args.inflation_radius_m,
            allow_unknown: args.allow_unknown,
            ..Default::default()
        };
        let shared = args
            .shared
            .clone()
            .or_else(|| std::env::var_os("FALLTOOL_SHARED").map(PathBuf::from));
        Ok(Self {
            params,
            planner,
            shared,
        })
    }
}

/// A model folder given directly or as the output folder holding `model/`.
fn model_dir(dir: &Path, marker: &str) -> PathBuf {
    if !dir.join(marker).is_file() && dir.join("model").join(marker).is_file() {
        dir.join("model")
    } else {
        dir.to_path_buf()
    }
}

/// fl-sim's detector and the preprocessing chain its config names.
fn load_detector(dir: &Path, manifest: &mut Manifest) -> Result<(FallDetector, Preprocessing)> {
    let dir = model_dir(dir, "config.json");
    let detector = FallDetector::load(&dir)
        .with_context(|| format!("cannot load the fall detector from {}", dir.display()))?;
    for f in [
        "config.json",
        "autoencoder.safetensors",
        "classifier.safetensors",
    ] {
        manifest.add_input(&dir.join(f))?;
    }
    let config = dir.join("config.json");
    let preprocessing: Preprocessing =
        serde_json::from_value(detector.config.preprocessing.clone()).with_context(|| {
            format!(
                "{}: `preprocessing` is not a preprocessing chain (retrain with this fl-sim)",
                config.display()
            )
        })?;
    if preprocessing.window * crate::imu::CHANNELS != detector.window_len() {
        bail!(
            "{}: the preprocessing window ({} rows) does not match the model's input",
            config.display(),
            preprocessing.window
        );
    }
    Ok((detector, preprocessing))
}

/// The multi-stage classifier: fitted once on `--stage2-features`, or `--stage2-model` as
/// eval-vision saved it.
fn load_second_stage(
    args: &Args,
    manifest: &mut Manifest,
    ctx: &RunContext,
) -> Result<Option<SceneClassifier>> {
    if let Some(p) = &args.stage2_model {
        let classifier = second_stage::load_saved(p)?;
        manifest.add_input(p)?;
        ctx.info(format!(
            "multi-stage vision: {} loaded from {}",
            classifier.kind().as_str(),
            p.display()
        ));
        return Ok(Some(classifier));
    }
    let Some(p) = &args.stage2_features else {
        return Ok(None);
    };
    let (classifier, rows) = second_stage::fit_on_features(p, args.stage2_classifier, args.seed)?;
    manifest.add_input(p)?;
    ctx.info(format!(
        "multi-stage vision: {} on {rows} feature rows of {}",
        args.stage2_classifier.as_str(),
        p.display()
    ));
    Ok(Some(classifier))
}

fn load_vision(args: &Args, multi_stage: bool, manifest: &mut Manifest) -> Result<Detector> {
    let options = DetectorOptions {
        backend: args.backend,
        nms: crate::vision::heads::NmsParams {
            conf: args.conf,
            ..DetectorOptions::default().nms
        },
        ..Default::default()
    };
    let model = &args.vision_model;
    let vision = Detector::load(model, &options)
        .with_context(|| format!("cannot load the vision model {}", model.display()))?;
    if multi_stage && !vision.names().iter().any(|n| n == "person") {
        bail!(
            "{}: the vision model {} has no COCO \"person\" class",
            if args.stage2_model.is_some() {
                "--stage2-model"
            } else {
                "--stage2-features"
            },
            model.display()
        );
    }
    manifest.add_input(model)?;
    Ok(vision)
}

/// The recordings under `root`, read and checked as scenarios; their files go to the
/// manifest.
fn load_recordings(
    root: &Path,
    flags: &RecordingArgs,
    preprocessing: &Preprocessing,
    manifest: &mut Manifest,
) -> Result<Vec<Scenario>> {
    let topics = flags.topics();
    let mut fallbacks = RecordingFallbacks {
        packet_s: flags.packet_s,
        ..Default::default()
    };
    if !(flags.packet_s > 0.0 && flags.packet_s.is_finite()) {
        bail!(
            "--packet-s {} must be a positive number of seconds",
            flags.packet_s
        );
    }
    if let Some(map) = &flags.map {
        let loaded = crate::map::load(map).with_context(|| format!("--map {}", map.display()))?;
        manifest.add_input(map)?;
        fallbacks.map = Some(loaded.grid);
    }
    if let Some(xy) = &flags.robot_start {
        if xy.len() != 2 || !xy.iter().all(|v| v.is_finite()) {
            bail!("--robot-start needs X,Y (two numbers, metres in the map frame)");
        }
        fallbacks.robot = Some(crate::pipeline::Robot {
            start: (xy[0], xy[1]),
            speed_m_s: flags.robot_speed_m_s,
            timeout_s: flags.robot_timeout_s,
        });
    }
    let name_flag = |e: RecordingError| -> anyhow::Error {
        let flag = match &e {
            RecordingError::Bag(BagError::NoSuchTopic { topic, .. }) => flags
                .flag_naming(topic)
                .map(|f| format!("{f} names a topic the recording does not have")),
            RecordingError::Bag(
                BagError::NoSuchField { path, .. } | BagError::BadPath { path, .. },
            ) => flags
                .flag_naming(path)
                .map(|f| format!("{f} names a field the messages do not have")),
            RecordingError::WrongType { topic, .. } => flags
                .flag_naming(topic)
                .map(|f| format!("{f} names a topic of another type")),
            _ => None,
        };
        match flag {
            Some(flag) => anyhow::Error::new(e).context(flag),
            None => e.into(),
        }
    };
    let mut scenarios = Vec::new();
    for path in recording_paths(root).map_err(name_flag)? {
        let trial = read_recording(&path, &topics)
            .map_err(name_flag)
            .with_context(|| format!("cannot read the recording {}", path.display()))?;
        // Checked before the other models load, as a scenario folder's problems are.
        let window_s = preprocessing.window as f64 / preprocessing.rate_hz;
        if trial.stream.duration_s() < window_s {
            bail!(
                "{}: topic {}: the IMU stream ({:.2} s) is shorter than one detector window \
                 ({window_s} s)",
                path.display(),
                flags.imu_topic,
                trial.stream.duration_s()
            );
        }
        scenarios.push(Scenario::from_recording(&path, trial, &fallbacks)?);
        let files: Vec<PathBuf> = if path.is_dir() {
            let mut f: Vec<PathBuf> = std::fs::read_dir(&path)
                .with_context(|| format!("cannot list {}", path.display()))?
                .filter_map(Result::ok)
                .map(|e| e.path())
                .filter(|p| p.is_file())
                .collect();
            f.sort();
            f
        } else {
            vec![path.clone()]
        };
        for f in files {
            manifest.add_input(&f)?;
        }
    }
    Ok(scenarios)
}

fn recording_options(args: &Args, storage: StorageArg) -> RecordingOptions {
    RecordingOptions {
        storage: storage.storage(),
        compression: ChunkCompression::Zstd,
        rssi_layout: match args.rssi_layout {
            RssiLayoutArg::BleScan => RssiLayout::BleScan,
            RssiLayoutArg::JsonString => RssiLayout::JsonString,
        },
        topics: TrialTopics::default(),
    }
}

fn trial_to_record<'a>(
    sc: &'a Scenario,
    replay: &'a Replay,
    params: &'a ReplayParams,
) -> TrialToRecord<'a> {
    TrialToRecord {
        name: &sc.name,
        stream: &sc.stream,
        packet_s: sc.packet_s,
        rssi: &sc.rssi,
        grid: &sc.grid,
        robot: sc.robot,
        camera: &sc.camera,
        truth: sc.truth,
        contact: sc.contact.as_ref(),
        replay,
        params,
    }
}

/// Writes every scenario's run as a recording, OUT/run/NAME/: its input topics (the folder's
/// trial recording, or the input recording's every message) and falltool's own.
fn record_runs(
    scenarios: &[Scenario],
    replays: &[Replay],
    params: &ReplayParams,
    args: &Args,
    out: &RunOutput,
) -> Result<()> {
    out.dir().subdir("run")?;
    let options = recording_options(args, args.run_storage);
    for (sc, replay) in scenarios.iter().zip(replays) {
        let trial = trial_to_record(sc, replay, params);
        let passthrough = match (args.no_passthrough, &args.bag) {
            (true, _) => Passthrough::None,
            (false, Some(_)) => Passthrough::Bag(&sc.file),
            (false, None) => Passthrough::Trial(&trial, &options),
        };
        let run = RunToRecord {
            replay,
            truth: sc.truth,
            origin_ns: sc.origin_ns,
        };
        let folder = out.dir().path(format!("run/{}", sc.name));
        write_run(
            &folder,
            &run,
            passthrough,
            options.storage,
            options.compression,
        )
        .with_context(|| {
            format!(
                "cannot write the run of scenario {} as a recording",
                sc.name
            )
        })?;
    }
    Ok(())
}

/// Writes every scenario's trial recording in `storage` to OUT/recordings/STORAGE/NAME/.
fn record_all(
    scenarios: &[Scenario],
    replays: &[Replay],
    params: &ReplayParams,
    args: &Args,
    storage: StorageArg,
    out: &RunOutput,
) -> Result<()> {
    let options = recording_options(args, storage);
    let dir = format!("recordings/{}", storage.storage().identifier());
    out.dir().subdir(&dir)?;
    for (sc, replay) in scenarios.iter().zip(replays) {
        let trial = trial_to_record(sc, replay, params);
        let folder = out.dir().path(format!("{dir}/{}", sc.name));
        write_recording(&folder, &trial, &options)
            .with_context(|| format!("cannot record scenario {}", sc.name))?;
    }
    Ok(())
}

/// Replays every scenario, writing its own files as it goes; returns the replays and the
/// lines of `events.jsonl` and `labelled_false_positives.jsonl`.
fn replay_all(
    scenarios: &[Scenario],
    models: &mut Models,
    session: &Session,
    out: &RunOutput,
    ctx: &RunContext,
) -> Result<(Vec<Replay>, String, String)> {
    let bar = crate::io::progress_bar(scenarios.len() as u64, "scenarios", ctx.quiet);
    let mut replays = Vec::with_capacity(scenarios.len());
    let (mut events, mut labelled) = (String::new(), String::new());
    for sc in scenarios {
        let run = replay_scenario(sc, models, session)?;
        // Per-scenario files are not listed in the manifest (they never were).
        for (path, bytes) in &run.files {
            out.dir().write(path, bytes)?;
        }
        events.push_str(&run.events);
        labelled.push_str(&run.labelled_false_positives);
        bar.inc(1);
        replays.push(run.replay);
    }
    bar.finish_and_clear();
    Ok((replays, events, labelled))
}

pub fn run(args: Args, ctx: &RunContext) -> Result<Outcome> {
    let settings = Settings::from_args(&args)?;
    let mut out = RunOutput::create(&args.out, args.force, "pipeline-run", &args, None)?;

    let t0 = Instant::now();
    let (detector, preprocessing) = load_detector(&args.detector, out.manifest())?;
    let detector_load_s = t0.elapsed().as_secs_f64();

    // Scenarios: all read and checked before the other models load or anything is replayed.
    let scenarios = match (&args.scenario, &args.bag) {
        (Some(dir), _) => {
            let mut reader = ScenarioReader::new(settings.shared.as_deref(), preprocessing.accel);
            let (scenarios, inputs) = load_scenarios(dir, &mut reader, &settings.planner)?;
            out.manifest().inputs.extend(inputs);
            scenarios
        }
        (None, Some(bag)) => load_recordings(bag, &args.topics, &preprocessing, out.manifest())?,
        (None, None) => bail!("give --scenario or --bag"),
    };
    let Some(names) = unique_names(&scenarios) else {
        bail!("two scenarios share a folder name; names must be unique");
    };

    let t0 = Instant::now();
    let localizer_dir = model_dir(&args.localizer, "localizer.json");
    let localizer = Localizer::load(&localizer_dir)
        .with_context(|| format!("cannot load the localizer from {}", localizer_dir.display()))?;
    for f in ["localizer.json", "model.safetensors"] {
        out.manifest().add_input(&localizer_dir.join(f))?;
    }
    let localizer_load_s = t0.elapsed().as_secs_f64();
    let second_stage = load_second_stage(&args, out.manifest(), ctx)?;
    let mut vision = load_vision(&args, second_stage.is_some(), out.manifest())?;
    ctx.info(format!(
        "models: detector (windows of {} rows at {} Hz), localizer ({} anchors), vision {} on {}",
        preprocessing.window,
        preprocessing.rate_hz,
        localizer.meta.anchors.len(),
        args.vision_model.display(),
        vision.backend().as_str()
    ));

    let classes = VisionClasses {
        fallen: args.fallen_classes.clone(),
        person: args.person_classes.clone(),
    };
    let mut models = Models {
        detector: &detector,
        localizer: &localizer,
        vision: &mut vision,
        rule: match &second_stage {
            Some(stage) => VisionRule::MultiStage(stage),
            None => VisionRule::EndToEnd(&classes),
        },
    };
    let session = Session {
        params: &settings.params,
        planner: &settings.planner,
        preprocessing: &preprocessing,
    };
    let (replays, events, labelled) = replay_all(&scenarios, &mut models, &session, &out, ctx)?;

    for storage in &args.record {
        record_all(
            &scenarios,
            &replays,
            &settings.params,
            &args,
            *storage,
            &out,
        )?;
    }
    record_runs(&scenarios, &replays, &settings.params, &args, &out)?;

    let report = RunReport::new(&replays, args.match_before_s);
    out.write("events.jsonl", events.as_bytes())?;
    out.dir()
        .write("labelled_false_positives.jsonl", labelled.as_bytes())?;
    out.write_json(
        "summary.json",
        &report.summary_json(&settings.params, &settings.planner),
    )?;
    out.write_json("stages.json", &report.stages)?;
    let timing = serde_json::json!({
        "load_s": {
            "detector": detector_load_s,
            "localizer": localizer_load_s,
            "vision": vision.load_s,
        },
        "vision_backend": vision.backend().as_str(),
        "stages": latency_stats(&replays),
    });
    out.write_json("timing.json", &timing)?;
    out.detail("scenarios", &names);
    out.detail("recall", report.summary.recall);
    out.detail("false_alarms", report.summary.false_alarms);
    out.detail("vision_backend", vision.backend().as_str());
    out.commit()?;

    ctx.print_summary(&report.stdout_json(), &table(&report.summary, &replays))?;
    let failed = report.failed_checks(args.min_recall, args.max_false_alarms_per_hour);
    if failed.is_empty() {
        Ok(Outcome::Success)
    } else {
        Ok(Outcome::CheckFailed(failed.join("; ")))
    }
}
