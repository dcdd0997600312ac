//! The model operators: crop embedders, the frame pairer that feeds them, the CLIP labeler.

pub mod embedder;
pub mod frame_segments;
pub mod labeler;

use crate::classes::{load_classes, prompt, ClassPrompts};
use crate::clip::{cosine, ClipTextEncoder};
use crate::error::ModelError;
use crate::folder::resolve_model_folder;
use crate::manifest::{Manifest, Task};
use core3d_api::{require_at_least_one, OperatorDescriptor, ParamProblem};

pub fn descriptors() -> Vec<OperatorDescriptor> {
    let mut all = vec![frame_segments::descriptor()];
    all.extend(embedder::descriptors());
    all.push(labeler::descriptor());
    all
}

/// Inputs per onnxruntime run of the CLIP kinds unless a node sets its own.
pub(crate) const DEFAULT_BATCH: usize = 32;

/// Loads the manifest of the folder a node's `model` param names (or `CORE3D_MODELS` finds).
pub(crate) fn load_model(model: &str, tasks: &[Task]) -> Result<Manifest, ModelError> {
    let folder = resolve_model_folder("model", model, tasks)?;
    Manifest::load(&folder)
}

/// The folder of a text-only node (`param` in errors): with `model` empty, the one CLIP folder
/// (`clip_text` with `clip_image`) under `$CORE3D_MODELS` first, so an OvSeg or other text-only
/// folder beside it does not make the choice ambiguous; else the one with `clip_text`.
pub fn resolve_text_folder(param: &str, model: &str) -> Result<std::path::PathBuf, ModelError> {
    if model.is_empty() {
        match resolve_model_folder(param, model, &[Task::ClipText, Task::ClipImage]) {
            Err(ModelError::NoModelForTask { .. }) => {}
            found => return found,
        }
    }
    resolve_model_folder(param, model, &[Task::ClipText])
}

pub(crate) fn check_batch(problems: &mut Vec<ParamProblem>, batch_size: usize) {
    require_at_least_one(problems, "batch_size", batch_size as u64);
}

/// The L2-normalised mean of unit vectors (one template: that vector).
fn ensemble(vectors: &[Vec<f32>]) -> Vec<f32> {
    if let [only] = vectors {
        return only.clone();
    }
    let mut mean = vec![0.0f32; vectors.first().map_or(0, Vec::len)];
    for vector in vectors {
        for (sum, value) in mean.iter_mut().zip(vector) {
            *sum += value;
        }
    }
    for value in &mut mean {
        *value /= vectors.len() as f32;
    }
    crate::clip::l2_normalise(&mut mean);
    mean
}

/// Text embeddings of a class list under a prompt template or an ensemble of them.
pub struct ClassTexts {
    pub names: Vec<String>,
    pub embeddings: Vec<Vec<f32>>,
}

impl ClassTexts {
    pub fn embed(
        encoder: &mut ClipTextEncoder,
        prompts: &ClassPrompts,
    ) -> Result<Self, ModelError> {
        let names = load_classes(&prompts.classes)?;
        let templates = prompts.in_use();
        let texts: Vec<String> = names
            .iter()
            .flat_map(|name| templates.iter().map(move |t| prompt(t, name)))
            .collect();
        let per_template = encoder.embed(&texts)?;
        let embeddings = per_template.chunks(templates.len()).map(ensemble).collect();
        Ok(Self { names, embeddings })
    }

    /// `(class index, cosine similarity)`, best first.
    pub fn ranked(&self, embedding: &[f32]) -> Vec<(usize, f32)> {
        let mut scores: Vec<(usize, f32)> = self
            .embeddings
            .iter()
            .map(|t| cosine(embedding, t))
            .enumerate()
            .collect();
        scores.sort_by(|a, b| b.1.total_cmp(&a.1).then(a.0.cmp(&b.0)));
        scores
    }

    /// The paper's semantic weight `w_s = max_s cos(e, t_s)` (appendix "Mask Merging"), kept
    /// at or above [`MIN_SEMANTIC_WEIGHT`] so that a view never gets a zero or negative merge
    /// weight.
    pub fn semantic_weight(&self, embedding: &[f32]) -> f32 {
        let best = self
            .embeddings
            .iter()
            .map(|t| cosine(embedding, t))
            .fold(f32::NEG_INFINITY, f32::max);
        best.max(MIN_SEMANTIC_WEIGHT)
    }
}

pub const MIN_SEMANTIC_WEIGHT: f32 = 1e-3;

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn an_ensemble_is_the_normalised_mean_of_its_unit_vectors() {
        // (1, 0) and (0, 1): mean (0.5, 0.5), normalised (1/sqrt 2, 1/sqrt 2).
        let mean = ensemble(&[vec![1.0, 0.0], vec![0.0, 1.0]]);
        let half = std::f32::consts::FRAC_1_SQRT_2;
        assert!((mean[0] - half).abs() < 1e-7 && (mean[1] - half).abs() < 1e-7);
        // One template: the vector as it is.
        assert_eq!(ensemble(&[vec![0.6, 0.8]]), vec![0.6, 0.8]);
    }

    fn classes(embeddings: Vec<Vec<f32>>) -> ClassTexts {
        let names = (0..embeddings.len()).map(|i| format!("c{i}")).collect();
        ClassTexts { names, embeddings }
    }

    #[test]
    fn semantic_weight_is_the_best_cosine() {
        // e = (3,4)/5. cos with (1,0) = 0.6, with (0,2) = 0.8, with (-1,-1) = -7/(5*sqrt 2).
        let texts = classes(vec![vec![1.0, 0.0], vec![0.0, 2.0], vec![-1.0, -1.0]]);
        let w = texts.semantic_weight(&[3.0, 4.0]);
        assert!((w - 0.8).abs() < 1e-6, "{w}");
        // Unnormalised embedding, same direction: same weight.
        assert!((texts.semantic_weight(&[0.3, 0.4]) - 0.8).abs() < 1e-6);
    }

    #[test]
    fn semantic_weight_is_floored() {
        // Every cosine negative (-1 and -0.6): floored at 1e-3, never zero or negative.
        let texts = classes(vec![vec![-1.0, 0.0], vec![-3.0, 4.0]]);
        assert_eq!(texts.semantic_weight(&[1.0, 0.0]), MIN_SEMANTIC_WEIGHT);
        // Orthogonal (cosine 0) and a zero embedding: the floor too.
        let texts = classes(vec![vec![0.0, 1.0]]);
        assert_eq!(texts.semantic_weight(&[1.0, 0.0]), MIN_SEMANTIC_WEIGHT);
        assert_eq!(texts.semantic_weight(&[0.0, 0.0]), MIN_SEMANTIC_WEIGHT);
        // A small positive cosine above the floor is kept as it is: cos = 0.01.
        let texts = classes(vec![vec![0.01, (1.0f32 - 1e-4).sqrt()]]);
        let w = texts.semantic_weight(&[1.0, 0.0]);
        assert!((w - 0.01).abs() < 1e-6, "{w}");
    }
}
