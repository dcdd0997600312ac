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
use crate::session::SessionParams;
use core3d_api::{
    Frame, Input, MaskSet, NodeInstance, Operator, OperatorDescriptor, OperatorError, Outputs,
    ParamDocs, ParamProblem, Params,
};
use core3d_api::{InPort, OutPort, Output};
use core3d_operators::mask_generator::automatic::{ProgressiveSettings, SamAmgSettings};
use networks::SamPair;
use serde::{Deserialize, Serialize};
use std::path::PathBuf;

/// Params of `mask_generator/sam`: the model folder, the session, and SAM's generator
/// settings with SAM's defaults (`SamAutomaticMaskGenerator`).
#[derive(Clone, Debug, Serialize, Deserialize, ParamDocs)]
#[serde(default)]
pub struct SamParams {
    #[serde(flatten)]
    pub session: SessionParams,
    #[serde(flatten)]
    pub generator: SamAmgSettings,
}

/// SAM's image encoder is one large network per frame: by default it gets every core.
fn sam_session() -> SessionParams {
    SessionParams::with_threads(0)
}

impl Default for SamParams {
    fn default() -> Self {
        Self {
            session: sam_session(),
            generator: SamAmgSettings::default(),
        }
    }
}

impl Params for SamParams {
    fn check(&self) -> Vec<ParamProblem> {
        self.generator.check()
    }
}

/// Params of `mask_generator/semantic_sam`: the model folder, the session, and the
/// progressive generator's settings (the paper, section "Mask Generation").
#[derive(Clone, Debug, Serialize, Deserialize, ParamDocs)]
#[serde(default)]
pub struct SemanticSamParams {
    #[serde(flatten)]
    pub session: SessionParams,
    #[serde(flatten)]
    pub generator: ProgressiveSettings,
}

impl Default for SemanticSamParams {
    fn default() -> Self {
        Self {
            session: sam_session(),
            generator: ProgressiveSettings::default(),
        }
    }
}

impl Params for SemanticSamParams {
    fn check(&self) -> Vec<ParamProblem> {
        self.generator.check()
    }
}

/// Opens the SAM pair of `mask_generator/sam`.
pub fn open_sam(params: &SamParams) -> Result<SamPair, ModelError> {
    let folder = resolve_model_folder(
        "model",
        &params.session.model,
        &[Task::SamEncoder, Task::SamDecoder],
    )?;
    let manifest = Manifest::load(&folder)?;
    SamPair::open(&manifest, Task::SamDecoder, &params.session.config())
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
    let folder = granularity_folder(&params.session.model)?;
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
    let pair = SamPair::open(&manifest, decoder, &params.session.config())?;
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
    masks: Output<MaskSet>,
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
        self.masks
            .send(outputs, input.seq, MaskSet { frame, masks })
    }
}

pub fn descriptors() -> Vec<OperatorDescriptor> {
    vec![
        OperatorDescriptor::new::<SamParams, _>(
            "mask_generator/sam",
            "SAM automatic masks on ONNX Runtime: a point grid through SAM's prompt decoder, predicted-IoU and stability filters, box NMS (SAM's SamAutomaticMaskGenerator); needs a model folder with sam_encoder and sam_decoder networks",
            |params, context| {
                let masks = context.output(MASKS)?;
                let pair = open_sam(&params)?;
                Ok(NodeInstance::Operator(Box::new(SamMaskGenerator {
                    pair,
                    procedure: Procedure::Sam(params.generator),
                    masks,
                })))
            },
        )
        .input(FRAMES.spec("RGB-D frames"))
        .output(MASKS.spec("one mask set per frame"))
        .replicable(),
        OperatorDescriptor::new::<SemanticSamParams, _>(
            "mask_generator/semantic_sam",
            "The paper's progressive multi-granularity masks: granularity levels coarse to fine, certainty threshold tau_cer, a mask kept only if its overlap with earlier levels' masks is below tau_k; needs a model folder with a sam_encoder and a granularity decoder: semantic_sam (K levels, preferred) or sam_decoder (SAM's 3 multimask outputs as 3 levels, an approximation)",
            |params, context| {
                let masks = context.output(MASKS)?;
                let pair = open_granularity(&params)?;
                Ok(NodeInstance::Operator(Box::new(SamMaskGenerator {
                    pair,
                    procedure: Procedure::Progressive(params.generator),
                    masks,
                })))
            },
        )
        .input(FRAMES.spec("RGB-D frames"))
        .output(MASKS.spec("one mask set per frame, in the order kept; each mask's level is its granularity level"))
        .replicable(),
    ]
}
