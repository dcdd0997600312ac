//! The merger: fuses the 3D segments of all views into objects.
//!
//! Every segment is compared with the earlier segments it shares voxels with (found through a
//! voxel hash index, not all pairs), and the pairs that pass the symmetric-balanced IoV
//! criterion are joined in a union-find. Objects are the connected components: views of one
//! object chain together although each partial view covers only part of it. Comparing a new
//! segment with the accumulated object instead would reject most partial views, since a
//! growing object makes the ratios ever more asymmetric.

mod iov;
mod objects;
mod weights;

pub use iov::{iov, MergeCriterion};
pub use weights::{view_weight, DepthWeight};

use crate::geometry::{union_find::UnionFind, voxel};
use core3d_api::{
    require_non_negative, require_positive, CameraView, Input, NodeInstance, ObjectMap, Operator,
    OperatorDescriptor, OperatorError, Outputs, ParamProblem, Params, PortSpec, Segments3D,
};
use serde::{Deserialize, Serialize};
use std::collections::HashMap;
use std::sync::Arc;

#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct MergerParams {
    pub voxel_size: f32,
    pub gamma: f32,
    pub delta: f32,
    pub point_voxel_size: f32,
    pub depth_alpha: f32,
    pub depth_near: f32,
    pub depth_far: f32,
    pub min_points: usize,
    pub min_views: usize,
}

impl Default for MergerParams {
    fn default() -> Self {
        Self {
            voxel_size: 0.05,
            gamma: 0.3,
            delta: 0.4,
            point_voxel_size: 0.01,
            depth_alpha: DepthWeight::PAPER.alpha,
            depth_near: DepthWeight::PAPER.near_m,
            depth_far: DepthWeight::PAPER.far_m,
            min_points: 100,
            min_views: 1,
        }
    }
}

impl Params for MergerParams {
    const DOCS: &'static [(&'static str, &'static str)] = &[
        ("voxel_size", "voxel edge (m) of the volumes compared by IoV (the paper gives no value)"),
        ("gamma", "merge only if both IoV ratios exceed gamma (paper, Sec. 3.3; value not given)"),
        ("delta", "merge only if the two IoV ratios differ by less than delta (paper, Sec. 3.3; value not given)"),
        ("point_voxel_size", "merged points are averaged per voxel of this edge (m), removing duplicates across views"),
        ("depth_alpha", "alpha of the depth weight w_d (appendix: 0.5)"),
        ("depth_near", "w_d is 1 from this mean depth (appendix: 1.5 m)"),
        ("depth_far", "w_d is 1 up to this mean depth (appendix: 2.5 m)"),
        ("min_points", "objects with fewer points are dropped"),
        ("min_views", "objects seen in fewer frames are dropped"),
    ];

    fn check(&self) -> Vec<ParamProblem> {
        let mut problems = Vec::new();
        require_positive(&mut problems, "voxel_size", self.voxel_size as f64);
        require_positive(
            &mut problems,
            "point_voxel_size",
            self.point_voxel_size as f64,
        );
        for (name, value) in [("gamma", self.gamma), ("delta", self.delta)] {
            if !(0.0..=1.0).contains(&value) {
                problems.push(ParamProblem::new(name, format!("{name} must be in [0, 1]")));
            }
        }
        require_non_negative(&mut problems, "depth_alpha", self.depth_alpha as f64);
        if self.depth_near.is_nan() || self.depth_far.is_nan() || self.depth_near > self.depth_far {
            problems.push(ParamProblem::new(
                "depth_near",
                "depth_near must not exceed depth_far",
            ));
        }
        problems
    }
}

pub fn descriptors() -> Vec<OperatorDescriptor> {
    vec![OperatorDescriptor::new::<MergerParams, _>(
        "merger",
        "Fuses per-view 3D segments into objects (symmetric-balanced IoV, union-find, weighted embedding average); emits the map at end of stream",
        |params, _| Ok(NodeInstance::Operator(Box::new(Merger::new(params)))),
    )
    .input(PortSpec::of::<Segments3D>("segments", "3D segments per frame"))
    .output(PortSpec::of::<ObjectMap>("map", "the object map, once, at end of stream"))]
}

/// One stored view segment.
pub(crate) struct StoredSegment {
    pub(crate) frame: Arc<Segments3D>,
    pub(crate) index: usize,
    pub(crate) voxels: Vec<u64>,
    pub(crate) weight: f32,
}

pub struct Merger {
    params: MergerParams,
    criterion: MergeCriterion,
    depth_weight: DepthWeight,
    segments: Vec<StoredSegment>,
    components: UnionFind,
    /// Voxel key -> segments occupying it.
    index: HashMap<u64, Vec<u32>>,
    cameras: Vec<CameraView>,
}

impl Merger {
    pub fn new(params: MergerParams) -> Self {
        Self {
            criterion: MergeCriterion {
                gamma: params.gamma,
                delta: params.delta,
            },
            depth_weight: DepthWeight {
                alpha: params.depth_alpha,
                near_m: params.depth_near,
                far_m: params.depth_far,
            },
            params,
            segments: Vec::new(),
            components: UnionFind::new(0),
            index: HashMap::new(),
            cameras: Vec::new(),
        }
    }

    /// Adds one frame's segments, joining each with the earlier segments it may merge with.
    pub fn add(&mut self, frame: Arc<Segments3D>) {
        self.cameras.push(frame.camera.clone());
        for (index, segment) in frame.segments.iter().enumerate() {
            let voxels = voxel::voxel_keys(&segment.points.0, self.params.voxel_size);
            if voxels.is_empty() {
                continue;
            }
            let id = self.components.push();
            let mut shared: HashMap<u32, usize> = HashMap::new();
            for key in &voxels {
                if let Some(owners) = self.index.get(key) {
                    for &owner in owners {
                        *shared.entry(owner).or_default() += 1;
                    }
                }
            }
            let mut candidates: Vec<(u32, usize)> = shared.into_iter().collect();
            candidates.sort_unstable();
            for (other, intersection) in candidates {
                let other_volume = self.segments[other as usize].voxels.len();
                if self
                    .criterion
                    .accepts(intersection, voxels.len(), other_volume)
                {
                    self.components.union(id, other as usize);
                }
            }
            for key in &voxels {
                self.index.entry(*key).or_default().push(id as u32);
            }
            let weight = view_weight(
                &self.depth_weight,
                segment.mean_depth_m,
                segment.semantic_weight,
                segment.pixel_count,
            );
            self.segments.push(StoredSegment {
                frame: frame.clone(),
                index,
                voxels,
                weight,
            });
        }
    }

    /// The map of everything added so far.
    pub fn map(&mut self) -> ObjectMap {
        let mut members: Vec<Vec<usize>> = Vec::new();
        let mut slot_of_root: HashMap<usize, usize> = HashMap::new();
        for segment in 0..self.segments.len() {
            let root = self.components.find(segment);
            let slot = *slot_of_root.entry(root).or_insert_with(|| {
                members.push(Vec::new());
                members.len() - 1
            });
            members[slot].push(segment);
        }
        let mut objects = Vec::new();
        for group in &members {
            let object = objects::build_object(
                objects.len() as u32,
                group.iter().map(|&m| &self.segments[m]),
                self.params.point_voxel_size,
            );
            if object.point_count() >= self.params.min_points
                && object.view_count() >= self.params.min_views
            {
                objects.push(object);
            }
        }
        ObjectMap {
            voxel_size: self.params.voxel_size,
            cameras: self.cameras.clone(),
            objects,
        }
    }

    pub fn segment_count(&self) -> usize {
        self.segments.len()
    }
}

impl Operator for Merger {
    fn process(&mut self, input: &Input, _outputs: &mut Outputs<'_>) -> Result<(), OperatorError> {
        let frame = input.get::<Segments3D>()?;
        for segment in &frame.segments {
            if segment.points.len() % 3 != 0 {
                return Err(OperatorError::invalid(
                    "segment points are not x y z triples",
                ));
            }
        }
        self.add(frame);
        Ok(())
    }

    fn finish(&mut self, outputs: &mut Outputs<'_>) -> Result<(), OperatorError> {
        let map = self.map();
        tracing::info!(
            segments = self.segments.len(),
            objects = map.objects.len(),
            "merged"
        );
        outputs.send::<ObjectMap>("map", self.cameras.len() as u64, map)
    }
}

#[cfg(test)]
mod tests;
