//! Sr3D-style referring queries with ground-truth targets, generated from the instances of a
//! synthetic room. A query is emitted only when its target is clearly unique: distances beat
//! the next distractor by a margin, vertical and support relations hold for exactly one
//! instance, and side relations use the anchor's true front (known by construction, unknown
//! to the resolver).

use super::room::{Instance, CLASSES};
use core3d_geometry::segment::point_segment_distance;
use serde::Serialize;
use std::collections::BTreeMap;

#[derive(Clone, Debug, Serialize)]
pub struct GeneratedQuery {
    pub target_id: u32,
    pub utterance: String,
    pub is_easy: bool,
    pub is_view_dep: bool,
    /// The relation's keyword (closest, farthest, on top of, above, below, supporting,
    /// between, left, right, front, back); not written, so the annotation files keep their
    /// shape.
    #[serde(skip)]
    pub relation: &'static str,
}

const STRUCTURE: [&str; 3] = ["wall", "floor", "ceiling"];

fn centre(i: &Instance) -> [f32; 3] {
    [
        (i.min[0] + i.max[0]) / 2.0,
        (i.min[1] + i.max[1]) / 2.0,
        (i.min[2] + i.max[2]) / 2.0,
    ]
}

fn distance(a: [f32; 3], b: [f32; 3]) -> f32 {
    ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2) + (a[2] - b[2]).powi(2)).sqrt()
}

fn footprint_overlap(a: &Instance, b: &Instance) -> f32 {
    let o = |axis: usize| (a.max[axis].min(b.max[axis]) - a.min[axis].max(b.min[axis])).max(0.0);
    let area = |i: &Instance| (i.max[0] - i.min[0]) * (i.max[1] - i.min[1]);
    o(0) * o(1) / area(a).min(area(b)).max(1e-6)
}

const VERBS: [&str; 4] = ["find", "select", "choose", "pick"];

/// The queries of a room, in a fixed order.
pub fn generate(instances: &[Instance]) -> Vec<GeneratedQuery> {
    generate_named(instances, CLASSES)
}

/// `generate` for instances whose class ids index `classes` (id = position + 1).
pub fn generate_named(instances: &[Instance], classes: &[&'static str]) -> Vec<GeneratedQuery> {
    let name = |instance: &Instance| classes[(instance.class - 1) as usize];
    let mut by_class: BTreeMap<&str, Vec<&Instance>> = BTreeMap::new();
    for instance in instances.iter().filter(|i| !STRUCTURE.contains(&name(i))) {
        by_class.entry(name(instance)).or_default().push(instance);
    }
    let unique: Vec<&Instance> = by_class
        .values()
        .filter(|v| v.len() == 1)
        .map(|v| v[0])
        .collect();
    let mut queries = Vec::new();
    let mut verb = 0usize;
    let mut push = |queries: &mut Vec<GeneratedQuery>,
                    target: &Instance,
                    text: String,
                    distractors: usize,
                    view_dep: bool,
                    relation: &'static str| {
        let verb_text = VERBS[verb % VERBS.len()];
        verb += 1;
        let utterance = if text.starts_with("facing") {
            text
        } else {
            format!("{verb_text} {text}")
        };
        queries.push(GeneratedQuery {
            target_id: target.id,
            utterance,
            is_easy: distractors == 1,
            is_view_dep: view_dep,
            relation,
        });
    };
    for (class, targets) in by_class.iter().filter(|(_, v)| v.len() >= 2) {
        let distractors = targets.len() - 1;
        for anchor in unique.iter().filter(|a| name(a) != *class) {
            let anchor_name = name(anchor);
            let mut by_distance: Vec<(f32, &Instance)> = targets
                .iter()
                .map(|t| (distance(centre(t), centre(anchor)), *t))
                .collect();
            by_distance.sort_by(|a, b| a.0.total_cmp(&b.0));
            if by_distance[0].0 < 0.7 * by_distance[1].0 {
                push(
                    &mut queries,
                    by_distance[0].1,
                    format!("the {class} that is closest to the {anchor_name}"),
                    distractors,
                    false,
                    "closest",
                );
            }
            let last = by_distance.len() - 1;
            if by_distance[last].0 > 1.3 * by_distance[last - 1].0 {
                push(
                    &mut queries,
                    by_distance[last].1,
                    format!("the {class} that is farthest from the {anchor_name}"),
                    distractors,
                    false,
                    "farthest",
                );
            }
            let on_top: Vec<&&Instance> = targets
                .iter()
                .filter(|t| {
                    (t.min[2] - anchor.max[2]).abs() < 0.03 && footprint_overlap(t, anchor) > 0.5
                })
                .collect();
            if on_top.len() == 1 {
                push(
                    &mut queries,
                    on_top[0],
                    format!("the {class} that is on top of the {anchor_name}"),
                    distractors,
                    false,
                    "on top of",
                );
            }
            let above: Vec<&&Instance> = targets
                .iter()
                .filter(|t| t.min[2] >= anchor.max[2] - 0.05 && footprint_overlap(t, anchor) > 0.2)
                .collect();
            if above.len() == 1 && on_top.is_empty() {
                push(
                    &mut queries,
                    above[0],
                    format!("the {class} that is above the {anchor_name}"),
                    distractors,
                    false,
                    "above",
                );
            }
            let below: Vec<&&Instance> = targets
                .iter()
                .filter(|t| t.max[2] <= anchor.min[2] + 0.05 && footprint_overlap(t, anchor) > 0.2)
                .collect();
            if below.len() == 1 {
                push(
                    &mut queries,
                    below[0],
                    format!("the {class} that is below the {anchor_name}"),
                    distractors,
                    false,
                    "below",
                );
            }
            let supporting: Vec<&&Instance> = targets
                .iter()
                .filter(|t| {
                    (anchor.min[2] - t.max[2]).abs() < 0.03 && footprint_overlap(t, anchor) > 0.5
                })
                .collect();
            if supporting.len() == 1 {
                push(
                    &mut queries,
                    supporting[0],
                    format!("the {class} with a {anchor_name} on top"),
                    distractors,
                    false,
                    "supporting",
                );
            }
            if let Some(front) = anchor.front {
                let right = [-front[1], front[0]];
                for (side, direction, phrase) in [
                    ("right", right, "on the right of it"),
                    ("left", [-right[0], -right[1]], "on the left of it"),
                    ("front", front, "in front of it"),
                    ("back", [-front[0], -front[1]], "behind it"),
                ] {
                    let along = |t: &Instance| {
                        let c = centre(t);
                        let a = centre(anchor);
                        (c[0] - a[0]) * direction[0] + (c[1] - a[1]) * direction[1]
                    };
                    let inside: Vec<&&Instance> =
                        targets.iter().filter(|t| along(t) > 0.3).collect();
                    let others_behind =
                        targets.iter().filter(|t| along(t) < 0.0).count() == targets.len() - 1;
                    if inside.len() == 1 && others_behind {
                        let text = format!("facing the front of the {anchor_name}, select the {class} that is {phrase}");
                        push(&mut queries, inside[0], text, distractors, true, side);
                    }
                }
            }
        }
        for (i, a) in unique.iter().enumerate() {
            for b in unique.iter().skip(i + 1) {
                if name(a) == *class || name(b) == *class {
                    continue;
                }
                let mut scored: Vec<(f32, &Instance)> = targets
                    .iter()
                    .map(|t| (point_segment_distance(centre(t), centre(a), centre(b)), *t))
                    .collect();
                scored.sort_by(|x, y| x.0.total_cmp(&y.0));
                if scored[0].0 < 0.5 && scored[0].0 < 0.5 * scored[1].0 {
                    let text = format!(
                        "the {class} that is between the {} and the {}",
                        name(a),
                        name(b)
                    );
                    push(
                        &mut queries,
                        scored[0].1,
                        text,
                        distractors,
                        false,
                        "between",
                    );
                }
            }
        }
    }
    queries
}
