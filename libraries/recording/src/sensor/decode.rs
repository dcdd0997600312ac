//! Decoders of the camera messages other tools record: ROS 2 (CDR) `sensor_msgs/msg/Image`,
//! `CompressedImage`, `CameraInfo`, `tf2_msgs/msg/TFMessage`, `geometry_msgs/msg/PoseStamped`,
//! and Foxglove's `RawImage`, `CompressedImage`, `CameraCalibration`, `FrameTransform(s)`
//! (protobuf), into the few plain types the frame assembler needs.

use super::cdr::{CdrError, CdrReader};
use prost::Message as _;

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
            let transform = foxglove::messages::FrameTransform::decode(data).ok();
            proto(transform.map(|t| SensorMessage::Transforms(vec![foxglove_transform(t)])))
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

fn stamp_ns(timestamp: Option<foxglove::messages::Timestamp>) -> u64 {
    timestamp.map_or(0, |t| {
        u64::from(t.sec()) * 1_000_000_000 + u64::from(t.nsec())
    })
}

fn foxglove_raw_image(data: &[u8]) -> Option<SensorMessage> {
    let image = foxglove::messages::RawImage::decode(data).ok()?;
    Some(SensorMessage::Image(ImageMessage {
        stamp_ns: stamp_ns(image.timestamp),
        frame_id: image.frame_id,
        pixels: ImagePixels::Raw {
            width: image.width,
            height: image.height,
            encoding: image.encoding,
            step: image.step,
            big_endian: false,
            data: image.data.to_vec(),
        },
    }))
}

fn foxglove_compressed_image(data: &[u8]) -> Option<SensorMessage> {
    let image = foxglove::messages::CompressedImage::decode(data).ok()?;
    Some(SensorMessage::Image(ImageMessage {
        stamp_ns: stamp_ns(image.timestamp),
        frame_id: image.frame_id,
        pixels: ImagePixels::Compressed {
            format: image.format,
            data: image.data.to_vec(),
        },
    }))
}

fn foxglove_calibration(data: &[u8]) -> Option<SensorMessage> {
    let calibration = foxglove::messages::CameraCalibration::decode(data).ok()?;
    // No K at all is all zeros, which the frame assembler refuses by name; a K of another
    // length than 9 is not a camera matrix.
    let k: [f64; 9] = match calibration.k.len() {
        0 => [0.0; 9],
        _ => calibration.k.try_into().ok()?,
    };
    Some(SensorMessage::CameraInfo(CameraInfoMessage {
        width: calibration.width,
        height: calibration.height,
        k,
    }))
}

fn foxglove_transform(transform: foxglove::messages::FrameTransform) -> TransformMessage {
    let translation = transform.translation.unwrap_or_default();
    // An absent rotation message is the identity; a present one lists its own fields.
    let rotation = transform
        .rotation
        .map_or([0.0, 0.0, 0.0, 1.0], |q| [q.x, q.y, q.z, q.w]);
    TransformMessage {
        stamp_ns: stamp_ns(transform.timestamp),
        parent: transform.parent_frame_id,
        child: transform.child_frame_id,
        translation: [translation.x, translation.y, translation.z],
        rotation,
    }
}

fn foxglove_transforms(data: &[u8]) -> Option<SensorMessage> {
    let transforms = foxglove::messages::FrameTransforms::decode(data).ok()?;
    Some(SensorMessage::Transforms(
        transforms
            .transforms
            .into_iter()
            .map(foxglove_transform)
            .collect(),
    ))
}

#[cfg(test)]
mod foxglove_tests {
    use super::*;
    use foxglove::messages::{
        CameraCalibration, FrameTransform, FrameTransforms, Quaternion, RawImage, Timestamp,
        Vector3,
    };
    use prost::Message;

    fn transform(parent: &str, rotation: Option<Quaternion>) -> FrameTransform {
        FrameTransform {
            timestamp: Some(Timestamp::new(2, 5)),
            parent_frame_id: parent.into(),
            child_frame_id: "camera".into(),
            translation: Some(Vector3 {
                x: 1.0,
                y: 2.0,
                z: 3.0,
            }),
            rotation,
        }
    }

    #[test]
    fn a_raw_image_keeps_its_time_frame_and_pixels() {
        let image = RawImage {
            timestamp: Some(Timestamp::new(1, 500)),
            frame_id: "cam".into(),
            width: 2,
            height: 1,
            encoding: "rgb8".into(),
            step: 6,
            data: vec![1, 2, 3, 4, 5, 6].into(),
        };
        let decoded = decode("foxglove.RawImage", "protobuf", &image.encode_to_vec()).unwrap();
        let Some(SensorMessage::Image(message)) = decoded else {
            panic!("{decoded:?}")
        };
        assert_eq!(
            (message.stamp_ns, message.frame_id.as_str()),
            (1_000_000_500, "cam")
        );
        assert!(matches!(
            message.pixels,
            ImagePixels::Raw { width: 2, height: 1, step: 6, ref data, .. } if data == &[1, 2, 3, 4, 5, 6]
        ));
    }

    #[test]
    fn a_missing_rotation_is_the_identity_and_a_missing_translation_is_zero() {
        let mut bare = transform("world", None);
        bare.translation = None;
        let decoded = decode("foxglove.FrameTransform", "protobuf", &bare.encode_to_vec());
        let Ok(Some(SensorMessage::Transforms(transforms))) = decoded else {
            panic!("{decoded:?}")
        };
        assert_eq!(transforms[0].rotation, [0.0, 0.0, 0.0, 1.0]);
        assert_eq!(transforms[0].translation, [0.0; 3]);
        assert_eq!(transforms[0].stamp_ns, 2_000_000_005);
    }

    #[test]
    fn several_transforms_come_out_in_order() {
        let quarter = Quaternion {
            x: 0.0,
            y: 0.0,
            z: std::f64::consts::FRAC_1_SQRT_2,
            w: std::f64::consts::FRAC_1_SQRT_2,
        };
        let message = FrameTransforms {
            transforms: vec![transform("world", Some(quarter)), transform("odom", None)],
        };
        let decoded = decode(
            "foxglove.FrameTransforms",
            "protobuf",
            &message.encode_to_vec(),
        );
        let Ok(Some(SensorMessage::Transforms(transforms))) = decoded else {
            panic!("{decoded:?}")
        };
        let parents: Vec<&str> = transforms.iter().map(|t| t.parent.as_str()).collect();
        assert_eq!(parents, ["world", "odom"]);
        assert_eq!(transforms[0].rotation[2], std::f64::consts::FRAC_1_SQRT_2);
        assert_eq!(transforms[0].translation, [1.0, 2.0, 3.0]);
    }

    #[test]
    fn a_calibration_needs_nine_values_of_k_or_none() {
        let calibration = |k: Vec<f64>| CameraCalibration {
            width: 640,
            height: 480,
            k,
            ..CameraCalibration::default()
        };
        let nine = calibration(vec![500.0, 0.0, 320.0, 0.0, 500.0, 240.0, 0.0, 0.0, 1.0]);
        let decoded = decode(
            "foxglove.CameraCalibration",
            "protobuf",
            &nine.encode_to_vec(),
        );
        assert!(matches!(
            decoded,
            Ok(Some(SensorMessage::CameraInfo(CameraInfoMessage { width: 640, k, .. }))) if k[2] == 320.0
        ));
        let eight = calibration(vec![1.0; 8]).encode_to_vec();
        let error = decode("foxglove.CameraCalibration", "protobuf", &eight).unwrap_err();
        assert!(error.contains("malformed protobuf"), "{error}");
        // No K: zeros, refused later by the frame assembler with a message naming the topic.
        let none = calibration(Vec::new()).encode_to_vec();
        let decoded = decode("foxglove.CameraCalibration", "protobuf", &none);
        assert!(matches!(
            decoded,
            Ok(Some(SensorMessage::CameraInfo(CameraInfoMessage { k, .. }))) if k == [0.0; 9]
        ));
    }

    #[test]
    fn bytes_that_are_not_the_message_are_an_error() {
        for schema in [
            "foxglove.RawImage",
            "foxglove.CompressedImage",
            "foxglove.CameraCalibration",
            "foxglove.FrameTransform",
            "foxglove.FrameTransforms",
        ] {
            let error = decode(schema, "protobuf", &[0xFF, 0xFF, 0xFF]).unwrap_err();
            assert!(error.contains("malformed protobuf"), "{schema}: {error}");
        }
    }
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
