//! One ONNX Runtime session per network and worker, checked against its manifest when opened
//! and reused for every batch.

use crate::error::ModelError;
use crate::manifest::{DType, Dim, Manifest, NetworkSpec, Task, TensorSpec};
use crate::onnxruntime::runtime;
use core3d_api::ParamDocs;
use ort::session::Session;
use ort::value::{TensorElementType, TensorRef, ValueType};
use serde::{Deserialize, Serialize};
use std::borrow::Cow;
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

/// Where the network runs.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ExecutionProvider {
    #[default]
    Cpu,
    /// NVIDIA GPUs; needs an onnxruntime library built with CUDA (`onnxruntime-gpu`).
    Cuda,
}

impl ExecutionProvider {
    pub fn name(self) -> &'static str {
        match self {
            ExecutionProvider::Cpu => "cpu",
            ExecutionProvider::Cuda => "cuda",
        }
    }
}

/// How sessions are built; model nodes expose these as params.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct SessionConfig {
    /// Threads onnxruntime uses inside one operator; 0 leaves onnxruntime's default.
    pub intra_op_threads: usize,
    pub execution_provider: ExecutionProvider,
}

impl Default for SessionConfig {
    fn default() -> Self {
        Self {
            intra_op_threads: 1,
            execution_provider: ExecutionProvider::Cpu,
        }
    }
}

/// The params every model node shares, flattened into its params: the model folder and how its
/// onnxruntime sessions run.
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize, ParamDocs)]
#[serde(default)]
pub struct SessionParams {
    /// model folder: a path, or a name under CORE3D_MODELS; empty: the one folder under
    /// CORE3D_MODELS with the networks this kind needs (its description names them)
    pub model: String,
    /// onnxruntime intra-op threads per replica (0: onnxruntime's default)
    pub intra_op_threads: usize,
    /// cpu, or cuda with an onnxruntime library built for it
    pub execution_provider: ExecutionProvider,
}

impl Default for SessionParams {
    fn default() -> Self {
        SessionParams::with_threads(SessionConfig::default().intra_op_threads)
    }
}

impl SessionParams {
    /// The default session with `intra_op_threads` threads (0: onnxruntime's default).
    pub fn with_threads(intra_op_threads: usize) -> Self {
        Self {
            model: String::new(),
            intra_op_threads,
            execution_provider: ExecutionProvider::Cpu,
        }
    }

    pub fn config(&self) -> SessionConfig {
        SessionConfig {
            intra_op_threads: self.intra_op_threads,
            execution_provider: self.execution_provider,
        }
    }
}

/// A tensor handed to a network, borrowed from the caller (no copy).
#[derive(Clone, Copy, Debug)]
pub enum TensorData<'a> {
    F32(&'a [f32]),
    I64(&'a [i64]),
    I32(&'a [i32]),
    U8(&'a [u8]),
}

impl TensorData<'_> {
    fn len(&self) -> usize {
        match self {
            TensorData::F32(v) => v.len(),
            TensorData::I64(v) => v.len(),
            TensorData::I32(v) => v.len(),
            TensorData::U8(v) => v.len(),
        }
    }

    fn dtype(&self) -> DType {
        match self {
            TensorData::F32(_) => DType::Float32,
            TensorData::I64(_) => DType::Int64,
            TensorData::I32(_) => DType::Int32,
            TensorData::U8(_) => DType::Uint8,
        }
    }
}

#[derive(Clone, Copy, Debug)]
pub struct TensorInput<'a> {
    pub shape: &'a [usize],
    pub data: TensorData<'a>,
}

/// What a network returned for one output.
#[derive(Clone, Debug, PartialEq)]
pub struct TensorOutput {
    pub name: String,
    pub shape: Vec<usize>,
    pub data: OutputData,
}

#[derive(Clone, Debug, PartialEq)]
pub enum OutputData {
    F32(Vec<f32>),
    I64(Vec<i64>),
    Bool(Vec<bool>),
}

impl TensorOutput {
    pub fn f32(&self) -> Result<&[f32], ModelError> {
        match &self.data {
            OutputData::F32(values) => Ok(values),
            _ => Err(ModelError::Input(format!(
                "output `{}` is not float32",
                self.name
            ))),
        }
    }
}

/// An open network: its session, its manifest entry, and the time spent inside `run`.
pub struct ModelSession {
    session: Session,
    spec: NetworkSpec,
    path: PathBuf,
    manifest_file: PathBuf,
    model_name: String,
    run_time: Duration,
}

impl std::fmt::Debug for ModelSession {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("ModelSession")
            .field("path", &self.path)
            .field("task", &self.spec.task)
            .finish()
    }
}

fn dtype_of(element: TensorElementType) -> Option<DType> {
    Some(match element {
        TensorElementType::Float32 => DType::Float32,
        TensorElementType::Float16 => DType::Float16,
        TensorElementType::Int64 => DType::Int64,
        TensorElementType::Int32 => DType::Int32,
        TensorElementType::Uint8 => DType::Uint8,
        TensorElementType::Bool => DType::Bool,
        _ => return None,
    })
}

impl ModelSession {
    /// Opens the `task` network of a loaded manifest: checks the file's sha256, loads the
    /// onnxruntime library (first use only), builds the session and checks the ONNX file's
    /// inputs and outputs against the manifest.
    pub fn open(
        manifest: &Manifest,
        task: Task,
        config: &SessionConfig,
    ) -> Result<Self, ModelError> {
        let spec = manifest.network(task)?.clone();
        manifest.verify_file(&spec.file)?;
        let path = manifest.path_of(&spec.file);
        let runtime = runtime()?;
        let session_error = |message: String| ModelError::Session {
            path: path.clone(),
            message,
        };
        let mut builder =
            Session::builder(&runtime.environment).map_err(|e| session_error(e.to_string()))?;
        if config.intra_op_threads > 0 {
            builder = builder
                .with_intra_threads(config.intra_op_threads)
                .map_err(|e| session_error(e.to_string()))?;
        }
        if config.execution_provider == ExecutionProvider::Cuda {
            use ort::ep::ExecutionProvider as _;
            if !ort::ep::CUDA::is_available().unwrap_or(false) {
                return Err(ModelError::ProviderUnavailable {
                    provider: "cuda".into(),
                    library: runtime.library.clone(),
                    available: runtime
                        .available_providers()
                        .iter()
                        .map(|p| p.to_string())
                        .collect(),
                });
            }
            builder = builder
                .with_execution_providers([ort::ep::CUDA::default().build().error_on_failure()])
                .map_err(|e| session_error(e.to_string()))?;
        }
        let session = builder
            .commit_from_file(&path)
            .map_err(|e| session_error(e.to_string()))?;
        let opened = Self {
            session,
            spec,
            path,
            manifest_file: manifest.file.clone(),
            model_name: manifest.name.clone(),
            run_time: Duration::ZERO,
        };
        opened.check_against_onnx()?;
        Ok(opened)
    }

    fn mismatch(&self, field: String, message: String) -> ModelError {
        ModelError::OnnxMismatch {
            manifest: self.manifest_file.clone(),
            onnx: self.path.clone(),
            field,
            message,
        }
    }

    fn check_against_onnx(&self) -> Result<(), ModelError> {
        let index = self.network_index_text();
        let sides = [
            ("inputs", &self.spec.inputs, self.session.inputs()),
            ("outputs", &self.spec.outputs, self.session.outputs()),
        ];
        for (side, declared, actual) in sides {
            let actual_names: Vec<&str> = actual.iter().map(|o| o.name()).collect();
            if side == "inputs" && declared.len() != actual.len() {
                return Err(self.mismatch(
                    format!("{index}.{side}"),
                    format!(
                        "the manifest declares {} inputs, the ONNX file has {} ({})",
                        declared.len(),
                        actual.len(),
                        actual_names.join(", ")
                    ),
                ));
            }
            for (position, spec) in declared.iter().enumerate() {
                let field = format!("{index}.{side}[{position}]");
                let Some(outlet) = actual.iter().find(|o| o.name() == spec.name) else {
                    return Err(self.mismatch(
                        format!("{field}.name"),
                        format!(
                            "no {} `{}` in the ONNX file (it has: {})",
                            &side[..side.len() - 1],
                            spec.name,
                            actual_names.join(", ")
                        ),
                    ));
                };
                let ValueType::Tensor { ty, shape, .. } = outlet.dtype() else {
                    return Err(self.mismatch(
                        format!("{field}.dtype"),
                        format!("`{}` is not a tensor in the ONNX file", spec.name),
                    ));
                };
                let onnx_dtype = dtype_of(*ty);
                if onnx_dtype != Some(spec.dtype) {
                    return Err(self.mismatch(
                        format!("{field}.dtype"),
                        format!(
                            "`{}` is {} in the manifest but {ty} in the ONNX file",
                            spec.name, spec.dtype
                        ),
                    ));
                }
                let onnx_dims: &[i64] = shape;
                if onnx_dims.len() != spec.shape.len() {
                    return Err(self.mismatch(
                        format!("{field}.shape"),
                        format!("`{}` has rank {} in the manifest ({}) but rank {} in the ONNX file ({onnx_dims:?})", spec.name, spec.shape.len(), spec.shape_text(), onnx_dims.len()),
                    ));
                }
                for (axis, (declared_dim, onnx_dim)) in spec.shape.iter().zip(onnx_dims).enumerate()
                {
                    if let Dim::Fixed(size) = declared_dim {
                        if *onnx_dim >= 0 && *onnx_dim as u64 != *size {
                            return Err(self.mismatch(
                                format!("{field}.shape[{axis}]"),
                                format!("`{}` axis {axis} is {size} in the manifest but {onnx_dim} in the ONNX file", spec.name),
                            ));
                        }
                    }
                }
            }
        }
        Ok(())
    }

    fn network_index_text(&self) -> String {
        format!("networks[{}]", self.spec.task)
    }

    pub fn spec(&self) -> &NetworkSpec {
        &self.spec
    }

    pub fn task(&self) -> Task {
        self.spec.task
    }

    /// The ONNX file.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// The manifest's model name (embeddings of different models never mix).
    pub fn model_name(&self) -> &str {
        &self.model_name
    }

    /// Total time spent inside onnxruntime's `run` since the session was opened.
    pub fn run_time(&self) -> Duration {
        self.run_time
    }

    /// Runs the network on `inputs`, given in the manifest's input order; checks each against
    /// the manifest (dtype, rank, fixed sizes, element count) first. The outputs are copied.
    pub fn run(&mut self, inputs: &[TensorInput<'_>]) -> Result<Vec<TensorOutput>, ModelError> {
        self.run_with(inputs, |views| {
            views.iter().map(OutputView::to_owned).collect()
        })
    }

    /// Runs the network and hands `consume` the outputs, in the manifest's order, borrowed
    /// from onnxruntime's buffers (no copy: SAM's full-resolution logits are read in place).
    /// Only the `run` call itself counts in [`ModelSession::run_time`].
    pub fn run_with<R>(
        &mut self,
        inputs: &[TensorInput<'_>],
        consume: impl FnOnce(&[OutputView<'_>]) -> R,
    ) -> Result<R, ModelError> {
        if inputs.len() != self.spec.inputs.len() {
            return Err(ModelError::Input(format!(
                "{} takes {} inputs, got {}",
                self.path.display(),
                self.spec.inputs.len(),
                inputs.len()
            )));
        }
        let mut values = Vec::with_capacity(inputs.len());
        for (spec, input) in self.spec.inputs.iter().zip(inputs) {
            check_input(&self.path, spec, input)?;
            let shape: Vec<i64> = input.shape.iter().map(|&d| d as i64).collect();
            let run_error = |e: ort::Error| ModelError::Run {
                path: self.path.clone(),
                message: e.to_string(),
            };
            let value: ort::session::SessionInputValue<'_> = match input.data {
                TensorData::F32(data) => TensorRef::from_array_view((shape, data))
                    .map_err(run_error)?
                    .into(),
                TensorData::I64(data) => TensorRef::from_array_view((shape, data))
                    .map_err(run_error)?
                    .into(),
                TensorData::I32(data) => TensorRef::from_array_view((shape, data))
                    .map_err(run_error)?
                    .into(),
                TensorData::U8(data) => TensorRef::from_array_view((shape, data))
                    .map_err(run_error)?
                    .into(),
            };
            values.push((Cow::Borrowed(spec.name.as_str()), value));
        }
        let path = self.path.clone();
        let run_error = |e: ort::Error| ModelError::Run {
            path: path.clone(),
            message: e.to_string(),
        };
        let started = Instant::now();
        let outputs = self.session.run(values);
        self.run_time += started.elapsed();
        let outputs = outputs.map_err(run_error)?;
        let mut views = Vec::with_capacity(self.spec.outputs.len());
        for spec in &self.spec.outputs {
            let Some(value) = outputs.get(&spec.name) else {
                return Err(ModelError::Run {
                    path: path.clone(),
                    message: format!("no output `{}`", spec.name),
                });
            };
            let (shape, data) = match spec.dtype {
                DType::Float32 => {
                    let (shape, data) = value.try_extract_tensor::<f32>().map_err(run_error)?;
                    (shape, OutputSlice::F32(data))
                }
                DType::Int64 => {
                    let (shape, data) = value.try_extract_tensor::<i64>().map_err(run_error)?;
                    (shape, OutputSlice::I64(data))
                }
                DType::Bool => {
                    let (shape, data) = value.try_extract_tensor::<bool>().map_err(run_error)?;
                    (shape, OutputSlice::Bool(data))
                }
                other => {
                    return Err(ModelError::Run {
                        path: path.clone(),
                        message: format!("output `{}`: dtype {other} is not supported", spec.name),
                    });
                }
            };
            views.push(OutputView {
                name: spec.name.as_str(),
                shape: shape.iter().map(|&d| d.max(0) as usize).collect(),
                data,
            });
        }
        Ok(consume(&views))
    }
}

/// One output, borrowed from onnxruntime for the duration of [`ModelSession::run_with`].
#[derive(Clone, Debug)]
pub struct OutputView<'a> {
    pub name: &'a str,
    pub shape: Vec<usize>,
    pub data: OutputSlice<'a>,
}

#[derive(Clone, Copy, Debug)]
pub enum OutputSlice<'a> {
    F32(&'a [f32]),
    I64(&'a [i64]),
    Bool(&'a [bool]),
}

impl<'a> OutputView<'a> {
    pub fn f32(&self) -> Result<&'a [f32], ModelError> {
        match self.data {
            OutputSlice::F32(values) => Ok(values),
            _ => Err(ModelError::Input(format!(
                "output `{}` is not float32",
                self.name
            ))),
        }
    }

    pub fn to_owned(&self) -> TensorOutput {
        TensorOutput {
            name: self.name.to_string(),
            shape: self.shape.clone(),
            data: match self.data {
                OutputSlice::F32(values) => OutputData::F32(values.to_vec()),
                OutputSlice::I64(values) => OutputData::I64(values.to_vec()),
                OutputSlice::Bool(values) => OutputData::Bool(values.to_vec()),
            },
        }
    }
}

fn check_input(path: &Path, spec: &TensorSpec, input: &TensorInput<'_>) -> Result<(), ModelError> {
    let fail = |message: String| {
        ModelError::Input(format!(
            "{}: input `{}` ({} {}): {message}",
            path.display(),
            spec.name,
            spec.dtype,
            spec.shape_text()
        ))
    };
    if input.data.dtype() != spec.dtype {
        return Err(fail(format!("got {} data", input.data.dtype())));
    }
    if input.shape.len() != spec.shape.len() {
        return Err(fail(format!("got shape {:?}", input.shape)));
    }
    for (axis, (dim, &size)) in spec.shape.iter().zip(input.shape).enumerate() {
        if let Dim::Fixed(fixed) = dim {
            if *fixed != size as u64 {
                return Err(fail(format!(
                    "got shape {:?}: axis {axis} must be {fixed}",
                    input.shape
                )));
            }
        }
    }
    let elements: usize = input.shape.iter().product();
    if elements != input.data.len() || elements == 0 {
        return Err(fail(format!(
            "shape {:?} needs {elements} values, got {}",
            input.shape,
            input.data.len()
        )));
    }
    Ok(())
}
