//! Sr3D's view-dependent sides (referit3d, `data_generation/sr3d/allocentric`): left, right,
//! front and behind are regions of the floor beyond each face of the anchor's own rectangle,
//! and a target is on a side by the share of its points inside that side's region.
//!
//! The region beyond a face starts as wide as the face and widens at `WIDENING_DEG` to each
//! side over `min(2 d, WIDENING_REACH_M)` (d: the anchor's extent across that face), then runs
//! `FAR_REACH_M` further at that width. Sr3D wrote a reference only where one target of the
//! class had more than 0.9 of its points in the region and every other one less than 0.08;
//! the resolver ranks by the share itself, so the one Sr3D meant comes first whenever the
//! anchor's rectangle and front are right.

use super::frames::Frame;

/// Sr3D's `angle`: half-angle by which a region widens away from the face, degrees.
pub const WIDENING_DEG: f32 = 10.0;
/// Sr3D's `max_df` / `max_dl`: the region widens over at most this distance, metres (and
/// over twice the anchor's extent across the face when that is less).
pub const WIDENING_REACH_M: f32 = 1.0;
/// Sr3D's `d2`: how much further the region runs at its full width, metres.
pub const FAR_REACH_M: f32 = 4.0;

/// Whether `local` (along the side's direction from the anchor's centre, across it) lies in
/// the region beyond the face of an anchor `depth` deep along that direction and `width`
/// wide across it.
pub fn in_region(local: [f32; 2], depth: f32, width: f32) -> bool {
    let beyond = local[0] - depth / 2.0;
    let reach = (2.0 * depth).min(WIDENING_REACH_M);
    if !(0.0..=reach + FAR_REACH_M).contains(&beyond) {
        return false;
    }
    let widening = WIDENING_DEG.to_radians().tan() * beyond.min(reach);
    local[1].abs() <= width / 2.0 + widening
}

/// Share of `points` in the region beyond the face of `anchor` that its first axis points
/// out of (the anchor's frame turned to the side: `Frame::facing`); 0 without points.
pub fn share_in_region(anchor: &Frame, points: &[[f32; 2]]) -> f32 {
    if points.is_empty() {
        return 0.0;
    }
    let inside = points
        .iter()
        .filter(|&&p| in_region(anchor.local(p), anchor.extent[0], anchor.extent[1]))
        .count();
    inside as f32 / points.len() as f32
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_region_widens_then_runs_straight() {
        // An anchor 0.4 m deep and 1 m wide: the region starts at 0.2, widens over
        // min(0.8, 1) = 0.8 m by tan 10 = 0.1763 per metre (half-width 0.5 + 0.141 at 1.0),
        // then runs 4 m further (to 5.0).
        let (depth, width) = (0.4, 1.0);
        assert!(!in_region([0.19, 0.0], depth, width));
        assert!(in_region([0.21, 0.49], depth, width));
        assert!(!in_region([0.21, 0.52], depth, width));
        // At 0.6 m along (0.4 beyond the face): half-width 0.5 + 0.4 tan 10 = 0.5705.
        assert!(in_region([0.6, 0.57], depth, width));
        assert!(!in_region([0.6, 0.575], depth, width));
        // Past the widening: 0.5 + 0.8 tan 10 = 0.641 all the way.
        assert!(in_region([4.9, -0.64], depth, width));
        assert!(!in_region([4.9, -0.645], depth, width));
        assert!(!in_region([5.01, 0.0], depth, width));
    }

    #[test]
    fn the_share_counts_the_points_in_the_region() {
        // Front +x of a 1 x 1 anchor at the origin: of four points, (1, 0) and (3, 0.5) are in
        // the region (0.5 + 1 tan 10 = 0.676 wide at x >= 1.5), (3, 0.7) is beside it and
        // (-1, 0) behind.
        let anchor = Frame {
            centre: [0.0, 0.0],
            axis: [1.0, 0.0],
            extent: [1.0, 1.0],
        };
        let points = [[1.0, 0.0], [3.0, 0.5], [3.0, 0.7], [-1.0, 0.0]];
        assert_eq!(share_in_region(&anchor, &points), 0.5);
        assert_eq!(share_in_region(&anchor, &[]), 0.0);
    }
}
