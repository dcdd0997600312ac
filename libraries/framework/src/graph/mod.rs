//! Graph files: YAML parsing with source locations, command-line overrides, validation
//! against the registry, and export to Graphviz.

mod diagnostic;
mod dot;
mod linked;
mod overrides;
mod placement;
mod spec;
mod validate;

pub use diagnostic::{Diagnostic, GraphError, Location};
pub use dot::to_dot;
pub use overrides::{apply_input_path, apply_set, parse_set, SetOverride};
pub use placement::is_key_name;
pub use spec::{parse_graph, parse_graph_file, EdgeSpec, GraphSpec, NodeSpec, ParamValue};
pub use validate::{validate, Edge, Graph, Node};
