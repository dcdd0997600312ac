//! `labeler/clip`: zero-shot labels. Each object's label is the class whose prompt's CLIP text
//! embedding is most similar (cosine) to the object's embedding; its score is that
//! similarity, with the top-k kept.

use super::{check_batch, ClassTexts};
use crate::classes::ClassPrompts;
use crate::clip::ClipTextEncoder;
use crate::session::SessionParams;
use crate::Manifest;
use core3d_api::{
    require_at_least_one, Input, NodeInstance, ObjectMap, Operator, OperatorDescriptor,
    OperatorError, Outputs, ParamDocs, ParamProblem, Params,
};
use core3d_api::{InPort, OutPort, Output};
use core3d_operators::map_writer::label_record::{write_label_record, LabelRecord};
use serde::{Deserialize, Serialize};
use std::path::PathBuf;

pub const KIND: &str = "labeler/clip";

/// Params of `labeler/clip`.
#[derive(Clone, Debug, Serialize, Deserialize, ParamDocs)]
#[serde(default)]
pub struct ClipLabelerParams {
    #[serde(flatten)]
    pub session: SessionParams,
    #[serde(flatten)]
    pub prompts: ClassPrompts,
    /// labels kept per object, best first
    pub top_k: usize,
    /// prompts per onnxruntime run
    pub batch_size: usize,
}

impl Default for ClipLabelerParams {
    fn default() -> Self {
        Self {
            session: SessionParams::default(),
            prompts: ClassPrompts::default(),
            top_k: 5,
            batch_size: super::DEFAULT_BATCH,
        }
    }
}

impl Params for ClipLabelerParams {
    fn check(&self) -> Vec<ParamProblem> {
        let mut problems = Vec::new();
        check_batch(&mut problems, self.batch_size);
        require_at_least_one(&mut problems, "top_k", self.top_k as u64);
        self.prompts.check(&mut problems);
        problems
    }
}

pub fn descriptor() -> OperatorDescriptor {
    OperatorDescriptor::new::<ClipLabelerParams, _>(
        KIND,
        "Zero-shot labels: each object's label is the class whose CLIP text embedding is closest (cosine) to its embedding, with score and top-k; needs a model folder with a clip_text network",
        |params, context| {
            let map = context.output(MAP_OUT)?;
            let labeler = ClipLabeler::open(&params)?;
            Ok(NodeInstance::Operator(Box::new(ClipLabelerNode {
                record: Some((context.out_dir.clone(), labeler.record(&params.prompts))),
                labeler,
                map,
            })))
        },
    )
    .input(MAP_IN.spec("an object map with embeddings"))
    .output(MAP_OUT.spec("the same map with labels, scores and top-k labels"))
}

const MAP_IN: InPort<ObjectMap> = InPort::new("map");
const MAP_OUT: OutPort<ObjectMap> = OutPort::new("map");

pub struct ClipLabeler {
    classes: ClassTexts,
    top_k: usize,
    model: String,
}

impl ClipLabeler {
    pub fn open(params: &ClipLabelerParams) -> Result<Self, crate::ModelError> {
        let manifest =
            Manifest::load(&super::resolve_text_folder("model", &params.session.model)?)?;
        let mut text =
            ClipTextEncoder::open(&manifest, &params.session.config(), params.batch_size)?;
        let classes = ClassTexts::embed(&mut text, &params.prompts)?;
        Ok(Self {
            classes,
            top_k: params.top_k,
            model: manifest.name,
        })
    }

    /// What the labels come from, for `labels.json`.
    pub fn record(&self, prompts: &ClassPrompts) -> LabelRecord {
        LabelRecord {
            classes_file: Some(prompts.classes.clone()).filter(|file| !file.is_empty()),
            classes: self.classes.names.clone(),
            templates: prompts.in_use().into_iter().map(str::to_string).collect(),
            model: self.model.clone(),
        }
    }

    /// Labels every object with an embedding; returns how many had none.
    pub fn label(&self, map: &mut ObjectMap) -> Result<usize, OperatorError> {
        let dim = self.classes.embeddings.first().map_or(0, Vec::len);
        let mut unembedded = 0;
        for object in &mut map.objects {
            let Some(embedding) = &object.embedding else {
                unembedded += 1;
                continue;
            };
            if embedding.len() != dim {
                return Err(OperatorError::invalid(format!(
                    "object {} has a {}-dimensional embedding but the text model `{}` gives {dim}: embed and label with the same model",
                    object.id,
                    embedding.len(),
                    self.model
                )));
            }
            let ranked = self.classes.ranked(&embedding.0);
            object.top_labels = ranked
                .iter()
                .take(self.top_k)
                .map(|&(index, score)| (self.classes.names[index].clone(), score))
                .collect();
            if let Some((label, score)) = object.top_labels.first() {
                object.label = Some(label.clone());
                object.score = Some(*score);
            }
        }
        Ok(unembedded)
    }
}

/// The node: the labeler, the handle of its output, and the record it writes to the run's
/// out folder with its first map (then `None`).
struct ClipLabelerNode {
    labeler: ClipLabeler,
    map: Output<ObjectMap>,
    record: Option<(PathBuf, LabelRecord)>,
}

impl Operator for ClipLabelerNode {
    fn process(&mut self, input: &Input, outputs: &mut Outputs<'_>) -> Result<(), OperatorError> {
        let mut map = (*MAP_IN.get(input)?).clone();
        let unembedded = self.labeler.label(&mut map)?;
        if let Some((dir, record)) = self.record.take() {
            write_label_record(&dir, &record)?;
        }
        if unembedded > 0 {
            tracing::warn!("{unembedded} objects have no embedding and stay unlabelled: put a crop embedder before the merger");
        }
        self.map.send(outputs, input.seq, map)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use core3d_api::{F32Array, MapObject};

    fn object(id: u32, embedding: Option<Vec<f32>>) -> MapObject {
        MapObject {
            id,
            embedding: embedding.map(F32Array),
            ..Default::default()
        }
    }

    /// Cosine written out independently of the crate's helper.
    fn reference_cosine(a: &[f32], b: &[f32]) -> f32 {
        let mut dot = 0.0f64;
        let mut na = 0.0f64;
        let mut nb = 0.0f64;
        for (x, y) in a.iter().zip(b) {
            dot += f64::from(*x) * f64::from(*y);
            na += f64::from(*x) * f64::from(*x);
            nb += f64::from(*y) * f64::from(*y);
        }
        (dot / (na.sqrt() * nb.sqrt())) as f32
    }

    #[test]
    fn label_and_score_are_the_argmax_cosine() {
        let texts = vec![
            vec![1.0, 0.0, 0.0],
            vec![0.0, 2.0, 0.0],
            vec![1.0, 1.0, 1.0],
            vec![0.0, 0.0, -1.0],
        ];
        let names: Vec<String> = ["chair", "table", "lamp", "sofa"]
            .iter()
            .map(|s| s.to_string())
            .collect();
        let labeler = ClipLabeler {
            classes: ClassTexts {
                names: names.clone(),
                embeddings: texts.clone(),
            },
            top_k: 3,
            model: "hand".into(),
        };
        let embeddings = [
            vec![0.2, 0.9, 0.1],
            vec![0.5, 0.5, 0.6],
            vec![0.1, -0.2, -0.9],
        ];
        let mut map = ObjectMap {
            voxel_size: 0.05,
            cameras: Vec::new(),
            objects: embeddings
                .iter()
                .enumerate()
                .map(|(i, e)| object(i as u32, Some(e.clone())))
                .chain([object(9, None)])
                .collect(),
        };
        assert_eq!(labeler.label(&mut map).unwrap(), 1, "one unembedded");
        // By hand for the first: cos with table = 0.9/sqrt(0.86) = 0.9705, lamp = 1.2/sqrt(2.58)
        // = 0.7471, chair = 0.2157: table.
        assert_eq!(map.objects[0].label.as_deref(), Some("table"));
        assert!((map.objects[0].score.unwrap() - 0.970_494).abs() < 1e-5);
        assert_eq!(map.objects[1].label.as_deref(), Some("lamp"));
        assert_eq!(map.objects[2].label.as_deref(), Some("sofa"));
        for (object, embedding) in map.objects.iter().zip(&embeddings) {
            let mut expected: Vec<(String, f32)> = names
                .iter()
                .zip(&texts)
                .map(|(n, t)| (n.clone(), reference_cosine(embedding, t)))
                .collect();
            expected.sort_by(|a, b| b.1.total_cmp(&a.1));
            assert_eq!(object.label.as_ref(), Some(&expected[0].0));
            assert!((object.score.unwrap() - expected[0].1).abs() < 1e-6);
            assert_eq!(object.top_labels.len(), 3);
            for (got, want) in object.top_labels.iter().zip(&expected) {
                assert_eq!(got.0, want.0);
                assert!((got.1 - want.1).abs() < 1e-6);
            }
        }
        assert_eq!(map.objects[3].label, None);
        assert!(map.objects[3].top_labels.is_empty());
    }

    #[test]
    fn wrong_dimension_is_an_error_naming_the_model() {
        let labeler = ClipLabeler {
            classes: ClassTexts {
                names: vec!["chair".into()],
                embeddings: vec![vec![1.0, 0.0]],
            },
            top_k: 1,
            model: "clip-tiny".into(),
        };
        let mut map = ObjectMap {
            voxel_size: 0.05,
            cameras: Vec::new(),
            objects: vec![object(4, Some(vec![1.0, 0.0, 0.0]))],
        };
        let error = labeler.label(&mut map).unwrap_err().to_string();
        assert!(
            error.contains("object 4") && error.contains("clip-tiny"),
            "{error}"
        );
    }
}
