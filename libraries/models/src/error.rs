use std::path::PathBuf;

/// The one command that provisions the onnxruntime library and the model test tools.
pub const SETUP_COMMAND: &str = "scripts/setup";

/// Why a model could not be found, checked, loaded or run. Every variant names the file, the
/// manifest field or the param to fix.
#[derive(Debug, thiserror::Error)]
pub enum ModelError {
    #[error(
        "the onnxruntime library was not found (looked at: {}); run `{SETUP_COMMAND}` to install it, \
         or set ORT_DYLIB_PATH to a libonnxruntime.so (version >= 1.31)",
        looked.join(", ")
    )]
    LibraryNotFound { looked: Vec<String> },
    #[error("cannot load the onnxruntime library {}: {message}; run `{SETUP_COMMAND}` to install a compatible one (>= 1.31)", path.display())]
    LibraryLoad { path: PathBuf, message: String },
    #[error("{param} is empty and CORE3D_MODELS is not set: give the model folder as `{param}` or set CORE3D_MODELS to the folder holding your model folders")]
    FolderNotSet { param: String },
    #[error("model folder `{given}` not found (looked at: {}); set `{param}` to a folder holding a model.yaml, or CORE3D_MODELS to the folder holding your model folders", looked.join(", "))]
    FolderNotFound {
        param: String,
        given: String,
        looked: Vec<String>,
    },
    #[error("{}: no model folder with {} (found: {}); set `{param}` to one", folder.display(), tasks.join(" + "), if found.is_empty() { "none".to_string() } else { found.join(", ") })]
    NoModelForTask {
        param: String,
        folder: PathBuf,
        tasks: Vec<String>,
        found: Vec<String>,
    },
    #[error("{}: several model folders provide {} ({}); set `{param}` to the one to use", folder.display(), tasks.join(" + "), found.join(", "))]
    AmbiguousModel {
        param: String,
        folder: PathBuf,
        tasks: Vec<String>,
        found: Vec<String>,
    },
    /// The manifest cannot be read or parsed.
    #[error("{}: {message}", file.display())]
    ManifestFile { file: PathBuf, message: String },
    /// A manifest field is missing, malformed or disagrees with the files it describes.
    #[error("{}: field `{field}`: {message}", file.display())]
    ManifestField {
        file: PathBuf,
        field: String,
        message: String,
    },
    #[error("{}: sha256 is {actual} but the manifest {} says {expected} (field `{field}`); the file is damaged or not the one the manifest describes", path.display(), manifest.display())]
    Checksum {
        manifest: PathBuf,
        field: String,
        path: PathBuf,
        expected: String,
        actual: String,
    },
    /// The ONNX file disagrees with what its manifest declares.
    #[error("{}: field `{field}` does not match {}: {message}", manifest.display(), onnx.display())]
    OnnxMismatch {
        manifest: PathBuf,
        onnx: PathBuf,
        field: String,
        message: String,
    },
    #[error("{}: onnxruntime cannot open it: {message}", path.display())]
    Session { path: PathBuf, message: String },
    #[error("execution provider `{provider}` is not available in {}: available are {}", library.display(), available.join(", "))]
    ProviderUnavailable {
        provider: String,
        library: PathBuf,
        available: Vec<String>,
    },
    #[error("{}: running the model failed: {message}", path.display())]
    Run { path: PathBuf, message: String },
    /// Input the model cannot take (wrong tensor size, an image it cannot read, ...).
    #[error("{0}")]
    Input(String),
    #[error("{}: {message}", path.display())]
    Io { path: PathBuf, message: String },
}

impl ModelError {
    pub fn io(path: impl Into<PathBuf>, error: impl std::fmt::Display) -> Self {
        Self::Io {
            path: path.into(),
            message: error.to_string(),
        }
    }

    pub(crate) fn field(
        file: impl Into<PathBuf>,
        field: impl Into<String>,
        message: impl Into<String>,
    ) -> Self {
        Self::ManifestField {
            file: file.into(),
            field: field.into(),
            message: message.into(),
        }
    }
}

impl From<ModelError> for core3d_api::OperatorError {
    fn from(error: ModelError) -> Self {
        match error {
            ModelError::Input(message) => Self::InvalidInput(message),
            ModelError::Io { path, message } => Self::File { path, message },
            other => Self::InvalidInput(other.to_string()),
        }
    }
}
