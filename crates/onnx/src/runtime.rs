//! ONNX Runtime through `ort` (dynamic loading): finding and loading the library once per
//! process, and running a policy model.

use crate::export::{INPUT_NAME, OUTPUT_NAME};
use crate::Error;
use argus_nn::{ACTIONS, IN_CHANNELS, IN_LEN, IN_SIDE};
use ort::environment::Environment;
use ort::session::Session;
use ort::value::{TensorElementType, TensorRef, ValueType};
use std::ffi::OsString;
use std::fmt;
use std::path::{Path, PathBuf};
use std::sync::{Mutex, OnceLock};

/// Environment variable naming the ONNX Runtime library (checked first).
pub const LIB_ENV: &str = "ARGUS_ORT_LIB";
/// `ort`'s own environment variable for the library (checked second).
pub const ORT_LIB_ENV: &str = "ORT_DYLIB_PATH";
/// Where the library is searched for under each search root (the PyPI wheel's layout).
pub const VENV_PATTERN: &str =
    ".venv/lib/python3*/site-packages/onnxruntime/capi/libonnxruntime.so.1*";

struct Runtime {
    library: PathBuf,
    environment: Environment,
}

static RUNTIME: OnceLock<Runtime> = OnceLock::new();
static INIT: Mutex<()> = Mutex::new(());

/// Loads ONNX Runtime once per process: from `path`, else `$ARGUS_ORT_LIB`, else
/// `$ORT_DYLIB_PATH`, else the `.venv` that `scripts/setup.sh` creates (see
/// [`resolve_library`]). Later calls are no-ops, except that an explicit `path` other than the
/// library already loaded is an error.
pub fn init_runtime(path: Option<&Path>) -> Result<(), Error> {
    let _guard = INIT.lock().unwrap_or_else(|e| e.into_inner());
    if let Some(rt) = RUNTIME.get() {
        return match path {
            Some(p) if !same_file(p, &rt.library) => Err(Error::AlreadyLoaded {
                loaded: rt.library.clone(),
                requested: p.to_owned(),
            }),
            _ => Ok(()),
        };
    }
    let library = resolve_library(path)?;
    let builder = ort::init_from(&library).map_err(|reason| Error::Load {
        path: library.clone(),
        reason,
    })?;
    let environment = builder
        .with_name("argus")
        .build()
        .map_err(|e| Error::ort("cannot create the ONNX Runtime environment", e))?;
    let _ = RUNTIME.set(Runtime {
        library,
        environment,
    });
    Ok(())
}

/// The library [`init_runtime`] loaded, if it has run.
pub fn runtime_library() -> Option<&'static Path> {
    RUNTIME.get().map(|rt| rt.library.as_path())
}

fn same_file(a: &Path, b: &Path) -> bool {
    match (a.canonicalize(), b.canonicalize()) {
        (Ok(a), Ok(b)) => a == b,
        _ => a == b,
    }
}

/// Where [`resolve_library`] searches for [`VENV_PATTERN`]: the current directory and its
/// ancestors, then the workspace root this crate was built in.
pub fn default_search_roots() -> Vec<PathBuf> {
    let mut roots: Vec<PathBuf> = Vec::new();
    if let Ok(cwd) = std::env::current_dir() {
        roots.extend(cwd.ancestors().map(Path::to_path_buf));
    }
    if let Some(root) = Path::new(env!("CARGO_MANIFEST_DIR")).ancestors().nth(2) {
        roots.push(root.to_path_buf());
    }
    let mut seen = Vec::new();
    roots.retain(|r| {
        let fresh = !seen.contains(r);
        seen.push(r.clone());
        fresh
    });
    roots
}

/// The ONNX Runtime library to load, from the process environment and
/// [`default_search_roots`] (see [`resolve_library_in`]).
pub fn resolve_library(explicit: Option<&Path>) -> Result<PathBuf, Error> {
    resolve_library_in(explicit, &|k| std::env::var_os(k), &default_search_roots())
}

/// The ONNX Runtime library to load: `explicit`, else `env(ARGUS_ORT_LIB)`, else
/// `env(ORT_DYLIB_PATH)` (empty values count as unset), else the newest match of
/// [`VENV_PATTERN`] under the first of `roots` that has one. A path given explicitly or by a
/// variable must exist; nothing found is an error that lists what was looked for.
pub fn resolve_library_in(
    explicit: Option<&Path>,
    env: &dyn Fn(&str) -> Option<OsString>,
    roots: &[PathBuf],
) -> Result<PathBuf, Error> {
    let named = |p: PathBuf, what: String| {
        if p.is_file() {
            Ok(p)
        } else {
            Err(Error::LibraryNotFound {
                looked: format!("{} ({what}): no such file", p.display()),
            })
        }
    };
    if let Some(p) = explicit {
        return named(p.to_owned(), "explicit path".to_owned());
    }
    let mut looked = Vec::new();
    for var in [LIB_ENV, ORT_LIB_ENV] {
        match env(var).filter(|v| !v.is_empty()) {
            Some(v) => return named(PathBuf::from(v), format!("from ${var}")),
            None => looked.push(format!("${var} (unset)")),
        }
    }
    for root in roots {
        if let Some(found) = venv_library(root) {
            return Ok(found);
        }
        looked.push(root.join(VENV_PATTERN).display().to_string());
    }
    Err(Error::LibraryNotFound {
        looked: looked.join(", "),
    })
}

/// The newest `libonnxruntime.so.1*` of `root/.venv/lib/python3*/…/capi`.
fn venv_library(root: &Path) -> Option<PathBuf> {
    let lib = root.join(".venv").join("lib");
    let mut found: Vec<(Vec<u32>, PathBuf)> = Vec::new();
    for py in read_dir_names(&lib)
        .into_iter()
        .filter(|n| n.starts_with("python3"))
    {
        let capi = lib.join(py).join("site-packages/onnxruntime/capi");
        for name in read_dir_names(&capi) {
            if let Some(version) = name.strip_prefix("libonnxruntime.so.") {
                if version.starts_with('1') && capi.join(&name).is_file() {
                    let key = version.split('.').map(|p| p.parse().unwrap_or(0)).collect();
                    found.push((key, capi.join(&name)));
                }
            }
        }
    }
    found.into_iter().max().map(|(_, p)| p)
}

fn read_dir_names(dir: &Path) -> Vec<String> {
    std::fs::read_dir(dir)
        .map(|rd| {
            rd.filter_map(|e| e.ok()?.file_name().into_string().ok())
                .collect()
        })
        .unwrap_or_default()
}

/// A loaded policy model (`obs` `[?, 4, 21, 21]` -> `probs` `[?, 9]`), shareable between
/// threads: runs are serialised through one session.
pub struct OnnxModel {
    path: PathBuf,
    session: Mutex<Session>,
    view_reach: u32,
}

/// The `metadata_props` key of how many cells the observation crop of a policy's training
/// reached from the UAV (`MissionConfig::view_reach`); a model without it was trained on the
/// paper's crop, [`UNIFORM_VIEW_REACH`].
pub const VIEW_REACH_KEY: &str = "argus.view_reach";

/// The reach of the paper's 21 x 21 crop, one cell per pixel.
pub const UNIFORM_VIEW_REACH: u32 = (IN_SIDE / 2) as u32;

/// The crop reach a model's `metadata_props` value `value` of [`VIEW_REACH_KEY`] states.
pub fn parse_view_reach(value: Option<&str>) -> Result<u32, String> {
    let Some(v) = value else {
        return Ok(UNIFORM_VIEW_REACH);
    };
    match v.parse::<u32>() {
        Ok(r) if (UNIFORM_VIEW_REACH..=argus_core::MAX_VIEW_REACH).contains(&r) => Ok(r),
        _ => Err(format!(
            "metadata `{VIEW_REACH_KEY}` = {v:?}: must be a whole number in {UNIFORM_VIEW_REACH}..={}",
            argus_core::MAX_VIEW_REACH
        )),
    }
}

impl fmt::Debug for OnnxModel {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.debug_struct("OnnxModel")
            .field("path", &self.path)
            .finish_non_exhaustive()
    }
}

impl OnnxModel {
    /// Loads the model at `path` (initialising the runtime with [`init_runtime`]`(None)` if
    /// needed) with one intra-op and one inter-op thread and no spinning, and checks its input
    /// and output names, types and shapes, and that its outputs are distributions.
    pub fn load(path: impl AsRef<Path>) -> Result<Self, Error> {
        let path = path.as_ref();
        init_runtime(None)?;
        let env = &RUNTIME.get().expect("initialised above").environment;
        if !path.is_file() {
            return Err(Error::Io {
                path: path.to_owned(),
                reason: std::io::Error::new(std::io::ErrorKind::NotFound, "no such file"),
            });
        }
        let build = || -> ort::Result<Session> {
            Session::builder(env)?
                .with_intra_threads(1)?
                .with_inter_threads(1)?
                .with_parallel_execution(false)?
                .with_intra_op_spinning(false)?
                .with_inter_op_spinning(false)?
                .commit_from_file(path)
        };
        let session =
            build().map_err(|e| Error::ort(format!("cannot load {}", path.display()), e))?;
        check_signature(&session).map_err(|message| Error::Signature {
            path: path.to_owned(),
            message,
        })?;
        let mut model = Self {
            path: path.to_owned(),
            session: Mutex::new(session),
            view_reach: UNIFORM_VIEW_REACH,
        };
        model.view_reach =
            parse_view_reach(model.metadata(VIEW_REACH_KEY)?.as_deref()).map_err(|message| {
                Error::Signature {
                    path: path.to_owned(),
                    message,
                }
            })?;
        model.check_outputs()?;
        Ok(model)
    }

    /// How many cells from the UAV the observation crops of its training reached
    /// ([`VIEW_REACH_KEY`]).
    pub fn view_reach(&self) -> u32 {
        self.view_reach
    }

    /// The file it was loaded from.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// The model's `metadata_props` value for `key`.
    pub fn metadata(&self, key: &str) -> Result<Option<String>, Error> {
        let session = self.session.lock().unwrap_or_else(|e| e.into_inner());
        let meta = session
            .metadata()
            .map_err(|e| Error::ort("cannot read model metadata", e))?;
        Ok(meta.custom(key))
    }

    /// Action probabilities for `batch` observations (`obs`: `batch * 4 * 21 * 21`), row-major
    /// `batch * 9`.
    pub fn probs(&self, obs: &[f32], batch: usize) -> Result<Vec<f32>, Error> {
        let mut out = vec![0.0; batch * ACTIONS];
        self.probs_into(obs, batch, &mut out)?;
        Ok(out)
    }

    /// [`Self::probs`] into `out` (`batch * 9`).
    pub fn probs_into(&self, obs: &[f32], batch: usize, out: &mut [f32]) -> Result<(), Error> {
        if batch == 0 || obs.len() != batch * IN_LEN || out.len() != batch * ACTIONS {
            return Err(Error::Input(format!(
                "batch {batch} needs {} observation floats and {} outputs, got {} and {}",
                batch * IN_LEN,
                batch * ACTIONS,
                obs.len(),
                out.len()
            )));
        }
        let input = TensorRef::from_array_view(([batch, IN_CHANNELS, IN_SIDE, IN_SIDE], obs))
            .map_err(|e| Error::ort("cannot build the input tensor", e))?;
        let mut session = self.session.lock().unwrap_or_else(|e| e.into_inner());
        let outputs = session
            .run(ort::inputs![INPUT_NAME => input])
            .map_err(|e| Error::ort(format!("running {}", self.path.display()), e))?;
        let (shape, data) = outputs[OUTPUT_NAME]
            .try_extract_tensor::<f32>()
            .map_err(|e| Error::ort(format!("reading `{OUTPUT_NAME}`"), e))?;
        if **shape != [batch as i64, ACTIONS as i64] {
            return Err(Error::Input(format!(
                "`{OUTPUT_NAME}` has shape {:?}, expected [{batch}, {ACTIONS}]",
                &**shape
            )));
        }
        for (row, probs) in data.chunks(ACTIONS).enumerate() {
            let sum: f32 = probs.iter().sum();
            if probs.iter().any(|p| !p.is_finite() || *p < 0.0) || (sum - 1.0).abs() > 1e-3 {
                return Err(Error::Input(format!(
                    "`{OUTPUT_NAME}` row {row} of {} is not a distribution (finite, >= 0, sum 1): \
                     {probs:?}",
                    self.path.display()
                )));
            }
        }
        out.copy_from_slice(data);
        Ok(())
    }

    /// Runs the model on two probe observations (all zeros, and a ramp over [0, 1]) and checks
    /// that it gives distributions, so that a model with NaN or unnormalised outputs is refused
    /// when it is loaded rather than when a UAV first acts.
    fn check_outputs(&self) -> Result<(), Error> {
        let ramp: Vec<f32> = (0..IN_LEN).map(|i| i as f32 / IN_LEN as f32).collect();
        let mut obs = vec![0.0; IN_LEN];
        obs.extend_from_slice(&ramp);
        let mut out = [0.0; 2 * ACTIONS];
        self.probs_into(&obs, 2, &mut out)
            .map_err(|e| Error::Signature {
                path: self.path.clone(),
                message: format!("its outputs on probe observations: {e}"),
            })
    }
}

/// Checks `obs` f32 `[?, 4, 21, 21]` -> `probs` f32 `[?, 9]`; the message names what was
/// expected and what was found.
fn check_signature(session: &Session) -> Result<(), String> {
    let side = IN_SIDE as i64;
    let checks = [
        (
            "input",
            session.inputs(),
            INPUT_NAME,
            vec![-1, IN_CHANNELS as i64, side, side],
        ),
        (
            "output",
            session.outputs(),
            OUTPUT_NAME,
            vec![-1, ACTIONS as i64],
        ),
    ];
    for (what, outlets, name, dims) in checks {
        let expected = format!("`{name}` f32 {}", fmt_dims(&dims));
        let found: Vec<String> = outlets
            .iter()
            .map(|o| describe(o.name(), o.dtype()))
            .collect();
        let ok = outlets.len() == 1
            && outlets[0].name() == name
            && matches!(outlets[0].dtype(), ValueType::Tensor { ty: TensorElementType::Float32, shape, .. }
                if shape.len() == dims.len()
                    && shape.iter().zip(&dims).all(|(&s, &d)| if d < 0 { s < 0 } else { s == d }));
        if !ok {
            return Err(format!(
                "{what}: expected one {expected}, found {}",
                if found.is_empty() {
                    "none".to_owned()
                } else {
                    found.join(", ")
                }
            ));
        }
    }
    Ok(())
}

fn describe(name: &str, ty: &ValueType) -> String {
    match ty {
        ValueType::Tensor { ty, shape, .. } => {
            let ty = match ty {
                TensorElementType::Float32 => "f32".to_owned(),
                other => format!("{other:?}"),
            };
            format!("`{name}` {ty} {}", fmt_dims(shape))
        }
        other => format!("`{name}` {other:?}"),
    }
}

/// `[?, 4, 21, 21]`: dynamic dimensions as `?`.
fn fmt_dims(dims: &[i64]) -> String {
    let d: Vec<String> = dims
        .iter()
        .map(|&d| if d < 0 { "?".to_owned() } else { d.to_string() })
        .collect();
    format!("[{}]", d.join(", "))
}
