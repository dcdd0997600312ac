//! What the framework knows of an operator kind before it builds one: ports, params, role.

use crate::error::OperatorError;
use crate::message::{Message, MessageType};
use crate::operator::NodeInstance;
use crate::params::{param_docs, parse_params, ParamDoc, ParamProblem, Params};
use crate::ports::{OutPort, Output};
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

/// What a node gets to know about its place in the graph when it is built, and where it gets
/// the handles of its output ports ([`BuildContext::output`]).
#[derive(Clone, Debug)]
pub struct BuildContext {
    pub node_id: String,
    /// The run's output folder (`core3d run --out`).
    pub out_dir: PathBuf,
    /// Which replica this instance is (0-based) and how many there are.
    pub replica: u32,
    pub replicas: u32,
    /// The output ports of the descriptor being built (set by [`OperatorDescriptor::build`]).
    outputs: Vec<PortSpec>,
}

impl BuildContext {
    pub fn new(
        node_id: impl Into<String>,
        out_dir: impl Into<PathBuf>,
        replica: u32,
        replicas: u32,
    ) -> Self {
        Self {
            node_id: node_id.into(),
            out_dir: out_dir.into(),
            replica,
            replicas,
            outputs: Vec::new(),
        }
    }

    /// The handle of output `port`: the node's descriptor must declare it, with message type
    /// `T`. A node that would send on a port it did not declare fails here, when the graph is
    /// built, instead of at its first message; and sending through the handle needs no lookup
    /// by name.
    pub fn output<T: Message>(&self, port: OutPort<T>) -> Result<Output<T>, OperatorError> {
        let found = self
            .outputs
            .iter()
            .position(|spec| spec.name == port.name());
        match found {
            Some(index) if self.outputs[index].message.name == T::NAME => {
                Ok(Output::new(index, port.name()))
            }
            // The runtime names the node around this message.
            Some(index) => Err(OperatorError::invalid(format!(
                "it takes output `{}` as {} but its kind declares it as {}",
                port.name(),
                T::NAME,
                self.outputs[index].message.name
            ))),
            None => Err(OperatorError::invalid(format!(
                "it takes output `{}`, which its kind does not declare",
                port.name()
            ))),
        }
    }
}

type BuildFn =
    dyn Fn(&Map<String, Value>, &BuildContext) -> Result<NodeInstance, BuildError> + Send + Sync;
type CheckFn = dyn Fn(&Map<String, Value>) -> Vec<ParamProblem> + Send + Sync;
type PortsFn = dyn Fn(
        &OperatorDescriptor,
        &Map<String, Value>,
        &MessageTypes,
    ) -> Result<OperatorDescriptor, Vec<ParamProblem>>
    + Send
    + Sync;

/// Every message type some registered kind reads or writes, by name: what a kind whose ports
/// come from its params may name.
pub type MessageTypes = std::collections::BTreeMap<&'static str, MessageType>;

/// A param a node shares with another node of the same graph: the follower takes the leader's
/// value when it sets none, and a different value is an error naming both nodes.
#[derive(Clone, Debug)]
pub struct ParamLink {
    /// The follower's param.
    pub param: &'static str,
    /// The kind whose nodes lead, and their param.
    pub leader_kind: &'static str,
    pub leader_param: &'static str,
    /// Why the two must agree, for the error message.
    pub why: &'static str,
}

/// Where a node runs.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum Process {
    /// In a core3d process, on a thread of the runtime.
    #[default]
    Core3d,
    /// In a process core3d does not start (a Python operator): it needs a machine of its own,
    /// runs as one instance, and every edge to or from it is a remote stream.
    External,
}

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
    /// Where a node of this kind runs.
    pub process: Process,
    /// Params this kind takes from another node of the graph.
    pub links: Vec<ParamLink>,
    /// Earlier names of this kind: graphs that use one still work, with a warning.
    pub former_names: Vec<&'static str>,
    check: Arc<CheckFn>,
    build: Arc<BuildFn>,
    /// For kinds whose ports are declared by each node's params (see [`Self::ports_from_params`]).
    ports: Option<Arc<PortsFn>>,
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
            process: Process::Core3d,
            links: Vec::new(),
            former_names: Vec::new(),
            ports: None,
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

    /// Declares that this kind's `link.param` follows `link.leader_param` of the graph's
    /// `link.leader_kind` nodes (see [`ParamLink`]).
    pub fn follows(mut self, link: ParamLink) -> Self {
        self.links.push(link);
        self
    }

    /// An earlier name of this kind, still accepted in graph files (with a warning).
    pub fn formerly(mut self, name: &'static str) -> Self {
        self.former_names.push(name);
        self
    }

    /// Marks a kind whose nodes run in a process core3d does not start.
    pub fn external_process(mut self) -> Self {
        self.process = Process::External;
        self
    }

    /// Each node of this kind declares its ports in its params: `configure` turns the kind's
    /// descriptor and one node's params into that node's descriptor (its ports filled in), or
    /// the problems with those params. Validation calls it in place of [`Self::check_params`].
    pub fn ports_from_params<F>(mut self, configure: F) -> Self
    where
        F: Fn(
                &OperatorDescriptor,
                &Map<String, Value>,
                &MessageTypes,
            ) -> Result<OperatorDescriptor, Vec<ParamProblem>>
            + Send
            + Sync
            + 'static,
    {
        self.ports = Some(Arc::new(configure));
        self
    }

    /// This node's descriptor and the problems with its params. A kind's own descriptor is
    /// returned even when its params have problems (so the node's wiring is still checked);
    /// for a kind whose ports come from its params, there is none until they parse.
    pub fn for_node(
        &self,
        params: &Map<String, Value>,
        types: &MessageTypes,
    ) -> (
        Option<std::borrow::Cow<'_, OperatorDescriptor>>,
        Vec<ParamProblem>,
    ) {
        match &self.ports {
            Some(configure) => match configure(self, params, types) {
                Ok(node) => (Some(std::borrow::Cow::Owned(node)), Vec::new()),
                Err(problems) => (None, problems),
            },
            None => (
                Some(std::borrow::Cow::Borrowed(self)),
                self.check_params(params),
            ),
        }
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
        let context = BuildContext {
            outputs: self.outputs.clone(),
            ..context.clone()
        };
        (self.build)(params, &context)
    }

    pub fn input_port(&self, name: &str) -> Option<&PortSpec> {
        self.inputs.iter().find(|p| p.name == name)
    }

    pub fn output_port(&self, name: &str) -> Option<&PortSpec> {
        self.outputs.iter().find(|p| p.name == name)
    }
}
