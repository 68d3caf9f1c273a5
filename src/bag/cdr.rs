//! A dynamic CDR (XCDR1 as ROS 2 writes it, and plain XCDR2) decoder driven by a [`Registry`],
//! and its mirror, an [`Encoder`] that writes XCDR1 little-endian as rclcpp does.
//!
//! Rules: a 4-byte encapsulation header (`00 01` little-endian, `00 00` big-endian; `00 07` /
//! `00 06` XCDR2 plain); every primitive is aligned to its size relative to the byte after the
//! header (XCDR2 caps alignment at 4); a string is a u32 length that counts the terminating NUL,
//! then the bytes; a sequence is a u32 count, then its elements; a fixed array has no count; a
//! nested message adds no alignment of its own; a message with no fields carries one u8 (rosidl's
//! `structure_needs_at_least_one_member`).

use super::BagError;
use super::msgdef::{Arity, BaseType, MessageDef, Primitive, Registry, normalise_type_name};

/// A decoded value.
#[derive(Debug, Clone, PartialEq)]
pub enum Value {
    Bool(bool),
    Int(i64),
    UInt(u64),
    Float(f64),
    Str(String),
    /// `uint8[]` / `byte[]` and fixed arrays of them.
    Bytes(Vec<u8>),
    Array(Vec<Value>),
    /// Field values in definition order (names come from the [`MessageDef`]).
    Struct(Vec<Value>),
}

impl Value {
    pub fn as_f64(&self) -> Option<f64> {
        match self {
            Value::Float(v) => Some(*v),
            Value::Int(v) => Some(*v as f64),
            Value::UInt(v) => Some(*v as f64),
            Value::Bool(b) => Some(f64::from(u8::from(*b))),
            _ => None,
        }
    }

    /// Text form of a scalar, for anchor ids (strings as they are, integers in decimal).
    pub fn as_id(&self) -> Option<String> {
        match self {
            Value::Str(s) => Some(s.clone()),
            Value::Int(v) => Some(v.to_string()),
            Value::UInt(v) => Some(v.to_string()),
            Value::Bytes(b) => Some(
                b.iter()
                    .map(|x| format!("{x:02x}"))
                    .collect::<Vec<_>>()
                    .join(":"),
            ),
            _ => None,
        }
    }
}

struct Reader<'a> {
    buf: &'a [u8],
    pos: usize,
    little: bool,
    max_align: usize,
    /// How many messages deep the decoder is now (see [`MAX_NESTING_DEPTH`]).
    depth: usize,
}

/// The deepest nesting of messages inside messages that is decoded. ROS 2's own types nest
/// fewer than ten deep; a type that contains itself (directly or through others) would
/// otherwise recurse until the stack overflows, since an empty-bodied field costs no bytes.
pub const MAX_NESTING_DEPTH: usize = 64;

impl<'a> Reader<'a> {
    fn err(&self, why: impl Into<String>) -> BagError {
        BagError::Cdr {
            offset: self.pos + 4,
            why: why.into(),
        }
    }

    fn align(&mut self, n: usize) -> Result<(), BagError> {
        let n = n.min(self.max_align);
        let pad = (n - self.pos % n) % n;
        if self.pos + pad > self.buf.len() {
            return Err(self.err("message ends inside alignment padding"));
        }
        self.pos += pad;
        Ok(())
    }

    fn take(&mut self, n: usize) -> Result<&'a [u8], BagError> {
        if self.buf.len() - self.pos < n {
            return Err(self.err(format!(
                "message ends early: need {n} bytes, {} left",
                self.buf.len() - self.pos
            )));
        }
        let s = &self.buf[self.pos..self.pos + n];
        self.pos += n;
        Ok(s)
    }

    fn fixed<const N: usize>(&mut self) -> Result<[u8; N], BagError> {
        self.align(N)?;
        let s = self.take(N)?;
        let mut a = [0u8; N];
        a.copy_from_slice(s);
        if !self.little {
            a.reverse();
        }
        Ok(a)
    }

    fn u32(&mut self) -> Result<u32, BagError> {
        Ok(u32::from_le_bytes(self.fixed::<4>()?))
    }

    fn primitive(&mut self, p: Primitive) -> Result<Value, BagError> {
        Ok(match p {
            Primitive::Bool => Value::Bool(self.take(1)?[0] != 0),
            Primitive::Byte | Primitive::UInt8 | Primitive::Char => {
                Value::UInt(u64::from(self.take(1)?[0]))
            }
            Primitive::Int8 => Value::Int(i64::from(self.take(1)?[0] as i8)),
            Primitive::Int16 => Value::Int(i64::from(i16::from_le_bytes(self.fixed::<2>()?))),
            Primitive::UInt16 => Value::UInt(u64::from(u16::from_le_bytes(self.fixed::<2>()?))),
            Primitive::Int32 => Value::Int(i64::from(i32::from_le_bytes(self.fixed::<4>()?))),
            Primitive::UInt32 => Value::UInt(u64::from(u32::from_le_bytes(self.fixed::<4>()?))),
            Primitive::Int64 => Value::Int(i64::from_le_bytes(self.fixed::<8>()?)),
            Primitive::UInt64 => Value::UInt(u64::from_le_bytes(self.fixed::<8>()?)),
            Primitive::Float32 => Value::Float(f64::from(f32::from_le_bytes(self.fixed::<4>()?))),
            Primitive::Float64 => Value::Float(f64::from_le_bytes(self.fixed::<8>()?)),
        })
    }

    fn string(&mut self) -> Result<Value, BagError> {
        let len = self.u32()? as usize;
        let bytes = self.take(len)?;
        let text = bytes.strip_suffix(&[0]).unwrap_or(bytes);
        let s = std::str::from_utf8(text).map_err(|_| self.err("string is not UTF-8"))?;
        Ok(Value::Str(s.to_string()))
    }

    fn count(&mut self) -> Result<usize, BagError> {
        let n = self.u32()? as usize;
        // Every element takes at least one byte, so a count beyond the rest is corruption.
        if n > self.buf.len() - self.pos {
            return Err(self.err(format!("sequence length {n} exceeds the message")));
        }
        Ok(n)
    }
}

/// A registry checked to hold every type a root type needs: what the decoder and the encoder
/// walk.
struct RootedRegistry {
    reg: Registry,
    root: String,
}

impl RootedRegistry {
    fn new(reg: Registry, root: &str) -> Result<Self, BagError> {
        let root = normalise_type_name(root);
        reg.check_complete(&root)?;
        Ok(Self { reg, root })
    }

    fn root(&self) -> &MessageDef {
        // Checked in `new`.
        &self.reg.types[&self.root]
    }

    /// A nested type (every one is there: checked in `new`).
    fn get(&self, name: &str) -> &MessageDef {
        &self.reg.types[name]
    }
}

/// A compiled decoder for one root type.
pub struct Decoder {
    types: RootedRegistry,
}

impl Decoder {
    pub fn new(reg: Registry, root: &str) -> Result<Self, BagError> {
        Ok(Self {
            types: RootedRegistry::new(reg, root)?,
        })
    }

    pub fn registry(&self) -> &Registry {
        &self.types.reg
    }

    pub fn root(&self) -> &MessageDef {
        self.types.root()
    }

    /// Decodes one serialized message (with its encapsulation header).
    pub fn decode(&self, data: &[u8]) -> Result<Value, BagError> {
        if data.len() < 4 {
            return Err(BagError::Cdr {
                offset: 0,
                why: format!("{} bytes is too short for a CDR header", data.len()),
            });
        }
        let (little, max_align) = match (data[0], data[1]) {
            (0, 1) => (true, 8),
            (0, 0) => (false, 8),
            (0, 7) => (true, 4),
            (0, 6) => (false, 4),
            (a, b) => {
                return Err(BagError::Cdr {
                    offset: 0,
                    why: format!("unsupported CDR encapsulation {a:02x} {b:02x}"),
                });
            }
        };
        let mut r = Reader {
            buf: &data[4..],
            pos: 0,
            little,
            max_align,
            depth: 0,
        };
        let v = self.message(&mut r, self.root())?;
        // A few bytes of padding may follow; more means the definition does not fit the data.
        let left = r.buf.len() - r.pos;
        if left > 7 {
            return Err(r.err(format!(
                "{left} bytes left after the message: the definition of {} does not match the data",
                self.types.root
            )));
        }
        Ok(v)
    }

    fn message(&self, r: &mut Reader<'_>, def: &MessageDef) -> Result<Value, BagError> {
        if r.depth >= MAX_NESTING_DEPTH {
            return Err(r.err(format!(
                "messages nest more than {MAX_NESTING_DEPTH} deep at {}: the type contains \
                 itself",
                def.name
            )));
        }
        r.depth += 1;
        let v = self.message_body(r, def);
        r.depth -= 1;
        v
    }

    fn message_body(&self, r: &mut Reader<'_>, def: &MessageDef) -> Result<Value, BagError> {
        if def.fields.is_empty() {
            r.take(1)?;
            return Ok(Value::Struct(Vec::new()));
        }
        let mut out = Vec::with_capacity(def.fields.len());
        for f in &def.fields {
            let v = match f.arity {
                Arity::Single => self.element(r, &f.base)?,
                Arity::Fixed(n) => self.elements(r, &f.base, n)?,
                Arity::Sequence => {
                    let n = r.count()?;
                    self.elements(r, &f.base, n)?
                }
            };
            out.push(v);
        }
        Ok(Value::Struct(out))
    }

    fn elements(&self, r: &mut Reader<'_>, base: &BaseType, n: usize) -> Result<Value, BagError> {
        if let BaseType::Primitive(Primitive::UInt8 | Primitive::Byte) = base {
            return Ok(Value::Bytes(r.take(n)?.to_vec()));
        }
        let mut v = Vec::with_capacity(n.min(4096));
        for _ in 0..n {
            v.push(self.element(r, base)?);
        }
        Ok(Value::Array(v))
    }

    fn element(&self, r: &mut Reader<'_>, base: &BaseType) -> Result<Value, BagError> {
        match base {
            BaseType::Primitive(p) => r.primitive(*p),
            BaseType::String => r.string(),
            BaseType::WString => Err(r.err("wstring fields are not supported")),
            BaseType::Message(name) => {
                let def = self.types.get(name);
                self.message(r, def)
            }
        }
    }
}

/// A compiled encoder for one root type: the mirror of [`Decoder`], writing what ROS 2 writes
/// (XCDR1 little-endian, header `00 01 00 00`), so that `decode(encode(v)) == v` and bytes
/// decoded from a ROS 2 bag encode back to the same bytes.
pub struct Encoder {
    types: RootedRegistry,
}

impl Encoder {
    pub fn new(reg: Registry, root: &str) -> Result<Self, BagError> {
        Ok(Self {
            types: RootedRegistry::new(reg, root)?,
        })
    }

    pub fn root(&self) -> &MessageDef {
        self.types.root()
    }

    /// Serializes `value` (a [`Value::Struct`] of the root type) with its encapsulation header.
    pub fn encode(&self, value: &Value) -> Result<Vec<u8>, BagError> {
        let mut buf = Vec::new();
        self.encode_into(value, &mut buf)?;
        Ok(buf)
    }

    /// [`Encoder::encode`] into `buf` (cleared first), so that a stream of messages reuses one
    /// allocation.
    pub fn encode_into(&self, value: &Value, buf: &mut Vec<u8>) -> Result<(), BagError> {
        buf.clear();
        buf.extend_from_slice(&[0, 1, 0, 0]);
        let mut w = Writer {
            buf,
            path: Vec::new(),
            type_name: &self.types.root,
        };
        self.message(&mut w, self.root(), value, 0)
    }

    fn message<'a>(
        &'a self,
        w: &mut Writer<'a>,
        def: &'a MessageDef,
        value: &Value,
        depth: usize,
    ) -> Result<(), BagError> {
        if depth >= MAX_NESTING_DEPTH {
            return Err(w.err(format!("messages nest more than {MAX_NESTING_DEPTH} deep")));
        }
        let Value::Struct(fields) = value else {
            return Err(w.err(format!("a {} needs a struct value", def.name)));
        };
        if fields.len() != def.fields.len() {
            return Err(w.err(format!(
                "{} has {} fields, the value {}",
                def.name,
                def.fields.len(),
                fields.len()
            )));
        }
        if def.fields.is_empty() {
            w.buf.push(0);
            return Ok(());
        }
        for (f, v) in def.fields.iter().zip(fields) {
            w.path.push(&f.name);
            match f.arity {
                Arity::Single => self.element(w, &f.base, v, depth)?,
                Arity::Fixed(n) => self.elements(w, &f.base, v, Some(n), depth)?,
                Arity::Sequence => self.elements(w, &f.base, v, None, depth)?,
            }
            w.path.pop();
        }
        Ok(())
    }

    /// A fixed array (`fixed = Some(n)`: exactly n elements, no count) or a sequence.
    fn elements<'a>(
        &'a self,
        w: &mut Writer<'a>,
        base: &'a BaseType,
        value: &Value,
        fixed: Option<usize>,
        depth: usize,
    ) -> Result<(), BagError> {
        let len = match value {
            Value::Bytes(b) => b.len(),
            Value::Array(a) => a.len(),
            _ => return Err(w.err("an array field needs an array value")),
        };
        match fixed {
            Some(n) if n != len => {
                return Err(w.err(format!("a fixed array of {n} holds {len} values")));
            }
            Some(_) => {}
            None => {
                let count = u32::try_from(len)
                    .map_err(|_| w.err(format!("{len} elements do not fit a CDR sequence")))?;
                w.fixed(&count.to_le_bytes());
            }
        }
        match (value, base) {
            (Value::Bytes(b), BaseType::Primitive(Primitive::UInt8 | Primitive::Byte)) => {
                w.buf.extend_from_slice(b);
                Ok(())
            }
            (Value::Bytes(_), _) => Err(w.err("bytes given for an array that is not uint8")),
            (Value::Array(items), _) => {
                for v in items {
                    self.element(w, base, v, depth)?;
                }
                Ok(())
            }
            _ => unreachable!("checked above"),
        }
    }

    fn element<'a>(
        &'a self,
        w: &mut Writer<'a>,
        base: &'a BaseType,
        value: &Value,
        depth: usize,
    ) -> Result<(), BagError> {
        match base {
            BaseType::Primitive(p) => w.primitive(*p, value),
            BaseType::String => {
                let Value::Str(s) = value else {
                    return Err(w.err("a string field needs a string value"));
                };
                if s.as_bytes().contains(&0) {
                    return Err(w.err("a CDR string cannot hold a NUL byte"));
                }
                let len = u32::try_from(s.len() + 1)
                    .map_err(|_| w.err("the string is too long for CDR"))?;
                w.fixed(&len.to_le_bytes());
                w.buf.extend_from_slice(s.as_bytes());
                w.buf.push(0);
                Ok(())
            }
            BaseType::WString => Err(w.err("wstring fields are not supported")),
            BaseType::Message(name) => self.message(w, self.types.get(name), value, depth + 1),
        }
    }
}

/// Builds values from JSON for [`Encoder::encode`]: objects keyed by field name, in any order;
/// a field left out takes its ROS default (zero, false, the empty string or sequence, a fixed
/// array of defaults), as a message constructed in rclcpp starts out. A key the type does not
/// have is refused, so a misspelt field cannot vanish silently.
impl Encoder {
    pub fn value_from_json(&self, json: &serde_json::Value) -> Result<Value, BagError> {
        let mut path = Vec::new();
        self.struct_from_json(self.root(), json, &mut path)
    }

    /// Sets the root message's field `name` (bytes of an image, cells of a map: data that JSON
    /// would hold slowly).
    pub fn set_field(&self, value: &mut Value, name: &str, field: Value) -> Result<(), BagError> {
        let def = self.root();
        let k = def.fields.iter().position(|f| f.name == name);
        match (value, k) {
            (Value::Struct(fields), Some(k)) => {
                fields[k] = field;
                Ok(())
            }
            _ => Err(BagError::CdrEncode {
                type_name: self.types.root.clone(),
                field: name.to_string(),
                why: "no such field".into(),
            }),
        }
    }

    fn json_err(&self, path: &[String], why: impl Into<String>) -> BagError {
        BagError::CdrEncode {
            type_name: self.types.root.clone(),
            field: path.join("."),
            why: why.into(),
        }
    }

    fn struct_from_json(
        &self,
        def: &MessageDef,
        json: &serde_json::Value,
        path: &mut Vec<String>,
    ) -> Result<Value, BagError> {
        if path.len() >= MAX_NESTING_DEPTH {
            return Err(self.json_err(path, "nests too deep"));
        }
        let empty = serde_json::Map::new();
        let object = match json {
            serde_json::Value::Object(o) => o,
            serde_json::Value::Null => &empty,
            _ => return Err(self.json_err(path, format!("a {} needs an object", def.name))),
        };
        if let Some(unknown) = object
            .keys()
            .find(|k| !def.fields.iter().any(|f| &f.name == *k))
        {
            let names: Vec<&str> = def.fields.iter().map(|f| f.name.as_str()).collect();
            return Err(self.json_err(
                path,
                format!(
                    "{} has no field `{unknown}` (fields: {})",
                    def.name,
                    names.join(", ")
                ),
            ));
        }
        let mut fields = Vec::with_capacity(def.fields.len());
        for f in &def.fields {
            path.push(f.name.clone());
            let given = object.get(&f.name).unwrap_or(&serde_json::Value::Null);
            let v = match f.arity {
                Arity::Single => self.element_from_json(&f.base, given, path)?,
                Arity::Fixed(n) => {
                    let v = self.array_from_json(&f.base, given, path)?;
                    match v {
                        Value::Array(a) if a.is_empty() => {
                            let one =
                                self.element_from_json(&f.base, &serde_json::Value::Null, path)?;
                            Value::Array(vec![one; n])
                        }
                        Value::Bytes(b) if b.is_empty() => Value::Bytes(vec![0; n]),
                        v => v,
                    }
                }
                Arity::Sequence => self.array_from_json(&f.base, given, path)?,
            };
            fields.push(v);
            path.pop();
        }
        Ok(Value::Struct(fields))
    }

    fn array_from_json(
        &self,
        base: &BaseType,
        json: &serde_json::Value,
        path: &mut Vec<String>,
    ) -> Result<Value, BagError> {
        let items: &[serde_json::Value] = match json {
            serde_json::Value::Array(a) => a,
            serde_json::Value::Null => &[],
            _ => return Err(self.json_err(path, "an array field needs an array")),
        };
        if let BaseType::Primitive(Primitive::UInt8 | Primitive::Byte) = base {
            let bytes = items
                .iter()
                .map(|v| v.as_u64().and_then(|x| u8::try_from(x).ok()))
                .collect::<Option<Vec<u8>>>()
                .ok_or_else(|| self.json_err(path, "a byte array needs integers 0-255"))?;
            return Ok(Value::Bytes(bytes));
        }
        items
            .iter()
            .map(|v| self.element_from_json(base, v, path))
            .collect::<Result<_, _>>()
            .map(Value::Array)
    }

    fn element_from_json(
        &self,
        base: &BaseType,
        json: &serde_json::Value,
        path: &mut Vec<String>,
    ) -> Result<Value, BagError> {
        use serde_json::Value as J;
        let wrong = |what: &str| self.json_err(path, format!("needs {what}, got {json}"));
        Ok(match base {
            BaseType::Message(name) => {
                return self.struct_from_json(self.types.get(name), json, path);
            }
            BaseType::String | BaseType::WString => match json {
                J::Null => Value::Str(String::new()),
                J::String(s) => Value::Str(s.clone()),
                _ => return Err(wrong("a string")),
            },
            BaseType::Primitive(Primitive::Bool) => match json {
                J::Null => Value::Bool(false),
                J::Bool(b) => Value::Bool(*b),
                _ => return Err(wrong("a bool")),
            },
            BaseType::Primitive(Primitive::Float32 | Primitive::Float64) => match json {
                J::Null => Value::Float(0.0),
                J::Number(n) => Value::Float(n.as_f64().ok_or_else(|| wrong("a number"))?),
                _ => return Err(wrong("a number")),
            },
            // Unsigned and signed integers as the decoder gives them, so that a value built
            // here equals the same message decoded.
            BaseType::Primitive(
                Primitive::Byte
                | Primitive::UInt8
                | Primitive::Char
                | Primitive::UInt16
                | Primitive::UInt32
                | Primitive::UInt64,
            ) => match json {
                J::Null => Value::UInt(0),
                J::Number(n) => {
                    Value::UInt(n.as_u64().ok_or_else(|| wrong("an unsigned integer"))?)
                }
                J::Bool(b) => Value::UInt(u64::from(*b)),
                _ => return Err(wrong("an unsigned integer")),
            },
            BaseType::Primitive(_) => match json {
                J::Null => Value::Int(0),
                J::Number(n) => Value::Int(n.as_i64().ok_or_else(|| wrong("an integer"))?),
                J::Bool(b) => Value::Int(i64::from(*b)),
                _ => return Err(wrong("an integer")),
            },
        })
    }
}

struct Writer<'a> {
    /// The serialized message so far, encapsulation header included.
    buf: &'a mut Vec<u8>,
    /// The field being written, for errors.
    path: Vec<&'a str>,
    type_name: &'a str,
}

impl Writer<'_> {
    fn err(&self, why: impl Into<String>) -> BagError {
        BagError::CdrEncode {
            type_name: self.type_name.to_string(),
            field: self.path.join("."),
            why: why.into(),
        }
    }

    /// Pads to the value's size (alignment counts from the byte after the header), then
    /// appends its little-endian bytes.
    fn fixed(&mut self, bytes: &[u8]) {
        let pos = self.buf.len() - 4;
        let pad = (bytes.len() - pos % bytes.len()) % bytes.len();
        self.buf.resize(self.buf.len() + pad, 0);
        self.buf.extend_from_slice(bytes);
    }

    fn primitive(&mut self, p: Primitive, value: &Value) -> Result<(), BagError> {
        let int = |w: &Self| -> Result<i128, BagError> {
            match *value {
                Value::Int(v) => Ok(i128::from(v)),
                Value::UInt(v) => Ok(i128::from(v)),
                Value::Bool(b) => Ok(i128::from(b)),
                _ => Err(w.err(format!("a {p:?} field needs an integer value"))),
            }
        };
        let out_of_range = |w: &Self, v: i128| w.err(format!("{v} is out of range for {p:?}"));
        macro_rules! put_int {
            ($t:ty) => {{
                let v = int(&*self)?;
                let x = <$t>::try_from(v).map_err(|_| out_of_range(&*self, v))?;
                self.fixed(&x.to_le_bytes());
            }};
        }
        match p {
            Primitive::Bool => {
                let Value::Bool(b) = *value else {
                    return Err(self.err("a bool field needs a bool value"));
                };
                self.buf.push(u8::from(b));
            }
            Primitive::Byte | Primitive::UInt8 | Primitive::Char => put_int!(u8),
            Primitive::Int8 => put_int!(i8),
            Primitive::Int16 => put_int!(i16),
            Primitive::UInt16 => put_int!(u16),
            Primitive::Int32 => put_int!(i32),
            Primitive::UInt32 => put_int!(u32),
            Primitive::Int64 => put_int!(i64),
            Primitive::UInt64 => put_int!(u64),
            Primitive::Float32 | Primitive::Float64 => {
                let x = match *value {
                    Value::Float(v) => v,
                    Value::Int(v) => v as f64,
                    Value::UInt(v) => v as f64,
                    _ => return Err(self.err(format!("a {p:?} field needs a number"))),
                };
                if p == Primitive::Float32 {
                    self.fixed(&(x as f32).to_le_bytes());
                } else {
                    self.fixed(&x.to_le_bytes());
                }
            }
        }
        Ok(())
    }
}

/// One step of a [`FieldPath`].
#[derive(Debug, Clone, PartialEq, Eq)]
enum Step {
    Field(usize),
    Index(usize),
    /// `[]`: every element.
    Each,
}

/// A compiled field path such as `pose.pose.position.x`, `transforms[].header.frame_id` or
/// `readings[0].rssi`; `[]` (at most one) visits every element of an array.
#[derive(Debug, Clone)]
pub struct FieldPath {
    text: String,
    steps: Vec<Step>,
}

impl FieldPath {
    /// Resolves `text` against the root type of `decoder`; an unknown field is an error naming
    /// the type's fields.
    pub fn compile(decoder: &Decoder, text: &str) -> Result<Self, BagError> {
        let reg = decoder.registry();
        let mut def = decoder.root();
        let mut steps = Vec::new();
        let mut each = 0;
        let parts: Vec<&str> = text.split('.').collect();
        for (k, part) in parts.iter().enumerate() {
            let (name, brackets) = match part.find('[') {
                Some(i) => (&part[..i], &part[i..]),
                None => (*part, ""),
            };
            let idx = def
                .fields
                .iter()
                .position(|f| f.name == name)
                .ok_or_else(|| BagError::NoSuchField {
                    path: text.to_string(),
                    type_name: def.name.clone(),
                    field: name.to_string(),
                    available: def
                        .fields
                        .iter()
                        .map(|f| f.name.clone())
                        .collect::<Vec<_>>()
                        .join(", "),
                })?;
            let field = &def.fields[idx];
            steps.push(Step::Field(idx));
            let mut b = brackets;
            let mut indexed = false;
            while let Some(rest) = b.strip_prefix('[') {
                let close = rest.find(']').ok_or_else(|| BagError::BadPath {
                    path: text.to_string(),
                    why: "unbalanced `[`".into(),
                })?;
                let inner = &rest[..close];
                if field.arity == Arity::Single || indexed {
                    return Err(BagError::BadPath {
                        path: text.to_string(),
                        why: format!("`{name}` is not an array"),
                    });
                }
                if inner.is_empty() {
                    each += 1;
                    steps.push(Step::Each);
                } else {
                    let i = inner.parse::<usize>().map_err(|_| BagError::BadPath {
                        path: text.to_string(),
                        why: format!("bad index `{inner}`"),
                    })?;
                    steps.push(Step::Index(i));
                }
                indexed = true;
                b = &rest[close + 1..];
            }
            if !b.is_empty() {
                return Err(BagError::BadPath {
                    path: text.to_string(),
                    why: format!("unexpected `{b}`"),
                });
            }
            let last = k + 1 == parts.len();
            match &field.base {
                BaseType::Message(m) if !last => def = &reg.types[m],
                BaseType::Message(_) => {}
                _ if !last => {
                    return Err(BagError::BadPath {
                        path: text.to_string(),
                        why: format!("`{name}` is not a message, so it has no fields"),
                    });
                }
                _ => {}
            }
        }
        if each > 1 {
            return Err(BagError::BadPath {
                path: text.to_string(),
                why: "at most one `[]` is allowed".into(),
            });
        }
        Ok(Self {
            text: text.to_string(),
            steps,
        })
    }

    pub fn text(&self) -> &str {
        &self.text
    }

    /// Whether the path visits every element of an array (`[]`).
    pub fn is_each(&self) -> bool {
        self.steps.contains(&Step::Each)
    }

    /// The values the path reaches in `v` (one, or one per element for `[]`).
    pub fn get<'v>(&self, v: &'v Value) -> Vec<&'v Value> {
        let mut out = Vec::new();
        walk(v, &self.steps, &mut out);
        out
    }

    /// Like [`Self::get`] for a path without `[]`.
    pub fn get_one<'v>(&self, v: &'v Value) -> Option<&'v Value> {
        self.get(v).into_iter().next()
    }
}

fn walk<'v>(v: &'v Value, steps: &[Step], out: &mut Vec<&'v Value>) {
    let Some((first, rest)) = steps.split_first() else {
        out.push(v);
        return;
    };
    match (first, v) {
        (Step::Field(i), Value::Struct(fields)) => {
            if let Some(f) = fields.get(*i) {
                walk(f, rest, out);
            }
        }
        (Step::Index(i), Value::Array(items)) => {
            if let Some(x) = items.get(*i) {
                walk(x, rest, out);
            }
        }
        (Step::Each, Value::Array(items)) => {
            for x in items {
                walk(x, rest, out);
            }
        }
        // Byte arrays are stored packed; expose their elements as integers.
        (Step::Index(_) | Step::Each, Value::Bytes(_)) => {}
        _ => {}
    }
}

/// A header stamp value (`builtin_interfaces/Time`) as nanoseconds.
pub fn stamp_ns(v: &Value) -> Option<i64> {
    match v {
        Value::Struct(f) if f.len() == 2 => {
            let sec = match f[0] {
                Value::Int(s) => s,
                Value::UInt(s) => s as i64,
                _ => return None,
            };
            let nsec = match f[1] {
                Value::UInt(n) => n as i64,
                Value::Int(n) => n,
                _ => return None,
            };
            Some(sec * 1_000_000_000 + nsec)
        }
        _ => None,
    }
}

#[cfg(test)]
mod tests {
    use super::super::msgdef::builtin_registry;
    use super::*;

    fn decoder(t: &str) -> Decoder {
        Decoder::new(builtin_registry(), t).unwrap()
    }

    fn encoder(t: &str) -> Encoder {
        Encoder::new(builtin_registry(), t).unwrap()
    }

    /// Every built-in type, serialized by Python `rosbags` (its ROS 2 Humble type store,
    /// `scripts/make_cdr_fixture.py`), decodes with the built-in definitions and encodes back
    /// to the same bytes; so the built-in field sets are Humble's, and the encoder writes what
    /// ROS 2 writes.
    #[test]
    fn every_builtin_type_round_trips_rosbags_bytes() {
        let builtin = builtin_registry();
        let mut checked = 0;
        for (name, bytes) in crate::bag::rosbags_fixture::messages() {
            let name = name.as_str();
            let value = decoder(name).decode(&bytes).unwrap();
            let again = encoder(name).encode(&value).unwrap();
            // rosbags pads the message to a multiple of 4 bytes; rclcpp (and falltool) do not.
            let unpadded = &bytes[..again.len()];
            assert_eq!(again, unpadded, "{name}");
            assert!(bytes[again.len()..].iter().all(|&b| b == 0), "{name}");
            assert_eq!(decoder(name).decode(&again).unwrap(), value, "{name}");
            checked += 1;
        }
        // The fixture covers every built-in type.
        assert_eq!(checked, builtin.types.len());
    }

    #[test]
    fn values_that_do_not_fit_the_definition_are_refused_naming_the_field() {
        let err = |t: &str, v: Value| encoder(t).encode(&v).unwrap_err().to_string();
        let header = |frame: Value| {
            Value::Struct(vec![
                Value::Struct(vec![Value::Int(1), Value::UInt(2)]),
                frame,
            ])
        };
        let e = err("std_msgs/msg/Header", header(Value::Int(3)));
        assert!(
            e.contains("field `frame_id`") && e.contains("string"),
            "{e}"
        );
        let e = err(
            "builtin_interfaces/msg/Time",
            Value::Struct(vec![Value::Int(1), Value::Int(-1)]),
        );
        assert!(
            e.contains("`nanosec`") && e.contains("-1 is out of range"),
            "{e}"
        );
        let e = err(
            "geometry_msgs/msg/PoseWithCovariance",
            Value::Struct(vec![
                Value::Struct(vec![
                    Value::Struct(vec![Value::Float(0.0); 3]),
                    Value::Struct(vec![Value::Float(0.0); 4]),
                ]),
                Value::Array(vec![Value::Float(0.0); 35]),
            ]),
        );
        assert!(
            e.contains("`covariance`") && e.contains("fixed array of 36 holds 35"),
            "{e}"
        );
        let e = err("std_msgs/msg/Header", Value::Struct(vec![]));
        assert!(e.contains("has 2 fields, the value 0"), "{e}");
        let e = err("std_msgs/msg/Header", header(Value::Str("a\0b".into())));
        assert!(e.contains("NUL"), "{e}");
    }

    #[test]
    fn values_from_json_take_ros_defaults_and_refuse_unknown_fields() {
        let e = encoder("sensor_msgs/msg/Imu");
        let v = e
            .value_from_json(&serde_json::json!({
                "header": {"frame_id": "imu"},
                "orientation_covariance": [-1.0, 0, 0, 0, 0, 0, 0, 0, 0],
                "linear_acceleration": {"z": 9.8},
            }))
            .unwrap();
        let d = decoder("sensor_msgs/msg/Imu");
        let back = d.decode(&e.encode(&v).unwrap()).unwrap();
        let get = |p: &str| FieldPath::compile(&d, p).unwrap().get_one(&back).cloned();
        assert_eq!(get("header.frame_id"), Some(Value::Str("imu".into())));
        assert_eq!(get("header.stamp.sec"), Some(Value::Int(0)));
        assert_eq!(get("linear_acceleration.z"), Some(Value::Float(9.8)));
        assert_eq!(get("orientation_covariance[0]"), Some(Value::Float(-1.0)));
        // A fixed array left out is its length of defaults.
        assert_eq!(
            get("angular_velocity_covariance[8]"),
            Some(Value::Float(0.0))
        );
        // Every built-in type has a default message that encodes.
        for name in builtin_registry().types.keys() {
            let e = encoder(name);
            let v = e.value_from_json(&serde_json::Value::Null).unwrap();
            assert_eq!(
                decoder(name).decode(&e.encode(&v).unwrap()).unwrap(),
                v,
                "{name}"
            );
        }
        let err = e
            .value_from_json(&serde_json::json!({"header": {"frame": "x"}}))
            .unwrap_err()
            .to_string();
        assert!(
            err.contains("no field `frame`") && err.contains("frame_id"),
            "{err}"
        );
        let err = e
            .value_from_json(&serde_json::json!({"linear_acceleration": {"x": "fast"}}))
            .unwrap_err()
            .to_string();
        assert!(
            err.contains("linear_acceleration.x") && err.contains("a number"),
            "{err}"
        );
    }

    #[test]
    fn self_referencing_type_is_refused_not_a_stack_overflow() {
        // A bag's own definition may name its type inside itself; with no bytes consumed per
        // level the decoder would recurse until the stack overflows.
        let text = "float64 x\n\
                    Loop next\n";
        let (reg, _) = crate::bag::msgdef::resolve("test_msgs/msg/Loop", Some(text)).unwrap();
        let d = Decoder::new(reg, "test_msgs/msg/Loop").unwrap();
        let mut data = vec![0u8, 1, 0, 0];
        data.extend(std::iter::repeat_n(0u8, 8 * 200));
        let e = d.decode(&data).unwrap_err().to_string();
        assert!(e.contains("nest more than 64 deep"), "{e}");
        let e2 = Decoder::new(
            crate::bag::msgdef::resolve("test_msgs/msg/Empty", Some("Empty e\n"))
                .unwrap()
                .0,
            "test_msgs/msg/Empty",
        )
        .unwrap()
        .decode(&[0, 1, 0, 0])
        .unwrap_err()
        .to_string();
        assert!(e2.contains("contains itself"), "{e2}");
    }

    #[test]
    fn decodes_string_message_from_rosbag2_talker() {
        // /topic message 0 of rosbag2's talker test bag.
        let hex = "000100001000000048656C6C6F2C20776F726C6421203000";
        let data: Vec<u8> = (0..hex.len())
            .step_by(2)
            .map(|i| u8::from_str_radix(&hex[i..i + 2], 16).unwrap())
            .collect();
        let d = decoder("std_msgs/msg/String");
        let v = d.decode(&data).unwrap();
        assert_eq!(v, Value::Struct(vec![Value::Str("Hello, world! 0".into())]));
    }

    #[test]
    fn alignment_after_string_and_big_endian() {
        // Header{stamp{sec=1,nanosec=2}, frame_id="ab"}, child "c", then Transform (8-aligned).
        let mut le = vec![0u8, 1, 0, 0];
        le.extend(1i32.to_le_bytes());
        le.extend(2u32.to_le_bytes());
        le.extend(3u32.to_le_bytes());
        le.extend(b"ab\0");
        le.push(0); // pad to 4
        le.extend(2u32.to_le_bytes());
        le.extend(b"c\0");
        le.extend([0u8; 2]); // pad to 8 (offset 22 → 24)
        for x in [1.0f64, 2.0, 3.0, 0.0, 0.0, 0.0, 1.0] {
            le.extend(x.to_le_bytes());
        }
        let d = decoder("geometry_msgs/msg/TransformStamped");
        let v = d.decode(&le).unwrap();
        let p = FieldPath::compile(&d, "transform.translation.y").unwrap();
        assert_eq!(p.get_one(&v).and_then(Value::as_f64), Some(2.0));
        let f = FieldPath::compile(&d, "header.frame_id").unwrap();
        assert_eq!(f.get_one(&v), Some(&Value::Str("ab".into())));
        let s = FieldPath::compile(&d, "header.stamp").unwrap();
        assert_eq!(s.get_one(&v).and_then(stamp_ns), Some(1_000_000_002));
        // Same message big-endian.
        let mut be = vec![0u8, 0, 0, 0];
        be.extend(1i32.to_be_bytes());
        be.extend(2u32.to_be_bytes());
        be.extend(3u32.to_be_bytes());
        be.extend(b"ab\0\0");
        be.extend(2u32.to_be_bytes());
        be.extend(b"c\0");
        be.extend([0u8; 2]);
        for x in [1.0f64, 2.0, 3.0, 0.0, 0.0, 0.0, 1.0] {
            be.extend(x.to_be_bytes());
        }
        assert_eq!(d.decode(&be).unwrap(), v);
        // Truncated: a clear error, not a panic.
        assert!(d.decode(&le[..30]).is_err());
    }

    #[test]
    fn unknown_field_names_the_available_ones() {
        let d = decoder("nav_msgs/msg/Odometry");
        let e = FieldPath::compile(&d, "pose.pose.postion.x").unwrap_err();
        let msg = e.to_string();
        assert!(msg.contains("postion"), "{msg}");
        assert!(msg.contains("position, orientation"), "{msg}");
    }
}
