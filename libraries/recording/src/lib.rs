//! MCAP recordings for core3d: record any edge of a run ([`recorder`], [`writer`]), replay it
//! ([`replay`]), inspect a file ([`info`]), and the Foxglove well-known schemas for looking at
//! a run ([`foxglove`]).
//!
//! The runtime hands this crate type-erased messages (`Arc<dyn Any>` plus their
//! `MessageType`); it encodes them with the codec of `core3d-api`, so recording costs the
//! pipeline threads one queue push per message.

pub mod error;
pub mod foxglove;
pub mod frame_source;
pub mod info;
pub mod live;
pub mod reader;
pub mod recorder;
pub mod replay;
pub mod sensor;
pub mod writer;

pub use error::RecordingError;
pub use info::{format_info, info, RecordingInfo};
pub use recorder::{
    Observer, RecorderPriority, RecorderTimes, RecordingHandle, RecordingSession, RecordingSummary,
};
pub use writer::ChunkCompression;

/// The operator kinds this crate adds: `frame_source/mcap` and the `replay/*` sources.
pub fn descriptors() -> Vec<core3d_api::OperatorDescriptor> {
    replay::descriptors()
}
