//! `core3d eval sr3d`: the BBQ protocol on Sr3D+. For every query of every scene, the
//! resolver picks an object of the map; a hit at threshold t is an axis-aligned IoU >= t with
//! the target's ground-truth box. Accuracy is reported overall, for the easy / hard and
//! view-dependent / view-independent subsets, and per relation.

use super::iou::{box_iou, corners};
use core3d_api::ObjectMap;
use core3d_query::map_view::{box_object, map_from_boxes, SceneObject};
use core3d_query::{parse, Resolver};
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

#[derive(Debug, thiserror::Error)]
pub enum EvalError {
    #[error("{}: {message}", path.display())]
    File { path: PathBuf, message: String },
    #[error("{0}")]
    Input(String),
}

fn file_error(path: &Path, message: impl std::fmt::Display) -> EvalError {
    EvalError::File {
        path: path.to_path_buf(),
        message: message.to_string(),
    }
}

/// One query of a scene's annotation file.
#[derive(Clone, Debug, Deserialize)]
pub struct Sr3dQuery {
    pub target_id: u32,
    pub utterance: String,
    pub is_easy: bool,
    pub is_view_dep: bool,
}

/// One ground-truth object of a scene description.
#[derive(Clone, Debug, Deserialize, Serialize)]
pub struct Sr3dObject {
    pub id: u32,
    pub bbox_center: [f32; 3],
    pub bbox_extent: [f32; 3],
    pub object_tag: String,
}

/// Where the maps come from.
pub enum MapSource {
    /// The ground-truth objects themselves.
    Oracle,
    /// `DIR/<scene>/map.c3d` (as `core3d run ... --out DIR/<scene>` writes).
    Dir(PathBuf),
}

/// Accuracy of one subset, percentages from 0 to 100.
#[derive(Clone, Debug, Default, PartialEq, Serialize)]
pub struct Accuracy {
    pub n: usize,
    #[serde(rename = "A@0.1")]
    pub a_01: f64,
    #[serde(rename = "A@0.25")]
    pub a_025: f64,
}

/// `100 * hits / n`, 0 when `n` is 0.
pub(crate) fn percent(hits: usize, n: usize) -> f64 {
    if n == 0 {
        0.0
    } else {
        100.0 * hits as f64 / n as f64
    }
}

#[derive(Default)]
struct Tally {
    n: usize,
    hits_01: usize,
    hits_025: usize,
}

impl Tally {
    fn add(&mut self, iou: f64) {
        self.n += 1;
        self.hits_01 += (iou >= 0.1) as usize;
        self.hits_025 += (iou >= 0.25) as usize;
    }

    fn accuracy(&self) -> Accuracy {
        Accuracy {
            n: self.n,
            a_01: percent(self.hits_01, self.n),
            a_025: percent(self.hits_025, self.n),
        }
    }
}

/// The report's tallies, filled one scored query at a time.
#[derive(Default)]
pub(crate) struct Sr3dTally {
    overall: Tally,
    easy: Tally,
    hard: Tally,
    view_dep: Tally,
    view_indep: Tally,
    by_relation: BTreeMap<String, Tally>,
    queries: Vec<QueryOutcome>,
}

impl Sr3dTally {
    /// Counts `outcome` overall, in its easy / hard and view-dependent / view-independent
    /// subsets and under its relation, and keeps it.
    pub(crate) fn add(&mut self, is_easy: bool, is_view_dep: bool, outcome: QueryOutcome) {
        let iou = outcome.iou;
        self.overall.add(iou);
        if is_easy {
            self.easy.add(iou)
        } else {
            self.hard.add(iou)
        }
        if is_view_dep {
            self.view_dep.add(iou)
        } else {
            self.view_indep.add(iou)
        }
        self.by_relation
            .entry(outcome.relation.clone())
            .or_default()
            .add(iou);
        self.queries.push(outcome);
    }

    pub(crate) fn report(self) -> Sr3dReport {
        Sr3dReport {
            overall: self.overall.accuracy(),
            easy: self.easy.accuracy(),
            hard: self.hard.accuracy(),
            view_dep: self.view_dep.accuracy(),
            view_indep: self.view_indep.accuracy(),
            by_relation: self
                .by_relation
                .into_iter()
                .map(|(k, v)| (k, v.accuracy()))
                .collect(),
            queries: self.queries,
        }
    }
}

/// The report, in the fixed JSON shape.
#[derive(Clone, Debug, Serialize)]
pub struct Sr3dReport {
    pub overall: Accuracy,
    pub easy: Accuracy,
    pub hard: Accuracy,
    pub view_dep: Accuracy,
    pub view_indep: Accuracy,
    pub by_relation: BTreeMap<String, Accuracy>,
    /// Per query: scene, utterance, chosen id, IoU (not part of the fixed keys above).
    #[serde(skip)]
    pub queries: Vec<QueryOutcome>,
}

#[derive(Clone, Debug, Serialize)]
pub struct QueryOutcome {
    pub scene: String,
    pub utterance: String,
    pub target_id: u32,
    pub chosen: Option<u32>,
    pub iou: f64,
    pub relation: String,
    /// For view-dependent queries: the anchor whose front was used, and that front's yaw
    /// (degrees counter-clockwise from +x) with where it came from.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub orientation: Option<core3d_query::resolver::OrientationTrace>,
}

fn read_json<T: for<'de> Deserialize<'de>>(path: &Path) -> Result<T, EvalError> {
    let text = std::fs::read_to_string(path).map_err(|e| file_error(path, e))?;
    serde_json::from_str(&text).map_err(|e| file_error(path, format!("malformed JSON: {e}")))
}

/// Scene names of the annotation files in `dir`, sorted.
fn scenes_in(dir: &Path) -> Result<Vec<(String, PathBuf)>, EvalError> {
    let entries = std::fs::read_dir(dir).map_err(|e| file_error(dir, e))?;
    let mut scenes: Vec<(String, PathBuf)> = entries
        .filter_map(|e| e.ok())
        .filter_map(|e| {
            let name = e.file_name().to_string_lossy().into_owned();
            name.strip_suffix("_annotation.json")
                .map(|scene| (scene.to_string(), e.path()))
        })
        .collect();
    scenes.sort();
    if scenes.is_empty() {
        return Err(file_error(dir, "no *_annotation.json files"));
    }
    Ok(scenes)
}

pub fn read_scene_objects(path: &Path) -> Result<Vec<Sr3dObject>, EvalError> {
    let objects: Vec<Sr3dObject> = read_json(path)?;
    for object in &objects {
        if object.object_tag.trim().is_empty() {
            return Err(file_error(
                path,
                format!("object {} has an empty object_tag", object.id),
            ));
        }
        if object
            .bbox_extent
            .iter()
            .chain(&object.bbox_center)
            .any(|v| !v.is_finite())
        {
            return Err(file_error(
                path,
                format!("object {} has a non-finite box", object.id),
            ));
        }
    }
    Ok(objects)
}

/// The map of Sr3D boxes alone (`eval sr3d --oracle`): one box-shaped object per entry.
pub fn oracle_map(objects: &[Sr3dObject]) -> ObjectMap {
    let boxes: Vec<SceneObject> = objects
        .iter()
        .map(|o| box_object(o.id, &o.object_tag, o.bbox_center, o.bbox_extent))
        .collect();
    map_from_boxes(&boxes)
}

/// What the resolver made of one query.
pub(crate) struct Scored {
    pub chosen: Option<u32>,
    pub iou: f64,
    pub orientation: Option<core3d_query::resolver::OrientationTrace>,
}

/// Resolves `utterance` over `map` and scores the choice against `target`'s box.
pub(crate) fn score(
    resolver: &Resolver,
    map: &ObjectMap,
    scene: &str,
    utterance: &str,
    target: &Sr3dObject,
) -> Scored {
    let (target_min, target_max) = corners(target.bbox_center, target.bbox_extent);
    let answer = resolver
        .resolve(map, utterance)
        .map_err(|e| EvalError::Input(format!("{scene}: {e}")))
        .ok();
    let chosen = answer.as_ref().and_then(|a| a.object.clone());
    let orientation = answer.as_ref().and_then(|a| a.trace.orientation.clone());
    let iou = chosen.as_ref().map_or(0.0, |c| {
        box_iou(c.bbox_min, c.bbox_max, target_min, target_max)
    });
    Scored {
        chosen: chosen.map(|c| c.id),
        iou,
        orientation,
    }
}

/// Runs the protocol; `progress` is called after each scene.
pub fn evaluate(
    queries_dir: &Path,
    scenes_dir: &Path,
    maps: &MapSource,
    resolver: &Resolver,
    mut progress: impl FnMut(&str, usize),
) -> Result<Sr3dReport, EvalError> {
    let mut tally = Sr3dTally::default();
    for (scene, annotation) in scenes_in(queries_dir)? {
        let queries: Vec<Sr3dQuery> = read_json(&annotation)?;
        let description = scenes_dir.join(format!("{scene}_scene_description_unaligned.json"));
        let objects = read_scene_objects(&description)?;
        let map = match maps {
            MapSource::Oracle => oracle_map(&objects),
            MapSource::Dir(dir) => {
                let path = dir.join(&scene).join("map.c3d");
                core3d_operators::map_writer::read_map(&path)
                    .map_err(|e| EvalError::Input(e.to_string()))?
            }
        };
        if map.objects.is_empty() {
            return Err(EvalError::Input(format!(
                "the map of {scene} has no objects"
            )));
        }
        for (index, query) in queries.iter().enumerate() {
            let target = objects
                .iter()
                .find(|o| o.id == query.target_id)
                .ok_or_else(|| {
                    file_error(
                        &annotation,
                        format!(
                            "query {index} targets object {}, which {} does not list",
                            query.target_id,
                            description.display()
                        ),
                    )
                })?;
            let scored = score(resolver, &map, &scene, &query.utterance, target);
            let (chosen, iou, orientation) = (scored.chosen, scored.iou, scored.orientation);
            let relation = parse::parse(&query.utterance)
                .map(|p| p.relation.keyword().to_string())
                .unwrap_or_else(|_| "unparsed".into());
            tally.add(
                query.is_easy,
                query.is_view_dep,
                QueryOutcome {
                    scene: scene.clone(),
                    utterance: query.utterance.clone(),
                    target_id: query.target_id,
                    chosen,
                    iou,
                    relation,
                    orientation,
                },
            );
        }
        progress(&scene, queries.len());
    }
    Ok(tally.report())
}

/// A text table of the report.
pub fn format_report(report: &Sr3dReport) -> String {
    use std::fmt::Write;
    let mut text = format!(
        "{:<16} {:>5} {:>8} {:>8}\n",
        "subset", "n", "A@0.1", "A@0.25"
    );
    let mut row = |name: &str, a: &Accuracy| {
        let _ = writeln!(
            text,
            "{name:<16} {:>5} {:>8.1} {:>8.1}",
            a.n, a.a_01, a.a_025
        );
    };
    row("overall", &report.overall);
    row("easy", &report.easy);
    row("hard", &report.hard);
    row("view-dependent", &report.view_dep);
    row("view-independent", &report.view_indep);
    for (relation, accuracy) in &report.by_relation {
        row(&format!("  {relation}"), accuracy);
    }
    text
}
