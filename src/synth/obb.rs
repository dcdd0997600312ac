//! Oriented boxes turned about the vertical axis: the parts of the Sr3D layout's objects.

/// A box whose horizontal axes are `axis()` (half-size `half[0]`) and that axis turned 90
/// degrees counter-clockwise (`half[1]`), standing from `z[0]` to `z[1]`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Obb {
    pub centre: [f32; 2],
    pub half: [f32; 2],
    /// Radians counter-clockwise from +x of the first axis.
    pub yaw: f32,
    pub z: [f32; 2],
}

pub fn rotate(v: [f32; 2], radians: f32) -> [f32; 2] {
    let (s, c) = radians.sin_cos();
    [v[0] * c - v[1] * s, v[0] * s + v[1] * c]
}

pub fn dot(a: [f32; 2], b: [f32; 2]) -> f32 {
    a[0] * b[0] + a[1] * b[1]
}

impl Obb {
    pub fn axes(&self) -> [[f32; 2]; 2] {
        let (s, c) = self.yaw.sin_cos();
        [[c, s], [-s, c]]
    }

    /// The four footprint corners, counter-clockwise.
    pub fn corners(&self) -> [[f32; 2]; 4] {
        let [a, b] = self.axes();
        let [h0, h1] = self.half;
        [(-1.0, -1.0), (1.0, -1.0), (1.0, 1.0), (-1.0, 1.0)].map(|(i, j)| {
            [
                self.centre[0] + i * h0 * a[0] + j * h1 * b[0],
                self.centre[1] + i * h0 * a[1] + j * h1 * b[1],
            ]
        })
    }

    /// The box turned about the origin by `radians`.
    pub fn turned(&self, radians: f32) -> Obb {
        Obb {
            centre: rotate(self.centre, radians),
            yaw: self.yaw + radians,
            ..*self
        }
    }

    /// Axis-aligned bounds `(min, max)` in 3D.
    pub fn aabb(&self) -> ([f32; 3], [f32; 3]) {
        let corners = self.corners();
        let mut min = [f32::INFINITY, f32::INFINITY, self.z[0]];
        let mut max = [f32::NEG_INFINITY, f32::NEG_INFINITY, self.z[1]];
        for c in corners {
            for k in 0..2 {
                min[k] = min[k].min(c[k]);
                max[k] = max[k].max(c[k]);
            }
        }
        (min, max)
    }

    /// Whether the footprints, each grown by `margin`, overlap (separating axes).
    pub fn overlaps(&self, other: &Obb, margin: f32) -> bool {
        let grown = |o: &Obb| Obb {
            half: [o.half[0] + margin / 2.0, o.half[1] + margin / 2.0],
            ..*o
        };
        let (a, b) = (grown(self), grown(other));
        let (ca, cb) = (a.corners(), b.corners());
        a.axes().iter().chain(b.axes().iter()).all(|axis| {
            let span = |cs: &[[f32; 2]; 4]| {
                cs.iter()
                    .fold((f32::INFINITY, f32::NEG_INFINITY), |(lo, hi), c| {
                        let p = dot(*c, *axis);
                        (lo.min(p), hi.max(p))
                    })
            };
            let (sa, sb) = (span(&ca), span(&cb));
            sa.0 < sb.1 && sb.0 < sa.1
        })
    }

    /// Points on the top and four side faces (`with_bottom`: also the bottom), one per cell
    /// centre of a grid of cells at most `spacing` wide.
    pub fn surface_points(&self, spacing: f32, with_bottom: bool) -> Vec<[f32; 3]> {
        let [a, b] = self.axes();
        let size = [
            2.0 * self.half[0],
            2.0 * self.half[1],
            self.z[1] - self.z[0],
        ];
        let steps = |length: f32| ((length / spacing).ceil() as usize).max(1);
        let at = |u: f32, v: f32, z: f32| {
            [
                self.centre[0] + (u - self.half[0]) * a[0] + (v - self.half[1]) * b[0],
                self.centre[1] + (u - self.half[0]) * a[1] + (v - self.half[1]) * b[1],
                self.z[0] + z,
            ]
        };
        let grid = |la: f32, lb: f32| {
            let (na, nb) = (steps(la), steps(lb));
            (0..na).flat_map(move |i| {
                (0..nb).map(move |j| {
                    (
                        (i as f32 + 0.5) * la / na as f32,
                        (j as f32 + 0.5) * lb / nb as f32,
                    )
                })
            })
        };
        let mut points = Vec::new();
        let mut heights = vec![size[2]];
        if with_bottom {
            heights.push(0.0);
        }
        for z in heights {
            points.extend(grid(size[0], size[1]).map(|(u, v)| at(u, v, z)));
        }
        for u in [0.0, size[0]] {
            points.extend(grid(size[1], size[2]).map(|(v, z)| at(u, v, z)));
        }
        for v in [0.0, size[1]] {
            points.extend(grid(size[0], size[2]).map(|(u, z)| at(u, v, z)));
        }
        points
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn unit(yaw_deg: f32) -> Obb {
        Obb {
            centre: [0.0, 0.0],
            half: [1.0, 0.5],
            yaw: yaw_deg.to_radians(),
            z: [0.0, 1.0],
        }
    }

    #[test]
    fn corners_of_a_quarter_turned_box() {
        // Turned 90 degrees: the long axis runs along y, corners at (+-0.5, +-1).
        let c = unit(90.0).corners();
        assert!(
            (c[0][0] - 0.5).abs() < 1e-6 && (c[0][1] + 1.0).abs() < 1e-6,
            "{c:?}"
        );
        let (min, max) = unit(90.0).aabb();
        assert!((min[0] + 0.5).abs() < 1e-6 && (max[1] - 1.0).abs() < 1e-6);
    }

    #[test]
    fn separating_axes_see_the_gap_between_diamonds() {
        // Two 2 x 1 boxes turned 45 degrees, centres 2 m apart along x. Along their first
        // axis (1, 1)/sqrt 2 the centres are 1.414 apart against a reach of 1 + 1: overlap.
        // Along their second axis (-1, 1)/sqrt 2: 1.414 apart against 0.5 + 0.5: separated.
        let a = unit(45.0);
        let b = Obb {
            centre: [2.0, 0.0],
            ..a
        };
        assert!(!a.overlaps(&b, 0.0));
        // Grown by 0.9 (0.45 each side): 0.95 + 0.95 > 1.414.
        assert!(a.overlaps(&b, 0.9));
    }

    #[test]
    fn surface_points_cover_top_and_sides() {
        // A 1 x 1 x 1 cube at spacing 0.5: 4 points per face, top + 4 sides = 20.
        let cube = Obb {
            centre: [0.5, 0.5],
            half: [0.5, 0.5],
            yaw: 0.0,
            z: [0.0, 1.0],
        };
        let points = cube.surface_points(0.5, false);
        assert_eq!(points.len(), 20);
        assert!(points.contains(&[0.25, 0.25, 1.0]));
        assert!(points.contains(&[0.0, 0.25, 0.75]));
        assert_eq!(cube.surface_points(0.5, true).len(), 24);
    }
}
