//! The crops a CLIP image encoder sees: boxes scaled about a mask's centre, masked pixels
//! zeroed, zero-padded to a square, bicubic-resized, normalised to CHW floats.

use crate::error::ModelError;
use crate::resample::resample_square_into;
use core3d_api::{BBox2, Mask};
use image::{imageops, RgbImage};

/// Which pixels of a crop are set to zero.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Zeroing {
    None,
    /// Pixels outside the mask (the `mask` crop).
    OutsideMask,
    /// The mask's own pixels (the `sur` crop).
    InsideMask,
}

/// `[x0,y0,x1,y1)` scaled by `scale` about its centre `(cx,cy)`:
/// `[floor(cx - s*w/2), floor(cy - s*h/2), ceil(cx + s*w/2), ceil(cy + s*h/2))`, clamped to
/// the `width` x `height` image.
pub fn scale_box(bbox: BBox2, scale: f64, width: u32, height: u32) -> BBox2 {
    let cx = (bbox.x0 as f64 + bbox.x1 as f64) / 2.0;
    let cy = (bbox.y0 as f64 + bbox.y1 as f64) / 2.0;
    let half_w = scale * bbox.width() as f64 / 2.0;
    let half_h = scale * bbox.height() as f64 / 2.0;
    let clamp = |value: f64, limit: u32| value.clamp(0.0, limit as f64) as u32;
    BBox2 {
        x0: clamp((cx - half_w).floor(), width),
        y0: clamp((cy - half_h).floor(), height),
        x1: clamp((cx + half_w).ceil(), width),
        y1: clamp((cy + half_h).ceil(), height),
    }
}

/// Checks that a mask can be cropped from a `width` x `height` frame.
pub fn check_mask(mask: &Mask, width: u32, height: u32) -> Result<(), ModelError> {
    if mask.area == 0 || mask.bbox.width() == 0 || mask.bbox.height() == 0 {
        return Err(ModelError::Input(format!(
            "mask with box {:?} is empty: a mask needs at least one pixel to embed",
            mask.bbox
        )));
    }
    mask.check(width, height).map_err(ModelError::Input)
}

/// The pixels of `bbox` from a row-major RGB frame, with `zeroing` applied.
pub fn cut(rgb: &[u8], width: u32, bbox: BBox2, mask: &Mask, zeroing: Zeroing) -> RgbImage {
    let mut crop = RgbImage::new(bbox.width(), bbox.height());
    for y in bbox.y0..bbox.y1 {
        let row = (y * width) as usize * 3;
        for x in bbox.x0..bbox.x1 {
            let keep = match zeroing {
                Zeroing::None => true,
                Zeroing::OutsideMask => mask.contains(x, y),
                Zeroing::InsideMask => !mask.contains(x, y),
            };
            if keep {
                let at = row + x as usize * 3;
                crop.put_pixel(
                    x - bbox.x0,
                    y - bbox.y0,
                    image::Rgb([rgb[at], rgb[at + 1], rgb[at + 2]]),
                );
            }
        }
    }
    crop
}

/// `crop` centred on a zero square of side max(width, height).
pub fn pad_square(crop: &RgbImage) -> RgbImage {
    let side = crop.width().max(crop.height());
    if crop.width() == crop.height() {
        return crop.clone();
    }
    let mut square = RgbImage::new(side, side);
    let left = (side - crop.width()) / 2;
    let top = (side - crop.height()) / 2;
    imageops::replace(&mut square, crop, left as i64, top as i64);
    square
}

/// Pads to a square (crop centred), resizes to `[height, width]` (bicubic) and writes
/// `(x/255 - mean)/std` as CHW floats into `out`.
pub fn preprocess_into(
    crop: &RgbImage,
    resolution: [u32; 2],
    mean: [f32; 3],
    std: [f32; 3],
    out: &mut [f32],
) {
    let pixel = |x: usize, y: usize| crop.get_pixel(x as u32, y as u32).0;
    resample_square_into(
        crop.width() as usize,
        crop.height() as usize,
        pixel,
        resolution,
        mean,
        std,
        out,
    );
}

/// [`cut`] then [`preprocess_into`], reading the frame directly (no intermediate images).
#[allow(clippy::too_many_arguments)]
pub fn preprocess_region_into(
    rgb: &[u8],
    frame_width: u32,
    bbox: BBox2,
    mask: &Mask,
    zeroing: Zeroing,
    resolution: [u32; 2],
    mean: [f32; 3],
    std: [f32; 3],
    out: &mut [f32],
) {
    let pixel = |x: usize, y: usize| {
        let (fx, fy) = (bbox.x0 + x as u32, bbox.y0 + y as u32);
        let keep = match zeroing {
            Zeroing::None => true,
            Zeroing::OutsideMask => mask.contains(fx, fy),
            Zeroing::InsideMask => !mask.contains(fx, fy),
        };
        if keep {
            let at = (fy * frame_width + fx) as usize * 3;
            [rgb[at], rgb[at + 1], rgb[at + 2]]
        } else {
            [0, 0, 0]
        }
    };
    resample_square_into(
        bbox.width() as usize,
        bbox.height() as usize,
        pixel,
        resolution,
        mean,
        std,
        out,
    );
}

#[cfg(test)]
mod tests {
    use super::*;

    fn bbox(x0: u32, y0: u32, x1: u32, y1: u32) -> BBox2 {
        BBox2 { x0, y0, x1, y1 }
    }

    #[test]
    fn box_in_the_middle_scales_about_its_centre() {
        // [40,30,50,36): w 10, h 6, centre (45, 33).
        let b = bbox(40, 30, 50, 36);
        // s = 2.5: half sizes 12.5 and 7.5 -> [32.5, 25.5, 57.5, 40.5) -> floor/ceil.
        assert_eq!(scale_box(b, 2.5, 100, 80), bbox(32, 25, 58, 41));
        // s = 4: half sizes 20 and 12 -> exact.
        assert_eq!(scale_box(b, 4.0, 100, 80), bbox(25, 21, 65, 45));
        // s = 3: half sizes 15 and 9.
        assert_eq!(scale_box(b, 3.0, 100, 80), bbox(30, 24, 60, 42));
        assert_eq!(scale_box(b, 1.0, 100, 80), b);
    }

    #[test]
    fn box_at_the_border_is_clamped() {
        // [0,0,3,5): centre (1.5, 2.5); s = 4 -> [-4.5, -7.5, 7.5, 12.5) -> [0,0,8,10) clamped
        // to a 6x9 image -> [0,0,6,9).
        let b = bbox(0, 0, 3, 5);
        assert_eq!(scale_box(b, 4.0, 6, 9), bbox(0, 0, 6, 9));
        // s = 2.5 -> [-2.25, -3.75, 5.25, 8.75) -> [0, 0, 6, 9) in a 20x20 image.
        assert_eq!(scale_box(b, 2.5, 20, 20), bbox(0, 0, 6, 9));
    }

    fn frame_rgb(width: u32, height: u32) -> Vec<u8> {
        (0..width * height)
            .flat_map(|i| [(i % 251) as u8 + 1, (i / 7 % 253) as u8 + 1, 200])
            .collect()
    }

    #[test]
    fn zeroing_outside_and_inside_the_mask() {
        let (width, height) = (8, 6);
        let rgb = frame_rgb(width, height);
        // An L-shaped mask: (2,1), (2,2), (3,2).
        let mask = Mask::from_pixels(&[(2, 1), (2, 2), (3, 2)], 1.0, 0).unwrap();
        assert_eq!(mask.bbox, bbox(2, 1, 4, 3));
        let inside = cut(&rgb, width, mask.bbox, &mask, Zeroing::OutsideMask);
        assert_eq!(inside.dimensions(), (2, 2));
        let at = |x: u32, y: u32| {
            let i = ((y * width + x) * 3) as usize;
            [rgb[i], rgb[i + 1], rgb[i + 2]]
        };
        assert_eq!(inside.get_pixel(0, 0).0, at(2, 1));
        assert_eq!(
            inside.get_pixel(1, 0).0,
            [0, 0, 0],
            "(3,1) is outside the mask"
        );
        assert_eq!(inside.get_pixel(0, 1).0, at(2, 2));
        assert_eq!(inside.get_pixel(1, 1).0, at(3, 2));
        let sur_box = scale_box(mask.bbox, 3.0, width, height);
        assert_eq!(sur_box, bbox(0, 0, 6, 5));
        let sur = cut(&rgb, width, sur_box, &mask, Zeroing::InsideMask);
        for y in 0..5 {
            for x in 0..6 {
                let expected = if mask.contains(x, y) {
                    [0, 0, 0]
                } else {
                    at(x, y)
                };
                assert_eq!(sur.get_pixel(x, y).0, expected, "({x},{y})");
            }
        }
    }

    #[test]
    fn padding_centres_the_crop() {
        let crop = RgbImage::from_pixel(4, 2, image::Rgb([9, 9, 9]));
        let square = pad_square(&crop);
        assert_eq!(square.dimensions(), (4, 4));
        for y in 0..4 {
            let expected = if (1..3).contains(&y) { 9 } else { 0 };
            assert_eq!(square.get_pixel(0, y).0[0], expected, "row {y}");
        }
        let tall = RgbImage::from_pixel(1, 4, image::Rgb([5, 5, 5]));
        let square = pad_square(&tall);
        assert_eq!(square.get_pixel(1, 0).0[0], 5, "column (4-1)/2 = 1");
        assert_eq!(square.get_pixel(0, 0).0[0], 0);
        assert_eq!(square.get_pixel(2, 0).0[0], 0);
    }

    #[test]
    fn normalisation_by_hand() {
        let crop = RgbImage::from_pixel(2, 2, image::Rgb([255, 0, 51]));
        let mut out = vec![0.0; 12];
        preprocess_into(&crop, [2, 2], [0.5, 0.5, 0.2], [0.25, 0.5, 0.1], &mut out);
        // (1 - 0.5)/0.25 = 2; (0 - 0.5)/0.5 = -1; (0.2 - 0.2)/0.1 = 0.
        for (channel, expected) in [2.0f32, -1.0, 0.0].iter().enumerate() {
            for value in &out[channel * 4..channel * 4 + 4] {
                assert!(
                    (value - expected).abs() < 1e-5,
                    "channel {channel}: {value}"
                );
            }
        }
    }

    #[test]
    fn region_preprocessing_equals_cut_then_preprocess() {
        let (width, height) = (30, 20);
        let rgb = frame_rgb(width, height);
        let pixels: Vec<(u32, u32)> = (5..12)
            .flat_map(|y| (8..20).map(move |x| (x, y)))
            .filter(|(x, y)| (x + y) % 3 != 0)
            .collect();
        let mask = Mask::from_pixels(&pixels, 1.0, 0).unwrap();
        for zeroing in [Zeroing::None, Zeroing::OutsideMask, Zeroing::InsideMask] {
            let bbox = scale_box(mask.bbox, 2.5, width, height);
            let mut direct = vec![0.0; 3 * 16 * 16];
            let mut via_image = vec![0.0; 3 * 16 * 16];
            preprocess_region_into(
                &rgb,
                width,
                bbox,
                &mask,
                zeroing,
                [16, 16],
                [0.4; 3],
                [0.3; 3],
                &mut direct,
            );
            preprocess_into(
                &cut(&rgb, width, bbox, &mask, zeroing),
                [16, 16],
                [0.4; 3],
                [0.3; 3],
                &mut via_image,
            );
            assert_eq!(direct, via_image, "{zeroing:?}");
        }
    }

    #[test]
    fn empty_mask_is_an_error() {
        let mask = Mask {
            bbox: bbox(1, 1, 3, 3),
            bits: vec![0],
            area: 0,
            score: 1.0,
            level: 0,
            stability: None,
        };
        let error = check_mask(&mask, 10, 10).unwrap_err();
        assert!(error.to_string().contains("empty"), "{error}");
    }

    /// The five crops of `mask` as the context embedder cuts them (boxes and zeroing).
    fn five_crops(rgb: &[u8], width: u32, height: u32, mask: &Mask) -> Vec<(BBox2, RgbImage)> {
        use crate::clip::{ContextParams, CropKind};
        let boxes = ContextParams::default().boxes(mask.bbox, width, height);
        CropKind::ALL
            .iter()
            .zip(boxes)
            .map(|(kind, b)| (b, cut(rgb, width, b, mask, kind.zeroing())))
            .collect()
    }

    #[test]
    fn border_mask_all_five_boxes_by_hand() {
        // A 3 x 5 mask in the top-left corner of a 7 x 12 frame: box [0,0,3,5), centre
        // (1.5, 2.5).
        let (width, height) = (7, 12);
        let rgb = frame_rgb(width, height);
        let pixels: Vec<(u32, u32)> = (0..5).flat_map(|y| (0..3).map(move |x| (x, y))).collect();
        let mask = Mask::from_pixels(&pixels, 1.0, 0).unwrap();
        let crops = five_crops(&rgb, width, height, &mask);
        let boxes: Vec<BBox2> = crops.iter().map(|(b, _)| *b).collect();
        assert_eq!(
            boxes,
            vec![
                // mask and bbox: the tight box.
                bbox(0, 0, 3, 5),
                bbox(0, 0, 3, 5),
                // large, s 2.5: half 3.75 x 6.25 -> [-2.25, -3.75, 5.25, 8.75)
                //   -> [-3, -4, 6, 9) -> clamped [0, 0, 6, 9).
                bbox(0, 0, 6, 9),
                // huge, s 4: half 6 x 10 -> [-4.5, -7.5, 7.5, 12.5) -> [-5, -8, 8, 13)
                //   -> clamped to 7 x 12: [0, 0, 7, 12).
                bbox(0, 0, 7, 12),
                // sur, s 3: half 4.5 x 7.5 -> [-3, -5, 6, 10) -> clamped [0, 0, 6, 10).
                bbox(0, 0, 6, 10),
            ]
        );
        let sizes: Vec<(u32, u32)> = crops.iter().map(|(_, c)| c.dimensions()).collect();
        assert_eq!(sizes, vec![(3, 5), (3, 5), (6, 9), (7, 12), (6, 10)]);
    }

    #[test]
    fn middle_mask_zeroed_pixels_by_hand() {
        // Mask (4,3), (5,3), (5,4) in a 10 x 8 frame: box [4,3,6,5), centre (5, 4).
        let (width, height) = (10, 8);
        let rgb = frame_rgb(width, height);
        let at = |x: u32, y: u32| {
            let i = ((y * width + x) * 3) as usize;
            [rgb[i], rgb[i + 1], rgb[i + 2]]
        };
        let mask = Mask::from_pixels(&[(4, 3), (5, 3), (5, 4)], 1.0, 0).unwrap();
        let crops = five_crops(&rgb, width, height, &mask);
        // mask crop: 2 x 2 from (4,3); only crop pixel (0,1) = frame (4,4) is outside the mask.
        let (mask_box, mask_crop) = &crops[0];
        assert_eq!(*mask_box, bbox(4, 3, 6, 5));
        assert_eq!(mask_crop.get_pixel(0, 0).0, at(4, 3));
        assert_eq!(mask_crop.get_pixel(1, 0).0, at(5, 3));
        assert_eq!(mask_crop.get_pixel(0, 1).0, [0, 0, 0]);
        assert_eq!(mask_crop.get_pixel(1, 1).0, at(5, 4));
        // sur crop, s 3: half 3 x 3 about (5, 4) -> [2, 1, 8, 7), 6 x 6; the mask's pixels sit
        // at frame minus (2, 1): crop (2,2), (3,2), (3,3) and are the only zeros.
        let (sur_box, sur_crop) = &crops[4];
        assert_eq!(*sur_box, bbox(2, 1, 8, 7));
        assert_eq!(sur_crop.dimensions(), (6, 6));
        let zeroed = [(2, 2), (3, 2), (3, 3)];
        for y in 0..6 {
            for x in 0..6 {
                let expected = if zeroed.contains(&(x, y)) {
                    [0, 0, 0]
                } else {
                    at(x + 2, y + 1)
                };
                assert_eq!(sur_crop.get_pixel(x, y).0, expected, "sur crop ({x},{y})");
            }
        }
        // bbox, large and huge zero nothing (frame_rgb has no zero channel).
        for (b, crop) in &crops[1..4] {
            for (x, y, p) in crop.enumerate_pixels() {
                assert_eq!(p.0, at(x + b.x0, y + b.y0), "{b:?} ({x},{y})");
            }
        }
    }
}
