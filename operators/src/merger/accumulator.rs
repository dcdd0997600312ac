//! What the merger keeps of a component (a union-find set of segments) instead of the
//! segments themselves: per-voxel sums of its points, its IoV voxels, one view record per
//! segment and the weighted embedding sum. Its size is bounded by the object's extent, not by
//! the number of views, and two components join by folding the smaller into the larger.

use core3d_api::{ObjectView, Segment3D};
use core3d_geometry::fast_hash::IntMap;
use core3d_geometry::voxel;
use std::collections::hash_map::Entry;

/// Sums of the points (and colours) that fell into one point voxel.
#[derive(Clone, Debug)]
pub(crate) struct PointSum {
    /// The point voxel's packed key.
    pub(crate) key: u64,
    pub(crate) xyz: [f64; 3],
    pub(crate) rgb: [u32; 3],
    pub(crate) count: u32,
    /// (segment id, point index) of the first point: the order points come out in, which is
    /// the order of first appearance over the members in segment order.
    pub(crate) first: u64,
}

impl PointSum {
    fn add(&mut self, other: &PointSum) {
        for axis in 0..3 {
            self.xyz[axis] += other.xyz[axis];
            self.rgb[axis] += other.rgb[axis];
        }
        self.count += other.count;
        self.first = self.first.min(other.first);
    }
}

/// The point sums of a component, kept in order of `first` where that costs nothing (a new
/// segment's points come after every earlier one), so that a map, and every snapshot of it,
/// reads them out without sorting; only a fold that interleaves two components leaves them
/// out of order, until the next [`PointSums::order`].
#[derive(Clone, Debug)]
pub(crate) struct PointSums {
    sums: Vec<PointSum>,
    /// Position in `sums` of each key.
    slot: IntMap<u64, u32>,
    ordered: bool,
}

impl Default for PointSums {
    fn default() -> Self {
        Self {
            sums: Vec::new(),
            slot: IntMap::default(),
            ordered: true,
        }
    }
}

impl PointSums {
    fn reserve(&mut self, additional: usize) {
        self.sums.reserve(additional);
        self.slot.reserve(additional);
    }

    /// The sum of `key`, made with `first` (and nothing summed yet) if the key is new.
    fn entry(&mut self, key: u64, first: u64) -> &mut PointSum {
        let next = self.sums.len() as u32;
        let index = *self.slot.entry(key).or_insert(next);
        if index == next {
            self.push(PointSum {
                key,
                xyz: [0.0; 3],
                rgb: [0; 3],
                count: 0,
                first,
            });
        }
        &mut self.sums[index as usize]
    }

    /// Appends the sum of a key that is not here yet.
    fn push(&mut self, sum: PointSum) {
        if self.sums.last().is_some_and(|last| last.first > sum.first) {
            self.ordered = false;
        }
        self.sums.push(sum);
    }

    fn absorb(&mut self, other: &PointSums) {
        self.reserve(other.sums.len());
        for sum in &other.sums {
            match self.slot.entry(sum.key) {
                Entry::Occupied(slot) => {
                    let mine = &mut self.sums[*slot.get() as usize];
                    if sum.first < mine.first {
                        self.ordered = false;
                    }
                    mine.add(sum);
                }
                Entry::Vacant(slot) => {
                    slot.insert(self.sums.len() as u32);
                    // A copy, not zeros plus `add`: -0.0 + 0.0 would lose the sign.
                    self.push(sum.clone());
                }
            }
        }
    }

    /// Puts the sums in order of `first` (after a fold that interleaved two components).
    pub(crate) fn order(&mut self) {
        if self.ordered {
            return;
        }
        self.sums.sort_unstable_by_key(|s| s.first);
        for (index, sum) in self.sums.iter().enumerate() {
            self.slot.insert(sum.key, index as u32);
        }
        self.ordered = true;
    }

    /// The sums in order of `first`; `None` until [`PointSums::order`] after a fold that
    /// interleaved them.
    pub(crate) fn ordered(&self) -> Option<&[PointSum]> {
        self.ordered.then_some(self.sums.as_slice())
    }

    fn heap_bytes(&self) -> usize {
        // The index: a u64 key and a u32 slot (16 bytes with padding) and a control byte.
        self.sums.capacity() * std::mem::size_of::<PointSum>() + self.slot.capacity() * (16 + 1)
    }
}

#[derive(Clone, Debug, Default)]
pub(crate) struct Accumulator {
    pub(crate) points: PointSums,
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
            let entry = self.points.entry(key, ((id as u64) << 32) | i as u64);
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
        self.points.absorb(&other.points);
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
        match self.points.ordered() {
            Some(sums) => averages(sums.iter()),
            // `Merger::map` orders every component first; any other caller pays for a sort.
            None => {
                let mut sums: Vec<&PointSum> = self.points.sums.iter().collect();
                sums.sort_unstable_by_key(|s| s.first);
                averages(sums.into_iter())
            }
        }
    }

    /// Approximate heap bytes, for the merger's memory report.
    pub(crate) fn heap_bytes(&self) -> usize {
        self.points.heap_bytes()
            + self.voxels.capacity() * 8
            + self.views.capacity() * std::mem::size_of::<(u32, ObjectView)>()
            + self.embedding_sum.as_ref().map_or(0, |e| e.capacity() * 8)
    }
}

/// The averaged points and colours of `sums`, in their order.
fn averages<'a>(sums: impl ExactSizeIterator<Item = &'a PointSum>) -> (Vec<f32>, Vec<u8>) {
    let mut points = Vec::with_capacity(3 * sums.len());
    let mut colors = Vec::with_capacity(3 * sums.len());
    for s in sums {
        let n = s.count as f64;
        points.extend(s.xyz.iter().map(|v| (v / n) as f32));
        colors.extend(s.rgb.iter().map(|&v| (v as f64 / n).round() as u8));
    }
    (points, colors)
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

    fn firsts_and_xs(sums: &PointSums) -> Vec<(u64, f64)> {
        let ordered = sums.ordered().expect("ordered");
        ordered.iter().map(|s| (s.first, s.xyz[0])).collect()
    }

    #[test]
    fn appending_later_points_keeps_the_order_without_a_sort() {
        let mut sums = PointSums::default();
        sums.entry(7, 10).xyz[0] = 1.0;
        sums.entry(3, 20).xyz[0] = 2.0;
        let mut later = PointSums::default();
        later.entry(9, 30).xyz[0] = 4.0;
        // Key 7 again, first seen later: its sum grows, its place stays.
        later.entry(7, 40).xyz[0] = 8.0;
        sums.absorb(&later);
        assert_eq!(firsts_and_xs(&sums), vec![(10, 9.0), (20, 2.0), (30, 4.0)]);
    }

    #[test]
    fn a_fold_that_interleaves_components_is_ordered_by_first_appearance() {
        let mut host = PointSums::default();
        host.entry(1, 10).xyz[0] = 1.0;
        host.entry(2, 50).xyz[0] = 2.0;
        let mut other = PointSums::default();
        // Key 3 first seen between the host's two; key 2 seen before the host saw it.
        other.entry(3, 30).xyz[0] = 3.0;
        other.entry(2, 20).xyz[0] = 4.0;
        host.absorb(&other);
        assert!(host.ordered().is_none(), "interleaved: needs ordering");
        host.order();
        // Key 2 now sits at its earliest first (20), with both sums: 2 + 4.
        assert_eq!(firsts_and_xs(&host), vec![(10, 1.0), (20, 6.0), (30, 3.0)]);
        // The positions follow the new order: a later sum lands on the right key.
        host.entry(3, 99).xyz[0] += 1.0;
        assert_eq!(firsts_and_xs(&host)[2], (30, 4.0));
    }

    #[test]
    fn points_of_an_unordered_component_come_out_in_first_appearance_order() {
        let mut host = Accumulator::default();
        let sum = host.points.entry(1, 50);
        sum.xyz = [2.0, 4.0, 6.0];
        sum.rgb = [10, 20, 31];
        sum.count = 2;
        let mut other = PointSums::default();
        let sum = other.entry(2, 20);
        sum.xyz = [1.0, 1.0, 1.0];
        sum.count = 1;
        host.points.absorb(&other);
        assert!(host.points.ordered().is_none());
        let (points, colors) = host.points_and_colors();
        // Key 2 (first 20) before key 1 (first 50); key 1 averaged over its 2 points.
        assert_eq!(points, vec![1.0, 1.0, 1.0, 1.0, 2.0, 3.0]);
        assert_eq!(colors, vec![0, 0, 0, 5, 10, 16]);
    }

    #[test]
    fn sorted_union() {
        assert_eq!(merge_sorted(&[1, 4, 6], &[2, 4, 9]), vec![1, 2, 4, 6, 9]);
        assert_eq!(merge_sorted(&[], &[3]), vec![3]);
    }
}
