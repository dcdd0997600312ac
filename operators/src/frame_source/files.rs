//! Reading the files of a frame: images, depth maps, poses, intrinsics.

use core3d_api::{Intrinsics, OperatorError};
use std::path::Path;

/// A decoded colour image.
pub struct ColorImage {
    pub width: u32,
    pub height: u32,
    pub rgb: Vec<u8>,
}

pub fn read_color(path: &Path) -> Result<ColorImage, OperatorError> {
    let image = image::open(path).map_err(|e| OperatorError::file(path, describe(e)))?;
    let rgb = image.to_rgb8();
    Ok(ColorImage {
        width: rgb.width(),
        height: rgb.height(),
        rgb: rgb.into_raw(),
    })
}

/// Resizes colour to `width` x `height` (bilinear), as ScanNet colour is larger than depth.
pub fn resize_color(image: ColorImage, width: u32, height: u32) -> ColorImage {
    if image.width == width && image.height == height {
        return image;
    }
    let Some(buffer) = image::RgbImage::from_raw(image.width, image.height, image.rgb) else {
        return ColorImage {
            width: 0,
            height: 0,
            rgb: Vec::new(),
        };
    };
    let resized = image::imageops::resize(&buffer, width, height, image::imageops::Triangle);
    ColorImage {
        width,
        height,
        rgb: resized.into_raw(),
    }
}

/// A depth map in metres; 0 marks invalid pixels.
pub struct DepthImage {
    pub width: u32,
    pub height: u32,
    pub depth_m: Vec<f32>,
}

/// Reads a 16-bit depth PNG; raw value / `scale` = metres; values beyond `trunc_m` (when
/// positive) become invalid.
pub fn read_depth(path: &Path, scale: f64, trunc_m: f64) -> Result<DepthImage, OperatorError> {
    let image = image::open(path).map_err(|e| OperatorError::file(path, describe(e)))?;
    let image::DynamicImage::ImageLuma16(luma) = image else {
        return Err(OperatorError::file(
            path,
            format!(
                "depth must be a 16-bit single-channel image, found {:?}",
                image.color()
            ),
        ));
    };
    let (width, height) = luma.dimensions();
    let depth_m = luma
        .into_raw()
        .into_iter()
        .map(|raw| {
            let metres = raw as f64 / scale;
            if raw == 0 || (trunc_m > 0.0 && metres > trunc_m) {
                0.0
            } else {
                metres as f32
            }
        })
        .collect();
    Ok(DepthImage {
        width,
        height,
        depth_m,
    })
}

fn describe(error: image::ImageError) -> String {
    match error {
        image::ImageError::IoError(io) if io.kind() == std::io::ErrorKind::NotFound => {
            "file not found".to_string()
        }
        other => format!("cannot read image: {other}"),
    }
}

pub fn read_text(path: &Path) -> Result<String, OperatorError> {
    std::fs::read_to_string(path).map_err(|e| {
        if e.kind() == std::io::ErrorKind::NotFound {
            OperatorError::file(path, "file not found")
        } else {
            OperatorError::file(path, e)
        }
    })
}

/// Parses whitespace-separated numbers (`inf` and `nan` included, as ScanNet writes them).
pub fn parse_numbers(text: &str, path: &Path) -> Result<Vec<f64>, OperatorError> {
    text.split_whitespace()
        .map(|token| {
            token
                .parse::<f64>()
                .map_err(|_| OperatorError::file(path, format!("`{token}` is not a number")))
        })
        .collect()
}

/// Parses 16 numbers as a row-major 4x4 matrix.
pub fn parse_pose(numbers: &[f64], path: &Path) -> Result<[f64; 16], OperatorError> {
    <[f64; 16]>::try_from(numbers).map_err(|_| {
        OperatorError::file(
            path,
            format!("a pose needs 16 numbers (4x4), found {}", numbers.len()),
        )
    })
}

/// Why a camera-to-world matrix is not a rigid transform, if it is not.
pub fn rigid_pose_problem(pose: &[f64; 16]) -> Option<String> {
    if pose.iter().any(|v| !v.is_finite()) {
        return Some("pose contains a non-finite value (inf or NaN)".to_string());
    }
    let bottom = [pose[12], pose[13], pose[14], pose[15]];
    if (bottom[0].abs() + bottom[1].abs() + bottom[2].abs()) > 1e-6
        || (bottom[3] - 1.0).abs() > 1e-6
    {
        return Some(format!(
            "pose bottom row is {bottom:?}, expected [0, 0, 0, 1]"
        ));
    }
    let rotation = nalgebra::Matrix3::new(
        pose[0], pose[1], pose[2], pose[4], pose[5], pose[6], pose[8], pose[9], pose[10],
    );
    let orthogonality = (rotation.transpose() * rotation - nalgebra::Matrix3::identity()).norm();
    if orthogonality > 1e-3 || (rotation.determinant() - 1.0).abs() > 1e-3 {
        return Some(format!(
            "pose rotation is not a rotation (|R^T R - I| = {orthogonality:.4}, det = {:.4}): the pose is not rigid",
            rotation.determinant()
        ));
    }
    None
}

/// Reads intrinsics from a 3x3 or 4x4 matrix file (fx, fy on the diagonal, cx, cy in the
/// third column).
pub fn read_intrinsics_matrix(path: &Path) -> Result<Intrinsics, OperatorError> {
    let numbers = parse_numbers(&read_text(path)?, path)?;
    let columns = match numbers.len() {
        9 => 3,
        16 => 4,
        n => {
            return Err(OperatorError::file(
                path,
                format!("intrinsics must be a 3x3 or 4x4 matrix, found {n} numbers"),
            ))
        }
    };
    let intrinsics = Intrinsics {
        fx: numbers[0],
        fy: numbers[columns + 1],
        cx: numbers[2],
        cy: numbers[columns + 2],
    };
    check_intrinsics(&intrinsics, path)?;
    Ok(intrinsics)
}

pub fn check_intrinsics(intrinsics: &Intrinsics, path: &Path) -> Result<(), OperatorError> {
    let values = [intrinsics.fx, intrinsics.fy, intrinsics.cx, intrinsics.cy];
    if values.iter().any(|v| !v.is_finite()) || intrinsics.fx <= 0.0 || intrinsics.fy <= 0.0 {
        return Err(OperatorError::file(
            path,
            format!(
                "bad intrinsics fx={} fy={} cx={} cy={}",
                values[0], values[1], values[2], values[3]
            ),
        ));
    }
    Ok(())
}

/// The number in a file name such as `frame000012.jpg` or `frame-000012.color.png`.
pub fn frame_number(name: &str, prefix: &str, suffix: &str) -> Option<u64> {
    name.strip_prefix(prefix)?
        .strip_suffix(suffix)?
        .parse()
        .ok()
}

/// Files in `dir` named `prefix<N>suffix`, sorted by N.
pub fn numbered_files(dir: &Path, prefix: &str, suffix: &str) -> Result<Vec<u64>, OperatorError> {
    let entries = std::fs::read_dir(dir).map_err(|e| {
        if e.kind() == std::io::ErrorKind::NotFound {
            OperatorError::file(dir, "folder not found")
        } else {
            OperatorError::file(dir, e)
        }
    })?;
    let mut numbers: Vec<u64> = entries
        .filter_map(|entry| entry.ok())
        .filter_map(|entry| frame_number(&entry.file_name().to_string_lossy(), prefix, suffix))
        .collect();
    numbers.sort_unstable();
    Ok(numbers)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rigid_pose_checks() {
        let identity = [
            1.0, 0.0, 0.0, 1.0, 0.0, 1.0, 0.0, 2.0, 0.0, 0.0, 1.0, 3.0, 0.0, 0.0, 0.0, 1.0,
        ];
        assert_eq!(rigid_pose_problem(&identity), None);
        let mut scaled = identity;
        scaled[0] = 2.0;
        assert!(rigid_pose_problem(&scaled).unwrap().contains("not rigid"));
        let mut infinite = identity;
        infinite[3] = f64::INFINITY;
        assert!(rigid_pose_problem(&infinite)
            .unwrap()
            .contains("non-finite"));
        let mut mirrored = identity;
        mirrored[0] = -1.0;
        assert!(rigid_pose_problem(&mirrored).is_some());
    }

    #[test]
    fn frame_numbers_from_names() {
        assert_eq!(frame_number("frame000012.jpg", "frame", ".jpg"), Some(12));
        assert_eq!(
            frame_number("frame-000003.color.png", "frame-", ".color.png"),
            Some(3)
        );
        assert_eq!(frame_number("depth000012.png", "frame", ".jpg"), None);
    }
}
