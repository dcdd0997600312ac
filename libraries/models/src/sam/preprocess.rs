//! SAM's image preprocessing (`ResizeLongestSide` + `Sam.preprocess`): the longest side
//! resized to the encoder's resolution (torchvision's resize of a PIL image, i.e. Pillow's
//! BILINEAR with antialiasing, reproduced to the 8-bit value by [`crate::resample`]), RGB
//! normalised with the manifest's mean and std, zero-padded at the bottom and right to a
//! square, channels first.

use crate::error::ModelError;
use crate::resample::{resize_rgb, Filter};

/// SAM's `get_preprocess_shape`: the `(height, width)` of a frame whose longest side is
/// scaled to `target`, each side rounded half up.
pub fn resized_shape(height: u32, width: u32, target: u32) -> (u32, u32) {
    let scale = target as f64 / height.max(width) as f64;
    let round = |side: u32| (side as f64 * scale + 0.5).floor() as u32;
    (round(height), round(width))
}

/// A point in frame pixels mapped into the resized frame (SAM's `apply_coords`).
pub fn resize_point(point: [f32; 2], height: u32, width: u32, target: u32) -> [f32; 2] {
    let (new_h, new_w) = resized_shape(height, width, target);
    [
        point[0] * (new_w as f32 / width as f32),
        point[1] * (new_h as f32 / height as f32),
    ]
}

/// The encoder input `[1, 3, target, target]` for a row-major RGB frame.
pub fn preprocess(
    rgb: &[u8],
    width: u32,
    height: u32,
    target: u32,
    mean: [f32; 3],
    std: [f32; 3],
) -> Result<Vec<f32>, ModelError> {
    if width == 0 || height == 0 || rgb.len() != width as usize * height as usize * 3 {
        return Err(ModelError::Input(format!(
            "an image of {width}x{height} with {} bytes of RGB cannot go to the SAM encoder",
            rgb.len()
        )));
    }
    let (new_h, new_w) = resized_shape(height, width, target);
    if new_h == 0 || new_w == 0 || new_h > target || new_w > target {
        return Err(ModelError::Input(format!(
            "an image of {width}x{height} resizes to {new_w}x{new_h} for the SAM encoder's {target}x{target}: too elongated"
        )));
    }
    let resized = resize_rgb(
        rgb,
        width as usize,
        height as usize,
        [new_w as usize, new_h as usize],
        Filter::Bilinear,
    );
    let plane = target as usize * target as usize;
    let mut tensor = vec![0.0f32; 3 * plane];
    for (index, pixel) in resized.chunks_exact(3).enumerate() {
        let (x, y) = (index % new_w as usize, index / new_w as usize);
        let at = y * target as usize + x;
        for c in 0..3 {
            tensor[c * plane + at] = (pixel[c] as f32 / 255.0 - mean[c]) / std[c];
        }
    }
    Ok(tensor)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn longest_side_goes_to_the_target_and_the_other_rounds_half_up() {
        assert_eq!(resized_shape(680, 1200, 1024), (580, 1024)); // 680 * 1024 / 1200 = 580.27
        assert_eq!(resized_shape(32, 32, 64), (64, 64));
        assert_eq!(resized_shape(3, 8, 4), (2, 4)); // 1.5 rounds up
        assert_eq!(
            resize_point([600.0, 340.0], 680, 1200, 1024),
            [512.0, 340.0 * 580.0 / 680.0]
        );
    }

    #[test]
    fn pixels_are_normalised_and_the_rest_padded_with_zero() {
        // A 2 x 1 frame (white, black) into 4 x 4: resized to 4 x 2; rows 2..4 stay 0.
        let rgb = [255, 255, 255, 0, 0, 0];
        let tensor = preprocess(&rgb, 2, 1, 4, [0.5; 3], [0.25; 3]).expect("tensor");
        assert_eq!(tensor.len(), 48);
        assert_eq!(tensor[0], 2.0); // (1 - 0.5) / 0.25
        assert_eq!(tensor[3], -2.0); // black at the right end
        assert!(tensor[8..16].iter().all(|&v| v == 0.0));
        let error = preprocess(&rgb, 3, 1, 4, [0.5; 3], [0.25; 3]).unwrap_err();
        assert!(error.to_string().contains("3x1"), "{error}");
        // 20 x 1 into 4 x 4: the short side would be 0.2 + 0.5 -> 0 rows.
        let error = preprocess(&[0; 60], 20, 1, 4, [0.5; 3], [0.25; 3]).unwrap_err();
        assert!(error.to_string().contains("20x1 resizes to 4x0"), "{error}");
    }
}
