//! The back-projector: lifts each mask's valid-depth pixels to world points (pinhole model),
//! optionally voxel-downsamples them, and splits the mask by DBSCAN on those points (the
//! paper's refinement: a mask spanning objects that are apart in 3D becomes one segment per
//! cluster, each projected back to its own 2D mask). Segments under a minimum size are dropped.

use crate::geometry::{dbscan::dbscan, voxel};
use core3d_api::{
    require_non_negative, require_positive, EmbeddedMasks, F32Array, Frame, Input, Mask, MaskSet,
    NodeInstance, Operator, OperatorDescriptor, OperatorError, Outputs, ParamProblem, Params,
    PortSpec, Segment3D, Segments3D,
};
use serde::{Deserialize, Serialize};

#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct BackProjectorParams {
    pub voxel_size: f32,
    pub dbscan_eps: f32,
    pub dbscan_min_points: usize,
    pub min_segment_points: usize,
}

impl Default for BackProjectorParams {
    fn default() -> Self {
        Self {
            voxel_size: 0.01,
            dbscan_eps: 0.1,
            dbscan_min_points: 10,
            min_segment_points: 50,
        }
    }
}

impl Params for BackProjectorParams {
    const DOCS: &'static [(&'static str, &'static str)] = &[
        (
            "voxel_size",
            "voxel edge (m) for downsampling each mask's points before DBSCAN; 0 keeps every pixel",
        ),
        (
            "dbscan_eps",
            "DBSCAN neighbourhood radius (m); ConceptGraphs' value",
        ),
        (
            "dbscan_min_points",
            "DBSCAN core-point threshold, the point itself included",
        ),
        (
            "min_segment_points",
            "segments with fewer (downsampled) points are dropped",
        ),
    ];

    fn check(&self) -> Vec<ParamProblem> {
        let mut problems = Vec::new();
        require_non_negative(&mut problems, "voxel_size", self.voxel_size as f64);
        require_positive(&mut problems, "dbscan_eps", self.dbscan_eps as f64);
        if self.dbscan_min_points == 0 {
            problems.push(ParamProblem::new(
                "dbscan_min_points",
                "dbscan_min_points must be at least 1",
            ));
        }
        problems
    }
}

pub fn descriptors() -> Vec<OperatorDescriptor> {
    vec![OperatorDescriptor::new::<BackProjectorParams, _>(
        "back_projector",
        "Masks to world-space 3D segments: pinhole back-projection, voxel downsampling, DBSCAN split",
        |params, _| Ok(NodeInstance::Operator(Box::new(BackProjector { params }))),
    )
    .input(PortSpec::of::<MaskSet>("masks", "masks without embeddings").optional())
    .input(PortSpec::of::<EmbeddedMasks>("embedded", "masks with embeddings").optional())
    .exactly_one_of(&["masks", "embedded"])
    .output(PortSpec::of::<Segments3D>("segments", "3D segments per frame"))
    .replicable()]
}

pub struct BackProjector {
    pub params: BackProjectorParams,
}

/// A mask's pixels with valid depth, lifted to the world.
struct Lifted {
    pixels: Vec<(u32, u32)>,
    depths: Vec<f32>,
    points: Vec<f32>,
    colors: Vec<u8>,
}

fn lift(frame: &Frame, mask: &Mask) -> Lifted {
    let pose = frame.camera_to_world_matrix();
    let rotation = pose.fixed_view::<3, 3>(0, 0).into_owned();
    let translation = pose.fixed_view::<3, 1>(0, 3).into_owned();
    let mut lifted = Lifted {
        pixels: Vec::with_capacity(mask.area as usize),
        depths: Vec::with_capacity(mask.area as usize),
        points: Vec::with_capacity(3 * mask.area as usize),
        colors: Vec::with_capacity(3 * mask.area as usize),
    };
    for (x, y) in mask.pixels() {
        let depth = frame.depth_at(x, y);
        if !(depth > 0.0 && depth.is_finite()) {
            continue;
        }
        let camera = frame
            .intrinsics
            .back_project(x as f64, y as f64, depth as f64);
        let world = rotation * camera + translation;
        lifted.pixels.push((x, y));
        lifted.depths.push(depth);
        lifted
            .points
            .extend_from_slice(&[world.x as f32, world.y as f32, world.z as f32]);
        lifted.colors.extend_from_slice(&frame.rgb_at(x, y));
    }
    lifted
}

impl BackProjector {
    /// The segments of one mask: one per DBSCAN cluster that is large enough.
    pub fn split(&self, frame: &Frame, mask: &Mask) -> Vec<Segment3D> {
        let lifted = lift(frame, mask);
        if lifted.pixels.is_empty() {
            return Vec::new();
        }
        let (points, colors, assignment) = if self.params.voxel_size > 0.0 {
            voxel::downsample(&lifted.points, &lifted.colors, self.params.voxel_size)
        } else {
            let identity = (0..lifted.pixels.len() as u32).collect();
            (lifted.points.clone(), lifted.colors.clone(), identity)
        };
        let labels = dbscan(
            &points,
            self.params.dbscan_eps,
            self.params.dbscan_min_points,
        );
        let cluster_count = labels.iter().flatten().max().map_or(0, |&m| m as usize + 1);
        let mut segments = Vec::new();
        let mut kept_clusters: Vec<u32> = Vec::new();
        for cluster in 0..cluster_count as u32 {
            let members: Vec<usize> = (0..labels.len())
                .filter(|&i| labels[i] == Some(cluster))
                .collect();
            if members.len() < self.params.min_segment_points {
                continue;
            }
            let mut pixels = Vec::new();
            let mut depth_sum = 0.0f64;
            for (p, &slot) in assignment.iter().enumerate() {
                if labels[slot as usize] == Some(cluster) {
                    pixels.push(lifted.pixels[p]);
                    depth_sum += lifted.depths[p] as f64;
                }
            }
            let Some(cluster_mask) = Mask::from_pixels(&pixels, mask.score, mask.level) else {
                continue;
            };
            let mut segment_points = Vec::with_capacity(3 * members.len());
            let mut segment_colors = Vec::with_capacity(3 * members.len());
            for &i in &members {
                segment_points.extend_from_slice(&points[3 * i..3 * i + 3]);
                segment_colors.extend_from_slice(&colors[3 * i..3 * i + 3]);
            }
            segments.push(Segment3D {
                mask: cluster_mask,
                points: F32Array(segment_points),
                colors: segment_colors,
                pixel_count: pixels.len() as u32,
                mean_depth_m: (depth_sum / pixels.len() as f64) as f32,
                embedding: None,
                semantic_weight: 1.0,
                source_mask: 0,
                touching: Vec::new(),
            });
            kept_clusters.push(cluster);
        }
        // Which kept clusters touch in the image (4-neighbours): those were split by depth.
        let mut cluster_of_pixel: std::collections::HashMap<(u32, u32), u32> =
            std::collections::HashMap::new();
        for (p, &slot) in assignment.iter().enumerate() {
            if let Some(cluster) = labels[slot as usize] {
                cluster_of_pixel.insert(lifted.pixels[p], cluster);
            }
        }
        let position = |cluster: u32| kept_clusters.iter().position(|&c| c == cluster);
        let mut touching: Vec<Vec<u32>> = vec![Vec::new(); segments.len()];
        for (&(x, y), &cluster) in &cluster_of_pixel {
            for neighbour in [(x + 1, y), (x, y + 1)] {
                let Some(&other) = cluster_of_pixel.get(&neighbour) else {
                    continue;
                };
                if other == cluster {
                    continue;
                }
                if let (Some(a), Some(b)) = (position(cluster), position(other)) {
                    touching[a].push(b as u32);
                    touching[b].push(a as u32);
                }
            }
        }
        for (segment, mut list) in segments.iter_mut().zip(touching) {
            list.sort_unstable();
            list.dedup();
            // Local indices for now; `process` turns them into frame-wide indices.
            segment.touching = list;
        }
        segments
    }
}

impl Operator for BackProjector {
    fn process(&mut self, input: &Input, outputs: &mut Outputs<'_>) -> Result<(), OperatorError> {
        let (mask_set, embedded) = match input.port {
            "embedded" => {
                let embedded = input.get::<EmbeddedMasks>()?;
                (embedded.mask_set.clone(), Some(embedded))
            }
            _ => (input.get::<MaskSet>()?, None),
        };
        let frame = &mask_set.frame;
        frame.check_sizes().map_err(OperatorError::invalid)?;
        if let Some(embedded) = &embedded {
            if embedded.embeddings.len() != mask_set.masks.len() {
                return Err(OperatorError::invalid(format!(
                    "{} embeddings for {} masks",
                    embedded.embeddings.len(),
                    mask_set.masks.len()
                )));
            }
        }
        let mut segments = Vec::new();
        for (index, mask) in mask_set.masks.iter().enumerate() {
            mask.check(frame.width, frame.height)
                .map_err(OperatorError::invalid)?;
            let first = segments.len() as u32;
            for mut segment in self.split(frame, mask) {
                segment.source_mask = index as u32;
                for local in &mut segment.touching {
                    *local += first;
                }
                if let Some(embedded) = &embedded {
                    segment.embedding = Some(embedded.embeddings[index].clone());
                    segment.semantic_weight =
                        embedded.semantic_weights.get(index).copied().unwrap_or(1.0);
                }
                segments.push(segment);
            }
        }
        outputs.send::<Segments3D>(
            "segments",
            input.seq,
            Segments3D {
                camera: frame.camera_view(),
                segments,
            },
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use core3d_api::Intrinsics;

    /// 8x1 frame, fx = fy = 1, cx = 3.5, cy = 0, camera at (10, 0, 0) without rotation.
    /// Pixels 0..4 at depth 1 m, pixels 4..8 at depth 2 m.
    fn strip() -> Frame {
        Frame {
            index: 3,
            timestamp_s: 0.0,
            width: 8,
            height: 1,
            rgb: vec![50; 24],
            depth_m: F32Array(vec![1.0, 1.0, 1.0, 1.0, 2.0, 2.0, 2.0, 2.0]),
            camera_to_world: [
                1.0, 0.0, 0.0, 10.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 1.0,
            ],
            intrinsics: Intrinsics {
                fx: 1.0,
                fy: 1.0,
                cx: 3.5,
                cy: 0.0,
            },
            source: "strip".into(),
        }
    }

    fn everything(frame: &Frame) -> Mask {
        let pixels: Vec<(u32, u32)> = (0..frame.width).map(|x| (x, 0)).collect();
        Mask::from_pixels(&pixels, 1.0, 0).unwrap()
    }

    #[test]
    fn pixels_land_where_the_pinhole_model_puts_them() {
        let frame = strip();
        let lifted = lift(&frame, &everything(&frame));
        // Pixel 0 at 1 m: x = (0 - 3.5) * 1 / 1 = -3.5, then + 10 = 6.5.
        assert_eq!(&lifted.points[0..3], &[6.5, 0.0, 1.0]);
        // Pixel 7 at 2 m: x = (7 - 3.5) * 2 = 7, then + 10 = 17.
        assert_eq!(&lifted.points[21..24], &[17.0, 0.0, 2.0]);
    }

    #[test]
    fn a_mask_spanning_two_depths_splits_in_two() {
        // fx = 10: neighbouring pixels are 0.1 m apart at 1 m and 0.3 m apart at 3 m. The near
        // half (pixels 0..4 at 1 m) and the far half (4..8 at 3 m) are 2 m apart in z.
        let mut frame = strip();
        frame.intrinsics.fx = 10.0;
        frame.intrinsics.fy = 10.0;
        for d in &mut frame.depth_m.0[4..] {
            *d = 3.0;
        }
        let projector = BackProjector {
            params: BackProjectorParams {
                voxel_size: 0.0,
                dbscan_eps: 0.5,
                dbscan_min_points: 2,
                min_segment_points: 1,
            },
        };
        let segments = projector.split(&frame, &everything(&frame));
        assert_eq!(segments.len(), 2);
        assert_eq!(segments[0].pixel_count, 4);
        assert_eq!(segments[0].mean_depth_m, 1.0);
        assert_eq!(
            segments[0].mask.pixels().collect::<Vec<_>>(),
            vec![(0, 0), (1, 0), (2, 0), (3, 0)]
        );
        assert_eq!(segments[1].mean_depth_m, 3.0);
        assert_eq!(segments[1].pixel_count, 4);
        assert_eq!(segments[1].mask.bbox.x0, 4);
        // Raising min_segment_points above 4 drops both.
        let strict = BackProjector {
            params: BackProjectorParams {
                min_segment_points: 5,
                ..projector.params.clone()
            },
        };
        assert!(strict.split(&frame, &everything(&frame)).is_empty());
    }

    #[test]
    fn invalid_depth_pixels_are_not_lifted() {
        let mut frame = strip();
        frame.depth_m.0[0] = 0.0;
        frame.depth_m.0[1] = f32::NAN;
        let lifted = lift(&frame, &everything(&frame));
        assert_eq!(lifted.pixels.len(), 6);
    }
}
