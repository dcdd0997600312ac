//! The merger: fuses the 3D segments of all views into objects.
//!
//! Every segment is compared with the earlier segments it shares voxels with (found through a
//! voxel hash index, not all pairs), and the pairs that pass the symmetric-balanced IoV
//! criterion are joined in a union-find. Objects are the connected components: views of one
//! object chain together although each partial view covers only part of it. Comparing a new
//! segment with the accumulated object instead would reject most partial views, since a
//! growing object makes the ratios ever more asymmetric.
//!
//! One refinement follows: a view that saw only part of an object through an occlusion (a
//! strip of wall between two cabinets, a headboard behind a chair) is a strict subset of the
//! other views, so the symmetric criterion rightly refuses to pair it with any of them and it
//! would stay an object of its own. After the union-find, an object whose voxels lie almost
//! entirely (`absorb_ratio`) inside a larger object's voxels is absorbed into it. A cushion on
//! a couch shares only its contact layer with the couch, and a picture on a wall hides the
//! wall behind it, so it shares only its border voxels: both stay apart.
//!
//! And a mask whose object is cut in two by an occluder (the floor seen between a table's
//! legs and beyond it) is split by DBSCAN into pieces that never overlap. Pieces of one mask
//! whose pixels do not touch were cut apart by something in front of them; pieces whose
//! pixels touch were split by depth (a vase in front of a couch). Objects that hold
//! non-touching pieces of one mask in at least `sibling_ratio` of the frames that see both
//! are joined; touching pieces are never evidence.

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
    pub absorb_ratio: f32,
    pub sibling_ratio: f32,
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
            absorb_ratio: 0.8,
            sibling_ratio: 0.5,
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
        ("absorb_ratio", "an object with at least this fraction of its voxels inside a larger object joins it (1.0 disables)"),
        ("sibling_ratio", "objects holding pieces of one 2D mask cut apart by an occluder, in at least this fraction of the frames seeing both, are joined (0 disables)"),
    ];

    fn check(&self) -> Vec<ParamProblem> {
        let mut problems = Vec::new();
        require_positive(&mut problems, "voxel_size", self.voxel_size as f64);
        require_positive(
            &mut problems,
            "point_voxel_size",
            self.point_voxel_size as f64,
        );
        for (name, value) in [
            ("gamma", self.gamma),
            ("delta", self.delta),
            ("absorb_ratio", self.absorb_ratio),
            ("sibling_ratio", self.sibling_ratio),
        ] {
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
    /// Position of its frame among the frames added.
    pub(crate) frame_number: usize,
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
                frame_number: self.cameras.len() - 1,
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
        let members = join_siblings(members, &self.segments, self.params.sibling_ratio);
        let members = absorb_contained(members, &self.segments, self.params.absorb_ratio);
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

/// Joins groups that hold occlusion-separated pieces of one 2D mask in at least `ratio` of
/// the frames in which both groups have segments.
fn join_siblings(
    groups: Vec<Vec<usize>>,
    segments: &[StoredSegment],
    ratio: f32,
) -> Vec<Vec<usize>> {
    if ratio <= 0.0 || groups.len() < 2 {
        return groups;
    }
    // Two stored segments are occlusion siblings: one frame, one mask, pixels apart.
    let cut_by_occluder = |a: usize, b: usize| {
        let (sa, sb) = (&segments[a], &segments[b]);
        let (pa, pb) = (&sa.frame.segments[sa.index], &sb.frame.segments[sb.index]);
        pa.source_mask == pb.source_mask && !pa.touching.contains(&(sb.index as u32))
    };
    // The frames of each group, and the pieces of each (frame, mask).
    let mut frames_of: Vec<Vec<usize>> = vec![Vec::new(); groups.len()];
    let mut pieces: HashMap<(usize, u32), Vec<(usize, usize)>> = HashMap::new();
    for (group, members) in groups.iter().enumerate() {
        for &s in members {
            let segment = &segments[s];
            frames_of[group].push(segment.frame_number);
            let mask = segment.frame.segments[segment.index].source_mask;
            pieces
                .entry((segment.frame_number, mask))
                .or_default()
                .push((group, s));
        }
    }
    for frames in &mut frames_of {
        frames.sort_unstable();
        frames.dedup();
    }
    // (a, b) with a < b -> frames in which they hold occlusion siblings.
    let mut evidence: HashMap<(usize, usize), Vec<usize>> = HashMap::new();
    for (&(frame, _), entries) in &pieces {
        for (i, &(group_a, segment_a)) in entries.iter().enumerate() {
            for &(group_b, segment_b) in &entries[i + 1..] {
                if group_a != group_b && cut_by_occluder(segment_a, segment_b) {
                    let key = (group_a.min(group_b), group_a.max(group_b));
                    evidence.entry(key).or_default().push(frame);
                }
            }
        }
    }
    let mut joined = UnionFind::new(groups.len());
    let mut keys: Vec<(usize, usize)> = evidence.keys().copied().collect();
    keys.sort_unstable();
    for key in keys {
        let mut frames = evidence[&key].clone();
        frames.sort_unstable();
        frames.dedup();
        let both = voxel::intersection_count(&frames_of[key.0], &frames_of[key.1]);
        if frames.len() as f32 >= ratio * both as f32 {
            joined.union(key.0, key.1);
        }
    }
    regroup(groups, &mut joined)
}

/// Concatenates the groups that `joined` put together, in order of first appearance.
fn regroup(groups: Vec<Vec<usize>>, joined: &mut UnionFind) -> Vec<Vec<usize>> {
    let mut merged: Vec<Vec<usize>> = Vec::new();
    let mut slot_of_root: HashMap<usize, usize> = HashMap::new();
    for (index, group) in groups.into_iter().enumerate() {
        let root = joined.find(index);
        let slot = *slot_of_root.entry(root).or_insert_with(|| {
            merged.push(Vec::new());
            merged.len() - 1
        });
        merged[slot].extend(group);
    }
    for group in &mut merged {
        group.sort_unstable();
    }
    merged
}

/// Joins each group whose voxels lie inside a larger group's voxels by at least `ratio` into
/// that group (the one sharing most voxels), smallest groups first. Groups keep their order.
fn absorb_contained(
    groups: Vec<Vec<usize>>,
    segments: &[StoredSegment],
    ratio: f32,
) -> Vec<Vec<usize>> {
    if ratio >= 1.0 || groups.len() < 2 {
        return groups;
    }
    let voxels: Vec<Vec<u64>> = groups
        .iter()
        .map(|group| {
            let mut keys: Vec<u64> = group
                .iter()
                .flat_map(|&s| segments[s].voxels.iter().copied())
                .collect();
            keys.sort_unstable();
            keys.dedup();
            keys
        })
        .collect();
    let mut owners: HashMap<u64, Vec<u32>> = HashMap::new();
    for (group, keys) in voxels.iter().enumerate() {
        for key in keys {
            owners.entry(*key).or_default().push(group as u32);
        }
    }
    let larger = |a: usize, b: usize| {
        (voxels[a].len(), std::cmp::Reverse(a)) > (voxels[b].len(), std::cmp::Reverse(b))
    };
    let mut order: Vec<usize> = (0..groups.len()).collect();
    order.sort_by_key(|&g| (voxels[g].len(), g));
    let mut joined = UnionFind::new(groups.len());
    for &small in &order {
        if voxels[small].is_empty() {
            continue;
        }
        let mut shared: HashMap<u32, usize> = HashMap::new();
        for key in &voxels[small] {
            for &other in &owners[key] {
                if larger(other as usize, small) {
                    *shared.entry(other).or_default() += 1;
                }
            }
        }
        let best = shared
            .into_iter()
            .max_by(|a, b| a.1.cmp(&b.1).then(b.0.cmp(&a.0)));
        if let Some((host, count)) = best {
            if count as f32 >= ratio * voxels[small].len() as f32 {
                joined.union(host as usize, small);
            }
        }
    }
    regroup(groups, &mut joined)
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
