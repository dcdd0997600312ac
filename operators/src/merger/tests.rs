use super::*;
use core3d_api::{F32Array, Intrinsics, Mask, Segment3D};

fn camera(frame_index: u64) -> CameraView {
    CameraView {
        frame_index,
        width: 10,
        height: 10,
        intrinsics: Intrinsics {
            fx: 1.0,
            fy: 1.0,
            cx: 0.0,
            cy: 0.0,
        },
        camera_to_world: [
            1.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 1.0,
        ],
        source: String::new(),
    }
}

/// A segment whose points fill the box [x0, x1) x [0, y) x [0, z) on a 1 cm grid offset by
/// half a centimetre (so points never sit on voxel boundaries).
fn slab(x: (f32, f32), y: f32, z: f32, embedding: Option<Vec<f32>>, pixels: u32) -> Segment3D {
    let mut points = Vec::new();
    let steps = |from: f32, to: f32| {
        let n = ((to - from) / 0.01).round() as i32;
        (0..n).map(move |i| from + 0.005 + i as f32 * 0.01)
    };
    for px in steps(x.0, x.1) {
        for py in steps(0.0, y) {
            for pz in steps(0.0, z) {
                points.extend_from_slice(&[px, py, pz]);
            }
        }
    }
    let colors = vec![100; points.len()];
    Segment3D {
        mask: Mask::from_pixels(&[(0, 0)], 1.0, 0).unwrap(),
        points: F32Array(points),
        colors,
        pixel_count: pixels,
        mean_depth_m: 2.0,
        embedding: embedding.map(F32Array),
        semantic_weight: 1.0,
        source_mask: 0,
        touching: Vec::new(),
    }
}

fn frame(index: u64, segments: Vec<Segment3D>) -> Arc<Segments3D> {
    Arc::new(Segments3D {
        camera: camera(index),
        segments,
    })
}

fn merger() -> Merger {
    Merger::new(MergerParams {
        voxel_size: 0.1,
        min_points: 1,
        ..MergerParams::default()
    })
}

#[test]
fn partial_views_chain_into_one_object() {
    // A bar 3 m long seen in three views: [0, 1.6), [0.7, 2.3), [1.4, 3.0) metres in x.
    // A and C share only [1.4, 1.6): IoV 0.125 each, below gamma, yet B links them.
    let mut merger = merger();
    merger.add(frame(0, vec![slab((0.0, 1.6), 0.2, 0.2, None, 100)]));
    merger.add(frame(1, vec![slab((0.7, 2.3), 0.2, 0.2, None, 100)]));
    merger.add(frame(2, vec![slab((1.4, 3.0), 0.2, 0.2, None, 100)]));
    let map = merger.map();
    assert_eq!(map.objects.len(), 1);
    let bar = &map.objects[0];
    assert_eq!(bar.view_count(), 3);
    assert!((bar.bbox_min[0] - 0.005).abs() < 1e-4);
    assert!((bar.bbox_max[0] - 2.995).abs() < 1e-4);
    // Duplicate points from overlapping views are averaged away: 300 x 20 x 20 grid points.
    assert_eq!(bar.point_count(), 300 * 20 * 20);
    assert_eq!(map.cameras.len(), 3);
}

/// A couch (2.0 x 0.9 x 0.8 m box) and a cushion (0.4 x 0.4 m, `height` tall) sunk `sunk` m
/// into its seat, as two masks of one frame.
fn couch_and_cushion(height: f32, sunk: f32) -> (Segment3D, Segment3D) {
    let couch = slab((0.0, 2.0), 0.9, 0.8, None, 1000);
    let mut cushion = Segment3D {
        source_mask: 1,
        ..slab((0.6, 1.0), 0.4, height, None, 100)
    };
    for p in cushion.points.0.chunks_exact_mut(3) {
        p[2] += 0.8 - sunk;
    }
    (couch, cushion)
}

#[test]
fn cushion_on_a_couch_stays_separate_by_the_balanced_criterion() {
    // Default params (5 cm voxels). The cushion, 20 cm tall and sunk 8 cm into the seat,
    // fills 5 voxel layers of which 2 lie inside the couch's voxels: IoV(cushion, couch) =
    // 2/5 = 0.4 > gamma, so a one-sided test would merge them; IoV(couch, cushion) = 128 /
    // 11520 = 0.011 < gamma is what keeps them apart. 40% inside is under absorb_ratio too.
    let (couch, cushion) = couch_and_cushion(0.2, 0.08);
    let cushion_voxels = voxel::voxel_keys(&cushion.points.0, 0.05);
    let couch_voxels = voxel::voxel_keys(&couch.points.0, 0.05);
    let shared = voxel::intersection_count(&cushion_voxels, &couch_voxels);
    assert_eq!(
        (shared, cushion_voxels.len(), couch_voxels.len()),
        (128, 320, 11520)
    );
    let defaults = MergerParams::default();
    assert!(iov(shared, cushion_voxels.len()) > defaults.gamma);
    let mut merger = Merger::new(defaults);
    merger.add(frame(0, vec![couch.clone(), cushion.clone()]));
    merger.add(frame(1, vec![couch, cushion]));
    assert_eq!(merger.map().objects.len(), 2);
}

#[test]
fn a_cushion_inside_the_couch_voxels_is_not_absorbed_when_seen_beside_it() {
    // A 4 cm cushion sunk 4 cm: all its voxels lie inside the couch's (100% >= absorb_ratio).
    // It is seen in both frames as a mask of its own beside the couch's: told apart.
    let (couch, cushion) = couch_and_cushion(0.04, 0.04);
    let mut merger = Merger::new(MergerParams::default());
    merger.add(frame(0, vec![couch.clone(), cushion.clone()]));
    merger.add(frame(1, vec![couch.clone(), cushion.clone()]));
    assert_eq!(merger.map().objects.len(), 2);
    // The same piece seen only on its own (an occluded partial view) is absorbed.
    let mut merger = Merger::new(MergerParams::default());
    merger.add(frame(0, vec![couch.clone()]));
    merger.add(frame(1, vec![couch]));
    merger.add(frame(2, vec![cushion]));
    assert_eq!(merger.map().objects.len(), 1);
}

/// Frame `index` seeing the floor left (x 0..1 m) and right (x 2..3 m) of a table leg: as two
/// pieces of one mask when `one_mask`, touching in the image when `touching`.
fn floor_pieces(index: u64, one_mask: bool, touching: bool) -> Arc<Segments3D> {
    let left = slab((0.0, 1.0), 0.5, 0.05, None, 500);
    let mut right = slab((2.0, 3.0), 0.5, 0.05, None, 500);
    if !one_mask {
        right.source_mask = 1;
    }
    let (mut left, mut right) = (left, right);
    if touching {
        left.touching = vec![1];
        right.touching = vec![0];
    }
    frame(index, vec![left, right])
}

#[test]
fn pieces_of_one_mask_cut_by_an_occluder_are_joined() {
    let mut cut = merger();
    cut.add(floor_pieces(0, true, false));
    assert_eq!(cut.map().objects.len(), 1);
    // Touching pieces were split by depth: never evidence.
    let mut split = merger();
    split.add(floor_pieces(0, true, true));
    assert_eq!(split.map().objects.len(), 2);
    // sibling_ratio 0 disables the join.
    let mut disabled = Merger::new(MergerParams {
        sibling_ratio: 0.0,
        ..cut.params.clone()
    });
    disabled.add(floor_pieces(0, true, false));
    assert_eq!(disabled.map().objects.len(), 2);
}

#[test]
fn siblings_join_in_at_least_sibling_ratio_of_the_frames_seeing_both() {
    // Seen as one mask in 1 frame of 2 (0.5 >= 0.5): joined; in 1 of 3: apart.
    let mut merger = merger();
    merger.add(floor_pieces(0, true, false));
    merger.add(floor_pieces(1, false, false));
    assert_eq!(merger.map().objects.len(), 1);
    merger.add(floor_pieces(2, false, false));
    assert_eq!(merger.map().objects.len(), 2);
}

#[test]
fn covered_views_retire_and_the_map_stays_the_same() {
    // The bar of `partial_views_chain_into_one_object` seen 40 times in three alternating
    // views: every view repeats one three frames earlier, which it covers entirely and
    // retires. At most the last three views stay compared; the map is that of comparing all.
    let views: Vec<Arc<Segments3D>> = (0..40)
        .map(|i| {
            let start = 0.7 * (i % 3) as f32;
            frame(i, vec![slab((start, start + 1.6), 0.2, 0.2, None, 100)])
        })
        .collect();
    let mut all = Merger::new(MergerParams {
        retire_covered: 0.0,
        ..merger().params.clone()
    });
    let mut retiring = merger();
    for view in &views {
        all.add(view.clone());
        retiring.add(view.clone());
    }
    assert_eq!(all.map(), retiring.map());
    assert_eq!(all.live_segment_count(), 40);
    assert_eq!(retiring.live_segment_count(), 3);
}

#[test]
fn snapshots_are_maps_of_the_frames_so_far() {
    let mut merger = merger();
    merger.add(frame(0, vec![slab((0.0, 1.0), 0.2, 0.2, None, 100)]));
    let early = merger.map();
    merger.add(frame(1, vec![slab((3.0, 4.0), 0.2, 0.2, None, 100)]));
    assert_eq!(early.objects.len(), 1);
    assert_eq!(merger.map().objects.len(), 2);
    assert_eq!(merger.map().cameras.len(), 2);
}

#[test]
fn a_picture_on_a_wall_is_not_absorbed() {
    // A 0.6 x 0.4 m picture 3 cm in front of a wall, inside the wall's 10 cm voxel layer. The
    // wall behind the picture is hidden, so the wall's views have a hole there.
    let mut wall = slab((0.0, 3.0), 0.02, 2.0, None, 1000);
    let hidden = |p: &[f32]| p[0] > 1.0 && p[0] < 1.6 && p[2] > 1.2 && p[2] < 1.6;
    let kept: Vec<f32> = wall
        .points
        .0
        .chunks_exact(3)
        .filter(|p| !hidden(p))
        .flatten()
        .copied()
        .collect();
    wall.colors.truncate(kept.len());
    wall.points = F32Array(kept);
    let mut picture = slab((1.0, 1.6), 0.02, 0.4, None, 100);
    for p in picture.points.0.chunks_exact_mut(3) {
        p[1] += 0.03;
        p[2] += 1.2;
    }
    let mut merger = merger();
    merger.add(frame(0, vec![wall.clone()]));
    merger.add(frame(1, vec![wall]));
    merger.add(frame(2, vec![picture]));
    assert_eq!(merger.map().objects.len(), 2);
}

#[test]
fn an_occluded_partial_view_is_absorbed_by_its_object() {
    // Two full views of a wall, and one view that saw only a strip of it between two
    // cabinets: the strip is inside the wall, too small to pass the symmetric criterion with
    // either full view, and joins the wall as a contained object.
    let wall = || slab((0.0, 3.0), 0.1, 2.0, None, 1000);
    let mut merger = merger();
    merger.add(frame(0, vec![wall()]));
    merger.add(frame(1, vec![wall()]));
    merger.add(frame(2, vec![slab((1.2, 1.5), 0.1, 2.0, None, 100)]));
    let map = merger.map();
    assert_eq!(map.objects.len(), 1);
    assert_eq!(map.objects[0].view_count(), 3);
    // With absorption disabled the strip stays an object of its own.
    let mut strict = Merger::new(MergerParams {
        voxel_size: 0.1,
        min_points: 1,
        absorb_ratio: 1.0,
        ..MergerParams::default()
    });
    strict.add(frame(0, vec![wall()]));
    strict.add(frame(1, vec![wall()]));
    strict.add(frame(2, vec![slab((1.2, 1.5), 0.1, 2.0, None, 100)]));
    assert_eq!(strict.map().objects.len(), 2);
}

#[test]
fn disjoint_segments_stay_apart_and_small_objects_are_filtered() {
    let mut merger = Merger::new(MergerParams {
        voxel_size: 0.1,
        min_points: 500,
        ..MergerParams::default()
    });
    merger.add(frame(
        0,
        vec![
            slab((0.0, 0.5), 0.2, 0.2, None, 10),
            Segment3D {
                source_mask: 1,
                ..slab((5.0, 5.05), 0.05, 0.05, None, 10)
            },
        ],
    ));
    let map = merger.map();
    // The second slab has 5 x 5 x 5 = 125 points, under min_points.
    assert_eq!(map.objects.len(), 1);
    assert_eq!(map.objects[0].id, 0);
    assert_eq!(map.objects[0].point_count(), 50 * 20 * 20);
}

#[test]
fn embeddings_average_with_the_view_weights() {
    // Same slab twice; weights are w_d(2 m) = 1 times w_s = 1 times pixels: 300 and 100.
    // (300 * [1, 0] + 100 * [0, 1]) / 400 = [0.75, 0.25], normalised to [0.9487, 0.3162].
    let mut merger = merger();
    merger.add(frame(
        0,
        vec![slab((0.0, 1.0), 0.2, 0.2, Some(vec![1.0, 0.0]), 300)],
    ));
    merger.add(frame(
        1,
        vec![slab((0.0, 1.0), 0.2, 0.2, Some(vec![0.0, 1.0]), 100)],
    ));
    let map = merger.map();
    assert_eq!(map.objects.len(), 1);
    let embedding = map.objects[0].embedding.as_ref().unwrap();
    assert!((embedding.0[0] - 0.948_683_3).abs() < 1e-5, "{embedding:?}");
    assert!((embedding.0[1] - 0.316_227_8).abs() < 1e-5);
    let weights: Vec<f32> = map.objects[0].views.iter().map(|v| v.weight).collect();
    assert_eq!(weights, vec![300.0, 100.0]);
}

#[test]
fn min_views_counts_distinct_frames() {
    let mut merger = Merger::new(MergerParams {
        voxel_size: 0.1,
        min_points: 1,
        min_views: 2,
        ..MergerParams::default()
    });
    merger.add(frame(0, vec![slab((0.0, 1.0), 0.2, 0.2, None, 1)]));
    merger.add(frame(0, vec![slab((3.0, 4.0), 0.2, 0.2, None, 1)]));
    merger.add(frame(1, vec![slab((3.0, 4.0), 0.2, 0.2, None, 1)]));
    let map = merger.map();
    assert_eq!(map.objects.len(), 1);
    assert!(map.objects[0].bbox_min[0] > 2.9);
}

/// A 12x6 frame at fx = fy = 10 from the world origin: columns 0..4 at `left` m, 4..5 at
/// `rim` m (0: no depth), 5..8 at `middle` m, 8..12 at 3 m. The mask holds the columns whose
/// depth is in `masked`. The back-projector splits it; the merger sees it in `frames` frames.
fn back_projected_map(columns: [f32; 4], masked: [bool; 4], frames: u64) -> ObjectMap {
    use crate::back_projector::{BackProjector, BackProjectorParams};
    let (width, height) = (12u32, 6u32);
    let band = |x: u32| match x {
        0..4 => 0,
        4 => 1,
        5..8 => 2,
        _ => 3,
    };
    let mut depth = Vec::new();
    let mut pixels = Vec::new();
    for y in 0..height {
        for x in 0..width {
            depth.push(columns[band(x)]);
            if masked[band(x)] && columns[band(x)] > 0.0 {
                pixels.push((x, y));
            }
        }
    }
    let projector = BackProjector {
        params: BackProjectorParams {
            voxel_size: 0.0,
            dbscan_eps: 0.5,
            dbscan_min_points: 2,
            min_segment_points: 1,
            ..BackProjectorParams::default()
        },
    };
    let mask = Mask::from_pixels(&pixels, 1.0, 0).unwrap();
    let mut merger = merger();
    for index in 0..frames {
        let frame = core3d_api::Frame {
            index,
            timestamp_s: 0.0,
            width,
            height,
            rgb: vec![80; (3 * width * height) as usize],
            depth_m: F32Array(depth.clone()),
            camera_to_world: camera(0).camera_to_world,
            intrinsics: Intrinsics {
                fx: 10.0,
                fy: 10.0,
                cx: 5.5,
                cy: 2.5,
            },
            source: "hand-built".into(),
        };
        let segments = projector.split(&frame, &mask);
        merger.add(Arc::new(Segments3D {
            camera: frame.camera_view(),
            segments,
        }));
    }
    merger.map()
}

#[test]
fn a_vase_in_front_of_a_couch_stays_apart_when_the_mask_leaves_out_the_rim() {
    // The vase (columns 0..4, 1 m) and the couch (5..12, 3 m) in one mask; the rim between
    // them has no depth and is not in the mask (as oracle masks leave invalid depth out).
    let map = back_projected_map([1.0, 0.0, 3.0, 3.0], [true, true, true, true], 3);
    assert_eq!(map.objects.len(), 2);
}

#[test]
fn a_vase_in_front_of_a_couch_stays_apart_across_a_depth_jump() {
    // The rim has depth between the two (2 m: behind the vase, in front of the couch) and is
    // not in the mask.
    let map = back_projected_map([1.0, 2.0, 3.0, 3.0], [true, false, true, true], 3);
    assert_eq!(map.objects.len(), 2);
}

#[test]
fn a_wall_cut_by_a_cabinet_in_front_is_still_joined() {
    // A wall at 3 m in columns 0..4 and 8..12; a cabinet at 1.5 m in 4..8 is in front of both
    // pieces and not in the wall's mask: the two pieces are one object.
    let map = back_projected_map([3.0, 1.5, 1.5, 3.0], [true, false, false, true], 3);
    assert_eq!(map.objects.len(), 1);
    assert_eq!(map.objects[0].point_count(), 2 * 4 * 6);
}
