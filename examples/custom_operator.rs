//! A custom operator, defined outside the operators crate and used from YAML.
//!
//! It depends only on `core3d_api` (params, ports, the `Operator` trait): no threads, no
//! channels. Registering its descriptor makes `example/depth_histogram` available to graph
//! files, with validation of its params and ports like any built-in kind.
//!
//! `cargo run --example custom_operator`

use core3d::graph::{parse_graph_file, validate};
use core3d::{run, RunOptions};
use core3d_api::{
    Frame, Input, NodeInstance, Operator, OperatorDescriptor, OperatorError, Outputs, ParamDocs,
    ParamProblem, Params, PortSpec,
};
use serde::{Deserialize, Serialize};

/// Params of the depth histogram.
#[derive(Clone, Debug, Serialize, Deserialize, ParamDocs)]
#[serde(default, deny_unknown_fields)]
struct HistogramParams {
    /// bin width in metres
    bin_m: f32,
    /// depths at or beyond this go to the last bin
    max_m: f32,
}

impl Default for HistogramParams {
    fn default() -> Self {
        Self {
            bin_m: 0.25,
            max_m: 5.0,
        }
    }
}

impl Params for HistogramParams {
    fn check(&self) -> Vec<ParamProblem> {
        if self.bin_m > 0.0 && self.max_m > self.bin_m {
            Vec::new()
        } else {
            vec![ParamProblem::new("bin_m", "need 0 < bin_m < max_m")]
        }
    }
}

/// Prints a histogram of each frame's valid depths.
struct DepthHistogram {
    params: HistogramParams,
}

impl Operator for DepthHistogram {
    fn process(&mut self, input: &Input, _outputs: &mut Outputs<'_>) -> Result<(), OperatorError> {
        let frame = input.get::<Frame>()?;
        let bins = (self.params.max_m / self.params.bin_m).ceil() as usize;
        let mut counts = vec![0usize; bins];
        for &depth in frame.depth_m.as_slice() {
            if depth > 0.0 {
                let bin = ((depth / self.params.bin_m) as usize).min(bins - 1);
                counts[bin] += 1;
            }
        }
        let total: usize = counts.iter().sum::<usize>().max(1);
        let bars: String = counts
            .iter()
            .map(|&c| [' ', '.', ':', '-', '=', '+', '*', '#'][(c * 7 / total).min(7)])
            .collect();
        println!("frame {:>3}: |{bars}| {total} valid pixels", frame.index);
        Ok(())
    }
}

fn depth_histogram() -> OperatorDescriptor {
    OperatorDescriptor::new::<HistogramParams, _>(
        "example/depth_histogram",
        "Prints a histogram of each frame's depths",
        |params, _| Ok(NodeInstance::Operator(Box::new(DepthHistogram { params }))),
    )
    .input(PortSpec::of::<Frame>("frames", "RGB-D frames"))
    .replicable()
}

fn main() -> anyhow::Result<()> {
    let mut registry = core3d::builtin::registry();
    registry.register(depth_histogram())?;
    let spec = parse_graph_file("examples/custom_operator.yaml".as_ref())?;
    let graph = validate(&spec, &registry)?;
    let report = run(&graph, &RunOptions::default())?;
    println!("{} frames histogrammed", report.frames);
    Ok(())
}
