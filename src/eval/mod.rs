//! Evaluation commands: benchmark protocols over maps and ground truth.

pub mod confusion;
pub mod instances;
pub mod iou;
pub mod query_text;
pub mod semseg;
pub mod sr3d;
