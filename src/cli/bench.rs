//! `core3d bench`: the built-in benchmarks, each with its baseline measured in the same run.

use anyhow::Result;
use std::process::ExitCode;

#[derive(clap::Args, Clone, Debug)]
pub struct BenchArgs {
    /// Which benchmark: pipeline, merger, backproject, record (what `--record` costs), embed
    /// (CLIP crop embedder) or masks (SAM; embed and masks need models, see docs/models.md, and are not in all),
    /// zenoh (two processes over Zenoh; not in all), or all.
    #[arg(default_value = "all")]
    pub which: String,
    /// Frames for the pipeline benchmark.
    #[arg(long, default_value_t = 2000)]
    pub frames: u64,
}

pub fn execute(args: &BenchArgs) -> Result<ExitCode> {
    let text = crate::bench::run_named(&args.which, args.frames)?;
    print!("{text}");
    Ok(ExitCode::SUCCESS)
}
