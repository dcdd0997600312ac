//! The core3d model layer and its operators.
//!
//! A model is a folder with ONNX file(s) and a `model.yaml` [`manifest`]; [`folder`] finds it
//! from a node's param or `CORE3D_MODELS`; [`session`] opens one checked ONNX Runtime session per
//! network and worker; [`onnxruntime`] loads the onnxruntime shared library on first use only, so
//! that graphs without model nodes never need it.

pub mod classes;
pub mod clip;
pub mod doctor;
pub mod error;
pub mod folder;
pub mod manifest;
pub mod onnxruntime;
pub mod ops;
pub mod probe;
pub mod resample;
pub mod sam;
pub mod session;

pub use error::{ModelError, SETUP_COMMAND};
pub use folder::{list_model_folders, resolve_model_folder, MODELS_ENV};
pub use manifest::{
    DType, Dim, FileEntry, Manifest, NetworkSpec, Task, TensorSpec, TokenizerKind, TokenizerSpec,
};
pub use onnxruntime::{find_library, runtime, OrtRuntime};
pub use session::{
    ExecutionProvider, ModelSession, OutputData, SessionConfig, SessionParams, TensorData,
    TensorInput, TensorOutput,
};

use core3d_api::OperatorDescriptor;

/// Every model operator kind, for the registry.
pub fn descriptors() -> Vec<OperatorDescriptor> {
    let mut all = ops::descriptors();
    all.extend(sam::descriptors());
    all
}
