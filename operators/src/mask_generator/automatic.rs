//! Automatic mask generation over any prompt decoder: the grid of point prompts goes through
//! the decoder in batches, each output channel of each prompt becomes a candidate (filtered by
//! predicted IoU and stability), and then either SAM's procedure (one box NMS over every
//! candidate) or the paper's progressive one (channels as granularity levels, NMS within a
//! level, the tau_k filter across levels) picks the masks. The model behind the decoder
//! (ONNX Runtime, a test double) is not this module's business.

use super::amg::{binarize_in_box, box_nms, plane_stats, point_grid, postprocess_small_regions};
use super::progressive::{check_overlap_thresholds, passes_certainty, progressive_filter};
use super::upscale::{Upscale, UpscaleScratch};
use core3d_api::ParamDocs;
use core3d_api::{
    require_at_least_one, require_non_negative, require_positive, BBox2, Mask, OperatorError,
    ParamProblem,
};
use serde::{Deserialize, Serialize};

/// A decoder's answer for a batch of point prompts, owned (test decoders build these; see
/// [`DecodedView`] for the borrowed form the generator reads).
#[derive(Clone, Debug, PartialEq)]
pub struct DecodedBatch {
    pub prompts: usize,
    pub channels: usize,
    pub width: u32,
    pub height: u32,
    /// `[prompts][channels][height][width]`, row-major.
    pub logits: Vec<f32>,
    /// `[prompts][channels]`.
    pub predicted_iou: Vec<f32>,
}

impl DecodedBatch {
    pub fn view(&self) -> DecodedView<'_> {
        DecodedView {
            prompts: self.prompts,
            channels: self.channels,
            width: self.width,
            height: self.height,
            logits: &self.logits,
            predicted_iou: &self.predicted_iou,
            upscale: None,
        }
    }
}

/// A decoder's answer for a batch of point prompts: for each prompt and each of its `channels`
/// outputs, a plane of mask logits and a predicted IoU, borrowed from wherever the decoder
/// holds them (onnxruntime's output buffer: no copy). The planes are at the frame's size, or at
/// the decoder's low resolution with the [`Upscale`] that takes them to the frame: then only
/// the candidates that pass the predicted-IoU filter are upscaled.
#[derive(Clone, Copy, Debug)]
pub struct DecodedView<'a> {
    pub prompts: usize,
    pub channels: usize,
    /// The frame's size, which the masks are for.
    pub width: u32,
    pub height: u32,
    /// `[prompts][channels][plane height][plane width]`, row-major.
    pub logits: &'a [f32],
    /// `[prompts][channels]`.
    pub predicted_iou: &'a [f32],
    /// `None`: the planes are at the frame's size.
    pub upscale: Option<&'a Upscale>,
}

impl DecodedView<'_> {
    /// Values in one plane of `logits`.
    fn plane(&self) -> usize {
        match self.upscale {
            Some(upscale) => upscale.sizes().low.0 * upscale.sizes().low.1,
            None => self.width as usize * self.height as usize,
        }
    }

    fn check(&self, prompts: usize, width: u32, height: u32) -> Result<(), OperatorError> {
        let plane = self.plane();
        if let Some(upscale) = self.upscale {
            let frame = upscale.sizes().frame;
            if frame != (width as usize, height as usize) {
                return Err(OperatorError::invalid(format!(
                    "the decoder's masks upscale to {}x{} for a {width}x{height} frame",
                    frame.0, frame.1
                )));
            }
        }
        if self.prompts != prompts || self.width != width || self.height != height {
            return Err(OperatorError::invalid(format!(
                "the decoder answered {} prompts at {}x{} for {prompts} prompts on a {width}x{height} frame",
                self.prompts, self.width, self.height
            )));
        }
        if self.logits.len() != prompts * self.channels * plane
            || self.predicted_iou.len() != prompts * self.channels
        {
            return Err(OperatorError::invalid(format!(
                "the decoder returned {} mask values and {} IoU predictions for {prompts} prompts x {} outputs of {plane} values",
                self.logits.len(),
                self.predicted_iou.len(),
                self.channels
            )));
        }
        Ok(())
    }
}

/// What a decoder hands its answer to.
pub type Consume<'c> = dyn FnMut(DecodedView<'_>) -> Result<(), OperatorError> + 'c;

/// Decodes point prompts on one image whose embedding the implementor already holds.
pub trait PromptDecoder {
    /// Decodes single-point prompts `(x, y)` in frame pixels (foreground label), one mask set
    /// each, and hands the answer to `consume` before returning.
    fn decode(
        &mut self,
        points: &[[f32; 2]],
        consume: &mut Consume<'_>,
    ) -> Result<(), OperatorError>;
}

/// The filters every candidate passes before NMS (SAM's `_process_batch`).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CandidateFilter {
    /// Keep a candidate only if its predicted IoU is above this (no filter when <= 0).
    pub predicted_iou: f32,
    /// Keep a candidate only if its stability score is at least this (no filter when <= 0).
    pub stability: f32,
    pub stability_offset: f32,
    pub mask_threshold: f32,
}

/// Which of a decoder's output channels become candidates: all (SAM), or the channels of the
/// levels asked for (the progressive generator: the others are not upscaled or binarised).
#[derive(Clone, Copy, Debug)]
pub enum Channels<'a> {
    All,
    Only(&'a [usize]),
}

impl Channels<'_> {
    fn wanted(&self, channel: usize) -> bool {
        match self {
            Channels::All => true,
            Channels::Only(channels) => channels.contains(&channel),
        }
    }
}

/// One candidate: its binary mask (score = predicted IoU, with its stability score) and the
/// output channel it came from.
#[derive(Clone, Debug, PartialEq)]
pub struct Candidate {
    pub mask: Mask,
    pub channel: usize,
}

/// What one frame cost: decoder calls and prompts decoded.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct DecodeCounts {
    pub calls: usize,
    pub prompts: usize,
}

/// SAM's `_process_batch`: `stability_score >= stability_score_thresh`, applied only when the
/// threshold is above 0.
fn passes_stability(value: f32, threshold: f32) -> bool {
    threshold <= 0.0 || value >= threshold
}

/// Runs SAM's point grid through `decoder`, `points_per_batch` prompts a call, and returns the
/// candidates that pass `filter`, prompt by prompt, channel by channel.
pub fn collect_candidates(
    decoder: &mut dyn PromptDecoder,
    width: u32,
    height: u32,
    points_per_side: u32,
    points_per_batch: usize,
    filter: CandidateFilter,
    channels: Channels<'_>,
) -> Result<(Vec<Candidate>, DecodeCounts), OperatorError> {
    let points = point_grid(points_per_side, width, height);
    let mut candidates = Vec::new();
    let mut counts = DecodeCounts::default();
    let mut scratch = UpscaleScratch::default();
    let mut upscaled = Vec::new();
    for batch in points.chunks(points_per_batch.max(1)) {
        decoder.decode(batch, &mut |decoded| {
            decoded.check(batch.len(), width, height)?;
            let plane = decoded.plane();
            for output in 0..batch.len() * decoded.channels {
                if !channels.wanted(output % decoded.channels) {
                    continue;
                }
                let predicted_iou = decoded.predicted_iou[output];
                if !passes_certainty(predicted_iou, filter.predicted_iou) {
                    continue;
                }
                let mut logits = &decoded.logits[output * plane..(output + 1) * plane];
                if let Some(upscale) = decoded.upscale {
                    upscale.apply(logits, &mut scratch, &mut upscaled);
                    logits = &upscaled;
                }
                let stats = plane_stats(
                    logits,
                    width,
                    filter.mask_threshold,
                    filter.stability_offset,
                );
                let stability = stats.stability();
                if !passes_stability(stability, filter.stability) {
                    continue;
                }
                let channel = output % decoded.channels;
                if let Some(mask) = binarize_in_box(
                    logits,
                    width,
                    &stats,
                    filter.mask_threshold,
                    predicted_iou,
                    0,
                ) {
                    candidates.push(Candidate {
                        mask: Mask {
                            stability: Some(stability),
                            ..mask
                        },
                        channel,
                    });
                }
            }
            Ok(())
        })?;
        counts.calls += 1;
        counts.prompts += batch.len();
    }
    Ok((candidates, counts))
}

fn nms_masks(candidates: Vec<Mask>, iou_threshold: f32) -> Vec<Mask> {
    let boxes: Vec<BBox2> = candidates.iter().map(|m| m.bbox).collect();
    let scores: Vec<f32> = candidates.iter().map(|m| m.score).collect();
    let kept = box_nms(&boxes, &scores, iou_threshold);
    let mut slots: Vec<Option<Mask>> = candidates.into_iter().map(Some).collect();
    kept.into_iter().filter_map(|i| slots[i].take()).collect()
}

/// SAM's automatic masks (`SamAutomaticMaskGenerator`, one crop), SAM's defaults. Embedded
/// (flattened) in the params of `mask_generator/sam`, whose checker rejects unknown names.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, ParamDocs)]
#[serde(default)]
pub struct SamAmgSettings {
    /// prompt grid of n x n points over the frame (SAM: 32)
    pub points_per_side: u32,
    /// prompts per decoder call (SAM: 64)
    pub points_per_batch: usize,
    /// keep masks whose predicted IoU is above this (SAM: 0.88)
    pub pred_iou_thresh: f32,
    /// keep masks whose stability score is at least this (SAM: 0.95; <= 0 = off)
    pub stability_score_thresh: f32,
    /// logit offset of the stability score: IoU of the masks at threshold +- offset (SAM: 1.0)
    pub stability_score_offset: f32,
    /// logit above which a pixel is in the mask (SAM: 0.0)
    pub mask_threshold: f32,
    /// box IoU above which NMS drops the lower-scored mask (SAM: 0.7)
    pub box_nms_thresh: f32,
    /// fill holes and drop islands smaller than this many pixels; 0 = off (SAM: 0)
    pub min_mask_region_area: u32,
}

impl Default for SamAmgSettings {
    fn default() -> Self {
        Self {
            points_per_side: 32,
            points_per_batch: 64,
            pred_iou_thresh: 0.88,
            stability_score_thresh: 0.95,
            stability_score_offset: 1.0,
            mask_threshold: 0.0,
            box_nms_thresh: 0.7,
            min_mask_region_area: 0,
        }
    }
}

/// What SAM's generator and the progressive one share: the prompt grid and its batching, the
/// candidate filter but for its predicted-IoU threshold (SAM's `pred_iou_thresh`, the paper's
/// tau_cer), and the clean-up of a set of masks.
#[derive(Clone, Copy, Debug)]
struct Shared {
    points_per_side: u32,
    points_per_batch: usize,
    stability_score_thresh: f32,
    stability_score_offset: f32,
    mask_threshold: f32,
    box_nms_thresh: f32,
    min_mask_region_area: u32,
}

/// `fn shared(&self) -> Shared` for settings that carry every field of [`Shared`].
macro_rules! shared_settings {
    ($($settings:ty),*) => {$(
        impl $settings {
            fn shared(&self) -> Shared {
                Shared {
                    points_per_side: self.points_per_side,
                    points_per_batch: self.points_per_batch,
                    stability_score_thresh: self.stability_score_thresh,
                    stability_score_offset: self.stability_score_offset,
                    mask_threshold: self.mask_threshold,
                    box_nms_thresh: self.box_nms_thresh,
                    min_mask_region_area: self.min_mask_region_area,
                }
            }
        }
    )*};
}

shared_settings!(SamAmgSettings, ProgressiveSettings);

impl Shared {
    fn check(&self) -> Vec<ParamProblem> {
        let mut problems = Vec::new();
        require_at_least_one(
            &mut problems,
            "points_per_side",
            self.points_per_side as u64,
        );
        require_at_least_one(
            &mut problems,
            "points_per_batch",
            self.points_per_batch as u64,
        );
        require_non_negative(
            &mut problems,
            "stability_score_offset",
            self.stability_score_offset as f64,
        );
        require_positive(&mut problems, "box_nms_thresh", self.box_nms_thresh as f64);
        problems
    }

    /// The grid's candidates that pass the filters, `predicted_iou` the IoU threshold.
    fn candidates(
        &self,
        decoder: &mut dyn PromptDecoder,
        width: u32,
        height: u32,
        predicted_iou: f32,
        channels: Channels<'_>,
    ) -> Result<(Vec<Candidate>, DecodeCounts), OperatorError> {
        let filter = CandidateFilter {
            predicted_iou,
            stability: self.stability_score_thresh,
            stability_offset: self.stability_score_offset,
            mask_threshold: self.mask_threshold,
        };
        collect_candidates(
            decoder,
            width,
            height,
            self.points_per_side,
            self.points_per_batch,
            filter,
            channels,
        )
    }

    /// Box NMS, then SAM's minimum-region clean-up.
    fn select(&self, masks: Vec<Mask>, width: u32, height: u32) -> Vec<Mask> {
        let masks = nms_masks(masks, self.box_nms_thresh);
        postprocess_small_regions(
            masks,
            width,
            height,
            self.min_mask_region_area,
            self.box_nms_thresh,
        )
    }
}

impl SamAmgSettings {
    pub fn check(&self) -> Vec<ParamProblem> {
        self.shared().check()
    }

    /// SAM's masks of one frame, highest predicted IoU first; every mask has level 0.
    pub fn generate(
        &self,
        decoder: &mut dyn PromptDecoder,
        width: u32,
        height: u32,
    ) -> Result<(Vec<Mask>, DecodeCounts), OperatorError> {
        let shared = self.shared();
        let (candidates, counts) =
            shared.candidates(decoder, width, height, self.pred_iou_thresh, Channels::All)?;
        let masks = candidates.into_iter().map(|c| c.mask).collect();
        Ok((shared.select(masks, width, height), counts))
    }
}

/// The paper's progressive multi-granularity generator, embedded (flattened) in the params of
/// `mask_generator/semantic_sam`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, ParamDocs)]
#[serde(default)]
pub struct ProgressiveSettings {
    /// prompt grid of n x n points over the frame (Semantic-SAM: 32)
    pub points_per_side: u32,
    /// prompts per decoder call (Semantic-SAM: 200; its decoder's prompts attend to each other
    /// within a call, so the batching is part of the result; with levels_from: sam_multimask,
    /// whose decoder returns full-frame logits, 64 as SAM uses needs a third of the memory)
    pub points_per_batch: usize,
    /// granularity levels of the decoder to use, coarse to fine, numbered as the paper numbers
    /// them (1 = coarsest; Semantic-SAM has 1..6); one entry = single-granularity mode (the
    /// paper's ablation rows "Granularity Level = k")
    pub levels: Vec<u8>,
    /// tau_cer: keep a level's masks whose predicted IoU is above this (Semantic-SAM's
    /// generator: 0.88; <= 0 = off)
    pub certainty_threshold: f32,
    /// tau_k, one per level: a mask is kept only if max |m ∩ m'| / |m| over the masks kept at
    /// earlier levels is below it; stricter (smaller) at coarse levels; no test while nothing
    /// is kept earlier, so the first level's has no effect; only the first may be 0
    // f64 so that lists print as written.
    pub overlap_thresholds: Vec<f64>,
    /// keep masks whose stability score is at least this (Semantic-SAM's generator: 0.92;
    /// <= 0 = off)
    pub stability_score_thresh: f32,
    /// logit offset of the stability score (1.0)
    pub stability_score_offset: f32,
    /// logit above which a pixel is in the mask (0.0)
    pub mask_threshold: f32,
    /// box IoU above which NMS within a level drops the lower-scored mask (0.7)
    pub box_nms_thresh: f32,
    /// fill holes and drop islands smaller than this many pixels, per level; 0 = off
    pub min_mask_region_area: u32,
}

/// Semantic-SAM's six granularity levels, all of them (the paper: g_1..g_K, K not given).
pub const DEFAULT_LEVELS: [u8; 6] = [1, 2, 3, 4, 5, 6];

/// tau_k for the six levels. The paper gives no values, only "stricter thresholds at coarser
/// levels": core3d's choice is 0.3 at level 2 rising by 0.1 a level to 0.7 at level 6; level 1's
/// has no effect (nothing is kept before it) and is written as level 2's.
pub const DEFAULT_OVERLAP_THRESHOLDS: [f64; 6] = [0.3, 0.3, 0.4, 0.5, 0.6, 0.7];

impl Default for ProgressiveSettings {
    fn default() -> Self {
        Self {
            points_per_side: 32,
            points_per_batch: 200,
            levels: DEFAULT_LEVELS.to_vec(),
            certainty_threshold: 0.88,
            overlap_thresholds: DEFAULT_OVERLAP_THRESHOLDS.to_vec(),
            stability_score_thresh: 0.92,
            stability_score_offset: 1.0,
            mask_threshold: 0.0,
            box_nms_thresh: 0.7,
            min_mask_region_area: 0,
        }
    }
}

impl ProgressiveSettings {
    pub fn check(&self) -> Vec<ParamProblem> {
        let mut problems = self.shared().check();
        if self.levels.is_empty() {
            problems.push(ParamProblem::new(
                "levels",
                "levels must name at least one granularity level",
            ));
        }
        if self.levels.contains(&0) {
            problems.push(ParamProblem::new(
                "levels",
                "levels are numbered from 1 (the coarsest), as in the paper; 0 is not a level",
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

    /// The progressive masks of one frame. `level_channels[g - 1]` is the decoder output
    /// channel of granularity level g (1 = coarsest). Masks come in the order they were kept;
    /// each mask's `level` is its granularity level g.
    pub fn generate(
        &self,
        decoder: &mut dyn PromptDecoder,
        level_channels: &[usize],
        width: u32,
        height: u32,
    ) -> Result<(Vec<Mask>, DecodeCounts), OperatorError> {
        let mut channels = Vec::with_capacity(self.levels.len());
        for &level in &self.levels {
            let channel = (level as usize)
                .checked_sub(1)
                .and_then(|index| level_channels.get(index))
                .ok_or_else(|| {
                    OperatorError::invalid(format!(
                        "granularity level {level} asked for, but the decoder has levels 1..{}",
                        level_channels.len()
                    ))
                })?;
            channels.push(*channel);
        }
        let shared = self.shared();
        let (candidates, counts) = shared.candidates(
            decoder,
            width,
            height,
            self.certainty_threshold,
            Channels::Only(&channels),
        )?;
        let mut per_level: Vec<Vec<Mask>> = vec![Vec::new(); self.levels.len()];
        for candidate in candidates {
            for (index, &channel) in channels.iter().enumerate() {
                if candidate.channel == channel {
                    let mut mask = candidate.mask.clone();
                    mask.level = self.levels[index];
                    per_level[index].push(mask);
                }
            }
        }
        let per_level = per_level
            .into_iter()
            .map(|masks| shared.select(masks, width, height))
            .collect();
        let taus: Vec<f32> = self.overlap_thresholds.iter().map(|&t| t as f32).collect();
        let kept = progressive_filter(per_level, self.certainty_threshold, &taus);
        Ok((kept, counts))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A Rust twin of `tools/make_sam_analytic.py`'s decoder in frame pixels (its definition
    /// is in that script's docstring): output `k` is geometric channel `order[k]`.
    struct ClosedFormDecoder {
        width: u32,
        height: u32,
        order: [usize; 3],
        calls: Vec<usize>,
    }

    const CELL: [f32; 3] = [0.25, 0.25, 0.5];
    const HALF: [f32; 3] = [2.5 / 32.0, 4.5 / 32.0, 8.5 / 32.0];
    const IOU_BASE: [f32; 3] = [0.95, 0.99, 0.97];
    const IOU_SLOPE: [f32; 3] = [0.0, 0.2, 0.2];

    impl PromptDecoder for ClosedFormDecoder {
        fn decode(
            &mut self,
            points: &[[f32; 2]],
            consume: &mut Consume<'_>,
        ) -> Result<(), OperatorError> {
            self.calls.push(points.len());
            let (w, h) = (self.width as usize, self.height as usize);
            let long = self.width.max(self.height) as f32;
            let mut logits = Vec::with_capacity(points.len() * 3 * w * h);
            let mut predicted_iou = Vec::new();
            for &[px, py] in points {
                let gain = if py < 0.75 * h as f32 { 10.0 } else { 0.5 };
                for &c in &self.order {
                    let cell = CELL[c] * long;
                    let (cx, cy) = (
                        ((px / cell).floor() + 0.5) * cell,
                        ((py / cell).floor() + 0.5) * cell,
                    );
                    for y in 0..h {
                        for x in 0..w {
                            let d = (x as f32 - cx).abs().max((y as f32 - cy).abs());
                            logits.push(gain * (HALF[c] * long - d));
                        }
                    }
                    predicted_iou.push(IOU_BASE[c] - IOU_SLOPE[c] * px / self.width as f32);
                }
            }
            let batch = DecodedBatch {
                prompts: points.len(),
                channels: 3,
                width: self.width,
                height: self.height,
                logits,
                predicted_iou,
            };
            consume(batch.view())
        }
    }

    fn sam_order() -> ClosedFormDecoder {
        ClosedFormDecoder {
            width: 32,
            height: 32,
            order: [0, 1, 2],
            calls: Vec::new(),
        }
    }

    /// `[x0, y0, x1, y1, level]` and score of each mask, in order.
    fn summary(masks: &[Mask]) -> Vec<([u32; 5], f32)> {
        masks
            .iter()
            .map(|m| {
                // The analytic masks are full squares: the area is the box's.
                assert_eq!(m.area, m.bbox.width() * m.bbox.height());
                (
                    [m.bbox.x0, m.bbox.y0, m.bbox.x1, m.bbox.y1, m.level as u32],
                    m.score,
                )
            })
            .collect()
    }

    /// Square of half-width `half` (pixels within `half - 0.5`) on (x, y), clipped to 32 x 32.
    fn square(x: i32, y: i32, half: i32, level: u32) -> [u32; 5] {
        let clip = |v: i32| v.clamp(0, 32) as u32;
        [
            clip(x - half),
            clip(y - half),
            clip(x + half + 1),
            clip(y + half + 1),
            level,
        ]
    }

    fn boxes(summary: &[([u32; 5], f32)]) -> Vec<[u32; 5]> {
        summary.iter().map(|(b, _)| *b).collect()
    }

    #[test]
    fn sam_masks_by_hand_on_the_analytic_decoder() {
        // 4 x 4 grid on 32 x 32: points at 4, 12, 20, 28. Row 28 is unstable (gain 0.5).
        // Channel 0: 5x5 squares, IoU 0.95 everywhere -> 12 masks.
        // Channel 1: 9x9 squares, IoU 0.99 - 0.2 x / 32: x = 4 (0.965), 12 (0.915) pass 0.88.
        // Channel 2: 17x17 on the 16-lattice (centres 8, 24), IoU 0.945 (x=4), 0.895 (x=12):
        //   the prompts of one cell give the same square: NMS keeps one per cell -> 2.
        let mut decoder = sam_order();
        let settings = SamAmgSettings {
            points_per_side: 4,
            points_per_batch: 5,
            ..SamAmgSettings::default()
        };
        let (masks, counts) = settings.generate(&mut decoder, 32, 32).expect("masks");
        assert_eq!(
            counts,
            DecodeCounts {
                calls: 4,
                prompts: 16
            }
        );
        assert_eq!(decoder.calls, vec![5, 5, 5, 1]);
        let mut expected = Vec::new();
        for y in [4, 12, 20] {
            expected.push((square(4, y, 4, 0), 0.99 - 0.2 * 4.0 / 32.0));
        }
        for y in [4, 12, 20] {
            for x in [4, 12, 20, 28] {
                expected.push((square(x, y, 2, 0), 0.95));
            }
        }
        expected.push((square(8, 8, 8, 0), 0.97 - 0.2 * 4.0 / 32.0));
        expected.push((square(8, 24, 8, 0), 0.97 - 0.2 * 4.0 / 32.0));
        for y in [4, 12, 20] {
            expected.push((square(12, y, 4, 0), 0.99 - 0.2 * 12.0 / 32.0));
        }
        let got = summary(&masks);
        assert_eq!(boxes(&got), boxes(&expected));
        for ((_, score), (_, want)) in got.iter().zip(&expected) {
            assert!((score - want).abs() < 1e-6, "{score} vs {want}");
        }

        // Without the stability filter the unstable row 28 adds its 4 small squares and the
        // two 9x9 ones (its 17x17 ones duplicate the (8, 24) cell's).
        let loose = SamAmgSettings {
            stability_score_thresh: 0.0,
            ..settings
        };
        let (masks, _) = loose.generate(&mut sam_order(), 32, 32).expect("masks");
        assert_eq!(masks.len(), 26);
    }

    fn progressive(certainty: f32, taus: [f64; 3]) -> Vec<([u32; 5], f32)> {
        let settings = ProgressiveSettings {
            points_per_side: 4,
            levels: vec![1, 2, 3],
            certainty_threshold: certainty,
            overlap_thresholds: taus.to_vec(),
            ..ProgressiveSettings::default()
        };
        // SAM's multimask order: level 1 (whole) is output 2.
        let (masks, _) = settings
            .generate(&mut sam_order(), &[2, 1, 0], 32, 32)
            .expect("masks");
        summary(&masks)
    }

    #[test]
    fn progressive_masks_by_hand_with_three_levels() {
        // Level 1 (17x17): A = cell (8, 8), B = cell (8, 24); A and B share row 16.
        // Level 2 (9x9, x = 4 and 12 pass tau_cer): every one lies inside A or B -> dropped.
        // Level 3 (5x5): those at x = 4, 12 lie inside A or B (overlap 1 >= 0.8) -> dropped;
        //   those at x = 20, 28 overlap nothing -> added.
        let a = square(8, 8, 8, 1);
        let b = square(8, 24, 8, 1);
        let mut expected = vec![a, b];
        for y in [4, 12, 20] {
            for x in [20, 28] {
                expected.push(square(x, y, 2, 3));
            }
        }
        assert_eq!(boxes(&progressive(0.88, [1.0, 0.5, 0.8])), expected);

        // tau_cer 0.86 lets the 9x9 squares at x = 20 in (IoU 0.865): each has one column
        // (9 of its 81 pixels) in A or B, 1/9 = 0.111: kept at tau_2 = 0.2 and then they cover
        // the 5x5 squares at x = 20; dropped at tau_2 = 0.1.
        let mut expected_loose = vec![a, b];
        for y in [4, 12, 20] {
            expected_loose.push(square(20, y, 4, 2));
        }
        for y in [4, 12, 20] {
            expected_loose.push(square(28, y, 2, 3));
        }
        assert_eq!(boxes(&progressive(0.86, [1.0, 0.2, 0.8])), expected_loose);
        assert_eq!(boxes(&progressive(0.86, [1.0, 0.1, 0.8])), expected);
    }

    #[test]
    fn a_first_tau_of_zero_keeps_the_coarse_level() {
        // Nothing is kept before level 1, so tau_1 = 0 keeps A and B as tau_1 = 1 does.
        assert_eq!(
            boxes(&progressive(0.88, [0.0, 0.5, 0.8])),
            boxes(&progressive(0.88, [1.0, 0.5, 0.8]))
        );
        assert_eq!(boxes(&progressive(0.88, [0.0, 0.5, 0.8])).len(), 8);
        let later_zero = ProgressiveSettings {
            levels: vec![1, 2, 3],
            overlap_thresholds: vec![0.3, 0.0, 0.7],
            ..ProgressiveSettings::default()
        };
        let params: Vec<String> = later_zero
            .check()
            .into_iter()
            .filter_map(|p| p.param)
            .collect();
        assert_eq!(params, vec!["overlap_thresholds"]);
        let first_zero = ProgressiveSettings {
            levels: vec![1, 2, 3],
            overlap_thresholds: vec![0.0, 0.5, 0.7],
            ..ProgressiveSettings::default()
        };
        assert!(first_zero.check().is_empty());
    }

    #[test]
    fn single_granularity_mode_keeps_one_level() {
        let settings = ProgressiveSettings {
            points_per_side: 4,
            levels: vec![2],
            overlap_thresholds: vec![0.5],
            ..ProgressiveSettings::default()
        };
        let (masks, _) = settings
            .generate(&mut sam_order(), &[2, 1, 0], 32, 32)
            .expect("masks");
        let mut expected = Vec::new();
        for x in [4, 12] {
            for y in [4, 12, 20] {
                expected.push(square(x, y, 4, 2));
            }
        }
        // NMS order: the x = 4 ones score higher.
        assert_eq!(boxes(&summary(&masks)), expected);
    }

    #[test]
    fn asking_for_a_level_the_decoder_lacks_is_an_error() {
        let settings = ProgressiveSettings {
            levels: vec![1, 4],
            overlap_thresholds: vec![0.5, 0.5],
            ..ProgressiveSettings::default()
        };
        let error = settings
            .generate(&mut sam_order(), &[2, 1, 0], 32, 32)
            .unwrap_err();
        assert!(
            error.to_string().contains("granularity level 4") && error.to_string().contains("1..3"),
            "{error}"
        );
        // Level 0 is no level: a param problem, and an error if asked for anyway.
        let zero = ProgressiveSettings {
            levels: vec![0, 1],
            overlap_thresholds: vec![0.5, 0.5],
            ..ProgressiveSettings::default()
        };
        assert!(zero
            .check()
            .iter()
            .any(|p| p.message.contains("numbered from 1")));
        assert!(zero.generate(&mut sam_order(), &[2, 1, 0], 32, 32).is_err());
    }

    #[test]
    fn param_checks_name_the_param() {
        let bad = ProgressiveSettings {
            levels: vec![2, 1],
            overlap_thresholds: vec![0.5],
            ..ProgressiveSettings::default()
        };
        let params: Vec<String> = bad.check().into_iter().filter_map(|p| p.param).collect();
        assert_eq!(params, vec!["levels", "overlap_thresholds"]);
        let bad = SamAmgSettings {
            points_per_side: 0,
            ..SamAmgSettings::default()
        };
        assert_eq!(bad.check()[0].param.as_deref(), Some("points_per_side"));
    }

    /// Answers every prompt with the same canned `logits` (meant as `channels` planes of
    /// `width` x `height`; any other length tests the size check) and `predicted_iou` for each
    /// of its outputs.
    struct CannedDecoder {
        channels: usize,
        width: u32,
        height: u32,
        logits: Vec<f32>,
        predicted_iou: f32,
    }

    impl PromptDecoder for CannedDecoder {
        fn decode(
            &mut self,
            points: &[[f32; 2]],
            consume: &mut Consume<'_>,
        ) -> Result<(), OperatorError> {
            let batch = DecodedBatch {
                prompts: points.len(),
                channels: self.channels,
                width: self.width,
                height: self.height,
                logits: self.logits.repeat(points.len()),
                predicted_iou: vec![self.predicted_iou; points.len() * self.channels],
            };
            consume(batch.view())
        }
    }

    #[test]
    fn a_decoder_answer_of_the_wrong_size_is_an_error() {
        let mut wrong = CannedDecoder {
            channels: 3,
            width: 32,
            height: 32,
            logits: vec![0.0; 10],
            predicted_iou: 1.0,
        };
        let error = SamAmgSettings::default()
            .generate(&mut wrong, 32, 32)
            .unwrap_err();
        assert!(error.to_string().contains("mask values"), "{error}");
        let error = SamAmgSettings::default()
            .generate(&mut wrong, 64, 32)
            .unwrap_err();
        assert!(error.to_string().contains("64x32"), "{error}");
    }

    /// One prompt, one output: a fixed 3 x 2 plane of logits and a fixed predicted IoU.
    fn fixed(logits: [f32; 6], predicted_iou: f32) -> CannedDecoder {
        CannedDecoder {
            channels: 1,
            width: 3,
            height: 2,
            logits: logits.to_vec(),
            predicted_iou,
        }
    }

    fn kept(decoder: &mut CannedDecoder, predicted_iou: f32, stability: f32) -> usize {
        let filter = CandidateFilter {
            predicted_iou,
            stability,
            stability_offset: 1.0,
            mask_threshold: 0.0,
        };
        let (candidates, _) =
            collect_candidates(decoder, 3, 2, 1, 1, filter, Channels::All).expect("decode");
        candidates.len()
    }

    #[test]
    fn stability_exactly_at_its_threshold_is_kept() {
        // > 1: 3.0, 2.0 (2 pixels); > -1: those and 0.5, -0.5 (4) -> stability 2 / 4 = 0.5.
        let mut decoder = fixed([3.0, 2.0, 0.5, -0.5, -2.0, -3.0], 0.9);
        assert_eq!(
            kept(&mut decoder, 0.88, 0.5),
            1,
            "SAM keeps stability >= thresh"
        );
        assert_eq!(kept(&mut decoder, 0.88, 0.500_001), 0);
        // The candidate carries its stability score (and keeps score = predicted IoU).
        let filter = CandidateFilter {
            predicted_iou: 0.0,
            stability: 0.0,
            stability_offset: 1.0,
            mask_threshold: 0.0,
        };
        let (candidates, _) =
            collect_candidates(&mut decoder, 3, 2, 1, 1, filter, Channels::All).expect("decode");
        assert_eq!(candidates[0].mask.stability, Some(0.5));
        assert_eq!(candidates[0].mask.score, 0.9);
        // With offset 2.5: > 2.5 only 3.0; > -2.5 all but -3.0 (5) -> 1 / 5.
        let wide = CandidateFilter {
            stability_offset: 2.5,
            ..filter
        };
        let (candidates, _) =
            collect_candidates(&mut decoder, 3, 2, 1, 1, wide, Channels::All).expect("decode");
        assert_eq!(candidates[0].mask.stability, Some(0.2));
        // Predicted IoU stays strict: exactly at the threshold is dropped.
        assert_eq!(kept(&mut decoder, 0.9, 0.5), 0, "SAM keeps iou > thresh");
        assert_eq!(kept(&mut decoder, 0.899_99, 0.5), 1);
    }

    /// One prompt, one 2 x 2 low-resolution plane, upscaled to a 4 x 4 frame.
    struct LowResDecoder {
        upscale: Upscale,
        predicted_iou: f32,
    }

    impl PromptDecoder for LowResDecoder {
        fn decode(
            &mut self,
            points: &[[f32; 2]],
            consume: &mut Consume<'_>,
        ) -> Result<(), OperatorError> {
            let logits = [-1.0f32, 1.0, -1.0, 1.0].repeat(points.len());
            let iou = vec![self.predicted_iou; points.len()];
            consume(DecodedView {
                prompts: points.len(),
                channels: 1,
                width: 4,
                height: 4,
                logits: &logits,
                predicted_iou: &iou,
                upscale: Some(&self.upscale),
            })
        }
    }

    #[test]
    fn low_resolution_candidates_are_upscaled_to_the_frame() {
        let sizes = super::super::upscale::UpscaleSizes {
            low: (2, 2),
            padded: (4, 4),
            image: (4, 4),
            frame: (4, 4),
        };
        let mut decoder = LowResDecoder {
            upscale: Upscale::new(sizes).expect("sizes"),
            predicted_iou: 0.9,
        };
        let filter = CandidateFilter {
            predicted_iou: 0.5,
            stability: 0.0,
            stability_offset: 0.5,
            mask_threshold: 0.0,
        };
        // Columns of the upscaled plane: -1, -0.5, 0.5, 1 -> the right half, 8 pixels;
        // > 0.5: only column 3 (4 px); > -0.5: columns 2, 3 (column 1 is exactly -0.5) -> 0.5.
        let (candidates, _) =
            collect_candidates(&mut decoder, 4, 4, 1, 1, filter, Channels::All).expect("decode");
        let mask = &candidates[0].mask;
        assert_eq!((mask.bbox.x0, mask.bbox.x1, mask.area), (2, 4, 8));
        assert_eq!(mask.stability, Some(0.5));
        // The frame size must be the one the upscale goes to.
        let error =
            collect_candidates(&mut decoder, 8, 4, 1, 1, filter, Channels::All).unwrap_err();
        // Channels not asked for are skipped (not upscaled, not candidates).
        let (none, _) = collect_candidates(&mut decoder, 4, 4, 1, 1, filter, Channels::Only(&[1]))
            .expect("decode");
        assert!(none.is_empty());
        assert!(error.to_string().contains("upscale to 4x4"), "{error}");
    }

    #[test]
    fn a_threshold_at_or_below_zero_disables_its_filter() {
        // Predicted IoU -5 fails any applied IoU filter; a threshold <= 0 applies none.
        let mut decoder = fixed([3.0, 2.0, 0.5, -0.5, -2.0, -3.0], -5.0);
        assert_eq!(kept(&mut decoder, 0.0, 0.5), 1);
        assert_eq!(
            kept(&mut decoder, -1.0, 0.5),
            1,
            "iou -5 < -1 passes: filter off"
        );
        assert_eq!(kept(&mut decoder, 0.01, 0.5), 0);
        // Stability 0 (every logit at or below +1) passes a disabled stability filter.
        let mut flat = fixed([0.5, 0.5, -3.0, -3.0, -3.0, -3.0], 0.9);
        assert_eq!(kept(&mut flat, 0.5, 0.0), 1);
        assert_eq!(kept(&mut flat, 0.5, -1.0), 1);
        assert_eq!(kept(&mut flat, 0.5, 0.01), 0);
    }
}
