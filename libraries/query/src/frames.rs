//! An object's own horizontal frame, as Sr3D takes it: a rectangle on the floor, with the
//! object's points seen from above.
//!
//! A map with points gives each object the minimum-area rectangle of its points (the object's
//! voxels stand in for them: the resolver's scene holds voxels, not points). A map of boxes
//! alone gives the footprint that stands square to the room (`footprint_in_room`), and its
//! points are a grid over that footprint.

use super::map_view::SceneObject;
use super::orientation::{footprint_in_room, rotate, yaw_degrees};
use core3d_geometry::voxel;

/// A rectangle on the floor: centre, the unit direction of its first axis, and its extents
/// along that axis and the one 90 degrees counter-clockwise from it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Frame {
    pub centre: [f32; 2],
    pub axis: [f32; 2],
    pub extent: [f32; 2],
}

impl Frame {
    /// The second axis: the first turned 90 degrees counter-clockwise.
    pub fn cross(&self) -> [f32; 2] {
        [-self.axis[1], self.axis[0]]
    }

    /// `p` in the frame: (along the first axis, along the second) from the centre.
    pub fn local(&self, p: [f32; 2]) -> [f32; 2] {
        let d = [p[0] - self.centre[0], p[1] - self.centre[1]];
        let cross = self.cross();
        [
            d[0] * self.axis[0] + d[1] * self.axis[1],
            d[0] * cross[0] + d[1] * cross[1],
        ]
    }

    /// The same rectangle described with `direction` (one of its four axis directions, or
    /// any direction for a rectangle of points re-measured along it) as the first axis.
    pub fn facing(&self, direction: [f32; 2]) -> Frame {
        let along = (direction[0] * self.axis[0] + direction[1] * self.axis[1]).abs();
        let extent = if along >= std::f32::consts::FRAC_1_SQRT_2 {
            self.extent
        } else {
            [self.extent[1], self.extent[0]]
        };
        Frame {
            centre: self.centre,
            axis: direction,
            extent,
        }
    }
}

/// Points per side of the grid that stands in for a box-only object's points.
const GRID: usize = 10;

/// The object's points seen from above: its voxel centres when it has voxels, else a
/// `GRID` x `GRID` grid of cell centres over its footprint square to a room turned by
/// `room_yaw_deg`.
pub fn points_2d(object: &SceneObject, room_yaw_deg: f32) -> Vec<[f32; 2]> {
    if has_points(object) {
        return voxel_points(object)
            .into_iter()
            .map(|p| [p[0], p[1]])
            .collect();
    }
    grid_points(&box_frame(object, room_yaw_deg))
}

/// Whether the object has points of its own (surface points or voxels), not a box alone.
pub fn has_points(object: &SceneObject) -> bool {
    !object.points.is_empty() || !object.voxels.is_empty()
}

/// Cell centres of a `GRID` x `GRID` grid over the rectangle.
pub fn grid_points(frame: &Frame) -> Vec<[f32; 2]> {
    let cross = frame.cross();
    let at = |i: usize, size: f32| ((i as f32 + 0.5) / GRID as f32 - 0.5) * size;
    let mut points = Vec::with_capacity(GRID * GRID);
    for i in 0..GRID {
        for j in 0..GRID {
            let (a, b) = (at(i, frame.extent[0]), at(j, frame.extent[1]));
            points.push([
                frame.centre[0] + a * frame.axis[0] + b * cross[0],
                frame.centre[1] + a * frame.axis[1] + b * cross[1],
            ]);
        }
    }
    points
}

/// The object's points in metres: its surface points where the map has them, else the
/// centres of its voxels, from the map's voxel size; where that is
/// not known (0), each axis's voxel range is laid over the object's box (which the same
/// points gave).
pub fn voxel_points(object: &SceneObject) -> Vec<[f32; 3]> {
    if !object.points.is_empty() {
        return object.points.clone();
    }
    let cells: Vec<[i32; 3]> = object.voxels.iter().map(|&k| voxel::unpack(k)).collect();
    if object.voxel_size > 0.0 && object.voxel_size.is_finite() {
        let size = object.voxel_size;
        return cells
            .iter()
            .map(|cell| cell.map(|c| (c as f32 + 0.5) * size))
            .collect();
    }
    let Some(first) = cells.first() else {
        return Vec::new();
    };
    let (mut lo, mut hi) = (*first, *first);
    for cell in &cells {
        for axis in 0..3 {
            lo[axis] = lo[axis].min(cell[axis]);
            hi[axis] = hi[axis].max(cell[axis]);
        }
    }
    let size = [0, 1, 2].map(|a| (object.max[a] - object.min[a]) / (hi[a] - lo[a] + 1) as f32);
    cells
        .iter()
        .map(|cell| [0, 1, 2].map(|a| object.min[a] + ((cell[a] - lo[a]) as f32 + 0.5) * size[a]))
        .collect()
}

/// The footprint of a box-only object that stands square to a room turned by
/// `room_yaw_deg`, centred on its box.
pub fn box_frame(object: &SceneObject, room_yaw_deg: f32) -> Frame {
    let yaw = if room_yaw_deg.is_finite() {
        room_yaw_deg
    } else {
        0.0
    };
    let extent = object.extent();
    Frame {
        centre: [
            (object.min[0] + object.max[0]) / 2.0,
            (object.min[1] + object.max[1]) / 2.0,
        ],
        axis: rotate([1.0, 0.0], yaw),
        extent: footprint_in_room([extent[0], extent[1]], yaw),
    }
}

/// The object's own frame: the minimum-area rectangle of its points when it has voxels, else
/// its footprint square to the room.
pub fn object_frame(object: &SceneObject, room_yaw_deg: f32) -> Frame {
    if !has_points(object) {
        return box_frame(object, room_yaw_deg);
    }
    let points: Vec<[f32; 2]> = voxel_points(object)
        .into_iter()
        .map(|p| [p[0], p[1]])
        .collect();
    min_area_rectangle(&points).unwrap_or_else(|| box_frame(object, room_yaw_deg))
}

/// The object's frame with `direction` as its first axis: the footprint square to the room
/// that `direction` runs along (box-only), or its points measured along `direction`.
pub fn frame_along(object: &SceneObject, direction: [f32; 2]) -> Frame {
    if !has_points(object) {
        return box_frame(object, yaw_degrees(direction)).facing(direction);
    }
    let points: Vec<[f32; 2]> = voxel_points(object)
        .into_iter()
        .map(|p| [p[0], p[1]])
        .collect();
    bounding_frame(&points, direction).unwrap_or_else(|| box_frame(object, 0.0).facing(direction))
}

/// The rectangle with first axis `axis` (unit) that bounds `points`; `None` without points.
pub fn bounding_frame(points: &[[f32; 2]], axis: [f32; 2]) -> Option<Frame> {
    let cross = [-axis[1], axis[0]];
    let mut lo = [f32::INFINITY; 2];
    let mut hi = [f32::NEG_INFINITY; 2];
    for p in points {
        let local = [
            p[0] * axis[0] + p[1] * axis[1],
            p[0] * cross[0] + p[1] * cross[1],
        ];
        for k in 0..2 {
            lo[k] = lo[k].min(local[k]);
            hi[k] = hi[k].max(local[k]);
        }
    }
    if !(lo[0].is_finite() && hi[0].is_finite() && lo[1].is_finite() && hi[1].is_finite()) {
        return None;
    }
    let mid = [(lo[0] + hi[0]) / 2.0, (lo[1] + hi[1]) / 2.0];
    Some(Frame {
        centre: [
            mid[0] * axis[0] + mid[1] * cross[0],
            mid[0] * axis[1] + mid[1] * cross[1],
        ],
        axis,
        extent: [hi[0] - lo[0], hi[1] - lo[1]],
    })
}

/// Convex hull, counter-clockwise (Andrew's monotone chain); collinear points dropped.
pub fn convex_hull(points: &[[f32; 2]]) -> Vec<[f32; 2]> {
    let mut sorted: Vec<[f32; 2]> = points
        .iter()
        .copied()
        .filter(|p| p[0].is_finite() && p[1].is_finite())
        .collect();
    sorted.sort_by(|a, b| a[0].total_cmp(&b[0]).then(a[1].total_cmp(&b[1])));
    sorted.dedup();
    if sorted.len() < 3 {
        return sorted;
    }
    let turn = |o: [f32; 2], a: [f32; 2], b: [f32; 2]| {
        (a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0])
    };
    let mut hull: Vec<[f32; 2]> = Vec::with_capacity(2 * sorted.len());
    for pass in 0..2 {
        let start = hull.len();
        let ordered: Box<dyn Iterator<Item = &[f32; 2]>> = if pass == 0 {
            Box::new(sorted.iter())
        } else {
            Box::new(sorted.iter().rev())
        };
        for &p in ordered {
            while hull.len() >= start + 2
                && turn(hull[hull.len() - 2], hull[hull.len() - 1], p) <= 0.0
            {
                hull.pop();
            }
            hull.push(p);
        }
        hull.pop();
    }
    hull
}

/// The minimum-area rectangle that holds `points` (one of its sides lies on a side of their
/// convex hull); `None` for fewer than one point. Its first axis is the hull side's
/// direction folded into [-45, 45) degrees.
pub fn min_area_rectangle(points: &[[f32; 2]]) -> Option<Frame> {
    let hull = convex_hull(points);
    let first = *hull.first()?;
    if hull.len() < 3 {
        return bounding_frame(&hull, [1.0, 0.0]).or(Some(Frame {
            centre: first,
            axis: [1.0, 0.0],
            extent: [0.0, 0.0],
        }));
    }
    (0..hull.len())
        .filter_map(|i| {
            let (a, b) = (hull[i], hull[(i + 1) % hull.len()]);
            let yaw = yaw_degrees([b[0] - a[0], b[1] - a[1]]);
            let folded = yaw - 90.0 * (yaw / 90.0).round();
            let folded = if folded >= 45.0 {
                folded - 90.0
            } else {
                folded
            };
            bounding_frame(&hull, rotate([1.0, 0.0], folded))
        })
        .min_by(|x, y| (x.extent[0] * x.extent[1]).total_cmp(&(y.extent[0] * y.extent[1])))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::map_view::box_object;

    fn close(a: [f32; 2], b: [f32; 2]) -> bool {
        (a[0] - b[0]).abs() < 1e-4 && (a[1] - b[1]).abs() < 1e-4
    }

    #[test]
    fn the_minimum_rectangle_of_a_turned_rectangle_is_itself() {
        // The corners and edge midpoints of a 2 x 1 rectangle at (1, 2) turned by 30 degrees.
        let frame = Frame {
            centre: [1.0, 2.0],
            axis: rotate([1.0, 0.0], 30.0),
            extent: [2.0, 1.0],
        };
        let cross = frame.cross();
        let mut points = Vec::new();
        for (a, b) in [
            (-1.0, -0.5),
            (1.0, -0.5),
            (1.0, 0.5),
            (-1.0, 0.5),
            (0.0, 0.5),
        ] {
            points.push([
                1.0 + a * frame.axis[0] + b * cross[0],
                2.0 + a * frame.axis[1] + b * cross[1],
            ]);
        }
        let found = min_area_rectangle(&points).unwrap();
        assert!(close(found.centre, [1.0, 2.0]), "{found:?}");
        assert!(close(found.extent, [2.0, 1.0]), "{found:?}");
        assert!(close(found.axis, frame.axis), "{found:?}");
        // The hull drops the midpoint on the top side.
        assert_eq!(convex_hull(&points).len(), 4);
    }

    #[test]
    fn a_rectangle_read_along_its_other_axis_swaps_its_extents() {
        let frame = Frame {
            centre: [0.0, 0.0],
            axis: [1.0, 0.0],
            extent: [2.0, 1.0],
        };
        let turned = frame.facing([0.0, -1.0]);
        assert_eq!(turned.extent, [1.0, 2.0]);
        // (0, -3) lies 3 m along -y, and 0 across it.
        assert!(close(turned.local([0.0, -3.0]), [3.0, 0.0]));
        // The cross axis of -y is +x.
        assert!(close(turned.local([1.5, 0.0]), [0.0, 1.5]));
    }

    #[test]
    fn a_box_gives_a_grid_over_its_footprint() {
        let object = box_object(0, "chair", [1.0, 1.0, 0.5], [1.0, 2.0, 1.0]);
        let points = points_2d(&object, 0.0);
        assert_eq!(points.len(), 100);
        // The first cell centre: x = 1 - 0.5 + 0.05, y = 1 - 1 + 0.1.
        assert!(close(points[0], [0.55, 0.1]), "{:?}", points[0]);
        assert!(close(points[99], [1.45, 1.9]), "{:?}", points[99]);
    }

    #[test]
    fn voxel_centres_are_laid_over_the_box() {
        // Voxels 0..4 along x (0.1 m each) of a box from x = 2.0 to 2.4: centres 2.05 .. 2.35.
        let mut object = box_object(0, "shelf", [2.2, 0.05, 0.05], [0.4, 0.1, 0.1]);
        object.voxels = (0..4).map(|i| voxel::pack([20 + i, 0, 0])).collect();
        let points = voxel_points(&object);
        let xs: Vec<f32> = points.iter().map(|p| p[0]).collect();
        for (x, expected) in xs.iter().zip([2.05, 2.15, 2.25, 2.35]) {
            assert!((x - expected).abs() < 1e-5, "{xs:?}");
        }
        assert!((points[0][1] - 0.05).abs() < 1e-6);
    }

    #[test]
    fn with_the_maps_voxel_size_voxels_sit_where_they_are() {
        // 0.05 m voxels 40..41 along x: centres 2.025 and 2.075, whatever the box says.
        let mut object = box_object(0, "shelf", [5.0, 0.0, 0.0], [1.0, 1.0, 1.0]);
        object.voxels = (40..42).map(|i| voxel::pack([i, 0, 0])).collect();
        object.voxel_size = 0.05;
        let xs: Vec<f32> = voxel_points(&object).iter().map(|p| p[0]).collect();
        assert!(
            (xs[0] - 2.025).abs() < 1e-5 && (xs[1] - 2.075).abs() < 1e-5,
            "{xs:?}"
        );
    }

    #[test]
    fn surface_points_come_before_voxels() {
        // Points of a 2 x 1 rectangle turned by 30 degrees give its own rectangle, and the
        // voxels (a single cell) are not read.
        let mut object = box_object(0, "sofa", [0.0, 0.0, 0.4], [2.232, 1.866, 0.8]);
        object.voxels = vec![voxel::pack([0, 0, 0])];
        for i in 0..=20 {
            for j in 0..=10 {
                let local = [-1.0 + 0.1 * i as f32, -0.5 + 0.1 * j as f32];
                let p = rotate(local, 30.0);
                object.points.push([p[0], p[1], 0.4]);
            }
        }
        assert!(has_points(&object));
        assert_eq!(voxel_points(&object).len(), 21 * 11);
        let frame = object_frame(&object, 0.0);
        assert!(close(frame.extent, [2.0, 1.0]), "{frame:?}");
        assert!(close(frame.axis, rotate([1.0, 0.0], 30.0)), "{frame:?}");
    }

    #[test]
    fn along_a_direction_a_box_takes_its_footprint_square_to_it() {
        // A 2 x 1 box read along -y: 1 m deep along -y, 2 m wide across it.
        let object = box_object(0, "sofa", [0.0, 0.0, 0.4], [2.0, 1.0, 0.8]);
        let frame = frame_along(&object, [0.0, -1.0]);
        assert!(close(frame.extent, [1.0, 2.0]), "{frame:?}");
        // The 2.232 x 1.866 box of a 2 x 1 footprint turned by 30 degrees, read along 120.
        let turned = box_object(1, "sofa", [0.0, 0.0, 0.4], [2.232, 1.866, 0.8]);
        let frame = frame_along(&turned, rotate([1.0, 0.0], 120.0));
        assert!(
            (frame.extent[0] - 1.0).abs() < 1e-3 && (frame.extent[1] - 2.0).abs() < 1e-3,
            "{frame:?}"
        );
    }
}
