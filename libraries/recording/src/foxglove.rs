//! Foxglove's well-known schemas (protobuf encoding) for the visualisation channels: the camera
//! image, the depth image, a mask overlay, the camera pose, the calibration, the map as a point
//! cloud coloured by object and the objects as labelled boxes. The message types, their
//! encoding (prost) and their schemas (FileDescriptorSets) are the official `foxglove` crate's
//! (`foxglove::messages`, default features off: no WebSocket, TLS or tokio); this module only
//! says what goes into them.

use core3d_api::{valid_depth, Frame, MaskSet, ObjectMap};
use foxglove::bytes::Bytes;
use foxglove::messages::{
    packed_element_field::NumericType, CameraCalibration, Color, CubePrimitive, FrameTransform,
    PackedElementField, PointCloud, Pose, Quaternion, RawImage, SceneEntity, SceneUpdate,
    TextPrimitive, Timestamp, Vector3,
};
use foxglove::Encode;
use nalgebra::{Matrix3, Rotation3, UnitQuaternion};
use std::borrow::Cow;

/// A Foxglove schema: its name and where its FileDescriptorSet comes from.
#[derive(Clone, Copy, Debug)]
pub struct FoxgloveSchema {
    pub name: &'static str,
    schema: fn() -> Option<foxglove::Schema>,
}

impl FoxgloveSchema {
    const fn of<T: Encode>(name: &'static str) -> Self {
        Self {
            name,
            schema: T::get_schema,
        }
    }

    /// The schema's FileDescriptorSet (protobuf), as the `foxglove` crate ships it.
    pub fn descriptor_set(&self) -> Cow<'static, [u8]> {
        (self.schema)().map_or(Cow::Borrowed(&[]), |schema| schema.data)
    }
}

pub const RAW_IMAGE: FoxgloveSchema = FoxgloveSchema::of::<RawImage>("foxglove.RawImage");
pub const CAMERA_CALIBRATION: FoxgloveSchema =
    FoxgloveSchema::of::<CameraCalibration>("foxglove.CameraCalibration");
pub const FRAME_TRANSFORM: FoxgloveSchema =
    FoxgloveSchema::of::<FrameTransform>("foxglove.FrameTransform");
pub const POINT_CLOUD: FoxgloveSchema = FoxgloveSchema::of::<PointCloud>("foxglove.PointCloud");
pub const SCENE_UPDATE: FoxgloveSchema = FoxgloveSchema::of::<SceneUpdate>("foxglove.SceneUpdate");

/// The message's protobuf bytes, in a buffer of the size it needs.
fn encoded(message: &impl prost::Message) -> Vec<u8> {
    message.encode_to_vec()
}

/// The frame ids the channels use: poses and points stay in the map's own world frame.
pub const WORLD_FRAME: &str = "world";
pub const CAMERA_FRAME: &str = "camera";

/// The images of the Foxglove channels (camera, depth, mask overlay) are at half the frame's
/// resolution: its pixels at even x and y, odd sizes rounded up, with the calibration to
/// match. A viewer shows a run as well at half size, and the full frames are in the core3d
/// channels; a quarter of the pixels costs a quarter to build, write and compress, and at full
/// size these images were about 30% of a recording's bytes and of its compression time on the
/// bundled Replica frames.
pub fn half_size(n: u32) -> u32 {
    n.div_ceil(2)
}

/// The pixels at even x and y of a row-major image `width` pixels wide with `channels` values
/// per pixel.
pub fn even_pixels<T: Copy>(values: &[T], width: usize, channels: usize) -> Vec<T> {
    // At most the input: a frame whose size exceeds its pixels asks for no more.
    let mut out = Vec::with_capacity((values.len() / 4 + channels * width).min(values.len()));
    if width == 0 || channels == 0 {
        return out;
    }
    for row in values.chunks_exact(channels * width).step_by(2) {
        for pixel in row.chunks_exact(channels).step_by(2) {
            out.extend_from_slice(pixel);
        }
    }
    out
}

/// One visualisation message: the topic suffix (after the edge's topic), its schema and bytes.
pub struct VizMessage {
    pub suffix: &'static str,
    pub schema: FoxgloveSchema,
    pub data: Vec<u8>,
}

fn timestamp(time_ns: u64) -> Option<Timestamp> {
    // Seconds as u32 last until 2106; a later time saturates rather than wraps.
    let seconds = u32::try_from(time_ns / 1_000_000_000).unwrap_or(u32::MAX);
    Some(Timestamp::new(seconds, (time_ns % 1_000_000_000) as u32))
}

fn vector3(v: [f64; 3]) -> Option<Vector3> {
    Some(Vector3 {
        x: v[0],
        y: v[1],
        z: v[2],
    })
}

fn quaternion(q: [f64; 4]) -> Option<Quaternion> {
    Some(Quaternion {
        x: q[0],
        y: q[1],
        z: q[2],
        w: q[3],
    })
}

fn identity_pose(position: [f64; 3]) -> Option<Pose> {
    Some(Pose {
        position: vector3(position),
        orientation: quaternion([0.0, 0.0, 0.0, 1.0]),
    })
}

fn color(rgba: [f64; 4]) -> Option<Color> {
    Some(Color {
        r: rgba[0],
        g: rgba[1],
        b: rgba[2],
        a: rgba[3],
    })
}

fn raw_image(
    time_ns: u64,
    width: u32,
    height: u32,
    encoding: &str,
    step: u32,
    data: Vec<u8>,
) -> Vec<u8> {
    encoded(&RawImage {
        timestamp: timestamp(time_ns),
        frame_id: CAMERA_FRAME.to_string(),
        width,
        height,
        encoding: encoding.to_string(),
        step,
        data: Bytes::from(data),
    })
}

/// Rotation of a row-major 4x4 rigid transform as a unit quaternion (x, y, z, w).
pub fn rotation_quaternion(matrix: &[f64; 16]) -> [f64; 4] {
    let rotation = Matrix3::new(
        matrix[0], matrix[1], matrix[2], matrix[4], matrix[5], matrix[6], matrix[8], matrix[9],
        matrix[10],
    );
    let q = UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix_unchecked(rotation));
    [q.i, q.j, q.k, q.w]
}

/// The camera image, the depth image (16UC1, millimetres), both at half resolution (see
/// [`half_size`]), the pose and the calibration of those images.
pub fn frame_messages(frame: &Frame, time_ns: u64) -> Vec<VizMessage> {
    let width = frame.width as usize;
    let (half_width, half_height) = (half_size(frame.width), half_size(frame.height));
    let mut messages = vec![VizMessage {
        suffix: "image",
        schema: RAW_IMAGE,
        data: raw_image(
            time_ns,
            half_width,
            half_height,
            "rgb8",
            half_width.saturating_mul(3),
            even_pixels(&frame.rgb, width, 3),
        ),
    }];
    messages.push(VizMessage {
        suffix: "depth",
        schema: RAW_IMAGE,
        data: raw_image(
            time_ns,
            half_width,
            half_height,
            "16UC1",
            half_width.saturating_mul(2),
            depth_millimetres(&even_pixels(&frame.depth_m.0, width, 1)),
        ),
    });
    let pose = &frame.camera_to_world;
    messages.push(VizMessage {
        suffix: "pose",
        schema: FRAME_TRANSFORM,
        data: encoded(&FrameTransform {
            timestamp: timestamp(time_ns),
            parent_frame_id: WORLD_FRAME.to_string(),
            child_frame_id: CAMERA_FRAME.to_string(),
            translation: vector3([pose[3], pose[7], pose[11]]),
            rotation: quaternion(rotation_quaternion(pose)),
        }),
    });
    // Half-resolution pixel (i, j) is full-resolution pixel (2i, 2j): the focal lengths and the
    // principal point halve.
    let k = &frame.intrinsics;
    let (fx, fy, cx, cy) = (k.fx / 2.0, k.fy / 2.0, k.cx / 2.0, k.cy / 2.0);
    messages.push(VizMessage {
        suffix: "calibration",
        schema: CAMERA_CALIBRATION,
        data: encoded(&CameraCalibration {
            timestamp: timestamp(time_ns),
            frame_id: CAMERA_FRAME.to_string(),
            width: half_width,
            height: half_height,
            distortion_model: "plumb_bob".to_string(),
            d: vec![0.0; 5],
            k: vec![fx, 0.0, cx, 0.0, fy, cy, 0.0, 0.0, 1.0],
            r: vec![1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0],
            p: vec![fx, 0.0, cx, 0.0, 0.0, fy, cy, 0.0, 0.0, 0.0, 1.0, 0.0],
        }),
    });
    messages
}

/// Depth for viewing as 16-bit millimetres (Foxglove's and ROS's depth convention), little
/// endian: half the bytes of metres as f32 to write and compress, and a millimetre is finer
/// than a viewer shows. No depth (0, negative, not finite) is 0; beyond 65.535 m saturates.
pub fn depth_millimetres(depth_m: &[f32]) -> Vec<u8> {
    let mut bytes = vec![0; 2 * depth_m.len()];
    for (out, &d) in bytes.chunks_exact_mut(2).zip(depth_m) {
        if valid_depth(d) {
            // Rounds half up (depth is positive) without a call to `round`; `as` saturates:
            // beyond 65.535 m is 65535.
            out.copy_from_slice(&((d * 1000.0 + 0.5) as u16).to_le_bytes());
        }
    }
    bytes
}

pub use core3d_api::palette::object_color;

/// The masks tinted over the camera image, at half its resolution (see [`half_size`]): the
/// full-resolution overlay's pixels at even x and y.
pub fn mask_overlay(masks: &MaskSet, time_ns: u64) -> VizMessage {
    let frame = &masks.frame;
    let (width, height) = (frame.width as usize, frame.height as usize);
    let half_width = half_size(frame.width) as usize;
    let mut rgb = even_pixels(&frame.rgb, width, 3);
    // The rows the image has (fewer than the frame claims where its pixels are short).
    let half_rows = rgb.len() / (3 * half_width).max(1);
    for (index, mask) in masks.masks.iter().enumerate() {
        let color = object_color(index as u32);
        let bbox = mask.bbox;
        let (box_width, x0, y0) = (bbox.width() as usize, bbox.x0 as usize, bbox.y0 as usize);
        // Bit i of a mask is pixel (x0 + i % box_width, y0 + i / box_width): walk its even
        // rows and columns, as far as its bits and the image reach.
        let bits = mask.bits.len() * 8;
        let rows = bits.div_ceil(box_width.max(1)).min(bbox.height() as usize);
        for row in (y0 % 2..rows).step_by(2) {
            let y = y0 + row;
            if y >= height || y / 2 >= half_rows {
                break;
            }
            let columns = box_width.min(bits.saturating_sub(row * box_width));
            for column in (x0 % 2..columns).step_by(2) {
                let x = x0 + column;
                if x >= width {
                    break;
                }
                let bit = row * box_width + column;
                let set = mask
                    .bits
                    .get(bit / 8)
                    .is_some_and(|byte| byte & (1 << (bit % 8)) != 0);
                let offset = 3 * ((y / 2) * half_width + x / 2);
                if let (true, Some(pixel)) = (set, rgb.get_mut(offset..offset + 3)) {
                    for (channel, tint) in pixel.iter_mut().zip(color) {
                        *channel = ((*channel as u16 + tint as u16) / 2) as u8;
                    }
                }
            }
        }
    }
    VizMessage {
        suffix: "overlay",
        schema: RAW_IMAGE,
        data: raw_image(
            time_ns,
            half_width as u32,
            half_size(frame.height),
            "rgb8",
            (half_width as u32).saturating_mul(3),
            rgb,
        ),
    }
}

/// Bytes per point of the map cloud: x y z as f32, then red green blue alpha as u8.
pub const POINT_STRIDE: u32 = 16;

/// The map as one point cloud coloured by object, and its objects as boxes with labels.
pub fn map_messages(map: &ObjectMap, time_ns: u64) -> Vec<VizMessage> {
    let mut points = Vec::new();
    for object in &map.objects {
        let [r, g, b] = object_color(object.id);
        for point in object.points.0.chunks_exact(3) {
            for coordinate in point {
                points.extend_from_slice(&coordinate.to_le_bytes());
            }
            points.extend_from_slice(&[r, g, b, 255]);
        }
    }
    let field = |name: &str, offset: u32, numeric_type: NumericType| PackedElementField {
        name: name.to_string(),
        offset,
        r#type: numeric_type as i32,
    };
    let cloud = PointCloud {
        timestamp: timestamp(time_ns),
        frame_id: WORLD_FRAME.to_string(),
        pose: identity_pose([0.0; 3]),
        point_stride: POINT_STRIDE,
        fields: vec![
            field("x", 0, NumericType::Float32),
            field("y", 4, NumericType::Float32),
            field("z", 8, NumericType::Float32),
            field("red", 12, NumericType::Uint8),
            field("green", 13, NumericType::Uint8),
            field("blue", 14, NumericType::Uint8),
            field("alpha", 15, NumericType::Uint8),
        ],
        data: Bytes::from(points),
    };

    let entities = map
        .objects
        .iter()
        .map(|object| {
            let [r, g, b] = object_color(object.id).map(|c| c as f64 / 255.0);
            let center: [f64; 3] = std::array::from_fn(|i| {
                (object.bbox_min[i] as f64 + object.bbox_max[i] as f64) / 2.0
            });
            let size: [f64; 3] =
                std::array::from_fn(|i| (object.bbox_max[i] - object.bbox_min[i]) as f64);
            let label = match &object.label {
                Some(label) => format!("{} {label}", object.id),
                None => format!("object {}", object.id),
            };
            SceneEntity {
                timestamp: timestamp(time_ns),
                frame_id: WORLD_FRAME.to_string(),
                id: format!("object-{}", object.id),
                cubes: vec![CubePrimitive {
                    pose: identity_pose(center),
                    size: vector3(size),
                    color: color([r, g, b, 0.3]),
                }],
                texts: vec![TextPrimitive {
                    pose: identity_pose([center[0], center[1], object.bbox_max[2] as f64]),
                    billboard: true,
                    font_size: 14.0,
                    scale_invariant: true,
                    color: color([1.0; 4]),
                    text: label,
                }],
                ..SceneEntity::default()
            }
        })
        .collect();
    let scene = SceneUpdate {
        deletions: Vec::new(),
        entities,
    };
    vec![
        VizMessage {
            suffix: "points",
            schema: POINT_CLOUD,
            data: encoded(&cloud),
        },
        VizMessage {
            suffix: "objects",
            schema: SCENE_UPDATE,
            data: encoded(&scene),
        },
    ]
}

/// The visualisation channels (topic suffix, schema) of an edge carrying `type_name`.
pub fn viz_channels(type_name: &str) -> &'static [(&'static str, FoxgloveSchema)] {
    match type_name {
        "core3d.Frame" => &[
            ("image", RAW_IMAGE),
            ("depth", RAW_IMAGE),
            ("pose", FRAME_TRANSFORM),
            ("calibration", CAMERA_CALIBRATION),
        ],
        "core3d.MaskSet" => &[("overlay", RAW_IMAGE)],
        "core3d.ObjectMap" => &[("points", POINT_CLOUD), ("objects", SCENE_UPDATE)],
        _ => &[],
    }
}

/// The visualisation messages for one core3d message, if its type has any.
pub fn viz_messages(message: &core3d_api::AnyMessage, time_ns: u64) -> Vec<VizMessage> {
    if let Some(frame) = message.downcast_ref::<Frame>() {
        frame_messages(frame, time_ns)
    } else if let Some(masks) = message.downcast_ref::<MaskSet>() {
        vec![mask_overlay(masks, time_ns)]
    } else if let Some(map) = message.downcast_ref::<ObjectMap>() {
        map_messages(map, time_ns)
    } else {
        Vec::new()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn quaternion_of_a_quarter_turn_about_z() {
        // Rz(90°): x -> y. q = (0, 0, sin 45°, cos 45°).
        let pose = [
            0.0, -1.0, 0.0, 1.0, //
            1.0, 0.0, 0.0, 2.0, //
            0.0, 0.0, 1.0, 3.0, //
            0.0, 0.0, 0.0, 1.0,
        ];
        let q = rotation_quaternion(&pose);
        let half = std::f64::consts::FRAC_1_SQRT_2;
        assert!(
            (q[2] - half).abs() < 1e-12 && (q[3] - half).abs() < 1e-12,
            "{q:?}"
        );
        assert!(q[0].abs() < 1e-12 && q[1].abs() < 1e-12);
    }

    #[test]
    fn depth_for_viewing_is_little_endian_millimetres_with_zero_for_no_depth() {
        let bytes = depth_millimetres(&[1.2345, 0.0, -1.0, f32::NAN, 70.0, 0.0004]);
        let values: Vec<u16> = bytes
            .chunks_exact(2)
            .map(|b| u16::from_le_bytes([b[0], b[1]]))
            .collect();
        assert_eq!(values, vec![1235, 0, 0, 0, 65535, 0]);
    }

    /// 3 x 3 pixels: pixel p = y * 3 + x has colour (10 p, 0, 0) and depth p + 0.5 m.
    fn three_by_three() -> core3d_api::Frame {
        use core3d_api::{F32Array, Frame, Intrinsics};
        Frame {
            index: 0,
            timestamp_s: 0.0,
            width: 3,
            height: 3,
            rgb: (0..9u8).flat_map(|p| [10 * p, 0, 0]).collect(),
            depth_m: F32Array((0..9).map(|p| p as f32 + 0.5).collect()),
            camera_to_world: [
                1.0, 0., 0., 0., 0., 1., 0., 0., 0., 0., 1., 0., 0., 0., 0., 1.,
            ],
            intrinsics: Intrinsics {
                fx: 4.0,
                fy: 6.0,
                cx: 1.0,
                cy: 1.5,
            },
            source: String::new(),
        }
    }

    fn decoded<T: prost::Message + Default>(data: &[u8]) -> T {
        T::decode(data).unwrap()
    }

    #[test]
    fn even_pixels_keep_every_other_row_and_column_rounding_odd_sizes_up() {
        // 3 x 2, two values a pixel: pixels 0 and 2 of row 0.
        let values: Vec<u8> = (0..12).collect();
        assert_eq!(even_pixels(&values, 3, 2), vec![0, 1, 4, 5]);
        // 2 x 3, one value a pixel: rows 0 and 2, column 0.
        assert_eq!(even_pixels(&[1, 2, 3, 4, 5, 6], 2, 1), vec![1, 5]);
        assert!(even_pixels::<u8>(&[], 0, 3).is_empty());
        assert_eq!((half_size(3), half_size(4), half_size(0)), (2, 2, 0));
    }

    #[test]
    fn the_frame_images_are_at_half_resolution_with_the_calibration_halved() {
        let messages = frame_messages(&three_by_three(), 0);
        let data = |suffix| &messages.iter().find(|m| m.suffix == suffix).unwrap().data[..];
        let image: RawImage = decoded(data("image"));
        // Pixels 0, 2, 6 and 8.
        assert_eq!(
            &image.data[..],
            &[0, 0, 0, 20, 0, 0, 60, 0, 0, 80, 0, 0][..]
        );
        assert_eq!((image.width, image.height, image.step), (2, 2, 6));
        assert_eq!(
            (image.encoding.as_str(), image.frame_id.as_str()),
            ("rgb8", "camera")
        );
        let depth: RawImage = decoded(data("depth"));
        // 0.5, 2.5, 6.5 and 8.5 m in millimetres, little endian u16.
        let millimetres: Vec<u16> = depth
            .data
            .chunks_exact(2)
            .map(|b| u16::from_le_bytes([b[0], b[1]]))
            .collect();
        assert_eq!(millimetres, vec![500, 2500, 6500, 8500]);
        assert_eq!((depth.width, depth.height, depth.step), (2, 2, 4));
        let calibration: CameraCalibration = decoded(data("calibration"));
        assert_eq!((calibration.width, calibration.height), (2, 2));
        assert_eq!(
            calibration.k,
            vec![2.0, 0.0, 0.5, 0.0, 3.0, 0.75, 0.0, 0.0, 1.0]
        );
        assert_eq!(
            calibration.p,
            vec![2.0, 0.0, 0.5, 0.0, 0.0, 3.0, 0.75, 0.0, 0.0, 0.0, 1.0, 0.0]
        );
        let pose: FrameTransform = decoded(data("pose"));
        assert_eq!(
            (pose.parent_frame_id.as_str(), pose.child_frame_id.as_str()),
            ("world", "camera")
        );
        assert_eq!(pose.rotation.unwrap().w, 1.0);
    }

    #[test]
    fn a_timestamp_is_seconds_and_nanoseconds() {
        let messages = frame_messages(&three_by_three(), 3_000_000_007);
        let image: RawImage = decoded(&messages[0].data);
        let stamp = image.timestamp.unwrap();
        assert_eq!((stamp.sec(), stamp.nsec()), (3, 7));
    }

    #[test]
    fn the_overlay_is_the_tinted_image_at_its_even_pixels() {
        use core3d_api::{Mask, MaskSet};
        let frame = three_by_three();
        let mask = Mask::from_pixels(&[(0, 0), (2, 0), (1, 1), (2, 2)], 1.0, 0).unwrap();
        let set = MaskSet {
            frame: std::sync::Arc::new(frame),
            masks: vec![mask],
        };
        let overlay: RawImage = decoded(&mask_overlay(&set, 0).data);
        // 2 x 2: pixels 0, 2, 6 and 8 of the frame. Colour 0 is (242, 61, 61), blended halfway:
        // 0 -> 121, 20 -> 131, 80 -> 161; pixel 6 (60) is not in the mask, and (1, 1), an odd
        // pixel, is not shown.
        assert_eq!(
            &overlay.data[..],
            &[121, 30, 30, 131, 30, 30, 60, 0, 0, 161, 30, 30][..]
        );
        assert_eq!((overlay.width, overlay.height, overlay.step), (2, 2, 6));
    }

    #[test]
    fn a_frame_and_mask_larger_than_their_pixels_and_bits_give_an_empty_overlay_at_once() {
        use core3d_api::{BBox2, Mask, MaskSet};
        let mut frame = three_by_three();
        // Sizes that the 9 pixels and the 8 bits do not hold: the walk stops at what is there.
        (frame.width, frame.height) = (u32::MAX, u32::MAX);
        let mask = Mask {
            bbox: BBox2 {
                x0: 0,
                y0: 0,
                x1: u32::MAX,
                y1: u32::MAX,
            },
            bits: vec![0xFF],
            area: 8,
            score: 1.0,
            level: 0,
            stability: None,
        };
        let set = MaskSet {
            frame: std::sync::Arc::new(frame),
            masks: vec![mask],
        };
        let overlay: RawImage = decoded(&mask_overlay(&set, 0).data);
        assert!(overlay.data.is_empty());
        // The row step saturates instead of overflowing.
        assert_eq!(overlay.step, u32::MAX);
        assert_eq!(frame_messages(&set.frame, 0).len(), 4);
    }

    #[test]
    fn the_map_is_a_cloud_coloured_by_object_and_labelled_boxes() {
        use core3d_api::{F32Array, MapObject};
        let object = MapObject {
            id: 3,
            points: F32Array(vec![1.0, 2.0, 3.0]),
            bbox_min: [0.0, 0.0, 0.0],
            bbox_max: [2.0, 4.0, 1.0],
            label: Some("chair".into()),
            ..MapObject::default()
        };
        let map = ObjectMap {
            objects: vec![object],
            ..ObjectMap::default()
        };
        let messages = map_messages(&map, 0);
        let cloud: PointCloud = decoded(&messages[0].data);
        assert_eq!(cloud.point_stride, 16);
        assert_eq!(cloud.fields.len(), 7);
        assert_eq!(cloud.fields[3].name, "red");
        assert_eq!(cloud.fields[3].r#type, NumericType::Uint8 as i32);
        let [r, g, b] = object_color(3);
        let mut point: Vec<u8> = [1.0f32, 2.0, 3.0]
            .iter()
            .flat_map(|c| c.to_le_bytes())
            .collect();
        point.extend([r, g, b, 255]);
        assert_eq!(&cloud.data[..], &point[..]);
        let scene: SceneUpdate = decoded(&messages[1].data);
        let entity = &scene.entities[0];
        assert_eq!(entity.id, "object-3");
        let cube = &entity.cubes[0];
        assert_eq!(cube.pose.unwrap().position.unwrap().y, 2.0);
        assert_eq!(cube.size.unwrap().y, 4.0);
        assert_eq!(entity.texts[0].text, "3 chair");
    }

    #[test]
    fn every_schema_is_the_crates_descriptor_set_under_its_name() {
        for schema in [
            RAW_IMAGE,
            CAMERA_CALIBRATION,
            FRAME_TRANSFORM,
            POINT_CLOUD,
            SCENE_UPDATE,
        ] {
            let official = (schema.schema)().unwrap();
            assert_eq!(official.name, schema.name);
            assert_eq!(official.encoding, "protobuf");
            assert!(schema.descriptor_set().len() > 100, "{}", schema.name);
        }
    }

    #[test]
    fn object_colours_differ_for_neighbours() {
        assert_eq!(object_color(0), [242, 61, 61]);
        assert_ne!(object_color(1), object_color(2));
    }
}

#[cfg(test)]
mod channel_tests {
    use super::*;
    use core3d_api::{AnyMessage, ObjectMap};
    use std::sync::Arc;

    #[test]
    fn planned_channels_are_the_ones_published() {
        let map: AnyMessage = Arc::new(ObjectMap::default());
        let published: Vec<(&str, &str)> = viz_messages(&map, 0)
            .iter()
            .map(|m| (m.suffix, m.schema.name))
            .collect();
        let planned: Vec<(&str, &str)> = viz_channels("core3d.ObjectMap")
            .iter()
            .map(|(suffix, schema)| (*suffix, schema.name))
            .collect();
        assert_eq!(published, planned);
    }
}
