//! `core3d synth --layout sr3d`: the Sr3D layout's room written as the default layout's
//! recording is, with oriented boxes ray-cast and the generated fronts in the scene files.

use super::raycast::{look_at, render_oriented, Camera, OrientedPart};
use super::sr3d_layout::{sr3d_class_id, Sr3dRoom, SR3D_CLASSES};
use super::sr3d_scene::sr3d_scene;
use super::{write_classes, write_frames, write_gt_points, write_json, write_sr3d_files};
use super::{InstanceEntry, SynthOptions, SynthSummary};
use anyhow::Result;
use std::path::Path;

fn parts(room: &Sr3dRoom) -> Vec<OrientedPart> {
    room.objects
        .iter()
        .flat_map(|o| {
            o.parts.iter().map(|p| OrientedPart {
                obb: *p,
                instance: o.id,
                class: sr3d_class_id(o.class),
                color: o.color,
                texture: o.texture,
            })
        })
        .collect()
}

/// The default layout's camera circle, drawn in the room's frame and turned with it.
fn camera_for(room: &Sr3dRoom, index: u32, options: &SynthOptions) -> Camera {
    let angle = std::f64::consts::TAU * index as f64 / options.frames.max(1) as f64;
    let (cx, cy) = (room.width as f64 / 2.0, room.depth as f64 / 2.0);
    let radius = 0.25 * room.width.min(room.depth) as f64;
    let (s, c) = (room.yaw_deg as f64).to_radians().sin_cos();
    let turn = |x: f64, y: f64| [x * c - y * s, x * s + y * c];
    let p = turn(cx + radius * angle.cos(), cy + radius * angle.sin());
    let t = turn(
        cx - 1.2 * radius * angle.cos(),
        cy - 1.2 * radius * angle.sin(),
    );
    look_at(
        [p[0], p[1], 1.5],
        [t[0], t[1], 0.7],
        options.width,
        options.height,
        0.8 * options.width as f64,
    )
}

pub fn generate_sr3d(
    out: &Path,
    options: &SynthOptions,
    progress: impl FnMut(u32, u32),
) -> Result<SynthSummary> {
    let scene = sr3d_scene(options.seed);
    let room = &scene.room;
    let parts = parts(room);
    write_frames(out, options, progress, |index| {
        let camera = camera_for(room, index, options);
        let frame = render_oriented(&parts, &camera);
        (camera, frame)
    })?;
    write_classes(out, SR3D_CLASSES)?;
    let instances: Vec<InstanceEntry> = room
        .objects
        .iter()
        .map(|o| {
            let (bbox_min, bbox_max) = o.aabb();
            let f = o.footprint.axes()[1];
            InstanceEntry {
                id: o.id,
                class_id: sr3d_class_id(o.class),
                class: o.class,
                bbox_min,
                bbox_max,
                front: o.front,
                yaw_deg: Some(f[1].atan2(f[0]).to_degrees()),
            }
        })
        .collect();
    write_json(&out.join("gt/instances.json"), &instances)?;
    let samples: Vec<([f32; 3], [u8; 3], u32, u32)> = parts
        .iter()
        .flat_map(|part| {
            let color = part.color.map(|c| (c * 255.0).round() as u8);
            part.obb
                .surface_points(options.gt_spacing, true)
                .into_iter()
                .filter(|p| room.inside(*p))
                .map(move |p| (p, color, part.class, part.instance))
        })
        .collect();
    write_gt_points(&out.join("gt/points.ply"), &samples)?;
    write_sr3d_files(out, &scene.name, &scene.objects, &scene.queries)?;
    Ok(SynthSummary {
        scene: scene.name.clone(),
        frames: options.frames,
        instances: room.objects.len(),
        queries: scene.queries.len(),
        gt_points: samples.len(),
    })
}
