//! The table from operator kind name to descriptor. The `core3d` binary fills it with the
//! built-in kinds (`core3d::builtin::registry`); user crates add their own with
//! [`Registry::register`].

use core3d_api::{MessageTypes, OperatorDescriptor};
use std::collections::BTreeMap;

#[derive(Clone, Default)]
pub struct Registry {
    kinds: BTreeMap<String, OperatorDescriptor>,
    /// A kind's former name -> its name.
    former: BTreeMap<String, String>,
}

#[derive(Debug, thiserror::Error)]
#[error("operator kind `{0}` is registered twice (as a name or a former name)")]
pub struct DuplicateKind(pub String);

impl Registry {
    /// An empty registry.
    pub fn new() -> Self {
        Self::default()
    }

    /// Adds a kind, and its former names as aliases. A name (or former name) that is already
    /// taken is refused.
    pub fn register(&mut self, descriptor: OperatorDescriptor) -> Result<(), DuplicateKind> {
        let taken = |name: &str| self.kinds.contains_key(name) || self.former.contains_key(name);
        if let Some(name) = std::iter::once(descriptor.kind.as_str())
            .chain(descriptor.former_names.iter().copied())
            .find(|name| taken(name))
        {
            return Err(DuplicateKind(name.to_string()));
        }
        for former in &descriptor.former_names {
            self.former
                .insert(former.to_string(), descriptor.kind.clone());
        }
        self.kinds.insert(descriptor.kind.clone(), descriptor);
        Ok(())
    }

    /// The kind named `kind`, or the kind that `kind` is a former name of.
    pub fn get(&self, kind: &str) -> Option<&OperatorDescriptor> {
        self.kinds
            .get(kind)
            .or_else(|| self.former.get(kind).and_then(|name| self.kinds.get(name)))
    }

    /// The current name of a kind that `kind` is a former name of.
    pub fn renamed(&self, kind: &str) -> Option<&str> {
        self.former.get(kind).map(String::as_str)
    }

    /// All kinds, sorted by name.
    pub fn kinds(&self) -> impl Iterator<Item = &OperatorDescriptor> {
        self.kinds.values()
    }

    /// Every message type some registered kind reads or writes, by name.
    pub fn message_types(&self) -> MessageTypes {
        self.kinds()
            .flat_map(|d| d.inputs.iter().chain(&d.outputs))
            .map(|port| (port.message.name, port.message))
            .collect()
    }

    pub fn kind_names(&self) -> Vec<&str> {
        self.kinds.keys().map(String::as_str).collect()
    }
}

fn format_default(value: &serde_json::Value) -> String {
    match value {
        serde_json::Value::String(text) if text.is_empty() => "\"\"".to_string(),
        serde_json::Value::String(text) => text.clone(),
        // Params are mostly f32: print the shortest form that reads back as the same f32.
        serde_json::Value::Number(number) if number.is_f64() => {
            let value = number.as_f64().unwrap_or_default();
            if (value as f32) as f64 == value {
                format!("{}", value as f32)
            } else {
                value.to_string()
            }
        }
        other => other.to_string(),
    }
}

/// A human-readable listing of the kinds whose name contains `filter`.
pub fn describe(registry: &Registry, filter: Option<&str>) -> String {
    use std::fmt::Write;
    let mut text = String::new();
    for descriptor in registry
        .kinds()
        .filter(|d| filter.is_none_or(|f| d.kind.contains(f)))
    {
        let _ = writeln!(text, "{}\n  {}", descriptor.kind, descriptor.summary);
        let role = if descriptor.is_source() {
            "source"
        } else if descriptor.replicable {
            "stateless (replicas allowed)"
        } else {
            "stateful (no replicas)"
        };
        let _ = writeln!(text, "  role: {role}");
        for port in &descriptor.inputs {
            let need = if port.required { "" } else { ", optional" };
            let _ = writeln!(
                text,
                "  input  {} ({}{need}): {}",
                port.name, port.message.name, port.doc
            );
        }
        for group in &descriptor.exactly_one_of {
            let _ = writeln!(text, "  connect exactly one of: {}", group.join(", "));
        }
        for port in &descriptor.outputs {
            let _ = writeln!(
                text,
                "  output {} ({}): {}",
                port.name, port.message.name, port.doc
            );
        }
        if descriptor.params.is_empty() {
            let _ = writeln!(text, "  params: none");
        } else {
            let _ = writeln!(text, "  params:");
            let width = descriptor
                .params
                .iter()
                .map(|p| p.name.len())
                .max()
                .unwrap_or(0);
            for param in &descriptor.params {
                let _ = writeln!(
                    text,
                    "    {:<width$}  = {:<8}  {}",
                    param.name,
                    format_default(&param.default),
                    param.doc
                );
            }
        }
        text.push('\n');
    }
    text
}

/// A listing of a validated graph: nodes in run order with their wiring.
pub fn describe_graph(graph: &crate::graph::Graph) -> String {
    use std::fmt::Write;
    let mut text = format!("graph {} ({})\n", graph.name, graph.file.display());
    for (index, node) in graph.nodes.iter().enumerate() {
        let replicas = if node.replicas > 1 {
            format!(" x{}", node.replicas)
        } else {
            String::new()
        };
        let _ = writeln!(text, "  {} [{}]{replicas}", node.id, node.descriptor.kind);
        for edge in graph.edges.iter().filter(|e| e.to == index) {
            let from = &graph.nodes[edge.from];
            let _ = writeln!(
                text,
                "    {} <- {}/{} ({})",
                node.descriptor.inputs[edge.to_port].name,
                from.id,
                from.descriptor.outputs[edge.from_port].name,
                from.descriptor.outputs[edge.from_port].message.name
            );
        }
    }
    text
}
