//! Where an object's front is, without a VLM: the geometric default, a scored choice among
//! the faces of the object's own rectangle (`fronts`): the minimum-area rectangle of its
//! points, or for a map of boxes alone the footprint square to the room (the room's wall
//! direction, `walls::wall_yaw`, turned back out of each box by `footprint_in_room`).
//! Also the one convention for the sides seen from in front of an object.

use super::map_view::{Scene, SceneObject};

/// Unit horizontal vector out of `anchor`'s front, in a room whose walls run at
/// `room_yaw_deg` (degrees counter-clockwise from +x; 0 for an axis-aligned room).
pub fn geometric_front(anchor: &SceneObject, scene: &Scene, room_yaw_deg: f32) -> [f32; 2] {
    super::fronts::scored_front(anchor, scene, room_yaw_deg)
}

/// `v` turned counter-clockwise by `degrees`.
pub fn rotate(v: [f32; 2], degrees: f32) -> [f32; 2] {
    let (sin, cos) = degrees.to_radians().sin_cos();
    [v[0] * cos - v[1] * sin, v[0] * sin + v[1] * cos]
}

/// Extents `[w, h]`, along the axes of a frame turned by `yaw_deg`, of a footprint that
/// stands square to that frame, from the horizontal extents `[x, y]` of its axis-aligned
/// world box.
///
/// Such a footprint has a world box of `x = w c + h s`, `y = w s + h c` (`c = |cos yaw|`,
/// `s = |sin yaw|`, the yaw taken modulo 90 degrees into [-45, 45] and the sides swapped for
/// an odd quarter turn), so `w = (x c - y s) / (c² - s²)` and `h = (y c - x s) / (c² - s²)`.
/// The box of the turned box instead is fatter by about `2 s` times the other side: a thin
/// wall would come out as a thick block. A side a little below 0 (a thin wall whose box is a
/// few centimetres off) is 0; a box that no square footprint fits by more than a tenth of its
/// longer side (an object standing askew) keeps the box of its turned box instead, which
/// holds it whatever its own angle. No side is longer than
/// the box allows (`x / c`, `y / c`); at 45 degrees, where every square box fits many
/// footprints, it gets the square one. A yaw that is not a number leaves the extents as they
/// are.
pub fn footprint_in_room(extent: [f32; 2], yaw_deg: f32) -> [f32; 2] {
    /// How far below 0, as a fraction of the other side, a side may come out and still be
    /// read as a thin slab.
    const ASKEW_FRACTION: f32 = 0.1;
    if !yaw_deg.is_finite() {
        return extent;
    }
    let quarters = (yaw_deg / 90.0).round();
    let folded = yaw_deg - 90.0 * quarters;
    let (s, c) = folded.to_radians().sin_cos();
    let (s, c) = (s.abs(), c.abs());
    let [x, y] = extent.map(|e| e.max(0.0));
    let det = c * c - s * s;
    let square = [(x * c - y * s) / det, (y * c - x * s) / det];
    let [w, h] = if det < 1e-3 {
        [x.min(y) / (c + s); 2]
    } else if square[0].min(square[1]) < -ASKEW_FRACTION * square[0].max(square[1]) {
        [x * c + y * s, x * s + y * c]
    } else {
        [square[0].clamp(0.0, x / c), square[1].clamp(0.0, y / c)]
    };
    if quarters.rem_euclid(2.0) == 1.0 {
        [h, w]
    } else {
        [w, h]
    }
}

/// The axis direction closest to `v` (+x when `v` is zero).
pub fn snap(v: [f32; 2]) -> [f32; 2] {
    if v[0].abs() >= v[1].abs() {
        [if v[0] >= 0.0 { 1.0 } else { -1.0 }, 0.0]
    } else {
        [0.0, if v[1] >= 0.0 { 1.0 } else { -1.0 }]
    }
}

/// Yaw in degrees (counter-clockwise from +x) of a horizontal direction.
pub fn yaw_degrees(direction: [f32; 2]) -> f32 {
    direction[1].atan2(direction[0]).to_degrees()
}

/// The horizontal direction of a yaw in degrees.
pub fn direction_of_yaw(yaw_degrees: f32) -> [f32; 2] {
    let radians = yaw_degrees.to_radians();
    [radians.cos(), radians.sin()]
}

/// The one convention for view-dependent sides, used by the geometric resolver and by the
/// LLM prompt alike: the observer stands in front of the anchor, facing it (looking along
/// -front). Their right hand points to `front` turned 90 degrees counter-clockwise seen from
/// above (yaw + 90), their left to yaw - 90; "in front of" is along `front`, "behind" along
/// -front.
pub fn observer_right(front: [f32; 2]) -> [f32; 2] {
    [-front[1], front[0]]
}

/// Yaws (degrees) of the observer's left and right for an anchor whose front has yaw
/// `front_yaw`: the angles of `observer_right`'s convention.
pub fn observer_side_yaws(front_yaw: f32) -> (f32, f32) {
    (front_yaw - 90.0, front_yaw + 90.0)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::map_view::box_object;

    #[test]
    fn sides_agree_between_vectors_and_yaws() {
        // Front +x: the observer stands at +x looking towards -x; their right is +y.
        assert_eq!(observer_right([1.0, 0.0]), [-0.0, 1.0]);
        assert_eq!(observer_side_yaws(0.0), (-90.0, 90.0));
        for front_yaw in [0.0f32, 37.0, 90.0, 200.0, -135.0] {
            let right = observer_right(direction_of_yaw(front_yaw));
            let (_, right_yaw) = observer_side_yaws(front_yaw);
            let expected = direction_of_yaw(right_yaw);
            assert!(
                (right[0] - expected[0]).abs() < 1e-5 && (right[1] - expected[1]).abs() < 1e-5,
                "{front_yaw}"
            );
        }
    }

    #[test]
    fn the_front_faces_away_from_the_wall_behind() {
        // A bed against a wall at y = 3 (its headboard side), another wall far away at x = -5.
        let scene = Scene {
            objects: vec![
                box_object(0, "bed", [0.0, 2.0, 0.3], [1.6, 2.0, 0.6]),
                box_object(1, "wall", [0.0, 3.1, 1.2], [8.0, 0.2, 2.4]),
                box_object(2, "wall", [-5.0, 0.0, 1.2], [0.2, 8.0, 2.4]),
            ],
        };
        assert_eq!(geometric_front(&scene.objects[0], &scene, 0.0), [0.0, -1.0]);
    }

    #[test]
    fn without_walls_a_taller_object_touching_it_is_behind() {
        // A toilet 0.7 m long along x, a cabinet taller than it 0.05 m off its +x end.
        let scene = Scene {
            objects: vec![
                box_object(0, "toilet", [0.0, 0.0, 0.4], [0.7, 0.4, 0.8]),
                box_object(1, "cabinet", [0.55, 0.0, 1.0], [0.3, 2.0, 2.0]),
                box_object(2, "floor", [0.0, 0.0, 0.0], [10.0, 10.0, 0.1]),
            ],
        };
        assert_eq!(geometric_front(&scene.objects[0], &scene, 0.0), [-1.0, 0.0]);
    }

    #[test]
    fn alone_it_faces_the_scene_centre() {
        let scene = Scene {
            objects: vec![
                box_object(0, "chair", [0.0, 0.0, 0.5], [0.5, 0.5, 1.0]),
                box_object(1, "lamp", [0.0, 6.0, 5.0], [0.2, 0.2, 0.2]),
            ],
        };
        assert_eq!(geometric_front(&scene.objects[0], &scene, 0.0), [0.0, 1.0]);
        assert_eq!(yaw_degrees([0.0, 1.0]), 90.0);
        let d = direction_of_yaw(180.0);
        assert!((d[0] + 1.0).abs() < 1e-6 && d[1].abs() < 1e-6);
    }

    #[test]
    fn in_a_turned_room_the_front_follows_the_walls() {
        // The bed-against-the-wall scene of the test above, turned by 30 degrees about the
        // origin: its front (0, -1) turns to (sin 30, -cos 30) = (0.5, -0.866). Axis-aligned
        // boxes of turned walls are fat, so the search runs in the room's frame.
        let turn = |c: [f32; 3]| {
            let p = rotate([c[0], c[1]], 30.0);
            [p[0], p[1], c[2]]
        };
        let footprint = |e: [f32; 3]| {
            let (s, c) = 30f32.to_radians().sin_cos();
            [e[0] * c + e[1] * s, e[0] * s + e[1] * c, e[2]]
        };
        let scene = Scene {
            objects: vec![
                box_object(0, "bed", turn([0.0, 2.0, 0.3]), footprint([1.6, 2.0, 0.6])),
                box_object(1, "wall", turn([0.0, 3.1, 1.2]), footprint([8.0, 0.2, 2.4])),
                box_object(
                    2,
                    "wall",
                    turn([-5.0, 0.0, 1.2]),
                    footprint([0.2, 8.0, 2.4]),
                ),
            ],
        };
        let front = geometric_front(&scene.objects[0], &scene, 30.0);
        assert!(
            (front[0] - 0.5).abs() < 1e-4 && (front[1] + 0.866_025).abs() < 1e-4,
            "{front:?}"
        );
        assert_eq!(rotate([1.0, 0.0], 90.0).map(|v| v.round()), [0.0, 1.0]);
    }

    #[test]
    fn a_wall_is_behind_only_across_its_thickness() {
        // A bed in the corner of a reconstructed room whose walls are planes: one at x = 0
        // running along y (0..5), one at y = 5 running along x. The bed's head touches the x = 0
        // wall (gap 0) and its side is 0.25 m from the y = 5 wall. The x = 0 wall also
        // touches the bed's box at its -x edge across y, and its centroid (y = 2.5) lies at -y:
        // read as a box it would be "behind" the bed at -y with a gap of 3.2 - 5 = -1.8. As a
        // slab it can only be behind across x, so the bed's front is +x.
        let scene = Scene {
            objects: vec![
                box_object(0, "bed", [1.0, 4.0, 0.5], [2.0, 1.5, 1.0]),
                box_object(1, "wall", [0.0, 2.5, 1.2], [0.0, 5.0, 2.4]),
                box_object(2, "wall", [3.5, 5.0, 1.2], [7.0, 0.0, 2.4]),
                box_object(3, "wall", [3.5, 0.0, 1.2], [7.0, 0.0, 2.4]),
            ],
        };
        assert_eq!(geometric_front(&scene.objects[0], &scene, 0.0), [1.0, 0.0]);
    }

    #[test]
    fn an_obstacle_touching_one_corner_is_not_behind() {
        // Without walls: a cabinet that touches the chair only at its +x, -y corner is
        // beside it, not behind it; the bookshelf 0.1 m off at +x, covering its whole depth,
        // is behind.
        let scene = Scene {
            objects: vec![
                box_object(0, "chair", [0.0, 0.0, 0.45], [0.5, 0.5, 0.9]),
                box_object(1, "cabinet", [0.4, -0.5, 0.5], [0.3, 0.4, 1.0]),
                box_object(2, "bookshelf", [0.5, 0.0, 1.0], [0.3, 1.0, 2.0]),
            ],
        };
        assert_eq!(geometric_front(&scene.objects[0], &scene, 0.0), [-1.0, 0.0]);
    }

    #[test]
    fn a_footprint_square_to_a_turned_room_comes_back_from_its_box() {
        let close =
            |a: [f32; 2], b: [f32; 2]| (a[0] - b[0]).abs() < 1e-3 && (a[1] - b[1]).abs() < 1e-3;
        // A 2 x 1 footprint turned by 30 degrees: box 2 cos 30 + sin 30 = 2.232 by
        // 2 sin 30 + cos 30 = 1.866.
        let fp = footprint_in_room([2.232, 1.866], 30.0);
        assert!(close(fp, [2.0, 1.0]), "{fp:?}");
        // The sign of the turn does not matter; an odd quarter turn swaps the sides.
        assert!(close(footprint_in_room([2.232, 1.866], -30.0), [2.0, 1.0]));
        let fp = footprint_in_room([2.232, 1.866], 120.0);
        assert!(close(fp, [1.0, 2.0]), "{fp:?}");
        // A 4 m wall of no thickness at 30 degrees (box 3.464 x 2): a slab again, where
        // turning its box would give 3.464 cos 30 + 2 sin 30 = 4 by 3.464 sin 30 + 2 cos 30
        // = 3.46.
        let fp = footprint_in_room([3.464, 2.0], 30.0);
        assert!(close(fp, [4.0, 0.0]), "{fp:?}");
        // At no turn the box is the footprint.
        assert!(close(footprint_in_room([0.7, 0.3], 0.0), [0.7, 0.3]));
        // A 1 x 3 box fits no footprint square to a 30-degree room (it stands askew: one
        // side would be (cos 30 - 3 sin 30) / cos 60 = -1.27): it keeps the box of its turned
        // box, cos 30 + 3 sin 30 = 2.366 by sin 30 + 3 cos 30 = 3.098.
        let fp = footprint_in_room([1.0, 3.0], 30.0);
        assert!(close(fp, [2.366, 3.098]), "{fp:?}");
        // A 4 m wall whose box is 5 cm too short across (3.464 x 1.95): a side of -0.087,
        // within a tenth of the other, reads as a slab of 0.
        let fp = footprint_in_room([3.464, 1.95], 30.0);
        assert!(fp[1] == 0.0 && (fp[0] - 4.0).abs() < 0.01, "{fp:?}");
        // No yaw: the extents as they are.
        assert_eq!(footprint_in_room([1.0, 2.0], f32::NAN), [1.0, 2.0]);
        // At 45 degrees a square box gets the square footprint: 1 / (2 sin 45) = 0.707.
        let fp = footprint_in_room([1.0, 1.0], 45.0);
        assert!(close(fp, [std::f32::consts::FRAC_1_SQRT_2; 2]), "{fp:?}");
    }

    /// The box-only world scene of `parts` (id, label, centre, extent in the room's frame)
    /// in a room turned by `yaw`: each centre turned, each box the box of its turned
    /// footprint.
    fn in_turned_room(parts: &[(u32, &str, [f32; 3], [f32; 3])], yaw: f32) -> Scene {
        let (s, c) = yaw.to_radians().sin_cos();
        let (s, c) = (s.abs(), c.abs());
        Scene {
            objects: parts
                .iter()
                .map(|&(id, label, centre, e)| {
                    let p = rotate([centre[0], centre[1]], yaw);
                    let extent = [e[0] * c + e[1] * s, e[0] * s + e[1] * c, e[2]];
                    box_object(id, label, [p[0], p[1], centre[2]], extent)
                })
                .collect(),
        }
    }

    #[test]
    fn in_a_turned_room_walls_stay_slabs() {
        // The corner scene of `a_wall_is_behind_only_across_its_thickness` in a room turned
        // by 25 degrees. Turned back as the boxes of their turned boxes, the walls would be
        // blocks (the 5 m wall 2.11 cos 25 + 4.53 sin 25 = 3.8 m thick); as footprints
        // square to the room they are slabs again, and the front is the axis-aligned one
        // turned by 25 degrees.
        let corner = [
            (0, "bed", [1.0, 4.0, 0.5], [2.0, 1.5, 1.0]),
            (1, "wall", [0.0, 2.5, 1.2], [0.0, 5.0, 2.4]),
            (2, "wall", [3.5, 5.0, 1.2], [7.0, 0.0, 2.4]),
            (3, "wall", [3.5, 0.0, 1.2], [7.0, 0.0, 2.4]),
        ];
        let aligned = in_turned_room(&corner, 0.0);
        assert_eq!(
            geometric_front(&aligned.objects[0], &aligned, 0.0),
            [1.0, 0.0]
        );
        for yaw in [25.0f32, -25.0] {
            let scene = in_turned_room(&corner, yaw);
            let front = geometric_front(&scene.objects[0], &scene, yaw);
            let expected = rotate([1.0, 0.0], yaw);
            assert!(
                (front[0] - expected[0]).abs() < 1e-4 && (front[1] - expected[1]).abs() < 1e-4,
                "{front:?} at {yaw}, expected {expected:?}"
            );
        }
    }
}
