//! `core3d bench record`: what `--record` costs. The geometric graph on the bundled Replica
//! frames, run alternately without and with a recording of every edge (core3d channels and
//! Foxglove channels) with LZ4 chunks (the default) and with zstd chunks, `repeats` times
//! each; the median wall times and their ratios.

use crate::graph::{parse_graph_file, validate};
use crate::recording::Recording;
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

fn timed_run(
    graph: &crate::Graph,
    out: &Path,
    record: Option<(&Path, ChunkCompression)>,
) -> Result<(Duration, u64)> {
    let started = Instant::now();
    let recording = record
        .map(|(path, compression)| Recording::start(Some(path), compression, None, true, None))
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
    let scratch: PathBuf =
        std::env::temp_dir().join(format!("core3d-bench-record-{}", std::process::id()));
    std::fs::create_dir_all(&scratch)?;
    let mcap = scratch.join("run.mcap");
    let (mut plain, mut recorded, mut zstd) = (Vec::new(), Vec::new(), Vec::new());
    let mut frames = 0;
    let (mut bytes, mut zstd_bytes) = (0, 0);
    let file_size = |path: &Path| std::fs::metadata(path).map_or(0, |m| m.len());
    for _ in 0..repeats {
        let (time, n) = timed_run(&graph, &scratch.join("plain"), None)?;
        plain.push(time);
        frames = n;
        let lz4 = Some((mcap.as_path(), ChunkCompression::Lz4));
        recorded.push(timed_run(&graph, &scratch.join("recorded"), lz4)?.0);
        bytes = file_size(&mcap);
        let zstd_run = Some((mcap.as_path(), ChunkCompression::Zstd));
        zstd.push(timed_run(&graph, &scratch.join("zstd"), zstd_run)?.0);
        zstd_bytes = file_size(&mcap);
    }
    let _ = std::fs::remove_dir_all(&scratch);
    let (plain, recorded, zstd) = (median(plain), median(recorded), median(zstd));
    let ratio = recorded.as_secs_f64() / plain.as_secs_f64();
    let mut text = String::new();
    let _ = writeln!(
        text,
        "record: {GRAPH} ({frames} frames, median of {repeats} alternating runs, {})",
        super::machine()
    );
    let _ = writeln!(
        text,
        "  baseline: without --record        {:>8.3} s",
        plain.as_secs_f64()
    );
    let _ = writeln!(
        text,
        "  --record (all edges + Foxglove)   {:>8.3} s   ratio = {ratio:.3}   ({:.1} MB written, LZ4)",
        recorded.as_secs_f64(),
        bytes as f64 / 1e6
    );
    let _ = writeln!(
        text,
        "  the same with zstd level 1        {:>8.3} s   ratio = {:.3}   ({:.1} MB written)",
        zstd.as_secs_f64(),
        zstd.as_secs_f64() / plain.as_secs_f64(),
        zstd_bytes as f64 / 1e6
    );
    let _ = writeln!(
        text,
        "  target ratio <= 1.10: {}",
        if ratio <= 1.10 { "met" } else { "NOT met" }
    );
    Ok(text)
}
