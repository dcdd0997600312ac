//! Finding and loading the onnxruntime shared library, once per process and only when a model
//! is first used, so that graphs without model nodes never need it.

use crate::error::ModelError;
use ort::environment::Environment;
use std::path::{Path, PathBuf};
use std::sync::OnceLock;

/// The loaded library.
pub struct OrtRuntime {
    pub library: PathBuf,
    /// onnxruntime's build information string (version, commit).
    pub build_info: String,
    pub(crate) environment: Environment,
}

impl std::fmt::Debug for OrtRuntime {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("OrtRuntime")
            .field("library", &self.library)
            .field("build_info", &self.build_info)
            .finish()
    }
}

impl OrtRuntime {
    /// The version number, e.g. `1.31.1`: from the build information, else from the file
    /// name (`libonnxruntime.so.1.31.1`).
    pub fn version(&self) -> Option<String> {
        let is_version =
            |v: &str| v.split('.').count() >= 2 && v.split('.').all(|p| p.parse::<u32>().is_ok());
        if let Some(version) = version_from_build_info(&self.build_info).filter(|v| is_version(v)) {
            return Some(version.to_string());
        }
        let name = self.library.file_name()?.to_str()?;
        name.split_once(".so.")
            .map(|(_, v)| v.to_string())
            .filter(|v| is_version(v))
    }

    /// Execution providers this library was built with, among those core3d can use.
    pub fn available_providers(&self) -> Vec<&'static str> {
        use ort::ep::ExecutionProvider;
        let mut providers = Vec::new();
        if ort::ep::CPU::is_available().unwrap_or(false) {
            providers.push("cpu");
        }
        if ort::ep::CUDA::is_available().unwrap_or(false) {
            providers.push("cuda");
        }
        providers
    }
}

fn version_from_build_info(info: &str) -> Option<&str> {
    // "ORT Build Info: git-branch=rel-1.31.1, git-commit-id=..., ..."
    let branch = info.split("git-branch=").nth(1)?;
    let branch = branch.split([',', ' ']).next()?;
    Some(branch.strip_prefix("rel-").unwrap_or(branch))
}

static RUNTIME: OnceLock<Result<OrtRuntime, String>> = OnceLock::new();

/// The process's onnxruntime, loaded on first use from [`find_library`]'s answer.
pub fn runtime() -> Result<&'static OrtRuntime, ModelError> {
    // Only the cause is kept: the error is built anew around it below, so it is said once.
    let loaded = RUNTIME.get_or_init(|| {
        load().map_err(|error| match error {
            ModelError::LibraryLoad { message, .. } => message,
            other => other.to_string(),
        })
    });
    match loaded {
        Ok(runtime) => Ok(runtime),
        // A failed load is remembered as text: onnxruntime cannot be loaded twice.
        Err(message) => Err(match find_library() {
            Ok(path) => ModelError::LibraryLoad {
                path,
                message: message.clone(),
            },
            Err(not_found) => not_found,
        }),
    }
}

fn load() -> Result<OrtRuntime, ModelError> {
    let found = find_library()?;
    let library = found.canonicalize().unwrap_or(found);
    let load_error = |message: String| ModelError::LibraryLoad {
        path: library.clone(),
        message,
    };
    let builder = ort::init_from(&library).map_err(|e| load_error(e.to_string()))?;
    let environment = builder
        .with_name("core3d")
        .build()
        .map_err(|e| load_error(e.to_string()))?;
    Ok(OrtRuntime {
        build_info: ort::info().to_string(),
        library,
        environment,
    })
}

/// Where scripts/setup puts the library: `<repo>/.cache/onnxruntime/`.
pub fn setup_library_dirs() -> Vec<PathBuf> {
    let mut dirs = Vec::new();
    if let Some(root) = std::env::var_os("CORE3D_ROOT") {
        dirs.push(PathBuf::from(root).join(".cache/onnxruntime"));
    }
    // The checkout this binary was built from (libraries/models/../..).
    let built_from = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../.cache/onnxruntime");
    dirs.push(built_from);
    if let Ok(cwd) = std::env::current_dir() {
        dirs.push(cwd.join(".cache/onnxruntime"));
    }
    dirs
}

/// The library to load: `ORT_DYLIB_PATH` when set, else the newest `libonnxruntime.so*` in
/// [`setup_library_dirs`].
pub fn find_library() -> Result<PathBuf, ModelError> {
    find_library_in(
        std::env::var_os("ORT_DYLIB_PATH").map(PathBuf::from),
        &setup_library_dirs(),
    )
}

fn find_library_in(explicit: Option<PathBuf>, dirs: &[PathBuf]) -> Result<PathBuf, ModelError> {
    let mut looked = Vec::new();
    match explicit {
        // An explicit choice is never silently replaced by another library.
        Some(path) if !path.as_os_str().is_empty() => {
            if path.is_file() {
                return Ok(path);
            }
            looked.push(format!("ORT_DYLIB_PATH={} (no such file)", path.display()));
            return Err(ModelError::LibraryNotFound { looked });
        }
        _ => looked.push("ORT_DYLIB_PATH (not set)".to_string()),
    }
    for dir in dirs {
        let mut candidates: Vec<PathBuf> = std::fs::read_dir(dir)
            .into_iter()
            .flatten()
            .flatten()
            .map(|entry| entry.path())
            .filter(|path| {
                path.is_file()
                    && path
                        .file_name()
                        .and_then(|n| n.to_str())
                        .is_some_and(|n| n.starts_with("libonnxruntime.so"))
            })
            .collect();
        candidates.sort();
        if let Some(newest) = candidates.pop() {
            return Ok(newest);
        }
        looked.push(format!("{}/libonnxruntime.so*", dir.display()));
    }
    Err(ModelError::LibraryNotFound { looked })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn missing_library_names_the_setup_command() {
        let empty = tempfile::tempdir().unwrap();
        let error = find_library_in(None, &[empty.path().to_path_buf()]).unwrap_err();
        let text = error.to_string();
        assert!(text.contains("scripts/setup"), "{text}");
        assert!(text.contains("ORT_DYLIB_PATH (not set)"), "{text}");
        assert!(text.contains(&empty.path().display().to_string()), "{text}");
    }

    #[test]
    fn explicit_path_must_exist() {
        let dir = tempfile::tempdir().unwrap();
        std::fs::write(dir.path().join("libonnxruntime.so.1.31.1"), b"").unwrap();
        let error = find_library_in(
            Some("/nonexistent/libonnxruntime.so".into()),
            &[dir.path().to_path_buf()],
        )
        .unwrap_err();
        assert!(error
            .to_string()
            .contains("/nonexistent/libonnxruntime.so (no such file)"));
    }

    #[test]
    fn newest_library_in_the_setup_folder_wins() {
        let dir = tempfile::tempdir().unwrap();
        for name in [
            "libonnxruntime.so.1.31.1",
            "libonnxruntime.so.1.32.0",
            "other.so",
        ] {
            std::fs::write(dir.path().join(name), b"").unwrap();
        }
        let found = find_library_in(None, &[dir.path().to_path_buf()]).unwrap();
        assert_eq!(found, dir.path().join("libonnxruntime.so.1.32.0"));
    }

    #[test]
    fn version_is_read_from_build_info() {
        let info = "ORT Build Info: git-branch=rel-1.31.1, git-commit-id=abc, build type=Release";
        assert_eq!(version_from_build_info(info), Some("1.31.1"));
    }
}
