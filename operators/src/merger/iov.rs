//! The symmetric-balanced IoV criterion (paper, "3D Mask Merging and Refinement").

/// IoV(a, b) = |V(a) ∩ V(b)| / |V(a)|: how much of `a`'s volume `b` covers.
pub fn iov(intersection: usize, volume_a: usize) -> f32 {
    if volume_a == 0 {
        0.0
    } else {
        intersection as f32 / volume_a as f32
    }
}

/// Thresholds of the criterion.
#[derive(Clone, Copy, Debug)]
pub struct MergeCriterion {
    /// Minimum overlap ratio, both ways.
    pub gamma: f32,
    /// Maximum asymmetry between the two ratios.
    pub delta: f32,
}

impl MergeCriterion {
    /// Merge a and b iff IoV(a,b) > gamma, IoV(b,a) > gamma and |IoV(a,b) - IoV(b,a)| < delta.
    pub fn accepts(&self, intersection: usize, volume_a: usize, volume_b: usize) -> bool {
        let iov_ab = iov(intersection, volume_a);
        let iov_ba = iov(intersection, volume_b);
        iov_ab > self.gamma && iov_ba > self.gamma && (iov_ab - iov_ba).abs() < self.delta
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use core3d_geometry::voxel::{intersection_count, pack};

    const CRITERION: MergeCriterion = MergeCriterion {
        gamma: 0.3,
        delta: 0.4,
    };

    /// The voxel keys of a box of voxels [x0, x1) x [y0, y1) x [z0, z1).
    fn block(x: (i32, i32), y: (i32, i32), z: (i32, i32)) -> Vec<u64> {
        let mut keys = Vec::new();
        for i in x.0..x.1 {
            for j in y.0..y.1 {
                for k in z.0..z.1 {
                    keys.push(pack([i, j, k]));
                }
            }
        }
        keys.sort_unstable();
        keys
    }

    #[test]
    fn iov_of_two_voxel_sets() {
        // a: 4x1x1 voxels x in 0..4; b: 6x1x1 voxels x in 2..8; they share x = 2, 3.
        let a = block((0, 4), (0, 1), (0, 1));
        let b = block((2, 8), (0, 1), (0, 1));
        let shared = intersection_count(&a, &b);
        assert_eq!(shared, 2);
        assert_eq!(iov(shared, a.len()), 0.5);
        assert!((iov(shared, b.len()) - 1.0 / 3.0).abs() < 1e-6);
        assert_eq!(iov(0, 0), 0.0);
    }

    #[test]
    fn two_views_of_the_same_object_merge() {
        // 10 and 12 voxels sharing 8: IoV 0.8 and 0.667, asymmetry 0.133.
        assert!(CRITERION.accepts(8, 10, 12));
    }

    #[test]
    fn small_cushion_on_a_large_couch_is_rejected() {
        // Couch 40x18x16 voxels; the cushion's 8x8x3 voxels all lie inside it.
        let couch = block((0, 40), (0, 18), (0, 16));
        let cushion = block((10, 18), (5, 13), (13, 16));
        let shared = intersection_count(&cushion, &couch);
        assert_eq!(shared, cushion.len());
        assert_eq!(iov(shared, cushion.len()), 1.0);
        assert!(iov(shared, couch.len()) < 0.02);
        assert!(!CRITERION.accepts(shared, cushion.len(), couch.len()));
        assert!(!CRITERION.accepts(shared, couch.len(), cushion.len()));
    }

    #[test]
    fn asymmetry_alone_rejects() {
        // 10 and 25 voxels sharing 9: both ratios above gamma (0.9, 0.36) but 0.54 apart.
        assert!(iov(9, 25) > CRITERION.gamma);
        assert!(!CRITERION.accepts(9, 10, 25));
    }

    #[test]
    fn ratios_must_exceed_gamma_strictly() {
        // 10 and 10 sharing 3: both exactly 0.3.
        assert!(!CRITERION.accepts(3, 10, 10));
        assert!(CRITERION.accepts(4, 10, 10));
    }
}
