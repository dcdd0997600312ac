//! The resolver's view of the map: one box per object with its label, voxels and embedding;
//! candidate mining by label or embedding similarity, and voxel de-duplication.

use core3d_api::ObjectMap;
use core3d_geometry::voxel;
use serde::Serialize;

/// One object as the resolver sees it.
#[derive(Clone, Debug, PartialEq)]
pub struct SceneObject {
    pub id: u32,
    pub label: Option<String>,
    pub min: [f32; 3],
    pub max: [f32; 3],
    pub centroid: [f32; 3],
    /// Sorted voxel keys (empty for box-only maps).
    pub voxels: Vec<u64>,
    pub embedding: Option<Vec<f32>>,
    pub point_count: usize,
}

impl SceneObject {
    pub fn extent(&self) -> [f32; 3] {
        [
            self.max[0] - self.min[0],
            self.max[1] - self.min[1],
            self.max[2] - self.min[2],
        ]
    }

    pub fn volume(&self) -> f32 {
        let e = self.extent();
        e[0].max(0.0) * e[1].max(0.0) * e[2].max(0.0)
    }

    pub fn size_key(&self) -> f32 {
        if self.voxels.is_empty() {
            self.volume()
        } else {
            self.voxels.len() as f32
        }
    }
}

/// All objects of a map.
#[derive(Clone, Debug, Default)]
pub struct Scene {
    pub objects: Vec<SceneObject>,
}

impl Scene {
    pub fn from_map(map: &ObjectMap) -> Self {
        let objects = map
            .objects
            .iter()
            .map(|object| {
                let voxels: Vec<u64> = object
                    .voxels
                    .0
                    .chunks_exact(3)
                    .map(|v| voxel::pack([v[0], v[1], v[2]]))
                    .collect();
                let mut voxels = voxels;
                voxels.sort_unstable();
                SceneObject {
                    id: object.id,
                    label: object.label.clone(),
                    min: object.bbox_min,
                    max: object.bbox_max,
                    centroid: object.centroid,
                    voxels,
                    embedding: object.embedding.as_ref().map(|e| e.0.clone()),
                    point_count: object.point_count(),
                }
            })
            .collect();
        Self { objects }
    }

    pub fn has_labels(&self) -> bool {
        self.objects.iter().any(|o| o.label.is_some())
    }

    pub fn get(&self, id: u32) -> Option<&SceneObject> {
        self.objects.iter().find(|o| o.id == id)
    }

    /// Every distinct label, singular and lower-case.
    pub fn labels(&self) -> Vec<String> {
        let mut labels: Vec<String> = self
            .objects
            .iter()
            .filter_map(|o| o.label.as_deref().map(normalise_label))
            .collect();
        labels.sort();
        labels.dedup();
        labels
    }
}

/// Whether a label, normalised, has `word` among its words ("wall" in "brick walls").
pub fn label_has_word(label: Option<&str>, word: &str) -> bool {
    label.is_some_and(|label| normalise_label(label).split(' ').any(|w| w == word))
}

pub use core3d_api::labels::normalise_label;

/// Turns a text into an embedding (CLIP's text tower); provided by the models crate.
pub trait TextEmbedder: Send + Sync {
    fn embed(&self, text: &str) -> Result<Vec<f32>, String>;
}

/// How a candidate was found.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Candidate {
    pub id: u32,
    pub label: Option<String>,
    /// Label match: 1.0 exact, 0.5 partial; embedding: cosine similarity.
    pub score: f32,
    /// Why the candidate was dropped, if it was.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub dropped: Option<String>,
}

fn cosine(a: &[f32], b: &[f32]) -> f32 {
    let dot: f32 = a.iter().zip(b).map(|(x, y)| x * y).sum();
    let na: f32 = a.iter().map(|x| x * x).sum::<f32>().sqrt();
    let nb: f32 = b.iter().map(|x| x * x).sum::<f32>().sqrt();
    if na == 0.0 || nb == 0.0 {
        0.0
    } else {
        dot / (na * nb)
    }
}

/// How candidates were mined, for the trace.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum MiningMode {
    Label,
    Embedding,
    /// The map has neither labels nor embeddings: every object is a candidate.
    Unlabelled,
}

/// The objects that may be `name`: the top `k` by embedding similarity when there is an
/// embedder and the map has embeddings, else every exact label match (or, failing that,
/// labels that contain the name or are contained in it as whole words). No score threshold.
pub fn mine(
    scene: &Scene,
    name: &str,
    k: usize,
    embedder: Option<&dyn TextEmbedder>,
) -> (MiningMode, Vec<Candidate>) {
    let wanted = normalise_label(name);
    // The paper mines by CLIP similarity when the map has embeddings and a text model is given.
    if let Some(embedder) = embedder {
        if scene.objects.iter().any(|o| o.embedding.is_some()) {
            if let Ok(text) = embedder.embed(&format!("a photo of a {wanted}")) {
                let mut scored: Vec<Candidate> = scene
                    .objects
                    .iter()
                    .filter_map(|o| {
                        o.embedding.as_ref().map(|e| Candidate {
                            id: o.id,
                            label: o.label.clone(),
                            score: cosine(e, &text),
                            dropped: None,
                        })
                    })
                    .collect();
                scored.sort_by(|a, b| b.score.total_cmp(&a.score).then(a.id.cmp(&b.id)));
                scored.truncate(k.max(1));
                return (MiningMode::Embedding, scored);
            }
        }
    }
    if scene.has_labels() {
        let exact: Vec<Candidate> = scene
            .objects
            .iter()
            .filter(|o| o.label.as_deref().map(normalise_label).as_deref() == Some(wanted.as_str()))
            .map(|o| Candidate {
                id: o.id,
                label: o.label.clone(),
                score: 1.0,
                dropped: None,
            })
            .collect();
        if !exact.is_empty() {
            return (MiningMode::Label, exact);
        }
        let padded_wanted = format!(" {wanted} ");
        let partial = scene
            .objects
            .iter()
            .filter(|o| {
                o.label.as_deref().is_some_and(|label| {
                    let label = format!(" {} ", normalise_label(label));
                    label.contains(&padded_wanted) || padded_wanted.contains(&label)
                })
            })
            .map(|o| Candidate {
                id: o.id,
                label: o.label.clone(),
                score: 0.5,
                dropped: None,
            })
            .collect();
        return (MiningMode::Label, partial);
    }
    let all = scene
        .objects
        .iter()
        .map(|o| Candidate {
            id: o.id,
            label: o.label.clone(),
            score: 0.0,
            dropped: None,
        })
        .collect();
    (MiningMode::Unlabelled, all)
}

/// Marks as dropped every candidate whose voxels overlap a larger kept candidate by more than
/// `max_overlap` of its own voxels (duplicates of one object from several masks).
pub fn deduplicate(scene: &Scene, candidates: &mut [Candidate], max_overlap: f32) {
    let mut order: Vec<usize> = (0..candidates.len()).collect();
    let size = |i: usize| scene.get(candidates[i].id).map_or(0.0, |o| o.size_key());
    order.sort_by(|&a, &b| size(b).total_cmp(&size(a)).then(a.cmp(&b)));
    let mut kept: Vec<usize> = Vec::new();
    for index in order {
        let Some(object) = scene.get(candidates[index].id) else {
            continue;
        };
        if object.voxels.is_empty() {
            kept.push(index);
            continue;
        }
        let duplicate_of = kept.iter().find_map(|&k| {
            let larger = scene.get(candidates[k].id)?;
            let shared = voxel::intersection_count(&object.voxels, &larger.voxels);
            (shared as f32 / object.voxels.len() as f32 > max_overlap).then_some(larger.id)
        });
        match duplicate_of {
            Some(larger) => {
                candidates[index].dropped = Some(format!("duplicate of larger object {larger}"))
            }
            None => kept.push(index),
        }
    }
}

/// A box-only scene (for ground-truth maps and tests).
pub fn box_object(id: u32, label: &str, center: [f32; 3], extent: [f32; 3]) -> SceneObject {
    let half = [extent[0] / 2.0, extent[1] / 2.0, extent[2] / 2.0];
    SceneObject {
        id,
        label: Some(label.to_string()),
        min: [
            center[0] - half[0],
            center[1] - half[1],
            center[2] - half[2],
        ],
        max: [
            center[0] + half[0],
            center[1] + half[1],
            center[2] + half[2],
        ],
        centroid: center,
        voxels: Vec::new(),
        embedding: None,
        point_count: 0,
    }
}

/// An object map holding only boxes and labels (the ground-truth objects as a map).
pub fn map_from_boxes(objects: &[SceneObject]) -> ObjectMap {
    ObjectMap {
        voxel_size: 0.05,
        cameras: Vec::new(),
        objects: objects
            .iter()
            .map(|o| core3d_api::MapObject {
                id: o.id,
                points: Default::default(),
                colors: Vec::new(),
                voxels: Default::default(),
                embedding: None,
                label: o.label.clone(),
                score: Some(1.0),
                top_labels: Vec::new(),
                bbox_min: o.min,
                bbox_max: o.max,
                centroid: o.centroid,
                views: Vec::new(),
            })
            .collect(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn scene() -> Scene {
        Scene {
            objects: vec![
                box_object(0, "Chair", [0.0, 0.0, 0.5], [0.5, 0.5, 1.0]),
                box_object(1, "chairs", [2.0, 0.0, 0.5], [0.5, 0.5, 1.0]),
                box_object(2, "bathroom stall door", [4.0, 0.0, 1.0], [1.0, 0.1, 2.0]),
                box_object(3, "table", [1.0, 1.0, 0.4], [1.0, 1.0, 0.8]),
            ],
        }
    }

    #[test]
    fn labels_match_exactly_before_partially() {
        let (mode, found) = mine(&scene(), "chair", 5, None);
        assert_eq!(mode, MiningMode::Label);
        assert_eq!(found.iter().map(|c| c.id).collect::<Vec<_>>(), vec![0, 1]);
        let (_, found) = mine(&scene(), "stall door", 5, None);
        assert_eq!(
            found.iter().map(|c| (c.id, c.score)).collect::<Vec<_>>(),
            vec![(2, 0.5)]
        );
        let (_, found) = mine(&scene(), "sofa", 5, None);
        assert!(found.is_empty());
    }

    struct Axis;
    impl TextEmbedder for Axis {
        fn embed(&self, text: &str) -> Result<Vec<f32>, String> {
            Ok(if text.contains("chair") {
                vec![1.0, 0.0]
            } else {
                vec![0.0, 1.0]
            })
        }
    }

    #[test]
    fn embeddings_rank_the_top_k() {
        let mut scene = scene();
        for (object, embedding) in
            scene
                .objects
                .iter_mut()
                .zip([[0.9, 0.1], [0.2, 0.8], [0.6, 0.4], [0.0, 1.0]])
        {
            object.label = None;
            object.embedding = Some(embedding.to_vec());
        }
        let (mode, found) = mine(&scene, "chair", 2, Some(&Axis));
        assert_eq!(mode, MiningMode::Embedding);
        assert_eq!(found.iter().map(|c| c.id).collect::<Vec<_>>(), vec![0, 2]);
        let (mode, found) = mine(&scene, "chair", 2, None);
        assert_eq!(mode, MiningMode::Unlabelled);
        assert_eq!(found.len(), 4);
    }

    #[test]
    fn duplicates_of_larger_candidates_are_dropped() {
        let mut scene = scene();
        let keys = |range: std::ops::Range<i32>| -> Vec<u64> {
            let mut k: Vec<u64> = range.map(|x| voxel::pack([x, 0, 0])).collect();
            k.sort_unstable();
            k
        };
        scene.objects[0].voxels = keys(0..10);
        scene.objects[1].voxels = keys(2..8); // 6 voxels, all inside object 0
        scene.objects[2].voxels = keys(8..14); // 6 voxels, 2 shared with object 0
        let mut candidates: Vec<Candidate> = [0, 1, 2]
            .iter()
            .map(|&id| Candidate {
                id,
                label: None,
                score: 1.0,
                dropped: None,
            })
            .collect();
        deduplicate(&scene, &mut candidates, 0.5);
        assert_eq!(candidates[0].dropped, None);
        assert_eq!(
            candidates[1].dropped.as_deref(),
            Some("duplicate of larger object 0")
        );
        assert_eq!(candidates[2].dropped, None);
    }
}
