//! The paper's context-aware embedding of a mask (section "Context-Aware CLIP Embedding"):
//! five crops through the image encoder, combined as
//! `e = w_mask e_mask + w_bbox e_bbox + w_large e_large + w_huge e_huge - w_sur e_sur`,
//! L2-normalised. `crop_embedder/mask_clip` with a plain CLIP uses the mask crop alone (OvSeg's
//! own encoder is `ovseg.rs`).

use super::crops::{check_mask, scale_box, Zeroing};
use super::encoders::{l2_normalise, ClipImageEncoder};
use super::neighbors::{covering_ratio, neighbour_sets, second_ring};
use crate::error::ModelError;
use core3d_api::{require_non_negative, BBox2, Mask, ParamDocs, ParamProblem};
use serde::{Deserialize, Serialize};

#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum CropKind {
    Mask,
    Bbox,
    Large,
    Huge,
    Sur,
}

impl CropKind {
    pub const ALL: [CropKind; 5] = [
        CropKind::Mask,
        CropKind::Bbox,
        CropKind::Large,
        CropKind::Huge,
        CropKind::Sur,
    ];

    pub fn name(self) -> &'static str {
        match self {
            CropKind::Mask => "mask",
            CropKind::Bbox => "bbox",
            CropKind::Large => "large",
            CropKind::Huge => "huge",
            CropKind::Sur => "sur",
        }
    }

    pub fn zeroing(self) -> Zeroing {
        match self {
            CropKind::Mask => Zeroing::OutsideMask,
            CropKind::Sur => Zeroing::InsideMask,
            _ => Zeroing::None,
        }
    }
}

/// The largest `neighbor_dilation`: "touching within a small dilation".
pub const MAX_NEIGHBOR_DILATION: u32 = 64;

/// How the large and huge context crops are sized (the paper's table "Extension mechanism
/// impact").
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Extension {
    /// The mask's box scaled by `scale_large` and `scale_huge`.
    #[default]
    MaskSize,
    /// The smallest scaling of the mask's box that covers its neighbouring masks (large) and
    /// also their neighbours (huge); a mask without neighbours falls back to the scales.
    NeighborCoverage,
}

/// Crop scales and combination weights. Defaults: the paper's scales (2.5, 4, 3); weights
/// with the tight box as the unit term, as in the appendix's form `E_s + a_h E_h + a_l E_l -
/// a_o E_hide + a_m E_mask` (see docs/models.md for why these values).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize, ParamDocs)]
#[serde(default)]
pub struct ContextParams {
    /// scale of the large-context box about the mask box's centre (paper: 2.5)
    pub scale_large: f64,
    /// scale of the huge-context box (paper: 4)
    pub scale_huge: f64,
    /// scale of the surroundings box, mask blacked out (paper: 3)
    pub scale_sur: f64,
    /// weight of the mask-only crop
    pub w_mask: f32,
    /// weight of the tight-box crop (the unit term of the paper's appendix)
    pub w_bbox: f32,
    /// weight of the large-context crop
    pub w_large: f32,
    /// weight of the huge-context crop
    pub w_huge: f32,
    /// weight of the surroundings crop, subtracted
    pub w_sur: f32,
    /// how the large and huge crops are sized: `mask_size` (the mask's box times scale_large and
    /// scale_huge) or `neighbor_coverage` (the smallest scaling that covers the neighbouring
    /// masks of the frame, and for huge also their neighbours; the scales where a mask has none)
    pub extension: Extension,
    /// neighbor_coverage: masks are neighbours when their pixels come within this many pixels
    /// of each other (Chebyshev distance; masks sharing an edge need at least 1)
    pub neighbor_dilation: u32,
}

impl Default for ContextParams {
    fn default() -> Self {
        Self {
            scale_large: 2.5,
            scale_huge: 4.0,
            scale_sur: 3.0,
            w_mask: 1.0,
            w_bbox: 1.0,
            w_large: 0.75,
            w_huge: 0.5,
            w_sur: 0.25,
            extension: Extension::MaskSize,
            neighbor_dilation: 2,
        }
    }
}

impl ContextParams {
    /// Scales of at least 1, weights of at least 0, and one positive weight to add.
    pub fn check(&self, problems: &mut Vec<ParamProblem>) {
        for (name, scale) in [
            ("scale_large", self.scale_large),
            ("scale_huge", self.scale_huge),
            ("scale_sur", self.scale_sur),
        ] {
            if !scale.is_finite() || scale < 1.0 {
                problems.push(ParamProblem::new(
                    name,
                    format!("{name} must be at least 1 (a box scaled about its centre)"),
                ));
            }
        }
        for (name, weight) in [
            ("w_mask", self.w_mask),
            ("w_bbox", self.w_bbox),
            ("w_large", self.w_large),
            ("w_huge", self.w_huge),
            ("w_sur", self.w_sur),
        ] {
            require_non_negative(problems, name, weight as f64);
        }
        if self.neighbor_dilation > MAX_NEIGHBOR_DILATION {
            problems.push(ParamProblem::new(
                "neighbor_dilation",
                format!(
                    "{} pixels is not a small dilation; at most {MAX_NEIGHBOR_DILATION}",
                    self.neighbor_dilation
                ),
            ));
        }
        if self.w_mask + self.w_bbox + self.w_large + self.w_huge <= 0.0 {
            problems.push(ParamProblem::new(
                "w_bbox",
                "at least one of w_mask, w_bbox, w_large, w_huge must be positive",
            ));
        }
    }

    /// The weight of each crop, by [`CropKind::ALL`] order (`sur` positive: it is subtracted).
    pub fn weights(&self) -> [f32; 5] {
        [
            self.w_mask,
            self.w_bbox,
            self.w_large,
            self.w_huge,
            self.w_sur,
        ]
    }

    /// The five crop boxes of a mask in a `width` x `height` frame, the large and huge ones
    /// scaled by `large` and `huge`.
    fn boxes_scaled(
        &self,
        mask_box: BBox2,
        (large, huge): (f64, f64),
        width: u32,
        height: u32,
    ) -> [BBox2; 5] {
        [
            mask_box,
            mask_box,
            scale_box(mask_box, large, width, height),
            scale_box(mask_box, huge, width, height),
            scale_box(mask_box, self.scale_sur, width, height),
        ]
    }

    /// The five crop boxes of a mask by its own size (`extension: mask_size`).
    pub fn boxes(&self, mask_box: BBox2, width: u32, height: u32) -> [BBox2; 5] {
        self.boxes_scaled(mask_box, (self.scale_large, self.scale_huge), width, height)
    }

    /// The five crop boxes of every mask of a frame, by `extension`.
    pub fn frame_boxes(&self, masks: &[&Mask], width: u32, height: u32) -> Vec<[BBox2; 5]> {
        match self.extension {
            Extension::MaskSize => masks
                .iter()
                .map(|m| self.boxes(m.bbox, width, height))
                .collect(),
            Extension::NeighborCoverage => {
                let sets = neighbour_sets(masks, self.neighbor_dilation);
                masks
                    .iter()
                    .enumerate()
                    .map(|(index, mask)| {
                        let boxes_of = |indices: &[usize]| -> Vec<BBox2> {
                            indices.iter().map(|&i| masks[i].bbox).collect()
                        };
                        let large = covering_ratio(mask.bbox, boxes_of(&sets[index]));
                        let huge = covering_ratio(mask.bbox, boxes_of(&second_ring(&sets, index)));
                        let scales = match (large, huge) {
                            (Some(large), Some(huge)) => (large, huge),
                            _ => (self.scale_large, self.scale_huge),
                        };
                        self.boxes_scaled(mask.bbox, scales, width, height)
                    })
                    .collect()
            }
        }
    }
}

/// `sum_k w_k e_k` with the `sur` term subtracted, L2-normalised; `crop_embeddings` in
/// [`CropKind::ALL`] order.
pub fn combine(crop_embeddings: &[Vec<f32>], weights: [f32; 5]) -> Vec<f32> {
    let dim = crop_embeddings.first().map_or(0, Vec::len);
    let mut combined = vec![0.0f32; dim];
    for (kind_index, embedding) in crop_embeddings.iter().enumerate() {
        let sign = if CropKind::ALL[kind_index] == CropKind::Sur {
            -1.0
        } else {
            1.0
        };
        let weight = sign * weights[kind_index];
        for (sum, value) in combined.iter_mut().zip(embedding) {
            *sum += weight * value;
        }
    }
    l2_normalise(&mut combined);
    combined
}

/// Which crops an embedder takes of each mask.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum CropSet {
    /// The paper's five crops.
    Context(ContextParams),
    /// The masked tight box alone (`crop_embedder/mask_clip` with `encoder: clip`).
    MaskOnly,
}

/// One mask's embedding with the crops it came from.
#[derive(Clone, Debug, PartialEq)]
pub struct MaskEmbedding {
    pub crops: Vec<(CropKind, BBox2)>,
    /// Unit vectors, one per crop.
    pub crop_embeddings: Vec<Vec<f32>>,
    /// The combined unit embedding.
    pub embedding: Vec<f32>,
}

/// Embeds the masks of a frame with a CLIP image encoder.
pub struct ContextEmbedder {
    pub encoder: ClipImageEncoder,
    pub crop_set: CropSet,
}

impl ContextEmbedder {
    /// The crops of each mask of a frame.
    fn crops_of(&self, masks: &[&Mask], width: u32, height: u32) -> Vec<Vec<(CropKind, BBox2)>> {
        match self.crop_set {
            CropSet::Context(params) => params
                .frame_boxes(masks, width, height)
                .into_iter()
                .map(|boxes| CropKind::ALL.into_iter().zip(boxes).collect())
                .collect(),
            CropSet::MaskOnly => masks
                .iter()
                .map(|mask| vec![(CropKind::Mask, mask.bbox)])
                .collect(),
        }
    }

    /// One embedding per mask of a row-major RGB frame; all crops of the frame go through the
    /// encoder in batches.
    pub fn embed(
        &mut self,
        rgb: &[u8],
        width: u32,
        height: u32,
        masks: &[&Mask],
    ) -> Result<Vec<MaskEmbedding>, ModelError> {
        check_rgb_len(rgb, width, height)?;
        let crop_len = self.encoder.crop_len();
        for mask in masks {
            check_mask(mask, width, height)?;
        }
        let boxes = self.crops_of(masks, width, height);
        let mut pixels = Vec::new();
        for (mask, crops) in masks.iter().zip(&boxes) {
            for (kind, bbox) in crops {
                let start = pixels.len();
                pixels.resize(start + crop_len, 0.0);
                self.encoder.preprocess_region(
                    rgb,
                    width,
                    *bbox,
                    mask,
                    kind.zeroing(),
                    &mut pixels[start..],
                );
            }
        }
        let count = pixels.len() / crop_len.max(1);
        let mut embeddings = self.encoder.embed_preprocessed(&pixels, count)?.into_iter();
        let weights = match self.crop_set {
            CropSet::Context(params) => params.weights(),
            CropSet::MaskOnly => [1.0, 0.0, 0.0, 0.0, 0.0],
        };
        Ok(boxes
            .into_iter()
            .map(|crops| {
                let crop_embeddings: Vec<Vec<f32>> =
                    embeddings.by_ref().take(crops.len()).collect();
                let embedding = combine(&crop_embeddings, weights);
                MaskEmbedding {
                    crops,
                    crop_embeddings,
                    embedding,
                }
            })
            .collect())
    }
}

/// `rgb` holds exactly `width` x `height` RGB pixels (sizes come from input: no overflow).
pub(crate) fn check_rgb_len(rgb: &[u8], width: u32, height: u32) -> Result<(), ModelError> {
    let expected = (width as usize)
        .checked_mul(height as usize)
        .and_then(|n| n.checked_mul(3));
    if expected == Some(rgb.len()) {
        return Ok(());
    }
    let expected =
        expected.map_or_else(|| "more than fits in memory".to_string(), |n| n.to_string());
    Err(ModelError::Input(format!(
        "the image has {} bytes, expected {expected} for {width}x{height} RGB",
        rgb.len()
    )))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn problems(params: ContextParams) -> Vec<String> {
        let mut problems = Vec::new();
        params.check(&mut problems);
        problems.into_iter().filter_map(|p| p.param).collect()
    }

    #[test]
    fn crop_settings_need_scales_of_at_least_one_and_weights_of_at_least_zero() {
        assert!(problems(ContextParams::default()).is_empty());
        let huge_dilation = ContextParams {
            neighbor_dilation: MAX_NEIGHBOR_DILATION + 1,
            ..ContextParams::default()
        };
        assert_eq!(problems(huge_dilation), ["neighbor_dilation"]);
        let shrunk = ContextParams {
            scale_large: 0.5,
            scale_sur: f64::NAN,
            ..ContextParams::default()
        };
        assert_eq!(problems(shrunk), ["scale_large", "scale_sur"]);
        let negative = ContextParams {
            w_huge: -0.1,
            ..ContextParams::default()
        };
        assert_eq!(problems(negative), ["w_huge"]);
        // Only the subtracted crop left: nothing to add, named at the unit term.
        let nothing_added = ContextParams {
            w_mask: 0.0,
            w_bbox: 0.0,
            w_large: 0.0,
            w_huge: 0.0,
            ..ContextParams::default()
        };
        assert_eq!(problems(nothing_added), ["w_bbox"]);
    }

    #[test]
    fn image_sizes_are_checked_without_overflow() {
        assert!(check_rgb_len(&[0; 12], 2, 2).is_ok());
        let error = check_rgb_len(&[0; 11], 2, 2).unwrap_err().to_string();
        assert!(error.contains("11 bytes, expected 12 for 2x2"), "{error}");
        // u32::MAX x u32::MAX x 3 overflows even 64-bit sizes: an error, not a panic or a wrap.
        let error = check_rgb_len(&[0; 12], u32::MAX, u32::MAX)
            .unwrap_err()
            .to_string();
        assert!(error.contains("more than fits in memory"), "{error}");
    }

    #[test]
    fn combination_by_hand() {
        // Unit axes e0..e4 in R^5: e = 1 e0 + 2 e1 + 3 e2 + 4 e3 - 5 e4, norm sqrt(55).
        let crops: Vec<Vec<f32>> = (0..5)
            .map(|i| (0..5).map(|j| if i == j { 1.0 } else { 0.0 }).collect())
            .collect();
        let combined = combine(&crops, [1.0, 2.0, 3.0, 4.0, 5.0]);
        let norm = 55f32.sqrt();
        let expected = [1.0 / norm, 2.0 / norm, 3.0 / norm, 4.0 / norm, -5.0 / norm];
        for (value, expected) in combined.iter().zip(expected) {
            assert!((value - expected).abs() < 1e-6, "{combined:?}");
        }
    }

    fn rect(x0: u32, y0: u32, x1: u32, y1: u32) -> Mask {
        let pixels: Vec<(u32, u32)> = (y0..y1)
            .flat_map(|y| (x0..x1).map(move |x| (x, y)))
            .collect();
        Mask::from_pixels(&pixels, 1.0, 1).expect("non-empty")
    }

    fn bbox(x0: u32, y0: u32, x1: u32, y1: u32) -> BBox2 {
        BBox2 { x0, y0, x1, y1 }
    }

    #[test]
    fn neighbor_coverage_boxes_by_hand() {
        // A 100 x 80 frame. A = [40, 50) x [30, 36); B to its right shares A's edge; C shares
        // B's right edge (rows 38..40 meet); D is alone in the corner.
        let a = rect(40, 30, 50, 36);
        let b = rect(50, 30, 60, 40);
        let c = rect(60, 38, 70, 44);
        let d = rect(0, 0, 5, 5);
        let params = ContextParams {
            extension: Extension::NeighborCoverage,
            neighbor_dilation: 1,
            ..ContextParams::default()
        };
        let boxes = params.frame_boxes(&[&a, &b, &c, &d], 100, 80);
        // A: centre (45, 33), half sizes 5 x 3. Large covers B (x to 60: 15 / 5 = 3; y to
        // 40: 7 / 3 = 2.33): ratio 3 -> half sizes 15 x 9 -> [30, 60) x [24, 42).
        assert_eq!(boxes[0][2], bbox(30, 24, 60, 42));
        // Huge also covers B's neighbour C (x to 70: 25 / 5 = 5; y to 44: 11 / 3 = 3.67):
        // ratio 5 -> half sizes 25 x 15 -> [20, 70) x [18, 48).
        assert_eq!(boxes[0][3], bbox(20, 18, 70, 48));
        // The tight crops and the surroundings crop do not change.
        assert_eq!(boxes[0][0], a.bbox);
        assert_eq!(boxes[0][4], params.boxes(a.bbox, 100, 80)[4]);
        // B: centre (55, 35), half 5 x 5; neighbours A and C: A's x0 40 -> 15 / 5 = 3, C's
        // y1 44 -> 9 / 5 = 1.8, C's x1 70 -> 3: ratio 3 -> [40, 70) x [20, 50); its second
        // ring is the same masks: huge = large.
        assert_eq!(boxes[1][2], bbox(40, 20, 70, 50));
        assert_eq!(boxes[1][3], bbox(40, 20, 70, 50));
        // D has no neighbour: the mask-size scales 2.5 and 4 (clipped at the frame's corner).
        assert_eq!(boxes[3], params.boxes(d.bbox, 100, 80));
        assert_eq!(boxes[3][2], bbox(0, 0, 9, 9));
        // At dilation 0 masks that share an edge do not touch: every mask falls back.
        let apart = ContextParams {
            neighbor_dilation: 0,
            ..params
        };
        let boxes = apart.frame_boxes(&[&a, &b, &c, &d], 100, 80);
        assert_eq!(boxes[0], params.boxes(a.bbox, 100, 80));
        // mask_size ignores the neighbours.
        let own = ContextParams::default().frame_boxes(&[&a, &b], 100, 80);
        assert_eq!(own[0], ContextParams::default().boxes(a.bbox, 100, 80));
    }

    #[test]
    fn default_boxes_use_the_paper_scales() {
        let params = ContextParams::default();
        let mask_box = BBox2 {
            x0: 40,
            y0: 30,
            x1: 50,
            y1: 36,
        };
        let boxes = params.boxes(mask_box, 100, 80);
        assert_eq!(boxes[0], mask_box);
        assert_eq!(boxes[1], mask_box);
        assert_eq!(
            boxes[2],
            BBox2 {
                x0: 32,
                y0: 25,
                x1: 58,
                y1: 41
            }
        );
        assert_eq!(
            boxes[3],
            BBox2 {
                x0: 25,
                y0: 21,
                x1: 65,
                y1: 45
            }
        );
        assert_eq!(
            boxes[4],
            BBox2 {
                x0: 30,
                y0: 24,
                x1: 60,
                y1: 42
            }
        );
    }
}
