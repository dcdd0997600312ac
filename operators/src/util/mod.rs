//! Plumbing operators: for benchmarks, tests and graph debugging.

use core3d_api::{
    Frame, InPort, Input, NodeInstance, Operator, OperatorDescriptor, OperatorError, OutPort,
    Output, Outputs, ParamDocs, ParamProblem, Params,
};

const FRAMES_IN: InPort<Frame> = InPort::new("frames");
const FRAMES_OUT: OutPort<Frame> = OutPort::new("frames");
use serde::{Deserialize, Serialize};
use std::time::Duration;

#[derive(Clone, Debug, Default, Serialize, Deserialize, ParamDocs)]
#[serde(default, deny_unknown_fields)]
pub struct NoParams {}

impl Params for NoParams {}

/// The most a discarding sink may sleep per frame (a minute): a deliberately slow consumer,
/// not a hang.
pub const MAX_DISCARD_DELAY_MS: u64 = 60_000;

#[derive(Clone, Debug, Default, Serialize, Deserialize, ParamDocs)]
#[serde(default, deny_unknown_fields)]
pub struct DiscardParams {
    /// milliseconds to sleep per frame (a deliberately slow consumer; default 0)
    pub delay_ms: u64,
}

impl Params for DiscardParams {
    fn check(&self) -> Vec<ParamProblem> {
        if self.delay_ms > MAX_DISCARD_DELAY_MS {
            vec![ParamProblem::new(
                "delay_ms",
                format!("delay_ms must be at most {MAX_DISCARD_DELAY_MS} (a minute)"),
            )]
        } else {
            Vec::new()
        }
    }
}

pub fn descriptors() -> Vec<OperatorDescriptor> {
    vec![
        OperatorDescriptor::new::<NoParams, _>(
            "util/relay_frames",
            "Passes frames through unchanged (by reference)",
            |_, context| {
                Ok(NodeInstance::Operator(Box::new(Relay {
                    frames: context.output(FRAMES_OUT)?,
                })))
            },
        )
        .input(FRAMES_IN.spec("frames in"))
        .output(FRAMES_OUT.spec("the same frames out"))
        .replicable(),
        OperatorDescriptor::new::<DiscardParams, _>(
            "util/discard_frames",
            "Consumes frames and drops them (optionally slowly: delay_ms per frame)",
            |params: DiscardParams, _| {
                Ok(NodeInstance::Operator(Box::new(Discard {
                    delay: Duration::from_millis(params.delay_ms),
                })))
            },
        )
        .input(FRAMES_IN.spec("frames in"))
        .replicable(),
    ]
}

struct Relay {
    frames: Output<Frame>,
}

impl Operator for Relay {
    fn process(&mut self, input: &Input, outputs: &mut Outputs<'_>) -> Result<(), OperatorError> {
        self.frames.send(outputs, input.seq, FRAMES_IN.get(input)?)
    }
}

struct Discard {
    delay: Duration,
}

impl Operator for Discard {
    fn process(&mut self, input: &Input, _outputs: &mut Outputs<'_>) -> Result<(), OperatorError> {
        FRAMES_IN.get(input).map(drop)?;
        if !self.delay.is_zero() {
            std::thread::sleep(self.delay);
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_discard_delay_beyond_a_minute_is_a_param_problem() {
        assert!(DiscardParams { delay_ms: 0 }.check().is_empty());
        assert!(DiscardParams { delay_ms: 60_000 }.check().is_empty());
        let problems = DiscardParams { delay_ms: 60_001 }.check();
        assert_eq!(problems.len(), 1);
        assert_eq!(problems[0].param.as_deref(), Some("delay_ms"));
    }
}
