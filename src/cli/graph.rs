//! `core3d validate`, `core3d operators`, `core3d graph`, and the loading of a graph file with
//! its `--set` and `--input` overrides that every subcommand shares.

use anyhow::Result;
use core3d_framework::graph::{self, GraphError, GraphSpec};
use core3d_framework::{registry, Diagnostic, Graph, Registry};
use std::path::{Path, PathBuf};
use std::process::ExitCode;

#[derive(clap::Args, Clone, Debug)]
pub struct ValidateArgs {
    pub file: PathBuf,
    /// Overrides a param before checking: NODE.PARAM=VALUE.
    #[arg(long = "set", value_name = "NODE.PARAM=VALUE")]
    pub sets: Vec<String>,
}

#[derive(clap::Args, Clone, Debug)]
pub struct OperatorsArgs {
    /// Show only kinds whose name contains this text.
    pub filter: Option<String>,
}

#[derive(clap::Args, Clone, Debug)]
pub struct GraphArgs {
    pub file: PathBuf,
    /// Graphviz DOT output (render with `dot -Tsvg`).
    #[arg(long)]
    pub dot: bool,
}

/// Parses and validates `file` with the `--set` overrides `sets` and, for its frame source,
/// the `--input` path; every problem is collected into one [`GraphError`].
pub fn load(
    file: &Path,
    registry: &Registry,
    sets: &[String],
    input: Option<&str>,
) -> Result<Graph, GraphError> {
    let mut spec: GraphSpec = graph::parse_graph_file(file)?;
    let mut problems = Vec::new();
    let mut overrides = Vec::new();
    for text in sets {
        match graph::parse_set(text) {
            Ok(o) => overrides.push(o),
            Err(message) => problems.push(Diagnostic {
                file: file.to_path_buf(),
                location: Default::default(),
                node: None,
                message,
            }),
        }
    }
    if let Err(mut found) = graph::apply_set(&mut spec, &overrides) {
        problems.append(&mut found);
    }
    if let Some(path) = input {
        if let Err(found) = graph::apply_input_path(&mut spec, registry, path) {
            problems.push(found);
        }
    }
    match graph::validate(&spec, registry) {
        Ok(graph) if problems.is_empty() => Ok(graph),
        Ok(_) => Err(GraphError::Invalid(problems)),
        Err(GraphError::Invalid(mut found)) => {
            problems.append(&mut found);
            Err(GraphError::Invalid(problems))
        }
        Err(other) => Err(other),
    }
}

pub fn validate(args: &ValidateArgs, registry: &Registry) -> Result<ExitCode> {
    Ok(match load(&args.file, registry, &args.sets, None) {
        Ok(graph) => {
            println!(
                "{}: ok ({} nodes, {} connections)",
                args.file.display(),
                graph.nodes.len(),
                graph.edges.len()
            );
            ExitCode::SUCCESS
        }
        Err(error) => super::report_graph_error(&error),
    })
}

pub fn operators(args: &OperatorsArgs, registry: &Registry) -> Result<ExitCode> {
    print!("{}", registry::describe(registry, args.filter.as_deref()));
    Ok(ExitCode::SUCCESS)
}

pub fn show(args: &GraphArgs, registry: &Registry) -> Result<ExitCode> {
    Ok(match load(&args.file, registry, &[], None) {
        Ok(graph) => {
            if args.dot {
                print!("{}", graph::to_dot(&graph));
            } else {
                print!("{}", registry::describe_graph(&graph));
            }
            ExitCode::SUCCESS
        }
        Err(error) => super::report_graph_error(&error),
    })
}
