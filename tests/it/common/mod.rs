//! Helpers shared by the integration tests (over `core3d-test-support`).
#![allow(dead_code)]

pub mod mesh_distance;

use std::path::{Path, PathBuf};

pub use core3d_test_support::{root, run_core3d};

/// Runs a validated graph in-process, its outputs in `out`.
pub fn run_into(graph: &core3d::Graph, out: &Path) -> core3d::RunReport {
    core3d::run(
        graph,
        &core3d::RunOptions {
            out_dir: out.to_path_buf(),
            ..core3d::RunOptions::default()
        },
    )
    .unwrap()
}

pub fn replica_sample() -> PathBuf {
    root().join("examples/data/replica-office0-4f")
}

pub fn threedmatch_sample() -> PathBuf {
    root().join("tests/data/3dmatch-5f")
}

/// Copies a folder tree (for tests that damage a recording).
pub fn copy_tree(from: &Path, to: &Path) {
    std::fs::create_dir_all(to).unwrap();
    for entry in std::fs::read_dir(from).unwrap() {
        let entry = entry.unwrap();
        let target = to.join(entry.file_name());
        if entry.file_type().unwrap().is_dir() {
            copy_tree(&entry.path(), &target);
        } else {
            std::fs::copy(entry.path(), target).unwrap();
        }
    }
}

/// A synthetic room of `seed` (`core3d synth`) written into `out` with a single 16 x 16
/// frame: its objects, ground truth and Sr3D queries without the cost of rendering.
pub fn tiny_synth_room(out: &Path, seed: u64) {
    core3d::synth::generate(
        out,
        &core3d::synth::SynthOptions {
            seed,
            frames: 1,
            width: 16,
            height: 16,
            ..core3d::synth::SynthOptions::default()
        },
        |_, _| {},
    )
    .unwrap();
}
