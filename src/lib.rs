//! The `core3d` tools on top of the libraries: the command line (`cli`), benchmarks, evaluation,
//! synthetic ground truth, rendering, and the list of built-in operator kinds ([`builtin`]).
//!
//! The framework itself is `core3d-framework`, re-exported here (graphs, registry, runtime,
//! distributed runs) so that tests and examples can say `core3d::graph`.

pub mod bench;
pub mod builtin;
pub mod cli;
#[cfg(all(feature = "models", feature = "query"))]
pub mod clip_text_embedder;
pub mod eval;
pub mod render;
pub mod synth;

#[cfg(feature = "distributed")]
pub use core3d_framework::distributed;
pub use core3d_framework::{
    api, graph, registry, run, runtime, Diagnostic, Graph, GraphError, Registry, RunError,
    RunOptions, RunReport,
};
