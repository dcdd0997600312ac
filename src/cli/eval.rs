//! `core3d eval`: a map scored against a benchmark's ground truth.

use super::write_json_report;
use anyhow::{bail, Context, Result};
use core3d_operators::map_writer::label_record::{read_label_record, LabelRecord, LABELS_JSON};
use std::path::PathBuf;
use std::process::ExitCode;

/// `eval semseg --json`: the scores and the class prompts the map was labelled with.
#[derive(serde::Serialize)]
struct SemsegReport {
    labelled_with: Option<LabelRecord>,
    #[serde(flatten)]
    scores: crate::eval::confusion::SemsegScores,
}

/// A map and the ground truth it is scored against.
#[derive(clap::Args, Clone, Debug)]
pub struct TruthArgs {
    /// Map folder written by `run` (map.c3d).
    #[arg(long, value_name = "DIR")]
    pub map: PathBuf,
    /// Ground truth: a `core3d synth` folder, a Replica scene (mesh_semantic.ply +
    /// info_semantic.json) or a ScanNet scene (*_vh_clean_2.labels.ply).
    #[arg(long, value_name = "DIR")]
    pub gt: PathBuf,
    /// Class table (JSON {"classes": [{"id", "name"}]} or `id name` lines).
    #[arg(long, value_name = "FILE")]
    pub classes: Option<PathBuf>,
    /// Classes to leave out, comma-separated (e.g. wall,floor,ceiling).
    #[arg(long, value_delimiter = ',')]
    pub exclude: Vec<String>,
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

#[derive(clap::Subcommand, Clone, Debug)]
pub enum EvalCommand {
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
    /// The classes a scene's ground truth carries, one per line: the per-scene class list of the
    /// paper's semseg protocol (`classes:` of the labeler).
    Classes {
        /// Ground truth, as for `semseg`.
        #[arg(long, value_name = "DIR")]
        gt: PathBuf,
        /// Class table, as for `semseg`.
        #[arg(long, value_name = "FILE")]
        classes: Option<PathBuf>,
        /// Write the list here instead of stdout.
        #[arg(long, value_name = "FILE")]
        out: Option<PathBuf>,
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
    #[cfg(feature = "query")]
    Sr3d {
        /// Folder of sceneXXXX_XX_annotation.json files.
        #[arg(
            long,
            value_name = "DIR",
            required_unless_present_any = ["synth_seeds", "oracle_points"]
        )]
        queries: Option<PathBuf>,
        /// Folder of sceneXXXX_XX_scene_description_unaligned.json files.
        #[arg(
            long,
            value_name = "DIR",
            required_unless_present_any = ["synth_seeds", "oracle_points"]
        )]
        scenes: Option<PathBuf>,
        /// Instead of --queries and --scenes: rooms of `synth --layout sr3d` with these seeds
        /// (both ends included; development set 1000..1099, report set 5000..5199), built in
        /// memory; needs --oracle or --oracle-points. Also scores the resolver's front of
        /// every object with a generated front.
        #[arg(
            long,
            value_name = "A..B",
            value_parser = crate::eval::sr3d_synth::parse_seed_range,
            conflicts_with_all = ["queries", "scenes", "map"]
        )]
        synth_seeds: Option<crate::eval::sr3d_synth::SeedRange>,
        /// Folder with one map folder per scene (DIR/sceneXXXX_XX/map.c3d).
        #[arg(long, value_name = "DIR", conflicts_with = "oracle")]
        map: Option<PathBuf>,
        /// Use the ground-truth objects as the map (measures the resolver alone).
        #[arg(long)]
        oracle: bool,
        /// With --synth-seeds: the oracle map's objects also carry their surface points
        /// (top and side faces at 0.025 m, with colours) and voxels (0.05 m), not boxes alone.
        #[arg(long, conflicts_with = "map")]
        oracle_points: bool,
        /// Also write the report as JSON.
        #[arg(long, value_name = "FILE")]
        json: Option<PathBuf>,
        /// Write one JSON line per query (scene, utterance, target, chosen, IoU, relation).
        #[arg(long, value_name = "FILE")]
        details: Option<PathBuf>,
        #[command(flatten)]
        settings: super::query::ResolverSettings,
    },
}

pub fn execute(command: EvalCommand) -> Result<ExitCode> {
    match command {
        EvalCommand::Semseg {
            truth,
            coverage,
            labels,
            json,
        } => {
            use crate::eval::semseg;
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
            let record = read_label_record(&truth.map)?;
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
            match &record {
                Some((path, record)) => {
                    println!("labelled with {} ({})", record.describe(), path.display())
                }
                None => println!(
                    "labelled with: not recorded (no {LABELS_JSON} beside the map: labels from another labeler or an older run)"
                ),
            }
            let report = SemsegReport {
                labelled_with: record.map(|(_, record)| record),
                scores,
            };
            write_json_report(json.as_deref(), &report)?;
            Ok(ExitCode::SUCCESS)
        }
        EvalCommand::Classes { gt, classes, out } => {
            let truth = core3d_operators::ground_truth::read_ground_truth(&gt, classes.as_deref())?;
            let names = truth.present_class_names();
            if classes.is_none() && truth.names_are_ids() {
                bail!(
                    "{}: the ground truth names its classes by id only; pass --classes with a class table (ScanNet's labels.ply: --classes graphs/classes/nyu40-ids.txt)",
                    gt.display()
                );
            }
            let text = format!(
                "# the classes that {}'s ground truth carries (core3d eval classes)\n{}\n",
                gt.display(),
                names.join("\n")
            );
            match &out {
                Some(path) => std::fs::write(path, text)
                    .with_context(|| format!("cannot write {}", path.display()))?,
                None => print!("{text}"),
            }
            eprintln!("{} classes", names.len());
            Ok(ExitCode::SUCCESS)
        }
        EvalCommand::Instances {
            truth,
            max_distance,
            min_points,
            json,
        } => {
            let (map, gt) = truth.load()?;
            let s = crate::eval::instances::evaluate(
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
        #[cfg(feature = "query")]
        EvalCommand::Sr3d {
            queries,
            scenes,
            synth_seeds,
            map,
            oracle,
            oracle_points,
            json,
            details,
            settings,
        } => match (synth_seeds, queries, scenes) {
            (Some(seeds), _, _) => {
                sr3d_synth(seeds, oracle, oracle_points, json, details, &settings)
            }
            (None, _, _) if oracle_points => bail!(
                "--oracle-points needs --synth-seeds A..B: only generated rooms have surfaces to sample (Sr3D+ scene descriptions hold boxes alone; use --oracle there)"
            ),
            (None, Some(queries), Some(scenes)) => {
                sr3d(&queries, &scenes, map, oracle, json, details, &settings)
            }
            _ => bail!("give --queries DIR and --scenes DIR, or --synth-seeds A..B"),
        },
    }
}

#[cfg(feature = "query")]
fn sr3d(
    queries: &std::path::Path,
    scenes: &std::path::Path,
    map: Option<PathBuf>,
    oracle: bool,
    json: Option<PathBuf>,
    details: Option<PathBuf>,
    settings: &super::query::ResolverSettings,
) -> Result<ExitCode> {
    use crate::eval::sr3d::{evaluate, format_report, MapSource};
    use anyhow::Context;
    let source = match (map, oracle) {
        (Some(dir), false) => MapSource::Dir(dir),
        (None, true) => MapSource::Oracle,
        _ => bail!("give either --map DIR or --oracle"),
    };
    let resolver = core3d_query::Resolver::new(settings.resolve()?);
    let report = evaluate(queries, scenes, &source, &resolver, |scene, n| {
        eprintln!("{scene}: {n} queries");
    })?;
    print!("{}", format_report(&report));
    write_json_report(json.as_deref(), &report)?;
    if let Some(path) = details {
        let mut lines = String::new();
        for outcome in &report.queries {
            lines.push_str(&serde_json::to_string(outcome)?);
            lines.push('\n');
        }
        std::fs::write(&path, lines).with_context(|| format!("cannot write {}", path.display()))?;
    }
    Ok(ExitCode::SUCCESS)
}

#[cfg(feature = "query")]
fn write_lines<T: serde::Serialize>(path: &std::path::Path, items: &[T]) -> Result<()> {
    use anyhow::Context;
    let mut lines = String::new();
    for item in items {
        lines.push_str(&serde_json::to_string(item)?);
        lines.push('\n');
    }
    std::fs::write(path, lines).with_context(|| format!("cannot write {}", path.display()))
}

#[cfg(feature = "query")]
fn sr3d_synth(
    seeds: crate::eval::sr3d_synth::SeedRange,
    oracle: bool,
    oracle_points: bool,
    json: Option<PathBuf>,
    details: Option<PathBuf>,
    settings: &super::query::ResolverSettings,
) -> Result<ExitCode> {
    use crate::eval::sr3d::format_report;
    use crate::eval::sr3d_synth::{evaluate_synth, format_fronts, OracleMode};
    // --oracle-points is the oracle with points; giving --oracle beside it changes nothing.
    let mode = match (oracle, oracle_points) {
        (_, true) => OracleMode::Points,
        (true, false) => OracleMode::Boxes,
        (false, false) => bail!(
            "--synth-seeds needs --oracle (boxes) or --oracle-points (boxes with points and voxels): its rooms have no reconstructed maps"
        ),
    };
    let resolver = core3d_query::Resolver::new(settings.resolve()?);
    let terminal = std::io::IsTerminal::is_terminal(&std::io::stderr());
    let rooms = seeds.last - seeds.first + 1;
    let mut done = 0;
    let report = evaluate_synth(seeds, mode, &resolver, |_, _| {
        done += 1;
        if terminal {
            eprint!("\rscored {done}/{rooms} rooms");
            if done == rooms {
                eprintln!();
            }
        }
    });
    println!(
        "layout sr3d, seeds {} ({} rooms), oracle map: {}",
        report.seeds,
        report.rooms,
        mode.describe()
    );
    print!("{}", format_report(&report.sr3d));
    print!("{}", format_fronts(&report.front));
    write_json_report(json.as_deref(), &report)?;
    if let Some(path) = details {
        write_lines(&path, &report.sr3d.queries)?;
        let fronts = path.with_extension("fronts.jsonl");
        write_lines(&fronts, &report.fronts)?;
    }
    Ok(ExitCode::SUCCESS)
}
