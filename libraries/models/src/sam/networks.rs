//! A SAM-contract encoder/decoder pair from one model folder: both sessions opened and checked
//! against each other, the image encoded once per frame, point prompts decoded in batches.

use super::preprocess::{preprocess, resize_point};
use crate::error::ModelError;
use crate::manifest::{Dim, Manifest, NetworkSpec, Task, TensorSpec};
use crate::session::{ModelSession, OutputView, SessionConfig, TensorData, TensorInput};
use core3d_api::OperatorError;
use core3d_operators::mask_generator::automatic::{Consume, DecodedView, PromptDecoder};
use std::time::Duration;

/// The decoder's inputs, in SAM's ONNX order (`segment-anything`'s `SamOnnxModel`).
pub const DECODER_INPUTS: [&str; 6] = [
    "image_embeddings",
    "point_coords",
    "point_labels",
    "mask_input",
    "has_mask_input",
    "orig_im_size",
];
pub const MASKS_OUTPUT: &str = "masks";
pub const IOU_OUTPUT: &str = "iou_predictions";
/// SAM's three multimask outputs come finest first in practice; as levels, coarse to fine.
pub const SAM_LEVEL_CHANNELS: [usize; 3] = [2, 1, 0];

/// An open encoder/decoder pair.
pub struct SamPair {
    encoder: ModelSession,
    decoder: ModelSession,
    /// The encoder's square input side (SAM: 1024).
    resolution: u32,
    mean: [f32; 3],
    std: [f32; 3],
    embedding_shape: Vec<usize>,
    mask_input_shape: Vec<usize>,
    /// Output channels per prompt.
    channels: usize,
    /// Output channel of each granularity level, coarsest first.
    level_channels: Vec<usize>,
    model_name: String,
}

fn field_error(manifest: &Manifest, field: String, message: String) -> ModelError {
    ModelError::field(&manifest.file, field, message)
}

pub(crate) fn fixed_shape(
    manifest: &Manifest,
    network: &NetworkSpec,
    tensor: &TensorSpec,
) -> Result<Vec<usize>, ModelError> {
    tensor
        .shape
        .iter()
        .map(|dim| match dim {
            Dim::Fixed(size) => Ok(*size as usize),
            Dim::Named(name) => Err(field_error(
                manifest,
                format!("networks[{}].{}.shape", network.task, tensor.name),
                format!("dimension `{name}` must be a fixed size for SAM"),
            )),
        })
        .collect()
}

fn find<'a>(
    manifest: &Manifest,
    network: &'a NetworkSpec,
    tensors: &'a [TensorSpec],
    kind: &str,
    name: &str,
) -> Result<&'a TensorSpec, ModelError> {
    tensors.iter().find(|t| t.name == name).ok_or_else(|| {
        let present: Vec<&str> = tensors.iter().map(|t| t.name.as_str()).collect();
        field_error(
            manifest,
            format!("networks[{}].{kind}", network.task),
            format!(
                "SAM's contract needs {kind} `{name}` (this network has: {})",
                present.join(", ")
            ),
        )
    })
}

impl SamPair {
    /// Opens the `sam_encoder` network and the `decoder_task` network (`sam_decoder` or
    /// `semantic_sam`) of `manifest` and checks that they fit together.
    pub fn open(
        manifest: &Manifest,
        decoder_task: Task,
        config: &SessionConfig,
    ) -> Result<Self, ModelError> {
        let encoder_spec = manifest.network(Task::SamEncoder)?;
        let decoder_spec = manifest.network(decoder_task)?;
        let (resolution, mean, std) = Self::check_encoder(manifest, encoder_spec)?;
        let embedding_shape = match encoder_spec.outputs.as_slice() {
            [only] => fixed_shape(manifest, encoder_spec, only)?,
            _ => {
                return Err(field_error(
                    manifest,
                    format!("networks[{}].outputs", encoder_spec.task),
                    "the SAM encoder must have exactly one output, the image embedding".into(),
                ))
            }
        };
        let input_names: Vec<&str> = decoder_spec
            .inputs
            .iter()
            .map(|t| t.name.as_str())
            .collect();
        if input_names != DECODER_INPUTS {
            return Err(field_error(
                manifest,
                format!("networks[{decoder_task}].inputs"),
                format!(
                    "SAM's decoder contract is ({}) in this order, the manifest has ({})",
                    DECODER_INPUTS.join(", "),
                    input_names.join(", ")
                ),
            ));
        }
        let decoder_embedding = fixed_shape(manifest, decoder_spec, &decoder_spec.inputs[0])?;
        if decoder_embedding != embedding_shape {
            return Err(field_error(
                manifest,
                format!("networks[{decoder_task}].inputs.image_embeddings.shape"),
                format!(
                    "the decoder takes embeddings of shape {decoder_embedding:?} but the encoder \
                     makes {embedding_shape:?}: the encoder and decoder are not a pair"
                ),
            ));
        }
        let mask_input_shape = fixed_shape(manifest, decoder_spec, &decoder_spec.inputs[3])?;
        let masks = find(
            manifest,
            decoder_spec,
            &decoder_spec.outputs,
            "outputs",
            MASKS_OUTPUT,
        )?;
        find(
            manifest,
            decoder_spec,
            &decoder_spec.outputs,
            "outputs",
            IOU_OUTPUT,
        )?;
        let channels = match masks.shape.as_slice() {
            [_, Dim::Fixed(channels), _, _] if *channels > 0 => *channels as usize,
            _ => {
                return Err(field_error(
                    manifest,
                    format!("networks[{decoder_task}].outputs.masks.shape"),
                    format!(
                        "expected [B, K, H, W] with a fixed number K of masks per prompt, got {}",
                        masks.shape_text()
                    ),
                ))
            }
        };
        let default =
            (decoder_task == Task::SamDecoder && channels == 3).then_some(&SAM_LEVEL_CHANNELS[..]);
        let level_channels = read_level_channels(manifest, decoder_spec, channels, default)?;
        let encoder = ModelSession::open(manifest, Task::SamEncoder, config)?;
        let decoder = ModelSession::open(manifest, decoder_task, config)?;
        Ok(Self {
            encoder,
            decoder,
            resolution,
            mean,
            std,
            embedding_shape,
            mask_input_shape,
            channels,
            level_channels,
            model_name: manifest.name.clone(),
        })
    }

    /// The encoder takes `[1, 3, S, S]` with `resolution: [S, S]`, mean and std.
    fn check_encoder(
        manifest: &Manifest,
        spec: &NetworkSpec,
    ) -> Result<(u32, [f32; 3], [f32; 3]), ModelError> {
        let field = |name: &str| format!("networks[{}].{name}", spec.task);
        let Some([height, width]) = spec.resolution else {
            return Err(field_error(
                manifest,
                field("resolution"),
                "the SAM encoder needs its input resolution [S, S]".into(),
            ));
        };
        if height != width || height == 0 {
            return Err(field_error(
                manifest,
                field("resolution"),
                format!(
                    "SAM's encoder takes a square padded image; resolution is [{height}, {width}]"
                ),
            ));
        }
        check_image_input(manifest, spec, [height, width], "the SAM encoder")?;
        let (Some(mean), Some(std)) = (spec.mean, spec.std) else {
            return Err(field_error(
                manifest,
                field("mean"),
                "the SAM encoder needs mean and std".into(),
            ));
        };
        Ok((height, mean, std))
    }

    pub fn level_channels(&self) -> &[usize] {
        &self.level_channels
    }

    pub fn channels(&self) -> usize {
        self.channels
    }

    pub fn model_name(&self) -> &str {
        &self.model_name
    }

    /// Time spent inside onnxruntime by both sessions.
    pub fn run_time(&self) -> Duration {
        self.encoder.run_time() + self.decoder.run_time()
    }

    /// Encodes one frame; the returned decoder answers prompts on it.
    pub fn encode(
        &mut self,
        rgb: &[u8],
        width: u32,
        height: u32,
    ) -> Result<FrameDecoder<'_>, ModelError> {
        let input = preprocess(rgb, width, height, self.resolution, self.mean, self.std)?;
        let shape = [1, 3, self.resolution as usize, self.resolution as usize];
        let outputs = self.encoder.run(&[TensorInput {
            shape: &shape,
            data: TensorData::F32(&input),
        }])?;
        let embedding = outputs
            .into_iter()
            .next()
            .ok_or_else(|| ModelError::Input("the SAM encoder returned nothing".into()))?;
        if embedding.shape != self.embedding_shape {
            return Err(ModelError::Run {
                path: self.encoder.path().to_path_buf(),
                message: format!(
                    "the embedding has shape {:?}, the manifest says {:?}",
                    embedding.shape, self.embedding_shape
                ),
            });
        }
        let embedding = embedding.f32()?.to_vec();
        let mask_input = vec![0.0f32; self.mask_input_shape.iter().product()];
        Ok(FrameDecoder {
            pair: self,
            embedding,
            mask_input,
            width,
            height,
        })
    }
}

/// The decoder bound to one encoded frame.
pub struct FrameDecoder<'a> {
    pair: &'a mut SamPair,
    embedding: Vec<f32>,
    mask_input: Vec<f32>,
    width: u32,
    height: u32,
}

impl FrameDecoder<'_> {
    /// Decodes `points` and hands `consume` the answer read in place from onnxruntime's
    /// output buffers.
    fn decode_batch(
        &mut self,
        points: &[[f32; 2]],
        consume: &mut Consume<'_>,
    ) -> Result<(), OperatorError> {
        let prompts = points.len();
        // Each prompt: the point (label 1) and SAM's padding point (0, 0) with label -1, as
        // SamPredictor adds when no box is given.
        let mut coords = Vec::with_capacity(prompts * 4);
        let mut labels = Vec::with_capacity(prompts * 2);
        for &point in points {
            let [x, y] = resize_point(point, self.height, self.width, self.pair.resolution);
            coords.extend_from_slice(&[x, y, 0.0, 0.0]);
            labels.extend_from_slice(&[1.0, -1.0]);
        }
        let orig = [self.height as f32, self.width as f32];
        let pair = &mut *self.pair;
        let (width, height, channels) = (self.width, self.height, pair.channels);
        let path = pair.decoder.path().to_path_buf();
        pair.decoder.run_with(
            &[
                TensorInput {
                    shape: &pair.embedding_shape,
                    data: TensorData::F32(&self.embedding),
                },
                TensorInput {
                    shape: &[prompts, 2, 2],
                    data: TensorData::F32(&coords),
                },
                TensorInput {
                    shape: &[prompts, 2],
                    data: TensorData::F32(&labels),
                },
                TensorInput {
                    shape: &pair.mask_input_shape,
                    data: TensorData::F32(&self.mask_input),
                },
                TensorInput {
                    shape: &[1],
                    data: TensorData::F32(&[0.0]),
                },
                TensorInput {
                    shape: &[2],
                    data: TensorData::F32(&orig),
                },
            ],
            |outputs| {
                let view = answer_view(outputs, &path, prompts, channels, width, height)?;
                consume(view)
            },
        )?
    }
}

/// The decoder's `masks` and `iou_predictions`, checked against the batch asked for.
fn answer_view<'a>(
    outputs: &[OutputView<'a>],
    path: &std::path::Path,
    prompts: usize,
    k: usize,
    width: u32,
    height: u32,
) -> Result<DecodedView<'a>, ModelError> {
    let run_error = |message: String| ModelError::Run {
        path: path.to_path_buf(),
        message,
    };
    let find = |name: &str| outputs.iter().find(|o| o.name == name);
    let (Some(masks), Some(iou)) = (find(MASKS_OUTPUT), find(IOU_OUTPUT)) else {
        return Err(run_error(format!(
            "the decoder did not return `{MASKS_OUTPUT}` and `{IOU_OUTPUT}`"
        )));
    };
    let (h, w) = (height as usize, width as usize);
    if masks.shape != [prompts, k, h, w] || iou.shape != [prompts, k] {
        return Err(run_error(format!(
            "for {prompts} prompts on a {width}x{height} frame the decoder returned masks {:?} and IoU {:?}; expected [{prompts}, {k}, {h}, {w}] and [{prompts}, {k}]",
            masks.shape, iou.shape
        )));
    }
    Ok(DecodedView {
        prompts,
        channels: k,
        width,
        height,
        logits: masks.f32()?,
        predicted_iou: iou.f32()?,
        upscale: None,
    })
}

impl PromptDecoder for FrameDecoder<'_> {
    fn decode(
        &mut self,
        points: &[[f32; 2]],
        consume: &mut Consume<'_>,
    ) -> Result<(), OperatorError> {
        self.decode_batch(points, consume)
    }
}

/// `extra.level_channels`: the output channel of each granularity level, level 1 (coarsest)
/// first; `default` when the manifest has none.
pub(crate) fn read_level_channels(
    manifest: &Manifest,
    spec: &NetworkSpec,
    channels: usize,
    default: Option<&[usize]>,
) -> Result<Vec<usize>, ModelError> {
    let field = format!("networks[{}].extra.level_channels", spec.task);
    let Some(value) = spec.extra.get("level_channels") else {
        return default.map(<[usize]>::to_vec).ok_or_else(|| {
            field_error(
                manifest,
                field.clone(),
                format!("a {channels}-output granularity decoder must list the output channel of each level, level 1 (coarsest) first"),
            )
        });
    };
    let levels: Vec<usize> = serde_json::from_value(value.clone()).map_err(|e| {
        field_error(
            manifest,
            field.clone(),
            format!("expected a list of channel numbers: {e}"),
        )
    })?;
    if levels.is_empty() || levels.iter().any(|&c| c >= channels) {
        return Err(field_error(
            manifest,
            field,
            format!(
                "{levels:?} must name channels of the decoder's {channels} outputs (0..{channels})"
            ),
        ));
    }
    Ok(levels)
}

/// An image encoder's one input is `[1, 3, height, width]`, the manifest's `resolution`.
pub(crate) fn check_image_input(
    manifest: &Manifest,
    spec: &NetworkSpec,
    [height, width]: [u32; 2],
    encoder: &str,
) -> Result<(), ModelError> {
    let field = format!("networks[{}].inputs", spec.task);
    let input = match spec.inputs.as_slice() {
        [only] => fixed_shape(manifest, spec, only)?,
        _ => {
            return Err(field_error(
                manifest,
                field,
                format!("{encoder} must have exactly one input, the image"),
            ))
        }
    };
    if input != [1, 3, height as usize, width as usize] {
        return Err(field_error(
            manifest,
            field,
            format!(
                "the encoder input has shape {input:?} but resolution [{height}, {width}] needs [1, 3, {height}, {width}]"
            ),
        ));
    }
    Ok(())
}
