//! Decoders of the camera messages other tools record: ROS 2 (CDR) `sensor_msgs/msg/Image`,
//! `CompressedImage`, `CameraInfo`, `tf2_msgs/msg/TFMessage`, `geometry_msgs/msg/PoseStamped`,
//! and Foxglove's `RawImage`, `CompressedImage`, `CameraCalibration`, `FrameTransform(s)`
//! (protobuf), into the few plain types the frame assembler needs.

use super::cdr::{CdrError, CdrReader};
use crate::protobuf::{read_fields, ProtoValue};

/// An image as recorded: still encoded (raw pixels in `encoding`, or a compressed file).
#[derive(Clone, Debug, PartialEq)]
pub struct ImageMessage {
    pub stamp_ns: u64,
    pub frame_id: String,
    pub pixels: ImagePixels,
}

#[derive(Clone, Debug, PartialEq)]
pub enum ImagePixels {
    Raw {
        width: u32,
        height: u32,
        /// ROS / Foxglove encoding name: rgb8, bgr8, rgba8, bgra8, mono16, 16UC1, 32FC1.
        encoding: String,
        step: u32,
        big_endian: bool,
        data: Vec<u8>,
    },
    Compressed {
        /// `jpeg`, `png`, or a ROS format string such as `bgr8; jpeg compressed bgr8`.
        format: String,
        data: Vec<u8>,
    },
}

#[derive(Clone, Debug, PartialEq)]
pub struct CameraInfoMessage {
    pub width: u32,
    pub height: u32,
    /// Row-major 3x3 camera matrix.
    pub k: [f64; 9],
}

/// A rigid transform from `child` to `parent` coordinates at `stamp_ns`.
#[derive(Clone, Debug, PartialEq)]
pub struct TransformMessage {
    pub stamp_ns: u64,
    pub parent: String,
    pub child: String,
    pub translation: [f64; 3],
    /// x, y, z, w.
    pub rotation: [f64; 4],
}

/// What one recorded message decodes to.
#[derive(Clone, Debug, PartialEq)]
pub enum SensorMessage {
    Image(ImageMessage),
    CameraInfo(CameraInfoMessage),
    Transforms(Vec<TransformMessage>),
}

/// What a schema holds, for checking that a topic suits its param.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum SchemaKind {
    Image,
    Calibration,
    Transform,
}

/// The kind of a schema this module reads, or `None`.
pub fn schema_kind(schema: &str, encoding: &str) -> Option<SchemaKind> {
    match (schema, encoding) {
        ("sensor_msgs/msg/Image" | "sensor_msgs/msg/CompressedImage", "cdr")
        | ("foxglove.RawImage" | "foxglove.CompressedImage", "protobuf") => Some(SchemaKind::Image),
        ("sensor_msgs/msg/CameraInfo", "cdr") | ("foxglove.CameraCalibration", "protobuf") => {
            Some(SchemaKind::Calibration)
        }
        ("tf2_msgs/msg/TFMessage" | "geometry_msgs/msg/PoseStamped", "cdr")
        | ("foxglove.FrameTransform" | "foxglove.FrameTransforms", "protobuf") => {
            Some(SchemaKind::Transform)
        }
        _ => None,
    }
}

/// The schemas this module reads, for error messages.
pub const SUPPORTED: &str = "sensor_msgs/msg/Image, sensor_msgs/msg/CompressedImage, sensor_msgs/msg/CameraInfo, tf2_msgs/msg/TFMessage, geometry_msgs/msg/PoseStamped (ROS 2 CDR); foxglove.RawImage, foxglove.CompressedImage, foxglove.CameraCalibration, foxglove.FrameTransform, foxglove.FrameTransforms (protobuf)";

/// Decodes a message by its schema name and message encoding; `Ok(None)` for a schema this
/// module does not read.
pub fn decode(schema: &str, encoding: &str, data: &[u8]) -> Result<Option<SensorMessage>, String> {
    let ros = |result: Result<SensorMessage, CdrError>| result.map(Some).map_err(|e| e.0);
    let proto = |result: Option<SensorMessage>| {
        result
            .map(Some)
            .ok_or_else(|| "malformed protobuf message".to_string())
    };
    match (schema, encoding) {
        ("sensor_msgs/msg/Image", "cdr") => ros(ros_image(data)),
        ("sensor_msgs/msg/CompressedImage", "cdr") => ros(ros_compressed_image(data)),
        ("sensor_msgs/msg/CameraInfo", "cdr") => ros(ros_camera_info(data)),
        ("tf2_msgs/msg/TFMessage", "cdr") => ros(ros_tf(data)),
        ("geometry_msgs/msg/PoseStamped", "cdr") => ros(ros_pose_stamped(data)),
        ("foxglove.RawImage", "protobuf") => proto(foxglove_raw_image(data)),
        ("foxglove.CompressedImage", "protobuf") => proto(foxglove_compressed_image(data)),
        ("foxglove.CameraCalibration", "protobuf") => proto(foxglove_calibration(data)),
        ("foxglove.FrameTransform", "protobuf") => {
            proto(foxglove_transform(data).map(|t| SensorMessage::Transforms(vec![t])))
        }
        ("foxglove.FrameTransforms", "protobuf") => proto(foxglove_transforms(data)),
        _ => Ok(None),
    }
}

fn ros_header(reader: &mut CdrReader<'_>) -> Result<(u64, String), CdrError> {
    let sec = reader.i32()?;
    let nanosec = reader.u32()?;
    let frame_id = reader.string()?;
    let stamp = (sec.max(0) as u64) * 1_000_000_000 + nanosec as u64;
    Ok((stamp, frame_id))
}

fn ros_image(data: &[u8]) -> Result<SensorMessage, CdrError> {
    let mut r = CdrReader::new(data)?;
    let (stamp_ns, frame_id) = ros_header(&mut r)?;
    let height = r.u32()?;
    let width = r.u32()?;
    let encoding = r.string()?;
    let big_endian = r.u8()? != 0;
    let step = r.u32()?;
    let data = r.bytes()?.to_vec();
    Ok(SensorMessage::Image(ImageMessage {
        stamp_ns,
        frame_id,
        pixels: ImagePixels::Raw {
            width,
            height,
            encoding,
            step,
            big_endian,
            data,
        },
    }))
}

fn ros_compressed_image(data: &[u8]) -> Result<SensorMessage, CdrError> {
    let mut r = CdrReader::new(data)?;
    let (stamp_ns, frame_id) = ros_header(&mut r)?;
    let format = r.string()?;
    let data = r.bytes()?.to_vec();
    Ok(SensorMessage::Image(ImageMessage {
        stamp_ns,
        frame_id,
        pixels: ImagePixels::Compressed { format, data },
    }))
}

fn ros_camera_info(data: &[u8]) -> Result<SensorMessage, CdrError> {
    let mut r = CdrReader::new(data)?;
    ros_header(&mut r)?;
    let height = r.u32()?;
    let width = r.u32()?;
    let _model = r.string()?;
    let _distortion = r.f64_sequence()?;
    let k = r.f64s::<9>()?;
    Ok(SensorMessage::CameraInfo(CameraInfoMessage {
        width,
        height,
        k,
    }))
}

fn ros_tf(data: &[u8]) -> Result<SensorMessage, CdrError> {
    let mut r = CdrReader::new(data)?;
    let count = r.sequence_len()?;
    let mut transforms = Vec::with_capacity(count);
    for _ in 0..count {
        let (stamp_ns, parent) = ros_header(&mut r)?;
        let child = r.string()?;
        let translation = r.f64s::<3>()?;
        let rotation = r.f64s::<4>()?;
        transforms.push(TransformMessage {
            stamp_ns,
            parent,
            child,
            translation,
            rotation,
        });
    }
    Ok(SensorMessage::Transforms(transforms))
}

/// The pose of the camera in `header.frame_id`; the child frame is left empty and stands for
/// whatever `camera_frame` names.
fn ros_pose_stamped(data: &[u8]) -> Result<SensorMessage, CdrError> {
    let mut r = CdrReader::new(data)?;
    let (stamp_ns, parent) = ros_header(&mut r)?;
    let translation = r.f64s::<3>()?;
    let rotation = r.f64s::<4>()?;
    Ok(SensorMessage::Transforms(vec![TransformMessage {
        stamp_ns,
        parent,
        child: String::new(),
        translation,
        rotation,
    }]))
}

fn proto_time(value: &ProtoValue<'_>) -> u64 {
    let mut ns = 0u64;
    for (field, v) in read_fields(value.as_bytes()).unwrap_or_default() {
        match field {
            1 => ns += v.as_u64().saturating_mul(1_000_000_000),
            2 => ns += v.as_u64(),
            _ => {}
        }
    }
    ns
}

fn proto_string(value: &ProtoValue<'_>) -> String {
    String::from_utf8_lossy(value.as_bytes()).into_owned()
}

fn foxglove_raw_image(data: &[u8]) -> Option<SensorMessage> {
    let (mut stamp_ns, mut frame_id) = (0, String::new());
    let (mut width, mut height, mut step) = (0, 0, 0);
    let (mut encoding, mut pixels) = (String::new(), Vec::new());
    for (field, value) in read_fields(data)? {
        match field {
            1 => stamp_ns = proto_time(&value),
            2 => width = value.as_u64() as u32,
            3 => height = value.as_u64() as u32,
            4 => encoding = proto_string(&value),
            5 => step = value.as_u64() as u32,
            6 => pixels = value.as_bytes().to_vec(),
            7 => frame_id = proto_string(&value),
            _ => {}
        }
    }
    Some(SensorMessage::Image(ImageMessage {
        stamp_ns,
        frame_id,
        pixels: ImagePixels::Raw {
            width,
            height,
            encoding,
            step,
            big_endian: false,
            data: pixels,
        },
    }))
}

fn foxglove_compressed_image(data: &[u8]) -> Option<SensorMessage> {
    let (mut stamp_ns, mut frame_id, mut format, mut bytes) =
        (0, String::new(), String::new(), Vec::new());
    for (field, value) in read_fields(data)? {
        match field {
            1 => stamp_ns = proto_time(&value),
            2 => bytes = value.as_bytes().to_vec(),
            3 => format = proto_string(&value),
            4 => frame_id = proto_string(&value),
            _ => {}
        }
    }
    Some(SensorMessage::Image(ImageMessage {
        stamp_ns,
        frame_id,
        pixels: ImagePixels::Compressed {
            format,
            data: bytes,
        },
    }))
}

fn foxglove_calibration(data: &[u8]) -> Option<SensorMessage> {
    let (mut width, mut height, mut k) = (0, 0, [0.0; 9]);
    for (field, value) in read_fields(data)? {
        match field {
            2 => width = value.as_u64() as u32,
            3 => height = value.as_u64() as u32,
            6 => {
                let values = value.as_doubles();
                if values.len() != 9 {
                    return None;
                }
                k.copy_from_slice(&values);
            }
            _ => {}
        }
    }
    Some(SensorMessage::CameraInfo(CameraInfoMessage {
        width,
        height,
        k,
    }))
}

fn proto_doubles<const N: usize>(value: &ProtoValue<'_>) -> [f64; N] {
    let mut out = [0.0; N];
    for (field, v) in read_fields(value.as_bytes()).unwrap_or_default() {
        if let Some(slot) = (field as usize).checked_sub(1).and_then(|i| out.get_mut(i)) {
            *slot = v.as_f64();
        }
    }
    out
}

fn foxglove_transform(data: &[u8]) -> Option<TransformMessage> {
    let mut transform = TransformMessage {
        stamp_ns: 0,
        parent: String::new(),
        child: String::new(),
        translation: [0.0; 3],
        // An absent rotation message is the identity; a present one lists its own fields.
        rotation: [0.0, 0.0, 0.0, 1.0],
    };
    for (field, value) in read_fields(data)? {
        match field {
            1 => transform.stamp_ns = proto_time(&value),
            2 => transform.parent = proto_string(&value),
            3 => transform.child = proto_string(&value),
            4 => transform.translation = proto_doubles::<3>(&value),
            5 => transform.rotation = proto_doubles::<4>(&value),
            _ => {}
        }
    }
    Some(transform)
}

fn foxglove_transforms(data: &[u8]) -> Option<SensorMessage> {
    let mut transforms = Vec::new();
    for (field, value) in read_fields(data)? {
        if field == 1 {
            transforms.push(foxglove_transform(value.as_bytes())?);
        }
    }
    Some(SensorMessage::Transforms(transforms))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A TFMessage with one transform, laid out by hand from the CDR rules.
    #[test]
    fn decodes_a_hand_built_tf_message() {
        let mut b = vec![0u8, 1, 0, 0];
        b.extend_from_slice(&1u32.to_le_bytes()); // one transform
        b.extend_from_slice(&2i32.to_le_bytes()); // sec
        b.extend_from_slice(&5u32.to_le_bytes()); // nanosec
        b.extend_from_slice(&6u32.to_le_bytes());
        b.extend_from_slice(b"world\0");
        b.extend_from_slice(&[0, 0]); // body offset 22 -> 24
        b.extend_from_slice(&4u32.to_le_bytes());
        b.extend_from_slice(b"cam\0");
        // body offset 32: already 8-aligned
        for v in [1.0f64, 2.0, 3.0, 0.0, 0.0, 0.0, 1.0] {
            b.extend_from_slice(&v.to_le_bytes());
        }
        let Some(SensorMessage::Transforms(t)) =
            decode("tf2_msgs/msg/TFMessage", "cdr", &b).unwrap()
        else {
            panic!("not transforms");
        };
        assert_eq!(t[0].stamp_ns, 2_000_000_005);
        assert_eq!(
            (t[0].parent.as_str(), t[0].child.as_str()),
            ("world", "cam")
        );
        assert_eq!(t[0].translation, [1.0, 2.0, 3.0]);
        assert_eq!(t[0].rotation, [0.0, 0.0, 0.0, 1.0]);
        assert!(
            decode("tf2_msgs/msg/TFMessage", "cdr", &b[..40]).is_err(),
            "truncated"
        );
    }

    #[test]
    fn unknown_schemas_are_not_errors_here() {
        assert_eq!(
            decode("std_msgs/msg/String", "cdr", &[0, 1, 0, 0]),
            Ok(None)
        );
    }
}
