//! Graph-based segmentation (Felzenszwalb & Huttenlocher, 2004) on a weighted grid graph.

use core3d_geometry::union_find::UnionFind;

/// An edge between grid cells `a` and `b`.
#[derive(Clone, Copy, Debug)]
pub struct Edge {
    pub a: u32,
    pub b: u32,
    pub weight: f32,
}

/// Segments `cell_count` cells joined by `edges`: two components merge when the edge between
/// them is no heavier than either's internal difference plus `k / size`. Components smaller
/// than `min_size` are then merged into their lightest-edge neighbour. Returns a component
/// label per cell.
pub fn segment(cell_count: usize, edges: &mut [Edge], k: f32, min_size: usize) -> Vec<u32> {
    edges.sort_unstable_by(|x, y| x.weight.total_cmp(&y.weight));
    let mut sets = UnionFind::new(cell_count);
    let mut threshold = vec![k; cell_count];
    for edge in edges.iter() {
        let (ra, rb) = (sets.find(edge.a as usize), sets.find(edge.b as usize));
        if ra == rb {
            continue;
        }
        if edge.weight <= threshold[ra] && edge.weight <= threshold[rb] {
            let root = sets.union(ra, rb);
            threshold[root] = edge.weight + k / sets.set_size(root) as f32;
        }
    }
    for edge in edges.iter() {
        let (ra, rb) = (sets.find(edge.a as usize), sets.find(edge.b as usize));
        if ra != rb && (sets.set_size(ra) < min_size || sets.set_size(rb) < min_size) {
            sets.union(ra, rb);
        }
    }
    (0..cell_count).map(|cell| sets.find(cell) as u32).collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_heavy_edge_separates_two_uniform_runs() {
        // Cells 0..4 and 4..8 on a line, light edges inside each run, one heavy edge between.
        let mut edges: Vec<Edge> = (0..7)
            .map(|i| Edge {
                a: i,
                b: i + 1,
                weight: if i == 3 { 10.0 } else { 0.01 },
            })
            .collect();
        let labels = segment(8, &mut edges, 1.0, 1);
        assert!(labels[0..4].iter().all(|&l| l == labels[0]));
        assert!(labels[4..8].iter().all(|&l| l == labels[4]));
        assert_ne!(labels[0], labels[4]);
    }

    #[test]
    fn small_components_are_absorbed() {
        let mut edges = vec![
            Edge {
                a: 0,
                b: 1,
                weight: 0.0,
            },
            Edge {
                a: 1,
                b: 2,
                weight: 0.0,
            },
            Edge {
                a: 2,
                b: 3,
                weight: 50.0,
            },
        ];
        let labels = segment(4, &mut edges, 1.0, 2);
        assert_eq!(labels[3], labels[0]);
    }
}
