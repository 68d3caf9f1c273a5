//! ROS 2 `.msg` definitions: the `ros2msg` text that MCAP schemas and rosbag2
//! `message_definitions` carry (the main type first, then dependencies, each after a line of
//! `=` and a `MSG: pkg/Name` line), parsed into a registry that the CDR decoder walks.
//!
//! Built-in definitions for the types falltool needs (nav_msgs/msg/Odometry,
//! tf2_msgs/msg/TFMessage, geometry_msgs/msg/PoseWithCovarianceStamped, std_msgs) are used when a
//! bag carries no definition (older sqlite3 bags) or an unusable one.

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
