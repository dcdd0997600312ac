//! `core3d embed`: one mask through the context-aware CLIP embedder, every intermediate shown.

use anyhow::Context;
use core3d_models::clip::context::ContextParams;
use core3d_models::ops::embedder::ContextClipParams;
use std::path::PathBuf;

#[derive(clap::Args, Clone, Debug)]
pub struct EmbedArgs {
    /// Model folder (model.yaml with a clip_image network; clip_text too for --labels).
    #[arg(long, value_name = "DIR")]
    pub model: PathBuf,
    /// The RGB image.
    #[arg(long, value_name = "IMG")]
    pub image: PathBuf,
    /// The mask: a PNG of the image's size; a non-zero pixel is in the mask.
    #[arg(long, value_name = "MASK.png")]
    pub mask: PathBuf,
    /// Class list (one name per line): adds the top-5 labels.
    #[arg(long, value_name = "FILE")]
    pub labels: Option<PathBuf>,
    /// Print JSON: {"crops", "crop_embeddings", "weights", "embedding", "labels"}.
    #[arg(long)]
    pub json: bool,
    /// Also write the five preprocessed crops as little-endian f32 [5,3,H,W] (for comparing
    /// with another implementation on the very same tensors).
    #[arg(long, value_name = "FILE")]
    pub dump_crops: Option<PathBuf>,
    /// onnxruntime intra-op threads.
    #[arg(long, default_value_t = 1)]
    pub threads: usize,
    /// Also embed this text with the clip_text network (repeatable); the JSON gets
    /// "texts": [{"text", "tokens" (the 77 ids), "embedding"}] (for comparing the text tower).
    #[arg(long, value_name = "TEXT")]
    pub text: Vec<String>,
    /// Take the crop scales and weights from node --node of this graph (with --set applied);
    /// --model still names the model folder.
    #[arg(long, value_name = "FILE", requires = "node")]
    pub graph: Option<PathBuf>,
    /// The `crop_embedder/context_clip` node of --graph whose params to use.
    #[arg(long, value_name = "NODE", requires = "graph")]
    pub node: Option<String>,
    /// Override a param of --graph (repeatable), as `core3d run --set`.
    #[arg(long = "set", value_name = "NODE.PARAM=VALUE", requires = "graph")]
    pub sets: Vec<String>,
}

/// The crop scales and weights of node `node` of `graph`, which must be a
/// `crop_embedder/context_clip` node.
pub fn node_params(graph: &crate::graph::Graph, node: &str) -> anyhow::Result<ContextParams> {
    let Some(index) = graph.node_index(node) else {
        let ids: Vec<&str> = graph.nodes.iter().map(|n| n.id.as_str()).collect();
        anyhow::bail!(
            "{}: no node `{node}` (nodes: {})",
            graph.file.display(),
            ids.join(", ")
        );
    };
    let found = &graph.nodes[index];
    if found.descriptor.kind != "crop_embedder/context_clip" {
        anyhow::bail!(
            "{}: node `{node}` is {}, not crop_embedder/context_clip",
            graph.file.display(),
            found.descriptor.kind
        );
    }
    let params: ContextClipParams =
        serde_json::from_value(serde_json::Value::Object(found.params.clone()))
            .with_context(|| format!("{}: params of node `{node}`", graph.file.display()))?;
    Ok(params.crops)
}

#[derive(serde::Serialize)]
struct TextReport<'a> {
    text: &'a str,
    tokens: Vec<i64>,
    embedding: Vec<f32>,
}

fn embed_texts<'a>(
    args: &'a EmbedArgs,
    config: &core3d_models::SessionConfig,
) -> anyhow::Result<Vec<TextReport<'a>>> {
    if args.text.is_empty() {
        return Ok(Vec::new());
    }
    let manifest = core3d_models::Manifest::load(&args.model)?;
    let mut encoder =
        core3d_models::clip::ClipTextEncoder::open(&manifest, config, args.text.len())?;
    let embeddings = encoder.embed(&args.text)?;
    Ok(args
        .text
        .iter()
        .zip(embeddings)
        .map(|(text, embedding)| TextReport {
            text,
            tokens: encoder.tokenizer().encode_padded(text, 77),
            embedding,
        })
        .collect())
}

/// `core3d embed`: the crop settings from `--graph`/`--node` when given, else the defaults.
pub fn execute(
    args: &EmbedArgs,
    registry: &core3d_framework::Registry,
) -> anyhow::Result<std::process::ExitCode> {
    let context = match (&args.graph, &args.node) {
        (Some(file), Some(node)) => {
            let graph = match super::graph::load(file, registry, &args.sets, None) {
                Ok(graph) => graph,
                Err(error) => return Ok(super::report_graph_error(&error)),
            };
            node_params(&graph, node)?
        }
        _ => Default::default(),
    };
    run(args, context)
}

/// Runs `core3d embed` with crop scales and weights `context`.
pub fn run(args: &EmbedArgs, context: ContextParams) -> anyhow::Result<std::process::ExitCode> {
    let config = core3d_models::SessionConfig {
        intra_op_threads: args.threads,
        ..Default::default()
    };
    let report = core3d_models::probe::embed_mask(
        &args.model,
        &args.image,
        &args.mask,
        args.labels.as_deref(),
        context,
        &config,
    )?;
    if let Some(path) = &args.dump_crops {
        let bytes: Vec<u8> = report
            .preprocessed
            .iter()
            .flat_map(|v| v.to_le_bytes())
            .collect();
        std::fs::write(path, bytes).with_context(|| format!("cannot write {}", path.display()))?;
    }
    let texts = embed_texts(args, &config)?;
    if args.json {
        let mut value = serde_json::to_value(&report)?;
        if !texts.is_empty() {
            value["texts"] = serde_json::to_value(&texts)?;
        }
        println!("{value}");
        return Ok(std::process::ExitCode::SUCCESS);
    }
    println!("{:6} {:>22} {:>7}", "crop", "box [x0,y0,x1,y1)", "weight");
    for name in ["mask", "bbox", "large", "huge", "sur"] {
        let b = report.crops[name];
        let sign = if name == "sur" { "-" } else { "+" };
        println!(
            "{name:6} {:>22} {sign}{:>6}",
            format!("[{},{},{},{})", b[0], b[1], b[2], b[3]),
            report.weights[name]
        );
    }
    let head: Vec<String> = report
        .embedding
        .iter()
        .take(6)
        .map(|v| format!("{v:.4}"))
        .collect();
    println!(
        "embedding: {} values, unit length: [{}, ...]",
        report.embedding.len(),
        head.join(", ")
    );
    for text in &texts {
        println!(
            "text {:?}: {} tokens, embedding of {}",
            text.text,
            text.tokens.len(),
            text.embedding.len()
        );
    }
    if let Some(labels) = &report.labels {
        println!("top labels:");
        for (name, score) in labels {
            println!("  {score:.4}  {name}");
        }
    }
    Ok(std::process::ExitCode::SUCCESS)
}
