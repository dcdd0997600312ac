//! Uniform frames for benchmarks and smoke tests: no files, no decoding.

use super::FRAMES;
use core3d_api::{
    BuildContext, F32Array, Frame, Intrinsics, NodeInstance, OperatorError, Output, Outputs,
    ParamDocs, ParamProblem, Params, Source, SourceStatus,
};
use serde::{Deserialize, Serialize};
use std::sync::Arc;

#[derive(Clone, Debug, Serialize, Deserialize, ParamDocs)]
#[serde(default, deny_unknown_fields)]
pub struct BlankParams {
    /// number of frames
    pub count: u64,
    /// frame width in pixels
    pub width: u32,
    /// frame height in pixels
    pub height: u32,
    /// depth of every pixel, metres
    pub depth_m: f32,
}

impl Default for BlankParams {
    fn default() -> Self {
        Self {
            count: 100,
            width: 1200,
            height: 680,
            depth_m: 2.0,
        }
    }
}

impl Params for BlankParams {
    fn check(&self) -> Vec<ParamProblem> {
        if self.width == 0 || self.height == 0 {
            vec![ParamProblem::new(
                "width",
                "width and height must be positive",
            )]
        } else {
            Vec::new()
        }
    }
}

struct BlankSource {
    template: Arc<Frame>,
    count: u64,
    next: u64,
    frames: Output<Frame>,
}

pub fn build(params: BlankParams, context: &BuildContext) -> Result<NodeInstance, OperatorError> {
    let frames = context.output(FRAMES)?;
    let pixels = params.width as usize * params.height as usize;
    let template = Frame {
        index: 0,
        timestamp_s: 0.0,
        width: params.width,
        height: params.height,
        rgb: vec![128; pixels * 3],
        depth_m: F32Array(vec![params.depth_m; pixels]),
        camera_to_world: [
            1.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 1.0,
        ],
        intrinsics: Intrinsics {
            fx: params.width as f64 / 2.0,
            fy: params.width as f64 / 2.0,
            cx: (params.width as f64 - 1.0) / 2.0,
            cy: (params.height as f64 - 1.0) / 2.0,
        },
        source: "blank".into(),
    };
    Ok(NodeInstance::Source(Box::new(BlankSource {
        template: Arc::new(template),
        count: params.count,
        next: 0,
        frames,
    })))
}

impl Source for BlankSource {
    fn next(&mut self, outputs: &mut Outputs<'_>) -> Result<SourceStatus, OperatorError> {
        if self.next >= self.count {
            return Ok(SourceStatus::Exhausted);
        }
        // The pixels are shared: a blank frame costs one Arc clone, as the benchmark intends.
        self.frames
            .send(outputs, self.next, self.template.clone())?;
        self.next += 1;
        Ok(SourceStatus::Continue)
    }

    fn expected_len(&self) -> Option<u64> {
        Some(self.count)
    }
}
