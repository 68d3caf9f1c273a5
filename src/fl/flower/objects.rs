//! Flower's message objects, reader and writer (flwr 1.42's "inflatable objects"). A message
//! travels as a tree of objects, each `"<Type> <child-id>,… <body-len>\0<body>"` and named by
//! the SHA-256 hex of those bytes (the SuperLink checks it):
//!
//! - `Message`: a protobuf `Message` with its metadata (message id blank) and no content; its
//!   one child is the content's `RecordDict`.
//! - `RecordDict`, `ArrayRecord`: a JSON object from names to child ids.
//! - `Array`: JSON `dtype`, `shape`, `stype` and `arraychunk_ids` (indices into its children);
//!   the data is the chunks' bytes in that order, `np.save` output for `numpy.ndarray`.
//! - `ArrayChunk`: raw bytes (at most 5 MiB each).
//! - `ConfigRecord`, `MetricRecord`: protobuf.
//!
//! A head lists each distinct child once, in first-use order, exactly as Python's dicts keyed by
//! object id do, so the ids computed here equal flwr's for the same content.

use std::collections::{HashMap, HashSet};

use prost::Message as _;
use sha2::{Digest, Sha256};

use super::proto;

/// flwr's `FLWR_PRIVATE_MAX_ARRAY_CHUNK_SIZE`.
pub const MAX_ARRAY_CHUNK: usize = 5 * 1024 * 1024;

/// `Array.stype` of `np.save` bytes.
pub const NUMPY_STYPE: &str = "numpy.ndarray";

#[derive(Debug, thiserror::Error)]
pub enum ObjectError {
    #[error("object {id}: its content hashes to {actual}")]
    Hash { id: String, actual: String },
    #[error("object {id}: {why}")]
    Malformed { id: String, why: String },
    #[error("object {id} (child of {parent}) was not received")]
    Missing { id: String, parent: String },
    #[error("object {id} is a {actual}, expected {expected}")]
    Type {
        id: String,
        actual: String,
        expected: &'static str,
    },
}

fn malformed(id: &str, why: impl Into<String>) -> ObjectError {
    ObjectError::Malformed {
        id: id.to_string(),
        why: why.into(),
    }
}

/// One encoded object.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Object {
    pub id: String,
    pub content: Vec<u8>,
}

pub fn object_id(content: &[u8]) -> String {
    let digest = Sha256::digest(content);
    digest.iter().map(|b| format!("{b:02x}")).collect()
}

/// Encodes an object of type `kind` with the (distinct) `children` ids.
pub fn encode(kind: &str, children: &[String], body: &[u8]) -> Object {
    let head = format!("{kind} {} {}", children.join(","), body.len());
    let mut content = Vec::with_capacity(head.len() + 1 + body.len());
    content.extend_from_slice(head.as_bytes());
    content.push(0);
    content.extend_from_slice(body);
    Object {
        id: object_id(&content),
        content,
    }
}

/// A decoded object's head and body.
#[derive(Debug)]
pub struct Decoded<'a> {
    pub kind: &'a str,
    pub children: Vec<&'a str>,
    pub body: &'a [u8],
}

/// Splits `content` (received as object `id`) into head and body, checking its hash and
/// declared body length.
pub fn decode<'a>(id: &str, content: &'a [u8]) -> Result<Decoded<'a>, ObjectError> {
    let actual = object_id(content);
    if actual != id {
        return Err(ObjectError::Hash {
            id: id.to_string(),
            actual,
        });
    }
    let split = (content.iter().position(|&b| b == 0))
        .ok_or_else(|| malformed(id, "no head/body divider"))?;
    let head = std::str::from_utf8(&content[..split])
        .map_err(|_| malformed(id, "the head is not UTF-8"))?;
    let body = &content[split + 1..];
    let mut parts = head.split(' ');
    let (Some(kind), Some(children), Some(len), None) =
        (parts.next(), parts.next(), parts.next(), parts.next())
    else {
        return Err(malformed(
            id,
            format!("head {head:?} is not `TYPE CHILDREN LENGTH`"),
        ));
    };
    let len: usize = (len.parse()).map_err(|_| malformed(id, format!("body length {len:?}")))?;
    if len != body.len() {
        return Err(malformed(
            id,
            format!("the head declares {len} body bytes, {} follow", body.len()),
        ));
    }
    let children = if children.is_empty() {
        Vec::new()
    } else {
        children.split(',').collect()
    };
    Ok(Decoded {
        kind,
        children,
        body,
    })
}

/// An `Array`: its data and what describes it.
#[derive(Debug, Clone, PartialEq)]
pub struct ArrayData {
    pub dtype: String,
    pub shape: Vec<i64>,
    pub stype: String,
    pub data: Vec<u8>,
}

impl ArrayData {
    /// `np.save` bytes of a float32 array (what `Array.from_numpy_ndarray` sends).
    pub fn numpy_f32(shape: &[usize], npy: Vec<u8>) -> Self {
        Self {
            dtype: "float32".into(),
            shape: shape.iter().map(|&d| d as i64).collect(),
            stype: NUMPY_STYPE.into(),
            data: npy,
        }
    }
}

/// A `ConfigRecord` or `MetricRecord` value (lists kept as their protobuf form).
#[derive(Debug, Clone, PartialEq)]
pub enum Value {
    Double(f64),
    Sint(i64),
    Uint(u64),
    Bool(bool),
    Str(String),
    Bytes(Vec<u8>),
    List(List),
}

/// A list value, as the records' protobuf carries it.
#[derive(Debug, Clone, PartialEq)]
pub enum List {
    Double(Vec<f64>),
    Sint(Vec<i64>),
    Uint(Vec<u64>),
    Bool(Vec<bool>),
    Str(Vec<String>),
    Bytes(Vec<Vec<u8>>),
}

impl Value {
    /// An integer value, as Python would read it.
    pub fn as_i64(&self) -> Option<i64> {
        match *self {
            Value::Sint(v) => Some(v),
            Value::Uint(v) => i64::try_from(v).ok(),
            _ => None,
        }
    }

    /// A number, as Python's `float(...)` would read it.
    pub fn as_f64(&self) -> Option<f64> {
        match *self {
            Value::Double(v) => Some(v),
            Value::Sint(v) => Some(v as f64),
            Value::Uint(v) => Some(v as f64),
            Value::Bool(v) => Some(f64::from(u8::from(v))),
            _ => None,
        }
    }
}

/// One record of a `RecordDict`.
#[derive(Debug, Clone, PartialEq)]
pub enum Record {
    Arrays(Vec<(String, ArrayData)>),
    Metrics(Vec<(String, Value)>),
    Configs(Vec<(String, Value)>),
}

/// A message's content: named records, in order.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct RecordDict(pub Vec<(String, Record)>);

impl RecordDict {
    pub fn get(&self, name: &str) -> Option<&Record> {
        self.0.iter().find(|(n, _)| n == name).map(|(_, r)| r)
    }

    pub fn arrays(&self, name: &str) -> Option<&[(String, ArrayData)]> {
        match self.get(name) {
            Some(Record::Arrays(a)) => Some(a),
            _ => None,
        }
    }

    /// A config or metric record's entries.
    pub fn values(&self, name: &str) -> Option<&[(String, Value)]> {
        match self.get(name) {
            Some(Record::Configs(v) | Record::Metrics(v)) => Some(v),
            _ => None,
        }
    }
}

// ---------------------------------------------------------------------------------------------
// Writing.

/// A message deflated into objects: what PushMessages and PushObject send.
#[derive(Debug, Clone)]
pub struct Deflated {
    /// The `Message` object's id: the message id.
    pub message_id: String,
    pub tree: proto::ObjectTree,
    /// Every distinct object, children before parents.
    pub objects: Vec<Object>,
}

impl Deflated {
    pub fn get(&self, id: &str) -> Option<&Object> {
        self.objects.iter().find(|o| o.id == id)
    }

    pub fn bytes(&self) -> usize {
        self.objects.iter().map(|o| o.content.len()).sum()
    }
}

/// Collects objects and their trees, children first, each distinct object once.
#[derive(Default)]
struct Writer {
    objects: Vec<Object>,
    seen: HashSet<String>,
}

struct Written {
    id: String,
    tree: proto::ObjectTree,
}

impl Writer {
    fn add(&mut self, object: Object, children: Vec<proto::ObjectTree>) -> Written {
        let id = object.id.clone();
        if self.seen.insert(id.clone()) {
            self.objects.push(object);
        }
        Written {
            tree: proto::ObjectTree {
                object_id: id.clone(),
                children,
            },
            id,
        }
    }

    /// An object whose body refers to `parts` (written first), the head listing each distinct
    /// child once.
    fn parent(
        &mut self,
        kind: &str,
        parts: Vec<Written>,
        body: impl FnOnce(&[String]) -> Vec<u8>,
    ) -> Written {
        let ids: Vec<String> = parts.iter().map(|w| w.id.clone()).collect();
        let mut distinct: Vec<String> = Vec::new();
        let mut trees = Vec::new();
        for part in parts {
            if !distinct.contains(&part.id) {
                distinct.push(part.id);
                trees.push(part.tree);
            }
        }
        let object = encode(kind, &distinct, &body(&ids));
        self.add(object, trees)
    }

    fn array(&mut self, array: &ArrayData) -> Written {
        let chunks: Vec<Written> = if array.data.is_empty() {
            Vec::new()
        } else {
            (array.data.chunks(MAX_ARRAY_CHUNK))
                .map(|chunk| self.add(encode("ArrayChunk", &[], chunk), Vec::new()))
                .collect()
        };
        self.parent("Array", chunks, |ids| {
            let mut distinct: Vec<&String> = Vec::new();
            let mut indices = Vec::new();
            for id in ids {
                let at = distinct.iter().position(|d| *d == id).unwrap_or_else(|| {
                    distinct.push(id);
                    distinct.len() - 1
                });
                indices.push(at.to_string());
            }
            let shape: Vec<String> = array.shape.iter().map(i64::to_string).collect();
            format!(
                "{{\"dtype\": {}, \"shape\": [{}], \"stype\": {}, \"arraychunk_ids\": [{}]}}",
                py_json_str(&array.dtype),
                shape.join(", "),
                py_json_str(&array.stype),
                indices.join(", ")
            )
            .into_bytes()
        })
    }

    /// `name`'s record; a MetricRecord value that is not a number (or a list of them) is
    /// refused, as flwr's MetricRecord refuses it.
    fn record(&mut self, name: &str, record: &Record) -> Result<Written, ObjectError> {
        Ok(match record {
            Record::Arrays(arrays) => {
                let parts = arrays.iter().map(|(_, a)| self.array(a)).collect();
                let names: Vec<&str> = arrays.iter().map(|(n, _)| n.as_str()).collect();
                self.parent("ArrayRecord", parts, |ids| name_map(&names, ids))
            }
            Record::Configs(items) => {
                let body = proto::ConfigRecord {
                    items: (items.iter())
                        .map(|(key, v)| proto::config_record::Item {
                            key: key.clone(),
                            value: Some(config_value(v)),
                        })
                        .collect(),
                };
                self.add(
                    encode("ConfigRecord", &[], &body.encode_to_vec()),
                    Vec::new(),
                )
            }
            Record::Metrics(items) => {
                let mut body = proto::MetricRecord::default();
                for (key, v) in items {
                    let value = metric_value(v).ok_or_else(|| {
                        malformed(
                            &format!("(the {name:?} record)"),
                            format!("metric {key:?} is {v:?}, not a number"),
                        )
                    })?;
                    body.items.push(proto::metric_record::Item {
                        key: key.clone(),
                        value: Some(value),
                    });
                }
                self.add(
                    encode("MetricRecord", &[], &body.encode_to_vec()),
                    Vec::new(),
                )
            }
        })
    }
}

/// `json.dumps` of a `{name: id}` dict (Python's separators).
fn name_map(names: &[&str], ids: &[String]) -> Vec<u8> {
    let items: Vec<String> = (names.iter().zip(ids))
        .map(|(n, id)| format!("{}: {}", py_json_str(n), py_json_str(id)))
        .collect();
    format!("{{{}}}", items.join(", ")).into_bytes()
}

/// A JSON string as Python's `json.dumps` writes it (`ensure_ascii`).
fn py_json_str(s: &str) -> String {
    let mut out = String::with_capacity(s.len() + 2);
    out.push('"');
    for c in s.chars() {
        match c {
            '"' => out.push_str("\\\""),
            '\\' => out.push_str("\\\\"),
            '\n' => out.push_str("\\n"),
            '\r' => out.push_str("\\r"),
            '\t' => out.push_str("\\t"),
            '\u{8}' => out.push_str("\\b"),
            '\u{c}' => out.push_str("\\f"),
            c if (c as u32) < 0x20 || !c.is_ascii() => {
                let mut units = [0u16; 2];
                for unit in c.encode_utf16(&mut units) {
                    out.push_str(&format!("\\u{unit:04x}"));
                }
            }
            c => out.push(c),
        }
    }
    out.push('"');
    out
}

fn config_value(v: &Value) -> proto::ConfigRecordValue {
    use proto::config_record_value::Value as V;
    let value = match v {
        Value::Double(x) => V::Double(*x),
        Value::Sint(x) => V::Sint64(*x),
        Value::Uint(x) => V::Uint64(*x),
        Value::Bool(x) => V::Bool(*x),
        Value::Str(x) => V::String(x.clone()),
        Value::Bytes(x) => V::Bytes(x.clone()),
        Value::List(List::Double(vals)) => V::DoubleList(proto::DoubleList { vals: vals.clone() }),
        Value::List(List::Sint(vals)) => V::SintList(proto::SintList { vals: vals.clone() }),
        Value::List(List::Uint(vals)) => V::UintList(proto::UintList { vals: vals.clone() }),
        Value::List(List::Bool(vals)) => V::BoolList(proto::BoolList { vals: vals.clone() }),
        Value::List(List::Str(vals)) => V::StringList(proto::StringList { vals: vals.clone() }),
        Value::List(List::Bytes(vals)) => V::BytesList(proto::BytesList { vals: vals.clone() }),
    };
    proto::ConfigRecordValue { value: Some(value) }
}

/// A metric value; None for what a MetricRecord cannot hold (flwr's: numbers and their lists).
fn metric_value(v: &Value) -> Option<proto::MetricRecordValue> {
    use proto::metric_record_value::Value as V;
    let value = match v {
        Value::Double(x) => V::Double(*x),
        Value::Sint(x) => V::Sint64(*x),
        Value::Uint(x) => V::Uint64(*x),
        Value::List(List::Double(vals)) => V::DoubleList(proto::DoubleList { vals: vals.clone() }),
        Value::List(List::Sint(vals)) => V::SintList(proto::SintList { vals: vals.clone() }),
        Value::List(List::Uint(vals)) => V::UintList(proto::UintList { vals: vals.clone() }),
        _ => return None,
    };
    Some(proto::MetricRecordValue { value: Some(value) })
}

/// Deflates a message: `metadata` (its message id is computed here and set), and either
/// `content` or an `error`.
pub fn deflate_message(
    mut metadata: proto::Metadata,
    content: Result<&RecordDict, proto::Error>,
) -> Result<(proto::Metadata, Deflated), ObjectError> {
    let mut w = Writer::default();
    metadata.message_id = String::new();
    let (children, error) = match content {
        Ok(records) => {
            let parts: Vec<Written> = (records.0.iter())
                .map(|(name, r)| w.record(name, r))
                .collect::<Result<_, _>>()?;
            let names: Vec<&str> = records.0.iter().map(|(n, _)| n.as_str()).collect();
            (
                vec![w.parent("RecordDict", parts, |ids| name_map(&names, ids))],
                None,
            )
        }
        Err(error) => (Vec::new(), Some(error)),
    };
    let body = proto::Message {
        metadata: Some(metadata.clone()),
        content: None,
        error,
    };
    let root = w.parent("Message", children, |_| body.encode_to_vec());
    metadata.message_id = root.id.clone();
    let deflated = Deflated {
        message_id: root.id,
        tree: root.tree,
        objects: w.objects,
    };
    Ok((metadata, deflated))
}

// ---------------------------------------------------------------------------------------------
// Reading.

/// Every object id of `tree`, children before parents.
pub fn tree_ids(tree: &proto::ObjectTree) -> Vec<String> {
    let mut out = Vec::new();
    fn walk(t: &proto::ObjectTree, out: &mut Vec<String>) {
        for c in &t.children {
            walk(c, out);
        }
        if !out.contains(&t.object_id) {
            out.push(t.object_id.clone());
        }
    }
    walk(tree, &mut out);
    out
}

/// Received objects by id.
pub type Store = HashMap<String, Vec<u8>>;

fn fetch<'a>(
    store: &'a Store,
    id: &str,
    parent: &str,
    kind: &'static str,
) -> Result<Decoded<'a>, ObjectError> {
    let content = store.get(id).ok_or_else(|| ObjectError::Missing {
        id: id.to_string(),
        parent: parent.to_string(),
    })?;
    let decoded = decode(id, content)?;
    if decoded.kind != kind {
        return Err(ObjectError::Type {
            id: id.to_string(),
            actual: decoded.kind.to_string(),
            expected: kind,
        });
    }
    Ok(decoded)
}

/// A JSON object's entries in file order.
fn ordered_entries(id: &str, body: &[u8]) -> Result<Vec<(String, serde_json::Value)>, ObjectError> {
    struct Entries(Vec<(String, serde_json::Value)>);
    impl<'de> serde::Deserialize<'de> for Entries {
        fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
            struct V;
            impl<'de> serde::de::Visitor<'de> for V {
                type Value = Entries;
                fn expecting(&self, f: &mut std::fmt::Formatter) -> std::fmt::Result {
                    f.write_str("a JSON object")
                }
                fn visit_map<A: serde::de::MapAccess<'de>>(
                    self,
                    mut m: A,
                ) -> Result<Entries, A::Error> {
                    let mut out = Vec::new();
                    while let Some(entry) = m.next_entry()? {
                        out.push(entry);
                    }
                    Ok(Entries(out))
                }
            }
            d.deserialize_map(V)
        }
    }
    serde_json::from_slice::<Entries>(body)
        .map(|e| e.0)
        .map_err(|e| malformed(id, format!("JSON body: {e}")))
}

/// `{name: child-id}` bodies, each id checked to be among the head's children.
fn named_children(id: &str, d: &Decoded) -> Result<Vec<(String, String)>, ObjectError> {
    let mut out = Vec::new();
    for (name, child) in ordered_entries(id, d.body)? {
        let Some(child) = child.as_str() else {
            return Err(malformed(
                id,
                format!("{name:?} does not name an object id"),
            ));
        };
        if !d.children.contains(&child) {
            return Err(malformed(
                id,
                format!("{name:?} names {child}, not a child"),
            ));
        }
        out.push((name, child.to_string()));
    }
    Ok(out)
}

/// Room for an `np.save` header beyond the data (version 1 headers are at most 65,545 bytes).
const NPY_HEADER_ROOM: usize = 65_546;

/// The most bytes an Array of `dtype` and `shape` can hold: its elements (numpy's sizes; 16 per
/// element for a dtype this node does not know) and an `np.save` header. `None` for a shape
/// that is not a size (a negative dimension, or more bytes than the address space).
pub fn array_byte_cap(dtype: &str, shape: &[i64]) -> Option<usize> {
    let element = match dtype.trim_start_matches(['<', '>', '=', '|']) {
        "bool" | "int8" | "uint8" | "i1" | "u1" | "b1" => 1,
        "float16" | "int16" | "uint16" | "f2" | "i2" | "u2" => 2,
        "float32" | "int32" | "uint32" | "f4" | "i4" | "u4" => 4,
        "float64" | "int64" | "uint64" | "complex64" | "f8" | "i8" | "u8" | "c8" => 8,
        _ => 16,
    };
    shape
        .iter()
        .try_fold(element, |acc: usize, &d| {
            acc.checked_mul(usize::try_from(d).ok()?)
        })?
        .checked_add(NPY_HEADER_ROOM)
}

fn inflate_array(store: &Store, id: &str, parent: &str) -> Result<ArrayData, ObjectError> {
    let d = fetch(store, id, parent, "Array")?;
    #[derive(serde::Deserialize)]
    struct Meta {
        dtype: String,
        shape: Vec<i64>,
        stype: String,
        arraychunk_ids: Vec<usize>,
    }
    let meta: Meta = serde_json::from_slice(d.body)
        .map_err(|e| malformed(id, format!("Array metadata: {e}")))?;
    // The chunk list may name one chunk any number of times: 1 MB of JSON could demand
    // terabytes. Nothing beyond what the shape and dtype imply is assembled.
    let cap = array_byte_cap(&meta.dtype, &meta.shape).ok_or_else(|| {
        malformed(
            id,
            format!("shape {:?} of {} is not a size", meta.shape, meta.dtype),
        )
    })?;
    let mut listed = 0usize;
    for &index in &meta.arraychunk_ids {
        let chunk_id = (d.children.get(index))
            .ok_or_else(|| malformed(id, format!("chunk index {index} beyond its children")))?;
        listed = listed.saturating_add(store.get(*chunk_id).map_or(0, Vec::len));
        if listed > cap {
            return Err(malformed(
                id,
                format!(
                    "its chunks hold more than the {cap} bytes a {} array of shape {:?} can take",
                    meta.dtype, meta.shape
                ),
            ));
        }
    }
    let mut data = Vec::with_capacity(listed);
    for &index in &meta.arraychunk_ids {
        let chunk_id = (d.children.get(index))
            .ok_or_else(|| malformed(id, format!("chunk index {index} beyond its children")))?;
        data.extend_from_slice(fetch(store, chunk_id, id, "ArrayChunk")?.body);
    }
    Ok(ArrayData {
        dtype: meta.dtype,
        shape: meta.shape,
        stype: meta.stype,
        data,
    })
}

fn value_from_config(v: proto::ConfigRecordValue) -> Option<Value> {
    use proto::config_record_value::Value as V;
    Some(match v.value? {
        V::Double(x) => Value::Double(x),
        V::Sint64(x) => Value::Sint(x),
        V::Uint64(x) => Value::Uint(x),
        V::Bool(x) => Value::Bool(x),
        V::String(x) => Value::Str(x),
        V::Bytes(x) => Value::Bytes(x),
        V::DoubleList(l) => Value::List(List::Double(l.vals)),
        V::SintList(l) => Value::List(List::Sint(l.vals)),
        V::UintList(l) => Value::List(List::Uint(l.vals)),
        V::BoolList(l) => Value::List(List::Bool(l.vals)),
        V::StringList(l) => Value::List(List::Str(l.vals)),
        V::BytesList(l) => Value::List(List::Bytes(l.vals)),
    })
}

fn value_from_metric(v: proto::MetricRecordValue) -> Option<Value> {
    use proto::metric_record_value::Value as V;
    Some(match v.value? {
        V::Double(x) => Value::Double(x),
        V::Sint64(x) => Value::Sint(x),
        V::Uint64(x) => Value::Uint(x),
        V::DoubleList(l) => Value::List(List::Double(l.vals)),
        V::SintList(l) => Value::List(List::Sint(l.vals)),
        V::UintList(l) => Value::List(List::Uint(l.vals)),
    })
}

/// A record's items, each with its value (flwr never writes an item without one).
fn items<T>(
    id: &str,
    items: impl IntoIterator<Item = (String, Option<T>)>,
    value: impl Fn(T) -> Option<Value>,
) -> Result<Vec<(String, Value)>, ObjectError> {
    (items.into_iter())
        .map(|(key, v)| match v.and_then(&value) {
            Some(v) => Ok((key, v)),
            None => Err(malformed(id, format!("item {key:?} has no value"))),
        })
        .collect()
}

fn inflate_record(store: &Store, id: &str, parent: &str) -> Result<Record, ObjectError> {
    let content = store.get(id).ok_or_else(|| ObjectError::Missing {
        id: id.to_string(),
        parent: parent.to_string(),
    })?;
    let d = decode(id, content)?;
    let bad_proto = |e: prost::DecodeError| malformed(id, format!("{}: {e}", d.kind));
    match d.kind {
        "ArrayRecord" => {
            let mut arrays = Vec::new();
            for (name, child) in named_children(id, &d)? {
                arrays.push((name, inflate_array(store, &child, id)?));
            }
            Ok(Record::Arrays(arrays))
        }
        "ConfigRecord" => {
            let r = proto::ConfigRecord::decode(d.body).map_err(bad_proto)?;
            let pairs = r.items.into_iter().map(|i| (i.key, i.value));
            Ok(Record::Configs(items(id, pairs, value_from_config)?))
        }
        "MetricRecord" => {
            let r = proto::MetricRecord::decode(d.body).map_err(bad_proto)?;
            let pairs = r.items.into_iter().map(|i| (i.key, i.value));
            Ok(Record::Metrics(items(id, pairs, value_from_metric)?))
        }
        other => Err(ObjectError::Type {
            id: id.to_string(),
            actual: other.to_string(),
            expected: "ArrayRecord, ConfigRecord or MetricRecord",
        }),
    }
}

/// A received message: its metadata (from the `Message` object) and content or error.
#[derive(Debug, Clone)]
pub struct Inflated {
    pub metadata: proto::Metadata,
    pub content: Result<RecordDict, proto::Error>,
}

/// Reads the message whose `Message` object is `message_id` out of `store`.
pub fn inflate_message(store: &Store, message_id: &str) -> Result<Inflated, ObjectError> {
    let d = fetch(store, message_id, "the message", "Message")?;
    let message = proto::Message::decode(d.body)
        .map_err(|e| malformed(message_id, format!("Message: {e}")))?;
    let mut metadata = message.metadata.unwrap_or_default();
    metadata.message_id = message_id.to_string();
    if let Some(error) = message.error {
        return Ok(Inflated {
            metadata,
            content: Err(error),
        });
    }
    let Some(&content_id) = d.children.first() else {
        return Ok(Inflated {
            metadata,
            content: Ok(RecordDict::default()),
        });
    };
    let rd = fetch(store, content_id, message_id, "RecordDict")?;
    let mut records = Vec::new();
    for (name, child) in named_children(content_id, &rd)? {
        records.push((name, inflate_record(store, &child, content_id)?));
    }
    Ok(Inflated {
        metadata,
        content: Ok(RecordDict(records)),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sample() -> RecordDict {
        RecordDict(vec![
            (
                "arrays".into(),
                Record::Arrays(vec![
                    ("a".into(), ArrayData::numpy_f32(&[2], vec![1, 2, 3])),
                    // Same bytes as "a": one child, listed once.
                    ("b".into(), ArrayData::numpy_f32(&[2], vec![1, 2, 3])),
                ]),
            ),
            (
                "metrics".into(),
                Record::Metrics(vec![
                    ("num-examples".into(), Value::Sint(7)),
                    ("train-loss".into(), Value::Double(0.25)),
                ]),
            ),
            (
                "client".into(),
                Record::Configs(vec![
                    ("subject".into(), Value::Str("SA01".into())),
                    ("ids".into(), Value::List(List::Sint(vec![-1, 2]))),
                    ("names".into(), Value::List(List::Str(vec!["a".into()]))),
                ]),
            ),
        ])
    }

    #[test]
    fn a_metric_that_is_not_a_number_is_refused() {
        let content = RecordDict(vec![(
            "metrics".into(),
            Record::Metrics(vec![("who".into(), Value::Str("SA01".into()))]),
        )]);
        let err = deflate_message(proto::Metadata::default(), Ok(&content)).unwrap_err();
        assert!(err.to_string().contains("metric \"who\" is Str"), "{err}");
    }

    #[test]
    fn a_deflated_message_inflates_to_the_same_content() {
        let metadata = proto::Metadata {
            run_id: 3,
            message_type: "train".into(),
            ..Default::default()
        };
        let content = sample();
        let (metadata, deflated) = deflate_message(metadata, Ok(&content)).unwrap();
        assert_eq!(metadata.message_id, deflated.message_id);
        let store: Store = (deflated.objects.iter())
            .map(|o| (o.id.clone(), o.content.clone()))
            .collect();
        let back = inflate_message(&store, &deflated.message_id).unwrap();
        assert_eq!(back.content.unwrap(), content);
        assert_eq!(back.metadata.run_id, 3);
        // Identical arrays are one object: 1 chunk, 1 array, 3 records, 1 dict, 1 message.
        assert_eq!(deflated.objects.len(), 7);
        assert_eq!(tree_ids(&deflated.tree).len(), 7);
        assert_eq!(tree_ids(&deflated.tree).last(), Some(&deflated.message_id));
    }

    #[test]
    fn an_array_listing_one_chunk_over_and_over_is_refused_before_it_is_assembled() {
        assert_eq!(
            array_byte_cap("float32", &[2, 3]),
            Some(24 + NPY_HEADER_ROOM)
        );
        assert_eq!(array_byte_cap("<f8", &[10]), Some(80 + NPY_HEADER_ROOM));
        assert_eq!(array_byte_cap("float32", &[-1, 3]), None);
        assert_eq!(array_byte_cap("float64", &[i64::MAX, 4]), None);
        // A 1 MiB chunk listed 2^20 times: 1 TiB, for an array of 4 floats.
        let chunk = encode("ArrayChunk", &[], &vec![0u8; 1 << 20]);
        let indices = vec!["0"; 1 << 20].join(", ");
        let body = format!(
            "{{\"dtype\": \"float32\", \"shape\": [4], \"stype\": \"numpy.ndarray\", \"arraychunk_ids\": [{indices}]}}"
        );
        let array = encode("Array", std::slice::from_ref(&chunk.id), body.as_bytes());
        let store: Store = [
            (chunk.id.clone(), chunk.content.clone()),
            (array.id.clone(), array.content.clone()),
        ]
        .into_iter()
        .collect();
        let err = inflate_array(&store, &array.id, "record")
            .unwrap_err()
            .to_string();
        assert!(
            err.contains("more than the 65562 bytes a float32 array of shape [4]"),
            "{err}"
        );
        // The same chunk listed once fits an array of its size.
        let body = format!(
            "{{\"dtype\": \"uint8\", \"shape\": [{}], \"stype\": \"numpy.ndarray\", \"arraychunk_ids\": [0]}}",
            1 << 20
        );
        let array = encode("Array", std::slice::from_ref(&chunk.id), body.as_bytes());
        let mut store = store;
        store.insert(array.id.clone(), array.content.clone());
        assert_eq!(
            inflate_array(&store, &array.id, "record")
                .unwrap()
                .data
                .len(),
            1 << 20
        );
    }

    #[test]
    fn a_tampered_object_is_refused_by_its_hash() {
        let o = encode("ArrayChunk", &[], b"abc");
        let mut bad = o.content.clone();
        *bad.last_mut().unwrap() = b'x';
        assert!(matches!(decode(&o.id, &bad), Err(ObjectError::Hash { .. })));
        let lying = encode("ArrayChunk", &[], b"abc");
        let mut content = lying.content.clone();
        content.splice(12..13, *b"4");
        let err = decode(&object_id(&content), &content).unwrap_err();
        assert!(
            err.to_string().contains("declares 4 body bytes, 3 follow"),
            "{err}"
        );
    }

    #[test]
    fn python_json_strings_escape_as_json_dumps_does() {
        assert_eq!(py_json_str("a\"b\\c"), r#""a\"b\\c""#);
        assert_eq!(py_json_str("é𝄞"), r#""\u00e9\ud834\udd1e""#);
    }

    /// flower/proto-gen/golden_objects.py: a reply built by flwr 1.42.0 itself.
    fn golden() -> serde_json::Value {
        let path = concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/cli-tests/fixtures/flower_objects.json"
        );
        serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap()
    }

    #[test]
    fn a_reply_deflates_to_the_object_ids_flwr_computes() {
        use base64::Engine as _;
        let g = golden();
        assert_eq!(g["flwr"], super::super::FLWR_VERSION);
        let m = &g["metadata"];
        let metadata = proto::Metadata {
            run_id: m["run_id"].as_u64().unwrap(),
            message_id: String::new(),
            src_node_id: m["src_node_id"].as_u64().unwrap(),
            dst_node_id: m["dst_node_id"].as_u64().unwrap(),
            reply_to_message_id: m["reply_to_message_id"].as_str().unwrap().into(),
            group_id: m["group_id"].as_str().unwrap().into(),
            ttl: m["ttl"].as_f64().unwrap(),
            message_type: m["message_type"].as_str().unwrap().into(),
            created_at: m["created_at"].as_f64().unwrap(),
            src_task_id: m["src_task_id"].as_u64(),
            dst_task_id: m["dst_task_id"].as_u64(),
        };
        let mut arrays = Vec::new();
        let mut params = crate::fl::Params::empty();
        for a in g["arrays"].as_array().unwrap() {
            let shape: Vec<usize> = (a["shape"].as_array().unwrap().iter())
                .map(|d| d.as_u64().unwrap() as usize)
                .collect();
            let npy = base64::engine::general_purpose::STANDARD
                .decode(a["npy"].as_str().unwrap())
                .unwrap();
            let name = a["name"].as_str().unwrap().to_string();
            let values = (a["values"].as_array().unwrap().iter())
                .map(|v| v.as_f64().unwrap() as f32)
                .collect();
            params.push(name.clone(), shape.clone(), values);
            arrays.push((name, ArrayData::numpy_f32(&shape, npy)));
        }
        // falltool's .npy writer gives np.save's bytes, so its replies are numpy's too.
        for ((_, ours), (_, theirs)) in crate::fl::model::to_npy(&params).iter().zip(&arrays) {
            assert_eq!(ours, &theirs.data);
        }
        let content = RecordDict(vec![
            ("arrays".into(), Record::Arrays(arrays)),
            (
                "metrics".into(),
                Record::Metrics(vec![
                    ("num-examples".into(), Value::Sint(1234)),
                    ("train-loss".into(), Value::Double(0.0123456789)),
                ]),
            ),
            (
                "client".into(),
                Record::Configs(vec![
                    ("subject".into(), Value::Str("SA07".into())),
                    ("client-index".into(), Value::Sint(3)),
                ]),
            ),
        ]);
        let (metadata, deflated) = deflate_message(metadata, Ok(&content)).unwrap();
        assert_eq!(metadata.message_id, g["message_id"].as_str().unwrap());
        let ids: Vec<&str> = deflated.objects.iter().map(|o| o.id.as_str()).collect();
        let expected: Vec<&str> = (g["object_ids"].as_array().unwrap().iter())
            .map(|v| v.as_str().unwrap())
            .collect();
        assert_eq!(ids, expected);
        fn tree(t: &proto::ObjectTree) -> serde_json::Value {
            serde_json::json!({"id": t.object_id, "children": t.children.iter().map(tree).collect::<Vec<_>>()})
        }
        assert_eq!(tree(&deflated.tree), g["tree"]);
    }
}
