//! The direction the room's walls run in, from the map itself.
//!
//! Walls, cabinets, beds and shelves are long straight vertical surfaces; seen from above
//! their points pile up on a few lines, all parallel or perpendicular to the walls. Turning
//! the horizontal points by the right angle makes those lines axis-parallel, and the
//! histograms of the turned x and y coordinates then have their sharpest peaks. The angle is
//! only defined modulo 90 degrees (a room has no preferred wall), so it is searched in
//! [-45, 45) and reported there; an axis-aligned room gives 0.

use core3d_api::ObjectMap;
use std::collections::HashMap;

/// Histogram bin along the turned axes, metres: a wall's thickness in a fused map.
const BIN_M: f32 = 0.05;
/// Search step, degrees.
const STEP_DEG: f32 = 1.0;
/// At most this many points enter the estimate (an even stride over the map's points).
const MAX_POINTS: usize = 60_000;

/// Fewer points than this say nothing about a wall direction.
const MIN_POINTS: usize = 3;

/// The wall yaw in degrees, in [-45, 45), of a set of horizontal points; 0 for fewer than
/// three points. A candidate has to beat the axis-aligned reading clearly (by `MARGIN`) to be
/// chosen, so that noise does not turn an axis-aligned room.
pub fn wall_yaw_of_points(points: &[[f32; 2]]) -> f32 {
    const MARGIN: f64 = 1.02;
    if points.len() < MIN_POINTS {
        return 0.0;
    }
    let axis_aligned = sharpness(points, 0.0);
    let steps = (90.0 / STEP_DEG) as i32;
    let (best_yaw, best_score) = (-steps / 2..steps / 2)
        .map(|step| step as f32 * STEP_DEG)
        .map(|yaw| (yaw, sharpness(points, yaw)))
        .fold((0.0f32, axis_aligned), |best, candidate| {
            if candidate.1 > best.1 {
                candidate
            } else {
                best
            }
        });
    if best_score > axis_aligned * MARGIN {
        best_yaw
    } else {
        0.0
    }
}

/// Sum of squared bin counts of the points' coordinates along the axes turned by `yaw_deg`.
fn sharpness(points: &[[f32; 2]], yaw_deg: f32) -> f64 {
    let (sin, cos) = yaw_deg.to_radians().sin_cos();
    let mut along: HashMap<i64, u32> = HashMap::new();
    let mut across: HashMap<i64, u32> = HashMap::new();
    for &[x, y] in points {
        let u = x * cos + y * sin;
        let v = -x * sin + y * cos;
        *along.entry((u / BIN_M).floor() as i64).or_default() += 1;
        *across.entry((v / BIN_M).floor() as i64).or_default() += 1;
    }
    along
        .values()
        .chain(across.values())
        .map(|&count| f64::from(count) * f64::from(count))
        .sum()
}

/// The wall yaw of a map from its objects' points; 0 for a map without points.
pub fn wall_yaw(map: &ObjectMap) -> f32 {
    wall_yaw_of_points(&horizontal_points(map))
}

/// `wall_yaw`, except that a map without points (an oracle map of boxes) is read from its
/// wall boxes and layout (`wall_boxes::wall_yaw_of_boxes`) instead of as axis-aligned.
pub fn wall_yaw_reading_boxes(map: &ObjectMap) -> f32 {
    let points = horizontal_points(map);
    if points.len() < MIN_POINTS {
        return super::wall_boxes::wall_yaw_of_boxes(map);
    }
    wall_yaw_of_points(&points)
}

/// At most `MAX_POINTS` of the map's points, seen from above.
fn horizontal_points(map: &ObjectMap) -> Vec<[f32; 2]> {
    let total: usize = map.objects.iter().map(|o| o.points.0.len() / 3).sum();
    let stride = total.div_ceil(MAX_POINTS).max(1);
    map.objects
        .iter()
        .flat_map(|o| o.points.0.chunks_exact(3).map(|p| [p[0], p[1]]))
        .step_by(stride)
        .collect()
}

/// A cheap fingerprint of what `wall_yaw` reads: every object's id, label, point count, box
/// and a sample of its points, hashed. Two maps with the same fingerprint get the same wall yaw.
pub fn fingerprint(map: &ObjectMap) -> u64 {
    use std::hash::{Hash, Hasher};
    let mut hasher = std::collections::hash_map::DefaultHasher::new();
    map.objects.len().hash(&mut hasher);
    for object in &map.objects {
        object.id.hash(&mut hasher);
        object.label.hash(&mut hasher);
        object.points.0.len().hash(&mut hasher);
        let points = &object.points.0;
        let step = (points.len() / 64).max(1);
        for value in object
            .bbox_min
            .iter()
            .chain(&object.bbox_max)
            .chain(points.iter().step_by(step))
        {
            value.to_bits().hash(&mut hasher);
        }
    }
    hasher.finish()
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;

    /// The outline of a 4 m x 3 m room (points every 2 cm) plus a 1.2 m x 0.6 m cabinet
    /// against one wall, turned by `yaw_deg` about (1, 2).
    pub(crate) fn room(yaw_deg: f32) -> Vec<[f32; 2]> {
        let mut points = Vec::new();
        let mut segment = |from: [f32; 2], to: [f32; 2]| {
            let length = ((to[0] - from[0]).powi(2) + (to[1] - from[1]).powi(2)).sqrt();
            let n = (length / 0.02) as usize;
            for i in 0..=n {
                let t = i as f32 / n as f32;
                points.push([
                    from[0] + t * (to[0] - from[0]),
                    from[1] + t * (to[1] - from[1]),
                ]);
            }
        };
        for (a, b) in [
            ([0.0, 0.0], [4.0, 0.0]),
            ([4.0, 0.0], [4.0, 3.0]),
            ([4.0, 3.0], [0.0, 3.0]),
            ([0.0, 3.0], [0.0, 0.0]),
            ([0.5, 2.4], [1.7, 2.4]),
            ([0.5, 2.4], [0.5, 3.0]),
        ] {
            segment(a, b);
        }
        let (sin, cos) = yaw_deg.to_radians().sin_cos();
        points
            .into_iter()
            .map(|[x, y]| [1.0 + x * cos - y * sin, 2.0 + x * sin + y * cos])
            .collect()
    }

    #[test]
    fn an_axis_aligned_room_gives_zero() {
        assert_eq!(wall_yaw_of_points(&room(0.0)), 0.0);
    }

    #[test]
    fn a_turned_room_gives_its_angle_modulo_90() {
        for (turn, expected) in [
            (30.0, 30.0),
            (-20.0, -20.0),
            (12.0, 12.0),
            (60.0, -30.0),
            (135.0, -45.0),
        ] {
            let yaw = wall_yaw_of_points(&room(turn));
            assert!(
                (yaw - expected).abs() <= 1.0,
                "turned {turn}: {yaw}, expected {expected}"
            );
        }
    }

    /// A map of one object: the outline of `room(yaw_deg)` at 0.5 m.
    pub(crate) fn room_map(yaw_deg: f32) -> ObjectMap {
        let mut map = ObjectMap::default();
        map.objects.push(core3d_api::MapObject {
            id: 1,
            points: points(yaw_deg),
            colors: Vec::new(),
            voxels: core3d_api::I32Array(Vec::new()),
            embedding: None,
            label: None,
            score: None,
            bbox_min: [0.0; 3],
            bbox_max: [1.0; 3],
            centroid: [0.5; 3],
            views: Vec::new(),
            top_labels: Vec::new(),
        });
        map
    }

    fn points(yaw_deg: f32) -> core3d_api::F32Array {
        core3d_api::F32Array(
            room(yaw_deg)
                .into_iter()
                .flat_map(|[x, y]| [x, y, 0.5])
                .collect(),
        )
    }

    #[test]
    fn the_fingerprint_changes_with_the_points() {
        let mut map = room_map(30.0);
        let first = fingerprint(&map);
        assert_eq!(first, fingerprint(&map.clone()));
        map.objects[0].points = points(0.0);
        let second = fingerprint(&map);
        assert_ne!(first, second);
        // Labels matter too: the box reading picks walls by label.
        map.objects[0].label = Some("wall".to_string());
        assert_ne!(second, fingerprint(&map));
    }

    #[test]
    fn too_few_points_give_zero() {
        assert_eq!(wall_yaw_of_points(&[[0.0, 0.0], [1.0, 1.0]]), 0.0);
        assert_eq!(wall_yaw(&ObjectMap::default()), 0.0);
    }

    #[test]
    fn a_map_without_points_is_read_from_its_boxes() {
        let map = crate::wall_boxes::tests::box_room(-30.0);
        let yaw = wall_yaw_reading_boxes(&map);
        assert!((yaw + 30.0).abs() <= 3.0, "{yaw}");
        // Without the box reading the same map is axis-aligned; with points, the points rule.
        assert_eq!(wall_yaw(&map), 0.0);
        assert!((wall_yaw_reading_boxes(&room_map(20.0)) - 20.0).abs() <= 1.0);
    }
}
