//! `pair/frame_segments`: joins each frame with its segments (same stream position), so the
//! crop embedder can be replicated: the runtime deals each delivery to one replica, and a
//! two-input replica would get a frame without its segments.

use core3d_api::FramedSegments;
use core3d_api::{
    Frame, Input, NodeInstance, Operator, OperatorDescriptor, OperatorError, Outputs, Params,
    PortSpec, Segments3D,
};
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::sync::Arc;

#[derive(Clone, Debug, Default, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct PairParams {}

impl Params for PairParams {
    const DOCS: &'static [(&'static str, &'static str)] = &[];
}

pub fn descriptor() -> OperatorDescriptor {
    OperatorDescriptor::new::<PairParams, _>(
        "pair/frame_segments",
        "Joins each frame with the segments cut from it (by stream position), for the crop embedders",
        |_, _| Ok(NodeInstance::Operator(Box::new(FramePairer::default()))),
    )
    .input(PortSpec::of::<Frame>("frames", "the RGB-D frames"))
    .input(PortSpec::of::<Segments3D>("segments", "the back-projector's segments of those frames"))
    .output(PortSpec::of::<FramedSegments>("framed", "each frame's segments with the frame"))
}

#[derive(Default)]
struct FramePairer {
    frames: BTreeMap<u64, Arc<Frame>>,
    segments: BTreeMap<u64, Arc<Segments3D>>,
}

impl Operator for FramePairer {
    fn process(&mut self, input: &Input, outputs: &mut Outputs<'_>) -> Result<(), OperatorError> {
        let seq = input.seq;
        if input.port == "frames" {
            self.frames.insert(seq, input.get::<Frame>()?);
        } else {
            self.segments.insert(seq, input.get::<Segments3D>()?);
        }
        if self.frames.contains_key(&seq) && self.segments.contains_key(&seq) {
            let (Some(frame), Some(segments)) =
                (self.frames.remove(&seq), self.segments.remove(&seq))
            else {
                return Ok(());
            };
            if frame.index != segments.camera.frame_index {
                return Err(OperatorError::invalid(format!(
                    "stream position {seq}: frame {} met the segments of frame {}",
                    frame.index, segments.camera.frame_index
                )));
            }
            // Frames the mask generator skipped never get segments; drop those older.
            self.frames.retain(|&kept, _| kept > seq);
            outputs.send::<FramedSegments>("framed", seq, FramedSegments { frame, segments })?;
        }
        Ok(())
    }

    fn finish(&mut self, _outputs: &mut Outputs<'_>) -> Result<(), OperatorError> {
        if let Some((seq, segments)) = self.segments.iter().next() {
            return Err(OperatorError::invalid(format!(
                "segments of frame {} (stream position {seq}) arrived without their frame; connect `frames` to the same frame source as the mask generator",
                segments.camera.frame_index
            )));
        }
        Ok(())
    }
}
