//! Frame sources: read an RGB-D recording in one of the common dataset layouts and emit
//! [`Frame`]s in recording order.
//!
//! Each layout (`replica`, `scannet`, `threedmatch`, `tum`) only lists the files of its frames and
//! reads its intrinsics; loading, checking and the bad-frame policy are shared here.

mod blank;
mod dataset;
mod files;
pub mod replica;
mod scannet;
mod threedmatch;
pub mod tum;

pub use blank::BlankParams;
pub use dataset::{FrameFiles, OnBadFrame, SourceParams};

use core3d_api::{Frame, OperatorDescriptor, OutPort, PortSpec};

/// The output port of every frame source.
pub const FRAMES: OutPort<Frame> = OutPort::new("frames");

fn frames_port() -> PortSpec {
    FRAMES.spec("RGB-D frames in recording order")
}

pub fn descriptors() -> Vec<OperatorDescriptor> {
    vec![
        OperatorDescriptor::new::<SourceParams, _>(
            "frame_source/replica",
            "Replica in the NICE-SLAM layout: results/frameNNNNNN.jpg, results/depthNNNNNN.png, traj.txt, cam_params.json",
            |params, context| dataset::build(params, replica::layout, context),
        )
        .output(frames_port())
        .frame_source("path"),
        OperatorDescriptor::new::<SourceParams, _>(
            "frame_source/scannet",
            "ScanNet export layout: color/N.jpg, depth/N.png (mm), pose/N.txt, intrinsic/intrinsic_depth.txt; colour resized to depth size; frames with an invalid pose are skipped",
            |params, context| dataset::build(params, scannet::layout, context),
        )
        .output(frames_port())
        .frame_source("path"),
        OperatorDescriptor::new::<SourceParams, _>(
            "frame_source/3dmatch",
            "3DMatch / 7-Scenes layout: seq-XX/frame-NNNNNN.{color.png,depth.png,pose.txt}, camera-intrinsics.txt",
            |params, context| dataset::build(params, threedmatch::layout, context),
        )
        .output(frames_port())
        .frame_source("path"),
        OperatorDescriptor::new::<SourceParams, _>(
            "frame_source/tum",
            "TUM RGB-D layout: rgb.txt, depth.txt (depth 1/5000 m), groundtruth.txt (quaternions), associated as TUM's associate.py does; intrinsics by freiburg1/2/3",
            |params, context| dataset::build(params, tum::layout, context),
        )
        .output(frames_port())
        .frame_source("path"),
        OperatorDescriptor::new::<BlankParams, _>(
            "frame_source/blank",
            "Uniform frames of a given size (flat grey, constant depth, fixed pose), for benchmarks and smoke tests",
            blank::build,
        )
        .output(frames_port())
        .counts_frames(),
    ]
}
