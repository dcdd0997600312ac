//! `core3d bench record`: what `--record` costs. The geometric graph on the bundled Replica
//! frames, run alternately without a recording and with a recording of every edge: the core3d
//! channels alone (`--no-foxglove`), and with the Foxglove channels beside them, in zstd chunks
//! (the default) and in LZ4 chunks; `repeats` times each, the median wall times and their
//! ratios to the baseline. The recorded runs have the merger's default snapshots on, as
//! `--record` has.

use crate::graph::{parse_graph_file, validate};
use crate::recording::{enable_snapshots, Recording, DEFAULT_SNAPSHOT_EVERY};
use crate::registry::Registry;
use crate::runtime::{run, RunOptions};
use anyhow::{Context, Result};
use core3d_recording::ChunkCompression;
use std::fmt::Write;
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

const GRAPH: &str = "graphs/geometric.yaml";

fn median(mut times: Vec<Duration>) -> Duration {
    times.sort();
    times[times.len() / 2]
}

/// A recorded variant: its label, whether it adds the Foxglove channels, its compression.
struct Variant {
    label: &'static str,
    foxglove: bool,
    compression: ChunkCompression,
}

const VARIANTS: [Variant; 3] = [
    Variant {
        label: "--record --no-foxglove (all edges)",
        foxglove: false,
        compression: ChunkCompression::Zstd,
    },
    Variant {
        label: "--record (all edges + Foxglove)",
        foxglove: true,
        compression: ChunkCompression::Zstd,
    },
    Variant {
        label: "the same in LZ4 chunks",
        foxglove: true,
        compression: ChunkCompression::Lz4,
    },
];

fn timed_run(
    graph: &crate::Graph,
    out: &Path,
    record: Option<(&Path, &Variant)>,
) -> Result<(Duration, u64)> {
    let started = Instant::now();
    let recording = record
        .map(|(path, variant)| {
            Recording::start(
                Some(path),
                variant.compression,
                None,
                variant.foxglove,
                None,
            )
        })
        .transpose()?;
    let options = RunOptions {
        out_dir: out.to_path_buf(),
        tap: recording.as_ref().map(|r| r.taps.clone()),
        ..RunOptions::default()
    };
    let report = run(graph, &options)?;
    drop(options);
    if let Some(recording) = recording {
        recording.finish()?;
    }
    Ok((started.elapsed(), report.frames))
}

pub fn record_overhead(repeats: usize) -> Result<String> {
    let repeats = repeats.max(1);
    let spec = parse_graph_file(Path::new(GRAPH))
        .with_context(|| format!("run the record benchmark from the repository root ({GRAPH})"))?;
    let graph = validate(&spec, &Registry::builtin())?;
    // What `--record` runs: the graph with the merger's default snapshots turned on.
    let mut recorded_graph = graph.clone();
    enable_snapshots(&mut recorded_graph, None, DEFAULT_SNAPSHOT_EVERY);
    let scratch: PathBuf =
        std::env::temp_dir().join(format!("core3d-bench-record-{}", std::process::id()));
    std::fs::create_dir_all(&scratch)?;
    let mcap = scratch.join("run.mcap");
    let mut plain = Vec::new();
    let mut recorded: Vec<Vec<Duration>> = VARIANTS.iter().map(|_| Vec::new()).collect();
    let mut bytes = [0u64; VARIANTS.len()];
    let mut frames = 0;
    for _ in 0..repeats {
        let (time, n) = timed_run(&graph, &scratch.join("plain"), None)?;
        plain.push(time);
        frames = n;
        for (index, variant) in VARIANTS.iter().enumerate() {
            let out = scratch.join(format!("recorded-{index}"));
            recorded[index].push(timed_run(&recorded_graph, &out, Some((&mcap, variant)))?.0);
            bytes[index] = std::fs::metadata(&mcap).map_or(0, |m| m.len());
        }
    }
    let _ = std::fs::remove_dir_all(&scratch);
    let plain = median(plain);
    let mut text = String::new();
    let _ = writeln!(
        text,
        "record: {GRAPH} ({frames} frames, median of {repeats} alternating runs, {})",
        super::machine()
    );
    let _ = writeln!(
        text,
        "  baseline: without --record            {:>8.3} s",
        plain.as_secs_f64()
    );
    let mut ratios = Vec::new();
    for ((variant, times), bytes) in VARIANTS.iter().zip(recorded).zip(bytes) {
        let time = median(times);
        let ratio = time.as_secs_f64() / plain.as_secs_f64();
        ratios.push(ratio);
        let _ = writeln!(
            text,
            "  {:<37} {:>8.3} s   ratio = {ratio:.3}   ({:.1} MB written)",
            variant.label,
            time.as_secs_f64(),
            bytes as f64 / 1e6
        );
    }
    let verdict = |ratio: f64| if ratio <= 1.10 { "met" } else { "NOT met" };
    let _ = writeln!(
        text,
        "  target ratio <= 1.10: all edges {}, all edges + Foxglove {}",
        verdict(ratios[0]),
        verdict(ratios[1])
    );
    Ok(text)
}
