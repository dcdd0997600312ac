//! Class-agnostic mask generators. `geometric` is the learning-free fallback that needs no
//! model weights; model-based generators (Semantic-SAM, SAM) live beside it.

mod felzenszwalb;
mod geometric;

pub use geometric::GeometricParams;

use core3d_api::{Frame, MaskSet, OperatorDescriptor, PortSpec};

pub fn descriptors() -> Vec<OperatorDescriptor> {
    vec![OperatorDescriptor::new::<GeometricParams, _>(
        "mask_generator/geometric",
        "Learning-free masks: graph-based segmentation (Felzenszwalb-Huttenlocher) over depth discontinuities, surface normals and colour",
        |params, _| Ok(geometric::build(params)),
    )
    .input(PortSpec::of::<Frame>("frames", "RGB-D frames"))
    .output(PortSpec::of::<MaskSet>("masks", "one mask set per frame"))
    .replicable()]
}
