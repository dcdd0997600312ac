//! core3d's integration tests as one test binary: each module used to be a binary of its own
//! that linked the whole workspace. Shared helpers are in `common`, `distributed_support` and
//! the `core3d-test-support` crate.

mod common;
mod distributed_support;

mod cli;
mod distributed;
mod distributed_netns;
mod distributed_python;
mod interrupt;
mod llm_server;
mod map_reference;
mod models_cli;
mod output;
mod paper_graphs;
mod prompt_angles;
mod query;
mod recording;
mod replica_geometry;
mod runtime;
mod semantic_weight_graph;
mod synth_sr3d;
mod synthetic;
mod tidy;
mod validation;
