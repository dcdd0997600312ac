//! Axis-aligned box IoU, as the Sr3D protocol of BBQ computes it.

/// IoU of two axis-aligned boxes given by corners: inter / (v1 + v2 - inter + 1e-8).
pub fn box_iou(min_a: [f32; 3], max_a: [f32; 3], min_b: [f32; 3], max_b: [f32; 3]) -> f64 {
    let mut inter = 1.0f64;
    for axis in 0..3 {
        let overlap = (max_a[axis].min(max_b[axis]) - min_a[axis].max(min_b[axis])).max(0.0);
        inter *= overlap as f64;
    }
    let volume = |min: [f32; 3], max: [f32; 3]| {
        (0..3)
            .map(|a| (max[a] - min[a]).max(0.0) as f64)
            .product::<f64>()
    };
    inter / (volume(min_a, max_a) + volume(min_b, max_b) - inter + 1e-8)
}

/// Corners of a box given by centre and full extent.
pub fn corners(center: [f32; 3], extent: [f32; 3]) -> ([f32; 3], [f32; 3]) {
    let half = |axis: usize| extent[axis] / 2.0;
    (
        [
            center[0] - half(0),
            center[1] - half(1),
            center[2] - half(2),
        ],
        [
            center[0] + half(0),
            center[1] + half(1),
            center[2] + half(2),
        ],
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn hand_computed_ious() {
        // Unit cube and the same cube shifted by 0.5 in x: inter 0.5, union 1.5.
        let iou = box_iou([0.0; 3], [1.0; 3], [0.5, 0.0, 0.0], [1.5, 1.0, 1.0]);
        assert!((iou - 1.0 / 3.0).abs() < 1e-6);
        assert!((box_iou([0.0; 3], [1.0; 3], [0.0; 3], [1.0; 3]) - 1.0).abs() < 1e-6);
        assert_eq!(box_iou([0.0; 3], [1.0; 3], [2.0; 3], [3.0; 3]), 0.0);
        // A 2x2x2 box holding a unit cube: 1 / 8.
        assert!((box_iou([0.0; 3], [2.0; 3], [0.0; 3], [1.0; 3]) - 0.125).abs() < 1e-6);
        assert_eq!(
            corners([1.0, 2.0, 3.0], [2.0, 4.0, 6.0]),
            ([0.0, 0.0, 0.0], [2.0, 4.0, 6.0])
        );
    }
}
