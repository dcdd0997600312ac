//! `core3d eval instances`: how well merged objects match ground-truth instances.
//!
//! Both sides are measured on the reconstruction: every object point is assigned the
//! ground-truth instance of its nearest ground-truth point (within `max_distance`); the IoU of
//! an object P and an instance G is |P ∩ G| / (|P| + |G| - |P ∩ G|) over those points, G being
//! all reconstructed points assigned to that instance. Instances with fewer than `min_points`
//! reconstructed points were not seen and are not counted. Objects and instances are matched
//! one to one, greedily by IoU; precision = matches / objects, recall = matches / instances.
//! An instance is over-segmented when two or more objects each have most (> 50%) of their
//! points on it; an object is under-segmented when two or more instances each hold more than
//! 25% of its points.

use core3d_api::labels::normalise_label;
use core3d_api::ObjectMap;
use core3d_geometry::kdtree::KdTree;
use core3d_operators::ground_truth::GroundTruth;
use serde::Serialize;
use std::collections::BTreeMap;

#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct InstanceScores {
    #[serde(rename = "precision@0.5")]
    pub precision_50: f64,
    #[serde(rename = "recall@0.5")]
    pub recall_50: f64,
    #[serde(rename = "f1@0.5")]
    pub f1_50: f64,
    #[serde(rename = "precision@0.25")]
    pub precision_25: f64,
    #[serde(rename = "recall@0.25")]
    pub recall_25: f64,
    #[serde(rename = "f1@0.25")]
    pub f1_25: f64,
    pub n_predicted: usize,
    pub n_ground_truth: usize,
    pub over_segmented: usize,
    pub under_segmented: usize,
}

/// Points of each object per ground-truth instance: `overlap[object][instance]`.
pub struct Assignment {
    pub object_sizes: Vec<usize>,
    pub instance_sizes: BTreeMap<u32, usize>,
    pub overlap: Vec<BTreeMap<u32, usize>>,
}

pub fn assign(map: &ObjectMap, gt: &GroundTruth, max_distance: f32) -> Assignment {
    let tree = KdTree::new(&gt.points);
    let limit = max_distance * max_distance;
    let mut assignment = Assignment {
        object_sizes: Vec::new(),
        instance_sizes: BTreeMap::new(),
        overlap: Vec::new(),
    };
    for object in &map.objects {
        let mut counts: BTreeMap<u32, usize> = BTreeMap::new();
        for p in object.points.0.chunks_exact(3) {
            if let Some((nearest, d)) = tree.nearest([p[0], p[1], p[2]]) {
                if d <= limit {
                    *counts.entry(gt.instance_of_point[nearest]).or_default() += 1;
                }
            }
        }
        for (&instance, &count) in &counts {
            *assignment.instance_sizes.entry(instance).or_default() += count;
        }
        assignment.object_sizes.push(object.point_count());
        assignment.overlap.push(counts);
    }
    assignment
}

/// Scores from an assignment; `counted` says which instances count (seen, not excluded).
pub fn score(
    assignment: &Assignment,
    counted: &dyn Fn(u32) -> bool,
    min_points: usize,
) -> InstanceScores {
    let instances: Vec<u32> = assignment
        .instance_sizes
        .iter()
        .filter(|(&id, &size)| size >= min_points && counted(id))
        .map(|(&id, _)| id)
        .collect();
    // Objects that lie mostly on uncounted instances (excluded classes) are left out too.
    let objects: Vec<usize> = (0..assignment.object_sizes.len())
        .filter(|&o| {
            let on_counted: usize = assignment.overlap[o]
                .iter()
                .filter(|(id, _)| counted(**id))
                .map(|(_, c)| c)
                .sum();
            let on_any: usize = assignment.overlap[o].values().sum();
            on_any == 0 || on_counted * 2 >= on_any
        })
        .collect();
    let mut pairs: Vec<(f64, usize, u32)> = Vec::new();
    for &o in &objects {
        for &g in &instances {
            let shared = assignment.overlap[o].get(&g).copied().unwrap_or(0);
            if shared == 0 {
                continue;
            }
            let union = assignment.object_sizes[o] + assignment.instance_sizes[&g] - shared;
            pairs.push((shared as f64 / union as f64, o, g));
        }
    }
    pairs.sort_by(|a, b| b.0.total_cmp(&a.0).then(a.1.cmp(&b.1)).then(a.2.cmp(&b.2)));
    let matches_at = |threshold: f64| {
        let mut used_objects = std::collections::BTreeSet::new();
        let mut used_instances = std::collections::BTreeSet::new();
        let mut matched = 0;
        for &(iou, o, g) in &pairs {
            if iou < threshold {
                break;
            }
            if used_objects.contains(&o) || used_instances.contains(&g) {
                continue;
            }
            used_objects.insert(o);
            used_instances.insert(g);
            matched += 1;
        }
        matched
    };
    let prf = |matched: usize| {
        let precision = if objects.is_empty() {
            0.0
        } else {
            matched as f64 / objects.len() as f64
        };
        let recall = if instances.is_empty() {
            0.0
        } else {
            matched as f64 / instances.len() as f64
        };
        let f1 = if precision + recall == 0.0 {
            0.0
        } else {
            2.0 * precision * recall / (precision + recall)
        };
        (precision, recall, f1)
    };
    let (precision_50, recall_50, f1_50) = prf(matches_at(0.5));
    let (precision_25, recall_25, f1_25) = prf(matches_at(0.25));
    let mut mostly_on: BTreeMap<u32, usize> = BTreeMap::new();
    let mut under_segmented = 0;
    for &o in &objects {
        let size = assignment.object_sizes[o].max(1);
        for (&g, &count) in &assignment.overlap[o] {
            if count * 2 > size && instances.contains(&g) {
                *mostly_on.entry(g).or_default() += 1;
            }
        }
        let spanned = assignment.overlap[o]
            .values()
            .filter(|&&c| c * 4 > size)
            .count();
        if spanned >= 2 {
            under_segmented += 1;
        }
    }
    InstanceScores {
        precision_50,
        recall_50,
        f1_50,
        precision_25,
        recall_25,
        f1_25,
        n_predicted: objects.len(),
        n_ground_truth: instances.len(),
        over_segmented: mostly_on.values().filter(|&&n| n >= 2).count(),
        under_segmented,
    }
}

/// Scores `map` against `gt`, leaving out instances of the `exclude` classes.
pub fn evaluate(
    map: &ObjectMap,
    gt: &GroundTruth,
    exclude: &[String],
    max_distance: f32,
    min_points: usize,
) -> InstanceScores {
    let excluded: Vec<String> = exclude.iter().map(|c| normalise_label(c)).collect();
    let mut class_of_instance: BTreeMap<u32, u32> = BTreeMap::new();
    for (&instance, &class) in gt.instance_of_point.iter().zip(&gt.class_of_point) {
        class_of_instance.entry(instance).or_insert(class);
    }
    let counted = |instance: u32| {
        class_of_instance
            .get(&instance)
            .and_then(|&class| gt.class_name(class))
            .is_none_or(|name| !excluded.contains(&normalise_label(name)))
    };
    score(&assign(map, gt, max_distance), &counted, min_points)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn assignment(objects: Vec<Vec<(u32, usize)>>, sizes: Vec<usize>) -> Assignment {
        let mut instance_sizes = BTreeMap::new();
        let overlap: Vec<BTreeMap<u32, usize>> = objects
            .into_iter()
            .map(|pairs| {
                for &(g, c) in &pairs {
                    *instance_sizes.entry(g).or_default() += c;
                }
                pairs.into_iter().collect()
            })
            .collect();
        Assignment {
            object_sizes: sizes,
            instance_sizes,
            overlap,
        }
    }

    #[test]
    fn hand_computed_matching() {
        // Instance 1 (100 points) is split into objects 0 (70 points) and 1 (30 points);
        // instance 2 (50 points) is object 2 exactly; object 3 spans instances 3 and 4 (40 and
        // 40 points of its 80).
        // IoU(0, 1) = 70 / (70 + 100 - 70) = 0.7; IoU(1, 1) = 30 / 100 = 0.3;
        // IoU(2, 2) = 1; IoU(3, 3) = IoU(3, 4) = 40 / 80 = 0.5.
        let a = assignment(
            vec![
                vec![(1, 70)],
                vec![(1, 30)],
                vec![(2, 50)],
                vec![(3, 40), (4, 40)],
            ],
            vec![70, 30, 50, 80],
        );
        let s = score(&a, &|_| true, 1);
        assert_eq!((s.n_predicted, s.n_ground_truth), (4, 4));
        // At 0.5: matches (2,2), (0,1), (3,3): precision 3/4, recall 3/4.
        assert_eq!(s.precision_50, 0.75);
        assert_eq!(s.recall_50, 0.75);
        assert_eq!(s.f1_50, 0.75);
        // At 0.25 object 1 cannot take instance 1 (taken) and instance 4 goes to nobody new.
        assert_eq!(s.precision_25, 0.75);
        // Instance 1 has object 0 mostly on it, object 1 entirely: over-segmented.
        assert_eq!(s.over_segmented, 1);
        // Object 3 spans two instances with 50% each.
        assert_eq!(s.under_segmented, 1);
    }

    #[test]
    fn unseen_and_excluded_instances_do_not_count() {
        let a = assignment(
            vec![vec![(1, 100)], vec![(2, 3)], vec![(9, 100)]],
            vec![100, 3, 100],
        );
        let s = score(&a, &|instance| instance != 9, 10);
        // Instance 2 has 3 points (< 10): unseen. Object 2 lies on excluded instance 9.
        assert_eq!((s.n_predicted, s.n_ground_truth), (2, 1));
        assert_eq!(s.recall_50, 1.0);
        assert_eq!(s.precision_50, 0.5);
    }
}
