//! A static 3D k-d tree for nearest-neighbour queries (ground-truth label transfer).

/// Points split at the median along the widest axis, stored implicitly in one permuted array.
pub struct KdTree {
    points: Vec<[f32; 3]>,
    /// Original index of each stored point.
    index: Vec<u32>,
    /// Split axis of each node (the node's point is the median of its range).
    axis: Vec<u8>,
}

impl KdTree {
    pub fn new(points: &[[f32; 3]]) -> Self {
        let mut order: Vec<u32> = (0..points.len() as u32).collect();
        let mut axis = vec![0u8; points.len()];
        build(points, &mut order, &mut axis, 0);
        Self {
            points: order.iter().map(|&i| points[i as usize]).collect(),
            index: order,
            axis,
        }
    }

    pub fn len(&self) -> usize {
        self.points.len()
    }

    pub fn is_empty(&self) -> bool {
        self.points.is_empty()
    }

    /// Index (into the points given to `new`) of the nearest point and its squared distance.
    pub fn nearest(&self, query: [f32; 3]) -> Option<(usize, f32)> {
        if self.points.is_empty() {
            return None;
        }
        let mut best = (usize::MAX, f32::INFINITY);
        self.search(0, self.points.len(), query, &mut best);
        Some((self.index[best.0] as usize, best.1))
    }

    fn search(&self, start: usize, end: usize, query: [f32; 3], best: &mut (usize, f32)) {
        if start >= end {
            return;
        }
        let middle = (start + end) / 2;
        let point = self.points[middle];
        let d = (point[0] - query[0]).powi(2)
            + (point[1] - query[1]).powi(2)
            + (point[2] - query[2]).powi(2);
        if d < best.1 {
            *best = (middle, d);
        }
        let axis = self.axis[middle] as usize;
        let delta = query[axis] - point[axis];
        let (near, far) = if delta < 0.0 {
            ((start, middle), (middle + 1, end))
        } else {
            ((middle + 1, end), (start, middle))
        };
        self.search(near.0, near.1, query, best);
        if delta * delta < best.1 {
            self.search(far.0, far.1, query, best);
        }
    }
}

fn build(points: &[[f32; 3]], order: &mut [u32], axis_of: &mut [u8], offset: usize) {
    // A leaf keeps axis 0; an empty range owns no slot (its offset belongs to a neighbour).
    if order.len() <= 1 {
        return;
    }
    let mut low = [f32::INFINITY; 3];
    let mut high = [f32::NEG_INFINITY; 3];
    for &i in order.iter() {
        for a in 0..3 {
            low[a] = low[a].min(points[i as usize][a]);
            high[a] = high[a].max(points[i as usize][a]);
        }
    }
    let axis = (0..3)
        .max_by(|&a, &b| (high[a] - low[a]).total_cmp(&(high[b] - low[b])))
        .unwrap_or(0);
    let middle = order.len() / 2;
    order.select_nth_unstable_by(middle, |&x, &y| {
        points[x as usize][axis].total_cmp(&points[y as usize][axis])
    });
    axis_of[offset + middle] = axis as u8;
    let (left, right) = order.split_at_mut(middle);
    build(points, left, axis_of, offset);
    build(points, &mut right[1..], axis_of, offset + middle + 1);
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
}
