//! Where an object's front is, without a VLM: the geometric default.
//!
//! Furniture stands with its back to a wall, so the front is taken as the direction along the
//! room's axes (the walls' direction, `walls::wall_yaw`, and its multiples of 90 degrees)
//! opposite the nearest wall behind the object. In a turned room that search runs in the
//! room's frame, each box replaced by the footprint square to the room that it holds
//! (`footprint_in_room`: a turned wall's fat box gives the thin wall back), and the answer
//! is turned back. Walls are the
//! objects labelled `wall` when the map has any; otherwise every other object that is not
//! the floor or the ceiling counts as an obstacle. When nothing stands beside the object, its
//! front faces the centre of the scene.

use super::map_view::{label_has_word, Scene, SceneObject};

const DIRECTIONS: [[f32; 2]; 4] = [[1.0, 0.0], [-1.0, 0.0], [0.0, 1.0], [0.0, -1.0]];

fn is_structure(object: &SceneObject, name: &str) -> bool {
    label_has_word(object.label.as_deref(), name)
}

/// An obstacle counts as behind the anchor only where it covers at least this fraction of the
/// anchor's width: a wall that merely touches one corner of the box (the wall beside it) is
/// not the one it stands against.
const MIN_COVER_ACROSS: f32 = 0.5;

/// Gap from `anchor`'s box to `obstacle`'s box along `direction`, when the obstacle lies that
/// way and the two overlap across it; `None` otherwise.
///
/// A wall (`is_wall`) is a slab: it can stand behind the anchor only across its thickness (its
/// thinner horizontal axis), and not at all along an axis on which its box swallows the
/// anchor, centre included (a box of several merged walls, or a thick wall box around the
/// anchor, says nothing about which side it is on).
fn gap_towards(
    anchor: &SceneObject,
    obstacle: &SceneObject,
    direction: [f32; 2],
    is_wall: bool,
) -> Option<f32> {
    let (along, across) = if direction[0] != 0.0 { (0, 1) } else { (1, 0) };
    if is_wall {
        let extent = obstacle.extent();
        let spans_anchor = obstacle.min[along] <= anchor.min[along]
            && obstacle.max[along] >= anchor.max[along]
            && (anchor.min[along]..=anchor.max[along]).contains(&obstacle.centroid[along]);
        if extent[along] > extent[across] || spans_anchor {
            return None;
        }
    }
    let overlap_across =
        anchor.max[across].min(obstacle.max[across]) - anchor.min[across].max(obstacle.min[across]);
    let width = anchor.max[across] - anchor.min[across];
    let overlap_up = anchor.max[2].min(obstacle.max[2]) - anchor.min[2].max(obstacle.min[2]);
    if overlap_across <= 0.0 || overlap_across < MIN_COVER_ACROSS * width || overlap_up <= 0.0 {
        return None;
    }
    let sign = if direction[along] > 0.0 { 1.0 } else { -1.0 };
    if sign * (obstacle.centroid[along] - anchor.centroid[along]) <= 0.0 {
        return None;
    }
    let gap = if sign > 0.0 {
        obstacle.min[along] - anchor.max[along]
    } else {
        anchor.min[along] - obstacle.max[along]
    };
    Some(gap)
}

fn contains_footprint(outer: &SceneObject, inner: &SceneObject) -> bool {
    (0..2).all(|axis| {
        outer.min[axis] <= inner.centroid[axis] && inner.centroid[axis] <= outer.max[axis]
    })
}

/// Unit horizontal vector out of `anchor`'s front, in a room whose walls run at
/// `room_yaw_deg` (degrees counter-clockwise from +x; 0 for an axis-aligned room).
pub fn geometric_front(anchor: &SceneObject, scene: &Scene, room_yaw_deg: f32) -> [f32; 2] {
    if room_yaw_deg == 0.0 {
        return front_in_room_frame(anchor, scene);
    }
    let turn = -room_yaw_deg;
    let room_scene = Scene {
        objects: scene.objects.iter().map(|o| turned(o, turn)).collect(),
    };
    let front = front_in_room_frame(&turned(anchor, turn), &room_scene);
    rotate(front, room_yaw_deg)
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

/// The object seen in a frame turned about the origin by `degrees`: its box centre turned,
/// and the box of the footprint that stands square to that frame (`footprint_in_room`).
fn turned(object: &SceneObject, degrees: f32) -> SceneObject {
    let extent = object.extent();
    let [w, h] = footprint_in_room([extent[0], extent[1]], degrees);
    let centre = rotate(
        [
            (object.min[0] + object.max[0]) / 2.0,
            (object.min[1] + object.max[1]) / 2.0,
        ],
        degrees,
    );
    let mut out = object.clone();
    for (axis, size) in [w, h].into_iter().enumerate() {
        out.min[axis] = centre[axis] - size / 2.0;
        out.max[axis] = centre[axis] + size / 2.0;
    }
    let centroid = rotate([object.centroid[0], object.centroid[1]], degrees);
    out.centroid = [centroid[0], centroid[1], object.centroid[2]];
    out.voxels = Vec::new();
    out
}

fn front_in_room_frame(anchor: &SceneObject, scene: &Scene) -> [f32; 2] {
    let walls: Vec<&SceneObject> = scene
        .objects
        .iter()
        .filter(|o| o.id != anchor.id && is_structure(o, "wall"))
        .collect();
    let slabs = !walls.is_empty();
    let obstacles: Vec<&SceneObject> = if walls.is_empty() {
        scene
            .objects
            .iter()
            .filter(|o| {
                o.id != anchor.id
                    && !is_structure(o, "floor")
                    && !is_structure(o, "ceiling")
                    && !contains_footprint(o, anchor)
            })
            .collect()
    } else {
        walls
    };
    let nearest_behind = DIRECTIONS
        .iter()
        .filter_map(|&direction| {
            obstacles
                .iter()
                .filter_map(|o| gap_towards(anchor, o, direction, slabs))
                .min_by(f32::total_cmp)
                .map(|gap| (gap, direction))
        })
        .min_by(|a, b| a.0.total_cmp(&b.0));
    if let Some((_, back)) = nearest_behind {
        return [-back[0], -back[1]];
    }
    towards_centre(anchor, scene)
}

fn towards_centre(anchor: &SceneObject, scene: &Scene) -> [f32; 2] {
    let count = scene.objects.len().max(1) as f32;
    let centre = scene.objects.iter().fold([0.0f32; 2], |sum, o| {
        [
            sum[0] + o.centroid[0] / count,
            sum[1] + o.centroid[1] / count,
        ]
    });
    let offset = [
        centre[0] - anchor.centroid[0],
        centre[1] - anchor.centroid[1],
    ];
    snap(offset)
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
    fn without_walls_the_nearest_object_is_behind() {
        let scene = Scene {
            objects: vec![
                box_object(0, "toilet", [0.0, 0.0, 0.4], [0.4, 0.7, 0.8]),
                box_object(1, "cabinet", [0.6, 0.0, 1.0], [0.3, 2.0, 2.0]),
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
    fn a_wall_box_that_spans_the_anchor_says_nothing() {
        // A toilet (0.5 x 0.55) against a wall at y = 3.9 behind it; a thick wall box (1.1 x
        // 2.5, x from 3.0 to 4.1) swallows the toilet across x, its centre 0.04 m to the -x:
        // read as a box, it would be behind at -x with a gap of -0.77. It spans the toilet's
        // whole x range, so it is ignored, and the toilet faces away from the y = 3.9 wall.
        let scene = Scene {
            objects: vec![
                box_object(0, "toilet", [3.59, 3.49, 0.4], [0.5, 0.55, 0.75]),
                box_object(1, "wall", [3.55, 2.61, 1.2], [1.1, 2.5, 2.2]),
                box_object(2, "wall", [3.6, 3.95, 1.2], [1.2, 0.2, 2.4]),
            ],
        };
        assert_eq!(geometric_front(&scene.objects[0], &scene, 0.0), [0.0, -1.0]);
    }

    #[test]
    fn an_obstacle_touching_one_corner_is_not_behind() {
        // Without walls: a cabinet that overlaps the chair's width by 0.1 of 0.5 m at -y is
        // beside it, not behind it; the bookshelf at +x covering its whole depth is behind.
        let scene = Scene {
            objects: vec![
                box_object(0, "chair", [0.0, 0.0, 0.45], [0.5, 0.5, 0.9]),
                box_object(1, "cabinet", [0.4, -0.5, 0.5], [0.3, 0.4, 1.0]),
                box_object(2, "bookshelf", [0.6, 0.0, 1.0], [0.3, 1.0, 2.0]),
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
        // The corner scene of `a_wall_is_behind_only_across_its_thickness` and the toilet
        // of `a_wall_box_that_spans_the_anchor_says_nothing` (scene0046's boxes, which read
        // turned by about 25 degrees), each in a room turned by 25 degrees. Turned back as
        // the boxes of their turned boxes, the walls would be blocks (the corner's 5 m wall
        // 2.11 cos 25 + 4.53 sin 25 = 3.8 m thick) that the slab reading cannot take; as
        // footprints square to the room they are slabs again, and the fronts are the
        // axis-aligned ones turned by 25 degrees.
        let corner = [
            (0, "bed", [1.0, 4.0, 0.5], [2.0, 1.5, 1.0]),
            (1, "wall", [0.0, 2.5, 1.2], [0.0, 5.0, 2.4]),
            (2, "wall", [3.5, 5.0, 1.2], [7.0, 0.0, 2.4]),
            (3, "wall", [3.5, 0.0, 1.2], [7.0, 0.0, 2.4]),
        ];
        let toilet = [
            (0, "toilet", [3.59, 3.49, 0.4], [0.5, 0.55, 0.75]),
            (1, "wall", [3.55, 2.61, 1.2], [1.1, 2.5, 2.2]),
            (2, "wall", [3.6, 3.95, 1.2], [1.2, 0.2, 2.4]),
        ];
        for (parts, axis_front) in [(&corner[..], [1.0, 0.0]), (&toilet[..], [0.0, -1.0])] {
            let aligned = in_turned_room(parts, 0.0);
            assert_eq!(
                geometric_front(&aligned.objects[0], &aligned, 0.0),
                axis_front
            );
            for yaw in [25.0f32, -25.0] {
                let scene = in_turned_room(parts, yaw);
                let front = geometric_front(&scene.objects[0], &scene, yaw);
                let expected = rotate(axis_front, yaw);
                assert!(
                    (front[0] - expected[0]).abs() < 1e-4 && (front[1] - expected[1]).abs() < 1e-4,
                    "{front:?} at {yaw}, expected {expected:?}"
                );
            }
        }
    }
}
