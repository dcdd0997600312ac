//! `core3d eval sr3d --synth-seeds A..B --oracle` (or `--oracle-points`): the Sr3D protocol
//! on rooms of the Sr3D layout (docs/sr3d-synth.md), generated in memory, with the
//! resolver's front of every object that has a generated front scored against it.

use super::sr3d::{oracle_map, percent, score, QueryOutcome, Sr3dObject, Sr3dReport, Sr3dTally};
use crate::synth::{sr3d_scene, Sr3dScene};
use core3d_api::ObjectMap;
use core3d_geometry::voxel;
use core3d_query::orientation::yaw_degrees;
use core3d_query::Resolver;
use serde::Serialize;
use std::collections::BTreeMap;

/// Seeds `first..last`, both included.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct SeedRange {
    pub first: u64,
    pub last: u64,
}

/// More rooms than this in one run is a typo, not a measurement.
const MAX_ROOMS: u64 = 100_000;

/// Parses `A..B` (or `A..=B`): both ends included. The message is clap's, after the flag.
pub fn parse_seed_range(text: &str) -> Result<SeedRange, String> {
    let (a, b) = text
        .split_once("..")
        .ok_or_else(|| format!("`{text}` is not a seed range A..B (e.g. 1000..1099)"))?;
    let b = b.strip_prefix('=').unwrap_or(b);
    let number = |s: &str| {
        s.trim()
            .parse::<u64>()
            .map_err(|_| format!("`{s}` in `{text}` is not a seed (a whole number >= 0)"))
    };
    let (first, last) = (number(a)?, number(b)?);
    if last < first {
        return Err(format!("`{text}` ends before it starts"));
    }
    if last - first >= MAX_ROOMS {
        return Err(format!("`{text}` has more than {MAX_ROOMS} rooms"));
    }
    Ok(SeedRange { first, last })
}

/// What the oracle map of a generated room holds.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum OracleMode {
    /// Axis-aligned boxes and labels only, as Sr3D+ scene descriptions have (`--oracle`).
    #[default]
    Boxes,
    /// The same boxes, each object also with its surface points, their colours and its
    /// voxels at the map's voxel size (`--oracle-points`).
    Points,
}

impl OracleMode {
    pub fn name(self) -> &'static str {
        match self {
            OracleMode::Boxes => "boxes",
            OracleMode::Points => "points",
        }
    }

    /// One line for the text report.
    pub fn describe(self) -> &'static str {
        match self {
            OracleMode::Boxes => "boxes (axis-aligned boxes and labels only)",
            OracleMode::Points => "points (axis-aligned boxes with surface points and voxels)",
        }
    }
}

/// A front is right when it lies within this angle of the generated one: the same face of
/// the anchor's footprint.
const SAME_FACE_DEG: f32 = 45.0;

#[derive(Clone, Debug, Default, Serialize)]
pub struct FrontAccuracy {
    /// Anchors scored: every object with a generated front, whether or not its class is
    /// unique in the room.
    pub n: usize,
    pub correct: usize,
    /// Objects for which the resolver gave no front (counted as wrong).
    pub missing: usize,
    pub accuracy: f64,
    /// Of the `n`, the Sr3D anchors (rule 1: their class occurs once in the room), and how
    /// many of those are right.
    pub unique: usize,
    pub unique_correct: usize,
    pub unique_accuracy: f64,
}

impl FrontAccuracy {
    fn add(&mut self, correct: Option<bool>, unique: bool) {
        let right = (correct == Some(true)) as usize;
        self.n += 1;
        self.correct += right;
        self.missing += correct.is_none() as usize;
        self.accuracy = percent(self.correct, self.n);
        if unique {
            self.unique += 1;
            self.unique_correct += right;
        }
        self.unique_accuracy = percent(self.unique_correct, self.unique);
    }
}

#[derive(Clone, Debug, Default, Serialize)]
pub struct FrontReport {
    pub overall: FrontAccuracy,
    pub by_class: BTreeMap<String, FrontAccuracy>,
}

/// One object's front: generated and chosen (degrees counter-clockwise from +x).
#[derive(Clone, Debug, Serialize)]
pub struct FrontOutcome {
    pub scene: String,
    pub anchor: u32,
    pub class: String,
    /// Whether the object is an Sr3D anchor (its class occurs once in the room).
    pub sr3d_anchor: bool,
    pub generated_yaw_deg: f32,
    pub chosen_yaw_deg: Option<f32>,
    pub correct: bool,
}

#[derive(Clone, Debug, Serialize)]
pub struct SynthReport {
    pub layout: &'static str,
    pub seeds: String,
    pub rooms: usize,
    /// `boxes` or `points`: what the oracle maps held.
    pub oracle: OracleMode,
    #[serde(flatten)]
    pub sr3d: Sr3dReport,
    pub front: FrontReport,
    #[serde(skip)]
    pub fronts: Vec<FrontOutcome>,
}

/// Angle between two directions, degrees in [0, 180].
pub fn angle_between(a_deg: f32, b_deg: f32) -> f32 {
    ((a_deg - b_deg + 180.0).rem_euclid(360.0) - 180.0).abs()
}

fn objects_of(scene: &Sr3dScene) -> Vec<Sr3dObject> {
    scene
        .objects
        .iter()
        .map(|o| Sr3dObject {
            id: o.id,
            bbox_center: o.bbox_center,
            bbox_extent: o.bbox_extent,
            object_tag: o.object_tag.to_string(),
        })
        .collect()
}

/// The oracle map of a generated room: its objects' axis-aligned boxes and labels, and in
/// [`OracleMode::Points`] each object's scanned surface points (clamped into its box), their
/// colour and the voxels (at the map's voxel size) that hold them.
pub fn synth_oracle_map(scene: &Sr3dScene, mode: OracleMode) -> ObjectMap {
    let mut map = oracle_map(&objects_of(scene));
    if mode == OracleMode::Points {
        let size = map.voxel_size;
        for object in &mut map.objects {
            let (points, colour) = scene.scan_points(object.id, Sr3dScene::SCAN_SPACING);
            let xyz: Vec<f32> = points
                .iter()
                .flat_map(|p| [0, 1, 2].map(|k| p[k].clamp(object.bbox_min[k], object.bbox_max[k])))
                .collect();
            let voxels: Vec<i32> = voxel::voxel_keys(&xyz, size)
                .into_iter()
                .flat_map(voxel::unpack)
                .collect();
            object.colors = colour.repeat(points.len());
            object.points = core3d_api::F32Array(xyz);
            object.voxels = core3d_api::I32Array(voxels);
        }
    }
    map
}

/// Scores `resolver` on the rooms of `seeds` with oracle maps of `mode`, and its front of
/// every object that has a generated front; `progress` is called after each room.
pub fn evaluate_synth(
    seeds: SeedRange,
    mode: OracleMode,
    resolver: &Resolver,
    mut progress: impl FnMut(&str, usize),
) -> SynthReport {
    let mut tally = Sr3dTally::default();
    let mut front = FrontReport::default();
    let mut fronts = Vec::new();
    for seed in seeds.first..=seeds.last {
        let scene = sr3d_scene(seed);
        let objects = objects_of(&scene);
        let map = synth_oracle_map(&scene, mode);
        for query in &scene.queries {
            let Some(target) = objects.iter().find(|o| o.id == query.target_id) else {
                continue;
            };
            let scored = score(resolver, &map, &scene.name, &query.utterance, target);
            tally.add(
                query.is_easy,
                query.is_view_dep,
                QueryOutcome {
                    scene: scene.name.clone(),
                    utterance: query.utterance.clone(),
                    target_id: query.target_id,
                    chosen: scored.chosen,
                    iou: scored.iou,
                    relation: query.reference_type.clone(),
                    orientation: scored.orientation,
                },
            );
        }
        for object in &scene.objects {
            let Some(generated) = object.front else {
                continue;
            };
            let sr3d_anchor = scene.anchors.contains(&object.id);
            let generated_yaw = yaw_degrees(generated);
            let chosen = resolver.front_of_anchor(&map, object.id).map(yaw_degrees);
            let correct = chosen.map(|yaw| angle_between(yaw, generated_yaw) < SAME_FACE_DEG);
            front.overall.add(correct, sr3d_anchor);
            front
                .by_class
                .entry(object.object_tag.to_string())
                .or_default()
                .add(correct, sr3d_anchor);
            fronts.push(FrontOutcome {
                scene: scene.name.clone(),
                anchor: object.id,
                class: object.object_tag.to_string(),
                sr3d_anchor,
                generated_yaw_deg: generated_yaw,
                chosen_yaw_deg: chosen,
                correct: correct == Some(true),
            });
        }
        progress(&scene.name, scene.queries.len());
    }
    SynthReport {
        layout: "sr3d",
        seeds: format!("{}..{}", seeds.first, seeds.last),
        rooms: (seeds.last - seeds.first + 1) as usize,
        oracle: mode,
        sr3d: tally.report(),
        front,
        fronts,
    }
}

/// The front table that follows `format_report`'s: every anchor (object with a generated
/// front), then the Sr3D anchors among them (`unique`: the class occurs once in the room).
pub fn format_fronts(report: &FrontReport) -> String {
    use std::fmt::Write;
    let mut text = format!(
        "{:<16} {:>5} {:>8} {:>8} {:>8} {:>8}\n",
        "front", "n", "correct", "missing", "unique", "correct"
    );
    let mut row = |name: &str, a: &FrontAccuracy| {
        let _ = writeln!(
            text,
            "{name:<16} {:>5} {:>7.1}% {:>8} {:>8} {:>7.1}%",
            a.n, a.accuracy, a.missing, a.unique, a.unique_accuracy
        );
    };
    row("all anchors", &report.overall);
    for (class, accuracy) in &report.by_class {
        row(&format!("  {class}"), accuracy);
    }
    text
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn seed_ranges_include_both_ends_and_reject_bad_text() {
        assert_eq!(
            parse_seed_range("1000..1099"),
            Ok(SeedRange {
                first: 1000,
                last: 1099
            })
        );
        assert_eq!(parse_seed_range("3..=3").map(|r| r.last), Ok(3));
        assert!(parse_seed_range("5..2")
            .unwrap_err()
            .contains("ends before"));
        assert!(parse_seed_range("abc")
            .unwrap_err()
            .contains("not a seed range"));
        assert!(parse_seed_range("1..x").unwrap_err().contains("`x`"));
        assert!(parse_seed_range("-1..4").is_err());
        assert!(parse_seed_range("0..100000")
            .unwrap_err()
            .contains("more than"));
    }

    /// For an Sr3D anchor (its class unique in the room) the front that `front_of_anchor`
    /// gives is the one a front query about it reports in its trace, in both modes.
    #[test]
    fn the_anchor_front_is_the_one_a_query_uses() {
        let resolver = Resolver::new(core3d_query::ResolverConfig::default());
        let mut checked = 0;
        for seed in 1000..1003 {
            let scene = sr3d_scene(seed);
            for mode in [OracleMode::Boxes, OracleMode::Points] {
                let map = synth_oracle_map(&scene, mode);
                for &anchor in &scene.anchors {
                    let class = scene.objects[anchor as usize].object_tag;
                    let probe = if class == "box" { "lamp" } else { "box" };
                    let query = format!("choose the {probe} that is in front of the {class}");
                    let Some(traced) = resolver
                        .resolve(&map, &query)
                        .ok()
                        .and_then(|a| a.trace.orientations.first().cloned())
                    else {
                        continue;
                    };
                    assert_eq!(traced.anchor, anchor, "{query}");
                    let front = resolver.front_of_anchor(&map, anchor).unwrap();
                    assert!(
                        angle_between(yaw_degrees(front), traced.yaw_deg) < 1e-3,
                        "seed {seed} {mode:?} {query}: {front:?} vs {}",
                        traced.yaw_deg
                    );
                    checked += 1;
                }
            }
        }
        assert!(checked > 10, "{checked}");
        let map = synth_oracle_map(&sr3d_scene(1000), OracleMode::Boxes);
        assert_eq!(resolver.front_of_anchor(&map, 9999), None);
    }

    #[test]
    fn angles_wrap_around() {
        assert!((angle_between(170.0, -170.0) - 20.0).abs() < 1e-4);
        assert!((angle_between(0.0, 90.0) - 90.0).abs() < 1e-4);
        assert!((angle_between(-44.0, 0.0) - 44.0).abs() < 1e-4);
        assert!((angle_between(10.0, 190.0) - 180.0).abs() < 1e-4);
    }
}
