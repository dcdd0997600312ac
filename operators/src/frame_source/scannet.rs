//! ScanNet as exported by its SensReader (`color/`, `depth/`, `pose/`, `intrinsic/`).

use super::dataset::{FrameFiles, Layout, PoseSource};
use super::files;
use core3d_api::OperatorError;
use std::path::Path;

pub fn layout(root: &Path) -> Result<Layout, OperatorError> {
    let intrinsics = files::read_intrinsics_matrix(&root.join("intrinsic/intrinsic_depth.txt"))?;
    let depth_dir = root.join("depth");
    let frames = files::numbered_files(&depth_dir, "", ".png")?
        .into_iter()
        .map(|index| FrameFiles {
            index,
            timestamp_s: None,
            color: root.join("color").join(format!("{index}.jpg")),
            depth: depth_dir.join(format!("{index}.png")),
            pose: PoseSource::File(root.join("pose").join(format!("{index}.txt"))),
        })
        .collect();
    Ok(Layout {
        frames,
        intrinsics,
        declared_size: None,
        default_depth_scale: 1000.0,
        resize_color_to_depth: true,
        skip_invalid_poses: true,
    })
}
