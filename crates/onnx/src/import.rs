//! Reads a policy network back from an ONNX model written by [`crate::export`], for
//! fine-tuning a shipped policy (`argus train --init models/policy.onnx`).
//!
//! Only Argus's own graph is accepted: the file's nodes, inputs and outputs must be exactly
//! those the exporter writes for the weights it holds, so that the weights mean what they mean
//! in [`argus_nn::Net`]. Anything else is refused with what differs.

use crate::export::{net_model, NetExport};
use crate::proto::{data_type, ModelProto, TensorProto};
use crate::Error;
use argus_nn::{tensor_shapes, Net, Widths, ACTIONS};
use prost::Message;
use std::path::Path;

/// The policy network held by the ONNX model at `path` (see [`policy_from_model`]).
pub fn read_policy(path: &Path) -> Result<Net, Error> {
    read_policy_and_reach(path).map(|(net, _)| net)
}

/// [`read_policy`], with how far the observation crops of the policy's training reached
/// (its [`crate::VIEW_REACH_KEY`] metadata).
pub fn read_policy_and_reach(path: &Path) -> Result<(Net, u32), Error> {
    let bytes = std::fs::read(path).map_err(|reason| Error::Io {
        path: path.to_owned(),
        reason,
    })?;
    let bad = |message: String| Error::Signature {
        path: path.to_owned(),
        message,
    };
    let model =
        ModelProto::decode(bytes.as_slice()).map_err(|e| bad(format!("not an ONNX model: {e}")))?;
    let reach = model
        .metadata_props
        .iter()
        .find(|e| e.key.as_deref() == Some(crate::VIEW_REACH_KEY))
        .and_then(|e| e.value.as_deref());
    let reach = crate::parse_view_reach(reach).map_err(bad)?;
    Ok((policy_from_model(&model).map_err(bad)?, reach))
}

/// The policy network whose weights `model` holds, if its graph is the one
/// [`crate::policy_model`] writes; otherwise what differs.
pub fn policy_from_model(model: &ModelProto) -> Result<Net, String> {
    let graph = model.graph.as_ref().ok_or("the model has no graph")?;
    let widths = widths_of(graph)?;
    let mut net = Net::zeros(widths, ACTIONS);
    let shapes = tensor_shapes(widths, ACTIONS);
    for ((name, shape), dst) in shapes.iter().zip(net.tensors_mut()) {
        let t = initializer(graph, name)?;
        let dims: Vec<i64> = shape.iter().map(|&d| d as i64).collect();
        if t.data_type != Some(data_type::FLOAT) || t.dims != dims {
            return Err(format!(
                "initializer `{name}`: expected float {dims:?}, found data type {:?} {:?}",
                t.data_type, t.dims
            ));
        }
        let want = dst.len();
        let bad_count = |found: String| {
            Err(format!(
                "initializer `{name}`: expected {want} values, found {found}"
            ))
        };
        let values: Vec<f32> = match &t.raw_data {
            Some(_) if !t.float_data.is_empty() => {
                return Err(format!(
                    "initializer `{name}`: holds both raw_data and float_data"
                ))
            }
            Some(raw) if raw.len() != want * 4 => {
                return bad_count(format!("{} bytes of raw_data", raw.len()))
            }
            Some(raw) => raw
                .chunks_exact(4)
                .map(|b| f32::from_le_bytes(b.try_into().expect("4 bytes")))
                .collect(),
            None if t.float_data.len() != want => return bad_count(t.float_data.len().to_string()),
            None => t.float_data.clone(),
        };
        if let Some(i) = values.iter().position(|v| !v.is_finite()) {
            return Err(format!("initializer `{name}`: value {i} is not finite"));
        }
        dst.copy_from_slice(&values);
    }
    if graph.initializer.len() != shapes.len() {
        return Err(format!(
            "expected {} initializers, found {}",
            shapes.len(),
            graph.initializer.len()
        ));
    }
    let expected = net_model(&net, &NetExport::policy()).map_err(|e| e.to_string())?;
    let want = expected.graph.expect("the exporter writes a graph");
    if graph.node.len() != want.node.len() {
        return Err(format!(
            "expected Argus's policy graph of {} nodes, found {}",
            want.node.len(),
            graph.node.len()
        ));
    }
    for (i, (found, want)) in graph.node.iter().zip(&want.node).enumerate() {
        // Node names and doc strings are labels; what a node computes is in the rest.
        let same = found.op_type == want.op_type
            && found.input == want.input
            && found.output == want.output
            && found.domain.as_deref().unwrap_or("") == want.domain.as_deref().unwrap_or("")
            && found.attribute == want.attribute;
        if !same {
            return Err(format!(
                "node {i}: expected {:?} {:?} -> {:?}, found {:?} {:?} -> {:?} (or other attributes)",
                want.op_type.as_deref().unwrap_or(""),
                want.input,
                want.output,
                found.op_type.as_deref().unwrap_or(""),
                found.input,
                found.output
            ));
        }
    }
    if graph.input != want.input || graph.output != want.output {
        return Err(
            "the graph's inputs or outputs are not obs [batch, 4, 21, 21] -> probs [batch, 9]"
                .into(),
        );
    }
    Ok(net)
}

/// The widths of the net `graph` holds, read from its conv and first hidden layer's biases
/// (every other shape is then checked against them).
fn widths_of(graph: &crate::proto::GraphProto) -> Result<Widths, String> {
    let len = |name: &str| -> Result<usize, String> {
        match initializer(graph, name)?.dims.as_slice() {
            [n] if *n > 0 => usize::try_from(*n).map_err(|e| e.to_string()),
            dims => Err(format!(
                "initializer `{name}`: expected one positive dimension, found {dims:?}"
            )),
        }
    };
    Widths::new(len("conv.bias")?, len("fc1.bias")?)
}

/// The one initializer of `graph` named `name`; an error when there is none or more.
fn initializer<'a>(
    graph: &'a crate::proto::GraphProto,
    name: &str,
) -> Result<&'a TensorProto, String> {
    let found: Vec<&TensorProto> = graph
        .initializer
        .iter()
        .filter(|t| t.name.as_deref() == Some(name))
        .collect();
    match found.as_slice() {
        [t] => Ok(t),
        _ => Err(format!(
            "initializer `{name}`: expected one, found {}",
            found.len()
        )),
    }
}
