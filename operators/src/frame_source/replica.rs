//! Replica as rendered for NICE-SLAM.

use super::dataset::{FrameFiles, Layout, PoseSource};
use super::files;
use core3d_api::{Intrinsics, OperatorError};
use serde::{Deserialize, Serialize};
use std::path::Path;

/// `cam_params.json` of the NICE-SLAM Replica layout.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct CamParamsFile {
    pub camera: CamParams,
}

#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct CamParams {
    pub w: u32,
    pub h: u32,
    pub fx: f64,
    pub fy: f64,
    pub cx: f64,
    pub cy: f64,
    /// Raw depth units per metre.
    pub scale: f64,
}

pub fn layout(root: &Path) -> Result<Layout, OperatorError> {
    let cam_path = root.join("cam_params.json");
    let cam: CamParamsFile = serde_json::from_str(&files::read_text(&cam_path)?)
        .map_err(|e| OperatorError::file(&cam_path, format!("malformed camera params: {e}")))?;
    let cam = cam.camera;
    let intrinsics = Intrinsics {
        fx: cam.fx,
        fy: cam.fy,
        cx: cam.cx,
        cy: cam.cy,
    };
    files::check_intrinsics(&intrinsics, &cam_path)?;
    if !(cam.scale.is_finite() && cam.scale > 0.0) {
        return Err(OperatorError::file(
            &cam_path,
            "camera scale must be positive",
        ));
    }

    let traj_path = root.join("traj.txt");
    let traj = files::read_text(&traj_path)?;
    let mut poses = Vec::new();
    for (line_number, line) in traj
        .lines()
        .enumerate()
        .filter(|(_, l)| !l.trim().is_empty())
    {
        let numbers = files::parse_numbers(line, &traj_path)?;
        let pose = files::parse_pose(&numbers, &traj_path).map_err(|_| {
            OperatorError::file(
                &traj_path,
                format!(
                    "line {}: a pose needs 16 numbers, found {}",
                    line_number + 1,
                    numbers.len()
                ),
            )
        })?;
        poses.push(pose);
    }

    let results = root.join("results");
    let frames = files::numbered_files(&results, "frame", ".jpg")?
        .into_iter()
        .map(|index| FrameFiles {
            index,
            timestamp_s: None,
            color: results.join(format!("frame{index:06}.jpg")),
            depth: results.join(format!("depth{index:06}.png")),
            pose: match poses.get(index as usize) {
                Some(pose) => PoseSource::Inline(*pose, traj_path.clone()),
                None => PoseSource::Missing(
                    traj_path.clone(),
                    format!("has {} poses, none for frame {index}", poses.len()),
                ),
            },
        })
        .collect();
    Ok(Layout {
        frames,
        intrinsics,
        declared_size: Some((cam.w, cam.h, cam_path)),
        default_depth_scale: cam.scale,
        resize_color_to_depth: false,
        skip_invalid_poses: false,
    })
}
