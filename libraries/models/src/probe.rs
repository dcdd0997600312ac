//! One mask through the context-aware embedder, with everything a user debugging a label
//! needs: the five boxes, the per-crop embeddings, the weights, the combination and the top
//! labels (`core3d embed`).

use crate::classes::{ClassPrompts, DEFAULT_TEMPLATE};
use crate::clip::context::{ContextEmbedder, ContextParams, CropKind, CropSet};
use crate::clip::{ClipImageEncoder, ClipTextEncoder};
use crate::error::ModelError;
use crate::manifest::{Manifest, Task};
use crate::ops::ClassTexts;
use crate::session::SessionConfig;
use core3d_api::Mask;
use serde::Serialize;
use std::collections::BTreeMap;
use std::path::Path;

#[derive(Clone, Debug, Serialize)]
pub struct EmbedReport {
    pub crops: BTreeMap<&'static str, [u32; 4]>,
    pub crop_embeddings: BTreeMap<&'static str, Vec<f32>>,
    pub weights: BTreeMap<&'static str, f32>,
    pub embedding: Vec<f32>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub labels: Option<Vec<(String, f32)>>,
    /// The preprocessed crops as fed to the encoder ([5, 3, H, W]), for `--dump-crops`.
    #[serde(skip)]
    pub preprocessed: Vec<f32>,
}

/// Reads an RGB image (any format `image` reads, converted to 8-bit RGB).
pub fn read_rgb(path: &Path) -> Result<image::RgbImage, ModelError> {
    let image = image::open(path)
        .map_err(|e| ModelError::io(path, format!("cannot read the image: {e}")))?;
    Ok(image.to_rgb8())
}

/// The mask of the non-zero pixels of a mask image, which must be `width` x `height`.
pub fn read_mask(path: &Path, width: u32, height: u32) -> Result<Mask, ModelError> {
    let image = image::open(path)
        .map_err(|e| ModelError::io(path, format!("cannot read the mask image: {e}")))?;
    if (image.width(), image.height()) != (width, height) {
        return Err(ModelError::io(
            path,
            format!(
                "the mask is {}x{} but the image is {width}x{height}",
                image.width(),
                image.height()
            ),
        ));
    }
    let rgba = image.to_rgba16();
    let pixels: Vec<(u32, u32)> = rgba
        .enumerate_pixels()
        .filter(|(_, _, p)| p.0[0] != 0 || p.0[1] != 0 || p.0[2] != 0)
        .map(|(x, y, _)| (x, y))
        .collect();
    Mask::from_pixels(&pixels, 1.0, 0).ok_or_else(|| {
        ModelError::io(
            path,
            "the mask is empty: no non-zero pixel (a non-zero pixel is in the mask)",
        )
    })
}

/// Embeds one mask of `image` with the context-aware embedder of `folder`.
pub fn embed_mask(
    folder: &Path,
    image: &Path,
    mask: &Path,
    labels: Option<&Path>,
    params: ContextParams,
    config: &SessionConfig,
) -> Result<EmbedReport, ModelError> {
    let manifest = Manifest::load(folder)?;
    manifest.network(Task::ClipImage)?;
    let rgb = read_rgb(image)?;
    let (width, height) = rgb.dimensions();
    let mask = read_mask(mask, width, height)?;
    let encoder = ClipImageEncoder::open(&manifest, config, 5)?;
    let mut embedder = ContextEmbedder {
        encoder,
        crop_set: CropSet::Context(params),
    };
    let crop_len = embedder.encoder.crop_len();
    let mut preprocessed = vec![0.0; 5 * crop_len];
    let boxes = params.boxes(mask.bbox, width, height);
    for (index, kind) in CropKind::ALL.into_iter().enumerate() {
        embedder.encoder.preprocess_region(
            rgb.as_raw(),
            width,
            boxes[index],
            &mask,
            kind.zeroing(),
            &mut preprocessed[index * crop_len..(index + 1) * crop_len],
        );
    }
    let result = embedder
        .embed(rgb.as_raw(), width, height, &[&mask])?
        .remove(0);
    let labels = match labels {
        Some(file) => {
            let mut text = ClipTextEncoder::open(&manifest, config, 32)?;
            let file_text = file
                .to_str()
                .ok_or_else(|| ModelError::io(file, "not a UTF-8 path"))?;
            let prompts = ClassPrompts {
                classes: file_text.to_string(),
                template: DEFAULT_TEMPLATE.to_string(),
                templates: Vec::new(),
            };
            let classes = ClassTexts::embed(&mut text, &prompts)?;
            Some(
                classes
                    .ranked(&result.embedding)
                    .into_iter()
                    .take(5)
                    .map(|(index, score)| (classes.names[index].clone(), score))
                    .collect(),
            )
        }
        None => None,
    };
    let weights = params.weights();
    Ok(EmbedReport {
        crops: result
            .crops
            .iter()
            .map(|(kind, b)| (kind.name(), [b.x0, b.y0, b.x1, b.y1]))
            .collect(),
        crop_embeddings: result
            .crops
            .iter()
            .zip(&result.crop_embeddings)
            .map(|((kind, _), e)| (kind.name(), e.clone()))
            .collect(),
        weights: CropKind::ALL
            .iter()
            .zip(weights)
            .map(|(kind, w)| (kind.name(), w))
            .collect(),
        embedding: result.embedding,
        labels,
        preprocessed,
    })
}
