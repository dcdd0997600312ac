//! `core3d run --record`: taps the graph's edges into an MCAP recording (`core3d-recording`),
//! one channel per edge named `/NODE/PORT` of the producing node.

use crate::graph::Graph;
use crate::runtime::{EdgeTap, TapProbe, Taps};
use core3d_api::MessageType;
use core3d_recording::{
    Observer, RecordingError, RecordingHandle, RecordingSession, RecordingSummary,
};
use std::collections::BTreeSet;
use std::path::{Path, PathBuf};
use std::sync::Arc;

/// The edges to record: every output port of the graph, or those named `node/port`.
pub fn select_edges(
    graph: &Graph,
    names: &[String],
) -> Result<Option<BTreeSet<(String, String)>>, String> {
    if names.is_empty() {
        return Ok(None);
    }
    let existing: Vec<(String, String)> = graph
        .nodes
        .iter()
        .flat_map(|node| {
            node.descriptor
                .outputs
                .iter()
                .map(move |port| (node.id.clone(), port.name.to_string()))
        })
        .collect();
    let mut chosen = BTreeSet::new();
    for name in names {
        let Some((node, port)) = name.trim().split_once('/') else {
            return Err(format!("--record-edges `{name}`: expected NODE/PORT"));
        };
        let edge = (node.to_string(), port.to_string());
        if !existing.contains(&edge) {
            let all: Vec<String> = existing.iter().map(|(n, p)| format!("{n}/{p}")).collect();
            return Err(format!(
                "--record-edges `{name}`: the graph has no such output; outputs: {}",
                all.join(", ")
            ));
        }
        chosen.insert(edge);
    }
    Ok(Some(chosen))
}

struct RecordTap {
    session: RecordingSession,
    only: Option<BTreeSet<(String, String)>>,
}

impl EdgeTap for RecordTap {
    fn tap(&self, node: &str, port: &str, message_type: MessageType) -> Option<TapProbe> {
        if let Some(only) = &self.only {
            if !only.contains(&(node.to_string(), port.to_string())) {
                return None;
            }
        }
        let edge = self.session.edge(format!("/{node}/{port}"), message_type);
        let session = self.session.clone();
        Some(Box::new(move |seq, data| session.record(edge, seq, data)))
    }
}

/// A recording in progress: pass `taps` in the run options, then `finish` after the run.
pub struct Recording {
    pub taps: Taps,
    handle: RecordingHandle,
}

impl Recording {
    /// Starts a recording of `edges` (all when `None`) into `path` (none: only `observer`
    /// sees the messages), with the Foxglove visualisation channels when `foxglove`; `observer`
    /// sees those channels too (the live view).
    pub fn start(
        path: Option<&Path>,
        edges: Option<BTreeSet<(String, String)>>,
        foxglove: bool,
        observer: Option<Box<dyn Observer>>,
    ) -> Result<Self, RecordingError> {
        let (session, handle) = RecordingSession::start(path, foxglove, observer)?;
        Ok(Self {
            taps: Taps(Arc::new(RecordTap {
                session,
                only: edges,
            })),
            handle,
        })
    }

    /// Waits for the queued messages and closes the file. The run options holding `taps` must
    /// be dropped first.
    pub fn finish(self) -> Result<RecordingSummary, RecordingError> {
        drop(self.taps);
        self.handle.finish()
    }
}

/// The recording flags of `core3d run`.
#[derive(clap::Args, Clone, Debug, Default)]
pub struct RecordArgs {
    /// Record the run into this MCAP file: one channel per edge (`/NODE/PORT`, the codec's
    /// envelope), plus Foxglove channels (images, masks, pose, calibration, map, objects).
    #[arg(long, value_name = "FILE.mcap")]
    pub record: Option<PathBuf>,
    /// Record (and show live) only these edges (NODE/PORT, comma-separated; default: every
    /// output).
    #[arg(long, value_delimiter = ',', value_name = "NODE/PORT,...")]
    pub record_edges: Vec<String>,
    /// Leave the Foxglove visualisation channels out of the recording.
    #[arg(long, requires = "record")]
    pub no_foxglove: bool,
    /// Serve the Foxglove channels over Foxglove's WebSocket protocol while the graph runs
    /// (in Foxglove: Open connection, ws://ADDR); the map appears as the merger emits it.
    #[arg(long)]
    pub live: bool,
    /// Address of the live view (loopback by default; another address exposes the run to
    /// that network).
    #[arg(
        long,
        value_name = "ADDR",
        default_value = "127.0.0.1:8765",
        requires = "live"
    )]
    pub live_addr: String,
}

impl RecordArgs {
    /// Starts the recording (and the live view) these flags ask for, if any.
    pub fn start(&self, graph: &Graph) -> anyhow::Result<Option<Recording>> {
        if self.record.is_none() && !self.live {
            if !self.record_edges.is_empty() {
                anyhow::bail!("--record-edges needs --record or --live");
            }
            return Ok(None);
        }
        let edges = select_edges(graph, &self.record_edges).map_err(anyhow::Error::msg)?;
        let observer: Option<Box<dyn Observer>> = if self.live {
            let server = core3d_recording::live::LiveServer::start(&self.live_addr)
                .map_err(|e| anyhow::anyhow!("--live-addr {}: {e}", self.live_addr))?;
            let address = server.address();
            if !address.ip().is_loopback() {
                eprintln!("warning: the live view is reachable from the network at {address}");
            }
            eprintln!("live view: ws://{address} (Foxglove WebSocket)");
            Some(Box::new(server))
        } else {
            None
        };
        Ok(Some(Recording::start(
            self.record.as_deref(),
            edges,
            !self.no_foxglove,
            observer,
        )?))
    }
}

/// `core3d mcap ...`.
#[derive(clap::Subcommand, Clone, Debug)]
pub enum McapCommand {
    /// Channels, schemas, message counts and time range of an MCAP file. A truncated file
    /// (an interrupted recording) reports what is readable, with a warning.
    Info {
        file: PathBuf,
        /// Print the report as JSON.
        #[arg(long)]
        json: bool,
    },
}

impl McapCommand {
    pub fn execute(&self) -> anyhow::Result<std::process::ExitCode> {
        match self {
            McapCommand::Info { file, json } => {
                let info = core3d_recording::info(file)?;
                if *json {
                    println!("{}", serde_json::to_string_pretty(&info)?);
                } else {
                    print!("{}", core3d_recording::format_info(&info));
                }
                Ok(std::process::ExitCode::SUCCESS)
            }
        }
    }
}
