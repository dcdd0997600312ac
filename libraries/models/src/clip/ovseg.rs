//! OvSeg's mask-adapted CLIP (facebookresearch/ov-seg, the `clip_masked_image` network of
//! `tools/export_ovseg.py`): the image encoder takes a region's crop and its mask (mask prompt
//! tuning). The crop is prepared as OvSeg's `MaskFormerClipAdapter._preprocess_image` does:
//! the mask's tight box (scaled by `crop_expand_ratio`, each side truncated), pixels outside the
//! mask filled with the CLIP mean colour, normalised on the 0..255 scale, then stretched to the
//! encoder's size with PyTorch's bicubic (a = -0.75, no antialiasing, borders clamped, aspect
//! not kept); the mask resized with PyTorch's legacy `nearest`. The arithmetic follows PyTorch's
//! x86-64 AVX2 CPU kernels, fused multiply-adds where they use them, so the inputs match
//! OvSeg's bit for bit (docs/models.md).

use super::encoders::l2_normalise;
use crate::error::ModelError;
use crate::manifest::{Manifest, NetworkSpec, Task};
use crate::session::{ModelSession, SessionConfig, TensorData, TensorInput};
use core3d_api::{BBox2, Mask};

/// PyTorch's cubic convolution constant.
const CUBIC_A: f64 = -0.75;

/// `((A + 2) x - (A + 3)) x x + 1` for |x| <= 1, as PyTorch computes it.
fn near(x: f32) -> f32 {
    (1.25f32.mul_add(x, -2.25) * x) * x + 1.0
}

/// `((A x - 5 A) x + 8 A) x - 4 A` for 1 < |x| < 2, as PyTorch computes it.
fn far(x: f32) -> f32 {
    ((-0.75f32).mul_add(x, 3.75)).mul_add(x, -6.0) * x + 3.0
}

/// One output coordinate's four source samples and weights.
#[derive(Clone, Copy, Debug, PartialEq)]
struct CubicTap {
    index: [usize; 4],
    weight: [f32; 4],
}

/// PyTorch's bicubic taps from `input` samples to `output` (align_corners=False).
fn cubic_taps(input: usize, output: usize) -> Vec<CubicTap> {
    let scale = input as f32 / output as f32;
    let last = input as i64 - 1;
    (0..output)
        .map(|i| {
            let real = scale.mul_add(i as f32 + 0.5, -0.5);
            let first = (real.floor() as i64).min(last);
            let t = (real - first as f32).clamp(0.0, 1.0);
            let index = [-1, 0, 1, 2].map(|j| (first + j).clamp(0, last) as usize);
            CubicTap {
                index,
                weight: [far(t + 1.0), near(t), near(1.0 - t), far((1.0 - t) + 1.0)],
            }
        })
        .collect()
}

/// PyTorch's 4-tap sum, in its order and with its fused multiply-adds.
fn sum4(v: [f32; 4], w: [f32; 4]) -> f32 {
    v[3].mul_add(w[3], v[2].mul_add(w[2], v[0].mul_add(w[0], v[1] * w[1])))
}

/// PyTorch's legacy `nearest` source index: `min(floor(i * (in / out)), in - 1)`.
fn nearest_index(input: usize, output: usize) -> Vec<usize> {
    let scale = input as f32 / output as f32;
    (0..output)
        .map(|i| ((i as f32 * scale).floor() as usize).min(input - 1))
        .collect()
}

/// OvSeg's preprocessing constants, from the network's manifest entry.
#[derive(Clone, Debug, PartialEq)]
pub struct OvsegPreprocess {
    /// `[height, width]` of the encoder's input.
    pub resolution: [u32; 2],
    /// The fill outside the mask on the 0..255 scale (`float32(255 * mean)`, taken in f64).
    pub fill: [f32; 3],
    /// `float32(mean) * 255` and `float32(std) * 255`, float32 products.
    pub mean255: [f32; 3],
    pub std255: [f32; 3],
    /// OvSeg's `MASK_EXPAND_RATIO` (1: the tight box).
    pub expand_ratio: f32,
}

impl OvsegPreprocess {
    pub fn from_spec(manifest: &Manifest, spec: &NetworkSpec) -> Result<Self, ModelError> {
        let field = |name: &str| format!("networks[{}].{name}", spec.task);
        let missing = |name: &str| {
            ModelError::field(
                &manifest.file,
                field(name),
                format!("needed by OvSeg's preprocessing ({name})"),
            )
        };
        let resolution = spec.resolution.ok_or_else(|| missing("resolution"))?;
        let mean = spec.mean.ok_or_else(|| missing("mean"))?;
        let std = spec.std.ok_or_else(|| missing("std"))?;
        let fill: [f32; 3] = spec
            .extra
            .get("mask_fill")
            .map(|v| serde_json::from_value(v.clone()))
            .transpose()
            .map_err(|e| {
                ModelError::field(&manifest.file, field("extra.mask_fill"), e.to_string())
            })?
            .ok_or_else(|| missing("extra.mask_fill"))?;
        let expand_ratio = match spec.extra.get("crop_expand_ratio") {
            None => 1.0,
            Some(value) => value.as_f64().filter(|r| *r >= 1.0).ok_or_else(|| {
                ModelError::field(
                    &manifest.file,
                    field("extra.crop_expand_ratio"),
                    format!("{value} is not a ratio of at least 1"),
                )
            })? as f32,
        };
        if let Some(a) = spec
            .extra
            .get("resize")
            .and_then(|r| r.get("cubic_a"))
            .and_then(|a| a.as_f64())
        {
            if a != CUBIC_A {
                return Err(ModelError::field(
                    &manifest.file,
                    field("extra.resize.cubic_a"),
                    format!("core3d reproduces PyTorch's bicubic (a = {CUBIC_A}), not a = {a}"),
                ));
            }
        }
        Ok(Self {
            resolution,
            fill,
            mean255: mean.map(|m| m * 255.0),
            std255: std.map(|s| s * 255.0),
            expand_ratio,
        })
    }

    /// The crop box of a mask: its tight box scaled about the centre, each side truncated
    /// toward 0, clamped to the frame (OvSeg's `expand_box` and `crop_with_mask`).
    pub fn crop_box(&self, mask: &Mask, width: u32, height: u32) -> BBox2 {
        let b = mask.bbox;
        let (x0, y0, x1, y1) = (b.x0 as f32, b.y0 as f32, b.x1 as f32, b.y1 as f32);
        let (cx, cy) = (0.5 * (x0 + x1), 0.5 * (y0 + y1));
        let (w, h) = ((x1 - x0) * self.expand_ratio, (y1 - y0) * self.expand_ratio);
        let side = |v: f32, limit: u32| (v.trunc().max(0.0) as u32).min(limit);
        BBox2 {
            x0: side(cx - 0.5 * w, width),
            y0: side(cy - 0.5 * h, height),
            x1: side(cx + 0.5 * w, width),
            y1: side(cy + 0.5 * h, height),
        }
    }

    /// Values of one crop (`3 x H x W`) and of its mask (`H x W`).
    pub fn crop_len(&self) -> (usize, usize) {
        let plane = self.resolution[0] as usize * self.resolution[1] as usize;
        (3 * plane, plane)
    }

    /// The encoder's two inputs for `mask` in a row-major RGB frame `width` pixels wide:
    /// `pixels` (CHW) and `mask_out` (1 inside, 0 outside).
    pub fn inputs(
        &self,
        rgb: &[u8],
        width: u32,
        height: u32,
        mask: &Mask,
        pixels: &mut [f32],
        mask_out: &mut [f32],
    ) {
        let bbox = self.crop_box(mask, width, height);
        let (w, h) = (bbox.width().max(1) as usize, bbox.height().max(1) as usize);
        let [out_h, out_w] = self.resolution.map(|v| v as usize);
        let inside = |x: usize, y: usize| mask.contains(bbox.x0 + x as u32, bbox.y0 + y as u32);
        // Filled and normalised crop, CHW, on the crop's own size.
        let mut crop = vec![0.0f32; 3 * w * h];
        for y in 0..h {
            for x in 0..w {
                let at = ((bbox.y0 as usize + y) * width as usize + bbox.x0 as usize + x) * 3;
                let fg = inside(x, y);
                for c in 0..3 {
                    let value = if fg {
                        f32::from(rgb[at + c])
                    } else {
                        self.fill[c]
                    };
                    crop[c * w * h + y * w + x] = (value - self.mean255[c]) / self.std255[c];
                }
            }
        }
        let (columns, rows) = (cubic_taps(w, out_w), cubic_taps(h, out_h));
        let mut across = vec![0.0f32; h * out_w];
        for c in 0..3 {
            let plane = &crop[c * w * h..(c + 1) * w * h];
            for y in 0..h {
                let row = &plane[y * w..(y + 1) * w];
                for (ox, tap) in columns.iter().enumerate() {
                    across[y * out_w + ox] = sum4(tap.index.map(|i| row[i]), tap.weight);
                }
            }
            let out = &mut pixels[c * out_h * out_w..(c + 1) * out_h * out_w];
            for (oy, tap) in rows.iter().enumerate() {
                for ox in 0..out_w {
                    out[oy * out_w + ox] =
                        sum4(tap.index.map(|i| across[i * out_w + ox]), tap.weight);
                }
            }
        }
        let (mask_columns, mask_rows) = (nearest_index(w, out_w), nearest_index(h, out_h));
        for (oy, &y) in mask_rows.iter().enumerate() {
            for (ox, &x) in mask_columns.iter().enumerate() {
                mask_out[oy * out_w + ox] = if inside(x, y) { 1.0 } else { 0.0 };
            }
        }
    }
}

/// The `clip_masked_image` network with OvSeg's preprocessing: one unit embedding per mask.
pub struct OvsegImageEncoder {
    session: ModelSession,
    preprocess: OvsegPreprocess,
    dim: usize,
    batch_size: usize,
}

impl OvsegImageEncoder {
    pub fn open(
        manifest: &Manifest,
        config: &SessionConfig,
        batch_size: usize,
    ) -> Result<Self, ModelError> {
        let spec = manifest.network(Task::ClipMaskedImage)?;
        let preprocess = OvsegPreprocess::from_spec(manifest, spec)?;
        let dim = spec.embedding_dim.ok_or_else(|| {
            ModelError::field(
                &manifest.file,
                "embedding_dim",
                "missing for clip_masked_image",
            )
        })?;
        let session = ModelSession::open(manifest, Task::ClipMaskedImage, config)?;
        Ok(Self {
            session,
            preprocess,
            dim,
            batch_size: batch_size.max(1),
        })
    }

    pub fn dim(&self) -> usize {
        self.dim
    }

    pub fn model_name(&self) -> &str {
        self.session.model_name()
    }

    /// One L2-normalised embedding per mask of a row-major RGB frame, in batches.
    pub fn embed(
        &mut self,
        rgb: &[u8],
        width: u32,
        height: u32,
        masks: &[&Mask],
    ) -> Result<Vec<Vec<f32>>, ModelError> {
        super::context::check_rgb_len(rgb, width, height)?;
        for mask in masks {
            super::crops::check_mask(mask, width, height)?;
        }
        let (pixel_len, mask_len) = self.preprocess.crop_len();
        let [out_h, out_w] = self.preprocess.resolution.map(|v| v as usize);
        let mut embeddings = Vec::with_capacity(masks.len());
        for batch in masks.chunks(self.batch_size) {
            let n = batch.len();
            let mut pixels = vec![0.0f32; n * pixel_len];
            let mut mask_input = vec![0.0f32; n * mask_len];
            for ((mask, slot), mask_slot) in batch
                .iter()
                .zip(pixels.chunks_exact_mut(pixel_len))
                .zip(mask_input.chunks_exact_mut(mask_len))
            {
                self.preprocess
                    .inputs(rgb, width, height, mask, slot, mask_slot);
            }
            let outputs = self.session.run(&[
                TensorInput {
                    shape: &[n, 3, out_h, out_w],
                    data: TensorData::F32(&pixels),
                },
                TensorInput {
                    shape: &[n, 1, out_h, out_w],
                    data: TensorData::F32(&mask_input),
                },
            ])?;
            let values = outputs
                .first()
                .ok_or_else(|| ModelError::Input("the OvSeg encoder returned nothing".into()))?
                .f32()?;
            if values.len() != n * self.dim {
                return Err(ModelError::Run {
                    path: self.session.path().to_path_buf(),
                    message: format!(
                        "{} values for {n} crops of dimension {}",
                        values.len(),
                        self.dim
                    ),
                });
            }
            for row in values.chunks_exact(self.dim) {
                let mut embedding = row.to_vec();
                l2_normalise(&mut embedding);
                embeddings.push(embedding);
            }
        }
        Ok(embeddings)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn cubic_weights_by_hand() {
        // At t = 0 the kernel is [0, 1, 0, 0]: the same size is the identity.
        assert_eq!(
            [far(1.0), near(0.0), near(1.0), far(2.0)],
            [0.0, 1.0, 0.0, 0.0]
        );
        let same = cubic_taps(3, 3);
        assert_eq!(same[1].index, [0, 1, 2, 2]);
        assert_eq!(same[1].weight, [0.0, 1.0, 0.0, 0.0]);
        // 2 -> 4: output 0 samples at -0.25 (first sample -1, t = 0.75), all indices clamped
        // to [0, 1]: far(1.75), near(0.75), near(0.25), far(1.25), each exact in binary:
        // -0.03515625, 0.26171875, 0.87890625, -0.10546875 (sum 1).
        let up = cubic_taps(2, 4);
        assert_eq!(up[0].index, [0, 0, 0, 1]);
        assert_eq!(
            up[0].weight,
            [-0.03515625, 0.26171875, 0.87890625, -0.10546875]
        );
        // Output 3 samples at 1.25: first 1 (the last), t = 0.25, indices [0, 1, 1, 1].
        assert_eq!(up[3].index, [0, 1, 1, 1]);
        assert_eq!(
            up[3].weight,
            [-0.10546875, 0.87890625, 0.26171875, -0.03515625]
        );
    }

    #[test]
    fn nearest_takes_the_floor_of_the_scaled_index() {
        // 3 -> 4: scale 0.75: 0, 0.75, 1.5, 2.25 -> 0, 0, 1, 2.
        assert_eq!(nearest_index(3, 4), vec![0, 0, 1, 2]);
        // 5 -> 2: scale 2.5: 0, 2.5 -> 0, 2.
        assert_eq!(nearest_index(5, 2), vec![0, 2]);
    }

    fn preprocess(resolution: [u32; 2]) -> OvsegPreprocess {
        OvsegPreprocess {
            resolution,
            fill: [100.0, 50.0, 0.0],
            mean255: [100.0, 50.0, 10.0],
            std255: [50.0, 25.0, 5.0],
            expand_ratio: 1.0,
        }
    }

    #[test]
    fn the_crop_is_filled_normalised_and_stretched() {
        // A 4 x 2 frame; the mask is pixel (1, 0) and (2, 0): its box is [1, 3) x [0, 1).
        let mut rgb = vec![0u8; 4 * 2 * 3];
        rgb[3..6].copy_from_slice(&[200, 100, 20]);
        rgb[6..9].copy_from_slice(&[150, 75, 15]);
        let mask = Mask::from_pixels(&[(1, 0), (2, 0)], 1.0, 1).expect("mask");
        let p = preprocess([1, 2]);
        assert_eq!(
            p.crop_box(&mask, 4, 2),
            BBox2 {
                x0: 1,
                y0: 0,
                x1: 3,
                y1: 1
            }
        );
        // Same size (1 x 2 into 1 x 2): the identity. Red (200 - 100) / 50 = 2, (150 - 100) /
        // 50 = 1; green 2, 1; blue (20 - 10) / 5 = 2, 1.
        let mut pixels = vec![0.0; 6];
        let mut mask_out = vec![0.0; 2];
        p.inputs(&rgb, 4, 2, &mask, &mut pixels, &mut mask_out);
        assert_eq!(pixels, vec![2.0, 1.0, 2.0, 1.0, 2.0, 1.0]);
        assert_eq!(mask_out, vec![1.0, 1.0]);
        // A mask with a hole: box [0, 3) x [0, 1), pixel (1, 0) outside: filled with `fill`,
        // normalised to (100 - 100) / 50 = 0 in red, 0 in green, (0 - 10) / 5 = -2 in blue.
        let holed = Mask::from_pixels(&[(0, 0), (2, 0)], 1.0, 1).expect("mask");
        let p = preprocess([1, 3]);
        let mut pixels = vec![0.0; 9];
        let mut mask_out = vec![0.0; 3];
        p.inputs(&rgb, 4, 2, &holed, &mut pixels, &mut mask_out);
        assert_eq!(pixels[1], 0.0);
        assert_eq!(pixels[4], 0.0);
        assert_eq!(pixels[7], -2.0);
        assert_eq!(mask_out, vec![1.0, 0.0, 1.0]);
    }

    #[test]
    fn an_expand_ratio_truncates_each_side_and_clamps() {
        // Box [2, 4) x [1, 2) of a 6 x 3 frame, ratio 2: centre (3, 1.5), size 4 x 2 ->
        // [1, 5) x [0.5 -> 0, 2.5 -> 2).
        let mask = Mask::from_pixels(&[(2, 1), (3, 1)], 1.0, 1).expect("mask");
        let p = OvsegPreprocess {
            expand_ratio: 2.0,
            ..preprocess([4, 4])
        };
        assert_eq!(
            p.crop_box(&mask, 6, 3),
            BBox2 {
                x0: 1,
                y0: 0,
                x1: 5,
                y1: 2
            }
        );
        // Ratio 5 reaches past the frame: clamped to [0, 6) x [0, 3).
        let wide = OvsegPreprocess {
            expand_ratio: 5.0,
            ..p
        };
        assert_eq!(
            wide.crop_box(&mask, 6, 3),
            BBox2 {
                x0: 0,
                y0: 0,
                x1: 6,
                y1: 3
            }
        );
    }
}
