//! The learning-free mask generator: a grid graph over (downsampled) pixels whose edge weights
//! combine depth discontinuity, normal change and colour difference, segmented by
//! Felzenszwalb-Huttenlocher. Large smooth surfaces (walls, tables) become one mask each;
//! objects standing in front of them separate at depth edges.

use super::felzenszwalb::{segment, Edge};
use core3d_api::{
    require_at_least_one, require_non_negative, require_positive, valid_depth, BuildContext, Frame,
    Mask, NodeInstance, OperatorError, ParamDocs, ParamProblem, Params,
};
use nalgebra::Vector3;
use serde::{Deserialize, Serialize};

#[derive(Clone, Debug, Serialize, Deserialize, ParamDocs)]
#[serde(default, deny_unknown_fields)]
pub struct GeometricParams {
    /// segment every stride-th pixel in x and y (each cell stands for a stride x stride block)
    pub stride: u32,
    /// Felzenszwalb scale: larger values give larger segments
    pub k: f32,
    /// weight of the RGB distance (0..1 after scaling) in an edge
    pub color_weight: f32,
    /// weight of the normal change 1 - cos(angle) in an edge
    pub normal_weight: f32,
    /// weight of the relative depth step, in units of depth_jump
    pub depth_weight: f32,
    /// relative depth step |z1 - z2| / min(z1, z2) beyond which two cells are never joined
    pub depth_jump: f32,
    /// segments of fewer cells are merged into a neighbour
    pub min_cells: usize,
    /// masks of fewer pixels are dropped
    pub min_area: u32,
}

impl Default for GeometricParams {
    fn default() -> Self {
        Self {
            stride: 2,
            k: 0.8,
            color_weight: 1.0,
            normal_weight: 1.5,
            depth_weight: 1.0,
            depth_jump: 0.04,
            min_cells: 100,
            min_area: 400,
        }
    }
}

impl Params for GeometricParams {
    fn check(&self) -> Vec<ParamProblem> {
        let mut problems = Vec::new();
        require_at_least_one(&mut problems, "stride", self.stride as u64);
        require_positive(&mut problems, "k", self.k as f64);
        require_positive(&mut problems, "depth_jump", self.depth_jump as f64);
        for (name, weight) in [
            ("color_weight", self.color_weight),
            ("normal_weight", self.normal_weight),
            ("depth_weight", self.depth_weight),
        ] {
            require_non_negative(&mut problems, name, weight as f64);
        }
        problems
    }
}

pub fn build(
    params: GeometricParams,
    context: &BuildContext,
) -> Result<NodeInstance, OperatorError> {
    super::frame_masks_node(GeometricMasks { params }, context)
}

struct GeometricMasks {
    params: GeometricParams,
}

/// The downsampled grid: per cell, a camera-frame point (if depth is valid), a normal and a
/// mean colour.
struct Grid {
    width: usize,
    height: usize,
    points: Vec<Option<Vector3<f32>>>,
    normals: Vec<Option<Vector3<f32>>>,
    colors: Vec<[f32; 3]>,
}

/// Normals use only neighbours on the same surface (relative depth step within `depth_jump`),
/// so cells along a depth edge do not get tilted normals.
fn build_grid(frame: &Frame, stride: u32, depth_jump: f32) -> Grid {
    let width = frame.width.div_ceil(stride) as usize;
    let height = frame.height.div_ceil(stride) as usize;
    let mut points = Vec::with_capacity(width * height);
    let mut colors = Vec::with_capacity(width * height);
    for gy in 0..height as u32 {
        for gx in 0..width as u32 {
            let (x0, y0) = (gx * stride, gy * stride);
            let (x1, y1) = (
                (x0 + stride).min(frame.width),
                (y0 + stride).min(frame.height),
            );
            let mut sum = [0.0f32; 3];
            for y in y0..y1 {
                for x in x0..x1 {
                    let rgb = frame.rgb_at(x, y);
                    for c in 0..3 {
                        sum[c] += rgb[c] as f32;
                    }
                }
            }
            let n = ((x1 - x0) * (y1 - y0)) as f32;
            colors.push([sum[0] / n, sum[1] / n, sum[2] / n]);
            let (cx, cy) = ((x0 + x1 - 1) / 2, (y0 + y1 - 1) / 2);
            let depth = frame.depth_at(cx, cy);
            points.push(valid_depth(depth).then(|| {
                frame
                    .intrinsics
                    .back_project(cx as f64, cy as f64, depth as f64)
                    .cast::<f32>()
            }));
        }
    }
    let at = |x: usize, y: usize| points[y * width + x];
    let near = |centre: Vector3<f32>, other: Option<Vector3<f32>>| {
        other.filter(|p| (p.z - centre.z).abs() / p.z.min(centre.z) <= depth_jump)
    };
    let mut normals = Vec::with_capacity(width * height);
    for y in 0..height {
        for x in 0..width {
            let normal = (|| {
                let centre = at(x, y)?;
                let left = near(centre, if x > 0 { at(x - 1, y) } else { None }).unwrap_or(centre);
                let right =
                    near(centre, if x + 1 < width { at(x + 1, y) } else { None }).unwrap_or(centre);
                let up = near(centre, if y > 0 { at(x, y - 1) } else { None }).unwrap_or(centre);
                let down = near(centre, if y + 1 < height { at(x, y + 1) } else { None })
                    .unwrap_or(centre);
                let normal = (right - left).cross(&(down - up));
                let length = normal.norm();
                if length <= f32::EPSILON {
                    return None;
                }
                let normal = normal / length;
                // Face the camera, so that both sides of a thin surface agree.
                Some(if normal.dot(&centre) > 0.0 {
                    -normal
                } else {
                    normal
                })
            })();
            normals.push(normal);
        }
    }
    Grid {
        width,
        height,
        points,
        normals,
        colors,
    }
}

impl GeometricMasks {
    fn edge_weight(&self, grid: &Grid, a: usize, b: usize) -> Option<f32> {
        let (pa, pb) = (grid.points[a]?, grid.points[b]?);
        let p = &self.params;
        let relative_step = (pa.z - pb.z).abs() / pa.z.min(pb.z);
        if relative_step > p.depth_jump {
            return None;
        }
        let (ca, cb) = (grid.colors[a], grid.colors[b]);
        let color = ((ca[0] - cb[0]).powi(2) + (ca[1] - cb[1]).powi(2) + (ca[2] - cb[2]).powi(2))
            .sqrt()
            / (255.0 * 3f32.sqrt());
        let normal = match (grid.normals[a], grid.normals[b]) {
            (Some(na), Some(nb)) => 1.0 - na.dot(&nb).clamp(-1.0, 1.0),
            _ => 0.0,
        };
        Some(
            p.color_weight * color
                + p.normal_weight * normal
                + p.depth_weight * relative_step / p.depth_jump,
        )
    }

    fn masks(&self, frame: &Frame) -> Vec<Mask> {
        let stride = self.params.stride;
        let grid = build_grid(frame, stride, self.params.depth_jump);
        let mut edges = Vec::with_capacity(grid.width * grid.height * 2);
        for y in 0..grid.height {
            for x in 0..grid.width {
                let a = y * grid.width + x;
                let mut link = |b: usize| {
                    if let Some(weight) = self.edge_weight(&grid, a, b) {
                        edges.push(Edge {
                            a: a as u32,
                            b: b as u32,
                            weight,
                        });
                    }
                };
                if x + 1 < grid.width {
                    link(a + 1);
                }
                if y + 1 < grid.height {
                    link(a + grid.width);
                }
            }
        }
        let labels = segment(
            grid.width * grid.height,
            &mut edges,
            self.params.k,
            self.params.min_cells,
        );
        // Pixels per component, at full resolution.
        let mut slot_of_label: std::collections::HashMap<u32, usize> = Default::default();
        let mut pixels: Vec<Vec<(u32, u32)>> = Vec::new();
        for y in 0..frame.height {
            for x in 0..frame.width {
                let cell = (y / stride) as usize * grid.width + (x / stride) as usize;
                if grid.points[cell].is_none() {
                    continue;
                }
                let slot = *slot_of_label.entry(labels[cell]).or_insert_with(|| {
                    pixels.push(Vec::new());
                    pixels.len() - 1
                });
                pixels[slot].push((x, y));
            }
        }
        super::region_masks(&pixels, self.params.min_area)
    }
}

impl super::FrameMasks for GeometricMasks {
    fn masks(&self, frame: &Frame) -> Vec<Mask> {
        GeometricMasks::masks(self, frame)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use core3d_api::{F32Array, Intrinsics};

    /// A 40x40 frame: a wall at 3 m with a box at 1.5 m in its centre (x, y in 10..30).
    fn box_in_front_of_wall() -> Frame {
        let (w, h) = (40u32, 40u32);
        let mut depth = vec![3.0f32; (w * h) as usize];
        let mut rgb = vec![200u8; (w * h * 3) as usize];
        for y in 10..30 {
            for x in 10..30 {
                depth[(y * w + x) as usize] = 1.5;
                rgb[3 * (y * w + x) as usize] = 30;
            }
        }
        Frame {
            index: 0,
            timestamp_s: 0.0,
            width: w,
            height: h,
            rgb,
            depth_m: F32Array(depth),
            camera_to_world: [
                1.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 1.0,
            ],
            intrinsics: Intrinsics {
                fx: 40.0,
                fy: 40.0,
                cx: 19.5,
                cy: 19.5,
            },
            source: "test".into(),
        }
    }

    #[test]
    fn a_box_in_front_of_a_wall_gives_two_masks() {
        let generator = GeometricMasks {
            params: GeometricParams {
                stride: 1,
                min_cells: 20,
                min_area: 50,
                ..GeometricParams::default()
            },
        };
        let mut masks = generator.masks(&box_in_front_of_wall());
        masks.sort_by_key(|m| m.area);
        assert_eq!(
            masks.len(),
            2,
            "{:?}",
            masks.iter().map(|m| m.area).collect::<Vec<_>>()
        );
        assert_eq!(masks[0].area, 400);
        assert_eq!(masks[1].area, 1600 - 400);
        assert!(masks[0].contains(15, 15) && !masks[0].contains(5, 5));
    }

    #[test]
    fn invalid_depth_is_never_masked() {
        let mut frame = box_in_front_of_wall();
        frame.depth_m = F32Array(vec![0.0; 1600]);
        let generator = GeometricMasks {
            params: GeometricParams::default(),
        };
        assert!(generator.masks(&frame).is_empty());
    }
}
