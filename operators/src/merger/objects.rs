//! Building one map object from the accumulated components of a group.

use super::accumulator::Accumulator;
use core3d_api::{F32Array, I32Array, MapObject};
use core3d_geometry::voxel;

pub(crate) fn build_object(id: u32, group: &Accumulator) -> MapObject {
    let (points, colors) = group.points_and_colors();
    let mut views = group.views.clone();
    views.sort_unstable_by_key(|(segment, _)| *segment);
    let embedding = group
        .embedding_sum
        .as_ref()
        .and_then(|sum| normalised_mean(sum, group.weight_sum));
    let (bbox_min, bbox_max, centroid) = bounds(&points);
    MapObject {
        id,
        points: F32Array(points),
        colors,
        voxels: I32Array(
            group
                .voxels
                .iter()
                .flat_map(|&k| voxel::unpack(k))
                .collect(),
        ),
        embedding,
        label: None,
        score: None,
        top_labels: Vec::new(),
        bbox_min,
        bbox_max,
        centroid,
        views: views.into_iter().map(|(_, view)| view).collect(),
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
