//! The `core3d run` options of distributed runs, and how their outcomes are reported.

use core3d_framework::distributed::{run_on_machine, DistributedError, NetworkOptions};
use core3d_framework::runtime::{RunError, RunOptions, RunReport};
use core3d_framework::Graph;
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
    /// Seconds to wait for a machine that has not appeared before giving up (0 to 604800,
    /// i.e. at most a week).
    #[arg(long, value_name = "SECONDS", default_value_t = 30.0, value_parser = parse_peer_timeout)]
    pub peer_timeout: f64,
}

/// The longest `--peer-timeout`: a week, far beyond any start-up wait, far below what
/// `Duration`/`Instant` arithmetic can hold.
pub const MAX_PEER_TIMEOUT_S: f64 = 7.0 * 24.0 * 3600.0;

/// Clamped again for callers that fill the field without the parser: never a panic.
fn peer_timeout_duration(seconds: f64) -> Duration {
    Duration::from_secs_f64(if seconds.is_nan() {
        0.0
    } else {
        seconds.clamp(0.0, MAX_PEER_TIMEOUT_S)
    })
}

/// `--peer-timeout`: a finite number of seconds in 0..=MAX_PEER_TIMEOUT_S.
pub fn parse_peer_timeout(text: &str) -> Result<f64, String> {
    let seconds: f64 = text
        .trim()
        .parse()
        .map_err(|_| format!("`{text}` is not a number of seconds"))?;
    if !seconds.is_finite() || !(0.0..=MAX_PEER_TIMEOUT_S).contains(&seconds) {
        return Err(format!(
            "`{text}` is out of range: give a finite number of seconds from 0 to {MAX_PEER_TIMEOUT_S} (a week)"
        ));
    }
    Ok(seconds)
}

impl DistributedArgs {
    /// Runs the whole graph here, or this machine's part of it. The inner result is the local
    /// run's own outcome; the outer error is what only a distributed run can report.
    pub fn run(
        &self,
        graph: &Graph,
        options: &RunOptions,
    ) -> Result<Result<RunReport, RunError>, Box<DistributedError>> {
        let Some(machine) = &self.machine else {
            return Ok(core3d_framework::run(graph, options));
        };
        let network = NetworkOptions {
            config_file: self.zenoh_config.clone(),
            listen: self.listen.clone(),
            connect: self.connect.clone(),
            peer_timeout: peer_timeout_duration(self.peer_timeout),
        };
        match run_on_machine(graph, machine, &network, options) {
            Ok(report) => Ok(Ok(report)),
            Err(DistributedError::Run(error)) => Ok(Err(error)),
            Err(other) => Err(Box::new(other)),
        }
    }
}

/// Prints a distributed run's failure; the exit code is 2 for a bad placement, 130 when a
/// peer's Ctrl-C cut this machine's part short, 1 otherwise.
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
        DistributedError::PeerInterrupted { .. } => ExitCode::from(130),
        _ => ExitCode::from(1),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn peer_timeouts_in_range_are_read_as_seconds() {
        assert_eq!(parse_peer_timeout("0"), Ok(0.0));
        assert_eq!(parse_peer_timeout("2.5"), Ok(2.5));
        assert_eq!(parse_peer_timeout("604800"), Ok(604800.0));
    }

    #[test]
    fn infinite_huge_negative_and_non_numeric_peer_timeouts_are_errors() {
        for bad in ["inf", "-inf", "NaN", "1e20", "604800.5", "-1", "abc", ""] {
            let error = parse_peer_timeout(bad).unwrap_err();
            assert!(error.contains(&format!("`{bad}`")), "{bad}: {error}");
        }
    }

    #[test]
    fn a_value_set_without_the_parser_is_clamped_not_a_panic() {
        assert_eq!(peer_timeout_duration(1.5), Duration::from_millis(1500));
        assert_eq!(
            peer_timeout_duration(f64::INFINITY),
            Duration::from_secs(604800)
        );
        assert_eq!(peer_timeout_duration(1e20), Duration::from_secs(604800));
        assert_eq!(peer_timeout_duration(-3.0), Duration::ZERO);
        assert_eq!(peer_timeout_duration(f64::NAN), Duration::ZERO);
    }
}
