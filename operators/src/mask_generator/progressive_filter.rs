//! `mask_generator/progressive_filter`: the paper's progressive multi-granularity filter as a
//! node of its own, for candidate masks made elsewhere (e.g. a Semantic-SAM node in Python,
//! `python/examples/semantic_sam.py`): each mask's `level` is its granularity level as the
//! paper numbers them (1 = coarsest) and its `score` its certainty; see
//! [`super::progressive::progressive_filter`].

use super::automatic::{DEFAULT_LEVELS, DEFAULT_OVERLAP_THRESHOLDS};
use super::progressive::{check_overlap_thresholds, progressive_filter};
use core3d_api::{
    BuildContext, Input, Mask, MaskSet, NodeInstance, Operator, OperatorError, Output, Outputs,
    ParamDocs, ParamProblem, Params,
};
use serde::{Deserialize, Serialize};

#[derive(Clone, Debug, Serialize, Deserialize, ParamDocs)]
#[serde(default, deny_unknown_fields)]
pub struct ProgressiveFilterParams {
    /// the granularity levels to keep, coarse to fine (1 = coarsest, as the paper numbers
    /// them); candidates of other levels are dropped
    pub levels: Vec<u8>,
    /// tau_cer: candidates whose score (certainty) is not above this are dropped (<= 0 = off)
    pub certainty_threshold: f32,
    /// tau_k, one per entry of `levels`: a candidate of that level is kept only if
    /// max |m ∩ m'| / |m| over the masks kept at earlier levels is below it (no test while
    /// nothing is kept earlier); only the first may be 0
    pub overlap_thresholds: Vec<f64>,
}

impl Default for ProgressiveFilterParams {
    fn default() -> Self {
        Self {
            levels: DEFAULT_LEVELS.to_vec(),
            certainty_threshold: 0.88,
            overlap_thresholds: DEFAULT_OVERLAP_THRESHOLDS.to_vec(),
        }
    }
}

impl Params for ProgressiveFilterParams {
    fn check(&self) -> Vec<ParamProblem> {
        let mut problems = Vec::new();
        if self.levels.is_empty() || self.levels.contains(&0) {
            problems.push(ParamProblem::new(
                "levels",
                "name at least one granularity level, numbered from 1 (the coarsest)",
            ));
        }
        if self.levels.windows(2).any(|pair| pair[0] >= pair[1]) {
            problems.push(ParamProblem::new(
                "levels",
                "levels must go from coarse to fine: strictly increasing level numbers",
            ));
        }
        if self.overlap_thresholds.len() != self.levels.len() {
            problems.push(ParamProblem::new(
                "overlap_thresholds",
                format!(
                    "overlap_thresholds has {} entries but levels has {}: give one tau_k per level",
                    self.overlap_thresholds.len(),
                    self.levels.len()
                ),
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
        let mut levels = vec![Vec::new(); self.params.levels.len()];
        for mask in candidates {
            if let Some(index) = self.params.levels.iter().position(|&l| l == mask.level) {
                levels[index].push(mask.clone());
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
                levels: vec![1, 3],
                certainty_threshold: 0.5,
                overlap_thresholds: vec![1.0, 0.5],
            },
        };
        // Level 3 listed first: grouping by level must still filter it after level 1.
        // Level 1: x 0..10 (kept) and an uncertain one (dropped). Level 3: x 0..4 lies wholly
        // inside the level-1 mask (overlap 1 >= 0.5, dropped); x 8..20 overlaps 2/12 (kept);
        // level-2 and level-0 masks are not in `levels` and are dropped.
        let kept = filter.filter(&[
            rect(0, 4, 0.9, 3),
            rect(8, 20, 0.9, 3),
            rect(0, 10, 0.9, 1),
            rect(30, 40, 0.4, 1),
            rect(50, 60, 0.9, 2),
            rect(70, 80, 0.9, 0),
        ]);
        let boxes: Vec<(u32, u32, u8)> = kept
            .iter()
            .map(|m| (m.bbox.x0, m.bbox.x1, m.level))
            .collect();
        assert_eq!(boxes, [(0, 10, 1), (8, 20, 3)]);
    }

    #[test]
    fn bad_params_name_the_param() {
        let bad = ProgressiveFilterParams {
            levels: vec![1, 2],
            certainty_threshold: 0.5,
            overlap_thresholds: vec![0.3, 1.5],
        };
        assert_eq!(bad.check().len(), 1);
        assert!(ProgressiveFilterParams::default().check().is_empty());
        let params = |p: ProgressiveFilterParams| -> Vec<String> {
            p.check().into_iter().filter_map(|p| p.param).collect()
        };
        let zero = ProgressiveFilterParams {
            levels: vec![0, 1],
            certainty_threshold: 0.5,
            overlap_thresholds: vec![0.3, 0.5],
        };
        assert_eq!(params(zero), vec!["levels"]);
        let short = ProgressiveFilterParams {
            levels: vec![1, 2, 3],
            certainty_threshold: 0.5,
            overlap_thresholds: vec![0.3, 0.5],
        };
        assert_eq!(params(short), vec!["overlap_thresholds"]);
    }
}
