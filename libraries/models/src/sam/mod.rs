//! The SAM-family mask generators on ONNX Runtime: `mask_generator/sam` (SAM's automatic mask
//! generation) and `mask_generator/semantic_sam` (the paper's progressive multi-granularity
//! masks, from a K-level granularity decoder or from SAM's three multimask outputs taken as
//! three levels). The networks live in [`networks`]; what is done with their answers is model-free
//! and lives in `core3d_operators::mask_generator` (`automatic`, `amg`, `progressive`).

pub mod networks;
pub mod preprocess;

use crate::error::ModelError;
use crate::folder::resolve_model_folder;
use crate::manifest::{Manifest, Task};
use crate::session::{ExecutionProvider, SessionConfig};
use core3d_api::{
    Frame, Input, MaskSet, NodeInstance, Operator, OperatorDescriptor, OperatorError, Outputs,
    ParamProblem, Params,
};
use core3d_api::{InPort, OutPort};
use core3d_operators::mask_generator::automatic::{ProgressiveSettings, SamAmgSettings};
use networks::SamPair;
use serde::{Deserialize, Serialize};
use std::path::PathBuf;

/// Params of `mask_generator/sam`: the model folder, the session, and SAM's generator
/// settings with SAM's defaults (`SamAutomaticMaskGenerator`).
#[derive(Clone, Debug, Default, Serialize, Deserialize)]
#[serde(default)]
pub struct SamParams {
    pub model: String,
    pub intra_op_threads: usize,
    pub execution_provider: ExecutionProvider,
    #[serde(flatten)]
    pub generator: SamAmgSettings,
}

const MODEL_DOC: (&str, &str) = (
    "model",
    "model folder with sam_encoder + sam_decoder networks (a path, or a name under CORE3D_MODELS); empty: the one such folder under CORE3D_MODELS",
);
const THREADS_DOC: (&str, &str) = (
    "intra_op_threads",
    "onnxruntime threads per worker; 0 = onnxruntime's default",
);
const PROVIDER_DOC: (&str, &str) = ("execution_provider", "cpu or cuda");

impl Params for SamParams {
    // Unknown names are rejected by the param checker, which compares them with these fields.
    const DOCS: &'static [(&'static str, &'static str)] = &[
        MODEL_DOC,
        THREADS_DOC,
        PROVIDER_DOC,
        ("points_per_side", "prompt grid of n x n points over the frame (SAM: 32)"),
        ("points_per_batch", "prompts per decoder call (SAM: 64)"),
        ("pred_iou_thresh", "keep masks whose predicted IoU is above this (SAM: 0.88)"),
        ("stability_score_thresh", "keep masks whose stability score is at least this (SAM: 0.95; <= 0 = off)"),
        ("stability_score_offset", "logit offset of the stability score: IoU of the masks at threshold +- offset (SAM: 1.0)"),
        ("mask_threshold", "logit above which a pixel is in the mask (SAM: 0.0)"),
        ("box_nms_thresh", "box IoU above which NMS drops the lower-scored mask (SAM: 0.7)"),
        ("min_mask_region_area", "fill holes and drop islands smaller than this many pixels; 0 = off (SAM: 0)"),
    ];

    fn check(&self) -> Vec<ParamProblem> {
        self.generator.check()
    }
}

/// Params of `mask_generator/semantic_sam`: the model folder, the session, and the
/// progressive generator's settings (the paper, section "Mask Generation").
#[derive(Clone, Debug, Default, Serialize, Deserialize)]
#[serde(default)]
pub struct SemanticSamParams {
    pub model: String,
    pub intra_op_threads: usize,
    pub execution_provider: ExecutionProvider,
    #[serde(flatten)]
    pub generator: ProgressiveSettings,
}

impl Params for SemanticSamParams {
    const DOCS: &'static [(&'static str, &'static str)] = &[
        ("model", "model folder with a sam_encoder and a granularity decoder: semantic_sam (K levels, preferred) or sam_decoder (SAM's 3 multimask outputs as 3 levels, an approximation); empty: found under CORE3D_MODELS"),
        THREADS_DOC,
        PROVIDER_DOC,
        ("points_per_side", "prompt grid of n x n points over the frame (Semantic-SAM: 32)"),
        ("points_per_batch", "prompts per decoder call"),
        ("levels", "granularity levels g_1..g_K of the decoder to use, coarse to fine (0 = coarsest); one entry = single-granularity mode (the paper's ablation)"),
        ("certainty_threshold", "tau_cer: keep a level's masks whose predicted IoU is above this (Semantic-SAM's generator: 0.88; <= 0 = off)"),
        ("overlap_thresholds", "tau_k, one per level: a mask is kept only if max |m ∩ m'| / |m| over the masks kept at earlier levels is below it; stricter (smaller) at coarse levels; no test while nothing is kept earlier, so the first level's has no effect; only the first may be 0"),
        ("stability_score_thresh", "keep masks whose stability score is at least this (Semantic-SAM's generator: 0.92; <= 0 = off)"),
        ("stability_score_offset", "logit offset of the stability score (1.0)"),
        ("mask_threshold", "logit above which a pixel is in the mask (0.0)"),
        ("box_nms_thresh", "box IoU above which NMS within a level drops the lower-scored mask (0.7)"),
        ("min_mask_region_area", "fill holes and drop islands smaller than this many pixels, per level; 0 = off"),
    ];

    fn check(&self) -> Vec<ParamProblem> {
        self.generator.check()
    }
}

fn session_config(intra_op_threads: usize, execution_provider: ExecutionProvider) -> SessionConfig {
    SessionConfig {
        intra_op_threads,
        execution_provider,
    }
}

/// Opens the SAM pair of `mask_generator/sam`.
pub fn open_sam(params: &SamParams) -> Result<SamPair, ModelError> {
    let folder = resolve_model_folder(
        "model",
        &params.model,
        &[Task::SamEncoder, Task::SamDecoder],
    )?;
    let manifest = Manifest::load(&folder)?;
    SamPair::open(
        &manifest,
        Task::SamDecoder,
        &session_config(params.intra_op_threads, params.execution_provider),
    )
}

/// The folder of a granularity decoder: a `semantic_sam` one when there is one, else a SAM one.
fn granularity_folder(given: &str) -> Result<PathBuf, ModelError> {
    if !given.is_empty() {
        return resolve_model_folder("model", given, &[]);
    }
    match resolve_model_folder("model", "", &[Task::SamEncoder, Task::SemanticSam]) {
        Err(ModelError::NoModelForTask { .. }) => {
            resolve_model_folder("model", "", &[Task::SamEncoder, Task::SamDecoder])
        }
        found => found,
    }
}

/// Opens the pair of `mask_generator/semantic_sam`: the folder's `semantic_sam` decoder, or its
/// `sam_decoder` (three levels) when it has no `semantic_sam` one.
pub fn open_granularity(params: &SemanticSamParams) -> Result<SamPair, ModelError> {
    let folder = granularity_folder(&params.model)?;
    let manifest = Manifest::load(&folder)?;
    let tasks = manifest.tasks();
    let decoder = if tasks.contains(&Task::SemanticSam) {
        Task::SemanticSam
    } else if tasks.contains(&Task::SamDecoder) {
        Task::SamDecoder
    } else {
        let present: Vec<&str> = tasks.iter().map(|t| t.name()).collect();
        return Err(ModelError::field(
            &manifest.file,
            "networks",
            format!(
                "mask_generator/semantic_sam needs a semantic_sam or sam_decoder network (this folder has: {})",
                present.join(", ")
            ),
        ));
    };
    let pair = SamPair::open(
        &manifest,
        decoder,
        &session_config(params.intra_op_threads, params.execution_provider),
    )?;
    if let Some(&level) = params
        .generator
        .levels
        .iter()
        .find(|&&level| level as usize >= pair.level_channels().len())
    {
        return Err(ModelError::field(
            &manifest.file,
            format!("networks[{decoder}].extra.level_channels"),
            format!(
                "the node asks for granularity level {level} but this decoder has {} levels (0..{}); change the node's `levels`",
                pair.level_channels().len(),
                pair.level_channels().len() - 1
            ),
        ));
    }
    Ok(pair)
}

enum Procedure {
    Sam(SamAmgSettings),
    Progressive(ProgressiveSettings),
}

struct SamMaskGenerator {
    pair: SamPair,
    procedure: Procedure,
}

const FRAMES: InPort<Frame> = InPort::new("frames");
const MASKS: OutPort<MaskSet> = OutPort::new("masks");

impl Operator for SamMaskGenerator {
    fn process(&mut self, input: &Input, outputs: &mut Outputs<'_>) -> Result<(), OperatorError> {
        let frame = FRAMES.get(input)?;
        let (width, height) = (frame.width, frame.height);
        let level_channels = self.pair.level_channels().to_vec();
        let mut decoder = self.pair.encode(&frame.rgb, width, height)?;
        let (masks, _) = match &self.procedure {
            Procedure::Sam(settings) => settings.generate(&mut decoder, width, height)?,
            Procedure::Progressive(settings) => {
                settings.generate(&mut decoder, &level_channels, width, height)?
            }
        };
        MASKS.send(outputs, input.seq, MaskSet { frame, masks })
    }
}

pub fn descriptors() -> Vec<OperatorDescriptor> {
    vec![
        OperatorDescriptor::new::<SamParams, _>(
            "mask_generator/sam",
            "SAM automatic masks on ONNX Runtime: a point grid through SAM's prompt decoder, predicted-IoU and stability filters, box NMS (SAM's SamAutomaticMaskGenerator)",
            |params, _| {
                let pair = open_sam(&params)?;
                Ok(NodeInstance::Operator(Box::new(SamMaskGenerator {
                    pair,
                    procedure: Procedure::Sam(params.generator),
                })))
            },
        )
        .input(FRAMES.spec("RGB-D frames"))
        .output(MASKS.spec("one mask set per frame"))
        .replicable(),
        OperatorDescriptor::new::<SemanticSamParams, _>(
            "mask_generator/semantic_sam",
            "The paper's progressive multi-granularity masks: granularity levels coarse to fine, certainty threshold tau_cer, a mask kept only if its overlap with earlier levels' masks is below tau_k",
            |params, _| {
                let pair = open_granularity(&params)?;
                Ok(NodeInstance::Operator(Box::new(SamMaskGenerator {
                    pair,
                    procedure: Procedure::Progressive(params.generator),
                })))
            },
        )
        .input(FRAMES.spec("RGB-D frames"))
        .output(MASKS.spec("one mask set per frame, in the order kept; each mask's level is its granularity level"))
        .replicable(),
    ]
}
