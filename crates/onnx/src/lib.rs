//! The CMUOMMT policy network as ONNX (docs/model.md §5): an exporter for [`argus_nn::Net`]
//! over a hand-written `prost` subset of `onnx.proto` (and its reader, for fine-tuning), and
//! an ONNX Runtime policy (through `ort`, loading `libonnxruntime` at run time) for the
//! simulator.
//!
//! The library comes from the PyPI wheel `onnxruntime==1.31.*` that `scripts/setup.sh`
//! installs into `<repo>/.venv`; see [`runtime::resolve_library`].

pub mod export;
pub mod import;
pub mod policy;
pub mod proto;
pub mod runtime;

pub use export::{export_policy, net_model, policy_model, write_model, write_policy, NetExport};
pub use import::{policy_from_model, read_policy, read_policy_and_reach};
pub use policy::{check_config, OnnxPolicy, OnnxPolicyFactory};
pub use runtime::{
    init_runtime, parse_view_reach, resolve_library, resolve_library_in, OnnxModel,
    UNIFORM_VIEW_REACH, VIEW_REACH_KEY,
};

use std::path::PathBuf;

/// Everything that can go wrong exporting or running a model.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    /// No ONNX Runtime library where one was looked for.
    #[error(
        "ONNX Runtime library not found; looked for: {looked}. Run scripts/setup.sh (it \
         installs onnxruntime==1.31.* into <repo>/.venv) or set ARGUS_ORT_LIB to \
         libonnxruntime.so.1.31.*"
    )]
    LibraryNotFound {
        /// What was tried, in order.
        looked: String,
    },
    /// The library exists but does not load (or is too old).
    #[error("cannot load ONNX Runtime from {}: {reason}", path.display())]
    Load {
        /// The library file.
        path: PathBuf,
        /// Why (in the message, not a separate `source()`, so that a printed chain says it once).
        reason: ort::LoadDynamicError,
    },
    /// A second library was requested after one was loaded.
    #[error(
        "ONNX Runtime is already loaded from {}; cannot load {} too",
        loaded.display(),
        requested.display()
    )]
    AlreadyLoaded {
        /// The library in use.
        loaded: PathBuf,
        /// The one asked for.
        requested: PathBuf,
    },
    /// A model whose inputs or outputs are not the policy's.
    #[error("{}: not a policy model: {message}", path.display())]
    Signature {
        /// The model file.
        path: PathBuf,
        /// Expected versus found.
        message: String,
    },
    /// Inputs of the wrong size, or an output of the wrong shape.
    #[error("{0}")]
    Input(String),
    /// A mission configuration the network cannot serve.
    #[error("{0}")]
    Config(String),
    /// A network that cannot be exported as asked.
    #[error("cannot export: {0}")]
    Export(String),
    /// Reading or writing a file.
    #[error("{}: {reason}", path.display())]
    Io {
        /// The file.
        path: PathBuf,
        /// Why (in the message, not a separate `source()`).
        reason: std::io::Error,
    },
    /// An ONNX Runtime call failed.
    #[error("{context}: {reason}")]
    Ort {
        /// What was being done.
        context: String,
        /// ONNX Runtime's error (in the message, not a separate `source()`).
        reason: ort::Error,
    },
}

impl Error {
    fn ort(context: impl Into<String>, reason: ort::Error) -> Self {
        Error::Ort {
            context: context.into(),
            reason,
        }
    }
}
