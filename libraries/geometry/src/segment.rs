//! Distances to points and line segments.

/// `a - b`.
pub fn sub(a: [f32; 3], b: [f32; 3]) -> [f32; 3] {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}

/// The Euclidean length of `v`.
pub fn norm(v: [f32; 3]) -> f32 {
    (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt()
}

/// Distance from point `p` to the segment from `a` to `b`.
pub fn point_segment_distance(p: [f32; 3], a: [f32; 3], b: [f32; 3]) -> f32 {
    let ab = sub(b, a);
    let length_sq = ab[0] * ab[0] + ab[1] * ab[1] + ab[2] * ab[2];
    let t = if length_sq <= 0.0 {
        0.0
    } else {
        let ap = sub(p, a);
        ((ap[0] * ab[0] + ap[1] * ab[1] + ap[2] * ab[2]) / length_sq).clamp(0.0, 1.0)
    };
    norm(sub(
        p,
        [a[0] + t * ab[0], a[1] + t * ab[1], a[2] + t * ab[2]],
    ))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn distance_to_the_nearest_point_of_the_segment() {
        // Beyond the end b = (4, 0, 0): the distance to b itself.
        assert_eq!(
            point_segment_distance([6.0, 0.0, 0.0], [0.0; 3], [4.0, 0.0, 0.0]),
            2.0
        );
        // Above the middle: the perpendicular distance.
        assert_eq!(
            point_segment_distance([2.0, 3.0, 0.0], [0.0; 3], [4.0, 0.0, 0.0]),
            3.0
        );
        // A degenerate segment is its point: |(3, 4, 0)| = 5.
        assert_eq!(
            point_segment_distance([3.0, 4.0, 0.0], [0.0; 3], [0.0; 3]),
            5.0
        );
    }
}
