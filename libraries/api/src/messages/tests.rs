use super::*;
use crate::buffers::{F32Array, I32Array};
use crate::codec;
use crate::error::CodecError;
use crate::message::{AnyMessage, MessageType};
use std::sync::Arc;

fn frame() -> Frame {
    Frame {
        index: 7,
        timestamp_s: 0.25,
        width: 2,
        height: 2,
        rgb: (0..12).collect(),
        depth_m: F32Array(vec![1.0, 0.0, 2.5, 3.0]),
        camera_to_world: [
            1.0, 0.0, 0.0, 0.5, 0.0, 1.0, 0.0, -1.0, 0.0, 0.0, 1.0, 2.0, 0.0, 0.0, 0.0, 1.0,
        ],
        intrinsics: Intrinsics {
            fx: 2.0,
            fy: 2.0,
            cx: 0.5,
            cy: 0.5,
        },
        source: "frame000007.jpg".into(),
    }
}

fn mask() -> Mask {
    Mask::from_pixels(&[(0, 0), (1, 1)], 0.9, 2).unwrap()
}

#[test]
fn frame_round_trips() {
    let original = frame();
    let bytes = codec::encode(&original).unwrap();
    assert_eq!(
        codec::peek(&bytes).unwrap(),
        ("core3d.Frame".to_string(), 1)
    );
    let back: Frame = codec::decode(&bytes).unwrap();
    assert_eq!(back, original);
}

#[test]
fn mask_set_and_embedded_masks_round_trip() {
    let masks = MaskSet {
        frame: Arc::new(frame()),
        masks: vec![mask()],
    };
    let back: MaskSet = codec::decode(&codec::encode(&masks).unwrap()).unwrap();
    assert_eq!(back, masks);
    let embedded = EmbeddedMasks {
        mask_set: Arc::new(masks),
        embeddings: vec![F32Array(vec![0.6, 0.8])],
        semantic_weights: vec![0.3],
        model: "tiny".into(),
    };
    let back: EmbeddedMasks = codec::decode(&codec::encode(&embedded).unwrap()).unwrap();
    assert_eq!(back, embedded);
}

#[test]
fn a_masks_stability_round_trips_and_may_be_absent() {
    let stable = Mask {
        stability: Some(0.75),
        ..mask()
    };
    let set = MaskSet {
        frame: Arc::new(frame()),
        masks: vec![stable, mask()],
    };
    let bytes = codec::encode(&set).unwrap();
    let back: MaskSet = codec::decode(&bytes).unwrap();
    assert_eq!(back.masks[0].stability, Some(0.75));
    assert_eq!(back.masks[1].stability, None);
    // None is left off the wire (the key is named in MessagePack maps), so a mask without a
    // stability score looks as it did before the field, to the Python codec too.
    let has_key = |mask: &Mask| {
        rmp_serde::to_vec_named(mask)
            .unwrap()
            .windows(9)
            .any(|w| w == b"stability")
    };
    assert!(!has_key(&mask()));
    assert!(has_key(&set.masks[0]));
}

#[test]
fn segments_and_map_round_trip() {
    let segments = Segments3D {
        camera: frame().camera_view(),
        segments: vec![Segment3D {
            mask: mask(),
            points: F32Array(vec![1.0, 2.0, 3.0]),
            colors: vec![10, 20, 30],
            pixel_count: 2,
            mean_depth_m: 1.75,
            embedding: None,
            semantic_weight: 1.0,
            source_mask: 0,
            touching: vec![],
        }],
    };
    let back: Segments3D = codec::decode(&codec::encode(&segments).unwrap()).unwrap();
    assert_eq!(back, segments);
    let map = ObjectMap {
        voxel_size: 0.05,
        cameras: vec![frame().camera_view()],
        objects: vec![MapObject {
            id: 3,
            points: F32Array(vec![0.0, 1.0, 2.0]),
            colors: vec![1, 2, 3],
            voxels: I32Array(vec![0, 20, 40]),
            embedding: Some(F32Array(vec![1.0])),
            label: Some("chair".into()),
            score: Some(0.7),
            top_labels: Vec::new(),
            bbox_min: [0.0, 1.0, 2.0],
            bbox_max: [0.0, 1.0, 2.0],
            centroid: [0.0, 1.0, 2.0],
            views: vec![ObjectView {
                frame_index: 7,
                pixel_count: 2,
                bbox: mask().bbox,
                weight: 2.0,
            }],
        }],
    };
    let back: ObjectMap = codec::decode(&codec::encode(&map).unwrap()).unwrap();
    assert_eq!(back, map);
}

#[test]
fn decoding_the_wrong_type_names_both() {
    let bytes = codec::encode(&frame()).unwrap();
    match codec::decode::<ObjectMap>(&bytes) {
        Err(CodecError::WrongType { expected, found }) => {
            assert_eq!(expected, "core3d.ObjectMap");
            assert_eq!(found, "core3d.Frame");
        }
        other => panic!("expected WrongType, got {other:?}"),
    }
    assert!(matches!(
        codec::decode::<Frame>(b"\x93\x01\x02\x03"),
        Err(CodecError::NotAMessage)
    ));
}

#[test]
fn type_erased_encoding_matches_typed_encoding() {
    let kind = MessageType::of::<Frame>();
    let message: AnyMessage = Arc::new(frame());
    assert!(kind.holds(&message));
    let bytes = kind.encode(&message).unwrap();
    assert_eq!(bytes, codec::encode(&frame()).unwrap());
    let back = kind.decode(&bytes).unwrap();
    assert_eq!(back.downcast_ref::<Frame>(), Some(&frame()));
    assert!(!MessageType::of::<MaskSet>().holds(&message));
}

#[test]
fn image_payload_is_one_raw_byte_string() {
    let mut big = frame();
    big.width = 100;
    big.height = 100;
    big.rgb = vec![7; 30_000];
    big.depth_m = F32Array(vec![1.0; 10_000]);
    let bytes = codec::encode(&big).unwrap();
    // Raw payloads plus a small envelope: no per-pixel overhead.
    assert!(bytes.len() < 30_000 + 40_000 + 400, "{} bytes", bytes.len());
}

#[test]
fn mask_bits_hold_exactly_the_given_pixels() {
    let pixels = [(3, 4), (5, 4), (4, 6)];
    let mask = Mask::from_pixels(&pixels, 1.0, 0).unwrap();
    assert_eq!(
        mask.bbox,
        BBox2 {
            x0: 3,
            y0: 4,
            x1: 6,
            y1: 7
        }
    );
    assert_eq!(mask.area, 3);
    assert_eq!(
        mask.pixels().collect::<Vec<_>>(),
        vec![(3, 4), (5, 4), (4, 6)]
    );
    assert!(!mask.contains(4, 4));
    assert!(!mask.contains(100, 100));
    assert!(mask.check(6, 7).is_ok());
    assert!(mask.check(5, 7).is_err());
}

#[test]
fn back_projection_of_known_pixels() {
    // fx = fy = 2, cx = cy = 0.5; pixel (0, 0) at depth 1 m is (-0.25, -0.25, 1) in the camera
    // frame, and the pose translates by (0.5, -1, 2).
    let frame = frame();
    let p = frame.world_point(0, 0).unwrap();
    assert!((p.x - 0.25).abs() < 1e-12 && (p.y + 1.25).abs() < 1e-12 && (p.z - 3.0).abs() < 1e-12);
    // Pixel (1, 1) at depth 3 m: ((1 - 0.5) * 3 / 2, same, 3) = (0.75, 0.75, 3).
    let p = frame.world_point(1, 1).unwrap();
    assert!((p.x - 1.25).abs() < 1e-12 && (p.y + 0.25).abs() < 1e-12 && (p.z - 5.0).abs() < 1e-12);
    // Depth 0 is invalid.
    assert!(frame.world_point(1, 0).is_none());
    let (u, v) = frame
        .intrinsics
        .project(&nalgebra::Vector3::new(0.75, 0.75, 3.0))
        .unwrap();
    assert!((u - 1.0).abs() < 1e-12 && (v - 1.0).abs() < 1e-12);
}

fn segment() -> Segment3D {
    Segment3D {
        mask: mask(),
        points: F32Array(vec![1.0, 2.0, 3.0, 4.0, 5.0, 6.0]),
        colors: vec![10, 20, 30, 40, 50, 60],
        pixel_count: 2,
        mean_depth_m: 1.75,
        embedding: Some(F32Array(vec![0.6, 0.8])),
        semantic_weight: 1.0,
        source_mask: 0,
        touching: vec![1],
    }
}

fn two_segments() -> Segments3D {
    Segments3D {
        camera: frame().camera_view(),
        segments: vec![segment(), segment()],
    }
}

/// The `Inconsistent` message decoding `message` gives (it must not decode).
fn inconsistency<T: crate::message::Message + std::fmt::Debug>(message: &T) -> String {
    match codec::decode::<T>(&codec::encode(message).unwrap()) {
        Err(CodecError::Inconsistent { message, .. }) => message,
        other => panic!("expected Inconsistent, got {other:?}"),
    }
}

#[test]
fn consistent_segments_decode() {
    let segments = two_segments();
    let back: Segments3D = codec::decode(&codec::encode(&segments).unwrap()).unwrap();
    assert_eq!(back, segments);
}

#[test]
fn segments_with_contradicting_buffers_are_decode_errors() {
    let mut bad = two_segments();
    bad.segments[1].colors.pop();
    assert_eq!(
        inconsistency(&bad),
        "segment 1: 5 colour bytes for 2 points, expected 6"
    );

    let mut bad = two_segments();
    bad.segments[0].points.0.pop();
    assert_eq!(
        inconsistency(&bad),
        "segment 0: 5 point coordinates, not a multiple of 3"
    );

    let mut bad = two_segments();
    bad.segments[0].points.0[4] = f32::NAN;
    assert_eq!(
        inconsistency(&bad),
        "segment 0: a point coordinate is not finite"
    );

    let mut bad = two_segments();
    bad.segments[1].touching = vec![2];
    assert_eq!(
        inconsistency(&bad),
        "segment 1: touches segment 2, but the message has 2 segments"
    );

    let mut bad = two_segments();
    bad.segments[1].embedding = Some(F32Array(vec![1.0, 0.0, 0.0]));
    assert_eq!(
        inconsistency(&bad),
        "segment 1: embedding has 3 values, another in the same message 2"
    );

    let mut bad = two_segments();
    bad.segments[0].mean_depth_m = f32::INFINITY;
    assert!(inconsistency(&bad).contains("must be finite"));
}

#[test]
fn a_segment_mask_outside_the_camera_frame_is_a_decode_error() {
    // The test frame is 2x2; a box reaching x = 3 indexes past every row.
    let mut bad = two_segments();
    bad.segments[0].mask.bbox.x1 = 3;
    let problem = inconsistency(&bad);
    assert!(
        problem.starts_with("segment 0: mask box") && problem.contains("does not fit a 2x2 frame"),
        "{problem}"
    );
}

fn map() -> ObjectMap {
    ObjectMap {
        voxel_size: 0.05,
        cameras: vec![frame().camera_view()],
        objects: vec![MapObject {
            id: 3,
            points: F32Array(vec![0.0, 1.0, 2.0]),
            colors: vec![1, 2, 3],
            voxels: I32Array(vec![0, 20, 40]),
            embedding: Some(F32Array(vec![1.0])),
            bbox_min: [0.0, 1.0, 2.0],
            bbox_max: [0.0, 1.0, 2.0],
            centroid: [0.0, 1.0, 2.0],
            views: vec![ObjectView {
                frame_index: 7,
                pixel_count: 2,
                bbox: mask().bbox,
                weight: 2.0,
            }],
            ..Default::default()
        }],
    }
}

#[test]
fn object_maps_with_contradicting_buffers_are_decode_errors() {
    let mut bad = map();
    bad.objects[0].colors = vec![1, 2, 3, 4, 5, 6];
    assert_eq!(
        inconsistency(&bad),
        "object 3: 6 colour bytes for 1 points, expected 3"
    );

    let mut bad = map();
    bad.objects[0].voxels.0.push(1);
    assert_eq!(
        inconsistency(&bad),
        "object 3: 4 voxel coordinates, not a multiple of 3"
    );

    let mut bad = map();
    let mut second = bad.objects[0].clone();
    second.id = 4;
    second.embedding = Some(F32Array(vec![0.6, 0.8]));
    bad.objects.push(second);
    assert_eq!(
        inconsistency(&bad),
        "object 4: embedding has 2 values, another in the same message 1"
    );

    let mut bad = map();
    bad.objects[0].embedding = Some(F32Array(Vec::new()));
    assert!(inconsistency(&bad).contains("empty or not finite"));

    let mut bad = map();
    bad.objects[0].centroid[1] = f32::NAN;
    assert_eq!(
        inconsistency(&bad),
        "object 3: bounding box or centroid is not finite"
    );

    let mut bad = map();
    bad.objects[0].views[0].bbox.x0 = 9;
    assert!(inconsistency(&bad).contains("inverted box"));

    let mut bad = map();
    bad.voxel_size = -0.05;
    assert_eq!(
        inconsistency(&bad),
        "voxel size -0.05 must be finite and not negative"
    );
}

#[test]
fn an_empty_default_map_decodes() {
    let map = ObjectMap::default();
    let back: ObjectMap = codec::decode(&codec::encode(&map).unwrap()).unwrap();
    assert_eq!(back, map);
}

#[test]
fn only_positive_finite_depth_is_a_measurement() {
    use super::valid_depth;
    assert!(valid_depth(0.001) && valid_depth(12.5));
    for missing in [0.0, -0.0, -1.0, f32::NAN, f32::INFINITY] {
        assert!(!valid_depth(missing), "{missing}");
    }
}
