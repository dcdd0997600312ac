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

mod accumulator;
mod iov;
mod objects;
mod weights;

pub use iov::{iov, MergeCriterion};
pub use weights::{view_weight, DepthWeight};

use accumulator::Accumulator;
use core3d_api::{
    require_non_negative, require_positive, CameraView, Input, NodeInstance, ObjectMap, Operator,
    OperatorDescriptor, OperatorError, Outputs, ParamDocs, ParamProblem, Params, Segments3D,
};
use core3d_api::{InPort, OutPort, Output};
use core3d_geometry::{fast_hash::IntMap, union_find::UnionFind, voxel};
use serde::{Deserialize, Serialize};
use std::borrow::Cow;
use std::collections::HashMap;
use std::sync::Arc;

#[derive(Clone, Debug, Serialize, Deserialize, ParamDocs)]
#[serde(default, deny_unknown_fields)]
pub struct MergerParams {
    /// voxel edge (m) of the volumes compared by IoV (the paper gives no value)
    pub voxel_size: f32,
    /// merge only if both IoV ratios exceed gamma (paper, Sec. 3.3; value not given)
    pub gamma: f32,
    /// merge only if the two IoV ratios differ by less than delta (paper, Sec. 3.3; value not
    /// given)
    pub delta: f32,
    /// merged points are averaged per voxel of this edge (m), removing duplicates across views
    pub point_voxel_size: f32,
    /// alpha of the depth weight w_d (appendix: 0.5)
    pub depth_alpha: f32,
    /// w_d is 1 from this mean depth (appendix: 1.5 m)
    pub depth_near: f32,
    /// w_d is 1 up to this mean depth (appendix: 2.5 m)
    pub depth_far: f32,
    /// objects with fewer points are dropped
    pub min_points: usize,
    /// objects seen in fewer frames are dropped
    pub min_views: usize,
    /// an object with at least this fraction of its voxels inside a larger object joins it (1.0
    /// disables)
    pub absorb_ratio: f32,
    /// objects holding pieces of one 2D mask cut apart by an occluder, in at least this fraction of
    /// the frames seeing both, are joined (0 disables)
    pub sibling_ratio: f32,
    /// an earlier segment that a newer one merges with and covers by at least this fraction of its
    /// voxels is no longer compared with new segments: time and memory stop growing with the views
    /// (0: compare with all)
    pub retire_covered: f32,
    /// emit the map so far on `snapshots` every this many frames, for live viewers (0: never)
    pub snapshot_every: usize,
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
            retire_covered: 0.9,
            snapshot_every: 0,
        }
    }
}

impl Params for MergerParams {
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
            ("retire_covered", self.retire_covered),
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

const SEGMENTS: InPort<Segments3D> = InPort::new("segments");
const MAP: OutPort<ObjectMap> = OutPort::new("map");
const SNAPSHOTS: OutPort<ObjectMap> = OutPort::new("snapshots");

pub fn descriptors() -> Vec<OperatorDescriptor> {
    vec![OperatorDescriptor::new::<MergerParams, _>(
        "merger/iov",
        "Fuses per-view 3D segments into objects (symmetric-balanced IoV, union-find, weighted embedding average); emits the map at end of stream",
        |params, context| {
            Ok(NodeInstance::Operator(Box::new(MergerNode {
                merger: Merger::new(params),
                map: context.output(MAP)?,
                snapshots: context.output(SNAPSHOTS)?,
            })))
        },
    )
    .input(SEGMENTS.spec("3D segments per frame"))
    .output(MAP.spec("the object map, once, at end of stream"))
    .output(SNAPSHOTS.spec(
        "the map so far, every `snapshot_every` frames (nothing when 0)",
    ))
    .formerly("merger")]
}

/// What the merger keeps of each segment for the refinements: a few numbers, not its points.
pub(crate) struct SegmentRecord {
    /// Position of its frame among the frames added.
    pub(crate) frame_number: u32,
    /// Position among its frame's segments.
    pub(crate) index: u32,
    pub(crate) source_mask: u32,
    /// Segments of its frame (by position) whose pixels touch its own.
    pub(crate) touching: Vec<u32>,
}

pub struct Merger {
    params: MergerParams,
    criterion: MergeCriterion,
    depth_weight: DepthWeight,
    records: Vec<SegmentRecord>,
    /// IoV voxel count of each segment.
    volumes: Vec<u32>,
    components: UnionFind,
    /// The accumulated component whose union-find root is the index.
    accumulators: Vec<Option<Accumulator>>,
    /// Voxel key -> segments occupying it that are still compared with new segments.
    index: IntMap<u64, Vec<u32>>,
    /// Voxel keys of the segments in `index`.
    live: IntMap<u32, Vec<u64>>,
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
            records: Vec::new(),
            volumes: Vec::new(),
            components: UnionFind::new(0),
            accumulators: Vec::new(),
            index: IntMap::default(),
            live: IntMap::default(),
            cameras: Vec::new(),
        }
    }

    /// Joins the components of segments `a` and `b`, folding the accumulators together.
    fn join(&mut self, a: usize, b: usize) {
        let (root_a, root_b) = (self.components.find(a), self.components.find(b));
        if root_a == root_b {
            return;
        }
        let root = self.components.union(root_a, root_b);
        let other = if root == root_a { root_b } else { root_a };
        let folded = self.accumulators[other].take();
        let host = self.accumulators[root].take();
        self.accumulators[root] = match (host, folded) {
            (Some(mut host), Some(folded)) => {
                host.absorb(&folded);
                Some(host)
            }
            (host, folded) => host.or(folded),
        };
    }

    /// Adds one frame's segments, joining each with the earlier segments it may merge with.
    pub fn add(&mut self, frame: Arc<Segments3D>) {
        self.cameras.push(frame.camera.clone());
        let frame_number = (self.cameras.len() - 1) as u32;
        for (index, segment) in frame.segments.iter().enumerate() {
            let voxels = voxel::voxel_keys(&segment.points.0, self.params.voxel_size);
            if voxels.is_empty() {
                continue;
            }
            let id = self.components.push();
            let mut shared: IntMap<u32, usize> = IntMap::default();
            for key in &voxels {
                if let Some(owners) = self.index.get(key) {
                    for &owner in owners {
                        *shared.entry(owner).or_default() += 1;
                    }
                }
            }
            let weight = view_weight(
                &self.depth_weight,
                segment.mean_depth_m,
                segment.semantic_weight,
                segment.pixel_count,
            );
            self.records.push(SegmentRecord {
                frame_number,
                index: index as u32,
                source_mask: segment.source_mask,
                touching: segment.touching.clone(),
            });
            self.volumes.push(voxels.len() as u32);
            self.accumulators.push(None);
            let mut candidates: Vec<(u32, usize)> = shared.into_iter().collect();
            candidates.sort_unstable();
            // The segment's own accumulator is made last, straight into the component it
            // ends up in: no per-segment point table that is folded away at once.
            let mut covered = Vec::new();
            for (other, intersection) in candidates {
                let other_volume = self.volumes[other as usize] as usize;
                if self
                    .criterion
                    .accepts(intersection, voxels.len(), other_volume)
                {
                    self.join(id, other as usize);
                    let retire = self.params.retire_covered;
                    if retire > 0.0 && intersection as f32 >= retire * other_volume as f32 {
                        covered.push(other);
                    }
                }
            }
            let root = self.components.find(id);
            let frame_index = frame.camera.frame_index;
            let point_voxel = self.params.point_voxel_size;
            match self.accumulators[root].as_mut() {
                Some(host) => host.add_segment(
                    id as u32,
                    segment,
                    frame_index,
                    &voxels,
                    weight,
                    point_voxel,
                ),
                None => {
                    self.accumulators[root] = Some(Accumulator::of_segment(
                        id as u32,
                        segment,
                        frame_index,
                        voxels.clone(),
                        weight,
                        point_voxel,
                    ))
                }
            }
            for key in &voxels {
                self.index.entry(*key).or_default().push(id as u32);
            }
            for other in covered {
                self.retire(other);
            }
            self.live.insert(id as u32, voxels);
        }
    }

    /// Takes `segment` out of the voxel index: a newer segment of its object covers it, and
    /// new views are compared with that one. Its points and view stay in its component.
    fn retire(&mut self, segment: u32) {
        if let Some(voxels) = self.live.remove(&segment) {
            for key in voxels {
                if let Some(owners) = self.index.get_mut(&key) {
                    owners.retain(|&o| o != segment);
                }
            }
        }
    }

    /// Segment ids grouped by component, components in order of their first segment.
    fn groups(&mut self) -> Vec<Vec<usize>> {
        let mut members: Vec<Vec<usize>> = Vec::new();
        let mut slot_of_root: IntMap<usize, usize> = IntMap::default();
        for segment in 0..self.records.len() {
            let root = self.components.find(segment);
            let slot = *slot_of_root.entry(root).or_insert_with(|| {
                members.push(Vec::new());
                members.len() - 1
            });
            members[slot].push(segment);
        }
        members
    }

    /// The map of everything added so far (also while frames keep coming: snapshots).
    /// Components are read in place; only groups of several components are folded into a
    /// copy, so a snapshot costs about one pass over the map's points.
    pub fn map(&mut self) -> ObjectMap {
        for accumulator in self.accumulators.iter_mut().flatten() {
            accumulator.points.order();
        }
        let members = self.groups();
        let members = join_siblings(members, &self.records, self.params.sibling_ratio);
        let mut grouped: Vec<Cow<'_, Accumulator>> = Vec::with_capacity(members.len());
        for group in &members {
            let mut roots: Vec<usize> = group.iter().map(|&s| self.components.find(s)).collect();
            roots.sort_unstable();
            roots.dedup();
            let mut parts = roots
                .iter()
                .filter_map(|&root| self.accumulators[root].as_ref());
            let mut merged = parts.next().map_or_else(Cow::default, Cow::Borrowed);
            for part in parts {
                merged.to_mut().absorb(part);
            }
            grouped.push(merged);
        }
        let mut grouped = absorb_contained(grouped, &self.records, self.params.absorb_ratio);
        let mut objects = Vec::new();
        for group in &mut grouped {
            if let Cow::Owned(folded) = group {
                folded.points.order();
            }
            let object = objects::build_object(objects.len() as u32, group);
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
        self.records.len()
    }

    /// Segments still compared with new ones (in the voxel index).
    pub fn live_segment_count(&self) -> usize {
        self.live.len()
    }

    /// Approximate heap bytes held: accumulators, index and records.
    pub fn heap_bytes(&self) -> usize {
        let accumulators: usize = self
            .accumulators
            .iter()
            .flatten()
            .map(|a| a.heap_bytes())
            .sum();
        let index: usize = self.index.values().map(|o| 8 + 24 + o.capacity() * 4).sum();
        let live: usize = self.live.values().map(|v| 4 + 24 + v.capacity() * 8).sum();
        let records = self.records.capacity() * std::mem::size_of::<SegmentRecord>()
            + self
                .records
                .iter()
                .map(|r| r.touching.capacity() * 4)
                .sum::<usize>();
        accumulators + index + live + records + self.volumes.capacity() * 4
    }
}

/// Joins groups that hold occlusion-separated pieces of one 2D mask in at least `ratio` of
/// the frames in which both groups have segments.
fn join_siblings(
    groups: Vec<Vec<usize>>,
    records: &[SegmentRecord],
    ratio: f32,
) -> Vec<Vec<usize>> {
    if ratio <= 0.0 || groups.len() < 2 {
        return groups;
    }
    // Two segments are occlusion siblings: one frame, one mask, pixels apart.
    let cut_by_occluder = |a: usize, b: usize| {
        let (ra, rb) = (&records[a], &records[b]);
        ra.frame_number == rb.frame_number
            && ra.source_mask == rb.source_mask
            && !ra.touching.contains(&rb.index)
    };
    // The frames of each group, and the pieces of each (frame, mask).
    let mut frames_of: Vec<Vec<u32>> = vec![Vec::new(); groups.len()];
    let mut pieces: HashMap<(u32, u32), Vec<(usize, usize)>> = HashMap::new();
    for (group, members) in groups.iter().enumerate() {
        for &s in members {
            let record = &records[s];
            frames_of[group].push(record.frame_number);
            pieces
                .entry((record.frame_number, record.source_mask))
                .or_default()
                .push((group, s));
        }
    }
    for frames in &mut frames_of {
        frames.sort_unstable();
        frames.dedup();
    }
    // (a, b) with a < b -> frames in which they hold occlusion siblings.
    let mut evidence: HashMap<(usize, usize), Vec<u32>> = HashMap::new();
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

/// The (frame, mask) of each view of a group, sorted.
fn sightings(group: &Accumulator, records: &[SegmentRecord]) -> Vec<(u32, u32)> {
    let mut seen: Vec<(u32, u32)> = group
        .views
        .iter()
        .map(|(segment, _)| {
            let record = &records[*segment as usize];
            (record.frame_number, record.source_mask)
        })
        .collect();
    seen.sort_unstable();
    seen.dedup();
    seen
}

/// Whether `small` and `host` were told apart by the mask generator: in at least half of the
/// frames that see `small`, `host` is seen too, through another mask. A partial view hidden by
/// an occluder is seen alone; a cushion on a couch is seen beside it.
fn told_apart(small: &[(u32, u32)], host: &[(u32, u32)]) -> bool {
    let mut frames: Vec<u32> = small.iter().map(|&(frame, _)| frame).collect();
    frames.dedup();
    let beside = frames
        .iter()
        .filter(|&&frame| {
            let masks_of = |seen: &[(u32, u32)]| -> Vec<u32> {
                seen.iter()
                    .filter(|&&(f, _)| f == frame)
                    .map(|&(_, m)| m)
                    .collect()
            };
            let (mine, theirs) = (masks_of(small), masks_of(host));
            theirs.iter().any(|m| !mine.contains(m))
        })
        .count();
    !frames.is_empty() && 2 * beside >= frames.len()
}

/// Joins each group whose voxels lie inside a larger group's voxels by at least `ratio` into
/// that group (the one sharing most voxels), smallest groups first, unless the two were seen
/// side by side as different masks (`told_apart`). Groups keep the order of their first
/// member.
fn absorb_contained<'a>(
    groups: Vec<Cow<'a, Accumulator>>,
    records: &[SegmentRecord],
    ratio: f32,
) -> Vec<Cow<'a, Accumulator>> {
    if ratio >= 1.0 || groups.len() < 2 {
        return groups;
    }
    let seen: Vec<Vec<(u32, u32)>> = groups.iter().map(|g| sightings(g, records)).collect();
    let size = |g: usize| groups[g].voxels.len();
    let mut owners: IntMap<u64, Vec<u32>> = IntMap::default();
    for (group, accumulator) in groups.iter().enumerate() {
        for key in &accumulator.voxels {
            owners.entry(*key).or_default().push(group as u32);
        }
    }
    let larger =
        |a: usize, b: usize| (size(a), std::cmp::Reverse(a)) > (size(b), std::cmp::Reverse(b));
    let mut order: Vec<usize> = (0..groups.len()).collect();
    order.sort_by_key(|&g| (size(g), g));
    let mut joined = UnionFind::new(groups.len());
    for &small in &order {
        if size(small) == 0 {
            continue;
        }
        let mut shared: IntMap<u32, usize> = IntMap::default();
        for key in &groups[small].voxels {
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
            if count as f32 >= ratio * size(small) as f32
                && !told_apart(&seen[small], &seen[host as usize])
            {
                joined.union(host as usize, small);
            }
        }
    }
    let positions: Vec<Vec<usize>> = (0..groups.len()).map(|g| vec![g]).collect();
    let mut slots: Vec<Option<Cow<'a, Accumulator>>> = groups.into_iter().map(Some).collect();
    regroup(positions, &mut joined)
        .into_iter()
        .map(|members| {
            let mut merged = slots[members[0]].take().unwrap_or_default();
            for &m in &members[1..] {
                if let Some(other) = slots[m].take() {
                    merged.to_mut().absorb(&other);
                }
            }
            merged
        })
        .collect()
}

/// The node: the merger and the handles of its outputs.
struct MergerNode {
    merger: Merger,
    map: Output<ObjectMap>,
    snapshots: Output<ObjectMap>,
}

impl Operator for MergerNode {
    fn process(&mut self, input: &Input, outputs: &mut Outputs<'_>) -> Result<(), OperatorError> {
        let merger = &mut self.merger;
        let frame = SEGMENTS.get(input)?;
        for segment in &frame.segments {
            if segment.points.len() % 3 != 0 {
                return Err(OperatorError::invalid(
                    "segment points are not x y z triples",
                ));
            }
        }
        merger.add(frame);
        let every = merger.params.snapshot_every;
        if every > 0 && merger.cameras.len().is_multiple_of(every) {
            let snapshot = merger.map();
            self.snapshots.send(outputs, input.seq, snapshot)?;
        }
        Ok(())
    }

    fn finish(&mut self, outputs: &mut Outputs<'_>) -> Result<(), OperatorError> {
        let merger = &mut self.merger;
        let map = merger.map();
        tracing::info!(
            segments = merger.records.len(),
            live_segments = merger.live_segment_count(),
            heap_bytes = merger.heap_bytes(),
            objects = map.objects.len(),
            "merged"
        );
        self.map.send(outputs, merger.cameras.len() as u64, map)
    }
}

#[cfg(test)]
mod tests;
