//! The retrieval operators: a query source reading a text file, the resolver, and a writer
//! for the answers.

use super::map_view::TextEmbedder;
use super::resolver::{Resolver, ResolverConfig};
use core3d_api::{
    BuildContext, Input, NodeInstance, ObjectMap, Operator, OperatorDescriptor, OperatorError,
    Outputs, ParamDocs, ParamProblem, Params, Query, QueryAnswer, Source, SourceStatus,
};
use core3d_api::{InPort, OutPort, Output};
use serde::{Deserialize, Serialize};
use std::io::Write;
use std::path::PathBuf;
use std::sync::Arc;

const QUERIES_OUT: OutPort<Query> = OutPort::new("queries");
const MAP: InPort<ObjectMap> = InPort::new("map");
const QUERIES: InPort<Query> = InPort::new("queries");
const ANSWERS_OUT: OutPort<QueryAnswer> = OutPort::new("answers");
const ANSWERS_IN: InPort<QueryAnswer> = InPort::new("answers");

core3d_api::inputs! {
    /// What the resolver receives: the map (once), or a query.
    enum Received {
        Map(ObjectMap) = MAP,
        Query(Query) = QUERIES,
    }
}

/// The query operator kinds; `opener` gives `query_resolver/core3d` its CLIP text embedder (see
/// [`resolver_descriptor`]).
pub fn descriptors(opener: Option<TextEmbedderOpener>) -> Vec<OperatorDescriptor> {
    vec![
        OperatorDescriptor::new::<QueryFileParams, _>(
            "query_source/file",
            "Queries from a text file, one per line (blank lines and lines starting with # are skipped)",
            |params, context| {
                let output = context.output(QUERIES_OUT)?;
                let path = PathBuf::from(&params.path);
                let text = std::fs::read_to_string(&path).map_err(|e| OperatorError::file(&path, e))?;
                let queries: Vec<String> = text
                    .lines()
                    .map(str::trim)
                    .filter(|l| !l.is_empty() && !l.starts_with('#'))
                    .map(str::to_string)
                    .collect();
                Ok(NodeInstance::Source(Box::new(QueryFile {
                    queries,
                    next: 0,
                    output,
                })))
            },
        )
        .output(QUERIES_OUT.spec("one query per line of the file")),
        resolver_descriptor(opener),
        OperatorDescriptor::new::<AnswerWriterParams, _>(
            "answer_writer/jsonl",
            "Writes answers as JSON lines to OUT/answers.jsonl",
            |params, context: &BuildContext| {
                Ok(NodeInstance::Operator(Box::new(AnswerWriter {
                    path: context.out_dir.join(&params.file),
                    lines: Vec::new(),
                })))
            },
        )
        .input(ANSWERS_IN.spec("answers to write"))
        .formerly("answer_writer"),
    ]
}

/// Opens the CLIP text network of a model folder for `query_resolver/core3d`'s `model` param. The
/// model layer (`core3d-models`) supplies it, so this crate needs no onnxruntime.
pub type TextEmbedderOpener =
    Arc<dyn Fn(&str) -> Result<Box<dyn TextEmbedder>, OperatorError> + Send + Sync>;

/// `query_resolver/core3d`; with `opener`, a non-empty `model` param gives the resolver a CLIP text
/// embedder, without one it is a build error.
pub fn resolver_descriptor(opener: Option<TextEmbedderOpener>) -> OperatorDescriptor {
    OperatorDescriptor::new::<ResolverConfig, _>(
        "query_resolver/core3d",
        "Answers natural-language queries over the object map (parse, candidates, VLM checks, orientation, choice); queries that arrive before the map wait for it",
        move |params, context| {
            let mut resolver = QueryResolver::new(params.clone(), context.output(ANSWERS_OUT)?);
            if !params.model.is_empty() {
                let Some(open) = &opener else {
                    return Err(OperatorError::invalid(
                        "param `model` needs the model layer (core3d-models), which this build lacks",
                    ));
                };
                resolver.resolver = resolver.resolver.with_embedder(open(&params.model)?);
            }
            Ok(NodeInstance::Operator(Box::new(resolver)))
        },
    )
    .input(MAP.spec("the object map"))
    .input(QUERIES.spec("queries to answer"))
    .output(ANSWERS_OUT.spec("one answer per query"))
    .formerly("query_resolver")
}

#[derive(Clone, Debug, Default, Serialize, Deserialize, ParamDocs)]
#[serde(default, deny_unknown_fields)]
pub struct QueryFileParams {
    /// text file of queries (required)
    pub path: String,
}

impl Params for QueryFileParams {
    fn check(&self) -> Vec<ParamProblem> {
        if self.path.trim().is_empty() {
            vec![ParamProblem::new("path", "missing param `path`")]
        } else {
            Vec::new()
        }
    }
}

struct QueryFile {
    queries: Vec<String>,
    next: usize,
    output: Output<Query>,
}

impl Source for QueryFile {
    fn next(&mut self, outputs: &mut Outputs<'_>) -> Result<SourceStatus, OperatorError> {
        let Some(text) = self.queries.get(self.next) else {
            return Ok(SourceStatus::Exhausted);
        };
        let query = Query {
            id: self.next as u64,
            text: text.clone(),
        };
        self.output.send(outputs, self.next as u64, query)?;
        self.next += 1;
        Ok(SourceStatus::Continue)
    }

    fn expected_len(&self) -> Option<u64> {
        Some(self.queries.len() as u64)
    }
}

struct QueryResolver {
    resolver: Resolver,
    map: Option<Arc<ObjectMap>>,
    waiting: Vec<(u64, Arc<Query>)>,
    answers: Output<QueryAnswer>,
}

impl QueryResolver {
    fn new(config: ResolverConfig, answers: Output<QueryAnswer>) -> Self {
        Self {
            resolver: Resolver::new(config),
            map: None,
            waiting: Vec::new(),
            answers,
        }
    }

    fn answer(&self, map: Option<&ObjectMap>, query: &Query) -> QueryAnswer {
        let mut answer = QueryAnswer {
            id: query.id,
            text: query.text.clone(),
            object_id: None,
            label: None,
            centroid: None,
            bbox_min: None,
            bbox_max: None,
            trace_json: String::new(),
            error: None,
        };
        let Some(map) = map else {
            answer.error = Some("no map arrived".into());
            return answer;
        };
        match self.resolver.resolve(map, &query.text) {
            Ok(resolved) => {
                answer.trace_json = serde_json::to_string(&resolved.trace).unwrap_or_default();
                if let Some(object) = resolved.object {
                    answer.object_id = Some(object.id);
                    answer.label = object.label;
                    answer.centroid = Some(object.centroid);
                    answer.bbox_min = Some(object.bbox_min);
                    answer.bbox_max = Some(object.bbox_max);
                } else {
                    answer.error = Some("no object satisfies the query".into());
                }
            }
            Err(error) => answer.error = Some(error.to_string()),
        }
        answer
    }
}

impl Operator for QueryResolver {
    fn process(&mut self, input: &Input, outputs: &mut Outputs<'_>) -> Result<(), OperatorError> {
        match Received::read(input)? {
            Received::Map(map) => {
                self.map = Some(map.clone());
                for (seq, query) in std::mem::take(&mut self.waiting) {
                    let answer = self.answer(Some(&map), &query);
                    self.answers.send(outputs, seq, answer)?;
                }
                Ok(())
            }
            Received::Query(query) => match self.map.clone() {
                Some(map) => {
                    let answer = self.answer(Some(&map), &query);
                    self.answers.send(outputs, input.seq, answer)
                }
                None => {
                    self.waiting.push((input.seq, query));
                    Ok(())
                }
            },
        }
    }

    fn finish(&mut self, outputs: &mut Outputs<'_>) -> Result<(), OperatorError> {
        for (seq, query) in std::mem::take(&mut self.waiting) {
            let answer = self.answer(None, &query);
            self.answers.send(outputs, seq, answer)?;
        }
        Ok(())
    }
}

#[derive(Clone, Debug, Serialize, Deserialize, ParamDocs)]
#[serde(default, deny_unknown_fields)]
pub struct AnswerWriterParams {
    /// file name under the run's --out folder
    pub file: String,
}

impl Default for AnswerWriterParams {
    fn default() -> Self {
        Self {
            file: "answers.jsonl".into(),
        }
    }
}

impl Params for AnswerWriterParams {}

struct AnswerWriter {
    path: PathBuf,
    lines: Vec<String>,
}

#[derive(Serialize)]
struct AnswerLine<'a> {
    id: u64,
    text: &'a str,
    object_id: Option<u32>,
    label: Option<&'a str>,
    centroid: Option<[f32; 3]>,
    bbox_min: Option<[f32; 3]>,
    bbox_max: Option<[f32; 3]>,
    error: Option<&'a str>,
    trace: serde_json::Value,
}

impl Operator for AnswerWriter {
    fn process(&mut self, input: &Input, _outputs: &mut Outputs<'_>) -> Result<(), OperatorError> {
        let answer = ANSWERS_IN.get(input)?;
        let line = AnswerLine {
            id: answer.id,
            text: &answer.text,
            object_id: answer.object_id,
            label: answer.label.as_deref(),
            centroid: answer.centroid,
            bbox_min: answer.bbox_min,
            bbox_max: answer.bbox_max,
            error: answer.error.as_deref(),
            trace: serde_json::from_str(&answer.trace_json).unwrap_or(serde_json::Value::Null),
        };
        self.lines
            .push(serde_json::to_string(&line).map_err(|e| OperatorError::write(&self.path, e))?);
        Ok(())
    }

    fn finish(&mut self, _outputs: &mut Outputs<'_>) -> Result<(), OperatorError> {
        if let Some(dir) = self.path.parent() {
            std::fs::create_dir_all(dir).map_err(|e| OperatorError::write(dir, e))?;
        }
        let mut file =
            std::fs::File::create(&self.path).map_err(|e| OperatorError::write(&self.path, e))?;
        for line in &self.lines {
            writeln!(file, "{line}").map_err(|e| OperatorError::write(&self.path, e))?;
        }
        Ok(())
    }
}
