//! Hand-built scenes with a known answer for every relation.

use super::*;
use crate::map_view::box_object;

fn ids(scored: &[Scored]) -> Vec<u32> {
    scored.iter().map(|s| s.id).collect()
}

#[test]
fn closest_and_farthest() {
    let table = box_object(0, "table", [0.0, 0.0, 0.4], [1.0, 1.0, 0.8]);
    let near = box_object(1, "chair", [1.0, 0.0, 0.5], [0.5, 0.5, 1.0]);
    let far = box_object(2, "chair", [4.0, 0.0, 0.5], [0.5, 0.5, 1.0]);
    let anchors = Anchors {
        groups: vec![vec![&table]],
        front: None,
    };
    assert_eq!(
        ids(&rank(Relation::Closest, &[&far, &near], &anchors))[0],
        1
    );
    assert_eq!(
        ids(&rank(Relation::Farthest, &[&near, &far], &anchors))[0],
        2
    );
}

#[test]
fn between_two_anchors() {
    let chair = box_object(0, "chair", [0.0, 0.0, 0.5], [0.5, 0.5, 1.0]);
    let bathtub = box_object(1, "bathtub", [4.0, 0.0, 0.5], [1.5, 0.8, 0.6]);
    let middle = box_object(2, "towel", [2.0, 0.3, 0.5], [0.3, 0.1, 0.5]);
    let aside = box_object(3, "towel", [2.0, 3.0, 0.5], [0.3, 0.1, 0.5]);
    let beyond = box_object(4, "towel", [6.0, 0.0, 0.5], [0.3, 0.1, 0.5]);
    let anchors = Anchors {
        groups: vec![vec![&chair], vec![&bathtub]],
        front: None,
    };
    let ranked = rank(Relation::Between, &[&aside, &beyond, &middle], &anchors);
    assert_eq!(ids(&ranked), vec![2, 4, 3]);
    assert!((ranked[0].score - 0.3).abs() < 1e-6);
    assert!(
        (point_segment_distance([6.0, 0.0, 0.5], [0.0, 0.0, 0.5], [4.0, 0.0, 0.5]) - 2.0).abs()
            < 1e-6
    );
}

#[test]
fn above_and_below() {
    let bed = box_object(0, "bed", [0.0, 0.0, 0.3], [2.0, 1.5, 0.6]);
    let picture_over = box_object(1, "picture", [0.2, 0.0, 1.6], [0.8, 0.05, 0.6]);
    let picture_aside = box_object(2, "picture", [3.0, 0.0, 1.6], [0.8, 0.05, 0.6]);
    let rug = box_object(3, "picture", [0.0, 0.0, 0.01], [1.0, 1.0, 0.02]);
    let anchors = Anchors {
        groups: vec![vec![&bed]],
        front: None,
    };
    assert_eq!(
        ids(&rank(
            Relation::Above,
            &[&picture_aside, &picture_over, &rug],
            &anchors
        ))[0],
        1
    );
    assert_eq!(
        ids(&rank(
            Relation::Below,
            &[&picture_aside, &picture_over, &rug],
            &anchors
        ))[0],
        3
    );
}

#[test]
fn supported_by_and_supporting() {
    let desk = box_object(0, "desk", [0.0, 0.0, 0.375], [1.2, 0.6, 0.75]);
    let lamp_on = box_object(1, "lamp", [0.3, 0.0, 0.95], [0.2, 0.2, 0.4]);
    let lamp_floor = box_object(2, "lamp", [2.0, 0.0, 0.75], [0.3, 0.3, 1.5]);
    let anchors = Anchors {
        groups: vec![vec![&desk]],
        front: None,
    };
    assert_eq!(
        ids(&rank(
            Relation::SupportedBy,
            &[&lamp_floor, &lamp_on],
            &anchors
        ))[0],
        1
    );
    // "the desk with a lamp on top": two desks, the lamp is on the second.
    let desk_bare = box_object(3, "desk", [5.0, 0.0, 0.375], [1.2, 0.6, 0.75]);
    let anchors = Anchors {
        groups: vec![vec![&lamp_on]],
        front: None,
    };
    assert_eq!(
        ids(&rank(Relation::Supporting, &[&desk_bare, &desk], &anchors))[0],
        0
    );
}

#[test]
fn left_right_front_back_in_the_anchor_frame() {
    // A bed whose front faces +y. An observer facing the bed's front looks along -y, so
    // their right is -x and their left is +x.
    let bed = box_object(0, "bed", [0.0, 0.0, 0.3], [1.5, 2.0, 0.6]);
    let at_minus_x = box_object(1, "chair", [-2.0, 0.0, 0.5], [0.5, 0.5, 1.0]);
    let at_plus_x = box_object(2, "chair", [2.0, 0.0, 0.5], [0.5, 0.5, 1.0]);
    let at_plus_y = box_object(3, "chair", [0.0, 2.5, 0.5], [0.5, 0.5, 1.0]);
    let at_minus_y = box_object(4, "chair", [0.0, -2.5, 0.5], [0.5, 0.5, 1.0]);
    let all = [&at_minus_x, &at_plus_x, &at_plus_y, &at_minus_y];
    let anchors = Anchors {
        groups: vec![vec![&bed]],
        front: Some([0.0, 1.0]),
    };
    assert_eq!(ids(&rank(Relation::Right, &all, &anchors))[0], 1);
    assert_eq!(ids(&rank(Relation::Left, &all, &anchors))[0], 2);
    assert_eq!(ids(&rank(Relation::Front, &all, &anchors))[0], 3);
    assert_eq!(ids(&rank(Relation::Back, &all, &anchors))[0], 4);
}

#[test]
fn box_geometry() {
    let a = box_object(0, "a", [0.0, 0.0, 0.0], [2.0, 2.0, 2.0]);
    let b = box_object(1, "b", [4.0, 0.0, 0.0], [2.0, 2.0, 2.0]);
    let c = box_object(2, "c", [1.5, 1.5, 0.0], [1.0, 1.0, 1.0]);
    assert_eq!(box_distance(&a, &b), 2.0);
    assert_eq!(box_distance(&a, &c), 0.0);
    assert_eq!(centroid_distance(&a, &b), 4.0);
    // c's footprint [1, 2] x [1, 2] overlaps a's [-1, 1] x [-1, 1] nowhere but the corner.
    assert_eq!(footprint_overlap(&a, &c), 0.0);
    let d = box_object(3, "d", [0.5, 0.5, 3.0], [1.0, 1.0, 1.0]);
    assert_eq!(footprint_overlap(&a, &d), 1.0);
}

#[test]
fn a_side_prefers_the_candidate_with_most_of_its_points_in_the_region() {
    // An armchair (1 x 1 m at the origin) whose front faces -y: the observer faces it looking
    // along +y, so their right is +x. The region on its right runs from its face x = 0.5 along
    // +x, between y = -0.5 and 0.5 widening by tan 10 deg = 0.176 per metre over
    // min(2 x 1, 1) = 1 m (half-width 0.676 from x = 1.5), to x = 5.5.
    let armchair = box_object(0, "armchair", [0.0, 0.0, 0.5], [1.0, 1.0, 1.0]);
    // Straight out to the right, 5 m away: of its 10 x 10 grid, the rows at y = -0.05 .. 0.65
    // (8 of 10) are in the region.
    let beside = box_object(1, "bookshelf", [5.0, 0.4, 0.5], [0.5, 1.0, 1.0]);
    // Nearer (4.3 m), a little to the right but mostly ahead: no point in the region.
    let ahead = box_object(2, "bookshelf", [1.0, -4.2, 0.5], [1.0, 0.5, 1.0]);
    // On the left: last.
    let left = box_object(3, "bookshelf", [-1.0, 0.0, 0.5], [0.5, 0.5, 1.0]);
    let all = [&ahead, &left, &beside];
    let anchors = Anchors {
        groups: vec![vec![&armchair]],
        front: Some([0.0, -1.0]),
    };
    let ranked = rank(Relation::Right, &all, &anchors);
    assert_eq!(ids(&ranked), [1, 2, 3]);
    // 1 - share + distance / 1000: 0.2 + sqrt(25.16) / 1000.
    let expected = 0.2 + 25.16f32.sqrt() / 1000.0;
    assert!(
        (ranked[0].score - expected).abs() < 1e-5,
        "{}",
        ranked[0].score
    );
    // Outside it but on the right: 100 + 10 (1 - cos) + distance / 1000, where the direction's
    // cosine to +x is 1 / sqrt(1 + 4.2^2).
    let distance = (1.0f32 + 4.2 * 4.2).sqrt();
    let expected = 100.0 + 10.0 * (1.0 - 1.0 / distance) + 0.001 * distance;
    assert!(
        (ranked[1].score - expected).abs() < 1e-4,
        "{}",
        ranked[1].score
    );
    // On the other side: 200 + distance.
    assert!((ranked[2].score - 201.0).abs() < 1e-5);
}

#[test]
fn the_share_not_the_centroid_decides() {
    // A desk 1.6 m wide, 0.6 m deep at the origin, front +y: the region in front of it runs
    // from y = 0.3, 1.6 m wide (widening over min(1.2, 1) = 1 m). A long bench whose centroid
    // is off the region (x = 1.4) but which reaches into it, 2 m wide from x = 0.4 to 2.4,
    // has 3 of its 10 columns (x = 0.5, 0.7, 0.9; the edge, 1 m or more beyond the face, at
    // 0.8 + tan 10 = 0.976) in the region; a
    // small stool beside the desk's corner, centred at x = 0.75, has all 100 of its points
    // in. The stool is in front, by its share.
    let desk = box_object(0, "desk", [0.0, 0.0, 0.375], [1.6, 0.6, 0.75]);
    let bench = box_object(1, "bench", [1.4, 1.5, 0.25], [2.0, 0.4, 0.5]);
    let stool = box_object(2, "bench", [0.75, 2.5, 0.25], [0.3, 0.3, 0.5]);
    let anchors = Anchors {
        groups: vec![vec![&desk]],
        front: Some([0.0, 1.0]),
    };
    let ranked = rank(Relation::Front, &[&bench, &stool], &anchors);
    assert_eq!(ids(&ranked), [2, 1]);
    let distance = 0.75f32.hypot(2.5);
    assert!((ranked[0].score - 0.001 * distance).abs() < 1e-5);
    let distance = 1.4f32.hypot(1.5);
    assert!((ranked[1].score - (0.7 + 0.001 * distance)).abs() < 1e-5);
}

#[test]
fn a_nearer_target_straddling_the_edge_loses_to_one_wholly_inside() {
    // The same desk, front +y. Both centroids lie inside the region in front of it: a lamp
    // 0.4 m wide centred at (0.8, 1.0), where the region's edge is at x = 0.8 + tan 10 * 0.7 =
    // 0.92, so about 8 of its 10 columns are in; and one at (0, 3) wholly inside. Nearest by
    // centroid would pick the first; by share, the second.
    let desk = box_object(0, "desk", [0.0, 0.0, 0.375], [1.6, 0.6, 0.75]);
    let straddling = box_object(1, "lamp", [0.8, 1.0, 0.5], [0.4, 0.2, 1.0]);
    let inside = box_object(2, "lamp", [0.0, 3.0, 0.5], [0.3, 0.3, 1.0]);
    let anchors = Anchors {
        groups: vec![vec![&desk]],
        front: Some([0.0, 1.0]),
    };
    let ranked = rank(Relation::Front, &[&straddling, &inside], &anchors);
    assert_eq!(ids(&ranked), [2, 1]);
    // 1 - share (plus a thousandth per metre): the straddling lamp has between half and 19/20
    // of its points in.
    assert!(
        ranked[1].score > 0.05 && ranked[1].score < 0.5,
        "{}",
        ranked[1].score
    );
}

#[test]
fn of_two_candidates_off_the_region_the_one_straight_out_wins() {
    // Front +x: the observer's left is -y. Neither candidate is in the region beside the
    // 0.4 m box; the one due -y beats a nearer one that is mostly ahead (+x).
    let bookshelf = box_object(0, "bookshelf", [0.0, 0.0, 1.0], [0.4, 0.4, 2.0]);
    let mostly_ahead = box_object(1, "trash can", [1.2, -0.1, 0.2], [0.3, 0.3, 0.4]);
    let due_left = box_object(2, "trash can", [0.9, -3.0, 0.2], [0.3, 0.3, 0.4]);
    let anchors = Anchors {
        groups: vec![vec![&bookshelf]],
        front: Some([1.0, 0.0]),
    };
    let ranked = rank(Relation::Left, &[&mostly_ahead, &due_left], &anchors);
    assert_eq!(ids(&ranked), [2, 1]);
}
