//! The SAM-family mask generators on ONNX Runtime: `mask_generator/sam` (SAM's automatic mask
//! generation) and `mask_generator/semantic_sam` (the paper's progressive multi-granularity
//! masks, from Semantic-SAM's six granularity levels, or, only when asked for by name, from
//! SAM's three multimask outputs taken as three levels). The networks live in [`networks`]
//! (SAM) and [`semantic`] (Semantic-SAM); what is done with their answers is model-free and
//! lives in `core3d_operators::mask_generator` (`automatic`, `amg`, `progressive`, `upscale`).

pub mod networks;
pub mod preprocess;
pub mod semantic;

use crate::error::ModelError;
use crate::folder::resolve_model_folder;
use crate::manifest::{Manifest, Task};
use crate::session::SessionParams;
use core3d_api::{
    Frame, Input, MaskSet, NodeInstance, Operator, OperatorDescriptor, OperatorError, Outputs,
    ParamDocs, ParamProblem, Params,
};
use core3d_api::{InPort, OutPort, Output};
use core3d_operators::mask_generator::automatic::{
    ProgressiveSettings, PromptDecoder, SamAmgSettings,
};
use networks::SamPair;
use semantic::SemanticSamPair;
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

/// Where `mask_generator/semantic_sam` takes its granularity levels from.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum LevelsFrom {
    /// A Semantic-SAM model folder (`semantic_sam_encoder` + `semantic_sam`): its six levels.
    #[default]
    SemanticSam,
    /// A SAM model folder's three multimask outputs, numbered 1-3 coarse to fine: a stand-in
    /// that is not Semantic-SAM (logged, and written in masks.json).
    SamMultimask,
}

impl LevelsFrom {
    pub fn name(self) -> &'static str {
        match self {
            LevelsFrom::SemanticSam => "semantic_sam",
            LevelsFrom::SamMultimask => "sam_multimask",
        }
    }

    /// The networks a folder needs for this source.
    pub fn tasks(self) -> [Task; 2] {
        match self {
            LevelsFrom::SemanticSam => [Task::SemanticSamEncoder, Task::SemanticSam],
            LevelsFrom::SamMultimask => [Task::SamEncoder, Task::SamDecoder],
        }
    }
}

/// Params of `mask_generator/semantic_sam`: the model folder, the session, where the levels
/// come from, and the progressive generator's settings (the paper, section "Mask Generation").
#[derive(Clone, Debug, Serialize, Deserialize, ParamDocs)]
#[serde(default)]
pub struct SemanticSamParams {
    #[serde(flatten)]
    pub session: SessionParams,
    /// where the granularity levels come from: `semantic_sam` (a Semantic-SAM model folder, six
    /// levels) or `sam_multimask` (a SAM folder's three multimask outputs as levels 1-3: a
    /// stand-in, said so in the log and in masks.json)
    pub levels_from: LevelsFrom,
    #[serde(flatten)]
    pub generator: ProgressiveSettings,
}

impl Default for SemanticSamParams {
    fn default() -> Self {
        Self {
            session: sam_session(),
            levels_from: LevelsFrom::default(),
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

/// The networks behind `mask_generator/semantic_sam`.
pub enum GranularityPair {
    SemanticSam(SemanticSamPair),
    SamMultimask(SamPair),
}

impl GranularityPair {
    /// The output channel of each level, level 1 first.
    pub fn level_channels(&self) -> &[usize] {
        match self {
            GranularityPair::SemanticSam(pair) => pair.level_channels(),
            GranularityPair::SamMultimask(pair) => pair.level_channels(),
        }
    }

    pub fn model_name(&self) -> &str {
        match self {
            GranularityPair::SemanticSam(pair) => pair.model_name(),
            GranularityPair::SamMultimask(pair) => pair.model_name(),
        }
    }

    pub fn run_time(&self) -> std::time::Duration {
        match self {
            GranularityPair::SemanticSam(pair) => pair.run_time(),
            GranularityPair::SamMultimask(pair) => pair.run_time(),
        }
    }

    /// Encodes one frame and hands `decode` the decoder bound to it.
    pub fn with_frame<R>(
        &mut self,
        rgb: &[u8],
        width: u32,
        height: u32,
        decode: impl FnOnce(&mut dyn PromptDecoder) -> Result<R, OperatorError>,
    ) -> Result<R, OperatorError> {
        match self {
            GranularityPair::SemanticSam(pair) => decode(&mut pair.encode(rgb, width, height)?),
            GranularityPair::SamMultimask(pair) => decode(&mut pair.encode(rgb, width, height)?),
        }
    }
}

/// The folder `mask_generator/semantic_sam` uses: its `model` param, else the one folder under
/// `$CORE3D_MODELS` with the networks `levels_from` needs.
pub fn granularity_folder(params: &SemanticSamParams) -> Result<PathBuf, ModelError> {
    resolve_model_folder("model", &params.session.model, &params.levels_from.tasks())
}

/// Which model folder a SAM-family mask generator node uses, as masks.json records it.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct ModelSource {
    /// The manifest's `name`.
    pub name: String,
    pub folder: PathBuf,
    /// `mask_generator/semantic_sam` only.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub levels_from: Option<&'static str>,
}

/// The model folder of a node of `kind` with `params` (its effective params), for the SAM-family
/// mask generators; `None` for other kinds.
pub fn model_source(
    kind: &str,
    params: &serde_json::Map<String, serde_json::Value>,
) -> Option<Result<ModelSource, ModelError>> {
    let object = serde_json::Value::Object(params.clone());
    let invalid = |e: serde_json::Error| ModelError::Input(format!("{kind} params: {e}"));
    let (folder, levels_from) = match kind {
        "mask_generator/sam" => {
            let params: SamParams = match serde_json::from_value(object) {
                Ok(params) => params,
                Err(e) => return Some(Err(invalid(e))),
            };
            (
                resolve_model_folder(
                    "model",
                    &params.session.model,
                    &[Task::SamEncoder, Task::SamDecoder],
                ),
                None,
            )
        }
        "mask_generator/semantic_sam" => {
            let params: SemanticSamParams = match serde_json::from_value(object) {
                Ok(params) => params,
                Err(e) => return Some(Err(invalid(e))),
            };
            (granularity_folder(&params), Some(params.levels_from.name()))
        }
        _ => return None,
    };
    Some(folder.and_then(|folder| {
        let manifest = Manifest::load(&folder)?;
        Ok(ModelSource {
            name: manifest.name,
            folder,
            levels_from,
        })
    }))
}

/// Opens the pair of `mask_generator/semantic_sam` and checks that it has the levels asked for.
pub fn open_granularity(params: &SemanticSamParams) -> Result<GranularityPair, ModelError> {
    let folder = match granularity_folder(params) {
        Err(error @ ModelError::NoModelForTask { .. })
            if params.levels_from == LevelsFrom::SemanticSam =>
        {
            return Err(ModelError::Input(format!(
                "{error}: mask_generator/semantic_sam needs a Semantic-SAM model folder (export one with tools/export_semantic_sam.py, docs/models.md); to let a SAM folder's three multimask outputs stand in for levels 1-3, set levels_from: sam_multimask and levels within 1..3"
            )))
        }
        other => other?,
    };
    let manifest = Manifest::load(&folder)?;
    let config = params.session.config();
    let tasks = manifest.tasks();
    let needed = params.levels_from.tasks();
    let earlier_contract = params.levels_from == LevelsFrom::SemanticSam
        && tasks.contains(&Task::SemanticSam)
        && tasks.contains(&Task::SamEncoder)
        && !tasks.contains(&Task::SemanticSamEncoder);
    if earlier_contract {
        return Err(ModelError::field(
            &manifest.file,
            "networks",
            "a sam_encoder with a semantic_sam decoder is core3d's earlier semantic_sam contract (SAM's decoder inputs); re-export the folder with tools/export_semantic_sam.py".to_string(),
        ));
    }
    if let Some(missing) = needed.iter().find(|t| !tasks.contains(t)) {
        let present: Vec<&str> = tasks.iter().map(|t| t.name()).collect();
        let hint = match params.levels_from {
            LevelsFrom::SemanticSam if tasks.contains(&Task::SamDecoder) => {
                " (a SAM folder: export Semantic-SAM with tools/export_semantic_sam.py, or set levels_from: sam_multimask to use SAM's three outputs as a stand-in)"
            }
            _ => "",
        };
        return Err(ModelError::field(
            &manifest.file,
            "networks",
            format!(
                "levels_from: {} needs a `{missing}` network (this folder has: {}){hint}",
                params.levels_from.name(),
                present.join(", ")
            ),
        ));
    }
    let pair = match params.levels_from {
        LevelsFrom::SemanticSam => {
            GranularityPair::SemanticSam(SemanticSamPair::open(&manifest, &config)?)
        }
        LevelsFrom::SamMultimask => {
            tracing::warn!(
                "mask_generator/semantic_sam: levels_from: sam_multimask: the granularity levels are SAM's three multimask outputs of `{}`, not Semantic-SAM",
                manifest.name
            );
            GranularityPair::SamMultimask(SamPair::open(&manifest, Task::SamDecoder, &config)?)
        }
    };
    let count = pair.level_channels().len();
    if let Some(&level) = params
        .generator
        .levels
        .iter()
        .find(|&&level| level == 0 || level as usize > count)
    {
        return Err(ModelError::field(
            &manifest.file,
            "networks.extra.level_channels",
            format!(
                "the node asks for granularity level {level} but this decoder has levels 1..{count} (levels_from: {}); change the node's `levels`",
                params.levels_from.name()
            ),
        ));
    }
    Ok(pair)
}

struct SamMaskGenerator {
    pair: SamPair,
    settings: SamAmgSettings,
    masks: Output<MaskSet>,
}

const FRAMES: InPort<Frame> = InPort::new("frames");
const MASKS: OutPort<MaskSet> = OutPort::new("masks");

impl Operator for SamMaskGenerator {
    fn process(&mut self, input: &Input, outputs: &mut Outputs<'_>) -> Result<(), OperatorError> {
        let frame = FRAMES.get(input)?;
        let (width, height) = (frame.width, frame.height);
        let mut decoder = self.pair.encode(&frame.rgb, width, height)?;
        let (masks, _) = self.settings.generate(&mut decoder, width, height)?;
        self.masks
            .send(outputs, input.seq, MaskSet { frame, masks })
    }
}

struct GranularityMaskGenerator {
    pair: GranularityPair,
    settings: ProgressiveSettings,
    masks: Output<MaskSet>,
}

impl Operator for GranularityMaskGenerator {
    fn process(&mut self, input: &Input, outputs: &mut Outputs<'_>) -> Result<(), OperatorError> {
        let frame = FRAMES.get(input)?;
        let (width, height) = (frame.width, frame.height);
        let level_channels = self.pair.level_channels().to_vec();
        let settings = &self.settings;
        let (masks, _) = self.pair.with_frame(&frame.rgb, width, height, |decoder| {
            settings.generate(decoder, &level_channels, width, height)
        })?;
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
                    settings: params.generator,
                    masks,
                })))
            },
        )
        .input(FRAMES.spec("RGB-D frames"))
        .output(MASKS.spec("one mask set per frame"))
        .replicable(),
        OperatorDescriptor::new::<SemanticSamParams, _>(
            "mask_generator/semantic_sam",
            "The paper's progressive multi-granularity masks: Semantic-SAM's granularity levels 1..6 coarse to fine, certainty threshold tau_cer, a mask kept only if its overlap with earlier levels' masks is below tau_k; needs a Semantic-SAM model folder (semantic_sam_encoder and semantic_sam networks, tools/export_semantic_sam.py), or with levels_from: sam_multimask a SAM folder whose 3 multimask outputs stand in as levels 1-3",
            |params, context| {
                let masks = context.output(MASKS)?;
                let pair = open_granularity(&params)?;
                Ok(NodeInstance::Operator(Box::new(GranularityMaskGenerator {
                    pair,
                    settings: params.generator,
                    masks,
                })))
            },
        )
        .input(FRAMES.spec("RGB-D frames"))
        .output(MASKS.spec("one mask set per frame, in the order kept; each mask's level is its granularity level"))
        .replicable(),
    ]
}
