//! Recorded images to core3d's pixel buffers: colour to RGB8, depth to metres.

use super::decode::ImagePixels;

pub struct Rgb {
    pub width: u32,
    pub height: u32,
    pub rgb: Vec<u8>,
}

pub struct Depth {
    pub width: u32,
    pub height: u32,
    pub depth_m: Vec<f32>,
}

fn rows(
    data: &[u8],
    width: u32,
    height: u32,
    step: u32,
    bytes_per_pixel: usize,
) -> Result<Vec<&[u8]>, String> {
    let row = width as usize * bytes_per_pixel;
    let step = if step == 0 { row } else { step as usize };
    if step < row || data.len() < step * height.saturating_sub(1) as usize + row {
        return Err(format!(
            "image data has {} bytes, too few for {width}x{height} with step {step}",
            data.len()
        ));
    }
    Ok((0..height as usize)
        .map(|y| &data[y * step..y * step + row])
        .collect())
}

fn is_format(format: &str, name: &str) -> bool {
    format.to_ascii_lowercase().contains(name)
}

/// A colour image as RGB8: rgb8, bgr8, rgba8, bgra8, mono8 raw, or a jpeg/png file.
pub fn to_rgb(pixels: &ImagePixels) -> Result<Rgb, String> {
    match pixels {
        ImagePixels::Raw {
            width,
            height,
            encoding,
            step,
            data,
            ..
        } => {
            let (bpp, order): (usize, [usize; 3]) = match encoding.as_str() {
                "rgb8" => (3, [0, 1, 2]),
                "bgr8" => (3, [2, 1, 0]),
                "rgba8" => (4, [0, 1, 2]),
                "bgra8" => (4, [2, 1, 0]),
                "mono8" | "8UC1" => (1, [0, 0, 0]),
                other => {
                    return Err(format!(
                        "unsupported colour encoding `{other}` (supported: rgb8, bgr8, rgba8, bgra8, mono8)"
                    ))
                }
            };
            let mut rgb = Vec::with_capacity(*width as usize * *height as usize * 3);
            for row in rows(data, *width, *height, *step, bpp)? {
                for pixel in row.chunks_exact(bpp) {
                    rgb.extend(order.iter().map(|&i| pixel[i]));
                }
            }
            Ok(Rgb {
                width: *width,
                height: *height,
                rgb,
            })
        }
        ImagePixels::Compressed { format, data } => {
            let kind = if is_format(format, "jpeg") || is_format(format, "jpg") {
                image::ImageFormat::Jpeg
            } else if is_format(format, "png") {
                image::ImageFormat::Png
            } else {
                return Err(format!(
                    "unsupported compressed colour format `{format}` (supported: jpeg, png)"
                ));
            };
            let decoded = image::load_from_memory_with_format(data, kind)
                .map_err(|e| format!("cannot decode {format} image: {e}"))?
                .to_rgb8();
            Ok(Rgb {
                width: decoded.width(),
                height: decoded.height(),
                rgb: decoded.into_raw(),
            })
        }
    }
}

/// Raw depth to metres: integer depth (16UC1, mono16, 16-bit png) divided by `depth_scale`
/// (raw units per metre), float depth (32FC1) already in metres. Zero, non-finite or beyond
/// `trunc_m` (when > 0) is invalid (0).
pub fn to_depth(pixels: &ImagePixels, depth_scale: f64, trunc_m: f64) -> Result<Depth, String> {
    let clean = |metres: f64| {
        if !metres.is_finite() || metres <= 0.0 || (trunc_m > 0.0 && metres > trunc_m) {
            0.0
        } else {
            metres as f32
        }
    };
    match pixels {
        ImagePixels::Raw {
            width,
            height,
            encoding,
            step,
            big_endian,
            data,
        } => {
            let mut depth_m = Vec::with_capacity(*width as usize * *height as usize);
            match encoding.as_str() {
                "16UC1" | "mono16" => {
                    for row in rows(data, *width, *height, *step, 2)? {
                        for raw in row.chunks_exact(2) {
                            let raw = if *big_endian {
                                u16::from_be_bytes([raw[0], raw[1]])
                            } else {
                                u16::from_le_bytes([raw[0], raw[1]])
                            };
                            depth_m.push(if raw == 0 {
                                0.0
                            } else {
                                clean(raw as f64 / depth_scale)
                            });
                        }
                    }
                }
                "32FC1" => {
                    for row in rows(data, *width, *height, *step, 4)? {
                        for raw in row.chunks_exact(4) {
                            let bytes = [raw[0], raw[1], raw[2], raw[3]];
                            let value = if *big_endian {
                                f32::from_be_bytes(bytes)
                            } else {
                                f32::from_le_bytes(bytes)
                            };
                            depth_m.push(clean(value as f64));
                        }
                    }
                }
                other => {
                    return Err(format!(
                        "unsupported depth encoding `{other}` (supported: 16UC1, mono16, 32FC1)"
                    ))
                }
            }
            Ok(Depth {
                width: *width,
                height: *height,
                depth_m,
            })
        }
        ImagePixels::Compressed { format, data } => {
            if !is_format(format, "png") || is_format(format, "compresseddepth") {
                return Err(format!(
                    "unsupported compressed depth format `{format}` (supported: 16-bit png)"
                ));
            }
            let decoded = image::load_from_memory_with_format(data, image::ImageFormat::Png)
                .map_err(|e| format!("cannot decode png depth: {e}"))?;
            let image::DynamicImage::ImageLuma16(luma) = decoded else {
                return Err("png depth must be 16-bit single-channel".into());
            };
            let (width, height) = luma.dimensions();
            let depth_m = luma
                .into_raw()
                .into_iter()
                .map(|raw| {
                    if raw == 0 {
                        0.0
                    } else {
                        clean(raw as f64 / depth_scale)
                    }
                })
                .collect();
            Ok(Depth {
                width,
                height,
                depth_m,
            })
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn raw(encoding: &str, width: u32, step: u32, data: Vec<u8>) -> ImagePixels {
        ImagePixels::Raw {
            width,
            height: 1,
            encoding: encoding.into(),
            step,
            big_endian: false,
            data,
        }
    }

    #[test]
    fn bgr_is_swapped_and_row_padding_skipped() {
        let image = to_rgb(&raw("bgr8", 1, 4, vec![1, 2, 3, 99])).unwrap();
        assert_eq!(image.rgb, [3, 2, 1]);
    }

    #[test]
    fn millimetre_depth_by_scale_and_float_depth_as_is() {
        let mm = 1500u16.to_le_bytes();
        let depth = to_depth(&raw("16UC1", 2, 0, vec![mm[0], mm[1], 0, 0]), 1000.0, 0.0).unwrap();
        assert_eq!(depth.depth_m, [1.5, 0.0]);
        let metres = 2.25f32.to_le_bytes().to_vec();
        assert_eq!(
            to_depth(&raw("32FC1", 1, 0, metres), 1000.0, 2.0)
                .unwrap()
                .depth_m,
            [0.0]
        );
    }

    #[test]
    fn unsupported_encodings_are_named() {
        let error = to_rgb(&raw("yuv422", 1, 0, vec![0, 0])).err().unwrap();
        assert!(
            error.contains("yuv422") && error.contains("rgb8"),
            "{error}"
        );
        let error = to_depth(&raw("8UC3", 1, 0, vec![0; 3]), 1.0, 0.0)
            .err()
            .unwrap();
        assert!(error.contains("8UC3"), "{error}");
    }
}
