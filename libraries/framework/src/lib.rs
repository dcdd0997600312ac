//! The core3d framework: graph files ([`graph`]), the operator registry ([`registry`]), the
//! threaded runtime ([`runtime`]) and, with the `distributed` feature, runs spread over
//! machines ([`distributed`]).
//!
//! It knows operators only through their descriptors (`core3d_api`): this crate depends on no
//! operator crate, so Cargo guarantees that the runtime never names an operator kind. The
//! built-in kinds are listed by the `core3d` binary crate.

#[cfg(feature = "distributed")]
pub mod distributed;
pub mod graph;
pub mod registry;
pub mod runtime;

pub use core3d_api as api;
pub use graph::{Diagnostic, Graph, GraphError};
pub use registry::Registry;
pub use runtime::{run, RunError, RunOptions, RunReport};
