//! The CLIP image and text encoders over [`ModelSession`]s, batched, L2-normalised outputs.

use super::crops::preprocess_into;
use super::tokenizer::ClipTokenizer;
use crate::error::ModelError;
use crate::manifest::{Manifest, Task};
use crate::session::{ModelSession, SessionConfig, TensorData, TensorInput};
use image::RgbImage;

/// Scales `vector` to unit length (left as is when it is zero).
pub fn l2_normalise(vector: &mut [f32]) {
    let norm = vector.iter().map(|v| v * v).sum::<f32>().sqrt();
    if norm > 0.0 && norm.is_finite() {
        vector.iter_mut().for_each(|v| *v /= norm);
    }
}

pub fn cosine(a: &[f32], b: &[f32]) -> f32 {
    let dot: f32 = a.iter().zip(b).map(|(x, y)| x * y).sum();
    let na = a.iter().map(|v| v * v).sum::<f32>().sqrt();
    let nb = b.iter().map(|v| v * v).sum::<f32>().sqrt();
    if na == 0.0 || nb == 0.0 {
        0.0
    } else {
        dot / (na * nb)
    }
}

fn embeddings_from(
    output: &crate::session::TensorOutput,
    count: usize,
    dim: usize,
) -> Result<Vec<Vec<f32>>, ModelError> {
    let values = output.f32()?;
    if output.shape != [count, dim] {
        return Err(ModelError::Input(format!(
            "output `{}` has shape {:?}, expected [{count}, {dim}]",
            output.name, output.shape
        )));
    }
    Ok(values
        .chunks_exact(dim)
        .map(|chunk| {
            let mut embedding = chunk.to_vec();
            l2_normalise(&mut embedding);
            embedding
        })
        .collect())
}

/// Rows per run and whether the network fixes them: a fixed batch axis wins over the param.
fn batch_of(fixed: Option<u64>, requested: usize) -> (usize, bool) {
    match fixed {
        Some(rows) if rows > 0 => (rows as usize, true),
        _ => (requested.max(1), false),
    }
}

/// The `clip_image` network of a model folder.
pub struct ClipImageEncoder {
    session: ModelSession,
    resolution: [u32; 2],
    mean: [f32; 3],
    std: [f32; 3],
    dim: usize,
    batch_size: usize,
    /// The network's batch axis is fixed at `batch_size`: partial batches are padded.
    fixed_batch: bool,
    crop_len: usize,
    pixels: Vec<f32>,
}

impl ClipImageEncoder {
    pub fn open(
        manifest: &Manifest,
        config: &SessionConfig,
        batch_size: usize,
    ) -> Result<Self, ModelError> {
        let session = ModelSession::open(manifest, Task::ClipImage, config)?;
        let spec = session.spec();
        // The manifest check guarantees these for clip_image networks.
        let missing =
            |field: &str| ModelError::field(&manifest.file, field, "missing for clip_image");
        let resolution = spec.resolution.ok_or_else(|| missing("resolution"))?;
        let mean = spec.mean.ok_or_else(|| missing("mean"))?;
        let std = spec.std.ok_or_else(|| missing("std"))?;
        let dim = spec.embedding_dim.ok_or_else(|| missing("embedding_dim"))?;
        let crop_len = (resolution[0] as usize)
            .checked_mul(resolution[1] as usize)
            .and_then(|n| n.checked_mul(3))
            .ok_or_else(|| {
                ModelError::field(&manifest.file, "resolution", "too large for this machine")
            })?;
        // A network whose batch axis is fixed takes exactly that many crops per run.
        let (batch_size, fixed_batch) = batch_of(spec.inputs[0].fixed_dim(0), batch_size);
        Ok(Self {
            session,
            resolution,
            mean,
            std,
            dim,
            batch_size,
            fixed_batch,
            crop_len,
            pixels: Vec::new(),
        })
    }

    pub fn dim(&self) -> usize {
        self.dim
    }

    pub fn resolution(&self) -> [u32; 2] {
        self.resolution
    }

    pub fn batch_size(&self) -> usize {
        self.batch_size
    }

    pub fn model_name(&self) -> &str {
        self.session.model_name()
    }

    pub fn session(&self) -> &ModelSession {
        &self.session
    }

    /// Values of one preprocessed crop.
    pub fn crop_len(&self) -> usize {
        self.crop_len
    }

    /// Preprocesses one crop into a slot of [`Self::crop_len`] values.
    pub fn preprocess(&self, crop: &RgbImage, out: &mut [f32]) {
        preprocess_into(crop, self.resolution, self.mean, self.std, out);
    }

    /// Preprocesses the `bbox` crop of a row-major RGB frame into a slot of
    /// [`Self::crop_len`] values.
    pub fn preprocess_region(
        &self,
        rgb: &[u8],
        frame_width: u32,
        bbox: core3d_api::BBox2,
        mask: &core3d_api::Mask,
        zeroing: super::crops::Zeroing,
        out: &mut [f32],
    ) {
        super::crops::preprocess_region_into(
            rgb,
            frame_width,
            bbox,
            mask,
            zeroing,
            self.resolution,
            self.mean,
            self.std,
            out,
        );
    }

    /// Embeds already preprocessed crops (`count` x `crop_len` values), in batches.
    pub fn embed_preprocessed(
        &mut self,
        pixels: &[f32],
        count: usize,
    ) -> Result<Vec<Vec<f32>>, ModelError> {
        let crop_len = self.crop_len();
        let [height, width] = self.resolution;
        let mut embeddings = Vec::with_capacity(count);
        let mut padded = Vec::new();
        for start in (0..count).step_by(self.batch_size) {
            let n = (count - start).min(self.batch_size);
            let rows = if self.fixed_batch { self.batch_size } else { n };
            let shape = [rows, 3, height as usize, width as usize];
            let mut batch = &pixels[start * crop_len..(start + n) * crop_len];
            if rows > n {
                padded.clear();
                padded.extend_from_slice(batch);
                padded.resize(rows * crop_len, 0.0);
                batch = &padded;
            }
            let outputs = self.session.run(&[TensorInput {
                shape: &shape,
                data: TensorData::F32(batch),
            }])?;
            let mut rows_out = embeddings_from(&outputs[0], rows, self.dim)?;
            rows_out.truncate(n);
            embeddings.extend(rows_out);
        }
        Ok(embeddings)
    }

    /// Preprocesses and embeds `crops`, in batches; one unit vector each.
    pub fn embed_crops(&mut self, crops: &[RgbImage]) -> Result<Vec<Vec<f32>>, ModelError> {
        let crop_len = self.crop_len();
        let mut pixels = std::mem::take(&mut self.pixels);
        pixels.resize(crops.len() * crop_len, 0.0);
        for (crop, slot) in crops.iter().zip(pixels.chunks_exact_mut(crop_len)) {
            self.preprocess(crop, slot);
        }
        let result = self.embed_preprocessed(&pixels, crops.len());
        self.pixels = pixels;
        result
    }
}

/// The `clip_text` network of a model folder with its tokenizer.
pub struct ClipTextEncoder {
    session: ModelSession,
    tokenizer: ClipTokenizer,
    context: usize,
    dim: usize,
    batch_size: usize,
    fixed_batch: bool,
}

impl ClipTextEncoder {
    pub fn open(
        manifest: &Manifest,
        config: &SessionConfig,
        batch_size: usize,
    ) -> Result<Self, ModelError> {
        let session = ModelSession::open(manifest, Task::ClipText, config)?;
        let spec = session.spec();
        let missing =
            |field: &str| ModelError::field(&manifest.file, field, "missing for clip_text");
        let tokenizer_spec = spec.tokenizer.clone().ok_or_else(|| missing("tokenizer"))?;
        let dim = spec.embedding_dim.ok_or_else(|| missing("embedding_dim"))?;
        let tokenizer = match &tokenizer_spec.file {
            Some(file) => {
                manifest.verify_file(file)?;
                ClipTokenizer::from_file(&manifest.path_of(file))?
            }
            None => ClipTokenizer::shipped()?,
        };
        let (batch_size, fixed_batch) = batch_of(spec.inputs[0].fixed_dim(0), batch_size);
        Ok(Self {
            session,
            tokenizer,
            context: tokenizer_spec.context_length,
            dim,
            batch_size,
            fixed_batch,
        })
    }

    pub fn dim(&self) -> usize {
        self.dim
    }

    pub fn tokenizer(&self) -> &ClipTokenizer {
        &self.tokenizer
    }

    pub fn model_name(&self) -> &str {
        self.session.model_name()
    }

    /// One unit vector per text.
    pub fn embed(&mut self, texts: &[String]) -> Result<Vec<Vec<f32>>, ModelError> {
        let mut embeddings = Vec::with_capacity(texts.len());
        for batch in texts.chunks(self.batch_size) {
            let rows = if self.fixed_batch {
                self.batch_size
            } else {
                batch.len()
            };
            // Padding rows (a fixed batch axis) are empty texts, dropped after the run.
            let ids: Vec<i64> = batch
                .iter()
                .map(String::as_str)
                .chain(std::iter::repeat_n("", rows - batch.len()))
                .flat_map(|t| self.tokenizer.encode_padded(t, self.context))
                .collect();
            let shape = [rows, self.context];
            let input = match self.session.spec().inputs[0].dtype {
                crate::manifest::DType::Int32 => None,
                _ => Some(TensorData::I64(&ids)),
            };
            let ids32: Vec<i32>;
            let data = match input {
                Some(data) => data,
                None => {
                    ids32 = ids.iter().map(|&id| id as i32).collect();
                    TensorData::I32(&ids32)
                }
            };
            let outputs = self.session.run(&[TensorInput {
                shape: &shape,
                data,
            }])?;
            let mut rows_out = embeddings_from(&outputs[0], rows, self.dim)?;
            rows_out.truncate(batch.len());
            embeddings.extend(rows_out);
        }
        Ok(embeddings)
    }
}
