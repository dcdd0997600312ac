//! The `core3d` command line: parses arguments, sets up logging, reports errors. Each
//! subcommand lives in a module of `core3d::cli`.

use clap::Parser;
use core3d::cli::Command;
use std::process::ExitCode;

#[derive(Parser)]
#[command(
    name = "core3d",
    version,
    about = "Turn RGB-D video into an open-vocabulary 3D object map (CORE-3D), as a YAML graph of operators.",
    long_about = "Turn RGB-D video into an open-vocabulary 3D object map (CORE-3D).\n\n\
A pipeline is a YAML graph of operators (frame source, mask generator, back-projector, merger, \
map writer, ...) wired over typed channels. Start with:\n\n  \
core3d run graphs/geometric.yaml --out out/\n\n\
which fuses the bundled Replica frames into out/map.ply, out/objects.json and out/map.c3d. \
`core3d operators` lists every operator with its ports and params.",
    after_help = "Logging: -v for progress details, -vv for per-frame tracing; RUST_LOG overrides."
)]
struct Cli {
    /// More log output (-v info, -vv debug).
    #[arg(short, long, action = clap::ArgAction::Count, global = true)]
    verbose: u8,
    #[command(subcommand)]
    command: Command,
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    init_logging(cli.verbose);
    install_panic_hook();
    match core3d::cli::execute(cli.command) {
        Ok(code) => code,
        Err(error) if is_broken_pipe(&error) => ExitCode::SUCCESS,
        Err(error) => {
            eprintln!("error: {}", core3d::cli::error_chain(&error));
            ExitCode::from(1)
        }
    }
}

/// Whether `error` is stdout's reader having gone away (`core3d ... | head -1`): not a failure
/// of ours, so the command ends quietly, as `head`'s other writers do.
fn is_broken_pipe(error: &anyhow::Error) -> bool {
    error.chain().any(|cause| {
        cause
            .downcast_ref::<std::io::Error>()
            .is_some_and(|e| e.kind() == std::io::ErrorKind::BrokenPipe)
    })
}

/// `print!` panics when stdout's reader has gone away; that panic means the same as
/// [`is_broken_pipe`].
fn is_broken_pipe_panic(info: &std::panic::PanicHookInfo<'_>) -> bool {
    let payload = info.payload();
    let text = payload
        .downcast_ref::<&str>()
        .copied()
        .or_else(|| payload.downcast_ref::<String>().map(String::as_str))
        .unwrap_or("");
    text.starts_with("failed printing to stdout") && text.contains("Broken pipe")
}

fn init_logging(verbose: u8) {
    let default = match verbose {
        0 => "warn",
        1 => "info",
        _ => "debug",
    };
    let filter = tracing_subscriber::EnvFilter::try_from_default_env()
        .unwrap_or_else(|_| tracing_subscriber::EnvFilter::new(default));
    tracing_subscriber::fmt()
        .with_env_filter(filter)
        .with_writer(std::io::stderr)
        .with_ansi(std::io::IsTerminal::is_terminal(&std::io::stderr()))
        .with_target(false)
        .init();
}

/// Operator panics are caught and reported by the runtime; anything else is a bug.
fn install_panic_hook() {
    std::panic::set_hook(Box::new(|info| {
        let in_operator = std::thread::current()
            .name()
            .is_some_and(|name| name.starts_with("core3d-node"));
        if is_broken_pipe_panic(info) {
            std::process::exit(0);
        }
        if !in_operator {
            eprintln!("core3d: internal error: {info}");
        }
    }));
}
