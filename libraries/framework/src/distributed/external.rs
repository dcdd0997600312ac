//! `operator: external/process` (formerly `external`): a node that runs outside core3d, in another process that speaks the
//! distributed protocol (the Python package in `python/`, or any other language). The graph
//! declares its ports and their message types in its params, so validation checks its wiring
//! like any built-in kind's; it is placed on a machine of its own, and every edge to or from it
//! is a remote stream (`docs/distributed.md`).

use core3d_api::{
    MessageTypes, OperatorDescriptor, OperatorError, ParamDocs, ParamProblem, Params, PortSpec,
};
use serde::{Deserialize, Serialize};
use serde_json::{Map, Value};
use std::collections::{BTreeMap, BTreeSet};
use std::sync::{Mutex, OnceLock};

pub const KIND: &str = "external/process";

#[derive(Clone, Debug, Default, Serialize, Deserialize, ParamDocs)]
#[serde(default, deny_unknown_fields)]
pub struct ExternalParams {
    /// input ports and their message types, e.g. {frames: core3d.Frame}
    pub inputs: BTreeMap<String, String>,
    /// output ports and their message types, e.g. {masks: core3d.MaskSet}
    pub outputs: BTreeMap<String, String>,
    /// free-form settings handed to the external operator (core3d does not read them)
    pub config: Map<String, Value>,
}

impl Params for ExternalParams {}

/// The kind as listed by `core3d operators`; each node gets its own ports from [`configure`].
pub fn descriptor() -> OperatorDescriptor {
    OperatorDescriptor::new::<ExternalParams, _>(
        KIND,
        "A node run by another process (e.g. a Python operator, python/README.md) on its own machine; its ports and their message types are declared in params",
        |_, context| {
            Err(OperatorError::invalid(format!(
                "node `{}` is external: core3d does not run it. Run the graph with one `core3d run --machine NAME` per core3d machine and start the external operator for its machine (python/README.md)",
                context.node_id
            )))
        },
    )
    .external_process()
    .ports_from_params(configure)
    .formerly("external")
}

/// Port names become `&'static str` like those of built-in kinds; each distinct name is
/// allocated once per process.
fn intern(name: &str) -> &'static str {
    static NAMES: OnceLock<Mutex<BTreeSet<&'static str>>> = OnceLock::new();
    let mut names = NAMES
        .get_or_init(Default::default)
        .lock()
        .unwrap_or_else(|poison| poison.into_inner());
    if let Some(known) = names.get(name) {
        return known;
    }
    let leaked: &'static str = Box::leak(name.to_string().into_boxed_str());
    names.insert(leaked);
    leaked
}

fn ports(
    declared: &BTreeMap<String, String>,
    param: &str,
    types: &MessageTypes,
    problems: &mut Vec<ParamProblem>,
) -> Vec<PortSpec> {
    let mut ports = Vec::new();
    for (name, type_name) in declared {
        if !crate::graph::is_key_name(name) {
            problems.push(ParamProblem::new(
                param,
                format!("port name `{name}` is part of key expressions: use letters, digits, `_`, `-` or `.`"),
            ));
            continue;
        }
        let Some(message) = types.get(type_name.as_str()) else {
            let known: Vec<&str> = types.keys().copied().collect();
            problems.push(ParamProblem::new(
                param,
                format!(
                    "port `{name}`: unknown message type `{type_name}`; known types: {}",
                    known.join(", ")
                ),
            ));
            continue;
        };
        ports.push(PortSpec {
            name: intern(name),
            message: *message,
            required: true,
            doc: "declared by the graph",
        });
    }
    ports
}

/// The descriptor of one external node: `generic` with the ports its params declare.
pub fn configure(
    generic: &OperatorDescriptor,
    params: &Map<String, Value>,
    types: &MessageTypes,
) -> Result<OperatorDescriptor, Vec<ParamProblem>> {
    let parsed: ExternalParams = core3d_api::params::parse_params(params)?;
    let mut problems = Vec::new();
    let inputs = ports(&parsed.inputs, "inputs", types, &mut problems);
    let outputs = ports(&parsed.outputs, "outputs", types, &mut problems);
    if parsed.inputs.is_empty() {
        problems.push(ParamProblem::new(
            "inputs",
            "an external node needs at least one input port (external sources are not supported)",
        ));
    }
    if !problems.is_empty() {
        return Err(problems);
    }
    let mut descriptor = generic.clone();
    descriptor.inputs = inputs;
    descriptor.outputs = outputs;
    Ok(descriptor)
}

#[cfg(test)]
mod tests {
    use super::*;
    use core3d_api::MessageType;

    fn types() -> MessageTypes {
        [
            MessageType::of::<core3d_api::Frame>(),
            MessageType::of::<core3d_api::MaskSet>(),
        ]
        .into_iter()
        .map(|t| (t.name, t))
        .collect()
    }

    fn params(json: &str) -> Map<String, Value> {
        serde_json::from_str(json).unwrap()
    }

    fn problems_of(result: Result<OperatorDescriptor, Vec<ParamProblem>>) -> Vec<ParamProblem> {
        match result {
            Ok(descriptor) => panic!("`{}` was accepted", descriptor.kind),
            Err(problems) => problems,
        }
    }

    #[test]
    fn declared_ports_get_the_registered_message_types() {
        let types = types();
        let generic = &descriptor();
        let descriptor = configure(
            generic,
            &params(r#"{"inputs": {"frames": "core3d.Frame"}, "outputs": {"masks": "core3d.MaskSet"}, "config": {"band_m": 0.5}}"#),
            &types,
        )
        .unwrap();
        assert_eq!(descriptor.inputs.len(), 1);
        assert_eq!(descriptor.inputs[0].name, "frames");
        assert_eq!(descriptor.inputs[0].message.name, "core3d.Frame");
        assert_eq!(descriptor.outputs[0].name, "masks");
        assert_eq!(descriptor.outputs[0].message.name, "core3d.MaskSet");
        assert!(!descriptor.replicable);
        assert_eq!(descriptor.process, core3d_api::Process::External);
    }

    #[test]
    fn unknown_types_bad_port_names_and_no_inputs_are_problems() {
        let types = types();
        let generic = &descriptor();
        let problems = problems_of(configure(
            generic,
            &params(r#"{"inputs": {"a/b": "core3d.Frame"}, "outputs": {"masks": "core3d.Masks"}}"#),
            &types,
        ));
        let text: Vec<&str> = problems.iter().map(|p| p.message.as_str()).collect();
        assert!(text[0].contains("port name `a/b`"), "{text:?}");
        assert!(
            text[1].contains("unknown message type `core3d.Masks`")
                && text[1].contains("core3d.MaskSet"),
            "{text:?}"
        );
        let none = problems_of(configure(generic, &params(r#"{"outputs": {}}"#), &types));
        assert!(none[0].message.contains("at least one input"), "{none:?}");
        let unknown = problems_of(configure(generic, &params(r#"{"ports": {}}"#), &types));
        assert!(unknown[0].message.contains("unknown param `ports`"));
    }

    #[test]
    fn a_port_name_is_allocated_once() {
        assert!(std::ptr::eq(intern("frames_x"), intern("frames_x")));
    }
}
