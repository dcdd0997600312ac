//! `core3d bench record`: what `--record` costs. The geometric graph on the bundled Replica
//! frames, run alternately without a recording and with a recording of every edge: the core3d
//! channels alone (`--no-foxglove`), and with the Foxglove channels beside them, in zstd chunks
//! (the default) and in LZ4 chunks, and the core3d channels with the recorder threads at the
//! graph's priority rather than 10 nice steps down; `BUNDLED_REPEATS` times each, the median
//! wall times and their ratios to the baseline, the process's CPU time, the recorder's per step
//! and how long each run goes on after its graph's end. The bundled sample has 4 frames, so the
//! recorder's start and the compression of its last chunk, which no frame overlaps, weigh
//! heavily there; the same graph then runs on a synthetic recording of `LONG_FRAMES` frames at
//! Replica's 1200x680, where they weigh as in a real recording (core3d channels alone, with
//! Foxglove, and with Foxglove and the map snapshots every 5 frames instead of the default 30).
//! The recorded runs have the merger's snapshots on, as `--record` has, and each writes a new
//! file.

use crate::cli::record::{enable_snapshots, Recording, DEFAULT_SNAPSHOT_EVERY};
use crate::graph::{apply_input_path, parse_graph_file, validate, Graph, GraphSpec};
use crate::runtime::{run, RunOptions};
use crate::synth::{self, SynthOptions};
use anyhow::{anyhow, Context, Result};
use core3d_recording::{ChunkCompression, RecorderPriority, RecordingSummary};
use std::fmt::Write;
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

const GRAPH: &str = "graphs/geometric.yaml";

fn median(mut times: Vec<Duration>) -> Duration {
    times.sort();
    times[times.len() / 2]
}

/// A recorded variant: its label, whether it adds the Foxglove channels, its compression, the
/// recorder threads' priority and how often the merger emits map snapshots.
#[derive(Clone, Copy)]
struct Variant {
    label: &'static str,
    foxglove: bool,
    compression: ChunkCompression,
    priority: RecorderPriority,
    snapshot_every: usize,
}

/// What `--record` does with and without `--no-foxglove`: the target.
const VARIANTS_TARGET: [Variant; 2] = [
    Variant {
        label: "--record --no-foxglove (all edges)",
        foxglove: false,
        compression: ChunkCompression::Zstd,
        priority: RecorderPriority::Lowered,
        snapshot_every: DEFAULT_SNAPSHOT_EVERY,
    },
    Variant {
        label: "--record (all edges + Foxglove)",
        foxglove: true,
        compression: ChunkCompression::Zstd,
        priority: RecorderPriority::Lowered,
        snapshot_every: DEFAULT_SNAPSHOT_EVERY,
    },
];

/// The target's two, then the same in LZ4 chunks and at the graph's priority.
const VARIANTS: [Variant; 4] = [
    VARIANTS_TARGET[0],
    VARIANTS_TARGET[1],
    Variant {
        label: "the same in LZ4 chunks",
        compression: ChunkCompression::Lz4,
        ..VARIANTS_TARGET[1]
    },
    Variant {
        label: "all edges, recorder at graph priority",
        priority: RecorderPriority::Graph,
        ..VARIANTS_TARGET[0]
    },
];

/// One run: its wall time, how much of it came after the graph's end (the recorder catching
/// up), the process's CPU time, its frames and what the recorder did.
struct Timed {
    wall: Duration,
    tail: Duration,
    cpu: Duration,
    frames: u64,
    recording: Option<RecordingSummary>,
}

/// CPU time (user + system) of this process so far, from `/proc/self/stat` in clock ticks
/// (100 a second on Linux); zero where unavailable.
fn process_cpu_time() -> Duration {
    let ticks = std::fs::read_to_string("/proc/self/stat")
        .ok()
        .and_then(|text| cpu_ticks(&text));
    Duration::from_millis(ticks.unwrap_or(0) * 10)
}

/// utime + stime of a `/proc/PID/stat` line (its 14th and 15th fields).
fn cpu_ticks(stat: &str) -> Option<u64> {
    // The fields after the command name, which is in parentheses and may hold spaces and
    // parentheses itself: the first after the last `)` is the 3rd field.
    let fields: Vec<&str> = stat.rsplit_once(')')?.1.split_whitespace().collect();
    let user: u64 = fields.get(11)?.parse().ok()?;
    let system: u64 = fields.get(12)?.parse().ok()?;
    Some(user + system)
}

fn timed_run(graph: &crate::Graph, out: &Path, record: Option<(&Path, &Variant)>) -> Result<Timed> {
    let cpu = process_cpu_time();
    let started = Instant::now();
    let recording = record
        .map(|(path, variant)| {
            Recording::start(
                Some(path),
                variant.compression,
                variant.priority,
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
    let graph_done = Instant::now();
    let recording = recording.map(|r| r.finish()).transpose()?;
    Ok(Timed {
        wall: started.elapsed(),
        tail: graph_done.elapsed(),
        cpu: process_cpu_time().saturating_sub(cpu),
        frames: report.frames,
        recording,
    })
}

/// The 1-minute load average (`/proc/loadavg`), or "?" where unavailable.
fn load_average() -> String {
    std::fs::read_to_string("/proc/loadavg")
        .ok()
        .and_then(|text| text.split_whitespace().next().map(str::to_string))
        .unwrap_or_else(|| "?".into())
}

/// Milliseconds per frame of a total over `runs` runs of `frames` frames.
fn per_frame_ms(total: Duration, runs: usize, frames: u64) -> f64 {
    total.as_secs_f64() * 1e3 / (runs as f64 * frames.max(1) as f64)
}

/// The recorder's time per frame, averaged over a variant's runs, and how long a run went on
/// after its graph's end (`tails`, one per run).
fn recorder_line(summaries: &[RecordingSummary], tails: &[Duration], frames: u64) -> String {
    let runs = summaries.len();
    let tail_ms = tails.iter().sum::<Duration>().as_secs_f64() * 1e3 / tails.len().max(1) as f64;
    let sum = |f: fn(&RecordingSummary) -> Duration| -> f64 {
        per_frame_ms(summaries.iter().map(f).sum(), runs, frames)
    };
    format!(
        "recorder per frame: encode {:.1} ms, foxglove {:.1} ms, write (compress + CRC + file) {:.1} ms, finish {:.1} ms; CPU: encoder thread {:.1} ms, writer thread {:.1} ms; after the graph's end {tail_ms:.0} ms a run",
        sum(|s| s.times.encode),
        sum(|s| s.times.foxglove),
        sum(|s| s.times.write),
        sum(|s| s.times.finish),
        sum(|s| s.times.encoder_cpu),
        sum(|s| s.times.writer_cpu),
    )
}

/// The longer run's variants: the two of the target, and the map growing six times as often
/// in the viewer (what each snapshot costs: building the map so far, and recording it).
const LONG_VARIANTS: [Variant; 3] = [
    VARIANTS_TARGET[0],
    VARIANTS_TARGET[1],
    Variant {
        label: "the same, --snapshot-every 5",
        snapshot_every: 5,
        ..VARIANTS_TARGET[1]
    },
];

/// Frames, size and repeats of the longer run: a synthetic recording at Replica's resolution,
/// long enough that the recorder's start and its last chunk are a small part of the run, as
/// they are in a real recording.
const LONG_FRAMES: u32 = 60;
const LONG_REPEATS: usize = 5;
/// Repeats of the bundled run: each takes half a second, so its median needs more of them to
/// settle (at 5 the variants' order changed from one bench run to the next).
const BUNDLED_REPEATS: usize = 15;

pub fn record_overhead() -> Result<String> {
    let spec = parse_graph_file(Path::new(GRAPH))
        .with_context(|| format!("run the record benchmark from the repository root ({GRAPH})"))?;
    let scratch: PathBuf =
        std::env::temp_dir().join(format!("core3d-bench-record-{}", std::process::id()));
    std::fs::create_dir_all(&scratch)?;
    let result = measure_both(&spec, &scratch);
    let _ = std::fs::remove_dir_all(&scratch);
    result
}

fn measure_both(spec: &GraphSpec, scratch: &Path) -> Result<String> {
    let mut text = measure(
        &format!("{GRAPH} on its bundled frames"),
        spec,
        &scratch.join("bundled"),
        BUNDLED_REPEATS,
        &VARIANTS,
    )?;
    let synth = scratch.join("synth");
    let options = SynthOptions {
        frames: LONG_FRAMES,
        width: super::WIDTH,
        height: super::HEIGHT,
        ..Default::default()
    };
    synth::generate(&synth, &options, |_, _| {})?;
    let mut long = spec.clone();
    let path = synth.to_string_lossy().into_owned();
    apply_input_path(&mut long, &crate::builtin::registry(), &path).map_err(|d| anyhow!("{d}"))?;
    text.push_str(&measure(
        &format!(
            "{GRAPH} on a synthetic recording of {LONG_FRAMES} frames at {}x{}",
            super::WIDTH,
            super::HEIGHT
        ),
        &long,
        &scratch.join("long"),
        LONG_REPEATS,
        &LONG_VARIANTS,
    )?);
    Ok(text)
}

/// Runs `spec` alternately without a recording and with each variant, `repeats` times, and
/// reports the median wall times, their ratios and where the recorder's time went.
fn measure(
    title: &str,
    spec: &GraphSpec,
    scratch: &Path,
    repeats: usize,
    variants: &[Variant],
) -> Result<String> {
    let repeats = repeats.max(1);
    let graph = validate(spec, &crate::builtin::registry())?;
    // What `--record` runs: the graph with the merger's snapshots turned on.
    let recorded_graphs: Vec<Graph> = variants
        .iter()
        .map(|variant| {
            let mut recorded = graph.clone();
            enable_snapshots(&mut recorded, None, variant.snapshot_every);
            recorded
        })
        .collect();
    std::fs::create_dir_all(scratch)?;
    let load_before = load_average();
    let mut plain = Vec::new();
    let mut plain_cpu = Duration::ZERO;
    let mut recorded: Vec<Vec<Duration>> = variants.iter().map(|_| Vec::new()).collect();
    let mut recorded_cpu = vec![Duration::ZERO; variants.len()];
    let mut summaries: Vec<Vec<RecordingSummary>> = variants.iter().map(|_| Vec::new()).collect();
    let mut tails: Vec<Vec<Duration>> = variants.iter().map(|_| Vec::new()).collect();
    let mut bytes = vec![0u64; variants.len()];
    let mut frames = 0;
    for repeat in 0..repeats {
        let timed = timed_run(&graph, &scratch.join("plain"), None)?;
        plain.push(timed.wall);
        plain_cpu += timed.cpu;
        frames = timed.frames;
        for (index, variant) in variants.iter().enumerate() {
            let out = scratch.join(format!("recorded-{index}"));
            // A new file each time, as a new recording is: overwriting the last one would add
            // the file system's truncation of tens of MB (with `discard`, their trim) to the
            // recorded run.
            let mcap = scratch.join(format!("run-{repeat}-{index}.mcap"));
            let timed = timed_run(&recorded_graphs[index], &out, Some((&mcap, variant)))?;
            recorded[index].push(timed.wall);
            recorded_cpu[index] += timed.cpu;
            summaries[index].extend(timed.recording);
            tails[index].push(timed.tail);
            bytes[index] = std::fs::metadata(&mcap).map_or(0, |m| m.len());
            let _ = std::fs::remove_file(&mcap);
        }
    }
    let plain = median(plain);
    let mut text = String::new();
    let _ = writeln!(
        text,
        "record: {title} ({frames} frames, median of {repeats} alternating runs, {}, load average {load_before} before, {} after)",
        super::machine(),
        load_average()
    );
    let _ = writeln!(
        text,
        "  baseline: without --record            {:>8.3} s   (process CPU {:.0} ms a frame)",
        plain.as_secs_f64(),
        per_frame_ms(plain_cpu, repeats, frames)
    );
    let mut ratios = Vec::new();
    for (index, (variant, times)) in variants.iter().zip(recorded).enumerate() {
        let time = median(times);
        let ratio = time.as_secs_f64() / plain.as_secs_f64();
        ratios.push(ratio);
        let _ = writeln!(
            text,
            "  {:<37} {:>8.3} s   ratio = {ratio:.3}   ({:.1} MB written, process CPU {:.0} ms a frame)",
            variant.label,
            time.as_secs_f64(),
            bytes[index] as f64 / 1e6,
            per_frame_ms(recorded_cpu[index], repeats, frames)
        );
        let _ = writeln!(
            text,
            "    {}",
            recorder_line(&summaries[index], &tails[index], frames)
        );
    }
    // Every variant list starts with the target's two (`VARIANTS_TARGET`).
    let _ = writeln!(
        text,
        "  target ratio <= 1.10: all edges {}, all edges + Foxglove {}",
        super::met(ratios[0] <= 1.10),
        super::met(ratios[1] <= 1.10)
    );
    Ok(text)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn cpu_ticks_are_user_plus_system_after_a_command_name_with_parentheses() {
        // Fields 3..13 are 1..11 here; utime (14) is 250 and stime (15) is 30.
        let stat = "42 (core3d (x) y) R 1 2 3 4 5 6 7 8 9 10 250 30 0 0";
        assert_eq!(cpu_ticks(stat), Some(280));
        assert_eq!(cpu_ticks("42 (cut) R 1 2"), None);
    }

    #[test]
    fn per_frame_times_divide_by_runs_and_frames() {
        // 1.2 s over 3 runs of 4 frames: 100 ms a frame.
        let ms = per_frame_ms(Duration::from_millis(1200), 3, 4);
        assert!((ms - 100.0).abs() < 1e-9, "{ms}");
    }
}
