//! The `core3d run` options of distributed runs, and how their outcomes are reported.

use super::{run_on_machine, DistributedError, NetworkOptions};
use crate::graph::Graph;
use crate::runtime::{RunError, RunOptions, RunReport};
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::time::Duration;

#[derive(clap::Args, Clone, Debug, Default)]
pub struct DistributedArgs {
    /// Run only the nodes placed on this machine (`machine:` in the graph) and exchange the
    /// other edges over Zenoh. Without it the whole graph runs in this process.
    #[arg(long, value_name = "NAME")]
    pub machine: Option<String>,
    /// A Zenoh configuration file (JSON5); --listen and --connect apply on top of it.
    #[arg(long, value_name = "FILE", requires = "machine")]
    pub zenoh_config: Option<PathBuf>,
    /// Listen for other machines on this endpoint, e.g. tcp/127.0.0.1:7447 (repeatable).
    /// Without it this process listens nowhere (it never listens on all interfaces unless told).
    #[arg(long, value_name = "ENDPOINT", requires = "machine")]
    pub listen: Vec<String>,
    /// Connect to another machine's endpoint, e.g. tcp/10.0.0.2:7447 (repeatable).
    #[arg(long, value_name = "ENDPOINT", requires = "machine")]
    pub connect: Vec<String>,
    /// Seconds to wait for a machine that has not appeared before giving up.
    #[arg(long, value_name = "SECONDS", default_value_t = 30.0)]
    pub peer_timeout: f64,
}

impl DistributedArgs {
    /// Runs the whole graph here, or this machine's part of it. The inner result is the local
    /// run's own outcome; the outer error is what only a distributed run can report.
    pub fn run(
        &self,
        graph: &Graph,
        options: &RunOptions,
    ) -> Result<Result<RunReport, RunError>, DistributedError> {
        let Some(machine) = &self.machine else {
            return Ok(crate::runtime::run(graph, options));
        };
        let network = NetworkOptions {
            config_file: self.zenoh_config.clone(),
            listen: self.listen.clone(),
            connect: self.connect.clone(),
            peer_timeout: Duration::from_secs_f64(self.peer_timeout.max(0.0)),
        };
        match run_on_machine(graph, machine, &network, options) {
            Ok(report) => Ok(Ok(report)),
            Err(DistributedError::Run(error)) => Ok(Err(error)),
            Err(other) => Err(other),
        }
    }
}

/// Prints a distributed run's failure; the exit code is 2 for a bad placement, 1 otherwise.
pub fn report_error(error: &DistributedError, out: &Path) -> ExitCode {
    eprintln!("error: {error}");
    if let Some(report) = error.report() {
        eprintln!(
            "this machine stopped after {} frames; what it produced is in {}",
            report.frames,
            out.display()
        );
    }
    match error {
        DistributedError::Plan(_) => ExitCode::from(2),
        _ => ExitCode::from(1),
    }
}
