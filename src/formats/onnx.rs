//! The parts of an ONNX model file (`ModelProto`, onnx/onnx.proto) that falltool reads without
//! an inference engine: the graph's first non-initializer input, its first output, their
//! tensor shapes and the model's metadata (Ultralytics writes `names`, `imgsz`, `end2end`).
//!
//! Only those fields are declared; protobuf skips every other field (weights included) without
//! copying it, so this reads a model's header whichever engines the build has.

use prost::Message;

/// What an ONNX file says about its interface.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct OnnxInterface {
    pub input_name: String,
    /// `None` for a symbolic or unset dimension.
    pub input_shape: Vec<Option<usize>>,
    pub output_shape: Vec<Option<usize>>,
    /// Every `metadata_props` entry, sorted by key.
    pub metadata: Vec<(String, String)>,
}

#[derive(Debug, thiserror::Error, PartialEq, Eq)]
pub enum OnnxError {
    #[error("not an ONNX model ({0})")]
    Decode(String),
    #[error("the model has no graph")]
    NoGraph,
    #[error("the graph has no input that is not an initializer")]
    NoInput,
    #[error("the graph has no output")]
    NoOutput,
}

/// Reads the interface of the ONNX model in `bytes`.
pub fn read_interface(bytes: &[u8]) -> Result<OnnxInterface, OnnxError> {
    let model = proto::ModelProto::decode(bytes).map_err(|e| OnnxError::Decode(e.to_string()))?;
    let graph = model.graph.as_ref().ok_or(OnnxError::NoGraph)?;
    let initializers: std::collections::BTreeSet<&str> =
        graph.initializer.iter().map(|t| t.name.as_str()).collect();
    let input = graph
        .input
        .iter()
        .find(|i| !initializers.contains(i.name.as_str()))
        .ok_or(OnnxError::NoInput)?;
    let output = graph.output.first().ok_or(OnnxError::NoOutput)?;
    let mut metadata: Vec<(String, String)> = model
        .metadata_props
        .into_iter()
        .map(|p| (p.key, p.value))
        .collect();
    metadata.sort();
    Ok(OnnxInterface {
        input_name: input.name.clone(),
        input_shape: dims_of(input),
        output_shape: dims_of(output),
        metadata,
    })
}

fn dims_of(v: &proto::ValueInfoProto) -> Vec<Option<usize>> {
    let Some(proto::type_proto::Value::TensorType(t)) =
        v.r#type.as_ref().and_then(|t| t.value.as_ref())
    else {
        return Vec::new();
    };
    t.shape
        .as_ref()
        .map(|s| {
            s.dim
                .iter()
                .map(|d| match d.value {
                    Some(proto::dimension::Value::DimValue(v)) if v > 0 => usize::try_from(v).ok(),
                    _ => None,
                })
                .collect()
        })
        .unwrap_or_default()
}

/// The subset of onnx.proto's messages read here; field numbers are onnx.proto's.
mod proto {
    #[derive(Clone, PartialEq, prost::Message)]
    pub struct ModelProto {
        #[prost(message, optional, tag = "7")]
        pub graph: Option<GraphProto>,
        #[prost(message, repeated, tag = "14")]
        pub metadata_props: Vec<StringStringEntryProto>,
    }

    #[derive(Clone, PartialEq, prost::Message)]
    pub struct StringStringEntryProto {
        #[prost(string, tag = "1")]
        pub key: String,
        #[prost(string, tag = "2")]
        pub value: String,
    }

    #[derive(Clone, PartialEq, prost::Message)]
    pub struct GraphProto {
        #[prost(message, repeated, tag = "5")]
        pub initializer: Vec<TensorProto>,
        #[prost(message, repeated, tag = "11")]
        pub input: Vec<ValueInfoProto>,
        #[prost(message, repeated, tag = "12")]
        pub output: Vec<ValueInfoProto>,
    }

    #[derive(Clone, PartialEq, prost::Message)]
    pub struct TensorProto {
        #[prost(string, tag = "8")]
        pub name: String,
    }

    #[derive(Clone, PartialEq, prost::Message)]
    pub struct ValueInfoProto {
        #[prost(string, tag = "1")]
        pub name: String,
        #[prost(message, optional, tag = "2")]
        pub r#type: Option<TypeProto>,
    }

    #[derive(Clone, PartialEq, prost::Message)]
    pub struct TypeProto {
        #[prost(oneof = "type_proto::Value", tags = "1")]
        pub value: Option<type_proto::Value>,
    }

    pub mod type_proto {
        #[derive(Clone, PartialEq, prost::Oneof)]
        pub enum Value {
            #[prost(message, tag = "1")]
            TensorType(super::TensorTypeProto),
        }
    }

    #[derive(Clone, PartialEq, prost::Message)]
    pub struct TensorTypeProto {
        #[prost(int32, tag = "1")]
        pub elem_type: i32,
        #[prost(message, optional, tag = "2")]
        pub shape: Option<TensorShapeProto>,
    }

    #[derive(Clone, PartialEq, prost::Message)]
    pub struct TensorShapeProto {
        #[prost(message, repeated, tag = "1")]
        pub dim: Vec<Dimension>,
    }

    #[derive(Clone, PartialEq, prost::Message)]
    pub struct Dimension {
        #[prost(oneof = "dimension::Value", tags = "1, 2")]
        pub value: Option<dimension::Value>,
    }

    pub mod dimension {
        #[derive(Clone, PartialEq, prost::Oneof)]
        pub enum Value {
            #[prost(int64, tag = "1")]
            DimValue(i64),
            #[prost(string, tag = "2")]
            DimParam(String),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::proto::*;
    use super::*;

    fn tensor(name: &str, dims: &[Option<i64>]) -> ValueInfoProto {
        ValueInfoProto {
            name: name.into(),
            r#type: Some(TypeProto {
                value: Some(type_proto::Value::TensorType(TensorTypeProto {
                    elem_type: 1,
                    shape: Some(TensorShapeProto {
                        dim: dims
                            .iter()
                            .map(|d| Dimension {
                                value: Some(match d {
                                    Some(v) => dimension::Value::DimValue(*v),
                                    None => dimension::Value::DimParam("batch".into()),
                                }),
                            })
                            .collect(),
                    }),
                })),
            }),
        }
    }

    #[test]
    fn reads_first_real_input_output_and_sorted_metadata() {
        let model = ModelProto {
            graph: Some(GraphProto {
                initializer: vec![TensorProto {
                    name: "weight".into(),
                }],
                input: vec![
                    tensor("weight", &[Some(3)]),
                    tensor("images", &[None, Some(3), Some(640), Some(640)]),
                ],
                output: vec![tensor("output0", &[Some(1), Some(6), Some(8400)])],
            }),
            metadata_props: vec![
                StringStringEntryProto {
                    key: "names".into(),
                    value: "{0: 'Normal', 1: 'Fall'}".into(),
                },
                StringStringEntryProto {
                    key: "imgsz".into(),
                    value: "[640, 640]".into(),
                },
            ],
        };
        let info = read_interface(&model.encode_to_vec()).unwrap();
        assert_eq!(info.input_name, "images");
        assert_eq!(info.input_shape, [None, Some(3), Some(640), Some(640)]);
        assert_eq!(info.output_shape, [Some(1), Some(6), Some(8400)]);
        assert_eq!(info.metadata[0].0, "imgsz");
        assert_eq!(info.metadata[1].0, "names");
    }

    #[test]
    fn rejects_garbage_and_graphless_models() {
        assert!(matches!(
            read_interface(b"\xff\xff\xff\xff"),
            Err(OnnxError::Decode(_))
        ));
        let empty = ModelProto {
            graph: None,
            metadata_props: vec![],
        };
        assert_eq!(
            read_interface(&empty.encode_to_vec()),
            Err(OnnxError::NoGraph)
        );
    }
}
