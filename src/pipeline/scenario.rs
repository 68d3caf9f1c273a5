//! The recorded inputs of one replayed scenario (`scenario.json` and the streams it names),
//! parsed from text. Reading files and resolving paths is the command's job.

use std::collections::BTreeMap;

use serde::{Deserialize, Serialize};

use crate::imu::{CHANNEL_NAMES, CHANNELS};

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
    fn segment_ranges_clip() {
        assert_eq!(segment_range(1000, 200.0, Some(1.0), Some(2.0)), (200, 400));
        assert_eq!(segment_range(100, 200.0, None, Some(5.0)), (0, 100));
        assert_eq!(segment_range(100, 200.0, Some(5.0), None), (100, 100));
    }
}
