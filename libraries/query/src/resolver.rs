//! The retrieval pipeline: parse, mine candidates, verify in views, ground orientation,
//! choose. Every stage records what it did in a [`Trace`].

use super::chat::{ChatClient, ChatConfig};
use super::map_view::{
    deduplicate, mine, normalise_label, Candidate, MiningMode, Scene, SceneObject, TextEmbedder,
};
use super::model::{ParsedQuery, Side};
use super::orientation::{direction_of_yaw, geometric_front, yaw_degrees};
use super::relations::{rank, Anchors, Scored};
use super::{llm, parse, views};
use core3d_api::ObjectMap;
use serde::{Deserialize, Serialize};

/// Which query parser to use.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum ParserKind {
    Deterministic,
    Llm,
}

/// How the final choice is made.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum SelectorKind {
    Geometric,
    Llm,
}

/// How an anchor's front is found.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum OrientationKind {
    Geometric,
    Vlm,
}

/// Everything the resolver can be configured with (the `query_resolver/core3d` operator's params).
#[derive(Clone, Debug, Serialize, Deserialize, core3d_api::ParamDocs)]
#[serde(default, deny_unknown_fields)]
pub struct ResolverConfig {
    /// `deterministic` (Sr3D language, no network) or `llm` (the paper's parsing prompt)
    pub parser: ParserKind,
    /// `geometric` (relations from 3D boxes) or `llm` (the paper's selection prompt)
    pub selector: SelectorKind,
    /// `geometric` (front faces away from the wall behind) or `vlm` (numbered grid of views)
    pub orientation: OrientationKind,
    /// candidates per name when ranking by CLIP similarity
    pub top_k: usize,
    /// drop a candidate whose voxels overlap a larger one beyond this fraction
    pub dedup_overlap: f32,
    /// ask the VLM whether each candidate is the named object (red box in its best view)
    pub verify: bool,
    /// text model: {base_url, model, api_key_env, timeout_s}
    pub llm: ChatConfig,
    /// vision model: {base_url, model, api_key_env, timeout_s}
    pub vlm: ChatConfig,
    // Its text network is opened by whoever builds the resolver (`query_resolver/core3d`,
    // `core3d query`).
    /// CLIP model folder (path, or name under $CORE3D_MODELS): candidates by CLIP text
    /// similarity on an embedded map; empty: by label
    pub model: String,
    /// a map without points (oracle boxes) reads its wall direction from its wall boxes' turn
    /// and the layout's sign; default true (false: such a map reads as axis-aligned)
    pub box_walls: bool,
}

impl Default for ResolverConfig {
    fn default() -> Self {
        Self {
            parser: ParserKind::Deterministic,
            selector: SelectorKind::Geometric,
            orientation: OrientationKind::Geometric,
            top_k: 5,
            dedup_overlap: 0.5,
            verify: false,
            llm: ChatConfig::default(),
            vlm: ChatConfig::default(),
            model: String::new(),
            box_walls: true,
        }
    }
}

impl ResolverConfig {
    /// Problems with the configuration, as (param, message).
    pub fn problems(&self) -> Vec<(&'static str, String)> {
        let mut problems = Vec::new();
        if self.top_k == 0 {
            problems.push(("top_k", "top_k must be at least 1".to_string()));
        }
        if !(0.0..=1.0).contains(&self.dedup_overlap) {
            problems.push((
                "dedup_overlap",
                "dedup_overlap must be in [0, 1]".to_string(),
            ));
        }
        let needs_llm = self.parser == ParserKind::Llm || self.selector == SelectorKind::Llm;
        if needs_llm && self.llm.base_url.is_empty() {
            problems.push((
                "llm",
                "parser or selector `llm` needs llm.base_url".to_string(),
            ));
        }
        let needs_vlm = self.verify || self.orientation == OrientationKind::Vlm;
        if needs_vlm && self.vlm.base_url.is_empty() {
            problems.push((
                "vlm",
                "verify or orientation `vlm` needs vlm.base_url".to_string(),
            ));
        }
        // A budget of 0 tokens asks for no reply at all (or, on some servers, for no limit).
        for (param, chat) in [("llm", &self.llm), ("vlm", &self.vlm)] {
            for (field, value) in chat.max_tokens.named() {
                if value == 0 {
                    problems.push((
                        param,
                        format!("{param}.max_tokens.{field} must be at least 1"),
                    ));
                }
            }
        }
        problems
    }
}

/// How the query was parsed.
#[derive(Clone, Debug, Serialize)]
pub struct ParseTrace {
    pub source: &'static str,
    pub parsed: Option<ParsedQuery>,
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub warnings: Vec<String>,
}

/// The candidates mined for one name.
#[derive(Clone, Debug, Serialize)]
pub struct NameCandidates {
    pub name: String,
    pub mode: MiningMode,
    pub candidates: Vec<Candidate>,
}

/// One VLM presence check.
#[derive(Clone, Debug, Serialize)]
pub struct Check {
    pub id: u32,
    pub frame: Option<u64>,
    pub answer: String,
    pub kept: bool,
}

/// The anchor's front direction and where it came from.
#[derive(Clone, Debug, Serialize)]
pub struct OrientationTrace {
    pub anchor: u32,
    pub yaw_deg: f32,
    pub source: String,
}

/// The final choice.
#[derive(Clone, Debug, Serialize)]
pub struct ChoiceTrace {
    pub source: &'static str,
    pub ranking: Vec<Scored>,
    pub chosen: Option<u32>,
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub warnings: Vec<String>,
}

/// What each stage did.
#[derive(Clone, Debug, Serialize)]
pub struct Trace {
    pub query: String,
    pub parse: ParseTrace,
    pub candidates: Vec<NameCandidates>,
    pub checks: Vec<Check>,
    pub orientation: Option<OrientationTrace>,
    pub choice: Option<ChoiceTrace>,
}

/// The chosen object, as printed.
#[derive(Clone, Debug, Serialize)]
pub struct Chosen {
    pub id: u32,
    pub label: Option<String>,
    pub centroid: [f32; 3],
    pub bbox_min: [f32; 3],
    pub bbox_max: [f32; 3],
}

#[derive(Clone, Debug, Serialize)]
pub struct Answer {
    pub object: Option<Chosen>,
    pub trace: Trace,
}

/// Why a query could not be answered at all.
#[derive(Debug, thiserror::Error)]
pub enum QueryError {
    #[error("the map has no objects")]
    EmptyMap,
    #[error(transparent)]
    Parse(#[from] parse::ParseError),
}

pub struct Resolver {
    pub config: ResolverConfig,
    llm: Option<ChatClient>,
    vlm: Option<ChatClient>,
    embedder: Option<Box<dyn TextEmbedder>>,
    /// The wall direction of the last map seen, by its fingerprint: estimating it scans the
    /// map's points at 90 angles, once per map rather than once per query.
    wall_yaw: std::sync::Mutex<Option<(u64, f32)>>,
}

impl Resolver {
    pub fn new(config: ResolverConfig) -> Self {
        let llm = (!config.llm.base_url.is_empty()).then(|| ChatClient::new(config.llm.clone()));
        let vlm = (!config.vlm.base_url.is_empty()).then(|| ChatClient::new(config.vlm.clone()));
        Self {
            config,
            llm,
            vlm,
            embedder: None,
            wall_yaw: std::sync::Mutex::new(None),
        }
    }

    /// Uses `embedder` for CLIP text similarity when the map has embeddings.
    pub fn with_embedder(mut self, embedder: Box<dyn TextEmbedder>) -> Self {
        self.embedder = Some(embedder);
        self
    }

    fn parse(&self, query: &str) -> (Result<ParsedQuery, QueryError>, ParseTrace) {
        let mut warnings = Vec::new();
        if self.config.parser == ParserKind::Llm {
            if let Some(client) = &self.llm {
                match llm::parse_with_llm(client, query) {
                    Ok(parsed) => {
                        return (
                            Ok(parsed.clone()),
                            ParseTrace {
                                source: "llm",
                                parsed: Some(parsed),
                                warnings,
                            },
                        )
                    }
                    Err(problem) => {
                        let warning =
                            format!("LLM parse failed ({problem}); using the deterministic parser");
                        tracing::warn!("{warning}");
                        warnings.push(warning);
                    }
                }
            }
        }
        match parse::parse(query) {
            Ok(parsed) => (
                Ok(parsed.clone()),
                ParseTrace {
                    source: "deterministic",
                    parsed: Some(parsed),
                    warnings,
                },
            ),
            Err(error) => {
                warnings.push(error.to_string());
                (
                    Err(error.into()),
                    ParseTrace {
                        source: "deterministic",
                        parsed: None,
                        warnings,
                    },
                )
            }
        }
    }

    /// Answers `query` over `map`.
    pub fn resolve(&self, map: &ObjectMap, query: &str) -> Result<Answer, QueryError> {
        if map.objects.is_empty() {
            return Err(QueryError::EmptyMap);
        }
        let scene = Scene::from_map(map);
        let (parsed, parse_trace) = self.parse(query);
        let mut trace = Trace {
            query: query.to_string(),
            parse: parse_trace,
            candidates: Vec::new(),
            checks: Vec::new(),
            orientation: None,
            choice: None,
        };
        let parsed = parsed?;

        let mut mined = |name: &str| {
            let (mode, mut candidates) =
                mine(&scene, name, self.config.top_k, self.embedder.as_deref());
            deduplicate(&scene, &mut candidates, self.config.dedup_overlap);
            trace.candidates.push(NameCandidates {
                name: name.to_string(),
                mode,
                candidates: candidates.clone(),
            });
            candidates
        };
        let mut targets = mined(&parsed.target.name);
        let anchor_candidates: Vec<Vec<Candidate>> =
            parsed.anchors.iter().map(|a| mined(&a.name)).collect();

        if self.config.verify {
            if let Some(vlm) = &self.vlm {
                let checks = views::verify(vlm, map, &parsed.target.name, &targets);
                for check in &checks {
                    if !check.kept {
                        if let Some(candidate) = targets.iter_mut().find(|c| c.id == check.id) {
                            candidate.dropped = Some(format!("VLM answered `{}`", check.answer));
                        }
                    }
                }
                trace.checks = checks;
            }
        }

        let live = |candidates: &[Candidate]| -> Vec<&SceneObject> {
            candidates
                .iter()
                .filter(|c| c.dropped.is_none())
                .filter_map(|c| scene.get(c.id))
                .collect()
        };
        let target_objects = live(&targets);
        let groups: Vec<Vec<&SceneObject>> = anchor_candidates.iter().map(|c| live(c)).collect();
        let mut warnings = Vec::new();
        if trace
            .candidates
            .iter()
            .any(|c| c.mode == MiningMode::Unlabelled)
        {
            warnings.push(
                "the map has no labels or embeddings: every object is a candidate, so the choice rests on geometry alone".to_string(),
            );
        }
        for (noun, group) in parsed.anchors.iter().zip(&groups) {
            if group.is_empty() {
                warnings.push(format!("no object matches anchor `{}`", noun.name));
            }
        }
        if target_objects.is_empty() {
            warnings.push(format!("no object matches `{}`", parsed.target.name));
            trace.choice = Some(ChoiceTrace {
                source: "geometric",
                ranking: Vec::new(),
                chosen: None,
                warnings,
            });
            return Ok(Answer {
                object: None,
                trace,
            });
        }

        let front = if parsed.relation.is_view_dependent() {
            groups.first().and_then(|g| g.first()).map(|anchor| {
                let (front, source) = self.front_of(map, &scene, anchor, &parsed);
                trace.orientation = Some(OrientationTrace {
                    anchor: anchor.id,
                    yaw_deg: yaw_degrees(front),
                    source,
                });
                front
            })
        } else {
            None
        };
        let anchors = Anchors { groups, front };
        let ranking = rank(parsed.relation, &target_objects, &anchors);
        let mut chosen = ranking.first().map(|s| s.id);
        let mut source = "geometric";
        if self.config.selector == SelectorKind::Llm && target_objects.len() > 1 {
            if let Some(client) = &self.llm {
                match llm::select_with_llm(
                    client,
                    query,
                    &parsed,
                    &target_objects,
                    &anchors,
                    trace.orientation.as_ref(),
                ) {
                    Ok(id) => {
                        chosen = Some(id);
                        source = "llm";
                    }
                    Err(problem) => warnings.push(format!(
                        "LLM selection failed ({problem}); using the geometric choice"
                    )),
                }
            }
        }
        let object = chosen.and_then(|id| scene.get(id)).map(|o| Chosen {
            id: o.id,
            label: o.label.clone(),
            centroid: o.centroid,
            bbox_min: o.min,
            bbox_max: o.max,
        });
        trace.choice = Some(ChoiceTrace {
            source,
            ranking,
            chosen,
            warnings,
        });
        Ok(Answer { object, trace })
    }

    /// The anchor's front: from the VLM's choice among views when configured, else the
    /// geometric default. An orientation such as "facing the back of X" turns it around.
    fn front_of(
        &self,
        map: &ObjectMap,
        scene: &Scene,
        anchor: &SceneObject,
        parsed: &ParsedQuery,
    ) -> ([f32; 2], String) {
        let anchor_name = normalise_label(anchor.label.as_deref().unwrap_or(""));
        let side = parsed
            .orientation
            .iter()
            .find(|o| normalise_label(&o.object) == anchor_name)
            .or(parsed.orientation.first())
            .map_or(Side::Front, |o| o.side);
        let room_yaw = self.wall_yaw_of(map);
        match (&self.vlm, self.config.orientation) {
            // The VLM picks the view of the requested side; the front follows from it.
            (Some(vlm), OrientationKind::Vlm) => {
                match views::ground_orientation(vlm, map, anchor, side, room_yaw) {
                    Ok(yaw) => (
                        rotate_to_front(direction_of_yaw(yaw), side),
                        "vlm".to_string(),
                    ),
                    Err(problem) => (
                        geometric_front(anchor, scene, room_yaw),
                        format!("geometric (VLM orientation failed: {problem})"),
                    ),
                }
            }
            _ => (
                geometric_front(anchor, scene, room_yaw),
                "geometric".to_string(),
            ),
        }
    }
}

impl Resolver {
    /// `walls::wall_yaw` of `map`, computed once per map.
    fn wall_yaw_of(&self, map: &ObjectMap) -> f32 {
        let key = super::walls::fingerprint(map);
        if let Ok(cached) = self.wall_yaw.lock() {
            if let Some((seen, yaw)) = *cached {
                if seen == key {
                    return yaw;
                }
            }
        }
        let yaw = if self.config.box_walls {
            super::walls::wall_yaw_reading_boxes(map)
        } else {
            super::walls::wall_yaw(map)
        };
        if let Ok(mut cached) = self.wall_yaw.lock() {
            *cached = Some((key, yaw));
        }
        yaw
    }
}

/// Given the direction of an object's `side`, the direction of its front.
fn rotate_to_front(side_direction: [f32; 2], side: Side) -> [f32; 2] {
    let [x, y] = side_direction;
    match side {
        Side::Front => [x, y],
        Side::Back => [-x, -y],
        // The object's left is its front turned 90 degrees counter-clockwise (seen from above).
        Side::Left => [y, -x],
        Side::Right => [-y, x],
    }
}

impl core3d_api::Params for ResolverConfig {
    fn check(&self) -> Vec<core3d_api::ParamProblem> {
        self.problems()
            .into_iter()
            .map(|(param, message)| core3d_api::ParamProblem::new(param, message))
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::walls::tests::room_map;

    #[test]
    fn the_wall_yaw_is_kept_per_map() {
        let resolver = Resolver::new(ResolverConfig::default());
        let turned = room_map(30.0);
        let aligned = room_map(0.0);
        let yaw = |map: &ObjectMap| resolver.wall_yaw_of(map);
        let first = yaw(&turned);
        assert!((first - 30.0).abs() <= 1.0);
        // Cached for that map, and not reused for another one.
        let cached = resolver.wall_yaw.lock().unwrap().map(|(_, y)| y);
        assert_eq!(cached, Some(first));
        assert_eq!(yaw(&aligned), 0.0);
        assert!((yaw(&turned) - 30.0).abs() <= 1.0);
    }

    #[test]
    fn a_map_of_boxes_reads_its_wall_direction_by_default() {
        let boxes = crate::wall_boxes::tests::box_room(-30.0);
        let default = Resolver::new(ResolverConfig::default());
        assert!((default.wall_yaw_of(&boxes) + 30.0).abs() <= 3.0);
        let off = Resolver::new(ResolverConfig {
            box_walls: false,
            ..ResolverConfig::default()
        });
        assert_eq!(off.wall_yaw_of(&boxes), 0.0);
    }

    #[test]
    fn a_max_tokens_of_zero_is_a_problem() {
        assert!(ResolverConfig::default().problems().is_empty());
        let mut config = ResolverConfig::default();
        config.llm.max_tokens.parse = 0;
        config.vlm.max_tokens.yes_no = 0;
        let problems = config.problems();
        assert_eq!(
            problems,
            vec![
                ("llm", "llm.max_tokens.parse must be at least 1".to_string()),
                (
                    "vlm",
                    "vlm.max_tokens.yes_no must be at least 1".to_string()
                ),
            ]
        );
        config.llm.max_tokens.parse = 1;
        config.vlm.max_tokens.yes_no = 1;
        assert!(config.problems().is_empty());
    }
}
