//! Evaluation commands: benchmark protocols over maps and ground truth.

pub mod iou;
pub mod query_text;
pub mod sr3d;
