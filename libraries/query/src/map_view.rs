//! The resolver's view of the map: one box per object with its label, voxels and embedding;
//! candidate mining by label or embedding similarity, and voxel de-duplication.

use super::model::Noun;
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
    /// The map's voxel size in metres, which turns `voxels` back into places (0 when not
    /// known: `frames::voxel_points` then lays the voxel ranges over the box).
    pub voxel_size: f32,
    /// Surface points (at most `MAX_POINTS`, evenly drawn), where the map has them: they
    /// give the object's own rectangle and its heights exactly (empty for box-only maps).
    pub points: Vec<[f32; 3]>,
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

/// The most surface points the scene keeps per object: plenty for a rectangle and the
/// heights across it, few enough that a fused map's millions cost nothing per query.
pub const MAX_POINTS: usize = 4096;

/// Interleaved xyz points, every `n`-th where there are more than `MAX_POINTS`.
pub fn sample_points(xyz: &[f32]) -> Vec<[f32; 3]> {
    let count = xyz.len() / 3;
    let step = count.div_ceil(MAX_POINTS).max(1);
    xyz.chunks_exact(3)
        .step_by(step)
        .map(|p| [p[0], p[1], p[2]])
        .collect()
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
                    voxel_size: map.voxel_size,
                    points: sample_points(&object.points.0),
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

/// The text embedded for `noun`'s CLIP similarity: its name with its attributes ("a photo of a
/// black office chair"), since the paper's `m` is the name and attributes of the object.
pub fn mining_text(noun: &Noun) -> String {
    format!("a photo of a {}", normalise_label(&noun.description()))
}

/// The objects that may be `noun`: the top `k` by embedding similarity to its name with its
/// attributes ([`mining_text`]) when there is an embedder and the map has embeddings, else
/// every exact label match of its name (or, failing that, labels that contain the name or are
/// contained in it as whole words). No score threshold.
pub fn mine(
    scene: &Scene,
    noun: &Noun,
    k: usize,
    embedder: Option<&dyn TextEmbedder>,
) -> (MiningMode, Vec<Candidate>) {
    let wanted = normalise_label(&noun.name);
    // The paper mines by CLIP similarity when the map has embeddings and a text model is given.
    if let Some(embedder) = embedder {
        if scene.objects.iter().any(|o| o.embedding.is_some()) {
            if let Ok(text) = embedder.embed(&mining_text(noun)) {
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

/// Share of `own`'s voxels that `other` also holds (both sorted); 0 for an empty `own`.
pub fn overlap_fraction(own: &[u64], other: &[u64]) -> f32 {
    if own.is_empty() {
        return 0.0;
    }
    voxel::intersection_count(own, other) as f32 / own.len() as f32
}

/// The paper's duplicate rule (Candidate mining): "we voxelize all candidate clusters and
/// discard any cluster whose voxelized support overlaps a larger neighbor beyond a fixed
/// ratio". A candidate is marked dropped when more than `max_overlap` of its voxels lie in
/// the voxels of any larger candidate of the same name, whether that one is kept or dropped
/// itself: the rule reads the neighbour's support, not its fate. Larger is more voxels; of two
/// the same size, the one mined first (the higher score) counts as larger. Objects without
/// voxels (box-only maps) are never duplicates.
pub fn deduplicate(scene: &Scene, candidates: &mut [Candidate], max_overlap: f32) {
    let voxels_of = |i: usize| scene.get(candidates[i].id).map_or(&[][..], |o| &o.voxels);
    let mut order: Vec<usize> = (0..candidates.len()).collect();
    order.sort_by(|&a, &b| voxels_of(b).len().cmp(&voxels_of(a).len()).then(a.cmp(&b)));
    let mut duplicates: Vec<(usize, u32)> = Vec::new();
    for (position, &index) in order.iter().enumerate() {
        let own = voxels_of(index);
        let larger = order[..position].iter().find(|&&other| {
            !voxels_of(other).is_empty() && overlap_fraction(own, voxels_of(other)) > max_overlap
        });
        if let Some(&other) = larger {
            duplicates.push((index, candidates[other].id));
        }
    }
    for (index, larger) in duplicates {
        candidates[index].dropped = Some(format!("duplicate of larger object {larger}"));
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
        voxel_size: 0.0,
        points: Vec::new(),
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

    #[test]
    fn a_fused_maps_points_are_thinned_to_the_cap() {
        // 10 000 points: every 3rd (ceil(10 000 / 4096)), 3334 of them; 5 points all kept.
        let xyz: Vec<f32> = (0..30_000).map(|i| i as f32).collect();
        let kept = sample_points(&xyz);
        assert_eq!(kept.len(), 3334);
        assert!(kept.len() <= MAX_POINTS);
        assert_eq!(kept[1], [9.0, 10.0, 11.0]);
        assert_eq!(sample_points(&xyz[..15]).len(), 5);
    }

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
        let (mode, found) = mine(&scene(), &Noun::new("chair"), 5, None);
        assert_eq!(mode, MiningMode::Label);
        assert_eq!(found.iter().map(|c| c.id).collect::<Vec<_>>(), vec![0, 1]);
        let (_, found) = mine(&scene(), &Noun::new("stall door"), 5, None);
        assert_eq!(
            found.iter().map(|c| (c.id, c.score)).collect::<Vec<_>>(),
            vec![(2, 0.5)]
        );
        let (_, found) = mine(&scene(), &Noun::new("sofa"), 5, None);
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
        let (mode, found) = mine(&scene, &Noun::new("chair"), 2, Some(&Axis));
        assert_eq!(mode, MiningMode::Embedding);
        assert_eq!(found.iter().map(|c| c.id).collect::<Vec<_>>(), vec![0, 2]);
        let (mode, found) = mine(&scene, &Noun::new("chair"), 2, None);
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

    fn keys(range: std::ops::Range<i32>) -> Vec<u64> {
        let mut k: Vec<u64> = range.map(|x| voxel::pack([x, 0, 0])).collect();
        k.sort_unstable();
        k
    }

    fn candidates(ids: &[u32]) -> Vec<Candidate> {
        ids.iter()
            .map(|&id| Candidate {
                id,
                label: None,
                score: 1.0,
                dropped: None,
            })
            .collect()
    }

    #[test]
    fn a_duplicate_of_a_dropped_larger_neighbour_is_dropped_too() {
        // A = 0..10 (10 voxels), B = 4..12 (8), C = 9..13 (4).
        // B in A: 4..10 = 6 of 8 = 0.75 > 0.5, dropped.
        // C in A: 9 = 1 of 4 = 0.25; C in B: 9..12 = 3 of 4 = 0.75 > 0.5: dropped, although
        // B is itself dropped (a rule against kept neighbours only would keep C).
        let mut scene = scene();
        scene.objects[0].voxels = keys(0..10);
        scene.objects[1].voxels = keys(4..12);
        scene.objects[2].voxels = keys(9..13);
        assert_eq!(
            overlap_fraction(&scene.objects[2].voxels, &scene.objects[1].voxels),
            0.75
        );
        let mut mined = candidates(&[2, 1, 0]);
        deduplicate(&scene, &mut mined, 0.5);
        let dropped: Vec<Option<&str>> = mined.iter().map(|c| c.dropped.as_deref()).collect();
        assert_eq!(
            dropped,
            vec![
                Some("duplicate of larger object 1"),
                Some("duplicate of larger object 0"),
                None
            ]
        );
    }

    #[test]
    fn of_two_equal_clusters_the_first_mined_stays() {
        let mut scene = scene();
        scene.objects[0].voxels = keys(0..4);
        scene.objects[1].voxels = keys(0..4);
        let mut mined = candidates(&[1, 0]);
        deduplicate(&scene, &mut mined, 0.5);
        assert_eq!(mined[0].dropped, None);
        assert_eq!(
            mined[1].dropped.as_deref(),
            Some("duplicate of larger object 1")
        );
        // Exactly the ratio is not beyond it: 2 of 4 shared.
        scene.objects[1].voxels = keys(2..6);
        let mut mined = candidates(&[0, 1]);
        deduplicate(&scene, &mut mined, 0.5);
        assert!(mined.iter().all(|c| c.dropped.is_none()));
    }

    /// Records the texts it embeds; "black" and "chair" are the two axes.
    #[derive(Default)]
    struct Recording(std::sync::Mutex<Vec<String>>);
    impl TextEmbedder for Recording {
        fn embed(&self, text: &str) -> Result<Vec<f32>, String> {
            self.0.lock().map_err(|e| e.to_string())?.push(text.into());
            let axis = |word: &str| if text.contains(word) { 1.0 } else { 0.0 };
            Ok(vec![axis("black"), axis("chair")])
        }
    }

    #[test]
    fn mining_embeds_the_name_with_its_attributes() {
        let mut scene = scene();
        // Object 0 is a chair, object 1 a black chair (cosine with [1, 1]: 0.71 and 1.0).
        for (object, embedding) in
            scene
                .objects
                .iter_mut()
                .zip([[0.0, 1.0], [1.0, 1.0], [0.0, 0.0], [0.0, 0.0]])
        {
            object.embedding = Some(embedding.to_vec());
        }
        let noun = Noun {
            name: "chairs".into(),
            attributes: vec!["Black".into()],
        };
        assert_eq!(mining_text(&noun), "a photo of a black chair");
        let embedder = Recording::default();
        let (_, found) = mine(&scene, &noun, 1, Some(&embedder));
        assert_eq!(found.iter().map(|c| c.id).collect::<Vec<_>>(), vec![1]);
        assert_eq!(
            *embedder.0.lock().unwrap(),
            vec!["a photo of a black chair".to_string()]
        );
        // The name alone would rank the plain chair first (1.0 against 0.71).
        let (_, found) = mine(&scene, &Noun::new("chair"), 1, Some(&embedder));
        assert_eq!(found[0].id, 0);
    }
}
