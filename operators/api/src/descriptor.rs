//! What the framework knows of an operator kind before it builds one: ports, params, role.

use crate::error::OperatorError;
use crate::message::{Message, MessageType};
use crate::operator::NodeInstance;
use crate::params::{param_docs, parse_params, ParamDoc, ParamProblem, Params};
use serde_json::{Map, Value};
use std::path::PathBuf;
use std::sync::Arc;

/// A typed port.
#[derive(Clone, Debug)]
pub struct PortSpec {
    pub name: &'static str,
    pub message: MessageType,
    /// For inputs: whether the graph must connect it.
    pub required: bool,
    pub doc: &'static str,
}

impl PortSpec {
    /// A required input, or an output.
    pub fn of<T: Message>(name: &'static str, doc: &'static str) -> Self {
        Self {
            name,
            message: MessageType::of::<T>(),
            required: true,
            doc,
        }
    }

    /// An input the graph may leave unconnected.
    pub fn optional(mut self) -> Self {
        self.required = false;
        self
    }
}

/// What a node gets to know about its place in the graph when it is built.
#[derive(Clone, Debug)]
pub struct BuildContext {
    pub node_id: String,
    /// The run's output folder (`core3d run --out`).
    pub out_dir: PathBuf,
    /// Which replica this instance is (0-based) and how many there are.
    pub replica: u32,
    pub replicas: u32,
}

type BuildFn =
    dyn Fn(&Map<String, Value>, &BuildContext) -> Result<NodeInstance, BuildError> + Send + Sync;
type CheckFn = dyn Fn(&Map<String, Value>) -> Vec<ParamProblem> + Send + Sync;

/// Why a node could not be built.
#[derive(Debug, thiserror::Error)]
pub enum BuildError {
    #[error("{}", format_problems(.0))]
    Params(Vec<ParamProblem>),
    #[error(transparent)]
    Operator(#[from] OperatorError),
}

fn format_problems(problems: &[ParamProblem]) -> String {
    problems
        .iter()
        .map(|p| p.message.as_str())
        .collect::<Vec<_>>()
        .join("; ")
}

/// An operator kind: its name, ports, params and constructor.
#[derive(Clone)]
pub struct OperatorDescriptor {
    /// Kind name used in graph files, `family/variant` (e.g. `frame_source/replica`).
    pub kind: String,
    pub summary: String,
    pub inputs: Vec<PortSpec>,
    pub outputs: Vec<PortSpec>,
    /// Groups of optional inputs of which exactly one must be connected.
    pub exactly_one_of: Vec<Vec<&'static str>>,
    /// Whether several instances may share one input queue (stateless operators only).
    pub replicable: bool,
    /// For frame sources: the param that `core3d run --input` sets.
    pub input_path_param: Option<&'static str>,
    /// Whether this source's messages are the frames that progress and reports count.
    pub counts_frames: bool,
    pub params: Vec<ParamDoc>,
    check: Arc<CheckFn>,
    build: Arc<BuildFn>,
}

impl OperatorDescriptor {
    /// Describes an operator kind whose params are `P` and whose constructor is `build`.
    pub fn new<P, F>(kind: &str, summary: &str, build: F) -> Self
    where
        P: Params,
        F: Fn(P, &BuildContext) -> Result<NodeInstance, OperatorError> + Send + Sync + 'static,
    {
        Self {
            kind: kind.to_string(),
            summary: summary.to_string(),
            inputs: Vec::new(),
            outputs: Vec::new(),
            exactly_one_of: Vec::new(),
            replicable: false,
            input_path_param: None,
            counts_frames: false,
            params: param_docs::<P>(),
            check: Arc::new(|given| parse_params::<P>(given).err().unwrap_or_default()),
            build: Arc::new(move |given, context| {
                let params = parse_params::<P>(given).map_err(BuildError::Params)?;
                Ok(build(params, context)?)
            }),
        }
    }

    pub fn input(mut self, port: PortSpec) -> Self {
        self.inputs.push(port);
        self
    }

    pub fn output(mut self, port: PortSpec) -> Self {
        self.outputs.push(port);
        self
    }

    pub fn exactly_one_of(mut self, ports: &[&'static str]) -> Self {
        self.exactly_one_of.push(ports.to_vec());
        self
    }

    pub fn replicable(mut self) -> Self {
        self.replicable = true;
        self
    }

    /// Marks a source that reads recordings from `path_param` (what `--input` sets).
    pub fn frame_source(mut self, path_param: &'static str) -> Self {
        self.input_path_param = Some(path_param);
        self.counts_frames = true;
        self
    }

    /// Marks a source whose messages count as frames in progress and reports.
    pub fn counts_frames(mut self) -> Self {
        self.counts_frames = true;
        self
    }

    pub fn is_source(&self) -> bool {
        self.inputs.is_empty()
    }

    /// Every problem with `params`, without building anything.
    pub fn check_params(&self, params: &Map<String, Value>) -> Vec<ParamProblem> {
        (self.check)(params)
    }

    pub fn build(
        &self,
        params: &Map<String, Value>,
        context: &BuildContext,
    ) -> Result<NodeInstance, BuildError> {
        (self.build)(params, context)
    }

    pub fn input_port(&self, name: &str) -> Option<&PortSpec> {
        self.inputs.iter().find(|p| p.name == name)
    }

    pub fn output_port(&self, name: &str) -> Option<&PortSpec> {
        self.outputs.iter().find(|p| p.name == name)
    }
}
