//! DBSCAN (Ester et al., 1996) over 3D points. A point is a core point when at least
//! `min_points` points, itself included, lie within `eps`; clusters are the core points
//! reachable from each other plus their border points.
//!
//! The result is the classic sequential algorithm's, label for label: clusters are numbered
//! in order of their lowest-indexed core point, and a border point within reach of several
//! clusters takes the lowest-numbered one (the first whose expansion reaches it). It is
//! computed on a grid whose cells (edge eps * 0.577 < eps / sqrt 3) are small enough that any
//! two points of one cell are neighbours, so that:
//! - a cell holding `min_points` points is all core without a distance test, and other
//!   points stop counting neighbours at `min_points`;
//! - the core points of one cell are one cluster, and two cells are joined as soon as one
//!   pair of their core points is within `eps` (dense surfaces find one at the first try).
//!
//! On 1 cm voxels with a 10 cm radius this is what turns ~900 distance tests per point into a
//! handful.

use super::fast_hash::IntMap;
use super::union_find::UnionFind;
use super::voxel::{pack, unpack, voxel_of};

/// Cell edge as a fraction of eps: below 1/sqrt(3) = 0.57735 with room for rounding.
const CELL_FRACTION: f32 = 0.577;
/// Cells within eps of a point's cell: eps / (0.577 eps) < 2 cells along each axis.
const REACH: i32 = 2;

fn point(points_xyz: &[f32], i: usize) -> [f32; 3] {
    [
        points_xyz[3 * i],
        points_xyz[3 * i + 1],
        points_xyz[3 * i + 2],
    ]
}

fn distance_squared(p: [f32; 3], q: [f32; 3]) -> f32 {
    (p[0] - q[0]).powi(2) + (p[1] - q[1]).powi(2) + (p[2] - q[2]).powi(2)
}

/// Points grouped by grid cell: `order[start..end]` are the points of cell `c` when
/// `ranges[c] = (start, end)`.
struct Grid {
    keys: Vec<u64>,
    ranges: Vec<(u32, u32)>,
    order: Vec<u32>,
    cell_of_key: IntMap<u64, u32>,
    cell_of_point: Vec<u32>,
}

impl Grid {
    fn new(points_xyz: &[f32], side: f32) -> Self {
        let count = points_xyz.len() / 3;
        let point_keys: Vec<u64> = (0..count)
            .map(|i| pack(voxel_of(point(points_xyz, i), side)))
            .collect();
        let mut order: Vec<u32> = (0..count as u32).collect();
        order.sort_by_key(|&i| (point_keys[i as usize], i));
        let mut grid = Grid {
            keys: Vec::new(),
            ranges: Vec::new(),
            order,
            cell_of_key: IntMap::default(),
            cell_of_point: vec![0; count],
        };
        let mut start = 0;
        while start < count {
            let key = point_keys[grid.order[start] as usize];
            let mut end = start;
            while end < count && point_keys[grid.order[end] as usize] == key {
                grid.cell_of_point[grid.order[end] as usize] = grid.keys.len() as u32;
                end += 1;
            }
            grid.cell_of_key.insert(key, grid.keys.len() as u32);
            grid.keys.push(key);
            grid.ranges.push((start as u32, end as u32));
            start = end;
        }
        grid
    }

    fn members(&self, cell: u32) -> &[u32] {
        let (start, end) = self.ranges[cell as usize];
        &self.order[start as usize..end as usize]
    }

    /// The occupied cells within reach of `cell`, itself included.
    fn around(&self, cell: u32, out: &mut Vec<u32>) {
        out.clear();
        let centre = unpack(self.keys[cell as usize]);
        for dx in -REACH..=REACH {
            for dy in -REACH..=REACH {
                for dz in -REACH..=REACH {
                    let key = pack([centre[0] + dx, centre[1] + dy, centre[2] + dz]);
                    if let Some(&other) = self.cell_of_key.get(&key) {
                        out.push(other);
                    }
                }
            }
        }
    }
}

/// Cluster of each point (0, 1, ... in order of discovery), `None` for noise.
pub fn dbscan(points_xyz: &[f32], eps: f32, min_points: usize) -> Vec<Option<u32>> {
    let count = points_xyz.len() / 3;
    if !(eps > 0.0 && eps.is_finite()) {
        return sequential(points_xyz, eps, min_points);
    }
    let grid = Grid::new(points_xyz, eps * CELL_FRACTION);
    let eps_sq = eps * eps;
    let cells = grid.keys.len();
    let mut nearby = Vec::new();

    // Core points.
    let mut core = vec![false; count];
    for cell in 0..cells as u32 {
        let members = grid.members(cell);
        if members.len() >= min_points {
            for &i in members {
                core[i as usize] = true;
            }
            continue;
        }
        grid.around(cell, &mut nearby);
        for &i in members {
            let p = point(points_xyz, i as usize);
            let mut found = 0;
            'cells: for &other in &nearby {
                for &j in grid.members(other) {
                    if distance_squared(p, point(points_xyz, j as usize)) <= eps_sq {
                        found += 1;
                        if found >= min_points {
                            break 'cells;
                        }
                    }
                }
            }
            core[i as usize] = found >= min_points;
        }
    }

    // Clusters: cells holding core points, joined when two of their core points are within eps.
    let core_members: Vec<Vec<u32>> = (0..cells as u32)
        .map(|cell| {
            grid.members(cell)
                .iter()
                .copied()
                .filter(|&i| core[i as usize])
                .collect()
        })
        .collect();
    let mut joined = UnionFind::new(cells);
    for cell in 0..cells as u32 {
        if core_members[cell as usize].is_empty() {
            continue;
        }
        grid.around(cell, &mut nearby);
        for &other in &nearby {
            if other <= cell
                || core_members[other as usize].is_empty()
                || joined.find(cell as usize) == joined.find(other as usize)
            {
                continue;
            }
            let reachable = core_members[cell as usize].iter().any(|&i| {
                let p = point(points_xyz, i as usize);
                core_members[other as usize]
                    .iter()
                    .any(|&j| distance_squared(p, point(points_xyz, j as usize)) <= eps_sq)
            });
            if reachable {
                joined.union(cell as usize, other as usize);
            }
        }
    }
    // Number the clusters by their lowest-indexed core point.
    let mut lowest: IntMap<u64, u32> = IntMap::default();
    for i in (0..count).filter(|&i| core[i]) {
        let root = joined.find(grid.cell_of_point[i] as usize) as u64;
        lowest.entry(root).or_insert(i as u32);
    }
    let mut firsts: Vec<(u32, u64)> = lowest.iter().map(|(&root, &i)| (i, root)).collect();
    firsts.sort_unstable();
    let cluster_of_root: IntMap<u64, u32> = firsts
        .iter()
        .enumerate()
        .map(|(cluster, &(_, root))| (root, cluster as u32))
        .collect();
    let cluster_of_cell: Vec<Option<u32>> = (0..cells)
        .map(|cell| {
            (!core_members[cell].is_empty()).then(|| cluster_of_root[&(joined.find(cell) as u64)])
        })
        .collect();

    // Labels: core points their cell's cluster, border points the lowest cluster in reach.
    let mut labels = vec![None; count];
    for cell in 0..cells as u32 {
        let members = grid.members(cell);
        let own = cluster_of_cell[cell as usize];
        if members.iter().all(|&i| core[i as usize]) {
            for &i in members {
                labels[i as usize] = own;
            }
            continue;
        }
        grid.around(cell, &mut nearby);
        for &i in members {
            if core[i as usize] {
                labels[i as usize] = own;
                continue;
            }
            let p = point(points_xyz, i as usize);
            let mut best: Option<u32> = None;
            for &other in &nearby {
                let Some(cluster) = cluster_of_cell[other as usize] else {
                    continue;
                };
                if best.is_some_and(|b| b <= cluster) {
                    continue;
                }
                let reached = core_members[other as usize]
                    .iter()
                    .any(|&j| distance_squared(p, point(points_xyz, j as usize)) <= eps_sq);
                if reached {
                    best = Some(cluster);
                }
            }
            labels[i as usize] = best;
        }
    }
    labels
}

/// The textbook sequential algorithm over a grid of cell edge `eps`: the definition the fast
/// path must reproduce, and the fallback for an `eps` that cannot size a grid.
pub fn sequential(points_xyz: &[f32], eps: f32, min_points: usize) -> Vec<Option<u32>> {
    let count = points_xyz.len() / 3;
    let cell_of = |p: [f32; 3]| {
        [
            (p[0] / eps).floor() as i32,
            (p[1] / eps).floor() as i32,
            (p[2] / eps).floor() as i32,
        ]
    };
    let mut grid: std::collections::HashMap<[i32; 3], Vec<u32>> = std::collections::HashMap::new();
    for i in 0..count {
        grid.entry(cell_of(point(points_xyz, i)))
            .or_default()
            .push(i as u32);
    }
    let eps_sq = eps * eps;
    let neighbours = |i: usize, out: &mut Vec<u32>| {
        out.clear();
        let p = point(points_xyz, i);
        let cell = cell_of(p);
        for dx in -1..=1 {
            for dy in -1..=1 {
                for dz in -1..=1 {
                    let key = [cell[0] + dx, cell[1] + dy, cell[2] + dz];
                    let Some(members) = grid.get(&key) else {
                        continue;
                    };
                    for &j in members {
                        if distance_squared(p, point(points_xyz, j as usize)) <= eps_sq {
                            out.push(j);
                        }
                    }
                }
            }
        }
    };
    const UNVISITED: i64 = -2;
    const NOISE: i64 = -1;
    let mut label = vec![UNVISITED; count];
    let mut next_cluster = 0i64;
    let mut found = Vec::new();
    let mut queue = Vec::new();
    for start in 0..count {
        if label[start] != UNVISITED {
            continue;
        }
        neighbours(start, &mut found);
        if found.len() < min_points {
            label[start] = NOISE;
            continue;
        }
        let cluster = next_cluster;
        next_cluster += 1;
        label[start] = cluster;
        queue.clear();
        queue.extend(found.iter().copied());
        while let Some(j) = queue.pop() {
            let j = j as usize;
            if label[j] == NOISE {
                // A border point: reachable, but not core.
                label[j] = cluster;
            }
            if label[j] != UNVISITED {
                continue;
            }
            label[j] = cluster;
            neighbours(j, &mut found);
            if found.len() >= min_points {
                queue.extend(found.iter().copied().filter(|&k| {
                    let l = label[k as usize];
                    l == UNVISITED || l == NOISE
                }));
            }
        }
    }
    label
        .into_iter()
        .map(|l| (l >= 0).then_some(l as u32))
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn two_separated_clusters_and_noise() {
        // Cluster A: 4 points within 0.1 of each other around the origin; cluster B: 4 points
        // around x = 5; one point far from both. eps = 0.2, min_points = 3.
        let points = [
            0.0, 0.0, 0.0, //
            0.1, 0.0, 0.0, //
            0.0, 0.1, 0.0, //
            0.1, 0.1, 0.0, //
            5.0, 0.0, 0.0, //
            5.1, 0.0, 0.0, //
            5.0, 0.0, 0.1, //
            5.1, 0.0, 0.1, //
            2.5, 2.5, 2.5, //
        ];
        let labels = dbscan(&points, 0.2, 3);
        assert_eq!(&labels[0..4], &[Some(0); 4]);
        assert_eq!(&labels[4..8], &[Some(1); 4]);
        assert_eq!(labels[8], None);
    }

    #[test]
    fn border_points_join_but_do_not_extend() {
        // Points on a line 0.15 apart with eps 0.2 and min_points 3: the points at 0.15 and
        // 0.3 are core (themselves and two neighbours); 0.0 and 0.45 have one neighbour each,
        // so they are border points of that cluster; the point at 1.0 is 0.55 away: noise.
        let points = [
            0.0, 0.0, 0.0, 0.15, 0.0, 0.0, 0.3, 0.0, 0.0, 0.45, 0.0, 0.0, 1.0, 0.0, 0.0,
        ];
        let labels = dbscan(&points, 0.2, 3);
        assert_eq!(labels, vec![Some(0), Some(0), Some(0), Some(0), None]);
    }

    #[test]
    fn min_points_counts_the_point_itself() {
        let points = [0.0, 0.0, 0.0, 0.1, 0.0, 0.0];
        assert_eq!(dbscan(&points, 0.2, 2), vec![Some(0), Some(0)]);
        assert_eq!(dbscan(&points, 0.2, 3), vec![None, None]);
    }

    /// Points on jittered surfaces and in loose clumps, with gaps near eps, so that core,
    /// border and noise points and clusters joined through single pairs all occur.
    fn cloud(seed: u64, count: usize) -> Vec<f32> {
        let mut state = seed;
        let mut unit = || {
            state = state
                .wrapping_mul(6_364_136_223_846_793_005)
                .wrapping_add(1_442_695_040_888_963_407);
            (state >> 40) as f32 / (1u64 << 24) as f32
        };
        let mut points = Vec::with_capacity(3 * count);
        for i in 0..count {
            let (x, y, z) = match i % 4 {
                0 => (unit() * 0.6, unit() * 0.6, 0.01 * unit()),
                1 => (0.65 + unit() * 0.3, unit() * 0.5, 0.3 * unit()),
                2 => (unit() * 1.5, 0.8 + 0.05 * unit(), unit()),
                _ => (2.0 * unit() - 0.5, 2.0 * unit() - 0.5, 2.0 * unit() - 0.5),
            };
            points.extend_from_slice(&[x, y, z]);
        }
        points
    }

    #[test]
    fn the_grid_path_reproduces_the_sequential_algorithm() {
        for (seed, count, eps, min_points) in [
            (1, 400, 0.1, 10),
            (2, 1500, 0.05, 4),
            (3, 800, 0.1, 1),
            (4, 2000, 0.08, 25),
            (5, 300, 0.3, 6),
        ] {
            let points = cloud(seed, count);
            let expected = sequential(&points, eps, min_points);
            let clusters = expected.iter().flatten().max().map_or(0, |&m| m + 1);
            let noise = expected.iter().filter(|l| l.is_none()).count();
            // The case must exercise several clusters and some noise to prove anything.
            assert!(clusters >= 2 || noise > 0, "seed {seed}: degenerate case");
            assert_eq!(dbscan(&points, eps, min_points), expected, "seed {seed}");
        }
    }

    #[test]
    fn a_border_point_between_two_clusters_takes_the_first() {
        // Clumps of 4 points at x = 1.0..1.09 and x = -0.09..0.0, a lone point at x = 0.5:
        // within eps = 0.52 of one point of each clump (0.5 away; the next are 0.53 away), so
        // it has 3 neighbours with itself, under min_points 4: a border point of both
        // clusters. It takes cluster 0, the one whose first core point comes first.
        let points = [
            1.0, 0.0, 0.0, 1.03, 0.0, 0.0, 1.06, 0.0, 0.0, 1.09, 0.0, 0.0, //
            -0.09, 0.0, 0.0, -0.06, 0.0, 0.0, -0.03, 0.0, 0.0, 0.0, 0.0, 0.0, //
            0.5, 0.0, 0.0,
        ];
        let labels = dbscan(&points, 0.52, 4);
        assert_eq!(labels, sequential(&points, 0.52, 4));
        assert_eq!(&labels[0..4], &[Some(0); 4]);
        assert_eq!(&labels[4..8], &[Some(1); 4]);
        assert_eq!(labels[8], Some(0));
    }
}
