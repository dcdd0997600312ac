//! Class-agnostic mask generators. `geometric` is the learning-free fallback that needs no
//! model weights. The model-based generators (SAM, the progressive Semantic-SAM procedure) run
//! their networks in `core3d-models`; what they do with the networks' answers is model-free
//! and lives here: `amg` (SAM's post-processing), `progressive` (the paper's tau_k filter) and
//! `automatic` (the prompt grid over any [`automatic::PromptDecoder`]).

pub mod amg;
pub mod automatic;
mod felzenszwalb;
mod geometric;
pub mod progressive;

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
