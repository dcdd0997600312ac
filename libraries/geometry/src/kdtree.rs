//! Nearest-neighbour queries over a static 3D point set (ground-truth label transfer), on
//! `kiddo`'s immutable k-d tree. This wrapper keeps the one query core3d asks and its answer
//! for points and queries that are not finite: such points are never nearest, and such a
//! query has no nearest point.

use kiddo::{ImmutableKdTree, SquaredEuclidean};

pub struct KdTree {
    tree: Option<ImmutableKdTree<f32, 3>>,
    /// Index (into the points given to `new`) of each point the tree holds: the finite ones.
    index: Vec<u32>,
}

impl KdTree {
    pub fn new(points: &[[f32; 3]]) -> Self {
        let mut index = Vec::with_capacity(points.len());
        let mut finite = Vec::with_capacity(points.len());
        for (i, point) in points.iter().enumerate() {
            // Beyond u32::MAX points the tree's item ids end; ground truth holds millions.
            let Ok(i) = u32::try_from(i) else { break };
            if point.iter().all(|c| c.is_finite()) {
                index.push(i);
                finite.push(*point);
            }
        }
        // The build fails only where item ids overflow, which the u32 bound above rules out;
        // were it to fail, the tree is empty rather than inconsistent.
        let tree = if finite.is_empty() {
            None
        } else {
            ImmutableKdTree::new_from_slice(&finite).ok()
        };
        if tree.is_none() {
            index.clear();
        }
        Self { tree, index }
    }

    pub fn len(&self) -> usize {
        self.index.len()
    }

    pub fn is_empty(&self) -> bool {
        self.index.is_empty()
    }

    /// Index (into the points given to `new`) of the nearest point and its squared distance.
    pub fn nearest(&self, query: [f32; 3]) -> Option<(usize, f32)> {
        let tree = self.tree.as_ref()?;
        if !query.iter().all(|c| c.is_finite()) {
            return None;
        }
        let found = tree
            .query(&query)
            .nearest_one::<SquaredEuclidean<f32>>()
            .execute();
        let position = usize::try_from(found.item).ok()?;
        Some((*self.index.get(position)? as usize, found.distance))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn matches_brute_force() {
        let mut state = 12345u64;
        let mut next = || {
            state = state
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            (state >> 40) as f32 / (1u64 << 24) as f32 * 10.0
        };
        let points: Vec<[f32; 3]> = (0..2000).map(|_| [next(), next(), next()]).collect();
        let tree = KdTree::new(&points);
        for _ in 0..300 {
            let query = [next(), next(), next()];
            let (found, distance) = tree.nearest(query).unwrap();
            let brute = points
                .iter()
                .map(|p| {
                    (p[0] - query[0]).powi(2)
                        + (p[1] - query[1]).powi(2)
                        + (p[2] - query[2]).powi(2)
                })
                .fold(f32::INFINITY, f32::min);
            assert_eq!(distance, brute);
            let p = points[found];
            assert_eq!(
                (p[0] - query[0]).powi(2) + (p[1] - query[1]).powi(2) + (p[2] - query[2]).powi(2),
                brute
            );
        }
        assert!(KdTree::new(&[]).nearest([0.0; 3]).is_none());
    }

    #[test]
    fn hand_placed_points() {
        let tree = KdTree::new(&[[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 2.0, 0.0]]);
        assert_eq!(tree.nearest([0.9, 0.1, 0.0]).unwrap().0, 1);
        assert_eq!(tree.nearest([0.0, 1.6, 0.0]).unwrap().0, 2);
        let (index, distance) = tree.nearest([-1.0, 0.0, 0.0]).unwrap();
        assert_eq!((index, distance), (0, 1.0));
    }

    #[test]
    fn coplanar_and_repeated_points_find_a_nearest_at_the_least_distance() {
        // A floor at z = 0 on a 1 cm grid, every point twice (synthetic rooms have both).
        let mut points = Vec::new();
        for x in 0..60 {
            for y in 0..60 {
                let point = [x as f32 * 0.01, y as f32 * 0.01, 0.0];
                points.extend([point, point]);
            }
        }
        let tree = KdTree::new(&points);
        assert_eq!(tree.len(), 7200);
        let query = [0.101, 0.2, 0.5];
        let (index, distance) = tree.nearest(query).unwrap();
        // Nearest: grid point (10, 20), 0.5 m below the query and 1 mm aside.
        let expected = [10.0 * 0.01, 20.0 * 0.01, 0.0];
        assert_eq!(points[index], expected);
        let squared: f32 = (0..3).map(|i| (expected[i] - query[i]).powi(2)).sum();
        assert_eq!(distance, squared);
        assert!((distance - 0.250_001).abs() < 1e-5, "{distance}");
    }

    #[test]
    fn points_that_are_not_finite_are_never_nearest_and_keep_the_others_indices() {
        let tree = KdTree::new(&[
            [f32::NAN, 0.0, 0.0],
            [5.0, 0.0, 0.0],
            [f32::INFINITY, 0.0, 0.0],
            [0.0, 0.0, 1.0],
        ]);
        assert_eq!(tree.len(), 2);
        // (0, 0, 0): 1 m from point 3, 5 m from point 1.
        assert_eq!(tree.nearest([0.0, 0.0, 0.0]), Some((3, 1.0)));
        assert_eq!(tree.nearest([4.0, 0.0, 0.0]), Some((1, 1.0)));
        assert_eq!(tree.nearest([f32::NAN, 0.0, 0.0]), None);
        assert!(KdTree::new(&[[f32::NAN; 3]]).is_empty());
        assert_eq!(KdTree::new(&[[f32::NAN; 3]]).nearest([0.0; 3]), None);
    }
}
