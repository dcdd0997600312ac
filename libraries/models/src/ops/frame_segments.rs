//! `pair/frame_segments`: joins each frame with its segments (same stream position), so the
//! crop embedder can be replicated: the runtime deals each delivery to one replica, and a
//! two-input replica would get a frame without its segments.

use core3d_api::FramedSegments;
use core3d_api::ParamDocs;
use core3d_api::{
    Frame, Input, NodeInstance, Operator, OperatorDescriptor, OperatorError, Outputs, Params,
    Segments3D,
};
use core3d_api::{InPort, OutPort, Output};
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::sync::Arc;

#[derive(Clone, Debug, Default, Serialize, Deserialize, ParamDocs)]
#[serde(default, deny_unknown_fields)]
pub struct PairParams {}

impl Params for PairParams {}

const FRAMES: InPort<Frame> = InPort::new("frames");
const SEGMENTS: InPort<Segments3D> = InPort::new("segments");
const FRAMED: OutPort<FramedSegments> = OutPort::new("framed");

core3d_api::inputs! {
    /// What the pairer receives: a frame, or the segments cut from one.
    enum Received {
        Frame(Frame) = FRAMES,
        Segments(Segments3D) = SEGMENTS,
    }
}

pub fn descriptor() -> OperatorDescriptor {
    OperatorDescriptor::new::<PairParams, _>(
        "pair/frame_segments",
        "Joins each frame with the segments cut from it (by stream position), for the crop embedders",
        |_, context| {
            Ok(NodeInstance::Operator(Box::new(FramePairer {
                frames: BTreeMap::new(),
                segments: BTreeMap::new(),
                framed: context.output(FRAMED)?,
            })))
        },
    )
    .input(FRAMES.spec("the RGB-D frames"))
    .input(SEGMENTS.spec("the back-projector's segments of those frames"))
    .output(FRAMED.spec("each frame's segments with the frame"))
}

struct FramePairer {
    frames: BTreeMap<u64, Arc<Frame>>,
    segments: BTreeMap<u64, Arc<Segments3D>>,
    framed: Output<FramedSegments>,
}

impl Operator for FramePairer {
    fn process(&mut self, input: &Input, outputs: &mut Outputs<'_>) -> Result<(), OperatorError> {
        let seq = input.seq;
        match Received::read(input)? {
            Received::Frame(frame) => {
                self.frames.insert(seq, frame);
            }
            Received::Segments(segments) => {
                self.segments.insert(seq, segments);
            }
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
            self.framed
                .send(outputs, seq, FramedSegments { frame, segments })?;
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
