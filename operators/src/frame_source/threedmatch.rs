//! 3DMatch / 7-Scenes: `seq-XX/frame-NNNNNN.{color.png,depth.png,pose.txt}`.

use super::dataset::{FrameFiles, Layout, PoseSource};
use super::files;
use core3d_api::OperatorError;
use std::path::Path;

pub fn layout(root: &Path) -> Result<Layout, OperatorError> {
    let intrinsics = files::read_intrinsics_matrix(&root.join("camera-intrinsics.txt"))?;
    let entries = std::fs::read_dir(root).map_err(|e| OperatorError::file(root, e))?;
    let mut sequences: Vec<_> = entries
        .filter_map(|e| e.ok())
        .map(|e| e.path())
        .filter(|p| {
            p.is_dir()
                && p.file_name()
                    .is_some_and(|n| n.to_string_lossy().starts_with("seq-"))
        })
        .collect();
    sequences.sort();
    if sequences.is_empty() {
        return Err(OperatorError::file(root, "no seq-XX folder found"));
    }
    let mut frames = Vec::new();
    for sequence in sequences {
        for index in files::numbered_files(&sequence, "frame-", ".color.png")? {
            let stem = sequence.join(format!("frame-{index:06}"));
            let with = |suffix: &str| {
                let mut path = stem.clone().into_os_string();
                path.push(suffix);
                std::path::PathBuf::from(path)
            };
            frames.push(FrameFiles {
                index,
                timestamp_s: None,
                color: with(".color.png"),
                depth: with(".depth.png"),
                pose: PoseSource::File(with(".pose.txt")),
            });
        }
    }
    Ok(Layout {
        frames,
        intrinsics,
        declared_size: None,
        default_depth_scale: 1000.0,
        resize_color_to_depth: false,
        skip_invalid_poses: false,
    })
}
