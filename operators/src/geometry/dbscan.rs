//! DBSCAN (Ester et al., 1996) over 3D points with a uniform grid index of cell size `eps`.
//! A point is a core point when at least `min_points` points, itself included, lie within
//! `eps`; clusters are the core points reachable from each other plus their border points.

use std::collections::HashMap;

/// Cluster of each point (0, 1, ... in order of discovery), `None` for noise.
pub fn dbscan(points_xyz: &[f32], eps: f32, min_points: usize) -> Vec<Option<u32>> {
    let count = points_xyz.len() / 3;
    let point = |i: usize| {
        [
            points_xyz[3 * i],
            points_xyz[3 * i + 1],
            points_xyz[3 * i + 2],
        ]
    };
    let cell_of = |p: [f32; 3]| {
        [
            (p[0] / eps).floor() as i32,
            (p[1] / eps).floor() as i32,
            (p[2] / eps).floor() as i32,
        ]
    };
    let mut grid: HashMap<[i32; 3], Vec<u32>> = HashMap::new();
    for i in 0..count {
        grid.entry(cell_of(point(i))).or_default().push(i as u32);
    }
    let eps_sq = eps * eps;
    let neighbours = |i: usize, out: &mut Vec<u32>| {
        out.clear();
        let p = point(i);
        let cell = cell_of(p);
        for dx in -1..=1 {
            for dy in -1..=1 {
                for dz in -1..=1 {
                    let key = [cell[0] + dx, cell[1] + dy, cell[2] + dz];
                    let Some(members) = grid.get(&key) else {
                        continue;
                    };
                    for &j in members {
                        let q = point(j as usize);
                        let d =
                            (p[0] - q[0]).powi(2) + (p[1] - q[1]).powi(2) + (p[2] - q[2]).powi(2);
                        if d <= eps_sq {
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
}
