//! Building and running a graph from Rust code instead of YAML.
//!
//! `cargo run --release --example build_graph [RECORDING] [OUT]` fuses a Replica-layout
//! recording (default: the bundled sample) into a map and prints its largest objects.

use core3d::graph::{validate, GraphSpec, NodeSpec};
use core3d::{run, RunOptions};

fn main() -> anyhow::Result<()> {
    let mut args = std::env::args().skip(1);
    let recording = args
        .next()
        .unwrap_or_else(|| "examples/data/replica-office0-4f".to_string());
    let out = args.next().unwrap_or_else(|| "out/build_graph".to_string());

    let spec = GraphSpec::new("built-in-code")
        .node(NodeSpec::new("frames", "frame_source/replica").param("path", recording.as_str()))
        .node(
            NodeSpec::new("masks", "mask_generator/geometric")
                .input("frames", "frames/frames")
                .replicas(2),
        )
        .node(NodeSpec::new("segments", "back_projector/dbscan").input("masks", "masks/masks"))
        .node(
            NodeSpec::new("merge", "merger/iov")
                .input("segments", "segments/segments")
                .param("gamma", 0.3),
        )
        .node(NodeSpec::new("write", "map_writer/files").input("map", "merge/map"));
    let graph = validate(&spec, &core3d::builtin::registry())?;
    let report = run(
        &graph,
        &RunOptions {
            out_dir: out.clone().into(),
            ..RunOptions::default()
        },
    )?;

    let map = core3d_operators::map_writer::read_map(std::path::Path::new(&out))?;
    println!(
        "{} frames -> {} objects in {:.2} s (written to {out})",
        report.frames,
        map.objects.len(),
        report.elapsed.as_secs_f64()
    );
    let mut objects: Vec<_> = map.objects.iter().collect();
    objects.sort_by_key(|o| std::cmp::Reverse(o.point_count()));
    for object in objects.iter().take(5) {
        println!(
            "  object {:>3}: {:>6} points, {} views, centroid ({:.2}, {:.2}, {:.2})",
            object.id,
            object.point_count(),
            object.view_count(),
            object.centroid[0],
            object.centroid[1],
            object.centroid[2]
        );
    }
    Ok(())
}
