use super::validate::Graph;
use std::fmt::Write;

/// The graph in Graphviz DOT: one box per node (id, kind, replicas), one labelled edge per
/// connection with its message type.
pub fn to_dot(graph: &Graph) -> String {
    let mut dot = String::new();
    let _ = writeln!(dot, "digraph \"{}\" {{", escape(&graph.name));
    let _ = writeln!(
        dot,
        "  rankdir=LR;\n  node [shape=box, fontname=\"monospace\"];"
    );
    for node in &graph.nodes {
        let replicas = if node.replicas > 1 {
            format!("\\nx{}", node.replicas)
        } else {
            String::new()
        };
        let _ = writeln!(
            dot,
            "  \"{}\" [label=\"{}\\n{}{}\"];",
            escape(&node.id),
            escape(&node.id),
            escape(&node.descriptor.kind),
            replicas
        );
    }
    for edge in &graph.edges {
        let from = &graph.nodes[edge.from];
        let to = &graph.nodes[edge.to];
        let output = &from.descriptor.outputs[edge.from_port];
        let input = &to.descriptor.inputs[edge.to_port];
        let _ = writeln!(
            dot,
            "  \"{}\" -> \"{}\" [label=\"{} -> {}\\n{}\"];",
            escape(&from.id),
            escape(&to.id),
            output.name,
            input.name,
            output.message.name
        );
    }
    dot.push_str("}\n");
    dot
}

fn escape(text: &str) -> String {
    text.replace('\\', "\\\\").replace('"', "\\\"")
}
