//! `core3d bench`: measured speed, each number beside a baseline measured in the same run.
//!
//! - `pipeline`: a 5-node pass-through graph moving 1200x680 RGB-D frames, against raw
//!   crossbeam threads handing the same `Arc`s on (the floor) and against threads that copy
//!   each frame at every hop (what hand-off by reference avoids).
//! - `merger`: the merger on a synthetic scene with 1x and 10x as many objects; near-linear
//!   cost means a ratio near 10.
//! - `record`: the geometric graph with and without `--record` of every edge (`record.rs`).
//! - `embed` (its own module, not part of `all`): the CLIP crop embedder on a ViT-B/32-shaped
//!   encoder.
//! - `backproject`: see `backproject.rs`.
//! - `zenoh` (`zenoh.rs`, not part of `all`): frames between two processes over Zenoh
//!   against one process and raw Zenoh; peak memory with a stalled consumer.
//! - `masks` (`masks.rs`): SAM automatic masks with a random-weight SAM vit_b: decoder calls/s,
//!   masks per frame, the share of time outside onnxruntime; and (`semantic_masks.rs`) core3d's
//!   Semantic-SAM against Semantic-SAM's own PyTorch generator on the same image and weights.
//!   Not part of `all` (needs the models and a torch venv).

mod backproject;
#[cfg(feature = "models")]
mod embed;
#[cfg(feature = "models")]
mod masks;
#[cfg(feature = "recording")]
mod record;
#[cfg(feature = "models")]
mod semantic_masks;
#[cfg(feature = "distributed")]
mod zenoh;

use crate::graph::{validate, GraphSpec, NodeSpec};
use crate::runtime::{run, RunOptions};
use anyhow::{bail, Result};
use core3d_api::{CameraView, F32Array, Frame, Intrinsics, Mask, Segment3D, Segments3D};
use core3d_operators::merger::{Merger, MergerParams};
use crossbeam_channel::bounded;
use std::fmt::Write;
use std::sync::Arc;
use std::time::{Duration, Instant};

const WIDTH: u32 = 1200;
const HEIGHT: u32 = 680;
const STAGES: usize = 5;

/// Runs the named benchmark (`pipeline`, `merger` or `all`) and returns its report.
pub fn run_named(which: &str, frames: u64) -> Result<String> {
    let mut report = String::new();
    match which {
        "pipeline" => report.push_str(&pipeline(frames)?),
        "merger" => report.push_str(&merger_scaling()),
        #[cfg(feature = "recording")]
        "record" => report.push_str(&record::record_overhead()?),
        #[cfg(feature = "recording")]
        #[cfg(feature = "models")]
        "embed" => report.push_str(&embed::embed()?),
        "backproject" => report.push_str(&backproject::run()?),
        #[cfg(feature = "models")]
        "masks" => report.push_str(&masks::run()?),
        #[cfg(feature = "distributed")]
        "zenoh" => report.push_str(&zenoh::run_bench(frames)?),
        "all" => {
            report.push_str(&pipeline(frames)?);
            report.push('\n');
            report.push_str(&merger_scaling());
            #[cfg(feature = "recording")]
            {
                report.push('\n');
                report.push_str(&record::record_overhead()?);
            }
        }
        name if ["record", "embed", "masks", "zenoh"].contains(&name) => bail!(
            "benchmark `{which}` needs a feature this core3d was built without (see `cargo build --features`)"
        ),
        other => bail!(
            "unknown benchmark `{other}`; choose pipeline, merger, backproject, record, embed, masks, zenoh or all"
        ),
    }
    Ok(report)
}

pub(crate) fn machine() -> String {
    let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
    format!(
        "{cores} cores, {} build",
        if cfg!(debug_assertions) {
            "debug"
        } else {
            "release"
        }
    )
}

/// Frames per second of the core3d pass-through graph.
fn core3d_pipeline(frames: u64) -> Result<f64> {
    let mut spec = GraphSpec::new("bench-pipeline").node(
        NodeSpec::new("source", "frame_source/blank")
            .param("count", frames)
            .param("width", WIDTH)
            .param("height", HEIGHT),
    );
    let mut previous = "source".to_string();
    for stage in 1..STAGES - 1 {
        let id = format!("relay{stage}");
        spec = spec.node(
            NodeSpec::new(&id, "util/relay_frames").input("frames", &format!("{previous}/frames")),
        );
        previous = id;
    }
    spec = spec.node(
        NodeSpec::new("sink", "util/discard_frames").input("frames", &format!("{previous}/frames")),
    );
    let graph = validate(&spec, &crate::builtin::registry())?;
    let report = run(&graph, &RunOptions::default())?;
    Ok(report.frames as f64 / report.elapsed.as_secs_f64())
}

fn blank_frame() -> Frame {
    let pixels = (WIDTH * HEIGHT) as usize;
    Frame {
        index: 0,
        timestamp_s: 0.0,
        width: WIDTH,
        height: HEIGHT,
        rgb: vec![128; pixels * 3],
        depth_m: F32Array(vec![2.0; pixels]),
        camera_to_world: [
            1.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 1.0,
        ],
        intrinsics: Intrinsics {
            fx: 600.0,
            fy: 600.0,
            cx: 599.5,
            cy: 339.5,
        },
        source: "bench".into(),
    }
}

/// Frames per second of `STAGES` raw threads over bounded channels; `copy` deep-copies the
/// frame at every hop.
fn raw_threads(frames: u64, copy: bool) -> f64 {
    let template = Arc::new(blank_frame());
    let started = Instant::now();
    let (first_sender, mut receiver) = bounded::<Arc<Frame>>(4);
    let mut handles = Vec::new();
    for _ in 1..STAGES - 1 {
        let (sender, next) = bounded::<Arc<Frame>>(4);
        let input = receiver;
        handles.push(std::thread::spawn(move || {
            for frame in input {
                let frame = if copy {
                    Arc::new((*frame).clone())
                } else {
                    frame
                };
                if sender.send(frame).is_err() {
                    break;
                }
            }
        }));
        receiver = next;
    }
    let sink = std::thread::spawn(move || receiver.iter().count());
    for _ in 0..frames {
        let frame = if copy {
            Arc::new((*template).clone())
        } else {
            template.clone()
        };
        if first_sender.send(frame).is_err() {
            break;
        }
    }
    drop(first_sender);
    for handle in handles {
        let _ = handle.join();
    }
    let received = sink.join().unwrap_or(0);
    received as f64 / started.elapsed().as_secs_f64()
}

fn pipeline(frames: u64) -> Result<String> {
    let frames = frames.max(10);
    let copied_frames = (frames / 10).max(10);
    let core3d = core3d_pipeline(frames)?;
    let raw = raw_threads(frames, false);
    let copied = raw_threads(copied_frames, true);
    let mut text = String::new();
    let _ = writeln!(
        text,
        "pipeline: {STAGES} nodes passing {WIDTH}x{HEIGHT} RGB-D frames ({frames} frames, {})",
        machine()
    );
    let _ = writeln!(
        text,
        "  core3d graph (Arc hand-off)     {core3d:>10.0} frames/s"
    );
    let _ = writeln!(
        text,
        "  baseline: raw crossbeam threads  {raw:>10.0} frames/s   core3d/raw = {:.2}",
        core3d / raw
    );
    let _ = writeln!(
        text,
        "  baseline: copy at every hop      {copied:>10.0} frames/s   core3d/copy = {:.1}x",
        core3d / copied
    );
    let _ = writeln!(text, "  target >= 1000 frames/s: {}", met(core3d >= 1000.0));
    Ok(text)
}

/// A tiny deterministic generator (64-bit LCG), so every run measures the same scene.
struct Lcg(u64);

impl Lcg {
    fn unit(&mut self) -> f32 {
        self.0 = self
            .0
            .wrapping_mul(6_364_136_223_846_793_005)
            .wrapping_add(1_442_695_040_888_963_407);
        (self.0 >> 40) as f32 / (1u64 << 24) as f32
    }
}

/// `views` frames, each holding one partial view (a jittered 0.3 m slab of its surface) of
/// every one of `objects` cubes laid out on a 1 m grid.
fn synthetic_views(objects: usize, views: usize) -> Vec<Arc<Segments3D>> {
    let mut random = Lcg(objects as u64 * 7919 + views as u64);
    let side = (objects as f32).sqrt().ceil() as usize;
    let mask = Mask::from_pixels(&[(0, 0)], 1.0, 0).unwrap_or(Mask {
        bbox: Default::default(),
        bits: Vec::new(),
        area: 0,
        score: 1.0,
        level: 0,
        stability: None,
    });
    (0..views)
        .map(|view| {
            let segments = (0..objects)
                .map(|object| {
                    let (ox, oy) = ((object % side) as f32, (object / side) as f32);
                    let (jx, jy) = (random.unit() * 0.04, random.unit() * 0.04);
                    let start = 0.05 * (view % 3) as f32;
                    let mut points = Vec::new();
                    for i in 0..30 {
                        for j in 0..30 {
                            for k in 0..3 {
                                points.extend_from_slice(&[
                                    ox + jx + start + i as f32 * 0.01,
                                    oy + jy + j as f32 * 0.01,
                                    k as f32 * 0.01,
                                ]);
                            }
                        }
                    }
                    Segment3D {
                        mask: mask.clone(),
                        colors: vec![128; points.len()],
                        points: F32Array(points),
                        pixel_count: 2700,
                        mean_depth_m: 2.0,
                        embedding: Some(F32Array(vec![1.0; 16])),
                        semantic_weight: 1.0,
                        source_mask: object as u32,
                        touching: Vec::new(),
                    }
                })
                .collect();
            Arc::new(Segments3D {
                camera: CameraView {
                    frame_index: view as u64,
                    width: WIDTH,
                    height: HEIGHT,
                    intrinsics: blank_frame().intrinsics,
                    camera_to_world: blank_frame().camera_to_world,
                    source: String::new(),
                },
                segments,
            })
        })
        .collect()
}

/// Best of three: seconds to merge the views, the objects found and the merger's heap bytes.
fn time_merger(views: &[Arc<Segments3D>]) -> (Duration, usize, usize) {
    let mut best = Duration::MAX;
    let (mut objects, mut bytes) = (0, 0);
    for _ in 0..3 {
        let started = Instant::now();
        let mut merger = Merger::new(MergerParams::default());
        for view in views {
            merger.add(view.clone());
        }
        objects = merger.map().objects.len();
        best = best.min(started.elapsed());
        bytes = merger.heap_bytes();
    }
    (best, objects, bytes)
}

/// A target's verdict in a benchmark report.
fn met(yes: bool) -> &'static str {
    if yes {
        "met"
    } else {
        "NOT met"
    }
}

fn merger_scaling() -> String {
    let views = 8;
    let base = 40;
    let (small_time, small_objects, _) = time_merger(&synthetic_views(base, views));
    let (large_time, large_objects, _) = time_merger(&synthetic_views(base * 10, views));
    let ratio = large_time.as_secs_f64() / small_time.as_secs_f64();
    let mut text = String::new();
    let _ = writeln!(
        text,
        "merger: {views} views per object, 2700 points per view ({})",
        machine()
    );
    let _ = writeln!(
        text,
        "  baseline 1x:  {base:>4} objects -> {small_objects:>4} merged in {:>8.1} ms",
        small_time.as_secs_f64() * 1e3
    );
    let _ = writeln!(
        text,
        "  10x:         {:>4} objects -> {large_objects:>4} merged in {:>8.1} ms",
        base * 10,
        large_time.as_secs_f64() * 1e3
    );
    let _ = writeln!(
        text,
        "  time ratio 10x/1x = {ratio:.2} (a map ten times as large: no target; the target, <= 12 for 10x the views of one map, is below)"
    );
    // Scaling in views: the same objects seen 10x as often.
    let objects = 20;
    let few = 30;
    let (few_time, few_objects, few_bytes) = time_merger(&synthetic_views(objects, few));
    let (many_time, many_objects, many_bytes) = time_merger(&synthetic_views(objects, few * 10));
    let time_ratio = many_time.as_secs_f64() / few_time.as_secs_f64();
    let memory_ratio = many_bytes as f64 / few_bytes.max(1) as f64;
    let _ = writeln!(
        text,
        "merger: {objects} objects, views per object 1x and 10x"
    );
    for (count, time, found, bytes) in [
        (few, few_time, few_objects, few_bytes),
        (few * 10, many_time, many_objects, many_bytes),
    ] {
        let _ = writeln!(
            text,
            "  {count:>4} views -> {found:>4} objects in {:>8.1} ms, merger holds {:>7.1} MB",
            time.as_secs_f64() * 1e3,
            bytes as f64 / 1e6
        );
    }
    let _ = writeln!(
        text,
        "  time ratio 10x/1x = {time_ratio:.2} (target <= 12: {}), memory ratio = {memory_ratio:.2} (target <= 1.5: {})",
        met(time_ratio <= 12.0),
        met(memory_ratio <= 1.5)
    );
    text
}
