//! `mask_generator/progressive_filter`: the paper's progressive multi-granularity filter as a
//! node of its own, for candidate masks made elsewhere (e.g. a Semantic-SAM node in Python,
//! `python/examples/semantic_sam.py`): each mask's `level` is its granularity (0 = coarsest)
//! and its `score` its certainty; see [`super::progressive::progressive_filter`].

use super::progressive::progressive_filter;
use core3d_api::{Input, MaskSet, NodeInstance, Operator, OperatorError, Outputs, ParamProblem, Params};
use serde::{Deserialize, Serialize};

#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ProgressiveFilterParams {
    pub certainty_threshold: f32,
    pub overlap_thresholds: Vec<f32>,
}

impl Default for ProgressiveFilterParams {
    fn default() -> Self {
        Self {
            certainty_threshold: 0.88,
            overlap_thresholds: vec![0.3, 0.5, 0.7],
        }
    }
}

impl Params for ProgressiveFilterParams {
    const DOCS: &'static [(&'static str, &'static str)] = &[
        ("certainty_threshold", "tau_cer: candidates whose score (certainty) is not above this are dropped"),
        ("overlap_thresholds", "tau_k for level k = 0, 1, ...: a candidate of level k is kept only if max |m ∩ m'| / |m| over the masks kept at earlier levels is below it; levels without one are dropped"),
    ];

    fn check(&self) -> Vec<ParamProblem> {
        let mut problems = Vec::new();
        if self.overlap_thresholds.is_empty() {
            problems.push(ParamProblem::new("overlap_thresholds", "give at least one tau_k"));
        }
        if self.overlap_thresholds.iter().any(|t| !(0.0..=1.0).contains(t)) {
            problems.push(ParamProblem::new("overlap_thresholds", "each tau_k must lie in [0, 1]"));
        }
        problems
    }
}

pub fn build(params: ProgressiveFilterParams) -> NodeInstance {
    NodeInstance::Operator(Box::new(LevelFilter { params }))
}

struct LevelFilter {
    params: ProgressiveFilterParams,
}

impl Operator for LevelFilter {
    fn process(&mut self, input: &Input, outputs: &mut Outputs<'_>) -> Result<(), OperatorError> {
        let candidates = input.get::<MaskSet>()?;
        let depth = self.params.overlap_thresholds.len();
        let mut levels = vec![Vec::new(); depth];
        for mask in &candidates.masks {
            if let Some(level) = levels.get_mut(mask.level as usize) {
                level.push(mask.clone());
            }
        }
        let masks = progressive_filter(
            levels,
            self.params.certainty_threshold,
            &self.params.overlap_thresholds,
        );
        let frame = candidates.frame.clone();
        outputs.send::<MaskSet>("masks", input.seq, MaskSet { frame, masks })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn thresholds_must_be_fractions() {
        let bad = ProgressiveFilterParams {
            certainty_threshold: 0.5,
            overlap_thresholds: vec![0.3, 1.5],
        };
        assert_eq!(bad.check().len(), 1);
        assert!(ProgressiveFilterParams::default().check().is_empty());
    }
}
