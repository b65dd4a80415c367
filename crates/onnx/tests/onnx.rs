//! Export -> ONNX Runtime round trips, the ONNX checker, and the clear errors.
//!
//! Needs `<repo>/.venv` from `scripts/setup.sh` (onnxruntime and onnx from PyPI).

use argus_core::{ActionSelection, MissionConfig, PolicyFactory};
use argus_nn::{Net, Widths, Workspace, ACTIONS, IN_LEN};
use argus_onnx::export::NetExport;
use argus_onnx::{
    export_policy, init_runtime, net_model, resolve_library_in, write_model, write_policy, Error,
    OnnxModel, OnnxPolicyFactory,
};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::path::{Path, PathBuf};
use std::sync::Arc;

fn tmp(name: &str) -> PathBuf {
    let dir = PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join("argus_onnx");
    std::fs::create_dir_all(&dir).unwrap();
    dir.join(name)
}

fn repo() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .ancestors()
        .nth(2)
        .unwrap()
        .into()
}

fn random_policy(seed: u64) -> Net {
    Net::init(Widths::PAPER, 9, &mut ChaCha8Rng::seed_from_u64(seed))
}

/// Observations like o_t: mostly zeros and ones, some fractions.
fn random_obs(batch: usize, rng: &mut ChaCha8Rng) -> Vec<f32> {
    (0..batch * IN_LEN)
        .map(|_| match rng.random_range(0..4) {
            0 => 0.0,
            1 => 1.0,
            _ => rng.random_range(-1.0..1.0),
        })
        .collect()
}

fn reference(net: &Net, obs: &[f32], batch: usize) -> Vec<f32> {
    let mut ws = Workspace::default();
    net.forward(obs, batch, &mut ws);
    let mut probs = vec![0.0; batch * ACTIONS];
    argus_nn::softmax(ws.output(), ACTIONS, &mut probs);
    probs
}

/// At the paper's widths and at others (a conv width that fills no whole group of the Rust
/// kernel).
#[test]
fn runtime_matches_the_rust_forward_pass() {
    let other = Widths::new(6, 37).unwrap();
    for (i, net) in [
        random_policy(1),
        Net::init(other, ACTIONS, &mut ChaCha8Rng::seed_from_u64(5)),
    ]
    .iter()
    .enumerate()
    {
        runtime_matches_the_rust_forward_pass_for(net, &format!("policy_random{i}.onnx"));
    }
}

fn runtime_matches_the_rust_forward_pass_for(net: &Net, file: &str) {
    let path = tmp(file);
    write_policy(net, &path, &[("argus.kind", "policy"), ("seed", "1")]).unwrap();
    let model = OnnxModel::load(&path).unwrap();
    assert_eq!(model.metadata("seed").unwrap().as_deref(), Some("1"));
    let mut rng = ChaCha8Rng::seed_from_u64(2);
    for batch in [1, 17] {
        for _ in 0..3 {
            let obs = random_obs(batch, &mut rng);
            let got = model.probs(&obs, batch).unwrap();
            let want = reference(net, &obs, batch);
            assert_eq!(got.len(), batch * ACTIONS);
            let max = got
                .iter()
                .zip(&want)
                .map(|(a, b)| (a - b).abs())
                .fold(0.0f32, f32::max);
            assert!(
                max <= 1e-5,
                "{}, batch {batch}: max |diff| = {max}",
                net.widths
            );
        }
    }
    let e = model.probs(&[0.0; 10], 1).unwrap_err().to_string();
    assert!(e.contains("1764"), "{e}");
}

#[test]
fn shared_model_serves_several_threads() {
    let net = random_policy(3);
    let path = tmp("policy_threads.onnx");
    write_policy(&net, &path, &[]).unwrap();
    let model = Arc::new(OnnxModel::load(&path).unwrap());
    std::thread::scope(|s| {
        for t in 0..4 {
            let (model, net) = (model.clone(), &net);
            s.spawn(move || {
                let mut rng = ChaCha8Rng::seed_from_u64(10 + t);
                for _ in 0..20 {
                    let obs = random_obs(1, &mut rng);
                    let got = model.probs(&obs, 1).unwrap();
                    let want = reference(net, &obs, 1);
                    for (a, b) in got.iter().zip(&want) {
                        assert!((a - b).abs() <= 1e-5);
                    }
                }
            });
        }
    });
}

#[test]
fn wrong_output_width_is_a_clear_error() {
    let net = Net::init(Widths::PAPER, 1, &mut ChaCha8Rng::seed_from_u64(4));
    let path = tmp("policy_out1.onnx");
    write_model(&net_model(&net, &NetExport::policy()).unwrap(), &path).unwrap();
    let e = OnnxModel::load(&path).unwrap_err();
    assert!(matches!(e, Error::Signature { .. }), "{e:?}");
    let msg = e.to_string();
    assert!(
        msg.contains("expected one `probs` f32 [?, 9]") && msg.contains("found `probs` f32 [?, 1]"),
        "{msg}"
    );

    // A value-style export (output `value`) is not a policy either.
    let spec = NetExport {
        output: "value".into(),
        softmax: false,
        metadata: vec![],
    };
    let path = tmp("value_out1.onnx");
    write_model(&net_model(&net, &spec).unwrap(), &path).unwrap();
    let msg = OnnxModel::load(&path).unwrap_err().to_string();
    assert!(msg.contains("found `value` f32 [?, 1]"), "{msg}");
}

#[test]
fn a_model_whose_outputs_are_not_distributions_is_refused_when_loaded() {
    let mut net = random_policy(8);
    for t in net.tensors_mut() {
        t.fill(f32::NAN);
    }
    let path = tmp("policy_nan.onnx");
    write_policy(&net, &path, &[]).unwrap();
    let e = OnnxModel::load(&path).unwrap_err();
    assert!(matches!(e, Error::Signature { .. }), "{e:?}");
    assert!(e.to_string().contains("not a distribution"), "{e}");
}

#[test]
fn exported_model_passes_the_onnx_checker() {
    let python = repo().join(".venv/bin/python");
    assert!(
        python.is_file(),
        "{} is missing: run scripts/setup.sh (it creates .venv with onnx and onnxruntime)",
        python.display()
    );
    let path = tmp("policy_checked.onnx");
    write_policy(&random_policy(5), &path, &[("argus.kind", "policy")]).unwrap();
    let out = std::process::Command::new(&python)
        .arg("-c")
        .arg(
            "import sys, onnx; m = onnx.load(sys.argv[1]); \
             onnx.checker.check_model(m, full_check=True); \
             assert m.graph.input[0].type.tensor_type.shape.dim[0].dim_param == 'batch'; \
             assert m.opset_import[0].version == 17 and m.ir_version == 8; \
             assert {p.key: p.value for p in m.metadata_props} == {'argus.kind': 'policy'}; \
             print('ok')",
        )
        .arg(&path)
        .output()
        .expect("run .venv/bin/python");
    assert!(
        out.status.success() && String::from_utf8_lossy(&out.stdout).trim() == "ok",
        "onnx.checker failed: {}{}",
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
}

#[test]
fn missing_library_is_a_clear_error() {
    let no_env = |_: &str| None;
    let empty = tmp("no_venv_here");
    std::fs::create_dir_all(&empty).unwrap();

    let e = resolve_library_in(None, &no_env, std::slice::from_ref(&empty))
        .unwrap_err()
        .to_string();
    for part in [
        "ONNX Runtime library not found",
        "$ARGUS_ORT_LIB (unset)",
        "$ORT_DYLIB_PATH (unset)",
        "no_venv_here/.venv/lib/python3*/site-packages/onnxruntime/capi/libonnxruntime.so.1*",
        "scripts/setup.sh",
    ] {
        assert!(e.contains(part), "missing {part:?} in: {e}");
    }

    let missing = Path::new("/nonexistent/libonnxruntime.so.1.31.1");
    let e = resolve_library_in(Some(missing), &no_env, &[repo()])
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("/nonexistent/libonnxruntime.so.1.31.1 (explicit path): no such file"),
        "{e}"
    );

    let env = |k: &str| (k == "ARGUS_ORT_LIB").then(|| "/nonexistent/lib.so".into());
    let e = resolve_library_in(None, &env, &[repo()])
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("/nonexistent/lib.so (from $ARGUS_ORT_LIB)"),
        "{e}"
    );

    // The repository's .venv is found, and it is the wheel's versioned library.
    let found = resolve_library_in(None, &no_env, &[empty, repo()]).unwrap();
    let name = found.file_name().unwrap().to_str().unwrap();
    assert!(name.starts_with("libonnxruntime.so.1."), "{found:?}");
}

#[test]
fn second_init_with_another_library_is_refused() {
    init_runtime(None).unwrap();
    init_runtime(None).unwrap();
    let e = init_runtime(Some(Path::new("/nonexistent/libonnxruntime.so.1.31.1"))).unwrap_err();
    assert!(matches!(e, Error::AlreadyLoaded { .. }), "{e:?}");
}

#[test]
fn factory_requires_crop_21_and_plays() {
    let path = tmp("policy_factory.onnx");
    std::fs::write(&path, export_policy(&random_policy(6), &[]).unwrap()).unwrap();
    let model = Arc::new(OnnxModel::load(&path).unwrap());
    let bad = MissionConfig {
        crop: 11,
        ..MissionConfig::default()
    };
    let e = OnnxPolicyFactory::for_config(model.clone(), ActionSelection::Sample, &bad)
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("crop") && e.contains("21") && e.contains("11"),
        "{e}"
    );

    let config = MissionConfig {
        steps: 15,
        ..MissionConfig::default()
    };
    for selection in [ActionSelection::Sample, ActionSelection::Greedy] {
        let factory = OnnxPolicyFactory::for_config(model.clone(), selection, &config).unwrap();
        let runs = argus_core::evaluate(&config, &factory as &dyn PolicyFactory, 2).unwrap();
        assert_eq!(runs.len(), 2);
        // Same seeds, same choices.
        let again = argus_core::evaluate(&config, &factory as &dyn PolicyFactory, 2).unwrap();
        assert_eq!(format!("{runs:?}"), format!("{again:?}"));
    }
}

#[test]
fn a_policy_runs_only_on_crops_that_reach_as_far_as_its_training_did() {
    let net = random_policy(5);
    let uniform = tmp("policy_uniform.onnx");
    write_policy(&net, &uniform, &[]).unwrap();
    let wide = tmp("policy_reach20.onnx");
    write_policy(&net, &wide, &[(argus_onnx::VIEW_REACH_KEY, "20")]).unwrap();
    let reach20 = MissionConfig {
        view_reach: 20,
        ..MissionConfig::default()
    };
    // A model without the key was trained on the paper's crop.
    let model = Arc::new(OnnxModel::load(&uniform).unwrap());
    assert_eq!(model.view_reach(), 10);
    argus_onnx::check_config(&model, &MissionConfig::default()).unwrap();
    let e = argus_onnx::check_config(&model, &reach20)
        .unwrap_err()
        .to_string();
    assert!(e.contains("view_reach") && e.contains("10"), "{e}");
    let model = Arc::new(OnnxModel::load(&wide).unwrap());
    assert_eq!(model.view_reach(), 20);
    argus_onnx::check_config(&model, &reach20).unwrap();
    let e =
        OnnxPolicyFactory::for_config(model, ActionSelection::Greedy, &MissionConfig::default())
            .unwrap_err()
            .to_string();
    assert!(
        e.contains("view_reach must be 20") || e.contains("`view_reach` must be 20"),
        "{e}"
    );
    assert_eq!(
        argus_onnx::read_policy_and_reach(&wide).unwrap(),
        (net.clone(), 20)
    );
    // A value that is not a reach is refused when the model is loaded, naming the key.
    for bad in ["9", "wide", "100000"] {
        let path = tmp("policy_bad_reach.onnx");
        write_policy(&net, &path, &[(argus_onnx::VIEW_REACH_KEY, bad)]).unwrap();
        let e = OnnxModel::load(&path).unwrap_err().to_string();
        assert!(e.contains(argus_onnx::VIEW_REACH_KEY), "{bad}: {e}");
        let e = argus_onnx::read_policy_and_reach(&path)
            .unwrap_err()
            .to_string();
        assert!(e.contains(argus_onnx::VIEW_REACH_KEY), "{bad}: {e}");
    }
}

/// `e` as a node or `argus` prints it: its message, then each source's.
fn printed_chain(e: Error) -> String {
    format!("{:#}", anyhow::Error::new(e))
}

#[test]
fn a_model_that_does_not_load_names_its_cause_once() {
    let missing = tmp("no_such_policy.onnx");
    let _ = std::fs::remove_file(&missing);
    let chain = printed_chain(OnnxModel::load(&missing).unwrap_err());
    assert_eq!(chain.matches("no such file").count(), 1, "{chain}");
    assert!(chain.starts_with(&missing.display().to_string()), "{chain}");

    let garbage = tmp("garbage_policy.onnx");
    std::fs::write(&garbage, b"not a model").unwrap();
    let e = OnnxModel::load(&garbage).unwrap_err();
    let Error::Ort { reason, .. } = &e else {
        panic!("not an ONNX Runtime error: {e:?}")
    };
    let cause = reason.to_string();
    let chain = printed_chain(e);
    assert_eq!(chain.matches(&cause).count(), 1, "{chain}");
}
