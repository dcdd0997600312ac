//! Foxglove's well-known schemas (protobuf encoding) for the visualisation channels: the camera
//! image, the depth image, a mask overlay, the camera pose, the calibration, the map as a point
//! cloud coloured by object and the objects as labelled boxes. The schema data is each
//! message's FileDescriptorSet, taken from the published `foxglove-schemas-protobuf` package
//! (`schemas/make_foxglove_descriptors.py`).
//!
//! Encoded by hand rather than through the `foxglove` crate: that crate's MCAP and WebSocket
//! layers pull in prost, tokio and a TLS-capable WebSocket stack for six flat messages whose
//! wire format is a few dozen lines here.

use crate::protobuf::ProtoWriter;
use core3d_api::{valid_depth, Frame, MaskSet, ObjectMap};
use nalgebra::{Matrix3, Rotation3, UnitQuaternion};

/// A Foxglove schema: its name and FileDescriptorSet.
#[derive(Clone, Copy, Debug)]
pub struct FoxgloveSchema {
    pub name: &'static str,
    pub descriptor_set: &'static [u8],
}

pub const RAW_IMAGE: FoxgloveSchema = FoxgloveSchema {
    name: "foxglove.RawImage",
    descriptor_set: include_bytes!("../schemas/foxglove.RawImage.bin"),
};
pub const CAMERA_CALIBRATION: FoxgloveSchema = FoxgloveSchema {
    name: "foxglove.CameraCalibration",
    descriptor_set: include_bytes!("../schemas/foxglove.CameraCalibration.bin"),
};
pub const FRAME_TRANSFORM: FoxgloveSchema = FoxgloveSchema {
    name: "foxglove.FrameTransform",
    descriptor_set: include_bytes!("../schemas/foxglove.FrameTransform.bin"),
};
pub const POINT_CLOUD: FoxgloveSchema = FoxgloveSchema {
    name: "foxglove.PointCloud",
    descriptor_set: include_bytes!("../schemas/foxglove.PointCloud.bin"),
};
pub const SCENE_UPDATE: FoxgloveSchema = FoxgloveSchema {
    name: "foxglove.SceneUpdate",
    descriptor_set: include_bytes!("../schemas/foxglove.SceneUpdate.bin"),
};

/// The frame ids the channels use: poses and points stay in the map's own world frame.
pub const WORLD_FRAME: &str = "world";
pub const CAMERA_FRAME: &str = "camera";

/// One visualisation message: the topic suffix (after the edge's topic), its schema and bytes.
pub struct VizMessage {
    pub suffix: &'static str,
    pub schema: FoxgloveSchema,
    pub data: Vec<u8>,
}

fn timestamp(writer: &mut ProtoWriter, field: u32, time_ns: u64) {
    writer.with(field, |t| {
        t.uint(1, time_ns / 1_000_000_000);
        t.uint(2, time_ns % 1_000_000_000);
    });
}

fn vector3(writer: &mut ProtoWriter, field: u32, v: [f64; 3]) {
    writer.with(field, |w| {
        w.double(1, v[0]);
        w.double(2, v[1]);
        w.double(3, v[2]);
    });
}

fn quaternion(writer: &mut ProtoWriter, field: u32, q: [f64; 4]) {
    writer.with(field, |w| {
        w.double(1, q[0]);
        w.double(2, q[1]);
        w.double(3, q[2]);
        w.double(4, q[3]);
    });
}

fn identity_pose(writer: &mut ProtoWriter, field: u32, position: [f64; 3]) {
    writer.with(field, |pose| {
        vector3(pose, 1, position);
        quaternion(pose, 2, [0.0, 0.0, 0.0, 1.0]);
    });
}

fn raw_image(
    time_ns: u64,
    width: u32,
    height: u32,
    encoding: &str,
    step: u32,
    data: &[u8],
) -> Vec<u8> {
    let mut w = ProtoWriter::new();
    w.bytes.reserve(data.len() + 64);
    timestamp(&mut w, 1, time_ns);
    w.fixed32(2, width);
    w.fixed32(3, height);
    w.string(4, encoding);
    w.fixed32(5, step);
    w.bytes(6, data);
    w.string(7, CAMERA_FRAME);
    w.bytes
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

/// The camera image, the depth image (16UC1, millimetres), the pose and the calibration of a
/// frame.
pub fn frame_messages(frame: &Frame, time_ns: u64) -> Vec<VizMessage> {
    let mut messages = vec![VizMessage {
        suffix: "image",
        schema: RAW_IMAGE,
        data: raw_image(
            time_ns,
            frame.width,
            frame.height,
            "rgb8",
            3 * frame.width,
            &frame.rgb,
        ),
    }];
    messages.push(VizMessage {
        suffix: "depth",
        schema: RAW_IMAGE,
        data: raw_image(
            time_ns,
            frame.width,
            frame.height,
            "16UC1",
            2 * frame.width,
            &depth_millimetres(&frame.depth_m.0),
        ),
    });
    let pose = &frame.camera_to_world;
    let mut transform = ProtoWriter::new();
    timestamp(&mut transform, 1, time_ns);
    transform.string(2, WORLD_FRAME);
    transform.string(3, CAMERA_FRAME);
    vector3(&mut transform, 4, [pose[3], pose[7], pose[11]]);
    quaternion(&mut transform, 5, rotation_quaternion(pose));
    messages.push(VizMessage {
        suffix: "pose",
        schema: FRAME_TRANSFORM,
        data: transform.bytes,
    });
    let k = &frame.intrinsics;
    let mut calibration = ProtoWriter::new();
    timestamp(&mut calibration, 1, time_ns);
    calibration.fixed32(2, frame.width);
    calibration.fixed32(3, frame.height);
    calibration.string(4, "plumb_bob");
    calibration.doubles(5, &[0.0; 5]);
    calibration.doubles(6, &[k.fx, 0.0, k.cx, 0.0, k.fy, k.cy, 0.0, 0.0, 1.0]);
    calibration.doubles(7, &[1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0]);
    calibration.doubles(
        8,
        &[
            k.fx, 0.0, k.cx, 0.0, 0.0, k.fy, k.cy, 0.0, 0.0, 0.0, 1.0, 0.0,
        ],
    );
    calibration.string(9, CAMERA_FRAME);
    messages.push(VizMessage {
        suffix: "calibration",
        schema: CAMERA_CALIBRATION,
        data: calibration.bytes,
    });
    messages
}

/// Depth for viewing as 16-bit millimetres (Foxglove's and ROS's depth convention), little
/// endian: half the bytes of metres as f32 to write and compress, and a millimetre is finer
/// than a viewer shows. No depth (0, negative, not finite) is 0; beyond 65.535 m saturates.
pub fn depth_millimetres(depth_m: &[f32]) -> Vec<u8> {
    let mut bytes = Vec::with_capacity(2 * depth_m.len());
    for &d in depth_m {
        let millimetres = if valid_depth(d) {
            // `as` saturates: beyond 65.535 m is 65535.
            (d * 1000.0).round() as u16
        } else {
            0
        };
        bytes.extend_from_slice(&millimetres.to_le_bytes());
    }
    bytes
}

/// A distinct, stable colour per object id (golden-ratio hue steps).
pub fn object_color(id: u32) -> [u8; 3] {
    let hue = (id as f64 * 0.618_033_988_75).fract() * 6.0;
    let (saturation, value) = (0.75, 0.95);
    let c = value * saturation;
    let x = c * (1.0 - ((hue % 2.0) - 1.0).abs());
    let m = value - c;
    let (r, g, b) = match hue as u32 {
        0 => (c, x, 0.0),
        1 => (x, c, 0.0),
        2 => (0.0, c, x),
        3 => (0.0, x, c),
        4 => (x, 0.0, c),
        _ => (c, 0.0, x),
    };
    [r, g, b].map(|v| ((v + m) * 255.0).round() as u8)
}

/// The frame with each mask tinted in its own colour, half transparent.
pub fn mask_overlay(masks: &MaskSet, time_ns: u64) -> VizMessage {
    let frame = &masks.frame;
    let mut rgb = frame.rgb.clone();
    for (index, mask) in masks.masks.iter().enumerate() {
        let color = object_color(index as u32);
        let (box_width, bbox) = (mask.bbox.width() as usize, mask.bbox);
        // Walk the mask's bits directly: bit i is pixel (x0 + i % w, y0 + i / w).
        for (byte_index, &byte) in mask.bits.iter().enumerate() {
            if byte == 0 {
                continue;
            }
            for bit in 0..8 {
                if byte & (1 << bit) == 0 {
                    continue;
                }
                let cell = byte_index * 8 + bit;
                let (x, y) = (
                    bbox.x0 as usize + cell % box_width,
                    bbox.y0 as usize + cell / box_width,
                );
                if x >= frame.width as usize || y >= frame.height as usize {
                    continue;
                }
                let offset = 3 * (y * frame.width as usize + x);
                for (channel, tint) in rgb[offset..offset + 3].iter_mut().zip(color) {
                    *channel = ((*channel as u16 + tint as u16) / 2) as u8;
                }
            }
        }
    }
    VizMessage {
        suffix: "overlay",
        schema: RAW_IMAGE,
        data: raw_image(
            time_ns,
            frame.width,
            frame.height,
            "rgb8",
            3 * frame.width,
            &rgb,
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
    let mut cloud = ProtoWriter::new();
    timestamp(&mut cloud, 1, time_ns);
    cloud.string(2, WORLD_FRAME);
    identity_pose(&mut cloud, 3, [0.0; 3]);
    cloud.fixed32(4, POINT_STRIDE);
    // PackedElementField.type: FLOAT32 = 7, UINT8 = 1.
    let fields = [
        ("x", 0, 7),
        ("y", 4, 7),
        ("z", 8, 7),
        ("red", 12, 1),
        ("green", 13, 1),
        ("blue", 14, 1),
        ("alpha", 15, 1),
    ];
    for (name, offset, numeric_type) in fields {
        cloud.with(5, |field| {
            field.string(1, name);
            field.fixed32(2, offset);
            field.uint(3, numeric_type);
        });
    }
    cloud.bytes(6, &points);

    let mut scene = ProtoWriter::new();
    for object in &map.objects {
        let [r, g, b] = object_color(object.id).map(|c| c as f64 / 255.0);
        let center: [f64; 3] =
            std::array::from_fn(|i| (object.bbox_min[i] as f64 + object.bbox_max[i] as f64) / 2.0);
        let size: [f64; 3] =
            std::array::from_fn(|i| (object.bbox_max[i] - object.bbox_min[i]) as f64);
        let label = match &object.label {
            Some(label) => format!("{} {label}", object.id),
            None => format!("object {}", object.id),
        };
        scene.with(2, |entity| {
            timestamp(entity, 1, time_ns);
            entity.string(2, WORLD_FRAME);
            entity.string(3, &format!("object-{}", object.id));
            entity.with(8, |cube| {
                identity_pose(cube, 1, center);
                vector3(cube, 2, size);
                cube.with(3, |color| {
                    color.double(1, r);
                    color.double(2, g);
                    color.double(3, b);
                    color.double(4, 0.3);
                });
            });
            entity.with(13, |text| {
                identity_pose(text, 1, [center[0], center[1], object.bbox_max[2] as f64]);
                text.bool(2, true);
                text.double(3, 14.0);
                text.bool(4, true);
                text.with(5, |color| {
                    color.double(1, 1.0);
                    color.double(2, 1.0);
                    color.double(3, 1.0);
                    color.double(4, 1.0);
                });
                text.string(6, &label);
            });
        });
    }
    vec![
        VizMessage {
            suffix: "points",
            schema: POINT_CLOUD,
            data: cloud.bytes,
        },
        VizMessage {
            suffix: "objects",
            schema: SCENE_UPDATE,
            data: scene.bytes,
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

    #[test]
    fn overlay_tints_exactly_the_mask_pixels() {
        use core3d_api::{F32Array, Frame, Intrinsics, Mask, MaskSet};
        let frame = Frame {
            index: 0,
            timestamp_s: 0.0,
            width: 3,
            height: 2,
            rgb: vec![0; 18],
            depth_m: F32Array(vec![1.0; 6]),
            camera_to_world: [
                1.0, 0., 0., 0., 0., 1., 0., 0., 0., 0., 1., 0., 0., 0., 0., 1.,
            ],
            intrinsics: Intrinsics {
                fx: 1.0,
                fy: 1.0,
                cx: 1.0,
                cy: 1.0,
            },
            source: String::new(),
        };
        let mask = Mask::from_pixels(&[(1, 0), (2, 1)], 1.0, 0).unwrap();
        let set = MaskSet {
            frame: std::sync::Arc::new(frame),
            masks: vec![mask],
        };
        let overlay = mask_overlay(&set, 0);
        let fields = crate::protobuf::read_fields(&overlay.data).unwrap();
        let pixels = fields.iter().find(|(f, _)| *f == 6).unwrap().1.as_bytes();
        // Colour 0 is (242, 61, 61); halfway from black: (121, 30, 30) at (1,0) and (2,1) only.
        let tinted: Vec<usize> = (0..6).filter(|p| pixels[3 * p] != 0).collect();
        assert_eq!(tinted, [1, 5]);
        assert_eq!(&pixels[3..6], &[121, 30, 30]);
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
