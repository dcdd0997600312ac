//! The subcommands of `core3d`, one module each; [`execute`] dispatches to them. Clap types
//! live in this crate (here and in `render`) and in no library (a test checks that).

pub mod bench;
#[cfg(feature = "distributed")]
pub mod distributed;
#[cfg(feature = "models")]
pub mod doctor;
#[cfg(feature = "models")]
pub mod embed;
pub mod eval;
pub mod graph;
pub mod masks;
#[cfg(feature = "query")]
pub mod query;
#[cfg(feature = "recording")]
pub mod record;
pub mod run;
pub mod synth;

use anyhow::Result;
use std::process::ExitCode;

#[derive(clap::Subcommand)]
pub enum Command {
    /// Run a graph to the end of its input.
    Run(run::RunArgs),
    /// Check a graph file and report every problem with its line.
    Validate(graph::ValidateArgs),
    /// List every operator kind with its ports and params.
    Operators(graph::OperatorsArgs),
    /// Print a graph's nodes and connections.
    Graph(graph::GraphArgs),
    /// Answer a natural-language query over a map written by `run` (map.c3d or its folder).
    #[cfg(feature = "query")]
    Query(query::QueryArgs),
    /// Write a synthetic Replica-layout recording of a procedural room with exact ground truth
    /// (instance and class images, labelled points, Sr3D+ objects and queries).
    Synth(synth::SynthArgs),
    /// Evaluate against a benchmark's ground truth.
    #[command(subcommand)]
    Eval(eval::EvalCommand),
    /// MCAP recordings: inspect what `run --record` (or another tool) wrote.
    #[cfg(feature = "recording")]
    #[command(subcommand)]
    Mcap(record::McapCommand),
    /// Draw a map written by `run` as a PNG: an oblique and a top-down view, coloured by
    /// object, with --labels the label (or id) at each object.
    Render(crate::render::RenderArgs),
    /// Run one mask-generator node of a graph on one image: writes mask_NNN.png per mask,
    /// overlay.png and masks.json (the node's effective params and every mask's box, area,
    /// score and level, plus its stability score where the generator has one: SAM's) to DIR.
    Masks(masks::MasksArgs),
    /// Check the model setup: onnxruntime library, execution providers, model folders, threads.
    #[cfg(feature = "models")]
    Doctor(doctor::DoctorArgs),
    /// Embed one mask of an image with the context-aware CLIP embedder and show every crop.
    #[cfg(feature = "models")]
    Embed(embed::EmbedArgs),
    /// Run the built-in benchmarks and print ratios against their baselines.
    Bench(bench::BenchArgs),
}

/// Runs one subcommand against the built-in registry.
pub fn execute(command: Command) -> Result<ExitCode> {
    let registry = crate::builtin::registry();
    match command {
        Command::Run(args) => run::execute(&args, &registry),
        Command::Validate(args) => graph::validate(&args, &registry),
        Command::Operators(args) => graph::operators(&args, &registry),
        Command::Graph(args) => graph::show(&args, &registry),
        #[cfg(feature = "query")]
        Command::Query(args) => query::execute(&args),
        Command::Synth(args) => synth::execute(&args),
        Command::Eval(command) => eval::execute(command),
        #[cfg(feature = "recording")]
        Command::Mcap(command) => command.execute(),
        Command::Render(args) => {
            args.execute()?;
            Ok(ExitCode::SUCCESS)
        }
        Command::Masks(args) => masks::execute(&args, &registry),
        #[cfg(feature = "models")]
        Command::Doctor(args) => doctor::run(&args),
        #[cfg(feature = "models")]
        Command::Embed(args) => embed::execute(&args, &registry),
        Command::Bench(args) => bench::execute(&args),
    }
}

/// An error and its causes, each said once: a cause whose text the message before it already
/// ends with (`cannot load X: <cause>`) is not repeated after it.
pub fn error_chain(error: &anyhow::Error) -> String {
    let mut text = String::new();
    for cause in error.chain() {
        let message = cause.to_string();
        if message.is_empty() || text.ends_with(&message) {
            continue;
        }
        if !text.is_empty() {
            text.push_str(": ");
        }
        text.push_str(&message);
    }
    text
}

/// A graph error, printed; graph problems exit with 2.
pub fn report_graph_error(error: &core3d_framework::GraphError) -> ExitCode {
    eprintln!("error: {error}");
    ExitCode::from(2)
}

/// Writes `value` as pretty JSON to `path`, if given.
pub fn write_json_report(
    path: Option<&std::path::Path>,
    value: &impl serde::Serialize,
) -> Result<()> {
    use anyhow::Context;
    if let Some(path) = path {
        let text = serde_json::to_string_pretty(value)?;
        std::fs::write(path, text + "\n")
            .with_context(|| format!("cannot write {}", path.display()))?;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[derive(Debug, thiserror::Error)]
    #[error("cannot load the onnxruntime library /etc/passwd: {0}")]
    struct Repeating(#[source] std::io::Error);

    #[test]
    fn a_cause_already_in_its_parents_message_is_said_once() {
        let io = std::io::Error::other("invalid ELF header");
        let error = anyhow::Error::new(Repeating(io)).context("cannot start");
        assert_eq!(
            error_chain(&error),
            "cannot start: cannot load the onnxruntime library /etc/passwd: invalid ELF header"
        );
    }

    #[test]
    fn distinct_causes_are_all_said() {
        let error = anyhow::anyhow!("disk full").context("cannot write out/map.ply");
        assert_eq!(error_chain(&error), "cannot write out/map.ply: disk full");
        // A cause that merely occurs inside the message is another cause: it is said.
        let error = anyhow::anyhow!("1").context("cannot read run 1 of 2");
        assert_eq!(error_chain(&error), "cannot read run 1 of 2: 1");
    }
}
