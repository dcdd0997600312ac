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
