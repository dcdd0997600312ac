//! `core3d eval semseg`: 3D open-vocabulary semantic segmentation (ConceptGraphs protocol).
//! Each reconstructed point takes its object's label and is matched to its nearest
//! ground-truth point (k-d tree); the confusion matrix spans the classes present in the
//! scene's ground truth.

use super::confusion::{Confusion, SemsegScores};
use core3d_api::ObjectMap;
use core3d_operators::geometry::kdtree::KdTree;
use core3d_operators::ground_truth::GroundTruth;
use core3d_operators::query::scene::normalise_label;
use std::collections::BTreeMap;

/// How predicted objects get the label that is scored.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum LabelTransfer {
    /// The object's own label (from CLIP or a labeller): the ConceptGraphs protocol.
    Predicted,
    /// The paper's reading of its appendix: each object takes the class of the ground-truth
    /// instance whose centroid is nearest to its centroid (this scores geometry, not labels).
    NearestInstance,
}

/// Scores `map` against `gt`; classes named in `exclude` are left out (rows and columns).
pub fn evaluate(
    map: &ObjectMap,
    gt: &GroundTruth,
    exclude: &[String],
    transfer: LabelTransfer,
) -> SemsegScores {
    let excluded: Vec<String> = exclude.iter().map(|c| normalise_label(c)).collect();
    let mut present: Vec<u32> = gt.class_of_point.clone();
    present.sort_unstable();
    present.dedup();
    let classes: Vec<(u32, String)> = present
        .into_iter()
        .filter_map(|id| gt.class_name(id).map(|n| (id, n.to_string())))
        .filter(|(_, name)| !excluded.contains(&normalise_label(name)))
        .collect();
    let column_of_id: BTreeMap<u32, usize> = classes
        .iter()
        .enumerate()
        .map(|(i, (id, _))| (*id, i))
        .collect();
    let column_of_name: BTreeMap<String, usize> = classes
        .iter()
        .enumerate()
        .map(|(i, (_, name))| (normalise_label(name), i))
        .collect();
    let mut confusion = Confusion::new(classes.iter().map(|(_, n)| n.clone()).collect());
    let tree = KdTree::new(&gt.points);

    let instance_centroids = instance_centroids(gt);
    for object in &map.objects {
        let predicted = match transfer {
            LabelTransfer::Predicted => object
                .label
                .as_deref()
                .and_then(|label| column_of_name.get(&normalise_label(label)).copied()),
            LabelTransfer::NearestInstance => instance_centroids
                .iter()
                .min_by(|a, b| {
                    distance(a.1, object.centroid).total_cmp(&distance(b.1, object.centroid))
                })
                .and_then(|(_, _, class)| column_of_id.get(class).copied()),
        };
        for p in object.points.0.chunks_exact(3) {
            let Some((nearest, _)) = tree.nearest([p[0], p[1], p[2]]) else {
                continue;
            };
            if let Some(&truth) = column_of_id.get(&gt.class_of_point[nearest]) {
                confusion.add(truth, predicted);
            }
        }
    }
    confusion.scores()
}

fn distance(a: [f32; 3], b: [f32; 3]) -> f32 {
    ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2) + (a[2] - b[2]).powi(2)).sqrt()
}

/// (instance, centroid, class) of every ground-truth instance.
pub fn instance_centroids(gt: &GroundTruth) -> Vec<(u32, [f32; 3], u32)> {
    let mut sums: BTreeMap<u32, ([f64; 3], usize, u32)> = BTreeMap::new();
    for ((p, &instance), &class) in gt
        .points
        .iter()
        .zip(&gt.instance_of_point)
        .zip(&gt.class_of_point)
    {
        let entry = sums.entry(instance).or_insert(([0.0; 3], 0, class));
        for (sum, &coordinate) in entry.0.iter_mut().zip(p) {
            *sum += coordinate as f64;
        }
        entry.1 += 1;
    }
    sums.into_iter()
        .map(|(instance, (sum, n, class))| {
            let n = n as f64;
            (
                instance,
                [
                    (sum[0] / n) as f32,
                    (sum[1] / n) as f32,
                    (sum[2] / n) as f32,
                ],
                class,
            )
        })
        .collect()
}
