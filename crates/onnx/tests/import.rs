//! Reading a policy back from its ONNX file (`argus train --init POLICY.onnx`): the weights
//! round-trip exactly, and any other graph is refused with what differs. No ONNX Runtime
//! needed.

use argus_nn::{Net, Widths, ACTIONS};
use argus_onnx::proto::ModelProto;
use argus_onnx::{policy_from_model, policy_model, read_policy, write_policy, Error};
use prost::Message;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use std::path::{Path, PathBuf};

fn tmp(name: &str) -> PathBuf {
    let dir = PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join("argus_onnx_import");
    std::fs::create_dir_all(&dir).unwrap();
    dir.join(name)
}

fn random_policy(seed: u64) -> Net {
    Net::init(Widths::PAPER, ACTIONS, &mut ChaCha8Rng::seed_from_u64(seed))
}

fn same_weights(a: &Net, b: &Net) -> bool {
    a.out == b.out
        && a.widths == b.widths
        && a.tensors().iter().zip(b.tensors()).all(|(x, y)| {
            x.iter()
                .map(|v| v.to_bits())
                .eq(y.iter().map(|v| v.to_bits()))
        })
}

fn refused(model: &ModelProto) -> String {
    policy_from_model(model).expect_err("must be refused")
}

#[test]
fn an_exported_policy_reads_back_bit_for_bit() {
    let net = random_policy(1);
    let path = tmp("policy.onnx");
    write_policy(&net, &path, &[("argus.note", "round trip")]).unwrap();
    let back = read_policy(&path).unwrap();
    assert!(same_weights(&net, &back));
    assert!(
        !same_weights(&random_policy(2), &back),
        "the check can fail"
    );
}

#[test]
fn a_policy_of_other_widths_reads_back_with_them() {
    let widths = Widths::new(7, 64).unwrap();
    let net = Net::init(widths, ACTIONS, &mut ChaCha8Rng::seed_from_u64(5));
    let path = tmp("policy_wide.onnx");
    write_policy(&net, &path, &[]).unwrap();
    let back = read_policy(&path).unwrap();
    assert_eq!(back.widths, widths);
    assert!(same_weights(&net, &back));
}

#[test]
fn the_shipped_policy_reads_back_and_exports_to_the_same_weights() {
    let shipped = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../models/policy.onnx");
    let net = read_policy(&shipped).unwrap();
    let file = ModelProto::decode(std::fs::read(&shipped).unwrap().as_slice()).unwrap();
    // Exporting what was read writes the shipped graph again, initializers bit for bit.
    assert_eq!(policy_model(&net, &[]).unwrap().graph, file.graph);
}

#[test]
fn weights_stored_as_float_data_read_as_well() {
    let net = random_policy(3);
    let mut model = policy_model(&net, &[]).unwrap();
    for t in &mut model.graph.as_mut().unwrap().initializer {
        let raw = t.raw_data.take().unwrap();
        t.float_data = raw
            .chunks_exact(4)
            .map(|b| f32::from_le_bytes(b.try_into().unwrap()))
            .collect();
    }
    assert!(same_weights(&net, &policy_from_model(&model).unwrap()));
}

#[test]
fn another_graph_or_other_weights_are_refused_naming_what_differs() {
    let model = policy_model(&random_policy(4), &[]).unwrap();
    let edit = |f: &dyn Fn(&mut ModelProto)| {
        let mut m = model.clone();
        f(&mut m);
        refused(&m)
    };

    let msg = edit(&|m| {
        let g = m.graph.as_mut().unwrap();
        g.node[1].op_type = Some("Sigmoid".into());
    });
    assert!(msg.contains("node 1") && msg.contains("Sigmoid"), "{msg}");

    let msg = edit(&|m| {
        m.graph.as_mut().unwrap().node.pop();
    });
    assert!(msg.contains("nodes"), "{msg}");

    let msg = edit(&|m| {
        let g = m.graph.as_mut().unwrap();
        let a = g.node[0]
            .attribute
            .iter_mut()
            .find(|a| a.name.as_deref() == Some("strides"));
        a.unwrap().ints = vec![2, 2];
    });
    assert!(msg.contains("node 0"), "{msg}");

    let msg = edit(&|m| {
        m.graph
            .as_mut()
            .unwrap()
            .initializer
            .retain(|t| t.name.as_deref() != Some("fc2.bias"));
    });
    assert!(
        msg.contains("`fc2.bias`") && msg.contains("found 0"),
        "{msg}"
    );

    let msg = edit(&|m| {
        let t = &mut m.graph.as_mut().unwrap().initializer[2];
        t.dims.reverse();
    });
    assert!(msg.contains("expected float"), "{msg}");

    let msg = edit(&|m| {
        let t = &mut m.graph.as_mut().unwrap().initializer[3];
        t.raw_data.as_mut().unwrap().truncate(8);
    });
    assert!(msg.contains("values"), "{msg}");

    let msg = edit(&|m| {
        let t = &mut m.graph.as_mut().unwrap().initializer[0];
        t.raw_data.as_mut().unwrap()[..4].copy_from_slice(&f32::NAN.to_le_bytes());
    });
    assert!(msg.contains("not finite"), "{msg}");

    let msg = edit(&|m| {
        let g = m.graph.as_mut().unwrap();
        let extra = g.initializer[0].clone();
        g.initializer.push(extra);
    });
    assert!(msg.contains("expected one"), "{msg}");

    // Widths out of range, or biases that are not vectors, name the field.
    let msg = edit(&|m| {
        let t = &mut m.graph.as_mut().unwrap().initializer[1];
        t.dims = vec![65];
    });
    assert!(
        msg.contains("conv_channels = 65") && msg.contains("1..=64"),
        "{msg}"
    );
    let msg = edit(&|m| {
        let t = &mut m.graph.as_mut().unwrap().initializer[3];
        t.dims = vec![10, 20];
    });
    assert!(
        msg.contains("`fc1.bias`") && msg.contains("one positive dimension"),
        "{msg}"
    );
    // A hidden bias that disagrees with its weights.
    let msg = edit(&|m| {
        let t = &mut m.graph.as_mut().unwrap().initializer[3];
        t.dims = vec![199];
    });
    assert!(
        msg.contains("`fc1.weight`") && msg.contains("expected float [199, 1600]"),
        "{msg}"
    );

    let msg = edit(&|m| m.graph = None);
    assert!(msg.contains("no graph"), "{msg}");
}

#[test]
fn a_file_that_is_not_an_onnx_policy_is_a_clear_error() {
    let path = tmp("garbage.onnx");
    std::fs::write(&path, b"\xff\xff\xff not protobuf").unwrap();
    let e = read_policy(&path).unwrap_err();
    assert!(matches!(e, Error::Signature { .. }), "{e:?}");
    assert!(e.to_string().contains("garbage.onnx"), "{e}");

    let missing = tmp("absent.onnx");
    assert!(matches!(read_policy(&missing), Err(Error::Io { .. })));
}
