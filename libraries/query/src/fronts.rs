//! Which face of an object is its front, without a VLM: a scored choice among the four faces
//! of its own rectangle (`frames::object_frame`).
//!
//! Each face is scored with general cues, each in [0, 1]:
//! - contact behind: a wall, or something at least as tall as the object and at least
//!   `BACKING_MIN_HEIGHT_M` high, touching the opposite face across at least half its width
//!   (furniture stands with its back to it);
//!   the same touching the face itself counts against it; on an elongated object's ends it
//!   counts less by the elongation (`backing_weight`: a wall at a bookshelf's end is beside
//!   it);
//! - free space in front: the gap to the nearest thing beyond the face, up to `FREE_REACH_M`;
//! - shape: most furniture faces across its long side (a sofa, a desk, a cabinet, a screen),
//!   a few classes along it (a bed's foot, a toilet's bowl: `FRONT_ON_SHORT_SIDE`); the cue
//!   grows with the elongation up to `FULL_ELONGATION`;
//! - the tall part at the back (maps with points only): a chair's or sofa's back, a bed's
//!   headboard, a toilet's tank rise above the rest on the side opposite the front; full at
//!   `TALL_FULL_SHARE` of the height and weighed `TALL_WEIGHT`, the one cue that is the
//!   object's own;
//! - pillows: the face away from the pillows lying on the object (a bed's head, a sofa's
//!   back) is its front;
//! - facing: seats face the table, desk or screen nearest them, and desks and screens face
//!   the nearest seat, within `FACING_REACH_M`;
//! - towards the middle of the scene, weighed by `CENTRE_WEIGHT` only, to break ties.
//!
//! No cue is "away from the nearest wall at any distance": a wall counts only where it
//! touches.

use super::frames::{object_frame, voxel_points, Frame};
use super::map_view::{label_has_word, Scene, SceneObject};

/// A thing this close to a face (metres) touches it: the gap a fused map or an annotated
/// box leaves between furniture and the wall it stands against.
pub const CONTACT_GAP_M: f32 = 0.15;
/// Free space beyond a face counts up to this distance (metres): room to stand in front of
/// the object and use it.
pub const FREE_REACH_M: f32 = 1.0;
/// The shape cue is full once the long side is this many times the short one (a two-seat
/// sofa, a desk); a square object's shape says nothing.
pub const FULL_ELONGATION: f32 = 2.0;
/// Seats and what they face count as partners up to this far apart (box gap, metres): a
/// chair pulled out from a desk, a sofa across a coffee table.
pub const FACING_REACH_M: f32 = 1.5;
/// The tall-part cue is full once the back rises this share of the object's height above
/// its front: a chair's back over its seat, a headboard over the mattress. Below it the
/// cue grows in proportion, so a flat top's few centimetres of noise say little.
pub const TALL_FULL_SHARE: f32 = 0.2;
/// Weight of the tall-part cue: the one cue read off the object itself rather than its
/// surroundings, it outweighs any one of theirs (a seat's back is its back even with a
/// cabinet touching its front).
pub const TALL_WEIGHT: f32 = 2.0;
/// Weight of the pull towards the scene's middle: a tie-break, below every real cue.
pub const CENTRE_WEIGHT: f32 = 0.1;
/// Furniture backs onto walls and tall storage (a wardrobe, a bookshelf), not onto what is
/// lower than this (metres, about chest height): a bed, a sofa or a table beside an object
/// is something it stands next to, not against (a nightstand by the bed's head faces the
/// room, not away from the bed).
pub const BACKING_MIN_HEIGHT_M: f32 = 1.2;

/// Classes whose front is on a short side.
const FRONT_ON_SHORT_SIDE: [&str; 3] = ["bed", "toilet", "bathtub"];
/// Seats: they face a table, desk or screen.
const SEATS: [&str; 7] = [
    "chair", "armchair", "sofa", "couch", "bench", "seat", "stool",
];
/// What seats face.
const SEAT_FACES: [&str; 7] = [
    "table",
    "desk",
    "counter",
    "tv",
    "television",
    "monitor",
    "screen",
];
/// Things that face a seat.
const FACES_SEATS: [&str; 5] = ["desk", "tv", "television", "monitor", "screen"];

fn has_any(object: &SceneObject, words: &[&str]) -> bool {
    words
        .iter()
        .any(|w| label_has_word(object.label.as_deref(), w))
}

fn is_wall(object: &SceneObject) -> bool {
    label_has_word(object.label.as_deref(), "wall")
}

/// What lies around the object: every other object's rectangle that shares its height and
/// does not stand on or in it.
pub struct Surroundings<'a> {
    pub anchor: &'a SceneObject,
    pub frame: Frame,
    pub others: Vec<(&'a SceneObject, Frame)>,
    /// The pillows lying on the object (their centres inside its rectangle).
    pub pillows: Vec<[f32; 2]>,
    pub centre: [f32; 2],
}

impl<'a> Surroundings<'a> {
    pub fn new(anchor: &'a SceneObject, scene: &'a Scene, room_yaw_deg: f32) -> Self {
        let frame = object_frame(anchor, room_yaw_deg);
        let others = scene
            .objects
            .iter()
            .filter(|o| o.id != anchor.id && shares_height(anchor, o))
            .filter(|o| !has_any(o, &["floor", "ceiling"]))
            .map(|o| (o, object_frame(o, room_yaw_deg)))
            .filter(|(_, f)| !holds(&frame, f.centre) && !holds(f, frame.centre))
            .collect();
        let pillows = scene
            .objects
            .iter()
            .filter(|o| o.id != anchor.id && label_has_word(o.label.as_deref(), "pillow"))
            .map(|o| [o.centroid[0], o.centroid[1]])
            .filter(|&p| holds(&frame, p))
            .collect();
        Self {
            anchor,
            frame,
            others,
            pillows,
            centre: scene_centre(scene),
        }
    }
}

fn shares_height(a: &SceneObject, b: &SceneObject) -> bool {
    a.max[2].min(b.max[2]) - a.min[2].max(b.min[2]) > 0.0
}

/// Whether `p` lies inside the rectangle.
fn holds(frame: &Frame, p: [f32; 2]) -> bool {
    let local = frame.local(p);
    local[0].abs() <= frame.extent[0] / 2.0 && local[1].abs() <= frame.extent[1] / 2.0
}

fn scene_centre(scene: &Scene) -> [f32; 2] {
    let count = scene.objects.len().max(1) as f32;
    scene.objects.iter().fold([0.0f32; 2], |sum, o| {
        [
            sum[0] + o.centroid[0] / count,
            sum[1] + o.centroid[1] / count,
        ]
    })
}

/// Where `other` lies beyond the face of `face` (the anchor's frame turned to that face):
/// its gap from the face (negative when it reaches into the anchor) and the fraction of the
/// face's width it covers; `None` when it is not on that side.
pub fn beyond_face(face: &Frame, other: &Frame) -> Option<(f32, f32)> {
    let cross = other.cross();
    let corners = [[-1.0, -1.0], [1.0, -1.0], [1.0, 1.0], [-1.0, 1.0]].map(|[sa, sb]| {
        let (a, b) = (sa * other.extent[0] / 2.0, sb * other.extent[1] / 2.0);
        face.local([
            other.centre[0] + a * other.axis[0] + b * cross[0],
            other.centre[1] + a * other.axis[1] + b * cross[1],
        ])
    });
    let centre = face.local(other.centre);
    if centre[0] <= 0.0 {
        return None;
    }
    let lo = |k: usize| corners.iter().map(|c| c[k]).fold(f32::INFINITY, f32::min);
    let hi = |k: usize| {
        corners
            .iter()
            .map(|c| c[k])
            .fold(f32::NEG_INFINITY, f32::max)
    };
    let half = face.extent[1] / 2.0;
    let covered = (hi(1).min(half) - lo(1).max(-half)).max(0.0);
    if covered <= 0.0 || hi(0) < face.extent[0] / 2.0 {
        return None;
    }
    let width = face.extent[1].max(1e-3);
    Some((lo(0) - face.extent[0] / 2.0, (covered / width).min(1.0)))
}

/// Whether `other` can be what `anchor` stands with its back against: a wall, or something at
/// least as tall and at least `BACKING_MIN_HEIGHT_M` high (a table is not behind the chair
/// pushed under it, a bed not behind the nightstand beside it).
fn can_back(anchor: &SceneObject, other: &SceneObject) -> bool {
    let height = other.max[2] - other.min[2];
    is_wall(other) || (other.max[2] >= anchor.max[2] && height >= BACKING_MIN_HEIGHT_M)
}

/// Contact cue of one face: 1 when a backing thing touches it across at least half its width,
/// less for a narrower cover.
pub fn contact(around: &Surroundings, face: &Frame) -> f32 {
    around
        .others
        .iter()
        .filter(|(o, _)| can_back(around.anchor, o))
        .filter_map(|(_, f)| beyond_face(face, f))
        .filter(|&(gap, _)| gap <= CONTACT_GAP_M)
        .map(|(_, cover)| (2.0 * cover).min(1.0))
        .fold(0.0, f32::max)
}

/// Free-space cue of one face: the gap to the nearest thing beyond it, over `FREE_REACH_M`.
pub fn free_space(around: &Surroundings, face: &Frame) -> f32 {
    let gap = around
        .others
        .iter()
        .filter_map(|(_, f)| beyond_face(face, f))
        .map(|(gap, _)| gap)
        .fold(FREE_REACH_M, f32::min);
    (gap / FREE_REACH_M).clamp(0.0, 1.0)
}

/// How elongated the rectangle is: 0 for a square, 1 from `FULL_ELONGATION` on.
fn elongation(face: &Frame) -> f32 {
    let (across, depth) = (face.extent[1], face.extent[0]);
    let (long, short) = (across.max(depth), across.min(depth).max(1e-3));
    ((long / short - 1.0) / (FULL_ELONGATION - 1.0)).clamp(0.0, 1.0)
}

/// How much contact on `face` can mean a back: fully on the sides the class faces from (and
/// their opposites), less by the elongation on the others. An elongated object stands with
/// its back along a wall; a wall at a bookshelf's or a sofa's end is beside it (it stands in
/// a corner), not behind it.
pub fn backing_weight(anchor: &SceneObject, face: &Frame) -> f32 {
    if shape(anchor, face) > 0.0 {
        1.0
    } else {
        1.0 - elongation(face)
    }
}

/// Shape cue of one face: how elongated the object is, for the faces on the side its class
/// faces from (the long side, or the short one for `FRONT_ON_SHORT_SIDE`).
pub fn shape(anchor: &SceneObject, face: &Frame) -> f32 {
    let (across, depth) = (face.extent[1], face.extent[0]);
    let strength = elongation(face);
    let on_long_side = across >= depth;
    if on_long_side != has_any(anchor, &FRONT_ON_SHORT_SIDE) {
        strength
    } else {
        0.0
    }
}

/// Tall-part cue of one face: how much higher the object's points rise in the third of it
/// beside the opposite face than in the third beside this one, over its height; 0 without
/// points.
pub fn tall_behind(anchor: &SceneObject, face: &Frame) -> f32 {
    let height = (anchor.max[2] - anchor.min[2]).max(1e-3);
    let third = face.extent[0] / 6.0;
    let (mut near, mut far) = (f32::NEG_INFINITY, f32::NEG_INFINITY);
    for p in voxel_points(anchor) {
        let along = face.local([p[0], p[1]])[0];
        if along >= third {
            near = near.max(p[2]);
        } else if along <= -third {
            far = far.max(p[2]);
        }
    }
    if !(near.is_finite() && far.is_finite()) {
        return 0.0;
    }
    ((far - near) / (TALL_FULL_SHARE * height)).clamp(0.0, 1.0)
}

/// Pillow cue of one face: pillows lie at a bed's head and along a sofa's back, so the face
/// away from where they lie is the front. Their mean position along the face's direction,
/// over a quarter of the object's depth, towards the opposite face (0 when they lie on this
/// side or there are none).
pub fn pillows_behind(around: &Surroundings, face: &Frame) -> f32 {
    if around.pillows.is_empty() {
        return 0.0;
    }
    let mean = around
        .pillows
        .iter()
        .map(|&p| face.local(p)[0])
        .sum::<f32>()
        / around.pillows.len() as f32;
    (-mean / (face.extent[0] / 4.0).max(1e-3)).clamp(0.0, 1.0)
}

/// Facing cue of one face: for a seat, how straight it points at the nearest table, desk or
/// screen (cosine, 0 when away); for a desk or screen, at the nearest seat; 0 for other
/// classes or with no partner within `FACING_REACH_M`.
pub fn facing(around: &Surroundings, face: &Frame) -> f32 {
    let partners: &[&str] = if has_any(around.anchor, &SEATS) {
        &SEAT_FACES
    } else if has_any(around.anchor, &FACES_SEATS) {
        &SEATS
    } else {
        return 0.0;
    };
    let nearest = around
        .others
        .iter()
        .filter(|(o, _)| has_any(o, partners))
        .map(|(o, f)| (super::relations::box_distance(around.anchor, o), f))
        .filter(|(gap, _)| *gap <= FACING_REACH_M)
        .min_by(|a, b| a.0.total_cmp(&b.0));
    nearest.map_or(0.0, |(_, f)| cosine_towards(face, f.centre))
}

/// Cosine between the face's direction and the direction from the object to `p`, 0 when
/// negative.
fn cosine_towards(face: &Frame, p: [f32; 2]) -> f32 {
    let local = face.local(p);
    let length = local[0].hypot(local[1]);
    if length <= 1e-6 {
        0.0
    } else {
        (local[0] / length).max(0.0)
    }
}

/// The score of `face` as the front, and of the one opposite it as the back.
pub fn front_score(around: &Surroundings, face: &Frame, back: &Frame) -> f32 {
    backing_weight(around.anchor, back) * contact(around, back) - contact(around, face)
        + free_space(around, face)
        + shape(around.anchor, face)
        + TALL_WEIGHT * tall_behind(around.anchor, face)
        + facing(around, face)
        + pillows_behind(around, face)
        + CENTRE_WEIGHT * cosine_towards(face, around.centre)
}

/// The unit direction out of the best-scored face of the object's rectangle (the first of
/// equals, in the order: first axis, second axis, their opposites).
pub fn scored_front(anchor: &SceneObject, scene: &Scene, room_yaw_deg: f32) -> [f32; 2] {
    let around = Surroundings::new(anchor, scene, room_yaw_deg);
    let axis = around.frame.axis;
    let cross = around.frame.cross();
    let directions = [axis, cross, [-axis[0], -axis[1]], [-cross[0], -cross[1]]];
    let mut best = (f32::NEG_INFINITY, axis);
    for direction in directions {
        let face = around.frame.facing(direction);
        let back = around.frame.facing([-direction[0], -direction[1]]);
        let score = front_score(&around, &face, &back);
        if score > best.0 {
            best = (score, direction);
        }
    }
    best.1
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::map_view::box_object;
    use core3d_geometry::voxel;

    fn scene(objects: Vec<SceneObject>) -> Scene {
        Scene { objects }
    }

    fn face_of(frame: &Frame, direction: [f32; 2]) -> Frame {
        frame.facing(direction)
    }

    #[test]
    fn what_lies_beyond_a_face() {
        // A 1 x 1 anchor at the origin, its +x face at x = 0.5. A 0.2 x 2 slab from x = 0.6
        // to 0.8 covers the whole face 0.1 m off; a 1 x 1 box at (1, 0.75) covers a quarter
        // of it (y from 0.25 to 0.5), 0 m off; one at (-2, 0) is on the other side.
        let anchor = Frame {
            centre: [0.0, 0.0],
            axis: [1.0, 0.0],
            extent: [1.0, 1.0],
        };
        let slab = Frame {
            centre: [0.7, 0.0],
            axis: [1.0, 0.0],
            extent: [0.2, 2.0],
        };
        let (gap, cover) = beyond_face(&anchor, &slab).unwrap();
        assert!((gap - 0.1).abs() < 1e-6 && (cover - 1.0).abs() < 1e-6);
        let corner = Frame {
            centre: [1.0, 0.75],
            ..anchor
        };
        let (gap, cover) = beyond_face(&anchor, &corner).unwrap();
        assert!(
            gap.abs() < 1e-6 && (cover - 0.25).abs() < 1e-6,
            "{gap} {cover}"
        );
        let behind = Frame {
            centre: [-2.0, 0.0],
            ..anchor
        };
        assert_eq!(beyond_face(&anchor, &behind), None);
    }

    #[test]
    fn each_cue_by_hand() {
        // A 2 x 0.9 sofa at the origin, a wall touching its -y side, a coffee table 0.4 m
        // off its +y side and a bookshelf (taller) 0.6 m off its +x end, covering a third of
        // that end.
        let objects = vec![
            box_object(0, "sofa", [0.0, 0.0, 0.4], [2.0, 0.9, 0.8]),
            box_object(1, "wall", [0.0, -0.5, 1.2], [6.0, 0.1, 2.4]),
            box_object(2, "coffee table", [0.0, 1.1, 0.2], [1.0, 0.5, 0.4]),
            box_object(3, "bookshelf", [1.7, -0.3, 1.0], [0.2, 0.3, 2.0]),
        ];
        let scene = scene(objects);
        let around = Surroundings::new(&scene.objects[0], &scene, 0.0);
        let up = face_of(&around.frame, [0.0, 1.0]);
        let down = face_of(&around.frame, [0.0, -1.0]);
        let east = face_of(&around.frame, [1.0, 0.0]);
        // The wall touches -y across the whole face; the table is too low to back it.
        assert_eq!(contact(&around, &down), 1.0);
        assert_eq!(contact(&around, &up), 0.0);
        // The bookshelf is 0.6 m off: no contact, but 0.6 of the free reach.
        assert_eq!(contact(&around, &east), 0.0);
        assert!((free_space(&around, &east) - 0.6).abs() < 1e-5);
        // The coffee table 0.4 m in front.
        assert!((free_space(&around, &up) - 0.4).abs() < 1e-5);
        // 2 / 0.9 = 2.2 >= 2: the long sides get the full shape cue, the ends none.
        assert_eq!(shape(&scene.objects[0], &up), 1.0);
        assert_eq!(shape(&scene.objects[0], &east), 0.0);
        // A sofa faces the table: straight ahead (cosine 1) from +y.
        assert!((facing(&around, &up) - 1.0).abs() < 1e-6);
        assert_eq!(facing(&around, &down), 0.0);
        assert_eq!(scored_front(&scene.objects[0], &scene, 0.0), [0.0, 1.0]);
    }

    #[test]
    fn a_bed_faces_along_its_length_even_with_a_wall_along_its_side() {
        // A 2 x 1.4 bed in a corner: its head (-x) and its long side (+y) both touch walls.
        // Both faces are backed; the shape cue (the foot is a short side) decides: +x.
        let objects = vec![
            box_object(0, "bed", [1.0, 0.7, 0.3], [2.0, 1.4, 0.6]),
            box_object(1, "wall", [-0.05, 2.0, 1.2], [0.1, 4.0, 2.4]),
            box_object(2, "wall", [2.0, 1.45, 1.2], [4.0, 0.1, 2.4]),
        ];
        let scene = scene(objects);
        assert_eq!(scored_front(&scene.objects[0], &scene, 0.0), [1.0, 0.0]);
        // 2 / 1.4 = 1.43: the shape cue is 0.43 on the short sides.
        let frame = object_frame(&scene.objects[0], 0.0);
        let cue = shape(&scene.objects[0], &frame.facing([1.0, 0.0]));
        assert!((cue - 0.428_571).abs() < 1e-4, "{cue}");
    }

    #[test]
    fn a_chair_under_a_desk_faces_the_desk() {
        // A desk against a wall at y = 2; a chair pushed under it (its box reaches 0.1 m into
        // the desk's). The desk is lower than the chair, so it does not back it; the chair
        // faces the desk (+y) and the desk faces the chair (-y).
        let objects = vec![
            box_object(0, "chair", [0.0, 1.0, 0.45], [0.5, 0.5, 0.9]),
            box_object(1, "desk", [0.0, 1.6, 0.375], [1.2, 0.8, 0.75]),
            box_object(2, "wall", [0.0, 2.05, 1.2], [5.0, 0.1, 2.4]),
        ];
        let scene = scene(objects);
        assert_eq!(scored_front(&scene.objects[0], &scene, 0.0), [0.0, 1.0]);
        assert_eq!(scored_front(&scene.objects[1], &scene, 0.0), [0.0, -1.0]);
    }

    #[test]
    fn with_points_the_tall_part_is_at_the_back() {
        // A 0.5 x 0.5 chair of 0.1 m voxels: a seat at z = 0.45 everywhere and a backrest up
        // to 0.95 along its -x edge. Nothing around it; the back is -x, the front +x.
        let mut chair = box_object(0, "chair", [0.25, 0.25, 0.5], [0.5, 0.5, 1.0]);
        let mut keys = Vec::new();
        for i in 0..5 {
            for j in 0..5 {
                keys.push(voxel::pack([i, j, 4]));
            }
            keys.push(voxel::pack([0, i, 9]));
        }
        keys.sort_unstable();
        keys.dedup();
        chair.voxels = keys;
        let frame = object_frame(&chair, 0.0);
        // Heights: the voxel rows laid over the box (z from 0 to 1, 6 rows: 0.083 .. 0.917),
        // a rise of 0.83, past `TALL_FULL_SHARE` of the height: the full cue.
        let cue = tall_behind(&chair, &frame.facing([1.0, 0.0]));
        assert_eq!(cue, 1.0);
        assert_eq!(tall_behind(&chair, &frame.facing([-1.0, 0.0])), 0.0);
        let scene = scene(vec![chair]);
        assert_eq!(scored_front(&scene.objects[0], &scene, 0.0), [1.0, 0.0]);
    }

    /// A 0.5 x 0.5 chair at the origin, 0.9 m high, as surface points every 0.05 m: a seat
    /// at z = 0.45 and, when `back_rise` > 0, a backrest along its -x edge rising
    /// `back_rise` above the seat.
    fn chair_with_points(back_rise: f32) -> SceneObject {
        let mut chair = box_object(0, "chair", [0.0, 0.0, 0.45], [0.5, 0.5, 0.9]);
        chair.points.clear();
        for i in 0..=10 {
            for j in 0..=10 {
                let (x, y) = (-0.25 + 0.05 * i as f32, -0.25 + 0.05 * j as f32);
                chair.points.push([x, y, 0.45]);
                if i == 0 && back_rise > 0.0 {
                    chair.points.push([x, y, 0.45 + back_rise]);
                }
            }
        }
        chair
    }

    #[test]
    fn the_tall_cue_grows_to_its_full_share() {
        // A back rising 0.09 m over a 0.9 m chair: half of `TALL_FULL_SHARE` (0.2) of the
        // height, half the cue; 0.45 m: the full cue; no back: none.
        for (rise, expected) in [(0.09, 0.5), (0.45, 1.0), (0.0, 0.0)] {
            let chair = chair_with_points(rise);
            let frame = object_frame(&chair, 0.0);
            let cue = tall_behind(&chair, &frame.facing([1.0, 0.0]));
            assert!((cue - expected).abs() < 1e-4, "{rise}: {cue}");
        }
    }

    #[test]
    fn a_seats_back_outweighs_the_table_it_could_face() {
        // The chair's back is at -x. A table 1 m off its -y face gives that face the facing
        // cue (1) and full free space (1); walls 0.5 m off its other three faces leave them
        // 0.5 of free space. +x scores 0.5 + `TALL_WEIGHT` = 2.5 against 2 for -y: the back
        // decides (with the tall cue weighed as one of the others, -y would win).
        let objects = vec![
            chair_with_points(0.45),
            box_object(1, "table", [0.0, -1.65, 0.375], [1.0, 0.8, 0.75]),
            box_object(2, "wall", [0.8, 0.0, 1.2], [0.1, 4.0, 2.4]),
            box_object(3, "wall", [-0.8, 0.0, 1.2], [0.1, 4.0, 2.4]),
            box_object(4, "wall", [0.0, 0.8, 1.2], [4.0, 0.1, 2.4]),
        ];
        let scene = scene(objects);
        assert_eq!(scored_front(&scene.objects[0], &scene, 0.0), [1.0, 0.0]);
        let around = Surroundings::new(&scene.objects[0], &scene, 0.0);
        let south = around.frame.facing([0.0, -1.0]);
        assert!((facing(&around, &south) - 1.0).abs() < 1e-6);
    }

    #[test]
    fn a_wall_that_does_not_touch_is_no_back() {
        // A cabinet standing free, 0.6 m from the wall at -y (a passage behind it), with a
        // desk 0.3 m off its +y side. Away-from-the-nearest-wall would say +y; neither face
        // is backed, the +y face has the less free space, and the -y face wins on it (the
        // long sides tie on shape).
        let objects = vec![
            box_object(0, "cabinet", [0.0, 0.0, 0.5], [1.2, 0.5, 1.0]),
            box_object(1, "wall", [0.0, -0.9, 1.2], [6.0, 0.1, 2.4]),
            box_object(2, "desk", [0.0, 0.85, 0.375], [1.2, 0.6, 0.75]),
        ];
        let scene = scene(objects);
        assert_eq!(scored_front(&scene.objects[0], &scene, 0.0), [0.0, -1.0]);
    }

    #[test]
    fn a_nightstand_beside_a_bed_does_not_back_onto_it() {
        // A 0.45 x 0.4 nightstand, 0.55 m high, its -x side touching a 1 m high bed, its
        // -y side against a wall. The bed is taller than it but below
        // `BACKING_MIN_HEIGHT_M`: it does not back the nightstand, the wall does: +y.
        let objects = vec![
            box_object(0, "nightstand", [0.0, 0.0, 0.275], [0.45, 0.4, 0.55]),
            box_object(1, "bed", [-1.25, 0.8, 0.5], [2.0, 2.0, 1.0]),
            box_object(2, "wall", [0.0, -0.25, 1.2], [6.0, 0.1, 2.4]),
        ];
        let scene = scene(objects);
        let around = Surroundings::new(&scene.objects[0], &scene, 0.0);
        let west = around.frame.facing([-1.0, 0.0]);
        assert_eq!(contact(&around, &west), 0.0);
        assert_eq!(scored_front(&scene.objects[0], &scene, 0.0), [0.0, 1.0]);
        // A 2 m bookshelf in the bed's place backs it: the front turns to +x.
        let mut objects = scene.objects.clone();
        objects[1] = box_object(1, "bookshelf", [-0.4, 0.0, 1.0], [0.3, 1.0, 2.0]);
        objects.truncate(2);
        let scene = Scene { objects };
        let around = Surroundings::new(&scene.objects[0], &scene, 0.0);
        assert_eq!(contact(&around, &around.frame.facing([-1.0, 0.0])), 1.0);
        assert_eq!(scored_front(&scene.objects[0], &scene, 0.0), [1.0, 0.0]);
    }

    #[test]
    fn a_bed_faces_away_from_its_pillows() {
        // A 2 x 1.6 bed standing free, two pillows on its -x end (x = -0.7, a quarter of
        // its 2 m length is 0.5: the full cue). Nothing else decides: its front is +x.
        let objects = vec![
            box_object(0, "bed", [0.0, 0.0, 0.3], [2.0, 1.6, 0.6]),
            box_object(1, "pillow", [-0.7, 0.4, 0.65], [0.4, 0.6, 0.15]),
            box_object(2, "pillow", [-0.7, -0.4, 0.65], [0.4, 0.6, 0.15]),
        ];
        let scene = scene(objects);
        let around = Surroundings::new(&scene.objects[0], &scene, 0.0);
        assert_eq!(around.pillows.len(), 2);
        assert_eq!(
            pillows_behind(&around, &around.frame.facing([1.0, 0.0])),
            1.0
        );
        assert_eq!(
            pillows_behind(&around, &around.frame.facing([-1.0, 0.0])),
            0.0
        );
        // Along its width they lie evenly: no cue on the long sides.
        assert_eq!(
            pillows_behind(&around, &around.frame.facing([0.0, 1.0])),
            0.0
        );
        assert_eq!(scored_front(&scene.objects[0], &scene, 0.0), [1.0, 0.0]);
    }

    #[test]
    fn a_wall_at_a_long_objects_end_is_beside_it() {
        // A 1 x 0.3 bookshelf (elongation 3.3: full) whose -x end touches a wall; nothing
        // else around. The wall at its end would back it towards +x; an elongated object's
        // back is along a long side, so that contact weighs 1 - 1 = 0 and the long sides
        // (shape) win: +y, the first of the tied long sides.
        let objects = vec![
            box_object(0, "bookshelf", [0.0, 0.0, 1.0], [1.0, 0.3, 2.0]),
            box_object(1, "wall", [-0.55, 0.0, 1.2], [0.1, 6.0, 2.4]),
        ];
        let scene = scene(objects);
        let around = Surroundings::new(&scene.objects[0], &scene, 0.0);
        let west = around.frame.facing([-1.0, 0.0]);
        assert_eq!(contact(&around, &west), 1.0);
        assert_eq!(backing_weight(&scene.objects[0], &west), 0.0);
        assert_eq!(
            backing_weight(&scene.objects[0], &around.frame.facing([0.0, 1.0])),
            1.0
        );
        assert_eq!(scored_front(&scene.objects[0], &scene, 0.0), [0.0, 1.0]);
        // A square object's contact counts on every side.
        let square = box_object(2, "cabinet", [0.0, 0.0, 0.5], [0.6, 0.6, 1.0]);
        let frame = object_frame(&square, 0.0);
        assert_eq!(backing_weight(&square, &frame.facing([1.0, 0.0])), 1.0);
    }
}
