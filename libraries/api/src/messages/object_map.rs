use crate::buffers::{F32Array, I32Array};
use crate::message::Message;
use crate::messages::segments::{check_embedding, check_points_and_colors};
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

    fn check(&self) -> Result<(), String> {
        if !self.voxel_size.is_finite() || self.voxel_size < 0.0 {
            return Err(format!(
                "voxel size {} must be finite and not negative",
                self.voxel_size
            ));
        }
        let mut embedding_len = None;
        self.objects.iter().try_for_each(|object| {
            object
                .check(&mut embedding_len)
                .map_err(|problem| format!("object {}: {problem}", object.id))
        })
    }
}

impl MapObject {
    fn check(&self, embedding_len: &mut Option<usize>) -> Result<(), String> {
        check_points_and_colors(&self.points, &self.colors)?;
        if !self.voxels.len().is_multiple_of(3) {
            return Err(format!(
                "{} voxel coordinates, not a multiple of 3",
                self.voxels.len()
            ));
        }
        if let Some(embedding) = &self.embedding {
            check_embedding(embedding, embedding_len)?;
        }
        let corners = self
            .bbox_min
            .iter()
            .chain(&self.bbox_max)
            .chain(&self.centroid);
        if corners.into_iter().any(|v| !v.is_finite()) {
            return Err("bounding box or centroid is not finite".into());
        }
        if let Some(view) = self
            .views
            .iter()
            .find(|view| view.bbox.x0 > view.bbox.x1 || view.bbox.y0 > view.bbox.y1)
        {
            return Err(format!(
                "view of frame {} has an inverted box {:?}",
                view.frame_index, view.bbox
            ));
        }
        Ok(())
    }
}
