//! Plumbing operators: for benchmarks, tests and graph debugging.

use core3d_api::{
    Frame, Input, NodeInstance, Operator, OperatorDescriptor, OperatorError, Outputs, Params,
    PortSpec,
};
use serde::{Deserialize, Serialize};

#[derive(Clone, Debug, Default, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct NoParams {}

impl Params for NoParams {
    const DOCS: &'static [(&'static str, &'static str)] = &[];
}

pub fn descriptors() -> Vec<OperatorDescriptor> {
    vec![
        OperatorDescriptor::new::<NoParams, _>(
            "util/relay_frames",
            "Passes frames through unchanged (by reference)",
            |_, _| Ok(NodeInstance::Operator(Box::new(Relay))),
        )
        .input(PortSpec::of::<Frame>("frames", "frames in"))
        .output(PortSpec::of::<Frame>("frames", "the same frames out"))
        .replicable(),
        OperatorDescriptor::new::<NoParams, _>(
            "util/discard_frames",
            "Consumes frames and drops them",
            |_, _| Ok(NodeInstance::Operator(Box::new(Discard))),
        )
        .input(PortSpec::of::<Frame>("frames", "frames in"))
        .replicable(),
    ]
}

struct Relay;

impl Operator for Relay {
    fn process(&mut self, input: &Input, outputs: &mut Outputs<'_>) -> Result<(), OperatorError> {
        outputs.send::<Frame>("frames", input.seq, input.get::<Frame>()?)
    }
}

struct Discard;

impl Operator for Discard {
    fn process(&mut self, input: &Input, _outputs: &mut Outputs<'_>) -> Result<(), OperatorError> {
        input.get::<Frame>().map(drop)
    }
}
