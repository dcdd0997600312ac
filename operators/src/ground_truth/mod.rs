//! Ground truth: the file layout that `core3d synth` writes and the oracle operators and
//! metrics read, plus readers for the Replica and ScanNet semantic ground truth.
//!
//! A synthetic recording `DIR` holds, besides the Replica layout (`results/`, `traj.txt`,
//! `cam_params.json`): `labels/instanceNNNNNN.png` and `labels/semanticNNNNNN.png` (16-bit,
//! instance id + 1 and class id per pixel, 0 where nothing was hit), `gt/classes.json`,
//! `gt/points.ply` (surface samples with `class_id` and `instance_id`), `gt/instances.json`
//! and `sr3d/` (Sr3D+-schema objects and queries).

mod readers;

pub use readers::{read_ground_truth, GroundTruth};

use std::path::{Path, PathBuf};

pub fn instance_label_path(root: &Path, index: u64) -> PathBuf {
    root.join("labels").join(format!("instance{index:06}.png"))
}

pub fn semantic_label_path(root: &Path, index: u64) -> PathBuf {
    root.join("labels").join(format!("semantic{index:06}.png"))
}

/// The recording folder of a frame read from `.../DIR/results/frameNNNNNN.jpg`.
pub fn recording_root(frame_source: &str) -> Option<PathBuf> {
    let path = Path::new(frame_source);
    let results = path.parent()?;
    (results.file_name()? == "results").then(|| results.parent().map(Path::to_path_buf))?
}
