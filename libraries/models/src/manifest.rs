//! `model.yaml`: what a model folder holds and the contract of each network in it.
//!
//! ```yaml
//! format: 1
//! name: clip-vit-b-32
//! files:                      # every file of the folder, with its sha256
//!   - {path: image.onnx, sha256: 5f3c...}
//! networks:
//!   - task: clip_image        # clip_image | clip_masked_image | clip_text | sam_encoder | sam_decoder |
//!                             # semantic_sam_encoder | semantic_sam
//!     file: image.onnx
//!     inputs:  [{name: pixel_values, dtype: float32, shape: [N, 3, 224, 224]}]
//!     outputs: [{name: image_embeds, dtype: float32, shape: [N, 512]}]
//!     resolution: [224, 224]  # [height, width]
//!     mean: [0.481, 0.458, 0.408]
//!     std: [0.269, 0.261, 0.276]
//!     embedding_dim: 512
//! ```
//! A shape dimension is a number or a name (any size). Loading checks the fields against each
//! other and the checksums; [`crate::session`] checks them against the ONNX file itself.

use crate::error::ModelError;
use serde::{Deserialize, Serialize};
use sha2::{Digest, Sha256};
use std::collections::BTreeMap;
use std::fmt;
use std::path::{Path, PathBuf};

pub const MANIFEST_FILE: &str = "model.yaml";
pub const MANIFEST_FORMAT: u32 = 1;

/// What a network computes; the operators pick networks by task.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Task {
    ClipImage,
    /// OvSeg's mask-adapted CLIP image encoder: the crop and its mask in.
    ClipMaskedImage,
    ClipText,
    SamEncoder,
    SamDecoder,
    SemanticSamEncoder,
    SemanticSam,
}

impl Task {
    pub fn name(self) -> &'static str {
        match self {
            Task::ClipImage => "clip_image",
            Task::ClipMaskedImage => "clip_masked_image",
            Task::ClipText => "clip_text",
            Task::SamEncoder => "sam_encoder",
            Task::SamDecoder => "sam_decoder",
            Task::SemanticSamEncoder => "semantic_sam_encoder",
            Task::SemanticSam => "semantic_sam",
        }
    }
}

impl fmt::Display for Task {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum DType {
    Float32,
    Float16,
    Int64,
    Int32,
    Uint8,
    Bool,
}

impl DType {
    pub fn name(self) -> &'static str {
        match self {
            DType::Float32 => "float32",
            DType::Float16 => "float16",
            DType::Int64 => "int64",
            DType::Int32 => "int32",
            DType::Uint8 => "uint8",
            DType::Bool => "bool",
        }
    }
}

impl fmt::Display for DType {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

/// One dimension of a declared shape.
#[derive(Clone, Debug, PartialEq, Eq, Serialize)]
#[serde(untagged)]
pub enum Dim {
    Fixed(u64),
    /// Any size (batch, sequence length), e.g. `N`.
    Named(String),
}

impl<'de> Deserialize<'de> for Dim {
    fn deserialize<D: serde::Deserializer<'de>>(deserializer: D) -> Result<Self, D::Error> {
        struct DimVisitor;
        impl serde::de::Visitor<'_> for DimVisitor {
            type Value = Dim;
            fn expecting(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
                f.write_str("a size (a number >= 0) or a name for any size (e.g. N)")
            }
            fn visit_u64<E: serde::de::Error>(self, value: u64) -> Result<Dim, E> {
                Ok(Dim::Fixed(value))
            }
            fn visit_i64<E: serde::de::Error>(self, value: i64) -> Result<Dim, E> {
                u64::try_from(value).map(Dim::Fixed).map_err(|_| {
                    E::custom(format!(
                        "dimension {value} is negative; use a name such as N for any size"
                    ))
                })
            }
            fn visit_str<E: serde::de::Error>(self, value: &str) -> Result<Dim, E> {
                Ok(Dim::Named(value.to_string()))
            }
            // YAML 1.1 readers take a bare `N`/`y` for a boolean.
            fn visit_bool<E: serde::de::Error>(self, value: bool) -> Result<Dim, E> {
                Ok(Dim::Named(if value { "Y" } else { "N" }.to_string()))
            }
        }
        deserializer.deserialize_any(DimVisitor)
    }
}

impl fmt::Display for Dim {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Dim::Fixed(size) => write!(f, "{size}"),
            Dim::Named(name) => f.write_str(name),
        }
    }
}

/// One input or output of a network.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TensorSpec {
    pub name: String,
    pub dtype: DType,
    pub shape: Vec<Dim>,
}

impl TensorSpec {
    /// The fixed size of dimension `axis`, when the manifest fixes it.
    pub fn fixed_dim(&self, axis: usize) -> Option<u64> {
        match self.shape.get(axis)? {
            Dim::Fixed(size) => Some(*size),
            Dim::Named(_) => None,
        }
    }

    pub fn shape_text(&self) -> String {
        let dims: Vec<String> = self.shape.iter().map(Dim::to_string).collect();
        format!("[{}]", dims.join(", "))
    }
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FileEntry {
    pub path: String,
    pub sha256: String,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum TokenizerKind {
    /// CLIP's byte-level BPE.
    ClipBpe,
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TokenizerSpec {
    pub kind: TokenizerKind,
    /// The vocabulary file in the model folder; absent: the vocabulary shipped with core3d.
    #[serde(default)]
    pub file: Option<String>,
    #[serde(default = "default_context_length")]
    pub context_length: usize,
}

fn default_context_length() -> usize {
    77
}

/// One ONNX network of a model folder.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct NetworkSpec {
    pub task: Task,
    /// The ONNX file, relative to the folder.
    pub file: String,
    pub inputs: Vec<TensorSpec>,
    pub outputs: Vec<TensorSpec>,
    /// Input image size `[height, width]`, for image networks.
    #[serde(default)]
    pub resolution: Option<[u32; 2]>,
    /// Per-channel normalisation of RGB in [0, 1]: `(x - mean) / std`.
    #[serde(default)]
    pub mean: Option<[f32; 3]>,
    #[serde(default)]
    pub std: Option<[f32; 3]>,
    #[serde(default)]
    pub embedding_dim: Option<usize>,
    #[serde(default)]
    pub tokenizer: Option<TokenizerSpec>,
    /// Task-specific settings a generic manifest has no field for (e.g. SAM's mask threshold).
    #[serde(default)]
    pub extra: BTreeMap<String, serde_json::Value>,
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct ManifestFile {
    format: u32,
    name: String,
    #[serde(default)]
    description: String,
    files: Vec<FileEntry>,
    networks: Vec<NetworkSpec>,
}

/// A loaded and checked manifest.
#[derive(Clone, Debug, PartialEq)]
pub struct Manifest {
    /// The model folder.
    pub folder: PathBuf,
    /// The manifest file (`<folder>/model.yaml`).
    pub file: PathBuf,
    pub name: String,
    pub description: String,
    pub files: Vec<FileEntry>,
    pub networks: Vec<NetworkSpec>,
}

impl Manifest {
    /// Reads `<folder>/model.yaml` and checks its fields (not the checksums: see
    /// [`Manifest::verify_checksums`]).
    pub fn load(folder: &Path) -> Result<Self, ModelError> {
        let file = folder.join(MANIFEST_FILE);
        let text = std::fs::read_to_string(&file).map_err(|error| ModelError::ManifestFile {
            file: file.clone(),
            message: if error.kind() == std::io::ErrorKind::NotFound {
                format!("no {MANIFEST_FILE}: a model folder needs a manifest")
            } else {
                error.to_string()
            },
        })?;
        Self::parse(folder, &text)
    }

    /// Parses manifest text as if it were `<folder>/model.yaml`.
    pub fn parse(folder: &Path, text: &str) -> Result<Self, ModelError> {
        let file = folder.join(MANIFEST_FILE);
        let raw: ManifestFile =
            serde_saphyr::from_str(text).map_err(|error| ModelError::ManifestFile {
                file: file.clone(),
                message: format!("not a valid manifest: {error}"),
            })?;
        if raw.format != MANIFEST_FORMAT {
            return Err(ModelError::field(
                &file,
                "format",
                format!(
                    "format {} is not supported (this build reads {MANIFEST_FORMAT})",
                    raw.format
                ),
            ));
        }
        let manifest = Manifest {
            folder: folder.to_path_buf(),
            file,
            name: raw.name,
            description: raw.description,
            files: raw.files,
            networks: raw.networks,
        };
        manifest.check_fields()?;
        Ok(manifest)
    }

    fn check_fields(&self) -> Result<(), ModelError> {
        let err = |field: String, message: String| ModelError::field(&self.file, field, message);
        if self.networks.is_empty() {
            return Err(err("networks".into(), "lists no network".into()));
        }
        for (index, entry) in self.files.iter().enumerate() {
            let digest_ok =
                entry.sha256.len() == 64 && entry.sha256.bytes().all(|b| b.is_ascii_hexdigit());
            if !digest_ok {
                return Err(err(
                    format!("files[{index}].sha256"),
                    format!("`{}` is not a sha256 (64 hex digits)", entry.sha256),
                ));
            }
            if Path::new(&entry.path).is_absolute() || entry.path.contains("..") {
                return Err(err(
                    format!("files[{index}].path"),
                    format!("`{}` must be a path inside the model folder", entry.path),
                ));
            }
        }
        let mut seen_tasks = Vec::new();
        for (index, network) in self.networks.iter().enumerate() {
            let at = |field: &str| format!("networks[{index}].{field}");
            if seen_tasks.contains(&network.task) {
                return Err(err(
                    at("task"),
                    format!("task `{}` appears twice", network.task),
                ));
            }
            seen_tasks.push(network.task);
            if self.file_entry(&network.file).is_none() {
                return Err(err(
                    at("file"),
                    format!(
                        "`{}` is not listed under `files` (every file needs its sha256)",
                        network.file
                    ),
                ));
            }
            if let Some(tokenizer) = &network.tokenizer {
                if let Some(vocab) = &tokenizer.file {
                    if self.file_entry(vocab).is_none() {
                        return Err(err(
                            at("tokenizer.file"),
                            format!("`{vocab}` is not listed under `files`"),
                        ));
                    }
                }
            }
            if network.inputs.is_empty() {
                return Err(err(at("inputs"), "lists no input".into()));
            }
            if network.outputs.is_empty() {
                return Err(err(at("outputs"), "lists no output".into()));
            }
            if let Some(std) = network.std {
                if std.iter().any(|s| !s.is_finite() || *s <= 0.0) {
                    return Err(err(
                        at("std"),
                        format!("{std:?}: every std must be positive"),
                    ));
                }
            }
            if let Some([height, width]) = network.resolution {
                if height == 0 || width == 0 {
                    return Err(err(at("resolution"), "must be positive".into()));
                }
                let values = (height as usize)
                    .checked_mul(width as usize)
                    .and_then(|n| n.checked_mul(3));
                if values.is_none() {
                    return Err(err(
                        at("resolution"),
                        format!("[{height}, {width}] is too large: 3 x height x width overflows"),
                    ));
                }
            }
            self.check_task_contract(index, network)?;
        }
        Ok(())
    }

    /// The fields the operators rely on for each task.
    fn check_task_contract(&self, index: usize, network: &NetworkSpec) -> Result<(), ModelError> {
        let err = |field: &str, message: String| {
            ModelError::field(&self.file, format!("networks[{index}].{field}"), message)
        };
        let first_input = &network.inputs[0];
        let first_output = &network.outputs[0];
        match network.task {
            Task::ClipImage | Task::ClipMaskedImage => {
                let masked = network.task == Task::ClipMaskedImage;
                let inputs = if masked { 2 } else { 1 };
                if network.inputs.len() != inputs
                    || first_input.dtype != DType::Float32
                    || first_input.shape.len() != 4
                {
                    let what = if masked {
                        "two float32 inputs, the crop [N, 3, H, W] and its mask [N, 1, H, W]"
                    } else {
                        "one float32 input of shape [N, 3, H, W]"
                    };
                    return Err(err(
                        "inputs",
                        format!(
                            "a {} network takes {what}, not {} {}",
                            network.task,
                            first_input.dtype,
                            first_input.shape_text()
                        ),
                    ));
                }
                if let Some(mask) = network.inputs.get(1) {
                    if mask.dtype != DType::Float32
                        || mask.shape.len() != 4
                        || mask.fixed_dim(1).is_some_and(|c| c != 1)
                    {
                        return Err(err(
                            "inputs[1]",
                            format!(
                                "the mask input is float32 [N, 1, H, W], not {} {}",
                                mask.dtype,
                                mask.shape_text()
                            ),
                        ));
                    }
                }
                if first_input.fixed_dim(1).is_some_and(|c| c != 3) {
                    return Err(err(
                        "inputs[0].shape",
                        format!("{}: the channel axis must be 3", first_input.shape_text()),
                    ));
                }
                let Some([height, width]) = network.resolution else {
                    return Err(err(
                        "resolution",
                        format!("a {} network needs its input [height, width]", network.task),
                    ));
                };
                for (axis, size, name) in [(2, height, "height"), (3, width, "width")] {
                    if first_input
                        .fixed_dim(axis)
                        .is_some_and(|d| d != size as u64)
                    {
                        return Err(err(
                            "resolution",
                            format!(
                                "{name} {size} disagrees with inputs[0].shape {}",
                                first_input.shape_text()
                            ),
                        ));
                    }
                }
                if network.mean.is_none() {
                    return Err(err(
                        "mean",
                        format!("a {} network needs the per-channel mean", network.task),
                    ));
                }
                if network.std.is_none() {
                    return Err(err(
                        "std",
                        format!("a {} network needs the per-channel std", network.task),
                    ));
                }
                self.check_embedding_output(index, network)
            }
            Task::ClipText => {
                if network.inputs.len() != 1
                    || !matches!(first_input.dtype, DType::Int64 | DType::Int32)
                    || first_input.shape.len() != 2
                {
                    return Err(err(
                        "inputs",
                        format!(
                            "a clip_text network takes one int64 input of shape [N, 77], not {} {}",
                            first_input.dtype,
                            first_input.shape_text()
                        ),
                    ));
                }
                let Some(tokenizer) = &network.tokenizer else {
                    return Err(err(
                        "tokenizer",
                        "a clip_text network needs its tokenizer".into(),
                    ));
                };
                if first_input
                    .fixed_dim(1)
                    .is_some_and(|d| d != tokenizer.context_length as u64)
                {
                    return Err(err(
                        "tokenizer.context_length",
                        format!(
                            "{} disagrees with inputs[0].shape {}",
                            tokenizer.context_length,
                            first_input.shape_text()
                        ),
                    ));
                }
                self.check_embedding_output(index, network)
            }
            Task::SamEncoder | Task::SamDecoder | Task::SemanticSamEncoder | Task::SemanticSam => {
                if first_output.shape.is_empty() {
                    return Err(err("outputs[0].shape", "must not be empty".into()));
                }
                Ok(())
            }
        }
    }

    fn check_embedding_output(
        &self,
        index: usize,
        network: &NetworkSpec,
    ) -> Result<(), ModelError> {
        let err = |field: &str, message: String| {
            ModelError::field(&self.file, format!("networks[{index}].{field}"), message)
        };
        let output = &network.outputs[0];
        let Some(dim) = network.embedding_dim else {
            return Err(err(
                "embedding_dim",
                format!("a {} network needs its embedding dimension", network.task),
            ));
        };
        if output.dtype != DType::Float32 || output.shape.len() != 2 {
            return Err(err(
                "outputs[0]",
                format!(
                    "a {} network returns float32 [N, D] embeddings, not {} {}",
                    network.task,
                    output.dtype,
                    output.shape_text()
                ),
            ));
        }
        if output.fixed_dim(1).is_some_and(|d| d != dim as u64) {
            return Err(err(
                "embedding_dim",
                format!(
                    "{dim} disagrees with outputs[0].shape {}",
                    output.shape_text()
                ),
            ));
        }
        Ok(())
    }

    pub fn file_entry(&self, path: &str) -> Option<&FileEntry> {
        self.files.iter().find(|entry| entry.path == path)
    }

    /// The network for `task`, or an error naming the manifest.
    pub fn network(&self, task: Task) -> Result<&NetworkSpec, ModelError> {
        self.networks
            .iter()
            .find(|network| network.task == task)
            .ok_or_else(|| {
                let present: Vec<&str> = self.networks.iter().map(|n| n.task.name()).collect();
                ModelError::field(
                    &self.file,
                    "networks",
                    format!(
                        "no `{task}` network (this folder has: {})",
                        present.join(", ")
                    ),
                )
            })
    }

    pub fn tasks(&self) -> Vec<Task> {
        self.networks.iter().map(|n| n.task).collect()
    }

    /// Absolute path of a file of the folder.
    pub fn path_of(&self, file: &str) -> PathBuf {
        self.folder.join(file)
    }

    /// Checks the sha256 of every listed file.
    pub fn verify_checksums(&self) -> Result<(), ModelError> {
        for (index, entry) in self.files.iter().enumerate() {
            self.verify_entry(index, entry)?;
        }
        Ok(())
    }

    /// Checks the sha256 of one listed file.
    pub fn verify_file(&self, path: &str) -> Result<(), ModelError> {
        match self.files.iter().enumerate().find(|(_, e)| e.path == path) {
            Some((index, entry)) => self.verify_entry(index, entry),
            None => Err(ModelError::field(
                &self.file,
                "files",
                format!("`{path}` is not listed"),
            )),
        }
    }

    fn verify_entry(&self, index: usize, entry: &FileEntry) -> Result<(), ModelError> {
        let path = self.path_of(&entry.path);
        let actual = sha256_file(&path).map_err(|error| {
            ModelError::field(
                &self.file,
                format!("files[{index}].path"),
                format!("cannot read {}: {error}", path.display()),
            )
        })?;
        if !actual.eq_ignore_ascii_case(&entry.sha256) {
            return Err(ModelError::Checksum {
                manifest: self.file.clone(),
                field: format!("files[{index}].sha256"),
                path,
                expected: entry.sha256.clone(),
                actual,
            });
        }
        Ok(())
    }
}

/// The lower-case hex sha256 of a file's bytes.
pub fn sha256_file(path: &Path) -> std::io::Result<String> {
    use std::io::Read;
    let mut file = std::fs::File::open(path)?;
    let mut hasher = Sha256::new();
    let mut buffer = vec![0u8; 1 << 16];
    loop {
        let read = file.read(&mut buffer)?;
        if read == 0 {
            break;
        }
        hasher.update(&buffer[..read]);
    }
    Ok(hasher
        .finalize()
        .iter()
        .map(|byte| format!("{byte:02x}"))
        .collect())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn tiny_manifest_loads() {
        let folder = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../tests/models/clip-tiny");
        let manifest = Manifest::load(&folder).unwrap();
        assert_eq!(manifest.tasks(), vec![Task::ClipImage, Task::ClipText]);
        manifest.verify_checksums().unwrap();
    }
}
