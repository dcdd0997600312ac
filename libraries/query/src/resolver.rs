//! The retrieval pipeline: parse, mine candidates, verify in views, ground orientation,
//! choose. Every stage records what it did in a [`Trace`].

use super::chat::{ChatClient, ChatConfig};
use super::map_view::{
    deduplicate, mine, mining_text, normalise_label, Candidate, MiningMode, Scene, SceneObject,
    TextEmbedder,
};
use super::model::{Noun, ParsedQuery, Relation, Side};
use super::orientation::{direction_of_yaw, geometric_front, yaw_degrees};
use super::relations::{rank, Anchors, Scored};
use super::views::Verdict;
use super::{llm, parse, views};
use core3d_api::{MapObject, ObjectMap};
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
    /// ask the VLM whether each candidate of the target and of every related object is the
    /// named object (red box in its best view); unclear or unviewed ones stay only if none of
    /// the name passes
    pub verify: bool,
    /// text model of the LLM steps that `parse_llm` / `select_llm` leave unset: {base_url, model,
    /// api_key_env, timeout_s, max_tokens, seed}
    pub llm: ChatConfig,
    /// text model for parsing (the paper's first LLM, gpt-5-mini), as `llm`; null (default):
    /// `llm`
    pub parse_llm: Option<ChatConfig>,
    /// text model for the final choice (the paper's second LLM, o4-mini), as `llm`; null
    /// (default): `llm`
    pub select_llm: Option<ChatConfig>,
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
            parse_llm: None,
            select_llm: None,
            vlm: ChatConfig::default(),
            model: String::new(),
            box_walls: true,
        }
    }
}

impl ResolverConfig {
    /// The parsing model's param name and settings: `parse_llm` when given, else `llm`.
    pub fn parse_chat(&self) -> (&'static str, &ChatConfig) {
        self.parse_llm
            .as_ref()
            .map_or(("llm", &self.llm), |chat| ("parse_llm", chat))
    }

    /// The selection model's param name and settings: `select_llm` when given, else `llm`.
    pub fn select_chat(&self) -> (&'static str, &ChatConfig) {
        self.select_llm
            .as_ref()
            .map_or(("llm", &self.llm), |chat| ("select_llm", chat))
    }

    /// Every chat model configured, with its param name (each once).
    fn chats(&self) -> Vec<(&'static str, &ChatConfig)> {
        let mut chats = vec![("llm", &self.llm), ("vlm", &self.vlm)];
        chats.extend(self.parse_llm.as_ref().map(|chat| ("parse_llm", chat)));
        chats.extend(self.select_llm.as_ref().map(|chat| ("select_llm", chat)));
        chats
    }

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
        let stages = [
            ("parser", self.parser == ParserKind::Llm, self.parse_chat()),
            (
                "selector",
                self.selector == SelectorKind::Llm,
                self.select_chat(),
            ),
        ];
        for (stage, needed, (param, chat)) in stages {
            if needed && chat.base_url.is_empty() {
                problems.push((param, format!("{stage} `llm` needs {param}.base_url")));
            }
        }
        let needs_vlm = self.verify || self.orientation == OrientationKind::Vlm;
        if needs_vlm && self.vlm.base_url.is_empty() {
            problems.push((
                "vlm",
                "verify or orientation `vlm` needs vlm.base_url".to_string(),
            ));
        }
        // A budget of 0 tokens asks for no reply at all (or, on some servers, for no limit).
        for (param, chat) in self.chats() {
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
    /// The text embedded for CLIP similarity: the name with its attributes.
    pub text: String,
    pub mode: MiningMode,
    pub candidates: Vec<Candidate>,
}

/// One VLM presence check, of a candidate of the target or of a related object.
#[derive(Clone, Debug, Serialize)]
pub struct Check {
    pub id: u32,
    /// The name the candidate was mined for.
    pub name: String,
    pub frame: Option<u64>,
    pub verdict: Verdict,
    /// The reply, or why there is none.
    pub answer: String,
    /// By [`views::settle`]'s rule.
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
    /// The front of the anchor candidate the chosen target was placed against.
    pub orientation: Option<OrientationTrace>,
    /// The front of every anchor candidate the choice weighed, in candidate order.
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub orientations: Vec<OrientationTrace>,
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
    parse_llm: Option<ChatClient>,
    select_llm: Option<ChatClient>,
    vlm: Option<ChatClient>,
    embedder: Option<Box<dyn TextEmbedder>>,
    /// The wall direction of the last map seen, by its fingerprint: estimating it scans the
    /// map's points at 90 angles, once per map rather than once per query.
    wall_yaw: std::sync::Mutex<Option<(u64, f32)>>,
}

impl Resolver {
    pub fn new(config: ResolverConfig) -> Self {
        let client =
            |chat: &ChatConfig| (!chat.base_url.is_empty()).then(|| ChatClient::new(chat.clone()));
        let parse_llm = client(config.parse_chat().1);
        let select_llm = client(config.select_chat().1);
        let vlm = client(&config.vlm);
        Self {
            config,
            parse_llm,
            select_llm,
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
            if let Some(client) = &self.parse_llm {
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
            orientations: Vec::new(),
            choice: None,
        };
        let parsed = parsed?;

        let mut targets = self.mine_noun(&scene, &parsed.target, &mut trace);
        let mut anchor_candidates: Vec<Vec<Candidate>> = parsed
            .anchors
            .iter()
            .map(|noun| self.mine_noun(&scene, noun, &mut trace))
            .collect();

        let mut warnings = Vec::new();
        if self.config.verify {
            if let Some(vlm) = &self.vlm {
                let mut named: Vec<(&Noun, &mut Vec<Candidate>)> =
                    std::iter::once((&parsed.target, &mut targets))
                        .chain(parsed.anchors.iter().zip(anchor_candidates.iter_mut()))
                        .collect();
                let (checks, unverified) = verify_named(vlm, map, &mut named);
                trace.checks = checks;
                warnings.extend(unverified);
                // The trace shows what the checks dropped, beside the duplicates.
                let verified = std::iter::once(&targets).chain(&anchor_candidates);
                for (mined, candidates) in trace.candidates.iter_mut().zip(verified) {
                    mined.candidates = candidates.clone();
                }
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

        // Every candidate of the anchor is one the choice may place the target against, so
        // each gets its own front: when the relation is view-dependent, or when the parse names
        // an orientation (the paper's Omega, e.g. the LLM's line 4 "cabinet: front" with line 3
        // `closest`), for the candidates of the object it names.
        let grounded = parsed.relation.is_view_dependent() || !parsed.orientation.is_empty();
        let faced: Vec<(&SceneObject, [f32; 2])> = if grounded {
            let anchors = oriented_group(&parsed, &groups);
            anchors
                .iter()
                .map(|anchor| {
                    let (front, source) = self.front_of(map, &scene, anchor, &parsed);
                    trace.orientations.push(OrientationTrace {
                        anchor: anchor.id,
                        yaw_deg: yaw_degrees(front),
                        source,
                    });
                    (*anchor, front)
                })
                .collect()
        } else {
            Vec::new()
        };
        let ranking = rank_facing(parsed.relation, &target_objects, &groups, &faced);
        let mut chosen = ranking.first().map(|s| s.id);
        let mut source = "geometric";
        if self.config.selector == SelectorKind::Llm && target_objects.len() > 1 {
            if let Some(client) = &self.select_llm {
                let anchors = Anchors {
                    front: faced.first().map(|(_, front)| *front),
                    groups: groups.clone(),
                };
                match llm::select_with_llm(
                    client,
                    query,
                    &parsed,
                    &target_objects,
                    &anchors,
                    &trace.orientations,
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
        trace.orientation = chosen_orientation(&trace.orientations, &ranking, chosen);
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

    /// The de-duplicated candidates of `noun`, recorded in the trace.
    fn mine_noun(&self, scene: &Scene, noun: &Noun, trace: &mut Trace) -> Vec<Candidate> {
        let (mode, mut candidates) = mine(scene, noun, self.config.top_k, self.embedder.as_deref());
        deduplicate(scene, &mut candidates, self.config.dedup_overlap);
        trace.candidates.push(NameCandidates {
            name: noun.name.clone(),
            text: mining_text(noun),
            mode,
            candidates: candidates.clone(),
        });
        candidates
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
    /// The geometric front [`Self::resolve`] gives the object `anchor_id` of `map` when it is
    /// a candidate anchor of a view-dependent query (the scene and room yaw built as there,
    /// no VLM, no "facing the back of" turn); `None` when the map holds no such object.
    pub fn front_of_anchor(&self, map: &ObjectMap, anchor_id: u32) -> Option<[f32; 2]> {
        let scene = Scene::from_map(map);
        let anchor = scene.get(anchor_id)?;
        Some(geometric_front(anchor, &scene, self.wall_yaw_of(map)))
    }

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

/// Verifies the candidates of every name (the target's and each related object's), with every
/// live candidate of the query as a possible occluder, and marks the ones that fail dropped.
/// Returns the checks and a warning for each name that kept unverified candidates.
fn verify_named(
    vlm: &ChatClient,
    map: &ObjectMap,
    named: &mut [(&Noun, &mut Vec<Candidate>)],
) -> (Vec<Check>, Vec<String>) {
    let live: Vec<u32> = named
        .iter()
        .flat_map(|(_, candidates)| candidates.iter())
        .filter(|c| c.dropped.is_none())
        .map(|c| c.id)
        .collect();
    let occluders: Vec<&MapObject> = map
        .objects
        .iter()
        .filter(|o| live.contains(&o.id))
        .collect();
    let mut all = Vec::new();
    let mut warnings = Vec::new();
    for (noun, candidates) in named.iter_mut() {
        let checks = views::verify(
            vlm,
            map,
            &noun.name,
            &noun.description(),
            candidates,
            &occluders,
        );
        drop_failed(candidates, &checks);
        warnings.extend(unverified_warning(&noun.name, &checks));
        all.extend(checks);
    }
    (all, warnings)
}

/// Marks the candidates whose checks were not kept dropped, with the reason.
fn drop_failed(candidates: &mut [Candidate], checks: &[Check]) {
    for check in checks.iter().filter(|c| !c.kept) {
        if let Some(candidate) = candidates.iter_mut().find(|c| c.id == check.id) {
            candidate.dropped = Some(match check.verdict {
                Verdict::No => format!("VLM answered `{}`", check.answer),
                _ => format!(
                    "unverified ({}) while another `{}` passed the VLM check",
                    check.answer, check.name
                ),
            });
        }
    }
}

fn unverified_warning(name: &str, checks: &[Check]) -> Option<String> {
    let unverified = checks
        .iter()
        .filter(|c| c.kept && !c.verdict.is_decided())
        .count();
    (unverified > 0).then(|| {
        format!("no candidate of `{name}` passed the VLM check; {unverified} unverified kept")
    })
}

/// [`rank`] with each candidate of the first anchor seen from its own front (`faced`): a
/// target's score is its best over those anchors, and names the anchor it came from. Without
/// fronts, plain [`rank`].
pub fn rank_facing(
    relation: Relation,
    targets: &[&SceneObject],
    groups: &[Vec<&SceneObject>],
    faced: &[(&SceneObject, [f32; 2])],
) -> Vec<Scored> {
    if faced.is_empty() {
        let anchors = Anchors {
            groups: groups.to_vec(),
            front: None,
        };
        return rank(relation, targets, &anchors);
    }
    let mut best: Vec<Scored> = Vec::new();
    for (anchor, front) in faced {
        let mut single = groups.to_vec();
        if let Some(first) = single.first_mut() {
            *first = vec![*anchor];
        }
        let anchors = Anchors {
            groups: single,
            front: Some(*front),
        };
        for scored in rank(relation, targets, &anchors) {
            match best.iter_mut().find(|b| b.id == scored.id) {
                Some(kept) if scored.score < kept.score => *kept = scored,
                Some(_) => {}
                None => best.push(scored),
            }
        }
    }
    best.sort_by(|a, b| a.score.total_cmp(&b.score).then(a.id.cmp(&b.id)));
    best
}

/// The front of the anchor the chosen target was scored against (else the first grounded).
/// The candidates whose fronts the choice needs: those of the anchor the first orientation
/// names, else of the first anchor.
fn oriented_group<'a, 'b>(
    parsed: &ParsedQuery,
    groups: &'b [Vec<&'a SceneObject>],
) -> &'b [&'a SceneObject] {
    let named = parsed.orientation.first().and_then(|orientation| {
        let wanted = normalise_label(&orientation.object);
        parsed
            .anchors
            .iter()
            .position(|anchor| normalise_label(&anchor.name) == wanted)
    });
    named
        .and_then(|index| groups.get(index))
        .or(groups.first())
        .map(Vec::as_slice)
        .unwrap_or(&[])
}

fn chosen_orientation(
    orientations: &[OrientationTrace],
    ranking: &[Scored],
    chosen: Option<u32>,
) -> Option<OrientationTrace> {
    let anchor = chosen
        .and_then(|id| ranking.iter().find(|s| s.id == id))
        .and_then(|s| s.anchor);
    anchor
        .and_then(|a| orientations.iter().find(|o| o.anchor == a))
        .or(orientations.first())
        .cloned()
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

#[cfg(test)]
mod retrieval_tests {
    use super::*;
    use crate::map_view::box_object;

    fn params(json: serde_json::Value) -> ResolverConfig {
        let serde_json::Value::Object(map) = json else {
            panic!("not a mapping: {json}")
        };
        core3d_api::params::parse_params(&map).unwrap()
    }

    #[test]
    fn one_llm_serves_both_stages_unless_each_is_given() {
        let chat = serde_json::json!({"base_url": "http://127.0.0.1:9/v1", "model": "one"});
        // The settings written before the two fields existed still read, both stages on `llm`.
        let single = params(serde_json::json!({
            "parser": "llm", "selector": "llm", "llm": chat.clone()
        }));
        assert_eq!(single.parse_chat(), ("llm", &single.llm));
        assert_eq!(single.select_chat(), ("llm", &single.llm));
        let two = params(serde_json::json!({
            "parser": "llm", "selector": "llm", "llm": chat,
            "select_llm": {"base_url": "http://127.0.0.1:10/v1", "model": "o4-mini"}
        }));
        assert_eq!(two.parse_chat().1.model, "one");
        assert_eq!(two.select_chat().0, "select_llm");
        assert_eq!(two.select_chat().1.model, "o4-mini");
    }

    #[test]
    fn a_stage_model_without_an_endpoint_is_a_problem() {
        let mut config = ResolverConfig {
            parser: ParserKind::Llm,
            parse_llm: Some(ChatConfig::default()),
            ..ResolverConfig::default()
        };
        config.llm.base_url = "http://127.0.0.1:9/v1".into();
        assert_eq!(
            config.problems(),
            vec![(
                "parse_llm",
                "parser `llm` needs parse_llm.base_url".to_string()
            )]
        );
        config.parse_llm = None;
        config.selector = SelectorKind::Llm;
        let mut select = config.llm.clone();
        select.max_tokens.index = 0;
        config.select_llm = Some(select);
        assert_eq!(
            config.problems(),
            vec![(
                "select_llm",
                "select_llm.max_tokens.index must be at least 1".to_string()
            )]
        );
    }

    #[test]
    fn the_fronts_grounded_are_of_the_anchor_the_orientation_names() {
        use crate::model::{Noun, Orientation};
        let bed = box_object(0, "bed", [0.0, 0.0, 0.5], [0.4, 0.4, 0.4]);
        let cabinets = [
            box_object(1, "cabinet", [2.0, 0.0, 0.5], [0.4, 0.4, 1.0]),
            box_object(2, "cabinet", [4.0, 0.0, 0.5], [0.4, 0.4, 1.0]),
        ];
        let groups = vec![vec![&bed], cabinets.iter().collect::<Vec<_>>()];
        let mut parsed = ParsedQuery {
            target: Noun::new("chair"),
            anchors: vec![Noun::new("bed"), Noun::new("cabinets")],
            relation: Relation::Closest,
            orientation: vec![Orientation {
                object: "Cabinet".into(),
                side: Side::Front,
            }],
        };
        let ids = |parsed: &ParsedQuery| -> Vec<u32> {
            oriented_group(parsed, &groups)
                .iter()
                .map(|o| o.id)
                .collect()
        };
        // The orientation names the second anchor (plural and case aside).
        assert_eq!(ids(&parsed), vec![1, 2]);
        // An orientation of no anchor, or none: the first anchor's candidates.
        parsed.orientation[0].object = "lamp".into();
        assert_eq!(ids(&parsed), vec![0]);
        parsed.orientation.clear();
        assert_eq!(ids(&parsed), vec![0]);
        assert!(oriented_group(&parsed, &[]).is_empty());
    }

    #[test]
    fn each_anchor_candidate_is_seen_from_its_own_front() {
        // Bed 0 faces +y, bed 1 faces -y. Behind bed 0 (-y) stands chair 2, 3 m out; behind
        // bed 1 (+y) chair 3, 1.2 m out. Chair 3 is in front of bed 0's facing, so with one
        // front for both beds it could not win.
        let beds = [
            box_object(0, "bed", [0.0, 0.0, 0.5], [0.4, 0.4, 0.4]),
            box_object(1, "bed", [10.0, 10.0, 0.5], [0.4, 0.4, 0.4]),
        ];
        let chairs = [
            box_object(2, "chair", [0.0, -3.0, 0.5], [0.4, 0.4, 1.0]),
            box_object(3, "chair", [10.0, 11.2, 0.5], [0.4, 0.4, 1.0]),
        ];
        let targets: Vec<&SceneObject> = chairs.iter().collect();
        let groups = vec![beds.iter().collect::<Vec<_>>()];
        let faced = [(&beds[0], [0.0, 1.0]), (&beds[1], [0.0, -1.0])];
        let ranking = rank_facing(Relation::Back, &targets, &groups, &faced);
        let order: Vec<(u32, Option<u32>)> = ranking.iter().map(|s| (s.id, s.anchor)).collect();
        assert_eq!(order, vec![(3, Some(1)), (2, Some(0))]);
        // Chair 3's score is the one bed 1 alone gives it.
        let alone = Anchors {
            groups: vec![vec![&beds[1]]],
            front: Some([0.0, -1.0]),
        };
        let single = rank(Relation::Back, &targets, &alone);
        assert_eq!(single[0].id, 3);
        assert_eq!(ranking[0].score, single[0].score);
        // Bed 0's front for both: chair 2 wins.
        let shared = [(&beds[0], [0.0, 1.0]), (&beds[1], [0.0, 1.0])];
        assert_eq!(
            rank_facing(Relation::Back, &targets, &groups, &shared)[0].id,
            2
        );
    }

    #[test]
    fn the_orientation_shown_is_the_chosen_targets_anchor() {
        let trace = |anchor| OrientationTrace {
            anchor,
            yaw_deg: anchor as f32,
            source: "test".into(),
        };
        let orientations = [trace(0), trace(1)];
        let ranking = [
            Scored {
                id: 3,
                score: 1.0,
                anchor: Some(1),
            },
            Scored {
                id: 2,
                score: 2.0,
                anchor: Some(0),
            },
        ];
        let of = |chosen| chosen_orientation(&orientations, &ranking, chosen).map(|o| o.anchor);
        assert_eq!(of(Some(3)), Some(1));
        assert_eq!(of(Some(2)), Some(0));
        // Not in the ranking: the first grounded front.
        assert_eq!(of(Some(9)), Some(0));
        assert_eq!(
            chosen_orientation(&[], &ranking, Some(3)).map(|o| o.anchor),
            None
        );
    }
}
