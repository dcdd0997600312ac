//! `core3d run --record`: taps the graph's edges into an MCAP recording (`core3d-recording`),
//! one channel per edge named `/NODE/PORT` of the producing node.

use crate::graph::Graph;
use crate::runtime::{EdgeTap, TapProbe, Taps};
use core3d_api::{Message, MessageType, ObjectMap};
use core3d_recording::{
    ChunkCompression, Observer, RecorderPriority, RecordingError, RecordingHandle,
    RecordingSession, RecordingSummary,
};
use std::collections::BTreeSet;
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::time::Duration;

/// The output port on which a merger emits the map so far (`snapshot_every`).
const SNAPSHOT_PORT: &str = "snapshots";
/// The output port of the final map, whose Foxglove channels the snapshots draw into.
const MAP_PORT: &str = "map";
/// The param that sets how often a node emits snapshots.
const SNAPSHOT_PARAM: &str = "snapshot_every";
/// `--snapshot-every` unless told: about once a second of a 30 Hz camera. Each snapshot is the
/// whole map so far (built, and recorded, in full), so their cost grows with the map and their
/// number with the recording: every 5 frames cost a 60-frame synthetic run about 10% of its
/// wall time in `core3d bench record`, more on longer recordings.
pub const DEFAULT_SNAPSHOT_EVERY: usize = 30;

/// The Foxglove channel prefix of an edge: its own topic, except that a node's map snapshots
/// draw into the channels of its final map, so one map channel grows through the run and ends
/// on the final map. (The core3d channels stay one per edge.)
fn viz_topic(node: &str, port: &str, message_type: MessageType) -> String {
    if port == SNAPSHOT_PORT && message_type.name == ObjectMap::NAME {
        format!("/{node}/{MAP_PORT}")
    } else {
        format!("/{node}/{port}")
    }
}

/// Makes every node that can emit map snapshots, and whose `snapshot_every` the graph leaves
/// unset, emit them every `every` frames, when its snapshots are recorded or shown. Returns
/// the nodes changed.
pub fn enable_snapshots(
    graph: &mut Graph,
    edges: Option<&BTreeSet<(String, String)>>,
    every: usize,
) -> Vec<String> {
    let mut changed = Vec::new();
    if every == 0 {
        return changed;
    }
    for node in &mut graph.nodes {
        let emits = node
            .descriptor
            .outputs
            .iter()
            .any(|p| p.name == SNAPSHOT_PORT && p.message.name == ObjectMap::NAME);
        let has_param = node
            .descriptor
            .params
            .iter()
            .any(|p| p.name == SNAPSHOT_PARAM);
        let tapped = edges.is_none_or(|e| e.contains(&(node.id.clone(), SNAPSHOT_PORT.into())));
        if emits && has_param && tapped && !node.params.contains_key(SNAPSHOT_PARAM) {
            node.params
                .insert(SNAPSHOT_PARAM.to_string(), serde_json::Value::from(every));
            changed.push(node.id.clone());
        }
    }
    changed
}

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
        let edge = self.session.edge(
            format!("/{node}/{port}"),
            viz_topic(node, port, message_type),
            message_type,
        );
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
        compression: ChunkCompression,
        priority: RecorderPriority,
        edges: Option<BTreeSet<(String, String)>>,
        foxglove: bool,
        observer: Option<Box<dyn Observer>>,
    ) -> Result<Self, RecordingError> {
        let (session, handle) =
            RecordingSession::start(path, compression, priority, foxglove, observer)?;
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
    /// With --live, wait up to SECS for a viewer to connect before the graph starts, so it
    /// sees the run from the first frame.
    #[arg(long, value_name = "SECS", requires = "live")]
    pub live_wait: Option<f64>,
    /// With --record or --live: a merger whose `snapshot_every` the graph leaves unset emits
    /// the map so far every N frames, drawn on the map's Foxglove channels, so the map grows
    /// in the viewer while the graph runs (0: only the final map).
    #[arg(long, value_name = "N", default_value_t = DEFAULT_SNAPSHOT_EVERY)]
    pub snapshot_every: usize,
}

impl RecordArgs {
    /// Starts the recording (and the live view) these flags ask for, if any. Turns on the
    /// merger's snapshots (`--snapshot-every`) in `graph`.
    pub fn start(&self, graph: &mut Graph) -> anyhow::Result<Option<Recording>> {
        if self.record.is_none() && !self.live {
            if !self.record_edges.is_empty() {
                anyhow::bail!("--record-edges needs --record or --live");
            }
            return Ok(None);
        }
        let edges = select_edges(graph, &self.record_edges).map_err(anyhow::Error::msg)?;
        for node in enable_snapshots(graph, edges.as_ref(), self.snapshot_every) {
            tracing::info!("{node}: map snapshots every {} frames", self.snapshot_every);
        }
        let observer: Option<Box<dyn Observer>> = if self.live {
            let server = core3d_recording::live::LiveServer::start(&self.live_addr)
                .map_err(|e| anyhow::anyhow!("--live-addr {}: {e}", self.live_addr))?;
            let address = server.address();
            if !address.ip().is_loopback() {
                eprintln!("warning: the live view is reachable from the network at {address}");
            }
            eprintln!("live view: ws://{address} (Foxglove WebSocket)");
            if let Some(seconds) = self.live_wait {
                let wait = Duration::try_from_secs_f64(seconds)
                    .map_err(|_| anyhow::anyhow!("--live-wait {seconds}: expected seconds >= 0"))?;
                if !server.wait_for_viewer(wait) {
                    eprintln!("no viewer connected within {seconds} s; running anyway");
                }
            }
            Some(Box::new(server))
        } else {
            None
        };
        Ok(Some(Recording::start(
            self.record.as_deref(),
            ChunkCompression::default(),
            RecorderPriority::default(),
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::graph::{parse_graph_file, validate};

    fn geometric() -> Graph {
        let spec = parse_graph_file(Path::new("graphs/geometric.yaml")).unwrap();
        validate(&spec, &crate::builtin::registry()).unwrap()
    }

    fn snapshot_param(graph: &Graph) -> Option<serde_json::Value> {
        let merge = &graph.nodes[graph.node_index("merge").unwrap()];
        merge.params.get(SNAPSHOT_PARAM).cloned()
    }

    #[test]
    fn snapshots_are_turned_on_only_where_the_graph_leaves_them_unset_and_they_are_tapped() {
        let mut graph = geometric();
        assert_eq!(enable_snapshots(&mut graph, None, 3), ["merge"]);
        assert_eq!(snapshot_param(&graph), Some(3.into()));
        // A value the graph (or --set) gives is kept, 0 included.
        let mut graph = geometric();
        let merge = graph.node_index("merge").unwrap();
        graph.nodes[merge]
            .params
            .insert(SNAPSHOT_PARAM.into(), 0.into());
        assert!(enable_snapshots(&mut graph, None, 3).is_empty());
        assert_eq!(snapshot_param(&graph), Some(0.into()));
        // Not when the snapshots are not recorded, nor with --snapshot-every 0.
        let mut graph = geometric();
        let only_masks = BTreeSet::from([("masks".to_string(), "masks".to_string())]);
        assert!(enable_snapshots(&mut graph, Some(&only_masks), 3).is_empty());
        assert!(enable_snapshots(&mut graph, None, 0).is_empty());
        assert_eq!(snapshot_param(&graph), None);
    }

    #[test]
    fn snapshots_draw_into_the_final_map_channels() {
        let map = MessageType::of::<ObjectMap>();
        assert_eq!(viz_topic("merge", "snapshots", map), "/merge/map");
        assert_eq!(viz_topic("merge", "map", map), "/merge/map");
        let frame = MessageType::of::<core3d_api::Frame>();
        assert_eq!(viz_topic("frames", "snapshots", frame), "/frames/snapshots");
    }
}
