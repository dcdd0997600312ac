//! Class-agnostic mask generators. `geometric` is the learning-free fallback that needs no
//! model weights. The model-based generators (SAM, the progressive Semantic-SAM procedure) run
//! their networks in `core3d-models`; what they do with the networks' answers is model-free
//! and lives here: `amg` (SAM's post-processing), `progressive` (the paper's tau_k filter) and
//! `automatic` (the prompt grid over any [`automatic::PromptDecoder`]).

pub mod amg;
pub mod automatic;
mod depth_bands;
mod felzenszwalb;
mod geometric;
pub mod progressive;
mod progressive_filter;
pub mod upscale;

pub use depth_bands::DepthBandsParams;
pub use geometric::GeometricParams;

/// One mask (score 1, level 0) per pixel region of at least `min_area` pixels: the output of
/// every generator that partitions a frame into regions (geometric, depth bands, oracle labels).
pub(crate) fn region_masks<'a>(
    regions: impl IntoIterator<Item = &'a Vec<(u32, u32)>>,
    min_area: u32,
) -> Vec<core3d_api::Mask> {
    regions
        .into_iter()
        .filter(|pixels| pixels.len() >= min_area as usize)
        .filter_map(|pixels| core3d_api::Mask::from_pixels(pixels, 1.0, 0))
        .collect()
}

use core3d_api::{
    BuildContext, Frame, InPort, Input, Mask, MaskSet, NodeInstance, Operator, OperatorDescriptor,
    OperatorError, OutPort, Output, Outputs,
};

/// The input of the frame-reading generators.
pub(crate) const FRAMES: InPort<Frame> = InPort::new("frames");
/// The output of every mask generator.
pub(crate) const MASKS: OutPort<MaskSet> = OutPort::new("masks");
/// The progressive filter's input.
pub(crate) const CANDIDATES: InPort<MaskSet> = InPort::new("candidates");

/// A generator that finds masks in one frame alone (geometric, depth bands).
trait FrameMasks: Send + 'static {
    fn masks(&self, frame: &Frame) -> Vec<Mask>;
}

/// The node of a [`FrameMasks`] generator: frames in, one mask set per frame out.
struct FrameMasksNode<G> {
    generator: G,
    masks: Output<MaskSet>,
}

fn frame_masks_node<G: FrameMasks>(
    generator: G,
    context: &BuildContext,
) -> Result<NodeInstance, OperatorError> {
    Ok(NodeInstance::Operator(Box::new(FrameMasksNode {
        generator,
        masks: context.output(MASKS)?,
    })))
}

impl<G: FrameMasks> Operator for FrameMasksNode<G> {
    fn process(&mut self, input: &Input, outputs: &mut Outputs<'_>) -> Result<(), OperatorError> {
        let frame = FRAMES.get(input)?;
        frame.check_sizes().map_err(OperatorError::invalid)?;
        let masks = self.generator.masks(&frame);
        self.masks
            .send(outputs, input.seq, MaskSet { frame, masks })
    }
}

pub fn descriptors() -> Vec<OperatorDescriptor> {
    vec![OperatorDescriptor::new::<GeometricParams, _>(
        "mask_generator/geometric",
        "Learning-free masks: graph-based segmentation (Felzenszwalb-Huttenlocher) over depth discontinuities, surface normals and colour",
        geometric::build,
    )
    .input(FRAMES.spec("RGB-D frames"))
    .output(MASKS.spec("one mask set per frame"))
    .replicable(),
    OperatorDescriptor::new::<DepthBandsParams, _>(
        "mask_generator/depth_bands",
        "Learning-free masks: one mask per depth band of band_m metres (the back-projector's DBSCAN separates objects within a band)",
        depth_bands::build,
    )
    .input(FRAMES.spec("RGB-D frames"))
    .output(MASKS.spec("one mask set per frame"))
    .replicable(),
    OperatorDescriptor::new::<progressive_filter::ProgressiveFilterParams, _>(
        "mask_generator/progressive_filter",
        "The paper's progressive multi-granularity filter over candidate masks made elsewhere (level = granularity, score = certainty), e.g. by a Semantic-SAM node in Python",
        progressive_filter::build,
    )
    .input(CANDIDATES.spec("candidate masks of every granularity level"))
    .output(MASKS.spec("the masks kept, level by level"))
    .replicable()]
}
