//! `frame_source/mcap`: frames from an MCAP file. On core3d's own recordings it replays the
//! recorded `core3d.Frame` channel bit for bit; on recordings made by other tools (ROS 2
//! `ros2 bag record`, the Foxglove SDK) it assembles frames from a colour, a depth, a
//! calibration and a pose topic ([`crate::sensor`]).

use crate::reader;
use crate::replay::RecordedStream;
use crate::sensor::assemble::{self, CameraAxes, FrameStream, SensorTopics};
use core3d_api::ParamDocs;
use core3d_api::{
    require_non_negative, require_positive, Frame, NodeInstance, OperatorDescriptor, OperatorError,
    Outputs, ParamProblem, Params, Source, SourceStatus,
};
use core3d_api::{BuildContext, OutPort, Output};
use serde::{Deserialize, Serialize};
use std::path::Path;

/// The frames, as the frame sources of `core3d-operators` name them.
const FRAMES: OutPort<Frame> = OutPort::new(crate::replay::FRAMES);

/// Params of `frame_source/mcap`.
#[derive(Clone, Debug, Serialize, Deserialize, ParamDocs)]
#[serde(default, deny_unknown_fields)]
pub struct McapSourceParams {
    /// the MCAP file (required; `core3d run --input` sets it)
    pub path: String,
    /// core3d recordings: the recorded frame edge `/NODE/PORT` (null: the only core3d.Frame
    /// channel)
    pub topic: Option<String>,
    /// other recordings: sensor_msgs/msg/Image or CompressedImage, foxglove.RawImage or
    /// CompressedImage (rgb8, bgr8, rgba8, bgra8, mono8, jpeg, png)
    pub color_topic: Option<String>,
    /// other recordings: depth image (16UC1/mono16 raw units, 32FC1 metres, 16-bit png),
    /// registered to colour
    pub depth_topic: Option<String>,
    /// other recordings: sensor_msgs/msg/CameraInfo or foxglove.CameraCalibration
    pub camera_info_topic: Option<String>,
    /// other recordings: tf2_msgs/msg/TFMessage, geometry_msgs/msg/PoseStamped,
    /// foxglove.FrameTransform(s)
    pub pose_topic: Option<String>,
    /// the map's frame in the transform tree (null: the root above camera_frame)
    pub world_frame: Option<String>,
    /// the camera's frame in the transform tree (null: the depth images' frame_id)
    pub camera_frame: Option<String>,
    /// `optical`: camera_frame is x right, y down, z forward (ROS *_optical_frame, OpenCV);
    /// `body`: x forward, y left, z up
    pub camera_axes: CameraAxes,
    /// integer depth: raw units per metre (1000 for millimetres)
    pub depth_scale: f64,
    /// depth beyond this many metres is invalid (0: no limit)
    pub depth_trunc: f64,
    /// colour and pose must lie within this of each depth image's time; other depth images are
    /// skipped with a count in the log
    pub time_tolerance_ms: f64,
    /// use every stride-th frame
    pub stride: u32,
    /// stop after this many frames (null: all)
    pub max_frames: Option<u64>,
}

impl Default for McapSourceParams {
    fn default() -> Self {
        Self {
            path: String::new(),
            topic: None,
            color_topic: None,
            depth_topic: None,
            camera_info_topic: None,
            pose_topic: None,
            world_frame: None,
            camera_frame: None,
            camera_axes: CameraAxes::Optical,
            depth_scale: 1000.0,
            depth_trunc: 10.0,
            time_tolerance_ms: 20.0,
            stride: 1,
            max_frames: None,
        }
    }
}

const FOREIGN: [&str; 4] = [
    "color_topic",
    "depth_topic",
    "camera_info_topic",
    "pose_topic",
];

impl Params for McapSourceParams {
    fn check(&self) -> Vec<ParamProblem> {
        let mut problems = Vec::new();
        if self.path.trim().is_empty() {
            problems.push(ParamProblem::new(
                "path",
                "missing param `path`: set it in the graph, with --input PATH or --set NODE.path=PATH",
            ));
        }
        let given = [
            &self.color_topic,
            &self.depth_topic,
            &self.camera_info_topic,
            &self.pose_topic,
        ];
        if given.iter().any(|t| t.is_some()) {
            for (name, value) in FOREIGN.iter().zip(given) {
                if value.is_none() {
                    problems.push(ParamProblem::new(
                        name,
                        format!(
                            "missing param `{name}`: reading another tool's recording needs {}",
                            FOREIGN.join(", ")
                        ),
                    ));
                }
            }
            if self.topic.is_some() {
                problems.push(ParamProblem::new(
                    "topic",
                    "`topic` (a core3d frame channel) and the sensor topics exclude each other",
                ));
            }
        }
        require_positive(&mut problems, "depth_scale", self.depth_scale);
        require_non_negative(&mut problems, "depth_trunc", self.depth_trunc);
        require_non_negative(&mut problems, "time_tolerance_ms", self.time_tolerance_ms);
        if self.stride == 0 {
            problems.push(ParamProblem::new("stride", "stride must be at least 1"));
        }
        problems
    }
}

enum Frames {
    Recorded {
        stream: Box<RecordedStream<Frame>>,
        stride: u32,
    },
    Sensor(Box<FrameStream>),
}

struct McapFrameSource {
    frames: Frames,
    expected: Option<u64>,
    seq: u64,
    output: Output<Frame>,
}

impl Source for McapFrameSource {
    fn next(&mut self, outputs: &mut Outputs<'_>) -> Result<SourceStatus, OperatorError> {
        let frame = match &mut self.frames {
            Frames::Recorded { stream, stride } => {
                let frame = stream.next_message()?;
                // The frames between two used ones are read and dropped.
                for _ in 1..*stride {
                    if stream.next_message()?.is_none() {
                        break;
                    }
                }
                frame
            }
            Frames::Sensor(stream) => stream.next_frame()?,
        };
        match frame {
            Some(frame) => {
                self.output.send(outputs, self.seq, frame)?;
                self.seq += 1;
                Ok(SourceStatus::Continue)
            }
            None => Ok(SourceStatus::Exhausted),
        }
    }

    fn expected_len(&self) -> Option<u64> {
        self.expected
    }
}

fn build(params: McapSourceParams, context: &BuildContext) -> Result<NodeInstance, OperatorError> {
    let output = context.output(FRAMES)?;
    let path = Path::new(&params.path);
    if !path.is_file() {
        return Err(OperatorError::file(path, "MCAP file not found"));
    }
    let source = if let (Some(color), Some(depth), Some(camera_info), Some(pose)) = (
        &params.color_topic,
        &params.depth_topic,
        &params.camera_info_topic,
        &params.pose_topic,
    ) {
        let plan = assemble::plan(
            path,
            SensorTopics {
                color: color.clone(),
                depth: depth.clone(),
                camera_info: camera_info.clone(),
                pose: pose.clone(),
                world_frame: params.world_frame.clone(),
                camera_frame: params.camera_frame.clone(),
                depth_scale: params.depth_scale,
                depth_trunc: params.depth_trunc,
                tolerance_ns: (params.time_tolerance_ms * 1e6).round() as u64,
                camera_axes: params.camera_axes,
                stride: params.stride as usize,
                max_frames: params.max_frames,
            },
        )?;
        let stream = FrameStream::new(plan)?;
        McapFrameSource {
            expected: Some(stream.len() as u64),
            frames: Frames::Sensor(Box::new(stream)),
            seq: 0,
            output,
        }
    } else {
        let max = params
            .max_frames
            .map(|m| m.saturating_mul(params.stride as u64));
        let stream = RecordedStream::<Frame>::open(path, params.topic.as_deref(), max)
            .map_err(|e| explain_foreign(path, e))?;
        McapFrameSource {
            frames: Frames::Recorded {
                stream: Box::new(stream),
                stride: params.stride,
            },
            expected: params.max_frames,
            seq: 0,
            output,
        }
    };
    Ok(NodeInstance::Source(Box::new(source)))
}

/// A file without core3d frames is most likely another tool's recording: say which params
/// read it.
fn explain_foreign(path: &Path, error: OperatorError) -> OperatorError {
    let has_core3d = reader::channels(path)
        .map(|channels| channels.iter().any(|c| c.schema.starts_with("core3d.")))
        .unwrap_or(true);
    if has_core3d {
        error
    } else {
        OperatorError::invalid(format!(
            "{error}; for a recording made by another tool (ROS 2, Foxglove) set {}",
            FOREIGN.join(", ")
        ))
    }
}

pub fn descriptor() -> OperatorDescriptor {
    OperatorDescriptor::new::<McapSourceParams, _>(
        "frame_source/mcap",
        "Frames from an MCAP file: core3d's own --record files (exact replay), or ROS 2 / Foxglove camera recordings (colour + depth + calibration + TF/pose topics)",
        build,
    )
    .output(FRAMES.spec("RGB-D frames in recording order"))
    .frame_source("path")
}
