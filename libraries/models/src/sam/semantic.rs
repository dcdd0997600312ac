//! Semantic-SAM's encoder/decoder pair (the `semantic_sam_encoder` and `semantic_sam` networks
//! that `tools/export_semantic_sam.py` writes): the frame preprocessed as Semantic-SAM does
//! (short side resized with Pillow's bicubic filter, normalised in 0..255, zero-padded at the
//! bottom and right to the encoder's fixed input), the encoder's feature maps handed to the
//! decoder unchanged, point prompts sent as Semantic-SAM's automatic generator sends them (a
//! box of 0.005 around the point, normalised to the padded input), and the decoder's
//! low-resolution logits of all six granularity queries upscaled only for the candidates that
//! pass the predicted-IoU filter.

use super::networks::{
    check_image_input, fixed_shape, read_level_channels, DECODER_INPUTS, IOU_OUTPUT, MASKS_OUTPUT,
};
use crate::error::ModelError;
use crate::manifest::{Dim, Manifest, NetworkSpec, Task};
use crate::resample::{resize_rgb, Filter};
use crate::session::{ModelSession, SessionConfig, TensorData, TensorInput};
use core3d_api::OperatorError;
use core3d_operators::mask_generator::automatic::{Consume, DecodedView, PromptDecoder};
use core3d_operators::mask_generator::upscale::{Upscale, UpscaleSizes};
use serde::Deserialize;
use std::time::Duration;

/// The decoder's prompt input: `[B, 4]` boxes `(x, y, w, h)` normalised to the padded input.
pub const POINTS_INPUT: &str = "points";
/// The side of the box Semantic-SAM's automatic generator puts around each point, as a
/// fraction of the resized image (`tasks/automatic_mask_generator.py`: `[[0.005, 0.005]]`).
pub const POINT_BOX: f32 = 0.005;

/// `extra.preprocess` of the encoder: how Semantic-SAM prepares an image.
#[derive(Clone, Debug, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SemanticSamPreprocess {
    /// `short_side`: torchvision's `Resize(short_side)`.
    pub resize: String,
    pub short_side: u32,
    /// `bicubic`: Pillow's BICUBIC, as torchvision's resize of a PIL image.
    pub interpolation: String,
    /// The padding multiple of Semantic-SAM itself (`SIZE_DIVISIBILITY`).
    pub size_divisibility: u32,
    /// Per-channel mean and std on the 0..255 scale.
    pub pixel_mean: [f32; 3],
    pub pixel_std: [f32; 3],
    /// The resized size `[height, width]` of the frame size the export was made for.
    #[serde(default)]
    pub image_size: Option<[u32; 2]>,
}

/// torchvision's `Resize(short)` output `(height, width)`: the short side to `short`, the long
/// side `int(short * long / short_side)` (truncated); an image already of that size is kept.
pub fn short_side_shape(height: u32, width: u32, short: u32) -> (u32, u32) {
    let (small, large) = (height.min(width), height.max(width));
    let scaled = (short as f64 * large as f64 / small as f64) as u32;
    if width <= height {
        (scaled, short)
    } else {
        (short, scaled)
    }
}

fn round_up(value: u32, multiple: u32) -> u32 {
    value.div_ceil(multiple.max(1)) * multiple.max(1)
}

/// An open Semantic-SAM pair.
pub struct SemanticSamPair {
    encoder: ModelSession,
    decoder: ModelSession,
    preprocess: SemanticSamPreprocess,
    /// The encoder's fixed input `(height, width)`.
    padded: (u32, u32),
    /// The encoder's outputs, which are the decoder's first inputs: names and shapes.
    features: Vec<(String, Vec<usize>)>,
    /// The decoder's mask logits `(width, height)`.
    low: (usize, usize),
    channels: usize,
    level_channels: Vec<usize>,
    warned_padding: bool,
}

fn field_error(manifest: &Manifest, field: String, message: String) -> ModelError {
    ModelError::field(&manifest.file, field, message)
}

impl SemanticSamPair {
    pub fn open(manifest: &Manifest, config: &SessionConfig) -> Result<Self, ModelError> {
        let encoder_spec = manifest.network(Task::SemanticSamEncoder)?;
        let decoder_spec = manifest.network(Task::SemanticSam)?;
        let at = |spec: &NetworkSpec, name: &str| format!("networks[{}].{name}", spec.task);
        let decoder_names: Vec<&str> = decoder_spec
            .inputs
            .iter()
            .map(|t| t.name.as_str())
            .collect();
        if decoder_names == DECODER_INPUTS {
            return Err(field_error(
                manifest,
                at(decoder_spec, "inputs"),
                "this decoder has SAM's inputs: it was written for core3d's earlier semantic_sam \
                 contract; re-export the folder with tools/export_semantic_sam.py"
                    .into(),
            ));
        }
        let preprocess = read_preprocess(manifest, encoder_spec)?;
        let padded = check_encoder_input(manifest, encoder_spec)?;
        let features: Vec<(String, Vec<usize>)> = encoder_spec
            .outputs
            .iter()
            .map(|t| Ok((t.name.clone(), fixed_shape(manifest, encoder_spec, t)?)))
            .collect::<Result<_, ModelError>>()?;
        let mut expected: Vec<String> = features.iter().map(|(n, _)| n.clone()).collect();
        expected.push(POINTS_INPUT.into());
        if decoder_names != expected {
            return Err(field_error(
                manifest,
                at(decoder_spec, "inputs"),
                format!(
                    "Semantic-SAM's decoder takes the encoder's outputs and then `{POINTS_INPUT}` ({}), the manifest has ({})",
                    expected.join(", "),
                    decoder_names.join(", ")
                ),
            ));
        }
        for ((name, shape), tensor) in features.iter().zip(&decoder_spec.inputs) {
            let taken = fixed_shape(manifest, decoder_spec, tensor)?;
            if &taken != shape {
                return Err(field_error(
                    manifest,
                    at(decoder_spec, &format!("inputs.{name}.shape")),
                    format!(
                        "the decoder takes {taken:?} but the encoder makes {shape:?}: the encoder and decoder are not a pair"
                    ),
                ));
            }
        }
        let (channels, low) = read_masks_output(manifest, decoder_spec)?;
        check_upscale(manifest, decoder_spec)?;
        let level_channels = read_level_channels(manifest, decoder_spec, channels, None)?;
        let encoder = ModelSession::open(manifest, Task::SemanticSamEncoder, config)?;
        let decoder = ModelSession::open(manifest, Task::SemanticSam, config)?;
        Ok(Self {
            encoder,
            decoder,
            preprocess,
            padded,
            features,
            low,
            channels,
            level_channels,
            warned_padding: false,
        })
    }

    pub fn level_channels(&self) -> &[usize] {
        &self.level_channels
    }

    pub fn model_name(&self) -> &str {
        self.encoder.model_name()
    }

    pub fn run_time(&self) -> Duration {
        self.encoder.run_time() + self.decoder.run_time()
    }

    /// Encodes one frame; the returned decoder answers prompts on it.
    pub fn encode(
        &mut self,
        rgb: &[u8],
        width: u32,
        height: u32,
    ) -> Result<SemanticFrameDecoder<'_>, ModelError> {
        let (input, (image_h, image_w)) =
            encoder_input(rgb, width, height, &self.preprocess, self.padded)?;
        let divisible = self.preprocess.size_divisibility;
        let semantic_sam_padding = (round_up(image_h, divisible), round_up(image_w, divisible));
        if !self.warned_padding && semantic_sam_padding != self.padded {
            self.warned_padding = true;
            let (padded_h, padded_w) = self.padded;
            tracing::warn!(
                "{}: a {width}x{height} frame resizes to {image_w}x{image_h}, which Semantic-SAM pads to a multiple of {divisible}, but this export's encoder takes {padded_w}x{padded_h}: the extra padding changes the masks slightly; export for this frame size (--image-size {width}x{height}) to get Semantic-SAM's own",
                self.encoder.model_name()
            );
        }
        let shape = [1, 3, self.padded.0 as usize, self.padded.1 as usize];
        let outputs = self.encoder.run(&[TensorInput {
            shape: &shape,
            data: TensorData::F32(&input),
        }])?;
        let mut features = Vec::with_capacity(self.features.len());
        for (output, (name, shape)) in outputs.into_iter().zip(&self.features) {
            if &output.shape != shape {
                return Err(ModelError::Run {
                    path: self.encoder.path().to_path_buf(),
                    message: format!(
                        "output `{name}` has shape {:?}, the manifest says {shape:?}",
                        output.shape
                    ),
                });
            }
            features.push(output.f32()?.to_vec());
        }
        let upscale = Upscale::new(UpscaleSizes {
            low: self.low,
            padded: (self.padded.1 as usize, self.padded.0 as usize),
            image: (image_w as usize, image_h as usize),
            frame: (width as usize, height as usize),
        })
        .map_err(|e| ModelError::Input(e.to_string()))?;
        Ok(SemanticFrameDecoder {
            pair: self,
            features,
            upscale,
            image: (image_w, image_h),
            width,
            height,
        })
    }
}

/// The encoder input `[1, 3, padded_h, padded_w]` for a row-major RGB frame, and the resized
/// image's `(height, width)` inside it (top-left; the rest is 0, as Semantic-SAM pads after
/// normalising).
pub fn encoder_input(
    rgb: &[u8],
    width: u32,
    height: u32,
    preprocess: &SemanticSamPreprocess,
    (padded_h, padded_w): (u32, u32),
) -> Result<(Vec<f32>, (u32, u32)), ModelError> {
    if width == 0 || height == 0 || rgb.len() != width as usize * height as usize * 3 {
        return Err(ModelError::Input(format!(
            "an image of {width}x{height} with {} bytes of RGB cannot go to the Semantic-SAM encoder",
            rgb.len()
        )));
    }
    let (new_h, new_w) = short_side_shape(height, width, preprocess.short_side);
    if new_h > padded_h || new_w > padded_w || new_h == 0 || new_w == 0 {
        return Err(ModelError::Input(format!(
            "a {width}x{height} frame resizes to {new_w}x{new_h} (short side {}), which does not fit the Semantic-SAM encoder's fixed input {padded_w}x{padded_h}; export the model for this frame size (tools/export_semantic_sam.py --image-size {width}x{height})",
            preprocess.short_side
        )));
    }
    let resized = if (new_h, new_w) == (height, width) {
        rgb.to_vec()
    } else {
        resize_rgb(
            rgb,
            width as usize,
            height as usize,
            [new_w as usize, new_h as usize],
            Filter::Bicubic,
        )
    };
    let plane = padded_h as usize * padded_w as usize;
    let mut tensor = vec![0.0f32; 3 * plane];
    let (mean, std) = (preprocess.pixel_mean, preprocess.pixel_std);
    for (index, pixel) in resized.chunks_exact(3).enumerate() {
        let (x, y) = (index % new_w as usize, index / new_w as usize);
        let at = y * padded_w as usize + x;
        for c in 0..3 {
            tensor[c * plane + at] = (f32::from(pixel[c]) - mean[c]) / std[c];
        }
    }
    Ok((tensor, (new_h, new_w)))
}

fn read_preprocess(
    manifest: &Manifest,
    spec: &NetworkSpec,
) -> Result<SemanticSamPreprocess, ModelError> {
    let field = format!("networks[{}].extra.preprocess", spec.task);
    let Some(value) = spec.extra.get("preprocess") else {
        return Err(field_error(
            manifest,
            field,
            "the Semantic-SAM encoder must describe its preprocessing (resize, short_side, interpolation, size_divisibility, pixel_mean, pixel_std)".into(),
        ));
    };
    let preprocess: SemanticSamPreprocess = serde_json::from_value(value.clone())
        .map_err(|e| field_error(manifest, field.clone(), e.to_string()))?;
    if preprocess.resize != "short_side" || preprocess.interpolation != "bicubic" {
        return Err(field_error(
            manifest,
            field,
            format!(
                "core3d reproduces Semantic-SAM's `short_side` resize with `bicubic` interpolation, not `{}` with `{}`",
                preprocess.resize, preprocess.interpolation
            ),
        ));
    }
    if preprocess.short_side == 0 || preprocess.pixel_std.iter().any(|&s| s <= 0.0) {
        return Err(field_error(
            manifest,
            field,
            "short_side and every pixel_std must be positive".into(),
        ));
    }
    Ok(preprocess)
}

/// The encoder takes `images [1, 3, H, W]` with `resolution: [H, W]`.
fn check_encoder_input(manifest: &Manifest, spec: &NetworkSpec) -> Result<(u32, u32), ModelError> {
    let field = |name: &str| format!("networks[{}].{name}", spec.task);
    let Some([height, width]) = spec.resolution else {
        return Err(field_error(
            manifest,
            field("resolution"),
            "the Semantic-SAM encoder needs its fixed input size [height, width]".into(),
        ));
    };
    check_image_input(manifest, spec, [height, width], "the Semantic-SAM encoder")?;
    if spec.outputs.is_empty() {
        return Err(field_error(
            manifest,
            field("outputs"),
            "the Semantic-SAM encoder returns the feature maps the decoder takes".into(),
        ));
    }
    Ok((height, width))
}

/// `extra.upscale`, where given, must be the interpolation core3d does: PyTorch's bilinear with
/// `align_corners=False` to the padded input, then the crop.
fn check_upscale(manifest: &Manifest, spec: &NetworkSpec) -> Result<(), ModelError> {
    let Some(upscale) = spec.extra.get("upscale") else {
        return Ok(());
    };
    let mode = upscale.get("mode").and_then(|v| v.as_str());
    let corners = upscale.get("align_corners").and_then(|v| v.as_bool());
    if mode != Some("bilinear") || corners != Some(false) {
        return Err(field_error(
            manifest,
            format!("networks[{}].extra.upscale", spec.task),
            format!("core3d upscales the logits bilinearly with align_corners false; this decoder asks for {upscale}"),
        ));
    }
    Ok(())
}

/// `masks [B, K, h, w]` with fixed K, h, w, and `iou_predictions [B, K]`: `(K, (w, h))`.
fn read_masks_output(
    manifest: &Manifest,
    spec: &NetworkSpec,
) -> Result<(usize, (usize, usize)), ModelError> {
    let find = |name: &str| spec.outputs.iter().find(|t| t.name == name);
    let (Some(masks), Some(_)) = (find(MASKS_OUTPUT), find(IOU_OUTPUT)) else {
        return Err(field_error(
            manifest,
            format!("networks[{}].outputs", spec.task),
            format!("Semantic-SAM's decoder returns `{MASKS_OUTPUT}` and `{IOU_OUTPUT}`"),
        ));
    };
    match masks.shape.as_slice() {
        [_, Dim::Fixed(k), Dim::Fixed(h), Dim::Fixed(w)] if *k > 0 && *h > 0 && *w > 0 => {
            Ok((*k as usize, (*w as usize, *h as usize)))
        }
        _ => Err(field_error(
            manifest,
            format!("networks[{}].outputs.masks.shape", spec.task),
            format!(
                "expected [B, K, h, w] low-resolution logits with fixed K, h and w, got {}",
                masks.shape_text()
            ),
        )),
    }
}

/// The decoder bound to one encoded frame.
pub struct SemanticFrameDecoder<'a> {
    pair: &'a mut SemanticSamPair,
    features: Vec<Vec<f32>>,
    upscale: Upscale,
    /// The resized image's `(width, height)`.
    image: (u32, u32),
    width: u32,
    height: u32,
}

impl SemanticFrameDecoder<'_> {
    /// The `points` input: each frame point normalised to the resized image and then to the
    /// padded input, with Semantic-SAM's 0.005 box around it (`evaluate_demo`'s scaling).
    fn prompt_boxes(&self, points: &[[f32; 2]]) -> Vec<f32> {
        let (padded_h, padded_w) = self.pair.padded;
        let (image_w, image_h) = (self.image.0 as f32, self.image.1 as f32);
        // As Semantic-SAM: `points * [w, h, w, h] / [pw, ph, pw, ph]`, in float32.
        let scale_x = |v: f32| v * image_w / padded_w as f32;
        let scale_y = |v: f32| v * image_h / padded_h as f32;
        let mut boxes = Vec::with_capacity(points.len() * 4);
        for &[x, y] in points {
            let nx = (x as f64 / self.width as f64) as f32;
            let ny = (y as f64 / self.height as f64) as f32;
            boxes.extend_from_slice(&[
                scale_x(nx),
                scale_y(ny),
                scale_x(POINT_BOX),
                scale_y(POINT_BOX),
            ]);
        }
        boxes
    }
}

impl PromptDecoder for SemanticFrameDecoder<'_> {
    fn decode(
        &mut self,
        points: &[[f32; 2]],
        consume: &mut Consume<'_>,
    ) -> Result<(), OperatorError> {
        let boxes = self.prompt_boxes(points);
        let prompts = points.len();
        let pair = &mut *self.pair;
        let mut inputs: Vec<TensorInput<'_>> = pair
            .features
            .iter()
            .zip(&self.features)
            .map(|((_, shape), data)| TensorInput {
                shape,
                data: TensorData::F32(data),
            })
            .collect();
        let box_shape = [prompts, 4];
        inputs.push(TensorInput {
            shape: &box_shape,
            data: TensorData::F32(&boxes),
        });
        let (k, (low_w, low_h)) = (pair.channels, pair.low);
        let path = pair.decoder.path().to_path_buf();
        let (upscale, width, height) = (&self.upscale, self.width, self.height);
        pair.decoder.run_with(&inputs, |outputs| {
            let find = |name: &str| outputs.iter().find(|o| o.name == name);
            let (Some(masks), Some(iou)) = (find(MASKS_OUTPUT), find(IOU_OUTPUT)) else {
                return Err(OperatorError::from(ModelError::Run {
                    path: path.clone(),
                    message: format!("the decoder did not return `{MASKS_OUTPUT}` and `{IOU_OUTPUT}`"),
                }));
            };
            if masks.shape != [prompts, k, low_h, low_w] || iou.shape != [prompts, k] {
                return Err(OperatorError::from(ModelError::Run {
                    path: path.clone(),
                    message: format!(
                        "for {prompts} prompts the decoder returned masks {:?} and IoU {:?}; expected [{prompts}, {k}, {low_h}, {low_w}] and [{prompts}, {k}]",
                        masks.shape, iou.shape
                    ),
                }));
            }
            consume(DecodedView {
                prompts,
                channels: k,
                width,
                height,
                logits: masks.f32()?,
                predicted_iou: iou.f32()?,
                upscale: Some(upscale),
            })
        })?
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_short_side_goes_to_640_and_the_long_side_is_truncated() {
        // 1200 x 680: 640 * 1200 / 680 = 1129.41 -> 1129 (torchvision's int()).
        assert_eq!(short_side_shape(680, 1200, 640), (640, 1129));
        // Portrait: the width is the short side.
        assert_eq!(short_side_shape(1200, 680, 640), (1129, 640));
        // Already at the size: unchanged; upscaling works the same way.
        assert_eq!(short_side_shape(640, 1129, 640), (640, 1129));
        assert_eq!(short_side_shape(480, 640, 640), (640, 853)); // 853.33
        assert_eq!(short_side_shape(32, 32, 64), (64, 64));
        assert_eq!(round_up(1129, 32), 1152);
        assert_eq!(round_up(640, 32), 640);
    }

    fn preprocess(short_side: u32) -> SemanticSamPreprocess {
        SemanticSamPreprocess {
            resize: "short_side".into(),
            short_side,
            interpolation: "bicubic".into(),
            size_divisibility: 32,
            pixel_mean: [100.0, 50.0, 0.0],
            pixel_std: [50.0, 25.0, 5.0],
            image_size: None,
        }
    }

    #[test]
    fn pixels_are_normalised_on_the_255_scale_and_padded_with_zero() {
        // A 2 x 1 frame already at its short side (1): kept as is, in a 2 x 4 input.
        let rgb = [200, 100, 10, 0, 0, 0];
        let (tensor, image) = encoder_input(&rgb, 2, 1, &preprocess(1), (2, 4)).expect("tensor");
        assert_eq!(image, (1, 2));
        let plane = 8;
        // Red: (200 - 100) / 50 = 2, then (0 - 100) / 50 = -2; the rest of row 0 and row 1: 0.
        assert_eq!(&tensor[..plane], &[2.0, -2.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]);
        // Green (100 - 50) / 25 = 2; blue (10 - 0) / 5 = 2.
        assert_eq!(tensor[plane], 2.0);
        assert_eq!(tensor[2 * plane], 2.0);
    }

    #[test]
    fn frames_are_resized_with_pillows_bicubic_and_must_fit() {
        // A uniform 4 x 2 frame resized to short side 4 (8 x 4): still uniform.
        let rgb = [150u8; 4 * 2 * 3];
        let (tensor, image) = encoder_input(&rgb, 4, 2, &preprocess(4), (4, 8)).expect("tensor");
        assert_eq!(image, (4, 8));
        assert!(
            tensor[..32].iter().all(|&v| v == 1.0),
            "{:?}",
            &tensor[..32]
        );
        // 8 x 4 does not fit a 4 x 4 input: the error says which export would.
        let error = encoder_input(&rgb, 4, 2, &preprocess(4), (4, 4)).unwrap_err();
        let text = error.to_string();
        assert!(
            text.contains("resizes to 8x4") && text.contains("--image-size 4x2"),
            "{text}"
        );
        let error = encoder_input(&rgb[..5], 4, 2, &preprocess(4), (4, 8)).unwrap_err();
        assert!(error.to_string().contains("5 bytes"), "{error}");
    }
}
