//! `core3d doctor`: is everything the model operators need in place?

use std::path::PathBuf;

#[derive(clap::Args)]
pub struct DoctorArgs {
    /// Also inspect the model folders in DIR (besides $CORE3D_MODELS); repeatable.
    #[arg(long = "models", value_name = "DIR")]
    pub models: Vec<PathBuf>,
    /// Print the report as JSON (for scripts).
    #[arg(long)]
    pub json: bool,
}

/// Prints the report; the exit code is 1 when the library is missing or a model folder is broken.
pub fn run(args: &DoctorArgs) -> anyhow::Result<std::process::ExitCode> {
    let report = core3d_models::doctor::diagnose(&args.models);
    if args.json {
        println!("{}", serde_json::to_string_pretty(&report)?);
    } else {
        print!("{}", core3d_models::doctor::format(&report));
    }
    Ok(if report.healthy() {
        std::process::ExitCode::SUCCESS
    } else {
        std::process::ExitCode::FAILURE
    })
}
