//! `core3d run`: a graph from its file to the end of its input, in this process or as one
//! machine of a distributed run, with the recording, statistics and Ctrl-C handling around it.

use super::graph::load;
use anyhow::{bail, Context, Result};
use core3d_framework::runtime::{
    format_table, stats_to_json, RunError, RunOptions, RunReport, StopHandle,
};
use core3d_framework::{Graph, Registry};
use std::path::PathBuf;
use std::process::ExitCode;

#[derive(clap::Args, Clone, Debug)]
pub struct RunArgs {
    /// The graph file (YAML).
    pub file: PathBuf,
    /// Points the graph's frame source at this recording folder.
    #[arg(long, value_name = "PATH")]
    pub input: Option<String>,
    /// Overrides a param: NODE.PARAM=VALUE (repeatable; VALUE is read as YAML).
    #[arg(long = "set", value_name = "NODE.PARAM=VALUE")]
    pub sets: Vec<String>,
    /// Output folder for map files (made, with its parents, if missing).
    #[arg(long, default_value = "out")]
    pub out: PathBuf,
    /// Print a table of per-node statistics at the end.
    #[arg(long)]
    pub stats: bool,
    /// Overrides the graph's channel capacity (messages per queue).
    #[arg(long, value_name = "N")]
    pub capacity: Option<usize>,
    /// No progress line.
    #[arg(long, short)]
    pub quiet: bool,
    #[cfg(feature = "recording")]
    #[command(flatten)]
    pub record: super::record::RecordArgs,
    #[cfg(feature = "distributed")]
    #[command(flatten)]
    pub distributed: super::distributed::DistributedArgs,
    /// Runs NODE with N replicas (repeatable; same as --set NODE.replicas=N; at most
    /// 256 per node).
    #[arg(long = "replicas", value_name = "NODE=N")]
    pub replicas: Vec<String>,
    /// Writes the per-node statistics (as in --stats) to FILE as JSON.
    #[arg(long, value_name = "FILE")]
    pub stats_json: Option<PathBuf>,
}

pub fn execute(args: &RunArgs, registry: &Registry) -> Result<ExitCode> {
    let mut sets = args.sets.clone();
    for text in &args.replicas {
        let Some((node, count)) = text.split_once('=') else {
            bail!("--replicas `{text}`: expected NODE=N");
        };
        sets.push(format!("{node}.replicas={count}"));
    }
    #[allow(unused_mut)]
    let mut graph = match load(&args.file, registry, &sets, args.input.as_deref()) {
        Ok(graph) => graph,
        Err(error) => return Ok(super::report_graph_error(&error)),
    };
    if args.capacity == Some(0) {
        bail!("--capacity must be at least 1");
    }
    make_output_folders(args)?;
    let stop = StopHandle::new();
    install_interrupt_handler(stop.clone())?;
    #[cfg(feature = "recording")]
    let recording = args.record.start(&mut graph)?;
    let options = RunOptions {
        out_dir: args.out.clone(),
        channel_capacity: args.capacity,
        progress: !args.quiet,
        stop,
        #[cfg(feature = "recording")]
        tap: recording.as_ref().map(|r| r.taps.clone()),
        ..RunOptions::default()
    };
    let result = match run_graph(args, &graph, &options) {
        Ok(result) => result,
        Err(code) => return Ok(code),
    };
    drop(options);
    #[cfg(feature = "recording")]
    if let Some(recording) = recording {
        recording.finish()?;
    }
    report(args, result)
}

/// The output folder and the recording's folder exist before anything opens a file in them.
fn make_output_folders(args: &RunArgs) -> Result<()> {
    std::fs::create_dir_all(&args.out)
        .with_context(|| format!("cannot make the output folder {}", args.out.display()))?;
    #[cfg(feature = "recording")]
    if let Some(parent) = args.record.record.as_deref().and_then(|f| f.parent()) {
        if !parent.as_os_str().is_empty() {
            std::fs::create_dir_all(parent).with_context(|| {
                format!("cannot make the recording's folder {}", parent.display())
            })?;
        }
    }
    Ok(())
}

/// The run's own outcome, or the exit code of a failure only a distributed run can have
/// (already reported).
fn run_graph(
    args: &RunArgs,
    graph: &Graph,
    options: &RunOptions,
) -> Result<Result<RunReport, RunError>, ExitCode> {
    #[cfg(feature = "distributed")]
    return args
        .distributed
        .run(graph, options)
        .map_err(|error| super::distributed::report_error(&error, &args.out));
    #[cfg(not(feature = "distributed"))]
    {
        let _ = args;
        Ok(core3d_framework::run(graph, options))
    }
}

fn report(args: &RunArgs, result: Result<RunReport, RunError>) -> Result<ExitCode> {
    let out = &args.out;
    let write_stats = |report: &RunReport| -> Result<()> {
        if args.stats {
            print!("{}", format_table(&report.nodes, report.elapsed));
        }
        if let Some(path) = &args.stats_json {
            let json = stats_to_json(&report.nodes, report.elapsed);
            std::fs::write(path, serde_json::to_string_pretty(&json)? + "\n")
                .with_context(|| format!("cannot write {}", path.display()))?;
        }
        Ok(())
    };
    match result {
        Ok(report) => {
            write_stats(&report)?;
            if report.stopped_early {
                let dropped: u64 = report.nodes.iter().map(|n| n.dropped).sum();
                eprintln!(
                    "interrupted after {} frames ({dropped} queued messages dropped); what was produced is in {}",
                    report.frames,
                    out.display()
                );
                return Ok(ExitCode::from(130));
            }
            eprintln!(
                "done: {} frames in {:.2} s; outputs in {}",
                report.frames,
                report.elapsed.as_secs_f64(),
                out.display()
            );
            Ok(ExitCode::SUCCESS)
        }
        Err(RunError::NodeFailed { failure, report }) => {
            write_stats(&report)?;
            eprintln!(
                "error: node `{}` ({}) failed {}: {}",
                failure.node,
                failure.kind,
                failure
                    .seq
                    .map_or("at end of stream".to_string(), |s| format!("at frame {s}")),
                failure.message
            );
            eprintln!(
                "the run stopped after {} frames; what was produced before the failure is in {}",
                report.frames,
                out.display()
            );
            Ok(ExitCode::from(1))
        }
        Err(error) => Err(error).context(format!("cannot run {}", args.file.display())),
    }
}

/// First Ctrl-C: stop at the next frame boundary (queued frames are dropped, the merger's map
/// and the sinks are still written). Second: exit at once.
fn install_interrupt_handler(stop: StopHandle) -> Result<()> {
    ctrlc::set_handler(move || {
        if stop.is_stop_requested() {
            eprintln!("\nsecond interrupt: exiting without flushing");
            std::process::exit(130);
        }
        eprintln!("\ninterrupt: stopping at the next frame boundary (Ctrl-C again to abort)");
        stop.interrupt();
    })
    .context("cannot install the Ctrl-C handler")
}
