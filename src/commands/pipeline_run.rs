//! `falltool pipeline-run`: replays recorded scenarios through the whole online framework with
//! the models the other subcommands trained.

use std::collections::{BTreeMap, HashMap};
use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::time::Instant;

use anyhow::{Context, Result, bail};
use serde::Serialize;

use super::{FileDoc, Outcome, RunContext};
use crate::fl::FallDetector;
use crate::imu::{Preprocessing, SISFALL_RATE_HZ};
use crate::io::{Manifest, OutputDir};
use crate::localize::Localizer;
use crate::map::LoadedMap;
use crate::map::planner::{Plan, PlanError, PlannerConfig};
use crate::pipeline::scenario::{
    ImuStream, RssiSample, ScenarioSpec, Viewpoints, parse_frames_csv, parse_imu_csv,
    parse_rssi_csv, segment_range,
};
use crate::pipeline::{
    Camera, DebounceConfig, FrameVerdict, Judgement, Replay, ReplayConfig, ReplayInput,
    ReplayParams, Robot, StageError, Stages, Summary, Truth, prepare, replay, summarise,
};
use crate::reliability::Policy;
use crate::vision::backend::BackendChoice;
use crate::vision::classify::ClassifierKind;
use crate::vision::{Detection, Detector, DetectorOptions};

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
               or, with --stage2-features, a COCO detector for the multi-stage vision.",
    },
    FileDoc {
        path: "FEATURES.csv (--stage2-features)",
        what: "eval-vision --multi-stage's OUT/MODEL/features_TRAIN.csv: image,label_fallen \
               (1 fallen, 0 not), then the 13 scene features; both labels must occur.",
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
    #[arg(long, value_name = "DIR")]
    pub scenario: PathBuf,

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

    /// Positive windows among the last --n that fire a trigger.
    #[arg(long, default_value_t = 2, value_name = "K")]
    pub k: usize,

    /// Windows the debouncer looks back over.
    #[arg(long, default_value_t = 3, value_name = "N")]
    pub n: usize,

    /// A window is positive when its fall probability is at least this.
    #[arg(long, default_value_t = 0.5, value_name = "P")]
    pub threshold: f64,

    /// After a trigger, no other trigger for this long.
    #[arg(long, default_value_t = 30.0, value_name = "S")]
    pub refractory_s: f64,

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

/// One scenario, read and checked.
struct LoadedScenario {
    name: String,
    dir: PathBuf,
    /// The map's grid with the scenario's extra obstacles.
    grid: crate::map::OccupancyGrid,
    stream: ImuStream,
    packet_s: f64,
    rssi: Vec<RssiSample>,
    robot: Robot,
    camera: Camera,
    truth: Truth,
    contact: Option<crate::pipeline::scenario::Contact>,
}

/// The scenario folders `--scenario` names, in order.
fn scenario_dirs(root: &Path) -> Result<Vec<PathBuf>> {
    if root.join("scenario.json").is_file() {
        return Ok(vec![root.to_path_buf()]);
    }
    let entries =
        std::fs::read_dir(root).with_context(|| format!("cannot read {}", root.display()))?;
    let mut dirs = Vec::new();
    for e in entries {
        let p = e
            .with_context(|| format!("cannot read {}", root.display()))?
            .path();
        if p.join("scenario.json").is_file() {
            dirs.push(p);
        }
    }
    dirs.sort();
    if dirs.is_empty() {
        bail!(
            "{}: no scenario.json, and no subfolder with one",
            root.display()
        );
    }
    Ok(dirs)
}

struct Resolver<'a> {
    dir: &'a Path,
    shared: Option<&'a Path>,
    scenario_file: &'a Path,
}

impl Resolver<'_> {
    fn path(&self, field: &str, text: &str) -> Result<PathBuf> {
        let p = if let Some(rest) = text.strip_prefix("shared:") {
            let Some(root) = self.shared else {
                bail!(
                    "{}: {field} is {text:?}, a shared: path, but no --shared folder was given \
                     (or FALLTOOL_SHARED set)",
                    self.scenario_file.display()
                );
            };
            root.join(rest)
        } else {
            self.dir.join(text)
        };
        if !p.exists() {
            bail!(
                "{}: {field}: {} does not exist",
                self.scenario_file.display(),
                p.display()
            );
        }
        Ok(p)
    }
}

fn read_text(path: &Path) -> Result<String> {
    std::fs::read_to_string(path).with_context(|| format!("cannot read {}", path.display()))
}

fn images_in(dir: &Path) -> Result<Vec<PathBuf>> {
    if !dir.is_dir() {
        return Ok(Vec::new());
    }
    let mut v: Vec<PathBuf> = std::fs::read_dir(dir)
        .with_context(|| format!("cannot read {}", dir.display()))?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| {
            p.extension().and_then(|e| e.to_str()).is_some_and(|e| {
                ["png", "jpg", "jpeg", "bmp"].contains(&e.to_ascii_lowercase().as_str())
            })
        })
        .collect();
    v.sort();
    Ok(v)
}

fn key(p: &Path) -> String {
    p.to_string_lossy().into_owned()
}

fn load_scenario(
    dir: &Path,
    shared: Option<&Path>,
    preprocessing: &Preprocessing,
    planner: &PlannerConfig,
    maps: &mut HashMap<PathBuf, std::rc::Rc<LoadedMap>>,
    manifest: &mut Manifest,
) -> Result<LoadedScenario> {
    let file = dir.join("scenario.json");
    manifest.add_input(&file)?;
    let spec = ScenarioSpec::parse(&read_text(&file)?)
        .with_context(|| format!("invalid scenario {}", file.display()))?;
    let at = Resolver {
        dir,
        shared,
        scenario_file: &file,
    };
    let name = dir
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_else(|| "scenario".into());

    let map_path = at.path("map", &spec.map)?;
    let map = match maps.get(&map_path) {
        Some(m) => m.clone(),
        None => {
            let m = std::rc::Rc::new(
                crate::map::load(&map_path)
                    .with_context(|| format!("{}: cannot load map", file.display()))?,
            );
            manifest.add_input(&map_path)?;
            maps.insert(map_path.clone(), m.clone());
            m
        }
    };

    // The IMU stream, segment after segment.
    let rate = spec.imu.rate_hz;
    let mut stream = ImuStream {
        rate_hz: rate,
        channels: Default::default(),
    };
    let mut raw = Vec::new();
    for (i, seg) in spec.imu.segments.iter().enumerate() {
        let field = format!("imu.segments[{i}]");
        let channels = if let Some(s) = &seg.sisfall {
            if rate != SISFALL_RATE_HZ {
                bail!(
                    "{}: {field}: a SisFall trial is {SISFALL_RATE_HZ} Hz but imu.rate_hz is {rate}",
                    file.display()
                );
            }
            let p = at.path(&field, s)?;
            let bytes =
                std::fs::read(&p).with_context(|| format!("cannot read {}", p.display()))?;
            // Hash the bytes already read rather than reading the trial a second time.
            manifest
                .inputs
                .push(crate::io::InputFile::from_bytes(&p, &bytes));
            crate::imu::parse_sisfall(&bytes, &mut raw)
                .with_context(|| format!("invalid SisFall trial {}", p.display()))?;
            crate::imu::to_physical(&raw, preprocessing.accel)
        } else {
            let p = at.path(&field, seg.csv.as_deref().unwrap_or_default())?;
            manifest.add_input(&p)?;
            parse_imu_csv(&read_text(&p)?, rate)
                .with_context(|| format!("invalid IMU stream {}", p.display()))?
        };
        let (a, b) = segment_range(channels[0].len(), rate, seg.from_s, seg.to_s);
        if a == b {
            bail!(
                "{}: {field} selects no samples ({} in the recording)",
                file.display(),
                channels[0].len()
            );
        }
        stream.extend(&channels, a, b);
    }

    let rssi_path = at.path("rssi", &spec.rssi)?;
    manifest.add_input(&rssi_path)?;
    let rssi = parse_rssi_csv(&read_text(&rssi_path)?)
        .with_context(|| format!("invalid RSSI stream {}", rssi_path.display()))?;

    let camera = if let Some(frames) = &spec.camera.frames {
        let p = at.path("camera.frames", frames)?;
        manifest.add_input(&p)?;
        let list = parse_frames_csv(&read_text(&p)?)
            .with_context(|| format!("invalid frames list {}", p.display()))?;
        let base = p.parent().unwrap_or(dir);
        let frames_at = Resolver {
            dir: base,
            shared,
            scenario_file: &p,
        };
        let mut timed = Vec::with_capacity(list.len());
        for (k, (t, image)) in list.into_iter().enumerate() {
            timed.push((
                t,
                key(&frames_at.path(&format!("frame {}", k + 1), &image)?),
            ));
        }
        Camera::Timed(timed)
    } else {
        match spec.camera.viewpoints.as_ref() {
            Some(Viewpoints::Folder(f)) => {
                let root = at.path("camera.viewpoints", f)?;
                let approach = images_in(&root.join("approach"))?;
                let arrival = images_in(&root.join("arrival"))?;
                if approach.is_empty() && arrival.is_empty() {
                    bail!(
                        "{}: camera.viewpoints: {} has no images in approach/ or arrival/",
                        file.display(),
                        root.display()
                    );
                }
                Camera::Viewpoints {
                    approach: approach.iter().map(|p| key(p)).collect(),
                    arrival: arrival.iter().map(|p| key(p)).collect(),
                }
            }
            Some(Viewpoints::Lists { approach, arrival }) => {
                let resolve = |field: &str, list: &[String]| -> Result<Vec<String>> {
                    list.iter()
                        .enumerate()
                        .map(|(k, s)| Ok(key(&at.path(&format!("{field}[{k}]"), s)?)))
                        .collect()
                };
                Camera::Viewpoints {
                    approach: resolve("camera.viewpoints.approach", approach)?,
                    arrival: resolve("camera.viewpoints.arrival", arrival)?,
                }
            }
            None => unreachable!("ScenarioSpec::parse checks that a camera source is given"),
        }
    };

    let mut grid = map.grid.clone();
    for (k, o) in spec.obstacles.iter().enumerate() {
        if grid.add_obstacle_segment((o[0], o[1]), (o[2], o[3])) == 0 {
            bail!(
                "{}: obstacles[{k}] marks no free cell of {} (outside the map, or already a wall)",
                file.display(),
                map_path.display()
            );
        }
    }
    // Positions the scenario declares must lie on the map, and the robot must be able to stand
    // at its start.
    let on_map = |field: &str, p: [f64; 2]| -> Result<()> {
        if !grid.contains(grid.world_to_pixel(p[0], p[1])) {
            bail!(
                "{}: {field} ({}, {}) lies outside the map {}",
                file.display(),
                p[0],
                p[1],
                map_path.display()
            );
        }
        Ok(())
    };
    on_map("robot.start", spec.robot.start)?;
    if let Some(p) = spec.truth.position {
        on_map("truth.position", p)?;
    }
    let blocked = crate::map::planner::Blocked::new(&grid, planner);
    if blocked.is_blocked(grid.world_to_pixel(spec.robot.start[0], spec.robot.start[1])) {
        bail!(
            "{}: robot.start ({}, {}) is on an obstacle (or within {} m of one) in {}",
            file.display(),
            spec.robot.start[0],
            spec.robot.start[1],
            planner.inflation_radius_m,
            map_path.display()
        );
    }
    let duration = stream.duration_s();
    if let Some(t) = spec.truth.fall_time_s
        && t >= duration
    {
        bail!(
            "{}: truth.fall_time_s {t} is after the end of the IMU stream ({duration:.2} s)",
            file.display()
        );
    }
    Ok(LoadedScenario {
        name,
        dir: dir.to_path_buf(),
        grid,
        stream,
        packet_s: spec.imu.packet_s,
        rssi,
        robot: Robot {
            start: (spec.robot.start[0], spec.robot.start[1]),
            speed_m_s: spec.robot.speed_m_s,
            timeout_s: spec.robot.timeout_s,
        },
        camera,
        truth: Truth {
            fall: spec.truth.fall,
            fall_time_s: spec.truth.fall_time_s,
            position: spec.truth.position.map(|p| (p[0], p[1])),
        },
        contact: spec.emergency_contact,
    })
}

/// The multi-stage vision's second stage: a classifier on eval-vision's scene features.
struct SecondStage {
    kind: ClassifierKind,
    x: Vec<Vec<f64>>,
    y: Vec<usize>,
    seed: u64,
}

/// Reads eval-vision's `features_*.csv` (`image,label_fallen,<13 features>`).
fn read_features(path: &Path) -> Result<(Vec<Vec<f64>>, Vec<usize>)> {
    use crate::vision::features::FEATURE_NAMES;
    let text = read_text(path)?;
    let mut lines = text.lines().enumerate();
    let want = format!("image,label_fallen,{}", FEATURE_NAMES.join(","));
    match lines.next() {
        Some((_, h)) if h.trim_end() == want => {}
        _ => bail!("{}: line 1: header must be `{want}`", path.display()),
    }
    let (mut x, mut y) = (Vec::new(), Vec::new());
    for (i, l) in lines.filter(|(_, l)| !l.trim().is_empty()) {
        let cells: Vec<&str> = l.trim_end().split(',').collect();
        if cells.len() != FEATURE_NAMES.len() + 2 {
            bail!(
                "{}: line {}: {} columns, expected {}",
                path.display(),
                i + 1,
                cells.len(),
                FEATURE_NAMES.len() + 2
            );
        }
        let label = match cells[1] {
            "0" => 0,
            "1" => 1,
            other => bail!(
                "{}: line {}: label_fallen `{other}` is not 0 or 1",
                path.display(),
                i + 1
            ),
        };
        let mut row = Vec::with_capacity(FEATURE_NAMES.len());
        for (name, cell) in FEATURE_NAMES.iter().zip(&cells[2..]) {
            let v = cell.parse::<f64>().ok().filter(|v| v.is_finite());
            let Some(v) = v else {
                bail!(
                    "{}: line {}: {name} `{cell}` is not a finite number",
                    path.display(),
                    i + 1
                );
            };
            row.push(v);
        }
        x.push(row);
        y.push(label);
    }
    if !(y.contains(&0) && y.contains(&1)) {
        bail!(
            "{}: the classifier needs both fallen (1) and not fallen (0) rows",
            path.display()
        );
    }
    Ok((x, y))
}

/// The real models behind the replay's stages.
struct ModelStages<'a> {
    detector: &'a FallDetector,
    localizer: &'a Localizer,
    vision: &'a mut Detector,
    grid: &'a crate::map::OccupancyGrid,
    planner: &'a PlannerConfig,
    fallen_classes: &'a [String],
    person_classes: &'a [String],
    second_stage: Option<&'a SecondStage>,
    /// Decoded frames by path: a replay shows the same recorded image more than once.
    images: HashMap<String, std::rc::Rc<image::RgbImage>>,
}

fn class_in(d: &Detection, list: &[String]) -> bool {
    list.iter().any(|c| c.eq_ignore_ascii_case(&d.class_name))
}

impl ModelStages<'_> {
    fn image(&mut self, frame: &str) -> Result<std::rc::Rc<image::RgbImage>, StageError> {
        if let Some(img) = self.images.get(frame) {
            return Ok(img.clone());
        }
        let img = image::open(frame)
            .map_err(|e| StageError {
                stage: "vision",
                message: format!("cannot read frame {frame}: {e}"),
            })?
            .to_rgb8();
        let img = std::rc::Rc::new(img);
        self.images.insert(frame.to_string(), img.clone());
        Ok(img)
    }
}

impl Stages for ModelStages<'_> {
    fn classify(&mut self, windows: &[f32]) -> Result<Vec<f64>, StageError> {
        let predictions = self
            .detector
            .classify_raw(windows)
            .map_err(|e| StageError {
                stage: "detector",
                message: e.to_string(),
            })?;
        Ok(predictions
            .iter()
            .map(|p| f64::from(p.fall_probability))
            .collect())
    }

    fn locate(&mut self, rssi: &BTreeMap<String, f64>) -> Result<(f64, f64), StageError> {
        let (x, y) = self.localizer.predict(rssi);
        if !(x.is_finite() && y.is_finite()) {
            return Err(StageError {
                stage: "localizer",
                message: format!("no position from RSSI {rssi:?}"),
            });
        }
        Ok((x, y))
    }

    fn plan(&mut self, start: (f64, f64), goal: (f64, f64)) -> Result<Plan, PlanError> {
        crate::map::planner::plan(self.grid, start, goal, self.planner)
    }

    fn judge(&mut self, frame: &str) -> Result<Judgement, StageError> {
        let img = self.image(frame)?;
        let detections: Vec<Detection> = self.vision.detect(&img).map_err(|e| StageError {
            stage: "vision",
            message: format!("{frame}: {e}"),
        })?;
        let verdict = if let Some(stage) = self.second_stage {
            if !detections.iter().any(|d| d.class_name == "person") {
                FrameVerdict::NoPerson
            } else {
                let f = crate::vision::features::extract_features(
                    &detections,
                    img.width(),
                    img.height(),
                );
                let score = crate::vision::classify::fit_score(
                    stage.kind,
                    &stage.x,
                    &stage.y,
                    &[f.to_vec()],
                    stage.seed,
                )
                .map_err(|e| StageError {
                    stage: "vision",
                    message: format!("second stage: {e}"),
                })?;
                if score[0] > crate::vision::classify::decision_threshold(stage.kind) {
                    FrameVerdict::Fallen
                } else {
                    FrameVerdict::NotFallen
                }
            }
        } else if detections.iter().any(|d| class_in(d, self.fallen_classes)) {
            FrameVerdict::Fallen
        } else if detections.iter().any(|d| class_in(d, self.person_classes)) {
            FrameVerdict::NotFallen
        } else {
            FrameVerdict::NoPerson
        };
        Ok(Judgement {
            verdict,
            detections,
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

#[derive(Debug, Serialize)]
struct LatencyStats {
    count: usize,
    median_ms: Option<f64>,
    max_ms: Option<f64>,
}

fn latency_stats(replays: &[Replay]) -> BTreeMap<String, LatencyStats> {
    let mut by_stage: BTreeMap<String, Vec<f64>> = BTreeMap::new();
    let events: Vec<&crate::pipeline::Event> = replays.iter().flat_map(|r| &r.events).collect();
    by_stage.insert(
        "detector.packet".into(),
        replays
            .iter()
            .flat_map(|r| r.packet_latency_ms.iter().copied())
            .collect(),
    );
    for e in events.iter().filter(|e| e.latency_ms > 0.0) {
        by_stage
            .entry(format!("{}.{}", e.stage, e.event))
            .or_default()
            .push(e.latency_ms);
    }
    by_stage
        .into_iter()
        .map(|(k, mut v)| {
            v.sort_by(f64::total_cmp);
            let stats = LatencyStats {
                count: v.len(),
                median_ms: (!v.is_empty()).then(|| crate::stats::percentile(&v, 50.0)),
                max_ms: v.last().copied(),
            };
            (k, stats)
        })
        .collect()
}

fn fmt_opt(v: Option<f64>, digits: usize) -> String {
    v.map_or_else(|| "—".to_string(), |v| format!("{v:.digits$}"))
}

fn table(summary: &Summary, replays: &[Replay]) -> String {
    let mut s = String::new();
    let _ = writeln!(
        s,
        "{:<24} {:>5} {:>9} {:>9} {:>10} {:>14} {:>26}",
        "scenario", "fall", "triggers", "trigger", "loc. err", "navigation", "decision"
    );
    for r in replays {
        let o = &r.outcome;
        let first = o.triggers.first();
        let nav = first
            .and_then(|t| t.navigation.as_ref())
            .map_or("—".to_string(), |n| match n {
                crate::pipeline::NavigationOutcome::Reached { travel_s, .. } => {
                    format!("{travel_s:.1} s")
                }
                crate::pipeline::NavigationOutcome::Failed { .. } => "failed".to_string(),
            });
        let decision = first.map_or("no trigger".to_string(), |t| match &t.decision {
            crate::pipeline::Decision::Alert {
                confirmed: true, ..
            } => "alert (confirmed)".into(),
            crate::pipeline::Decision::Alert { .. } => "alert (unconfirmed)".into(),
            crate::pipeline::Decision::LabelledFalsePositive => "labelled false positive".into(),
            crate::pipeline::Decision::Dropped { .. } => "dropped".into(),
        });
        let _ = writeln!(
            s,
            "{:<24} {:>5} {:>9} {:>9} {:>10} {:>14} {:>26}",
            o.scenario,
            if o.truth.fall { "yes" } else { "no" },
            o.triggers.len(),
            first.map_or("—".into(), |t| format!("{:.1} s", t.time_s)),
            fmt_opt(first.and_then(|t| t.localization_error_m), 2),
            nav,
            decision
        );
    }
    let _ = writeln!(
        s,
        "\nrecall {} ({} of {} falls alerted, {} confirmed); false alarms {} ({} per hour of {:.3} h \
         without a fall); time to alert median {} s, max {} s; labelled false positives {}",
        fmt_opt(summary.recall, 3),
        summary.alerts_on_falls,
        summary.fall_scenarios,
        summary.confirmed_alerts_on_falls,
        summary.false_alarms,
        fmt_opt(summary.false_alarms_per_hour, 2),
        summary.non_fall_hours,
        fmt_opt(summary.time_to_alert_median_s, 1),
        fmt_opt(summary.time_to_alert_max_s, 1),
        summary.labelled_false_positives
    );
    s
}

fn windows_csv(r: &Replay, stream: &crate::pipeline::PreparedStream) -> String {
    let mut s = String::from("index,start_row,end_s,available_s,fall_probability\n");
    for (w, score) in stream.windows.iter().zip(&r.scores) {
        let _ = writeln!(
            s,
            "{},{},{},{},{}",
            w.index, w.start_row, w.end_s, w.available_s, score.fall_probability
        );
    }
    s
}

pub fn run(args: Args, ctx: &RunContext) -> Result<Outcome> {
    let policy = Policy::parse(&args.policy)
        .map_err(|e| anyhow::anyhow!("--policy {}: {e}", args.policy))?;
    if args.k == 0 || args.n == 0 || args.k > args.n {
        bail!("--k {} and --n {} must satisfy 1 ≤ k ≤ n", args.k, args.n);
    }
    if !(args.vision_fps > 0.0 && args.vision_fps.is_finite()) {
        bail!("--vision-fps {} must be positive", args.vision_fps);
    }
    for (name, v) in [
        ("--rssi-window-s", args.rssi_window_s),
        ("--arrival-watch-s", args.arrival_watch_s),
        ("--refractory-s", args.refractory_s),
        ("--match-before-s", args.match_before_s),
        ("--match-after-s", args.match_after_s),
        ("--inflation-radius-m", args.inflation_radius_m),
    ] {
        if !(v >= 0.0 && v.is_finite()) {
            bail!("{name} {v} must be a non-negative number");
        }
    }
    let params = ReplayParams {
        debounce: DebounceConfig {
            k: args.k,
            n: args.n,
            refractory_s: args.refractory_s,
            threshold: args.threshold,
        },
        decision: ReplayConfig {
            policy,
            confirm_frames: args.confirm_frames.max(1),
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

    let output = OutputDir::create(&args.out, args.force)?;
    let mut manifest = Manifest::start("pipeline-run", &args, None);

    // Models.
    let t0 = Instant::now();
    let detector_dir = model_dir(&args.detector, "config.json");
    let detector = FallDetector::load(&detector_dir).with_context(|| {
        format!(
            "cannot load the fall detector from {}",
            detector_dir.display()
        )
    })?;
    for f in [
        "config.json",
        "autoencoder.safetensors",
        "classifier.safetensors",
    ] {
        manifest.add_input(&detector_dir.join(f))?;
    }
    let preprocessing: Preprocessing =
        serde_json::from_value(detector.config.preprocessing.clone()).with_context(|| {
            format!(
                "{}: `preprocessing` is not a preprocessing chain (retrain with this fl-sim)",
                detector_dir.join("config.json").display()
            )
        })?;
    if preprocessing.window * crate::imu::CHANNELS != detector.window_len() {
        bail!(
            "{}: the preprocessing window ({} rows) does not match the model's input",
            detector_dir.join("config.json").display(),
            preprocessing.window
        );
    }
    let detector_load_s = t0.elapsed().as_secs_f64();

    // Scenarios: all read and checked before the other models load or anything is replayed.
    let shared = args
        .shared
        .clone()
        .or_else(|| std::env::var_os("FALLTOOL_SHARED").map(PathBuf::from));
    let mut maps = HashMap::new();
    let dirs = scenario_dirs(&args.scenario)?;
    let mut scenarios = Vec::with_capacity(dirs.len());
    for d in &dirs {
        scenarios.push(load_scenario(
            d,
            shared.as_deref(),
            &preprocessing,
            &planner,
            &mut maps,
            &mut manifest,
        )?);
    }
    let mut names: Vec<&str> = scenarios.iter().map(|s| s.name.as_str()).collect();
    names.sort();
    names.dedup();
    if names.len() != scenarios.len() {
        bail!("two scenarios share a folder name; names must be unique");
    }

    let t0 = Instant::now();
    let localizer_dir = model_dir(&args.localizer, "localizer.json");
    let localizer = Localizer::load(&localizer_dir)
        .with_context(|| format!("cannot load the localizer from {}", localizer_dir.display()))?;
    for f in ["localizer.json", "model.safetensors"] {
        manifest.add_input(&localizer_dir.join(f))?;
    }
    let localizer_load_s = t0.elapsed().as_secs_f64();
    let second_stage = match &args.stage2_features {
        Some(p) => {
            let (x, y) = read_features(p)?;
            manifest.add_input(p)?;
            ctx.info(format!(
                "multi-stage vision: {} on {} feature rows of {}",
                args.stage2_classifier.as_str(),
                x.len(),
                p.display()
            ));
            Some(SecondStage {
                kind: args.stage2_classifier,
                x,
                y,
                seed: args.seed,
            })
        }
        None => None,
    };
    let mut vision = Detector::load(
        &args.vision_model,
        &DetectorOptions {
            backend: args.backend,
            nms: crate::vision::heads::NmsParams {
                conf: args.conf,
                ..DetectorOptions::default().nms
            },
            ..Default::default()
        },
    )
    .with_context(|| {
        format!(
            "cannot load the vision model {}",
            args.vision_model.display()
        )
    })?;
    if second_stage.is_some() && !vision.names().iter().any(|n| n == "person") {
        bail!(
            "--stage2-features: the vision model {} has no COCO \"person\" class",
            args.vision_model.display()
        );
    }
    manifest.add_input(&args.vision_model)?;
    ctx.info(format!(
        "models: detector (windows of {} rows at {} Hz), localizer ({} anchors), vision {} on {}",
        preprocessing.window,
        preprocessing.rate_hz,
        localizer.meta.anchors.len(),
        args.vision_model.display(),
        vision.backend().as_str()
    ));

    let bar = crate::io::progress_bar(scenarios.len() as u64, "scenarios", ctx.quiet);
    let mut replays = Vec::with_capacity(scenarios.len());
    let mut events_jsonl = String::new();
    let mut labelled_fp = String::new();
    for sc in &scenarios {
        let stream = prepare(&sc.stream, &preprocessing, sc.packet_s)
            .with_context(|| format!("scenario {}: cannot prepare the IMU stream", sc.name))?;
        if stream.windows.is_empty() {
            bail!(
                "{}: the IMU stream ({:.2} s) is shorter than one detector window",
                sc.dir.join("scenario.json").display(),
                sc.stream.duration_s()
            );
        }
        let mut stages = ModelStages {
            detector: &detector,
            localizer: &localizer,
            vision: &mut vision,
            grid: &sc.grid,
            planner: &planner,
            fallen_classes: &args.fallen_classes,
            person_classes: &args.person_classes,
            second_stage: second_stage.as_ref(),
            images: HashMap::new(),
        };
        let input = ReplayInput {
            name: &sc.name,
            stream: &stream,
            rssi: &sc.rssi,
            robot: sc.robot,
            camera: &sc.camera,
            truth: sc.truth,
            contact: sc.contact.as_ref(),
        };
        let r = replay(&input, &params, &mut stages)
            .with_context(|| format!("scenario {} ({})", sc.name, sc.dir.display()))?;

        // Per-scenario outputs.
        output.write(
            format!("{}/windows.csv", sc.name),
            windows_csv(&r, &stream).as_bytes(),
        )?;
        for trip in &r.trips {
            let title = format!(
                "{}: trip {} ({})",
                sc.name,
                trip.trigger,
                if trip.plan.is_some() {
                    "planned"
                } else {
                    "no path"
                }
            );
            let png = crate::plot::trip::render_trip(&crate::plot::trip::TripFigure {
                grid: &sc.grid,
                title: &title,
                start: trip.start,
                estimate: Some(trip.estimate),
                truth: sc.truth.position,
                path: trip.plan.as_ref().map_or(&[], |p| p.waypoints.as_slice()),
            })?;
            output.write(format!("{}/trip-{}.png", sc.name, trip.trigger), &png)?;
        }
        for (k, f) in r.frames.iter().enumerate() {
            // Multi-stage: the persons of a frame judged fallen are the fallen boxes.
            let multi_fallen =
                second_stage.is_some() && f.judgement.verdict == FrameVerdict::Fallen;
            let fallen = |d: &Detection| {
                if second_stage.is_some() {
                    multi_fallen && d.class_name == "person"
                } else {
                    class_in(d, &args.fallen_classes)
                }
            };
            let img = stages.image(&f.frame)?;
            let caption = format!(
                "{} t={:.1} s {} → {:?}",
                sc.name, f.time_s, f.view, f.judgement.verdict
            );
            let png = crate::plot::trip::annotate_frame(
                &img,
                &f.judgement.detections,
                &fallen,
                &caption,
            )?;
            output.write(
                format!("{}/frames/{}-{:02}-{}.png", sc.name, f.trigger, k, f.view),
                &png,
            )?;
        }
        // Triggers the robot refuted, with the windows that fired them, labelled ADL: data for
        // retraining the detector (the paper's Online step 8).
        for t in r
            .outcome
            .triggers
            .iter()
            .filter(|t| matches!(t.decision, crate::pipeline::Decision::LabelledFalsePositive))
        {
            let first = (t.window + 1).saturating_sub(args.n);
            let windows: Vec<&[f32]> = (first..=t.window)
                .map(|w| stream.window_values(w))
                .collect();
            labelled_fp.push_str(&serde_json::to_string(&serde_json::json!({
                "scenario": &sc.name,
                "trigger_s": t.time_s,
                "label": 0,
                "class": "adl",
                "first_window": first,
                "window_rows": preprocessing.window,
                "channels": crate::imu::CHANNEL_NAMES,
                "windows": windows,
            }))?);
            labelled_fp.push('\n');
        }
        for e in &r.events {
            events_jsonl.push_str(&serde_json::to_string(e)?);
            events_jsonl.push('\n');
        }
        bar.inc(1);
        replays.push(r);
    }
    bar.finish_and_clear();

    let outcomes: Vec<_> = replays.iter().map(|r| r.outcome.clone()).collect();
    let summary = summarise(&outcomes, args.match_before_s);
    let mut spec = summary.stage_counts.to_spec();
    spec.load.triggers_per_day = summary.false_triggers_per_hour.map(|h| h * 24.0);
    output.write("events.jsonl", events_jsonl.as_bytes())?;
    output.write("labelled_false_positives.jsonl", labelled_fp.as_bytes())?;
    output.write_json(
        "summary.json",
        &serde_json::json!({
            "summary": &summary,
            "scenarios": &outcomes,
            "params": &params,
            "planner": &planner,
        }),
    )?;
    output.write_json("stages.json", &spec)?;
    output.write_json(
        "timing.json",
        &serde_json::json!({
            "load_s": {
                "detector": detector_load_s,
                "localizer": localizer_load_s,
                "vision": vision.load_s,
            },
            "vision_backend": vision.backend().as_str(),
            "stages": latency_stats(&replays),
        }),
    )?;
    manifest.detail("scenarios", &names);
    manifest.detail("recall", summary.recall);
    manifest.detail("false_alarms", summary.false_alarms);
    manifest.detail("vision_backend", vision.backend().as_str());
    for f in ["events.jsonl", "summary.json", "stages.json", "timing.json"] {
        manifest.add_output(f);
    }
    manifest.finish();
    output.write_json("manifest.json", &manifest)?;
    output.commit()?;

    ctx.print_summary(
        &serde_json::json!({"summary": &summary, "scenarios": &outcomes}),
        &table(&summary, &replays),
    )?;

    let mut failed = Vec::new();
    if let Some(min) = args.min_recall {
        match summary.recall {
            Some(r) if r >= min => {}
            r => failed.push(format!(
                "recall {} is below --min-recall {min}",
                fmt_opt(r, 3)
            )),
        }
    }
    if let Some(max) = args.max_false_alarms_per_hour
        && summary.false_alarms_per_hour.is_some_and(|f| f > max)
    {
        failed.push(format!(
            "{} false alarms per hour exceed --max-false-alarms-per-hour {max}",
            fmt_opt(summary.false_alarms_per_hour, 2)
        ));
    }
    if failed.is_empty() {
        Ok(Outcome::Success)
    } else {
        Ok(Outcome::CheckFailed(failed.join("; ")))
    }
}
