//! The shared frame source: a layout lists frame files, this loads and checks them.

use super::files::{self, rigid_pose_problem};
use super::FRAMES;
use core3d_api::{
    require_at_least_one, require_non_negative, require_positive, BuildContext, F32Array, Frame,
    Intrinsics, NodeInstance, OperatorError, Output, Outputs, ParamDocs, ParamProblem, Params,
    Source, SourceStatus,
};
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

/// What to do with a frame whose files are missing or malformed.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum OnBadFrame {
    /// Stop the run with an error naming the file.
    Error,
    /// Warn and go on with the next frame.
    Skip,
}

/// Params shared by every dataset frame source.
#[derive(Clone, Debug, Serialize, Deserialize, ParamDocs)]
#[serde(default, deny_unknown_fields)]
pub struct SourceParams {
    /// root folder of the recording (required; `core3d run --input` sets it)
    pub path: String,
    /// use every stride-th frame
    pub stride: u32,
    /// stop after this many frames (null: all)
    pub max_frames: Option<u64>,
    /// raw depth units per metre (null: the layout's, e.g. 6553.5 Replica, 1000 ScanNet/3DMatch)
    pub depth_scale: Option<f64>,
    /// depth beyond this many metres is invalid (0: no limit)
    pub depth_trunc: f64,
    /// nominal frame rate for timestamps of layouts that store none (all but TUM)
    pub fps: f64,
    /// `error` stops at a missing or malformed frame; `skip` warns and goes on
    pub on_bad_frame: OnBadFrame,
}

impl Default for SourceParams {
    fn default() -> Self {
        Self {
            path: String::new(),
            stride: 1,
            max_frames: None,
            depth_scale: None,
            depth_trunc: 10.0,
            fps: 30.0,
            on_bad_frame: OnBadFrame::Error,
        }
    }
}

impl Params for SourceParams {
    fn check(&self) -> Vec<ParamProblem> {
        let mut problems = Vec::new();
        if self.path.trim().is_empty() {
            problems.push(ParamProblem::new(
                "path",
                "missing param `path`: set it in the graph, with --input PATH or --set NODE.path=PATH",
            ));
        }
        require_at_least_one(&mut problems, "stride", self.stride as u64);
        if let Some(scale) = self.depth_scale {
            require_positive(&mut problems, "depth_scale", scale);
        }
        require_non_negative(&mut problems, "depth_trunc", self.depth_trunc);
        require_positive(&mut problems, "fps", self.fps);
        problems
    }
}

/// Where a frame's pose comes from.
#[derive(Clone, Debug)]
pub enum PoseSource {
    /// Already read (one line of a trajectory file, named for messages).
    Inline([f64; 16], PathBuf),
    /// A per-frame pose file.
    File(PathBuf),
    /// Not available; the message says why.
    Missing(PathBuf, String),
}

/// The files of one frame.
#[derive(Clone, Debug)]
pub struct FrameFiles {
    pub index: u64,
    /// The recording's own time of the frame (TUM), in seconds; `None`: `index / fps`.
    pub timestamp_s: Option<f64>,
    pub color: PathBuf,
    pub depth: PathBuf,
    pub pose: PoseSource,
}

/// What a layout finds in a recording folder.
pub struct Layout {
    pub frames: Vec<FrameFiles>,
    pub intrinsics: Intrinsics,
    /// Expected image size, when the layout declares one, and the file that declares it.
    pub declared_size: Option<(u32, u32, PathBuf)>,
    pub default_depth_scale: f64,
    /// ScanNet: colour is larger than depth and is resized to it.
    pub resize_color_to_depth: bool,
    /// ScanNet: frames with an invalid (inf) pose are skipped with a warning.
    pub skip_invalid_poses: bool,
}

pub type LayoutFn = fn(&Path) -> Result<Layout, OperatorError>;

pub fn build(
    params: SourceParams,
    layout: LayoutFn,
    context: &BuildContext,
) -> Result<NodeInstance, OperatorError> {
    let output = context.output(FRAMES)?;
    let root = PathBuf::from(&params.path);
    if !root.is_dir() {
        return Err(OperatorError::file(&root, "recording folder not found"));
    }
    let mut layout = layout(&root)?;
    if layout.frames.is_empty() {
        return Err(OperatorError::file(&root, "no frames found in this folder"));
    }
    let frames: Vec<FrameFiles> = layout
        .frames
        .drain(..)
        .step_by(params.stride as usize)
        .take(params.max_frames.map_or(usize::MAX, |m| m as usize))
        .collect();
    Ok(NodeInstance::Source(Box::new(DatasetSource {
        depth_scale: params.depth_scale.unwrap_or(layout.default_depth_scale),
        params,
        layout,
        frames,
        cursor: 0,
        seq: 0,
        output,
    })))
}

struct DatasetSource {
    params: SourceParams,
    layout: Layout,
    frames: Vec<FrameFiles>,
    depth_scale: f64,
    cursor: usize,
    seq: u64,
    output: Output<Frame>,
}

/// A frame that could not be loaded, and whether the layout always skips such frames.
struct BadFrame {
    error: OperatorError,
    always_skip: bool,
}

impl From<OperatorError> for BadFrame {
    fn from(error: OperatorError) -> Self {
        Self {
            error,
            always_skip: false,
        }
    }
}

impl DatasetSource {
    fn read_pose(&self, pose: &PoseSource) -> Result<[f64; 16], BadFrame> {
        let (matrix, path) = match pose {
            PoseSource::Inline(matrix, path) => (*matrix, path.clone()),
            PoseSource::File(path) => {
                let numbers = files::parse_numbers(&files::read_text(path)?, path)?;
                (files::parse_pose(&numbers, path)?, path.clone())
            }
            PoseSource::Missing(path, why) => {
                return Err(OperatorError::file(path, why).into());
            }
        };
        if let Some(problem) = rigid_pose_problem(&matrix) {
            let invalid_scannet_pose =
                self.layout.skip_invalid_poses && matrix.iter().any(|v| !v.is_finite());
            return Err(BadFrame {
                error: OperatorError::file(&path, problem),
                always_skip: invalid_scannet_pose,
            });
        }
        Ok(matrix)
    }

    fn load(&self, files: &FrameFiles) -> Result<Frame, BadFrame> {
        let camera_to_world = self.read_pose(&files.pose)?;
        let depth = files::read_depth(&files.depth, self.depth_scale, self.params.depth_trunc)?;
        let mut color = files::read_color(&files.color)?;
        if self.layout.resize_color_to_depth {
            color = files::resize_color(color, depth.width, depth.height);
        }
        if (color.width, color.height) != (depth.width, depth.height) {
            return Err(OperatorError::file(
                &files.depth,
                format!(
                    "depth is {}x{} but colour {} is {}x{}",
                    depth.width,
                    depth.height,
                    files.color.display(),
                    color.width,
                    color.height
                ),
            )
            .into());
        }
        if let Some((width, height, declared_by)) = &self.layout.declared_size {
            if (*width, *height) != (depth.width, depth.height) {
                return Err(OperatorError::file(
                    &files.depth,
                    format!(
                        "image is {}x{} but {} declares {width}x{height}",
                        depth.width,
                        depth.height,
                        declared_by.display()
                    ),
                )
                .into());
            }
        }
        Ok(Frame {
            index: files.index,
            timestamp_s: files
                .timestamp_s
                .unwrap_or(files.index as f64 / self.params.fps),
            width: depth.width,
            height: depth.height,
            rgb: color.rgb,
            depth_m: F32Array(depth.depth_m),
            camera_to_world,
            intrinsics: self.layout.intrinsics,
            source: files.color.display().to_string(),
        })
    }
}

impl Source for DatasetSource {
    fn next(&mut self, outputs: &mut Outputs<'_>) -> Result<SourceStatus, OperatorError> {
        while self.cursor < self.frames.len() {
            let files = &self.frames[self.cursor];
            self.cursor += 1;
            match self.load(files) {
                Ok(frame) => {
                    self.output.send(outputs, self.seq, frame)?;
                    self.seq += 1;
                    return Ok(SourceStatus::Continue);
                }
                Err(bad) if bad.always_skip || self.params.on_bad_frame == OnBadFrame::Skip => {
                    tracing::warn!("skipping frame {}: {}", files.index, bad.error);
                }
                Err(bad) => return Err(bad.error),
            }
        }
        Ok(SourceStatus::Exhausted)
    }

    fn expected_len(&self) -> Option<u64> {
        Some(self.frames.len() as u64)
    }
}
