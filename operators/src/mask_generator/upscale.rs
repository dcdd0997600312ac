//! From a decoder's low-resolution mask logits to logits at the frame's size, the way SAM and
//! Semantic-SAM do it: bilinear interpolation (PyTorch's `F.interpolate(mode="bilinear",
//! align_corners=False)`, no antialiasing) to the encoder's padded input size, a crop to the
//! part of it the resized image covers, and (when the frame was resized for the encoder) a
//! second bilinear interpolation to the frame's size. Only the pixels of the crop are computed.

use core3d_api::OperatorError;

/// One output coordinate's two source samples and their weights.
#[derive(Clone, Copy, Debug, PartialEq)]
struct Tap {
    first: usize,
    second: usize,
    first_weight: f32,
    second_weight: f32,
}

/// PyTorch's linear interpolation weights (`area_pixel_compute_source_index` with
/// `align_corners=False`): output `i` samples the input at `(i + 0.5) * in / out - 0.5`,
/// clamped at 0; the right neighbour is the last sample at the edge.
fn taps(input: usize, output: usize, count: usize) -> Vec<Tap> {
    let scale = input as f32 / output as f32;
    (0..count)
        .map(|i| {
            let source = (scale * (i as f32 + 0.5) - 0.5).max(0.0);
            let first = (source.floor() as usize).min(input - 1);
            let lambda = (source - first as f32).clamp(0.0, 1.0);
            let second = if first < input - 1 { first + 1 } else { first };
            Tap {
                first,
                second,
                first_weight: 1.0 - lambda,
                second_weight: lambda,
            }
        })
        .collect()
}

/// A bilinear resize of `[in_h][in_w]` planes to the top-left `[count_h][count_w]` pixels of
/// a `[out_h][out_w]` resize, done row pass then column pass (the same products and sums as
/// PyTorch's 2D kernel: `(a w0 + b w1) h0 + (c w0 + d w1) h1`).
#[derive(Clone, Debug, PartialEq)]
struct Resize {
    in_width: usize,
    in_height: usize,
    columns: Vec<Tap>,
    rows: Vec<Tap>,
}

impl Resize {
    fn new(input: (usize, usize), output: (usize, usize), kept: (usize, usize)) -> Self {
        Self {
            in_width: input.0,
            in_height: input.1,
            columns: taps(input.0, output.0, kept.0),
            rows: taps(input.1, output.1, kept.1),
        }
    }

    fn out_len(&self) -> usize {
        self.columns.len() * self.rows.len()
    }

    /// `scratch` holds the row pass: `in_height` rows of the output's width.
    fn apply(&self, plane: &[f32], scratch: &mut Vec<f32>, out: &mut Vec<f32>) {
        let width = self.columns.len();
        scratch.clear();
        for row in plane.chunks_exact(self.in_width) {
            scratch.extend(
                self.columns
                    .iter()
                    .map(|t| row[t.first] * t.first_weight + row[t.second] * t.second_weight),
            );
        }
        out.clear();
        for tap in &self.rows {
            let first = &scratch[tap.first * width..(tap.first + 1) * width];
            let second = &scratch[tap.second * width..(tap.second + 1) * width];
            out.extend(
                first
                    .iter()
                    .zip(second)
                    .map(|(a, b)| a * tap.first_weight + b * tap.second_weight),
            );
        }
    }
}

/// The sizes of one decoder's logits on the way to the frame, `(width, height)` each.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct UpscaleSizes {
    /// The decoder's mask logits.
    pub low: (usize, usize),
    /// The encoder's padded input, which the logits are first interpolated to.
    pub padded: (usize, usize),
    /// The resized image inside the padded input (top-left).
    pub image: (usize, usize),
    /// The frame the masks are for.
    pub frame: (usize, usize),
}

/// Low-resolution logits to frame-size logits; see the module doc.
#[derive(Clone, Debug, PartialEq)]
pub struct Upscale {
    sizes: UpscaleSizes,
    to_image: Resize,
    /// `None` when the frame is the resized image (no second interpolation).
    to_frame: Option<Resize>,
}

impl Upscale {
    pub fn new(sizes: UpscaleSizes) -> Result<Self, OperatorError> {
        let UpscaleSizes {
            low,
            padded,
            image,
            frame,
        } = sizes;
        let empty = |(w, h): (usize, usize)| w == 0 || h == 0;
        if empty(low) || empty(padded) || empty(image) || empty(frame) {
            return Err(OperatorError::invalid(format!(
                "cannot upscale masks with an empty size: {sizes:?}"
            )));
        }
        if image.0 > padded.0 || image.1 > padded.1 {
            return Err(OperatorError::invalid(format!(
                "the resized image {}x{} does not fit in the padded input {}x{}",
                image.0, image.1, padded.0, padded.1
            )));
        }
        let to_image = Resize::new(low, padded, image);
        let to_frame = (image != frame).then(|| Resize::new(image, frame, frame));
        Ok(Self {
            sizes,
            to_image,
            to_frame,
        })
    }

    pub fn sizes(&self) -> UpscaleSizes {
        self.sizes
    }

    /// The frame-size logits of one low-resolution plane, into `out`.
    pub fn apply(&self, low: &[f32], scratch: &mut UpscaleScratch, out: &mut Vec<f32>) {
        debug_assert_eq!(low.len(), self.sizes.low.0 * self.sizes.low.1);
        match &self.to_frame {
            None => self.to_image.apply(low, &mut scratch.rows, out),
            Some(to_frame) => {
                self.to_image
                    .apply(low, &mut scratch.rows, &mut scratch.image);
                debug_assert_eq!(scratch.image.len(), self.to_image.out_len());
                to_frame.apply(&scratch.image, &mut scratch.rows, out);
            }
        }
    }
}

/// Buffers [`Upscale::apply`] reuses from plane to plane.
#[derive(Debug, Default)]
pub struct UpscaleScratch {
    rows: Vec<f32>,
    image: Vec<f32>,
}

#[cfg(test)]
mod tests {
    use super::*;

    fn run(upscale: &Upscale, low: &[f32]) -> Vec<f32> {
        let mut out = Vec::new();
        upscale.apply(low, &mut UpscaleScratch::default(), &mut out);
        out
    }

    #[test]
    fn taps_follow_pytorch_half_pixel_sampling() {
        // 2 -> 4: scale 0.5; sources -0.25 (clamped to 0), 0.25, 0.75, 1.25 (edge: 1 and 1).
        let t = taps(2, 4, 4);
        let summary: Vec<(usize, usize, f32)> = t
            .iter()
            .map(|t| (t.first, t.second, t.second_weight))
            .collect();
        assert_eq!(
            summary,
            vec![(0, 1, 0.0), (0, 1, 0.25), (0, 1, 0.75), (1, 1, 0.25)]
        );
        // 3 -> 2: scale 1.5; sources 0.25, 1.75.
        let t = taps(3, 2, 2);
        assert_eq!((t[0].first, t[0].second_weight), (0, 0.25));
        assert_eq!((t[1].first, t[1].second_weight), (1, 0.75));
    }

    #[test]
    fn a_two_by_two_plane_to_four_by_four_by_hand() {
        // [[0, 4], [8, 12]] -> 4 x 4 (as F.interpolate(x, size=(4, 4), mode="bilinear")):
        // columns blend 0 and 4 with weights 0, .25, .75, 1 (last: edge) -> 0, 1, 3, 4;
        // rows likewise between the row 0 and row 1 results (+8 per unit).
        let upscale = Upscale::new(UpscaleSizes {
            low: (2, 2),
            padded: (4, 4),
            image: (4, 4),
            frame: (4, 4),
        })
        .expect("sizes");
        let out = run(&upscale, &[0.0, 4.0, 8.0, 12.0]);
        let row = |base: f32| [base, base + 1.0, base + 3.0, base + 4.0];
        let expected: Vec<f32> = [0.0, 2.0, 6.0, 8.0].into_iter().flat_map(row).collect();
        assert_eq!(out, expected);
    }

    #[test]
    fn the_crop_keeps_the_top_left_and_the_frame_resize_follows() {
        // Padded 4 x 4 of which the image is 3 x 2 (top-left); then to a 6 x 4 frame.
        let sizes = UpscaleSizes {
            low: (2, 2),
            padded: (4, 4),
            image: (3, 2),
            frame: (6, 4),
        };
        let upscale = Upscale::new(sizes).expect("sizes");
        let low = [0.0, 4.0, 8.0, 12.0];
        // The crop: rows 0..2, columns 0..3 of the 4 x 4 result above.
        let crop = [0.0, 1.0, 3.0, 2.0, 3.0, 5.0];
        let direct = Upscale::new(UpscaleSizes {
            low: (3, 2),
            padded: (6, 4),
            image: (6, 4),
            frame: (6, 4),
        })
        .expect("sizes");
        assert_eq!(run(&upscale, &low), run(&direct, &crop));
        // 3 -> 6 columns: sources -0.25 (0), 0.25, 0.75, 1.25, 1.75, 2.25 (edge) over
        // [0, 1, 3] -> 0, 0.25, 0.75, 1.5, 2.5, 3; row 0 of the frame is that.
        assert_eq!(&run(&upscale, &low)[..6], &[0.0, 0.25, 0.75, 1.5, 2.5, 3.0]);
        assert_eq!(run(&upscale, &low).len(), 24);
    }

    #[test]
    fn impossible_sizes_are_errors() {
        let sizes = UpscaleSizes {
            low: (2, 2),
            padded: (4, 4),
            image: (5, 2),
            frame: (5, 2),
        };
        assert!(Upscale::new(sizes)
            .unwrap_err()
            .to_string()
            .contains("does not fit"));
        let empty = UpscaleSizes {
            low: (0, 2),
            ..sizes
        };
        assert!(Upscale::new(empty).is_err());
    }
}
