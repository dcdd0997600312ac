//! `core3d synth`: a synthetic recording with exact ground truth.

use anyhow::Result;
use std::path::PathBuf;
use std::process::ExitCode;

#[derive(clap::Args, Clone, Debug)]
pub struct SynthArgs {
    /// Output folder.
    #[arg(long)]
    pub out: PathBuf,
    /// Scene seed: the same seed gives the same bytes.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Number of frames on the camera's circle.
    #[arg(long, default_value_t = 60)]
    pub frames: u32,
    /// Image width and height.
    #[arg(long, default_value_t = 320)]
    pub width: u32,
    #[arg(long, default_value_t = 240)]
    pub height: u32,
    /// Room generator: `default` (today's rooms, unchanged) or `sr3d` (Sr3D's rules: turned
    /// rooms, askew and free-standing furniture, Sr3D's allocentric queries; docs/sr3d-synth.md).
    #[arg(long, value_enum, default_value_t = crate::synth::Layout::Default)]
    pub layout: crate::synth::Layout,
}

pub fn execute(args: &SynthArgs) -> Result<ExitCode> {
    let options = crate::synth::SynthOptions {
        seed: args.seed,
        frames: args.frames,
        width: args.width,
        height: args.height,
        layout: args.layout,
        ..Default::default()
    };
    // One updating line on a terminal; nothing when stderr is piped.
    let terminal = std::io::IsTerminal::is_terminal(&std::io::stderr());
    let summary = crate::synth::generate(&args.out, &options, |done, total| {
        if terminal {
            eprint!("\rrendered {done}/{total} frames");
            if done == total {
                eprintln!();
            }
        }
    })?;
    eprintln!(
        "{}: {} frames, {} instances, {} ground-truth points, {} queries in {}",
        summary.scene,
        summary.frames,
        summary.instances,
        summary.gt_points,
        summary.queries,
        args.out.display()
    );
    Ok(ExitCode::SUCCESS)
}
