//! `mask_generator/progressive_filter`: the paper's progressive multi-granularity filter as a
//! node of its own, for candidate masks made elsewhere (e.g. a Semantic-SAM node in Python,
//! `python/examples/semantic_sam.py`): each mask's `level` is its granularity (0 = coarsest)
//! and its `score` its certainty; see [`super::progressive::progressive_filter`].

use super::progressive::{check_overlap_thresholds, progressive_filter};
use core3d_api::{
    BuildContext, Input, Mask, MaskSet, NodeInstance, Operator, OperatorError, Output, Outputs,
    ParamDocs, ParamProblem, Params,
};
use serde::{Deserialize, Serialize};

#[derive(Clone, Debug, Serialize, Deserialize, ParamDocs)]
#[serde(default, deny_unknown_fields)]
pub struct ProgressiveFilterParams {
    /// tau_cer: candidates whose score (certainty) is not above this are dropped (<= 0 = off)
    pub certainty_threshold: f32,
    /// tau_k for level k = 0, 1, ...: a candidate of level k is kept only if max |m ∩ m'| / |m|
    /// over the masks kept at earlier levels is below it (no test while nothing is kept earlier);
    /// levels without one are dropped; only the first may be 0
    pub overlap_thresholds: Vec<f64>,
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
    fn check(&self) -> Vec<ParamProblem> {
        let mut problems = Vec::new();
        if self.overlap_thresholds.is_empty() {
            problems.push(ParamProblem::new(
                "overlap_thresholds",
                "give at least one tau_k",
            ));
        }
        problems.extend(check_overlap_thresholds(&self.overlap_thresholds));
        problems
    }
}

pub fn build(
    params: ProgressiveFilterParams,
    context: &BuildContext,
) -> Result<NodeInstance, OperatorError> {
    Ok(NodeInstance::Operator(Box::new(ProgressiveFilterNode {
        filter: ProgressiveFilter { params },
        masks: context.output(super::MASKS)?,
    })))
}

struct ProgressiveFilter {
    params: ProgressiveFilterParams,
}

/// The node: the filter and the handle of its output.
struct ProgressiveFilterNode {
    filter: ProgressiveFilter,
    masks: Output<MaskSet>,
}

impl Operator for ProgressiveFilterNode {
    fn process(&mut self, input: &Input, outputs: &mut Outputs<'_>) -> Result<(), OperatorError> {
        let candidates = super::CANDIDATES.get(input)?;
        let frame = candidates.frame.clone();
        let masks = self.filter.filter(&candidates.masks);
        self.masks
            .send(outputs, input.seq, MaskSet { frame, masks })
    }
}

impl ProgressiveFilter {
    fn filter(&self, candidates: &[Mask]) -> Vec<Mask> {
        let thresholds: Vec<f32> = self
            .params
            .overlap_thresholds
            .iter()
            .map(|&t| t as f32)
            .collect();
        let mut levels = vec![Vec::new(); thresholds.len()];
        for mask in candidates {
            if let Some(level) = levels.get_mut(mask.level as usize) {
                level.push(mask.clone());
            }
        }
        progressive_filter(levels, self.params.certainty_threshold, &thresholds)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn rect(x0: u32, x1: u32, score: f32, level: u8) -> Mask {
        let pixels: Vec<(u32, u32)> = (0..2).flat_map(|y| (x0..x1).map(move |x| (x, y))).collect();
        Mask::from_pixels(&pixels, score, level).unwrap()
    }

    #[test]
    fn candidates_are_filtered_level_by_level() {
        let filter = ProgressiveFilter {
            params: ProgressiveFilterParams {
                certainty_threshold: 0.5,
                overlap_thresholds: vec![1.0, 0.5],
            },
        };
        // Level 1 listed first: grouping by level must still filter it after level 0.
        // Level 0: x 0..10 (kept) and an uncertain one (dropped). Level 1: x 0..4 lies wholly
        // inside the level-0 mask (overlap 1 >= 0.5, dropped); x 8..20 overlaps 2/12 (kept);
        // a level-2 mask has no tau and is dropped.
        let kept = filter.filter(&[
            rect(0, 4, 0.9, 1),
            rect(8, 20, 0.9, 1),
            rect(0, 10, 0.9, 0),
            rect(30, 40, 0.4, 0),
            rect(50, 60, 0.9, 2),
        ]);
        let boxes: Vec<(u32, u32, u8)> = kept
            .iter()
            .map(|m| (m.bbox.x0, m.bbox.x1, m.level))
            .collect();
        assert_eq!(boxes, [(0, 10, 0), (8, 20, 1)]);
    }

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
