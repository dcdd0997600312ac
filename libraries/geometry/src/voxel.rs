//! Integer voxel coordinates and their packing into one `u64` key.

/// The voxel (integer coordinates) that holds `point` for voxels of edge `size`.
pub fn voxel_of(point: [f32; 3], size: f32) -> [i32; 3] {
    [
        (point[0] / size).floor() as i32,
        (point[1] / size).floor() as i32,
        (point[2] / size).floor() as i32,
    ]
}

const OFFSET: i64 = 1 << 20;
const MASK: u64 = (1 << 21) - 1;

/// Packs voxel coordinates in [-2^20, 2^20) per axis into one key (21 bits each).
pub fn pack(voxel: [i32; 3]) -> u64 {
    let part = |v: i32| ((v as i64 + OFFSET) as u64) & MASK;
    (part(voxel[0]) << 42) | (part(voxel[1]) << 21) | part(voxel[2])
}

pub fn unpack(key: u64) -> [i32; 3] {
    let part = |shift: u32| (((key >> shift) & MASK) as i64 - OFFSET) as i32;
    [part(42), part(21), part(0)]
}

/// The sorted, de-duplicated voxel keys of interleaved xyz points.
pub fn voxel_keys(points_xyz: &[f32], size: f32) -> Vec<u64> {
    let mut keys: Vec<u64> = points_xyz
        .chunks_exact(3)
        .map(|p| pack(voxel_of([p[0], p[1], p[2]], size)))
        .collect();
    keys.sort_unstable();
    keys.dedup();
    keys
}

/// Size of the intersection of two sorted, de-duplicated lists.
pub fn intersection_count<T: Ord>(a: &[T], b: &[T]) -> usize {
    let (mut i, mut j, mut count) = (0, 0, 0);
    while i < a.len() && j < b.len() {
        match a[i].cmp(&b[j]) {
            std::cmp::Ordering::Less => i += 1,
            std::cmp::Ordering::Greater => j += 1,
            std::cmp::Ordering::Equal => {
                count += 1;
                i += 1;
                j += 1;
            }
        }
    }
    count
}

/// Averages interleaved xyz points (and their RGB) per voxel of edge `size`, in order of first
/// appearance. Returns the averaged points, colours and, per input point, its output index.
pub fn downsample(points_xyz: &[f32], colors: &[u8], size: f32) -> (Vec<f32>, Vec<u8>, Vec<u32>) {
    let mut slot_of: super::fast_hash::IntMap<u64, u32> = Default::default();
    let mut sums: Vec<[f64; 6]> = Vec::new();
    let mut counts: Vec<u32> = Vec::new();
    let mut assignment = Vec::with_capacity(points_xyz.len() / 3);
    for (i, p) in points_xyz.chunks_exact(3).enumerate() {
        let key = pack(voxel_of([p[0], p[1], p[2]], size));
        let slot = *slot_of.entry(key).or_insert_with(|| {
            sums.push([0.0; 6]);
            counts.push(0);
            (sums.len() - 1) as u32
        });
        let sum = &mut sums[slot as usize];
        for (axis, &coordinate) in p.iter().enumerate() {
            sum[axis] += coordinate as f64;
            sum[3 + axis] += colors.get(3 * i + axis).copied().unwrap_or(0) as f64;
        }
        counts[slot as usize] += 1;
        assignment.push(slot);
    }
    let mut points = Vec::with_capacity(sums.len() * 3);
    let mut out_colors = Vec::with_capacity(sums.len() * 3);
    for (sum, &count) in sums.iter().zip(&counts) {
        let n = count as f64;
        points.extend(sum[..3].iter().map(|s| (s / n) as f32));
        out_colors.extend(sum[3..].iter().map(|s| (s / n).round() as u8));
    }
    (points, out_colors, assignment)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn keys_round_trip_including_negative_coordinates() {
        for voxel in [[0, 0, 0], [-1, 2, -3], [1_000_000, -1_000_000, 17]] {
            assert_eq!(unpack(pack(voxel)), voxel);
        }
        assert_eq!(voxel_of([0.049, -0.001, 0.1], 0.05), [0, -1, 2]);
    }

    #[test]
    fn intersection_of_sorted_keys() {
        assert_eq!(intersection_count(&[1, 3, 5, 7], &[2, 3, 7, 9]), 2);
        assert_eq!(intersection_count(&[], &[1]), 0);
    }

    #[test]
    fn downsampling_averages_per_voxel() {
        // Two points share voxel (0,0,0) at 1 m; one is alone in (2,0,0).
        let points = [0.2, 0.2, 0.2, 0.4, 0.6, 0.8, 2.5, 0.5, 0.5];
        let colors = [0, 0, 0, 100, 50, 10, 7, 7, 7];
        let (out, out_colors, assignment) = downsample(&points, &colors, 1.0);
        assert_eq!(assignment, vec![0, 0, 1]);
        assert!(
            (out[0] - 0.3).abs() < 1e-6
                && (out[1] - 0.4).abs() < 1e-6
                && (out[2] - 0.5).abs() < 1e-6
        );
        assert_eq!(&out_colors[0..3], &[50, 25, 5]);
        assert_eq!(&out[3..6], &[2.5, 0.5, 0.5]);
    }
}
