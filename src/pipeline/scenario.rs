//! A scenario as the replay needs it: the folder read by [`crate::formats::scenario`], its
//! map grid with the scenario's extra obstacles, and the checks that need the map and the
//! planner (positions on the map, a robot start the planner can leave, a fall inside the
//! recording).

use std::collections::HashMap;
use std::path::{Path, PathBuf};
use std::rc::Rc;

use crate::formats::scenario::FrameSource;
pub use crate::formats::scenario::{
    Contact, ImuStream, RssiSample, SCENARIO_FORMAT, ScenarioError, ScenarioFolder,
    ScenarioFolderError, ScenarioReader, ScenarioSpec, imu_csv_header, scenario_dirs,
};
use crate::io::InputFile;
use crate::map::OccupancyGrid;
use crate::map::planner::{Blocked, PlannerConfig};

use super::{Camera, Robot, TrackPose, Truth};

/// One scenario, read and checked, ready to replay.
#[derive(Debug, Clone)]
pub struct Scenario {
    pub name: String,
    pub dir: PathBuf,
    /// Its `scenario.json`, for messages.
    pub file: PathBuf,
    /// The map's grid with the scenario's extra obstacles.
    pub grid: OccupancyGrid,
    pub stream: ImuStream,
    pub packet_s: f64,
    pub rssi: Vec<RssiSample>,
    pub robot: Robot,
    pub camera: Camera,
    /// Encoded camera frames by key, for frames a recording holds (folder frames are files,
    /// their keys paths).
    pub images: HashMap<String, Rc<[u8]>>,
    /// The robot's recorded poses, when a recording holds them.
    pub track: Option<Vec<TrackPose>>,
    /// Scenario time 0 on the recording clock, ns since the epoch (for folders, the epoch of
    /// the recordings falltool writes).
    pub origin_ns: i64,
    pub truth: Truth,
    pub contact: Option<Contact>,
}

/// The key [`super::Stages::judge`] receives for a frame: its path.
fn key(p: &Path) -> String {
    p.to_string_lossy().into_owned()
}

fn keys(paths: &[PathBuf]) -> Vec<String> {
    paths.iter().map(|p| key(p)).collect()
}

impl Scenario {
    /// Adds the scenario's obstacles to its map and checks its positions against it.
    pub fn new(
        folder: ScenarioFolder,
        planner: &PlannerConfig,
    ) -> Result<Self, ScenarioFolderError> {
        let ScenarioFolder {
            name,
            dir,
            file,
            spec,
            map_path,
            map,
            stream,
            rssi,
            camera,
            inputs: _,
        } = folder;
        let wrong = |field: &str, why: String| ScenarioFolderError::field(&file, field, why);
        let mut grid = map.grid.clone();
        for (k, o) in spec.obstacles.iter().enumerate() {
            if grid.add_obstacle_segment((o[0], o[1]), (o[2], o[3])) == 0 {
                return Err(wrong(
                    &format!("obstacles[{k}]"),
                    format!(
                        "marks no free cell of {} (outside the map, or already a wall)",
                        map_path.display()
                    ),
                ));
            }
        }
        let on_map = |field: &str, p: [f64; 2]| {
            if grid.contains(grid.world_to_pixel(p[0], p[1])) {
                Ok(())
            } else {
                Err(wrong(
                    field,
                    format!(
                        "({}, {}) lies outside the map {}",
                        p[0],
                        p[1],
                        map_path.display()
                    ),
                ))
            }
        };
        on_map("robot.start", spec.robot.start)?;
        if let Some(p) = spec.truth.position {
            on_map("truth.position", p)?;
        }
        let start = spec.robot.start;
        if Blocked::new(&grid, planner).is_blocked(grid.world_to_pixel(start[0], start[1])) {
            return Err(wrong(
                "robot.start",
                format!(
                    "({}, {}) is on an obstacle (or within {} m of one) in {}",
                    start[0],
                    start[1],
                    planner.inflation_radius_m,
                    map_path.display()
                ),
            ));
        }
        let duration = stream.duration_s();
        if let Some(t) = spec.truth.fall_time_s
            && t >= duration
        {
            return Err(wrong(
                "truth.fall_time_s",
                format!("{t} is after the end of the IMU stream ({duration:.2} s)"),
            ));
        }
        let camera = match camera {
            FrameSource::Timed(frames) => {
                Camera::Timed(frames.iter().map(|(t, p)| (*t, key(p))).collect())
            }
            FrameSource::Viewpoints { approach, arrival } => Camera::Viewpoints {
                approach: keys(&approach),
                arrival: keys(&arrival),
            },
        };
        Ok(Self {
            name,
            dir,
            file,
            grid,
            stream,
            packet_s: spec.imu.packet_s,
            rssi,
            robot: Robot {
                start: (start[0], start[1]),
                speed_m_s: spec.robot.speed_m_s,
                timeout_s: spec.robot.timeout_s,
            },
            camera,
            images: HashMap::new(),
            track: None,
            origin_ns: super::recording::RECORDING_EPOCH_NS,
            truth: Truth {
                fall: spec.truth.fall,
                fall_time_s: spec.truth.fall_time_s,
                position: spec.truth.position.map(|p| (p[0], p[1])),
            },
            contact: spec.emergency_contact,
        })
    }
}

/// What a recording may lack and the run supplies.
#[derive(Debug, Clone, Default)]
pub struct RecordingFallbacks {
    /// The map (`--map`), used when the recording has no map topic, or instead of it.
    pub map: Option<OccupancyGrid>,
    /// The robot (`--robot-start`, …), for recordings without falltool's scenario record.
    pub robot: Option<Robot>,
    pub packet_s: f64,
}

impl Scenario {
    /// A trial recording as a scenario: the robot's recorded poses are what happened where
    /// the recording holds them; the ground truth is the scenario record's (a recording
    /// without one is scored as a trial without a fall).
    pub fn from_recording(
        path: &Path,
        trial: super::recording::RecordedTrial,
        fallbacks: &RecordingFallbacks,
    ) -> Result<Self, super::recording::RecordingError> {
        use super::recording::RecordingError;
        let bad = |why: String| RecordingError::Recording {
            bag: path.to_path_buf(),
            why,
        };
        let grid = match (&fallbacks.map, trial.grid) {
            (Some(map), _) => map.clone(),
            (None, Some(grid)) => grid,
            (None, None) => {
                return Err(bad(
                    "the recording has no map (--map-topic); give the map with --map".into(),
                ));
            }
        };
        let info = trial.info;
        let robot = match (&info, fallbacks.robot, &trial.track) {
            (Some(i), _, _) => Robot {
                start: (i.robot.start[0], i.robot.start[1]),
                speed_m_s: i.robot.speed_m_s,
                timeout_s: i.robot.timeout_s,
            },
            (None, Some(r), _) => r,
            (None, None, Some(track)) if !track.is_empty() => Robot {
                start: (track[0].x, track[0].y),
                speed_m_s: 0.5,
                timeout_s: 300.0,
            },
            _ => {
                return Err(bad(
                    "the recording holds neither the robot's poses (--odom-topic) nor falltool's \
                     scenario record (--scenario-topic); give --robot-start"
                        .into(),
                ));
            }
        };
        let name = info.as_ref().map_or_else(
            || {
                path.file_stem()
                    .map(|n| n.to_string_lossy().into_owned())
                    .unwrap_or_else(|| "recording".into())
            },
            |i| i.scenario.clone(),
        );
        let truth = info.as_ref().map_or(
            Truth {
                fall: false,
                fall_time_s: None,
                position: None,
            },
            |i| i.truth.into(),
        );
        Ok(Self {
            name,
            dir: path.to_path_buf(),
            file: path.to_path_buf(),
            grid,
            stream: trial.stream,
            packet_s: info.as_ref().map_or(fallbacks.packet_s, |i| i.packet_s),
            rssi: trial.rssi,
            robot,
            camera: Camera::Recorded(trial.frames),
            images: trial.images,
            track: trial.track,
            origin_ns: trial.origin_ns,
            truth,
            contact: info.and_then(|i| i.emergency_contact),
        })
    }
}

/// Every scenario under `root` (see [`scenario_dirs`]), read and checked in name order, and
/// the files read for them, in reading order.
pub fn load_scenarios(
    root: &Path,
    reader: &mut ScenarioReader,
    planner: &PlannerConfig,
) -> Result<(Vec<Scenario>, Vec<InputFile>), ScenarioFolderError> {
    let dirs = scenario_dirs(root)?;
    let mut scenarios = Vec::with_capacity(dirs.len());
    let mut inputs = Vec::new();
    for d in &dirs {
        let mut folder = reader.read(d)?;
        inputs.append(&mut folder.inputs);
        scenarios.push(Scenario::new(folder, planner)?);
    }
    Ok((scenarios, inputs))
}

/// The scenario names in order, which must be unique (outputs go to `OUT/NAME/`).
pub fn unique_names(scenarios: &[Scenario]) -> Option<Vec<&str>> {
    let mut names: Vec<&str> = scenarios.iter().map(|s| s.name.as_str()).collect();
    names.sort();
    names.dedup();
    (names.len() == scenarios.len()).then_some(names)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A 10 × 10 m free map at 0.5 m per cell, its origin at (0, 0).
    fn write_map(dir: &Path) {
        let (w, h) = (20u32, 20u32);
        let mut pgm = format!("P5\n{w} {h}\n255\n").into_bytes();
        pgm.extend(std::iter::repeat_n(254u8, (w * h) as usize));
        std::fs::write(dir.join("map.pgm"), pgm).unwrap();
        std::fs::write(
            dir.join("map.yaml"),
            "image: map.pgm\nresolution: 0.5\norigin: [0.0, 0.0, 0.0]\nnegate: 0\n\
             occupied_thresh: 0.65\nfree_thresh: 0.196\n",
        )
        .unwrap();
    }

    fn write_scenario(dir: &Path, edit: impl Fn(&mut serde_json::Value)) {
        std::fs::create_dir_all(dir).unwrap();
        write_map(dir);
        let mut imu = imu_csv_header() + "\n";
        for i in 0..400 {
            imu.push_str(&format!("{},0,0,1,0,0,0\n", i as f64 / 200.0));
        }
        std::fs::write(dir.join("imu.csv"), imu).unwrap();
        std::fs::write(dir.join("rssi.csv"), "t_s,a\n0.5,-60\n1.0,\n").unwrap();
        std::fs::write(dir.join("frame.png"), b"not read here").unwrap();
        let mut spec = serde_json::json!({
            "format": SCENARIO_FORMAT,
            "map": "map.yaml",
            "imu": {"segments": [{"csv": "imu.csv", "from_s": 0.5}]},
            "rssi": "rssi.csv",
            "robot": {"start": [1.0, 1.0], "speed_m_s": 0.5},
            "camera": {"viewpoints": {"arrival": ["frame.png"]}},
            "truth": {"fall": true, "fall_time_s": 1.0, "position": [5.0, 5.0]}
        });
        edit(&mut spec);
        std::fs::write(dir.join("scenario.json"), spec.to_string()).unwrap();
    }

    fn load(root: &Path) -> Result<(Vec<Scenario>, Vec<InputFile>), ScenarioFolderError> {
        let mut reader = ScenarioReader::new(None, crate::imu::Accel::Adxl345);
        load_scenarios(root, &mut reader, &PlannerConfig::default())
    }

    #[test]
    fn a_folder_of_scenarios_loads_in_name_order_and_shares_its_map_input() {
        let root = tempfile::tempdir().unwrap();
        write_scenario(&root.path().join("b"), |_| {});
        write_scenario(&root.path().join("a"), |s| {
            s["truth"] = serde_json::json!({"fall": false})
        });
        let (scenarios, inputs) = load(root.path()).unwrap();
        let names: Vec<_> = scenarios.iter().map(|s| s.name.as_str()).collect();
        assert_eq!(names, ["a", "b"]);
        assert_eq!(unique_names(&scenarios).unwrap(), ["a", "b"]);
        let b = &scenarios[1];
        // 400 samples from 0.5 s on: 300 remain.
        assert_eq!(b.stream.len(), 300);
        assert_eq!(b.rssi.len(), 2);
        assert_eq!(b.truth.position, Some((5.0, 5.0)));
        let Camera::Viewpoints { approach, arrival } = &b.camera else {
            panic!("viewpoints expected")
        };
        assert!(approach.is_empty() && arrival[0].ends_with("frame.png"));
        // scenario.json, map.yaml, imu.csv, rssi.csv per scenario: each folder has its own map.
        assert_eq!(inputs.len(), 8);
        assert!(inputs[1].path.ends_with("map.yaml"));
    }

    #[test]
    fn problems_name_the_file_and_the_field_or_line() {
        let root = tempfile::tempdir().unwrap();
        let d = root.path().join("s");
        let message = |edit: &dyn Fn(&mut serde_json::Value)| {
            write_scenario(&d, edit);
            load(&d).unwrap_err().to_string()
        };
        let e = message(&|s| s["truth"]["position"] = serde_json::json!([50.0, 5.0]));
        assert!(
            e.contains("scenario.json: truth.position") && e.contains("outside the map"),
            "{e}"
        );
        let e = message(&|s| s["truth"]["fall_time_s"] = 10.0.into());
        assert!(
            e.contains("after the end of the IMU stream (1.50 s)"),
            "{e}"
        );
        let e = message(&|s| s["map"] = "shared:maps/x.yaml".into());
        assert!(
            e.contains("map is \"shared:maps/x.yaml\"") && e.contains("--shared"),
            "{e}"
        );
        let e = message(&|s| s["rssi"] = "missing.csv".into());
        assert!(
            e.contains("rssi: ") && e.contains("missing.csv does not exist"),
            "{e}"
        );
        write_scenario(&d, |_| {});
        std::fs::write(d.join("rssi.csv"), "t_s,a\n2,-60\n1,-60\n").unwrap();
        let e = load(&d).unwrap_err().to_string();
        assert!(
            e.contains("rssi.csv: line 3") && e.contains("backwards"),
            "{e}"
        );
        let empty = tempfile::tempdir().unwrap();
        let e = load(empty.path()).unwrap_err().to_string();
        assert!(e.contains("no scenario.json"), "{e}");
    }
}
