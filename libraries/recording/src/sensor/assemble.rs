//! Turns the topics of a foreign recording into frames. A first pass reads every message's
//! time, the calibration and the transforms, and decides the frames: each depth image takes
//! the colour image nearest in time (within the tolerance) and the camera pose at its own time
//! (interpolated along the transform chain). The second pass streams the file again and
//! decodes only the images of those frames, holding just the ones not yet used.

use super::decode::{
    self, CameraInfoMessage, ImagePixels, SchemaKind, SensorMessage, TransformMessage,
};
use super::images;
use super::tf::{TfProblem, TfTree};
use crate::reader::{self, ChannelSummary, MessageIter};
use core3d_api::{F32Array, Frame, Intrinsics, OperatorError};
use nalgebra::Matrix4;
use serde::{Deserialize, Serialize};
use std::collections::HashMap;
use std::path::{Path, PathBuf};

/// Read beside a TF `pose_topic` when the file has it: ROS's topic for the fixed links.
pub const STATIC_TF_TOPIC: &str = "/tf_static";

/// How the camera frame's axes are laid out.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum CameraAxes {
    /// x right, y down, z forward (ROS `*_optical_frame`, OpenCV): core3d's own convention.
    #[default]
    Optical,
    /// x forward, y left, z up (ROS body frames, REP 103).
    Body,
}

/// The topics and rules for assembling frames.
#[derive(Clone, Debug)]
pub struct SensorTopics {
    pub color: String,
    pub depth: String,
    pub camera_info: String,
    pub pose: String,
    pub world_frame: Option<String>,
    pub camera_frame: Option<String>,
    pub depth_scale: f64,
    pub depth_trunc: f64,
    pub tolerance_ns: u64,
    pub camera_axes: CameraAxes,
    pub stride: usize,
    pub max_frames: Option<u64>,
}

/// One planned frame: which depth and colour message (by position in their topic) and the pose.
#[derive(Clone, Debug)]
struct PlannedFrame {
    depth: usize,
    color: usize,
    stamp_ns: u64,
    camera_to_world: [f64; 16],
}

/// What the first pass found, and the frames it planned.
pub struct FramePlan {
    path: PathBuf,
    topics: SensorTopics,
    intrinsics: Intrinsics,
    calibration_size: (u32, u32),
    frames: Vec<PlannedFrame>,
    /// For each colour message, the last planned frame that uses it.
    color_last_use: HashMap<usize, usize>,
}

fn err(path: &Path, message: impl std::fmt::Display) -> OperatorError {
    OperatorError::file(path, message)
}

fn topic_list(channels: &[ChannelSummary]) -> String {
    let topics: Vec<String> = channels
        .iter()
        .map(|c| format!("{} ({})", c.topic, c.schema))
        .collect();
    if topics.is_empty() {
        "the file has no channels".into()
    } else {
        format!("topics in the file: {}", topics.join(", "))
    }
}

/// Checks that `topic` exists and has a schema the decoders read, of the kind its param needs.
fn check_topic(
    path: &Path,
    channels: &[ChannelSummary],
    param: &str,
    topic: &str,
    kind: SchemaKind,
) -> Result<(), OperatorError> {
    let Some(channel) = channels.iter().find(|c| c.topic == topic) else {
        return Err(err(
            path,
            format!("{param}: no topic `{topic}`; {}", topic_list(channels)),
        ));
    };
    match decode::schema_kind(&channel.schema, &channel.message_encoding) {
        Some(found) if found == kind => Ok(()),
        Some(found) => Err(err(
            path,
            format!(
                "{param}: topic `{topic}` carries `{}` ({found:?}), not the {kind:?} messages this param needs",
                channel.schema
            ),
        )),
        None => Err(err(
            path,
            format!(
                "{param}: topic `{topic}` has schema `{}` in `{}` encoding, which frame_source/mcap does not read; supported: {}",
                channel.schema, channel.message_encoding, decode::SUPPORTED
            ),
        )),
    }
}

/// Row-major 4x4 of the rotation taking optical axes into body axes: optical x (right) is
/// body -y, optical y (down) is body -z, optical z (forward) is body x.
const BODY_FROM_OPTICAL: [f64; 16] = [
    0.0, 0.0, 1.0, 0.0, //
    -1.0, 0.0, 0.0, 0.0, //
    0.0, -1.0, 0.0, 0.0, //
    0.0, 0.0, 0.0, 1.0,
];

fn row_major(matrix: &Matrix4<f64>) -> [f64; 16] {
    std::array::from_fn(|i| matrix[(i / 4, i % 4)])
}

/// The first pass.
pub fn plan(path: &Path, topics: SensorTopics) -> Result<FramePlan, OperatorError> {
    let channels = reader::channels(path).map_err(|e| OperatorError::invalid(e.to_string()))?;
    check_topic(
        path,
        &channels,
        "color_topic",
        &topics.color,
        SchemaKind::Image,
    )?;
    check_topic(
        path,
        &channels,
        "depth_topic",
        &topics.depth,
        SchemaKind::Image,
    )?;
    check_topic(
        path,
        &channels,
        "camera_info_topic",
        &topics.camera_info,
        SchemaKind::Calibration,
    )?;
    check_topic(
        path,
        &channels,
        "pose_topic",
        &topics.pose,
        SchemaKind::Transform,
    )?;
    // ROS publishes the fixed links of the TF tree once, on their own topic.
    let static_tf = channels
        .iter()
        .find(|c| {
            c.topic == STATIC_TF_TOPIC
                && c.schema == "tf2_msgs/msg/TFMessage"
                && topics.pose != STATIC_TF_TOPIC
        })
        .map(|c| c.topic.clone());

    let mut color_stamps = Vec::new();
    let mut depth_stamps: Vec<(u64, String)> = Vec::new();
    let mut calibration: Option<CameraInfoMessage> = None;
    let mut transforms: Vec<TransformMessage> = Vec::new();
    for message in reader::messages(path).map_err(|e| OperatorError::invalid(e.to_string()))? {
        let message = match message {
            Ok(message) => message,
            Err(error) => {
                tracing::warn!("{error}; using the messages before it");
                break;
            }
        };
        let topic = message.channel.topic.as_str();
        let interesting = [
            &topics.color,
            &topics.depth,
            &topics.camera_info,
            &topics.pose,
        ];
        let is_static_tf = static_tf.as_deref() == Some(topic);
        if !is_static_tf && !interesting.iter().any(|t| t.as_str() == topic) {
            continue;
        }
        let schema = message
            .channel
            .schema
            .as_ref()
            .map_or("", |s| s.name.as_str());
        let decoded = decode::decode(schema, &message.channel.message_encoding, &message.data)
            .map_err(|e| {
                err(
                    path,
                    format!("topic `{topic}` message {}: {e}", message.sequence),
                )
            })?;
        let stamp_or_log = |stamp: u64| if stamp == 0 { message.log_time } else { stamp };
        match decoded {
            Some(SensorMessage::Image(image)) if topic == topics.color => {
                color_stamps.push(stamp_or_log(image.stamp_ns));
            }
            Some(SensorMessage::Image(image)) if topic == topics.depth => {
                depth_stamps.push((stamp_or_log(image.stamp_ns), image.frame_id));
            }
            Some(SensorMessage::CameraInfo(info)) if topic == topics.camera_info => {
                calibration.get_or_insert(info);
            }
            Some(SensorMessage::Transforms(list)) if topic == topics.pose || is_static_tf => {
                transforms.extend(list.into_iter().map(|mut t| {
                    t.stamp_ns = stamp_or_log(t.stamp_ns);
                    t
                }));
            }
            _ => {
                return Err(err(
                    path,
                    format!(
                        "topic `{topic}` carries `{schema}`, which is not what its param expects"
                    ),
                ))
            }
        }
    }
    if depth_stamps.is_empty() {
        return Err(err(
            path,
            format!(
                "depth topic `{}` has no messages: colour without depth cannot make frames",
                topics.depth
            ),
        ));
    }
    if color_stamps.is_empty() {
        return Err(err(
            path,
            format!("colour topic `{}` has no messages", topics.color),
        ));
    }
    let calibration = calibration.ok_or_else(|| {
        err(
            path,
            format!("camera_info_topic `{}` has no messages", topics.camera_info),
        )
    })?;
    let k = calibration.k;
    if k[0] <= 0.0 || k[4] <= 0.0 {
        return Err(err(
            path,
            format!(
                "camera_info_topic `{}`: focal lengths must be positive, found K = {k:?}",
                topics.camera_info
            ),
        ));
    }
    let intrinsics = Intrinsics {
        fx: k[0],
        fy: k[4],
        cx: k[2],
        cy: k[5],
    };

    let camera_frame = match &topics.camera_frame {
        Some(frame) => frame.clone(),
        None => depth_stamps[0].1.clone(),
    };
    if camera_frame.is_empty() {
        return Err(err(
            path,
            "the depth images name no frame_id: set param `camera_frame`",
        ));
    }
    let mut tree = TfTree::default();
    for mut transform in transforms {
        // A PoseStamped is the camera's pose in its header frame.
        if transform.child.is_empty() {
            transform.child = camera_frame.clone();
        }
        tree.add(&transform);
    }
    tree.seal();
    let world_frame = topics
        .world_frame
        .clone()
        .unwrap_or_else(|| tree.root_of(&camera_frame));

    let order = {
        let mut order: Vec<usize> = (0..color_stamps.len()).collect();
        order.sort_by_key(|&i| color_stamps[i]);
        order
    };
    let mut frames = Vec::new();
    let (mut without_color, mut without_pose) = (0usize, 0usize);
    for (depth_index, (stamp, _)) in depth_stamps.iter().enumerate() {
        let after = order.partition_point(|&i| color_stamps[i] < *stamp);
        let nearest = [after.checked_sub(1), Some(after)]
            .into_iter()
            .flatten()
            .filter_map(|position| order.get(position).copied())
            .min_by_key(|&i| color_stamps[i].abs_diff(*stamp))
            .filter(|&i| color_stamps[i].abs_diff(*stamp) <= topics.tolerance_ns);
        let Some(color_index) = nearest else {
            without_color += 1;
            continue;
        };
        let pose = match tree.lookup(&world_frame, &camera_frame, *stamp, topics.tolerance_ns) {
            Ok(pose) => pose,
            Err(TfProblem::NoSampleNear) => {
                without_pose += 1;
                continue;
            }
            Err(TfProblem::NoChain) => {
                let frames: Vec<String> = tree.frames().into_iter().collect();
                return Err(err(
                    path,
                    format!(
                        "no transform chain from `{world_frame}` to `{camera_frame}` on `{}`; frames seen: {}",
                        topics.pose,
                        if frames.is_empty() { "none".to_string() } else { frames.join(", ") }
                    ),
                ));
            }
        };
        let mut matrix = pose.to_homogeneous();
        if topics.camera_axes == CameraAxes::Body {
            matrix *= Matrix4::from_row_slice(&BODY_FROM_OPTICAL);
        }
        frames.push(PlannedFrame {
            depth: depth_index,
            color: color_index,
            stamp_ns: *stamp,
            camera_to_world: row_major(&matrix),
        });
    }
    let tolerance_ms = topics.tolerance_ns as f64 / 1e6;
    if without_color + without_pose > 0 {
        tracing::warn!(
            "{}: skipped {without_color} depth images with no colour image within {tolerance_ms} ms and {without_pose} with no pose within {tolerance_ms} ms",
            path.display()
        );
    }
    let frames: Vec<PlannedFrame> = frames
        .into_iter()
        .step_by(topics.stride.max(1))
        .take(topics.max_frames.map_or(usize::MAX, |m| m as usize))
        .collect();
    if frames.is_empty() {
        return Err(err(
            path,
            format!(
                "no frames: of {} depth images, {without_color} have no colour image and {without_pose} no pose within {tolerance_ms} ms (param `time_tolerance_ms`)",
                depth_stamps.len()
            ),
        ));
    }
    let mut color_last_use = HashMap::new();
    for (position, frame) in frames.iter().enumerate() {
        color_last_use.insert(frame.color, position);
    }
    Ok(FramePlan {
        path: path.to_path_buf(),
        topics,
        intrinsics,
        calibration_size: (calibration.width, calibration.height),
        frames,
        color_last_use,
    })
}

/// The second pass: the planned frames, in order.
pub struct FrameStream {
    plan: FramePlan,
    messages: MessageIter,
    next: usize,
    color_seen: usize,
    depth_seen: usize,
    colors: HashMap<usize, ImagePixels>,
    depths: HashMap<usize, ImagePixels>,
    wanted_colors: std::collections::HashSet<usize>,
    wanted_depths: std::collections::HashSet<usize>,
}

impl FrameStream {
    pub fn new(plan: FramePlan) -> Result<Self, OperatorError> {
        let messages =
            reader::messages(&plan.path).map_err(|e| OperatorError::invalid(e.to_string()))?;
        Ok(Self {
            wanted_colors: plan.frames.iter().map(|f| f.color).collect(),
            wanted_depths: plan.frames.iter().map(|f| f.depth).collect(),
            plan,
            messages,
            next: 0,
            color_seen: 0,
            depth_seen: 0,
            colors: HashMap::new(),
            depths: HashMap::new(),
        })
    }

    pub fn len(&self) -> usize {
        self.plan.frames.len()
    }

    pub fn is_empty(&self) -> bool {
        self.plan.frames.is_empty()
    }

    fn image(&self, message: &reader::Message<'_>) -> Result<ImagePixels, OperatorError> {
        let schema = message
            .channel
            .schema
            .as_ref()
            .map_or("", |s| s.name.as_str());
        match decode::decode(schema, &message.channel.message_encoding, &message.data) {
            Ok(Some(SensorMessage::Image(image))) => Ok(image.pixels),
            Ok(_) => Err(err(
                &self.plan.path,
                format!("topic `{}`: not an image", message.channel.topic),
            )),
            Err(e) => Err(err(
                &self.plan.path,
                format!("topic `{}`: {e}", message.channel.topic),
            )),
        }
    }

    /// The next frame, or `None` after the last.
    pub fn next_frame(&mut self) -> Result<Option<Frame>, OperatorError> {
        let Some(planned) = self.plan.frames.get(self.next).cloned() else {
            return Ok(None);
        };
        while !(self.colors.contains_key(&planned.color)
            && self.depths.contains_key(&planned.depth))
        {
            let Some(message) = self.messages.next() else {
                return Err(err(
                    &self.plan.path,
                    "the file changed between the two passes",
                ));
            };
            let message = message.map_err(|e| OperatorError::invalid(e.to_string()))?;
            let topic = &message.channel.topic;
            if *topic == self.plan.topics.color {
                if self.wanted_colors.contains(&self.color_seen) {
                    let pixels = self.image(&message)?;
                    self.colors.insert(self.color_seen, pixels);
                }
                self.color_seen += 1;
            } else if *topic == self.plan.topics.depth {
                if self.wanted_depths.contains(&self.depth_seen) {
                    let pixels = self.image(&message)?;
                    self.depths.insert(self.depth_seen, pixels);
                }
                self.depth_seen += 1;
            }
        }
        let position = self.next;
        self.next += 1;
        let missing = || err(&self.plan.path, "internal: a planned image was not kept");
        let depth_pixels = self.depths.remove(&planned.depth).ok_or_else(missing)?;
        let color_pixels = if self.plan.color_last_use.get(&planned.color) == Some(&position) {
            self.colors.remove(&planned.color)
        } else {
            self.colors.get(&planned.color).cloned()
        }
        .ok_or_else(missing)?;
        let topics = &self.plan.topics;
        let depth = images::to_depth(&depth_pixels, topics.depth_scale, topics.depth_trunc)
            .map_err(|e| {
                err(
                    &self.plan.path,
                    format!("depth_topic `{}`: {e}", topics.depth),
                )
            })?;
        let color = images::to_rgb(&color_pixels).map_err(|e| {
            err(
                &self.plan.path,
                format!("color_topic `{}`: {e}", topics.color),
            )
        })?;
        if (color.width, color.height) != (depth.width, depth.height) {
            return Err(err(
                &self.plan.path,
                format!(
                    "colour is {}x{} but depth is {}x{}: record depth registered to colour (e.g. RealSense aligned_depth_to_color)",
                    color.width, color.height, depth.width, depth.height
                ),
            ));
        }
        let (cal_w, cal_h) = self.plan.calibration_size;
        if cal_w != 0 && (cal_w, cal_h) != (depth.width, depth.height) {
            return Err(err(
                &self.plan.path,
                format!(
                    "camera_info_topic `{}` is for {cal_w}x{cal_h} images but depth is {}x{}",
                    topics.camera_info, depth.width, depth.height
                ),
            ));
        }
        Ok(Some(Frame {
            index: planned.depth as u64,
            timestamp_s: planned.stamp_ns as f64 / 1e9,
            width: depth.width,
            height: depth.height,
            rgb: color.rgb,
            depth_m: F32Array(depth.depth_m),
            camera_to_world: planned.camera_to_world,
            intrinsics: self.plan.intrinsics,
            source: format!(
                "{}:{}#{}",
                self.plan.path.display(),
                topics.color,
                planned.color
            ),
        }))
    }
}
