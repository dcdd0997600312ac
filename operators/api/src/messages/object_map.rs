use crate::buffers::{F32Array, I32Array};
use crate::message::Message;
use crate::messages::{BBox2, CameraView};
use serde::{Deserialize, Serialize};

/// One view in which an object was seen.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ObjectView {
    pub frame_index: u64,
    pub pixel_count: u32,
    pub bbox: BBox2,
    /// The merge weight w = w_d * w_s * w_p of this view's segment.
    pub weight: f32,
}

/// One object of the map. `Default` is an empty object (no points, no label), for builders:
/// `MapObject { id, points, ..Default::default() }`.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct MapObject {
    pub id: u32,
    /// World points, x y z interleaved.
    pub points: F32Array,
    /// RGB per point, 3 bytes each.
    #[serde(with = "serde_bytes")]
    pub colors: Vec<u8>,
    /// Occupied voxels (integer voxel coordinates at the map's `voxel_size`), x y z interleaved.
    pub voxels: I32Array,
    /// Weighted mean of the views' embeddings, L2-normalised.
    pub embedding: Option<F32Array>,
    pub label: Option<String>,
    pub score: Option<f32>,
    pub bbox_min: [f32; 3],
    pub bbox_max: [f32; 3],
    pub centroid: [f32; 3],
    pub views: Vec<ObjectView>,
    /// The best labels with their scores, best first (a zero-shot labeler's top-k); last, so
    /// maps encoded before it existed still decode.
    #[serde(default)]
    pub top_labels: Vec<(String, f32)>,
}

impl MapObject {
    pub fn point_count(&self) -> usize {
        self.points.len() / 3
    }

    /// Number of distinct frames the object was seen in.
    pub fn view_count(&self) -> usize {
        let mut frames: Vec<u64> = self.views.iter().map(|v| v.frame_index).collect();
        frames.sort_unstable();
        frames.dedup();
        frames.len()
    }
}

/// The open-vocabulary 3D object map. Version 1.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct ObjectMap {
    /// Edge of the voxels in `MapObject::voxels`, metres.
    pub voxel_size: f32,
    /// Every frame that contributed, for projecting objects back into views.
    pub cameras: Vec<CameraView>,
    pub objects: Vec<MapObject>,
}

impl Message for ObjectMap {
    const NAME: &'static str = "core3d.ObjectMap";
    const VERSION: u16 = 1;
}
