//! `core3d eval semseg`: 3D open-vocabulary semantic segmentation, scored as ConceptGraphs'
//! Replica script scores it. By default the prediction is first resampled onto the scene
//! reconstruction (`scene.ply`): each scene point takes the class of its nearest predicted
//! object point, so regions no object covers count as errors. Each scored point is then
//! matched to its nearest ground-truth point (k-d tree); the confusion matrix spans the
//! classes that the ground truth of at least one scored point carries, less the excluded ones.

use super::confusion::{Confusion, SemsegScores};
use core3d_api::labels::normalise_label;
use core3d_api::ObjectMap;
use core3d_geometry::kdtree::KdTree;
use core3d_operators::ground_truth::GroundTruth;
use core3d_operators::map_writer::{ply, scene_writer::SCENE_PLY};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

/// How predicted objects get the label that is scored.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum LabelTransfer {
    /// The object's own label (from CLIP or a labeller): the ConceptGraphs protocol.
    Predicted,
    /// The paper's reading of its appendix: each object takes the class of the ground-truth
    /// instance whose centroid is nearest to its centroid (this scores geometry, not labels).
    NearestInstance,
}

/// Which points are scored.
#[derive(Clone, Copy, Debug)]
pub enum Coverage<'a> {
    /// The scene reconstruction's points, each with the class of its nearest object point
    /// (ConceptGraphs; objects predicted as an excluded class are dropped first).
    Scene(&'a [[f32; 3]]),
    /// The objects' own points only (a map that leaves things out is not penalised).
    Objects,
}

#[derive(Debug, thiserror::Error)]
pub enum SceneError {
    #[error("{0}: no scene reconstruction (scene.ply is written by a `map_writer/scene` node fed by the frame source, as in graphs/*.yaml); rerun the graph with one, or pass --coverage objects to score the objects' points only")]
    Missing(PathBuf),
    #[error(transparent)]
    Ply(#[from] ply::PlyError),
}

/// `scene.ply` beside the map (`map` is the map folder or its `map.c3d` file).
pub fn scene_path(map: &Path) -> PathBuf {
    if map.is_dir() {
        map.join(SCENE_PLY)
    } else {
        map.parent().unwrap_or(Path::new(".")).join(SCENE_PLY)
    }
}

/// The scene reconstruction's points written beside the map.
pub fn read_scene(map: &Path) -> Result<Vec<[f32; 3]>, SceneError> {
    let path = scene_path(map);
    if !path.is_file() {
        return Err(SceneError::Missing(path));
    }
    Ok(ply::read_ply(&path)?.vertices)
}

/// Scores `map` against `gt`; classes named in `exclude` are left out (rows and columns).
pub fn evaluate(
    map: &ObjectMap,
    gt: &GroundTruth,
    exclude: &[String],
    transfer: LabelTransfer,
    coverage: Coverage<'_>,
) -> SemsegScores {
    let excluded: Vec<String> = exclude.iter().map(|c| normalise_label(c)).collect();
    let instance_centroids = instance_centroids(gt);
    // Each object's predicted class name (normalised), or None for no label.
    let predictions: Vec<Option<String>> = map
        .objects
        .iter()
        .map(|object| match transfer {
            LabelTransfer::Predicted => object.label.as_deref().map(normalise_label),
            LabelTransfer::NearestInstance => instance_centroids
                .iter()
                .min_by(|a, b| {
                    distance(a.1, object.centroid).total_cmp(&distance(b.1, object.centroid))
                })
                .and_then(|(_, _, class)| gt.class_name(*class))
                .map(normalise_label),
        })
        .collect();

    // (point, index into `predictions`) of every scored point.
    let mut scored: Vec<([f32; 3], Option<usize>)> = Vec::new();
    match coverage {
        Coverage::Objects => {
            for (index, object) in map.objects.iter().enumerate() {
                scored.extend(
                    object
                        .points
                        .0
                        .chunks_exact(3)
                        .map(|p| ([p[0], p[1], p[2]], Some(index))),
                );
            }
        }
        Coverage::Scene(scene) => {
            let mut object_points = Vec::new();
            let mut object_of_point = Vec::new();
            for (index, object) in map.objects.iter().enumerate() {
                if predictions[index]
                    .as_ref()
                    .is_some_and(|name| excluded.contains(name))
                {
                    continue;
                }
                for p in object.points.0.chunks_exact(3) {
                    object_points.push([p[0], p[1], p[2]]);
                    object_of_point.push(index);
                }
            }
            let objects = KdTree::new(&object_points);
            scored.extend(scene.iter().map(|&p| {
                let nearest = objects.nearest(p).map(|(i, _)| object_of_point[i]);
                (p, nearest)
            }));
        }
    }

    // Each scored point's ground-truth class, then the classes kept: those carried by the
    // ground truth of at least one scored point, less the excluded ones.
    let truth_tree = KdTree::new(&gt.points);
    let truths: Vec<Option<u32>> = scored
        .iter()
        .map(|(p, _)| truth_tree.nearest(*p).map(|(i, _)| gt.class_of_point[i]))
        .collect();
    let mut present: Vec<u32> = truths.iter().flatten().copied().collect();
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
    let predicted_column: Vec<Option<usize>> = predictions
        .iter()
        .map(|name| name.as_ref().and_then(|n| column_of_name.get(n).copied()))
        .collect();
    let mut confusion = Confusion::new(classes.into_iter().map(|(_, n)| n).collect());
    for ((_, object), truth) in scored.iter().zip(&truths) {
        let Some(&row) = truth.as_ref().and_then(|t| column_of_id.get(t)) else {
            continue;
        };
        confusion.add(row, object.and_then(|o| predicted_column[o]));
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

#[cfg(test)]
mod tests {
    use super::*;
    use core3d_api::{F32Array, MapObject};

    fn object(id: u32, label: &str, xs: &[f32]) -> MapObject {
        MapObject {
            id,
            points: F32Array(xs.iter().flat_map(|&x| [x, 0.0, 0.0]).collect()),
            colors: vec![0; 3 * xs.len()],
            label: Some(label.to_string()),
            ..Default::default()
        }
    }

    /// Ground truth on the x axis: chair at x = 0, 1, 2; table at 3, 4, 5; floor at 6..9;
    /// a lamp far away at x = 100 that no scored point is nearest to.
    fn line_truth() -> GroundTruth {
        let mut gt = GroundTruth::default();
        for (x, class) in [0, 0, 0, 1, 1, 1, 2, 2, 2, 2].into_iter().enumerate() {
            gt.points.push([x as f32, 0.0, 0.0]);
            gt.class_of_point.push(class + 1);
            gt.instance_of_point.push(class);
        }
        gt.points.push([100.0, 0.0, 0.0]);
        gt.class_of_point.push(4);
        gt.instance_of_point.push(3);
        for (id, name) in [(1, "chair"), (2, "table"), (3, "floor"), (4, "lamp")] {
            gt.classes.insert(id, name.to_string());
        }
        gt
    }

    fn scene_points() -> Vec<[f32; 3]> {
        [0.0, 1.0, 2.4, 3.0, 4.0, 5.0, 6.0, 7.0, 8.0, 9.0]
            .iter()
            .map(|&x| [x, 0.0, 0.0])
            .collect()
    }

    fn close(a: f64, b: f64) -> bool {
        (a - b).abs() < 1e-9
    }

    #[test]
    fn an_uncovered_region_counts_against_the_map_on_the_scene() {
        let gt = line_truth();
        // A chair covering x = 0, 1 and a table covering 3..5; x = 2 and the floor are uncovered.
        let map = ObjectMap {
            voxel_size: 0.01,
            cameras: Vec::new(),
            objects: vec![
                object(0, "chair", &[0.0, 1.0]),
                object(1, "table", &[3.0, 4.0, 5.0]),
            ],
        };
        let predicted = LabelTransfer::Predicted;

        // Object points only: every point is right.
        let objects = evaluate(&map, &gt, &[], predicted, Coverage::Objects);
        assert_eq!(objects.per_class.len(), 2, "{objects:?}");
        assert!(close(objects.m_acc, 1.0) && close(objects.m_iou, 1.0));
        assert!(close(objects.fm_iou, 1.0));

        // On the scene: 2.4 is nearest the table's 3 (0.6 m, the chair's 1 is 1.4 m) and
        // 6..9 nearest the table's 5. Rows (truth) x columns (prediction):
        //          chair table floor
        //   chair    2     1     0    (row 3)
        //   table    0     3     0    (row 3)
        //   floor    0     4     0    (row 4), N = 10; lamp: no scored point, dropped.
        // acc 2/3, 1, 0 -> mAcc 5/9; IoU 2/(3+2-2), 3/(3+8-3), 0/(4+0-0) -> mIoU (2/3+3/8)/3;
        // fmIoU 0.3 * 2/3 + 0.3 * 3/8 + 0.4 * 0 = 0.3125.
        let scene = scene_points();
        let scores = evaluate(&map, &gt, &[], predicted, Coverage::Scene(&scene));
        assert_eq!(
            scores.per_class.keys().collect::<Vec<_>>(),
            vec!["chair", "floor", "table"]
        );
        assert!(close(scores.m_acc, 5.0 / 9.0), "{scores:?}");
        assert!(
            close(scores.m_iou, (2.0 / 3.0 + 3.0 / 8.0) / 3.0),
            "{scores:?}"
        );
        assert!(close(scores.fm_iou, 0.3125), "{scores:?}");
        assert!(close(scores.per_class["table"].iou, 3.0 / 8.0));
        assert_eq!(scores.per_class["floor"].points, 4);
        assert_eq!(scores.per_class["floor"].acc, 0.0);
    }

    #[test]
    fn objects_predicted_as_an_excluded_class_are_dropped_before_resampling() {
        let gt = line_truth();
        // The floor object at x = 2.2 would give the scene point at 2.4 the class "floor".
        let map = ObjectMap {
            voxel_size: 0.01,
            cameras: Vec::new(),
            objects: vec![
                object(0, "chair", &[0.0, 1.0]),
                object(1, "table", &[3.0, 4.0, 5.0]),
                object(2, "Floor", &[2.2]),
            ],
        };
        let scene = scene_points();
        let exclude = ["floor".to_string()];
        let scores = evaluate(
            &map,
            &gt,
            &exclude,
            LabelTransfer::Predicted,
            Coverage::Scene(&scene),
        );
        // Floor rows dropped; 2.4 goes to the table (the floor object is gone):
        //   chair: 2 chair, 1 table (row 3); table: 3 table (row 3); columns 2 and 4.
        // acc 2/3, 1 -> mAcc 5/6; IoU 2/3, 3/(3+4-3) = 3/4 -> mIoU = fmIoU = 17/24.
        assert_eq!(scores.per_class.len(), 2, "{scores:?}");
        assert!(close(scores.m_acc, 5.0 / 6.0), "{scores:?}");
        assert!(close(scores.m_iou, 17.0 / 24.0), "{scores:?}");
        assert!(close(scores.fm_iou, 17.0 / 24.0), "{scores:?}");
    }

    #[test]
    fn a_missing_scene_is_an_error_naming_the_file() {
        let dir = tempfile::tempdir().unwrap();
        let error = read_scene(dir.path()).unwrap_err().to_string();
        let expected = dir.path().join(SCENE_PLY);
        assert!(error.contains(&expected.display().to_string()), "{error}");
        assert!(error.contains("--coverage objects"), "{error}");
        // The map file's folder is where the scene is looked for.
        assert_eq!(scene_path(&dir.path().join("map.c3d")), expected);
    }
}
