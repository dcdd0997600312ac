//! Evaluation commands: benchmark protocols over maps and ground truth.

pub mod confusion;
pub mod instances;
pub mod iou;
#[cfg(feature = "query")]
pub mod query_text;
pub mod semseg;
#[cfg(feature = "query")]
pub mod sr3d;
#[cfg(feature = "query")]
pub mod sr3d_synth;
