//! The message types of the CORE-3D pipeline, in pipeline order.

mod frame;
mod framed_segments;
mod masks;
mod object_map;
mod query;
mod segments;

pub use frame::{look_at, valid_depth, CameraView, Frame, Intrinsics};
pub use framed_segments::FramedSegments;
pub use masks::{BBox2, EmbeddedMasks, Mask, MaskSet};
pub use object_map::{MapObject, ObjectMap, ObjectView};
pub use query::{Query, QueryAnswer};
pub use segments::{Segment3D, Segments3D};

#[cfg(test)]
mod tests;
