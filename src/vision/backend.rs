//! ONNX inference engines: ONNX Runtime through `ort` (the library loaded at run time from
//! `ORT_DYLIB_PATH` or an installed `onnxruntime` Python package, ≥ 1.31) and `tract`, pure
//! Rust, as the fallback that needs nothing installed.
//!
//! Each engine is a Cargo feature (`ort`, on by default; `tract`, off by default because it
//! doubles the build). The flags name both engines in every build, so scripts keep working; a
//! run that asks for an engine the build lacks is told which feature to rebuild with.

#[cfg(not(any(feature = "ort", feature = "tract")))]
compile_error!("falltool needs at least one ONNX engine: enable the `ort` or `tract` feature");

use std::path::{Path, PathBuf};
#[cfg(feature = "tract")]
use std::sync::Arc;
#[cfg(feature = "ort")]
use std::sync::OnceLock;

use serde::Serialize;
#[cfg(feature = "tract")]
use tract_onnx::prelude::*;

/// Which engine to use.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum BackendChoice {
    /// ONNX Runtime when its library can be found, tract otherwise.
    Auto,
    /// ONNX Runtime (error if its library cannot be found or loaded).
    Ort,
    /// tract (pure Rust).
    Tract,
}

/// The engine actually used.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum BackendKind {
    Ort,
    Tract,
}

impl BackendKind {
    pub fn as_str(self) -> &'static str {
        match self {
            BackendKind::Ort => "ort",
            BackendKind::Tract => "tract",
        }
    }
}

#[derive(Debug, thiserror::Error)]
pub enum BackendError {
    #[error(
        "ONNX Runtime library not found: {0}. Set ORT_DYLIB_PATH to libonnxruntime.so, or \
         install it with `.ci/setup` (a venv at ~/.local/share/falltool/onnxruntime) or \
         `pip install onnxruntime==1.32.0` in a venv (>= 1.31 needed), or use --backend tract"
    )]
    OrtNotFound(String),
    #[error("cannot load ONNX Runtime from {path}: {why}")]
    OrtLoad { path: PathBuf, why: String },
    #[error("ONNX Runtime: {0}")]
    Ort(String),
    #[error("tract: {0}")]
    Tract(String),
    #[error(
        "this falltool was built without the {0} engine; rebuild with `cargo build --features {0}` \
         or choose --backend {1}"
    )]
    NotBuilt(&'static str, &'static str),
}

/// The minimum ONNX Runtime minor version (`ort` rc.15 with the `api-31` feature).
pub const MIN_ORT_MINOR: u32 = 31;

/// The virtual environment `.ci/setup` installs the `onnxruntime` package into, unless
/// `FALLTOOL_ORT_VENV` names another: `$XDG_DATA_HOME/falltool/onnxruntime`, by default
/// `~/.local/share/falltool/onnxruntime`. A venv, because the system Python of current Debian
/// and Ubuntu refuses `pip install` outside one (PEP 668).
#[cfg(feature = "ort")]
pub fn onnxruntime_venv() -> Option<PathBuf> {
    let var = |name: &str| {
        std::env::var_os(name)
            .filter(|v| !v.is_empty())
            .map(PathBuf::from)
    };
    var("FALLTOOL_ORT_VENV").or_else(|| {
        var("XDG_DATA_HOME")
            .or_else(|| var("HOME").map(|h| h.join(".local/share")))
            .map(|d| d.join("falltool/onnxruntime"))
    })
}

/// The ONNX Runtime library of the `onnxruntime` package installed in the venv at `venv`.
#[cfg(feature = "ort")]
fn library_in_venv(venv: &Path) -> Option<PathBuf> {
    let mut libs: Vec<PathBuf> = std::fs::read_dir(venv.join("lib"))
        .ok()?
        .flatten()
        .filter_map(|python| library_in(&python.path().join("site-packages/onnxruntime/capi")))
        .collect();
    libs.sort();
    libs.pop()
}

/// Where the ONNX Runtime library is, the first of: `ORT_DYLIB_PATH`; the active virtual
/// environment (`VIRTUAL_ENV`); falltool's own venv ([`onnxruntime_venv`]); the `onnxruntime`
/// package that `python3` (or `FALLTOOL_PYTHON`) imports; common site-packages folders.
#[cfg(feature = "ort")]
pub fn find_onnxruntime() -> Result<PathBuf, String> {
    if let Some(p) = std::env::var_os("ORT_DYLIB_PATH").filter(|p| !p.is_empty()) {
        let p = PathBuf::from(p);
        return if p.is_file() {
            Ok(p)
        } else {
            Err(format!("ORT_DYLIB_PATH={} is not a file", p.display()))
        };
    }
    let active = std::env::var_os("VIRTUAL_ENV")
        .filter(|v| !v.is_empty())
        .map(PathBuf::from);
    for venv in active.into_iter().chain(onnxruntime_venv()) {
        if let Some(lib) = library_in_venv(&venv) {
            return Ok(lib);
        }
    }
    let python = std::env::var_os("FALLTOOL_PYTHON").unwrap_or_else(|| "python3".into());
    let out = std::process::Command::new(&python)
        .args([
            "-c",
            "import os, onnxruntime; print(os.path.dirname(onnxruntime.__file__))",
        ])
        .stderr(std::process::Stdio::null())
        .output();
    if let Ok(out) = out
        && out.status.success()
    {
        let dir = PathBuf::from(String::from_utf8_lossy(&out.stdout).trim()).join("capi");
        if let Some(lib) = library_in(&dir) {
            return Ok(lib);
        }
    }
    for root in ["/usr/local/lib", "/usr/lib"] {
        let Ok(entries) = std::fs::read_dir(root) else {
            continue;
        };
        let mut dirs: Vec<PathBuf> = entries.flatten().map(|e| e.path()).collect();
        dirs.sort();
        for d in dirs {
            for sub in ["site-packages", "dist-packages"] {
                if let Some(lib) = library_in(&d.join(sub).join("onnxruntime").join("capi")) {
                    return Ok(lib);
                }
            }
        }
    }
    Err(format!(
        "ORT_DYLIB_PATH is not set and no onnxruntime Python package was found (looked in {}, \
         the active venv, python3's packages and site-packages)",
        onnxruntime_venv().map_or("no venv".into(), |v| v.display().to_string())
    ))
}

/// `libonnxruntime.so.X.Y.Z` (or `libonnxruntime.so`) in a folder, the highest version first.
#[cfg(feature = "ort")]
fn library_in(dir: &Path) -> Option<PathBuf> {
    let mut libs: Vec<PathBuf> = std::fs::read_dir(dir)
        .ok()?
        .flatten()
        .map(|e| e.path())
        .filter(|p| {
            p.file_name()
                .and_then(|n| n.to_str())
                .is_some_and(|n| n.starts_with("libonnxruntime.so") || n == "onnxruntime.dll")
        })
        .collect();
    libs.sort();
    libs.pop()
}

/// The loaded ONNX Runtime: environment, library path and version.
#[cfg(feature = "ort")]
struct OrtRuntime {
    env: ort::environment::Environment,
    path: PathBuf,
}

#[cfg(feature = "ort")]
static ORT: OnceLock<Result<OrtRuntime, String>> = OnceLock::new();

#[cfg(feature = "ort")]
fn ort_runtime() -> Result<&'static OrtRuntime, BackendError> {
    let r = ORT.get_or_init(|| {
        let path = find_onnxruntime().map_err(|e| format!("not found: {e}"))?;
        let env = ort::init_from(&path)
            .map_err(|e| format!("load {}: {e}", path.display()))?
            .with_name("falltool")
            .build()
            .map_err(|e| format!("load {}: {e}", path.display()))?;
        Ok(OrtRuntime { env, path })
    });
    match r {
        Ok(rt) => Ok(rt),
        Err(e) => Err(match e.strip_prefix("not found: ") {
            Some(why) => BackendError::OrtNotFound(why.to_string()),
            None => BackendError::Ort(e.clone()),
        }),
    }
}

/// Whether ONNX Runtime can be loaded here (tries once per process).
#[cfg(feature = "ort")]
pub fn ort_available() -> bool {
    ort_runtime().is_ok()
}

/// Whether ONNX Runtime can be loaded here: never, in a build without it.
#[cfg(not(feature = "ort"))]
pub fn ort_available() -> bool {
    false
}

/// The library ONNX Runtime was loaded from, once loaded.
#[cfg(feature = "ort")]
pub fn ort_library() -> Option<PathBuf> {
    ORT.get()
        .and_then(|r| r.as_ref().ok())
        .map(|rt| rt.path.clone())
}

/// The library ONNX Runtime was loaded from: none, in a build without it.
#[cfg(not(feature = "ort"))]
pub fn ort_library() -> Option<PathBuf> {
    None
}

/// The engines this build has, in the order `auto` tries them.
pub const BUILT_ENGINES: &[&str] = &[
    #[cfg(feature = "ort")]
    "ort",
    #[cfg(feature = "tract")]
    "tract",
];

#[cfg(feature = "tract")]
type TractPlan = Arc<TypedRunnableModel>;

/// A loaded model ready to run on `1 × 3 × H × W` inputs.
pub enum Engine {
    #[cfg(feature = "ort")]
    Ort(Box<ort::session::Session>),
    #[cfg(feature = "tract")]
    Tract(TractPlan),
}

impl std::fmt::Debug for Engine {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            #[cfg(feature = "ort")]
            Engine::Ort(_) => "Engine::Ort",
            #[cfg(feature = "tract")]
            Engine::Tract(_) => "Engine::Tract",
        })
    }
}

impl Engine {
    /// Loads `model` with the chosen engine for a fixed input shape. `threads` limits the
    /// intra-op threads of ONNX Runtime (0: its default).
    pub fn load(
        model: &Path,
        choice: BackendChoice,
        input_shape: [usize; 4],
        threads: usize,
    ) -> Result<(Engine, BackendKind), BackendError> {
        let kind = match choice {
            BackendChoice::Ort => BackendKind::Ort,
            BackendChoice::Tract => BackendKind::Tract,
            BackendChoice::Auto => {
                if cfg!(feature = "ort") && (!cfg!(feature = "tract") || ort_available()) {
                    BackendKind::Ort
                } else {
                    BackendKind::Tract
                }
            }
        };
        let engine = match kind {
            #[cfg(feature = "ort")]
            BackendKind::Ort => Engine::Ort(Box::new(load_ort(model, threads)?)),
            #[cfg(not(feature = "ort"))]
            BackendKind::Ort => return Err(BackendError::NotBuilt("ort", "tract")),
            #[cfg(feature = "tract")]
            BackendKind::Tract => Engine::Tract(load_tract(model, input_shape)?),
            #[cfg(not(feature = "tract"))]
            BackendKind::Tract => return Err(BackendError::NotBuilt("tract", "ort")),
        };
        #[cfg(not(all(feature = "ort", feature = "tract")))]
        let _ = (threads, input_shape);
        Ok((engine, kind))
    }

    /// Runs the model on one input; returns the first output's shape and values.
    pub fn run(
        &mut self,
        input: &[f32],
        shape: [usize; 4],
    ) -> Result<(Vec<usize>, Vec<f32>), BackendError> {
        match self {
            #[cfg(feature = "ort")]
            Engine::Ort(session) => {
                let err = |e: ort::Error| BackendError::Ort(e.to_string());
                let tensor = ort::value::TensorRef::from_array_view((shape, input)).map_err(err)?;
                let outputs = session.run(ort::inputs![tensor]).map_err(err)?;
                let (out_shape, data) = outputs[0].try_extract_tensor::<f32>().map_err(err)?;
                let dims = out_shape.iter().map(|d| (*d).max(0) as usize).collect();
                Ok((dims, data.to_vec()))
            }
            #[cfg(feature = "tract")]
            Engine::Tract(plan) => {
                let err = |e: TractError| BackendError::Tract(format!("{e:#}"));
                let t = Tensor::from_shape(&shape, input).map_err(err)?;
                let out = plan.run(tvec!(t.into())).map_err(err)?;
                let first = out
                    .first()
                    .ok_or_else(|| BackendError::Tract("the model has no output".into()))?;
                let view = first.to_plain_array_view::<f32>().map_err(err)?;
                Ok((view.shape().to_vec(), view.iter().copied().collect()))
            }
        }
    }
}

#[cfg(feature = "ort")]
fn load_ort(model: &Path, threads: usize) -> Result<ort::session::Session, BackendError> {
    let rt = ort_runtime()?;
    let err = |e: String| BackendError::Ort(format!("{}: {e}", model.display()));
    let mut builder = ort::session::Session::builder(&rt.env)
        .map_err(|e| err(e.to_string()))?
        .with_optimization_level(ort::session::builder::GraphOptimizationLevel::All)
        .map_err(|e| err(e.to_string()))?;
    if threads > 0 {
        builder = builder
            .with_intra_threads(threads)
            .map_err(|e| err(e.to_string()))?;
    }
    builder
        .commit_from_file(model)
        .map_err(|e| err(e.to_string()))
}

#[cfg(feature = "tract")]
fn load_tract(model: &Path, shape: [usize; 4]) -> Result<TractPlan, BackendError> {
    let err = |e: TractError| BackendError::Tract(format!("{}: {e:#}", model.display()));
    tract_onnx::onnx()
        .model_for_path(model)
        .map_err(err)?
        .with_input_fact(0, f32::fact(shape).into())
        .map_err(err)?
        .into_optimized()
        .map_err(err)?
        .into_runnable()
        .map_err(err)
}
