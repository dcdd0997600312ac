//! The LLM selection prompt's Forward / Left / Right / Back angles on a scene with a known
//! front: a synthetic room (core3d synth), whose furniture fronts are constructed and whose
//! view-dependent queries place their targets by those fronts. The front comes out of the
//! resolver's own estimator on the oracle map; the prompt's angle for the query's side must
//! point from the anchor to the target the query was built for.

use crate::common;

use core3d::eval::sr3d::{oracle_map, read_scene_objects};
use core3d::synth::SynthOptions;
use core3d_query::llm::selection_prompt;
use core3d_query::map_view::Scene;
use core3d_query::orientation::{direction_of_yaw, geometric_front, yaw_degrees};
use core3d_query::relations::Anchors;
use core3d_query::resolver::OrientationTrace;
use core3d_query::walls::wall_yaw_reading_boxes;
use serde_json::Value;

/// The angle the prompt gives for `side` ("Forward", "Left", "Right", "Back").
fn angle(prompt: &str, side: &str) -> f32 {
    let line = prompt
        .lines()
        .find(|l| l.starts_with(&format!("{side} = ")))
        .unwrap_or_else(|| panic!("no {side} line in {prompt}"));
    line[side.len() + 3..]
        .split('°')
        .next()
        .and_then(|v| v.trim().parse().ok())
        .unwrap_or_else(|| panic!("no angle in `{line}`"))
}

fn angle_gap(a: f32, b: f32) -> f32 {
    let d = (a - b).rem_euclid(360.0);
    d.min(360.0 - d)
}

#[test]
fn prompt_angles_follow_the_constructed_fronts_of_a_synthetic_room() {
    let out = tempfile::tempdir().unwrap();
    common::tiny_synth_room(out.path(), SynthOptions::default().seed);
    let read = |path: &str| -> Value {
        serde_json::from_str(&std::fs::read_to_string(out.path().join(path)).unwrap()).unwrap()
    };
    let instances = read("gt/instances.json");
    let queries = read("sr3d/queries/synth0000_00_annotation.json");
    let objects = read_scene_objects(
        &out.path()
            .join("sr3d/scenes/synth0000_00_scene_description_unaligned.json"),
    )
    .unwrap();
    let map = oracle_map(&objects);
    let scene = Scene::from_map(&map);
    // The resolver's default reading of a map of boxes (`box_walls`).
    let room_yaw = wall_yaw_reading_boxes(&map);
    let mut checked = 0;
    for query in queries.as_array().unwrap() {
        let text = query["utterance"].as_str().unwrap();
        let Some(rest) = text.strip_prefix("facing the front of the ") else {
            continue;
        };
        let (anchor_name, _) = rest.split_once(", select the ").unwrap();
        let side = if text.ends_with("on the right of it") {
            "Right"
        } else if text.ends_with("on the left of it") {
            "Left"
        } else if text.ends_with("in front of it") {
            "Forward"
        } else {
            "Back"
        };
        // The anchor: the one object of its class with a constructed front.
        let anchors: Vec<&Value> = instances
            .as_array()
            .unwrap()
            .iter()
            .filter(|i| i["class"] == anchor_name && !i["front"].is_null())
            .collect();
        assert_eq!(anchors.len(), 1, "{anchor_name}");
        let anchor_id = anchors[0]["id"].as_u64().unwrap() as u32;
        let true_front: Vec<f32> = anchors[0]["front"]
            .as_array()
            .unwrap()
            .iter()
            .map(|v| v.as_f64().unwrap() as f32)
            .collect();
        let anchor = scene.get(anchor_id).unwrap();
        let target = scene
            .get(query["target_id"].as_u64().unwrap() as u32)
            .unwrap();

        // The estimator finds the constructed front.
        let front = geometric_front(anchor, &scene, room_yaw);
        let true_yaw = yaw_degrees([true_front[0], true_front[1]]);
        assert!(
            angle_gap(yaw_degrees(front), true_yaw) < 1.0,
            "{text}: estimated front {front:?}, constructed {true_front:?}"
        );

        let parsed = core3d_query::parse::parse(text).unwrap();
        let candidates: Vec<_> = scene
            .objects
            .iter()
            .filter(|o| o.label == target.label)
            .collect();
        let trace = OrientationTrace {
            anchor: anchor_id,
            yaw_deg: yaw_degrees(front),
            source: "geometric".into(),
        };
        let anchors = Anchors {
            groups: vec![vec![anchor]],
            front: Some(front),
        };
        let prompt = selection_prompt(text, &parsed, &candidates, &anchors, Some(&trace));
        // The four angles: Forward the front, Left/Right the observer's (facing the front),
        // Back opposite.
        let forward = angle(&prompt, "Forward");
        assert!(angle_gap(forward, true_yaw) < 1.0, "{prompt}");
        assert!(
            angle_gap(angle(&prompt, "Left"), true_yaw - 90.0) < 1.0,
            "{prompt}"
        );
        assert!(
            angle_gap(angle(&prompt, "Right"), true_yaw + 90.0) < 1.0,
            "{prompt}"
        );
        assert!(
            angle_gap(angle(&prompt, "Back"), true_yaw + 180.0) < 1.0,
            "{prompt}"
        );
        // The query's side points from the anchor to its target, and to no other candidate
        // as far.
        let direction = direction_of_yaw(angle(&prompt, side));
        let along = |o: &core3d_query::map_view::SceneObject| {
            (o.centroid[0] - anchor.centroid[0]) * direction[0]
                + (o.centroid[1] - anchor.centroid[1]) * direction[1]
        };
        assert!(along(target) > 0.3, "{text}: target at {}", along(target));
        for other in candidates.iter().filter(|o| o.id != target.id) {
            assert!(along(other) < along(target), "{text}: object {}", other.id);
        }
        checked += 1;
    }
    // Seed 0 has view-dependent queries on at least two anchors and sides.
    assert!(checked >= 4, "{checked} view-dependent queries");
}
