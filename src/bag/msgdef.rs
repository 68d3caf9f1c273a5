//! ROS 2 `.msg` definitions: the `ros2msg` text that MCAP schemas and rosbag2
//! `message_definitions` carry (the main type first, then dependencies, each after a line of
//! `=` and a `MSG: pkg/Name` line), parsed into a registry that the CDR decoder walks.
//!
//! Built-in definitions for the standard types a trial recording carries (std_msgs,
//! builtin_interfaces, geometry_msgs, sensor_msgs, nav_msgs, tf2_msgs, visualization_msgs,
//! rcl_interfaces as ROS 2 Humble ships them; vision_msgs as its 4.x releases define them) are
//! used when a bag carries no
//! definition (older sqlite3 bags) or an unusable one, and when falltool writes a bag.

use std::collections::BTreeMap;

use super::BagError;

/// A primitive CDR type.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Primitive {
    Bool,
    Byte,
    Char,
    Int8,
    UInt8,
    Int16,
    UInt16,
    Int32,
    UInt32,
    Int64,
    UInt64,
    Float32,
    Float64,
}

impl Primitive {
    fn parse(name: &str) -> Option<Self> {
        Some(match name {
            "bool" => Self::Bool,
            "byte" => Self::Byte,
            "char" => Self::Char,
            "int8" => Self::Int8,
            "uint8" => Self::UInt8,
            "int16" => Self::Int16,
            "uint16" => Self::UInt16,
            "int32" => Self::Int32,
            "uint32" => Self::UInt32,
            "int64" => Self::Int64,
            "uint64" => Self::UInt64,
            "float32" => Self::Float32,
            "float64" => Self::Float64,
            _ => return None,
        })
    }

    /// The name a `.msg` file uses.
    pub fn name(self) -> &'static str {
        match self {
            Self::Bool => "bool",
            Self::Byte => "byte",
            Self::Char => "char",
            Self::Int8 => "int8",
            Self::UInt8 => "uint8",
            Self::Int16 => "int16",
            Self::UInt16 => "uint16",
            Self::Int32 => "int32",
            Self::UInt32 => "uint32",
            Self::Int64 => "int64",
            Self::UInt64 => "uint64",
            Self::Float32 => "float32",
            Self::Float64 => "float64",
        }
    }

    /// The type id of REP 2011's type descriptions (`type_description_interfaces/FieldType`).
    fn type_id(self) -> usize {
        match self {
            Self::Int8 => 2,
            Self::UInt8 => 3,
            Self::Int16 => 4,
            Self::UInt16 => 5,
            Self::Int32 => 6,
            Self::UInt32 => 7,
            Self::Int64 => 8,
            Self::UInt64 => 9,
            Self::Float32 => 10,
            Self::Float64 => 11,
            Self::Char => 13,
            Self::Bool => 15,
            Self::Byte => 16,
        }
    }

    /// Size on the wire, which is also its CDR alignment.
    pub fn size(self) -> usize {
        match self {
            Self::Bool | Self::Byte | Self::Char | Self::Int8 | Self::UInt8 => 1,
            Self::Int16 | Self::UInt16 => 2,
            Self::Int32 | Self::UInt32 | Self::Float32 => 4,
            Self::Int64 | Self::UInt64 | Self::Float64 => 8,
        }
    }
}

/// The element type of a field.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum BaseType {
    Primitive(Primitive),
    String,
    WString,
    /// A nested message, by its normalised name `pkg/msg/Name`.
    Message(String),
}

/// Whether a field holds one value, a fixed-size array or a sequence.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Arity {
    Single,
    Fixed(usize),
    /// `T[]` or `T[<=N]`: a u32 count, then the elements.
    Sequence,
}

#[derive(Debug, Clone, PartialEq, Eq)]
pub struct FieldDef {
    pub name: String,
    pub base: BaseType,
    pub arity: Arity,
}

/// One message type: its fields in wire order.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct MessageDef {
    pub name: String,
    pub fields: Vec<FieldDef>,
}

/// All message types known for decoding one topic (its type and every dependency).
#[derive(Debug, Clone, Default)]
pub struct Registry {
    pub types: BTreeMap<String, MessageDef>,
}

/// `pkg/Name`, `pkg/msg/Name` → `pkg/msg/Name`.
pub fn normalise_type_name(name: &str) -> String {
    let parts: Vec<&str> = name.trim().split('/').collect();
    match parts.as_slice() {
        [pkg, n] => format!("{pkg}/msg/{n}"),
        _ => name.trim().to_string(),
    }
}

fn package_of(full: &str) -> &str {
    full.split('/').next().unwrap_or("")
}

impl Registry {
    /// Parses `text` (ros2msg, with `===`/`MSG:` dependency sections) as the definition of
    /// `type_name`.
    pub fn parse(type_name: &str, text: &str) -> Result<Self, BagError> {
        let mut reg = Registry::default();
        let mut current = normalise_type_name(type_name);
        let mut body: Vec<&str> = Vec::new();
        let mut lines = text.lines().peekable();
        while let Some(line) = lines.next() {
            let trimmed = line.trim();
            if trimmed.len() >= 3 && trimmed.chars().all(|c| c == '=') {
                reg.add_section(&current, &body)?;
                body.clear();
                // The next non-empty line names the dependency.
                let mut header = None;
                for next in lines.by_ref() {
                    let t = next.trim();
                    if !t.is_empty() {
                        header = Some(t);
                        break;
                    }
                }
                let header = header.ok_or_else(|| BagError::Definition {
                    type_name: type_name.to_string(),
                    why: "a `===` separator is not followed by `MSG: pkg/Name`".into(),
                })?;
                let name = header
                    .strip_prefix("MSG:")
                    .ok_or_else(|| BagError::Definition {
                        type_name: type_name.to_string(),
                        why: format!("expected `MSG: pkg/Name` after `===`, found `{header}`"),
                    })?;
                current = normalise_type_name(name);
                continue;
            }
            body.push(line);
        }
        reg.add_section(&current, &body)?;
        Ok(reg)
    }

    fn add_section(&mut self, full_name: &str, lines: &[&str]) -> Result<(), BagError> {
        let pkg = package_of(full_name).to_string();
        let mut fields = Vec::new();
        for (n, raw) in lines.iter().enumerate() {
            let line = raw.split('#').next().unwrap_or("").trim();
            if line.is_empty() {
                continue;
            }
            let err = |why: String| BagError::Definition {
                type_name: full_name.to_string(),
                why: format!("line {} `{}`: {why}", n + 1, raw.trim()),
            };
            let mut parts = line.split_whitespace();
            let ty = parts.next().ok_or_else(|| err("no type".into()))?;
            let rest = parts.collect::<Vec<_>>().join(" ");
            // Constants (`TYPE NAME=VALUE`) are not on the wire.
            let name_part = rest.split_whitespace().next().unwrap_or("");
            if name_part.contains('=') || rest.trim_start().starts_with('=') {
                continue;
            }
            if name_part.is_empty() {
                return Err(err("no field name".into()));
            }
            let (base_text, arity) = parse_arity(ty).map_err(err)?;
            let base_text = base_text.split("<=").next().unwrap_or(base_text);
            let base = if let Some(p) = Primitive::parse(base_text) {
                BaseType::Primitive(p)
            } else if base_text == "string" {
                BaseType::String
            } else if base_text == "wstring" {
                BaseType::WString
            } else if base_text == "time" {
                BaseType::Message("builtin_interfaces/msg/Time".into())
            } else if base_text == "duration" {
                BaseType::Message("builtin_interfaces/msg/Duration".into())
            } else if base_text == "Header" {
                BaseType::Message("std_msgs/msg/Header".into())
            } else if base_text.contains('/') {
                BaseType::Message(normalise_type_name(base_text))
            } else {
                BaseType::Message(format!("{pkg}/msg/{base_text}"))
            };
            fields.push(FieldDef {
                name: name_part.to_string(),
                base,
                arity,
            });
        }
        self.types.insert(
            full_name.to_string(),
            MessageDef {
                name: full_name.to_string(),
                fields,
            },
        );
        Ok(())
    }

    /// Adds the types of `other` that this registry lacks.
    pub fn merge_missing(&mut self, other: &Registry) {
        for (k, v) in &other.types {
            self.types.entry(k.clone()).or_insert_with(|| v.clone());
        }
    }

    /// Checks that `root` and every type it refers to are defined.
    pub fn check_complete(&self, root: &str) -> Result<(), BagError> {
        let mut stack = vec![normalise_type_name(root)];
        let mut seen = std::collections::BTreeSet::new();
        while let Some(t) = stack.pop() {
            if !seen.insert(t.clone()) {
                continue;
            }
            let def = self.types.get(&t).ok_or_else(|| BagError::Definition {
                type_name: root.to_string(),
                why: format!("no definition of `{t}`"),
            })?;
            for f in &def.fields {
                if let BaseType::Message(m) = &f.base {
                    stack.push(m.clone());
                }
            }
        }
        Ok(())
    }

    pub fn get(&self, name: &str) -> Option<&MessageDef> {
        self.types.get(&normalise_type_name(name))
    }

    /// The `ros2msg` text of `root` as rosbag2 writes it into MCAP schemas and `.db3`
    /// `message_definitions`: the root's fields, then every type it depends on (in the order
    /// first used, depth first), each after a line of 80 `=` and `MSG: pkg/Name`. [`parse`]
    /// reads it back to the same registry.
    ///
    /// [`parse`]: Registry::parse
    pub fn ros2msg(&self, root: &str) -> Result<String, BagError> {
        let root = normalise_type_name(root);
        self.check_complete(&root)?;
        let mut order = vec![root.clone()];
        let mut k = 0;
        while k < order.len() {
            for f in &self.types[&order[k]].fields {
                if let BaseType::Message(name) = &f.base
                    && !order.contains(name)
                {
                    order.push(name.clone());
                }
            }
            k += 1;
        }
        let mut text = String::new();
        for (i, name) in order.iter().enumerate() {
            if i > 0 {
                text.push_str(&"=".repeat(80));
                text.push_str("\nMSG: ");
                text.push_str(&short_type_name(name));
                text.push('\n');
            }
            for f in &self.types[name].fields {
                let base = match &f.base {
                    BaseType::Primitive(p) => p.name().to_string(),
                    BaseType::String => "string".into(),
                    BaseType::WString => "wstring".into(),
                    BaseType::Message(m) => short_type_name(m),
                };
                let arity = match f.arity {
                    Arity::Single => String::new(),
                    Arity::Fixed(n) => format!("[{n}]"),
                    Arity::Sequence => "[]".into(),
                };
                text.push_str(&format!("{base}{arity} {}\n", f.name));
            }
        }
        Ok(text)
    }
}

impl Registry {
    /// The RIHS01 type description hash of `root` (REP 2011), as rosbag2 (Jazzy) stores it
    /// beside each `.db3` message definition and Python `rosbags` checks it: SHA-256 of the
    /// type description as Python's `json.dumps` writes it, the root's fields and every type it
    /// references, sorted by name. Bounded strings and sequences hash as unbounded ones (the
    /// registry does not keep bounds; none of the built-in types has one).
    pub fn type_description_hash(&self, root: &str) -> Result<String, BagError> {
        use sha2::Digest;
        let root = normalise_type_name(root);
        self.check_complete(&root)?;
        let mut referenced = std::collections::BTreeSet::new();
        let mut stack = vec![root.clone()];
        while let Some(name) = stack.pop() {
            for f in &self.types[&name].fields {
                if let BaseType::Message(m) = &f.base
                    && m != &root
                    && referenced.insert(m.clone())
                {
                    stack.push(m.clone());
                }
            }
        }
        let quote = |s: &str| serde_json::to_string(s).unwrap_or_default();
        let describe = |name: &str| -> String {
            let def = &self.types[name];
            let placeholder = [FieldDef {
                name: "structure_needs_at_least_one_member".into(),
                base: BaseType::Primitive(Primitive::UInt8),
                arity: Arity::Single,
            }];
            let fields = if def.fields.is_empty() {
                &placeholder[..]
            } else {
                &def.fields[..]
            };
            let fields: Vec<String> = fields
                .iter()
                .map(|f| {
                    let (increment, capacity) = match f.arity {
                        Arity::Single => (0, 0),
                        Arity::Fixed(n) => (48, n),
                        Arity::Sequence => (144, 0),
                    };
                    let (id, nested) = match &f.base {
                        BaseType::Primitive(p) => (p.type_id(), ""),
                        BaseType::String => (17, ""),
                        BaseType::WString => (18, ""),
                        BaseType::Message(m) => (1, m.as_str()),
                    };
                    format!(
                        "{{\"name\": {}, \"type\": {{\"type_id\": {}, \"capacity\": {capacity}, \
                         \"string_capacity\": 0, \"nested_type_name\": {}}}}}",
                        quote(&f.name),
                        increment + id,
                        quote(nested)
                    )
                })
                .collect();
            format!(
                "{{\"type_name\": {}, \"fields\": [{}]}}",
                quote(name),
                fields.join(", ")
            )
        };
        let references: Vec<String> = referenced.iter().map(|n| describe(n)).collect();
        let json = format!(
            "{{\"type_description\": {}, \"referenced_type_descriptions\": [{}]}}",
            describe(&root),
            references.join(", ")
        );
        let digest = sha2::Sha256::digest(json.as_bytes());
        let hex: String = digest.iter().map(|b| format!("{b:02x}")).collect();
        Ok(format!("RIHS01_{hex}"))
    }
}

/// `pkg/msg/Name` as `.msg` files name it: `pkg/Name`.
fn short_type_name(name: &str) -> String {
    match name.split('/').collect::<Vec<_>>()[..] {
        [pkg, "msg", ty] => format!("{pkg}/{ty}"),
        _ => name.to_string(),
    }
}

fn parse_arity(ty: &str) -> Result<(&str, Arity), String> {
    let Some(open) = ty.find('[') else {
        return Ok((ty, Arity::Single));
    };
    let inner = ty[open + 1..]
        .strip_suffix(']')
        .ok_or_else(|| format!("unbalanced brackets in `{ty}`"))?;
    let base = &ty[..open];
    if inner.is_empty() || inner.starts_with("<=") {
        Ok((base, Arity::Sequence))
    } else {
        let n = inner
            .parse::<usize>()
            .map_err(|_| format!("bad array size `{inner}`"))?;
        Ok((base, Arity::Fixed(n)))
    }
}

/// Definitions falltool ships for the message types it needs, in the same text format.
const BUILTIN: &[(&str, &str)] = &[
    ("builtin_interfaces/msg/Time", "int32 sec\nuint32 nanosec\n"),
    (
        "builtin_interfaces/msg/Duration",
        "int32 sec\nuint32 nanosec\n",
    ),
    (
        "std_msgs/msg/Header",
        "builtin_interfaces/Time stamp\nstring frame_id\n",
    ),
    ("std_msgs/msg/String", "string data\n"),
    ("std_msgs/msg/Bool", "bool data\n"),
    ("std_msgs/msg/Byte", "byte data\n"),
    ("std_msgs/msg/Char", "char data\n"),
    ("std_msgs/msg/Int8", "int8 data\n"),
    ("std_msgs/msg/UInt8", "uint8 data\n"),
    ("std_msgs/msg/Int16", "int16 data\n"),
    ("std_msgs/msg/UInt16", "uint16 data\n"),
    ("std_msgs/msg/Int32", "int32 data\n"),
    ("std_msgs/msg/UInt32", "uint32 data\n"),
    ("std_msgs/msg/Int64", "int64 data\n"),
    ("std_msgs/msg/UInt64", "uint64 data\n"),
    ("std_msgs/msg/Float32", "float32 data\n"),
    ("std_msgs/msg/Float64", "float64 data\n"),
    ("std_msgs/msg/Empty", ""),
    (
        "geometry_msgs/msg/Point",
        "float64 x\nfloat64 y\nfloat64 z\n",
    ),
    (
        "geometry_msgs/msg/Vector3",
        "float64 x\nfloat64 y\nfloat64 z\n",
    ),
    (
        "geometry_msgs/msg/Quaternion",
        "float64 x\nfloat64 y\nfloat64 z\nfloat64 w\n",
    ),
    (
        "geometry_msgs/msg/Pose",
        "geometry_msgs/Point position\ngeometry_msgs/Quaternion orientation\n",
    ),
    (
        "geometry_msgs/msg/PoseWithCovariance",
        "geometry_msgs/Pose pose\nfloat64[36] covariance\n",
    ),
    (
        "geometry_msgs/msg/PoseWithCovarianceStamped",
        "std_msgs/Header header\ngeometry_msgs/PoseWithCovariance pose\n",
    ),
    (
        "geometry_msgs/msg/PoseStamped",
        "std_msgs/Header header\ngeometry_msgs/Pose pose\n",
    ),
    (
        "geometry_msgs/msg/Twist",
        "geometry_msgs/Vector3 linear\ngeometry_msgs/Vector3 angular\n",
    ),
    (
        "geometry_msgs/msg/TwistWithCovariance",
        "geometry_msgs/Twist twist\nfloat64[36] covariance\n",
    ),
    (
        "geometry_msgs/msg/Transform",
        "geometry_msgs/Vector3 translation\ngeometry_msgs/Quaternion rotation\n",
    ),
    (
        "geometry_msgs/msg/TransformStamped",
        "std_msgs/Header header\nstring child_frame_id\ngeometry_msgs/Transform transform\n",
    ),
    (
        "tf2_msgs/msg/TFMessage",
        "geometry_msgs/TransformStamped[] transforms\n",
    ),
    (
        "nav_msgs/msg/Odometry",
        "std_msgs/Header header\nstring child_frame_id\ngeometry_msgs/PoseWithCovariance pose\n\
         geometry_msgs/TwistWithCovariance twist\n",
    ),
    (
        "nav_msgs/msg/MapMetaData",
        "builtin_interfaces/Time map_load_time\nfloat32 resolution\nuint32 width\nuint32 height\n\
         geometry_msgs/Pose origin\n",
    ),
    (
        "nav_msgs/msg/OccupancyGrid",
        "std_msgs/Header header\nnav_msgs/MapMetaData info\nint8[] data\n",
    ),
    (
        "nav_msgs/msg/Path",
        "std_msgs/Header header\ngeometry_msgs/PoseStamped[] poses\n",
    ),
    (
        "std_msgs/msg/ColorRGBA",
        "float32 r\nfloat32 g\nfloat32 b\nfloat32 a\n",
    ),
    (
        "sensor_msgs/msg/Imu",
        "std_msgs/Header header\ngeometry_msgs/Quaternion orientation\n\
         float64[9] orientation_covariance\ngeometry_msgs/Vector3 angular_velocity\n\
         float64[9] angular_velocity_covariance\ngeometry_msgs/Vector3 linear_acceleration\n\
         float64[9] linear_acceleration_covariance\n",
    ),
    (
        "sensor_msgs/msg/Image",
        "std_msgs/Header header\nuint32 height\nuint32 width\nstring encoding\n\
         uint8 is_bigendian\nuint32 step\nuint8[] data\n",
    ),
    (
        "sensor_msgs/msg/CompressedImage",
        "std_msgs/Header header\nstring format\nuint8[] data\n",
    ),
    (
        "sensor_msgs/msg/RegionOfInterest",
        "uint32 x_offset\nuint32 y_offset\nuint32 height\nuint32 width\nbool do_rectify\n",
    ),
    (
        "sensor_msgs/msg/CameraInfo",
        "std_msgs/Header header\nuint32 height\nuint32 width\nstring distortion_model\n\
         float64[] d\nfloat64[9] k\nfloat64[9] r\nfloat64[12] p\nuint32 binning_x\n\
         uint32 binning_y\nsensor_msgs/RegionOfInterest roi\n",
    ),
    (
        "visualization_msgs/msg/UVCoordinate",
        "float32 u\nfloat32 v\n",
    ),
    (
        "visualization_msgs/msg/MeshFile",
        "string filename\nuint8[] data\n",
    ),
    (
        "visualization_msgs/msg/Marker",
        "std_msgs/Header header\nstring ns\nint32 id\nint32 type\nint32 action\n\
         geometry_msgs/Pose pose\ngeometry_msgs/Vector3 scale\nstd_msgs/ColorRGBA color\n\
         builtin_interfaces/Duration lifetime\nbool frame_locked\ngeometry_msgs/Point[] points\n\
         std_msgs/ColorRGBA[] colors\nstring texture_resource\n\
         sensor_msgs/CompressedImage texture\nvisualization_msgs/UVCoordinate[] uv_coordinates\n\
         string text\nstring mesh_resource\nvisualization_msgs/MeshFile mesh_file\n\
         bool mesh_use_embedded_materials\n",
    ),
    (
        "visualization_msgs/msg/MarkerArray",
        "visualization_msgs/Marker[] markers\n",
    ),
    ("vision_msgs/msg/Point2D", "float64 x\nfloat64 y\n"),
    (
        "vision_msgs/msg/Pose2D",
        "vision_msgs/Point2D position\nfloat64 theta\n",
    ),
    (
        "vision_msgs/msg/BoundingBox2D",
        "vision_msgs/Pose2D center\nfloat64 size_x\nfloat64 size_y\n",
    ),
    (
        "vision_msgs/msg/ObjectHypothesis",
        "string class_id\nfloat64 score\n",
    ),
    (
        "vision_msgs/msg/ObjectHypothesisWithPose",
        "vision_msgs/ObjectHypothesis hypothesis\ngeometry_msgs/PoseWithCovariance pose\n",
    ),
    (
        "vision_msgs/msg/Detection2D",
        "std_msgs/Header header\nvision_msgs/ObjectHypothesisWithPose[] results\n\
         vision_msgs/BoundingBox2D bbox\nstring id\n",
    ),
    (
        "vision_msgs/msg/Detection2DArray",
        "std_msgs/Header header\nvision_msgs/Detection2D[] detections\n",
    ),
    // foxglove_msgs (Foxglove's ROS 2 package; Debian ships none): what Foxglove and
    // Lichtblick draw over an image whose header.stamp equals the annotations' timestamps.
    ("foxglove_msgs/msg/Point2", "float64 x\nfloat64 y\n"),
    (
        "foxglove_msgs/msg/Color",
        "float64 r\nfloat64 g\nfloat64 b\nfloat64 a\n",
    ),
    (
        "foxglove_msgs/msg/CircleAnnotation",
        "builtin_interfaces/Time timestamp\nfoxglove_msgs/Point2 position\nfloat64 diameter\n\
         float64 thickness\nfoxglove_msgs/Color fill_color\nfoxglove_msgs/Color outline_color\n",
    ),
    (
        "foxglove_msgs/msg/PointsAnnotation",
        "uint8 UNKNOWN=0\nuint8 POINTS=1\nuint8 LINE_LOOP=2\nuint8 LINE_STRIP=3\nuint8 LINE_LIST=4\n\
         builtin_interfaces/Time timestamp\nuint8 type\nfoxglove_msgs/Point2[] points\n\
         foxglove_msgs/Color outline_color\nfoxglove_msgs/Color[] outline_colors\n\
         foxglove_msgs/Color fill_color\nfloat64 thickness\n",
    ),
    (
        "foxglove_msgs/msg/TextAnnotation",
        "builtin_interfaces/Time timestamp\nfoxglove_msgs/Point2 position\nstring text\n\
         float64 font_size\nfoxglove_msgs/Color text_color\nfoxglove_msgs/Color background_color\n",
    ),
    (
        "foxglove_msgs/msg/ImageAnnotations",
        "foxglove_msgs/CircleAnnotation[] circles\nfoxglove_msgs/PointsAnnotation[] points\n\
         foxglove_msgs/TextAnnotation[] texts\n",
    ),
    (
        "rcl_interfaces/msg/Log",
        "builtin_interfaces/Time stamp\nuint8 level\nstring name\nstring msg\nstring file\n\
         string function\nuint32 line\n",
    ),
];

/// The built-in registry (every type in [`BUILTIN`]).
pub fn builtin_registry() -> Registry {
    let mut reg = Registry::default();
    for (name, text) in BUILTIN {
        let lines: Vec<&str> = text.lines().collect();
        // Built-in texts are constants of this crate; a parse failure is a bug caught by tests.
        if reg.add_section(name, &lines).is_err() {
            debug_assert!(false, "built-in definition of {name} does not parse");
        }
    }
    reg
}

/// The registry for `type_name`: the bag's own definition when it is complete, otherwise the
/// built-ins (with the bag's types filling any gaps). Returns which source was used.
pub fn resolve(
    type_name: &str,
    bag_definition: Option<&str>,
) -> Result<(Registry, DefinitionSource), BagError> {
    let builtin = builtin_registry();
    if let Some(text) = bag_definition.filter(|t| !t.trim().is_empty())
        && let Ok(reg) = Registry::parse(type_name, text)
        && reg.check_complete(type_name).is_ok()
    {
        return Ok((reg, DefinitionSource::Bag));
    }
    if builtin.get(type_name).is_some() {
        builtin.check_complete(type_name)?;
        return Ok((builtin, DefinitionSource::Builtin));
    }
    match bag_definition {
        Some(text) if !text.trim().is_empty() => {
            let mut reg = Registry::parse(type_name, text)?;
            reg.merge_missing(&builtin);
            reg.check_complete(type_name)?;
            Ok((reg, DefinitionSource::Bag))
        }
        _ => Err(BagError::Definition {
            type_name: type_name.to_string(),
            why: "the bag carries no message definition and falltool has no built-in one".into(),
        }),
    }
}

/// Where a topic's message definition came from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum DefinitionSource {
    Bag,
    Builtin,
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Every built-in type's RIHS01 hash is the one Python `rosbags` computes (fixture
    /// `cli-tests/fixtures/cdr_rosbags.json`), and `nav_msgs/msg/Odometry`'s is the one the
    /// shared nav2 bag's metadata records.
    #[test]
    fn type_description_hashes_match_rosbags() {
        let fixture = crate::bag::rosbags_fixture::load();
        let reg = builtin_registry();
        let hashes = fixture["rihs01"].as_object().unwrap();
        assert_eq!(hashes.len(), reg.types.len());
        for (name, want) in hashes {
            assert_eq!(
                reg.type_description_hash(name).unwrap(),
                want.as_str().unwrap(),
                "{name}"
            );
        }
        assert_eq!(
            reg.type_description_hash("nav_msgs/msg/Odometry").unwrap(),
            "RIHS01_3cc97dc7fb7502f8714462c526d369e35b603cfc34d946e3f2eda2766dfec6e0"
        );
        // The ros2msg text falltool writes parses back to the same types.
        for name in reg.types.keys() {
            let text = reg.ros2msg(name).unwrap();
            let again = Registry::parse(name, &text).unwrap();
            assert_eq!(
                again.type_description_hash(name).unwrap(),
                hashes[name].as_str().unwrap()
            );
        }
    }

    #[test]
    fn parses_dependencies_constants_defaults_and_arrays() {
        let text = "# comment\nstd_msgs/Header header\nReading[] readings\nint32 A=3\n\
                    float64[3] v [1, 2, 3]\nstring<=8 s\nint16[<=4] b\n\
                    ================================================================================\n\
                    MSG: my_pkg/Reading\nstring mac\nfloat32 rssi 0.0\n";
        let mut reg = Registry::parse("my_pkg/msg/Scan", text).unwrap();
        reg.merge_missing(&builtin_registry());
        reg.check_complete("my_pkg/msg/Scan").unwrap();
        let scan = reg.get("my_pkg/Scan").unwrap();
        let names: Vec<&str> = scan.fields.iter().map(|f| f.name.as_str()).collect();
        assert_eq!(names, ["header", "readings", "v", "s", "b"]);
        assert_eq!(scan.fields[1].arity, Arity::Sequence);
        assert_eq!(
            scan.fields[1].base,
            BaseType::Message("my_pkg/msg/Reading".into())
        );
        assert_eq!(scan.fields[2].arity, Arity::Fixed(3));
        assert_eq!(scan.fields[3].base, BaseType::String);
        assert_eq!(scan.fields[4].arity, Arity::Sequence);
        assert_eq!(reg.get("my_pkg/msg/Reading").unwrap().fields.len(), 2);
    }

    #[test]
    fn incomplete_bag_definition_falls_back_to_builtin() {
        // rosbag2's talker test bag stores `uint8 level` alone for rcl_interfaces/msg/Log and
        // nothing usable for some types; std_msgs/String must still decode.
        let (reg, src) = resolve("std_msgs/msg/String", Some("string data")).unwrap();
        assert_eq!(src, DefinitionSource::Bag);
        assert!(reg.get("std_msgs/msg/String").is_some());
        let (_, src) = resolve("nav_msgs/msg/Odometry", Some("std_msgs/Header header")).unwrap();
        assert_eq!(src, DefinitionSource::Builtin);
        assert!(resolve("unknown_msgs/msg/X", None).is_err());
    }

    #[test]
    fn builtins_are_complete() {
        let reg = builtin_registry();
        for (name, _) in BUILTIN {
            reg.check_complete(name).unwrap();
        }
    }
}
