//! Building one map object from the view segments of a component.

use super::StoredSegment;
use crate::geometry::voxel;
use core3d_api::{F32Array, I32Array, MapObject, ObjectView};

pub(crate) fn build_object<'a>(
    id: u32,
    members: impl Iterator<Item = &'a StoredSegment>,
    point_voxel_size: f32,
) -> MapObject {
    let mut points = Vec::new();
    let mut colors = Vec::new();
    let mut voxels: Vec<u64> = Vec::new();
    let mut views = Vec::new();
    let mut embedding_sum: Option<Vec<f64>> = None;
    let mut weight_sum = 0.0f64;
    for member in members {
        let segment = &member.frame.segments[member.index];
        points.extend_from_slice(&segment.points.0);
        colors.extend_from_slice(&segment.colors);
        voxels.extend_from_slice(&member.voxels);
        views.push(ObjectView {
            frame_index: member.frame.camera.frame_index,
            pixel_count: segment.pixel_count,
            bbox: segment.mask.bbox,
            weight: member.weight,
        });
        if let Some(embedding) = &segment.embedding {
            let sum = embedding_sum.get_or_insert_with(|| vec![0.0; embedding.len()]);
            if sum.len() == embedding.len() {
                for (s, e) in sum.iter_mut().zip(&embedding.0) {
                    *s += member.weight as f64 * *e as f64;
                }
                weight_sum += member.weight as f64;
            }
        }
    }
    voxels.sort_unstable();
    voxels.dedup();
    let (points, colors, _) = voxel::downsample(&points, &colors, point_voxel_size);
    let embedding = embedding_sum.and_then(|sum| normalised_mean(&sum, weight_sum));
    let (bbox_min, bbox_max, centroid) = bounds(&points);
    MapObject {
        id,
        points: F32Array(points),
        colors,
        voxels: I32Array(voxels.iter().flat_map(|&k| voxel::unpack(k)).collect()),
        embedding,
        label: None,
        score: None,
        top_labels: Vec::new(),
        bbox_min,
        bbox_max,
        centroid,
        views,
    }
}

/// The weighted mean, L2-normalised (cosine similarity is what queries use).
fn normalised_mean(sum: &[f64], weight_sum: f64) -> Option<F32Array> {
    if weight_sum <= 0.0 {
        return None;
    }
    let norm = sum.iter().map(|v| v * v).sum::<f64>().sqrt();
    if norm <= 0.0 {
        return None;
    }
    Some(F32Array(sum.iter().map(|v| (v / norm) as f32).collect()))
}

/// Box corners and centroid of interleaved xyz points.
pub fn bounds(points: &[f32]) -> ([f32; 3], [f32; 3], [f32; 3]) {
    let mut low = [f32::INFINITY; 3];
    let mut high = [f32::NEG_INFINITY; 3];
    let mut sum = [0.0f64; 3];
    let count = points.len() / 3;
    for p in points.chunks_exact(3) {
        for axis in 0..3 {
            low[axis] = low[axis].min(p[axis]);
            high[axis] = high[axis].max(p[axis]);
            sum[axis] += p[axis] as f64;
        }
    }
    if count == 0 {
        return ([0.0; 3], [0.0; 3], [0.0; 3]);
    }
    let centroid = [
        (sum[0] / count as f64) as f32,
        (sum[1] / count as f64) as f32,
        (sum[2] / count as f64) as f32,
    ];
    (low, high, centroid)
}
