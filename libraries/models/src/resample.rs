//! Pillow's resize (`Image.resize` with BILINEAR or BICUBIC), reproduced to the 8-bit value:
//! the filter's support widened by the scale when shrinking (antialiasing), Pillow's tap range
//! (`(int)(centre +- support + 0.5)`), its weights normalised in f64 and turned into 22-bit
//! fixed point rounded away from zero, each pass accumulated from one half in fixed point and
//! shifted down with 0..255 clamping, the horizontal pass first and rounded to 8 bits before
//! the vertical one. CLIP's crops (bicubic, zero-padded to a centred square) and SAM's
//! `ResizeLongestSide` (bilinear) both go through it (libraries/models/tests/it/pillow_resize.rs). A crop placed on
//! a zero canvas is never materialised: taps that fall on the canvas contribute zero.

/// Pillow's resampling filters used by the model preprocessing.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Filter {
    /// Triangle of support 1 (Pillow's BILINEAR; torchvision's resize of a PIL image).
    Bilinear,
    /// Catmull-Rom cubic, a = -0.5, support 2 (Pillow's BICUBIC; CLIP's preprocessing).
    Bicubic,
}

impl Filter {
    fn support(self) -> f64 {
        match self {
            Filter::Bilinear => 1.0,
            Filter::Bicubic => 2.0,
        }
    }

    fn weight(self, x: f64) -> f64 {
        let x = x.abs();
        match self {
            Filter::Bilinear => {
                if x < 1.0 {
                    1.0 - x
                } else {
                    0.0
                }
            }
            Filter::Bicubic => {
                if x < 1.0 {
                    (1.5 * x - 2.5) * x * x + 1.0
                } else if x < 2.0 {
                    ((-0.5 * x + 2.5) * x - 4.0) * x + 2.0
                } else {
                    0.0
                }
            }
        }
    }
}

/// Pillow's `PRECISION_BITS` for 8-bit images: 32 - 8 - 2.
const PRECISION_BITS: u32 = 22;
const HALF: i32 = 1 << (PRECISION_BITS - 1);

/// Pillow's `clip8`: the fixed-point sum shifted down (flooring) and clamped to a byte.
fn clip8(sum: i32) -> u8 {
    (sum >> PRECISION_BITS).clamp(0, 255) as u8
}

/// For each output index: the first input index and the fixed-point weights of the taps from
/// there on, over an input axis of `in_len` samples of which only `[valid_from, valid_to)`
/// may be non-zero. Weights are normalised over the whole axis, as Pillow's resize of the
/// canvas would do.
struct Taps {
    starts: Vec<usize>,
    offsets: Vec<usize>,
    weights: Vec<i32>,
}

impl Taps {
    fn new(
        filter: Filter,
        in_len: usize,
        out_len: usize,
        valid_from: usize,
        valid_to: usize,
    ) -> Self {
        let scale = in_len as f64 / out_len as f64;
        let filter_scale = scale.max(1.0);
        let support = filter.support() * filter_scale;
        let mut starts = Vec::with_capacity(out_len);
        let mut offsets = Vec::with_capacity(out_len + 1);
        let mut weights = Vec::new();
        offsets.push(0);
        for out in 0..out_len {
            let centre = (out as f64 + 0.5) * scale;
            // C's (int) truncates toward zero; a negative start clamps to 0 either way.
            let lo = ((centre - support + 0.5).max(0.0) as usize).min(in_len);
            let hi = ((centre + support + 0.5) as usize).min(in_len);
            let all: Vec<f64> = (lo..hi)
                .map(|i| filter.weight((i as f64 - centre + 0.5) / filter_scale))
                .collect();
            let total: f64 = all.iter().sum();
            let first = lo.max(valid_from).min(hi);
            let last = hi.min(valid_to).max(first);
            starts.push(first);
            weights.extend(all[first - lo..last - lo].iter().map(|&w| {
                let w = if total != 0.0 { w / total } else { w };
                let fixed = w * f64::from(1u32 << PRECISION_BITS);
                // Pillow rounds half away from zero, then truncates.
                (if fixed < 0.0 {
                    fixed - 0.5
                } else {
                    fixed + 0.5
                }) as i32
            }));
            offsets.push(weights.len());
        }
        Self {
            starts,
            offsets,
            weights,
        }
    }

    fn of(&self, out: usize) -> (usize, &[i32]) {
        (
            self.starts[out],
            &self.weights[self.offsets[out]..self.offsets[out + 1]],
        )
    }
}

/// Where a `width` x `height` crop sits: on a zero canvas of `canvas` = `[width, height]`
/// whose top-left corner is at `at` = `[left, top]` (crop coordinates).
#[derive(Clone, Copy, Debug)]
struct Placement {
    width: usize,
    height: usize,
    canvas: [usize; 2],
    at: [usize; 2],
}

/// Resizes the canvas of `place` to `[out_w, out_h]` with `filter`, reading the crop through
/// `pixel(x, y)`, and hands each output pixel to `emit(x, y, rgb)`, row by row.
fn resample(
    place: Placement,
    pixel: impl Fn(usize, usize) -> [u8; 3],
    [out_w, out_h]: [usize; 2],
    filter: Filter,
    mut emit: impl FnMut(usize, usize, [u8; 3]),
) {
    let [left, top] = place.at;
    let columns = Taps::new(filter, place.canvas[0], out_w, left, left + place.width);
    let rows = Taps::new(filter, place.canvas[1], out_h, top, top + place.height);
    // Horizontal pass over the crop's own rows: `height` x `out_w` x 3 bytes.
    let mut horizontal = vec![0u8; place.height * out_w * 3];
    let mut row_pixels = vec![[0u8; 3]; place.width];
    for y in 0..place.height {
        for (x, slot) in row_pixels.iter_mut().enumerate() {
            *slot = pixel(x, y);
        }
        let row = &mut horizontal[y * out_w * 3..(y + 1) * out_w * 3];
        for ox in 0..out_w {
            let (start, weights) = columns.of(ox);
            let mut sum = [HALF; 3];
            for (k, &w) in weights.iter().enumerate() {
                let p = row_pixels[start + k - left];
                for c in 0..3 {
                    sum[c] += w * i32::from(p[c]);
                }
            }
            for c in 0..3 {
                row[ox * 3 + c] = clip8(sum[c]);
            }
        }
    }
    for oy in 0..out_h {
        let (start, weights) = rows.of(oy);
        for ox in 0..out_w {
            let mut sum = [HALF; 3];
            for (k, &w) in weights.iter().enumerate() {
                let at = ((start + k - top) * out_w + ox) * 3;
                for c in 0..3 {
                    sum[c] += w * i32::from(horizontal[at + c]);
                }
            }
            emit(ox, oy, [clip8(sum[0]), clip8(sum[1]), clip8(sum[2])]);
        }
    }
}

/// Resamples a `width` x `height` crop, read through `pixel(x, y)` (crop coordinates),
/// centred on a zero square of side max(width, height), to `[out_h, out_w]` with Pillow's
/// BICUBIC, and writes `(v/255 - mean)/std` per channel, CHW, into `out`.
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
    let place = Placement {
        width,
        height,
        canvas: [side, side],
        at: [(side - width) / 2, (side - height) / 2],
    };
    let plane = out_h * out_w;
    let scale: [f32; 3] = std::array::from_fn(|c| 1.0 / (255.0 * std[c]));
    let offset: [f32; 3] = std::array::from_fn(|c| mean[c] / std[c]);
    resample(
        place,
        pixel,
        [out_w, out_h],
        Filter::Bicubic,
        |x, y, rgb| {
            for c in 0..3 {
                out[c * plane + y * out_w + x] = f32::from(rgb[c]) * scale[c] - offset[c];
            }
        },
    );
}

/// Pillow's `Image.resize((new_width, new_height), filter)` of a row-major RGB image of
/// `width` x `height` (`rgb.len()` must be `width * height * 3`): the resized RGB bytes.
pub fn resize_rgb(
    rgb: &[u8],
    width: usize,
    height: usize,
    [new_width, new_height]: [usize; 2],
    filter: Filter,
) -> Vec<u8> {
    let place = Placement {
        width,
        height,
        canvas: [width, height],
        at: [0, 0],
    };
    let mut out = vec![0u8; new_width * new_height * 3];
    let pixel = |x: usize, y: usize| {
        let at = (y * width + x) * 3;
        [rgb[at], rgb[at + 1], rgb[at + 2]]
    };
    resample(
        place,
        pixel,
        [new_width, new_height],
        filter,
        |x, y, value| {
            let at = (y * new_width + x) * 3;
            out[at..at + 3].copy_from_slice(&value);
        },
    );
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn kernel_by_hand() {
        let cubic = |x| Filter::Bicubic.weight(x);
        assert_eq!(cubic(0.0), 1.0);
        assert_eq!(cubic(1.0), 0.0);
        assert_eq!(cubic(2.0), 0.0);
        // x = 0.5: 1.5/8 - 2.5/4 + 1 = 0.5625; x = 1.5: -0.5*3.375 + 2.5*2.25 - 6 + 2 = -0.0625.
        assert!((cubic(0.5) - 0.5625).abs() < 1e-12);
        assert!((cubic(-1.5) + 0.0625).abs() < 1e-12);
        let linear = |x| Filter::Bilinear.weight(x);
        assert_eq!(linear(0.25), 0.75);
        assert_eq!(linear(-0.5), 0.5);
        assert_eq!(linear(1.0), 0.0);
    }

    #[test]
    fn bilinear_by_hand() {
        // 4 x 1 -> 2 x 1: scale 2, support 1 x 2. Output 0: centre 1, taps 0..3 at
        // (i - 1 + 0.5) / 2 = -0.25, 0.25, 0.75 -> 0.75, 0.75, 0.25, normalised 3/7, 3/7, 1/7;
        // pixels 0, 100, 200: 300/7 + 200/7 = 71.43 -> 71. Output 1: centre 3, taps 1..4 with
        // 1/7, 3/7, 3/7 on 100, 200, 255: 1465/7 = 209.29 -> 209.
        let row = [0u8, 0, 0, 100, 100, 100, 200, 200, 200, 255, 255, 255];
        assert_eq!(
            resize_rgb(&row, 4, 1, [2, 1], Filter::Bilinear),
            [71, 71, 71, 209, 209, 209]
        );
        // The same along a column: the vertical pass uses the same taps.
        assert_eq!(
            resize_rgb(&row, 1, 4, [1, 2], Filter::Bilinear),
            [71, 71, 71, 209, 209, 209]
        );
        // 2 x 1 -> 4 x 1 (upscaling, support 1): centres 0.25, 0.75, 1.25, 1.75 give
        // p0; 0.75 p0 + 0.25 p1; 0.25 p0 + 0.75 p1; p1. With 0 and 255: 63.75 and 191.25, and
        // in 22-bit fixed point 63.75 + 0.5 and 191.25 + 0.5 floor to 64 and 191.
        let pair = [0u8, 10, 20, 255, 250, 2];
        assert_eq!(
            resize_rgb(&pair, 2, 1, [4, 1], Filter::Bilinear),
            [0, 10, 20, 64, 70, 16, 191, 190, 7, 255, 250, 2]
        );
    }

    #[test]
    fn fixed_point_rounds_half_up_and_clamps() {
        // 2 x 1 -> 1 x 1: centre 1, support 2, taps at (i - 1 + 0.5) / 2 = -0.25, 0.25, both
        // 0.75 -> 1/2 each. Exact halves (0.5, 1.5, 127.5) round up, as Pillow's initial half
        // in the fixed-point sum makes them.
        assert_eq!(
            resize_rgb(&[0, 0, 0, 1, 3, 255], 2, 1, [1, 1], Filter::Bilinear),
            [1, 2, 128]
        );
        // Bicubic overshoots at a step and clamps to 0 and 255.
        let step = [0u8, 0, 0, 0, 0, 0, 255, 255, 255, 255, 255, 255];
        let up = resize_rgb(&step, 4, 1, [8, 1], Filter::Bicubic);
        assert_eq!(up[0], 0);
        assert_eq!(up[21], 255);
        assert_eq!(clip8(-5), 0);
        assert_eq!(clip8(300 << PRECISION_BITS), 255);
        assert_eq!(clip8((7 << PRECISION_BITS) + HALF), 7);
    }

    /// The test pattern the stored Pillow outputs were made from.
    fn pattern(width: usize, height: usize) -> Vec<u8> {
        let mut rgb = Vec::with_capacity(width * height * 3);
        for y in 0..height {
            for x in 0..width {
                for c in 0..3 {
                    rgb.push((((x * 37 + y * 91 + c * 53) * 7) % 256) as u8);
                }
            }
        }
        rgb
    }

    #[test]
    fn matches_stored_pillow_output() {
        // Made once with Pillow 13.0.0: pattern(w, h) as `Image.fromarray(...)`, then
        // `.resize((new_w, new_h), Image.BILINEAR / Image.BICUBIC)`.
        let shrink_bilinear = [
            56, 171, 176, 60, 175, 180, 66, 181, 186, 70, 127, 190, 188, 168, 169, 85, 172, 173,
            63, 178, 179, 67, 152, 183, 192, 161, 166, 196, 165, 170, 97, 171, 176, 60, 175, 180,
        ];
        let grow_bilinear = [
            0, 115, 230, 0, 115, 230, 1, 116, 231, 2, 117, 232, 4, 119, 234, 5, 120, 235, 6, 121,
            236, 6, 121, 236, 63, 178, 165, 63, 178, 165, 64, 179, 166, 65, 180, 167, 67, 182, 169,
            68, 183, 170, 69, 184, 171, 69, 184, 171, 125, 240, 99, 125, 240, 99, 126, 241, 100,
            127, 242, 101, 129, 244, 103, 130, 245, 104, 131, 246, 105, 131, 246, 105,
        ];
        let shrink_bicubic = [
            53, 168, 177, 58, 173, 182, 64, 180, 188, 69, 121, 193, 199, 173, 162, 78, 178, 167,
            63, 185, 173, 74, 154, 178, 193, 158, 167, 201, 163, 172, 95, 169, 178, 56, 179, 183,
        ];
        /// Input width and height, output size, filter, Pillow's bytes.
        type Case<'a> = (usize, usize, [usize; 2], Filter, &'a [u8]);
        let cases: [Case; 3] = [
            (7, 5, [4, 3], Filter::Bilinear, &shrink_bilinear),
            (3, 2, [8, 3], Filter::Bilinear, &grow_bilinear),
            (7, 5, [4, 3], Filter::Bicubic, &shrink_bicubic),
        ];
        for (w, h, size, filter, want) in cases {
            assert_eq!(
                resize_rgb(&pattern(w, h), w, h, size, filter),
                want,
                "{w}x{h} -> {size:?} {filter:?}"
            );
        }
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
