//! `crop_embedder/context_clip` and `crop_embedder/mask_clip`: one CLIP embedding and the
//! semantic weight w_s per 3D segment, from the segment's own pixel mask (the refined masks
//! after the DBSCAN split, as the paper orders it).

use super::{check_batch, load_model, session_config, ClassTexts};
use crate::clip::context::{ContextEmbedder, ContextParams, CropSet};
use crate::clip::{ClipImageEncoder, ClipTextEncoder};
use crate::manifest::Task;
use crate::session::ExecutionProvider;
use core3d_api::FramedSegments;
use core3d_api::{
    require_non_negative, BuildContext, F32Array, Input, NodeInstance, Operator,
    OperatorDescriptor, OperatorError, Outputs, ParamProblem, Params, Segments3D,
};
use core3d_api::{InPort, OutPort};
use serde::{Deserialize, Serialize};

#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ContextClipParams {
    pub model: String,
    pub batch_size: usize,
    pub intra_op_threads: usize,
    pub execution_provider: ExecutionProvider,
    pub scale_large: f64,
    pub scale_huge: f64,
    pub scale_sur: f64,
    pub w_mask: f32,
    pub w_bbox: f32,
    pub w_large: f32,
    pub w_huge: f32,
    pub w_sur: f32,
    pub classes: String,
    pub template: String,
}

impl Default for ContextClipParams {
    fn default() -> Self {
        let context = ContextParams::default();
        Self {
            model: String::new(),
            batch_size: 32,
            intra_op_threads: 1,
            execution_provider: ExecutionProvider::Cpu,
            scale_large: context.scale_large,
            scale_huge: context.scale_huge,
            scale_sur: context.scale_sur,
            w_mask: context.w_mask,
            w_bbox: context.w_bbox,
            w_large: context.w_large,
            w_huge: context.w_huge,
            w_sur: context.w_sur,
            classes: String::new(),
            template: DEFAULT_TEMPLATE.to_string(),
        }
    }
}

pub const DEFAULT_TEMPLATE: &str = "a photo of a {}";

const MODEL_DOC: &str = "model folder with clip_image and clip_text networks (a path, or a name under CORE3D_MODELS; empty: the one CLIP folder under CORE3D_MODELS)";
const BATCH_DOC: &str = "crops per onnxruntime run (all crops of a frame go through in batches)";
const THREADS_DOC: &str = "onnxruntime intra-op threads per replica (0: onnxruntime's default)";
const PROVIDER_DOC: &str = "cpu, or cuda with an onnxruntime library built for it";
const CLASSES_DOC: &str =
    "class list file for w_s, one name per line (empty: the shipped ScanNet200 list)";
const TEMPLATE_DOC: &str = "prompt template for the class texts";

impl Params for ContextClipParams {
    const DOCS: &'static [(&'static str, &'static str)] = &[
        ("model", MODEL_DOC),
        ("batch_size", BATCH_DOC),
        ("intra_op_threads", THREADS_DOC),
        ("execution_provider", PROVIDER_DOC),
        (
            "scale_large",
            "scale of the large-context box about the mask box's centre (paper: 2.5)",
        ),
        ("scale_huge", "scale of the huge-context box (paper: 4)"),
        (
            "scale_sur",
            "scale of the surroundings box, mask blacked out (paper: 3)",
        ),
        ("w_mask", "weight of the mask-only crop"),
        (
            "w_bbox",
            "weight of the tight-box crop (the unit term of the paper's appendix)",
        ),
        ("w_large", "weight of the large-context crop"),
        ("w_huge", "weight of the huge-context crop"),
        ("w_sur", "weight of the surroundings crop, subtracted"),
        ("classes", CLASSES_DOC),
        ("template", TEMPLATE_DOC),
    ];

    fn check(&self) -> Vec<ParamProblem> {
        let mut problems = Vec::new();
        check_batch(&mut problems, self.batch_size);
        for (name, scale) in [
            ("scale_large", self.scale_large),
            ("scale_huge", self.scale_huge),
            ("scale_sur", self.scale_sur),
        ] {
            if !scale.is_finite() || scale < 1.0 {
                problems.push(ParamProblem::new(
                    name,
                    format!("{name} must be at least 1 (a box scaled about its centre)"),
                ));
            }
        }
        for (name, weight) in [
            ("w_mask", self.w_mask),
            ("w_bbox", self.w_bbox),
            ("w_large", self.w_large),
            ("w_huge", self.w_huge),
            ("w_sur", self.w_sur),
        ] {
            require_non_negative(&mut problems, name, weight as f64);
        }
        if self.w_mask + self.w_bbox + self.w_large + self.w_huge <= 0.0 {
            problems.push(ParamProblem::new(
                "w_bbox",
                "at least one of w_mask, w_bbox, w_large, w_huge must be positive",
            ));
        }
        if !self.template.contains("{}") {
            problems.push(ParamProblem::new(
                "template",
                "the template needs a {} for the class name",
            ));
        }
        problems
    }
}

impl ContextClipParams {
    pub fn context(&self) -> ContextParams {
        ContextParams {
            scale_large: self.scale_large,
            scale_huge: self.scale_huge,
            scale_sur: self.scale_sur,
            w_mask: self.w_mask,
            w_bbox: self.w_bbox,
            w_large: self.w_large,
            w_huge: self.w_huge,
            w_sur: self.w_sur,
        }
    }
}

#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct MaskClipParams {
    pub model: String,
    pub batch_size: usize,
    pub intra_op_threads: usize,
    pub execution_provider: ExecutionProvider,
    pub classes: String,
    pub template: String,
}

impl Default for MaskClipParams {
    fn default() -> Self {
        Self {
            model: String::new(),
            batch_size: 32,
            intra_op_threads: 1,
            execution_provider: ExecutionProvider::Cpu,
            classes: String::new(),
            template: DEFAULT_TEMPLATE.to_string(),
        }
    }
}

impl Params for MaskClipParams {
    const DOCS: &'static [(&'static str, &'static str)] = &[
        ("model", MODEL_DOC),
        ("batch_size", BATCH_DOC),
        ("intra_op_threads", THREADS_DOC),
        ("execution_provider", PROVIDER_DOC),
        ("classes", CLASSES_DOC),
        ("template", TEMPLATE_DOC),
    ];

    fn check(&self) -> Vec<ParamProblem> {
        let mut problems = Vec::new();
        check_batch(&mut problems, self.batch_size);
        if !self.template.contains("{}") {
            problems.push(ParamProblem::new(
                "template",
                "the template needs a {} for the class name",
            ));
        }
        problems
    }
}

const FRAMED: InPort<FramedSegments> = InPort::new("framed");
const SEGMENTS: OutPort<Segments3D> = OutPort::new("segments");

pub fn descriptors() -> Vec<OperatorDescriptor> {
    let ports = |descriptor: OperatorDescriptor| {
        descriptor
            .input(FRAMED.spec("segments with their frame (pair/frame_segments)"))
            .output(SEGMENTS.spec("the same segments with embedding and semantic weight w_s"))
            .replicable()
    };
    vec![
        ports(OperatorDescriptor::new::<ContextClipParams, _>(
            "crop_embedder/context_clip",
            "Context-aware CLIP embedding of each segment's mask: five crops (mask, bbox, large, huge, sur), weighted sum, sur subtracted; w_s from a class list",
            |params, context| {
                let settings = EmbedderSettings {
                    model: params.model.clone(),
                    batch_size: params.batch_size,
                    intra_op_threads: params.intra_op_threads,
                    execution_provider: params.execution_provider,
                    classes: params.classes.clone(),
                    template: params.template.clone(),
                };
                build(settings, CropSet::Context(params.context()), context)
            },
        )),
        ports(OperatorDescriptor::new::<MaskClipParams, _>(
            "crop_embedder/mask_clip",
            "OvSeg-style ablation: CLIP embedding of each segment's masked tight crop alone; w_s from a class list",
            |params, context| {
                let settings = EmbedderSettings {
                    model: params.model,
                    batch_size: params.batch_size,
                    intra_op_threads: params.intra_op_threads,
                    execution_provider: params.execution_provider,
                    classes: params.classes,
                    template: params.template,
                };
                build(settings, CropSet::MaskOnly, context)
            },
        )),
    ]
}

/// What both embedder kinds share.
pub struct EmbedderSettings {
    pub model: String,
    pub batch_size: usize,
    pub intra_op_threads: usize,
    pub execution_provider: ExecutionProvider,
    pub classes: String,
    pub template: String,
}

fn build(
    settings: EmbedderSettings,
    crop_set: CropSet,
    _context: &BuildContext,
) -> Result<NodeInstance, OperatorError> {
    Ok(NodeInstance::Operator(Box::new(SegmentEmbedder::open(
        settings, crop_set,
    )?)))
}

/// The embedder behind both kinds: its sessions are opened once, when the node is built.
pub struct SegmentEmbedder {
    embedder: ContextEmbedder,
    classes: ClassTexts,
}

impl SegmentEmbedder {
    pub fn open(settings: EmbedderSettings, crop_set: CropSet) -> Result<Self, crate::ModelError> {
        let manifest = load_model(&settings.model, &[Task::ClipImage, Task::ClipText])?;
        let config = session_config(settings.intra_op_threads, settings.execution_provider);
        let encoder = ClipImageEncoder::open(&manifest, &config, settings.batch_size)?;
        let mut text = ClipTextEncoder::open(&manifest, &config, settings.batch_size)?;
        let classes = ClassTexts::embed(&mut text, &settings.classes, &settings.template)?;
        Ok(Self {
            embedder: ContextEmbedder { encoder, crop_set },
            classes,
        })
    }

    pub fn image_encoder(&self) -> &ClipImageEncoder {
        &self.embedder.encoder
    }

    /// The segments of `framed` with their embeddings and semantic weights.
    pub fn embed(&mut self, framed: &FramedSegments) -> Result<Segments3D, crate::ModelError> {
        let frame = &framed.frame;
        let mut segments = (*framed.segments).clone();
        let masks: Vec<&core3d_api::Mask> =
            framed.segments.segments.iter().map(|s| &s.mask).collect();
        let embedded = self
            .embedder
            .embed(&frame.rgb, frame.width, frame.height, &masks)?;
        for (segment, result) in segments.segments.iter_mut().zip(embedded) {
            segment.semantic_weight = self.classes.semantic_weight(&result.embedding);
            segment.embedding = Some(F32Array(result.embedding));
        }
        Ok(segments)
    }
}

impl Operator for SegmentEmbedder {
    fn process(&mut self, input: &Input, outputs: &mut Outputs<'_>) -> Result<(), OperatorError> {
        let framed = FRAMED.get(input)?;
        let segments = self.embed(&framed).map_err(|error| {
            OperatorError::invalid(format!(
                "frame {} ({}): {error}",
                framed.frame.index, framed.frame.source
            ))
        })?;
        SEGMENTS.send(outputs, input.seq, segments)
    }
}
