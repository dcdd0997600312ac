//! What the merger keeps of a component (a union-find set of segments) instead of the
//! segments themselves: per-voxel sums of its points, its IoV voxels, one view record per
//! segment and the weighted embedding sum. Its size is bounded by the object's extent, not by
//! the number of views, and two components join by folding the smaller into the larger.

use crate::geometry::fast_hash::IntMap;
use crate::geometry::voxel;
use core3d_api::{ObjectView, Segment3D};

/// Sums of the points (and colours) that fell into one point voxel.
#[derive(Clone, Debug)]
pub(crate) struct PointSum {
    pub(crate) xyz: [f64; 3],
    pub(crate) rgb: [u32; 3],
    pub(crate) count: u32,
    /// (segment id, point index) of the first point: the order points come out in, which is
    /// the order of first appearance over the members in segment order.
    pub(crate) first: u64,
}

#[derive(Clone, Debug, Default)]
pub(crate) struct Accumulator {
    pub(crate) points: IntMap<u64, PointSum>,
    /// IoV voxel keys of all members, sorted and de-duplicated.
    pub(crate) voxels: Vec<u64>,
    /// Member segment ids with their view records.
    pub(crate) views: Vec<(u32, ObjectView)>,
    pub(crate) embedding_sum: Option<Vec<f64>>,
    /// The lowest member whose embedding set `embedding_sum`'s length.
    pub(crate) embedding_owner: u32,
    pub(crate) weight_sum: f64,
}

impl Accumulator {
    /// The component of one segment.
    pub(crate) fn of_segment(
        id: u32,
        segment: &Segment3D,
        frame_index: u64,
        voxels: Vec<u64>,
        weight: f32,
        point_voxel_size: f32,
    ) -> Self {
        let mut accumulator = Accumulator {
            embedding_owner: id,
            ..Accumulator::default()
        };
        accumulator.add_segment(id, segment, frame_index, &voxels, weight, point_voxel_size);
        accumulator
    }

    /// Adds one segment's points, voxels, view and embedding.
    pub(crate) fn add_segment(
        &mut self,
        id: u32,
        segment: &Segment3D,
        frame_index: u64,
        voxels: &[u64],
        weight: f32,
        point_voxel_size: f32,
    ) {
        self.points.reserve(segment.points.len() / 3);
        for (i, p) in segment.points.0.chunks_exact(3).enumerate() {
            let key = voxel::pack(voxel::voxel_of([p[0], p[1], p[2]], point_voxel_size));
            let entry = self.points.entry(key).or_insert_with(|| PointSum {
                xyz: [0.0; 3],
                rgb: [0; 3],
                count: 0,
                first: ((id as u64) << 32) | i as u64,
            });
            for (axis, &coordinate) in p.iter().enumerate() {
                entry.xyz[axis] += coordinate as f64;
                entry.rgb[axis] += segment.colors.get(3 * i + axis).copied().unwrap_or(0) as u32;
            }
            entry.count += 1;
        }
        self.voxels = merge_sorted(&self.voxels, voxels);
        self.views.push((
            id,
            ObjectView {
                frame_index,
                pixel_count: segment.pixel_count,
                bbox: segment.mask.bbox,
                weight,
            },
        ));
        if let Some(embedding) = &segment.embedding {
            let single = Accumulator {
                embedding_sum: Some(
                    embedding
                        .0
                        .iter()
                        .map(|&e| weight as f64 * e as f64)
                        .collect(),
                ),
                embedding_owner: id,
                weight_sum: weight as f64,
                ..Accumulator::default()
            };
            self.absorb_embedding(&single);
        }
    }

    /// Folds `other` into `self`.
    pub(crate) fn absorb(&mut self, other: &Accumulator) {
        self.points.reserve(other.points.len());
        for (&key, sum) in &other.points {
            self.points
                .entry(key)
                .and_modify(|mine| {
                    for axis in 0..3 {
                        mine.xyz[axis] += sum.xyz[axis];
                        mine.rgb[axis] += sum.rgb[axis];
                    }
                    mine.count += sum.count;
                    mine.first = mine.first.min(sum.first);
                })
                .or_insert_with(|| sum.clone());
        }
        self.voxels = merge_sorted(&self.voxels, &other.voxels);
        self.views.extend(other.views.iter().cloned());
        self.absorb_embedding(other);
    }

    fn absorb_embedding(&mut self, other: &Accumulator) {
        match (&mut self.embedding_sum, &other.embedding_sum) {
            (None, Some(theirs)) => {
                self.embedding_sum = Some(theirs.clone());
                self.embedding_owner = other.embedding_owner;
                self.weight_sum = other.weight_sum;
            }
            (Some(mine), Some(theirs)) if mine.len() == theirs.len() => {
                for (a, b) in mine.iter_mut().zip(theirs) {
                    *a += b;
                }
                self.weight_sum += other.weight_sum;
                self.embedding_owner = self.embedding_owner.min(other.embedding_owner);
            }
            // Embeddings of another length: the lowest member's length wins, as when the
            // members are read in order.
            (Some(_), Some(theirs)) if other.embedding_owner < self.embedding_owner => {
                self.embedding_sum = Some(theirs.clone());
                self.embedding_owner = other.embedding_owner;
                self.weight_sum = other.weight_sum;
            }
            _ => {}
        }
    }

    /// The averaged points and colours, in order of first appearance.
    pub(crate) fn points_and_colors(&self) -> (Vec<f32>, Vec<u8>) {
        let mut sums: Vec<&PointSum> = self.points.values().collect();
        sums.sort_unstable_by_key(|s| s.first);
        let mut points = Vec::with_capacity(3 * sums.len());
        let mut colors = Vec::with_capacity(3 * sums.len());
        for s in sums {
            let n = s.count as f64;
            points.extend(s.xyz.iter().map(|v| (v / n) as f32));
            colors.extend(s.rgb.iter().map(|&v| (v as f64 / n).round() as u8));
        }
        (points, colors)
    }

    /// Approximate heap bytes, for the merger's memory report.
    pub(crate) fn heap_bytes(&self) -> usize {
        self.points.capacity() * (8 + std::mem::size_of::<PointSum>())
            + self.voxels.capacity() * 8
            + self.views.capacity() * std::mem::size_of::<(u32, ObjectView)>()
            + self.embedding_sum.as_ref().map_or(0, |e| e.capacity() * 8)
    }
}

/// The sorted union of two sorted, de-duplicated lists.
pub(crate) fn merge_sorted(a: &[u64], b: &[u64]) -> Vec<u64> {
    let mut out = Vec::with_capacity(a.len() + b.len());
    let (mut i, mut j) = (0, 0);
    while i < a.len() && j < b.len() {
        match a[i].cmp(&b[j]) {
            std::cmp::Ordering::Less => {
                out.push(a[i]);
                i += 1;
            }
            std::cmp::Ordering::Greater => {
                out.push(b[j]);
                j += 1;
            }
            std::cmp::Ordering::Equal => {
                out.push(a[i]);
                i += 1;
                j += 1;
            }
        }
    }
    out.extend_from_slice(&a[i..]);
    out.extend_from_slice(&b[j..]);
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sorted_union() {
        assert_eq!(merge_sorted(&[1, 4, 6], &[2, 4, 9]), vec![1, 2, 4, 6, 9]);
        assert_eq!(merge_sorted(&[], &[3]), vec![3]);
    }
}
