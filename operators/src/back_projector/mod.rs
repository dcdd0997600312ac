//! The back-projector: lifts each mask's valid-depth pixels to world points (pinhole model),
//! optionally voxel-downsamples them, and splits the mask by DBSCAN on those points (the
//! paper's refinement: a mask spanning objects that are apart in 3D becomes one segment per
//! cluster, each projected back to its own 2D mask). Segments under a minimum size are dropped.

use core3d_api::{
    require_at_least_one, require_non_negative, require_positive, valid_depth, EmbeddedMasks,
    F32Array, Frame, Input, Mask, MaskSet, NodeInstance, Operator, OperatorDescriptor,
    OperatorError, Outputs, ParamDocs, ParamProblem, Params, Segment3D, Segments3D,
};
use core3d_api::{InPort, OutPort, Output};
use core3d_geometry::{dbscan::dbscan, voxel};
use serde::{Deserialize, Serialize};

#[derive(Clone, Debug, Serialize, Deserialize, ParamDocs)]
#[serde(default, deny_unknown_fields)]
pub struct BackProjectorParams {
    /// voxel edge (m) for downsampling each mask's points before DBSCAN; 0 keeps every pixel
    pub voxel_size: f32,
    /// DBSCAN neighbourhood radius (m); ConceptGraphs' value
    pub dbscan_eps: f32,
    /// DBSCAN core-point threshold, the point itself included
    pub dbscan_min_points: usize,
    /// segments with fewer (downsampled) points are dropped
    pub min_segment_points: usize,
    /// pieces of a mask joined by a run of its invalid-depth pixels (object edges) count as
    /// touching, i.e. split by depth, not cut by an occluder
    pub touch_through_invalid_depth: bool,
    /// pieces of a mask that do not touch count as cut apart (occlusion siblings) only if, between
    /// their nearest pixels, some pixel is in front of both (by occluder_margin_eps), a run of at
    /// least occluder_invalid_px pixels without depth lies between them (an occluder the sensor saw
    /// no depth on), or the surface continues across the gap (depths within depth_jump_eps: a hole
    /// in the depth; or, along the line, no step between neighbouring valid depths larger than
    /// depth_jump_eps or depth_step_ratio of the depth: one sloping surface, e.g. a far floor that
    /// the sensor's depth steps cut into DBSCAN stripes); otherwise they count as touching (split
    /// by depth: a vase in front of a couch, whatever lies between them)
    pub require_occluder: bool,
    /// how far in front of both pieces (in units of dbscan_eps) a pixel between them must be to
    /// count as an occluder
    pub occluder_margin_eps: f32,
    /// nearest pixels of two pieces whose depths differ by at most this (in units of dbscan_eps)
    /// are one surface across a gap, not a depth split
    pub depth_jump_eps: f32,
    /// a run of at least this many consecutive pixels without valid depth on the line between two
    /// pieces' nearest pixels (counted in steps along the line's longer axis) is a possible
    /// occluder (a black sofa between floor pieces); thinner runs are the rim depth sensors lose at
    /// an object's edge (a Kinect's shadow band is a few to about ten pixels at 640x480), a depth
    /// split
    pub occluder_invalid_px: u32,
    /// along the line between two pieces' nearest pixels, a step between neighbouring valid depths
    /// of at most max(depth_jump_eps * dbscan_eps, this x depth) keeps the surface continuous (a
    /// Kinect's depth steps are about 1% of the depth at 4 m and 2% at 7 m); a larger step is a
    /// depth split
    pub depth_step_ratio: f32,
}

impl Default for BackProjectorParams {
    fn default() -> Self {
        Self {
            voxel_size: 0.01,
            dbscan_eps: 0.1,
            dbscan_min_points: 10,
            min_segment_points: 50,
            touch_through_invalid_depth: true,
            require_occluder: true,
            occluder_margin_eps: 0.25,
            depth_jump_eps: 1.0,
            occluder_invalid_px: 12,
            depth_step_ratio: 0.03,
        }
    }
}

impl Params for BackProjectorParams {
    fn check(&self) -> Vec<ParamProblem> {
        let mut problems = Vec::new();
        require_non_negative(&mut problems, "voxel_size", self.voxel_size as f64);
        require_positive(&mut problems, "dbscan_eps", self.dbscan_eps as f64);
        require_non_negative(
            &mut problems,
            "occluder_margin_eps",
            self.occluder_margin_eps as f64,
        );
        require_non_negative(&mut problems, "depth_jump_eps", self.depth_jump_eps as f64);
        require_non_negative(
            &mut problems,
            "depth_step_ratio",
            self.depth_step_ratio as f64,
        );
        require_at_least_one(
            &mut problems,
            "occluder_invalid_px",
            self.occluder_invalid_px as u64,
        );
        require_at_least_one(
            &mut problems,
            "dbscan_min_points",
            self.dbscan_min_points as u64,
        );
        problems
    }
}

/// The back-projector's kind name.
pub const KIND: &str = "back_projector/dbscan";

const MASKS: InPort<MaskSet> = InPort::new("masks");
const EMBEDDED: InPort<EmbeddedMasks> = InPort::new("embedded");
const SEGMENTS: OutPort<Segments3D> = OutPort::new("segments");

core3d_api::inputs! {
    /// What the back-projector receives: masks, or masks with their embeddings.
    enum Received {
        Masks(MaskSet) = MASKS,
        Embedded(EmbeddedMasks) = EMBEDDED,
    }
}

pub fn descriptors() -> Vec<OperatorDescriptor> {
    vec![OperatorDescriptor::new::<BackProjectorParams, _>(
        KIND,
        "Masks to world-space 3D segments: pinhole back-projection, voxel downsampling, DBSCAN split",
        |params, context| {
            Ok(NodeInstance::Operator(Box::new(BackProjectorNode {
                projector: BackProjector { params },
                segments: context.output(SEGMENTS)?,
            })))
        },
    )
    .input(MASKS.spec("masks without embeddings").optional())
    .input(EMBEDDED.spec("masks with embeddings").optional())
    .exactly_one_of(&["masks", "embedded"])
    .output(SEGMENTS.spec("3D segments per frame"))
    .replicable()
    .formerly("back_projector")]
}

pub struct BackProjector {
    pub params: BackProjectorParams,
}

/// The node: the back-projector and the handle of its output.
struct BackProjectorNode {
    projector: BackProjector,
    segments: Output<Segments3D>,
}

/// A mask's pixels with valid depth, lifted to the world.
pub struct Lifted {
    pub pixels: Vec<(u32, u32)>,
    pub depths: Vec<f32>,
    /// Interleaved world x y z.
    pub points: Vec<f32>,
    pub colors: Vec<u8>,
}

/// Lifts the valid-depth pixels of `mask` (the pinhole model, then the camera pose).
pub fn lift(frame: &Frame, mask: &Mask) -> Lifted {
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
        if !valid_depth(depth) {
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

/// In an owner grid: a mask pixel without valid depth, which may join the segments around it.
const BRIDGE: u32 = u32::MAX;

/// Which pairs of segments have 4-neighbouring pixels: `owner[(y - y0) * width + (x - x0)]`
/// is 1 + the segment of each pixel of the mask's box, 0 for none, `BRIDGE` for a mask pixel
/// without depth. Segments that border one 4-connected run of `BRIDGE` pixels touch as well:
/// depth sensors lose depth at object edges, which would otherwise part a vase from the couch
/// behind it as if something stood between them. Lists come out sorted.
fn touching_segments(owner: &[u32], width: usize, segments: usize) -> Vec<Vec<u32>> {
    let mut touching: Vec<Vec<u32>> = vec![Vec::new(); segments];
    let mut note = |a: u32, b: u32| {
        if a != 0 && b != 0 && a != BRIDGE && b != BRIDGE && a != b {
            touching[a as usize - 1].push(b - 1);
            touching[b as usize - 1].push(a - 1);
        }
    };
    let height = owner.len().checked_div(width).unwrap_or(0);
    for y in 0..height {
        for x in 0..width {
            let here = owner[y * width + x];
            if x + 1 < width {
                note(here, owner[y * width + x + 1]);
            }
            if y + 1 < height {
                note(here, owner[(y + 1) * width + x]);
            }
        }
    }
    // Runs of bridge pixels, flood-filled; every pair of segments around one run touches.
    let mut visited = vec![false; owner.len()];
    let mut stack = Vec::new();
    for start in 0..owner.len() {
        if owner[start] != BRIDGE || visited[start] {
            continue;
        }
        visited[start] = true;
        stack.push(start);
        let mut around: Vec<u32> = Vec::new();
        while let Some(cell) = stack.pop() {
            let (x, y) = (cell % width, cell / width);
            let mut neighbours = [None; 4];
            if x > 0 {
                neighbours[0] = Some(cell - 1);
            }
            if x + 1 < width {
                neighbours[1] = Some(cell + 1);
            }
            if y > 0 {
                neighbours[2] = Some(cell - width);
            }
            if y + 1 < height {
                neighbours[3] = Some(cell + width);
            }
            for next in neighbours.into_iter().flatten() {
                match owner[next] {
                    0 => {}
                    BRIDGE => {
                        if !visited[next] {
                            visited[next] = true;
                            stack.push(next);
                        }
                    }
                    segment => around.push(segment),
                }
            }
        }
        around.sort_unstable();
        around.dedup();
        for (i, &a) in around.iter().enumerate() {
            for &b in &around[i + 1..] {
                note(a, b);
            }
        }
    }
    for list in &mut touching {
        list.sort_unstable();
        list.dedup();
    }
    touching
}

/// Box-local pixel coordinates (x, y).
type Pixel = (usize, usize);

/// Boundary pixels kept per piece when looking for the pieces' nearest pixels, and the
/// nearest pairs whose line is searched for an occluder.
const BOUNDARY_SAMPLES: usize = 256;
const NEAREST_LINES: usize = 8;

/// Each piece's pixels (owner values 1..=`count`) with a 4-neighbour outside it, at most
/// `BOUNDARY_SAMPLES` of them spread evenly, as box-local coordinates in row order: one pass
/// over the box for all pieces.
fn boundaries(owner: &[u32], width: usize, count: usize) -> Vec<Vec<Pixel>> {
    let height = owner.len().checked_div(width).unwrap_or(0);
    let at = |x: usize, y: usize| owner[y * width + x];
    let mut found: Vec<Vec<Pixel>> = vec![Vec::new(); count];
    for y in 0..height {
        for x in 0..width {
            let piece = at(x, y);
            if piece == 0 || piece as usize > count {
                continue;
            }
            let edge = x == 0
                || y == 0
                || x + 1 == width
                || y + 1 == height
                || at(x - 1, y) != piece
                || at(x + 1, y) != piece
                || at(x, y - 1) != piece
                || at(x, y + 1) != piece;
            if edge {
                found[piece as usize - 1].push((x, y));
            }
        }
    }
    for list in &mut found {
        let stride = list.len().div_ceil(BOUNDARY_SAMPLES).max(1);
        if stride > 1 {
            *list = list.iter().copied().step_by(stride).collect();
        }
    }
    found
}

fn squared_distance(a: Pixel, b: Pixel) -> usize {
    a.0.abs_diff(b.0).pow(2) + a.1.abs_diff(b.1).pow(2)
}

/// The pixel of `sorted` (sorted by x, then y) nearest to `a`, the smallest (x, y) among
/// equally near ones, with its squared distance: the exact answer of a scan over all of them,
/// found by walking out from `a`'s column until the columns are farther than the best.
fn nearest(sorted: &[Pixel], a: Pixel) -> Option<(usize, Pixel)> {
    let start = sorted.partition_point(|p| p.0 < a.0);
    let mut best: Option<(usize, Pixel)> = None;
    let mut consider = |p: Pixel| -> bool {
        let column = a.0.abs_diff(p.0).pow(2);
        if best.is_some_and(|(d, _)| column > d) {
            return false;
        }
        let candidate = (squared_distance(a, p), p);
        if best.is_none_or(|b| candidate < b) {
            best = Some(candidate);
        }
        true
    };
    for &p in &sorted[start..] {
        if !consider(p) {
            break;
        }
    }
    for &p in sorted[..start].iter().rev() {
        if !consider(p) {
            break;
        }
    }
    best
}

/// How far two pieces' nearest pixels may differ in depth and still be one surface across a
/// gap, and how far in front of both a pixel between them must be to be an occluder (m).
#[derive(Clone, Copy)]
struct CutLimits {
    depth_jump: f32,
    occluder_margin: f32,
    /// Consecutive pixels without depth on the line that count as a possible occluder.
    invalid_run: usize,
    /// A step between neighbouring valid depths on the line of at most max(depth_jump,
    /// this x depth) keeps one surface.
    step_ratio: f32,
}

/// Whether the pieces at the two ends of the straight line `ends` (box-local) were cut apart:
/// their depths continue across the gap, or along the line (every step between neighbouring
/// valid depths within max(`depth_jump`, `step_ratio` x depth): one sloping surface), or on
/// the line, among pixels other than the two pieces' own, one has valid depth in front of both
/// ends by more than the margin or `invalid_run` consecutive ones have no valid depth (an
/// occluder the sensor gave no depth, wider than the rim it loses at an object's edge).
fn cut_on_line(
    frame: &Frame,
    owner: &[u32],
    width: usize,
    origin: (u32, u32),
    ends: [(usize, usize); 2],
    pieces: [u32; 2],
    limits: CutLimits,
) -> bool {
    let depth = |(x, y): (usize, usize)| frame.depth_at(origin.0 + x as u32, origin.1 + y as u32);
    let (near, far) = (depth(ends[0]), depth(ends[1]));
    if (near - far).abs() <= limits.depth_jump {
        return true;
    }
    let continues =
        |a: f32, b: f32| (a - b).abs() <= limits.depth_jump.max(limits.step_ratio * a.max(b));
    let limit = near.min(far) - limits.occluder_margin;
    let (dx, dy) = (
        ends[1].0 as f64 - ends[0].0 as f64,
        ends[1].1 as f64 - ends[0].1 as f64,
    );
    let steps = dx.abs().max(dy.abs()) as usize;
    let (mut invalid, mut previous, mut smooth) = (0, near, true);
    for step in 1..steps {
        let t = step as f64 / steps as f64;
        let x = (ends[0].0 as f64 + t * dx).round() as usize;
        let y = (ends[0].1 as f64 + t * dy).round() as usize;
        let own = pieces.contains(&owner[y * width + x]);
        let d = depth((x, y));
        if !valid_depth(d) {
            invalid = if own { 0 } else { invalid + 1 };
            if invalid >= limits.invalid_run {
                return true;
            }
            continue;
        }
        invalid = 0;
        if !own && d < limit {
            return true;
        }
        smooth &= continues(previous, d);
        previous = d;
    }
    smooth && continues(previous, far)
}

/// Whether two pieces were cut apart rather than parted by depth (see `cut_on_line`), on
/// the lines between the `NEAREST_LINES` closest pairs of their boundary pixels (each list
/// sorted, as `nearest` needs).
fn cut_apart(
    frame: &Frame,
    owner: &[u32],
    width: usize,
    origin: (u32, u32),
    boundaries: [&[(usize, usize)]; 2],
    pieces: [u32; 2],
    limits: CutLimits,
) -> bool {
    let mut pairs: Vec<(usize, Pixel, Pixel)> = boundaries[0]
        .iter()
        .filter_map(|&a| nearest(boundaries[1], a).map(|(d, b)| (d, a, b)))
        .collect();
    pairs.sort_unstable();
    pairs
        .iter()
        .take(NEAREST_LINES)
        .any(|&(_, a, b)| cut_on_line(frame, owner, width, origin, [a, b], pieces, limits))
}

impl BackProjector {
    /// Marks as touching the pairs of pieces that do not touch but were parted by depth: a
    /// depth jump between their nearest pixels with nothing in front of both between them (a
    /// rim the mask leaves out, pixels in between in depth), not an occluder or a hole.
    fn touch_unless_occluded(
        &self,
        frame: &Frame,
        owner: &[u32],
        width: usize,
        origin: (u32, u32),
        touching: &mut [Vec<u32>],
    ) {
        let count = touching.len();
        if !self.params.require_occluder || count < 2 {
            return;
        }
        let limits = CutLimits {
            depth_jump: self.params.depth_jump_eps * self.params.dbscan_eps,
            occluder_margin: self.params.occluder_margin_eps * self.params.dbscan_eps,
            invalid_run: self.params.occluder_invalid_px as usize,
            step_ratio: self.params.depth_step_ratio,
        };
        // Sorted once here, not once per pair in `cut_apart`.
        let mut boundaries = boundaries(owner, width, count);
        for list in &mut boundaries {
            list.sort_unstable();
        }
        for a in 0..count {
            for b in a + 1..count {
                if touching[a].contains(&(b as u32)) {
                    continue;
                }
                let pieces = [a as u32 + 1, b as u32 + 1];
                let sides = [boundaries[a].as_slice(), boundaries[b].as_slice()];
                if !cut_apart(frame, owner, width, origin, sides, pieces, limits) {
                    touching[a].push(b as u32);
                    touching[b].push(a as u32);
                }
            }
        }
        for list in touching.iter_mut() {
            list.sort_unstable();
        }
    }

    /// Voxel-downsampled points, their colours and each lifted point's slot among them.
    fn downsampled(&self, lifted: &Lifted) -> (Vec<f32>, Vec<u8>, Vec<u32>) {
        if self.params.voxel_size > 0.0 {
            voxel::downsample(&lifted.points, &lifted.colors, self.params.voxel_size)
        } else {
            let identity = (0..lifted.pixels.len() as u32).collect();
            (lifted.points.clone(), lifted.colors.clone(), identity)
        }
    }

    /// The segments of one mask: one per DBSCAN cluster that is large enough, in cluster order.
    /// Each pass is linear in the mask's pixels; nothing scans all pixels per cluster.
    pub fn split(&self, frame: &Frame, mask: &Mask) -> Vec<Segment3D> {
        let lifted = lift(frame, mask);
        if lifted.pixels.is_empty() {
            return Vec::new();
        }
        let (points, colors, assignment) = self.downsampled(&lifted);
        let labels = dbscan(
            &points,
            self.params.dbscan_eps,
            self.params.dbscan_min_points,
        );
        let cluster_count = labels.iter().flatten().max().map_or(0, |&m| m as usize + 1);
        let mut members: Vec<Vec<u32>> = vec![Vec::new(); cluster_count];
        for (i, label) in labels.iter().enumerate() {
            if let Some(cluster) = label {
                members[*cluster as usize].push(i as u32);
            }
        }
        // Pixels and depth sum of each cluster large enough to keep.
        let large = |cluster: usize| members[cluster].len() >= self.params.min_segment_points;
        let mut pixels: Vec<Vec<(u32, u32)>> = vec![Vec::new(); cluster_count];
        let mut depth_sums = vec![0.0f64; cluster_count];
        for (p, &slot) in assignment.iter().enumerate() {
            if let Some(cluster) = labels[slot as usize] {
                let cluster = cluster as usize;
                if large(cluster) {
                    pixels[cluster].push(lifted.pixels[p]);
                    depth_sums[cluster] += lifted.depths[p] as f64;
                }
            }
        }
        let mut segments = Vec::new();
        let mut segment_of_cluster: Vec<u32> = vec![0; cluster_count];
        for cluster in (0..cluster_count).filter(|&c| large(c)) {
            let cluster_pixels = &pixels[cluster];
            let Some(cluster_mask) = Mask::from_pixels(cluster_pixels, mask.score, mask.level)
            else {
                continue;
            };
            let mut segment_points = Vec::with_capacity(3 * members[cluster].len());
            let mut segment_colors = Vec::with_capacity(3 * members[cluster].len());
            for &i in &members[cluster] {
                let i = i as usize;
                segment_points.extend_from_slice(&points[3 * i..3 * i + 3]);
                segment_colors.extend_from_slice(&colors[3 * i..3 * i + 3]);
            }
            segments.push(Segment3D {
                mask: cluster_mask,
                points: F32Array(segment_points),
                colors: segment_colors,
                pixel_count: cluster_pixels.len() as u32,
                mean_depth_m: (depth_sums[cluster] / cluster_pixels.len() as f64) as f32,
                embedding: None,
                semantic_weight: 1.0,
                source_mask: 0,
                touching: Vec::new(),
            });
            segment_of_cluster[cluster] = segments.len() as u32;
        }
        // Which kept segments touch in the image (4-neighbours): those were split by depth.
        let bbox = mask.bbox;
        let width = bbox.width() as usize;
        let mut owner = vec![0u32; width * bbox.height() as usize];
        if self.params.touch_through_invalid_depth {
            for (x, y) in mask.pixels() {
                let depth = frame.depth_at(x, y);
                if !valid_depth(depth) {
                    owner[(y - bbox.y0) as usize * width + (x - bbox.x0) as usize] = BRIDGE;
                }
            }
        }
        for (p, &slot) in assignment.iter().enumerate() {
            if let Some(cluster) = labels[slot as usize] {
                let (x, y) = lifted.pixels[p];
                owner[(y - bbox.y0) as usize * width + (x - bbox.x0) as usize] =
                    segment_of_cluster[cluster as usize];
            }
        }
        let mut touching = touching_segments(&owner, width, segments.len());
        self.touch_unless_occluded(frame, &owner, width, (bbox.x0, bbox.y0), &mut touching);
        for (segment, list) in segments.iter_mut().zip(touching) {
            // Local indices for now; `process` turns them into frame-wide indices.
            segment.touching = list;
        }
        segments
    }
}

impl Operator for BackProjectorNode {
    fn process(&mut self, input: &Input, outputs: &mut Outputs<'_>) -> Result<(), OperatorError> {
        let segments = self.projector.project(input)?;
        self.segments.send(outputs, input.seq, segments)
    }
}

impl BackProjector {
    /// The 3D segments of the masks that arrived in `input`.
    fn project(&self, input: &Input) -> Result<Segments3D, OperatorError> {
        let (mask_set, embedded) = match Received::read(input)? {
            Received::Embedded(embedded) => (embedded.mask_set.clone(), Some(embedded)),
            Received::Masks(masks) => (masks, None),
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
        Ok(Segments3D {
            camera: frame.camera_view(),
            segments,
        })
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
                touch_through_invalid_depth: true,
                require_occluder: true,
                occluder_margin_eps: 0.25,
                depth_jump_eps: 1.0,
                occluder_invalid_px: 12,
                depth_step_ratio: 0.03,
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

    /// The split as it was before the linear passes (a scan of all pixels per cluster and a
    /// hash map by pixel for touching), kept as the definition the fast path must match.
    fn split_reference(projector: &BackProjector, frame: &Frame, mask: &Mask) -> Vec<Segment3D> {
        let lifted = lift(frame, mask);
        if lifted.pixels.is_empty() {
            return Vec::new();
        }
        let (points, colors, assignment) = projector.downsampled(&lifted);
        let params = &projector.params;
        let labels = core3d_geometry::dbscan::sequential(
            &points,
            params.dbscan_eps,
            params.dbscan_min_points,
        );
        let cluster_count = labels.iter().flatten().max().map_or(0, |&m| m as usize + 1);
        let mut segments = Vec::new();
        let mut kept_clusters: Vec<u32> = Vec::new();
        for cluster in 0..cluster_count as u32 {
            let members: Vec<usize> = (0..labels.len())
                .filter(|&i| labels[i] == Some(cluster))
                .collect();
            if members.len() < params.min_segment_points {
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
            let cluster_mask = Mask::from_pixels(&pixels, mask.score, mask.level).unwrap();
            let mut segment_points = Vec::new();
            let mut segment_colors = Vec::new();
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
        let mut cluster_of_pixel = std::collections::HashMap::new();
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
            segment.touching = list;
        }
        segments
    }

    /// A 64x48 frame with three depth layers (a far wall, a near box cut by a gap, a lone
    /// pillar) and holes of invalid depth, seen by a rotated camera.
    fn layered_frame() -> Frame {
        let (width, height) = (64u32, 48u32);
        let mut depth = vec![3.0f32; (width * height) as usize];
        let mut rgb = vec![0u8; 3 * depth.len()];
        for y in 0..height {
            for x in 0..width {
                let i = (y * width + x) as usize;
                if (10..30).contains(&x) && (8..40).contains(&y) && x != 20 && x != 21 {
                    depth[i] = 1.2 + 0.004 * y as f32;
                }
                if (44..50).contains(&x) && (5..45).contains(&y) {
                    depth[i] = 2.0;
                }
                if (x * 7 + y * 13) % 29 == 0 {
                    depth[i] = 0.0;
                }
                rgb[3 * i] = (x * 4) as u8;
                rgb[3 * i + 1] = (y * 5) as u8;
                rgb[3 * i + 2] = 99;
            }
        }
        let (c, s) = (0.8f64.cos(), 0.8f64.sin());
        Frame {
            index: 0,
            timestamp_s: 0.0,
            width,
            height,
            rgb,
            depth_m: F32Array(depth),
            camera_to_world: [
                c, -s, 0.0, 1.5, s, c, 0.0, -0.7, 0.0, 0.0, 1.0, 0.3, 0.0, 0.0, 0.0, 1.0,
            ],
            intrinsics: Intrinsics {
                fx: 60.0,
                fy: 60.0,
                cx: 31.5,
                cy: 23.5,
            },
            source: "layers".into(),
        }
    }

    #[test]
    fn the_linear_split_matches_the_reference_split() {
        let frame = layered_frame();
        let all: Vec<(u32, u32)> = (0..frame.height)
            .flat_map(|y| (0..frame.width).map(move |x| (x, y)))
            .collect();
        let right: Vec<(u32, u32)> = all.iter().copied().filter(|p| p.0 >= 15).collect();
        let masks = [
            Mask::from_pixels(&all, 0.9, 1).unwrap(),
            Mask::from_pixels(&right, 0.5, 0).unwrap(),
        ];
        let mut splits = 0;
        for params in [
            BackProjectorParams {
                voxel_size: 0.0,
                dbscan_eps: 0.08,
                dbscan_min_points: 4,
                min_segment_points: 5,
                touch_through_invalid_depth: false,
                require_occluder: false,
                occluder_margin_eps: 0.25,
                depth_jump_eps: 1.0,
                occluder_invalid_px: 12,
                depth_step_ratio: 0.03,
            },
            BackProjectorParams {
                voxel_size: 0.02,
                dbscan_eps: 0.1,
                dbscan_min_points: 3,
                min_segment_points: 20,
                touch_through_invalid_depth: false,
                require_occluder: false,
                occluder_margin_eps: 0.25,
                depth_jump_eps: 1.0,
                occluder_invalid_px: 12,
                depth_step_ratio: 0.03,
            },
        ] {
            let projector = BackProjector { params };
            for mask in &masks {
                let fast = projector.split(&frame, mask);
                let reference = split_reference(&projector, &frame, mask);
                assert_eq!(fast.len(), reference.len());
                splits += fast.len();
                for (a, b) in fast.iter().zip(&reference) {
                    assert_eq!(a.mask, b.mask);
                    assert_eq!(a.points.0, b.points.0);
                    assert_eq!(a.colors, b.colors);
                    assert_eq!(a.pixel_count, b.pixel_count);
                    assert_eq!(a.mean_depth_m, b.mean_depth_m);
                    assert_eq!(a.touching, b.touching);
                }
            }
        }
        // Several segments, some touching, so the comparison covers every field.
        assert!(splits >= 6, "{splits}");
    }

    #[test]
    fn touching_is_read_from_4_neighbours() {
        // A 3x3 box: segment 1 on the left column, 2 in the middle top, 3 at bottom right,
        // empty elsewhere. 1 touches 2 (side by side at the top); 2 and 3 only meet
        // diagonally, which does not count.
        let owner = [
            1, 2, 0, //
            1, 0, 0, //
            0, 0, 3,
        ];
        assert_eq!(
            touching_segments(&owner, 3, 3),
            vec![vec![1], vec![0], vec![]]
        );
        // Vertical neighbours: 1 above 2.
        assert_eq!(touching_segments(&[1, 2], 1, 2), vec![vec![1], vec![0]]);
    }

    #[test]
    fn pieces_parted_by_invalid_depth_touch_and_pieces_parted_by_nothing_do_not() {
        // fx = 10 on the 8x1 strip: pixels 0..3 at 1 m (a vase), pixel 3 without depth (its
        // edge), pixels 4..8 at 3 m (the couch). Without depth at pixel 3 the two pieces have
        // no 4-neighbouring pixels; through the invalid pixel they touch: split by depth.
        let mut frame = strip();
        frame.intrinsics.fx = 10.0;
        frame.intrinsics.fy = 10.0;
        frame.depth_m.0 = vec![1.0, 1.0, 1.0, 0.0, 3.0, 3.0, 3.0, 3.0];
        let params = BackProjectorParams {
            voxel_size: 0.0,
            dbscan_eps: 0.5,
            dbscan_min_points: 2,
            min_segment_points: 1,
            touch_through_invalid_depth: true,
            require_occluder: true,
            occluder_margin_eps: 0.25,
            depth_jump_eps: 1.0,
            occluder_invalid_px: 12,
            depth_step_ratio: 0.03,
        };
        let projector = BackProjector {
            params: params.clone(),
        };
        let segments = projector.split(&frame, &everything(&frame));
        assert_eq!(segments.len(), 2);
        assert_eq!(segments[0].touching, vec![1]);
        assert_eq!(segments[1].touching, vec![0]);
        let strict = BackProjector {
            params: BackProjectorParams {
                touch_through_invalid_depth: false,
                require_occluder: false,
                ..params.clone()
            },
        };
        let segments = strict.split(&frame, &everything(&frame));
        assert!(segments[0].touching.is_empty() && segments[1].touching.is_empty());
        // A mask with a gap of pixels outside it, in front of both pieces (an occluder at
        // 0.5 m, in front of 1 m by more than 0.25 * eps = 0.125 m), stays non-touching.
        frame.depth_m.0[3] = 0.5;
        let gapped: Vec<(u32, u32)> = [0, 1, 2, 4, 5, 6, 7].iter().map(|&x| (x, 0)).collect();
        let mask = Mask::from_pixels(&gapped, 1.0, 0).unwrap();
        let segments = projector.split(&frame, &mask);
        assert_eq!(segments.len(), 2);
        assert!(segments[0].touching.is_empty());
    }

    /// The strip at fx = 10 with a vase (pixels 0..3 at 1 m) and a couch (pixels 4..8 at 3 m)
    /// and pixel 3 between them at `between` m (0: no depth), split with the mask that leaves
    /// pixel 3 out (as oracle masks leave out invalid depth).
    fn pieces_around(between: f32, params: &BackProjectorParams) -> Vec<Segment3D> {
        let mut frame = strip();
        frame.intrinsics.fx = 10.0;
        frame.intrinsics.fy = 10.0;
        frame.depth_m.0 = vec![1.0, 1.0, 1.0, between, 3.0, 3.0, 3.0, 3.0];
        let gapped: Vec<(u32, u32)> = [0, 1, 2, 4, 5, 6, 7].iter().map(|&x| (x, 0)).collect();
        let mask = Mask::from_pixels(&gapped, 1.0, 0).unwrap();
        let projector = BackProjector {
            params: params.clone(),
        };
        projector.split(&frame, &mask)
    }

    fn strip_params() -> BackProjectorParams {
        BackProjectorParams {
            voxel_size: 0.0,
            dbscan_eps: 0.5,
            dbscan_min_points: 2,
            min_segment_points: 1,
            ..BackProjectorParams::default()
        }
    }

    #[test]
    fn pieces_parted_by_a_rim_the_mask_leaves_out_touch() {
        // The invalid pixel is not in the mask, so no bridge joins the pieces; nothing in front
        // of both lies between them: split by depth.
        let segments = pieces_around(0.0, &strip_params());
        assert_eq!(segments.len(), 2);
        assert_eq!(segments[0].touching, vec![1]);
        assert_eq!(segments[1].touching, vec![0]);
        // Without the guard they would count as cut by an occluder.
        let unguarded = BackProjectorParams {
            require_occluder: false,
            ..strip_params()
        };
        assert!(pieces_around(0.0, &unguarded)[0].touching.is_empty());
    }

    #[test]
    fn pieces_parted_by_a_depth_jump_touch() {
        // Pixel 3 at 2 m: in front of the couch, behind the vase (a pixel in between in depth,
        // or the wall seen past the vase's edge): no occluder of both.
        for between in [2.0, 1.0, 0.9, 5.0] {
            let segments = pieces_around(between, &strip_params());
            assert_eq!(segments.len(), 2, "{between}");
            assert_eq!(segments[0].touching, vec![1], "{between}");
        }
        // 0.87 m is in front of the vase's 1 m by more than 0.25 * 0.5 = 0.125 m: an occluder.
        let segments = pieces_around(0.87, &strip_params());
        assert!(segments[0].touching.is_empty());
        // A larger margin (0.3 * 0.5 = 0.15 m) no longer counts it.
        let wide = BackProjectorParams {
            occluder_margin_eps: 0.3,
            ..strip_params()
        };
        assert_eq!(pieces_around(0.87, &wide)[0].touching, vec![1]);
    }

    #[test]
    fn a_wall_across_a_stripe_without_depth_stays_cut() {
        // The strip at fx = 10: a wall at 2 m in pixels 0..3 and 4..8, pixel 3 without depth
        // and outside the mask. The pieces are 0.4 m apart (more than eps 0.3), but their
        // nearest pixels lie at the same depth: one surface across a hole, cut apart.
        let mut frame = strip();
        frame.intrinsics.fx = 10.0;
        frame.intrinsics.fy = 10.0;
        frame.depth_m.0 = vec![2.0, 2.0, 2.0, 0.0, 2.0, 2.0, 2.0, 2.0];
        let gapped: Vec<(u32, u32)> = [0, 1, 2, 4, 5, 6, 7].iter().map(|&x| (x, 0)).collect();
        let mask = Mask::from_pixels(&gapped, 1.0, 0).unwrap();
        let params = BackProjectorParams {
            dbscan_eps: 0.3,
            ..strip_params()
        };
        let projector = BackProjector {
            params: params.clone(),
        };
        let segments = projector.split(&frame, &mask);
        assert_eq!(segments.len(), 2);
        assert!(segments[0].touching.is_empty());
        // Across a 0.5 m step (pixels 4..8 at 2.5 m) it is a depth split.
        frame.depth_m.0[4..].fill(2.5);
        let segments = projector.split(&frame, &mask);
        assert_eq!(segments.len(), 2);
        assert_eq!(segments[0].touching, vec![1]);
        // A depth_jump_eps of 2 (0.6 m) takes the step for one surface.
        let lenient = BackProjector {
            params: BackProjectorParams {
                depth_jump_eps: 2.0,
                ..params
            },
        };
        assert!(lenient.split(&frame, &mask)[0].touching.is_empty());
    }

    #[test]
    fn a_wall_cut_by_a_cabinet_in_front_stays_cut() {
        // 12x6 frame, fx = fy = 10: a wall at 3 m, a cabinet at 1.5 m over columns 4..8. The
        // wall mask (every wall pixel) falls into two pieces that are 1.2 m apart at 3 m, with
        // the cabinet in front of both between them: a legitimate occlusion cut.
        let (width, height) = (12u32, 6u32);
        // The wall turns away: its right piece at 3.6 m, a step larger than depth_jump_eps
        // (1 * eps = 0.5 m), so only the cabinet in front makes it a cut.
        let mut depth = vec![3.0f32; (width * height) as usize];
        for y in 0..height {
            for x in 4..12 {
                depth[(y * width + x) as usize] = if x < 8 { 1.5 } else { 3.6 };
            }
        }
        let mut frame = strip();
        frame.width = width;
        frame.height = height;
        frame.rgb = vec![50; 3 * depth.len()];
        frame.depth_m = F32Array(depth);
        frame.intrinsics = Intrinsics {
            fx: 10.0,
            fy: 10.0,
            cx: 5.5,
            cy: 2.5,
        };
        let wall: Vec<(u32, u32)> = (0..height)
            .flat_map(|y| (0..width).map(move |x| (x, y)))
            .filter(|&(x, _)| !(4..8).contains(&x))
            .collect();
        let mask = Mask::from_pixels(&wall, 1.0, 0).unwrap();
        let projector = BackProjector {
            params: strip_params(),
        };
        let segments = projector.split(&frame, &mask);
        assert_eq!(segments.len(), 2);
        assert!(segments[0].touching.is_empty() && segments[1].touching.is_empty());
        // A window behind (5 m) instead of the cabinet: nothing in front, a depth split.
        for y in 0..height {
            for x in 4..8 {
                frame.depth_m.0[(y * width + x) as usize] = 5.0;
            }
        }
        assert_eq!(projector.split(&frame, &mask)[0].touching, vec![1]);
    }

    #[test]
    fn a_run_of_bridge_pixels_joins_every_segment_around_it() {
        // Segments 1, 2, 3 around one run of bridge pixels (B); segment 4 touches only 3.
        const B: u32 = BRIDGE;
        let owner = [
            1, B, 2, //
            0, B, 0, //
            3, B, 0, //
            4, 0, 0,
        ];
        assert_eq!(
            touching_segments(&owner, 3, 4),
            vec![vec![1, 2], vec![0, 2], vec![0, 1, 3], vec![2]]
        );
    }

    /// A `width`x1 frame at fx = fy = 10 with the given depths, and the mask of its pixels
    /// with valid depth (as oracle masks leave invalid depth out).
    fn row(depths: &[f32]) -> (Frame, Mask) {
        row_at(depths, 10.0)
    }

    fn row_at(depths: &[f32], focal: f64) -> (Frame, Mask) {
        let mut frame = strip();
        frame.width = depths.len() as u32;
        frame.rgb = vec![50; 3 * depths.len()];
        frame.depth_m = F32Array(depths.to_vec());
        frame.intrinsics.fx = focal;
        frame.intrinsics.fy = focal;
        frame.intrinsics.cx = depths.len() as f64 / 2.0;
        let valid: Vec<(u32, u32)> = (0..depths.len() as u32)
            .filter(|&x| depths[x as usize] > 0.0)
            .map(|x| (x, 0))
            .collect();
        let mask = Mask::from_pixels(&valid, 1.0, 0).unwrap();
        (frame, mask)
    }

    #[test]
    fn floor_pieces_around_an_occluder_without_depth_are_cut_apart() {
        // A floor receding from 1.5 m (pixels 0..10) to 3 m (pixels 30..40), a black sofa
        // without depth over pixels 10..30 between them: 20 invalid pixels, at least the
        // default 12, a possible occluder, so the pieces stay join-eligible siblings.
        let mut depths = vec![1.5f32; 10];
        depths.extend([0.0; 20]);
        depths.extend([3.0; 10]);
        let (frame, mask) = row(&depths);
        let projector = BackProjector {
            params: strip_params(),
        };
        let segments = projector.split(&frame, &mask);
        assert_eq!(segments.len(), 2);
        assert!(segments[0].touching.is_empty() && segments[1].touching.is_empty());
        // Asking for a run of 21 pixels, the 20 of the sofa read as a rim: a depth split.
        let strict = BackProjector {
            params: BackProjectorParams {
                occluder_invalid_px: 21,
                ..strip_params()
            },
        };
        assert_eq!(strict.split(&frame, &mask)[0].touching, vec![1]);
        // 20 is enough at occluder_invalid_px = 20 (a run of exactly the width counts).
        let exact = BackProjector {
            params: BackProjectorParams {
                occluder_invalid_px: 20,
                ..strip_params()
            },
        };
        assert!(exact.split(&frame, &mask)[0].touching.is_empty());
        // Without the guard the pieces are siblings too (main's rule).
        let unguarded = BackProjector {
            params: BackProjectorParams {
                require_occluder: false,
                ..strip_params()
            },
        };
        assert!(unguarded.split(&frame, &mask)[0].touching.is_empty());
    }

    #[test]
    fn a_vase_with_a_thin_invalid_rim_stays_a_depth_split() {
        // A vase at 1 m (pixels 0..6), a 4-pixel rim without depth that the mask leaves out
        // (pixels 6..10), the couch at 3 m (pixels 10..20): thinner than 12, a depth split.
        let mut depths = vec![1.0f32; 6];
        depths.extend([0.0; 4]);
        depths.extend([3.0; 10]);
        let (frame, mask) = row(&depths);
        let projector = BackProjector {
            params: strip_params(),
        };
        let segments = projector.split(&frame, &mask);
        assert_eq!(segments.len(), 2);
        assert_eq!(segments[0].touching, vec![1]);
        assert_eq!(segments[1].touching, vec![0]);
        // A rim of 4 is an occluder once occluder_invalid_px is 4.
        let loose = BackProjector {
            params: BackProjectorParams {
                occluder_invalid_px: 4,
                ..strip_params()
            },
        };
        assert!(loose.split(&frame, &mask)[0].touching.is_empty());
        // Runs of invalid pixels parted by a valid one behind both (pixel 8, a window at 5 m,
        // outside the mask) do not add up: 2 + 1 invalid pixels at occluder_invalid_px = 3.
        let mut broken = depths.clone();
        broken[8] = 5.0;
        let (frame, _) = row(&broken);
        let three = BackProjector {
            params: BackProjectorParams {
                occluder_invalid_px: 3,
                ..strip_params()
            },
        };
        assert_eq!(three.split(&frame, &mask)[0].touching, vec![1]);
    }

    #[test]
    fn stripes_of_a_far_floor_cut_by_depth_steps_are_one_surface() {
        // fx = 100: pixels 0.06 m apart at 6 m. A far floor whose depth the sensor quantises in
        // steps of 0.12 m: stripes of 5 pixels at 6.0, 6.12, 6.24, 6.36 m, each its own DBSCAN
        // piece at eps 0.1. Neighbouring stripes touch; stripes 0 and 2 are parted by stripe 1,
        // whose steps (0.12 m) are within 0.03 x 6.24 = 0.187 m: one surface, cut apart.
        let depths: Vec<f32> = (0..20).map(|x| 6.0 + 0.12 * (x / 5) as f32).collect();
        let (frame, mask) = row_at(&depths, 100.0);
        let params = BackProjectorParams {
            voxel_size: 0.0,
            dbscan_eps: 0.1,
            dbscan_min_points: 2,
            min_segment_points: 1,
            ..BackProjectorParams::default()
        };
        let projector = BackProjector {
            params: params.clone(),
        };
        let segments = projector.split(&frame, &mask);
        assert_eq!(segments.len(), 4);
        assert_eq!(segments[0].touching, vec![1]);
        assert_eq!(segments[1].touching, vec![0, 2]);
        assert_eq!(segments[3].touching, vec![2]);
        // Steps allowed only up to depth_jump_eps * eps = 0.1 m: every pair is a depth split.
        let strict = BackProjector {
            params: BackProjectorParams {
                depth_step_ratio: 0.0,
                ..params
            },
        };
        let segments = strict.split(&frame, &mask);
        assert_eq!(segments[0].touching, vec![1, 2, 3]);
        assert_eq!(segments[3].touching, vec![0, 1, 2]);
    }

    #[test]
    fn occluder_invalid_px_of_zero_is_rejected() {
        let params = BackProjectorParams {
            occluder_invalid_px: 0,
            ..BackProjectorParams::default()
        };
        let problems = params.check();
        assert_eq!(problems.len(), 1);
        assert!(format!("{problems:?}").contains("occluder_invalid_px"));
        assert!(BackProjectorParams::default().check().is_empty());
    }

    /// The per-piece scan the one-pass `boundaries` replaced, kept as its reference.
    fn boundary_of_one_piece(owner: &[u32], width: usize, piece: u32) -> Vec<Pixel> {
        let height = owner.len() / width;
        let at = |x: usize, y: usize| owner[y * width + x];
        let mut found = Vec::new();
        for y in 0..height {
            for x in 0..width {
                if at(x, y) != piece {
                    continue;
                }
                let edge = x == 0
                    || y == 0
                    || x + 1 == width
                    || y + 1 == height
                    || at(x - 1, y) != piece
                    || at(x + 1, y) != piece
                    || at(x, y - 1) != piece
                    || at(x, y + 1) != piece;
                if edge {
                    found.push((x, y));
                }
            }
        }
        let stride = found.len().div_ceil(BOUNDARY_SAMPLES).max(1);
        found.into_iter().step_by(stride).collect()
    }

    #[test]
    fn one_pass_boundaries_and_pruned_nearest_match_the_full_scans() {
        // Hand-computed: a 4x3 box, piece 1 a 3x3 block in columns 0..3 (its centre (1, 1) is
        // inside), piece 2 the pixel (3, 1).
        let owner = [
            1, 1, 1, 0, //
            1, 1, 1, 2, //
            1, 1, 1, 0,
        ];
        let found = boundaries(&owner, 4, 2);
        assert_eq!(
            found[0],
            vec![
                (0, 0),
                (1, 0),
                (2, 0),
                (0, 1),
                (2, 1),
                (0, 2),
                (1, 2),
                (2, 2)
            ]
        );
        assert_eq!(found[1], vec![(3, 1)]);
        assert_eq!(nearest(&[(3, 1)], (0, 0)), Some((10, (3, 1))));
        // Equally near: (1, 0) and (0, 1) from (0, 0) at 1: the smaller (x, y) wins.
        assert_eq!(nearest(&[(0, 1), (1, 0)], (0, 0)), Some((1, (0, 1))));
        assert_eq!(nearest(&[], (0, 0)), None);
        // Pseudo-random owner grids (a linear congruential sequence), large enough that
        // pieces have more than BOUNDARY_SAMPLES boundary pixels.
        let mut state = 12345u64;
        let mut next = |modulus: u64| {
            state = state
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            (state >> 33) % modulus
        };
        for (width, height, pieces) in [(7usize, 5usize, 3u32), (64, 48, 5), (300, 200, 4)] {
            let owner: Vec<u32> = (0..width * height)
                .map(|i| {
                    // Blocks of 8 columns share a piece, with noise, so pieces have insides.
                    let block = ((i % width) / 8) as u32 % (pieces + 1);
                    if next(10) == 0 {
                        next(pieces as u64 + 1) as u32
                    } else {
                        block
                    }
                })
                .collect();
            let found = boundaries(&owner, width, pieces as usize);
            for piece in 1..=pieces {
                let reference = boundary_of_one_piece(&owner, width, piece);
                assert_eq!(
                    found[piece as usize - 1],
                    reference,
                    "{width}x{height} {piece}"
                );
                assert!(reference.len() <= BOUNDARY_SAMPLES);
            }
            for a in 0..pieces as usize {
                for b in 0..pieces as usize {
                    let mut sorted = found[b].clone();
                    sorted.sort_unstable();
                    for &p in &found[a] {
                        let brute = found[b].iter().map(|&q| (squared_distance(p, q), q)).min();
                        assert_eq!(nearest(&sorted, p), brute);
                    }
                }
            }
        }
    }
}
