//! The scenario folder pipeline-run replays (paper §"End-to-End Evaluation"): `scenario.json`
//! and the streams it names (IMU CSV or SisFall trials, RSSI CSV, frames CSV or viewpoint
//! images, the nav2 map). One home for the format: the text parsers, and the folder reader
//! that resolves paths, reads every file once and names the file and the line or field of
//! each problem.

use std::collections::{BTreeMap, HashMap};
use std::path::{Path, PathBuf};
use std::rc::Rc;

use serde::{Deserialize, Serialize};

use crate::imu::{Accel, CHANNEL_NAMES, CHANNELS, SISFALL_RATE_HZ};
use crate::io::InputFile;
use crate::map::LoadedMap;

pub const SCENARIO_FORMAT: &str = "falltool-scenario/1";

/// Header of an IMU stream CSV: scenario time, then the 6 channels in physical units.
pub fn imu_csv_header() -> String {
    format!("t_s,{}", CHANNEL_NAMES.join(","))
}

#[derive(Debug, thiserror::Error)]
pub enum ScenarioError {
    #[error("{field}: {why}")]
    Field { field: String, why: String },
    #[error("line {line}: {why}")]
    Line { line: usize, why: String },
    #[error("invalid JSON: {0}")]
    Json(#[from] serde_json::Error),
}

fn field(field: &str, why: impl Into<String>) -> ScenarioError {
    ScenarioError::Field {
        field: field.to_string(),
        why: why.into(),
    }
}

fn line(line: usize, why: impl Into<String>) -> ScenarioError {
    ScenarioError::Line {
        line,
        why: why.into(),
    }
}

/// `scenario.json`. Paths are relative to the scenario folder; a path starting with `shared:`
/// is relative to the reference-data folder given with `--shared`.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ScenarioSpec {
    pub format: String,
    #[serde(default)]
    pub description: String,
    /// nav2 map_server YAML.
    pub map: String,
    pub imu: ImuSpec,
    /// RSSI the wearable reports (CSV `t_s,<anchor id>…`, dBm, empty or NaN when not heard).
    pub rssi: String,
    pub robot: RobotSpec,
    /// Obstacles the map does not show (a closed door, moved furniture): segments
    /// `[x0, y0, x1, y1]` in the map frame, marked occupied before planning.
    #[serde(default)]
    pub obstacles: Vec<[f64; 4]>,
    pub camera: CameraSpec,
    #[serde(default)]
    pub emergency_contact: Option<Contact>,
    pub truth: TruthSpec,
}

#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ImuSpec {
    /// The wearable sends its samples in packets of this many seconds.
    #[serde(default = "default_packet_s")]
    pub packet_s: f64,
    /// Sampling rate of the stream.
    #[serde(default = "default_rate_hz")]
    pub rate_hz: f64,
    /// Recordings played one after the other.
    pub segments: Vec<ImuSegment>,
}

fn default_packet_s() -> f64 {
    0.5
}

fn default_rate_hz() -> f64 {
    crate::imu::SISFALL_RATE_HZ
}

/// One recording of the stream: a raw SisFall trial file (converted with the detector's
/// accelerometer choice; 200 Hz), or a CSV in physical units ([`imu_csv_header`]).
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ImuSegment {
    #[serde(default)]
    pub sisfall: Option<String>,
    #[serde(default)]
    pub csv: Option<String>,
    /// Play only the part from this second of the recording…
    #[serde(default)]
    pub from_s: Option<f64>,
    /// …up to this one.
    #[serde(default)]
    pub to_s: Option<f64>,
}

#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RobotSpec {
    /// Where the robot waits (its station), map frame, metres.
    pub start: [f64; 2],
    pub speed_m_s: f64,
    /// A trip longer than this is a navigation failure.
    #[serde(default = "default_timeout_s")]
    pub timeout_s: f64,
}

fn default_timeout_s() -> f64 {
    300.0
}

/// The robot camera: frames with scenario timestamps (`frames`: CSV `t_s,image`), or one list
/// or folder of frames per viewpoint (`approach`: shown while the robot drives, the last ones
/// just before arrival; `arrival`: after it arrives), played at the vision rate.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CameraSpec {
    #[serde(default)]
    pub frames: Option<String>,
    #[serde(default)]
    pub viewpoints: Option<Viewpoints>,
}

#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(untagged)]
pub enum Viewpoints {
    /// A folder with `approach/` and `arrival/` subfolders of images (sorted by name).
    Folder(String),
    Lists {
        #[serde(default)]
        approach: Vec<String>,
        #[serde(default)]
        arrival: Vec<String>,
    },
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Contact {
    pub name: String,
    pub phone: String,
    #[serde(default)]
    pub relation: Option<String>,
}

#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TruthSpec {
    pub fall: bool,
    /// Scenario time of the impact.
    #[serde(default)]
    pub fall_time_s: Option<f64>,
    /// Where the person is (map frame), fall or not.
    #[serde(default)]
    pub position: Option<[f64; 2]>,
}

impl ScenarioSpec {
    /// Parses and checks `scenario.json` (everything that can be checked without the files).
    pub fn parse(text: &str) -> Result<Self, ScenarioError> {
        let spec: Self = serde_json::from_str(text)?;
        if spec.format != SCENARIO_FORMAT {
            return Err(field(
                "format",
                format!("{:?}, expected {SCENARIO_FORMAT:?}", spec.format),
            ));
        }
        let positive = |v: f64| v > 0.0 && v.is_finite();
        if !positive(spec.imu.packet_s) {
            return Err(field(
                "imu.packet_s",
                "must be a positive number of seconds",
            ));
        }
        if !positive(spec.imu.rate_hz) {
            return Err(field("imu.rate_hz", "must be a positive number of Hz"));
        }
        if spec.imu.segments.is_empty() {
            return Err(field(
                "imu.segments",
                "the IMU stream is missing (no segment)",
            ));
        }
        for (i, s) in spec.imu.segments.iter().enumerate() {
            let name = format!("imu.segments[{i}]");
            if s.sisfall.is_some() == s.csv.is_some() {
                return Err(field(&name, "needs exactly one of `sisfall` and `csv`"));
            }
            if let (Some(a), Some(b)) = (s.from_s, s.to_s)
                && a >= b
            {
                return Err(field(&name, format!("from_s {a} is not before to_s {b}")));
            }
            if s.from_s.is_some_and(|v| v.is_nan() || v < 0.0) {
                return Err(field(&name, "from_s must be ≥ 0"));
            }
        }
        if !positive(spec.robot.speed_m_s) {
            return Err(field("robot.speed_m_s", "must be a positive speed"));
        }
        if !positive(spec.robot.timeout_s) {
            return Err(field(
                "robot.timeout_s",
                "must be a positive number of seconds",
            ));
        }
        if spec.robot.start.iter().any(|v| !v.is_finite()) {
            return Err(field("robot.start", "must be two finite numbers"));
        }
        if spec.obstacles.iter().flatten().any(|v| !v.is_finite()) {
            return Err(field("obstacles", "segments must be four finite numbers"));
        }
        if spec.camera.frames.is_some() == spec.camera.viewpoints.is_some() {
            return Err(field(
                "camera",
                "needs exactly one of `frames` and `viewpoints`",
            ));
        }
        match (spec.truth.fall, spec.truth.fall_time_s) {
            (true, None) => {
                return Err(field(
                    "truth.fall_time_s",
                    "a fall scenario needs the fall time",
                ));
            }
            (false, Some(_)) => {
                return Err(field("truth.fall_time_s", "given but truth.fall is false"));
            }
            (_, Some(t)) if t.is_nan() || t < 0.0 => {
                return Err(field("truth.fall_time_s", "must be ≥ 0"));
            }
            _ => {}
        }
        Ok(spec)
    }
}

/// Splits a CSV line into trimmed cells (the streams are plain numbers: no quoting).
fn cells(text: &str) -> Vec<&str> {
    text.split(',').map(str::trim).collect()
}

fn timestamp(cell: &str, line_no: usize) -> Result<f64, ScenarioError> {
    let t = number(cell, line_no, "t_s")?;
    if !t.is_finite() {
        return Err(line(line_no, format!("t_s `{cell}` is not a finite time")));
    }
    Ok(t)
}

fn number(cell: &str, line_no: usize, column: &str) -> Result<f64, ScenarioError> {
    cell.parse::<f64>().map_err(|_| {
        line(
            line_no,
            format!("column {column}: `{cell}` is not a number"),
        )
    })
}

/// Data lines of a CSV text with their 1-based line numbers (blank lines skipped).
fn data_lines(text: &str) -> impl Iterator<Item = (usize, &str)> {
    text.lines()
        .enumerate()
        .map(|(i, l)| (i + 1, l.trim_end_matches('\r')))
        .filter(|(_, l)| !l.trim().is_empty())
}

/// A uniform IMU stream in physical units (channel-major).
#[derive(Debug, Clone, PartialEq)]
pub struct ImuStream {
    pub rate_hz: f64,
    pub channels: [Vec<f64>; CHANNELS],
}

impl ImuStream {
    pub fn len(&self) -> usize {
        self.channels[0].len()
    }
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }
    pub fn duration_s(&self) -> f64 {
        self.len() as f64 / self.rate_hz
    }
    /// Appends samples `from..to` of `other` channel by channel.
    pub fn extend(&mut self, other: &[Vec<f64>; CHANNELS], from: usize, to: usize) {
        for (c, x) in self.channels.iter_mut().zip(other) {
            c.extend_from_slice(&x[from..to]);
        }
    }
}

/// The sample range `[from_s, to_s)` of a recording of `n` samples at `rate_hz`.
pub fn segment_range(
    n: usize,
    rate_hz: f64,
    from_s: Option<f64>,
    to_s: Option<f64>,
) -> (usize, usize) {
    let at = |s: f64| ((s * rate_hz).round().max(0.0) as usize).min(n);
    let a = from_s.map_or(0, at);
    let b = to_s.map_or(n, at);
    (a, b.max(a))
}

/// Parses an IMU CSV ([`imu_csv_header`]). Timestamps must increase by one sample period of
/// `rate_hz` (within a quarter period): a stream that goes backwards or skips is an error.
pub fn parse_imu_csv(text: &str, rate_hz: f64) -> Result<[Vec<f64>; CHANNELS], ScenarioError> {
    let mut lines = data_lines(text);
    let (hl, header) = lines.next().ok_or_else(|| line(1, "empty file"))?;
    let head = cells(header);
    if head.first() != Some(&"t_s") || head[1..] != CHANNEL_NAMES {
        return Err(line(hl, format!("header must be `{}`", imu_csv_header())));
    }
    let period = 1.0 / rate_hz;
    let mut out: [Vec<f64>; CHANNELS] = Default::default();
    let mut first_t = None;
    let mut previous_t = f64::NEG_INFINITY;
    for (no, l) in lines {
        let c = cells(l);
        if c.len() != CHANNELS + 1 {
            return Err(line(
                no,
                format!("{} columns, expected {}", c.len(), CHANNELS + 1),
            ));
        }
        let t = timestamp(c[0], no)?;
        if t <= previous_t {
            return Err(line(
                no,
                format!("timestamp {t} goes backwards (previous {previous_t})"),
            ));
        }
        let t0 = *first_t.get_or_insert(t);
        let expected = t0 + out[0].len() as f64 * period;
        if (t - expected).abs() > 0.25 * period {
            return Err(line(
                no,
                format!(
                    "timestamp {t} does not follow a {rate_hz} Hz stream (expected {expected:.6}); \
                     gaps are not supported"
                ),
            ));
        }
        previous_t = t;
        for (k, ch) in out.iter_mut().enumerate() {
            let v = number(c[k + 1], no, CHANNEL_NAMES[k])?;
            if !v.is_finite() {
                return Err(line(no, format!("column {}: not finite", CHANNEL_NAMES[k])));
            }
            ch.push(v);
        }
    }
    if out[0].is_empty() {
        return Err(line(hl, "the stream has no samples"));
    }
    Ok(out)
}

/// One RSSI report of the wearable: dBm by anchor id (anchors not heard are absent).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct RssiSample {
    pub t_s: f64,
    pub rssi: BTreeMap<String, f64>,
}

/// Parses the RSSI CSV: `t_s` then one column per anchor id; empty, `NaN` or `nan` = not heard.
pub fn parse_rssi_csv(text: &str) -> Result<Vec<RssiSample>, ScenarioError> {
    let mut lines = data_lines(text);
    let (hl, header) = lines.next().ok_or_else(|| line(1, "empty file"))?;
    let head = cells(header);
    if head.first() != Some(&"t_s") || head.len() < 2 {
        return Err(line(hl, "header must be `t_s,<anchor id>,…`"));
    }
    let anchors: Vec<String> = head[1..].iter().map(|s| s.to_string()).collect();
    let mut out = Vec::new();
    let mut previous_t = f64::NEG_INFINITY;
    for (no, l) in lines {
        let c = cells(l);
        if c.len() != head.len() {
            return Err(line(
                no,
                format!("{} columns, expected {}", c.len(), head.len()),
            ));
        }
        let t = timestamp(c[0], no)?;
        if t < previous_t {
            return Err(line(
                no,
                format!("timestamp {t} goes backwards (previous {previous_t})"),
            ));
        }
        previous_t = t;
        let mut rssi = BTreeMap::new();
        for (id, cell) in anchors.iter().zip(&c[1..]) {
            if cell.is_empty() || cell.eq_ignore_ascii_case("nan") {
                continue;
            }
            let v = number(cell, no, id)?;
            if !v.is_finite() {
                return Err(line(no, format!("column {id}: not finite")));
            }
            rssi.insert(id.clone(), v);
        }
        out.push(RssiSample { t_s: t, rssi });
    }
    Ok(out)
}

/// Parses a timed frames CSV (`t_s,image`), times non-decreasing.
pub fn parse_frames_csv(text: &str) -> Result<Vec<(f64, String)>, ScenarioError> {
    let mut lines = data_lines(text);
    let (hl, header) = lines.next().ok_or_else(|| line(1, "empty file"))?;
    if cells(header) != ["t_s", "image"] {
        return Err(line(hl, "header must be `t_s,image`"));
    }
    let mut out = Vec::new();
    let mut previous_t = f64::NEG_INFINITY;
    for (no, l) in lines {
        let c = cells(l);
        if c.len() != 2 || c[1].is_empty() {
            return Err(line(no, "expected `t_s,image`"));
        }
        let t = timestamp(c[0], no)?;
        if t < previous_t {
            return Err(line(
                no,
                format!("timestamp {t} goes backwards (previous {previous_t})"),
            ));
        }
        previous_t = t;
        out.push((t, c[1].to_string()));
    }
    Ok(out)
}

/// A problem with a scenario folder, naming the file and the field or line.
#[derive(Debug, thiserror::Error)]
pub enum ScenarioFolderError {
    #[error("cannot read {}", path.display())]
    Read {
        path: PathBuf,
        source: std::io::Error,
    },
    #[error("{}: no scenario.json, and no subfolder with one", .0.display())]
    NoScenario(PathBuf),
    /// A field of `scenario.json` or a line of a stream file.
    #[error("{}: {problem}", file.display())]
    In {
        file: PathBuf,
        problem: ScenarioError,
    },
    #[error(
        "{}: {field} is {text:?}, a shared: path, but no --shared folder was given (or \
         FALLTOOL_SHARED set)",
        file.display()
    )]
    SharedWithoutRoot {
        file: PathBuf,
        field: String,
        text: String,
    },
    #[error("{}: cannot load map", file.display())]
    Map {
        file: PathBuf,
        #[source]
        source: crate::map::MapError,
    },
    #[error("invalid SisFall trial {}", path.display())]
    SisFall {
        path: PathBuf,
        #[source]
        source: crate::imu::ParseError,
    },
}

impl ScenarioFolderError {
    /// A field of `file` (a scenario.json or frames list) that is wrong.
    pub fn field(file: &Path, name: &str, why: impl Into<String>) -> Self {
        Self::In {
            file: file.to_path_buf(),
            problem: field(name, why),
        }
    }

    fn within(file: &Path) -> impl FnOnce(ScenarioError) -> Self + '_ {
        move |problem| Self::In {
            file: file.to_path_buf(),
            problem,
        }
    }
}

/// The scenario folders under `root`, in name order: `root` itself when it holds a
/// `scenario.json`, else its subfolders that do.
pub fn scenario_dirs(root: &Path) -> Result<Vec<PathBuf>, ScenarioFolderError> {
    if root.join("scenario.json").is_file() {
        return Ok(vec![root.to_path_buf()]);
    }
    let read_err = |source| ScenarioFolderError::Read {
        path: root.to_path_buf(),
        source,
    };
    let mut dirs = Vec::new();
    for e in std::fs::read_dir(root).map_err(read_err)? {
        let p = e.map_err(read_err)?.path();
        if p.join("scenario.json").is_file() {
            dirs.push(p);
        }
    }
    dirs.sort();
    if dirs.is_empty() {
        return Err(ScenarioFolderError::NoScenario(root.to_path_buf()));
    }
    Ok(dirs)
}

/// The camera of a scenario, its images resolved to existing files.
#[derive(Debug, Clone, PartialEq)]
pub enum FrameSource {
    Timed(Vec<(f64, PathBuf)>),
    Viewpoints {
        approach: Vec<PathBuf>,
        arrival: Vec<PathBuf>,
    },
}

/// One scenario folder, read: its spec and every stream it names.
#[derive(Debug, Clone)]
pub struct ScenarioFolder {
    /// The folder's name.
    pub name: String,
    pub dir: PathBuf,
    /// `dir/scenario.json`.
    pub file: PathBuf,
    pub spec: ScenarioSpec,
    pub map_path: PathBuf,
    pub map: Rc<LoadedMap>,
    /// The segments, one after the other.
    pub stream: ImuStream,
    pub rssi: Vec<RssiSample>,
    pub camera: FrameSource,
    /// Every file read for this scenario (a map shared with an earlier scenario is not
    /// listed again), in reading order.
    pub inputs: Vec<InputFile>,
}

/// Reads scenario folders; maps shared between scenarios are loaded once.
pub struct ScenarioReader<'a> {
    /// Where `shared:` paths point.
    shared: Option<&'a Path>,
    /// How SisFall segments are converted to g (the detector's choice).
    accel: Accel,
    maps: HashMap<PathBuf, Rc<LoadedMap>>,
}

/// Resolves the paths one file names, relative to its folder or the shared root.
struct Resolver<'a> {
    dir: &'a Path,
    shared: Option<&'a Path>,
    file: &'a Path,
}

impl Resolver<'_> {
    fn path(&self, field: &str, text: &str) -> Result<PathBuf, ScenarioFolderError> {
        let p = if let Some(rest) = text.strip_prefix("shared:") {
            let Some(root) = self.shared else {
                return Err(ScenarioFolderError::SharedWithoutRoot {
                    file: self.file.to_path_buf(),
                    field: field.to_string(),
                    text: text.to_string(),
                });
            };
            root.join(rest)
        } else {
            self.dir.join(text)
        };
        if !p.exists() {
            return Err(ScenarioFolderError::field(
                self.file,
                field,
                format!("{} does not exist", p.display()),
            ));
        }
        Ok(p)
    }
}

/// Reads a file whole and records it as an input.
fn read_input(path: &Path, inputs: &mut Vec<InputFile>) -> Result<Vec<u8>, ScenarioFolderError> {
    let bytes = std::fs::read(path).map_err(|source| ScenarioFolderError::Read {
        path: path.to_path_buf(),
        source,
    })?;
    inputs.push(InputFile::from_bytes(path, &bytes));
    Ok(bytes)
}

fn read_text_input(
    path: &Path,
    inputs: &mut Vec<InputFile>,
) -> Result<String, ScenarioFolderError> {
    let bytes = read_input(path, inputs)?;
    String::from_utf8(bytes).map_err(|e| ScenarioFolderError::Read {
        path: path.to_path_buf(),
        source: std::io::Error::new(std::io::ErrorKind::InvalidData, e),
    })
}

/// The images directly in `dir` (the shared [`crate::formats::images::list_images`]), or none
/// when `dir` does not exist: a viewpoints folder may have only one of approach/ and arrival/.
fn images_in(dir: &Path) -> Result<Vec<PathBuf>, ScenarioFolderError> {
    if !dir.is_dir() {
        return Ok(Vec::new());
    }
    crate::formats::images::list_images(dir).map_err(|e| ScenarioFolderError::Read {
        path: e.dir,
        source: e.source,
    })
}

impl<'a> ScenarioReader<'a> {
    pub fn new(shared: Option<&'a Path>, accel: Accel) -> Self {
        Self {
            shared,
            accel,
            maps: HashMap::new(),
        }
    }

    /// Reads and checks `dir/scenario.json` and the files it names (everything that can be
    /// checked without the models).
    pub fn read(&mut self, dir: &Path) -> Result<ScenarioFolder, ScenarioFolderError> {
        let file = dir.join("scenario.json");
        let mut inputs = Vec::new();
        let text = read_text_input(&file, &mut inputs)?;
        let spec = ScenarioSpec::parse(&text).map_err(ScenarioFolderError::within(&file))?;
        let at = Resolver {
            dir,
            shared: self.shared,
            file: &file,
        };
        let name = dir
            .file_name()
            .map(|n| n.to_string_lossy().into_owned())
            .unwrap_or_else(|| "scenario".into());
        let map_path = at.path("map", &spec.map)?;
        let map = self.map(&file, &map_path, &mut inputs)?;
        let stream = self.imu_stream(&spec, &at, &mut inputs)?;
        let rssi_path = at.path("rssi", &spec.rssi)?;
        let rssi = parse_rssi_csv(&read_text_input(&rssi_path, &mut inputs)?)
            .map_err(ScenarioFolderError::within(&rssi_path))?;
        let camera = self.camera(&spec, &at, &mut inputs)?;
        Ok(ScenarioFolder {
            name,
            dir: dir.to_path_buf(),
            file: file.clone(),
            spec,
            map_path,
            map,
            stream,
            rssi,
            camera,
            inputs,
        })
    }

    fn map(
        &mut self,
        file: &Path,
        map_path: &Path,
        inputs: &mut Vec<InputFile>,
    ) -> Result<Rc<LoadedMap>, ScenarioFolderError> {
        if let Some(m) = self.maps.get(map_path) {
            return Ok(m.clone());
        }
        let m = Rc::new(
            crate::map::load(map_path).map_err(|source| ScenarioFolderError::Map {
                file: file.to_path_buf(),
                source,
            })?,
        );
        read_input(map_path, inputs)?;
        self.maps.insert(map_path.to_path_buf(), m.clone());
        Ok(m)
    }

    /// The IMU stream, segment after segment.
    fn imu_stream(
        &self,
        spec: &ScenarioSpec,
        at: &Resolver,
        inputs: &mut Vec<InputFile>,
    ) -> Result<ImuStream, ScenarioFolderError> {
        let rate = spec.imu.rate_hz;
        let mut stream = ImuStream {
            rate_hz: rate,
            channels: Default::default(),
        };
        let mut raw = Vec::new();
        for (i, seg) in spec.imu.segments.iter().enumerate() {
            let name = format!("imu.segments[{i}]");
            let channels = if let Some(s) = &seg.sisfall {
                if rate != SISFALL_RATE_HZ {
                    return Err(ScenarioFolderError::field(
                        at.file,
                        &name,
                        format!(
                            "a SisFall trial is {SISFALL_RATE_HZ} Hz but imu.rate_hz is {rate}"
                        ),
                    ));
                }
                let p = at.path(&name, s)?;
                let bytes = read_input(&p, inputs)?;
                crate::imu::parse_sisfall(&bytes, &mut raw)
                    .map_err(|source| ScenarioFolderError::SisFall { path: p, source })?;
                crate::imu::to_physical(&raw, self.accel)
            } else {
                let p = at.path(&name, seg.csv.as_deref().unwrap_or_default())?;
                parse_imu_csv(&read_text_input(&p, inputs)?, rate)
                    .map_err(ScenarioFolderError::within(&p))?
            };
            let (a, b) = segment_range(channels[0].len(), rate, seg.from_s, seg.to_s);
            if a == b {
                return Err(ScenarioFolderError::field(
                    at.file,
                    &name,
                    format!(
                        "selects no samples ({} in the recording)",
                        channels[0].len()
                    ),
                ));
            }
            stream.extend(&channels, a, b);
        }
        Ok(stream)
    }

    fn camera(
        &self,
        spec: &ScenarioSpec,
        at: &Resolver,
        inputs: &mut Vec<InputFile>,
    ) -> Result<FrameSource, ScenarioFolderError> {
        if let Some(frames) = &spec.camera.frames {
            let p = at.path("camera.frames", frames)?;
            let list = parse_frames_csv(&read_text_input(&p, inputs)?)
                .map_err(ScenarioFolderError::within(&p))?;
            let frames_at = Resolver {
                dir: p.parent().unwrap_or(at.dir),
                shared: self.shared,
                file: &p,
            };
            let timed = list
                .into_iter()
                .enumerate()
                .map(|(k, (t, image))| {
                    Ok((t, frames_at.path(&format!("frame {}", k + 1), &image)?))
                })
                .collect::<Result<_, ScenarioFolderError>>()?;
            return Ok(FrameSource::Timed(timed));
        }
        match spec.camera.viewpoints.as_ref() {
            Some(Viewpoints::Folder(f)) => {
                let root = at.path("camera.viewpoints", f)?;
                let approach = images_in(&root.join("approach"))?;
                let arrival = images_in(&root.join("arrival"))?;
                if approach.is_empty() && arrival.is_empty() {
                    return Err(ScenarioFolderError::field(
                        at.file,
                        "camera.viewpoints",
                        format!("{} has no images in approach/ or arrival/", root.display()),
                    ));
                }
                Ok(FrameSource::Viewpoints { approach, arrival })
            }
            Some(Viewpoints::Lists { approach, arrival }) => {
                let resolve = |field: &str, list: &[String]| {
                    list.iter()
                        .enumerate()
                        .map(|(k, s)| at.path(&format!("{field}[{k}]"), s))
                        .collect::<Result<Vec<_>, _>>()
                };
                Ok(FrameSource::Viewpoints {
                    approach: resolve("camera.viewpoints.approach", approach)?,
                    arrival: resolve("camera.viewpoints.arrival", arrival)?,
                })
            }
            None => unreachable!("ScenarioSpec::parse checks that a camera source is given"),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn minimal() -> serde_json::Value {
        serde_json::json!({
            "format": SCENARIO_FORMAT,
            "map": "map.yaml",
            "imu": {"segments": [{"csv": "imu.csv"}]},
            "rssi": "rssi.csv",
            "robot": {"start": [0.0, 0.0], "speed_m_s": 0.3},
            "camera": {"viewpoints": {"arrival": ["a.png"]}},
            "truth": {"fall": true, "fall_time_s": 3.0}
        })
    }

    #[test]
    fn spec_defaults_and_checks() {
        let s = ScenarioSpec::parse(&minimal().to_string()).unwrap();
        assert_eq!(s.imu.packet_s, 0.5);
        assert_eq!(s.imu.rate_hz, 200.0);
        assert_eq!(s.robot.timeout_s, 300.0);
        let bad = |edit: &dyn Fn(&mut serde_json::Value), needle: &str| {
            let mut v = minimal();
            edit(&mut v);
            let e = ScenarioSpec::parse(&v.to_string()).unwrap_err().to_string();
            assert!(e.contains(needle), "{e}");
        };
        bad(
            &|v| v["imu"]["segments"] = serde_json::json!([]),
            "IMU stream is missing",
        );
        bad(
            &|v| v["truth"] = serde_json::json!({"fall": true}),
            "fall time",
        );
        bad(&|v| v["robot"]["speed_m_s"] = 0.0.into(), "robot.speed_m_s");
        bad(&|v| v["camera"] = serde_json::json!({}), "camera");
        bad(&|v| v["extra"] = 1.into(), "unknown field");
        bad(&|v| v["format"] = "x".into(), "format");
    }

    #[test]
    fn imu_csv_rejects_backwards_and_gaps() {
        let h = imu_csv_header();
        let ok = format!("{h}\n0.0,1,0,0,0,0,0\n0.005,1,0,0,0,0,0\r\n0.01,1,0,0,0,0,2\n");
        let ch = parse_imu_csv(&ok, 200.0).unwrap();
        assert_eq!(ch[0].len(), 3);
        assert_eq!(ch[5][2], 2.0);
        let back = format!("{h}\n0.0,1,0,0,0,0,0\n0.005,1,0,0,0,0,0\n0.004,1,0,0,0,0,0\n");
        let e = parse_imu_csv(&back, 200.0).unwrap_err().to_string();
        assert!(e.starts_with("line 4:") && e.contains("backwards"), "{e}");
        let gap = format!("{h}\n0.0,1,0,0,0,0,0\n0.02,1,0,0,0,0,0\n");
        assert!(
            parse_imu_csv(&gap, 200.0)
                .unwrap_err()
                .to_string()
                .contains("line 3")
        );
        let word = format!("{h}\n0.0,1,x,0,0,0,0\n");
        let e = parse_imu_csv(&word, 200.0).unwrap_err().to_string();
        assert!(e.contains("line 2") && e.contains("acc_y_g"), "{e}");
    }

    #[test]
    fn rssi_csv_reads_missing_and_rejects_backwards() {
        let s = parse_rssi_csv("t_s,3,4\n1.0,-60,\n1.5,NaN,-70.5\n").unwrap();
        assert_eq!(s.len(), 2);
        assert_eq!(s[0].rssi.get("3"), Some(&-60.0));
        assert!(!s[0].rssi.contains_key("4"));
        assert_eq!(s[1].rssi.len(), 1);
        let e = parse_rssi_csv("t_s,3\n2.0,-60\n1.0,-61\n")
            .unwrap_err()
            .to_string();
        assert!(e.contains("line 3") && e.contains("backwards"), "{e}");
    }

    #[test]
    fn viewpoint_folders_list_images_and_may_be_missing() {
        let dir = tempfile::tempdir().unwrap();
        assert!(images_in(&dir.path().join("approach")).unwrap().is_empty());
        for name in ["b.png", "a.PPM", "c.txt"] {
            std::fs::write(dir.path().join(name), b"").unwrap();
        }
        let names: Vec<_> = images_in(dir.path())
            .unwrap()
            .iter()
            .map(|p| p.file_name().unwrap().to_string_lossy().into_owned())
            .collect();
        assert_eq!(names, ["a.PPM", "b.png"]);
    }

    #[test]
    fn segment_ranges_clip() {
        assert_eq!(segment_range(1000, 200.0, Some(1.0), Some(2.0)), (200, 400));
        assert_eq!(segment_range(100, 200.0, None, Some(5.0)), (0, 100));
        assert_eq!(segment_range(100, 200.0, Some(5.0), None), (100, 100));
    }
}
