//! The `core3d` command line: parses arguments, calls the library, reports errors.

use anyhow::{bail, Context, Result};
use clap::{Parser, Subcommand};
use core3d::graph::{self, GraphError, GraphSpec};
use core3d::runtime::{format_table, RunError, RunOptions, StopHandle};
use core3d::Registry;
use std::path::{Path, PathBuf};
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

#[derive(Subcommand)]
enum Command {
    /// Run a graph to the end of its input.
    Run {
        /// The graph file (YAML).
        file: PathBuf,
        /// Points the graph's frame source at this recording folder.
        #[arg(long, value_name = "PATH")]
        input: Option<String>,
        /// Overrides a param: NODE.PARAM=VALUE (repeatable; VALUE is read as YAML).
        #[arg(long = "set", value_name = "NODE.PARAM=VALUE")]
        sets: Vec<String>,
        /// Output folder for map files.
        #[arg(long, default_value = "out")]
        out: PathBuf,
        /// Print a table of per-node statistics at the end.
        #[arg(long)]
        stats: bool,
        /// Overrides the graph's channel capacity (messages per queue).
        #[arg(long, value_name = "N")]
        capacity: Option<usize>,
        /// No progress line.
        #[arg(long, short)]
        quiet: bool,
        #[command(flatten)]
        record: core3d::recording::RecordArgs,
        #[command(flatten)]
        distributed: core3d::distributed::cli::DistributedArgs,
        /// Runs NODE with N replicas (repeatable; same as --set NODE.replicas=N).
        #[arg(long = "replicas", value_name = "NODE=N")]
        replicas: Vec<String>,
        /// Writes the per-node statistics (as in --stats) to FILE as JSON.
        #[arg(long, value_name = "FILE")]
        stats_json: Option<PathBuf>,
    },
    /// Check a graph file and report every problem with its line.
    Validate {
        file: PathBuf,
        /// Overrides a param before checking: NODE.PARAM=VALUE.
        #[arg(long = "set", value_name = "NODE.PARAM=VALUE")]
        sets: Vec<String>,
    },
    /// List every operator kind with its ports and params.
    Operators {
        /// Show only kinds whose name contains this text.
        filter: Option<String>,
    },
    /// Print a graph's nodes and connections.
    Graph {
        file: PathBuf,
        /// Graphviz DOT output (render with `dot -Tsvg`).
        #[arg(long)]
        dot: bool,
    },
    /// Answer a natural-language query over a map written by `run` (map.c3d or its folder).
    Query {
        map: PathBuf,
        /// The query, e.g. "the chair closest to the table".
        text: String,
        /// Print the answer and the trace as JSON.
        #[arg(long)]
        json: bool,
        /// Resolver settings (YAML, the query_resolver params).
        #[arg(long, value_name = "FILE")]
        config: Option<PathBuf>,
        /// Overrides a resolver setting: PARAM=VALUE (e.g. llm.base_url=http://127.0.0.1:8080/v1).
        #[arg(long = "set", value_name = "PARAM=VALUE")]
        sets: Vec<String>,
        /// CLIP model folder (clip_text): mine candidates by CLIP similarity on an embedded map.
        #[arg(long, value_name = "DIR")]
        model: Option<String>,
    },
    /// Write a synthetic Replica-layout recording of a procedural room with exact ground truth
    /// (instance and class images, labelled points, Sr3D+ objects and queries).
    Synth {
        /// Output folder.
        #[arg(long)]
        out: PathBuf,
        /// Scene seed: the same seed gives the same bytes.
        #[arg(long, default_value_t = 0)]
        seed: u64,
        /// Number of frames on the camera's circle.
        #[arg(long, default_value_t = 60)]
        frames: u32,
        /// Image width and height.
        #[arg(long, default_value_t = 320)]
        width: u32,
        #[arg(long, default_value_t = 240)]
        height: u32,
    },
    /// Evaluate against a benchmark's ground truth.
    #[command(subcommand)]
    Eval(EvalCommand),
    /// MCAP recordings: inspect what `run --record` (or another tool) wrote.
    #[command(subcommand)]
    Mcap(core3d::recording::McapCommand),
    /// Draw a map written by `run` as a PNG: an oblique and a top-down view, coloured by
    /// object, with --labels the label (or id) at each object.
    Render(core3d::render::RenderArgs),
    /// Run one mask-generator node of a graph on one image: writes mask_NNN.png per mask,
    /// overlay.png and masks.json (the node's effective params and every mask's box, area,
    /// score and level, plus its stability score where the generator has one: SAM's) to DIR.
    Masks {
        /// The graph file (YAML).
        file: PathBuf,
        /// The id of the mask-generator node to run (its params and `--set` apply).
        node: String,
        /// Colour image (PNG or JPEG).
        #[arg(long, value_name = "IMG")]
        image: PathBuf,
        /// Depth image of the same size (16-bit PNG), for generators that use depth.
        #[arg(long, value_name = "D")]
        depth: Option<PathBuf>,
        /// Raw depth value per metre (Replica: 6553.5, TUM and ScanNet: 1000/5000).
        #[arg(long, default_value_t = 1000.0)]
        depth_scale: f64,
        /// Overrides a param: NODE.PARAM=VALUE (repeatable).
        #[arg(long = "set", value_name = "NODE.PARAM=VALUE")]
        sets: Vec<String>,
        /// Output folder.
        #[arg(long, value_name = "DIR")]
        out: PathBuf,
    },
    /// Check the model setup: onnxruntime library, execution providers, model folders, threads.
    Doctor(core3d::cli::doctor::DoctorArgs),
    /// Embed one mask of an image with the context-aware CLIP embedder and show every crop.
    Embed(core3d::cli::embed::EmbedArgs),
    /// Run the built-in benchmarks and print ratios against their baselines.
    Bench {
        /// Which benchmark: pipeline, merger, backproject, record, embed (CLIP crop embedder)
        /// or masks (SAM; embed and masks need models, see docs/models.md, and are not in all),
        /// zenoh (two processes over Zenoh; not in all), or all.
        #[arg(default_value = "all")]
        which: String,
        /// Frames for the pipeline benchmark.
        #[arg(long, default_value_t = 2000)]
        frames: u64,
    },
}

/// A map and the ground truth it is scored against.
#[derive(clap::Args)]
struct TruthArgs {
    /// Map folder written by `run` (map.c3d).
    #[arg(long, value_name = "DIR")]
    map: PathBuf,
    /// Ground truth: a `core3d synth` folder, a Replica scene (mesh_semantic.ply +
    /// info_semantic.json) or a ScanNet scene (*_vh_clean_2.labels.ply).
    #[arg(long, value_name = "DIR")]
    gt: PathBuf,
    /// Class table (JSON {"classes": [{"id", "name"}]} or `id name` lines).
    #[arg(long, value_name = "FILE")]
    classes: Option<PathBuf>,
    /// Classes to leave out, comma-separated (e.g. wall,floor,ceiling).
    #[arg(long, value_delimiter = ',')]
    exclude: Vec<String>,
}

impl TruthArgs {
    fn load(
        &self,
    ) -> Result<(
        core3d_api::ObjectMap,
        core3d_operators::ground_truth::GroundTruth,
    )> {
        let map = core3d_operators::map_writer::read_map(&self.map)?;
        let truth =
            core3d_operators::ground_truth::read_ground_truth(&self.gt, self.classes.as_deref())?;
        Ok((map, truth))
    }
}

#[derive(Subcommand)]
enum EvalCommand {
    /// 3D semantic segmentation: mAcc, mIoU, fmIoU, scored as ConceptGraphs' Replica script:
    /// each point of the scene reconstruction (scene.ply beside the map) takes the class of
    /// its nearest object point, then is matched to its nearest ground-truth point; the means
    /// run over the classes the matched ground truth carries, less --exclude.
    Semseg {
        #[command(flatten)]
        truth: TruthArgs,
        /// `scene`: resample onto scene.ply, so regions no object covers count as errors;
        /// `objects`: score the objects' own points only.
        #[arg(long, default_value = "scene")]
        coverage: String,
        /// `predicted`: the objects' own labels (ConceptGraphs); `nearest-instance`: each object
        /// takes the class of the ground-truth instance nearest its centroid (the paper's
        /// appendix reading).
        #[arg(long, default_value = "predicted")]
        labels: String,
        #[arg(long, value_name = "FILE")]
        json: Option<PathBuf>,
    },
    /// Instance precision, recall and F1 at IoU 0.25 and 0.5, with over- and
    /// under-segmentation counts.
    Instances {
        #[command(flatten)]
        truth: TruthArgs,
        /// A map point farther than this (m) from every ground-truth point belongs to no instance.
        #[arg(long, default_value_t = 0.05)]
        max_distance: f32,
        /// Instances with fewer reconstructed points were not seen and are not counted.
        #[arg(long, default_value_t = 50)]
        min_points: usize,
        #[arg(long, value_name = "FILE")]
        json: Option<PathBuf>,
    },
    /// Sr3D+ retrieval accuracy (the BBQ protocol): A@0.1 and A@0.25 overall, by subset and
    /// by relation.
    Sr3d {
        /// Folder of sceneXXXX_XX_annotation.json files.
        #[arg(long, value_name = "DIR")]
        queries: PathBuf,
        /// Folder of sceneXXXX_XX_scene_description_unaligned.json files.
        #[arg(long, value_name = "DIR")]
        scenes: PathBuf,
        /// Folder with one map folder per scene (DIR/sceneXXXX_XX/map.c3d).
        #[arg(long, value_name = "DIR", conflicts_with = "oracle")]
        map: Option<PathBuf>,
        /// Use the ground-truth objects as the map (measures the resolver alone).
        #[arg(long)]
        oracle: bool,
        /// Also write the report as JSON.
        #[arg(long, value_name = "FILE")]
        json: Option<PathBuf>,
        /// Write one JSON line per query (scene, utterance, target, chosen, IoU, relation).
        #[arg(long, value_name = "FILE")]
        details: Option<PathBuf>,
        /// Resolver settings (YAML).
        #[arg(long, value_name = "FILE")]
        config: Option<PathBuf>,
        /// Overrides a resolver setting: PARAM=VALUE.
        #[arg(long = "set", value_name = "PARAM=VALUE")]
        sets: Vec<String>,
    },
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    init_logging(cli.verbose);
    install_panic_hook();
    match execute(cli.command) {
        Ok(code) => code,
        Err(error) if is_broken_pipe(&error) => ExitCode::SUCCESS,
        Err(error) => {
            eprintln!("error: {error:#}");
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

fn load(
    file: &Path,
    registry: &Registry,
    sets: &[String],
    input: Option<&str>,
) -> Result<graph::Graph, GraphError> {
    let mut spec: GraphSpec = graph::parse_graph_file(file)?;
    let mut problems = Vec::new();
    let mut overrides = Vec::new();
    for text in sets {
        match graph::parse_set(text) {
            Ok(o) => overrides.push(o),
            Err(message) => problems.push(core3d::Diagnostic {
                file: file.to_path_buf(),
                location: Default::default(),
                node: None,
                message,
            }),
        }
    }
    if let Err(mut found) = graph::apply_set(&mut spec, &overrides) {
        problems.append(&mut found);
    }
    if let Some(path) = input {
        if let Err(found) = graph::apply_input_path(&mut spec, registry, path) {
            problems.push(found);
        }
    }
    match graph::validate(&spec, registry) {
        Ok(graph) if problems.is_empty() => Ok(graph),
        Ok(_) => Err(GraphError::Invalid(problems)),
        Err(GraphError::Invalid(mut found)) => {
            problems.append(&mut found);
            Err(GraphError::Invalid(problems))
        }
        Err(other) => Err(other),
    }
}

fn report_graph_error(error: &GraphError) -> ExitCode {
    eprintln!("error: {error}");
    ExitCode::from(2)
}

fn execute(command: Command) -> Result<ExitCode> {
    let registry = Registry::builtin();
    match command {
        Command::Validate { file, sets } => match load(&file, &registry, &sets, None) {
            Ok(graph) => {
                println!(
                    "{}: ok ({} nodes, {} connections)",
                    file.display(),
                    graph.nodes.len(),
                    graph.edges.len()
                );
                Ok(ExitCode::SUCCESS)
            }
            Err(error) => Ok(report_graph_error(&error)),
        },
        Command::Operators { filter } => {
            print!(
                "{}",
                core3d::registry::describe(&registry, filter.as_deref())
            );
            Ok(ExitCode::SUCCESS)
        }
        Command::Graph { file, dot } => match load(&file, &registry, &[], None) {
            Ok(graph) => {
                if dot {
                    print!("{}", graph::to_dot(&graph));
                } else {
                    print!("{}", core3d::registry::describe_graph(&graph));
                }
                Ok(ExitCode::SUCCESS)
            }
            Err(error) => Ok(report_graph_error(&error)),
        },
        Command::Run {
            file,
            input,
            sets,
            out,
            stats,
            capacity,
            quiet,
            record,
            replicas,
            stats_json,
            distributed,
        } => {
            let mut sets = sets;
            for text in &replicas {
                let Some((node, count)) = text.split_once('=') else {
                    bail!("--replicas `{text}`: expected NODE=N");
                };
                sets.push(format!("{node}.replicas={count}"));
            }
            let write_stats = |report: &core3d::runtime::RunReport| -> Result<()> {
                if let Some(path) = &stats_json {
                    let json = core3d::runtime::stats_to_json(&report.nodes, report.elapsed);
                    std::fs::write(path, serde_json::to_string_pretty(&json)? + "\n")
                        .with_context(|| format!("cannot write {}", path.display()))?;
                }
                Ok(())
            };
            let mut graph = match load(&file, &registry, &sets, input.as_deref()) {
                Ok(graph) => graph,
                Err(error) => return Ok(report_graph_error(&error)),
            };
            if capacity == Some(0) {
                bail!("--capacity must be at least 1");
            }
            let stop = StopHandle::new();
            install_interrupt_handler(stop.clone())?;
            let recording = record.start(&mut graph)?;
            let options = RunOptions {
                out_dir: out.clone(),
                channel_capacity: capacity,
                progress: !quiet,
                stop,
                tap: recording.as_ref().map(|r| r.taps.clone()),
                ..RunOptions::default()
            };
            let result = match distributed.run(&graph, &options) {
                Ok(result) => result,
                Err(error) => return Ok(core3d::distributed::cli::report_error(&error, &out)),
            };
            drop(options);
            if let Some(recording) = recording {
                recording.finish()?;
            }
            match result {
                Ok(report) => {
                    if stats {
                        print!("{}", format_table(&report.nodes, report.elapsed));
                    }
                    write_stats(&report)?;
                    if report.stopped_early {
                        let dropped: u64 = report.nodes.iter().map(|n| n.dropped).sum();
                        eprintln!(
                            "interrupted after {} frames ({dropped} queued messages dropped); what was produced is in {}",
                            report.frames,
                            out.display()
                        );
                        return Ok(ExitCode::from(130));
                    }
                    eprintln!(
                        "done: {} frames in {:.2} s; outputs in {}",
                        report.frames,
                        report.elapsed.as_secs_f64(),
                        out.display()
                    );
                    Ok(ExitCode::SUCCESS)
                }
                Err(RunError::NodeFailed { failure, report }) => {
                    if stats {
                        print!("{}", format_table(&report.nodes, report.elapsed));
                    }
                    write_stats(&report)?;
                    eprintln!(
                        "error: node `{}` ({}) failed {}: {}",
                        failure.node,
                        failure.kind,
                        failure
                            .seq
                            .map_or("at end of stream".to_string(), |s| format!("at frame {s}")),
                        failure.message
                    );
                    eprintln!(
                        "the run stopped after {} frames; what was produced before the failure is in {}",
                        report.frames,
                        out.display()
                    );
                    Ok(ExitCode::from(1))
                }
                Err(error) => Err(error).context(format!("cannot run {}", file.display())),
            }
        }
        Command::Query {
            map,
            text,
            json,
            config,
            sets,
            model,
        } => {
            let resolver_config = resolver_config(config.as_deref(), &sets)?;
            // --model, else the config's `model` (as the query_resolver node reads it).
            let model = model.or_else(|| {
                (!resolver_config.model.is_empty()).then(|| resolver_config.model.clone())
            });
            let mut resolver = core3d_operators::query::Resolver::new(resolver_config);
            if let Some(model) = model {
                let embedder = core3d_models::text_embedder::ClipTextEmbedder::open(
                    &model,
                    &core3d_models::SessionConfig::default(),
                )?;
                resolver = resolver.with_embedder(Box::new(embedder));
            }
            let map = core3d_operators::map_writer::read_map(&map)?;
            let answer = resolver.resolve(&map, &text)?;
            if json {
                println!("{}", serde_json::to_string_pretty(&answer)?);
            } else {
                print!("{}", core3d::eval::query_text::format_answer(&answer));
            }
            Ok(if answer.object.is_some() {
                ExitCode::SUCCESS
            } else {
                ExitCode::from(1)
            })
        }
        Command::Eval(EvalCommand::Sr3d {
            queries,
            scenes,
            map,
            oracle,
            json,
            details,
            config,
            sets,
        }) => {
            let source = match (map, oracle) {
                (Some(dir), false) => core3d::eval::sr3d::MapSource::Dir(dir),
                (None, true) => core3d::eval::sr3d::MapSource::Oracle,
                _ => bail!("give either --map DIR or --oracle"),
            };
            let resolver =
                core3d_operators::query::Resolver::new(resolver_config(config.as_deref(), &sets)?);
            let report =
                core3d::eval::sr3d::evaluate(&queries, &scenes, &source, &resolver, |scene, n| {
                    eprintln!("{scene}: {n} queries");
                })?;
            print!("{}", core3d::eval::sr3d::format_report(&report));
            if let Some(path) = json {
                let text = serde_json::to_string_pretty(&report)?;
                std::fs::write(&path, text + "\n")
                    .with_context(|| format!("cannot write {}", path.display()))?;
            }
            if let Some(path) = details {
                let mut lines = String::new();
                for outcome in &report.queries {
                    lines.push_str(&serde_json::to_string(outcome)?);
                    lines.push('\n');
                }
                std::fs::write(&path, lines)
                    .with_context(|| format!("cannot write {}", path.display()))?;
            }
            Ok(ExitCode::SUCCESS)
        }
        Command::Synth {
            out,
            seed,
            frames,
            width,
            height,
        } => {
            let options = core3d::synth::SynthOptions {
                seed,
                frames,
                width,
                height,
                ..Default::default()
            };
            // One updating line on a terminal; nothing when stderr is piped.
            let terminal = std::io::IsTerminal::is_terminal(&std::io::stderr());
            let summary = core3d::synth::generate(&out, &options, |done, total| {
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
                out.display()
            );
            Ok(ExitCode::SUCCESS)
        }
        Command::Eval(EvalCommand::Semseg {
            truth,
            coverage,
            labels,
            json,
        }) => {
            use core3d::eval::semseg;
            let transfer = match labels.as_str() {
                "predicted" => semseg::LabelTransfer::Predicted,
                "nearest-instance" => semseg::LabelTransfer::NearestInstance,
                other => bail!("--labels `{other}`: choose predicted or nearest-instance"),
            };
            let scene = match coverage.as_str() {
                "scene" => Some(semseg::read_scene(&truth.map)?),
                "objects" => None,
                other => bail!("--coverage `{other}`: choose scene or objects"),
            };
            let (map, gt) = truth.load()?;
            let coverage = match &scene {
                Some(points) => semseg::Coverage::Scene(points),
                None => semseg::Coverage::Objects,
            };
            let scores = semseg::evaluate(&map, &gt, &truth.exclude, transfer, coverage);
            println!(
                "mAcc {:.4}  mIoU {:.4}  fmIoU {:.4}",
                scores.m_acc, scores.m_iou, scores.fm_iou
            );
            for (class, s) in &scores.per_class {
                println!(
                    "  {class:<16} acc {:.3}  IoU {:.3}  points {}",
                    s.acc, s.iou, s.points
                );
            }
            write_json_report(json.as_deref(), &scores)?;
            Ok(ExitCode::SUCCESS)
        }
        Command::Eval(EvalCommand::Instances {
            truth,
            max_distance,
            min_points,
            json,
        }) => {
            let (map, gt) = truth.load()?;
            let s = core3d::eval::instances::evaluate(
                &map,
                &gt,
                &truth.exclude,
                max_distance,
                min_points,
            );
            println!(
                "objects {} vs instances {}: P/R/F1 @0.5 {:.3}/{:.3}/{:.3}  @0.25 {:.3}/{:.3}/{:.3}  over-segmented {}  under-segmented {}",
                s.n_predicted, s.n_ground_truth, s.precision_50, s.recall_50, s.f1_50, s.precision_25, s.recall_25, s.f1_25,
                s.over_segmented, s.under_segmented
            );
            write_json_report(json.as_deref(), &s)?;
            Ok(ExitCode::SUCCESS)
        }
        Command::Mcap(command) => command.execute(),
        Command::Render(args) => {
            args.execute()?;
            Ok(ExitCode::SUCCESS)
        }
        Command::Masks {
            file,
            node,
            image,
            depth,
            depth_scale,
            sets,
            out,
        } => {
            let graph = match load(&file, &registry, &sets, None) {
                Ok(graph) => graph,
                Err(error) => return Ok(report_graph_error(&error)),
            };
            let request = core3d::mask_preview::MaskRequest {
                node: &node,
                image: &image,
                depth: depth.as_deref(),
                depth_scale,
                out: &out,
            };
            let summary = core3d::mask_preview::run(&graph, &request)?;
            eprintln!("{} masks in {}", summary.masks, summary.out.display());
            Ok(ExitCode::SUCCESS)
        }
        Command::Doctor(args) => core3d::cli::doctor::run(&args),
        Command::Embed(args) => {
            let context = match (&args.graph, &args.node) {
                (Some(file), Some(node)) => {
                    let graph = match load(file, &registry, &args.sets, None) {
                        Ok(graph) => graph,
                        Err(error) => return Ok(report_graph_error(&error)),
                    };
                    core3d::cli::embed::node_params(&graph, node)?
                }
                _ => Default::default(),
            };
            core3d::cli::embed::run(&args, context)
        }
        Command::Bench { which, frames } => {
            let text = core3d::bench::run_named(&which, frames)?;
            print!("{text}");
            Ok(ExitCode::SUCCESS)
        }
    }
}

fn write_json_report(path: Option<&Path>, value: &impl serde::Serialize) -> Result<()> {
    if let Some(path) = path {
        let text = serde_json::to_string_pretty(value)?;
        std::fs::write(path, text + "\n")
            .with_context(|| format!("cannot write {}", path.display()))?;
    }
    Ok(())
}

/// Resolver settings from an optional YAML file and `--set` overrides, checked like params.
fn resolver_config(
    file: Option<&Path>,
    sets: &[String],
) -> Result<core3d_operators::query::ResolverConfig> {
    let mut settings = serde_json::Map::new();
    if let Some(file) = file {
        let text = std::fs::read_to_string(file)
            .with_context(|| format!("cannot read {}", file.display()))?;
        let value: serde_json::Value = serde_saphyr::from_str(&text)
            .with_context(|| format!("{}: malformed YAML", file.display()))?;
        match value {
            serde_json::Value::Object(map) => settings = map,
            serde_json::Value::Null => {}
            _ => bail!(
                "{}: expected a mapping of resolver settings",
                file.display()
            ),
        }
    }
    for text in sets {
        let (key, value) = text
            .split_once('=')
            .with_context(|| format!("--set `{text}`: expected PARAM=VALUE"))?;
        let value: serde_json::Value = serde_saphyr::from_str(value)
            .unwrap_or_else(|_| serde_json::Value::String(value.to_string()));
        let mut slot = &mut settings;
        let mut parts: Vec<&str> = key.split('.').collect();
        let last = parts.pop().unwrap_or_default();
        for part in parts {
            let entry = slot
                .entry(part.to_string())
                .or_insert_with(|| serde_json::Value::Object(Default::default()));
            if !entry.is_object() {
                *entry = serde_json::Value::Object(Default::default());
            }
            let serde_json::Value::Object(inner) = entry else {
                bail!("--set `{text}`: `{part}` is not a group of settings");
            };
            slot = inner;
        }
        slot.insert(last.to_string(), value);
    }
    core3d_api::params::parse_params(&settings).map_err(|problems| {
        let messages: Vec<String> = problems.into_iter().map(|p| p.message).collect();
        anyhow::anyhow!("resolver settings: {}", messages.join("; "))
    })
}

/// First Ctrl-C: stop at the next frame boundary (queued frames are dropped, the merger's map
/// and the sinks are still written). Second: exit at once.
fn install_interrupt_handler(stop: StopHandle) -> Result<()> {
    ctrlc::set_handler(move || {
        if stop.is_stop_requested() {
            eprintln!("\nsecond interrupt: exiting without flushing");
            std::process::exit(130);
        }
        eprintln!("\ninterrupt: stopping at the next frame boundary (Ctrl-C again to abort)");
        stop.interrupt();
    })
    .context("cannot install the Ctrl-C handler")
}
