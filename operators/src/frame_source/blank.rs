//! Uniform frames for benchmarks and smoke tests: no files, no decoding.

use super::FRAMES;
use core3d_api::{
    F32Array, Frame, Intrinsics, NodeInstance, OperatorError, Outputs, ParamProblem, Params,
    Source, SourceStatus,
};
use serde::{Deserialize, Serialize};
use std::sync::Arc;

#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct BlankParams {
    pub count: u64,
    pub width: u32,
    pub height: u32,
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
    const DOCS: &'static [(&'static str, &'static str)] = &[
        ("count", "number of frames"),
        ("width", "frame width in pixels"),
        ("height", "frame height in pixels"),
        ("depth_m", "depth of every pixel, metres"),
    ];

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
}

pub fn build(params: BlankParams) -> NodeInstance {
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
    NodeInstance::Source(Box::new(BlankSource {
        template: Arc::new(template),
        count: params.count,
        next: 0,
    }))
}

impl Source for BlankSource {
    fn next(&mut self, outputs: &mut Outputs<'_>) -> Result<SourceStatus, OperatorError> {
        if self.next >= self.count {
            return Ok(SourceStatus::Exhausted);
        }
        // The pixels are shared: a blank frame costs one Arc clone, as the benchmark intends.
        FRAMES.send(outputs, self.next, self.template.clone())?;
        self.next += 1;
        Ok(SourceStatus::Continue)
    }

    fn expected_len(&self) -> Option<u64> {
        Some(self.count)
    }
}
