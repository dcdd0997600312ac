//! core3d: a dataflow framework that turns RGB-D video into an open-vocabulary 3D object map.
//!
//! This crate is the framework: graph files ([`graph`]), the operator registry ([`registry`])
//! and the threaded runtime ([`runtime`]). It knows operators only through their descriptors
//! (`core3d_api`); the built-in operators live in `core3d_operators` and are linked by the
//! binary and by [`registry::Registry::builtin`].

pub mod bench;
pub mod cli;
pub mod eval;
pub mod graph;
pub mod mask_preview;
pub mod recording;
pub mod registry;
pub mod render;
pub mod runtime;
pub mod synth;

pub use core3d_api as api;
pub use graph::{Diagnostic, Graph, GraphError};
pub use registry::Registry;
pub use runtime::{run, RunError, RunOptions, RunReport};
