//! `core3d synth`: a procedurally built room rendered into a Replica-layout recording with
//! exact ground truth: per-frame instance and class images, a labelled surface point cloud,
//! the objects in the Sr3D+ scene-description schema, and Sr3D-style queries.
//! Deterministic: the same seed and options give the same bytes.

mod obb;
mod queries;
mod raycast;
mod rng;
mod room;
mod sr3d_layout;
mod sr3d_rules;
mod sr3d_scene;
mod sr3d_write;

pub use room::CLASSES;
pub use sr3d_layout::SR3D_CLASSES;
pub use sr3d_scene::{sr3d_scene, Sr3dScene, Sr3dSceneObject, Sr3dSynthQuery};

use anyhow::{Context, Result};
use core3d_operators::frame_source::replica::{CamParams, CamParamsFile};
use core3d_operators::ground_truth::{instance_label_path, semantic_label_path};
use raycast::{look_at, render, Camera, Render};
use room::{build_room, Room};
use serde::Serialize;
use std::io::Write;
use std::path::Path;

/// What to generate.
#[derive(Clone, Debug)]
pub struct SynthOptions {
    pub seed: u64,
    pub frames: u32,
    pub width: u32,
    pub height: u32,
    /// Spacing (m) of the ground-truth surface samples.
    pub gt_spacing: f32,
    pub layout: Layout,
}

/// Which room generator.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, clap::ValueEnum)]
pub enum Layout {
    /// Axis-aligned rooms, furniture with a front against walls facing in.
    #[default]
    Default,
    /// Sr3D's rules (docs/sr3d-synth.md): turned rooms, askew and free-standing furniture,
    /// Sr3D's allocentric queries.
    Sr3d,
}

impl Default for SynthOptions {
    fn default() -> Self {
        Self {
            seed: 0,
            frames: 60,
            width: 320,
            height: 240,
            gt_spacing: 0.03,
            layout: Layout::Default,
        }
    }
}

/// What was written.
#[derive(Clone, Debug)]
pub struct SynthSummary {
    pub scene: String,
    pub frames: u32,
    pub instances: usize,
    pub queries: usize,
    pub gt_points: usize,
}

/// The id of class `name` in `classes`: its position + 1 (0: not there).
fn class_id_in(classes: &[&str], name: &str) -> u32 {
    classes
        .iter()
        .position(|c| *c == name)
        .map_or(0, |i| i as u32 + 1)
}

/// Replica's depth scale: 16-bit value / 6553.5 = metres.
const DEPTH_SCALE: f64 = 6553.5;

fn write_png16(path: &Path, width: u32, height: u32, values: Vec<u16>) -> Result<()> {
    let image = image::ImageBuffer::<image::Luma<u16>, Vec<u16>>::from_raw(width, height, values)
        .context("label image size")?;
    image
        .save(path)
        .with_context(|| format!("cannot write {}", path.display()))
}

/// The camera of frame `index`: on a circle around the room's centre, looking across it.
fn camera_for(room: &Room, index: u32, frames: u32, width: u32, height: u32) -> raycast::Camera {
    let angle = std::f64::consts::TAU * index as f64 / frames.max(1) as f64;
    let (cx, cy) = (room.width as f64 / 2.0, room.depth as f64 / 2.0);
    let radius = 0.25 * room.width.min(room.depth) as f64;
    let position = [cx + radius * angle.cos(), cy + radius * angle.sin(), 1.5];
    let target = [
        cx - 1.2 * radius * angle.cos(),
        cy - 1.2 * radius * angle.sin(),
        0.7,
    ];
    look_at(position, target, width, height, 0.8 * width as f64)
}

#[derive(Serialize)]
struct ClassEntry {
    id: u32,
    name: &'static str,
}

/// One entry of `gt/instances.json`.
#[derive(Serialize)]
struct InstanceEntry {
    id: u32,
    class_id: u32,
    class: &'static str,
    bbox_min: [f32; 3],
    bbox_max: [f32; 3],
    front: Option<[f32; 2]>,
    /// The Sr3D layout's: the yaw (degrees counter-clockwise from +x) of the object's own box
    /// and front (left out by the default layout).
    #[serde(skip_serializing_if = "Option::is_none")]
    yaw_deg: Option<f32>,
}

#[derive(Serialize)]
struct Sr3dObject {
    id: u32,
    bbox_center: [f32; 3],
    bbox_extent: [f32; 3],
    object_tag: &'static str,
}

fn write_json(path: &Path, value: &impl Serialize) -> Result<()> {
    let text = serde_json::to_string_pretty(value)?;
    std::fs::write(path, text + "\n").with_context(|| format!("cannot write {}", path.display()))
}

/// Whether `p` lies in `[0, width] x [0, depth] x [0, height]`, with 1 mm to spare on every
/// side.
fn in_room_box(p: [f32; 3], width: f32, depth: f32, height: f32) -> bool {
    let e = 1e-3;
    p[0] >= -e
        && p[0] <= width + e
        && p[1] >= -e
        && p[1] <= depth + e
        && p[2] >= -e
        && p[2] <= height + e
}

/// Samples the faces of every part that look into the room, on a grid of `spacing`.
fn surface_samples(room: &Room, spacing: f32) -> Vec<([f32; 3], [u8; 3], u32, u32)> {
    let inside = |p: [f32; 3]| in_room_box(p, room.width, room.depth, room.height);
    let mut samples = Vec::new();
    for part in &room.parts {
        for axis in 0..3 {
            for side in [part.min[axis], part.max[axis]] {
                let (a, b) = ((axis + 1) % 3, (axis + 2) % 3);
                let steps =
                    |k: usize| (((part.max[k] - part.min[k]) / spacing).ceil() as usize).max(1);
                let (na, nb) = (steps(a), steps(b));
                for i in 0..na {
                    for j in 0..nb {
                        let mut p = [0.0f32; 3];
                        p[axis] = side;
                        p[a] = part.min[a]
                            + (i as f32 + 0.5) * (part.max[a] - part.min[a]) / na as f32;
                        p[b] = part.min[b]
                            + (j as f32 + 0.5) * (part.max[b] - part.min[b]) / nb as f32;
                        if inside(p) {
                            let color = part.color.map(|c| (c * 255.0).round() as u8);
                            samples.push((p, color, part.class, part.instance));
                        }
                    }
                }
            }
        }
    }
    samples
}

fn write_gt_points(path: &Path, samples: &[([f32; 3], [u8; 3], u32, u32)]) -> Result<()> {
    let file =
        std::fs::File::create(path).with_context(|| format!("cannot write {}", path.display()))?;
    let mut w = std::io::BufWriter::new(file);
    write!(
        w,
        "ply\nformat binary_little_endian 1.0\ncomment core3d synthetic ground truth\nelement vertex {}\nproperty float x\nproperty float y\nproperty float z\nproperty uchar red\nproperty uchar green\nproperty uchar blue\nproperty int class_id\nproperty int instance_id\nend_header\n",
        samples.len()
    )?;
    for (p, c, class, instance) in samples {
        for v in p {
            w.write_all(&v.to_le_bytes())?;
        }
        w.write_all(c)?;
        w.write_all(&(*class as i32).to_le_bytes())?;
        w.write_all(&(*instance as i32).to_le_bytes())?;
    }
    w.flush()?;
    Ok(())
}

/// Writes frame `index`: colour JPEG, 16-bit depth, instance and class images.
fn write_frame(out: &Path, index: u32, options: &SynthOptions, frame: Render) -> Result<()> {
    let rgb = image::RgbImage::from_raw(options.width, options.height, frame.rgb)
        .context("colour image size")?;
    let color_path = out.join("results").join(format!("frame{index:06}.jpg"));
    rgb.save(&color_path)
        .with_context(|| format!("cannot write {}", color_path.display()))?;
    let depth: Vec<u16> = frame
        .depth_m
        .iter()
        .map(|&d| (d as f64 * DEPTH_SCALE).round().clamp(0.0, 65535.0) as u16)
        .collect();
    write_png16(
        &out.join("results").join(format!("depth{index:06}.png")),
        options.width,
        options.height,
        depth,
    )?;
    write_png16(
        &instance_label_path(out, index as u64),
        options.width,
        options.height,
        frame.instance,
    )?;
    write_png16(
        &semantic_label_path(out, index as u64),
        options.width,
        options.height,
        frame.class,
    )
}

/// Writes `traj.txt` (one row-major camera-to-world matrix per frame) and `cam_params.json`.
fn write_trajectory_and_camera(
    out: &Path,
    cameras: &[Camera],
    options: &SynthOptions,
) -> Result<()> {
    let mut trajectory = String::new();
    for camera in cameras {
        let row: Vec<String> = camera
            .camera_to_world
            .iter()
            .map(|v| format!("{v:.17e}"))
            .collect();
        trajectory.push_str(&row.join(" "));
        trajectory.push('\n');
    }
    std::fs::write(out.join("traj.txt"), trajectory).context("cannot write traj.txt")?;
    if let Some(camera) = cameras.last() {
        write_json(
            &out.join("cam_params.json"),
            &CamParamsFile {
                camera: CamParams {
                    w: options.width,
                    h: options.height,
                    fx: camera.fx,
                    fy: camera.fy,
                    cx: camera.cx,
                    cy: camera.cy,
                    scale: DEPTH_SCALE,
                },
            },
        )?;
    }
    Ok(())
}

/// Creates the recording's folders, then writes frame after frame (`view` gives the camera
/// and the rendering of frame `index`), `traj.txt` and `cam_params.json`; `progress` is
/// called after each frame.
fn write_frames(
    out: &Path,
    options: &SynthOptions,
    mut progress: impl FnMut(u32, u32),
    mut view: impl FnMut(u32) -> (Camera, Render),
) -> Result<()> {
    for folder in ["results", "labels", "gt", "sr3d/queries", "sr3d/scenes"] {
        std::fs::create_dir_all(out.join(folder))
            .with_context(|| format!("cannot create {}", out.join(folder).display()))?;
    }
    let mut cameras = Vec::new();
    for index in 0..options.frames {
        let (camera, frame) = view(index);
        write_frame(out, index, options, frame)?;
        cameras.push(camera);
        progress(index + 1, options.frames);
    }
    write_trajectory_and_camera(out, &cameras, options)
}

/// Writes `gt/classes.json`: the names of `classes`, ids their positions + 1.
fn write_classes(out: &Path, classes: &[&'static str]) -> Result<()> {
    let classes: Vec<ClassEntry> = classes
        .iter()
        .enumerate()
        .map(|(i, name)| ClassEntry {
            id: i as u32 + 1,
            name,
        })
        .collect();
    write_json(
        &out.join("gt/classes.json"),
        &serde_json::json!({ "classes": classes }),
    )
}

/// Writes scene `name`'s Sr3D+ scene description and annotation (its queries).
fn write_sr3d_files(
    out: &Path,
    name: &str,
    objects: &impl Serialize,
    queries: &impl Serialize,
) -> Result<()> {
    write_json(
        &out.join(format!(
            "sr3d/scenes/{name}_scene_description_unaligned.json"
        )),
        objects,
    )?;
    write_json(
        &out.join(format!("sr3d/queries/{name}_annotation.json")),
        queries,
    )
}

/// Writes a synthetic recording into `out`; `progress` is called after each frame.
pub fn generate(
    out: &Path,
    options: &SynthOptions,
    progress: impl FnMut(u32, u32),
) -> Result<SynthSummary> {
    anyhow::ensure!(options.frames > 0, "--frames must be at least 1");
    anyhow::ensure!(
        options.width >= 16 && options.height >= 16,
        "the image must be at least 16x16"
    );
    if options.layout == Layout::Sr3d {
        return sr3d_write::generate_sr3d(out, options, progress);
    }
    let room = build_room(options.seed);
    let scene_name = format!("synth{:04}_00", options.seed);
    write_frames(out, options, progress, |index| {
        let camera = camera_for(&room, index, options.frames, options.width, options.height);
        let frame = render(&room, &camera);
        (camera, frame)
    })?;
    write_classes(out, CLASSES)?;
    let instances: Vec<InstanceEntry> = room
        .instances
        .iter()
        .map(|i| InstanceEntry {
            id: i.id,
            class_id: i.class,
            class: CLASSES[(i.class - 1) as usize],
            bbox_min: i.min,
            bbox_max: i.max,
            front: i.front,
            yaw_deg: None,
        })
        .collect();
    write_json(&out.join("gt/instances.json"), &instances)?;
    let samples = surface_samples(&room, options.gt_spacing);
    write_gt_points(&out.join("gt/points.ply"), &samples)?;
    let objects: Vec<Sr3dObject> = room
        .instances
        .iter()
        .map(|i| Sr3dObject {
            id: i.id,
            bbox_center: [
                (i.min[0] + i.max[0]) / 2.0,
                (i.min[1] + i.max[1]) / 2.0,
                (i.min[2] + i.max[2]) / 2.0,
            ],
            bbox_extent: [
                i.max[0] - i.min[0],
                i.max[1] - i.min[1],
                i.max[2] - i.min[2],
            ],
            object_tag: CLASSES[(i.class - 1) as usize],
        })
        .collect();
    let generated = queries::generate(&room.instances);
    write_sr3d_files(out, &scene_name, &objects, &generated)?;
    Ok(SynthSummary {
        scene: scene_name,
        frames: options.frames,
        instances: room.instances.len(),
        queries: generated.len(),
        gt_points: samples.len(),
    })
}

/// Frame `index` of `frames` of the room of `seed`, rendered in memory (exact float depth, not
/// the recording's 16-bit PNG), with its instance image (0: nothing, else instance + 1). For
/// benchmarks that need a recording's frames without writing one.
pub fn render_frame(
    seed: u64,
    index: u32,
    frames: u32,
    width: u32,
    height: u32,
) -> (core3d_api::Frame, Vec<u16>) {
    let room = build_room(seed);
    let camera = camera_for(&room, index, frames, width, height);
    let rendered = render(&room, &camera);
    let frame = core3d_api::Frame {
        index: index as u64,
        timestamp_s: index as f64 / 30.0,
        width,
        height,
        rgb: rendered.rgb,
        depth_m: core3d_api::F32Array(rendered.depth_m),
        camera_to_world: camera.camera_to_world,
        intrinsics: core3d_api::Intrinsics {
            fx: camera.fx,
            fy: camera.fy,
            cx: camera.cx,
            cy: camera.cy,
        },
        source: format!("synth{seed:04}_00/frame{index:06}"),
    };
    (frame, rendered.instance)
}
