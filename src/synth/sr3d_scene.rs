//! A room of the Sr3D layout as the Sr3D+ files describe it: its objects (axis-aligned boxes
//! with the generated fronts) and its queries, built in memory for `synth` and `eval sr3d`.

use super::queries::generate_named;
use super::rng::Rng;
use super::room::Instance;
use super::sr3d_layout::{build_sr3d_room, sr3d_class_id, Sr3dRoom, SR3D_CLASSES};
use super::sr3d_rules::{anchors, references, utterances};
use serde::Serialize;

/// One object of the scene description.
#[derive(Clone, Debug, Serialize)]
pub struct Sr3dSceneObject {
    pub id: u32,
    pub bbox_center: [f32; 3],
    pub bbox_extent: [f32; 3],
    pub object_tag: &'static str,
    /// The generated front (unit horizontal vector), for objects that have one.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub front: Option<[f32; 2]>,
}

/// One query of the annotation file.
#[derive(Clone, Debug, Serialize)]
pub struct Sr3dSynthQuery {
    pub target_id: u32,
    /// The anchor of an allocentric reference.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub anchor_id: Option<u32>,
    pub utterance: String,
    pub is_easy: bool,
    pub is_view_dep: bool,
    /// left, right, front, back, or the view-independent relation.
    pub reference_type: String,
}

pub struct Sr3dScene {
    pub name: String,
    pub room: Sr3dRoom,
    pub objects: Vec<Sr3dSceneObject>,
    pub queries: Vec<Sr3dSynthQuery>,
    /// Ids of the objects Sr3D's rule takes as anchors (a front, a class that occurs once).
    pub anchors: Vec<u32>,
}

impl Sr3dScene {
    /// Spacing (m) of the surface points of `eval sr3d --oracle-points`.
    pub const SCAN_SPACING: f32 = 0.025;

    /// What a scan of the room holds of object `id` (docs/sr3d-synth.md, Points): points on
    /// its parts' top and four side faces (the ceiling's underside instead of its top) at
    /// `spacing`, kept inside the room's inner box, with the object's colour. Empty for an id
    /// the room does not have.
    pub fn scan_points(&self, id: u32, spacing: f32) -> (Vec<[f32; 3]>, [u8; 3]) {
        let Some(object) = self.room.objects.iter().find(|o| o.id == id) else {
            return (Vec::new(), [0; 3]);
        };
        let underside = object.class == "ceiling";
        let points = object
            .parts
            .iter()
            .flat_map(|part| part.surface_points(spacing, underside))
            .filter(|p| self.room.inside(*p))
            .collect();
        (points, object.color.map(|c| (c * 255.0).round() as u8))
    }
}

/// The room of `seed` with its scene description and queries (docs/sr3d-synth.md).
pub fn sr3d_scene(seed: u64) -> Sr3dScene {
    let room = build_sr3d_room(seed);
    let objects: Vec<Sr3dSceneObject> = room
        .objects
        .iter()
        .map(|o| {
            let (min, max) = o.aabb();
            Sr3dSceneObject {
                id: o.id,
                bbox_center: [0, 1, 2].map(|k| (min[k] + max[k]) / 2.0),
                bbox_extent: [0, 1, 2].map(|k| max[k] - min[k]),
                object_tag: o.class,
                front: o.front,
            }
        })
        .collect();
    let count = |class: &str| room.objects.iter().filter(|o| o.class == class).count();
    // The template draws have a stream of their own, after the layout's.
    let mut rng = Rng::new(seed ^ 0x5352_3344_5445_4D50);
    let mut queries = Vec::new();
    for r in references(&room.objects) {
        let (target, anchor) = (
            &room.objects[r.target as usize],
            &room.objects[r.anchor as usize],
        );
        let is_easy = count(target.class) == 2;
        for utterance in utterances(target.class, anchor.class, r.side, &mut rng) {
            queries.push(Sr3dSynthQuery {
                target_id: r.target,
                anchor_id: Some(r.anchor),
                utterance,
                is_easy,
                is_view_dep: true,
                reference_type: r.side.name().to_string(),
            });
        }
    }
    let instances: Vec<Instance> = room
        .objects
        .iter()
        .map(|o| {
            let (min, max) = o.aabb();
            Instance {
                id: o.id,
                class: sr3d_class_id(o.class),
                min,
                max,
                front: None,
            }
        })
        .collect();
    for q in generate_named(&instances, SR3D_CLASSES)
        .into_iter()
        .filter(|q| !q.is_view_dep)
    {
        queries.push(Sr3dSynthQuery {
            target_id: q.target_id,
            anchor_id: None,
            utterance: q.utterance,
            is_easy: q.is_easy,
            is_view_dep: false,
            reference_type: q.relation.to_string(),
        });
    }
    let mut anchor_ids: Vec<u32> = anchors(&room.objects).iter().map(|o| o.id).collect();
    anchor_ids.sort_unstable();
    Sr3dScene {
        anchors: anchor_ids,
        name: format!("sr3d{seed:04}_00"),
        room,
        objects,
        queries,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_same_seed_gives_the_same_scene_and_rooms_have_view_dependent_queries() {
        let text = |seed| {
            let s = sr3d_scene(seed);
            serde_json::to_string(&(&s.objects, &s.queries)).unwrap()
        };
        assert_eq!(text(3), text(3));
        assert_ne!(text(3), text(4));
        let view_dep: usize = (0..20)
            .map(|seed| {
                sr3d_scene(seed)
                    .queries
                    .iter()
                    .filter(|q| q.is_view_dep)
                    .count()
            })
            .sum();
        assert!(view_dep > 20, "{view_dep}");
    }
}
