//! Distance from points to a triangle mesh, through a uniform grid of triangles.

use std::collections::HashMap;

type V = [f32; 3];

fn sub(a: V, b: V) -> V {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}
fn dot(a: V, b: V) -> f32 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}
fn add_scaled(a: V, b: V, s: f32) -> V {
    [a[0] + b[0] * s, a[1] + b[1] * s, a[2] + b[2] * s]
}

/// The closest point to `p` on triangle (a, b, c), by the Voronoi regions of the triangle
/// (Ericson, Real-Time Collision Detection, 5.1.5).
pub fn closest_point_on_triangle(p: V, a: V, b: V, c: V) -> V {
    let ab = sub(b, a);
    let ac = sub(c, a);
    let ap = sub(p, a);
    let d1 = dot(ab, ap);
    let d2 = dot(ac, ap);
    if d1 <= 0.0 && d2 <= 0.0 {
        return a;
    }
    let bp = sub(p, b);
    let d3 = dot(ab, bp);
    let d4 = dot(ac, bp);
    if d3 >= 0.0 && d4 <= d3 {
        return b;
    }
    let vc = d1 * d4 - d3 * d2;
    if vc <= 0.0 && d1 >= 0.0 && d3 <= 0.0 {
        return add_scaled(a, ab, d1 / (d1 - d3));
    }
    let cp = sub(p, c);
    let d5 = dot(ab, cp);
    let d6 = dot(ac, cp);
    if d6 >= 0.0 && d5 <= d6 {
        return c;
    }
    let vb = d5 * d2 - d1 * d6;
    if vb <= 0.0 && d2 >= 0.0 && d6 <= 0.0 {
        return add_scaled(a, ac, d2 / (d2 - d6));
    }
    let va = d3 * d6 - d5 * d4;
    if va <= 0.0 && (d4 - d3) >= 0.0 && (d5 - d6) >= 0.0 {
        let w = (d4 - d3) / ((d4 - d3) + (d5 - d6));
        return add_scaled(b, sub(c, b), w);
    }
    let denom = 1.0 / (va + vb + vc);
    let v = vb * denom;
    let w = vc * denom;
    add_scaled(add_scaled(a, ab, v), ac, w)
}

/// Triangles bucketed by grid cell; each triangle is listed in every cell that its box,
/// grown by `reach`, touches, so a query finds every triangle within `reach`.
pub struct MeshIndex {
    vertices: Vec<V>,
    triangles: Vec<[u32; 3]>,
    cells: HashMap<[i32; 3], Vec<u32>>,
    cell: f32,
    reach: f32,
}

impl MeshIndex {
    pub fn new(vertices: Vec<V>, triangles: Vec<[u32; 3]>, cell: f32, reach: f32) -> Self {
        let mut cells: HashMap<[i32; 3], Vec<u32>> = HashMap::new();
        for (t, tri) in triangles.iter().enumerate() {
            let corners = tri.map(|i| vertices[i as usize]);
            let low: Vec<i32> = (0..3)
                .map(|a| {
                    ((corners.iter().map(|c| c[a]).fold(f32::INFINITY, f32::min) - reach) / cell)
                        .floor() as i32
                })
                .collect();
            let high: Vec<i32> = (0..3)
                .map(|a| {
                    ((corners
                        .iter()
                        .map(|c| c[a])
                        .fold(f32::NEG_INFINITY, f32::max)
                        + reach)
                        / cell)
                        .floor() as i32
                })
                .collect();
            for x in low[0]..=high[0] {
                for y in low[1]..=high[1] {
                    for z in low[2]..=high[2] {
                        cells.entry([x, y, z]).or_default().push(t as u32);
                    }
                }
            }
        }
        Self {
            vertices,
            triangles,
            cells,
            cell,
            reach,
        }
    }

    /// Distance from `p` to the mesh, capped at `reach`.
    pub fn distance(&self, p: V) -> f32 {
        let key = [
            (p[0] / self.cell).floor() as i32,
            (p[1] / self.cell).floor() as i32,
            (p[2] / self.cell).floor() as i32,
        ];
        let mut best = self.reach;
        if let Some(list) = self.cells.get(&key) {
            for &t in list {
                let [a, b, c] = self.triangles[t as usize].map(|i| self.vertices[i as usize]);
                let q = closest_point_on_triangle(p, a, b, c);
                let d = dot(sub(p, q), sub(p, q)).sqrt();
                best = best.min(d);
            }
        }
        best
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn closest_points_in_each_region() {
        let (a, b, c) = ([0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]);
        // Above the face: straight down.
        assert_eq!(
            closest_point_on_triangle([0.25, 0.25, 2.0], a, b, c),
            [0.25, 0.25, 0.0]
        );
        // Beyond vertex a.
        assert_eq!(closest_point_on_triangle([-1.0, -1.0, 0.0], a, b, c), a);
        // Beyond edge ab.
        assert_eq!(
            closest_point_on_triangle([0.5, -3.0, 1.0], a, b, c),
            [0.5, 0.0, 0.0]
        );
        // Beyond the hypotenuse bc: (1, 1, 0) projects to (0.5, 0.5, 0).
        assert_eq!(
            closest_point_on_triangle([1.0, 1.0, 0.0], a, b, c),
            [0.5, 0.5, 0.0]
        );
    }
}
