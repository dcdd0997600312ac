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
}
