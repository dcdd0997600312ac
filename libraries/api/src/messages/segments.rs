use crate::buffers::F32Array;
use crate::message::Message;
use crate::messages::{CameraView, Mask};
use serde::{Deserialize, Serialize};

/// One 3D segment of a single view: a mask after the DBSCAN split, lifted to world points.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Segment3D {
    /// The 2D mask of exactly the pixels that belong to this segment.
    pub mask: Mask,
    /// World points, x y z interleaved, possibly voxel-downsampled.
    pub points: F32Array,
    /// RGB per point, 3 bytes each.
    #[serde(with = "serde_bytes")]
    pub colors: Vec<u8>,
    /// Weight term w_p: pixels of the mask with valid depth that fell in this segment.
    pub pixel_count: u32,
    /// Input of the weight term w_d: the segment's mean depth in metres.
    pub mean_depth_m: f32,
    /// The mask's embedding, when a crop embedder ran.
    pub embedding: Option<F32Array>,
    /// Weight term w_s; 1.0 when there are no embeddings.
    pub semantic_weight: f32,
    /// Index of the 2D mask this segment was split from, within its frame's mask set.
    pub source_mask: u32,
    /// Segments of this frame (indices into `Segments3D::segments`) split from the same mask
    /// whose pixels touch this one's: pieces apart in depth, not cut apart by an occluder.
    pub touching: Vec<u32>,
}

impl Segment3D {
    pub fn point_count(&self) -> usize {
        self.points.len() / 3
    }

    pub fn point(&self, index: usize) -> [f32; 3] {
        let p = &self.points.0[3 * index..3 * index + 3];
        [p[0], p[1], p[2]]
    }
}

/// The 3D segments of one frame. Version 1.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Segments3D {
    pub camera: CameraView,
    pub segments: Vec<Segment3D>,
}

impl Message for Segments3D {
    const NAME: &'static str = "core3d.Segments3D";
    const VERSION: u16 = 1;

    fn check(&self) -> Result<(), String> {
        let mut embedding_len = None;
        self.segments
            .iter()
            .enumerate()
            .try_for_each(|(index, segment)| {
                segment
                    .check(&self.camera, self.segments.len(), &mut embedding_len)
                    .map_err(|problem| format!("segment {index}: {problem}"))
            })
    }
}

impl Segment3D {
    /// Checks the buffers against each other and the mask against the camera's frame size;
    /// every embedding of one message must have the same length (`embedding_len`).
    fn check(
        &self,
        camera: &CameraView,
        segment_count: usize,
        embedding_len: &mut Option<usize>,
    ) -> Result<(), String> {
        self.mask.check(camera.width, camera.height)?;
        check_points_and_colors(&self.points, &self.colors)?;
        if !self.mean_depth_m.is_finite() || !self.semantic_weight.is_finite() {
            return Err(format!(
                "mean depth {} and semantic weight {} must be finite",
                self.mean_depth_m, self.semantic_weight
            ));
        }
        if let Some(&bad) = self
            .touching
            .iter()
            .find(|&&other| other as usize >= segment_count)
        {
            return Err(format!(
                "touches segment {bad}, but the message has {segment_count} segments"
            ));
        }
        if let Some(embedding) = &self.embedding {
            check_embedding(embedding, embedding_len)?;
        }
        Ok(())
    }
}

/// `points` are finite x y z triples and `colors` holds 3 bytes for each.
pub(crate) fn check_points_and_colors(points: &F32Array, colors: &[u8]) -> Result<(), String> {
    if !points.len().is_multiple_of(3) {
        return Err(format!(
            "{} point coordinates, not a multiple of 3",
            points.len()
        ));
    }
    if colors.len() != points.len() {
        return Err(format!(
            "{} colour bytes for {} points, expected {}",
            colors.len(),
            points.len() / 3,
            points.len()
        ));
    }
    if points.0.iter().any(|v| !v.is_finite()) {
        return Err("a point coordinate is not finite".into());
    }
    Ok(())
}

/// An embedding is non-empty, finite, and as long as the others of its message.
pub(crate) fn check_embedding(
    embedding: &F32Array,
    expected_len: &mut Option<usize>,
) -> Result<(), String> {
    if embedding.is_empty() || embedding.0.iter().any(|v| !v.is_finite()) {
        return Err(format!(
            "embedding of {} values is empty or not finite",
            embedding.len()
        ));
    }
    match *expected_len {
        Some(expected) if expected != embedding.len() => Err(format!(
            "embedding has {} values, another in the same message {expected}",
            embedding.len()
        )),
        _ => {
            *expected_len = Some(embedding.len());
            Ok(())
        }
    }
}
