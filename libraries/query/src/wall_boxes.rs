//! The direction the room's walls run in, from axis-aligned boxes alone (a map without
//! points, such as an oracle map of Sr3D+ boxes).
//!
//! The axis-aligned box of a thin wall turned by θ has extents in the ratio tan θ, so each
//! wall box gives the angle's size modulo 90 degrees, but not its sign: +θ and −θ give the
//! same box, whose wall runs along one diagonal or the other. The sign comes from the layout:
//! for each sign, every wall box gives the diagonal that runs the way that sign says (at θ or
//! θ + 90 degrees); the right sign puts those segments on the room's outline, so their ends
//! turned by −θ have the smallest bounding rectangle, while the wrong one scatters mirrored
//! walls into a pinwheel about twice as wide. Without diagonal walls, when the wall boxes do
//! not agree on a turn (a short or thick piece of wall, a wardrobe, a box that takes in a
//! corner: each reads some angle of its own, and walls that read axis-aligned count
//! against a turn), or when neither sign clearly beats the axis-aligned reading (the
//! bounding rectangle of the wall boxes), the room reads as axis-aligned (0).

use super::map_view::label_has_word;
use core3d_api::ObjectMap;

/// A wall whose box reads turned by less than this (degrees) is taken as axis-aligned: a
/// short thick wall's box is that far from a line.
const MIN_DIAGONAL_DEG: f32 = 8.0;
/// Without labelled walls, a box at least this tall (metres) counts as a wall.
const WALL_MIN_HEIGHT_M: f32 = 1.5;
/// A wall box shorter than this horizontally (its diagonal, metres) carries no direction,
/// labelled or not: its extents are mostly the wall's thickness (a 0.2 x 0.26 m piece of
/// wall reads 37 degrees).
const WALL_MIN_LENGTH_M: f32 = 1.0;
/// Wall boxes whose turns lie within this many degrees of the median turn agree with it.
const AGREEMENT_DEG: f32 = 6.0;
/// The agreeing wall boxes must hold at least this fraction of the wall length: walls that
/// read axis-aligned, or turned some other way, count against a turn.
const MIN_AGREEING_LENGTH: f32 = 0.5;
/// A turned reading must shrink the walls' bounding rectangle to this fraction of the
/// axis-aligned one (the wall boxes' corners) to be chosen.
const AREA_MARGIN: f32 = 0.9;
/// Fewer agreeing wall boxes than this say nothing about the layout.
const MIN_WALLS: usize = 2;

/// Size of the turn, in [0, 45] degrees, that a thin wall's axis-aligned box reads as.
pub fn turn_of_wall_box(extent: [f32; 2]) -> Option<f32> {
    let (short, long) = (extent[0].min(extent[1]), extent[0].max(extent[1]));
    (long > 1e-3).then(|| short.atan2(long).to_degrees())
}

/// Each wall box's turn (`turn_of_wall_box`) and horizontal length.
fn turns_and_lengths(walls: &[([f32; 2], [f32; 2])]) -> Vec<(f32, f32)> {
    walls
        .iter()
        .filter_map(|(lo, hi)| {
            let extent = [hi[0] - lo[0], hi[1] - lo[1]];
            turn_of_wall_box(extent).map(|turn| (turn, extent[0].hypot(extent[1])))
        })
        .collect()
}

/// Length-weighted median of the wall boxes' turns: a few odd pieces do not move it.
fn median_turn(turns: &[(f32, f32)]) -> Option<f32> {
    let mut turns = turns.to_vec();
    turns.sort_by(|a, b| a.0.total_cmp(&b.0));
    let half = turns.iter().map(|t| t.1).sum::<f32>() / 2.0;
    let mut seen = 0.0;
    turns
        .iter()
        .find(|(_, weight)| {
            seen += weight;
            seen >= half
        })
        .map(|t| t.0)
}

/// Area of the axis-aligned bounding rectangle of `points` turned by `-yaw_deg`.
pub fn bounding_area(points: &[[f32; 2]], yaw_deg: f32) -> f32 {
    let (sin, cos) = yaw_deg.to_radians().sin_cos();
    let mut lo = [f32::INFINITY; 2];
    let mut hi = [f32::NEG_INFINITY; 2];
    for &[x, y] in points {
        let turned = [x * cos + y * sin, -x * sin + y * cos];
        for axis in 0..2 {
            lo[axis] = lo[axis].min(turned[axis]);
            hi[axis] = hi[axis].max(turned[axis]);
        }
    }
    (hi[0] - lo[0]) * (hi[1] - lo[1])
}

/// The wall boxes of `map` that are long enough to carry a direction: those labelled `wall`
/// when it has any, else its tall boxes.
fn wall_boxes(map: &ObjectMap) -> Vec<([f32; 2], [f32; 2])> {
    let labelled = map
        .objects
        .iter()
        .any(|o| label_has_word(o.label.as_deref(), "wall"));
    map.objects
        .iter()
        .filter(|o| {
            let extent = [0, 1, 2].map(|a| o.bbox_max[a] - o.bbox_min[a]);
            let is_wall = if labelled {
                label_has_word(o.label.as_deref(), "wall")
            } else {
                extent[2] >= WALL_MIN_HEIGHT_M
            };
            is_wall && extent[0].hypot(extent[1]) >= WALL_MIN_LENGTH_M
        })
        .map(|o| {
            (
                [o.bbox_min[0], o.bbox_min[1]],
                [o.bbox_max[0], o.bbox_max[1]],
            )
        })
        .filter(|(lo, hi)| (0..2).all(|a| lo[a].is_finite() && hi[a].is_finite() && hi[a] >= lo[a]))
        .collect()
}

/// The ends of each wall box's diagonal that runs the way a room turned by `yaw_deg`
/// (|yaw| < 45) says: a box longer in x holds a wall at `yaw`, rising when `yaw > 0`; a box
/// longer in y holds one at `yaw + 90`, falling when `yaw > 0`.
fn wall_segment_ends(walls: &[([f32; 2], [f32; 2])], yaw_deg: f32) -> Vec<[f32; 2]> {
    walls
        .iter()
        .flat_map(|&(lo, hi)| {
            let rising = (hi[0] - lo[0] >= hi[1] - lo[1]) == (yaw_deg > 0.0);
            if rising {
                [lo, hi]
            } else {
                [[lo[0], hi[1]], [hi[0], lo[1]]]
            }
        })
        .collect()
}

/// What the wall boxes of a map say, step by step (for `wall_yaw_of_boxes` and for
/// reports).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct WallReading {
    /// Wall boxes long enough to carry a direction.
    pub walls: usize,
    /// Length-weighted median of their turns, degrees in [0, 45].
    pub turn: Option<f32>,
    /// Fraction of their length whose turn lies within `AGREEMENT_DEG` of `turn`, and how
    /// many boxes that is.
    pub agreeing_length: f32,
    pub agreeing: usize,
    /// Whether the turn is large enough and enough walls agree on it to leave the
    /// axis-aligned reading (before the sign's area test).
    pub diagonal: bool,
    /// Bounding area of the wall boxes' corners (the axis-aligned reading), and of the wall
    /// diagonals read with `+turn` and with `-turn`.
    pub axis_aligned_area: f32,
    pub turned_areas: [f32; 2],
    /// The wall yaw: 0, or the turn with the sign whose area wins.
    pub yaw: f32,
}

/// Reads the wall direction of a map from its boxes and labels (`WallReading::yaw`, in
/// [-45, 45) degrees; 0 for an axis-aligned room or one the boxes cannot tell).
///
/// Leaving the axis-aligned reading takes all of: a median turn of at least
/// `MIN_DIAGONAL_DEG`; at least `MIN_WALLS` wall boxes, holding at least
/// `MIN_AGREEING_LENGTH` of the wall length, within `AGREEMENT_DEG` of it; and a sign whose
/// wall diagonals have a bounding rectangle at most `AREA_MARGIN` of the axis-aligned one.
pub fn read_wall_boxes(map: &ObjectMap) -> WallReading {
    let walls = wall_boxes(map);
    let turns = turns_and_lengths(&walls);
    let mut reading = WallReading {
        walls: walls.len(),
        turn: median_turn(&turns),
        ..WallReading::default()
    };
    let Some(turn) = reading.turn else {
        return reading;
    };
    let total: f32 = turns.iter().map(|t| t.1).sum();
    let agreeing: Vec<&(f32, f32)> = turns
        .iter()
        .filter(|t| (t.0 - turn).abs() <= AGREEMENT_DEG)
        .collect();
    reading.agreeing = agreeing.len();
    reading.agreeing_length = agreeing.iter().map(|t| t.1).sum::<f32>() / total.max(1e-6);
    let corners: Vec<[f32; 2]> = walls
        .iter()
        .flat_map(|&(lo, hi)| [lo, hi, [lo[0], hi[1]], [hi[0], lo[1]]])
        .collect();
    reading.axis_aligned_area = bounding_area(&corners, 0.0);
    reading.turned_areas =
        [turn, -turn].map(|yaw| bounding_area(&wall_segment_ends(&walls, yaw), yaw));
    reading.diagonal = turn >= MIN_DIAGONAL_DEG
        && reading.agreeing >= MIN_WALLS
        && reading.agreeing_length >= MIN_AGREEING_LENGTH;
    let [plus, minus] = reading.turned_areas;
    let (yaw, area) = if plus <= minus {
        (turn, plus)
    } else {
        (-turn, minus)
    };
    if reading.diagonal && area < AREA_MARGIN * reading.axis_aligned_area {
        // 45 itself is -45 in [-45, 45).
        reading.yaw = if yaw >= 45.0 { yaw - 90.0 } else { yaw };
    }
    reading
}

/// The wall yaw in degrees, in [-45, 45), of a map read from its boxes and labels; 0 for an
/// axis-aligned room or one the boxes cannot tell (`read_wall_boxes`).
pub fn wall_yaw_of_boxes(map: &ObjectMap) -> f32 {
    read_wall_boxes(map).yaw
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;
    use crate::orientation::rotate;

    fn object(id: u32, label: &str, min: [f32; 3], max: [f32; 3]) -> core3d_api::MapObject {
        core3d_api::MapObject {
            id,
            points: core3d_api::F32Array(Vec::new()),
            colors: Vec::new(),
            voxels: core3d_api::I32Array(Vec::new()),
            embedding: None,
            label: Some(label.to_string()),
            score: None,
            bbox_min: min,
            bbox_max: max,
            centroid: [0.0; 3],
            views: Vec::new(),
            top_labels: Vec::new(),
        }
    }

    /// The axis-aligned box of a `size` footprint centred at `centre` (room frame) in a room
    /// turned by `yaw_deg` about the origin, from `z0` to `z1`.
    fn turned_box(
        id: u32,
        label: &str,
        centre: [f32; 2],
        size: [f32; 2],
        (z0, z1): (f32, f32),
        yaw_deg: f32,
    ) -> core3d_api::MapObject {
        let corners = [[-1.0, -1.0], [1.0, -1.0], [-1.0, 1.0], [1.0, 1.0]].map(|[sx, sy]| {
            rotate(
                [
                    centre[0] + sx * size[0] / 2.0,
                    centre[1] + sy * size[1] / 2.0,
                ],
                yaw_deg,
            )
        });
        let lo = |a: usize| corners.iter().map(|c| c[a]).fold(f32::INFINITY, f32::min);
        let hi = |a: usize| {
            corners
                .iter()
                .map(|c| c[a])
                .fold(f32::NEG_INFINITY, f32::max)
        };
        object(id, label, [lo(0), lo(1), z0], [hi(0), hi(1), z1])
    }

    /// A 5 m x 4 m room centred at the origin with 0.1 m walls, a floor, a bed and a
    /// cabinet against walls, a table and a chair in the room, turned by `yaw_deg`.
    pub(crate) fn box_room(yaw_deg: f32) -> ObjectMap {
        let walls = (0.0, 2.5);
        let parts = [
            ("wall", [0.0, 2.0], [5.0, 0.1], walls),
            ("wall", [0.0, -2.0], [5.0, 0.1], walls),
            ("wall", [2.5, 0.0], [0.1, 4.0], walls),
            ("wall", [-2.5, 0.0], [0.1, 4.0], walls),
            ("floor", [0.0, 0.0], [5.0, 4.0], (0.0, 0.1)),
            ("bed", [-1.5, 1.0], [1.8, 2.0], (0.0, 0.6)),
            ("cabinet", [2.1, -1.5], [0.6, 1.0], (0.0, 1.0)),
            ("table", [0.5, -0.5], [1.2, 0.8], (0.0, 0.8)),
            ("chair", [1.3, 1.6], [0.5, 0.5], (0.0, 0.9)),
            ("lamp", [-2.3, -1.8], [0.3, 0.3], (0.0, 1.5)),
        ];
        let mut map = ObjectMap::default();
        for (i, (label, centre, size, z)) in parts.into_iter().enumerate() {
            map.objects
                .push(turned_box(i as u32 + 1, label, centre, size, z, yaw_deg));
        }
        map
    }

    #[test]
    fn a_thin_wall_box_reads_its_turn() {
        // A 4 m wall of no thickness at 30 degrees: box 4 cos 30 x 4 sin 30 = 3.464 x 2.
        let turn = turn_of_wall_box([3.464, 2.0]).unwrap();
        assert!((turn - 30.0).abs() < 0.05, "{turn}");
        // At 60 degrees the box is 2 x 3.464: the same size of turn modulo 90.
        let turn = turn_of_wall_box([2.0, 3.464]).unwrap();
        assert!((turn - 30.0).abs() < 0.05, "{turn}");
        assert_eq!(turn_of_wall_box([0.0, 0.0]), None);
    }

    #[test]
    fn each_sign_takes_its_own_diagonal() {
        // A box longer in x: the wall rises with a positive turn and falls with a negative one;
        // a box longer in y holds the wall at turn + 90, so the other way round.
        let wide = [([0.0, 0.0], [2.0, 1.0])];
        assert_eq!(wall_segment_ends(&wide, 20.0), vec![[0.0, 0.0], [2.0, 1.0]]);
        assert_eq!(
            wall_segment_ends(&wide, -20.0),
            vec![[0.0, 1.0], [2.0, 0.0]]
        );
        let tall = [([0.0, 0.0], [1.0, 2.0])];
        assert_eq!(wall_segment_ends(&tall, 20.0), vec![[0.0, 2.0], [1.0, 0.0]]);
        assert_eq!(
            wall_segment_ends(&tall, -20.0),
            vec![[0.0, 0.0], [1.0, 2.0]]
        );
    }

    #[test]
    fn unlabelled_tall_long_boxes_stand_in_for_walls() {
        let mut map = box_room(30.0);
        for object in &mut map.objects {
            if object.label.as_deref() == Some("wall") {
                object.label = Some("panel".to_string());
            }
        }
        let yaw = wall_yaw_of_boxes(&map);
        assert!((yaw - 30.0).abs() <= 3.0, "{yaw}");
    }

    #[test]
    fn the_bounding_area_of_a_turned_square() {
        // The unit square's corners: area 1 at 0, 2 at 45 (a diamond of diagonal sqrt 2).
        let square = [[0.0, 0.0], [1.0, 0.0], [0.0, 1.0], [1.0, 1.0]];
        assert!((bounding_area(&square, 0.0) - 1.0).abs() < 1e-5);
        assert!((bounding_area(&square, 45.0) - 2.0).abs() < 1e-5);
    }

    #[test]
    fn a_turned_box_room_gives_its_angle_and_sign() {
        for turn in [30.0f32, -30.0] {
            let yaw = wall_yaw_of_boxes(&box_room(turn));
            assert!(
                (yaw - turn).abs() <= 3.0,
                "turned {turn}: {yaw}, expected {turn}"
            );
        }
    }

    #[test]
    fn an_axis_aligned_box_room_gives_zero() {
        assert_eq!(wall_yaw_of_boxes(&box_room(0.0)), 0.0);
    }

    #[test]
    fn a_room_without_walls_or_with_too_few_boxes_gives_zero() {
        let mut map = box_room(30.0);
        map.objects.retain(|o| o.label.as_deref() != Some("wall"));
        // No labels wall: the tall boxes stand in; the lamp (1.5 m, 0.4 m long) is too short.
        assert_eq!(wall_yaw_of_boxes(&map), 0.0);
        assert_eq!(wall_yaw_of_boxes(&ObjectMap::default()), 0.0);
        let mut one_wall = box_room(30.0);
        one_wall.objects.truncate(1);
        assert_eq!(wall_yaw_of_boxes(&one_wall), 0.0);
    }

    #[test]
    fn an_axis_aligned_room_with_tall_furniture_and_thick_wall_pieces_reads_zero() {
        // Tall boxes that are no walls (a wardrobe 0.9 x 0.94, a curtain 1.07 x 2.08, read
        // 44 and 27 degrees) and short thick pieces of wall (0.6 x 0.5, 0.25 x 0.6) in an
        // axis-aligned room: labelled, only the walls count and the pieces are too short to
        // carry a direction; unlabelled, the tall boxes stand in for walls but the long
        // walls' length outweighs them.
        let mut map = box_room(0.0);
        let extra = [
            ("wardrobe", [-2.0, 1.4], [0.9, 0.94], (0.0, 2.0)),
            ("curtain", [2.0, 0.5], [1.07, 2.08], (0.1, 2.4)),
            ("wall", [2.3, 1.7], [0.6, 0.5], (0.0, 2.4)),
            ("wall", [-2.4, -1.0], [0.25, 0.6], (0.0, 2.0)),
        ];
        for (i, (label, centre, size, z)) in extra.into_iter().enumerate() {
            map.objects
                .push(turned_box(20 + i as u32, label, centre, size, z, 0.0));
        }
        let reading = read_wall_boxes(&map);
        assert_eq!(reading.walls, 4, "{reading:?}");
        assert_eq!(reading.yaw, 0.0, "{reading:?}");
        for object in &mut map.objects {
            if object.label.as_deref() == Some("wall") {
                object.label = Some("panel".to_string());
            }
        }
        let reading = read_wall_boxes(&map);
        // The four walls, the wardrobe and the curtain (the short pieces are out).
        assert_eq!(reading.walls, 6, "{reading:?}");
        assert_eq!(reading.yaw, 0.0, "{reading:?}");
    }

    #[test]
    fn wall_boxes_that_disagree_keep_the_axis_aligned_reading() {
        // An axis-aligned room whose wall boxes are two thin 3 m walls and three thick
        // pieces (ScanNet wall segments that take in a corner) reading 36.9, 33.7 and 25.6
        // degrees: the length-weighted median is 25.6 (the pieces hold 7.07 of 13.07 m), but
        // only the 2.77 m piece lies within 6 degrees of it (21% of the length), so the
        // boxes agree on no turn (whatever the layout's areas say).
        let parts = [
            ("wall", [-1.5, 2.0], [3.0, 0.1]),
            ("wall", [1.5, -2.0], [3.0, 0.1]),
            ("wall", [2.0, 1.25], [2.0, 1.5]),
            ("wall", [-2.25, -1.5], [1.5, 1.0]),
            ("wall", [-2.4, 0.75], [1.2, 2.5]),
        ];
        let mut map = ObjectMap::default();
        for (i, (label, centre, size)) in parts.into_iter().enumerate() {
            map.objects
                .push(turned_box(i as u32, label, centre, size, (0.0, 2.5), 0.0));
        }
        let reading = read_wall_boxes(&map);
        let turn = reading.turn.unwrap();
        assert!((turn - 25.64).abs() < 0.05, "{reading:?}");
        assert_eq!(reading.agreeing, 1, "{reading:?}");
        assert!(
            (reading.agreeing_length - 2.773 / 13.079).abs() < 1e-3,
            "{reading:?}"
        );
        assert!(!reading.diagonal, "{reading:?}");
        assert_eq!(reading.yaw, 0.0, "{reading:?}");
    }

    #[test]
    fn a_turned_room_reads_agreeing_walls() {
        // The 30-degree room: all four walls agree, and the right sign's wall diagonals
        // have the smaller bounding rectangle.
        let reading = read_wall_boxes(&box_room(30.0));
        assert_eq!((reading.walls, reading.agreeing), (4, 4), "{reading:?}");
        assert!(reading.diagonal, "{reading:?}");
        assert!((reading.agreeing_length - 1.0).abs() < 1e-6);
        let [plus, minus] = reading.turned_areas;
        assert!(
            plus < 0.9 * reading.axis_aligned_area && plus < minus,
            "{reading:?}"
        );
    }
}
