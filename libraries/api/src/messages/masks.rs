use crate::buffers::F32Array;
use crate::message::Message;
use crate::messages::Frame;
use serde::{Deserialize, Serialize};
use std::sync::Arc;

/// A pixel box, half-open: x0 <= x < x1, y0 <= y < y1.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct BBox2 {
    pub x0: u32,
    pub y0: u32,
    pub x1: u32,
    pub y1: u32,
}

impl BBox2 {
    pub fn width(&self) -> u32 {
        self.x1.saturating_sub(self.x0)
    }
    pub fn height(&self) -> u32 {
        self.y1.saturating_sub(self.y0)
    }
}

/// A class-agnostic 2D mask: a bit per pixel of its bounding box (row-major, least significant
/// bit first), so a small mask costs little in a large frame.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Mask {
    pub bbox: BBox2,
    #[serde(with = "serde_bytes")]
    pub bits: Vec<u8>,
    /// Number of pixels set.
    pub area: u32,
    /// Generator confidence in [0, 1].
    pub score: f32,
    /// Granularity level the mask came from (0 for single-level generators).
    pub level: u8,
    /// SAM's stability score (IoU of the logits thresholded at +- the offset), for generators
    /// that decode logits; `None` for the others. Absent on the wire when `None`, so older
    /// senders (and the Python codec) stay compatible.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub stability: Option<f32>,
}

impl Mask {
    /// Builds a mask from the pixels it covers; `None` when there are none.
    pub fn from_pixels(pixels: &[(u32, u32)], score: f32, level: u8) -> Option<Self> {
        let (first_x, first_y) = *pixels.first()?;
        let mut bbox = BBox2 {
            x0: first_x,
            y0: first_y,
            x1: first_x + 1,
            y1: first_y + 1,
        };
        for &(x, y) in pixels {
            bbox.x0 = bbox.x0.min(x);
            bbox.y0 = bbox.y0.min(y);
            bbox.x1 = bbox.x1.max(x + 1);
            bbox.y1 = bbox.y1.max(y + 1);
        }
        let cells = bbox.width() as usize * bbox.height() as usize;
        let mut bits = vec![0u8; cells.div_ceil(8)];
        let mut area = 0;
        for &(x, y) in pixels {
            let bit = (y - bbox.y0) as usize * bbox.width() as usize + (x - bbox.x0) as usize;
            if bits[bit / 8] & (1 << (bit % 8)) == 0 {
                bits[bit / 8] |= 1 << (bit % 8);
                area += 1;
            }
        }
        Some(Self {
            bbox,
            bits,
            area,
            score,
            level,
            stability: None,
        })
    }

    pub fn contains(&self, x: u32, y: u32) -> bool {
        if x < self.bbox.x0 || x >= self.bbox.x1 || y < self.bbox.y0 || y >= self.bbox.y1 {
            return false;
        }
        let bit =
            (y - self.bbox.y0) as usize * self.bbox.width() as usize + (x - self.bbox.x0) as usize;
        self.bits
            .get(bit / 8)
            .is_some_and(|byte| byte & (1 << (bit % 8)) != 0)
    }

    /// The pixels the mask covers, row by row.
    pub fn pixels(&self) -> impl Iterator<Item = (u32, u32)> + '_ {
        let bbox = self.bbox;
        (bbox.y0..bbox.y1)
            .flat_map(move |y| (bbox.x0..bbox.x1).map(move |x| (x, y)))
            .filter(move |&(x, y)| self.contains(x, y))
    }

    /// Checks the bit buffer against the box and the frame size.
    pub fn check(&self, width: u32, height: u32) -> Result<(), String> {
        if self.bbox.x1 > width || self.bbox.y1 > height || self.bbox.width() == 0 {
            return Err(format!(
                "mask box {:?} does not fit a {width}x{height} frame",
                self.bbox
            ));
        }
        let cells = self.bbox.width() as usize * self.bbox.height() as usize;
        if self.bits.len() != cells.div_ceil(8) {
            return Err(format!(
                "mask has {} bytes of bits, expected {}",
                self.bits.len(),
                cells.div_ceil(8)
            ));
        }
        Ok(())
    }
}

/// The class-agnostic masks of one frame, with the frame they were found in. Version 1.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct MaskSet {
    pub frame: Arc<Frame>,
    pub masks: Vec<Mask>,
}

impl Message for MaskSet {
    const NAME: &'static str = "core3d.MaskSet";
    const VERSION: u16 = 1;

    fn check(&self) -> Result<(), String> {
        self.frame.check_sizes()?;
        self.masks.iter().enumerate().try_for_each(|(index, mask)| {
            mask.check(self.frame.width, self.frame.height)
                .map_err(|problem| format!("mask {index}: {problem}"))
        })
    }
}

/// Masks with one embedding each (same order), from a crop embedder. Version 1.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct EmbeddedMasks {
    pub mask_set: Arc<MaskSet>,
    /// One L2-normalised embedding per mask.
    pub embeddings: Vec<F32Array>,
    /// w_s of the merge weight: max cosine similarity to an indoor class list, per mask.
    pub semantic_weights: Vec<f32>,
    /// The model that produced the embeddings (embeddings of different models do not mix).
    pub model: String,
}

impl Message for EmbeddedMasks {
    const NAME: &'static str = "core3d.EmbeddedMasks";
    const VERSION: u16 = 1;

    fn check(&self) -> Result<(), String> {
        self.mask_set.check()?;
        if self.embeddings.len() != self.mask_set.masks.len()
            || self.semantic_weights.len() != self.mask_set.masks.len()
        {
            return Err(format!(
                "{} masks but {} embeddings and {} semantic weights",
                self.mask_set.masks.len(),
                self.embeddings.len(),
                self.semantic_weights.len()
            ));
        }
        Ok(())
    }
}
