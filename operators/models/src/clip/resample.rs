//! Bicubic resampling (Catmull-Rom, a = -0.5, the kernel of PIL's BICUBIC that CLIP's
//! preprocessing uses, with the support widened by the scale when shrinking) of a crop that is
//! zero-padded to a square, straight into normalised CHW floats. The padding is never
//! materialised: taps that fall on it contribute zero. Like Pillow's resize, the horizontal pass
//! is rounded to 8 bits before the vertical one, so the 8-bit result equals Pillow's
//! (tests/pillow_resize.rs).

/// Catmull-Rom cubic.
fn cubic(x: f32) -> f32 {
    let x = x.abs();
    if x < 1.0 {
        (1.5 * x - 2.5) * x * x + 1.0
    } else if x < 2.0 {
        ((-0.5 * x + 2.5) * x - 4.0) * x + 2.0
    } else {
        0.0
    }
}

/// For each output index: the first input index and the weights of the taps from there on,
/// over an input axis of `in_len` samples of which only `[valid_from, valid_to)` may be
/// non-zero. Weights are normalised over the whole (padded) axis, as a resize of the padded
/// image would do.
struct Taps {
    starts: Vec<usize>,
    offsets: Vec<usize>,
    weights: Vec<f32>,
}

impl Taps {
    fn new(in_len: usize, out_len: usize, valid_from: usize, valid_to: usize) -> Self {
        let scale = in_len as f32 / out_len as f32;
        let filter_scale = scale.max(1.0);
        let support = 2.0 * filter_scale;
        let mut starts = Vec::with_capacity(out_len);
        let mut offsets = Vec::with_capacity(out_len + 1);
        let mut weights = Vec::new();
        offsets.push(0);
        for out in 0..out_len {
            let centre = (out as f32 + 0.5) * scale;
            let lo = ((centre - support).floor().max(0.0) as usize).min(in_len);
            let hi = ((centre + support).ceil() as usize).min(in_len);
            let all: Vec<f32> = (lo..hi)
                .map(|i| cubic((i as f32 + 0.5 - centre) / filter_scale))
                .collect();
            let total: f32 = all.iter().sum();
            let norm = if total.abs() > f32::EPSILON {
                1.0 / total
            } else {
                0.0
            };
            let first = lo.max(valid_from).min(hi);
            let last = hi.min(valid_to).max(first);
            starts.push(first);
            weights.extend(all[first - lo..last - lo].iter().map(|w| w * norm));
            offsets.push(weights.len());
        }
        Self {
            starts,
            offsets,
            weights,
        }
    }

    fn of(&self, out: usize) -> (usize, &[f32]) {
        (
            self.starts[out],
            &self.weights[self.offsets[out]..self.offsets[out + 1]],
        )
    }
}

/// Resamples a `width` x `height` crop, read through `pixel(x, y)` (crop coordinates),
/// centred on a zero square of side max(width, height), to `[out_h, out_w]`, and writes
/// `(v/255 - mean)/std` per channel, CHW, into `out`.
pub fn resample_square_into(
    width: usize,
    height: usize,
    pixel: impl Fn(usize, usize) -> [u8; 3],
    resolution: [u32; 2],
    mean: [f32; 3],
    std: [f32; 3],
    out: &mut [f32],
) {
    let [out_h, out_w] = [resolution[0] as usize, resolution[1] as usize];
    let side = width.max(height);
    let left = (side - width) / 2;
    let top = (side - height) / 2;
    let columns = Taps::new(side, out_w, left, left + width);
    let rows = Taps::new(side, out_h, top, top + height);
    // Horizontal pass over the crop's own rows: `height` x `out_w` x 3.
    let mut horizontal = vec![0.0f32; height * out_w * 3];
    let mut row_pixels = vec![[0u8; 3]; width];
    for y in 0..height {
        for (x, slot) in row_pixels.iter_mut().enumerate() {
            *slot = pixel(x, y);
        }
        let row = &mut horizontal[y * out_w * 3..(y + 1) * out_w * 3];
        for ox in 0..out_w {
            let (start, weights) = columns.of(ox);
            let mut sum = [0.0f32; 3];
            for (k, w) in weights.iter().enumerate() {
                let p = row_pixels[start + k - left];
                sum[0] += w * p[0] as f32;
                sum[1] += w * p[1] as f32;
                sum[2] += w * p[2] as f32;
            }
            // Rounded to 8 bits between the passes, as Pillow's resize does.
            for (slot, value) in row[ox * 3..ox * 3 + 3].iter_mut().zip(sum) {
                *slot = value.round().clamp(0.0, 255.0);
            }
        }
    }
    let plane = out_h * out_w;
    let scale: [f32; 3] = std::array::from_fn(|c| 1.0 / (255.0 * std[c]));
    let offset: [f32; 3] = std::array::from_fn(|c| mean[c] / std[c]);
    for oy in 0..out_h {
        let (start, weights) = rows.of(oy);
        for ox in 0..out_w {
            let mut sum = [0.0f32; 3];
            for (k, w) in weights.iter().enumerate() {
                let at = ((start + k - top) * out_w + ox) * 3;
                sum[0] += w * horizontal[at];
                sum[1] += w * horizontal[at + 1];
                sum[2] += w * horizontal[at + 2];
            }
            for c in 0..3 {
                // The 8-bit image a resize would produce, then normalised.
                let value = sum[c].round().clamp(0.0, 255.0);
                out[c * plane + oy * out_w + ox] = value * scale[c] - offset[c];
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn kernel_by_hand() {
        assert_eq!(cubic(0.0), 1.0);
        assert_eq!(cubic(1.0), 0.0);
        assert_eq!(cubic(2.0), 0.0);
        // x = 0.5: 1.5/8 - 2.5/4 + 1 = 0.5625; x = 1.5: -0.5*3.375 + 2.5*2.25 - 6 + 2 = -0.0625.
        assert!((cubic(0.5) - 0.5625).abs() < 1e-6);
        assert!((cubic(1.5) + 0.0625).abs() < 1e-6);
    }

    #[test]
    fn same_size_is_the_identity() {
        let pixel = |x: usize, y: usize| [(x * 40) as u8, (y * 50) as u8, 7];
        let mut out = vec![0.0; 3 * 16];
        resample_square_into(4, 4, pixel, [4, 4], [0.0; 3], [1.0; 3], &mut out);
        for y in 0..4 {
            for x in 0..4 {
                let expected = pixel(x, y);
                for c in 0..3 {
                    let got = out[c * 16 + y * 4 + x] * 255.0;
                    assert!(
                        (got - expected[c] as f32).abs() < 1e-3,
                        "({x},{y}) c{c}: {got}"
                    );
                }
            }
        }
    }

    #[test]
    fn uniform_square_stays_uniform_and_padding_is_zero() {
        let mut out = vec![0.0; 3 * 8 * 8];
        resample_square_into(
            20,
            20,
            |_, _| [100, 100, 100],
            [8, 8],
            [0.0; 3],
            [1.0; 3],
            &mut out,
        );
        assert!(out.iter().all(|v| (v * 255.0 - 100.0).abs() < 1e-3));
        // A 20x4 strip centred in a 20x20 square: the top and bottom rows of a 10x10 output
        // are padding, the middle rows carry the strip.
        let mut out = vec![0.0; 3 * 10 * 10];
        resample_square_into(
            20,
            4,
            |_, _| [200, 200, 200],
            [10, 10],
            [0.0; 3],
            [1.0; 3],
            &mut out,
        );
        assert_eq!(out[0], 0.0, "top-left is padding");
        assert!(
            out[..10].iter().all(|v| *v == 0.0),
            "the first output row is all padding"
        );
        // Output row 5 covers padded rows 8..12 (the strip) with taps reaching the padding.
        let middle = out[5 * 10 + 5] * 255.0;
        assert!(middle > 150.0 && middle <= 255.0, "{middle}");
    }
}
