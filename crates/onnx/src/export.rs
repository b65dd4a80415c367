//! Writes an [`argus_nn::Net`] as an ONNX model (docs/model.md §5).
//!
//! Graph: `Conv(4->4, 2x2, stride 1, no pad) -> Relu -> Flatten(axis 1) -> Gemm(transB) 1600->200
//! -> Relu -> Gemm 200->200 -> Relu -> Gemm 200->out [-> Softmax(axis 1)]`, weights as
//! initializers named as in [`argus_nn::tensor_shapes`], in PyTorch layouts (a direct copy).

use crate::proto::{
    data_type, tensor_shape_proto, type_proto, AttributeProto, AttributeType, GraphProto,
    ModelProto, NodeProto, OperatorSetIdProto, StringStringEntryProto, TensorProto,
    TensorShapeProto, TypeProto, ValueInfoProto,
};
use crate::Error;
use argus_nn::{Net, ACTIONS, IN_CHANNELS, IN_SIDE, KERNEL};
use prost::Message;
use std::path::Path;

/// The `ai.onnx` opset the exporter targets.
pub const OPSET: i64 = 17;
/// The IR version that goes with [`OPSET`] (ONNX 1.12).
pub const IR_VERSION: i64 = 8;
/// Name of the policy's input, `[batch, 4, 21, 21]` f32.
pub const INPUT_NAME: &str = "obs";
/// Name of the policy's output, `[batch, 9]` f32.
pub const OUTPUT_NAME: &str = "probs";
/// Name of the dynamic batch dimension.
pub const BATCH_DIM: &str = "batch";

/// How to export a network: its output's name and whether a softmax closes the graph.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct NetExport {
    /// Name of the graph output.
    pub output: String,
    /// Append `Softmax(axis = 1)` (the policy) or leave the raw outputs (the value net).
    pub softmax: bool,
    /// Model-level `metadata_props`, in order.
    pub metadata: Vec<(String, String)>,
}

impl NetExport {
    /// The policy: output `probs` after a softmax.
    pub fn policy() -> Self {
        Self {
            output: OUTPUT_NAME.to_owned(),
            softmax: true,
            metadata: Vec::new(),
        }
    }

    /// Adds one `metadata_props` entry.
    pub fn with_metadata(mut self, key: impl Into<String>, value: impl Into<String>) -> Self {
        self.metadata.push((key.into(), value.into()));
        self
    }
}

/// The policy network (`out` must be 9) as an ONNX model: input `obs` `[batch, 4, 21, 21]`,
/// output `probs` `[batch, 9]`, with `metadata` as `metadata_props`.
pub fn policy_model(net: &Net, metadata: &[(&str, &str)]) -> Result<ModelProto, Error> {
    if net.out != ACTIONS {
        return Err(Error::Export(format!(
            "a policy net has {ACTIONS} outputs, this one has {}",
            net.out
        )));
    }
    let mut spec = NetExport::policy();
    for (k, v) in metadata {
        spec = spec.with_metadata(*k, *v);
    }
    net_model(net, &spec)
}

/// The policy network as ONNX bytes (see [`policy_model`]).
pub fn export_policy(net: &Net, metadata: &[(&str, &str)]) -> Result<Vec<u8>, Error> {
    Ok(policy_model(net, metadata)?.encode_to_vec())
}

/// Writes the policy network to `path` (see [`policy_model`]).
pub fn write_policy(net: &Net, path: &Path, metadata: &[(&str, &str)]) -> Result<(), Error> {
    write_bytes(path, &export_policy(net, metadata)?)
}

/// Writes `model` to `path`.
pub fn write_model(model: &ModelProto, path: &Path) -> Result<(), Error> {
    write_bytes(path, &model.encode_to_vec())
}

fn write_bytes(path: &Path, bytes: &[u8]) -> Result<(), Error> {
    std::fs::write(path, bytes).map_err(|reason| Error::Io {
        path: path.to_owned(),
        reason,
    })
}

/// Any network of [`argus_nn`]'s shape (any `out`) as an ONNX model, input `obs`, output
/// `[batch, out]` named by `spec`.
pub fn net_model(net: &Net, spec: &NetExport) -> Result<ModelProto, Error> {
    for ((name, shape), t) in argus_nn::tensor_shapes(net.widths, net.out)
        .iter()
        .zip(net.tensors())
    {
        let want: usize = shape.iter().product();
        if t.len() != want {
            return Err(Error::Export(format!(
                "tensor {name} has {} values, shape {shape:?} needs {want}",
                t.len()
            )));
        }
    }
    let initializer = argus_nn::tensor_shapes(net.widths, net.out)
        .iter()
        .zip(net.tensors())
        .map(|((name, shape), data)| float_tensor(name, shape, data))
        .collect();

    let k = KERNEL as i64;
    let mut node = vec![
        node(
            "conv",
            "Conv",
            &[INPUT_NAME, "conv.weight", "conv.bias"],
            "conv_out",
            vec![
                ints("dilations", &[1, 1]),
                int("group", 1),
                ints("kernel_shape", &[k, k]),
                ints("pads", &[0, 0, 0, 0]),
                ints("strides", &[1, 1]),
            ],
        ),
        node("relu0", "Relu", &["conv_out"], "conv_relu", vec![]),
        node(
            "flatten",
            "Flatten",
            &["conv_relu"],
            "flat",
            vec![int("axis", 1)],
        ),
        gemm("fc1", "flat", "h1"),
        node("relu1", "Relu", &["h1"], "h1_relu", vec![]),
        gemm("fc2", "h1_relu", "h2"),
        node("relu2", "Relu", &["h2"], "h2_relu", vec![]),
    ];
    if spec.softmax {
        node.push(gemm("fc3", "h2_relu", "logits"));
        node.push(self::node(
            "softmax",
            "Softmax",
            &["logits"],
            &spec.output,
            vec![int("axis", 1)],
        ));
    } else {
        node.push(gemm("fc3", "h2_relu", &spec.output));
    }

    let side = IN_SIDE as i64;
    let graph = GraphProto {
        node,
        name: Some("argus_policy".to_owned()),
        initializer,
        doc_string: Some(
            "CMUOMMT network: Conv 2x2 + ReLU, Linear 1600-200-200-out with ReLUs".to_owned(),
        ),
        input: vec![value_info(
            INPUT_NAME,
            &[
                Dim::Param(BATCH_DIM),
                Dim::Value(IN_CHANNELS as i64),
                Dim::Value(side),
                Dim::Value(side),
            ],
        )],
        output: vec![value_info(
            &spec.output,
            &[Dim::Param(BATCH_DIM), Dim::Value(net.out as i64)],
        )],
        value_info: Vec::new(),
    };
    Ok(ModelProto {
        ir_version: Some(IR_VERSION),
        opset_import: vec![OperatorSetIdProto {
            domain: Some(String::new()),
            version: Some(OPSET),
        }],
        producer_name: Some("argus".to_owned()),
        producer_version: Some(env!("CARGO_PKG_VERSION").to_owned()),
        domain: None,
        model_version: Some(1),
        doc_string: Some("Argus CMUOMMT policy network (spec section 5)".to_owned()),
        graph: Some(graph),
        metadata_props: spec
            .metadata
            .iter()
            .map(|(k, v)| StringStringEntryProto {
                key: Some(k.clone()),
                value: Some(v.clone()),
            })
            .collect(),
    })
}

fn float_tensor(name: &str, shape: &[usize], data: &[f32]) -> TensorProto {
    TensorProto {
        dims: shape.iter().map(|&d| d as i64).collect(),
        data_type: Some(data_type::FLOAT),
        name: Some(name.to_owned()),
        raw_data: Some(data.iter().flat_map(|v| v.to_le_bytes()).collect()),
        ..Default::default()
    }
}

fn node(
    name: &str,
    op: &str,
    inputs: &[&str],
    output: &str,
    attribute: Vec<AttributeProto>,
) -> NodeProto {
    NodeProto {
        input: inputs.iter().map(|s| s.to_string()).collect(),
        output: vec![output.to_owned()],
        name: Some(name.to_owned()),
        op_type: Some(op.to_owned()),
        domain: None,
        attribute,
        doc_string: None,
    }
}

/// `Y = X W^T + b` for the layer `layer` (initializers `layer.weight`, `layer.bias`).
fn gemm(layer: &str, input: &str, output: &str) -> NodeProto {
    let (w, b) = (format!("{layer}.weight"), format!("{layer}.bias"));
    node(
        layer,
        "Gemm",
        &[input, &w, &b],
        output,
        vec![
            float("alpha", 1.0),
            float("beta", 1.0),
            int("transA", 0),
            int("transB", 1),
        ],
    )
}

fn int(name: &str, i: i64) -> AttributeProto {
    AttributeProto {
        name: Some(name.to_owned()),
        r#type: Some(AttributeType::Int as i32),
        i: Some(i),
        ..Default::default()
    }
}

fn float(name: &str, f: f32) -> AttributeProto {
    AttributeProto {
        name: Some(name.to_owned()),
        r#type: Some(AttributeType::Float as i32),
        f: Some(f),
        ..Default::default()
    }
}

fn ints(name: &str, v: &[i64]) -> AttributeProto {
    AttributeProto {
        name: Some(name.to_owned()),
        r#type: Some(AttributeType::Ints as i32),
        ints: v.to_vec(),
        ..Default::default()
    }
}

enum Dim<'a> {
    Value(i64),
    Param(&'a str),
}

fn value_info(name: &str, dims: &[Dim<'_>]) -> ValueInfoProto {
    use tensor_shape_proto::dimension::Value;
    let dim = dims
        .iter()
        .map(|d| tensor_shape_proto::Dimension {
            value: Some(match d {
                Dim::Value(v) => Value::DimValue(*v),
                Dim::Param(p) => Value::DimParam((*p).to_owned()),
            }),
            denotation: None,
        })
        .collect();
    ValueInfoProto {
        name: Some(name.to_owned()),
        r#type: Some(TypeProto {
            value: Some(type_proto::Value::TensorType(type_proto::Tensor {
                elem_type: Some(data_type::FLOAT),
                shape: Some(TensorShapeProto { dim }),
            })),
            denotation: None,
        }),
        doc_string: None,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;

    #[test]
    fn round_trips_through_prost() {
        let net = Net::init(
            argus_nn::Widths::PAPER,
            9,
            &mut rand_chacha::ChaCha8Rng::seed_from_u64(1),
        );
        let bytes = export_policy(&net, &[("k", "v")]).unwrap();
        let back = ModelProto::decode(bytes.as_slice()).unwrap();
        assert_eq!(back, policy_model(&net, &[("k", "v")]).unwrap());
        let g = back.graph.unwrap();
        assert_eq!(g.initializer.len(), 8);
        assert_eq!(
            g.initializer[2].raw_data.as_ref().unwrap().len(),
            net.fc1_w.len() * 4
        );
        assert_eq!(back.metadata_props[0].key.as_deref(), Some("k"));
    }

    #[test]
    fn policy_export_needs_nine_outputs() {
        let net = Net::zeros(argus_nn::Widths::PAPER, 1);
        let e = export_policy(&net, &[]).unwrap_err().to_string();
        assert!(e.contains("9 outputs") && e.contains("has 1"), "{e}");
    }
}
