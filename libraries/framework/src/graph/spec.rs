//! The graph file as written: nodes with their params and wiring, each with its place in the
//! file. Nothing here knows operators; `validate` checks the spec against the registry.

use super::diagnostic::{Diagnostic, GraphError, Location};
use serde::Deserialize;
use serde_json::Value;
use serde_saphyr::Spanned;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawGraph {
    #[serde(default)]
    name: Option<String>,
    #[serde(default)]
    description: Option<String>,
    #[serde(default)]
    channel_capacity: Option<Spanned<usize>>,
    #[serde(default)]
    machines: Option<Vec<String>>,
    nodes: Vec<Spanned<RawNode>>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawNode {
    id: Spanned<String>,
    operator: Spanned<String>,
    #[serde(default)]
    params: Option<BTreeMap<String, Spanned<Value>>>,
    #[serde(default)]
    inputs: Option<BTreeMap<String, Spanned<String>>>,
    #[serde(default)]
    replicas: Option<Spanned<RawReplicas>>,
    #[serde(default)]
    machine: Option<Spanned<String>>,
}

/// `replicas: 3`, or workers spread over machines: `replicas: {gpu1: 2, gpu2: 1}`.
#[derive(Deserialize)]
#[serde(untagged)]
enum RawReplicas {
    Count(u32),
    Spread(BTreeMap<String, u32>),
}

/// A param value and where it was written (or `Location::default()` when set from code or the
/// command line).
#[derive(Clone, Debug, PartialEq)]
pub struct ParamValue {
    pub value: Value,
    pub location: Location,
}

/// One input wiring: `port: node/output`.
#[derive(Clone, Debug, PartialEq)]
pub struct EdgeSpec {
    pub port: String,
    pub from: String,
    pub location: Location,
}

/// One node as declared.
#[derive(Clone, Debug, PartialEq)]
pub struct NodeSpec {
    pub id: String,
    pub operator: String,
    pub params: BTreeMap<String, ParamValue>,
    pub inputs: Vec<EdgeSpec>,
    pub replicas: u32,
    /// Workers per machine when `replicas` is a map (then `replicas` is their sum).
    pub replicas_by_machine: Vec<(String, u32)>,
    pub machine: Option<String>,
    pub machine_location: Location,
    pub location: Location,
    pub operator_location: Location,
    pub replicas_location: Location,
}

impl NodeSpec {
    /// A node built in code.
    pub fn new(id: &str, operator: &str) -> Self {
        Self {
            id: id.to_string(),
            operator: operator.to_string(),
            params: BTreeMap::new(),
            inputs: Vec::new(),
            replicas: 1,
            replicas_by_machine: Vec::new(),
            machine: None,
            machine_location: Location::default(),
            location: Location::default(),
            operator_location: Location::default(),
            replicas_location: Location::default(),
        }
    }

    pub fn param(mut self, name: &str, value: impl Into<Value>) -> Self {
        self.params.insert(
            name.to_string(),
            ParamValue {
                value: value.into(),
                location: Location::default(),
            },
        );
        self
    }

    /// Wires input `port` to `from` (`node/output`).
    pub fn input(mut self, port: &str, from: &str) -> Self {
        self.inputs.push(EdgeSpec {
            port: port.to_string(),
            from: from.to_string(),
            location: Location::default(),
        });
        self
    }

    pub fn replicas(mut self, replicas: u32) -> Self {
        self.replicas = replicas;
        self
    }
}

/// A whole graph as declared.
#[derive(Clone, Debug, PartialEq)]
pub struct GraphSpec {
    /// The file it came from (a label such as `<code>` for graphs built in code).
    pub file: PathBuf,
    pub name: Option<String>,
    pub description: Option<String>,
    pub channel_capacity: Option<usize>,
    /// The machines nodes may be placed on (`machine:`); empty when the file lists none.
    pub machines: Vec<String>,
    pub nodes: Vec<NodeSpec>,
}

impl GraphSpec {
    /// An empty graph built in code.
    pub fn new(name: &str) -> Self {
        Self {
            file: PathBuf::from(format!("<{name}>")),
            name: Some(name.to_string()),
            description: None,
            channel_capacity: None,
            machines: Vec::new(),
            nodes: Vec::new(),
        }
    }

    pub fn node(mut self, node: NodeSpec) -> Self {
        self.nodes.push(node);
        self
    }

    pub fn find(&self, id: &str) -> Option<&NodeSpec> {
        self.nodes.iter().find(|n| n.id == id)
    }
}

/// Reads and parses a graph file.
pub fn parse_graph_file(path: &Path) -> Result<GraphSpec, GraphError> {
    let text = std::fs::read_to_string(path).map_err(|source| GraphError::Read {
        path: path.to_path_buf(),
        source,
    })?;
    parse_graph(&text, path)
}

/// Parses graph YAML; `file` names it in diagnostics.
pub fn parse_graph(text: &str, file: &Path) -> Result<GraphSpec, GraphError> {
    let raw: RawGraph = serde_saphyr::from_str(text)
        .map_err(|error| GraphError::Invalid(vec![syntax_diagnostic(file, &error.to_string())]))?;
    let nodes = raw
        .nodes
        .into_iter()
        .map(|spanned| {
            let location = Location::from_saphyr(&spanned.referenced);
            let node = spanned.value;
            NodeSpec {
                id: node.id.value,
                operator: node.operator.value,
                params: node
                    .params
                    .unwrap_or_default()
                    .into_iter()
                    .map(|(name, value)| {
                        (
                            name,
                            ParamValue {
                                location: Location::from_saphyr(&value.referenced),
                                value: value.value,
                            },
                        )
                    })
                    .collect(),
                inputs: node
                    .inputs
                    .unwrap_or_default()
                    .into_iter()
                    .map(|(port, from)| EdgeSpec {
                        port,
                        location: Location::from_saphyr(&from.referenced),
                        from: from.value,
                    })
                    .collect(),
                replicas: match node.replicas.as_ref().map(|r| &r.value) {
                    None => 1,
                    Some(RawReplicas::Count(count)) => *count,
                    Some(RawReplicas::Spread(spread)) => spread
                        .values()
                        .fold(0u32, |total, n| total.saturating_add(*n)),
                },
                replicas_by_machine: match node.replicas.as_ref().map(|r| &r.value) {
                    Some(RawReplicas::Spread(spread)) => {
                        spread.iter().map(|(m, n)| (m.clone(), *n)).collect()
                    }
                    _ => Vec::new(),
                },
                replicas_location: node
                    .replicas
                    .as_ref()
                    .map(|r| Location::from_saphyr(&r.referenced))
                    .unwrap_or_default(),
                machine_location: node
                    .machine
                    .as_ref()
                    .map(|m| Location::from_saphyr(&m.referenced))
                    .unwrap_or_default(),
                machine: node.machine.map(|m| m.value),
                operator_location: Location::from_saphyr(&node.operator.referenced),
                location,
            }
        })
        .collect();
    Ok(GraphSpec {
        file: file.to_path_buf(),
        name: raw.name,
        description: raw.description,
        channel_capacity: raw.channel_capacity.map(|c| c.value),
        machines: raw.machines.unwrap_or_default(),
        nodes,
    })
}

/// Turns a YAML or structure error into a diagnostic, pulling out its line and column.
fn syntax_diagnostic(file: &Path, message: &str) -> Diagnostic {
    let location = find_line_column(message).unwrap_or_default();
    Diagnostic {
        file: file.to_path_buf(),
        location,
        node: None,
        message: message.lines().next().unwrap_or(message).to_string(),
    }
}

fn find_line_column(message: &str) -> Option<Location> {
    let at = message.find("line ")?;
    let rest = &message[at + 5..];
    let line: u64 = rest
        .chars()
        .take_while(|c| c.is_ascii_digit())
        .collect::<String>()
        .parse()
        .ok()?;
    let column = rest
        .find("column ")
        .and_then(|c| {
            rest[c + 7..]
                .chars()
                .take_while(|c| c.is_ascii_digit())
                .collect::<String>()
                .parse()
                .ok()
        })
        .unwrap_or(0);
    Some(Location { line, column })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn nodes_params_and_inputs_carry_their_lines() {
        let yaml = "name: demo\nnodes:\n  - id: a\n    operator: x/y\n    params:\n      eps: 0.5\n      path: data\n  - id: b\n    operator: x/z\n    inputs:\n      in: a/out\n    replicas: 3\n";
        let spec = parse_graph(yaml, Path::new("g.yaml")).unwrap();
        assert_eq!(spec.nodes.len(), 2);
        let a = &spec.nodes[0];
        assert_eq!(a.location.line, 3);
        assert_eq!(a.operator_location.line, 4);
        assert_eq!(a.params["eps"].value, serde_json::json!(0.5));
        assert_eq!(a.params["eps"].location.line, 6);
        assert_eq!(a.params["path"].value, serde_json::json!("data"));
        let b = &spec.nodes[1];
        assert_eq!(b.inputs[0].from, "a/out");
        assert_eq!(b.inputs[0].location.line, 11);
        assert_eq!(b.replicas, 3);
    }

    #[test]
    fn syntax_errors_name_the_file_and_line() {
        let err = parse_graph(
            "nodes:\n  - id: a\n    operator: [\n",
            Path::new("bad.yaml"),
        )
        .unwrap_err();
        let diagnostics = err.diagnostics();
        assert_eq!(diagnostics.len(), 1);
        assert!(
            diagnostics[0].to_string().starts_with("bad.yaml:"),
            "{}",
            diagnostics[0]
        );
    }

    #[test]
    fn unknown_node_fields_are_rejected() {
        let err =
            parse_graph("nodes:\n  - id: a\n    operater: x\n", Path::new("g.yaml")).unwrap_err();
        assert!(err.to_string().contains("operater"), "{err}");
    }
}
