//! The deterministic geometric resolver: picks one candidate for every relation from 3D boxes
//! (z is up). Lower score is better; ties go to the lower id.

use super::map_view::SceneObject;
use super::model::Relation;
use super::{frames, sides};

use core3d_geometry::segment::{norm, sub};

/// Distance between the centroids.
pub fn centroid_distance(a: &SceneObject, b: &SceneObject) -> f32 {
    norm(sub(a.centroid, b.centroid))
}

/// Distance between the boxes (0 when they touch or overlap).
pub fn box_distance(a: &SceneObject, b: &SceneObject) -> f32 {
    let mut squared = 0.0;
    for axis in 0..3 {
        let gap = (a.min[axis] - b.max[axis])
            .max(b.min[axis] - a.max[axis])
            .max(0.0);
        squared += gap * gap;
    }
    squared.sqrt()
}

/// Horizontal distance between centroids.
pub fn horizontal_distance(a: &SceneObject, b: &SceneObject) -> f32 {
    let d = sub(a.centroid, b.centroid);
    (d[0] * d[0] + d[1] * d[1]).sqrt()
}

/// Overlap of the two boxes' footprints, as a fraction of the smaller footprint.
pub fn footprint_overlap(a: &SceneObject, b: &SceneObject) -> f32 {
    let overlap =
        |axis: usize| (a.max[axis].min(b.max[axis]) - a.min[axis].max(b.min[axis])).max(0.0);
    let area = |o: &SceneObject| (o.max[0] - o.min[0]).max(0.0) * (o.max[1] - o.min[1]).max(0.0);
    let smaller = area(a).min(area(b));
    if smaller <= 0.0 {
        0.0
    } else {
        overlap(0) * overlap(1) / smaller
    }
}

pub use core3d_geometry::segment::point_segment_distance;

/// The anchors of a query: `groups[i]` holds the objects that may be anchor name `i`.
pub struct Anchors<'a> {
    pub groups: Vec<Vec<&'a SceneObject>>,
    /// Unit horizontal vector pointing out of the first anchor's front, for view-dependent
    /// relations.
    pub front: Option<[f32; 2]>,
}

/// How a candidate scored, for the trace.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct Scored {
    pub id: u32,
    pub score: f32,
    /// The anchor it was scored against.
    pub anchor: Option<u32>,
}

fn best_over(
    anchors: &[&SceneObject],
    target: &SceneObject,
    score: impl Fn(&SceneObject, &SceneObject) -> f32,
) -> (f32, Option<u32>) {
    anchors
        .iter()
        .filter(|a| a.id != target.id)
        .map(|a| (score(target, a), Some(a.id)))
        .min_by(|x, y| x.0.total_cmp(&y.0))
        .unwrap_or((f32::INFINITY, None))
}

/// Scores every target candidate under `relation`; the first of the result is the choice.
pub fn rank(relation: Relation, targets: &[&SceneObject], anchors: &Anchors) -> Vec<Scored> {
    let first = anchors.groups.first().map(Vec::as_slice).unwrap_or(&[]);
    let mut scored: Vec<Scored> = targets
        .iter()
        .map(|target| {
            let (score, anchor) = match relation {
                Relation::None => (-target.volume(), None),
                Relation::Closest => best_over(first, target, centroid_distance),
                Relation::Farthest => {
                    let (distance, anchor) = best_over(first, target, centroid_distance);
                    (-distance, anchor)
                }
                Relation::Between => between(target, anchors),
                Relation::Above => best_over(first, target, |t, a| vertical(t, a, 1.0)),
                Relation::Below => best_over(first, target, |t, a| vertical(t, a, -1.0)),
                Relation::SupportedBy => best_over(first, target, support),
                Relation::Supporting => best_over(first, target, |t, a| support(a, t)),
                Relation::Left | Relation::Right | Relation::Front | Relation::Back => {
                    match anchors.front {
                        Some(front) => best_over(first, target, |t, a| side(t, a, relation, front)),
                        None => best_over(first, target, centroid_distance),
                    }
                }
            };
            Scored {
                id: target.id,
                score,
                anchor,
            }
        })
        .collect();
    scored.sort_by(|a, b| a.score.total_cmp(&b.score).then(a.id.cmp(&b.id)));
    scored
}

/// Between: distance from the target's centroid to the segment joining the two anchors
/// (the closest pair of instances when names repeat).
fn between(target: &SceneObject, anchors: &Anchors) -> (f32, Option<u32>) {
    let (Some(first), Some(second)) = (anchors.groups.first(), anchors.groups.get(1)) else {
        return (f32::INFINITY, None);
    };
    let mut best = (f32::INFINITY, None);
    for a in first.iter().filter(|a| a.id != target.id) {
        for b in second.iter().filter(|b| b.id != target.id && b.id != a.id) {
            let d = point_segment_distance(target.centroid, a.centroid, b.centroid);
            if d < best.0 {
                best = (d, Some(a.id));
            }
        }
    }
    best
}

/// Above (`sign` = 1) or below (-1): the target must be higher (lower) than the anchor;
/// among those, the one closest horizontally wins.
fn vertical(target: &SceneObject, anchor: &SceneObject, sign: f32) -> f32 {
    let rise = sign * (target.centroid[2] - anchor.centroid[2]);
    let horizontal = horizontal_distance(target, anchor);
    if rise > 0.0 {
        horizontal
    } else {
        100.0 + horizontal - rise
    }
}

/// Support: how well `top` rests on `base`: the gap between top's bottom and base's top,
/// plus the horizontal offset when the footprints do not overlap.
fn support(top: &SceneObject, base: &SceneObject) -> f32 {
    let gap = (top.min[2] - base.max[2]).abs();
    let above = top.centroid[2] > base.centroid[2];
    let overlap = footprint_overlap(top, base);
    let offset = if overlap > 0.0 {
        0.0
    } else {
        horizontal_distance(top, base)
    };
    gap + offset + if above { 0.0 } else { 100.0 }
}

/// The direction of `relation`'s side for an anchor whose front is `front`, in the one
/// convention of `orientation::observer_right`.
pub fn side_direction(relation: Relation, front: [f32; 2]) -> [f32; 2] {
    let right = super::orientation::observer_right(front);
    match relation {
        Relation::Right => right,
        Relation::Left => [-right[0], -right[1]],
        Relation::Front => front,
        _ => [-front[0], -front[1]],
    }
}

/// Left / right / front / behind `anchor` as seen by an observer facing its front, Sr3D's way
/// (`sides`): the share of the target's points (for a box-only target, a grid over its
/// footprint square to the room, which a box-only anchor's front runs along) in the region
/// beyond the anchor's face on that side. A larger share ranks first (score 1 - share, the
/// distance breaking ties); a target with no point there ranks after every one with some:
/// first those on that side, by how far their direction is from the side's, then the rest.
fn side(target: &SceneObject, anchor: &SceneObject, relation: Relation, front: [f32; 2]) -> f32 {
    let direction = side_direction(relation, front);
    let frame = frames::frame_along(anchor, front).facing(direction);
    let points = frames::points_2d(target, super::orientation::yaw_degrees(front));
    let share = sides::share_in_region(&frame, &points);
    let local = frame.local([target.centroid[0], target.centroid[1]]);
    let distance = local[0].hypot(local[1]);
    if share > 0.0 {
        1.0 - share + TIE_PER_M * distance
    } else if local[0] <= 0.0 {
        OPPOSITE_SIDE + distance
    } else {
        ASKED_SIDE + ANGLE_SPAN * (1.0 - local[0] / distance) + TIE_PER_M * distance
    }
}

/// Score tiers of `side` (lower ranks first). A target with points in the region scores below
/// 1 + a few metres of ties; one with none there comes after every such target, those on the
/// asked side first (ordered by how far their direction is from the side's, over at most
/// `ANGLE_SPAN`, which stays inside its tier), then the rest (by distance).
const ASKED_SIDE: f32 = 100.0;
const OPPOSITE_SIDE: f32 = 200.0;
const ANGLE_SPAN: f32 = 10.0;
/// Distance (m) only breaks ties between equal shares: a metre weighs a thousandth of a share.
const TIE_PER_M: f32 = 0.001;

#[cfg(test)]
mod tests;
