//! `crop_embedder/context_clip` and `crop_embedder/mask_clip`: one CLIP embedding and the
//! semantic weight w_s per 3D segment, from the segment's own pixel mask (the refined masks
//! after the DBSCAN split, as the paper orders it).

use super::{check_batch, load_model, ClassTexts};
use crate::classes::ClassPrompts;
use crate::clip::context::{ContextEmbedder, ContextParams, CropSet};
use crate::clip::ovseg::OvsegImageEncoder;
use crate::clip::{ClipImageEncoder, ClipTextEncoder};
use crate::manifest::Task;
use crate::session::SessionParams;
use core3d_api::FramedSegments;
use core3d_api::{
    BuildContext, F32Array, Input, NodeInstance, Operator, OperatorDescriptor, OperatorError,
    Outputs, ParamDocs, ParamLink, ParamProblem, Params, Segments3D,
};
use core3d_api::{InPort, OutPort, Output};
use serde::{Deserialize, Serialize};

/// What both embedder kinds share, flattened into each one's params: the model session, the
/// crop batch and the class prompts of w_s. `crop_embedder/mask_clip` has nothing else.
#[derive(Clone, Debug, Serialize, Deserialize, ParamDocs)]
#[serde(default)]
pub struct EmbedderSettings {
    #[serde(flatten)]
    pub session: SessionParams,
    /// crops per onnxruntime run (all crops of a frame go through in batches)
    pub batch_size: usize,
    #[serde(flatten)]
    pub prompts: ClassPrompts,
}

impl Default for EmbedderSettings {
    fn default() -> Self {
        Self {
            session: SessionParams::default(),
            batch_size: super::DEFAULT_BATCH,
            prompts: ClassPrompts::default(),
        }
    }
}

impl EmbedderSettings {
    fn check(&self, problems: &mut Vec<ParamProblem>) {
        check_batch(problems, self.batch_size);
        self.prompts.check(problems);
    }
}

/// Params of `crop_embedder/context_clip`.
#[derive(Clone, Debug, Default, Serialize, Deserialize, ParamDocs)]
#[serde(default)]
pub struct ContextClipParams {
    #[serde(flatten)]
    pub embedder: EmbedderSettings,
    #[serde(flatten)]
    pub crops: ContextParams,
}

impl Params for ContextClipParams {
    fn check(&self) -> Vec<ParamProblem> {
        let mut problems = Vec::new();
        self.embedder.check(&mut problems);
        self.crops.check(&mut problems);
        problems
    }
}

/// Which image encoder `crop_embedder/mask_clip` feeds the masked crop to.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum MaskEncoder {
    /// A plain CLIP image encoder (`clip_image`): the zero-filled tight crop, padded square.
    #[default]
    Clip,
    /// OvSeg's mask-adapted CLIP (`clip_masked_image`, tools/export_ovseg.py): the crop filled
    /// with the CLIP mean and stretched, and the mask as a second input, as OvSeg does.
    Ovseg,
}

/// Params of `crop_embedder/mask_clip`.
#[derive(Clone, Debug, Default, Serialize, Deserialize, ParamDocs)]
#[serde(default)]
pub struct MaskClipParams {
    #[serde(flatten)]
    pub embedder: EmbedderSettings,
    /// the image encoder: `clip` (a clip_image network: the masked tight crop, zero-filled) or
    /// `ovseg` (OvSeg's mask-adapted CLIP, a clip_masked_image network: OvSeg's crop and the
    /// mask as a second input; the paper's OvSeg row)
    pub encoder: MaskEncoder,
}

impl Params for MaskClipParams {
    fn check(&self) -> Vec<ParamProblem> {
        let mut problems = Vec::new();
        self.embedder.check(&mut problems);
        problems
    }
}

const FRAMED: InPort<FramedSegments> = InPort::new("framed");
const SEGMENTS: OutPort<Segments3D> = OutPort::new("segments");

pub fn descriptors() -> Vec<OperatorDescriptor> {
    let ports = |descriptor: OperatorDescriptor| {
        let descriptor = descriptor
            .input(FRAMED.spec("segments with their frame (pair/frame_segments)"))
            .output(SEGMENTS.spec("the same segments with embedding and semantic weight w_s"))
            .replicable();
        follow_the_labeler(descriptor)
    };
    vec![
        ports(OperatorDescriptor::new::<ContextClipParams, _>(
            "crop_embedder/context_clip",
            "Context-aware CLIP embedding of each segment's mask: five crops (mask, bbox, large, huge, sur), weighted sum, sur subtracted; w_s from a class list; needs a model folder with clip_image and clip_text networks",
            |params, context| {
                build(params.embedder, CropSet::Context(params.crops), context)
            },
        )),
        ports(OperatorDescriptor::new::<MaskClipParams, _>(
            "crop_embedder/mask_clip",
            "One embedding of each segment's masked tight crop alone (the paper's OvSeg ablation): encoder: ovseg runs OvSeg's mask-adapted CLIP (clip_masked_image + clip_text networks) with OvSeg's preprocessing; encoder: clip a plain CLIP (clip_image + clip_text) on the zero-filled crop; w_s from a class list",
            |params, context| match params.encoder {
                MaskEncoder::Clip => build(params.embedder, CropSet::MaskOnly, context),
                MaskEncoder::Ovseg => {
                    let segments = context.output(SEGMENTS)?;
                    Ok(NodeInstance::Operator(Box::new(SegmentEmbedderNode {
                        embedder: SegmentEmbedder::open_ovseg(params.embedder)?,
                        segments,
                    })))
                }
            },
        )),
    ]
}

/// w_s weighs each view by how well it matches the class list the labeler names objects with,
/// so the two read the same list and templates: set them once, on the labeler.
fn follow_the_labeler(descriptor: OperatorDescriptor) -> OperatorDescriptor {
    const WHY: &str = "w_s weighs views by the classes the labeler names objects with, so both embed the same class prompts";
    ["classes", "template", "templates"]
        .into_iter()
        .fold(descriptor, |descriptor, param| {
            descriptor.follows(ParamLink {
                param,
                leader_kind: super::labeler::KIND,
                leader_param: param,
                why: WHY,
            })
        })
}

fn build(
    settings: EmbedderSettings,
    crop_set: CropSet,
    context: &BuildContext,
) -> Result<NodeInstance, OperatorError> {
    let segments = context.output(SEGMENTS)?;
    Ok(NodeInstance::Operator(Box::new(SegmentEmbedderNode {
        embedder: SegmentEmbedder::open(settings, crop_set)?,
        segments,
    })))
}

/// The image side of an embedder.
enum RegionEmbedder {
    Crops(ContextEmbedder),
    Ovseg(OvsegImageEncoder),
}

/// The embedder behind both kinds: its sessions are opened once, when the node is built.
pub struct SegmentEmbedder {
    embedder: RegionEmbedder,
    classes: ClassTexts,
}

impl SegmentEmbedder {
    pub fn open(settings: EmbedderSettings, crop_set: CropSet) -> Result<Self, crate::ModelError> {
        let manifest = load_model(&settings.session.model, &[Task::ClipImage, Task::ClipText])?;
        let config = settings.session.config();
        let encoder = ClipImageEncoder::open(&manifest, &config, settings.batch_size)?;
        let mut text = ClipTextEncoder::open(&manifest, &config, settings.batch_size)?;
        let classes = ClassTexts::embed(&mut text, &settings.prompts)?;
        Ok(Self {
            embedder: RegionEmbedder::Crops(ContextEmbedder { encoder, crop_set }),
            classes,
        })
    }

    /// OvSeg's mask-adapted CLIP and its text tower, from one folder.
    pub fn open_ovseg(settings: EmbedderSettings) -> Result<Self, crate::ModelError> {
        let manifest = load_model(
            &settings.session.model,
            &[Task::ClipMaskedImage, Task::ClipText],
        )?;
        let config = settings.session.config();
        let encoder = OvsegImageEncoder::open(&manifest, &config, settings.batch_size)?;
        let mut text = ClipTextEncoder::open(&manifest, &config, settings.batch_size)?;
        let classes = ClassTexts::embed(&mut text, &settings.prompts)?;
        Ok(Self {
            embedder: RegionEmbedder::Ovseg(encoder),
            classes,
        })
    }

    /// The segments of `framed` with their embeddings and semantic weights.
    pub fn embed(&mut self, framed: &FramedSegments) -> Result<Segments3D, crate::ModelError> {
        let frame = &framed.frame;
        let mut segments = (*framed.segments).clone();
        let masks: Vec<&core3d_api::Mask> =
            framed.segments.segments.iter().map(|s| &s.mask).collect();
        let embeddings: Vec<Vec<f32>> = match &mut self.embedder {
            RegionEmbedder::Crops(embedder) => embedder
                .embed(&frame.rgb, frame.width, frame.height, &masks)?
                .into_iter()
                .map(|result| result.embedding)
                .collect(),
            RegionEmbedder::Ovseg(encoder) => {
                encoder.embed(&frame.rgb, frame.width, frame.height, &masks)?
            }
        };
        for (segment, embedding) in segments.segments.iter_mut().zip(embeddings) {
            segment.semantic_weight = self.classes.semantic_weight(&embedding);
            segment.embedding = Some(F32Array(embedding));
        }
        Ok(segments)
    }
}

/// The node: the embedder and the handle of its output.
struct SegmentEmbedderNode {
    embedder: SegmentEmbedder,
    segments: Output<Segments3D>,
}

impl Operator for SegmentEmbedderNode {
    fn process(&mut self, input: &Input, outputs: &mut Outputs<'_>) -> Result<(), OperatorError> {
        let framed = FRAMED.get(input)?;
        let segments = self.embedder.embed(&framed).map_err(|error| {
            OperatorError::invalid(format!(
                "frame {} ({}): {error}",
                framed.frame.index, framed.frame.source
            ))
        })?;
        self.segments.send(outputs, input.seq, segments)
    }
}
