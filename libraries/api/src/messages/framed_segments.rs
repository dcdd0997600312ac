//! One frame's segments with the frame they were cut from: the input of a replicated crop
//! embedder (a replicated node's deliveries go to one worker each, so a two-input embedder
//! could not be replicated; `pair/frame_segments` joins the two streams by `seq`).

use crate::message::Message;
use crate::messages::{Frame, Segments3D};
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

    fn check(&self) -> Result<(), String> {
        self.frame.check_sizes()?;
        let camera = &self.segments.camera;
        if (camera.width, camera.height) != (self.frame.width, self.frame.height) {
            return Err(format!(
                "segments are of a {}x{} view, the frame is {}x{}",
                camera.width, camera.height, self.frame.width, self.frame.height
            ));
        }
        // Masks are checked against the camera, which is now known to be the frame's size.
        self.segments.check()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{codec, CodecError, F32Array, Intrinsics, Mask, Segment3D};

    fn frame(width: u32, height: u32) -> Frame {
        let pixels = (width * height) as usize;
        Frame {
            index: 1,
            timestamp_s: 0.0,
            width,
            height,
            rgb: vec![0; 3 * pixels],
            depth_m: F32Array(vec![1.0; pixels]),
            camera_to_world: [
                1.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 1.0,
            ],
            intrinsics: Intrinsics {
                fx: 1.0,
                fy: 1.0,
                cx: 0.5,
                cy: 0.5,
            },
            source: "f.jpg".into(),
        }
    }

    fn framed() -> FramedSegments {
        let frame = frame(2, 2);
        let segment = Segment3D {
            mask: Mask::from_pixels(&[(0, 0), (1, 1)], 0.9, 2).unwrap(),
            points: F32Array(vec![0.0, 0.0, 1.0]),
            colors: vec![1, 2, 3],
            pixel_count: 2,
            mean_depth_m: 1.0,
            embedding: None,
            semantic_weight: 1.0,
            source_mask: 0,
            touching: Vec::new(),
        };
        FramedSegments {
            segments: Arc::new(Segments3D {
                camera: frame.camera_view(),
                segments: vec![segment],
            }),
            frame: Arc::new(frame),
        }
    }

    fn inconsistency(message: &FramedSegments) -> String {
        match codec::decode::<FramedSegments>(&codec::encode(message).unwrap()) {
            Err(CodecError::Inconsistent { name, message }) => {
                assert_eq!(name, "core3d.FramedSegments");
                message
            }
            other => panic!("expected Inconsistent, got {other:?}"),
        }
    }

    #[test]
    fn consistent_framed_segments_decode() {
        let message = framed();
        let back: FramedSegments = codec::decode(&codec::encode(&message).unwrap()).unwrap();
        assert_eq!(back, message);
    }

    #[test]
    fn rgb_shorter_than_width_times_height_is_a_decode_error() {
        let mut bad = framed();
        Arc::make_mut(&mut bad.frame).rgb.truncate(11);
        assert_eq!(inconsistency(&bad), "rgb has 11 bytes, expected 12 for 2x2");
    }

    #[test]
    fn segments_of_a_larger_view_than_the_frame_are_a_decode_error() {
        // Masks of a 4x4 view fit the camera but would index past the 2x2 frame's rgb.
        let mut bad = framed();
        let segments = Arc::make_mut(&mut bad.segments);
        segments.camera.width = 4;
        segments.camera.height = 4;
        segments.segments[0].mask.bbox.x1 = 4;
        assert_eq!(
            inconsistency(&bad),
            "segments are of a 4x4 view, the frame is 2x2"
        );
    }

    #[test]
    fn a_mask_box_outside_the_frame_is_a_decode_error() {
        let mut bad = framed();
        Arc::make_mut(&mut bad.segments).segments[0].mask.bbox.y1 = 5;
        let problem = inconsistency(&bad);
        assert!(
            problem.contains("segment 0: mask box") && problem.contains("2x2 frame"),
            "{problem}"
        );
    }
}
