//! `core3d masks`: runs one mask-generator node of a graph on one image and writes what it
//! found: `mask_NNN.png` per mask (255 = in the mask, full image size), `overlay.png` (every
//! mask tinted over the image) and `masks.json` (`{"params": {...}, "masks": [{"file", "bbox",
//! "area", "score", "level", "stability"}]}` in that key order, masks in the order the
//! generator kept them, `bbox` as `[x0, y0, x1, y1]` with x1, y1 exclusive, `score` the
//! generator's confidence (the predicted IoU for the SAM-based generators), `level` the
//! granularity level as the paper numbers them (1 = coarsest; 0 for generators without
//! levels), `stability` SAM's stability score, present only where the generator has one).
//! For the SAM-family generators a `model` entry after the params names the model folder
//! (`name`, `folder`) and, for `mask_generator/semantic_sam`, where its levels came from
//! (`levels_from`: `semantic_sam`, or `sam_multimask` for SAM's three outputs standing in).

use crate::graph::Graph;
use anyhow::{bail, Context, Result};
use core3d_api::{
    AnyMessage, BuildContext, Disconnected, F32Array, Frame, Input, Intrinsics, Mask, MaskSet,
    NodeInstance, OutputSink, Outputs,
};
use serde_json::{json, Map, Value};
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::sync::Arc;

#[derive(clap::Args, Clone, Debug)]
pub struct MasksArgs {
    /// The graph file (YAML).
    pub file: PathBuf,
    /// The id of the mask-generator node to run (its params and `--set` apply).
    pub node: String,
    /// Colour image (PNG or JPEG).
    #[arg(long, value_name = "IMG")]
    pub image: PathBuf,
    /// Depth image of the same size (16-bit PNG), for generators that use depth.
    #[arg(long, value_name = "D")]
    pub depth: Option<PathBuf>,
    /// Raw depth value per metre (Replica: 6553.5, TUM and ScanNet: 1000/5000).
    #[arg(long, default_value_t = 1000.0)]
    pub depth_scale: f64,
    /// Overrides a param: NODE.PARAM=VALUE (repeatable).
    #[arg(long = "set", value_name = "NODE.PARAM=VALUE")]
    pub sets: Vec<String>,
    /// Output folder.
    #[arg(long, value_name = "DIR")]
    pub out: PathBuf,
}

pub fn execute(args: &MasksArgs, registry: &core3d_framework::Registry) -> Result<ExitCode> {
    let graph = match super::graph::load(&args.file, registry, &args.sets, None) {
        Ok(graph) => graph,
        Err(error) => return Ok(super::report_graph_error(&error)),
    };
    let request = MaskRequest {
        node: &args.node,
        image: &args.image,
        depth: args.depth.as_deref(),
        depth_scale: args.depth_scale,
        out: &args.out,
    };
    let summary = run(&graph, &request)?;
    eprintln!("{} masks in {}", summary.masks, summary.out.display());
    Ok(ExitCode::SUCCESS)
}

/// What `core3d masks` reads.
pub struct MaskRequest<'a> {
    pub node: &'a str,
    pub image: &'a Path,
    /// 16-bit depth PNG, raw value / `depth_scale` = metres.
    pub depth: Option<&'a Path>,
    pub depth_scale: f64,
    pub out: &'a Path,
}

/// What was written.
pub struct MaskSummary {
    pub masks: usize,
    pub out: PathBuf,
}

/// The node's params with every default filled in: what the node actually ran with.
pub fn effective_params(node: &crate::graph::Node) -> Map<String, Value> {
    let mut params = Map::new();
    for doc in &node.descriptor.params {
        let value = match node.params.get(&doc.name) {
            Some(given) => given.clone(),
            None => shortest_f32(&doc.default),
        };
        params.insert(doc.name.clone(), value);
    }
    params
}

/// Defaults of f32 params serialise as the nearest f64 (0.7 -> 0.699999988...); write the
/// shortest decimal that reads back as the same f32 instead.
fn shortest_f32(value: &Value) -> Value {
    match value {
        Value::Number(number) if number.is_f64() => {
            let wide = number.as_f64().unwrap_or_default();
            let narrow = wide as f32;
            if narrow as f64 == wide {
                let text = narrow.to_string();
                if let Ok(Some(tidy)) = text.parse::<f64>().map(serde_json::Number::from_f64) {
                    return Value::Number(tidy);
                }
            }
            value.clone()
        }
        Value::Array(items) => Value::Array(items.iter().map(shortest_f32).collect()),
        other => other.clone(),
    }
}

fn read_frame(request: &MaskRequest<'_>) -> Result<Frame> {
    let image = image::open(request.image)
        .with_context(|| format!("cannot read the image {}", request.image.display()))?
        .to_rgb8();
    let (width, height) = image.dimensions();
    if width == 0 || height == 0 {
        bail!("{}: the image is empty", request.image.display());
    }
    let pixels = width as usize * height as usize;
    let depth_m = match request.depth {
        None => vec![0.0; pixels],
        Some(path) => {
            let depth = image::open(path)
                .with_context(|| format!("cannot read the depth image {}", path.display()))?;
            let image::DynamicImage::ImageLuma16(depth) = depth else {
                bail!(
                    "{}: depth must be a 16-bit single-channel PNG, found {:?}",
                    path.display(),
                    depth.color()
                );
            };
            if depth.dimensions() != (width, height) {
                bail!(
                    "{}: depth is {}x{} but the image {} is {width}x{height}; they must be the same size",
                    path.display(),
                    depth.width(),
                    depth.height(),
                    request.image.display()
                );
            }
            depth
                .into_raw()
                .into_iter()
                .map(|raw| (raw as f64 / request.depth_scale) as f32)
                .collect()
        }
    };
    // No camera is given: a pinhole with a 90-degree horizontal field of view, centred (only
    // geometry-based generators look at it).
    let focal = width as f64 / 2.0;
    Ok(Frame {
        index: 0,
        timestamp_s: 0.0,
        width,
        height,
        rgb: image.into_raw(),
        depth_m: F32Array(depth_m),
        camera_to_world: [
            1.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 1.0,
        ],
        intrinsics: Intrinsics {
            fx: focal,
            fy: focal,
            cx: width as f64 / 2.0,
            cy: height as f64 / 2.0,
        },
        source: request.image.display().to_string(),
    })
}

struct KeepMasks(Option<AnyMessage>);

impl OutputSink for KeepMasks {
    fn send(&mut self, _port: usize, _seq: u64, data: AnyMessage) -> Result<(), Disconnected> {
        self.0 = Some(data);
        Ok(())
    }
}

/// Runs node `request.node` of `graph` on the image and writes the files.
pub fn run(graph: &Graph, request: &MaskRequest<'_>) -> Result<MaskSummary> {
    let Some(index) = graph.node_index(request.node) else {
        let ids: Vec<&str> = graph.nodes.iter().map(|n| n.id.as_str()).collect();
        bail!(
            "{}: no node `{}` (nodes: {})",
            graph.file.display(),
            request.node,
            ids.join(", ")
        );
    };
    let node = &graph.nodes[index];
    let descriptor = &node.descriptor;
    let takes_frames = descriptor.inputs.len() == 1
        && descriptor.inputs[0].message.name == <Frame as core3d_api::Message>::NAME;
    let gives_masks = descriptor.outputs.len() == 1
        && descriptor.outputs[0].message.name == <MaskSet as core3d_api::Message>::NAME;
    if !takes_frames || !gives_masks {
        bail!(
            "{}: node `{}` ({}) is not a mask generator (one Frame input, one MaskSet output)",
            graph.file.display(),
            node.id,
            descriptor.kind
        );
    }
    let frame = read_frame(request)?;
    let context = BuildContext::new(node.id.clone(), request.out.to_path_buf(), 0, 1);
    let instance = descriptor
        .build(&node.params, &context)
        .with_context(|| format!("cannot build node `{}` ({})", node.id, descriptor.kind))?;
    let NodeInstance::Operator(mut operator) = instance else {
        bail!("node `{}` is a source, not a mask generator", node.id);
    };
    let mut sink = KeepMasks(None);
    let mut outputs = Outputs::new(&descriptor.outputs, &mut sink);
    let input = Input {
        port: descriptor.inputs[0].name,
        seq: 0,
        data: Arc::new(frame),
    };
    operator
        .process(&input, &mut outputs)
        .with_context(|| format!("node `{}` ({}) failed", node.id, descriptor.kind))?;
    let set = sink
        .0
        .and_then(|message| message.downcast::<MaskSet>().ok())
        .with_context(|| format!("node `{}` sent no mask set", node.id))?;
    let params = effective_params(node);
    let model = model_entry(&descriptor.kind, &params)?;
    write_outputs(&set, &params, model, request.out)?;
    Ok(MaskSummary {
        masks: set.masks.len(),
        out: request.out.to_path_buf(),
    })
}

fn save(image: &image::DynamicImage, path: &Path) -> Result<()> {
    image
        .save(path)
        .with_context(|| format!("cannot write {}", path.display()))
}

/// A distinct colour per mask index (golden-angle hues).
fn colour(index: usize) -> [u8; 3] {
    let hue = (index as f64 * 137.508) % 360.0;
    let sector = hue / 60.0;
    let x = 1.0 - (sector % 2.0 - 1.0).abs();
    let (r, g, b) = match sector as u32 {
        0 => (1.0, x, 0.0),
        1 => (x, 1.0, 0.0),
        2 => (0.0, 1.0, x),
        3 => (0.0, x, 1.0),
        4 => (x, 0.0, 1.0),
        _ => (1.0, 0.0, x),
    };
    [(r * 255.0) as u8, (g * 255.0) as u8, (b * 255.0) as u8]
}

/// One mask of masks.json, its keys in the issue's order (serde writes struct fields in
/// declaration order; a `json!` map would sort them).
#[derive(serde::Serialize)]
struct MaskEntry<'a> {
    file: &'a str,
    bbox: [u32; 4],
    area: u32,
    score: Value,
    level: u8,
    #[serde(skip_serializing_if = "Option::is_none")]
    stability: Option<Value>,
}

fn mask_entry<'a>(file: &'a str, mask: &Mask) -> MaskEntry<'a> {
    MaskEntry {
        file,
        bbox: [mask.bbox.x0, mask.bbox.y0, mask.bbox.x1, mask.bbox.y1],
        area: mask.area,
        score: shortest_f32(&json!(mask.score)),
        level: mask.level,
        stability: mask.stability.map(|value| shortest_f32(&json!(value))),
    }
}

/// masks.json: the node's effective params, the model folder, then the masks.
#[derive(serde::Serialize)]
struct Report<'a> {
    params: &'a Map<String, Value>,
    #[serde(skip_serializing_if = "Option::is_none")]
    model: Option<Value>,
    masks: Vec<MaskEntry<'a>>,
}

/// The model folder of a SAM-family node, as masks.json records it.
#[cfg(feature = "models")]
fn model_entry(kind: &str, params: &Map<String, Value>) -> Result<Option<Value>> {
    match core3d_models::sam::model_source(kind, params) {
        None => Ok(None),
        Some(source) => Ok(Some(serde_json::to_value(source?)?)),
    }
}

#[cfg(not(feature = "models"))]
fn model_entry(_kind: &str, _params: &Map<String, Value>) -> Result<Option<Value>> {
    Ok(None)
}

fn write_outputs(
    set: &MaskSet,
    params: &Map<String, Value>,
    model: Option<Value>,
    out: &Path,
) -> Result<()> {
    std::fs::create_dir_all(out).with_context(|| format!("cannot create {}", out.display()))?;
    let frame = &set.frame;
    let (width, height) = (frame.width, frame.height);
    let mut overlay = image::RgbImage::from_raw(width, height, frame.rgb.clone())
        .context("frame RGB does not match its size")?;
    let files: Vec<String> = (0..set.masks.len())
        .map(|index| format!("mask_{index:03}.png"))
        .collect();
    let mut entries = Vec::with_capacity(set.masks.len());
    for (index, (mask, file)) in set.masks.iter().zip(&files).enumerate() {
        let mut picture = image::GrayImage::new(width, height);
        let tint = colour(index);
        for (x, y) in mask.pixels() {
            if x < width && y < height {
                picture.put_pixel(x, y, image::Luma([255]));
                let pixel = overlay.get_pixel_mut(x, y);
                for c in 0..3 {
                    pixel[c] = ((pixel[c] as u16 + tint[c] as u16) / 2) as u8;
                }
            }
        }
        save(&image::DynamicImage::ImageLuma8(picture), &out.join(file))?;
        entries.push(mask_entry(file, mask));
    }
    save(
        &image::DynamicImage::ImageRgb8(overlay),
        &out.join("overlay.png"),
    )?;
    let report = Report {
        params,
        model,
        masks: entries,
    };
    let path = out.join("masks.json");
    std::fs::write(&path, serde_json::to_string_pretty(&report)? + "\n")
        .with_context(|| format!("cannot write {}", path.display()))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn entry_text(mask: &Mask) -> String {
        serde_json::to_string(&mask_entry("mask_000.png", mask)).expect("an entry serialises")
    }

    #[test]
    fn a_mask_entry_keeps_the_issue_key_order_and_prints_f32_without_noise() {
        let mut mask = Mask::from_pixels(&[(1, 2), (2, 2)], 0.7, 1).expect("a mask");
        mask.stability = Some(0.9);
        // 0.7f32 as f64 is 0.699999988079071; the shortest f32 decimal is 0.7.
        assert_eq!(
            entry_text(&mask),
            r#"{"file":"mask_000.png","bbox":[1,2,3,3],"area":2,"score":0.7,"level":1,"stability":0.9}"#
        );
    }

    #[test]
    fn a_mask_without_a_stability_score_has_no_stability_key() {
        let mask = Mask::from_pixels(&[(0, 0)], 0.25, 0).expect("a mask");
        assert_eq!(
            entry_text(&mask),
            r#"{"file":"mask_000.png","bbox":[0,0,1,1],"area":1,"score":0.25,"level":0}"#
        );
    }
}
