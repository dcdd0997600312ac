//! Messages of the model operators.

use core3d_api::{Frame, Message, Segments3D};
use serde::{Deserialize, Serialize};
use std::sync::Arc;

/// One frame's 3D segments together with the frame they were cut from, so that a replicated
/// crop embedder gets both in one message. Version 1.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct FramedSegments {
    pub frame: Arc<Frame>,
    pub segments: Arc<Segments3D>,
}

impl Message for FramedSegments {
    const NAME: &'static str = "core3d.FramedSegments";
    const VERSION: u16 = 1;
}
