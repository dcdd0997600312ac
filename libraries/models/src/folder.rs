//! Which model folder a node uses: its param, else `CORE3D_MODELS`.

use crate::error::ModelError;
use crate::manifest::{Manifest, Task, MANIFEST_FILE};
use std::path::{Path, PathBuf};

/// The environment variable naming the folder that holds the model folders.
pub const MODELS_ENV: &str = "CORE3D_MODELS";

/// Resolves a node's model-folder param (named `param` in errors) to a folder with a manifest
/// providing every task of `tasks`:
/// - a path that is a folder with a `model.yaml`: that folder;
/// - a relative name: `$CORE3D_MODELS/<name>` first, then relative to the working directory;
/// - empty: the one folder under `$CORE3D_MODELS` (or `$CORE3D_MODELS` itself) whose manifest
///   provides `tasks`; several are an error listing them.
pub fn resolve_model_folder(
    param: &str,
    given: &str,
    tasks: &[Task],
) -> Result<PathBuf, ModelError> {
    resolve_with(
        param,
        given,
        tasks,
        std::env::var_os(MODELS_ENV).map(PathBuf::from),
    )
}

fn has_manifest(folder: &Path) -> bool {
    folder.join(MANIFEST_FILE).is_file()
}

fn resolve_with(
    param: &str,
    given: &str,
    tasks: &[Task],
    models_env: Option<PathBuf>,
) -> Result<PathBuf, ModelError> {
    let models_env = models_env.filter(|p| !p.as_os_str().is_empty());
    if given.is_empty() {
        let Some(root) = models_env else {
            return Err(ModelError::FolderNotSet {
                param: param.to_string(),
            });
        };
        return find_by_task(param, &root, tasks);
    }
    let given_path = Path::new(given);
    let mut candidates = Vec::new();
    if given_path.is_absolute() {
        candidates.push(given_path.to_path_buf());
    } else {
        if let Some(root) = &models_env {
            candidates.push(root.join(given_path));
        }
        candidates.push(given_path.to_path_buf());
    }
    for candidate in &candidates {
        if has_manifest(candidate) {
            return Ok(candidate.clone());
        }
    }
    let mut looked: Vec<String> = candidates
        .iter()
        .map(|c| {
            if c.is_dir() {
                format!("{} (a folder without {MANIFEST_FILE})", c.display())
            } else {
                c.display().to_string()
            }
        })
        .collect();
    if models_env.is_none() && !given_path.is_absolute() {
        looked.push(format!("{MODELS_ENV} (not set)"));
    }
    Err(ModelError::FolderNotFound {
        param: param.to_string(),
        given: given.to_string(),
        looked,
    })
}

fn find_by_task(param: &str, root: &Path, tasks: &[Task]) -> Result<PathBuf, ModelError> {
    let task_names: Vec<String> = tasks.iter().map(|t| t.name().to_string()).collect();
    if !root.is_dir() {
        return Err(ModelError::FolderNotFound {
            param: param.to_string(),
            given: format!("{MODELS_ENV}={}", root.display()),
            looked: vec![format!("{} (no such folder)", root.display())],
        });
    }
    let mut folders = vec![root.to_path_buf()];
    let mut children: Vec<PathBuf> = std::fs::read_dir(root)
        .map_err(|e| ModelError::io(root, e))?
        .flatten()
        .map(|entry| entry.path())
        .filter(|path| path.is_dir())
        .collect();
    children.sort();
    folders.extend(children);
    let mut found = Vec::new();
    let mut matching = Vec::new();
    for folder in folders.into_iter().filter(|f| has_manifest(f)) {
        let provided = Manifest::load(&folder)
            .map(|m| m.tasks())
            .unwrap_or_default();
        found.push(folder.display().to_string());
        if tasks.iter().all(|task| provided.contains(task)) {
            matching.push(folder);
        }
    }
    match matching.len() {
        1 => Ok(matching.remove(0)),
        0 => Err(ModelError::NoModelForTask {
            param: param.to_string(),
            folder: root.to_path_buf(),
            tasks: task_names,
            found,
        }),
        _ => Err(ModelError::AmbiguousModel {
            param: param.to_string(),
            folder: root.to_path_buf(),
            tasks: task_names,
            found: matching.iter().map(|f| f.display().to_string()).collect(),
        }),
    }
}

/// Every model folder under `root` (and `root` itself when it is one), with its manifest or
/// the error loading it, for `core3d doctor`.
pub fn list_model_folders(root: &Path) -> Vec<(PathBuf, Result<Manifest, ModelError>)> {
    let mut folders = Vec::new();
    if has_manifest(root) {
        folders.push(root.to_path_buf());
    }
    let mut children: Vec<PathBuf> = std::fs::read_dir(root)
        .into_iter()
        .flatten()
        .flatten()
        .map(|entry| entry.path())
        .filter(|path| has_manifest(path))
        .collect();
    children.sort();
    folders.extend(children);
    folders
        .into_iter()
        .map(|folder| {
            let manifest = Manifest::load(&folder);
            (folder, manifest)
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    const CLIP: &[Task] = &[Task::ClipImage, Task::ClipText];

    fn tiny_models() -> PathBuf {
        Path::new(env!("CARGO_MANIFEST_DIR")).join("../../tests/models")
    }

    #[test]
    fn empty_param_without_env_says_what_to_set() {
        let error = resolve_with("model", "", CLIP, None).unwrap_err();
        let text = error.to_string();
        assert!(
            text.contains("`model`") && text.contains("CORE3D_MODELS"),
            "{text}"
        );
    }

    #[test]
    fn empty_param_finds_the_folder_by_task() {
        let folder = resolve_with("model", "", CLIP, Some(tiny_models())).unwrap();
        assert!(folder.ends_with("clip-tiny"), "{}", folder.display());
    }

    #[test]
    fn no_folder_with_the_task_is_an_error() {
        // tests/models also holds SAM folders: search the CLIP folder alone.
        let clip_only = Some(tiny_models().join("clip-tiny"));
        let error = resolve_with("model", "", &[Task::SamEncoder], clip_only).unwrap_err();
        assert!(
            matches!(error, ModelError::NoModelForTask { .. }),
            "{error}"
        );
        assert!(error.to_string().contains("sam_encoder"));
    }

    #[test]
    fn name_is_looked_up_under_the_env_folder() {
        let folder = resolve_with("model", "clip-tiny", CLIP, Some(tiny_models())).unwrap();
        assert_eq!(folder, tiny_models().join("clip-tiny"));
    }

    #[test]
    fn missing_folder_lists_where_it_looked() {
        let error = resolve_with("model", "no-such-model", CLIP, Some(tiny_models())).unwrap_err();
        let text = error.to_string();
        assert!(
            text.contains("no-such-model") && text.contains("tests/models"),
            "{text}"
        );
        let error = resolve_with("model", "no-such-model", CLIP, None).unwrap_err();
        assert!(
            error.to_string().contains("CORE3D_MODELS (not set)"),
            "{error}"
        );
    }

    #[test]
    fn folder_without_manifest_is_named_as_such() {
        let dir = tempfile::tempdir().unwrap();
        let error = resolve_with("model", dir.path().to_str().unwrap(), CLIP, None).unwrap_err();
        assert!(error.to_string().contains("without model.yaml"), "{error}");
    }
}
