//! What `core3d doctor` reports: the onnxruntime library, its execution providers, the model
//! folders found and what each holds, and the thread settings.

use crate::folder::{list_model_folders, MODELS_ENV};
use crate::onnxruntime::{find_library, runtime};
use serde::Serialize;
use std::path::PathBuf;

#[derive(Debug, Serialize)]
pub struct DoctorReport {
    pub library: LibraryReport,
    pub execution_providers: Vec<&'static str>,
    pub models_env: Option<String>,
    pub model_folders: Vec<FolderReport>,
    pub threads: ThreadReport,
}

#[derive(Debug, Serialize)]
pub struct LibraryReport {
    pub found: bool,
    pub path: Option<String>,
    pub version: Option<String>,
    pub error: Option<String>,
}

#[derive(Debug, Serialize)]
pub struct FolderReport {
    pub path: String,
    pub name: Option<String>,
    pub tasks: Vec<String>,
    pub files: Vec<String>,
    pub checksums_ok: bool,
    pub error: Option<String>,
}

#[derive(Debug, Serialize)]
pub struct ThreadReport {
    pub cores: usize,
    /// What model nodes use unless their `intra_op_threads` param says otherwise.
    pub default_intra_op_threads: usize,
    pub omp_num_threads: Option<String>,
}

impl DoctorReport {
    /// Whether everything a model graph needs is in place.
    pub fn healthy(&self) -> bool {
        self.library.found && self.model_folders.iter().all(|f| f.error.is_none())
    }
}

/// Loads the library (if it can be found) and inspects `extra_folders` plus `$CORE3D_MODELS`.
pub fn diagnose(extra_folders: &[PathBuf]) -> DoctorReport {
    let library = match runtime() {
        Ok(loaded) => LibraryReport {
            found: true,
            path: Some(loaded.library.display().to_string()),
            version: loaded.version(),
            error: None,
        },
        Err(error) => LibraryReport {
            found: false,
            path: find_library().ok().map(|p| p.display().to_string()),
            version: None,
            error: Some(error.to_string()),
        },
    };
    let execution_providers = runtime()
        .map(|r| r.available_providers())
        .unwrap_or_default();
    let models_env = std::env::var(MODELS_ENV).ok().filter(|v| !v.is_empty());
    let mut roots: Vec<PathBuf> = extra_folders.to_vec();
    roots.extend(models_env.iter().map(PathBuf::from));
    let mut model_folders = Vec::new();
    for root in &roots {
        if !root.is_dir() {
            model_folders.push(FolderReport {
                path: root.display().to_string(),
                name: None,
                tasks: Vec::new(),
                files: Vec::new(),
                checksums_ok: false,
                error: Some("no such folder".to_string()),
            });
            continue;
        }
        for (folder, manifest) in list_model_folders(root) {
            let report = match manifest {
                Ok(manifest) => {
                    let checked = manifest.verify_checksums();
                    FolderReport {
                        path: folder.display().to_string(),
                        name: Some(manifest.name.clone()),
                        tasks: manifest
                            .tasks()
                            .iter()
                            .map(|t| t.name().to_string())
                            .collect(),
                        files: manifest.files.iter().map(|f| f.path.clone()).collect(),
                        checksums_ok: checked.is_ok(),
                        error: checked.err().map(|e| e.to_string()),
                    }
                }
                Err(error) => FolderReport {
                    path: folder.display().to_string(),
                    name: None,
                    tasks: Vec::new(),
                    files: Vec::new(),
                    checksums_ok: false,
                    error: Some(error.to_string()),
                },
            };
            model_folders.push(report);
        }
    }
    DoctorReport {
        library,
        execution_providers,
        models_env,
        model_folders,
        threads: ThreadReport {
            cores: std::thread::available_parallelism().map_or(1, |n| n.get()),
            default_intra_op_threads: crate::session::SessionConfig::default().intra_op_threads,
            omp_num_threads: std::env::var("OMP_NUM_THREADS").ok(),
        },
    }
}

/// The report as text.
pub fn format(report: &DoctorReport) -> String {
    use std::fmt::Write;
    let mut text = String::new();
    match (&report.library.path, &report.library.error) {
        (Some(path), None) => {
            let _ = writeln!(
                text,
                "onnxruntime: {path} (version {})",
                report.library.version.as_deref().unwrap_or("unknown")
            );
        }
        (_, Some(error)) => {
            let _ = writeln!(text, "onnxruntime: NOT AVAILABLE: {error}");
        }
        (None, None) => {}
    }
    let providers = if report.execution_providers.is_empty() {
        "none".to_string()
    } else {
        report.execution_providers.join(", ")
    };
    let _ = writeln!(text, "execution providers: {providers}");
    let _ = writeln!(
        text,
        "{MODELS_ENV}: {}",
        report.models_env.as_deref().unwrap_or("(not set)")
    );
    if report.model_folders.is_empty() {
        let _ = writeln!(
            text,
            "model folders: none found (set {MODELS_ENV} or pass --models DIR)"
        );
    }
    for folder in &report.model_folders {
        let name = folder.name.as_deref().unwrap_or("?");
        let status = match &folder.error {
            None => "ok".to_string(),
            Some(error) => format!("ERROR: {error}"),
        };
        let _ = writeln!(
            text,
            "model folder {} [{name}]: {} ({}) {status}",
            folder.path,
            folder.tasks.join(", "),
            folder.files.join(", ")
        );
    }
    let _ = writeln!(
        text,
        "threads: {} cores; model nodes use intra_op_threads = {} per replica unless set; OMP_NUM_THREADS = {}",
        report.threads.cores,
        report.threads.default_intra_op_threads,
        report.threads.omp_num_threads.as_deref().unwrap_or("(not set)")
    );
    text
}
